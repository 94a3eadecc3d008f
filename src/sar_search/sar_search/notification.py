"""The hidden target, its detection and the operator's notification (no rclpy).

The person is at one searchable ground column drawn from a seeded generator. The UAV whose
camera sees that column (``sar_search.plan.seen_columns`` of the cell it entered) detects it at
that moment; the operator learns of it only through that UAV's link: at once when the UAV is in
coverage, otherwise at its first link sample back in coverage (the report is queued on board
until then). Times are sim nanoseconds, as stamped on the poses and link samples.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

Column = tuple[int, int]


def place_target(searchable: npt.NDArray[np.bool_], rng: np.random.Generator) -> Column:
    """A column drawn uniformly among the ``searchable`` ones (raises ValueError if there is none)."""
    columns = np.argwhere(searchable)
    if columns.shape[0] == 0:
        raise ValueError("the area has no searchable column to hide the target in")
    i, j = columns[int(rng.integers(columns.shape[0]))]
    return int(i), int(j)


@dataclass
class TargetWatch:
    """Who detected the target and when, and when the operator was told.

    ``detect`` is called with every UAV's newly seen columns; ``link`` with every link sample
    of every UAV (``in_coverage`` against the threshold). The first detection counts; the
    notification goes out on the detecting UAV's first sample in coverage at or after it.
    """

    column: Column
    detected_by: int | None = None
    detection_ns: int | None = None
    notification_ns: int | None = None
    _covered: dict[int, bool] | None = None

    def __post_init__(self) -> None:
        self._covered = {}

    @property
    def pending(self) -> bool:
        """Detected, but the operator does not know yet (the report waits on board)."""
        return self.detected_by is not None and self.notification_ns is None

    def detect(self, uav: int, seen_now: npt.NDArray[np.bool_], stamp_ns: int) -> bool:
        """True if this call is the detection (``seen_now`` holds the target column)."""
        if self.detected_by is not None or not bool(seen_now[self.column]):
            return False
        self.detected_by, self.detection_ns = uav, stamp_ns
        assert self._covered is not None
        if self._covered.get(uav, False):
            self.notification_ns = stamp_ns
        return True

    def link(self, uav: int, stamp_ns: int, in_coverage: bool) -> bool:
        """Take one link sample; True if it carries the queued report to the operator now."""
        assert self._covered is not None
        self._covered[uav] = in_coverage
        if self.pending and uav == self.detected_by and in_coverage and stamp_ns >= (self.detection_ns or 0):
            self.notification_ns = stamp_ns
            return True
        return False
