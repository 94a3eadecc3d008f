"""The sweeps' predecessor index (a counting sort) against a plain argsort of the moves."""

from __future__ import annotations

import numpy as np
from sar_coverage.sweeping import predecessor_index


def test_predecessor_index_lists_every_move_into_each_state_in_order() -> None:
    rng = np.random.default_rng(5)
    next_state = rng.integers(0, 40, size=(40, 6)).astype(np.int32)
    source_ok = rng.random(40) < 0.7
    ptr, pairs = predecessor_index(next_state, source_ok)
    assert pairs.dtype == np.int32 and ptr.shape == (41,)
    flat = np.arange(next_state.size)
    keep = np.repeat(source_ok, 6)
    target, pair = next_state.ravel()[keep], flat[keep]
    order = np.argsort(target, kind="stable")
    assert (pairs == pair[order]).all()
    assert (ptr == np.searchsorted(target[order], np.arange(41))).all()
