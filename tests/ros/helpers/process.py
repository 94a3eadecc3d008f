"""Start a node from the colcon install the way ``ros2 run`` would, in its own process group.

``ros2 run <pkg> <exe>`` resolves ``<prefix of pkg>/lib/<pkg>/<exe>`` through the ament index;
``executable_path`` does the same, so a test exercises exactly what a user runs.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ament_index_python.packages import get_package_prefix

REPO = Path(__file__).resolve().parents[3]
STOP_GRACE_S = 5.0
"""Time a node gets to exit after SIGINT before it is killed."""


def executable_path(package: str, executable: str) -> Path:
    """``<prefix>/lib/<package>/<executable>``, as ``ros2 run`` finds it."""
    return Path(get_package_prefix(package)) / "lib" / package / executable


def ros_value(value: Any) -> str:
    """A Python value as the YAML text of ``-p name:=value`` (JSON is valid YAML)."""
    return json.dumps(value)


@dataclass
class NodeProcess:
    """A running node; its stdout and stderr go to ``log_path``."""

    command: list[str]
    process: subprocess.Popen
    log_path: Path
    _log: Any = field(repr=False, default=None)

    def output(self) -> str:
        """Everything the node has written so far."""
        return self.log_path.read_text(errors="replace")

    def returncode(self) -> int | None:
        return self.process.poll()

    def wait_exit(self, timeout_s: float) -> int:
        """Wait for the node to exit by itself; raise with its log if it does not."""
        try:
            return self.process.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired as err:
            raise AssertionError(
                f"{self.command[0]} still running after {timeout_s} s:\n{self.output()}"
            ) from err

    def stop(self) -> int:
        """SIGINT to the node's process group (like Ctrl-C), then SIGKILL after a grace period."""
        if self.process.poll() is None:
            try:
                os.killpg(self.process.pid, signal.SIGINT)
                self.process.wait(timeout=STOP_GRACE_S)
            except subprocess.TimeoutExpired:
                os.killpg(self.process.pid, signal.SIGKILL)
                self.process.wait()
            except ProcessLookupError:
                pass
        if self._log is not None:
            self._log.close()
            self._log = None
        return self.process.returncode


def start_node(
    package: str,
    executable: str,
    log_dir: Path,
    scenario: str | None = None,
    parameters: Mapping[str, Any] | None = None,
    namespace: str | None = None,
    extra_ros_args: Sequence[str] = (),
) -> NodeProcess:
    """Start ``package``/``executable`` with ``--ros-args --params-file config/<scenario>.yaml -p ...``."""
    command = [str(executable_path(package, executable)), "--ros-args"]
    if scenario is not None:
        command += ["--params-file", str(REPO / "config" / f"{scenario}.yaml")]
    for name, value in (parameters or {}).items():
        command += ["-p", f"{name}:={ros_value(value)}"]
    if namespace is not None:
        command += ["-r", f"__ns:={namespace}"]
    command += list(extra_ros_args)
    log_path = log_dir / f"{executable}-{time.monotonic_ns()}.log"
    log = log_path.open("w")
    env = dict(os.environ, PYTHONUNBUFFERED="1", RCUTILS_LOGGING_BUFFERED_STREAM="0")
    process = subprocess.Popen(
        command, stdout=log, stderr=subprocess.STDOUT, env=env, start_new_session=True
    )
    return NodeProcess(command=command, process=process, log_path=log_path, _log=log)
