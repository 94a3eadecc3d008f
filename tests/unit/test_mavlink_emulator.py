"""The autopilot emulator on its own: handshake rules, ACKs, kinematics, faults, command line."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from sar_core.errors import ConfigError
from sar_sim.autopilot_emulator import (
    UNKNOWN_MESSAGE_ID,
    EmulatedAutopilot,
    EmulatorConfig,
    WireLink,
    build_parser,
    config_from_args,
)
from sar_sim.mavlink_messages import TYPE_MASK_POSITION_ONLY, mavlink

COMPANION = (1, 191)


def on_wire(msg: Any) -> Any:
    sender, receiver = WireLink(*COMPANION), WireLink(1, 1)
    sender.send(msg)
    (parsed,) = receiver.receive(sender.take_written()[0])
    return parsed


def command(cmd: int, *params: float) -> Any:
    p = list(params) + [0.0] * (7 - len(params))
    return on_wire(mavlink.MAVLink_command_long_message(1, 1, cmd, 0, *p))


def setpoint(
    x: float,
    y: float,
    z: float,
    frame: int = mavlink.MAV_FRAME_LOCAL_NED,
    mask: int = TYPE_MASK_POSITION_ONLY,
) -> Any:
    return on_wire(
        mavlink.MAVLink_set_position_target_local_ned_message(0, 1, 1, frame, mask, x, y, z, *[0.0] * 8)
    )


def acks(emulator: EmulatedAutopilot, now_s: float) -> list[tuple[int, str]]:
    out = emulator.poll(now_s)
    return [
        (m.command, mavlink.enums["MAV_RESULT"][m.result].name)
        for m in out
        if not isinstance(m, bytes) and m.get_type() == "COMMAND_ACK"
    ]


def set_mode(emulator: EmulatedAutopilot, now_s: float, main: int, sub: int = 0) -> str:
    emulator.handle(command(mavlink.MAV_CMD_DO_SET_MODE, 1.0, main, sub), now_s)
    ((_, result),) = acks(emulator, now_s)
    return result


def test_px4_refuses_offboard_without_a_setpoint_stream() -> None:
    emulator = EmulatedAutopilot(EmulatorConfig(autopilot="px4"))
    emulator.poll(0.0)
    assert set_mode(emulator, 0.1, 6) == "MAV_RESULT_TEMPORARILY_REJECTED"
    # 3 Hz for 0.9 s is not yet enough (1 s needed) ...
    for t in (0.2, 0.53, 0.86, 1.1):
        emulator.handle(setpoint(0.0, 0.0, -5.0), t)
    assert set_mode(emulator, 1.1, 6) == "MAV_RESULT_TEMPORARILY_REJECTED"
    emulator.handle(setpoint(0.0, 0.0, -5.0), 1.3)
    assert set_mode(emulator, 1.3, 6) == "MAV_RESULT_ACCEPTED"
    assert emulator.mode == "OFFBOARD"


def test_px4_stream_with_a_gap_over_half_a_second_starts_again() -> None:
    emulator = EmulatedAutopilot(EmulatorConfig(autopilot="px4"))
    emulator.poll(0.0)
    for t in (0.0, 0.4, 1.0, 1.4):  # gap 0.6 s between 0.4 and 1.0
        emulator.handle(setpoint(0.0, 0.0, -5.0), t)
    assert set_mode(emulator, 1.45, 6) == "MAV_RESULT_TEMPORARILY_REJECTED"


def test_px4_offboard_loss_falls_back_to_hold() -> None:
    emulator = EmulatedAutopilot(EmulatorConfig(autopilot="px4", offboard_loss_s=1.0))
    emulator.poll(0.0)
    for i in range(12):
        emulator.handle(setpoint(0.0, 0.0, -5.0), i * 0.1)
    assert set_mode(emulator, 1.1, 6) == "MAV_RESULT_ACCEPTED"
    emulator.poll(2.0)
    assert emulator.mode == "OFFBOARD"
    emulator.poll(2.2)
    assert emulator.mode == "AUTO.LOITER"
    assert emulator.counters.offboard_losses == 1
    assert "offboard lost" in emulator.events[-1][1]


def test_ardupilot_arming_takeoff_and_refusals() -> None:
    emulator = EmulatedAutopilot(EmulatorConfig(autopilot="ardupilot"))
    emulator.poll(0.0)
    emulator.handle(command(mavlink.MAV_CMD_NAV_TAKEOFF, *[0.0] * 6, 5.0), 0.1)
    assert acks(emulator, 0.1) == [
        (mavlink.MAV_CMD_NAV_TAKEOFF, "MAV_RESULT_DENIED")
    ]  # not GUIDED, not armed
    assert set_mode(emulator, 0.2, 99) == "MAV_RESULT_DENIED"
    assert set_mode(emulator, 0.2, 4) == "MAV_RESULT_ACCEPTED"
    emulator.handle(command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0), 0.3)
    assert acks(emulator, 0.3) == [(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, "MAV_RESULT_ACCEPTED")]
    emulator.handle(command(mavlink.MAV_CMD_NAV_TAKEOFF, *[0.0] * 6, 5.0), 0.4)
    assert acks(emulator, 0.4) == [(mavlink.MAV_CMD_NAV_TAKEOFF, "MAV_RESULT_ACCEPTED")]
    emulator.poll(1.4)  # 1 s at 5 m/s
    assert emulator.altitude_m == pytest.approx(5.0)
    emulator.handle(command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0.0), 1.5)
    assert acks(emulator, 1.5) == [(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, "MAV_RESULT_DENIED")]  # in the air
    emulator.handle(command(mavlink.MAV_CMD_DO_REPOSITION), 1.6)
    assert acks(emulator, 1.6) == [(mavlink.MAV_CMD_DO_REPOSITION, "MAV_RESULT_UNSUPPORTED")]


def test_px4_has_no_takeoff_command_here() -> None:
    emulator = EmulatedAutopilot(EmulatorConfig(autopilot="px4"))
    emulator.handle(command(mavlink.MAV_CMD_NAV_TAKEOFF, *[0.0] * 6, 5.0), 0.0)
    assert acks(emulator, 0.0) == [(mavlink.MAV_CMD_NAV_TAKEOFF, "MAV_RESULT_UNSUPPORTED")]


def test_reject_arming_fault() -> None:
    emulator = EmulatedAutopilot(EmulatorConfig(reject_arming=True))
    emulator.handle(command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0), 0.0)
    assert acks(emulator, 0.0) == [(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, "MAV_RESULT_DENIED")]
    assert not emulator.armed


def test_set_mode_message_is_acknowledged_with_its_message_id() -> None:
    emulator = EmulatedAutopilot(EmulatorConfig(autopilot="ardupilot"))
    emulator.handle(
        on_wire(mavlink.MAVLink_set_mode_message(1, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4)), 0.0
    )
    assert acks(emulator, 0.0) == [(mavlink.MAVLINK_MSG_ID_SET_MODE, "MAV_RESULT_ACCEPTED")]
    assert emulator.mode == "GUIDED"


def test_setpoints_in_other_frames_or_without_position_are_ignored() -> None:
    emulator = EmulatedAutopilot(EmulatorConfig())
    emulator.handle(setpoint(1.0, 2.0, -3.0, frame=mavlink.MAV_FRAME_BODY_NED), 0.0)
    emulator.handle(
        setpoint(1.0, 2.0, -3.0, mask=TYPE_MASK_POSITION_ONLY | mavlink.POSITION_TARGET_TYPEMASK_X_IGNORE),
        0.0,
    )
    assert (emulator.counters.setpoints, emulator.counters.setpoints_ignored) == (0, 2)
    emulator.handle(setpoint(1.0, 2.0, -3.0), 0.0)
    assert emulator.counters.setpoints == 1
    np.testing.assert_array_equal(emulator.setpoint_ned_m, [1.0, 2.0, -3.0])


def test_kinematics_respect_the_speed_limits() -> None:
    emulator = EmulatedAutopilot(EmulatorConfig(autopilot="px4", max_speed_mps=15.0, climb_rate_mps=5.0))
    emulator.poll(0.0)
    for i in range(12):
        emulator.handle(setpoint(300.0, 400.0, -50.0), i * 0.1)
    set_mode(emulator, 1.1, 6)
    emulator.handle(command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0), 1.1)
    emulator.poll(1.1)
    emulator.handle(setpoint(300.0, 400.0, -50.0), 2.1)
    emulator.poll(2.1)
    np.testing.assert_allclose(emulator.position_ned_m, [15.0 * 0.6, 15.0 * 0.8, -5.0])
    np.testing.assert_allclose(emulator.velocity_ned_mps, [9.0, 12.0, -5.0])


def test_heartbeat_fields_and_the_stop_fault() -> None:
    emulator = EmulatedAutopilot(EmulatorConfig(autopilot="px4", stop_heartbeats_after_s=2.0))
    beats = []
    for i in range(40):
        beats += [m for m in emulator.poll(i * 0.1) if m.get_type() == "HEARTBEAT"]
    assert len(beats) == 2  # at 0 s and 1 s; none from 2 s on
    assert beats[0].autopilot == mavlink.MAV_AUTOPILOT_PX4
    assert beats[0].type == mavlink.MAV_TYPE_QUADROTOR
    assert beats[0].custom_mode == 3 << 16  # POSCTL


def test_message_interval_changes_a_stream_rate() -> None:
    emulator = EmulatedAutopilot(EmulatorConfig(position_rate_hz=10.0))
    emulator.handle(command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 32.0, 500_000.0), 0.0)  # 2 Hz
    assert acks(emulator, 0.0) == [(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, "MAV_RESULT_ACCEPTED")]
    count = sum(m.get_type() == "LOCAL_POSITION_NED" for i in range(1, 101) for m in emulator.poll(i * 0.01))
    assert count == 2
    emulator.handle(command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 9999.0, 1e5), 1.0)
    assert acks(emulator, 1.0) == [(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, "MAV_RESULT_DENIED")]


def test_drops_are_seeded_and_near_the_rate() -> None:
    def dropped(seed: int) -> int:
        emulator = EmulatedAutopilot(EmulatorConfig(drop_rate=0.1, seed=seed, position_rate_hz=100.0))
        for i in range(1000):
            emulator.poll(i * 0.01)
        return emulator.counters.dropped_out

    assert dropped(7) == dropped(7)
    total = 1000 * 2 + 10 + 20  # LOCAL_POSITION_NED and ATTITUDE at 100 Hz, heartbeat, status pair
    assert 0.07 * total < dropped(7) < 0.13 * total


def test_garbage_is_noise_bad_crc_and_unknown_ids_in_turn() -> None:
    emulator = EmulatedAutopilot(EmulatorConfig(garbage_rate_hz=10.0, heartbeat_rate_hz=0.001))
    garbage = [item for i in range(31) for item in emulator.poll(i * 0.01 * 10) if isinstance(item, bytes)]
    assert len(garbage) == emulator.counters.garbage_sent >= 3
    receiver = WireLink(1, 191)
    kinds = [msg.get_type() for data in garbage[:3] for msg in receiver.receive(data)]
    assert kinds == ["BAD_DATA", "BAD_DATA", f"UNKNOWN_{UNKNOWN_MESSAGE_ID}"]
    assert UNKNOWN_MESSAGE_ID not in mavlink.mavlink_map


def test_pilot_mode_change_and_unknown_mode() -> None:
    emulator = EmulatedAutopilot(EmulatorConfig())
    emulator.pilot_selects_mode("LAND")
    assert emulator.mode == "LAND"
    with pytest.raises(ValueError, match="unknown ardupilot mode 'OFFBOARD'"):
        emulator.pilot_selects_mode("OFFBOARD")


def test_command_line_defaults_and_options() -> None:
    parser = build_parser()
    assert config_from_args(parser.parse_args([])) == EmulatorConfig()
    args = parser.parse_args(
        [
            "--autopilot",
            "px4",
            "--drop-rate",
            "0.1",
            "--reject-arming",
            "--start-position-ned-m",
            "1",
            "2",
            "0",
        ]
    )
    config = config_from_args(args)
    assert (config.autopilot, config.drop_rate, config.reject_arming) == ("px4", 0.1, True)
    assert config.start_position_ned_m == [1.0, 2.0, 0.0]
    with pytest.raises(ConfigError, match="emulator.drop_rate: got 0.95"):
        config_from_args(parser.parse_args(["--drop-rate", "0.95"]))
    with pytest.raises(ConfigError, match="emulator.connection: got 'nowhere'"):
        EmulatorConfig(connection="nowhere")
