"""``nav_msgs/Path`` of grid cells, cheap enough to publish on every cell change.

Building a PoseStamped costs tens of microseconds in rclpy; a 200-cell path built from scratch
costs milliseconds, on the executor. ``CellPoses`` builds each cell's pose once and reuses
it: a path's poses share the path's frame, and its stamp is the path header's.
"""

from __future__ import annotations

from collections.abc import Iterable

from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from sar_core.grid import Cell, Grid
from sar_ros.encoding import encode_pose
from sar_ros.topics import MAP_FRAME


class CellPoses:
    """The PoseStamped of every cell centre of ``grid``, made on first use."""

    def __init__(self, grid: Grid) -> None:
        self.grid = grid
        self._poses: dict[Cell, PoseStamped] = {}

    def pose(self, cell: Cell) -> PoseStamped:
        pose = self._poses.get(cell)
        if pose is None:
            pose = encode_pose(Time(), self.grid.cell_center_m(cell), MAP_FRAME)
            self._poses[cell] = pose
        return pose

    def path(self, cells: Iterable[Cell], stamp: Time) -> Path:
        """A Path through the centres of ``cells``, stamped ``stamp``, in ``map``."""
        path = Path()
        path.header.frame_id = MAP_FRAME
        path.header.stamp = stamp
        path.poses = [self.pose(c) for c in cells]
        return path
