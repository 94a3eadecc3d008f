"""The launch file wires the same four nodes as the mission runner (launch is not installable here,
so the file is read, not run; docs/nodes.md shows the real-install command)."""

from __future__ import annotations

import ast
from pathlib import Path

from sar_tools.mission_runner import MISSION_NODES

LAUNCH_FILE = Path(__file__).resolve().parents[2] / "src" / "sar_tools" / "launch" / "mission.launch.py"


def test_launch_file_starts_the_mission_nodes_in_the_runners_order() -> None:
    tree = ast.parse(LAUNCH_FILE.read_text())
    nodes = next(
        node.value for node in tree.body
        if isinstance(node, ast.Assign) and any(getattr(t, "id", "") == "NODES" for t in node.targets)
    )
    assert tuple(tuple(elt.value for elt in pair.elts) for pair in nodes.elts) == MISSION_NODES


def test_launch_file_declares_the_runners_options_and_a_generate_function() -> None:
    tree = ast.parse(LAUNCH_FILE.read_text())
    declared = {
        call.args[0].value for call in ast.walk(tree)
        if isinstance(call, ast.Call) and getattr(call.func, "id", "") == "DeclareLaunchArgument"
    }
    assert declared == {"scenario", "namespace", "speed_factor", "publish_clock", "arbiter_mode"}
    functions = {f.name for f in tree.body if isinstance(f, ast.FunctionDef)}
    assert "generate_launch_description" in functions
