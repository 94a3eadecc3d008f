"""CPU time of a node process (user + sys seconds) from ``/proc/<pid>/stat``.

What a companion computer pays for a node: read for each node process at the end of a mission
(the mission report) or around a measurement (benchmarks/bench_decision_latency.py). Threads
are included (the trainings run on worker threads); children are not (nodes have none).
"""

from __future__ import annotations

import math
import os
from pathlib import Path

CLOCK_TICKS_PER_S = os.sysconf("SC_CLK_TCK")


def cpu_seconds(pid: int) -> float:
    """utime + stime of process ``pid`` so far, s; NaN once it is gone (or not on Linux)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return math.nan
    # The command name (field 2) is in parentheses and may hold spaces: split after it.
    fields = stat[stat.rindex(")") + 2:].split()
    return (int(fields[11]) + int(fields[12])) / CLOCK_TICKS_PER_S


def per_flight_minute(cpu_s: float, sim_s: float) -> float:
    """CPU seconds per minute of simulated flight (NaN without flight time)."""
    return cpu_s / (sim_s / 60.0) if sim_s > 0 else math.nan


def share_of_one_core_at_speed_factor_1(cpu_s: float, sim_s: float) -> float:
    """The share of one core the node would take flying in real time: CPU seconds per sim second
    (at speed factor f the same flight is f times shorter in wall time, the work the same)."""
    return cpu_s / sim_s if sim_s > 0 else math.nan


def cpu_report(cpu_s: dict[str, float], flight_time_sim_s: float) -> dict[str, object]:
    """The mission report's ``cpu``: each node process's CPU seconds over its life (start-up
    training included; a restarted node's earlier lives are not), their sum, and the sum per
    minute of simulated flight and as the share of one core at speed factor 1."""
    known = {name: round(s, 3) for name, s in cpu_s.items() if math.isfinite(s)}
    total = sum(known.values())
    share = share_of_one_core_at_speed_factor_1(total, flight_time_sim_s)
    return {
        "per_node_s": known, "stack_s": round(total, 3),
        "per_flight_minute_s": _rounded(per_flight_minute(total, flight_time_sim_s), 3),
        "share_of_one_core_at_speed_factor_1": _rounded(share, 4),
    }


def _rounded(value: float, digits: int) -> float | None:
    """``value`` rounded, None when not finite (JSON has no NaN)."""
    return round(value, digits) if math.isfinite(value) else None


def cpu_line(cpu: dict[str, object]) -> str:
    """One line of the mission summary for ``cpu_report``'s figures."""
    nodes = ", ".join(f"{name} {s:.2f} s" for name, s in cpu["per_node_s"].items())  # type: ignore[attr-defined]
    line = f"  cpu            {nodes}; stack {cpu['stack_s']:.2f} s (user + sys)"
    if cpu["per_flight_minute_s"] is None:
        return line
    return (f"{line}, {cpu['per_flight_minute_s']:.2f} s per flight minute "
            f"({cpu['share_of_one_core_at_speed_factor_1']:.1%} of one core at speed factor 1)")
