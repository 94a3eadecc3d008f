"""Process faults mid-mission over real DDS (issue 7, section 1): kill -9 a node, restart it, any start order.

The four mission nodes run as separate processes from the colcon install, with
``use_sim_time`` as in ``sar-uav mission``, on a 20 x 20 x 3-cell world (10 % obstacle
columns) whose tables train in a fraction of a second, so that a killed node is back in a
few seconds. The sim runs slowly (speed factor 1, a cell every 0.67 s) while a fault is
injected, so that the flight is still under way when the node returns.

* ``kill -9`` the coverage agent: the arbiter notices within 1 s (its own measure of the
  silence, in ``status``), logs it, decides on the strategic proposal alone (``fallback``)
  and, once the restarted agent answers, decides with both again;
* kill the strategic agent: the arbiter holds, sends no setpoint at all (none that the
  strategic agent did not answer), and resumes once the restarted agent, which learns the
  goal from the arbiter's latched ``goal/current``, proposes again;
* kill the simulator: no setpoint without fresh poses, status says the vehicle is silent,
  the other three nodes live on and answer; the restarted simulator (sim time from 0 again)
  is flown to the goal;
* start orders: arbiter, agents, simulator (the goal sent before any agent exists), and
  simulator, arbiter, strategic agent, coverage agent (holding, then strategic-only, then
  combined): both flights arrive.
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Iterator
from itertools import count
from pathlib import Path

import pytest
from helpers import Probe
from helpers.flight_graph import FlightGraph, flight_parameters, small_world
from sar_core.reachability import reachable_mask

SCENARIO = "900mhz-5pct"
SLOW_SPEED_FACTOR = 1.0     # a cell every 0.67 s of wall time while a fault is injected
FAST_SPEED_FACTOR = 10.0    # to finish a flight
PARAMETERS = flight_parameters(SLOW_SPEED_FACTOR)
START_TIMEOUT_S = 60.0      # a node start on a loaded 2-core machine (imports, world, table)
TIMEOUT_S = 15.0
DETECTION_BOUND_S = 1.0     # issue 7: the arbiter falls back within 1 s
HOLD_WINDOW_S = 1.0         # how long "no setpoint" is watched for
DECISIONS_BEFORE_FAULT = 3
COMBINED_SOURCES = {"agree", "strategic", "coverage"}
WORLD = small_world(SCENARIO)
FAR_GOAL = (19, 19, 1)      # 39 moves from take-off
BACK_GOAL = (0, 19, 1)      # 20 moves from take-off
assert reachable_mask(WORLD)[FAR_GOAL] and reachable_mask(WORLD)[BACK_GOAL]
_namespaces = count()


def center(cell: tuple[int, int, int]) -> list[float]:
    return WORLD.grid.cell_center_m(cell).tolist()


def new_graph(probe: Probe, log_dir: Path) -> FlightGraph:
    return FlightGraph(probe, log_dir, f"/faults_{os.getpid()}_{next(_namespaces)}", SCENARIO, PARAMETERS)


def wait_started(graph: FlightGraph, name: str, since_s: float) -> None:
    """The node has published its status, and the coverage agent has trained its table."""
    def ready(status: dict[str, str]) -> bool:
        return name != "coverage_agent" or status.get("state") not in ("", "training")
    graph.wait_status(name, ready, START_TIMEOUT_S, "up", since_s=since_s)


def silence_s(degraded: str, who: str) -> float:
    """The silence the arbiter measured when it noticed it ("<who> silent for X s")."""
    match = re.search(rf"{who} silent for ([0-9.]+) s", degraded)
    assert match, degraded
    return float(match.group(1))


def fly_towards(graph: FlightGraph, goal: tuple[int, int, int]) -> None:
    """Send ``goal`` and wait until a few combined decisions towards it have been flown."""
    sent = graph.send_goal(center(goal))
    def combined() -> int:
        return sum(d["source"] in COMBINED_SOURCES for d in graph.decisions_since(sent))
    graph.wait_for(lambda: combined() >= DECISIONS_BEFORE_FAULT, TIMEOUT_S,
                   f"{DECISIONS_BEFORE_FAULT} combined decisions towards {goal}")
    assert graph.status("arbiter")["decision_mode"] == "combined"
    # At speed factor 1 a cell takes 0.67 s, longer than the 0.5 s proposal timeout: the agents'
    # repeats (their heartbeat) must keep both heard, so once the tables are in, the arbiter
    # never counts an agent silent. "Once" is in the arbiter's order, not the probe's: the probe
    # takes one message per topic and turn, so a status published before a decision can be taken
    # after it (the shared status topic holds every node's). The status the arbiter publishes after
    # its n-th move of the flight says steps >= n, any status before it fewer.
    first = next(n for n, d in enumerate(graph.decisions_since(sent), 1) if d["source"] in COMBINED_SOURCES)
    modes = [r.msg["decision_mode"] for r in graph.statuses["arbiter"]
             if r.time_s >= sent and json.loads(r.msg["goal"]) == list(goal) and int(r.msg["steps"]) >= first]
    assert modes and set(modes) == {"combined"}, modes


# --- start orders (first: the module's graph below is not up yet, so /clock has one source) ---

def test_arbiter_first_then_agents_then_simulator(ros_context: None, tmp_path: Path) -> None:
    """The goal goes out while only the arbiter runs: the agents learn it from goal/current."""
    probe = Probe("order_a_probe")
    graph = new_graph(probe, tmp_path)
    try:
        wait_started(graph, "arbiter", graph.start("arbiter"))
        graph.send_goal(center(FAR_GOAL))
        graph.wait_status("arbiter", lambda s: s["state"] == "flying", TIMEOUT_S, "the goal accepted")
        graph.wait_status("arbiter", lambda s: "vehicle silent" in s["degraded"], TIMEOUT_S, "no vehicle yet")
        agents_started = {name: graph.start(name) for name in ("coverage_agent", "strategic_agent")}
        for name, started in agents_started.items():
            wait_started(graph, name, started)
        started = graph.start("uav_sim", {"sim.speed_factor": FAST_SPEED_FACTOR})
        # The goal reached the agents through goal/current only: the probe sent it once, before.
        graph.wait_status("strategic_agent", lambda s: json.loads(s["goal"]) == list(FAR_GOAL),
                          START_TIMEOUT_S, "the goal")
        graph.wait_for(lambda: f"goal table for {list(FAR_GOAL)} ready" in graph.output("coverage_agent"),
                       START_TIMEOUT_S, "the coverage goal table")
        final = graph.wait_status("arbiter", lambda s: s["state"] != "flying", START_TIMEOUT_S,
                                  "the end of the flight", since_s=started)
        assert final.msg["state"] == "arrived", final.msg
        assert any(d["source"] in COMBINED_SOURCES for d in graph.decisions_since(started))
    finally:
        graph.stop()
        probe.close()


def test_simulator_first_then_arbiter_then_strategic_then_coverage(ros_context: None, tmp_path: Path) -> None:
    """Holding without agents, strategic-only without the coverage agent, then combined."""
    probe = Probe("order_b_probe")
    graph = new_graph(probe, tmp_path)
    try:
        for name in ("uav_sim", "arbiter"):
            wait_started(graph, name, graph.start(name))
        sent = graph.send_goal(center(FAR_GOAL))
        graph.wait_status("arbiter", lambda s: "strategic agent silent" in s["degraded"], TIMEOUT_S,
                          "holding without a strategic agent", since_s=sent)
        assert graph.decisions_since(0.0) == []
        wait_started(graph, "strategic_agent", graph.start("strategic_agent"))
        graph.wait_for(lambda: len(graph.decisions_since(0.0)) >= 2, START_TIMEOUT_S,
                       "strategic-only decisions")
        assert {d["source"] for d in graph.decisions_since(0.0)} == {"fallback"}
        coverage_started = graph.start("coverage_agent")
        graph.wait_for(
            lambda: any(d["source"] in COMBINED_SOURCES for d in graph.decisions_since(coverage_started)),
            START_TIMEOUT_S, "combined decisions",
        )
        faster = probe.set_parameters(f"{graph.namespace}/uav_sim", {"sim.speed_factor": FAST_SPEED_FACTOR})
        assert faster[0].successful
        final = graph.wait_status("arbiter", lambda s: s["state"] != "flying", START_TIMEOUT_S,
                                  "the end of the flight", since_s=coverage_started)
        assert final.msg["state"] == "arrived", final.msg
    finally:
        graph.stop()
        probe.close()


# --- kill -9 mid-mission: one graph, each test kills a node and restarts it ---------------

@pytest.fixture(scope="module")
def graph(ros_context: None, tmp_path_factory: pytest.TempPathFactory) -> Iterator[FlightGraph]:
    """The four nodes, started at once; the tests kill and restart them in turn."""
    probe = Probe("faults_probe")
    graph = new_graph(probe, tmp_path_factory.mktemp("faults"))
    try:
        graph.start_up(("uav_sim", "strategic_agent", "coverage_agent", "arbiter"), START_TIMEOUT_S)
        yield graph
    finally:
        graph.stop()
        probe.close()


def test_killed_coverage_agent_gives_strategic_only_decisions_until_it_is_back(graph: FlightGraph) -> None:
    fly_towards(graph, FAR_GOAL)
    killed = graph.kill("coverage_agent")
    detected = graph.wait_status("arbiter", lambda s: s["decision_mode"] == "strategic-only", TIMEOUT_S,
                                 "strategic-only decisions", since_s=killed)
    assert silence_s(detected.msg["degraded"], "coverage agent") < DETECTION_BOUND_S
    assert detected.msg["state"] == "flying"
    assert "strategic-only: coverage agent silent for" in graph.output("arbiter")
    graph.wait_for(lambda: len(graph.decisions_since(detected.time_s)) >= 2, TIMEOUT_S, "fallback decisions")
    assert {d["source"] for d in graph.decisions_since(detected.time_s)} == {"fallback"}

    restarted = graph.start("coverage_agent")
    back = graph.wait_status("arbiter", lambda s: s["decision_mode"] == "combined" and s["degraded"] == "",
                             START_TIMEOUT_S, "combined decisions again", since_s=restarted)
    graph.wait_for(lambda: any(d["source"] in COMBINED_SOURCES for d in graph.decisions_since(back.time_s)),
                   TIMEOUT_S, "a combined decision from the restarted agent")
    assert graph.status("arbiter")["state"] == "flying"
    assert "every input heard again: combined decisions" in graph.output("arbiter")
    # The restarted agent learned the goal from goal/current (the probe sent it once, before).
    assert f"goal table for {list(FAR_GOAL)} ready" in graph.processes["coverage_agent"].output()


def test_killed_strategic_agent_makes_the_arbiter_hold_until_it_is_back(graph: FlightGraph) -> None:
    fly_towards(graph, BACK_GOAL)
    killed = graph.kill("strategic_agent")
    detected = graph.wait_status(
        "arbiter", lambda s: s["decision_mode"] == "holding" and "strategic agent silent" in s["degraded"],
        TIMEOUT_S, "holding", since_s=killed,
    )
    assert silence_s(detected.msg["degraded"], "strategic agent") < DETECTION_BOUND_S
    graph.probe.spin_for(HOLD_WINDOW_S)
    # Never toward the unknown: every decision since the kill is made in a cell the strategic
    # agent had answered before it died (at or before the decision's pose), and none came once
    # the arbiter noticed.
    answered = graph.answered_cells("strategic", killed)
    for decision in graph.decisions_since(killed):
        stamp_ns = round(decision["stamp"] * 1e9)
        assert any(cell == tuple(decision["cell"]) and at <= stamp_ns for at, cell in answered), decision
    assert graph.setpoints_since(detected.time_s) == []
    assert graph.status("arbiter")["decision_mode"] == "holding"
    assert "holding: strategic agent silent for" in graph.output("arbiter")

    restarted = graph.start("strategic_agent")
    graph.wait_status("strategic_agent",
                      lambda s: s["state"] == "ready" and json.loads(s["goal"]) == list(BACK_GOAL),
                      START_TIMEOUT_S, "the current goal's table", since_s=restarted)
    graph.wait_for(lambda: bool(graph.setpoints_since(restarted)), TIMEOUT_S, "a setpoint after the restart")
    graph.wait_status("arbiter", lambda s: s["decision_mode"] == "combined", TIMEOUT_S, "combined again",
                      since_s=restarted)
    assert f"goal accepted: cell {list(BACK_GOAL)}" in graph.processes["strategic_agent"].output()


def test_killed_simulator_stops_the_commands_and_nothing_else_fails(graph: FlightGraph) -> None:
    fly_towards(graph, FAR_GOAL)
    killed = graph.kill("uav_sim")
    detected = graph.wait_status("arbiter", lambda s: "vehicle silent" in s["degraded"], TIMEOUT_S,
                                 "vehicle silent", since_s=killed)
    assert detected.msg["decision_mode"] == "holding" and detected.msg["state"] == "flying"
    graph.probe.spin_for(HOLD_WINDOW_S)
    # At most the decision for the last pose before the kill; nothing once the vehicle is silent.
    assert len(graph.setpoints_since(killed)) <= 1
    assert graph.setpoints_since(detected.time_s) == []
    for name in ("strategic_agent", "coverage_agent", "arbiter"):
        assert graph.answering(name, TIMEOUT_S), name
    graph.check_alive()

    # The restarted simulator starts at take-off with sim time from 0: the flight goes on. It
    # restarts slow, so that its stamps are still far behind the old run's when the arbiter
    # first hears it (at speed factor 10 they could catch up within DDS discovery, and the
    # restart would not show), then speeds up to finish the flight.
    restarted = graph.start("uav_sim")
    graph.wait_for(lambda: bool(graph.setpoints_since(restarted)), START_TIMEOUT_S,
                   "a setpoint after the restart")
    assert "time went back" in graph.output("arbiter")
    faster = graph.probe.set_parameters(f"{graph.namespace}/uav_sim", {"sim.speed_factor": FAST_SPEED_FACTOR})
    assert faster[0].successful
    final = graph.wait_status("arbiter", lambda s: s["state"] != "flying", START_TIMEOUT_S,
                              "the end of the flight", since_s=restarted)
    assert final.msg["state"] == "arrived", final.msg
    assert "vehicle heard after" in graph.output("arbiter")
