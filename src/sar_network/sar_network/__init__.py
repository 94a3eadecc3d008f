"""The operator's link between the UAV's ROS graph and the ground station's (docs/ground-link.md)."""
