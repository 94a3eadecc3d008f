"""What the ground received during a flight, as the mission report gives it (pure, no rclpy).

``GroundReception`` is fed, at the ground station, the stand-in telemetry frames (seq, stamp),
each pose's stamp and the wall time DDS received it, and the ``/clock`` samples (sim time, the
wall time DDS received them), between ``start`` and ``stop`` (sim times of the flight's start
and end). A pose's age is the sim time at its reception, interpolated between the clock samples
received around it, minus its stamp; it is computed in ``summary``, once every sample is in, so
that a clock callback that runs late (another thread, a loaded machine) cannot skew it.
``summary`` gives:

* ``telemetry_delivered_pct``: frames stamped in the flight's span that arrived, of those sent
  (one per period, from the schedule);
* ``longest_gap_s``: the longest span of sim time without an arriving frame, the flight's ends
  included (the operator's longest blackout);
* ``pose_age_ms_p50`` / ``_p99``: how old the poses the operator saw were.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

NS_PER_S = 1_000_000_000
CLOCK_SAMPLES_BEFORE = 10


class GroundReception:
    def __init__(self) -> None:
        self.recording = False
        self.start_ns: int | None = None
        self.stop_ns: int | None = None
        self._frames: dict[int, int] = {}
        self._poses: list[tuple[int, int]] = []          # (stamp, received wall), ns
        self._clock: list[tuple[int, int]] = []          # (sim, received wall), ns

    def start(self, sim_ns: int) -> None:
        self.recording, self.start_ns, self.stop_ns = True, int(sim_ns), None
        # A pose received just after the start is timed by the clock samples just before it.
        self._clock = self._clock[-CLOCK_SAMPLES_BEFORE:]

    def stop(self, sim_ns: int) -> None:
        if self.recording:
            self.recording, self.stop_ns = False, int(sim_ns)

    def on_frame(self, seq: int, stamp_ns: int) -> None:
        if self.recording:
            self._frames[int(seq)] = int(stamp_ns)

    def on_clock(self, sim_ns: int, wall_ns: int) -> None:
        if self._clock and sim_ns < self._clock[-1][0]:
            self._clock.clear()   # the simulator restarted: its old time line means nothing now
        self._clock.append((int(sim_ns), int(wall_ns)))
        if not self.recording and self.stop_ns is None:
            self._clock = self._clock[-CLOCK_SAMPLES_BEFORE:]

    def on_pose(self, stamp_ns: int, received_wall_ns: int) -> None:
        if self.recording:
            self._poses.append((int(stamp_ns), int(received_wall_ns)))

    def pose_ages_ms(self) -> npt.NDArray[np.float64]:
        """Age of each recorded pose at its reception, sim ms (empty without two clock samples)."""
        if len(self._clock) < 2 or not self._poses:
            return np.empty(0)
        clock = np.asarray(self._clock, dtype=np.float64)
        poses = np.asarray(self._poses, dtype=np.float64)
        sim_at = np.interp(poses[:, 1], clock[:, 1], clock[:, 0])
        return (sim_at - poses[:, 0]) / 1e6

    def summary(self, period_ns: int) -> dict[str, float | int | None]:
        """The four report figures plus their counts; None for a figure with nothing to go on."""
        start, stop = self.start_ns, self.stop_ns
        result: dict[str, float | int | None] = {
            "telemetry_delivered_pct": None, "longest_gap_s": None, "pose_age_ms_p50": None,
            "pose_age_ms_p99": None, "telemetry_sent": 0, "telemetry_received": 0,
            "poses_received": len(self._poses),
            "span_sim_s": None if start is None or stop is None else round((stop - start) / NS_PER_S, 3),
        }
        ages = self.pose_ages_ms()
        if ages.size:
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
