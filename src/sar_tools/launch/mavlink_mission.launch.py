"""The planner nodes flying an autopilot through mavlink_bridge, as ``sar-uav mission --mavlink`` does.

    ros2 launch sar_tools mavlink_mission.launch.py scenario:=900mhz-5pct connection:=udpin:0.0.0.0:14540
    ros2 launch sar_tools mavlink_mission.launch.py connection:=/dev/ttyAMA0 baud:=921600

``mavlink_bridge`` (package sar_sim) takes uav_sim's place: it connects to the ArduPilot or
PX4 autopilot at ``connection``, takes off and serves ``pose``, ``link`` and ``status`` to
the three planner nodes, which run unchanged. A vehicle gives no /clock, so every node runs
in wall time (``use_sim_time`` false). Other ``mavlink.*`` parameters (take-off altitude,
failsafe action, signing key) go in a ``mavlink:`` section of the scenario file
(docs/mavlink.md). When any node exits, the whole launch shuts down; stopping the launch
makes the bridge hand the vehicle to its hold mode first. Send the goal as for a simulated
mission once ``status`` of mavlink_bridge says ``ready``.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, Shutdown
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare

# (package, executable) in start order: the vehicle first, as in the simulated mission.
NODES = (
    ("sar_sim", "mavlink_bridge"),
    ("sar_planner", "strategic_agent"),
    ("sar_coverage", "coverage_agent"),
    ("sar_arbiter", "arbiter"),
)


def generate_launch_description() -> LaunchDescription:
    arguments = [
        DeclareLaunchArgument("scenario", default_value="900mhz-5pct",
                              description="scenario name: share/sar_tools/config/<scenario>.yaml"),
        DeclareLaunchArgument("namespace", default_value="",
                              description="namespace of this UAV's nodes and topics, e.g. /uav2"),
        DeclareLaunchArgument("connection", default_value="udpin:127.0.0.1:14550",
                              description="MAVLink connection to the autopilot (mavlink.connection)"),
        DeclareLaunchArgument("baud", default_value="57600",
                              description="serial baud rate, for a serial connection (mavlink.baud)"),
        DeclareLaunchArgument("arbiter_mode", default_value="safe",
                              description="arbiter decision rule: paper or safe (arbiter.mode)"),
    ]
    params_file = PathJoinSubstitution(
        [FindPackageShare("sar_tools"), "config", [LaunchConfiguration("scenario"), ".yaml"]]
    )
    overrides = {
        "mavlink_bridge": {
            "mavlink.connection": LaunchConfiguration("connection"),
            "mavlink.baud": ParameterValue(LaunchConfiguration("baud"), value_type=int),
        },
        "arbiter": {"arbiter.mode": LaunchConfiguration("arbiter_mode")},
    }
    nodes = [
        Node(
            package=package,
            executable=executable,
            namespace=LaunchConfiguration("namespace"),
            parameters=[params_file, {"use_sim_time": False, **overrides.get(executable, {})}],
            output="screen",
            on_exit=Shutdown(reason=f"{executable} exited"),
        )
        for package, executable in NODES
    ]
    return LaunchDescription([*arguments, *nodes])
