"""RViz markers of the mission world: obstacles, terrain, base station, coverage holes.

Built once from the world and the radio model's map (both deterministic from the
parameters), published latched on ``markers``. Cells are drawn as one CUBE_LIST per
kind, so that RViz renders tens of thousands of cells in one draw call. A kind with more
than ``max_cells`` cells is thinned to every n-th cell (C order), because one Python
``Point`` per cell costs about 180 B and a few microseconds: at 25 km^2 the 2.3 M cells of
the three kinds took 420 MB and minutes of the arbiter's start-up (docs/learning.md "Scale").
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point
from sar_core.world import World
from sar_ros.topics import MAP_FRAME
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

OBSTACLE_RGBA = (0.45, 0.45, 0.5, 1.0)
TERRAIN_RGBA = (0.55, 0.45, 0.3, 1.0)
OUTAGE_RGBA = (0.9, 0.1, 0.1, 0.25)
BS_RGBA = (0.1, 0.3, 0.9, 1.0)
BS_MAST_WIDTH_M = 2.0


def _color(rgba: tuple[float, float, float, float]) -> ColorRGBA:
    r, g, b, a = rgba
    return ColorRGBA(r=r, g=g, b=b, a=a)


def _cube_list(
    stamp: Time, namespace: str, cells: npt.NDArray[np.int64], cell_size_m: float,
    rgba: tuple[float, float, float, float],
) -> Marker:
    marker = Marker()
    marker.header.frame_id = MAP_FRAME
    marker.header.stamp = stamp
    marker.ns = namespace
    marker.id = 0
    marker.type = Marker.CUBE_LIST
    marker.action = Marker.ADD
    marker.pose.orientation.w = 1.0
    marker.scale.x = marker.scale.y = marker.scale.z = float(cell_size_m)
    marker.color = _color(rgba)
    centres = (cells.astype(np.float64) + 0.5) * cell_size_m
    marker.points = [Point(x=float(x), y=float(y), z=float(z)) for x, y, z in centres]
    return marker


def thinned(cells: npt.NDArray[np.int64], max_cells: int) -> npt.NDArray[np.int64]:
    """``cells`` itself when it has at most ``max_cells`` rows, else every n-th row with the
    smallest n that leaves at most ``max_cells`` (0: no limit)."""
    if max_cells <= 0 or cells.shape[0] <= max_cells:
        return cells
    return cells[:: -(-cells.shape[0] // max_cells)]


def obstacle_cells(world: World) -> npt.NDArray[np.int64]:
    """[N, 3] occupied cells that stand above the terrain surface (obstacle columns)."""
    nz = world.grid.shape[2]
    centre_z_m = (np.arange(nz) + 0.5) * world.grid.cell_size_m
    above_ground = centre_z_m[None, None, :] >= world.ground_height_m[:, :, None]
    return np.argwhere(world.occupied & above_ground)


def terrain_cells(world: World) -> npt.NDArray[np.int64]:
    """[N, 3] the top solid terrain cell of every column that has one (the visible surface)."""
    nz = world.grid.shape[2]
    centre_z_m = (np.arange(nz) + 0.5) * world.grid.cell_size_m
    below_ground = centre_z_m[None, None, :] < world.ground_height_m[:, :, None]
    depth = below_ground.sum(axis=2)
    i, j = np.nonzero(depth > 0)
    return np.stack([i, j, depth[i, j] - 1], axis=1)


def world_markers(
    stamp: Time, world: World, snr_db: npt.NDArray[np.floating], snr_threshold_db: float,
    max_cells: int = 0,
) -> MarkerArray:
    """Obstacles, terrain surface, base station mast and the free cells in outage; each kind
    of cell ``thinned`` to at most ``max_cells`` cubes (0: every cell)."""
    cell_m = world.grid.cell_size_m
    with np.errstate(invalid="ignore"):
        outage = np.argwhere(~world.occupied & (snr_db < snr_threshold_db))
    kinds = (
        ("obstacles", obstacle_cells(world), OBSTACLE_RGBA),
        ("terrain", terrain_cells(world), TERRAIN_RGBA),
        ("coverage_holes", outage, OUTAGE_RGBA),
    )
    markers = [_cube_list(stamp, ns, thinned(cells, max_cells), cell_m, rgba) for ns, cells, rgba in kinds]
    bs = Marker()
    bs.header.frame_id = MAP_FRAME
    bs.header.stamp = stamp
    bs.ns = "base_station"
    bs.id = 0
    bs.type = Marker.CYLINDER
    bs.action = Marker.ADD
    x, y, z = (float(v) for v in world.bs_position_m)
    bs.pose.position = Point(x=x, y=y, z=z / 2.0)
    bs.pose.orientation.w = 1.0
    bs.scale.x = bs.scale.y = BS_MAST_WIDTH_M
    bs.scale.z = z
    bs.color = _color(BS_RGBA)
    markers.append(bs)
    return MarkerArray(markers=markers)
