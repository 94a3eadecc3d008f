"""The ``uav_stack`` executable: a UAV's four mission nodes as components of one process.

``sar-uav mission --one-process`` runs this instead of one process per node: the nodes are the
same classes with the same names, parameters and topics, built in ``MISSION_NODES`` order in
one rclpy context and spun by one executor (``sar_ros.node_main.run_nodes``; the executor is
``SAR_UAV_EXECUTOR``'s). One interpreter, numpy, numba and rclpy instead of four (about 100 MB
each) and no DDS serialisation between the nodes' own processes; but a crash of one node is
a crash of all, and the long trainings share one GIL with the callbacks (the numba kernels
release it). Each node still runs alone under ``ros2 run``.
"""

from __future__ import annotations

from sar_arbiter.arbiter_node import ArbiterNode
from sar_coverage.coverage_node import CoverageNode
from sar_planner.strategic_node import StrategicNode
from sar_ros.node_main import run_nodes
from sar_sim.uav_sim_node import UavSimNode

STACK_NODES = (UavSimNode, StrategicNode, CoverageNode, ArbiterNode)


def main(args: list[str] | None = None) -> int:
    return run_nodes(STACK_NODES, args)
