"""Loading real elevation models (DEM): ``.npy``, ESRI ASCII grid (``.asc``), GeoTIFF, matplotlib ``.npz``.

Two kinds of DEM:

**Stretched** (``.npy``, ``.asc``): the grid is stretched onto the region (``relative_ground_m``).
Both loaders return elevations in the project's heightmap layout ``[i, j]``: ``i`` along
x (east, west to east) and ``j`` along y (north, south to north), metres.

* ``.npy``: a 2-D numeric array already in that layout (``ground_height_m`` of an exported
  world can be loaded back). Every value must be finite.
* ``.asc``: the ESRI ASCII grid text format. The header holds ``ncols``, ``nrows``,
  ``xllcorner`` or ``xllcenter``, ``yllcorner`` or ``yllcenter``, ``cellsize`` and optionally
  ``NODATA_value``; then ``nrows`` rows of ``ncols`` numbers, row 0 being the NORTH edge.
  NODATA cells are filled from their valid neighbours (``fill_nodata``).

**Geographic** (``.tif``/``.tiff`` GeoTIFF with its CRS, read by rasterio; matplotlib's sample
``.npz`` with ``elevation`` and its longitude/latitude bounds; ``matplotlib:NAME`` names a file
of matplotlib's sample data): ``geo_ground_m`` samples the DEM at the geographic position of
each column centre of a geo-referenced world (bilinear between the DEM's pixel centres, in the
DEM's own CRS), which clips it to the region; heights are elevations above the world's
``origin_alt_m``. A region that reaches outside the DEM is refused.

Every failure raises ``ConfigError`` naming ``world.dem_path`` (or ``world.origin_alt_m`` for a
datum above the ground).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from sar_core.data_files import scenario_data_file
from sar_core.errors import ConfigError
from sar_core.terrain import HEIGHT_QUANTUM_M, quantize_heights, resample_bilinear

if TYPE_CHECKING:
    from sar_core.geo import GeoOrigin
    from sar_core.grid import Grid

FIELD = "world.dem_path"
ACCEPTED = ("a readable .npy, .asc, GeoTIFF (.tif) or matplotlib .npz file holding a 2-D grid of "
            "at least 2 x 2 finite elevations")
ASC_REQUIRED = ("ncols", "nrows", "cellsize")
ASC_KEYS = frozenset(
    {"ncols", "nrows", "xllcorner", "xllcenter", "yllcorner", "yllcenter", "cellsize", "nodata_value"}
)
GEO_SUFFIXES = (".tif", ".tiff", ".npz")
MATPLOTLIB_SCHEME = "matplotlib:"
NPZ_KEYS = ("elevation", "xmin", "xmax", "ymin", "ymax", "dx", "dy")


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


def is_geographic_dem(path: str | Path) -> bool:
    """True for a DEM with geographic coordinates (GeoTIFF, matplotlib .npz), sampled through the origin."""
    text = str(path)
    return text.startswith(MATPLOTLIB_SCHEME) or Path(text).suffix.lower() in GEO_SUFFIXES


@dataclass(frozen=True)
class GeoRaster:
    """Elevations on a north-up or rotated pixel grid with its CRS.

    Attributes:
        values: float64 [rows, cols], metres above mean sea level, all finite.
        transform: (a, b, c, d, e, f): pixel corner (col, row) -> CRS ``x = a col + b row + c``,
            ``y = d col + e row + f`` (the GDAL/rasterio affine convention).
        crs_wkt: the horizontal CRS, as WKT.
    """

    values: npt.NDArray[np.float64]
    transform: tuple[float, float, float, float, float, float]
    crs_wkt: str


def resolve_dem_path(path: str | Path) -> Path:
    """The file of a DEM path; ``matplotlib:NAME`` is NAME in matplotlib's sample data."""
    text = str(path)
    if not text.startswith(MATPLOTLIB_SCHEME):
        return scenario_data_file(text)
    from matplotlib import cbook

    name = text[len(MATPLOTLIB_SCHEME):]
    file = Path(cbook.get_sample_data(name, asfileobj=False))
    if not file.is_file():
        raise _refuse(path, f"no matplotlib sample data named {name!r}")
    return file


def load_geo_raster(path: str | Path) -> GeoRaster:
    """The GeoTIFF (band 1, with its CRS) or matplotlib .npz of ``path``; NODATA is filled from neighbours."""
    file = resolve_dem_path(path)
    suffix = file.suffix.lower()
    raster = _load_npz(path, file) if suffix == ".npz" else _load_geotiff(path, file)
    if raster.values.ndim != 2 or min(raster.values.shape) < 2:
        raise _refuse(path, f"shape {raster.values.shape} is not 2-D of at least 2 x 2")
    if not np.all(np.isfinite(raster.values)):
        raise _refuse(path, f"{int(np.count_nonzero(~np.isfinite(raster.values)))} non-finite values")
    return raster


def _load_geotiff(path: str | Path, file: Path) -> GeoRaster:
    import rasterio
    from rasterio.errors import RasterioError

    try:
        with rasterio.open(file) as source:
            if source.crs is None:
                raise _refuse(path, "the GeoTIFF has no CRS")
            if source.count != 1:
                raise _refuse(path, f"{source.count} bands; a DEM has one")
            band = source.read(1, masked=True)
            transform = tuple(float(v) for v in source.transform[:6])
            crs_wkt = source.crs.to_wkt()
    except (OSError, RasterioError) as error:
        raise _refuse(path, f"cannot read: {' '.join(str(error).split())}") from error
    values = np.ma.filled(band.astype(np.float64), np.nan)
    if np.all(np.isnan(values)):
        raise _refuse(path, "every cell is NODATA")
    return GeoRaster(fill_nodata(values), transform, crs_wkt)  # type: ignore[arg-type]


def _load_npz(path: str | Path, file: Path) -> GeoRaster:
    """matplotlib's sample-DEM layout: ``elevation`` [rows, cols] and its bounds in degrees.

    Row 0 lies at latitude ``ymin`` and the last row at ``ymax``, as matplotlib's own examples
    read it (``np.linspace(dem['ymin'], dem['ymax'], nrows)``); in jacksboro_fault_dem.npz
    ``ymin`` (36.733) is the NORTH edge, so row 0 is north (checked against the terrain in
    docs/world.md). Bounds are pixel edges: ``|ymax - ymin| = rows * dy``. Coordinates are
    taken as WGS84 (the USGS source is NAD83, within about a metre of it).
    """
    try:
        with np.load(file, allow_pickle=False) as archive:
            missing = [key for key in NPZ_KEYS if key not in archive.files]
            if missing:
                raise _refuse(path, "the .npz lacks " + ", ".join(missing))
            values = np.asarray(archive["elevation"], dtype=np.float64)
            bounds = {key: float(archive[key]) for key in NPZ_KEYS[1:]}
    except (OSError, ValueError, TypeError) as error:
        raise _refuse(path, f"cannot read: {error}") from error
    if values.ndim != 2:
        raise _refuse(path, f"elevation shape {values.shape} is not 2-D")
    rows, cols = values.shape
    width, height = bounds["xmax"] - bounds["xmin"], bounds["ymax"] - bounds["ymin"]
    if not (np.isclose(width, cols * bounds["dx"], rtol=1e-6)
            and np.isclose(abs(height), rows * bounds["dy"], rtol=1e-6) and width > 0):
        raise _refuse(path, f"bounds {bounds} do not span {rows} x {cols} pixels of dx, dy")
    transform = (width / cols, 0.0, bounds["xmin"], 0.0, height / rows, bounds["ymin"])
    return GeoRaster(values, transform, "EPSG:4326")


def geo_ground_m(path: str | Path, grid: Grid, origin: GeoOrigin) -> npt.NDArray[np.float64]:
    """A geographic DEM sampled at each column centre of ``grid``, as heights above ``origin.alt_m``.

    Each column centre's map position goes to the DEM's CRS (``sar_core.geo.map_to_crs``), then
    to fractional pixel coordinates; the value is bilinear between the four nearest pixel
    centres (clamped within the outer half pixel). Raises ConfigError naming world.dem_path
    when a column centre lies outside the DEM, or world.origin_alt_m when z = 0 would lie above
    the ground somewhere in the region.
    """
    from pyproj import CRS
    from pyproj.exceptions import CRSError, ProjError

    from sar_core.geo import map_to_crs, to_geographic

    raster = load_geo_raster(path)
    nx, ny, _ = grid.shape
    c = grid.cell_size_m
    x_m, y_m = np.meshgrid((np.arange(nx) + 0.5) * c, (np.arange(ny) + 0.5) * c, indexing="ij")
    try:
        px, py = map_to_crs(origin, CRS.from_user_input(raster.crs_wkt), x_m, y_m)
    except (CRSError, ProjError) as error:
        raise _refuse(path, f"the region cannot be transformed into the DEM's CRS: {error}") from error
    a, b, c0, d, e, f = raster.transform
    inverse = np.linalg.inv(np.array([[a, b], [d, e]]))
    col = inverse[0, 0] * (px - c0) + inverse[0, 1] * (py - f)
    row = inverse[1, 0] * (px - c0) + inverse[1, 1] * (py - f)
    rows, cols = raster.values.shape
    outside = ~((col >= 0.0) & (col <= cols) & (row >= 0.0) & (row <= rows))
    if outside.any():
        lon, lat = to_geographic(origin, x_m, y_m)
        corners = [(0.0, 0.0), (cols, 0.0), (0.0, rows), (cols, rows)]
        dem_x = [a * cc + b * rr + c0 for cc, rr in corners]
        dem_y = [d * cc + e * rr + f for cc, rr in corners]
        raise _refuse(path, (
            f"{int(outside.sum())} of the region's {nx * ny} column centres lie outside the DEM: "
            f"the region spans lon [{lon.min():.5f}, {lon.max():.5f}], "
            f"lat [{lat.min():.5f}, {lat.max():.5f}]; "
            f"the DEM covers x [{min(dem_x):.5f}, {max(dem_x):.5f}], y [{min(dem_y):.5f}, {max(dem_y):.5f}] "
            "in its CRS; move world.origin_lat_deg/lon_deg or shrink world.size_x_m/size_y_m"
        ))
    elevation_m = sample_bilinear(raster.values, col - 0.5, row - 0.5)
    ground_m = elevation_m - origin.alt_m
    lowest_m = float(elevation_m.min())
    if ground_m.min() < -0.5 * HEIGHT_QUANTUM_M:
        raise ConfigError(
            "world.origin_alt_m", origin.alt_m,
            f"a number <= {lowest_m:.3f}, the lowest ground of the region in {str(path)!r} (m AMSL): "
            "z = 0 may not lie above the ground",
        )
    return quantize_heights(np.maximum(ground_m, 0.0))


def sample_bilinear(
    values: npt.NDArray[np.float64], u: npt.NDArray[np.float64], v: npt.NDArray[np.float64]
) -> npt.NDArray[np.float64]:
    """Bilinear samples of ``values`` [rows, cols] at column index ``u`` and row index ``v``.

    Index 0 is the first pixel's centre; positions beyond the outermost centres are clamped
    to them (edge values held constant).
    """
    rows, cols = values.shape
    u = np.clip(u, 0.0, cols - 1.0)
    v = np.clip(v, 0.0, rows - 1.0)
    c0 = np.minimum(np.floor(u).astype(np.int64), cols - 2)
    r0 = np.minimum(np.floor(v).astype(np.int64), rows - 2)
    tu, tv = u - c0, v - r0
    top = values[r0, c0] * (1.0 - tu) + values[r0, c0 + 1] * tu
    bottom = values[r0 + 1, c0] * (1.0 - tu) + values[r0 + 1, c0 + 1] * tu
    return top * (1.0 - tv) + bottom * tv
