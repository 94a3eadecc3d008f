"""``sar-uav mission --scenario wide-5km`` end to end over real DDS: the 25 km^2 region, a short flight.

Issue 11 asks that the wide scenario fly end to end over DDS in CI, a shorter goal being fine:
the four node processes build (the first one) or map (the others) the 500 x 500 x 10 world,
its radio map and transition table from this run's cache (tests/conftest.py: cold, as on a
fresh machine), the strategic agent trains its corridor tables, the coverage agent starts its
goal table, and the arbiter flies the UAV to a goal some 60 moves from take-off, hearing the
vehicle all along (no silence of its own making in the report).

The mission runs as a user runs it, with ``--no-ground-link`` as the README's wide-5km command:
the take-off corner is 3.5 km from the region's one mast, outside its coverage, so through
ground_link the operator would hear nothing of this flight (docs/ground-link.md).

Nothing here is timed: start-up and first-setpoint figures belong to benchmarks/bench_scale.py.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
from sar_core.actions import action_deltas
from sar_core.reachability import reachable_mask
from sar_core.reference_paths import shortest_path
from sar_core.scenario import load_scenario
from sar_core.world import build_world

SCENARIO = "wide-5km"
SPEED_FACTOR = 20.0
# Generous: a cold start builds the 25 km^2 radio map (seconds) before any node is ready.
READY_TIMEOUT_S = 180.0
MISSION_TIMEOUT_S = 180.0
# The goal: the reachable cell nearest to 300 m east and north of the take-off corner, at 40 m.
GOAL_NEAR_CELL = (35, 35, 4)


def test_the_wide_scenario_flies_to_a_goal_over_dds(tmp_path: Path) -> None:
    world = build_world(load_scenario(SCENARIO).world)
    assert world.grid.shape == (500, 500, 10)
    cells = np.argwhere(reachable_mask(world))
    goal = tuple(int(v) for v in cells[np.argmin(np.abs(cells - np.array(GOAL_NEAR_CELL)).sum(axis=1))])
    optimum = len(shortest_path(world.occupied, world.takeoff_cell, goal)) - 1
    goal_m = [str(float(v)) for v in world.grid.cell_center_m(goal)]

    report_path = tmp_path / "r.json"
    namespace = f"/wide_{os.getpid()}"
    result = subprocess.run(
        [sys.executable, "-m", "sar_tools.cli", "mission", "--scenario", SCENARIO, "--goal", *goal_m,
         "--namespace", namespace, "--no-ground-link", "--speed-factor", str(SPEED_FACTOR),
         "--json", str(report_path), "--log-dir", str(tmp_path / "logs"),
         "--ready-timeout-s", str(READY_TIMEOUT_S), "--timeout-s", str(MISSION_TIMEOUT_S)],
        capture_output=True, text=True, timeout=READY_TIMEOUT_S + MISSION_TIMEOUT_S + 60,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    report = json.loads(report_path.read_text())
    assert report["outcome"] == "arrived" and report["arrived"] is True and report["crashes"] == 0
    assert report["goal_cell"] == list(goal) and report["start_cell"] == list(world.takeoff_cell)
    assert report["optimal_path_length_m"] == optimum * 10.0 and report["steps"] >= optimum

    # The flown path, checked against the world the test built itself: every cell free and inside
    # the grid, every step one move of the agents' six, from take-off to the goal.
    flown = np.array([step["cell"] for step in report["flown"]])
    assert flown[0].tolist() == list(world.takeoff_cell) and flown[-1].tolist() == list(goal)
    assert np.all((flown >= 0) & (flown < np.array(world.grid.shape)))
    assert not world.occupied[tuple(flown.T)].any()
    moves = {tuple(d) for d in action_deltas(6).tolist()}
    assert all(tuple(step) in moves for step in np.diff(flown, axis=0).tolist())
    assert report["band_violations"] == 0
    # The arbiter heard the vehicle all along: neither its own start (the 25 km^2 markers and
    # fields take seconds, before it can hear) nor the goal's distance fields (built on its
    # worker thread) count as the vehicle's silence; both did before.
    assert not [d for d in report["degraded"] if "vehicle silent" in d["reason"]], report["degraded"]
    assert "arrived        yes" in result.stdout
