"""FlightProtocol (the bridge's pure MAVLink logic) against the autopilot emulator, in process.

Both sides run on a simulated clock and talk through WireLink, which frames every message as
on the wire (sequence numbers, CRC, signing) and parses it back with pymavlink's robust
parser, so the tests are exact and fast: a minute of flight takes well under a second.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from sar_core.errors import ConfigError
from sar_sim.autopilot_emulator import EmulatedAutopilot, EmulatorConfig, WireLink
from sar_sim.mavlink_config import MavlinkConfig
from sar_sim.mavlink_messages import (
    FLIGHT_MODES,
    TYPE_MASK_POSITION_ONLY,
    Autopilot,
    ModeRole,
    enum_name,
    mavlink,
    message_id,
    mode_name,
    parse_heartbeat,
    px4_custom_mode,
)
from sar_sim.mavlink_protocol import (
    BridgeState,
    FlightProtocol,
    LinkEvent,
    LogEvent,
    LogLevel,
    PositionEvent,
    StateEvent,
)

DT_S = 0.01
ALTITUDE_M = 5.0
FAST = dict(command_timeout_s=1.0, command_retry_s=0.25, heartbeat_wait_s=2.0)


def bridge_config(**overrides: Any) -> MavlinkConfig:
    return MavlinkConfig(**{**FAST, **overrides})


class Loop:
    """The protocol and an emulated autopilot joined by two WireLink ends on a simulated clock."""

    def __init__(
        self,
        autopilot: str = "ardupilot",
        config: MavlinkConfig | None = None,
        emulator: EmulatedAutopilot | None = None,
        bridge_key: bytes | None = None,
        vehicle_key: bytes | None = None,
        **emulator_options: Any,
    ) -> None:
        self.protocol = FlightProtocol(config or bridge_config(), ALTITUDE_M)
        self.emulator = emulator or EmulatedAutopilot(EmulatorConfig(autopilot=autopilot, **emulator_options))
        self.bridge_end = WireLink(1, 191, bridge_key)
        self.vehicle_end = WireLink(
            self.emulator.config.system_id, self.emulator.config.component_id, vehicle_key
        )
        self.now_s = 0.0
        self.events: list[Any] = []
        self.sent: list[Any] = []

    def step(self) -> None:
        self.now_s = round(self.now_s + DT_S, 6)
        for msg in self.protocol.poll(self.now_s):
            self.sent.append(msg)
            self.bridge_end.send(msg)
        for item in self.emulator.poll(self.now_s):
            self.vehicle_end.send(item)
        for data in self.bridge_end.take_written():
            for msg in self.vehicle_end.receive(data):
                self.emulator.handle(msg, self.now_s)
        for data in self.vehicle_end.take_written():
            for msg in self.bridge_end.receive(data):
                self.protocol.handle(msg, self.now_s)
        self.events += self.protocol.take_events()

    def run_for(self, duration_s: float) -> None:
        for _ in range(round(duration_s / DT_S)):
            self.step()

    def run_until(self, condition: Callable[[], bool], timeout_s: float) -> None:
        end_s = self.now_s + timeout_s
        while not condition():
            assert self.now_s < end_s, (
                f"not reached within {timeout_s} s: state {self.protocol.state}, "
                f"step {self.protocol.step!r}, error {self.protocol.last_error!r}, "
                f"vehicle {self.emulator.events}"
            )
            self.step()

    def state_is(self, state: BridgeState) -> Callable[[], bool]:
        return lambda: self.protocol.state is state

    def setpoint(self, position_ned_m: list[float]) -> None:
        self.protocol.set_setpoint(position_ned_m, self.now_s)

    def logs(self, level: LogLevel | None = None) -> list[str]:
        return [
            e.text for e in self.events if isinstance(e, LogEvent) and (level is None or e.level is level)
        ]

    def states(self) -> list[BridgeState]:
        return [e.state for e in self.events if isinstance(e, StateEvent)]

    def sent_of(self, kind: str) -> list[Any]:
        return [m for m in self.sent if m.get_type() == kind]

    def fly_to(self, target_ned_m: list[float], timeout_s: float = 20.0) -> None:
        self.setpoint(target_ned_m)
        self.run_until(lambda: np.allclose(self.emulator.position_ned_m, target_ned_m, atol=1e-6), timeout_s)


def on_wire(msg: Any, system_id: int = 1, component_id: int = 1) -> Any:
    """``msg`` as the receiver sees it (with source ids), after framing and parsing."""
    sender, receiver = WireLink(system_id, component_id), WireLink(255, 0)
    sender.send(msg)
    (parsed,) = receiver.receive(sender.take_written()[0])
    return parsed


def heartbeat(mav_autopilot: int, custom_mode: int = 0, armed: bool = False) -> Any:
    base_mode = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (
        mavlink.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0
    )
    return mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_QUADROTOR, mav_autopilot, base_mode, custom_mode, mavlink.MAV_STATE_STANDBY, 3
    )


# --- the vocabulary ------------------------------------------------------------------------


def test_named_constants_have_the_documented_values() -> None:
    assert TYPE_MASK_POSITION_ONLY == 0x0DF8
    assert px4_custom_mode(6) == 6 << 16 == 393216
    assert FLIGHT_MODES[Autopilot.ARDUPILOT][ModeRole.CONTROL].set_mode_params() == (1.0, 4.0, 0.0)
    assert FLIGHT_MODES[Autopilot.PX4][ModeRole.CONTROL].set_mode_params() == (1.0, 6.0, 0.0)
    assert FLIGHT_MODES[Autopilot.PX4][ModeRole.CONTROL].custom_mode == 6 << 16
    assert FLIGHT_MODES[Autopilot.PX4][ModeRole.HOLD].custom_mode == (4 << 16) | (3 << 24)
    assert FLIGHT_MODES[Autopilot.ARDUPILOT][ModeRole.LAND].custom_mode == 9
    assert message_id("LOCAL_POSITION_NED") == 32
    assert message_id("SET_POSITION_TARGET_LOCAL_NED") == 84


def test_enum_and_mode_names() -> None:
    assert enum_name("MAV_RESULT", 2) == "MAV_RESULT_DENIED"
    assert enum_name("MAV_CMD", 400) == "MAV_CMD_COMPONENT_ARM_DISARM"
    assert enum_name("MAV_RESULT", 99) == "MAV_RESULT 99"
    assert mode_name(Autopilot.PX4, 6 << 16) == "OFFBOARD"
    assert mode_name(Autopilot.ARDUPILOT, 4) == "GUIDED"
    assert mode_name(Autopilot.ARDUPILOT, 17) == "custom 17"
    assert mode_name(None, 4) == "custom 4"


def test_parse_heartbeat_tells_autopilots_apart_and_ignores_invalid_senders() -> None:
    ardupilot = parse_heartbeat(on_wire(heartbeat(mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, 4, armed=True), 7, 1))
    assert ardupilot is not None
    assert (ardupilot.system_id, ardupilot.component_id) == (7, 1)
    assert ardupilot.autopilot is Autopilot.ARDUPILOT and ardupilot.armed and ardupilot.custom_mode == 4
    px4 = parse_heartbeat(on_wire(heartbeat(mavlink.MAV_AUTOPILOT_PX4), 2, 1))
    assert px4 is not None and px4.autopilot is Autopilot.PX4 and not px4.armed
    generic = parse_heartbeat(on_wire(heartbeat(mavlink.MAV_AUTOPILOT_GENERIC)))
    assert generic is not None and generic.autopilot is None
    gcs = mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3)
    assert parse_heartbeat(on_wire(gcs, 255, 190)) is None
    assert parse_heartbeat(on_wire(mavlink.MAVLink_attitude_message(0, 0, 0, 0, 0, 0, 0))) is None


def test_takeoff_altitude_must_be_positive() -> None:
    with pytest.raises(ConfigError, match="mavlink.takeoff_altitude_m: got 0.0"):
        FlightProtocol(bridge_config(), 0.0)
    with pytest.raises(ConfigError, match="mavlink.takeoff_altitude_m"):
        FlightProtocol(bridge_config(), math.nan)


# --- heartbeat wait --------------------------------------------------------------------------


def test_no_heartbeat_fails_at_the_deadline_while_our_heartbeat_runs_at_1_hz() -> None:
    protocol = FlightProtocol(bridge_config(heartbeat_wait_s=2.0), ALTITUDE_M)
    sent: list[Any] = []
    now_s = 0.0
    while now_s < 1.99:
        now_s = round(now_s + DT_S, 6)
        sent += protocol.poll(now_s)
    assert protocol.state is BridgeState.CONNECTING
    protocol.poll(2.02)
    assert protocol.state is BridgeState.FAILED
    assert protocol.last_error == "no autopilot heartbeat within 2.0 s on udpin:127.0.0.1:14550"
    assert protocol.finished
    heartbeats = [m for m in sent if m.get_type() == "HEARTBEAT"]
    assert len(heartbeats) == 2  # at 0.01 s and 1.01 s
    assert heartbeats[0].type == mavlink.MAV_TYPE_ONBOARD_CONTROLLER
    assert heartbeats[0].autopilot == mavlink.MAV_AUTOPILOT_INVALID
    assert all(m.get_type() == "HEARTBEAT" for m in sent)


def test_ground_station_heartbeats_are_not_taken_for_the_autopilot() -> None:
    protocol = FlightProtocol(bridge_config(), ALTITUDE_M)
    protocol.poll(0.0)
    gcs = mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3)
    protocol.handle(on_wire(gcs, 255, 190), 0.5)
    assert protocol.autopilot is None
    protocol.handle(on_wire(heartbeat(mavlink.MAV_AUTOPILOT_PX4), 3, 1), 0.6)
    assert protocol.autopilot is not None
    assert (protocol.autopilot.system_id, protocol.autopilot.component_id) == (3, 1)
    status = protocol.status_values()
    assert (status["autopilot"], status["target_system"], status["target_component"]) == ("px4", 3, 1)


def test_autopilot_system_id_selects_one_vehicle() -> None:
    protocol = FlightProtocol(bridge_config(autopilot_system_id=3), ALTITUDE_M)
    protocol.poll(0.0)
    protocol.handle(on_wire(heartbeat(mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA), 2, 1), 0.1)
    assert protocol.autopilot is None
    protocol.handle(on_wire(heartbeat(mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA), 3, 1), 0.2)
    assert protocol.autopilot is not None and protocol.autopilot.system_id == 3


def test_an_unsupported_flight_stack_is_refused() -> None:
    protocol = FlightProtocol(bridge_config(), ALTITUDE_M)
    protocol.poll(0.0)
    protocol.handle(on_wire(heartbeat(mavlink.MAV_AUTOPILOT_GENERIC), 1, 1), 0.1)
    assert protocol.state is BridgeState.FAILED
    assert protocol.last_error == "autopilot MAV_AUTOPILOT_GENERIC of system 1 is neither ArduPilot nor PX4"


def test_the_target_ids_come_from_the_heartbeat() -> None:
    loop = Loop("ardupilot", system_id=42, component_id=1)
    loop.run_until(loop.state_is(BridgeState.READY), 15.0)
    commands = loop.sent_of("COMMAND_LONG") + loop.sent_of("SET_POSITION_TARGET_LOCAL_NED")
    assert commands and {(m.target_system, m.target_component) for m in commands} == {(42, 1)}


# --- handshakes --------------------------------------------------------------------------------


def test_ardupilot_guided_handshake_then_setpoints_move_the_vehicle() -> None:
    loop = Loop("ardupilot")
    loop.run_until(loop.state_is(BridgeState.READY), 15.0)
    vehicle = loop.emulator
    assert [text for _, text in vehicle.events] == [
        "mode STABILIZE -> GUIDED (commanded)",
        "armed (commanded)",
        f"taking off to {ALTITUDE_M} m",
    ]
    assert list(vehicle.counters.commands) == [
        "MAV_CMD_SET_MESSAGE_INTERVAL",
        "MAV_CMD_DO_SET_MODE",
        "MAV_CMD_COMPONENT_ARM_DISARM",
        "MAV_CMD_NAV_TAKEOFF",
    ]
    assert set(vehicle.counters.commands.values()) == {"MAV_RESULT_ACCEPTED"}
    # ArduPilot ignores position targets during the take-off climb: the stream starts after it.
    assert vehicle.counters.first_setpoint_s == loop.now_s
    takeoff = loop.sent_of("COMMAND_LONG")[-1]
    assert takeoff.command == mavlink.MAV_CMD_NAV_TAKEOFF and takeoff.param7 == ALTITUDE_M
    mode = next(m for m in loop.sent_of("COMMAND_LONG") if m.command == mavlink.MAV_CMD_DO_SET_MODE)
    assert (mode.param1, mode.param2) == (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4.0)

    loop.fly_to([30.0, -20.0, -15.0])
    assert loop.protocol.state is BridgeState.FOLLOWING
    setpoints = loop.sent_of("SET_POSITION_TARGET_LOCAL_NED")
    assert {(m.coordinate_frame, m.type_mask) for m in setpoints} == {(mavlink.MAV_FRAME_LOCAL_NED, 0x0DF8)}
    assert [setpoints[-1].x, setpoints[-1].y, setpoints[-1].z] == [30.0, -20.0, -15.0]


def test_a_new_setpoint_is_sent_on_the_next_poll() -> None:
    loop = Loop("ardupilot")
    loop.run_until(loop.state_is(BridgeState.READY), 15.0)
    loop.run_for(0.05)  # between two ticks of the 10 Hz stream
    sent = len(loop.sent)
    loop.setpoint([1.0, 2.0, -6.0])
    loop.step()
    (target,) = [m for m in loop.sent[sent:] if m.get_type() == "SET_POSITION_TARGET_LOCAL_NED"]
    assert [target.x, target.y, target.z] == [1.0, 2.0, -6.0]


def test_setpoints_stream_at_a_steady_rate() -> None:
    loop = Loop("ardupilot", config=bridge_config(setpoint_rate_hz=10.0))
    loop.run_until(loop.state_is(BridgeState.READY), 15.0)
    before = len(loop.sent_of("SET_POSITION_TARGET_LOCAL_NED"))
    loop.run_for(3.0)
    assert 29 <= len(loop.sent_of("SET_POSITION_TARGET_LOCAL_NED")) - before <= 31


def test_px4_offboard_handshake_streams_first_then_switches_then_arms() -> None:
    loop = Loop("px4", config=bridge_config(offboard_prestream_s=1.5))
    loop.run_until(loop.state_is(BridgeState.READY), 15.0)
    vehicle = loop.emulator
    events = dict((text, time_s) for time_s, text in vehicle.events)
    assert list(events) == ["mode POSCTL -> OFFBOARD (commanded)", "armed (commanded)"]
    first_setpoint_s = vehicle.counters.first_setpoint_s
    assert first_setpoint_s is not None
    assert events["mode POSCTL -> OFFBOARD (commanded)"] - first_setpoint_s > 1.0
    assert events["armed (commanded)"] > events["mode POSCTL -> OFFBOARD (commanded)"]
    mode = next(m for m in loop.sent_of("COMMAND_LONG") if m.command == mavlink.MAV_CMD_DO_SET_MODE)
    assert (mode.param1, mode.param2, mode.param3) == (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 6.0, 0.0)
    assert "MAV_CMD_NAV_TAKEOFF" not in vehicle.counters.commands
    assert vehicle.altitude_m == pytest.approx(ALTITUDE_M, abs=0.5)

    loop.fly_to([-40.0, 25.0, -20.0])
    assert vehicle.counters.offboard_losses == 0


def test_a_setpoint_during_take_off_is_followed_once_airborne() -> None:
    loop = Loop("px4")
    loop.run_until(loop.state_is(BridgeState.STARTING), 10.0)
    loop.setpoint([10.0, 10.0, -10.0])
    loop.run_until(loop.state_is(BridgeState.FOLLOWING), 15.0)
    assert BridgeState.READY not in loop.states()
    loop.run_until(lambda: np.allclose(loop.emulator.position_ned_m, [10.0, 10.0, -10.0]), 10.0)


def test_monitor_mode_takes_off_only_on_the_first_setpoint() -> None:
    loop = Loop("ardupilot", config=bridge_config(takeoff_at_start=False))
    loop.run_until(loop.state_is(BridgeState.MONITORING), 10.0)
    loop.run_for(3.0)
    assert not loop.emulator.armed and loop.emulator.events == []
    assert any(isinstance(e, PositionEvent) for e in loop.events)
    loop.setpoint([5.0, 0.0, -8.0])
    loop.run_until(lambda: np.allclose(loop.emulator.position_ned_m, [5.0, 0.0, -8.0]), 20.0)
    assert loop.protocol.state is BridgeState.FOLLOWING


# --- command acknowledgement -------------------------------------------------------------------


@pytest.mark.parametrize("autopilot", ["ardupilot", "px4"])
def test_refused_arming_is_reported_by_mav_result_name_and_left_safe(autopilot: str) -> None:
    loop = Loop(autopilot, reject_arming=True)
    loop.run_until(lambda: loop.protocol.finished, 20.0)
    assert loop.protocol.state is BridgeState.FAILED
    assert loop.protocol.last_error == "MAV_CMD_COMPONENT_ARM_DISARM refused: MAV_RESULT_DENIED"
    assert "MAV_CMD_COMPONENT_ARM_DISARM refused: MAV_RESULT_DENIED" in loop.logs(LogLevel.ERROR)
    vehicle = loop.emulator
    # Not armed, and handed to the hold mode instead of being left in GUIDED / OFFBOARD.
    assert not vehicle.armed
    assert vehicle.mode == ("AUTO.LOITER" if autopilot == "px4" else "LOITER")
    sent = len(loop.sent)
    loop.run_for(3.0)
    assert {m.get_type() for m in loop.sent[sent:]} == {"HEARTBEAT"}
    assert vehicle.counters.offboard_losses == 0


def scripted_autopilot(
    ack: Callable[[Any], int | None],
) -> tuple[FlightProtocol, Callable[[float], list[Any]]]:
    """A protocol fed by a scripted ArduPilot: heartbeats and positions, ACKs chosen by ``ack``."""
    protocol = FlightProtocol(bridge_config(), ALTITUDE_M)
    position = mavlink.MAVLink_local_position_ned_message(0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)

    def advance(now_s: float) -> list[Any]:
        out = protocol.poll(now_s)
        protocol.handle(on_wire(heartbeat(mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA)), now_s)
        protocol.handle(on_wire(position), now_s)
        for msg in out:
            if msg.get_type() == "COMMAND_LONG" and (result := ack(msg)) is not None:
                reply = mavlink.MAVLink_command_ack_message(msg.command, result, 0, 0, 1, 191)
                protocol.handle(on_wire(reply), now_s)
        return out

    return protocol, advance


def test_a_missing_ack_is_retried_then_fails_at_the_deadline() -> None:
    def ack(msg: Any) -> int | None:
        return None if msg.command == mavlink.MAV_CMD_DO_SET_MODE else mavlink.MAV_RESULT_ACCEPTED

    protocol, advance = scripted_autopilot(ack)
    sent: list[Any] = []
    now_s = 0.0
    while protocol.state is not BridgeState.FAILED:
        now_s = round(now_s + DT_S, 6)
        sent += advance(now_s)
        assert now_s < 10.0
    assert protocol.last_error == "no COMMAND_ACK for MAV_CMD_DO_SET_MODE within 1.0 s (5 attempts)"
    tries = [m for m in sent if m.get_type() == "COMMAND_LONG" and m.command == mavlink.MAV_CMD_DO_SET_MODE]
    assert [m.confirmation for m in tries] == [0, 1, 2, 3, 4]


def test_in_progress_stops_the_retries_until_the_final_ack() -> None:
    acks: dict[int, int] = {}

    def ack(msg: Any) -> int | None:
        if msg.command != mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            return mavlink.MAV_RESULT_ACCEPTED
        acks[msg.confirmation] = acks.get(msg.confirmation, 0) + 1
        return mavlink.MAV_RESULT_IN_PROGRESS

    protocol, advance = scripted_autopilot(ack)
    now_s = 0.0
    while protocol.step != "arming":
        now_s = round(now_s + DT_S, 6)
        advance(now_s)
    for _ in range(50):
        now_s = round(now_s + DT_S, 6)
        advance(now_s)
    assert acks == {0: 1}  # one attempt, answered IN_PROGRESS, not repeated
    protocol.handle(
        on_wire(mavlink.MAVLink_command_ack_message(400, mavlink.MAV_RESULT_ACCEPTED, 0, 0, 1, 191)), now_s
    )
    advance(round(now_s + DT_S, 6))
    assert protocol.step.startswith("taking off")


def test_temporarily_rejected_is_tried_again_until_accepted() -> None:
    answers = {0: mavlink.MAV_RESULT_TEMPORARILY_REJECTED, 1: mavlink.MAV_RESULT_TEMPORARILY_REJECTED}

    def ack(msg: Any) -> int:
        if msg.command != mavlink.MAV_CMD_DO_SET_MODE:
            return mavlink.MAV_RESULT_ACCEPTED
        return answers.get(msg.confirmation, mavlink.MAV_RESULT_ACCEPTED)   # "later", twice

    protocol, advance = scripted_autopilot(ack)
    sent: list[Any] = []
    now_s = 0.0
    while protocol.step != "arming":
        now_s = round(now_s + DT_S, 6)
        sent += advance(now_s)
        assert now_s < 5.0 and protocol.state is not BridgeState.FAILED, protocol.last_error
    tries = [m for m in sent if m.get_type() == "COMMAND_LONG" and m.command == mavlink.MAV_CMD_DO_SET_MODE]
    assert [m.confirmation for m in tries] == [0, 1, 2]


def test_temporarily_rejected_until_the_deadline_fails_naming_the_result() -> None:
    def ack(msg: Any) -> int:
        if msg.command == mavlink.MAV_CMD_DO_SET_MODE:
            return mavlink.MAV_RESULT_TEMPORARILY_REJECTED
        return mavlink.MAV_RESULT_ACCEPTED

    protocol, advance = scripted_autopilot(ack)
    now_s = 0.0
    while protocol.state is not BridgeState.FAILED:
        now_s = round(now_s + DT_S, 6)
        advance(now_s)
        assert now_s < 10.0
    expected = "MAV_CMD_DO_SET_MODE refused: MAV_RESULT_TEMPORARILY_REJECTED 5 times within 1.0 s"
    assert protocol.last_error == expected


def test_an_optional_command_refused_is_a_warning_only() -> None:
    def ack(msg: Any) -> int:
        if msg.command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            return mavlink.MAV_RESULT_UNSUPPORTED
        return mavlink.MAV_RESULT_ACCEPTED

    protocol, advance = scripted_autopilot(ack)
    events: list[Any] = []
    now_s = 0.0
    while protocol.step != "arming":
        now_s = round(now_s + DT_S, 6)
        advance(now_s)
        events += protocol.take_events()
        assert now_s < 5.0
    warnings = [e.text for e in events if isinstance(e, LogEvent) and e.level is LogLevel.WARNING]
    assert warnings.count("MAV_CMD_SET_MESSAGE_INTERVAL refused: MAV_RESULT_UNSUPPORTED") == 4
    assert protocol.state is BridgeState.STARTING


# --- watchdogs -------------------------------------------------------------------------------


@pytest.mark.parametrize("autopilot", ["ardupilot", "px4"])
def test_lost_heartbeat_stops_all_sending_and_stays_stopped(autopilot: str) -> None:
    loop = Loop(autopilot, config=bridge_config(heartbeat_lost_s=3.0))
    loop.fly_to([20.0, 0.0, -10.0], timeout_s=30.0)
    loop.emulator.heartbeats_enabled = False
    loop.run_until(loop.state_is(BridgeState.LINK_LOST), 5.0)
    assert "autopilot heartbeat lost for 3." in loop.protocol.last_error
    assert loop.protocol.last_error in loop.logs(LogLevel.ERROR)
    assert loop.protocol.finished
    sent = len(loop.sent)
    loop.emulator.heartbeats_enabled = True
    loop.run_for(3.0)
    loop.protocol.request_stop(loop.now_s)  # nothing to hand over: the link was lost
    loop.run_for(1.0)
    assert {m.get_type() for m in loop.sent[sent:]} == {"HEARTBEAT"}
    assert loop.protocol.state is BridgeState.LINK_LOST


def test_heartbeats_not_other_messages_keep_the_link_alive() -> None:
    loop = Loop("ardupilot", config=bridge_config(heartbeat_lost_s=2.5), stop_heartbeats_after_s=20.0)
    loop.run_until(loop.state_is(BridgeState.LINK_LOST), 30.0)
    # LOCAL_POSITION_NED kept coming at 10 Hz: only heartbeats count.
    assert loop.now_s == pytest.approx(20.0 + 2.5, abs=1.05)


def test_stale_setpoints_hold_position_then_resume() -> None:
    loop = Loop("ardupilot", config=bridge_config(setpoint_timeout_s=2.0))
    loop.run_until(loop.state_is(BridgeState.READY), 15.0)
    loop.setpoint([100.0, 0.0, -5.0])  # far: still flying when the planner goes quiet
    loop.run_until(loop.state_is(BridgeState.HOLDING), 3.0)
    assert "planner setpoints stale for 2.0 s (limit 2.0 s): holding position" in loop.logs(LogLevel.WARNING)
    # The hold point is the last reported position (10 Hz telemetry), where the vehicle stops.
    held = loop.protocol.streaming_target_ned
    assert held is not None and 20.0 < held[0] < 40.0
    loop.run_for(1.0)
    assert np.allclose(loop.emulator.position_ned_m, held, atol=1e-9)
    loop.run_for(1.0)
    assert np.allclose(loop.emulator.position_ned_m, held, atol=1e-9)
    loop.fly_to([0.0, 0.0, -5.0])
    assert loop.protocol.state is BridgeState.FOLLOWING


@pytest.mark.parametrize(
    ("autopilot", "action", "mode"),
    [
        ("ardupilot", "rtl", "RTL"),
        ("ardupilot", "land", "LAND"),
        ("px4", "rtl", "AUTO.RTL"),
        ("px4", "land", "AUTO.LAND"),
    ],
)
def test_stale_setpoints_rtl_or_land_hand_the_vehicle_over(autopilot: str, action: str, mode: str) -> None:
    loop = Loop(autopilot, config=bridge_config(setpoint_timeout_s=3.0, failsafe_action=action))
    loop.fly_to([20.0, 10.0, -10.0], timeout_s=30.0)
    loop.run_until(lambda: loop.emulator.mode == mode, 3.0)
    assert loop.protocol.state is BridgeState.FAILSAFE
    loop.run_for(0.5)
    streamed = loop.emulator.counters.setpoints
    loop.run_until(lambda: not loop.emulator.armed, 30.0)
    assert loop.emulator.counters.setpoints == streamed  # stream stopped once the mode was accepted
    assert loop.emulator.landed
    assert loop.emulator.counters.offboard_losses == 0
    home = [0.0, 0.0] if action == "rtl" else [20.0, 10.0]
    assert np.allclose(loop.emulator.position_ned_m[:2], home, atol=0.1)


def test_a_pilot_taking_over_ends_the_stream() -> None:
    loop = Loop("ardupilot")
    loop.fly_to([10.0, 0.0, -5.0])
    loop.emulator.pilot_selects_mode("LOITER")
    loop.run_until(loop.state_is(BridgeState.OVERRIDDEN), 2.0)
    assert (
        loop.protocol.last_error
        == "autopilot left GUIDED (now LOITER, armed): control handed back, setpoints stopped"
    )
    assert loop.protocol.streaming_target_ned is None
    loop.setpoint([50.0, 0.0, -5.0])
    loop.step()
    assert "setpoints ignored while overridden" in loop.logs(LogLevel.WARNING)


@pytest.mark.parametrize(
    ("autopilot", "action", "mode"),
    [
        ("ardupilot", "hold", "LOITER"),
        ("px4", "hold", "AUTO.LOITER"),
        ("px4", "land", "AUTO.LAND"),
    ],
)
def test_stop_commands_a_safe_mode_before_the_stream_ends(autopilot: str, action: str, mode: str) -> None:
    loop = Loop(autopilot, config=bridge_config(failsafe_action=action))
    loop.fly_to([10.0, 5.0, -8.0], timeout_s=30.0)
    loop.protocol.request_stop(loop.now_s)
    loop.run_until(lambda: loop.protocol.finished, 3.0)
    assert loop.protocol.state is BridgeState.STOPPED
    assert loop.emulator.mode == mode
    loop.run_for(3.0)
    assert loop.emulator.counters.offboard_losses == 0


def test_stop_before_the_autopilot_is_heard_stops_at_once() -> None:
    protocol = FlightProtocol(bridge_config(), ALTITUDE_M)
    protocol.poll(0.0)
    protocol.request_stop(0.1)
    assert protocol.state is BridgeState.STOPPED and protocol.finished


# --- faults on the wire ----------------------------------------------------------------------------


@pytest.mark.parametrize("autopilot", ["ardupilot", "px4"])
def test_ten_percent_packet_loss_still_flies(autopilot: str) -> None:
    loop = Loop(autopilot, config=bridge_config(heartbeat_lost_s=5.0), drop_rate=0.1, seed=3)
    loop.fly_to([30.0, 30.0, -12.0], timeout_s=40.0)
    assert loop.emulator.counters.dropped_in > 0 and loop.emulator.counters.dropped_out > 0
    assert loop.protocol.last_error == ""


def test_malformed_and_unknown_messages_are_ignored_and_logged() -> None:
    loop = Loop("ardupilot", garbage_rate_hz=5.0, seed=1)
    loop.fly_to([15.0, 0.0, -5.0], timeout_s=30.0)
    counters = loop.protocol.counters
    assert counters.malformed > 0 and counters.unknown > 0
    summaries = [t for t in loop.logs(LogLevel.WARNING) if t.startswith("ignored ")]
    assert summaries and "unknown MAVLink messages so far" in summaries[0]
    status = loop.protocol.status_values()
    assert (
        status["malformed_messages"] == counters.malformed and status["unknown_messages"] == counters.unknown
    )


def test_non_finite_local_position_is_dropped() -> None:
    protocol = FlightProtocol(bridge_config(), ALTITUDE_M)
    protocol.poll(0.0)
    protocol.handle(on_wire(heartbeat(mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA)), 0.0)
    bad = mavlink.MAVLink_local_position_ned_message(0, math.nan, 0.0, 0.0, 0.0, 0.0, 0.0)
    protocol.handle(on_wire(bad), 0.1)
    assert protocol.telemetry.position is None
    assert protocol.counters.malformed == 1


@pytest.mark.parametrize(
    ("bridge_key", "vehicle_key", "error"),
    [
        (b"k" * 32, b"k" * 32, ""),
        # The autopilot drops every unsigned command: nothing is acknowledged.
        (None, b"k" * 32, "no COMMAND_ACK for MAV_CMD_DO_SET_MODE within 1.0 s (5 attempts)"),
        # The bridge drops everything signed with another key: no autopilot is heard.
        (b"x" * 32, b"k" * 32, "no autopilot heartbeat within 2.0 s on udpin:127.0.0.1:14550"),
    ],
)
def test_signing(bridge_key: bytes | None, vehicle_key: bytes, error: str) -> None:
    loop = Loop("ardupilot", bridge_key=bridge_key, vehicle_key=vehicle_key)
    loop.run_until(lambda: loop.protocol.state in (BridgeState.READY, BridgeState.FAILED), 30.0)
    assert loop.protocol.last_error == error
    if not error:
        assert loop.protocol.state is BridgeState.READY
        assert loop.emulator.counters.bad_input == 0
    else:
        assert loop.protocol.state is BridgeState.FAILED
        assert not loop.emulator.armed
    if bridge_key is None:
        assert loop.emulator.counters.bad_input > 0


# --- telemetry --------------------------------------------------------------------------------


def test_radio_status_becomes_a_link_event_in_db() -> None:
    loop = Loop("ardupilot", radio_status_rate_hz=2.0, radio_rssi=180, radio_noise=60)
    loop.run_for(1.0)
    links = [e for e in loop.events if isinstance(e, LinkEvent)]
    assert links
    assert links[0].snr_db == pytest.approx((180 - 60) / 1.9)
    assert links[0].rsrp_dbm == pytest.approx(180 / 1.9 - 127.0)
    assert links[0].source == "RADIO_STATUS"


def test_unknown_radio_values_give_no_link_event() -> None:
    protocol = FlightProtocol(bridge_config(), ALTITUDE_M)
    protocol.poll(0.0)
    protocol.handle(on_wire(mavlink.MAVLink_radio_status_message(255, 255, 100, 40, 40, 0, 0), 51, 68), 0.1)
    assert protocol.take_events() == []


def test_position_status_and_autopilot_text() -> None:
    loop = Loop("px4", start_position_ned_m=[3.0, 4.0, 0.0])
    loop.run_until(loop.state_is(BridgeState.READY), 15.0)
    positions = [e for e in loop.events if isinstance(e, PositionEvent)]
    assert np.allclose(positions[0].position_ned_m, [3.0, 4.0, 0.0])
    loop.protocol.handle(
        on_wire(mavlink.MAVLink_statustext_message(mavlink.MAV_SEVERITY_WARNING, b"Low battery")), loop.now_s
    )
    assert "autopilot says: Low battery" in [
        e.text for e in loop.protocol.take_events() if isinstance(e, LogEvent)
    ]
    loop.run_for(1.0)  # GLOBAL_POSITION_INT comes at 1 Hz
    status = loop.protocol.status_values()
    assert status["state"] == "ready" and status["mode"] == "OFFBOARD" and status["armed"] is True
    assert status["relative_alt_m"] == pytest.approx(ALTITUDE_M, abs=0.5)
    assert status["battery_v"] == pytest.approx(16.0)
    assert 0.0 <= status["heartbeat_age_s"] <= 1.0
