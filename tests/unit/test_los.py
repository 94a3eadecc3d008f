"""Geometric line of sight (3-D DDA through the occupied grid) on hand-built grids."""

from __future__ import annotations

import numpy as np
import pytest
from sar_core.errors import ConfigError
from sar_core.los import has_line_of_sight, los_map

CELL_M = 10.0


def empty(nx: int = 20, ny: int = 20, nz: int = 10) -> np.ndarray:
    return np.zeros((nx, ny, nz), dtype=bool)


def test_clear_line_is_los():
    occ = empty()
    assert has_line_of_sight(occ, CELL_M, [15.0, 15.0, 65.0], [185.0, 135.0, 5.0])
    assert los_map(occ, CELL_M, [100.0, 100.0, 60.0]).all()


def test_a_wall_blocks_the_cells_behind_it():
    occ = empty()
    occ[12, :, :6] = True  # a wall 60 m high between x = 120 m and 130 m
    los = los_map(occ, CELL_M, [55.0, 105.0, 45.0])
    assert not los[12, :, :6].any()          # the wall itself is solid: False
    assert los[11].all()                     # in front of the wall: clear
    assert not los[15, 10, :5].any()         # behind it, low: blocked
    assert los[15, 10, 8:].all()             # behind it, above the line over the wall top: clear
    # The ray from z 45 m to the centre of (15, 10, 6) at z 65 m crosses x 120..130 m at z 54.6..58.2 m.
    assert not los[15, 10, 6]


def test_end_cell_and_start_cell_are_excluded():
    occ = empty()
    occ[5, 5, 0] = True
    assert has_line_of_sight(occ, CELL_M, [15.0, 15.0, 65.0], [55.0, 55.0, 5.0])  # the solid end cell
    assert has_line_of_sight(occ, CELL_M, [55.0, 55.0, 5.0], [155.0, 155.0, 65.0])  # the solid start cell


def test_terrain_below_the_ray_blocks_a_valley():
    occ = empty()
    occ[:, :, 0] = True
    occ[8:12, :, :4] = True   # a ridge 40 m high across the region
    assert not has_line_of_sight(occ, CELL_M, [25.0, 100.0, 25.0], [175.0, 100.0, 15.0])
    assert has_line_of_sight(occ, CELL_M, [25.0, 100.0, 85.0], [175.0, 100.0, 75.0])


def test_below_datum_and_above_ceiling():
    occ = empty(nz=5)
    # A segment dipping below z = 0 cannot happen between centres, but an antenna under the datum
    # would see nothing: every cell below 0 counts as solid.
    assert not has_line_of_sight(occ, CELL_M, [5.0, 5.0, -25.0], [105.0, 5.0, 5.0])
    # Above the 50 m ceiling a column whose top cell is solid continues upwards ...
    occ[10, :, :] = True
    assert not has_line_of_sight(occ, CELL_M, [55.0, 55.0, 80.0], [155.0, 55.0, 45.0])
    # ... and a column below the ceiling does not block a ray that passes above it.
    occ[10, :, 4] = False
    assert has_line_of_sight(occ, CELL_M, [55.0, 55.0, 80.0], [155.0, 55.0, 45.0])


def test_diagonal_corner_and_axis_rays():
    occ = empty()
    occ[10, 10, 3] = True
    assert not has_line_of_sight(occ, CELL_M, [55.0, 55.0, 35.0], [155.0, 155.0, 35.0])   # through the centre
    assert has_line_of_sight(occ, CELL_M, [55.0, 67.0, 35.0], [155.0, 167.0, 35.0])       # passes beside it
    assert not has_line_of_sight(occ, CELL_M, [105.0, 105.0, 95.0], [105.0, 105.0, 5.0])  # vertical
    assert has_line_of_sight(occ, CELL_M, [105.0, 105.0, 95.0], [105.0, 105.0, 45.0])


def test_los_map_is_false_in_solid_cells_and_matches_single_rays():
    rng = np.random.default_rng(3)
    occ = rng.random((12, 9, 6)) < 0.15
    bs = [61.0, 43.0, 57.0]
    los = los_map(occ, CELL_M, bs)
    assert not los[occ].any()
    for cell in zip(*np.nonzero(~occ), strict=True):
        end = (np.array(cell) + 0.5) * CELL_M
        assert los[cell] == has_line_of_sight(occ, CELL_M, bs, end)


@pytest.mark.parametrize(
    "occupied, cell_m, point, field",
    [
        (np.zeros((4, 4), bool), 10.0, [5.0, 5.0, 5.0], "occupied"),
        (np.zeros((4, 4, 4), bool), 0.0, [5.0, 5.0, 5.0], "cell_size_m"),
        (np.zeros((4, 4, 4), bool), 10.0, [45.0, 5.0, 5.0], "bs_position_m"),
        (np.zeros((4, 4, 4), bool), 10.0, [5.0, float("nan"), 5.0], "bs_position_m"),
    ],
)
def test_bad_input(occupied, cell_m, point, field):
    with pytest.raises(ConfigError, match=field):
        los_map(occupied, cell_m, point)
