"""The arbiter's world markers: every cell of a small world, a bounded number of a large one."""

from __future__ import annotations

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from sar_arbiter.markers import thinned, world_markers
from sar_core.world import WorldConfig, build_world


@pytest.mark.parametrize(("n", "max_cells", "expected"), [(10, 0, 10), (10, 10, 10), (10, 9, 5), (10, 3, 3),
                                                         (1000, 7, 7)])
def test_thinned_keeps_at_most_max_cells_at_a_regular_stride(n: int, max_cells: int, expected: int) -> None:
    cells = np.arange(3 * n).reshape(n, 3)
    kept = thinned(cells, max_cells)
    assert kept.shape == (expected, 3)
    assert (kept[0] == cells[0]).all()
    assert len(set(np.diff(kept[:, 0]).tolist())) <= 1


def test_world_markers_are_thinned_to_marker_max_cells() -> None:
    world = build_world(WorldConfig(size_x_m=200.0, size_y_m=200.0, max_altitude_m=50.0, cell_size_m=10.0,
                                    obstacle_density=0.3, bs_xy_m=(100.0, 100.0), takeoff_xy_m=(15.0, 15.0)))
    snr_db = np.zeros(world.shape)      # every free cell below the threshold: in outage
    every = {m.ns: len(m.points) for m in world_markers(Time(), world, snr_db, 10.0).markers}
    capped = {m.ns: len(m.points) for m in world_markers(Time(), world, snr_db, 10.0, max_cells=50).markers}
    assert every["coverage_holes"] == int((~world.occupied).sum()) > 50
    assert every["obstacles"] > 50
    assert all(capped[ns] <= 50 for ns in ("obstacles", "terrain", "coverage_holes"))
    assert capped["coverage_holes"] > 25
