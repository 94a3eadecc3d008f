"""mavlink_mission.launch.py wires the nodes as ``sar-uav mission --mavlink`` does (launch is not
installable here, so the file is read, not run)."""

from __future__ import annotations

import ast
from pathlib import Path

from sar_core.scenario import load_scenario
from sar_tools.mission import MissionSpec
from sar_tools.mission_mavlink import mavlink_spec

LAUNCH_FILE = Path(__file__).resolve().parents[2] / "src/sar_tools/launch/mavlink_mission.launch.py"
TREE = ast.parse(LAUNCH_FILE.read_text())


def test_the_launch_file_starts_the_nodes_of_a_mavlink_mission_in_order() -> None:
    nodes = next(
        node.value for node in TREE.body
        if isinstance(node, ast.Assign) and any(getattr(t, "id", "") == "NODES" for t in node.targets)
    )
    spec = mavlink_spec(MissionSpec(load_scenario("900mhz-5pct"), (0.0, 0.0, 0.0)), "udpin:127.0.0.1:14550")
    assert tuple(tuple(elt.value for elt in pair.elts) for pair in nodes.elts) == spec.nodes


def test_the_launch_file_declares_its_options_and_runs_in_wall_time() -> None:
    declared = {
        call.args[0].value for call in ast.walk(TREE)
        if isinstance(call, ast.Call) and getattr(call.func, "id", "") == "DeclareLaunchArgument"
    }
    assert declared == {"scenario", "namespace", "connection", "baud", "arbiter_mode"}
    use_sim_time = [
        value.value for node in ast.walk(TREE) if isinstance(node, ast.Dict)
        for key, value in zip(node.keys, node.values, strict=True)
        if isinstance(key, ast.Constant) and key.value == "use_sim_time"
    ]
    assert use_sim_time == [False]
    assert "generate_launch_description" in {f.name for f in TREE.body if isinstance(f, ast.FunctionDef)}
