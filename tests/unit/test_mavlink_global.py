"""The MAVLink global frames: wire units, the emulator's global mode, the home check, and the
bridge's protocol flying in GLOBAL_POSITION_INT / SET_POSITION_TARGET_GLOBAL_INT.

Units as MAVLink's common.xml defines them (https://mavlink.io/en/messages/common.html):
GLOBAL_POSITION_INT lat/lon degE7, alt (AMSL) and relative_alt (above home) mm, vx/vy/vz cm/s;
HOME_POSITION latitude/longitude degE7, altitude mm; SET_POSITION_TARGET_GLOBAL_INT lat_int/lon_int
degE7, alt float metres (above home in MAV_FRAME_GLOBAL_RELATIVE_ALT_INT). Flights run on the
simulated clock of test_mavlink_protocol's Loop (through real MAVLink framing).
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from pyproj import Geod
from sar_core.errors import ConfigError
from sar_core.geo import GeoOrigin, to_geographic
from sar_core.scenario import load_scenario
from sar_core.world import build_world
from sar_sim.autopilot_emulator import EmulatedAutopilot, EmulatorConfig, build_parser, config_from_args
from sar_sim.frames import GlobalPosition, enu_to_global, global_to_enu
from sar_sim.mavlink_bridge import (
    HomeReference,
    MissionGeometry,
    expected_home,
    home_reference,
    mission_geometry,
)
from sar_sim.mavlink_config import FrameChoice, MavlinkConfig, resolve_frame
from sar_sim.mavlink_messages import (
    HomePosition,
    Target,
    global_position_target,
    mavlink,
    message_id,
    parse_global_position,
)
from sar_sim.mavlink_protocol import BridgeState, FlightError, FlightProtocol, GlobalPositionEvent
from test_mavlink_emulator import acks, command, on_wire
from test_mavlink_protocol import Loop, bridge_config
from test_mavlink_protocol import on_wire as protocol_on_wire

ORIGIN = GeoOrigin(36.5, -84.3, 300.0)
# The take-off point 5 km from the world origin, on ground 40 m above z = 0.
GEOMETRY = MissionGeometry(origin_enu_m=(4000.0, 3000.0, 40.0), takeoff_altitude_m=5.0)
GEOD = Geod(ellps="WGS84")


def home_at(east_m: float = 0.0, north_m: float = 0.0, up_m: float = 0.0) -> HomePosition:
    """A home this far from the world's expected take-off point."""
    x, y, z = GEOMETRY.origin_enu_m
    return expected_home(ORIGIN, MissionGeometry((x + east_m, y + north_m, z + up_m), 5.0))


def emulator_at(home: HomePosition, **options: Any) -> EmulatedAutopilot:
    return EmulatedAutopilot(
        EmulatorConfig(home_lat_deg=home.lat_deg, home_lon_deg=home.lon_deg, home_alt_amsl_m=home.alt_amsl_m,
                       **options)
    )


class GlobalLoop(Loop):
    """Loop with the protocol in the global frame and the bridge's home check."""

    def __init__(self, autopilot: str, home: HomePosition, config: MavlinkConfig | None = None,
                 **options: Any) -> None:
        super().__init__(autopilot, emulator=emulator_at(home, autopilot=autopilot, **options))
        self.config = config or bridge_config()
        self.references: list[HomeReference] = []
        self.protocol = FlightProtocol(self.config, 5.0, FrameChoice.GLOBAL, self._check)

    def _check(self, home: HomePosition) -> float:
        self.references.append(home_reference(home, ORIGIN, GEOMETRY, self.config))
        return self.references[-1].takeoff_altitude_m

    def pose_enu(self) -> np.ndarray:
        event = [e for e in self.events if isinstance(e, GlobalPositionEvent)][-1]
        return global_to_enu(event.position, ORIGIN, self.references[-1].reference_alt_amsl_m)


# --- wire units -----------------------------------------------------------------------------------


def test_global_setpoint_fields_are_dege7_and_metres_above_home() -> None:
    msg = on_wire(global_position_target(Target(1, 1), 1234, GlobalPosition(36.5000012, -84.3, 21.25)))
    assert msg.get_type() == "SET_POSITION_TARGET_GLOBAL_INT"
    assert (msg.lat_int, msg.lon_int, msg.alt) == (365000012, -843000000, 21.25)
    assert msg.coordinate_frame == mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT == 6
    assert msg.type_mask == 0x0DF8  # position only


def test_global_position_int_is_read_in_dege7_mm_and_cm_per_s() -> None:
    msg = on_wire(mavlink.MAVLink_global_position_int_message(0, 365000012, -843000000, 352250, 12250,
                                                              150, -200, -50, 9000))
    position, velocity = parse_global_position(msg)
    assert (position.lat_deg, position.lon_deg, position.relative_alt_m) == pytest.approx(
        (36.5000012, -84.3, 12.25), abs=1e-12)
    np.testing.assert_allclose(velocity, [1.5, -2.0, -0.5])


# --- the emulator's global mode ---------------------------------------------------------------------


def test_emulator_reports_global_position_and_home_as_the_mavlink_units_say() -> None:
    home = home_at()
    emulator = emulator_at(home, status_rate_hz=10.0)
    emulator.poll(0.0)
    emulator.position_ned_m = np.array([300.0, -400.0, -20.0])
    (fix,) = [m for m in emulator.poll(0.1) if m.get_type() == "GLOBAL_POSITION_INT"]
    lon, lat, _ = GEOD.fwd(home.lon_deg, home.lat_deg, math.degrees(math.atan2(-400.0, 300.0)), 500.0)
    assert (fix.lat, fix.lon) == (round(lat * 1e7), round(lon * 1e7))
    assert (fix.alt, fix.relative_alt) == (round((home.alt_amsl_m + 20.0) * 1000), 20000)
    emulator.handle(command(mavlink.MAV_CMD_REQUEST_MESSAGE, float(message_id("HOME_POSITION"))), 0.2)
    out = [m for m in emulator.poll(0.2) if m.get_type() in ("COMMAND_ACK", "HOME_POSITION")]
    assert [m.get_type() for m in out] == ["COMMAND_ACK", "HOME_POSITION"]  # the ACK comes first
    assert out[0].result == mavlink.MAV_RESULT_ACCEPTED
    assert (out[1].latitude, out[1].longitude, out[1].altitude) == (
        round(home.lat_deg * 1e7), round(home.lon_deg * 1e7), round(home.alt_amsl_m * 1000))


def test_emulator_flies_to_global_setpoints_relative_to_home_or_amsl() -> None:
    home = home_at()
    emulator = emulator_at(home)
    lon, lat, _ = GEOD.fwd(home.lon_deg, home.lat_deg, 90.0, 250.0)  # 250 m east of home
    for frame, alt_m in [(mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, 30.0),
                         (mavlink.MAV_FRAME_GLOBAL_INT, home.alt_amsl_m + 30.0)]:
        emulator.handle(on_wire(mavlink.MAVLink_set_position_target_global_int_message(
            0, 1, 1, frame, 0x0DF8, round(lat * 1e7), round(lon * 1e7), alt_m, *[0.0] * 8)), 0.0)
        np.testing.assert_allclose(emulator.setpoint_ned_m, [0.0, 250.0, -30.0], atol=0.02)
    emulator.handle(on_wire(mavlink.MAVLink_set_position_target_global_int_message(
        0, 1, 1, mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT, 0x0DF8, 0, 0, 5.0, *[0.0] * 8)), 0.0)
    assert (emulator.counters.setpoints, emulator.counters.setpoints_ignored) == (2, 1)
    assert emulator.counters.global_setpoints == 2


def test_emulator_without_gps_sends_no_global_messages_and_has_no_home() -> None:
    emulator = emulator_at(home_at(), gps=False, status_rate_hz=10.0)
    sent = [m.get_type() for i in range(20) for m in emulator.poll(i * 0.1)]
    assert "GLOBAL_POSITION_INT" not in sent and "LOCAL_POSITION_NED" in sent
    emulator.handle(command(mavlink.MAV_CMD_REQUEST_MESSAGE, float(message_id("HOME_POSITION"))), 2.0)
    assert acks(emulator, 2.0) == [(mavlink.MAV_CMD_REQUEST_MESSAGE, "MAV_RESULT_FAILED")]
    emulator.handle(command(mavlink.MAV_CMD_REQUEST_MESSAGE, 42999.0), 2.1)
    assert acks(emulator, 2.1) == [(mavlink.MAV_CMD_REQUEST_MESSAGE, "MAV_RESULT_UNSUPPORTED")]


# --- the home check: offset within the tolerances, refused beyond -----------------------------------


@pytest.mark.parametrize(("east_m", "north_m"), [(4.9, 0.0), (0.0, -4.9), (3.4, 3.4)])
def test_a_home_within_the_horizontal_tolerance_is_flown_where_it_is(east_m: float, north_m: float) -> None:
    config = MavlinkConfig(home_tolerance_m=5.0)
    reference = home_reference(home_at(east_m, north_m), ORIGIN, GEOMETRY, config)
    assert reference.horizontal_offset_m == pytest.approx(math.hypot(east_m, north_m), abs=0.02)
    x, y, z = GEOMETRY.origin_enu_m
    np.testing.assert_allclose(reference.position_enu_m, [x + east_m, y + north_m, z], atol=0.02)
    assert reference.reference_alt_amsl_m == pytest.approx(340.0)
    assert reference.takeoff_altitude_m == GEOMETRY.takeoff_altitude_m


@pytest.mark.parametrize(("east_m", "north_m"), [(5.1, 0.0), (0.0, -5.1), (3.7, 3.7)])
def test_a_home_beyond_the_horizontal_tolerance_is_refused(east_m: float, north_m: float) -> None:
    expected = (r"m from the world's take-off point \(4000.0, 3000.0\) m in map, ground at 340.00 m AMSL "
                r"\(limit mavlink.home_tolerance_m = 5.0 m\)")
    with pytest.raises(FlightError, match=expected):
        home_reference(home_at(east_m, north_m), ORIGIN, GEOMETRY, MavlinkConfig(home_tolerance_m=5.0))


@pytest.mark.parametrize("up_m", [9.9, -9.9])
def test_a_home_altitude_within_tolerance_keeps_the_worlds_ground_as_height_reference(up_m: float) -> None:
    reference = home_reference(home_at(up_m=up_m), ORIGIN, GEOMETRY, MavlinkConfig(home_alt_tolerance_m=10.0))
    assert reference.vertical_offset_m == pytest.approx(up_m, abs=1e-3)
    assert reference.reference_alt_amsl_m == pytest.approx(340.0)  # not the GPS altitude of home
    assert reference.position_enu_m[2] == 40.0


@pytest.mark.parametrize("up_m", [10.1, -10.1])
def test_a_home_altitude_beyond_tolerance_is_refused(up_m: float) -> None:
    expected = (f"home altitude .* is {re.escape(f'{up_m:+.1f}')} m from the world's take-off point "
                r".*\(limit mavlink.home_alt_tolerance_m = 10.0 m\)")
    with pytest.raises(FlightError, match=expected):
        home_reference(home_at(up_m=up_m), ORIGIN, GEOMETRY, MavlinkConfig(home_alt_tolerance_m=10.0))


def test_the_expected_home_is_the_take_off_point_in_wgs84() -> None:
    home = expected_home(ORIGIN, GEOMETRY)
    lon, lat = to_geographic(ORIGIN, 4000.0, 3000.0)
    assert (home.lat_deg, home.lon_deg, home.alt_amsl_m) == pytest.approx((float(lat), float(lon), 340.0))


# --- the protocol in the global frame -----------------------------------------------------------------


def test_global_flight_asks_for_home_and_streams_global_setpoints() -> None:
    # PX4 here; ArduPilot's global take-off is flown by test_a_home_sent_unasked_is_used_without_a_request
    # and by tests/ros/test_mavlink_global_flight.py.
    loop = GlobalLoop("px4", home_at(east_m=3.0))
    loop.run_until(loop.state_is(BridgeState.READY), 15.0)
    (request,) = [m for m in loop.sent_of("COMMAND_LONG") if m.command == mavlink.MAV_CMD_REQUEST_MESSAGE]
    assert request.param1 == message_id("HOME_POSITION")
    assert loop.emulator.counters.commands["MAV_CMD_REQUEST_MESSAGE"] == "MAV_RESULT_ACCEPTED"
    assert loop.sent_of("SET_POSITION_TARGET_LOCAL_NED") == []
    assert {m.coordinate_frame for m in loop.sent_of("SET_POSITION_TARGET_GLOBAL_INT")} == {6}
    # Home 3 m east of the take-off point: the vehicle is flown where it really is.
    x, y, z = GEOMETRY.origin_enu_m
    np.testing.assert_allclose(loop.pose_enu()[:2], [x + 3.0, y], atol=0.02)
    assert loop.pose_enu()[2] == pytest.approx(z + 5.0, abs=0.5)
    target = np.array([x + 30.0, y - 20.0, z + 25.0])
    loop.protocol.set_setpoint(enu_to_global(target, ORIGIN, 340.0), loop.now_s)
    loop.run_for(5.0)
    np.testing.assert_allclose(loop.pose_enu(), target, atol=0.02)  # degE7 is 1.1 cm
    status = loop.protocol.status_values()
    assert status["frame"] == "global" and status["home_alt_amsl_m"] == pytest.approx(340.0)
    assert "position_ned_m" not in status


def test_a_home_sent_unasked_is_used_without_a_request() -> None:
    loop = GlobalLoop("ardupilot", home_at())
    every_half_second = command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, float(message_id("HOME_POSITION")), 5e5)
    loop.emulator.handle(every_half_second, 0.0)
    loop.run_until(loop.state_is(BridgeState.READY), 15.0)
    assert "MAV_CMD_REQUEST_MESSAGE" not in loop.emulator.counters.commands


def test_a_home_far_from_the_take_off_point_fails_before_arming() -> None:
    loop = GlobalLoop("px4", home_at(east_m=20.0))
    loop.run_until(loop.state_is(BridgeState.FAILED), 10.0)
    assert loop.protocol.last_error.startswith("HOME_POSITION refused: home (")
    assert "20.0 m from the world's take-off point" in loop.protocol.last_error
    assert not loop.emulator.armed and "MAV_CMD_COMPONENT_ARM_DISARM" not in loop.emulator.counters.commands
    assert loop.sent_of("SET_POSITION_TARGET_GLOBAL_INT") == []


def test_an_autopilot_without_gps_fails_in_the_global_frame_with_the_reason() -> None:
    loop = GlobalLoop("ardupilot", home_at(), bridge_config(position_wait_s=1.0), gps=False)
    loop.run_until(loop.state_is(BridgeState.FAILED), 10.0)
    assert loop.protocol.last_error == "first GLOBAL_POSITION_INT: not done within 1.0 s"


def test_a_home_that_never_comes_fails_at_its_deadline() -> None:
    loop = GlobalLoop("ardupilot", home_at(), bridge_config(home_wait_s=1.0))
    send = loop.emulator._message
    loop.emulator._message = lambda name: send("SYS_STATUS" if name == "HOME_POSITION" else name)  # lost
    loop.run_until(loop.state_is(BridgeState.FAILED), 10.0)
    assert loop.emulator.counters.commands["MAV_CMD_REQUEST_MESSAGE"] == "MAV_RESULT_ACCEPTED"
    assert loop.protocol.last_error == "HOME_POSITION: not done within 1.0 s"


def test_the_global_frame_takes_global_setpoints_only() -> None:
    protocol = FlightProtocol(bridge_config(), 5.0, FrameChoice.GLOBAL, lambda home: 5.0)
    with pytest.raises(ValueError, match="the global frame takes a GlobalPosition setpoint"):
        protocol.set_setpoint([1.0, 2.0, 3.0], 0.0)
    with pytest.raises(ValueError, match="needs a resolved frame, and a home_check"):
        FlightProtocol(bridge_config(), 5.0, FrameChoice.GLOBAL)


# --- mavlink.frame ------------------------------------------------------------------------------------


@pytest.mark.parametrize(("choice", "has_origin", "frame"), [
    ("auto", True, FrameChoice.GLOBAL), ("auto", False, FrameChoice.LOCAL_NED),
    ("global", True, FrameChoice.GLOBAL), ("local_ned", True, FrameChoice.LOCAL_NED),
    ("local_ned", False, FrameChoice.LOCAL_NED),
])
def test_frame_choice(choice: str, has_origin: bool, frame: FrameChoice) -> None:
    assert resolve_frame(choice, has_origin) is frame


def test_global_frame_needs_the_worlds_origin() -> None:
    expected = "mavlink.frame: got 'global'; accepted: auto or local_ned in a world without world.origin_lat"
    with pytest.raises(ConfigError, match=expected):
        resolve_frame("global", False)
    with pytest.raises(ConfigError, match="mavlink.frame: got 'gps'; accepted: one of"):
        MavlinkConfig(frame="gps")


# --- the emulator placed at a scenario's take-off point -------------------------------------------------


def test_emulator_scenario_option_puts_home_where_the_bridge_expects_it(tmp_path: Path) -> None:
    world = {"size_x_m": 100.0, "size_y_m": 100.0, "max_altitude_m": 50.0, "bs_xy_m": [80.0, 80.0],
             "takeoff_xy_m": [20.0, 30.0]}
    plain = tmp_path / "plain.yaml"
    plain.write_text(yaml.safe_dump({"/**": {"ros__parameters": {"world": world}}}))
    geo = tmp_path / "geo.yaml"
    geo.write_text(yaml.safe_dump({"/**": {"ros__parameters": {"world": {
        **world, "origin_lat_deg": 36.5, "origin_lon_deg": -84.3, "origin_alt_m": 300.0}}}}))
    config = config_from_args(build_parser().parse_args(["--scenario", str(geo)]))
    scenario = load_scenario(geo)
    assert scenario.world.origin is not None
    geometry = mission_geometry(build_world(scenario.world), MavlinkConfig())
    home = expected_home(scenario.world.origin, geometry)
    assert (config.home_lat_deg, config.home_lon_deg, config.home_alt_amsl_m) == (
        home.lat_deg, home.lon_deg, home.alt_amsl_m)
    lon, lat = to_geographic(scenario.world.origin, 25.0, 35.0)  # the take-off cell's centre
    assert (home.lat_deg, home.lon_deg) == pytest.approx((float(lat), float(lon)), abs=1e-12)
    with pytest.raises(ConfigError, match="--scenario: got .*plain.yaml'; accepted: a scenario whose world"):
        config_from_args(build_parser().parse_args(["--scenario", str(plain)]))


def test_a_home_moved_far_in_flight_fails_the_flight_and_leaves_the_vehicle_holding() -> None:
    loop = GlobalLoop("px4", home_at())
    loop.run_until(loop.state_is(BridgeState.READY), 15.0)
    moved = home_at(east_m=30.0)  # as an autopilot re-homed at a wrong GPS fix would report
    loop.protocol.handle(protocol_on_wire(mavlink.MAVLink_home_position_message(
        round(moved.lat_deg * 1e7), round(moved.lon_deg * 1e7), round(moved.alt_amsl_m * 1000),
        0.0, 0.0, 0.0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0)), loop.now_s)
    loop.run_until(loop.state_is(BridgeState.FAILED), 10.0)
    assert "HOME_POSITION refused: home (" in loop.protocol.last_error
    assert loop.emulator.mode == "AUTO.LOITER" and loop.emulator.counters.offboard_losses == 0
