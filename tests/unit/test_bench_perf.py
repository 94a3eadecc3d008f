"""``sar-uav bench perf``: the figures it reports exist and are sane (never their size)."""

from __future__ import annotations

import json
import os

import pytest
from sar_tools.cli import main

from sar_tools import bench_perf


def test_perf_json_without_mission(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "perf", "--json", "--no-mission"]) == 0
    figures = json.loads(capsys.readouterr().out)
    assert figures["cpu_count"] == os.cpu_count()
    for key in ("engine_updates_per_s", "plain_python_updates_per_s", "engine_over_plain",
                "train_one_destination_s_mean", "train_one_destination_s_max", "snr_map_s"):
        assert figures[key] > 0, key
    assert figures["engine_over_plain"] == pytest.approx(
        figures["engine_updates_per_s"] / figures["plain_python_updates_per_s"]
    )
    assert figures["plain_python_updates"] <= bench_perf.PLAIN_UPDATES
    assert figures["train_one_destination_s_max"] >= figures["train_one_destination_s_mean"]
    assert figures["mission_measured"] is False and "skipped" in figures["mission_note"]
    assert figures["decision_latency_measured"] is False


def test_perf_table_states_cores_and_what_was_not_measured() -> None:
    figures = {
        "cpu_count": 2, "engine_updates_per_s": 3e7, "plain_python_updates_per_s": 1.5e5,
        "engine_over_plain": 200.0, "train_one_destination_s_mean": 0.4, "train_one_destination_s_max": 0.9,
        "strategic_episodes": 100_000.0, "snr_map_s": 0.2, "mission_measured": False,
        "mission_note": "package 'sar_sim' not found", "decision_latency_note": "none yet",
    }
    table = bench_perf.perf_table(figures)
    assert "| machine cores | 2 |" in table
    assert "30.0 M" in table and "0.150 M" in table and "200 x" in table
    assert "not measured: package 'sar_sim' not found" in table
    assert "p50 / p99 | not measured: none yet" in table
    measured = bench_perf.perf_table({**figures, "mission_measured": True, "mission_wall_s": 36.6,
                                      "mission_scenario": "900mhz-5pct", "mission_outcome": "arrived"})
    assert "36.6 s (900mhz-5pct, arrived)" in measured
