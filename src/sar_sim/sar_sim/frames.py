"""The one conversion between the ROS ``map`` frame (ENU) and the MAVLink local frame (NED).

ROS (REP 103/105) and the planner use ENU: x east, y north, z up, yaw measured from east
towards north (counter-clockwise seen from above). MAVLink's ``MAV_FRAME_LOCAL_NED`` is
x north, y east, z down, yaw (heading) measured from north towards east (clockwise).

The two frames can also differ by where their origin is: the autopilot's local origin is
its EKF origin (usually the take-off point on the ground), while ``map`` starts at the
south-west ground corner of the mission region. ``origin_enu_m`` is the position of the
autopilot's local origin expressed in ``map``; the default (0, 0, 0) makes the origins
coincide.

For a position relative to that origin::

    x_n = y_e     y_e = x_e     z_d = -z_u
    yaw_ned = pi/2 - yaw_enu    (wrapped to (-pi, pi])

The map is its own inverse up to the origin shift, which is why ``ned_to_enu`` mirrors
``enu_to_ned`` line by line. Nothing else in the project converts between the two frames.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

Vector3 = npt.NDArray[np.float64]
ZERO_ORIGIN_M: tuple[float, float, float] = (0.0, 0.0, 0.0)


def wrap_angle_rad(angle_rad: float) -> float:
    """``angle_rad`` wrapped to (-pi, pi]; pi stays pi and -pi becomes pi."""
    wrapped = math.pi - (math.pi - angle_rad) % (2.0 * math.pi)
    # Float modulo of a tiny negative number can return the divisor itself.
    if wrapped <= -math.pi:
        wrapped += 2.0 * math.pi
    return wrapped


def _as_vector(name: str, value: npt.ArrayLike) -> Vector3:
    vector = np.asarray(value, dtype=np.float64)
    if vector.shape != (3,):
        raise ValueError(f"{name} must be 3 values (x, y, z); got shape {vector.shape}")
    if not np.all(np.isfinite(vector)):
        raise ValueError(f"{name} must be finite; got {vector.tolist()}")
    return vector


def _finite_angle(name: str, angle_rad: float) -> float:
    if not math.isfinite(angle_rad):
        raise ValueError(f"{name} must be finite; got {angle_rad}")
    return float(angle_rad)


def enu_to_ned(
    position_enu_m: npt.ArrayLike,
    yaw_enu_rad: float = 0.0,
    origin_enu_m: Sequence[float] = ZERO_ORIGIN_M,
) -> tuple[Vector3, float]:
    """A ``map`` (ENU) position and yaw as MAVLink local NED position and yaw.

    ``position_enu_m``: (x east, y north, z up) in ``map``, metres.
    ``yaw_enu_rad``: heading from east towards north, radians, any value.
    ``origin_enu_m``: the autopilot's local origin in ``map``, metres.
    Raises ValueError for a wrong shape or a non-finite value: no NaN reaches an autopilot.
    Returns ((x north, y east, z down) from the autopilot origin in metres, yaw from north
    towards east in (-pi, pi] radians).
    """
    east, north, up = _as_vector("position_enu_m", position_enu_m) - _as_vector("origin_enu_m", origin_enu_m)
    yaw_ned = wrap_angle_rad(math.pi / 2.0 - _finite_angle("yaw_enu_rad", yaw_enu_rad))
    return np.array([north, east, -up]), yaw_ned


def ned_to_enu(
    position_ned_m: npt.ArrayLike,
    yaw_ned_rad: float = 0.0,
    origin_enu_m: Sequence[float] = ZERO_ORIGIN_M,
) -> tuple[Vector3, float]:
    """The inverse of ``enu_to_ned``: MAVLink local NED position and yaw in ``map`` (ENU).

    ``position_ned_m``: (x north, y east, z down) from the autopilot origin, metres.
    ``yaw_ned_rad``: heading from north towards east, radians, any value.
    Returns ((x east, y north, z up) in ``map`` in metres, yaw from east towards north in
    (-pi, pi] radians).
    """
    north, east, down = _as_vector("position_ned_m", position_ned_m)
    position_enu = np.array([east, north, -down]) + _as_vector("origin_enu_m", origin_enu_m)
    yaw_enu = wrap_angle_rad(math.pi / 2.0 - _finite_angle("yaw_ned_rad", yaw_ned_rad))
    return position_enu, yaw_enu


def yaw_to_quaternion_xyzw(yaw_rad: float) -> tuple[float, float, float, float]:
    """A rotation of ``yaw_rad`` about +z as a quaternion (x, y, z, w), as ROS orders it."""
    half = 0.5 * yaw_rad
    return (0.0, 0.0, math.sin(half), math.cos(half))


def quaternion_xyzw_to_yaw(x: float, y: float, z: float, w: float) -> float:
    """The yaw (rotation about +z, radians in (-pi, pi]) of a quaternion (x, y, z, w).

    Roll and pitch, if any, are dropped: the planner's setpoints carry a heading only.
    """
    return wrap_angle_rad(math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)))
