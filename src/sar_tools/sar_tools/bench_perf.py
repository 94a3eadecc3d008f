"""``sar-uav bench perf``: how fast the pieces are on this machine, measured in one run.

* Q-updates per second of the numba engine (``sar_core.qlearning.run_episodes``) and of its
  plain-Python twin (``plain_python_run_episodes``, the same algorithm and random stream) on
  the strategic task of the default grid at 30 % obstacles (the paper's set-up from take-off),
  and their ratio, in CPU seconds of this process as benchmarks/bench_qlearning.py counts
  them. The engine runs once first to compile (or load its cache): its figure is warm.
* The time to train one destination: ``StrategicAgent.train`` with the tuned defaults on that
  world, the mean and the largest over a few destinations (wall time).
* The time to compute the SNR map of that world (``compute_radio_map``), warm, the median.
* Only when the ROS suite is built (the four node executables are in the install): the wall
  time of one end-to-end mission (``sar-uav mission`` as a subprocess, the scenario's default
  speed factor), and the ROS decision latency (pose -> setpoint over DDS, in flight) p50 and
  p99, measured by ``measure_in_flight`` of benchmarks/bench_decision_latency.py (loaded from
  the source tree; not measured when the tree is not there).

Timings are printed, never asserted. The machine's core count is part of every result.
"""

from __future__ import annotations

import contextlib
import importlib.util
import io
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
from sar_core.qlearning import plain_python_run_episodes, run_episodes
from sar_core.radio_map import RadioConfig, compute_radio_map
from sar_core.reachability import sample_destinations
from sar_core.scenario import load_scenario
from sar_core.world import build_world
from sar_planner.strategic_agent import StrategicAgent, StrategicConfig

PERF_SCENARIO = "2100mhz-30pct"
MISSION_SCENARIO = "900mhz-5pct"
# Episodes of the engine's timing run (a good fraction of a second), and the updates given
# to the plain-Python loop (a few seconds), as in benchmarks/bench_qlearning.py; the
# engine's figure is the best of its repeats.
ENGINE_EPISODES = 100_000
ENGINE_REPEATS = 3
PLAIN_UPDATES = 150_000
TRAIN_DESTINATIONS = 5
RADIO_REPEATS = 3
MISSION_TIMEOUT_S = 600.0
LATENCY_SCENARIO = "1800mhz-15pct"
LATENCY_DECISIONS = 300
LATENCY_SCRIPT = Path("benchmarks") / "bench_decision_latency.py"


def _strategic_task(agent: StrategicAgent, goal: tuple[int, int, int], episodes: int) -> tuple:
    """The arrays of ``episodes`` strategic episodes from take-off to ``goal`` (paper set-up, Q = 0)."""
    reward = agent.reward_table(goal)
    q = np.zeros(agent.next_state.shape, dtype=np.float32)
    starts = np.full(episodes, agent.takeoff_state, dtype=np.int32)
    goals = np.full(episodes, agent.grid.flat_index(goal), dtype=np.int32)
    config = StrategicConfig.paper(episodes=episodes)
    return q, agent.next_state, reward, agent.terminal, starts, goals, config.arrival_reward, config


def q_update_rates() -> dict[str, float]:
    """Q-updates/s of the engine and of the plain-Python loop, and their ratio.

    CPU time of this process (``time.process_time``), as benchmarks/bench_qlearning.py
    measures it: the updates one core does, which other processes competing for the cores
    inflate far less than wall time. The plain loop runs the first episodes of the same
    workload, up to about ``PLAIN_UPDATES`` updates.
    """
    world = build_world(load_scenario(PERF_SCENARIO).world)
    agent = StrategicAgent.from_world(world, StrategicConfig())
    goal = sample_destinations(world, 1, np.random.default_rng(0))[0]
    run_episodes(*_strategic_task(agent, goal, 10), seed=1)  # compile, or load the cache
    engine_s = float("inf")
    for _ in range(ENGINE_REPEATS):
        task = _strategic_task(agent, goal, ENGINE_EPISODES)
        t0 = time.process_time()
        engine = run_episodes(*task, seed=2)
        engine_s = min(engine_s, time.process_time() - t0)
    prefix = max(1, int(np.searchsorted(np.cumsum(engine.steps), PLAIN_UPDATES, side="right")))
    t0 = time.process_time()
    plain = plain_python_run_episodes(*_strategic_task(agent, goal, prefix), seed=2)
    plain_s = time.process_time() - t0
    engine_rate = engine.updates / engine_s
    plain_rate = plain.updates / plain_s
    return {
        "engine_updates_per_s": engine_rate, "engine_updates": float(engine.updates),
        "plain_python_updates_per_s": plain_rate, "plain_python_updates": float(plain.updates),
        "engine_over_plain": engine_rate / plain_rate,
    }


def train_times() -> dict[str, float]:
    """Seconds to train one destination with the tuned defaults (default grid, 30 % obstacles)."""
    world = build_world(load_scenario(PERF_SCENARIO).world)
    agent = StrategicAgent.from_world(world, StrategicConfig())
    goals = sample_destinations(world, TRAIN_DESTINATIONS + 1, np.random.default_rng(1), distinct=True)
    agent.train(goals[0])  # compile / load the kernels first
    times = [agent.train(g).train_time_s for g in goals[1:]]
    return {"train_one_destination_s_mean": float(np.mean(times)), "train_one_destination_s_max": max(times),
            "train_destinations": float(len(times)), "strategic_episodes": float(agent.config.episodes)}


def radio_map_time() -> dict[str, float]:
    """Median warm time of the SNR map of the 30 % world with its scenario's radio section."""
    scenario = load_scenario(PERF_SCENARIO)
    world = build_world(scenario.world)
    radio = scenario.section(RadioConfig, "radio.")
    compute_radio_map(world, radio)
    times = []
    for _ in range(RADIO_REPEATS):
        t0 = time.perf_counter()
        compute_radio_map(world, radio)
        times.append(time.perf_counter() - t0)
    return {"snr_map_s": statistics.median(times)}


def ros_suite_missing() -> str:
    """Why the end-to-end figures cannot be measured here ('' when they can)."""
    try:
        from sar_tools.mission_runner import MISSION_NODES, NodeStartError, find_executable
    except ImportError as error:
        return f"the ROS suite is not importable ({error})"
    for package, executable in MISSION_NODES:
        try:
            find_executable(package, executable)
        except NodeStartError as error:
            return str(error)
    return ""


def mission_time() -> dict[str, Any]:
    """Wall time of one ``sar-uav mission`` (default goal, default speed factor), or why not measured."""
    missing = ros_suite_missing()
    if missing:
        return {"mission_measured": False, "mission_note": missing}
    with tempfile.TemporaryDirectory(prefix="sar-bench-perf-") as tmp:
        report = Path(tmp) / "mission.json"
        command = [sys.executable, "-m", "sar_tools.cli", "mission", "--scenario", MISSION_SCENARIO,
                   "--json", str(report)]
        t0 = time.perf_counter()
        try:
            done = subprocess.run(
                command, capture_output=True, text=True, timeout=MISSION_TIMEOUT_S, check=False
            )
        except subprocess.TimeoutExpired:
            return {"mission_measured": False, "mission_note": f"no result within {MISSION_TIMEOUT_S:g} s"}
        wall_s = time.perf_counter() - t0
        if not report.is_file():
            tail = (done.stderr or done.stdout).strip().splitlines()[-1:] or [f"exit code {done.returncode}"]
            return {"mission_measured": False, "mission_note": f"sar-uav mission failed: {tail[0]}"}
        data = json.loads(report.read_text(encoding="utf-8"))
    return {
        "mission_measured": True, "mission_scenario": MISSION_SCENARIO,
        "mission_outcome": data.get("outcome", data.get("state", "")),
        "mission_wall_s": wall_s, "mission_wall_time_s": data.get("wall_time_s", {}),
    }


def _latency_script() -> Path | None:
    # The repository's benchmarks/ beside src/ (this file is src/sar_tools/sar_tools/ there,
    # also through the symlinked install).
    for parent in Path(__file__).resolve().parents:
        if (parent / LATENCY_SCRIPT).is_file():
            return parent / LATENCY_SCRIPT
    return None


def decision_latency() -> dict[str, Any]:
    """p50 / p99 of the pose -> setpoint latency in flight (ms), or why not measured."""
    missing = ros_suite_missing()
    script = _latency_script()
    if missing or script is None:
        return {"decision_latency_measured": False,
                "decision_latency_note": missing or f"{LATENCY_SCRIPT} not found (no source tree)"}
    spec = importlib.util.spec_from_file_location("bench_decision_latency", script)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    try:
        with tempfile.TemporaryDirectory(prefix="sar-bench-latency-") as logs, \
                contextlib.redirect_stdout(io.StringIO()):  # the script prints; --json must stay JSON
            latencies_s = module.measure_in_flight(LATENCY_SCENARIO, LATENCY_DECISIONS, Path(logs))
    except SystemExit as failure:  # the script's way to say a node died or was not ready
        return {"decision_latency_measured": False, "decision_latency_note": f"failed: {failure}"}
    p50, p99 = np.percentile(np.asarray(latencies_s) * 1e3, [50, 99])
    return {"decision_latency_measured": True, "decision_latency_scenario": LATENCY_SCENARIO,
            "decision_latency_samples": int(len(latencies_s)),
            "decision_latency_p50_ms": float(p50), "decision_latency_p99_ms": float(p99)}


def measure(with_mission: bool = True) -> dict[str, Any]:
    """Every figure of the module docstring, with the machine's core count."""
    figures: dict[str, Any] = {"cpu_count": os.cpu_count() or 0}
    figures.update(q_update_rates())
    figures.update(train_times())
    figures.update(radio_map_time())
    if with_mission:
        figures.update(mission_time())
        figures.update(decision_latency())
    else:
        skipped = "skipped (--no-mission)"
        figures.update({"mission_measured": False, "mission_note": skipped,
                        "decision_latency_measured": False, "decision_latency_note": skipped})
    return figures


def perf_table(figures: dict[str, Any]) -> str:
    """The figures as a markdown table for people."""
    rows = [
        ("machine cores", f"{figures['cpu_count']}"),
        ("Q-updates/s, numba engine (CPU time)", f"{figures['engine_updates_per_s'] / 1e6:.1f} M"),
        ("Q-updates/s, plain Python loop (CPU time)", f"{figures['plain_python_updates_per_s'] / 1e6:.3f} M"),
        ("engine / plain Python", f"{figures['engine_over_plain']:.0f} x"),
        ("train one destination (default grid, 30 %, tuned defaults)",
         f"{figures['train_one_destination_s_mean']:.2f} s mean, "
         f"{figures['train_one_destination_s_max']:.2f} s max "
         f"({figures['strategic_episodes']:.0f} episodes)"),
        ("SNR map (100 x 100 x 10, warm)", f"{figures['snr_map_s']:.3f} s"),
    ]
    if figures.get("mission_measured"):
        rows.append(("end-to-end mission wall time", f"{figures['mission_wall_s']:.1f} s "
                     f"({figures['mission_scenario']}, {figures['mission_outcome']})"))
    else:
        rows.append(("end-to-end mission wall time", f"not measured: {figures['mission_note']}"))
    if figures.get("decision_latency_measured"):
        p50, p99 = figures["decision_latency_p50_ms"], figures["decision_latency_p99_ms"]
        rows.append(("ROS decision latency p50 / p99 (pose -> setpoint, in flight)",
                     f"{p50:.2f} / {p99:.2f} ms ({figures['decision_latency_samples']} decisions, "
                     f"{figures['decision_latency_scenario']})"))
    else:
        rows.append(("ROS decision latency p50 / p99", f"not measured: {figures['decision_latency_note']}"))
    lines = ["| figure | value |", "|---|---|"] + [f"| {name} | {value} |" for name, value in rows]
    return "\n".join(lines) + "\n"
