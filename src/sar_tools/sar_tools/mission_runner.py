"""Start the mission's node executables as separate processes, exactly as ``ros2 run`` would.

``ros2 run <pkg> <exe> --ros-args ...`` looks the package up in the ament index
(``get_package_prefix``) and executes ``<prefix>/lib/<pkg>/<exe>`` with the remaining
arguments. ``NodeGroup`` does the same for each node of a mission, and owns the processes
for their whole life:

* each node runs in a process group (session) of its own, so that a Ctrl-C typed in the
  terminal reaches only the runner, which then stops the nodes in order;
* on Linux each node also gets ``PR_SET_PDEATHSIG``, so that it is sent SIGTERM even when
  the runner itself is killed with SIGKILL and has no chance to clean up;
* ``stop`` sends SIGINT (what ``ros2 run`` forwards on Ctrl-C, and what rclpy turns into a
  clean shutdown), then SIGTERM, then SIGKILL, each with a deadline, to the whole group, so
  that no process is left behind;
* ``supervise`` (called by whoever waits on the group) restarts a node that died, as
  launch_ros's ``respawn`` does: the same command, ``RestartPolicy.delay_s`` after the exit,
  at most ``RestartPolicy.max_restarts`` times per node; a node that may not restart, or has
  used its restarts, is handed back to the caller, who ends the mission. Every exit and
  restart is kept in ``events``.

No rclpy here: this module only deals with executables, arguments and processes.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import FrameType
from typing import Any

from ament_index_python.packages import PackageNotFoundError, get_package_prefix
from sar_core.errors import ConfigError

# The four executables of a simulated mission, in start order: the simulator first so
# that /clock runs before the nodes that use sim time start their timers.
MISSION_NODES: tuple[tuple[str, str], ...] = (
    ("sar_sim", "uav_sim"),
    ("sar_planner", "strategic_agent"),
    ("sar_coverage", "coverage_agent"),
    ("sar_arbiter", "arbiter"),
)

# Linux prctl option that asks the kernel to signal a child when its parent dies.
_PR_SET_PDEATHSIG = 1


class NodeStartError(RuntimeError):
    """An executable could not be found or started."""


@dataclass(frozen=True)
class RestartPolicy:
    """How ``NodeGroup.supervise`` answers a node that died.

    ``max_restarts`` per node (0: none, every exit is fatal) and ``delay_s`` from the exit to
    the restart (launch_ros's ``respawn_delay``; the same 2.0 s as the launch files, so a
    node that dies at once does not spin). ``fatal`` names the nodes that are never restarted.
    """

    max_restarts: int = 3
    delay_s: float = 2.0
    fatal: frozenset[str] = frozenset()

    def __post_init__(self) -> None:
        if isinstance(self.max_restarts, bool) or not isinstance(self.max_restarts, int) or not (
            0 <= self.max_restarts <= 1000
        ):
            raise ConfigError("max_restarts", self.max_restarts, "a whole number in [0, 1000]")
        if not (0.0 <= self.delay_s <= 3600.0):
            raise ConfigError("delay_s", self.delay_s, "a number of seconds in [0, 3600]")


NO_RESTARTS = RestartPolicy(max_restarts=0)


@dataclass(frozen=True)
class NodeEvent:
    """One exit or restart of a node; ``time_s`` on the steady clock (``time.monotonic``)."""

    kind: str                   # CRASHED or RESTARTED
    node: str
    time_s: float
    exit_code: int | None       # the exit code for CRASHED (negative: killed by that signal)
    restarts: int               # restarts of this node so far, this one included
    fatal: bool = False         # CRASHED only: no restart follows (not allowed, or none left)


CRASHED = "crashed"
RESTARTED = "restarted"


@dataclass(frozen=True)
class NodeLaunch:
    """One node process: ``ros2 run <package> <executable> --ros-args <ros_args>``."""

    package: str
    executable: str
    ros_args: tuple[str, ...] = ()

    @property
    def name(self) -> str:
        return self.executable


def find_executable(package: str, executable: str) -> Path:
    """``<prefix>/lib/<package>/<executable>`` from the ament index, as ``ros2 run`` finds it.

    Raises NodeStartError when the package is not on ``AMENT_PREFIX_PATH`` (the workspace is
    not sourced) or the file is missing or not executable (the workspace is not built).
    """
    try:
        prefix = Path(get_package_prefix(package))
    except (PackageNotFoundError, KeyError) as error:
        raise NodeStartError(
            f"package {package!r} not found in the ament index ({error}); "
            "source install/setup.bash or use scripts/in-workspace"
        ) from error
    path = prefix / "lib" / package / executable
    if not path.is_file() or not os.access(path, os.X_OK):
        raise NodeStartError(f"{path} is missing or not executable; run 'make build'")
    return path


def format_parameter(value: Any) -> str:
    """A parameter value as ``-p name:=value`` expects it (YAML scalar syntax)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(format_parameter(v) for v in value) + "]"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def ros_arguments(
    params_file: Path | None,
    namespace: str = "",
    parameters: Mapping[str, Any] | None = None,
) -> tuple[str, ...]:
    """The ``--ros-args`` part of a node's command line.

    ``namespace`` ("" or "/uav2") remaps the node's namespace, which moves every relative
    topic; ``parameters`` are given with ``-p`` and override the params file.
    """
    args: list[str] = []
    if params_file is not None:
        args += ["--params-file", str(params_file)]
    if namespace:
        if not namespace.startswith("/") or namespace.endswith("/") or " " in namespace:
            raise ConfigError("namespace", namespace, "'' or a ROS namespace such as /uav2")
        args += ["-r", f"__ns:={namespace}"]
    for name, value in (parameters or {}).items():
        args += ["-p", f"{name}:={format_parameter(value)}"]
    return tuple(args)


def node_command(launch: NodeLaunch) -> list[str]:
    """The argv that ``ros2 run`` would execute for ``launch``."""
    command = [str(find_executable(launch.package, launch.executable))]
    if launch.ros_args:
        command += ["--ros-args", *launch.ros_args]
    return command


def node_environment(
    base: Mapping[str, str] | None = None, overrides: Mapping[str, str] | None = None
) -> dict[str, str]:
    """The environment of a node process: the caller's, with DDS kept to loopback, then ``overrides``
    (a node in a network namespace of its own, sar_tools.netns, must discover beyond loopback)."""
    env = dict(os.environ if base is None else base)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.update(overrides or {})
    # Node logs go to files; unbuffered output keeps them complete if a node dies.
    env["PYTHONUNBUFFERED"] = "1"
    return env


# Loaded here, not in the child: between fork and exec only async-signal-safe work is sound,
# and loading a library is not.
_LIBC = ctypes.CDLL(None, use_errno=True) if sys.platform.startswith("linux") else None


def _die_with_parent(parent_pid: int) -> None:
    """Child-side set-up between fork and exec: default SIGINT/SIGTERM, SIGTERM when the runner dies.

    An ignored signal stays ignored across exec: a runner started in the background by a
    non-interactive shell (``cmd &`` in a script) ignores SIGINT, and its nodes would then
    ignore the SIGINT that ``stop`` sends first and be stopped only by SIGTERM 5 s later.
    """
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, signal.SIG_DFL)
    if _LIBC is not None:
        _LIBC.prctl(_PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
    # The parent may have died before prctl took effect.
    if os.getppid() != parent_pid:
        os._exit(1)


@dataclass
class NodeProcess:
    """A started node: its name, command, process and log file."""

    name: str
    command: list[str]
    process: subprocess.Popen[bytes]
    log_path: Path
    restarts: int = 0
    # Steady-clock time at which the ended process is started again (None: not scheduled).
    restart_at_s: float | None = None
    exit_seen: bool = False
    # Why the node may not be restarted, once it may not ("" while it may).
    gave_up: str = ""

    def log_tail(self, max_lines: int) -> str:
        try:
            lines = self.log_path.read_text(errors="replace").splitlines()
        except OSError:
            return ""
        return "\n".join(lines[-max_lines:])


@dataclass
class NodeGroup:
    """The node processes of one mission. Use as a context manager: exit stops them all.

    ``commands`` maps each node's name to its argv (``node_command`` gives what ``ros2 run``
    would execute); they start in that order.
    """

    commands: Mapping[str, Sequence[str]]
    log_dir: Path
    env: Mapping[str, str] = field(default_factory=node_environment)
    stop_timeout_s: float = 5.0
    restart: RestartPolicy = NO_RESTARTS
    processes: list[NodeProcess] = field(default_factory=list)
    events: list[NodeEvent] = field(default_factory=list)

    @classmethod
    def of_launches(cls, launches: Sequence[NodeLaunch], log_dir: Path, prefix: Sequence[str] = (),
                    **kwargs: Any) -> NodeGroup:
        """The group of ``launches``, resolved through the ament index (NodeStartError if missing);
        ``prefix`` goes before each command (``ip netns exec <host>``: the node runs on that host)."""
        return cls({launch.name: [*prefix, *node_command(launch)] for launch in launches}, log_dir, **kwargs)

    def start(self) -> None:
        """Start every node; on failure the ones already started are stopped."""
        self.log_dir.mkdir(parents=True, exist_ok=True)
        name = ""
        try:
            for name, command in self.commands.items():
                log_path = self.log_dir / f"{name}.log"
                process = self._spawn(command, log_path, "wb")
                self.processes.append(NodeProcess(name, list(command), process, log_path))
        except OSError as error:
            self.stop()
            raise NodeStartError(f"could not start {name}: {error}") from error

    def _spawn(self, command: Sequence[str], log_path: Path, mode: str) -> subprocess.Popen[bytes]:
        parent_pid = os.getpid()
        preexec = (lambda: _die_with_parent(parent_pid)) if sys.platform.startswith("linux") else None
        with open(log_path, mode) as log:
            return subprocess.Popen(
                list(command),
                stdin=subprocess.DEVNULL,
                stdout=log,
                stderr=subprocess.STDOUT,
                env=dict(self.env),
                start_new_session=True,
                preexec_fn=preexec,
            )

    def supervise(self, now_s: float | None = None) -> NodeProcess | None:
        """Note nodes that died, restart those due, and return the first node that may not restart.

        Call it often (``spin_until`` does, every spin). A node that ended is recorded
        (``CRASHED``) and, when the policy allows, started again ``restart.delay_s`` later with
        the same command (``RESTARTED``; its log continues in the same file). A node in
        ``restart.fatal``, or one that has used ``restart.max_restarts``, is returned instead
        (``gave_up`` says why); the caller then ends the mission.
        """
        now = time.monotonic() if now_s is None else now_s
        for node in self.processes:
            code = node.process.poll()
            if code is None:
                continue
            if not node.exit_seen:
                node.exit_seen = True
                if node.name in self.restart.fatal:
                    node.gave_up = "not restarted: its state cannot be rebuilt"
                elif node.restarts >= self.restart.max_restarts:
                    node.gave_up = f"restarts used up ({node.restarts} of {self.restart.max_restarts})"
                else:
                    node.restart_at_s = now + self.restart.delay_s
                self.events.append(NodeEvent(CRASHED, node.name, now, int(code), node.restarts,
                                             fatal=bool(node.gave_up)))
            if node.gave_up:
                return node
            if node.restart_at_s is not None and now >= node.restart_at_s:
                self._restart(node, int(code), now)
        return None

    def _restart(self, node: NodeProcess, code: int, now_s: float) -> None:
        node.restarts += 1
        with open(node.log_path, "ab") as log:
            log.write(f"--- sar-uav: exited with code {code}; restart {node.restarts} of "
                      f"{self.restart.max_restarts} ---\n".encode())
        try:
            node.process = self._spawn(node.command, node.log_path, "ab")
        except OSError as error:
            node.gave_up = f"restart failed: {error}"
            return
        node.restart_at_s, node.exit_seen = None, False
        self.events.append(NodeEvent(RESTARTED, node.name, now_s, None, node.restarts))

    def restarts_of(self, name: str) -> int:
        """How many times the node ``name`` has been restarted."""
        return sum(1 for e in self.events if e.kind == RESTARTED and e.node == name)

    def exited(self) -> list[NodeProcess]:
        """Nodes whose process has ended (a node never ends by itself during a mission)."""
        return [p for p in self.processes if p.process.poll() is not None]

    def running(self) -> list[NodeProcess]:
        return [p for p in self.processes if p.process.poll() is None]

    def stop(self) -> dict[str, int]:
        """Stop every node: SIGINT, then SIGTERM, then SIGKILL, each with a deadline.

        Returns each node's exit code (negative: killed by that signal number).
        """
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            alive = self.running()
            if not alive:
                break
            for node in alive:
                _signal_group(node.process, sig)
            _wait_all(alive, self.stop_timeout_s)
        # Reap the group: a node may have started helpers (none do today) that outlive it.
        for node in self.processes:
            _signal_group(node.process, signal.SIGKILL)
        return {p.name: int(p.process.returncode) for p in self.processes if p.process.returncode is not None}

    def __enter__(self) -> NodeGroup:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


def _signal_group(process: subprocess.Popen[bytes], sig: int) -> None:
    with contextlib.suppress(ProcessLookupError, PermissionError):
        # Each node leads its own session, so its process group id is its pid.
        os.killpg(process.pid, sig)


def _wait_all(nodes: Sequence[NodeProcess], timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    for node in nodes:
        remaining = max(0.0, deadline - time.monotonic())
        with contextlib.suppress(subprocess.TimeoutExpired):
            node.process.wait(timeout=remaining)


class StopRequested(KeyboardInterrupt):
    """SIGINT or SIGTERM arrived: unwind so that every ``finally`` stops its nodes."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


class _Deferral:
    """Signals noted while an executor spins (see ``signals_deferred``)."""

    depth = 0
    pending: int | None = None


@contextlib.contextmanager
def signals_deferred() -> Iterator[None]:
    """Inside this block the handler of ``stop_on_signals`` only notes the signal; it is raised
    as ``StopRequested`` when the block ends. For ``executor.spin_once``: an exception raised by
    a Python signal handler while rclpy's C++ code is converting a message comes out as an
    unrelated ``RuntimeError`` (pybind11: "Unable to convert call argument"), not as the stop."""
    _Deferral.depth += 1
    try:
        yield
    finally:
        _Deferral.depth -= 1
    if _Deferral.depth == 0 and _Deferral.pending is not None:
        signum, _Deferral.pending = _Deferral.pending, None
        raise StopRequested(signum)


@contextlib.contextmanager
def stop_on_signals() -> Iterator[None]:
    """Turn SIGINT and SIGTERM into ``StopRequested`` in the main thread, for this block.

    SIGTERM's default action would end the runner at once and orphan the nodes; raising
    instead lets the context managers stop them. The previous handlers come back on exit.
    Within ``signals_deferred`` the signal is raised when that block ends.
    """

    def handler(signum: int, _frame: FrameType | None) -> None:
        if _Deferral.depth:
            _Deferral.pending = signum
            return
        raise StopRequested(signum)

    previous = {sig: signal.signal(sig, handler) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)
