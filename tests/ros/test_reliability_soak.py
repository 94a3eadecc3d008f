"""Load and soak over real DDS (issue 7, section 4): missions back to back, and SNR at 1 kHz.

One set of the four mission nodes (separate processes, ``use_sim_time``, the small world of
``helpers.flight_graph``, sim speed factor 10) flies mission after mission: goal, arrival,
the simulator's ``reset`` service, the next goal. What the processes hold is read from
/proc (VmRSS, /proc/<pid>/task, children). benchmarks/bench_soak.py runs the same for 100
missions and prints the figures; this module keeps to what the issue bounds:

* missions back to back: every one arrives; no node gains a thread or a child process, no
  other process appears in the namespace, and no node's memory grows by 10 % or more after
  the warm-up missions;
* ``FLOOD_SAMPLES`` of ``link`` at up to 1 kHz (helpers/link_flood.py, a process of its own,
  1 % of the samples with a NaN SNR; it also records the answers to each pose) into the
  coverage agent and the arbiter while missions go on: the NaN samples they take are refused
  and counted once, every mission arrives, no node gains a thread or a child, and both agents
  keep answering poses.

The issue's figures for 60 s of flood (memory growth under 10 % after a warm-up, the answers'
p99 within ``arbiter.proposal_timeout_s``) are speed and memory targets: benchmarks/bench_soak.py
measures and prints them (docs/reliability.md has the latest), as the project keeps timing out
of tests. Here the flood is short, and what it checks holds on a loaded machine as on a quiet one.
"""

from __future__ import annotations

import json
import os
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from helpers import Probe, link_flood
from helpers.flight_graph import MISSION_NODES, SMALL_WORLD, FlightGraph, flight_parameters, small_world
from helpers.mission_loop import MissionLoop, growth, node_stats
from helpers.procfs import pids_with_argument
from sar_core.reachability import reachable_mask

SCENARIO = "900mhz-5pct"
NAMESPACE = f"/soak_{os.getpid()}"
PARAMETERS = flight_parameters(speed_factor=10.0)
NODES = MISSION_NODES
WORLD = small_world(SCENARIO)
GOALS = ((9, 9, 1), (0, 12, 1), (12, 0, 1), (14, 6, 1))
assert all(reachable_mask(WORLD)[g] for g in GOALS)
START_TIMEOUT_S = 60.0
MISSION_TIMEOUT_S = 60.0
MISSIONS = 5
WARM_UP_MISSIONS = 2
MEMORY_GROWTH_BOUND = 0.10      # issue 7: under 10 % growth
# A count of samples, not a duration: the sender keeps to 1 kHz only when it gets the CPU (a
# stalled tick sends at most 50; 400 Hz was seen beside other jobs), so a loaded machine takes
# longer for the same flood. About 10 s when quiet; the 60 s soak is benchmarks/bench_soak.py's.
FLOOD_SAMPLES = 10_000
FLOOD_RATE_HZ = 1000.0
FLOOD_DEADLINE_S = 120.0
BAD_EVERY = 100


@pytest.fixture(scope="module")
def graph(ros_context: None, tmp_path_factory: pytest.TempPathFactory) -> Iterator[FlightGraph]:
    probe = Probe("soak_probe")
    graph = FlightGraph(probe, tmp_path_factory.mktemp("soak"), NAMESPACE, SCENARIO, PARAMETERS)
    try:
        graph.start_up(NODES, START_TIMEOUT_S)
        yield graph
    finally:
        graph.stop()
        probe.close()


def test_missions_back_to_back_leak_no_process_thread_or_memory(graph: FlightGraph) -> None:
    loop = MissionLoop(graph, WORLD, GOALS, MISSION_TIMEOUT_S)
    samples = []
    for _ in range(MISSIONS):
        loop.run(1)
        samples.append(node_stats(graph, NODES))
    print("back to back:", json.dumps(samples))
    assert loop.outcomes == ["arrived"] * MISSIONS
    after_warm_up = samples[WARM_UP_MISSIONS - 1:]
    for name in NODES:
        threads = [s[name]["threads"] for s in after_warm_up]
        assert max(threads) <= threads[0], (name, threads)
        assert all(s[name]["children"] == [] for s in samples), name
        assert growth([s[name]["rss_kib"] for s in after_warm_up]) < MEMORY_GROWTH_BOUND, name
    assert pids_with_argument(f"__ns:={NAMESPACE}") == sorted(graph.pid(name) for name in NODES)


def _counted(graph: FlightGraph, name: str) -> int:
    return int(graph.status(name).get("bad_messages", "0"))


def test_snr_at_1_khz_is_refused_when_bad_and_missions_go_on(graph: FlightGraph, tmp_path: Path) -> None:
    bad_before = {name: _counted(graph, name) for name in ("coverage_agent", "arbiter")}
    out = tmp_path / "flood.json"
    # One process floods and records the answers (their latency is bench_soak.py's figure).
    flood = subprocess.Popen(
        link_flood.command(NAMESPACE, SCENARIO, SMALL_WORLD, FLOOD_RATE_HZ, FLOOD_DEADLINE_S, BAD_EVERY,
                           out, time_answers=True, samples=FLOOD_SAMPLES),
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )
    loop = MissionLoop(graph, WORLD, GOALS, MISSION_TIMEOUT_S)
    threads_before = {name: s["threads"] for name, s in node_stats(graph, NODES).items()}
    started = time.monotonic()
    try:
        while flood.poll() is None:
            assert time.monotonic() - started < FLOOD_DEADLINE_S + START_TIMEOUT_S, "the flood did not end"
            graph.check_alive()
            loop.step()
            graph.probe.spin_once()
    finally:
        if flood.poll() is None:
            flood.kill()
    output = flood.communicate()[0]
    assert flood.returncode == 0, output
    result = json.loads(out.read_text())
    graph.probe.spin_for(0.5)                  # the last counts
    bad_counted = {name: _counted(graph, name) - bad_before[name] for name in bad_before}
    sources = [d["source"] for d in graph.decisions_since(started)]
    print("flood:", json.dumps({
        "result": result, "bad_counted": bad_counted, "missions": loop.outcomes,
        "decisions": len(sources), "fallback_decisions": sources.count("fallback"),
    }))

    assert result["sent"] >= FLOOD_SAMPLES, result
    for name in ("coverage_agent", "arbiter"):
        # Best effort: a node short of CPU takes the newest samples and drops the rest (each
        # NaN sample it takes is counted once); docs/reliability.md has the share taken.
        assert 0 < bad_counted[name] <= result["bad_sent"], (name, bad_counted)
    assert len(loop.outcomes) >= 3 and set(loop.outcomes) == {"arrived"}, loop.outcomes
    after = node_stats(graph, NODES)
    for name in NODES:
        assert after[name]["threads"] <= threads_before[name] and not after[name]["children"], (name, after)
    for agent in ("strategic/proposal", "coverage/proposal"):
        assert result["latency"][agent]["answers"] > 0, result["latency"]
