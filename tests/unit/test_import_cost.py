"""What a process start imports: heavy libraries only where they are used (issue 10, CI time).

Every ``sar-uav`` invocation builds the whole parser, and every node process imports its node
module: matplotlib (about 1 CPU-s), rosbags and foxglove (half a CPU-second) and numba (about
0.5 CPU-s) are loaded only by the commands and calls that use them. Each check runs a fresh
interpreter, so modules imported by this test session do not count.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from sar_tools import cli


def imported_roots(code: str) -> set[str]:
    """The top-level packages in ``sys.modules`` after ``code`` runs in a new interpreter."""
    script = f"{code}\nimport json, sys\nprint(json.dumps(sorted({{m.split('.')[0] for m in sys.modules}})))"
    run = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stderr
    return set(json.loads(run.stdout.splitlines()[-1]))


def test_the_command_line_parser_loads_no_plotting_bag_or_live_view_library() -> None:
    roots = imported_roots("from sar_tools import cli\ncli.build_parser()")
    assert "sar_tools" in roots  # the check ran where the workspace is importable
    assert roots.isdisjoint({"matplotlib", "rosbags", "foxglove"}), sorted(
        roots & {"matplotlib", "rosbags", "foxglove"})


def test_the_simulator_node_module_loads_no_numba() -> None:
    roots = imported_roots("import sar_sim.uav_sim_node")
    assert "sar_sim" in roots and "rclpy" in roots
    assert "numba" not in roots


def test_replay_still_loads_the_bag_library_when_it_runs(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # rosbags is imported inside `sar-uav replay`'s run: a directory without a bag is still a user error.
    assert cli.main(["replay", str(tmp_path)]) == 2
    assert "metadata.yaml" in capsys.readouterr().err
