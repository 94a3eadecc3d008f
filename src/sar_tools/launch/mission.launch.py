"""The four nodes of one simulated mission, wired as ``sar-uav mission`` wires them.

    ros2 launch sar_tools mission.launch.py scenario:=1800mhz-15pct
    ros2 launch sar_tools mission.launch.py scenario:=900mhz-5pct namespace:=/uav2 publish_clock:=false

Every node gets the installed scenario file ``share/sar_tools/config/<scenario>.yaml`` and
``use_sim_time``; uav_sim publishes /clock (unless ``publish_clock:=false``, for a second UAV
beside a first one) and runs ``speed_factor`` times faster than real time. When any node
exits, the whole launch shuts down, as the mission runner does. The goal is yours to send,
for example::

    ros2 topic pub --once /goal geometry_msgs/msg/PoseStamped \\
      "{header: {frame_id: map}, pose: {position: {x: 995.0, y: 995.0, z: 55.0}}}"

and ``ros2 topic echo /status`` shows the arbiter's result (docs/nodes.md).
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, Shutdown
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare

# (package, executable) in start order: the simulator first, so /clock runs early.
NODES = (
    ("sar_sim", "uav_sim"),
    ("sar_planner", "strategic_agent"),
    ("sar_coverage", "coverage_agent"),
    ("sar_arbiter", "arbiter"),
)


def generate_launch_description() -> LaunchDescription:
    arguments = [
        DeclareLaunchArgument("scenario", default_value="1800mhz-15pct",
                              description="scenario name: share/sar_tools/config/<scenario>.yaml"),
        DeclareLaunchArgument("namespace", default_value="",
                              description="namespace of this UAV's nodes and topics, e.g. /uav2"),
        DeclareLaunchArgument("speed_factor", default_value="10.0",
                              description="sim seconds per wall second (sim.speed_factor)"),
        DeclareLaunchArgument("publish_clock", default_value="true",
                              description="uav_sim publishes /clock (false for a second UAV)"),
        DeclareLaunchArgument("arbiter_mode", default_value="safe",
                              description="arbiter decision rule: paper or safe (arbiter.mode)"),
    ]
    params_file = PathJoinSubstitution(
        [FindPackageShare("sar_tools"), "config", [LaunchConfiguration("scenario"), ".yaml"]]
    )
    overrides = {
        "uav_sim": {
            "sim.speed_factor": ParameterValue(LaunchConfiguration("speed_factor"), value_type=float),
            "sim.publish_clock": ParameterValue(LaunchConfiguration("publish_clock"), value_type=bool),
        },
        "arbiter": {"arbiter.mode": LaunchConfiguration("arbiter_mode")},
    }
    nodes = [
        Node(
            package=package,
            executable=executable,
            namespace=LaunchConfiguration("namespace"),
            parameters=[params_file, {"use_sim_time": True, **overrides.get(executable, {})}],
            output="screen",
            on_exit=Shutdown(reason=f"{executable} exited"),
        )
        for package, executable in NODES
    ]
    return LaunchDescription([*arguments, *nodes])
