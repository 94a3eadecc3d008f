"""CPU seconds of a process from /proc, and the mission report's cpu figures."""

from __future__ import annotations

import math
import os
import time

from sar_tools.node_cpu import cpu_line, cpu_report, cpu_seconds


def test_cpu_seconds_grow_with_the_work_done_and_are_nan_once_gone() -> None:
    before = cpu_seconds(os.getpid())
    end = time.process_time() + 0.05
    while time.process_time() < end:
        pass
    assert cpu_seconds(os.getpid()) >= before + 0.03
    assert math.isnan(cpu_seconds(2**22 + 7))           # above pid_max: never a process


def test_cpu_report_sums_the_nodes_per_flight_minute() -> None:
    report = cpu_report({"uav_sim": 1.0, "arbiter": 2.0, "gone": math.nan}, 120.0)
    assert report == {"per_node_s": {"uav_sim": 1.0, "arbiter": 2.0}, "stack_s": 3.0,
                      "per_flight_minute_s": 1.5, "share_of_one_core_at_speed_factor_1": 0.025}
    assert "stack 3.00 s" in cpu_line(report) and "2.5% of one core" in cpu_line(report)
    assert cpu_report({"uav_sim": 1.0}, 0.0)["per_flight_minute_s"] is None
