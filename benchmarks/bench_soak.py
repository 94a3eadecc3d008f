"""Soak, load and fault figures over real DDS (issue 7, sections 1 and 4); prints figures.

Run: scripts/in-workspace python benchmarks/bench_soak.py [--missions N] [--flood-s S] [--rate-hz R]
         [--faults K] [--runner-missions M] [--json PATH]

The four mission nodes run as separate processes from the colcon install (``use_sim_time``,
the small world of tests/ros/helpers/flight_graph.py, sim speed factor 10), driven by the
harness of the real-DDS tests (tests/ros/helpers). Sections (0 skips one):

``--missions N`` (100)
    N missions back to back on one set of nodes: goal, arrival, ``reset``, next goal. After
    each mission: VmRSS, threads (/proc/<pid>/task) and child processes of every node; after
    the stop, any process left in the namespace.
``--flood-s S`` (60) at ``--rate-hz R`` (1000)
    ``link`` at R Hz (helpers/link_flood.py, 1 % NaN samples) into the coverage agent and the
    arbiter while missions go on: memory growth after a 10 s warm-up, the CPU each node used,
    the share of the flood each node took (its count of the NaN samples over those sent), and
    the latencies of the answers to each pose (both proposals, the setpoint), timed by a
    second link_flood process that only listens.
``--faults K`` (3)
    K rounds of: kill -9 the coverage agent, the strategic agent, the simulator (each
    restarted before the next): the wall time from the kill to the arbiter's status saying
    so (as this process receives it), the silence the arbiter itself measured, and the time
    from the restart to combined decisions (to the next setpoint for the simulator).
``--runner-missions M`` (10)
    M missions through ``sar_tools.mission`` (what ``sar-uav mission`` runs: four new
    processes per mission) in this process: its threads and children after each, and node
    processes left over.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import rclpy

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests" / "ros"))   # the harness of the real-DDS tests

from helpers import Probe, link_flood  # noqa: E402
from helpers.flight_graph import (  # noqa: E402
    MISSION_NODES,
    SMALL_WORLD,
    SMALL_WORLD_ON_SIM_TIME,
    FlightGraph,
    flight_parameters,
    small_world,
)
from helpers.mission_loop import MissionLoop, growth, node_stats  # noqa: E402
from helpers.procfs import children, pids_with_argument, rss_kib, thread_count  # noqa: E402
from sar_core.reachability import reachable_mask  # noqa: E402
from sar_core.scenario import load_scenario  # noqa: E402
from sar_tools.mission import Mission, MissionSpec, fly, new_context  # noqa: E402

SCENARIO = "900mhz-5pct"
SPEED_FACTOR = 10.0
PARAMETERS = flight_parameters(SPEED_FACTOR)
NODES = MISSION_NODES
WORLD = small_world(SCENARIO)
GOALS = ((9, 9, 1), (0, 12, 1), (12, 0, 1), (14, 6, 1))
FAULT_GOALS = ((19, 19, 1), (0, 19, 1))
START_TIMEOUT_S = 120.0
MISSION_TIMEOUT_S = 120.0
WARM_UP_MISSIONS = 5
FLOOD_WARM_UP_S = 10.0
BAD_EVERY = 100
SAMPLE_PERIOD_S = 1.0
FAULT_SPEED_FACTOR = 1.0
CLOCK_TICKS_PER_S = os.sysconf("SC_CLK_TCK")
assert all(reachable_mask(WORLD)[g] for g in GOALS + FAULT_GOALS)


def cpu_s(pid: int) -> float:
    """User + system CPU time of a process so far, s."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLOCK_TICKS_PER_S


def new_graph(probe: Probe, log_dir: Path, tag: str, parameters: dict[str, Any] = PARAMETERS) -> FlightGraph:
    log_dir.mkdir(parents=True, exist_ok=True)
    return FlightGraph(probe, log_dir, f"/bench_soak_{tag}_{os.getpid()}", SCENARIO, parameters)


def percentiles(values: list[float]) -> dict[str, float]:
    array = np.asarray(values) if values else np.zeros(1)
    return {"n": len(values), "p50": float(np.percentile(array, 50)), "p99": float(np.percentile(array, 99)),
            "max": float(array.max())}


# --- missions back to back --------------------------------------------------------------------

def missions_back_to_back(count: int, log_dir: Path) -> dict[str, Any]:
    probe = Probe("bench_soak_missions")
    graph = new_graph(probe, log_dir, "missions")
    try:
        graph.start_up(NODES, START_TIMEOUT_S)
        loop = MissionLoop(graph, WORLD, GOALS, MISSION_TIMEOUT_S)
        samples = []
        for index in range(count):
            loop.run(1)
            samples.append(node_stats(graph, NODES))
            if (index + 1) % 10 == 0:
                print(f"  {index + 1} missions, {time.monotonic():.0f}", file=sys.stderr)
        pids = sorted(graph.pid(n) for n in NODES)
        extra = sorted(set(pids_with_argument(f"__ns:={graph.namespace}")) - set(pids))
    finally:
        graph.stop()
        probe.close()
    left = pids_with_argument(f"__ns:={graph.namespace}")
    warm = max(0, min(WARM_UP_MISSIONS, count - 1) - 1)   # the sample after the warm-up missions
    nodes = {}
    for name in NODES:
        rss = [s[name]["rss_kib"] for s in samples]
        threads = [s[name]["threads"] for s in samples]
        nodes[name] = {
            "rss_kib_first": rss[0], "rss_kib_after_warm_up": rss[warm], "rss_kib_last": rss[-1],
            "rss_growth_after_warm_up": growth(rss[warm:]), "threads_after_warm_up": threads[warm],
            "threads_min": min(threads[warm:]), "threads_max": max(threads[warm:]),
            "threads_last": threads[-1], "children_max": max(len(s[name]["children"]) for s in samples),
        }
    return {"missions": count, "arrived": loop.outcomes.count("arrived"),
            "outcomes": sorted(set(loop.outcomes)), "mission_wall_s": percentiles(loop.durations_s),
            "nodes": nodes, "extra_processes_in_namespace": extra, "processes_left_after_stop": left}


def print_missions(r: dict[str, Any]) -> None:
    print(f"missions back to back: {r['arrived']}/{r['missions']} arrived; wall per mission p50 "
          f"{r['mission_wall_s']['p50']:.2f} s, max {r['mission_wall_s']['max']:.2f} s")
    header = f"{'node':16} {'RSS first':>10} {'warm-up':>10} {'last':>10} {'growth':>8} {'threads':>12}"
    print(f"  {header} children")
    for name, n in r["nodes"].items():
        print(f"  {name:16} {n['rss_kib_first'] / 1024:8.1f}MB {n['rss_kib_after_warm_up'] / 1024:8.1f}MB "
              f"{n['rss_kib_last'] / 1024:8.1f}MB {100 * n['rss_growth_after_warm_up']:7.2f}% "
              f"{n['threads_min']:>5}-{n['threads_max']:<5} {n['children_max']}")
    print(f"  other processes in the namespace: {r['extra_processes_in_namespace'] or 'none'}; "
          f"left after the stop: {r['processes_left_after_stop'] or 'none'}")


# --- link flood ---------------------------------------------------------------------------------

def _bad_counted(graph: FlightGraph, name: str) -> int:
    return int(graph.status(name).get("bad_messages", "0"))


def flood(duration_s: float, rate_hz: float, log_dir: Path) -> dict[str, Any]:
    probe = Probe("bench_soak_flood")
    graph = new_graph(probe, log_dir, "flood")
    out, timed = log_dir / "flood.json", log_dir / "answers.json"
    try:
        graph.start_up(NODES, START_TIMEOUT_S)
        loop = MissionLoop(graph, WORLD, GOALS, MISSION_TIMEOUT_S)
        loop.run(2)                                      # warm the nodes up before the flood
        bad_before = {n: _bad_counted(graph, n) for n in ("coverage_agent", "arbiter")}
        threads_before = {n: thread_count(graph.pid(n)) for n in NODES}
        processes = [   # the flood, and the process that times the answers
            subprocess.Popen(
                link_flood.command(graph.namespace, SCENARIO, SMALL_WORLD, rate, duration_s, BAD_EVERY, path,
                                   time_answers=rate == 0.0),
                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
            )
            for rate, path in ((rate_hz, out), (0.0, timed))
        ]
        started = time.monotonic()
        rss: dict[str, list[int]] = {n: [] for n in NODES}
        cpu_at_warm_up: dict[str, float] = {}
        warm_up_at = 0.0
        sampled = started
        missions_before = len(loop.outcomes)
        while any(p.poll() is None for p in processes):
            graph.check_alive()
            loop.step()
            probe.spin_once()
            now = time.monotonic()
            if now - sampled >= SAMPLE_PERIOD_S:
                sampled = now
                if now - started >= FLOOD_WARM_UP_S:
                    if not cpu_at_warm_up:
                        cpu_at_warm_up = {n: cpu_s(graph.pid(n)) for n in NODES}
                        warm_up_at = now
                    for n in NODES:
                        rss[n].append(rss_kib(graph.pid(n)))
        measured_s = time.monotonic() - warm_up_at
        cpu_share = {n: (cpu_s(graph.pid(n)) - cpu_at_warm_up[n]) / measured_s for n in NODES}
        for process in processes:
            output = process.communicate()[0]
            if process.returncode != 0:
                raise RuntimeError(f"link flood failed:\n{output}")
        probe.spin_for(0.5)
        result = json.loads(out.read_text())
        result["latency"] = json.loads(timed.read_text())["latency"]
        sources = [d["source"] for d in graph.decisions_since(started)]
        nodes = {n: {"rss_kib_after_warm_up": rss[n][0], "rss_kib_last": rss[n][-1],
                     "rss_growth": growth(rss[n]), "cpu_share_of_a_core": cpu_share[n],
                     "threads_before": threads_before[n], "threads_after": thread_count(graph.pid(n)),
                     "children": children(graph.pid(n))}
                 for n in NODES}
        for n in bad_before:
            taken = _bad_counted(graph, n) - bad_before[n]
            nodes[n]["flood_share_taken"] = taken / max(result["bad_sent"], 1)
    finally:
        graph.stop()
        probe.close()
    return {"duration_s": duration_s, "rate_hz": rate_hz, "flood": result, "nodes": nodes,
            "missions": len(loop.outcomes) - missions_before,
            "arrived": loop.outcomes[missions_before:].count("arrived"),
            "decisions": len(sources), "fallback_decisions": sources.count("fallback")}


def print_flood(r: dict[str, Any]) -> None:
    f = r["flood"]
    print(f"link flood: {f['sent']} samples in {f['elapsed_s']:.1f} s ({f['rate_hz']:.0f} Hz, "
          f"{f['bad_sent']} with NaN SNR), longest gap of the flood's own timer {f['max_tick_gap_s']:.3f} s")
    print(f"  missions meanwhile: {r['arrived']}/{r['missions']} arrived; {r['decisions']} decisions, "
          f"{r['fallback_decisions']} strategic-only (fallback)")
    header = f"{'node':16} {'RSS warm-up':>11} {'last':>9} {'growth':>7} {'CPU':>6} {'flood taken':>11}"
    print(f"  {header} threads")
    for name, n in r["nodes"].items():
        taken = f"{100 * n['flood_share_taken']:.0f} %" if "flood_share_taken" in n else "-"
        print(f"  {name:16} {n['rss_kib_after_warm_up'] / 1024:9.1f}MB {n['rss_kib_last'] / 1024:7.1f}MB "
              f"{100 * n['rss_growth']:6.2f}% {100 * n['cpu_share_of_a_core']:5.0f}% {taken:>11} "
              f"{n['threads_before']}->{n['threads_after']}")
    for answer, lat in f["latency"].items():
        print(f"  pose -> {answer:18}: {lat['answers']:6} answers, p50 {1000 * lat['p50_s']:6.1f} ms, "
              f"p99 {1000 * lat['p99_s']:6.1f} ms, max {1000 * lat['max_s']:6.1f} ms")


# --- faults -------------------------------------------------------------------------------------

def _silence(text: str, who: str) -> float:
    match = re.search(rf"{who} silent for ([0-9.]+) s", text)
    return float(match.group(1)) if match else float("nan")


def faults(rounds: int, log_dir: Path) -> dict[str, Any]:
    slow = flight_parameters(FAULT_SPEED_FACTOR)
    probe = Probe("bench_soak_faults")
    graph = new_graph(probe, log_dir, "faults", slow)
    figures: dict[str, dict[str, list[float]]] = {
        who: {"detected_s": [], "arbiter_silence_s": [], "back_s": []}
        for who in ("coverage", "strategic", "sim")
    }
    try:
        graph.start_up(NODES, START_TIMEOUT_S)
        kills = 0
        for _ in range(rounds):
            for who, name, mode, text in (
                ("coverage", "coverage_agent", "strategic-only", "coverage agent"),
                ("strategic", "strategic_agent", "holding", "strategic agent"),
                ("sim", "uav_sim", "holding", "vehicle"),
            ):
                # A new goal each time, so that the UAV is never at it already.
                sent = graph.send_goal(WORLD.grid.cell_center_m(FAULT_GOALS[kills % 2]).tolist())
                kills += 1
                graph.wait_for(lambda s=sent: len(graph.decisions_since(s)) >= 3, MISSION_TIMEOUT_S,
                               "decisions")
                killed = graph.kill(name)

                def noticed(status: dict[str, str], m: str = mode, t: str = text) -> bool:
                    return status["decision_mode"] == m and f"{t} silent" in status["degraded"]
                seen = graph.wait_status("arbiter", noticed, MISSION_TIMEOUT_S, mode, since_s=killed)
                figures[who]["detected_s"].append(seen.time_s - killed)
                figures[who]["arbiter_silence_s"].append(_silence(seen.msg["degraded"], text))
                restarted = graph.start(name)
                if who == "sim":
                    graph.wait_for(lambda r=restarted: bool(graph.setpoints_since(r)), MISSION_TIMEOUT_S,
                                   "a setpoint")
                    back_s = graph.setpoints_since(restarted)[0].time_s
                else:
                    back_s = graph.wait_status("arbiter", lambda s: s["decision_mode"] == "combined",
                                               MISSION_TIMEOUT_S, "combined", since_s=restarted).time_s
                figures[who]["back_s"].append(back_s - restarted)
    finally:
        graph.stop()
        probe.close()
    return {"rounds": rounds, "figures": figures}


def print_faults(r: dict[str, Any]) -> None:
    print(f"faults: {r['rounds']} rounds of kill -9 and restart, mid-flight "
          f"(sim speed factor {FAULT_SPEED_FACTOR:g})")
    labels = {"coverage": "coverage agent -> strategic-only", "strategic": "strategic agent -> holding",
              "sim": "simulator -> vehicle silent"}
    for who, f in r["figures"].items():
        print(f"  {labels[who]:34}: kill to status max {max(f['detected_s']):.2f} s "
              f"(mean {np.mean(f['detected_s']):.2f}); "
              f"arbiter's silence max {max(f['arbiter_silence_s']):.1f} s; "
              f"restart to {'setpoint' if who == 'sim' else 'combined'} mean {np.mean(f['back_s']):.1f} s, "
              f"max {max(f['back_s']):.1f} s")


# --- the mission runner ---------------------------------------------------------------------

def runner_missions(count: int, log_dir: Path) -> dict[str, Any]:
    scenario = load_scenario(SCENARIO)
    me = os.getpid()
    threads, kids, outcomes, walls = [], [], [], []
    namespace = f"/bench_soak_runner_{me}"
    for index in range(count):
        goal = WORLD.grid.cell_center_m(GOALS[index % len(GOALS)])
        spec = MissionSpec(scenario, tuple(float(v) for v in goal), namespace, common=SMALL_WORLD_ON_SIM_TIME,
                           parameters={"uav_sim": {"sim.speed_factor": SPEED_FACTOR}})
        started = time.monotonic()
        mission = Mission(spec, log_dir / f"runner-{index}")
        context = new_context()
        try:
            fly([mission], context, START_TIMEOUT_S, MISSION_TIMEOUT_S)
            outcomes.append(mission.outcome())
        finally:
            mission.stop()
            rclpy.try_shutdown(context=context)
        walls.append(time.monotonic() - started)
        threads.append(thread_count(me))
        kids.append(len(children(me)))
    return {"missions": count, "arrived": outcomes.count("arrived"), "wall_s": percentiles(walls),
            "threads": threads, "children": kids, "left": pids_with_argument(f"__ns:={namespace}")}


def print_runner(r: dict[str, Any]) -> None:
    t = r["threads"]
    print(f"mission runner: {r['arrived']}/{r['missions']} arrived, "
          f"wall per mission p50 {r['wall_s']['p50']:.1f} s; "
          f"runner threads after mission 1 / min / max / last: {t[0]} / {min(t)} / {max(t)} / {t[-1]}; "
          f"children after a mission: max {max(r['children'])}; node processes left: {r['left'] or 'none'}")


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--missions", type=int, default=100)
    parser.add_argument("--flood-s", type=float, default=60.0)
    parser.add_argument("--rate-hz", type=float, default=1000.0)
    parser.add_argument("--faults", type=int, default=3)
    parser.add_argument("--runner-missions", type=int, default=10)
    parser.add_argument("--json", help="also write the figures here")
    args = parser.parse_args()
    print(f"machine: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f} (1 min)")
    rclpy.init()
    figures: dict[str, Any] = {}
    try:
        with tempfile.TemporaryDirectory() as tmp:
            log_dir = Path(tmp)
            if args.missions:
                figures["missions"] = missions_back_to_back(args.missions, log_dir / "missions")
                print_missions(figures["missions"])
            if args.flood_s:
                figures["flood"] = flood(args.flood_s, args.rate_hz, log_dir / "flood")
                print_flood(figures["flood"])
            if args.faults:
                figures["faults"] = faults(args.faults, log_dir / "faults")
                print_faults(figures["faults"])
            if args.runner_missions:
                figures["runner"] = runner_missions(args.runner_missions, log_dir / "runner")
                print_runner(figures["runner"])
    finally:
        rclpy.try_shutdown()
    print(f"load average at the end {os.getloadavg()[0]:.1f} (1 min)")
    if args.json:
        Path(args.json).write_text(json.dumps(figures, indent=1))


if __name__ == "__main__":
    main()
