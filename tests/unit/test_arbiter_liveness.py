"""The arbiter's input deadlines (sar_arbiter.liveness): which input is silent, and what that allows."""

from __future__ import annotations

import math

import pytest
from sar_arbiter.decision import ArbiterConfig
from sar_arbiter.liveness import COVERAGE, STRATEGIC, DecisionMode, InputWatch
from sar_core.errors import ConfigError

PROPOSAL_S, VEHICLE_S = 0.5, 1.0
S = 1_000_000_000   # one second of stamp, ns


def flying_watch(now_s: float = 0.0) -> InputWatch:
    watch = InputWatch(PROPOSAL_S, VEHICLE_S, now_s)
    watch.start_flight()
    return watch


def answered(watch: InputWatch, stamp_ns: int, now_s: float, *agents: str) -> None:
    watch.pose(stamp_ns, now_s)
    for agent in agents:
        watch.proposal(agent, stamp_ns)


def test_both_agents_answering_is_combined() -> None:
    watch = flying_watch()
    for i in range(20):
        answered(watch, i * S, 0.1 * i, STRATEGIC, COVERAGE)
    state = watch.state(2.0)
    assert state.mode is DecisionMode.COMBINED and state.reason == "" and state.silent_agents == ()


def test_a_silent_coverage_agent_gives_strategic_only_after_the_timeout() -> None:
    watch = flying_watch()
    answered(watch, 1 * S, 0.0, STRATEGIC, COVERAGE)
    for i in range(2, 10):                      # poses every 0.1 s; only the strategic agent answers
        answered(watch, i * S, 0.1 * (i - 1), STRATEGIC)
    # The first unanswered pose came at 0.1 s.
    assert watch.state(0.6).mode is DecisionMode.COMBINED
    state = watch.state(0.65)
    assert state.mode is DecisionMode.STRATEGIC_ONLY and state.silent_agents == (COVERAGE,)
    assert state.reason == "strategic-only: coverage agent silent for 0.6 s"
    assert watch.agent_silent(COVERAGE, 0.65) and not watch.agent_silent(STRATEGIC, 0.65)
    # The agent answers again: combined at once.
    answered(watch, 10 * S, 0.7, STRATEGIC, COVERAGE)
    assert watch.state(0.7).mode is DecisionMode.COMBINED


def test_a_coverage_agent_whose_status_says_training_is_not_waited_for() -> None:
    watch = flying_watch()
    answered(watch, 1 * S, 0.0, STRATEGIC, COVERAGE)
    watch.announce(COVERAGE, False)             # its status: training a new goal's table
    answered(watch, 2 * S, 0.1, STRATEGIC)
    state = watch.state(0.1)                    # at once, not after the 0.5 s timeout
    assert state.mode is DecisionMode.STRATEGIC_ONLY and state.silent_agents == (COVERAGE,)
    assert state.reason == "strategic-only: coverage agent training (its status)"
    watch.end_flight()
    assert watch.state(0.2).mode is DecisionMode.COMBINED      # nothing is expected outside a flight
    watch.start_flight()                        # still training at the next goal
    answered(watch, 3 * S, 0.3, STRATEGIC)
    assert watch.state(0.3).mode is DecisionMode.STRATEGIC_ONLY
    answered(watch, 4 * S, 0.4, STRATEGIC, COVERAGE)   # it answers: waited for again
    assert watch.state(0.4).mode is DecisionMode.COMBINED
    watch.announce(COVERAGE, False)
    watch.announce(COVERAGE, True)              # its status: answering
    answered(watch, 5 * S, 0.5, STRATEGIC)
    answered(watch, 6 * S, 0.9, STRATEGIC)
    assert watch.state(0.9).mode is DecisionMode.COMBINED       # the timeout rule again
    answered(watch, 7 * S, 1.01, STRATEGIC)
    assert watch.state(1.01).mode is DecisionMode.STRATEGIC_ONLY
    with pytest.raises(ConfigError, match="agent"):
        watch.announce("planner", False)


def test_a_silent_strategic_agent_makes_the_arbiter_hold() -> None:
    watch = flying_watch()
    for i in range(10):
        answered(watch, i * S, 0.1 * i, COVERAGE)
    state = watch.state(0.51)
    assert state.mode is DecisionMode.HOLDING and state.silent_agents == (STRATEGIC,)
    assert state.reason == "holding: strategic agent silent for 0.5 s"
    for i in range(10, 20):
        answered(watch, i * S, 0.1 * i)         # neither answers
    # Measured up to the newest pose (1.9 s): from 0.0 for the strategic agent, from 1.0 for the other.
    state = watch.state(2.0)
    assert state.mode is DecisionMode.HOLDING and state.silent_agents == (STRATEGIC, COVERAGE)
    assert state.reason == "holding: strategic agent silent for 1.9 s; coverage agent silent for 0.9 s"


def test_silence_is_measured_from_the_poses_so_slow_pose_rates_are_not_silence() -> None:
    watch = flying_watch()
    for i in range(5):                          # one pose every 2 s, each answered at once
        answered(watch, i * S, 2.0 * i, STRATEGIC, COVERAGE)
        assert watch.state(2.0 * i + 0.4).mode is DecisionMode.COMBINED
    # ... but the vehicle timeout (1 s) is about the poses themselves.
    assert watch.state(8.0 + 1.01).mode is DecisionMode.HOLDING


def test_a_proposal_that_overtakes_its_pose_starts_no_wait() -> None:
    watch = flying_watch()
    watch.proposal(STRATEGIC, 5 * S)
    watch.proposal(COVERAGE, 5 * S)
    watch.pose(5 * S, 0.0)                      # the pose they answered arrives afterwards
    assert watch.agent_silence_s(STRATEGIC, 10.0) == 0.0
    assert watch.state(0.9).mode is DecisionMode.COMBINED
    watch.pose(6 * S, 0.95)                     # a newer pose does wait
    watch.pose(7 * S, 1.2)
    watch.pose(8 * S, 1.5)
    assert watch.agent_silence_s(COVERAGE, 1.5) == pytest.approx(0.55)


def test_a_stalled_vehicle_is_not_taken_for_silent_agents() -> None:
    watch = flying_watch()
    answered(watch, 1 * S, 0.0, STRATEGIC, COVERAGE)
    answered(watch, 2 * S, 0.05)                # a pose, then the vehicle stalls for 1.5 s
    state = watch.state(1.25)
    assert state.mode is DecisionMode.HOLDING and state.vehicle_silent and state.silent_agents == ()
    assert state.reason == "holding: vehicle silent for 1.2 s (no fresh pose)"
    # Poses again: the waits start afresh, and answers within the timeout keep both heard.
    for i in range(6):
        answered(watch, (3 + i) * S, 1.55 + 0.1 * i)
    assert watch.state(1.95).mode is DecisionMode.COMBINED
    answered(watch, 9 * S, 2.1, STRATEGIC, COVERAGE)
    assert watch.state(2.1).mode is DecisionMode.COMBINED


def test_the_vehicle_is_silent_without_fresh_poses_and_holds_even_when_idle() -> None:
    watch = InputWatch(PROPOSAL_S, VEHICLE_S, 10.0)
    assert watch.state(10.9).mode is DecisionMode.COMBINED
    state = watch.state(11.5)
    assert state.mode is DecisionMode.HOLDING and state.vehicle_silent
    assert state.reason == "holding: vehicle silent for 1.5 s (no pose yet)"
    watch.pose(1 * S, 12.0)
    assert not watch.state(12.5).vehicle_silent
    state = watch.state(14.0)
    assert state.vehicle_silent and state.reason == "holding: vehicle silent for 2.0 s (no fresh pose)"


def test_agents_are_not_expected_to_answer_outside_a_flight() -> None:
    watch = InputWatch(PROPOSAL_S, VEHICLE_S, 0.0)
    for i in range(10):
        answered(watch, i * S, 0.1 * i)         # idle: the strategic agent has no goal, no answers
    assert watch.state(1.0).mode is DecisionMode.COMBINED
    watch.start_flight()
    for i in range(7):                          # poses 1.0 ... 1.6 s, none answered
        answered(watch, (10 + i) * S, 1.0 + 0.1 * i)
    assert watch.state(1.6).silent_agents == (STRATEGIC, COVERAGE)
    watch.end_flight()
    answered(watch, 20 * S, 1.7)
    assert watch.state(2.5).mode is DecisionMode.COMBINED


def test_a_new_flight_forgets_old_waits() -> None:
    watch = flying_watch()
    answered(watch, 1 * S, 0.0)
    watch.start_flight()
    answered(watch, 2 * S, 1.0)
    answered(watch, 3 * S, 1.2)
    assert watch.agent_silence_s(STRATEGIC, 1.2) == pytest.approx(0.2)


def test_restarted_stamps_are_waited_for_again() -> None:
    watch = flying_watch()
    answered(watch, 100 * S, 0.0, STRATEGIC, COVERAGE)
    watch.pose(1 * S, 0.1)                      # older stamps after a restart: already "answered"
    assert watch.agent_silence_s(STRATEGIC, 1.0) == 0.0
    watch.restart_stamps()
    for stamp, now_s in ((2, 1.0), (3, 1.3), (4, 1.6)):
        watch.pose(stamp * S, now_s)
    assert watch.agent_silence_s(STRATEGIC, 1.6) == pytest.approx(0.6)


def test_configure_changes_the_deadlines() -> None:
    watch = flying_watch()
    for i, now_s in enumerate((0.0, 0.2, 0.4, 0.6)):
        answered(watch, (i + 1) * S, now_s, COVERAGE)
    assert watch.state(0.6).mode is DecisionMode.HOLDING
    watch.configure(2.0, 5.0)
    assert watch.state(0.6).mode is DecisionMode.COMBINED
    for i, now_s in enumerate((1.0, 1.5, 2.1)):
        answered(watch, (i + 10) * S, now_s, COVERAGE)
    assert watch.state(2.1).mode is DecisionMode.HOLDING


@pytest.mark.parametrize("value", [0.0, -1.0, math.nan])
def test_bad_deadlines_are_refused(value: float) -> None:
    with pytest.raises(ConfigError, match="arbiter.proposal_timeout_s"):
        InputWatch(value, VEHICLE_S, 0.0)
    with pytest.raises(ConfigError, match="arbiter.vehicle_timeout_s"):
        InputWatch(PROPOSAL_S, value, 0.0)


@pytest.mark.parametrize("field", ["proposal_timeout_s", "vehicle_timeout_s"])
@pytest.mark.parametrize("value", [0.0, -0.5, math.inf, math.nan, 61.0, "1", True])
def test_arbiter_config_refuses_bad_timeouts(field: str, value: object) -> None:
    with pytest.raises(ConfigError, match=f"arbiter.{field}: got"):
        ArbiterConfig(**{field: value})


def test_arbiter_config_timeout_defaults() -> None:
    config = ArbiterConfig()
    assert (config.proposal_timeout_s, config.vehicle_timeout_s) == (0.5, 1.0)


def test_the_vehicle_silence_counts_from_when_the_node_can_hear() -> None:
    # A node whose constructor took 3 s (a 25 km^2 world's markers) starts its clock when ready.
    watch = InputWatch(PROPOSAL_S, VEHICLE_S, 0.0)
    assert watch.vehicle_silent(3.0)
    watch.start_clock(3.0)
    assert not watch.vehicle_silent(3.5) and watch.vehicle_silence_s(3.5) == 0.5
    state = watch.state(4.5)
    assert state.vehicle_silent and "vehicle silent for 1.5 s (no pose yet)" in state.reason
