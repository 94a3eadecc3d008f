"""How exactly the MAVLink bridge's global frames carry positions, and what local NED would cost.

Run: scripts/in-workspace python benchmarks/bench_mavlink_frames.py [--scenario ridge-5km] [--points 21]

Over a grid of points covering the scenario's region (at the take-off height and 100 m higher),
with home at the world's take-off point (``expected_home_of_scenario``):

* float: ``map`` -> ``enu_to_global`` -> ``global_to_enu`` -> ``map``, worst distance;
* wire: the same through SET_POSITION_TARGET_GLOBAL_INT (degE7, alt float32 m) and through
  GLOBAL_POSITION_INT (degE7, relative_alt mm) as pymavlink packs and parses them;
* local NED: the error of flying the same points in the autopilot's local NED frame at home
  with the local path's conversion (``enu_to_ned``: a shift by the origin, no rotation), against
  the vehicle's true local north/east (the geodesic azimuth and distance from home, as a GPS
  autopilot's local frame is tangent at its origin).
"""

from __future__ import annotations

import argparse
import math

import numpy as np
from pyproj import Geod
from sar_core.geo import GeoOrigin
from sar_core.scenario import load_scenario
from sar_sim.autopilot_emulator import WireLink
from sar_sim.frames import GlobalPosition, enu_to_global, enu_to_ned, global_to_enu
from sar_sim.mavlink_bridge import expected_home_of_scenario
from sar_sim.mavlink_messages import (
    HomePosition,
    Target,
    global_position_target,
    mavlink,
    parse_global_position,
)

GEOD = Geod(ellps="WGS84")


def through_the_wire(msg: object) -> object:
    sender, receiver = WireLink(1, 1), WireLink(1, 191)
    sender.send(msg)
    (parsed,) = receiver.receive(sender.take_written()[0])
    return parsed


def errors_m(p: np.ndarray, origin: GeoOrigin, home: HomePosition, home_map: np.ndarray) -> dict[str, float]:
    """The four errors (docstring above) of one map point ``p``, metres."""
    there = enu_to_global(p, origin, home.alt_amsl_m)
    float_m = float(np.linalg.norm(global_to_enu(there, origin, home.alt_amsl_m) - p))
    sent = through_the_wire(global_position_target(Target(1, 1), 0, there))
    setpoint = GlobalPosition(sent.lat_int / 1e7, sent.lon_int / 1e7, sent.alt)
    setpoint_m = float(np.linalg.norm(global_to_enu(setpoint, origin, home.alt_amsl_m) - p))
    fix = through_the_wire(mavlink.MAVLink_global_position_int_message(
        0, round(there.lat_deg * 1e7), round(there.lon_deg * 1e7), 0, round(there.relative_alt_m * 1000.0),
        0, 0, 0, 0))
    reported, _ = parse_global_position(fix)
    telemetry_m = float(np.linalg.norm(global_to_enu(reported, origin, home.alt_amsl_m) - p))
    azimuth_deg, _, distance_m = GEOD.inv(home.lon_deg, home.lat_deg, there.lon_deg, there.lat_deg)
    azimuth_rad = math.radians(azimuth_deg)
    true_ne = distance_m * np.array([math.cos(azimuth_rad), math.sin(azimuth_rad)])
    shifted, _ = enu_to_ned(p, 0.0, tuple(home_map))
    local_m = float(np.linalg.norm(shifted[:2] - true_ne))
    return {"float": float_m, "setpoint": setpoint_m, "telemetry": telemetry_m, "local": local_m}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="ridge-5km", help="a scenario with world.origin_*")
    parser.add_argument("--points", type=int, default=21, help="grid points per side")
    args = parser.parse_args()
    world = load_scenario(args.scenario).world
    origin = world.origin
    if origin is None:
        parser.error(f"--scenario {args.scenario}: the world has no world.origin_*")
    home = expected_home_of_scenario(args.scenario)
    home_map = global_to_enu(GlobalPosition(home.lat_deg, home.lon_deg, 0.0), origin, home.alt_amsl_m)
    worst = dict.fromkeys(("float", "setpoint", "telemetry", "local"), 0.0)
    for x in np.linspace(0.0, world.size_x_m, args.points):
        for y in np.linspace(0.0, world.size_y_m, args.points):
            for up_m in (0.0, 100.0):
                errors = errors_m(np.array([x, y, home_map[2] + up_m]), origin, home, home_map)
                worst = {key: max(worst[key], errors[key]) for key in worst}
    print(f"scenario {args.scenario}: {world.size_x_m:.0f} x {world.size_y_m:.0f} m, home at "
          f"({home_map[0]:.1f}, {home_map[1]:.1f}) m in map, {args.points}^2 x 2 points")
    print(f"  global, floats (enu_to_global -> global_to_enu)    worst {worst['float'] * 1e3:.6f} mm")
    print(f"  global, SET_POSITION_TARGET_GLOBAL_INT (degE7, m)  worst {worst['setpoint'] * 1e3:.2f} mm")
    print(f"  global, GLOBAL_POSITION_INT (degE7, mm)            worst {worst['telemetry'] * 1e3:.2f} mm")
    print(f"  local NED at home, shifted by the origin           worst {worst['local']:.3f} m")


if __name__ == "__main__":
    main()
