"""The mission runner's process management: commands as `ros2 run` builds them, and no process left behind."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from sar_core.errors import ConfigError
from sar_tools.mission_runner import (
    CRASHED,
    MISSION_NODES,
    RESTARTED,
    NodeGroup,
    NodeLaunch,
    NodeStartError,
    RestartPolicy,
    StopRequested,
    find_executable,
    format_parameter,
    node_command,
    node_environment,
    ros_arguments,
    signals_deferred,
    stop_on_signals,
)

PY = sys.executable
# A node stand-in that ignores SIGINT and SIGTERM: only SIGKILL ends it.
STUBBORN = "import signal, time; signal.signal(signal.SIGINT, signal.SIG_IGN); " \
           "signal.signal(signal.SIGTERM, signal.SIG_IGN); print('up', flush=True); time.sleep(60)"
# A node stand-in that ends on SIGINT like rclpy's run_node (exit 0).
POLITE = "import time\ntry:\n    print('up', flush=True); time.sleep(60)\nexcept KeyboardInterrupt:\n    pass"


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # A zombie is dead for our purpose; /proc tells them apart.
    try:
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except OSError:
        return False


def wait_until(predicate, timeout_s: float = 5.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.02)
    return predicate()


def wait_for_line(path: Path, text: str, timeout_s: float = 5.0) -> None:
    assert wait_until(lambda: path.exists() and text in path.read_text(), timeout_s), path.read_text()


@pytest.mark.parametrize(
    ("value", "text"),
    [(True, "true"), (False, "false"), (3, "3"), (2.5, "2.5"), ("safe", "safe"), ([1.0, 2], "[1.0, 2]")],
)
def test_format_parameter_is_the_yaml_that_ros_args_expects(value: object, text: str) -> None:
    assert format_parameter(value) == text


def test_ros_arguments_params_file_namespace_and_overrides() -> None:
    args = ros_arguments(Path("/x/s.yaml"), "/uav2", {"use_sim_time": True, "sim.speed_factor": 20.0})
    assert args == ("--params-file", "/x/s.yaml", "-r", "__ns:=/uav2",
                    "-p", "use_sim_time:=true", "-p", "sim.speed_factor:=20.0")
    assert ros_arguments(None) == ()


@pytest.mark.parametrize("namespace", ["uav2", "/uav2/", "/u v"])
def test_ros_arguments_refuses_a_bad_namespace(namespace: str) -> None:
    with pytest.raises(ConfigError, match="namespace"):
        ros_arguments(None, namespace)


def test_node_command_is_the_installed_executable_as_ros2_run_finds_it() -> None:
    for package, executable in MISSION_NODES:
        path = find_executable(package, executable)
        assert path.parts[-3:] == ("lib", package, executable)
        assert os.access(path, os.X_OK)
    command = node_command(NodeLaunch("sar_arbiter", "arbiter", ("-p", "arbiter.mode:=paper")))
    assert command[1:] == ["--ros-args", "-p", "arbiter.mode:=paper"]


def test_find_executable_names_what_is_missing() -> None:
    with pytest.raises(NodeStartError, match="not found in the ament index"):
        find_executable("no_such_package", "x")
    with pytest.raises(NodeStartError, match="missing or not executable"):
        find_executable("sar_arbiter", "no_such_executable")


def test_node_environment_keeps_dds_on_loopback() -> None:
    env = node_environment({"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET", "X": "1"})
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST" and env["X"] == "1"


def test_node_environment_overrides_come_last() -> None:
    env = node_environment({"X": "1"}, overrides={"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"})
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SUBNET" and env["X"] == "1"


def test_of_launches_puts_the_prefix_before_each_command(tmp_path: Path) -> None:
    launch = NodeLaunch("sar_arbiter", "arbiter", ("-r", "__ns:=/uav2"))
    group = NodeGroup.of_launches([launch], tmp_path, prefix=("ip", "netns", "exec", "h"))
    assert group.commands == {"arbiter": ["ip", "netns", "exec", "h", *node_command(launch)]}


def test_stop_interrupts_polite_nodes_with_sigint(tmp_path: Path) -> None:
    group = NodeGroup({"a": [PY, "-c", POLITE], "b": [PY, "-c", POLITE]}, tmp_path, stop_timeout_s=5.0)
    with group:
        for name in ("a", "b"):
            wait_for_line(tmp_path / f"{name}.log", "up")
        pids = [p.process.pid for p in group.processes]
        assert group.exited() == []
    assert {p.name: p.process.returncode for p in group.processes} == {"a": 0, "b": 0}
    assert not any(alive(pid) for pid in pids)


def test_nodes_get_default_signals_when_the_runner_ignores_sigint(tmp_path: Path) -> None:
    # As when the runner is started with `cmd &` by a non-interactive shell: SIG_IGN is inherited
    # across exec, so without the reset the polite nodes ignore the first SIGINT of stop().
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        group = NodeGroup({"a": [PY, "-c", POLITE]}, tmp_path, stop_timeout_s=5.0)
        with group:
            wait_for_line(tmp_path / "a.log", "up")
    finally:
        signal.signal(signal.SIGINT, previous)
    assert group.processes[0].process.returncode == 0


def test_stop_escalates_to_sigkill_for_a_node_that_ignores_signals(tmp_path: Path) -> None:
    group = NodeGroup({"stubborn": [PY, "-c", STUBBORN]}, tmp_path, stop_timeout_s=0.3)
    group.start()
    wait_for_line(tmp_path / "stubborn.log", "up")
    codes = group.stop()
    assert codes == {"stubborn": -signal.SIGKILL}


def test_stop_also_ends_a_nodes_own_children(tmp_path: Path) -> None:
    # The node starts a helper in its process group, then ignores every signal but SIGKILL.
    script = textwrap.dedent(f"""
        import signal, subprocess, time
        child = subprocess.Popen(["sleep", "60"])
        print("child", child.pid, flush=True)
        {STUBBORN}
    """)
    group = NodeGroup({"parent": [PY, "-c", script]}, tmp_path, stop_timeout_s=0.3)
    group.start()
    wait_for_line(tmp_path / "parent.log", "up")
    child_pid = int((tmp_path / "parent.log").read_text().split()[1])
    assert alive(child_pid)
    group.stop()
    assert wait_until(lambda: not alive(child_pid))


def test_exited_reports_a_node_that_died(tmp_path: Path) -> None:
    group = NodeGroup({"ok": [PY, "-c", POLITE], "dies": [PY, "-c", "raise SystemExit(3)"]}, tmp_path)
    with group:
        assert wait_until(lambda: group.exited() != [])
        assert [(p.name, p.process.returncode) for p in group.exited()] == [("dies", 3)]
        assert [p.name for p in group.running()] == ["ok"]


def supervise_until(group: NodeGroup, predicate, timeout_s: float = 10.0):  # noqa: ANN001, ANN201
    """Supervise ``group`` until ``predicate()``; the fatal node if one came first."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        fatal = group.supervise()
        if fatal is not None or predicate():
            return fatal
        time.sleep(0.02)
    raise AssertionError("supervise_until timed out")


def test_a_node_that_dies_is_restarted_after_the_delay_with_the_same_command(tmp_path: Path) -> None:
    policy = RestartPolicy(max_restarts=2, delay_s=0.3)
    group = NodeGroup({"ok": [PY, "-c", POLITE]}, tmp_path, restart=policy)
    with group:
        wait_for_line(tmp_path / "ok.log", "up")
        first = group.processes[0].process
        os.killpg(first.pid, signal.SIGKILL)
        first.wait()
        assert supervise_until(group, lambda: group.restarts_of("ok") == 1) is None
        crash, restart = group.events
        assert (crash.kind, crash.node, crash.exit_code) == (CRASHED, "ok", -signal.SIGKILL)
        assert not crash.fatal
        assert (restart.kind, restart.node, restart.restarts) == (RESTARTED, "ok", 1)
        assert restart.time_s - crash.time_s >= 0.3
        assert group.processes[0].process.pid != first.pid and group.running() == group.processes
        assert wait_until(lambda: (tmp_path / "ok.log").read_text().count("up") == 2)
        assert "exited with code -9; restart 1 of 2" in (tmp_path / "ok.log").read_text()


def test_a_node_that_keeps_dying_is_given_up_after_its_restarts(tmp_path: Path) -> None:
    group = NodeGroup({"ok": [PY, "-c", POLITE], "dies": [PY, "-c", "raise SystemExit(3)"]}, tmp_path,
                      restart=RestartPolicy(max_restarts=2, delay_s=0.05))
    with group:
        fatal = supervise_until(group, lambda: False)
        assert fatal is not None and fatal.name == "dies" and fatal.gave_up == "restarts used up (2 of 2)"
        kinds = [(e.kind, e.restarts, e.fatal) for e in group.events]
        assert kinds == [(CRASHED, 0, False), (RESTARTED, 1, False), (CRASHED, 1, False),
                         (RESTARTED, 2, False), (CRASHED, 2, True)]
        assert all(e.exit_code == 3 for e in group.events if e.kind == CRASHED)
        assert [p.name for p in group.running()] == ["ok"]


def test_a_fatal_node_is_never_restarted(tmp_path: Path) -> None:
    policy = RestartPolicy(max_restarts=5, delay_s=0.0, fatal=frozenset({"dies"}))
    group = NodeGroup({"dies": [PY, "-c", "raise SystemExit(4)"]}, tmp_path, restart=policy)
    with group:
        fatal = supervise_until(group, lambda: False)
        assert fatal is not None and fatal.gave_up.startswith("not restarted")
        assert [(e.kind, e.fatal) for e in group.events] == [(CRASHED, True)]


def test_without_a_restart_policy_the_first_exit_is_fatal(tmp_path: Path) -> None:
    group = NodeGroup({"dies": [PY, "-c", "raise SystemExit(3)"]}, tmp_path)
    with group:
        fatal = supervise_until(group, lambda: False)
        assert fatal is not None and fatal.gave_up == "restarts used up (0 of 0)"


@pytest.mark.parametrize(("field", "kwargs"), [("max_restarts", {"max_restarts": -1}),
                                               ("max_restarts", {"max_restarts": 1.5}),
                                               ("delay_s", {"delay_s": float("nan")}),
                                               ("delay_s", {"delay_s": -1.0})])
def test_restart_policy_refuses_bad_values(field: str, kwargs: dict) -> None:
    with pytest.raises(ConfigError, match=f"^{field}: "):
        RestartPolicy(**kwargs)


def test_a_command_that_cannot_start_stops_the_ones_already_started(tmp_path: Path) -> None:
    group = NodeGroup({"ok": [PY, "-c", POLITE], "bad": [str(tmp_path / "missing")]}, tmp_path)
    with pytest.raises(NodeStartError, match="could not start bad"):
        group.start()
    assert [p.name for p in group.processes] == ["ok"]
    assert group.processes[0].process.returncode is not None


def test_nodes_die_with_the_runner_even_when_it_is_killed(tmp_path: Path) -> None:
    # A runner that starts a stubborn-free node and is then SIGKILLed: PR_SET_PDEATHSIG must
    # deliver SIGTERM to the node, which has no handler for it and ends.
    runner = textwrap.dedent(f"""
        import sys, time
        from pathlib import Path
        from sar_tools.mission_runner import NodeGroup
        group = NodeGroup({{"node": [{PY!r}, "-c", "import time; print('up', flush=True); time.sleep(60)"]}},
                          Path({str(tmp_path)!r}))
        group.start()
        print(group.processes[0].process.pid, flush=True)
        time.sleep(60)
    """)
    proc = subprocess.Popen([PY, "-c", runner], stdout=subprocess.PIPE, text=True)
    node_pid = int(proc.stdout.readline())
    wait_for_line(tmp_path / "node.log", "up")
    proc.kill()
    proc.wait()
    assert wait_until(lambda: not alive(node_pid)), "the node outlived its killed runner"


def test_stop_on_signals_turns_sigterm_into_stop_requested_and_restores_handlers() -> None:
    before = signal.getsignal(signal.SIGTERM)
    with pytest.raises(StopRequested, match="SIGTERM"):
        with stop_on_signals():
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(1.0)
    assert signal.getsignal(signal.SIGTERM) is before
    assert issubclass(StopRequested, KeyboardInterrupt)


def test_a_signal_while_deferred_is_raised_when_the_block_ends_not_inside_it() -> None:
    reached_end_of_block = False
    with stop_on_signals(), pytest.raises(StopRequested) as stop, signals_deferred():
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(0.05)   # the handler runs here, between bytecodes: it must not raise
        reached_end_of_block = True
    assert reached_end_of_block and stop.value.signum == signal.SIGTERM
    with stop_on_signals(), signals_deferred():
        pass   # nothing pending is left over from the first block
