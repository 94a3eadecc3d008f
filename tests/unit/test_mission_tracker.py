"""The arbiter's pure flight logic: tracker, moves-to-goal, guard, tie-breaks, goal validation, pairing."""

from __future__ import annotations

import math

import numpy as np
import pytest
from sar_arbiter.decision import ArbiterConfig, Source
from sar_arbiter.flight_arbiter import FlightArbiter, prefer_proposed
from sar_arbiter.mission_tracker import MissionConfig, MissionTracker, Outcome
from sar_arbiter.steps_to_goal import moves_to_goal
from sar_core.actions import Action
from sar_core.errors import ConfigError
from sar_core.goal_validation import goal_cell
from sar_core.grid import Grid
from sar_core.reachability import reachable_mask
from sar_core.reference_paths import shortest_path
from sar_core.world import World, WorldConfig, build_world
from sar_coverage.stamp_pairing import StampPairer

THRESHOLD_DB = 10.0


def small_world(walls: list[tuple[int, int, int]] = ()) -> World:
    """6 x 4 x 2 cells of 10 m, flat, take-off at (0, 0, 0); ``walls`` are solid cells."""
    config = WorldConfig(size_x_m=60.0, size_y_m=40.0, max_altitude_m=20.0, cell_size_m=10.0,
                         takeoff_xy_m=[5.0, 5.0], bs_xy_m=[55.0, 35.0], obstacle_density=0.0,
                         terrain_relief_m=0.0)
    occupied = np.zeros((6, 4, 2), dtype=bool)
    for cell in walls:
        occupied[cell] = True
    return World(config=config, grid=Grid(config.grid_config), ground_height_m=np.zeros((6, 4)),
                 occupied=occupied, takeoff_cell=(0, 0, 0), bs_position_m=np.array([55.0, 35.0, 60.0]))


def tracker(world: World, **config: object) -> MissionTracker:
    return MissionTracker(world, MissionConfig(**config), THRESHOLD_DB)


# --- MissionTracker ------------------------------------------------------------------------

def test_a_flight_to_arrival_counts_steps_outage_and_time() -> None:
    t = tracker(small_world())
    assert t.outcome is Outcome.IDLE
    t.start((2, 0, 0))
    assert t.record_link(1_000_000_000, 12.0) is False        # sample before its step: kept
    t.record_decision(1_000_000_000, (0, 0, 0), Action.PLUS_X, "agree")
    assert t.observe((1, 0, 0), 1_500_000_000) is Outcome.FLYING
    t.record_decision(2_000_000_000, (1, 0, 0), Action.PLUS_X, "coverage")
    assert t.record_link(2_000_000_000, 4.0) is True           # sample after its step
    assert t.observe((2, 0, 0), 3_000_000_000) is Outcome.ARRIVED
    t.record_link(3_000_000_000, 11.0)
    assert t.flown_cells == [(0, 0, 0), (1, 0, 0), (2, 0, 0)]
    assert [s.snr_db for s in t.steps] == [12.0, 4.0, 11.0]
    assert (t.moves, t.outage_steps, t.measured_steps) == (2, 1, 3)
    assert t.flight_time_s == 2.0
    summary = t.summary()
    assert summary["state"] == "arrived" and summary["arrived"] is True and summary["crashed"] is False
    assert summary["goal"] == [2, 0, 0] and summary["steps"] == 2 and summary["outage_steps"] == 1


def test_entering_an_occupied_cell_is_a_crash_and_a_new_goal_starts_afresh() -> None:
    t = tracker(small_world([(1, 0, 0)]))
    t.start((3, 0, 0))
    assert t.observe((1, 0, 0), 5) is Outcome.CRASHED
    assert t.end_reason == "entered an occupied cell" and t.flown_cells == [(1, 0, 0)]
    t.start((3, 0, 0))
    assert t.outcome is Outcome.FLYING and t.flown_cells == [] and t.end_reason == ""


def test_the_step_cap_times_out_and_no_decision_follows() -> None:
    t = tracker(small_world(), max_steps=2)
    t.start((5, 3, 1))
    t.record_decision(1, (0, 0, 0), Action.PLUS_X, "agree")
    assert t.record_decision(2, (1, 0, 0), Action.MINUS_X, "agree") is Outcome.TIMED_OUT
    with pytest.raises(ConfigError, match="outcome"):
        t.record_decision(3, (0, 0, 0), Action.PLUS_X, "agree")
    assert t.observe((5, 3, 1), 4) is Outcome.TIMED_OUT       # final: arrival no longer counts


def test_missing_samples_are_not_outage_and_stale_ones_are_forgotten() -> None:
    t = tracker(small_world(), pairing_window=2)
    t.start((5, 3, 1))
    for stamp in (1, 2, 3):
        t.record_link(stamp, -5.0)
    t.record_decision(1, (0, 0, 0), Action.PLUS_X, "agree")    # stamp 1 dropped from the window
    t.record_decision(3, (1, 0, 0), Action.PLUS_X, "agree")
    assert math.isnan(t.steps[0].snr_db) and t.steps[1].snr_db == -5.0
    assert (t.outage_steps, t.measured_steps) == (1, 1)


def test_revisits_mark_moves_back_into_recent_cells() -> None:
    t = tracker(small_world(), revisit_window_steps=2)
    t.start((5, 3, 1))
    for stamp, cell in enumerate([(0, 0, 0), (1, 0, 0), (2, 0, 0)]):
        t.record_decision(stamp, cell, Action.PLUS_X, "agree")
    # (0, 0, 0) left the window of 2; (1, 0, 0) and (2, 0, 0) are in it.
    mask = t.revisits(np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0]]))
    assert mask.tolist() == [False, True, True, False]


@pytest.mark.parametrize(("name", "value"), [("max_steps", 0), ("reach_tolerance_m", 0.0),
                                             ("pairing_window", 1.5), ("revisit_window_steps", -1)])
def test_mission_config_refuses_bad_values(name: str, value: object) -> None:
    with pytest.raises(ConfigError, match=f"mission.{name}"):
        MissionConfig(**{name: value})


# --- moves to goal --------------------------------------------------------------------------

def test_moves_to_goal_is_the_bfs_distance_around_walls() -> None:
    world = small_world([(1, 0, 0), (1, 1, 0), (1, 2, 0), (1, 0, 1), (1, 1, 1), (1, 2, 1)])
    moves = moves_to_goal(world.occupied, (2, 0, 0)).reshape(world.shape)
    # From take-off: up to y = 3, across x = 1, down again: 3 + 2 + 3 = 8 moves, as A* says.
    assert moves[0, 0, 0] == 8 == len(shortest_path(world.occupied, (0, 0, 0), (2, 0, 0))) - 1
    assert moves[2, 0, 0] == 0 and moves[1, 0, 0] == np.inf


def test_moves_to_goal_is_inf_where_the_goal_is_cut_off_and_refuses_a_solid_goal() -> None:
    world = small_world([(1, y, z) for y in range(4) for z in range(2)])
    assert moves_to_goal(world.occupied, (3, 0, 0)).reshape(world.shape)[0, 0, 0] == np.inf
    with pytest.raises(ConfigError, match="goal_cell"):
        moves_to_goal(world.occupied, (1, 0, 0))
    with pytest.raises(ConfigError, match="goal_cell"):
        moves_to_goal(world.occupied, (6, 0, 0))


def test_moves_to_goal_matches_a_star_on_a_scenario_world() -> None:
    world = build_world(WorldConfig(seed=4, obstacle_density=0.3))
    reachable = np.argwhere(reachable_mask(world))
    goal = tuple(reachable[-1])
    moves = moves_to_goal(world.occupied, goal).reshape(world.shape)
    for start in reachable[:: max(1, len(reachable) // 5)][:5]:
        assert moves[tuple(start)] == len(shortest_path(world.occupied, tuple(start), goal)) - 1


# --- FlightArbiter -----------------------------------------------------------------------

def flight_arbiter(world: World, mode: str = "safe") -> FlightArbiter:
    fa = FlightArbiter(world, 6, ArbiterConfig(mode=mode), MissionConfig(), THRESHOLD_DB)
    fa.start((5, 0, 0))
    return fa


def test_paper_mode_choice_into_an_obstacle_is_replaced_by_the_best_allowed_strategic_move() -> None:
    world = small_world([(0, 1, 0)])
    fa = flight_arbiter(world, "paper")
    strategic = [1.0, 0.0, 0.5, 0.0, 0.2, 0.0]     # A1 = +x
    coverage = [0.0, 0.0, 9.0, 0.0, 0.0, 0.0]      # A2 = +y, into the wall
    # Paper rule: Q_strategic(S, A2) = 0.5 > Q_coverage(S, A1) = 0 -> +y; the guard refuses it.
    move = fa.choose((0, 0, 0), strategic, coverage)
    assert move.decision.action == Action.PLUS_X and move.next_cell == (1, 0, 0)
    assert move.decision.source is Source.STRATEGIC and move.decision.reason.startswith("guard: +y")


def test_with_every_move_blocked_the_flight_ends_stuck() -> None:
    world = small_world([(1, 0, 0), (0, 1, 0), (0, 0, 1)])
    fa = flight_arbiter(world, "paper")
    move = fa.choose((0, 0, 0), [1.0] * 6, [1.0] * 6)
    assert move.next_cell is None and move.decision.source is Source.HOLD
    assert fa.record(1, (0, 0, 0), move) is Outcome.STUCK


def test_safe_mode_gets_exact_detour_costs_and_books_them() -> None:
    fa = flight_arbiter(small_world())
    next_cells, blocked = fa.blocked((1, 1, 0))
    assert blocked.tolist() == [False, False, False, False, False, True]   # -z is below the grid
    distance = fa.distance_to_go(next_cells, blocked)
    assert distance.tolist() == [4.0, 6.0, 6.0, 4.0, 6.0, np.inf]
    # Coverage prefers +y (2 moves longer) strongly enough: a detour of 2 steps.
    move = fa.choose((1, 1, 0), [1.0, 0.0, 0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 5.0, 0.0, 0.0, 0.0])
    assert move.decision.source is Source.COVERAGE and move.decision.extra_steps == 2
    fa.record(1, (1, 1, 0), move)
    assert fa.extra_steps_used == 2 and fa.previous_action == Action.PLUS_Y


def test_ties_go_to_the_action_the_agent_proposed() -> None:
    assert np.argmax(prefer_proposed([1.0, 3.0, 3.0], 2)) == 2
    assert prefer_proposed([1.0, 3.0, 3.0], 0).tolist() == [1.0, 3.0, 3.0]   # not a maximum: unchanged
    fa = flight_arbiter(small_world())
    tied = [1.0, 0.0, 1.0, 0.0, 0.0, 0.0]                                    # +x and +y tie
    assert fa.choose((0, 0, 0), tied, None).decision.action == Action.PLUS_X  # decide's own tie-break
    assert fa.choose((0, 0, 0), tied, None, strategic_action=Action.PLUS_Y).decision.action == Action.PLUS_Y


# --- goal validation ------------------------------------------------------------------------

def test_goal_cell_accepts_a_free_reachable_cell() -> None:
    world = small_world()
    assert goal_cell(world, reachable_mask(world), [55.0, 35.0, 15.0]) == (5, 3, 1)


@pytest.mark.parametrize(
    ("position", "why"),
    [
        ([float("nan"), 5.0, 5.0], "finite"),
        ([5.0, 5.0, float("inf")], "finite"),
        ([60.0, 5.0, 5.0], "inside the region"),
        ([-0.1, 5.0, 5.0], "inside the region"),
        ([25.0, 5.0, 5.0], "inside terrain or an obstacle"),
        ([55.0, 35.0, 5.0], "reachable from take-off"),
    ],
)
def test_goal_cell_refuses_with_the_reason(position: list[float], why: str) -> None:
    # (2, 0, 0) is solid; (5, 3, 0) is free but walled in by (4, 3, 0), (5, 2, 0) and (5, 3, 1).
    world = small_world([(2, 0, 0), (4, 3, 0), (5, 2, 0), (5, 3, 1)])
    with pytest.raises(ConfigError, match="goal.position") as error:
        goal_cell(world, reachable_mask(world), position)
    assert why in str(error.value)


# --- stamp pairing --------------------------------------------------------------------------

def test_pairer_matches_in_either_order_and_keeps_a_bounded_window() -> None:
    pairer: StampPairer[str, float] = StampPairer(2)
    assert pairer.add_a(1, "pose1") is None
    assert pairer.add_b(1, 3.5) == ("pose1", 3.5)
    assert pairer.add_b(2, 4.0) is None
    assert pairer.add_a(2, "pose2") == ("pose2", 4.0)
    for stamp in (3, 4, 5):
        pairer.add_a(stamp, f"pose{stamp}")
    assert pairer.unpaired == (2, 0)
    assert pairer.add_b(3, 1.0) is None            # pose 3 fell out of the window
    assert pairer.add_b(5, 1.0) == ("pose5", 1.0)
    assert pairer.add_a(5, "pose5") is None and pairer.add_b(5, 1.0) is None   # a stamp pairs once
    assert pairer.unpaired == (1, 1)


@pytest.mark.parametrize("window", [0, -1, 1.5, True])
def test_pairer_refuses_a_bad_window(window: object) -> None:
    with pytest.raises(ConfigError, match="window"):
        StampPairer(window)  # type: ignore[arg-type]


def test_the_vehicles_failsafe_interrupts_a_flight_once_and_only_a_flight_under_way() -> None:
    tracker = MissionTracker(small_world(), MissionConfig(), snr_threshold_db=10.0)
    assert tracker.interrupt("failsafe rtl") is False          # no flight yet
    tracker.start((3, 0, 0))
    assert tracker.interrupt("failsafe rtl") is True
    assert tracker.outcome is Outcome.FAILSAFE and tracker.outcome.final
    assert tracker.summary()["end_reason"] == "failsafe rtl"
    assert tracker.interrupt("again") is False and tracker.end_reason == "failsafe rtl"
