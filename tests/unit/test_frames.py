"""ENU map <-> MAVLink local NED (table tests, yaw included) and map <-> MAVLink global
(latitude, longitude, height above home): the two conversion pairs of the bridge."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pyproj import Geod
from sar_core.geo import GeoOrigin
from sar_sim.frames import (
    GlobalPosition,
    enu_to_global,
    enu_to_ned,
    global_to_enu,
    ned_to_enu,
    quaternion_xyzw_to_yaw,
    wrap_angle_rad,
    yaw_to_quaternion_xyzw,
)

PI = math.pi

# (ENU position, ENU yaw) -> (NED position, NED yaw), origins coinciding.
TABLE = [
    ((0.0, 0.0, 0.0), 0.0, (0.0, 0.0, -0.0), PI / 2),           # facing east
    ((10.0, 0.0, 0.0), PI / 2, (0.0, 10.0, -0.0), 0.0),          # east is NED +y; facing north
    ((0.0, 20.0, 0.0), PI, (20.0, 0.0, -0.0), -PI / 2),          # north is NED +x; facing west
    ((0.0, 0.0, 30.0), -PI / 2, (0.0, 0.0, -30.0), PI),          # up is NED -z; facing south
    ((1.0, 2.0, 3.0), PI / 4, (2.0, 1.0, -3.0), PI / 4),         # north-east heading is fixed
    ((-5.0, 7.5, -2.0), 3 * PI / 4, (7.5, -5.0, 2.0), -PI / 4),  # north-west
    ((0.0, 0.0, 5.0), -3 * PI / 4, (0.0, 0.0, -5.0), -3 * PI / 4 + 2 * PI),  # south-west: wraps
]


@pytest.mark.parametrize(("enu", "yaw_enu", "ned", "yaw_ned"), TABLE)
def test_enu_to_ned_table(enu, yaw_enu, ned, yaw_ned) -> None:
    position, yaw = enu_to_ned(enu, yaw_enu)
    np.testing.assert_array_equal(position, ned)
    assert yaw == pytest.approx(wrap_angle_rad(yaw_ned), abs=1e-12)
    assert -PI < yaw <= PI


@pytest.mark.parametrize(("enu", "yaw_enu", "ned", "yaw_ned"), TABLE)
def test_ned_to_enu_table(enu, yaw_enu, ned, yaw_ned) -> None:
    position, yaw = ned_to_enu(ned, yaw_ned)
    np.testing.assert_array_equal(position, enu)
    assert yaw == pytest.approx(wrap_angle_rad(yaw_enu), abs=1e-12)


def test_origin_offset_is_subtracted_then_added_back() -> None:
    origin = (500.0, 20.0, 3.0)  # take-off point in map: the autopilot's local origin
    ned, _ = enu_to_ned((510.0, 50.0, 18.0), 0.0, origin)
    np.testing.assert_array_equal(ned, [30.0, 10.0, -15.0])
    enu, _ = ned_to_enu(ned, 0.0, origin)
    np.testing.assert_array_equal(enu, [510.0, 50.0, 18.0])


def test_round_trip_over_seeded_random_poses() -> None:
    rng = np.random.default_rng(5)
    for _ in range(200):
        enu = rng.uniform(-1000.0, 1000.0, 3)
        yaw = float(rng.uniform(-10.0, 10.0))
        origin = tuple(rng.uniform(-100.0, 100.0, 3))
        back, yaw_back = ned_to_enu(*enu_to_ned(enu, yaw, origin), origin)
        np.testing.assert_allclose(back, enu, atol=1e-9)
        assert yaw_back == pytest.approx(wrap_angle_rad(yaw), abs=1e-9)


@pytest.mark.parametrize(
    ("angle", "wrapped"),
    [
        (0.0, 0.0), (PI, PI), (-PI, PI), (3 * PI, PI), (-3 * PI / 2, PI / 2),
        (2 * PI + 0.5, 0.5), (-1e-20, -1e-20),
    ],
)
def test_wrap_angle_is_in_minus_pi_exclusive_to_pi_inclusive(angle: float, wrapped: float) -> None:
    assert wrap_angle_rad(angle) == pytest.approx(wrapped, abs=1e-12)
    assert -PI < wrap_angle_rad(angle) <= PI


@pytest.mark.parametrize("yaw", [0.0, 0.3, PI / 2, -2.0, PI])
def test_quaternion_round_trip(yaw: float) -> None:
    assert quaternion_xyzw_to_yaw(*yaw_to_quaternion_xyzw(yaw)) == pytest.approx(yaw, abs=1e-12)


def test_identity_quaternion_is_yaw_zero() -> None:
    assert quaternion_xyzw_to_yaw(0.0, 0.0, 0.0, 1.0) == 0.0


@pytest.mark.parametrize(
    ("position", "yaw", "origin", "message"),
    [
        ((1.0, 2.0), 0.0, (0.0, 0.0, 0.0), "position_enu_m must be 3 values"),
        ((1.0, float("nan"), 2.0), 0.0, (0.0, 0.0, 0.0), "position_enu_m must be finite"),
        ((1.0, 2.0, 3.0), float("inf"), (0.0, 0.0, 0.0), "yaw_enu_rad must be finite"),
        ((1.0, 2.0, 3.0), 0.0, (0.0, 0.0), "origin_enu_m must be 3 values"),
    ],
)
def test_enu_to_ned_refuses_bad_input(position, yaw, origin, message) -> None:
    with pytest.raises(ValueError, match=message):
        enu_to_ned(position, yaw, origin)


def test_ned_to_enu_refuses_bad_input() -> None:
    with pytest.raises(ValueError, match="position_ned_m must be finite"):
        ned_to_enu((float("nan"), 0.0, 0.0))
    with pytest.raises(ValueError, match="yaw_ned_rad must be finite"):
        ned_to_enu((0.0, 0.0, 0.0), float("nan"))


# --- map (ENU) <-> global (latitude, longitude, height above home) ---------------------------------

ORIGIN = GeoOrigin(36.5, -84.3, 300.0)
HOME_ALT_AMSL_M = 312.5  # the ground at the take-off point: z = 12.5 m in map
GEOD = Geod(ellps="WGS84")


@pytest.mark.parametrize("azimuth_deg", [0.0, 45.0, 90.0, 135.0, 180.0, 225.0, 270.0, 315.0])
@pytest.mark.parametrize("z_m", [-150.0, 12.5, 620.0])
def test_global_round_trip_at_5_km_is_mm_exact(azimuth_deg: float, z_m: float) -> None:
    a = math.radians(azimuth_deg)
    enu = np.array([5000.0 * math.sin(a), 5000.0 * math.cos(a), z_m])
    there = enu_to_global(enu, ORIGIN, HOME_ALT_AMSL_M)
    assert there.relative_alt_m == pytest.approx(z_m + 300.0 - HOME_ALT_AMSL_M, abs=1e-9)
    np.testing.assert_allclose(global_to_enu(there, ORIGIN, HOME_ALT_AMSL_M), enu, rtol=0.0, atol=1e-3)


@pytest.mark.parametrize(("azimuth_deg", "distance_m"), [(0.0, 5000.0), (90.0, 5000.0), (200.0, 3500.0)])
def test_global_positions_lie_on_the_geodesic_from_the_origin(azimuth_deg: float, distance_m: float) -> None:
    """Independent check with pyproj's geodesic solver: map metres are geodesic metres scaled to the
    origin's altitude, along the azimuth from the origin (docs/world.md)."""
    scale = ORIGIN.height_scale
    a = math.radians(azimuth_deg)
    enu = (distance_m * math.sin(a), distance_m * math.cos(a), 0.0)
    there = enu_to_global(enu, ORIGIN, HOME_ALT_AMSL_M)
    azimuth, _, geodesic_m = GEOD.inv(ORIGIN.lon_deg, ORIGIN.lat_deg, there.lon_deg, there.lat_deg)
    assert geodesic_m * scale == pytest.approx(distance_m, abs=1e-3)
    assert (azimuth - azimuth_deg + 180.0) % 360.0 - 180.0 == pytest.approx(0.0, abs=1e-7)


def test_heights_are_relative_to_home() -> None:
    home = enu_to_global((0.0, 0.0, 12.5), ORIGIN, HOME_ALT_AMSL_M)
    assert (home.lat_deg, home.lon_deg, home.relative_alt_m) == pytest.approx((36.5, -84.3, 0.0), abs=1e-12)
    assert enu_to_global((0.0, 0.0, 42.5), ORIGIN, HOME_ALT_AMSL_M).relative_alt_m == pytest.approx(30.0)
    assert global_to_enu(GlobalPosition(36.5, -84.3, 30.0), ORIGIN, HOME_ALT_AMSL_M)[2] == pytest.approx(42.5)


def test_global_conversion_refuses_bad_input() -> None:
    with pytest.raises(ValueError, match="position_enu_m must be finite"):
        enu_to_global((float("nan"), 0.0, 0.0), ORIGIN, HOME_ALT_AMSL_M)
    with pytest.raises(ValueError, match="home_alt_amsl_m must be finite"):
        enu_to_global((0.0, 0.0, 0.0), ORIGIN, float("inf"))
    with pytest.raises(ValueError, match="a latitude in \\[-90, 90\\]"):
        GlobalPosition(91.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="a finite relative altitude"):
        GlobalPosition(0.0, 0.0, float("nan"))
