"""Online retraining over real DDS: after a channel change injected mid-run, the adaptive coverage
agent's next flights enter fewer outage steps than a frozen agent's on the same flights.

Two sequences (``sar_tools.online_retraining``), one after the other, each with its own four
nodes in a namespace of its own (as components of one process, ``--one-process``: what is tested
is the learning, and each node process costs about 2 s of CPU to start): the coverage agent with
``online.enabled`` true, then false. Each flies the same goal from take-off ``FLIGHTS`` times,
with uav_sim's ``reset`` between flights. In the first flight, once the arbiter has flown
``CHANGE_AT_STEP`` steps, an interference zone is switched on through uav_sim's parameters,
across the diagonal route to the goal: every free cell within 50 m of (170, 170) m, at every
altitude, loses 40 dB of SNR, which puts it in outage. The route has many equally short
staircase variants, so a coverage agent that has measured the zone can go round it at no extra
cost, while a frozen agent flies the model's route through it every time.

Outage steps are counted from the arbiter's final status (the SNR uav_sim measured at each
step, fading included): the adaptive agent's flights after the change flight must have fewer.
Fading alone makes two frozen sequences differ by a few steps either way, so the noise-free
count of outage cells entered (the radio model after the change) must also be at most
``MARGIN`` of the frozen agent's: two frozen sequences enter the same cells, and fail it
(benchmarks/bench_online_retraining.py ``--control``; docs/nodes.md has the figures).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
import rclpy
from sar_core.radio_map import RadioConfig, compute_radio_map
from sar_core.reachability import reachable_mask
from sar_core.scenario import load_scenario
from sar_core.world import build_world
from sar_sim.uav_sim import ChannelChange
from sar_tools.mission import new_context
from sar_tools.online_retraining import (
    Phase,
    RetrainingPlan,
    SequenceResult,
    changed_snr_map,
    fly_sequence,
    summary_rows,
)

SCENARIO = "900mhz-5pct"
GOAL_NEAR_CELL = (30, 30, 3)
ZONE = ChannelChange(interference_xy_m=(170.0, 170.0), interference_radius_m=50.0, interference_db=40.0)
FLIGHTS = 4
CHANGE_AT_STEP = 5
SPEED_FACTOR = 20.0
# The adaptive agent's outage cells entered after the change flight, at most this share of the frozen's.
MARGIN = 0.8
# The frozen agent's route crosses 13 outage cells of the zone; fewer would mean it did not.
FROZEN_ZONE_CELLS = 10


@pytest.fixture(scope="module")
def scene():  # noqa: ANN201
    scenario = load_scenario(SCENARIO)
    world = build_world(scenario.world)
    radio = scenario.section(RadioConfig, "radio.")
    cells = np.argwhere(reachable_mask(world))
    goal = tuple(int(v) for v in cells[np.argmin(np.abs(cells - np.array(GOAL_NEAR_CELL)).sum(axis=1))])
    snr_after = changed_snr_map(compute_radio_map(world, radio).snr_db, world.grid, ZONE)
    plan = RetrainingPlan(scenario, tuple(float(v) for v in world.grid.cell_center_m(goal)), ZONE,
                          flights_before=0, flights_after=FLIGHTS, change_at_step=CHANGE_AT_STEP,
                          speed_factor=SPEED_FACTOR)
    return plan, snr_after, radio.snr_threshold_db


@pytest.fixture(scope="module")
def runs(scene, tmp_path_factory: pytest.TempPathFactory) -> dict[str, SequenceResult]:  # noqa: ANN001
    plan, snr_after, threshold_db = scene
    context = new_context()
    try:
        results = {
            label: fly_sequence(plan, online, f"/retrain_{label}_{os.getpid()}",
                                Path(tmp_path_factory.mktemp(label)), context, one_process=True)
            for label, online in (("adaptive", True), ("frozen", False))
        }
    finally:
        rclpy.try_shutdown(context=context)
    # Shown with -s, and in the report of a failing assertion below.
    print("\n".join(summary_rows(list(results.values()), snr_after, threshold_db, CHANGE_AT_STEP)))
    return results


def figures(runs: dict[str, SequenceResult], scene) -> str:  # noqa: ANN001
    _, snr_after, threshold_db = scene
    return "\n".join(summary_rows(list(runs.values()), snr_after, threshold_db, CHANGE_AT_STEP))


def test_every_flight_arrives(runs: dict[str, SequenceResult], scene) -> None:  # noqa: ANN001
    for result in runs.values():
        assert [f.outcome for f in result.flights] == ["arrived"] * FLIGHTS, figures(runs, scene)
        assert [f.phase for f in result.flights] == [Phase.CHANGE] + [Phase.AFTER] * (FLIGHTS - 1)


def test_the_frozen_agent_keeps_flying_through_the_zone(runs: dict[str, SequenceResult], scene) -> None:  # noqa: ANN001
    _, snr_after, threshold_db = scene
    entered = [f.model_outage_cells(snr_after, threshold_db) for f in runs["frozen"].flights_of(Phase.AFTER)]
    assert min(entered) >= FROZEN_ZONE_CELLS, figures(runs, scene)


def test_after_the_change_the_adaptive_agent_enters_fewer_outage_steps(
    runs: dict[str, SequenceResult], scene  # noqa: ANN001
) -> None:
    _, snr_after, threshold_db = scene
    adaptive, frozen = (sum(runs[k].outage_steps(Phase.AFTER)) for k in ("adaptive", "frozen"))
    assert adaptive < frozen, figures(runs, scene)
    model = {k: sum(f.model_outage_cells(snr_after, threshold_db) for f in run.flights_of(Phase.AFTER))
             for k, run in runs.items()}
    assert model["adaptive"] <= MARGIN * model["frozen"], figures(runs, scene)


def test_the_policy_version_rises_only_while_the_agent_learns(runs: dict[str, SequenceResult], scene) -> None:  # noqa: ANN001
    adaptive, frozen = runs["adaptive"], runs["frozen"]
    assert adaptive.observations > 0 and frozen.observations == 0
    assert list(adaptive.versions) == sorted(set(adaptive.versions)), "the counter only rises"
    change_flight = adaptive.flights[0]
    assert change_flight.policy_version_end > change_flight.policy_version_start, figures(runs, scene)
    assert adaptive.flights[-1].policy_version_end > change_flight.policy_version_end
    # Frozen: the band table and the goal table, then nothing.
    assert all(f.policy_version_end == f.policy_version_start for f in frozen.flights_of(Phase.AFTER))
    assert len(set(frozen.versions)) <= 2
