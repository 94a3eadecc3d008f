"""A kinematic ArduPilot Copter / PX4 stand-in that speaks MAVLink 2, for tests and for people.

``EmulatedAutopilot`` is the vehicle without I/O: it takes received messages (``handle``)
and returns what to send (``poll``), with the time passed in, so that tests can fly it on
a simulated clock through ``WireLink`` (an in-memory byte pipe framed exactly as on the
wire). ``EmulatorServer`` runs it over a real pymavlink connection (UDP on 127.0.0.1 by
default) in a thread; ``main`` is the ``autopilot_emulator`` executable::

    ros2 run sar_sim autopilot_emulator --autopilot px4 --connection udpout:127.0.0.1:14550

What it implements
    * HEARTBEAT (ArduPilot ``MAV_AUTOPILOT_ARDUPILOTMEGA`` or ``MAV_AUTOPILOT_PX4``, quadrotor,
      armed flag, custom mode), LOCAL_POSITION_NED, ATTITUDE, GLOBAL_POSITION_INT, SYS_STATUS
      and optionally RADIO_STATUS; rates changeable with ``MAV_CMD_SET_MESSAGE_INTERVAL``, one
      message on demand with ``MAV_CMD_REQUEST_MESSAGE`` (ACK first, then the message).
    * Global mode (``gps``, the default: a vehicle with a GPS fix and a home): GLOBAL_POSITION_INT
      (lat/lon degE7, alt AMSL and relative_alt above home in mm, velocities cm/s), HOME_POSITION
      (on request or at a set interval) and SET_POSITION_TARGET_GLOBAL_INT in
      MAV_FRAME_GLOBAL_RELATIVE_ALT_INT (alt in m above home) or MAV_FRAME_GLOBAL_INT (AMSL), as
      ArduPilot's GUIDED and PX4's OFFBOARD take them. Home is the local NED origin at
      ``home_lat_deg``, ``home_lon_deg``, ``home_alt_amsl_m``; the vehicle's local <-> global model
      is the geodesic one of an azimuthal equidistant plane at home (pyproj ``Geod``, WGS84). With
      ``--no-gps`` it is an autopilot without GPS: no global messages, global setpoints ignored,
      HOME_POSITION requests answered ``MAV_RESULT_FAILED`` (no home), as ArduPilot does.
    * ArduPilot: ``MAV_CMD_DO_SET_MODE`` / ``SET_MODE`` (STABILIZE 0, GUIDED 4, LOITER 5, RTL 6,
      LAND 9), arming in those modes, ``MAV_CMD_NAV_TAKEOFF`` in GUIDED when armed on the
      ground; position targets are obeyed in GUIDED once the take-off climb is done.
    * PX4: OFFBOARD (main mode 6) is refused unless setpoints have been arriving, with no
      gap over 0.5 s (above 2 Hz), for ``offboard_min_stream_s``; arming in OFFBOARD needs
      the same; in OFFBOARD the vehicle flies to the latest setpoint, and when setpoints stop
      for ``offboard_loss_s`` it falls back to AUTO.LOITER and counts an offboard loss.
    * Every COMMAND_LONG gets a COMMAND_ACK (ACCEPTED, DENIED, TEMPORARILY_REJECTED or
      UNSUPPORTED).

Kinematics
    A point that flies straight to its goal at ``max_speed_mps`` horizontally and
    ``climb_rate_mps`` vertically. The ground is its home altitude (NED z = 0) only for
    landing (LAND, RTL: it touches down there and disarms); in flight it follows targets
    below home too, since the terrain is the planner's business.

Faults (config fields, and attributes that tests may flip at run time)
    ``stop_heartbeats_after_s`` / ``heartbeats_enabled``; ``reject_arming``; ``drop_rate``
    (each packet, both ways, dropped with this probability by the seeded generator);
    ``garbage_rate_hz`` (noise bytes, frames with a bad CRC and frames of an unknown message
    id, in turn).
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import math
import struct
import sys
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from pymavlink import mavutil
from pyproj import Geod
from sar_core.errors import ConfigError
from sar_core.params import check_fields, field_specs, from_flat, spec

from sar_sim.mavlink_config import check_connection, load_signing_key
from sar_sim.mavlink_messages import (
    CM_PER_M,
    DEG_E7_PER_DEG,
    MM_PER_M,
    TYPE_MASK_POSITION_IGNORED,
    enum_name,
    mavlink,
    message_id,
)

PREFIX = "emulator."
WGS84_GEOD = Geod(ellps="WGS84")
GLOBAL_SETPOINT_FRAMES = (mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mavlink.MAV_FRAME_GLOBAL_INT)
"""Frames of SET_POSITION_TARGET_GLOBAL_INT it obeys: alt above home, or AMSL."""
GPS_MESSAGES = ("GLOBAL_POSITION_INT", "HOME_POSITION")
PX4_MIN_SETPOINT_RATE_HZ = 2.0
"""PX4 leaves (or refuses) OFFBOARD when setpoints come slower than this."""
ARDUPILOT_FORCE_DISARM = 21196.0
"""Param 2 of MAV_CMD_COMPONENT_ARM_DISARM that forces a disarm in flight."""
LANDED_TOLERANCE_M = 0.05
SERVER_POLL_S = 0.002
"""Longest wait of the server thread for input between two vehicle steps."""
EVENT_LOG_PERIOD_S = 0.2
"""How often the command line prints the emulator's new events."""
UNKNOWN_MESSAGE_ID = 42999
"""A message id that no dialect defines: the emulator's 'unknown message' fault."""

ARDUPILOT_MODES = {0: "STABILIZE", 4: "GUIDED", 5: "LOITER", 6: "RTL", 9: "LAND"}
ARDUPILOT_START_MODE = 0


def _px4(main: int, sub: int = 0) -> int:
    return (main << 16) | (sub << 24)


PX4_MODES = {
    _px4(3): "POSCTL",
    _px4(6): "OFFBOARD",
    _px4(4, 3): "AUTO.LOITER",
    _px4(4, 5): "AUTO.RTL",
    _px4(4, 6): "AUTO.LAND",
}
PX4_START_MODE = _px4(3)
CONTROL_MODES = {"GUIDED", "OFFBOARD"}
HOLD_MODES = {"LOITER", "AUTO.LOITER", "STABILIZE", "POSCTL"}
LAND_MODES = {"LAND", "AUTO.LAND"}
RTL_MODES = {"RTL", "AUTO.RTL"}


@dataclass(frozen=True)
class EmulatorConfig:
    """Options ``--<name>`` of ``autopilot_emulator`` (fields ``emulator.<name>``)."""

    connection: str = spec("udpout:127.0.0.1:14550", "pymavlink connection to the companion computer")
    autopilot: str = spec("ardupilot", "Flight stack to emulate", choices=["ardupilot", "px4"])
    system_id: int = spec(1, "MAVLink system id of the vehicle", min_value=1, max_value=255)
    component_id: int = spec(1, "MAVLink component id of the autopilot", min_value=1, max_value=255)
    heartbeat_rate_hz: float = spec(
        1.0, "HEARTBEAT rate", "Hz", min_value=0.0, min_exclusive=True, max_value=50.0
    )
    position_rate_hz: float = spec(
        10.0,
        "Default LOCAL_POSITION_NED and ATTITUDE rate",
        "Hz",
        min_value=0.0,
        min_exclusive=True,
        max_value=200.0,
    )
    status_rate_hz: float = spec(
        1.0,
        "Default GLOBAL_POSITION_INT and SYS_STATUS rate",
        "Hz",
        min_value=0.0,
        min_exclusive=True,
        max_value=50.0,
    )
    radio_status_rate_hz: float = spec(
        0.0, "RADIO_STATUS rate; 0 = none", "Hz", min_value=0.0, max_value=50.0
    )
    radio_rssi: int = spec(180, "RADIO_STATUS rssi (SiK units)", min_value=0, max_value=254)
    radio_noise: int = spec(60, "RADIO_STATUS noise (SiK units)", min_value=0, max_value=254)
    max_speed_mps: float = spec(
        15.0, "Horizontal speed", "m/s", min_value=0.0, min_exclusive=True, max_value=100.0
    )
    climb_rate_mps: float = spec(
        5.0, "Vertical speed", "m/s", min_value=0.0, min_exclusive=True, max_value=50.0
    )
    start_position_ned_m: list[float] = spec(
        [0.0, 0.0, 0.0], "Start position in the local NED frame (on the ground: z = 0)", "m", length=3
    )
    home_lat_deg: float = spec(
        47.397742, "Latitude of the local origin", "deg", min_value=-90.0, max_value=90.0
    )
    home_lon_deg: float = spec(
        8.545594, "Longitude of the local origin", "deg", min_value=-180.0, max_value=180.0
    )
    home_alt_amsl_m: float = spec(488.0, "Altitude of the local origin above mean sea level", "m")
    scenario: str = spec(
        "",
        "Scenario (name or file) of a geo-referenced world: home_lat_deg/lon_deg/alt_amsl_m are set to "
        "its take-off point, where mavlink_bridge expects the vehicle; empty = the home_* values",
    )
    gps: bool = spec(
        True,
        "Has a GPS fix and a home (the local origin): sends GLOBAL_POSITION_INT and HOME_POSITION, "
        "obeys SET_POSITION_TARGET_GLOBAL_INT; --no-gps = local NED only",
    )
    offboard_min_stream_s: float = spec(
        1.0, "PX4: setpoint stream needed before OFFBOARD or arming in it", "s", min_value=0.0, max_value=60.0
    )
    offboard_loss_s: float = spec(
        1.0,
        "PX4: setpoint silence that ends OFFBOARD (COM_OF_LOSS_T)",
        "s",
        min_value=0.0,
        min_exclusive=True,
        max_value=60.0,
    )
    reject_arming: bool = spec(False, "Fault: refuse every arming command (as a failed pre-arm check)")
    stop_heartbeats_after_s: float = spec(
        0.0, "Fault: stop sending HEARTBEAT after this long; 0 = never", "s", min_value=0.0, max_value=1e6
    )
    drop_rate: float = spec(
        0.0, "Fault: probability of dropping each packet, both ways", min_value=0.0, max_value=0.9
    )
    garbage_rate_hz: float = spec(
        0.0, "Fault: malformed and unknown-id frames sent per second", "Hz", min_value=0.0, max_value=100.0
    )
    seed: int = spec(0, "Seed of the fault generator (drops, garbage)", min_value=0, max_value=2**32 - 1)
    signing_key_file: str = spec("", "MAVLink 2 signing key file (64 hex digits); unsigned input is rejected")

    def __post_init__(self) -> None:
        check_fields(self, PREFIX)
        check_connection(PREFIX + "connection", self.connection)


class _Timer:
    """A steady-rate timer on the caller's clock; a rate of 0 never fires."""

    def __init__(self, rate_hz: float) -> None:
        self.rate_hz = rate_hz
        self._next_s: float | None = None

    def due(self, now_s: float) -> bool:
        if self.rate_hz <= 0.0:
            return False
        if self._next_s is None:
            self._next_s = now_s
        if now_s < self._next_s:
            return False
        following = self._next_s + 1.0 / self.rate_hz
        self._next_s = following if following > now_s else now_s + 1.0 / self.rate_hz
        return True


@dataclass
class EmulatorCounters:
    """What the emulator saw; tests assert on these."""

    commands: dict[str, str] = dataclasses.field(default_factory=dict)
    """Last MAV_RESULT name sent for each command name."""
    setpoints: int = 0
    first_setpoint_s: float | None = None
    setpoints_ignored: int = 0
    global_setpoints: int = 0
    """Of ``setpoints``, those that came as SET_POSITION_TARGET_GLOBAL_INT."""
    companion_heartbeats: int = 0
    offboard_losses: int = 0
    dropped_in: int = 0
    dropped_out: int = 0
    garbage_sent: int = 0
    bad_input: int = 0


class EmulatedAutopilot:
    """The emulated vehicle (see the module docstring); not thread-safe, one caller at a time."""

    def __init__(self, config: EmulatorConfig) -> None:
        self.config = config
        self.px4 = config.autopilot == "px4"
        self.modes = PX4_MODES if self.px4 else ARDUPILOT_MODES
        self.rng = np.random.default_rng(config.seed)
        self.heartbeats_enabled = True
        self.reject_arming = config.reject_arming
        self.drop_rate = config.drop_rate
        self.counters = EmulatorCounters()
        self.events: list[tuple[float, str]] = []
        """(time in s, what happened): mode changes, arming, take-off, offboard losses."""
        self.position_ned_m = np.array(config.start_position_ned_m, dtype=np.float64)
        self.velocity_ned_mps = np.zeros(3)
        self.yaw_ned_rad = 0.0
        self.armed = False
        self.on_ground = True
        self.custom_mode = PX4_START_MODE if self.px4 else ARDUPILOT_START_MODE
        self.hold_ned_m = self.position_ned_m.copy()
        self.setpoint_ned_m: npt.NDArray[np.float64] | None = None
        self.takeoff_altitude_m: float | None = None
        self._stream_start_s: float | None = None
        self._last_setpoint_s: float | None = None
        self._start_s: float | None = None
        self._last_step_s: float | None = None
        self._now = 0.0
        self._garbage_kind = 0
        self._scratch = mavlink.MAVLink(None, srcSystem=config.system_id, srcComponent=config.component_id)
        self._outbox: list[Any] = []
        self._timers = {
            "HEARTBEAT": _Timer(config.heartbeat_rate_hz),
            "LOCAL_POSITION_NED": _Timer(config.position_rate_hz),
            "ATTITUDE": _Timer(config.position_rate_hz),
            "GLOBAL_POSITION_INT": _Timer(config.status_rate_hz),
            "SYS_STATUS": _Timer(config.status_rate_hz),
            "RADIO_STATUS": _Timer(config.radio_status_rate_hz),
            "HOME_POSITION": _Timer(0.0),  # on request, or at an interval asked for
        }
        self._garbage_timer = _Timer(config.garbage_rate_hz)
        self._stream_ids = {message_id(name): name for name in self._timers if name != "HEARTBEAT"}

    # --- state as the tests see it --------------------------------------------------------

    @property
    def mode(self) -> str:
        return self.modes.get(self.custom_mode, f"custom {self.custom_mode}")

    @property
    def altitude_m(self) -> float:
        return -float(self.position_ned_m[2])

    @property
    def landed(self) -> bool:
        """On the ground: at the start, and after landing in LAND or RTL. In flight the vehicle
        may go below its home altitude (z > 0), as a real one does in a valley."""
        return self.on_ground

    def pilot_selects_mode(self, name: str) -> None:
        """A mode change made on the vehicle's side (an RC pilot taking over)."""
        custom = {mode: custom for custom, mode in self.modes.items()}.get(name)
        if custom is None:
            known = ", ".join(sorted(self.modes.values()))
            raise ValueError(f"unknown {self.config.autopilot} mode {name!r}; known: {known}")
        self._enter_mode(custom, "pilot")

    def _event(self, text: str) -> None:
        self.events.append((self._now, text))

    # --- input ----------------------------------------------------------------------------

    def handle(self, msg: Any, now_s: float) -> None:
        """Take in one received message (after the drop fault)."""
        self._now = now_s
        if self.drop_rate > 0.0 and self.rng.random() < self.drop_rate:
            self.counters.dropped_in += 1
            return
        kind = msg.get_type()
        if kind == "BAD_DATA" or kind.startswith("UNKNOWN_"):
            self.counters.bad_input += 1
        elif kind == "HEARTBEAT":
            if msg.type == mavlink.MAV_TYPE_ONBOARD_CONTROLLER:
                self.counters.companion_heartbeats += 1
        elif kind == "COMMAND_LONG":
            self._on_command(msg)
        elif kind == "SET_MODE":
            self._on_set_mode_message(msg)
        elif kind == "SET_POSITION_TARGET_LOCAL_NED":
            self._on_setpoint(msg)
        elif kind == "SET_POSITION_TARGET_GLOBAL_INT":
            self._on_global_setpoint(msg)

    def _addressed_to_me(self, msg: Any) -> bool:
        return msg.target_system in (0, self.config.system_id) and msg.target_component in (
            0,
            self.config.component_id,
        )

    def _on_command(self, msg: Any) -> None:
        if not self._addressed_to_me(msg):
            return
        handlers = {
            mavlink.MAV_CMD_DO_SET_MODE: self._cmd_set_mode,
            mavlink.MAV_CMD_COMPONENT_ARM_DISARM: self._cmd_arm_disarm,
            mavlink.MAV_CMD_NAV_TAKEOFF: self._cmd_takeoff,
            mavlink.MAV_CMD_SET_MESSAGE_INTERVAL: self._cmd_message_interval,
            mavlink.MAV_CMD_REQUEST_MESSAGE: self._cmd_request_message,
        }
        handler = handlers.get(msg.command)
        result = handler(msg) if handler is not None else mavlink.MAV_RESULT_UNSUPPORTED
        name = enum_name("MAV_CMD", msg.command)
        self.counters.commands[name] = enum_name("MAV_RESULT", result)
        self._ack(msg, msg.command, result)
        if msg.command == mavlink.MAV_CMD_REQUEST_MESSAGE and result == mavlink.MAV_RESULT_ACCEPTED:
            self._outbox.append(self._message(self._stream_ids[int(msg.param1)]))

    def _ack(self, msg: Any, command: int, result: int) -> None:
        self._outbox.append(
            mavlink.MAVLink_command_ack_message(
                command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()
            )
        )

    def _cmd_set_mode(self, msg: Any) -> int:
        if not int(msg.param1) & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return mavlink.MAV_RESULT_DENIED
        custom = _px4(int(msg.param2), int(msg.param3)) if self.px4 else int(msg.param2)
        return self._switch_mode(custom)

    def _on_set_mode_message(self, msg: Any) -> None:
        if msg.target_system != self.config.system_id:
            return
        if not msg.base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            result = mavlink.MAV_RESULT_DENIED
        else:
            result = self._switch_mode(msg.custom_mode)
        # ArduPilot answers SET_MODE with a COMMAND_ACK whose command is the message id.
        self._ack(msg, message_id("SET_MODE"), result)

    def _switch_mode(self, custom_mode: int) -> int:
        name = self.modes.get(custom_mode)
        if name is None:
            return mavlink.MAV_RESULT_DENIED
        if name == "OFFBOARD" and not self._stream_ok():
            return mavlink.MAV_RESULT_TEMPORARILY_REJECTED
        self._enter_mode(custom_mode, "commanded")
        return mavlink.MAV_RESULT_ACCEPTED

    def _enter_mode(self, custom_mode: int, why: str) -> None:
        if custom_mode != self.custom_mode:
            self._event(f"mode {self.mode} -> {self.modes[custom_mode]} ({why})")
        self.custom_mode = custom_mode
        self.hold_ned_m = self.position_ned_m.copy()
        self.takeoff_altitude_m = None

    def _cmd_arm_disarm(self, msg: Any) -> int:
        if msg.param1 == 0.0:
            if self.landed or msg.param2 == ARDUPILOT_FORCE_DISARM:
                self._set_armed(False, "commanded")
                return mavlink.MAV_RESULT_ACCEPTED
            return mavlink.MAV_RESULT_DENIED
        if self.reject_arming:
            self._event("arming refused (fault switch)")
            return mavlink.MAV_RESULT_DENIED
        if self.mode == "OFFBOARD" and not self._stream_ok():
            return mavlink.MAV_RESULT_DENIED
        self._set_armed(True, "commanded")
        return mavlink.MAV_RESULT_ACCEPTED

    def _set_armed(self, armed: bool, why: str) -> None:
        if armed != self.armed:
            self._event(f"{'armed' if armed else 'disarmed'} ({why})")
        self.armed = armed
        self.hold_ned_m = self.position_ned_m.copy()

    def _cmd_takeoff(self, msg: Any) -> int:
        if self.px4:
            return mavlink.MAV_RESULT_UNSUPPORTED
        if self.mode != "GUIDED" or not self.armed or not self.landed:
            return mavlink.MAV_RESULT_DENIED
        altitude_m = float(msg.param7)
        if not math.isfinite(altitude_m) or altitude_m <= 0.0:
            return mavlink.MAV_RESULT_DENIED
        self.takeoff_altitude_m = altitude_m
        self._event(f"taking off to {altitude_m} m")
        return mavlink.MAV_RESULT_ACCEPTED

    def _cmd_message_interval(self, msg: Any) -> int:
        name = self._stream_ids.get(int(msg.param1))
        if name is None:
            return mavlink.MAV_RESULT_DENIED
        interval_us = float(msg.param2)
        if interval_us < 0.0:
            self._timers[name].rate_hz = 0.0
        elif interval_us > 0.0:
            self._timers[name].rate_hz = 1e6 / interval_us
        return mavlink.MAV_RESULT_ACCEPTED

    def _cmd_request_message(self, msg: Any) -> int:
        """MAV_CMD_REQUEST_MESSAGE: param1 is the message id; the message follows the ACK."""
        name = self._stream_ids.get(int(msg.param1))
        if name is None:
            return mavlink.MAV_RESULT_UNSUPPORTED
        if name in GPS_MESSAGES and not self.config.gps:
            return mavlink.MAV_RESULT_FAILED  # no fix, no home: nothing to send
        return mavlink.MAV_RESULT_ACCEPTED

    def _on_setpoint(self, msg: Any) -> None:
        if not self._addressed_to_me(msg):
            return
        position = np.array([msg.x, msg.y, msg.z], dtype=np.float64)
        usable = (
            msg.coordinate_frame == mavlink.MAV_FRAME_LOCAL_NED
            and not msg.type_mask & TYPE_MASK_POSITION_IGNORED
            and np.all(np.isfinite(position))
        )
        self._take_setpoint(position if usable else None)

    def _on_global_setpoint(self, msg: Any) -> None:
        """SET_POSITION_TARGET_GLOBAL_INT: lat_int/lon_int degE7, alt in m (above home or AMSL)."""
        if not self._addressed_to_me(msg):
            return
        usable = (
            self.config.gps
            and msg.coordinate_frame in GLOBAL_SETPOINT_FRAMES
            and not msg.type_mask & TYPE_MASK_POSITION_IGNORED
            and math.isfinite(msg.alt)
            and abs(msg.lat_int) <= 90 * DEG_E7_PER_DEG
            and abs(msg.lon_int) <= 180 * DEG_E7_PER_DEG
        )
        if not usable:
            self._take_setpoint(None)
            return
        north, east = self.local_of(msg.lat_int / DEG_E7_PER_DEG, msg.lon_int / DEG_E7_PER_DEG)
        above_home_m = float(msg.alt)
        if msg.coordinate_frame == mavlink.MAV_FRAME_GLOBAL_INT:
            above_home_m -= self.config.home_alt_amsl_m
        self.counters.global_setpoints += 1
        self._take_setpoint(np.array([north, east, -above_home_m]))

    def _take_setpoint(self, position: npt.NDArray[np.float64] | None) -> None:
        """A position target in local NED (None: unusable, counted and ignored)."""
        if position is None:
            self.counters.setpoints_ignored += 1
            return
        self.counters.setpoints += 1
        if self.counters.first_setpoint_s is None:
            self.counters.first_setpoint_s = self._now
        gap_ok = (
            self._last_setpoint_s is not None
            and self._now - self._last_setpoint_s <= 1.0 / PX4_MIN_SETPOINT_RATE_HZ
        )
        if not gap_ok:
            self._stream_start_s = self._now
        self._last_setpoint_s = self._now
        self.setpoint_ned_m = position

    def _stream_ok(self) -> bool:
        """PX4's offboard 'proof of life': setpoints above 2 Hz for offboard_min_stream_s."""
        if self._stream_start_s is None or self._last_setpoint_s is None:
            return False
        fresh = self._now - self._last_setpoint_s <= 1.0 / PX4_MIN_SETPOINT_RATE_HZ
        return fresh and self._now - self._stream_start_s >= self.config.offboard_min_stream_s

    # --- output ---------------------------------------------------------------------------

    def poll(self, now_s: float) -> list[Any]:
        """Advance the vehicle to ``now_s``; the messages (or raw bytes) to send now."""
        self._now = now_s
        if self._start_s is None:
            self._start_s = now_s
        dt_s = 0.0 if self._last_step_s is None else max(0.0, now_s - self._last_step_s)
        self._last_step_s = now_s
        self._px4_offboard_watchdog()
        self._move(dt_s)
        self._telemetry()
        if self._garbage_timer.due(now_s):
            self._outbox.append(self._garbage())
        out, self._outbox = self._outbox, []
        if self.drop_rate > 0.0:
            kept = [item for item in out if self.rng.random() >= self.drop_rate]
            self.counters.dropped_out += len(out) - len(kept)
            out = kept
        return out

    def _px4_offboard_watchdog(self) -> None:
        if not self.px4 or self.mode != "OFFBOARD":
            return
        silent_s = self._now - (self._last_setpoint_s if self._last_setpoint_s is not None else -math.inf)
        if silent_s > self.config.offboard_loss_s:
            self.counters.offboard_losses += 1
            self._enter_mode(_px4(4, 3), f"offboard lost: no setpoint for {silent_s:.2f} s")

    def _goal(self) -> npt.NDArray[np.float64] | None:
        """Where the vehicle is flying to, or None to stay put."""
        if not self.armed:
            return None
        mode = self.mode
        here = self.position_ned_m
        if mode == "GUIDED":
            if self.takeoff_altitude_m is not None:
                return np.array([self.hold_ned_m[0], self.hold_ned_m[1], -self.takeoff_altitude_m])
            if self.landed:
                return None  # ArduPilot needs a take-off before it obeys position targets
            return self.setpoint_ned_m if self.setpoint_ned_m is not None else self.hold_ned_m
        if mode == "OFFBOARD":
            return self.setpoint_ned_m
        if mode in LAND_MODES:
            return np.array([here[0], here[1], 0.0])
        if mode in RTL_MODES:
            home_above = np.array([0.0, 0.0, here[2]])
            if float(np.linalg.norm(here[:2])) > LANDED_TOLERANCE_M:
                return home_above
            return np.zeros(3)
        return self.hold_ned_m

    def _move(self, dt_s: float) -> None:
        goal = self._goal()
        if goal is None or dt_s <= 0.0:
            self.velocity_ned_mps = np.zeros(3)
            return
        start = self.position_ned_m.copy()
        offset = goal - start
        horizontal_m = float(np.linalg.norm(offset[:2]))
        step = np.zeros(3)
        if horizontal_m > 0.0:
            step[:2] = offset[:2] * min(1.0, self.config.max_speed_mps * dt_s / horizontal_m)
        step[2] = float(
            np.clip(offset[2], -self.config.climb_rate_mps * dt_s, self.config.climb_rate_mps * dt_s)
        )
        position = start + step
        landing = self.mode in LAND_MODES | RTL_MODES
        if landing:
            position[2] = min(position[2], 0.0)  # home altitude is the ground it lands on
        self.position_ned_m = position
        self.velocity_ned_mps = (position - start) / dt_s
        if self.on_ground and self.altitude_m > LANDED_TOLERANCE_M:
            self.on_ground = False
        if (
            self.takeoff_altitude_m is not None
            and abs(self.altitude_m - self.takeoff_altitude_m) < LANDED_TOLERANCE_M
        ):
            self._event(f"take-off done at {self.altitude_m:.2f} m")
            self.takeoff_altitude_m = None
            self.hold_ned_m = self.position_ned_m.copy()
        if landing and not self.on_ground and self.altitude_m <= 0.0 and np.allclose(position, goal):
            self.on_ground = True
            self._set_armed(False, f"landed in {self.mode}")

    # --- the vehicle's own local <-> global model (not the bridge's map conversion) --------------

    def global_of(self, north_m: float, east_m: float) -> tuple[float, float]:
        """(latitude, longitude) in degrees of a local NED (north, east) offset from home."""
        c = self.config
        azimuth_deg = math.degrees(math.atan2(east_m, north_m))
        lon, lat, _ = WGS84_GEOD.fwd(c.home_lon_deg, c.home_lat_deg, azimuth_deg, math.hypot(north_m, east_m))
        return float(lat), float(lon)

    def local_of(self, lat_deg: float, lon_deg: float) -> tuple[float, float]:
        """Local NED (north, east) in metres from home of a latitude and longitude."""
        c = self.config
        azimuth_deg, _, distance_m = WGS84_GEOD.inv(c.home_lon_deg, c.home_lat_deg, lon_deg, lat_deg)
        azimuth_rad = math.radians(azimuth_deg)
        return distance_m * math.cos(azimuth_rad), distance_m * math.sin(azimuth_rad)

    def _message(self, name: str) -> Any:
        """The current ``name`` message (a stream's, or one asked for with MAV_CMD_REQUEST_MESSAGE)."""
        boot_s = self._now - (self._start_s if self._start_s is not None else self._now)
        time_boot_ms = int(boot_s * 1000.0) & 0xFFFFFFFF
        x, y, z = (float(v) for v in self.position_ned_m)
        vx, vy, vz = (float(v) for v in self.velocity_ned_mps)
        c = self.config
        if name == "LOCAL_POSITION_NED":
            return mavlink.MAVLink_local_position_ned_message(time_boot_ms, x, y, z, vx, vy, vz)
        if name == "ATTITUDE":
            return mavlink.MAVLink_attitude_message(time_boot_ms, 0.0, 0.0, self.yaw_ned_rad, 0.0, 0.0, 0.0)
        if name == "GLOBAL_POSITION_INT":
            lat, lon = self.global_of(x, y)
            return mavlink.MAVLink_global_position_int_message(
                time_boot_ms,
                round(lat * DEG_E7_PER_DEG),
                round(lon * DEG_E7_PER_DEG),
                round((c.home_alt_amsl_m - z) * MM_PER_M),
                round(-z * MM_PER_M),
                round(vx * CM_PER_M),
                round(vy * CM_PER_M),
                round(vz * CM_PER_M),
                round(math.degrees(self.yaw_ned_rad) % 360.0 * 100.0),
            )
        if name == "HOME_POSITION":
            return mavlink.MAVLink_home_position_message(
                round(c.home_lat_deg * DEG_E7_PER_DEG),
                round(c.home_lon_deg * DEG_E7_PER_DEG),
                round(c.home_alt_amsl_m * MM_PER_M),
                0.0,
                0.0,
                0.0,
                [1.0, 0.0, 0.0, 0.0],
                0.0,
                0.0,
                0.0,
                time_usec=int(boot_s * 1e6),
            )
        if name == "SYS_STATUS":
            return mavlink.MAVLink_sys_status_message(0, 0, 0, 200, 16000, 1000, 90, 0, 0, 0, 0, 0, 0)
        if name == "RADIO_STATUS":
            return mavlink.MAVLink_radio_status_message(
                c.radio_rssi, c.radio_rssi, 100, c.radio_noise, c.radio_noise, 0, 0
            )
        raise ValueError(f"the emulator does not send {name}")

    def _telemetry(self) -> None:
        assert self._start_s is not None
        timers = self._timers
        stopped = (
            self.config.stop_heartbeats_after_s > 0.0
            and self._now - self._start_s >= self.config.stop_heartbeats_after_s
        )
        if timers["HEARTBEAT"].due(self._now) and self.heartbeats_enabled and not stopped:
            self._outbox.append(self._heartbeat())
        for name, timer in timers.items():
            if name == "HEARTBEAT" or not timer.due(self._now):
                continue
            if name in GPS_MESSAGES and not self.config.gps:
                continue
            self._outbox.append(self._message(name))

    def _heartbeat(self) -> Any:
        base_mode = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if self.armed:
            base_mode |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        autopilot = mavlink.MAV_AUTOPILOT_PX4 if self.px4 else mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
        status = mavlink.MAV_STATE_ACTIVE if self.armed else mavlink.MAV_STATE_STANDBY
        return mavlink.MAVLink_heartbeat_message(
            mavlink.MAV_TYPE_QUADROTOR, autopilot, base_mode, self.custom_mode, status, 3
        )

    def _garbage(self) -> bytes:
        """One malformed frame: noise bytes, a HEARTBEAT with a broken CRC, or an unknown id."""
        self.counters.garbage_sent += 1
        kind = self._garbage_kind
        self._garbage_kind = (kind + 1) % 3
        if kind == 0:
            noise = self.rng.integers(0, 256, size=int(self.rng.integers(4, 40)), dtype=np.uint8)
            # No start markers in the noise, so that it cannot swallow the next real frame.
            noise[(noise == mavlink.PROTOCOL_MARKER_V1) | (noise == mavlink.PROTOCOL_MARKER_V2)] = 0
            return noise.tobytes()
        if kind == 1:
            frame = bytearray(self._heartbeat().pack(self._scratch))
            frame[-1] ^= 0xFF
            return bytes(frame)
        payload = self.rng.integers(0, 256, size=8, dtype=np.uint8).tobytes()
        header = struct.pack(
            "<BBBBBBBHB",
            mavlink.PROTOCOL_MARKER_V2,
            len(payload),
            0,
            0,
            0,
            self.config.system_id,
            self.config.component_id,
            UNKNOWN_MESSAGE_ID & 0xFFFF,
            UNKNOWN_MESSAGE_ID >> 16,
        )
        crc = mavlink.x25crc(header[1:] + payload)
        return header + payload + struct.pack("<H", crc.crc)


# --- an in-memory link, framed as on the wire -----------------------------------------------


class WireLink:
    """One end of an in-memory MAVLink link: ``send`` frames messages into bytes as a socket
    would carry them (sequence numbers, CRC, signing), ``receive`` parses bytes back into
    messages with pymavlink's robust parser (malformed input becomes BAD_DATA).
    """

    def __init__(self, system_id: int, component_id: int, signing_key: bytes | None = None) -> None:
        self.mav = mavlink.MAVLink(self, srcSystem=system_id, srcComponent=component_id)
        self.mav.robust_parsing = True
        if signing_key is not None:
            setup_signing(self.mav, signing_key)
        self._written: list[bytes] = []

    def write(self, buf: bytes | bytearray) -> None:
        self._written.append(bytes(buf))

    def send(self, item: Any) -> None:
        if isinstance(item, bytes | bytearray):
            self.write(item)
        else:
            self.mav.send(item)

    def take_written(self) -> list[bytes]:
        written, self._written = self._written, []
        return written

    def receive(self, data: bytes) -> list[Any]:
        return self.mav.parse_buffer(data) or []


SIGNING_EPOCH_UNIX_S = 1420070400
"""MAVLink 2 signing timestamps count 10 us units since 2015-01-01."""


def setup_signing(mav: Any, key: bytes) -> None:
    """Sign outgoing frames with ``key`` and reject unsigned or wrongly signed input."""
    mav.signing.secret_key = key
    mav.signing.sign_outgoing = True
    mav.signing.allow_unsigned_callback = None
    mav.signing.timestamp = int((max(time.time(), SIGNING_EPOCH_UNIX_S) - SIGNING_EPOCH_UNIX_S) * 100_000)


# --- over a real connection ------------------------------------------------------------------


class EmulatorServer:
    """Runs an EmulatedAutopilot over a pymavlink connection in a daemon thread.

    ``emulator`` is exposed so that tests can flip its fault switches while it runs.
    """

    def __init__(self, config: EmulatorConfig, poll_s: float = SERVER_POLL_S) -> None:
        self.config = config
        self.emulator = EmulatedAutopilot(config)
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._poll_s = poll_s
        self._connection = mavutil.mavlink_connection(
            config.connection, source_system=config.system_id, source_component=config.component_id
        )
        if config.signing_key_file:
            key = load_signing_key(config.signing_key_file, PREFIX + "signing_key_file")
            self._connection.setup_signing(key, sign_outgoing=True, allow_unsigned_callback=None)
        self._thread = threading.Thread(target=self._run, name="autopilot-emulator", daemon=True)

    def start(self) -> EmulatorServer:
        self._thread.start()
        return self

    def stop(self, timeout_s: float = 2.0) -> None:
        self._stop.set()
        self._thread.join(timeout_s)
        self._connection.close()

    def __enter__(self) -> EmulatorServer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def locked(self) -> threading.Lock:
        """Hold this while reading or changing ``emulator`` from another thread."""
        return self._lock

    def _run(self) -> None:
        connection = self._connection
        while not self._stop.is_set():
            with self._lock:
                now_s = time.monotonic()
                while (msg := connection.recv_match(blocking=False)) is not None:
                    self.emulator.handle(msg, now_s)
                for item in self.emulator.poll(now_s):
                    if isinstance(item, bytes):
                        connection.write(item)
                    else:
                        connection.mav.send(item)
            connection.select(self._poll_s)


# --- command line ---------------------------------------------------------------------------


def build_parser() -> argparse.ArgumentParser:
    """One option per EmulatorConfig field, with its default and description."""
    parser = argparse.ArgumentParser(
        prog="autopilot_emulator",
        description="Kinematic ArduPilot/PX4 stand-in speaking MAVLink 2 (see docs/mavlink.md).",
    )
    for f in field_specs(EmulatorConfig):
        option = "--" + f.name.replace("_", "-")
        default = f.default if f.default is not dataclasses.MISSING else f.default_factory()  # type: ignore[misc]
        units = f" [{f.metadata['units']}]" if f.metadata.get("units") else ""
        help_text = f"{f.metadata['description']}{units} (default: {default})"
        if isinstance(default, bool):
            parser.add_argument(
                option, action=argparse.BooleanOptionalAction, default=default, help=help_text
            )
        elif isinstance(default, list):
            parser.add_argument(option, type=float, nargs=len(default), default=default, help=help_text)
        elif f.metadata.get("choices"):
            parser.add_argument(option, choices=f.metadata["choices"], default=default, help=help_text)
        else:
            parser.add_argument(option, type=type(default), default=default, help=help_text)
    return parser


def config_from_args(args: argparse.Namespace) -> EmulatorConfig:
    flat = {PREFIX + f.name: getattr(args, f.name) for f in field_specs(EmulatorConfig)}
    config = from_flat(EmulatorConfig, flat, PREFIX)
    if not config.scenario:
        return config
    # Imported here: the world and its DEM are only needed for this option.
    from sar_sim.mavlink_bridge import expected_home_of_scenario

    home = expected_home_of_scenario(config.scenario)
    return dataclasses.replace(
        config, home_lat_deg=home.lat_deg, home_lon_deg=home.lon_deg, home_alt_amsl_m=home.alt_amsl_m
    )


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="autopilot_emulator: %(message)s", stream=sys.stderr)
    log = logging.getLogger("autopilot_emulator")
    try:
        config = config_from_args(args)
        server = EmulatorServer(config)
    except (ConfigError, OSError) as error:
        log.error("%s", error)
        return 2
    log.info(
        "%s emulator on %s (system %d), home at %.7f, %.7f, %.2f m AMSL", config.autopilot, config.connection,
        config.system_id, config.home_lat_deg, config.home_lon_deg, config.home_alt_amsl_m,
    )
    server.start()
    started_s = time.monotonic()
    reported = 0
    try:
        while True:
            time.sleep(EVENT_LOG_PERIOD_S)
            with server.locked():
                new_events = server.emulator.events[reported:]
                reported += len(new_events)
            for time_s, text in new_events:
                log.info("%8.2f s  %s", time_s - started_s, text)
    except KeyboardInterrupt:
        pass
    finally:
        server.stop()
    return 0


if __name__ == "__main__":
    sys.exit(main())
