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

With a geo-referenced world (``world.origin_*``) the bridge uses MAVLink's global frames instead:
``enu_to_global`` and ``global_to_enu`` are the one conversion pair between ``map`` and
(WGS84 latitude, longitude, height above home) as GLOBAL_POSITION_INT and
SET_POSITION_TARGET_GLOBAL_INT in MAV_FRAME_GLOBAL_RELATIVE_ALT_INT carry them. The horizontal
part is ``sar_core.geo`` (azimuthal equidistant at the world origin); the vertical one is
``relative_alt_m = z + origin.alt_m - home_alt_amsl_m``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from sar_core.geo import GeoOrigin, altitude_amsl_m, map_z_m, to_geographic, to_map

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


def _finite(name: str, value: float) -> float:
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite; got {value}")
    return float(value)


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
    yaw_ned = wrap_angle_rad(math.pi / 2.0 - _finite("yaw_enu_rad", yaw_enu_rad))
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
    yaw_enu = wrap_angle_rad(math.pi / 2.0 - _finite("yaw_ned_rad", yaw_ned_rad))
    return position_enu, yaw_enu


@dataclass(frozen=True)
class GlobalPosition:
    """A position in MAVLink's MAV_FRAME_GLOBAL_RELATIVE_ALT(_INT) frame, in SI units.

    Attributes:
        lat_deg: WGS84 latitude, degrees in [-90, 90] (on the wire: degE7, ``sar_sim.mavlink_messages``).
        lon_deg: WGS84 longitude, degrees in [-180, 180].
        relative_alt_m: height above the home position, metres, up positive.
    """

    lat_deg: float
    lon_deg: float
    relative_alt_m: float

    def __post_init__(self) -> None:
        values = (self.lat_deg, self.lon_deg, self.relative_alt_m)
        if not all(math.isfinite(v) for v in values) or abs(self.lat_deg) > 90.0 or abs(self.lon_deg) > 180.0:
            raise ValueError(
                f"a global position needs a latitude in [-90, 90], a longitude in [-180, 180] and a finite "
                f"relative altitude; got {values}"
            )


def enu_to_global(
    position_enu_m: npt.ArrayLike, origin: GeoOrigin, home_alt_amsl_m: float
) -> GlobalPosition:
    """A ``map`` (ENU) position as latitude, longitude and height above home.

    ``origin``: the world's geographic origin (map x = y = z = 0).
    ``home_alt_amsl_m``: altitude above mean sea level that MAVLink's relative heights start from
    (the bridge passes the world's ground under the home position, docs/mavlink.md "Home").
    Raises ValueError for a wrong shape or a non-finite value.
    """
    east, north, up = _as_vector("position_enu_m", position_enu_m)
    lon, lat = to_geographic(origin, east, north)
    relative_m = float(altitude_amsl_m(origin, up)) - _finite("home_alt_amsl_m", home_alt_amsl_m)
    return GlobalPosition(float(lat), float(lon), relative_m)


def global_to_enu(position: GlobalPosition, origin: GeoOrigin, home_alt_amsl_m: float) -> Vector3:
    """The inverse of ``enu_to_global``: (x east, y north, z up) in ``map``, metres."""
    east, north = to_map(origin, position.lon_deg, position.lat_deg)
    up = map_z_m(origin, _finite("home_alt_amsl_m", home_alt_amsl_m) + position.relative_alt_m)
    return np.array([float(east), float(north), float(up)])


def yaw_to_quaternion_xyzw(yaw_rad: float) -> tuple[float, float, float, float]:
    """A rotation of ``yaw_rad`` about +z as a quaternion (x, y, z, w), as ROS orders it."""
    half = 0.5 * yaw_rad
    return (0.0, 0.0, math.sin(half), math.cos(half))


def quaternion_xyzw_to_yaw(x: float, y: float, z: float, w: float) -> float:
    """The yaw (rotation about +z, radians in (-pi, pi]) of a quaternion (x, y, z, w).

    Roll and pitch, if any, are dropped: the planner's setpoints carry a heading only.
    """
    return wrap_angle_rad(math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)))
