"""Outage stretches of one UAV's link, counted from its measured samples (no rclpy).

The link-loss failsafe of a real autopilot (ArduPilot's FS_GCS, PX4's COM_DL_LOSS_T) fires
when the ground link has been lost for longer than a timeout: here a *failsafe event* is a
continuous stretch of samples below the outage threshold (SNR, or SINR in a network:
``sar_core.link_quality``) that lasts longer than
``link_loss_timeout_s`` of flight time (sim time, from the samples' stamps). The search keeps
counting them itself, from the ``link`` topic, until the simulator's own failsafe
(``sim.link_loss_timeout_s``, issue 13) lands.
"""

from __future__ import annotations

from dataclasses import dataclass

NS_PER_S = 1_000_000_000


@dataclass
class OutageCounter:
    """Outage stretches of one link: ``add`` each sample in stamp order.

    A stretch starts at the first sample below ``snr_threshold_db`` and ends at the next
    sample at or above it; its length is the time between those two stamps (a stretch still
    open counts up to its newest sample). ``failsafe_events`` counts each stretch once, when it
    passes ``link_loss_timeout_s``.
    """

    snr_threshold_db: float
    link_loss_timeout_s: float
    failsafe_events: int = 0
    longest_outage_s: float = 0.0
    outage_samples: int = 0
    samples: int = 0
    _start_ns: int | None = None
    _counted: bool = False
    _last_ns: int | None = None

    def __post_init__(self) -> None:
        if not self.link_loss_timeout_s > 0.0:
            raise ValueError("link_loss_timeout_s must be a positive number of seconds")

    @property
    def in_outage(self) -> bool:
        return self._start_ns is not None

    def add(self, stamp_ns: int, snr_db: float) -> bool:
        """Take one sample; True if it is in coverage (SNR at or above the threshold)."""
        covered = snr_db >= self.snr_threshold_db
        if self._last_ns is not None and stamp_ns <= self._last_ns:
            return covered   # stale or repeated: no time passes
        self._last_ns = stamp_ns
        self.samples += 1
        if covered:
            if self._start_ns is not None:
                self._extend(stamp_ns)
            self._start_ns, self._counted = None, False
            return True
        self.outage_samples += 1
        if self._start_ns is None:
            self._start_ns = stamp_ns
        self._extend(stamp_ns)
        return False

    def _extend(self, stamp_ns: int) -> None:
        assert self._start_ns is not None
        length_s = (stamp_ns - self._start_ns) / NS_PER_S
        self.longest_outage_s = max(self.longest_outage_s, length_s)
        if length_s > self.link_loss_timeout_s and not self._counted:
            self.failsafe_events += 1
            self._counted = True
