"""Pair each ``link`` sample with the ``pose`` that carries the same stamp.

The simulator stamps a link sample with the stamp of the pose it was measured at, but the
two arrive on different topics, in either order (and best effort: either may be lost).
``StampPairer`` keeps the most recent unpaired ones of each kind, a bounded number, and
hands out a pair as soon as its second half arrives. A stamp pairs once: the recent paired
stamps are remembered (as many), so a pose or sample delivered twice is not a second pair.
Pure Python, no rclpy.
"""

from __future__ import annotations

from collections import OrderedDict
from typing import Generic, TypeVar

from sar_core.errors import ConfigError

A = TypeVar("A")
B = TypeVar("B")


class StampPairer(Generic[A, B]):
    """Matches ``A`` items (poses) and ``B`` items (link samples) by integer stamp."""

    def __init__(self, window: int) -> None:
        if isinstance(window, bool) or not isinstance(window, int) or window < 1:
            raise ConfigError("window", window, "a whole number >= 1")
        self.window = window
        self._a: OrderedDict[int, A] = OrderedDict()
        self._b: OrderedDict[int, B] = OrderedDict()
        self._paired: OrderedDict[int, None] = OrderedDict()

    def add_a(self, stamp_ns: int, item: A) -> tuple[A, B] | None:
        """Add an ``A``; return the pair if the ``B`` of that stamp is already here."""
        if stamp_ns in self._paired:
            return None
        if stamp_ns in self._b:
            self._keep(self._paired, stamp_ns, None)
            return item, self._b.pop(stamp_ns)
        self._keep(self._a, stamp_ns, item)
        return None

    def add_b(self, stamp_ns: int, item: B) -> tuple[A, B] | None:
        """Add a ``B``; return the pair if the ``A`` of that stamp is already here."""
        if stamp_ns in self._paired:
            return None
        if stamp_ns in self._a:
            self._keep(self._paired, stamp_ns, None)
            return self._a.pop(stamp_ns), item
        self._keep(self._b, stamp_ns, item)
        return None

    def _keep(self, store: OrderedDict[int, object], stamp_ns: int, item: object) -> None:
        store[stamp_ns] = item
        while len(store) > self.window:
            store.popitem(last=False)

    @property
    def unpaired(self) -> tuple[int, int]:
        """(A items, B items) waiting for their other half."""
        return len(self._a), len(self._b)
