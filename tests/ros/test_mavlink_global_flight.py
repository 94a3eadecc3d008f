"""``sar-uav mission --mavlink`` over a geo-referenced world: the bridge flies in global frames.

A test-only scenario: ``SMALL_WORLD`` (helpers/small_scenario.py) with a geographic origin, so
``mavlink.frame`` auto resolves to global. The ArduPilot emulator (no PX4 pre-stream: 1.5 s
less; in this process, as in test_mavlink_mission_flight.py, whose ``run_mission`` and
``free_udp_port`` it reuses) stands at the world's take-off point in WGS84; the test checks that
every setpoint it obeyed was a SET_POSITION_TARGET_GLOBAL_INT and that the bridge asked for its
HOME_POSITION.
"""

from __future__ import annotations

from pathlib import Path

from helpers.small_scenario import write_small_scenario
from sar_core.reachability import reachable_mask
from sar_core.scenario import load_scenario
from sar_core.world import build_world
from sar_sim.autopilot_emulator import EmulatorConfig, EmulatorServer
from sar_sim.frames import GlobalPosition, global_to_enu
from sar_sim.mavlink_bridge import expected_home, mission_geometry
from sar_sim.mavlink_config import MavlinkConfig
from test_mavlink_mission_flight import free_udp_port, run_mission

SCENARIO = "900mhz-5pct"
ORIGIN = {"origin_lat_deg": 36.5, "origin_lon_deg": -84.3, "origin_alt_m": 300.0}
GOAL_MOVES_EAST = 3


def test_a_mission_flies_in_global_frames_through_the_bridge(tmp_path: Path) -> None:
    scenario = write_small_scenario(SCENARIO, tmp_path / "small-geo.yaml", ORIGIN)
    world_config = load_scenario(scenario).world
    world = build_world(world_config)
    origin = world_config.origin
    assert origin is not None
    geometry = mission_geometry(world, MavlinkConfig())
    home = expected_home(origin, geometry)
    i, j, k = world.takeoff_cell
    goal_cell = (i + GOAL_MOVES_EAST, j, k)
    assert reachable_mask(world)[goal_cell], "the small world's goal cell must be reachable"
    goal_m = tuple(float(v) for v in world.grid.cell_center_m(goal_cell))
    port = free_udp_port()
    config = EmulatorConfig(
        autopilot="ardupilot", connection=f"udpout:127.0.0.1:{port}", max_speed_mps=30.0, climb_rate_mps=10.0,
        home_lat_deg=home.lat_deg, home_lon_deg=home.lon_deg, home_alt_amsl_m=home.alt_amsl_m,
    )
    with EmulatorServer(config) as server:
        result, report = run_mission(port, tmp_path, scenario=str(scenario), goal_m=goal_m)
        with server.locked():
            vehicle = server.emulator
            final_ned = vehicle.position_ned_m.copy()
            final_lat_lon = vehicle.global_of(final_ned[0], final_ned[1])
            counters, mode = vehicle.counters, vehicle.mode
    assert result.returncode == 0, result.stdout + result.stderr
    assert report["arrived"] and report["crashes"] == 0
    assert report["vehicle"]["frame"] == "global" and "global frame" in result.stdout
    flown = [step["cell"] for step in report["flown"]]
    assert flown[0] == list(world.takeoff_cell) and flown[-1] == list(goal_cell)
    # Every setpoint the vehicle obeyed was global, and the bridge asked for the home.
    assert counters.setpoints == counters.global_setpoints > 0 and counters.setpoints_ignored == 0
    assert counters.commands["MAV_CMD_REQUEST_MESSAGE"] == "MAV_RESULT_ACCEPTED"
    # Where the vehicle really is (its own lat/lon, heights above home = the world's ground there)
    # lies in the goal cell of the map: the global round trip put it there.
    final = GlobalPosition(*final_lat_lon, -float(final_ned[2]))
    final_enu = global_to_enu(final, origin, home.alt_amsl_m)
    assert world.grid.cell_of(final_enu) == goal_cell
    assert mode == "LOITER"  # left holding by the bridge's safe stop
