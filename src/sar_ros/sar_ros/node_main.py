"""The one ``main`` of every node: init, build, spin, and shut down cleanly.

A node module ends with::

    def main(args: list[str] | None = None) -> int:
        return run_node(UavSimNode, args)

Exit codes: 0 after a normal shutdown (SIGINT, SIGTERM, or an external ``rclpy.shutdown``),
``EXIT_BAD_PARAMETER`` when the node refuses its parameters at start (the ConfigError text,
which names the field, is logged first).

Why the signals are handled here and not by rclpy: under ``ros2 launch`` a Ctrl-C reaches a
node twice (the terminal signals the whole process group, then launch sends its own SIGINT).
rclpy's handlers shut the context down at the first one, wherever the node is, so a timer
that publishes, or a node still being built, raised ``RCLError`` (exit 1), and the second one
became a ``KeyboardInterrupt`` inside ``destroy_node`` (a traceback and exit code -2). Here
the first SIGINT or SIGTERM only asks the spin loop to stop (or ends the building of a node);
the node is destroyed and the context shut down in that order, on the main thread; later
signals are ignored.

Executor: ``SAR_UAV_EXECUTOR`` in the environment picks it for every node of the process:
``single`` (the default, rclpy's ``SingleThreadedExecutor``) or ``events`` (rclpy's
``rclpy.experimental.EventsExecutor``, which dispatches from C++ and wakes on events instead
of rebuilding a wait set each spin; docs/nodes.md "Executors" has the measurements). It
works the same under ``ros2 run`` and ``sar-uav mission --executor``.

Several nodes in one process (``run_nodes``): the nodes are built in order in one context and
spun by one executor; ``sar-uav mission --one-process`` runs a UAV's nodes so
(``sar_tools.uav_stack``), while each node still runs alone under ``ros2 run``. Their
node-qualified rules (``-p uav_sim:sim.publish_clock:=false``) reach them in a namespace too
(``sar_ros.node_rules``: rcl alone would give them only to un-namespaced nodes).
"""

from __future__ import annotations

import os
import signal
import sys
import tempfile
from collections.abc import Callable, Sequence
from types import FrameType

import rclpy
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.logging import get_logger
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from sar_core.errors import ConfigError

from sar_ros.node_rules import params_file_text, split_node_rules, with_params_file

EXIT_OK = 0
EXIT_BAD_PARAMETER = 2
EXECUTOR_ENV = "SAR_UAV_EXECUTOR"
EXECUTORS = ("single", "events")
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
STOP_POLL_S = 0.1
"""Longest wait of the spin loop between two looks at a stop signal (Python runs a signal
handler between bytecodes, never while rcl waits in C)."""


class StopRequested(BaseException):
    """A stop signal that came while the node was still being built (not an ``Exception``,
    so that no handler in the node's code takes it for an error)."""


class StopSignals:
    """SIGINT and SIGTERM handlers: the first one asks for a stop, the next ones are ignored."""

    def __init__(self) -> None:
        self.requested: int | None = None
        self.building = True

    def install(self) -> None:
        for sig in STOP_SIGNALS:
            signal.signal(sig, self._on_signal)

    def _on_signal(self, signum: int, _frame: FrameType | None) -> None:
        if self.requested is not None:
            return
        self.requested = signum
        if self.building:
            raise StopRequested


def executor_factory_from_environment() -> Callable[[], Executor]:
    """The executor named by ``SAR_UAV_EXECUTOR`` (``single`` when unset or empty).

    Raises ConfigError naming the variable for any other value."""
    name = os.environ.get(EXECUTOR_ENV, "") or "single"
    if name not in EXECUTORS:
        raise ConfigError(EXECUTOR_ENV, name, " or ".join(EXECUTORS))
    if name == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor
    return SingleThreadedExecutor


def run_node(
    node_class: Callable[[], Node],
    args: list[str] | None = None,
    executor_factory: Callable[[], Executor] | None = None,
    exit_process: bool = True,
) -> int:
    """Run ``node_class()`` until a stop signal or shutdown; end the process with its exit code.

    ``node_class`` may set a ``NODE_NAME`` attribute, used to name the logger when the node
    cannot be built. The default executor (see SAR_UAV_EXECUTOR) is single-threaded: every node keeps
    its callbacks short and runs long work (training, MAVLink I/O) on threads of its own, and rclpy's
    MultiThreadedExecutor costs more CPU per callback and can hang at shutdown.

    Once the node is destroyed and the context shut down (which also closes the ROS log), the
    process ends at once (``os._exit``) unless ``exit_process`` is false (then the code is
    returned): a worker thread may be inside a training run that cannot be interrupted, and
    a normal interpreter exit would wait for it (concurrent.futures joins its workers: 5 s
    for a strategic table) and then let it report into a destroyed node (a traceback).
    """
    return run_nodes([node_class], args, executor_factory, exit_process)


def _init_context(args: list[str] | None, several_nodes: bool) -> None:
    """``rclpy.init``; for several nodes, with their node-qualified rules in a params file."""
    argv = list(sys.argv if args is None else args)
    kept, rules = split_node_rules(argv) if several_nodes else (argv, {})
    if not rules:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
        return
    # rcl reads params files in rclpy.init, so the file lives only as long as that call.
    with tempfile.NamedTemporaryFile("w", prefix="sar-uav-node-rules-", suffix=".yaml") as file:
        file.write(params_file_text(rules))
        file.flush()
        rclpy.init(args=with_params_file(kept, file.name), signal_handler_options=SignalHandlerOptions.NO)


def run_nodes(
    node_classes: Sequence[Callable[[], Node]],
    args: list[str] | None = None,
    executor_factory: Callable[[], Executor] | None = None,
    exit_process: bool = True,
) -> int:
    """``run_node`` for several nodes in this process: built in order, spun by one executor,
    destroyed in reverse order. A node that refuses its parameters ends them all
    (``EXIT_BAD_PARAMETER``). ``executor_factory`` None: ``SAR_UAV_EXECUTOR``'s."""
    stop = StopSignals()
    stop.install()
    code = EXIT_OK
    nodes: list[Node] = []
    try:
        factory = executor_factory_from_environment() if executor_factory is None else executor_factory
    except ConfigError as err:
        get_logger("node_main").fatal(f"refused executor at start: {err}")
        factory, code = None, EXIT_BAD_PARAMETER
    try:
        _init_context(args, several_nodes=len(node_classes) > 1)
        for node_class in node_classes if factory is not None else ():
            try:
                nodes.append(node_class())
            except ConfigError as err:
                name = getattr(node_class, "NODE_NAME", getattr(node_class, "__name__", "node"))
                get_logger(name).fatal(f"refused parameter at start: {err}")
                code = EXIT_BAD_PARAMETER
                break
        stop.building = False
        if factory is not None and code == EXIT_OK and stop.requested is None:
            executor = factory()
            for node in nodes:
                executor.add_node(node)
            if len(nodes) > 1 or factory is not SingleThreadedExecutor:
                names = ", ".join(node.get_name() for node in nodes)
                nodes[0].get_logger().info(f"spinning {names} on one {getattr(factory, '__name__', factory)}")
            while stop.requested is None and rclpy.ok():
                executor.spin_once(timeout_sec=STOP_POLL_S)
    except (StopRequested, ExternalShutdownException):
        pass
    finally:
        stop.building = False
        for node in reversed(nodes):
            node.destroy_node()
        rclpy.try_shutdown()
    if not exit_process:
        return code
    # A late second Ctrl-C must not end the process as killed by SIGINT (exit code -2).
    for sig in STOP_SIGNALS:
        signal.signal(sig, signal.SIG_IGN)
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)
