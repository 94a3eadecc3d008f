"""Division of a search area among UAVs: contiguous parts, balanced work."""

from __future__ import annotations

import numpy as np
import pytest
from sar_search.division import components, divide, geodesic_steps


def _l_shape(nx: int = 40, ny: int = 40) -> np.ndarray:
    area = np.zeros((nx, ny), dtype=bool)
    area[:, :12] = True
    area[:14, :] = True
    return area


@pytest.mark.parametrize(("n", "seed"), [(2, 0), (3, 1), (4, 2)])
def test_parts_are_contiguous_and_balanced_from_one_take_off_point(n: int, seed: int) -> None:
    area = _l_shape()
    work = area.copy()
    work[20:24, 2:6] = False  # an obstacle block: area, but no work
    owner = divide(area, work, [(0.0, 0.0)] * n, [1.0] * n, np.random.default_rng(seed))
    assert set(np.unique(owner[area])) == set(range(n))
    assert (owner[~area] == -1).all()
    counts = np.array([(work & (owner == r)).sum() for r in range(n)])
    assert counts.max() - counts.min() <= max(2, 0.01 * work.sum())
    for r in range(n):
        assert len(components(owner == r)) == 1, f"part {r} is not 4-connected"


def test_shares_follow_the_usable_flight_time() -> None:
    area = np.ones((30, 30), dtype=bool)
    owner = divide(area, area, [(0.0, 0.0), (29.0, 29.0)], [2.0, 1.0], np.random.default_rng(0))
    counts = np.array([(owner == r).sum() for r in range(2)])
    assert counts[0] == pytest.approx(600, abs=3) and counts[1] == pytest.approx(300, abs=3)
    # Each UAV gets the part nearer its take-off.
    assert owner[0, 0] == 0 and owner[29, 29] == 1


def test_geodesic_steps_go_round_a_wall() -> None:
    mask = np.ones((5, 5), dtype=bool)
    mask[2, :4] = False
    d = geodesic_steps(mask, (0, 0))
    assert d[4, 0] == 4 + 2 * 4  # up the side, along the gap at the top, back down
