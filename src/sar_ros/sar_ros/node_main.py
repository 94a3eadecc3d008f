"""The one ``main`` of every node: init, build, spin, and shut down cleanly.

A node module ends with::

    def main(args: list[str] | None = None) -> int:
        return run_node(UavSimNode, args)

Exit codes: 0 after a normal shutdown (Ctrl-C, SIGTERM via rclpy's signal handling, or an
external ``rclpy.shutdown``), ``EXIT_BAD_PARAMETER`` when the node refuses its parameters at
start (the ConfigError text, which names the field, is logged first).
"""

from __future__ import annotations

from collections.abc import Callable

import rclpy
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.logging import get_logger
from rclpy.node import Node
from sar_core.errors import ConfigError

EXIT_OK = 0
EXIT_BAD_PARAMETER = 2


def run_node(
    node_class: Callable[[], Node],
    args: list[str] | None = None,
    executor_factory: Callable[[], Executor] = SingleThreadedExecutor,
) -> int:
    """Run ``node_class()`` until shutdown and return the process exit code.

    ``node_class`` may set a ``NODE_NAME`` attribute, used to name the logger when the node
    cannot be built. The default executor is single-threaded: every node keeps its callbacks
    short and runs long work (training, MAVLink I/O) on threads of its own, and rclpy's
    MultiThreadedExecutor costs more CPU per callback and can hang at shutdown.
    """
    rclpy.init(args=args)
    node: Node | None = None
    try:
        try:
            node = node_class()
        except ConfigError as err:
            name = getattr(node_class, "NODE_NAME", getattr(node_class, "__name__", "node"))
            get_logger(name).fatal(f"refused parameter at start: {err}")
            return EXIT_BAD_PARAMETER
        executor = executor_factory()
        executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return EXIT_OK
