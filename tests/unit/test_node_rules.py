"""Node-qualified parameter rules of a several-node process (sar_ros.node_rules), without ROS.

tests/ros/test_node_rules_rcl.py checks the result with rcl itself."""

from __future__ import annotations

from sar_ros.node_rules import params_file_text, split_node_rules

ARGS = ["prog", "--ros-args", "-r", "__ns:=/uav2", "-p", "uav_sim:sim.publish_clock:=false",
        "--param", "arbiter:arbiter.proposal_timeout_s:=0.5", "-p", "sim.speed_factor:=20.0",
        "--params-file", "scenario.yaml", "--", "-p", "mine:x:=1"]


def test_node_rules_are_taken_out_of_the_ros_arguments_only() -> None:
    kept, rules = split_node_rules(ARGS)
    assert rules == {"uav_sim": {"sim.publish_clock": "false"},
                     "arbiter": {"arbiter.proposal_timeout_s": "0.5"}}
    # Global rules, other ROS arguments and the program's own arguments are kept in order.
    assert kept == ["prog", "--ros-args", "-r", "__ns:=/uav2", "-p", "sim.speed_factor:=20.0",
                    "--params-file", "scenario.yaml", "--", "-p", "mine:x:=1"]


def test_no_node_rules_leave_the_arguments_as_they_are() -> None:
    args = ["prog", "--ros-args", "-p", "sim.seed:=3"]
    assert split_node_rules(args) == (args, {})


def test_params_file_names_each_node_in_any_namespace() -> None:
    text = params_file_text({"uav_sim": {"sim.publish_clock": "false"}, "arbiter": {"a.b": "[1, 2]"}})
    assert text == ("/**/uav_sim:\n  ros__parameters:\n    sim.publish_clock: false\n"
                    "/**/arbiter:\n  ros__parameters:\n    a.b: [1, 2]\n")
