"""The sar-uav command (world, link, train, mission, bench), scenario files and launch files."""
