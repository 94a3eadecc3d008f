"""Sim time at any wall-clock instant, from the ``/clock`` samples (pure, no rclpy).

``/clock`` ticks once per pose (10 Hz of sim time), far coarser than the link's delays (tens of
ms), so a node that schedules or measures in sim time interpolates: from the newest sample on at
the sim-per-wall rate measured over the last ``rate_window_ns`` of wall time, never beyond the
next tick (a stalled simulator does not let time run on). A clock that goes back (the simulator
restarted) starts the estimate over.
"""

from __future__ import annotations

from collections import deque


class SimClock:
    """``now_ns(wall_ns)`` from ``on_clock(sim_ns, wall_ns)`` samples; wall = the receive time."""

    def __init__(self, rate_window_ns: int = 250_000_000) -> None:
        self.rate_window_ns = rate_window_ns
        self._samples: deque[tuple[int, int]] = deque()
        self._tick_ns = 0
        self.rate = 0.0
        """Sim seconds per wall second (0 until two samples ``rate_window_ns`` apart)."""

    def on_clock(self, sim_ns: int, wall_ns: int) -> None:
        if self._samples and sim_ns < self._samples[-1][0]:
            self._samples.clear()
            self.rate, self._tick_ns = 0.0, 0
        if self._samples:
            self._tick_ns = sim_ns - self._samples[-1][0] or self._tick_ns
        self._samples.append((sim_ns, wall_ns))
        while len(self._samples) > 2 and wall_ns - self._samples[1][1] >= self.rate_window_ns:
            self._samples.popleft()
        old_sim, old_wall = self._samples[0]
        if wall_ns - old_wall >= self.rate_window_ns:
            self.rate = (sim_ns - old_sim) / (wall_ns - old_wall)

    @property
    def started(self) -> bool:
        return bool(self._samples)

    def now_ns(self, wall_ns: int) -> int | None:
        """Sim time at ``wall_ns``, or None before the first sample.

        From the newest sample received at or before ``wall_ns``: a message received just before
        a tick but taken after it (callbacks run late, in turn) is timed by the tick before."""
        if not self._samples:
            return None
        sim_ns, at_wall_ns = next((s for s in reversed(self._samples) if s[1] <= wall_ns), self._samples[0])
        ahead = max(0.0, (wall_ns - at_wall_ns) * self.rate)
        return sim_ns + int(min(ahead, self._tick_ns))

    def wall_wait_ns(self, sim_wait_ns: int) -> int | None:
        """Wall time for ``sim_wait_ns`` of sim time to pass (None while the rate is unknown)."""
        return round(sim_wait_ns / self.rate) if self.rate > 0.0 else None
