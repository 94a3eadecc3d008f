"""Per-node parameter rules (``-p node:name:=value``) that keep working in a namespace.

rcl matches the node part of a ``-p node:name:=value`` rule against the node's fully qualified
name, and a rule cannot name a namespace (``-p /uav2/uav_sim:...`` is a parse error), so the
rule reaches ``/uav_sim`` and never ``/uav2/uav_sim``: in ``sar-uav search --one-process``
the second UAV's simulator kept its default ``sim.publish_clock`` and two clocks alternated.
A params file can say ``/**/uav_sim`` (any namespace), so a process that runs several nodes
(``sar_ros.node_main.run_nodes``) moves each node-qualified rule into such a file, appended
after the other params files (a later file wins) before rcl reads its arguments. A global
``-p name:=value`` still wins over both, as in rcl.

Pure: no rclpy, so it is unit-tested without ROS.
"""

from __future__ import annotations

from collections.abc import Sequence

ROS_ARGS = "--ros-args"
END_ROS_ARGS = "--"
PARAM_FLAGS = ("-p", "--param")


def split_node_rules(args: Sequence[str]) -> tuple[list[str], dict[str, dict[str, str]]]:
    """The arguments without their node-qualified ``-p`` rules, and those rules by node name.

    Only rules inside ``--ros-args`` sections are taken (elsewhere ``-p`` is the program's own);
    a value is kept as written (rcl reads it as YAML, and so does a params file)."""
    kept: list[str] = []
    rules: dict[str, dict[str, str]] = {}
    in_ros_args = False
    index = 0
    while index < len(args):
        arg = args[index]
        if arg == ROS_ARGS:
            in_ros_args = True
        elif arg == END_ROS_ARGS and in_ros_args:
            in_ros_args = False
        elif in_ros_args and arg in PARAM_FLAGS and index + 1 < len(args):
            rule = args[index + 1]
            name, separator, value = rule.partition(":=")
            node, colon, param = name.partition(":")
            if separator and colon and node and param:
                rules.setdefault(node, {})[param] = value
                index += 2
                continue
        kept.append(arg)
        index += 1
    return kept, rules


def params_file_text(rules: dict[str, dict[str, str]]) -> str:
    """A ROS 2 params file that gives each node its rules, in any namespace (``/**/node``)."""
    lines = []
    for node, params in rules.items():
        lines += [f"/**/{node}:", "  ros__parameters:"]
        lines += [f"    {param}: {value}" for param, value in params.items()]
    return "\n".join(lines) + "\n"


def with_params_file(args: Sequence[str], path: str) -> list[str]:
    """``args`` with ``--params-file path`` as the last ROS argument (after the other files)."""
    return [*args, ROS_ARGS, "--params-file", path]
