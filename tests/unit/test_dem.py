"""DEM loading (.npy and ESRI ASCII grid), NODATA filling, resampling onto the grid, bad files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from sar_core.dem import fill_nodata, load_dem, relative_ground_m
from sar_core.errors import ConfigError
from sar_core.world import WorldConfig, build_world

ASC_HEADER = "ncols 3\nnrows 2\nxllcorner 0.0\nyllcorner 0.0\ncellsize 10.0\nNODATA_value -9999\n"


def write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def tiny_config(dem: Path, nx: int = 2, ny: int = 2) -> WorldConfig:
    return WorldConfig(size_x_m=10.0 * nx, size_y_m=10.0 * ny, max_altitude_m=30.0, cell_size_m=10.0,
                       min_agl_m=0.0, takeoff_xy_m=[5.0, 5.0], bs_xy_m=[15.0, 15.0], obstacle_density=0.0,
                       dem_path=str(dem))


def test_npy_dem_is_indexed_x_then_y_and_made_relative_to_its_minimum(tmp_path: Path) -> None:
    dem = tmp_path / "dem.npy"
    np.save(dem, np.array([[100.0, 125.0], [112.0, 103.0]]))
    world = build_world(tiny_config(dem))
    assert world.ground_height_m.tolist() == [[0.0, 25.0], [12.0, 3.0]]
    # Centres at 5, 15, 25 m: solid where below the ground.
    assert world.occupied.tolist() == [[[False, False, False], [True, True, False]],
                                       [[True, False, False], [False, False, False]]]
    assert world.takeoff_cell == (0, 0, 0)
    assert world.bs_position_m.tolist() == [15.0, 15.0, 63.0]


def test_npy_dem_is_resampled_bilinearly_to_the_grid(tmp_path: Path) -> None:
    dem = tmp_path / "dem.npy"
    np.save(dem, np.array([[100, 110], [120, 130]], dtype=np.int16))
    ground = relative_ground_m(dem, (4, 4))
    assert np.array_equal(ground, np.array([0.0, 5.0, 15.0, 20.0])[:, None] + np.array([0.0, 2.5, 7.5, 10.0]))


def test_asc_row_zero_is_the_north_edge(tmp_path: Path) -> None:
    path = write(tmp_path / "dem.asc", ASC_HEADER + "1 2 3\n4 5 6\n")
    # [x, y]: x runs along a row (west to east), y from the last row (south) to the first (north).
    assert load_dem(path).tolist() == [[4.0, 1.0], [5.0, 2.0], [6.0, 3.0]]


def test_asc_accepts_cell_centre_origin_and_any_key_case(tmp_path: Path) -> None:
    text = "NCOLS 2\nNROWS 2\nXLLCENTER 5\nYLLCENTER 5\nCELLSIZE 10\n7 8\n9 10\n"
    assert load_dem(write(tmp_path / "c.asc", text)).tolist() == [[9.0, 7.0], [10.0, 8.0]]


def test_asc_nodata_is_filled_from_valid_neighbours(tmp_path: Path) -> None:
    path = write(tmp_path / "hole.asc", ASC_HEADER + "1 -9999 3\n4 5 6\n")
    # The hole at the north-middle touches 1 (west), 3 (east) and 5 (south): mean 3.
    assert load_dem(path).tolist() == [[4.0, 1.0], [5.0, 3.0], [6.0, 3.0]]


def test_fill_nodata_grows_inwards_over_several_passes() -> None:
    values = np.full((1, 4), np.nan)
    values[0, 0] = 8.0
    assert fill_nodata(values).tolist() == [[8.0, 8.0, 8.0, 8.0]]


def test_asc_world_builds_with_the_resampled_relative_ground(tmp_path: Path) -> None:
    path = write(tmp_path / "dem.asc", ASC_HEADER + "11 12 13\n14 15 16\n")
    world = build_world(tiny_config(path, nx=3, ny=2))
    assert world.ground_height_m.tolist() == [[3.0, 0.0], [4.0, 1.0], [5.0, 2.0]]


def bad_npy(tmp_path: Path, array: np.ndarray) -> Path:
    path = tmp_path / "bad.npy"
    np.save(path, array, allow_pickle=True)
    return path


@pytest.mark.parametrize(
    ("make", "reason"),
    [
        (lambda d: bad_npy(d, np.arange(5.0)), "shape (5,) is not 2-D"),
        (lambda d: bad_npy(d, np.zeros((2, 2, 2))), "shape (2, 2, 2) is not 2-D"),
        (lambda d: bad_npy(d, np.zeros((1, 5))), "shape (1, 5) is not 2-D of at least 2 x 2"),
        (lambda d: bad_npy(d, np.array([[0.0, np.nan], [1.0, 2.0]])), "1 non-finite values"),
        (lambda d: bad_npy(d, np.array([[0.0, np.inf], [-np.inf, 2.0]])), "2 non-finite values"),
        (lambda d: bad_npy(d, np.array([["a", "b"], ["c", "d"]])), "not a numeric array"),
        (lambda d: bad_npy(d, np.array([[{}, {}], [{}, {}]], dtype=object)), "cannot read"),
        (lambda d: write(d / "text.npy", "not numpy"), "cannot read"),
        (lambda d: d / "missing.npy", "cannot read"),
        (lambda d: d / "missing.asc", "cannot read"),
        (lambda d: write(d / "dem.png", "x"), "unknown extension '.png'"),
        (lambda d: write(d / "dem", "x"), "unknown extension '(none)'"),
        (lambda d: write(d / "a.asc", "nrows 2\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 2\n3 4\n"),
         "header lacks ncols"),
        (lambda d: write(d / "a.asc", "ncols 2\nnrows 2\ncellsize 1\n1 2\n3 4\n"),
         "header lacks xllcorner|xllcenter, yllcorner|yllcenter"),
        (lambda d: write(d / "a.asc", "ncols 2\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 2\n3\n"),
         "3 values for 2 rows x 2 columns"),
        (lambda d: write(d / "a.asc", "ncols 2\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 x\n3 4\n"),
         "the grid holds a non-number"),
        (lambda d: write(d / "a.asc", "ncols 2.5\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 2\n"),
         "must be positive whole numbers"),
        (lambda d: write(d / "a.asc", "ncols 2\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 0\n1 2\n3 4\n"),
         "cellsize 0.0 must be > 0"),
        (lambda d: write(d / "a.asc", "ncols two\n"), "header line 'ncols two' has no number"),
        (lambda d: write(d / "a.asc", ASC_HEADER + "-9999 -9999 -9999\n-9999 -9999 -9999\n"),
         "every cell is NODATA"),
        (lambda d: write(d / "a.asc", ASC_HEADER + "1 nan 3\n4 5 6\n"), "non-finite values besides NODATA"),
        (lambda d: write(d / "a.asc", "ncols 2\nnrows 1\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 2\n"),
         "shape (2, 1) is not 2-D of at least 2 x 2"),
    ],
)
def test_bad_dem_files_name_the_dem_path_field(tmp_path: Path, make, reason: str) -> None:
    path = make(tmp_path)
    with pytest.raises(ConfigError) as caught:
        build_world(tiny_config(path))
    error = caught.value
    assert error.field == "world.dem_path"
    assert str(error).startswith(f"world.dem_path: got {str(path)!r}; accepted: a readable .npy, .asc,")
    assert reason in str(error)


def test_a_directory_is_an_unreadable_dem(tmp_path: Path) -> None:
    folder = tmp_path / "dir.npy"
    folder.mkdir()
    with pytest.raises(ConfigError, match=r"^world\.dem_path: .*cannot read"):
        load_dem(folder)
