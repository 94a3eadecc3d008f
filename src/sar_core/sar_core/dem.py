"""Loading real elevation models (DEM) from ``.npy`` or ESRI ASCII grid (``.asc``) files.

Both loaders return elevations in the project's heightmap layout ``[i, j]``: ``i`` along
x (east, west to east) and ``j`` along y (north, south to north), metres.

* ``.npy``: a 2-D numeric array already in that layout (``ground_height_m`` of an exported
  world can be loaded back). Every value must be finite.
* ``.asc``: the ESRI ASCII grid text format. The header holds ``ncols``, ``nrows``,
  ``xllcorner`` or ``xllcenter``, ``yllcorner`` or ``yllcenter``, ``cellsize`` and optionally
  ``NODATA_value``; then ``nrows`` rows of ``ncols`` numbers, row 0 being the NORTH edge.
  NODATA cells are filled from their valid neighbours (``fill_nodata``).

Every failure raises ``ConfigError`` naming ``world.dem_path``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import numpy.typing as npt

from sar_core.errors import ConfigError
from sar_core.terrain import quantize_heights, resample_bilinear

FIELD = "world.dem_path"
ACCEPTED = "a readable .npy or .asc file holding a 2-D grid of at least 2 x 2 finite elevations"
ASC_REQUIRED = ("ncols", "nrows", "cellsize")
ASC_KEYS = frozenset(
    {"ncols", "nrows", "xllcorner", "xllcenter", "yllcorner", "yllcenter", "cellsize", "nodata_value"}
)


def _refuse(path: str | Path, reason: str) -> ConfigError:
    return ConfigError(FIELD, str(path), f"{ACCEPTED} ({reason})")


def load_dem(path: str | Path) -> npt.NDArray[np.float64]:
    """Elevations of a DEM file, float64 [mx, my] in metres, mx, my >= 2, all finite."""
    suffix = Path(path).suffix.lower()
    if suffix == ".npy":
        elevations = _load_npy(path)
    elif suffix == ".asc":
        elevations = _load_asc(path)
    else:
        raise _refuse(path, f"unknown extension {suffix or '(none)'!r}")
    if elevations.ndim != 2 or min(elevations.shape) < 2:
        raise _refuse(path, f"shape {elevations.shape} is not 2-D of at least 2 x 2")
    if not np.all(np.isfinite(elevations)):
        raise _refuse(path, f"{int(np.count_nonzero(~np.isfinite(elevations)))} non-finite values")
    return elevations


def _load_npy(path: str | Path) -> npt.NDArray[np.float64]:
    try:
        array = np.load(path, allow_pickle=False)
    except (OSError, ValueError) as error:
        raise _refuse(path, f"cannot read: {error}") from error
    if not isinstance(array, np.ndarray) or not (
        np.issubdtype(array.dtype, np.integer) or np.issubdtype(array.dtype, np.floating)
    ):
        raise _refuse(path, "not a numeric array")
    return array.astype(np.float64)


def _load_asc(path: str | Path) -> npt.NDArray[np.float64]:
    try:
        lines = Path(path).read_text(encoding="ascii").splitlines()
    except (OSError, UnicodeDecodeError) as error:
        raise _refuse(path, f"cannot read: {error}") from error
    header: dict[str, float] = {}
    body_start = 0
    while body_start < len(lines):
        words = lines[body_start].split()
        if len(words) != 2 or words[0].lower() not in ASC_KEYS:
            break
        try:
            header[words[0].lower()] = float(words[1])
        except ValueError as error:
            raise _refuse(path, f"header line {lines[body_start]!r} has no number") from error
        body_start += 1
    missing = [key for key in ASC_REQUIRED if key not in header]
    if not ({"xllcorner", "xllcenter"} & header.keys()):
        missing.append("xllcorner|xllcenter")
    if not ({"yllcorner", "yllcenter"} & header.keys()):
        missing.append("yllcorner|yllcenter")
    if missing:
        raise _refuse(path, "header lacks " + ", ".join(missing))
    ncols, nrows = header["ncols"], header["nrows"]
    if ncols != int(ncols) or nrows != int(nrows) or ncols < 1 or nrows < 1:
        raise _refuse(path, f"ncols {ncols} and nrows {nrows} must be positive whole numbers")
    if not header["cellsize"] > 0.0:
        raise _refuse(path, f"cellsize {header['cellsize']} must be > 0")
    try:
        values = np.array(" ".join(lines[body_start:]).split(), dtype=np.float64)
    except ValueError as error:
        raise _refuse(path, f"the grid holds a non-number: {error}") from error
    if values.size != int(ncols) * int(nrows):
        raise _refuse(path, f"{values.size} values for {int(nrows)} rows x {int(ncols)} columns")
    rows = values.reshape(int(nrows), int(ncols))
    if "nodata_value" in header:
        nodata = rows == header["nodata_value"]
        if np.all(nodata):
            raise _refuse(path, "every cell is NODATA")
        rows = np.where(nodata, np.nan, rows)
        if not np.all(np.isfinite(rows[~nodata])):
            raise _refuse(path, "non-finite values besides NODATA")
        rows = fill_nodata(rows)
    # Row 0 is the north edge and columns run west to east: flip to south-first, then
    # transpose to [x, y].
    return np.ascontiguousarray(rows[::-1, :].T)


def fill_nodata(values: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """Fill NaN cells with the mean of their valid 4-neighbours, growing inwards from valid cells.

    Each pass fills every missing cell that touches a valid one, so the loop ends after at
    most ``rows + cols`` passes. At least one value must be finite.
    """
    filled = np.array(values, dtype=np.float64)
    for _ in range(sum(filled.shape)):
        missing = np.isnan(filled)
        if not missing.any():
            break
        padded = np.pad(filled, 1, constant_values=np.nan)
        neighbours = np.stack([
            padded[:-2, 1:-1], padded[2:, 1:-1], padded[1:-1, :-2], padded[1:-1, 2:],
        ])
        valid = ~np.isnan(neighbours)
        counts = valid.sum(axis=0)
        sums = np.where(valid, neighbours, 0.0).sum(axis=0)
        fillable = missing & (counts > 0)
        filled[fillable] = sums[fillable] / counts[fillable]
    return filled


def relative_ground_m(path: str | Path, shape_xy: tuple[int, int]) -> npt.NDArray[np.float64]:
    """A DEM resampled (bilinear) to ``shape_xy`` and shifted so that its minimum is 0 m.

    The DEM's extent is stretched onto the region; its ``cellsize`` is not used. Heights
    stay in metres (no vertical scaling).
    """
    elevations = load_dem(path)
    ground = resample_bilinear(elevations - elevations.min(), shape_xy)
    return quantize_heights(ground - ground.min())
