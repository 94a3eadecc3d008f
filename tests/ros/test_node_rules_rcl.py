"""Node-qualified parameter rules (sar_ros.node_rules) as rcl itself reads them.

The bug they fix: rcl gives ``-p uav_sim:name:=value`` to ``/uav_sim`` only, so in ``/uav2``
the node kept its default (``sar-uav search --one-process``: two simulators published
``/clock``); through the params file it gets the value."""

from __future__ import annotations

from pathlib import Path

import rclpy
from rclpy.node import Node
from sar_ros.node_rules import params_file_text, split_node_rules, with_params_file


def _value_in_uav2(args: list[str], tmp_path: Path) -> object:
    """rcl's own reading of ``args`` for a node ``uav_sim`` in ``/uav2``: its ``sim.publish_clock``."""
    context = rclpy.Context()
    rclpy.init(args=args, context=context)
    try:
        node = Node("uav_sim", context=context)
        try:
            return node.declare_parameter("sim.publish_clock", True).value
        finally:
            node.destroy_node()
    finally:
        rclpy.shutdown(context=context)


def test_rcl_alone_misses_the_namespaced_node_and_the_params_file_reaches_it(tmp_path: Path) -> None:
    args = ["prog", "--ros-args", "-r", "__ns:=/uav2", "-p", "uav_sim:sim.publish_clock:=false"]
    assert _value_in_uav2(args, tmp_path) is True
    kept, rules = split_node_rules(args)
    path = tmp_path / "rules.yaml"
    path.write_text(params_file_text(rules))
    assert _value_in_uav2(with_params_file(kept, str(path)), tmp_path) is False
