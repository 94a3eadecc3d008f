"""What the ground received during a flight, as the mission report gives it (pure, no rclpy).

``GroundReception`` is fed, at the ground station, the stand-in telemetry frames (seq, stamp)
and the age of each pose when it arrived (sim time at arrival minus its stamp), between
``start`` and ``stop`` (sim times of the flight's start and end). ``summary`` gives:

* ``telemetry_delivered_pct``: frames stamped in the flight's span that arrived, of those sent
  (one per period, from the schedule);
* ``longest_gap_s``: the longest span of sim time without an arriving frame, the flight's ends
  included (the operator's longest blackout);
* ``pose_age_ms_p50`` / ``_p99``: how old the poses the operator saw were.
"""

from __future__ import annotations

import math

import numpy as np

NS_PER_S = 1_000_000_000


class GroundReception:
    def __init__(self) -> None:
        self.recording = False
        self.start_ns: int | None = None
        self.stop_ns: int | None = None
        self._frames: dict[int, int] = {}
        self._pose_ages_ms: list[float] = []

    def start(self, sim_ns: int) -> None:
        self.recording, self.start_ns, self.stop_ns = True, int(sim_ns), None

    def stop(self, sim_ns: int) -> None:
        if self.recording:
            self.recording, self.stop_ns = False, int(sim_ns)

    def on_frame(self, seq: int, stamp_ns: int) -> None:
        if self.recording:
            self._frames[int(seq)] = int(stamp_ns)

    def on_pose_age(self, age_ms: float) -> None:
        if self.recording and math.isfinite(age_ms):
            self._pose_ages_ms.append(float(age_ms))

    def summary(self, period_ns: int) -> dict[str, float | int | None]:
        """The four report figures plus their counts; None for a figure with nothing to go on."""
        start, stop = self.start_ns, self.stop_ns
        result: dict[str, float | int | None] = {
            "telemetry_delivered_pct": None, "longest_gap_s": None, "pose_age_ms_p50": None,
            "pose_age_ms_p99": None, "telemetry_sent": 0, "telemetry_received": 0,
            "poses_received": len(self._pose_ages_ms),
        }
        if self._pose_ages_ms:
            ages = np.asarray(self._pose_ages_ms)
            result["pose_age_ms_p50"] = round(float(np.percentile(ages, 50)), 3)
            result["pose_age_ms_p99"] = round(float(np.percentile(ages, 99)), 3)
        if start is None or stop is None or stop < start or period_ns <= 0:
            return result
        sent = stop // period_ns - math.ceil(start / period_ns) + 1
        stamps = sorted(s for s in self._frames.values() if start <= s <= stop)
        result["telemetry_sent"], result["telemetry_received"] = sent, len(stamps)
        if sent > 0:
            result["telemetry_delivered_pct"] = round(100.0 * len(stamps) / sent, 3)
        edges = np.asarray([start, *stamps, stop], dtype=np.int64)
        result["longest_gap_s"] = round(float(np.diff(edges).max()) / NS_PER_S, 3)
        return result
