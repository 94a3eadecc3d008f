"""The bridge's MAVLink flight protocol as pure logic: messages in, messages and events out.

``FlightProtocol`` does no I/O and reads no clock: the caller feeds it every received
message (``handle``) and the time, asks it what to send (``poll``) and collects what
happened (``take_events``). That keeps the protocol testable with a simulated clock, and
lets ``mavlink_bridge`` run it in a thread of its own over a real pymavlink connection.
Positions here are in the autopilot's frame, a ``Point``: local NED metres (a 3-vector) or, in
the global frame (``mavlink.frame``), a ``GlobalPosition`` (latitude, longitude, height above
home); ``sar_sim.frames`` converts either to ``map``. The MAVLink vocabulary (modes, type masks,
heartbeat parsing, global message units) is in ``sar_sim.mavlink_messages``.

Sequence (docs/mavlink.md has the figures):

1. Wait, with a deadline, for an autopilot HEARTBEAT. Senders with ``MAV_AUTOPILOT_INVALID``
   (ground stations, other companions, cameras) are ignored; the target system and
   component are taken from the heartbeat, and its ``autopilot`` field tells ArduPilot from
   PX4. Ask for the telemetry streams (``MAV_CMD_SET_MESSAGE_INTERVAL``), wait for the first
   ``LOCAL_POSITION_NED`` (global frame: ``GLOBAL_POSITION_INT``, then ``HOME_POSITION``, asked for
   with ``MAV_CMD_REQUEST_MESSAGE`` unless it came by itself, and checked by ``home_check``).
2. ArduPilot Copter: ``MAV_CMD_DO_SET_MODE`` custom mode 4 (GUIDED), arm
   (``MAV_CMD_COMPONENT_ARM_DISARM``), ``MAV_CMD_NAV_TAKEOFF`` to the mission altitude,
   then stream ``SET_POSITION_TARGET_LOCAL_NED``.
   PX4: stream setpoints (above 2 Hz) for more than 1 s, ``MAV_CMD_DO_SET_MODE`` custom main
   mode 6 (OFFBOARD), arm; the stream's setpoint (take-off point at mission altitude) lifts it.
3. Every command is repeated until its ``COMMAND_ACK`` arrives or its deadline passes; a
   refusal is reported with the ``MAV_RESULT`` name.
4. Watchdogs: autopilot heartbeat lost -> stop sending setpoints and commands (latched);
   planner setpoints stale -> hold / RTL / land; autopilot left the control mode (pilot
   took over) -> stop streaming. The stream only stops after the vehicle has been commanded
   out of OFFBOARD/GUIDED, so a vehicle is never left in OFFBOARD without setpoints.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Generator
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

import numpy as np
import numpy.typing as npt
from sar_core.errors import ConfigError

from sar_sim.frames import GlobalPosition
from sar_sim.mavlink_config import FailsafeAction, FrameChoice, MavlinkConfig
from sar_sim.mavlink_messages import (
    FLIGHT_MODES,
    MM_PER_M,
    RADIO_STATUS_UNKNOWN,
    SIK_RSSI_OFFSET_DBM,
    SIK_RSSI_UNITS_PER_DB,
    Autopilot,
    AutopilotHeartbeat,
    FlightMode,
    HomePosition,
    ModeRole,
    Target,
    command_long,
    companion_heartbeat,
    enum_name,
    global_position_target,
    mavlink,
    message_id,
    mode_name,
    parse_global_position,
    parse_heartbeat,
    parse_home_position,
    position_target,
)

Vector3 = npt.NDArray[np.float64]
Point = Vector3 | GlobalPosition
"""A position in the autopilot's frame: local NED (m) or global (lat, lon, height above home)."""
HomeCheck = Callable[[HomePosition], float]
"""Checks the autopilot's home against the world; returns the take-off altitude above home (m) or
raises FlightError with the reason for refusing it (``sar_sim.mavlink_bridge.home_reference``)."""

GARBAGE_LOG_PERIOD_S = 5.0
"""Malformed and unknown messages are counted; a summary is logged at most this often."""
TELEMETRY_MESSAGES = {
    FrameChoice.LOCAL_NED: ("LOCAL_POSITION_NED", "ATTITUDE"),
    FrameChoice.GLOBAL: ("GLOBAL_POSITION_INT", "ATTITUDE"),
}
"""Streams asked for at mavlink.telemetry_rate_hz: the position of the frame and the yaw."""
STATUS_MESSAGES = {
    FrameChoice.LOCAL_NED: ("GLOBAL_POSITION_INT", "SYS_STATUS"),
    FrameChoice.GLOBAL: ("SYS_STATUS",),
}
POSITION_MESSAGE = {FrameChoice.LOCAL_NED: "LOCAL_POSITION_NED", FrameChoice.GLOBAL: "GLOBAL_POSITION_INT"}
ROLE_OF_FAILSAFE = {
    FailsafeAction.HOLD: ModeRole.HOLD,
    FailsafeAction.RTL: ModeRole.RTL,
    FailsafeAction.LAND: ModeRole.LAND,
}


# --- what the protocol reports ------------------------------------------------------------------


class BridgeState(StrEnum):
    CONNECTING = "connecting"  # autopilot heartbeat, telemetry streams, first position
    MONITORING = "monitoring"  # telemetry only, until the first setpoint
    STARTING = "starting"  # mode, arm, take off
    READY = "ready"  # airborne at the take-off point, waiting for the planner
    FOLLOWING = "following"  # streaming the planner's setpoints
    HOLDING = "holding"  # planner stale: streaming the position where it went stale
    FAILSAFE = "failsafe"  # planner stale: RTL or LAND commanded, stream stopped
    EXITING = "exiting"  # commanding a safe mode before the stream stops
    OVERRIDDEN = "overridden"  # the vehicle left the control mode: not ours any more
    LINK_LOST = "link_lost"  # autopilot heartbeat lost: nothing sent but our heartbeat
    FAILED = "failed"
    STOPPED = "stopped"


STREAM_STATES = frozenset({BridgeState.READY, BridgeState.FOLLOWING, BridgeState.HOLDING})
TERMINAL_STATES = frozenset(
    {BridgeState.LINK_LOST, BridgeState.FAILED, BridgeState.STOPPED, BridgeState.OVERRIDDEN}
)


class LogLevel(StrEnum):
    INFO = "info"
    WARNING = "warning"
    ERROR = "error"


@dataclass(frozen=True)
class LogEvent:
    level: LogLevel
    text: str


@dataclass(frozen=True)
class PositionEvent:
    """A LOCAL_POSITION_NED, with the yaw of the latest ATTITUDE (0 before any)."""

    position_ned_m: Vector3
    velocity_ned_mps: Vector3
    yaw_ned_rad: float
    time_boot_ms: int
    """The autopilot's own timestamp of the sample (ms since it booted)."""


@dataclass(frozen=True)
class LinkEvent:
    """Link quality reported by the autopilot (RADIO_STATUS of a SiK radio)."""

    snr_db: float
    rsrp_dbm: float
    source: str


@dataclass(frozen=True)
class StateEvent:
    state: BridgeState
    reason: str


@dataclass(frozen=True)
class GlobalPositionEvent:
    """A GLOBAL_POSITION_INT (global frame), with the yaw of the latest ATTITUDE (0 before any)."""

    position: GlobalPosition
    velocity_ned_mps: Vector3
    yaw_ned_rad: float
    time_boot_ms: int


Event = LogEvent | PositionEvent | GlobalPositionEvent | LinkEvent | StateEvent


class FlightError(Exception):
    """A step of the flight sequence failed: refused command, missing ACK, deadline passed."""


@dataclass
class _PendingCommand:
    command: int
    name: str
    params: tuple[float, ...]
    started_s: float
    last_sent_s: float | None = None
    attempts: int = 0
    result: int | None = None
    in_progress: bool = False
    rejected: int = 0   # MAV_RESULT_TEMPORARILY_REJECTED answers so far


@dataclass
class _Counters:
    setpoints_sent: int = 0
    commands_sent: int = 0
    acks: int = 0
    malformed: int = 0
    unknown: int = 0
    garbage_logged: int = 0
    last_garbage: str = ""


Step = Generator[None, None, Any]


@dataclass
class _Telemetry:
    position: PositionEvent | GlobalPositionEvent | None = None
    """The latest position in the protocol's frame."""
    home: HomePosition | None = None
    """The latest HOME_POSITION that home_check accepted (global frame)."""
    yaw_ned_rad: float = 0.0
    global_position: dict[str, float] = field(default_factory=dict)
    battery: dict[str, float] = field(default_factory=dict)


class FlightProtocol:
    """Drives one autopilot through the take-off handshake and streams setpoints to it.

    ``takeoff_altitude_m`` is the resolved mission altitude above the autopilot's local
    origin (the node derives it from the world when ``mavlink.takeoff_altitude_m`` is 0); in
    the global ``frame`` it is replaced by what ``home_check`` returns for the autopilot's home.
    Call ``handle`` for every received message and ``poll`` at least every
    ``config.io_poll_s``; both take the time in seconds of a monotonic clock.
    """

    def __init__(
        self,
        config: MavlinkConfig,
        takeoff_altitude_m: float,
        frame: FrameChoice = FrameChoice.LOCAL_NED,
        home_check: HomeCheck | None = None,
    ) -> None:
        if not math.isfinite(takeoff_altitude_m) or takeoff_altitude_m <= 0.0:
            raise ConfigError("mavlink.takeoff_altitude_m", takeoff_altitude_m, "a finite altitude > 0 m")
        if frame is FrameChoice.AUTO or (frame is FrameChoice.GLOBAL and home_check is None):
            raise ValueError("FlightProtocol needs a resolved frame, and a home_check in the global one")
        self.config = config
        self.frame = frame
        self._home_check = home_check
        self.takeoff_altitude_m = float(takeoff_altitude_m)
        self.failsafe_action = FailsafeAction(config.failsafe_action)
        self.state = BridgeState.CONNECTING
        self.step = "waiting for an autopilot heartbeat"
        self.last_error = ""
        self.autopilot: AutopilotHeartbeat | None = None
        self.heartbeat: AutopilotHeartbeat | None = None
        self.heartbeat_s: float | None = None
        self.telemetry = _Telemetry()
        self.counters = _Counters()
        self._now = 0.0
        self._start_s: float | None = None
        self._next_heartbeat_s = 0.0
        self._next_setpoint_s = 0.0
        self._sequence: Step | None = None
        self._pending: _PendingCommand | None = None
        self._stream_target: Point | None = None
        self._planner_target: Point | None = None
        self._planner_s: float | None = None
        self._control_commanded = False
        self._ignored_in: BridgeState | None = None
        self._last_garbage_log_s: float | None = None
        self._outbox: list[Any] = []
        self._events: list[Event] = []

    # --- inputs --------------------------------------------------------------------------

    def handle(self, msg: Any, now_s: float) -> None:
        """Take in one received message (any type; malformed and unknown ones are counted)."""
        self._now = now_s
        kind = msg.get_type()
        if kind == "BAD_DATA" or kind.startswith("UNKNOWN_"):
            self._count_garbage(kind, msg)
            return
        if kind == "HEARTBEAT":
            self._on_heartbeat(msg)
            return
        if self.autopilot is None or not self._from_autopilot(msg):
            # RADIO_STATUS comes from the radio itself, not from the autopilot's ids.
            if kind == "RADIO_STATUS":
                self._on_radio_status(msg)
            return
        handler = self._HANDLERS.get(kind)
        if handler is not None:
            handler(self, msg)

    def set_setpoint(self, target: npt.ArrayLike | GlobalPosition, now_s: float) -> None:
        """A planner setpoint in the protocol's frame (local NED metres, or a GlobalPosition),
        already checked to be finite and in the region."""
        self._now = now_s
        position = self._as_point(target)
        if self.state is BridgeState.MONITORING:
            self._planner_target, self._planner_s = position, now_s
            self._log(LogEvent(LogLevel.INFO, "first setpoint: starting the flight"))
            self._run(self._flight_start())
        elif self.state in (BridgeState.CONNECTING, BridgeState.STARTING):
            # Kept for when the vehicle is airborne; in CONNECTING it also asks for take-off.
            self._planner_target, self._planner_s = position, now_s
        elif self.state in STREAM_STATES:
            if self.state is not BridgeState.FOLLOWING:
                self._set_state(BridgeState.FOLLOWING, "planner setpoint received")
            self._planner_target, self._planner_s = position, now_s
            self._stream_target = position
            # A new target goes out on the next poll, not at the next tick of the stream.
            self._next_setpoint_s = now_s
        elif self._ignored_in is not self.state:
            self._ignored_in = self.state
            self._log(LogEvent(LogLevel.WARNING, f"setpoints ignored while {self.state.value}"))

    def request_stop(self, now_s: float) -> None:
        """Begin a safe stop: a vehicle in OFFBOARD/GUIDED is first commanded to the failsafe
        action's mode (or to hold when disarmed), then the stream stops. See ``finished``."""
        self._now = now_s
        if self.finished:
            return  # link lost, failed or overridden: nothing more is sent
        if not self._streaming and not self._vehicle_is_ours():
            self._abort_sequence()
            self._set_state(BridgeState.STOPPED, "stop requested")
            return
        self._run(self._exit(BridgeState.STOPPED, "stop requested"))

    def abort(self, reason: str, now_s: float) -> None:
        """The link is gone for good (the connection failed): nothing more can be sent."""
        self._now = now_s
        self._abort_sequence()
        self._stream_target = None
        self.last_error = reason
        self._log(LogEvent(LogLevel.ERROR, reason))
        self._set_state(BridgeState.FAILED, "connection failed")

    @property
    def finished(self) -> bool:
        """True once nothing more will be sent but the companion heartbeat."""
        return self.state in TERMINAL_STATES and self._sequence is None and not self._streaming

    # --- outputs -------------------------------------------------------------------------

    def poll(self, now_s: float) -> list[Any]:
        """Run the timers and the flight sequence; returns the messages to send now."""
        self._now = now_s
        if self._start_s is None:
            self._start_s = now_s
            self._next_heartbeat_s = now_s
        if now_s >= self._next_heartbeat_s:
            self._outbox.append(companion_heartbeat())
            self._next_heartbeat_s = _next_tick(
                self._next_heartbeat_s, 1.0 / self.config.heartbeat_rate_hz, now_s
            )
        self._watchdogs()
        if self._sequence is not None:
            try:
                next(self._sequence)
            except StopIteration:
                self._sequence = None
            except FlightError as error:
                self._sequence = None
                self._fail(str(error))
        self._stream_if_due()
        out, self._outbox = self._outbox, []
        return out

    def take_events(self) -> list[Event]:
        events, self._events = self._events, []
        return events

    @property
    def streaming_target_ned(self) -> Vector3 | None:
        """The local NED setpoint being streamed, or None when no stream runs (or it is global)."""
        target = self._stream_target
        return target.copy() if isinstance(target, np.ndarray) else None

    @property
    def streaming_target(self) -> Point | None:
        """The setpoint being streamed in the protocol's frame, or None when no stream runs."""
        target = self._stream_target
        return target.copy() if isinstance(target, np.ndarray) else target

    def status_values(self) -> dict[str, Any]:
        """Key/values for the status topic (strings, numbers, lists)."""
        hb = self.heartbeat
        values: dict[str, Any] = {
            "state": self.state.value,
            "step": self.step,
            "autopilot": self.autopilot.autopilot.value
            if self.autopilot and self.autopilot.autopilot
            else "",
            "target_system": self.autopilot.system_id if self.autopilot else 0,
            "target_component": self.autopilot.component_id if self.autopilot else 0,
            "mode": mode_name(self.autopilot.autopilot, hb.custom_mode) if self.autopilot and hb else "",
            "armed": bool(hb and hb.armed),
            "system_status": enum_name("MAV_STATE", hb.system_status) if hb else "",
            "heartbeat_age_s": round(self._now - self.heartbeat_s, 3)
            if self.heartbeat_s is not None
            else -1.0,
            "failsafe_action": self.failsafe_action.value,
            "takeoff_altitude_m": self.takeoff_altitude_m,
            "setpoints_sent": self.counters.setpoints_sent,
            "commands_sent": self.counters.commands_sent,
            "acks": self.counters.acks,
            "malformed_messages": self.counters.malformed,
            "unknown_messages": self.counters.unknown,
            "last_error": self.last_error,
        }
        values["frame"] = self.frame.value
        if isinstance(self.telemetry.position, PositionEvent):
            values["position_ned_m"] = [round(float(v), 3) for v in self.telemetry.position.position_ned_m]
        home = self.telemetry.home
        if home is not None:
            values.update(
                home_lat_deg=home.lat_deg, home_lon_deg=home.lon_deg, home_alt_amsl_m=home.alt_amsl_m
            )
        values.update(self.telemetry.global_position)
        values.update(self.telemetry.battery)
        return values

    # --- message handlers ----------------------------------------------------------------

    def _from_autopilot(self, msg: Any) -> bool:
        assert self.autopilot is not None
        return (msg.get_srcSystem(), msg.get_srcComponent()) == (
            self.autopilot.system_id,
            self.autopilot.component_id,
        )

    def _on_heartbeat(self, msg: Any) -> None:
        heartbeat = parse_heartbeat(msg)
        if heartbeat is None:
            return
        if self.autopilot is None:
            wanted = self.config.autopilot_system_id
            if wanted and heartbeat.system_id != wanted:
                return
            self._lock_on(heartbeat)
        elif (heartbeat.system_id, heartbeat.component_id) != (
            self.autopilot.system_id,
            self.autopilot.component_id,
        ):
            return
        self.heartbeat = heartbeat
        self.heartbeat_s = self._now

    def _lock_on(self, heartbeat: AutopilotHeartbeat) -> None:
        self.autopilot = heartbeat
        name = enum_name("MAV_AUTOPILOT", heartbeat.mav_autopilot)
        if self.state is not BridgeState.CONNECTING:
            return
        if heartbeat.autopilot is None:
            self._fail(f"autopilot {name} of system {heartbeat.system_id} is neither ArduPilot nor PX4")
            return
        self._log(
            LogEvent(
                LogLevel.INFO,
                f"autopilot {heartbeat.autopilot.value} ({name}) at system {heartbeat.system_id} "
                f"component {heartbeat.component_id}",
            )
        )
        self._run(self._startup())

    def _on_command_ack(self, msg: Any) -> None:
        self.counters.acks += 1
        pending = self._pending
        if pending is None or msg.command != pending.command:
            return
        if msg.target_system not in (0, self.config.system_id):
            return
        pending.result = msg.result

    def _on_local_position(self, msg: Any) -> None:
        if self.frame is not FrameChoice.LOCAL_NED:
            return
        event = PositionEvent(
            position_ned_m=np.array([msg.x, msg.y, msg.z], dtype=np.float64),
            velocity_ned_mps=np.array([msg.vx, msg.vy, msg.vz], dtype=np.float64),
            yaw_ned_rad=self.telemetry.yaw_ned_rad,
            time_boot_ms=int(msg.time_boot_ms),
        )
        if not (np.all(np.isfinite(event.position_ned_m)) and np.all(np.isfinite(event.velocity_ned_mps))):
            self._count_garbage("non-finite LOCAL_POSITION_NED", msg)
            return
        self.telemetry.position = event
        self._events.append(event)

    def _on_attitude(self, msg: Any) -> None:
        if math.isfinite(msg.yaw):
            self.telemetry.yaw_ned_rad = float(msg.yaw)

    def _on_global_position(self, msg: Any) -> None:
        try:
            position, velocity = parse_global_position(msg)
        except ValueError:
            self._count_garbage("GLOBAL_POSITION_INT out of range", msg)
            return
        self.telemetry.global_position = {
            "lat_deg": position.lat_deg,
            "lon_deg": position.lon_deg,
            "alt_amsl_m": msg.alt / MM_PER_M,
            "relative_alt_m": position.relative_alt_m,
        }
        if self.frame is FrameChoice.GLOBAL:
            event = GlobalPositionEvent(position, velocity, self.telemetry.yaw_ned_rad, int(msg.time_boot_ms))
            self.telemetry.position = event
            self._events.append(event)

    def _on_home_position(self, msg: Any) -> None:
        """Every HOME_POSITION is checked (autopilots move home when they arm): a home the world
        refuses fails the flight (a vehicle in flight is first put in hold)."""
        if self.frame is not FrameChoice.GLOBAL or self._home_check is None:
            return
        try:
            home = parse_home_position(msg)
            takeoff_altitude_m = self._home_check(home)
        except (ValueError, FlightError) as error:
            if self.state not in TERMINAL_STATES:
                self._fail(f"HOME_POSITION refused: {error}")
            return
        if home != self.telemetry.home:
            self._log(LogEvent(LogLevel.INFO, f"home at {home.lat_deg:.7f}, {home.lon_deg:.7f}, "
                                              f"{home.alt_amsl_m:.2f} m AMSL"))
        self.telemetry.home = home
        if self.state in (BridgeState.CONNECTING, BridgeState.MONITORING):
            self.takeoff_altitude_m = takeoff_altitude_m

    def _on_sys_status(self, msg: Any) -> None:
        self.telemetry.battery = {
            "battery_v": msg.voltage_battery * 1e-3,
            "battery_remaining_pct": msg.battery_remaining,
            "comm_drop_rate_pct": msg.drop_rate_comm * 1e-2,
        }

    def _on_statustext(self, msg: Any) -> None:
        text = msg.text if isinstance(msg.text, str) else bytes(msg.text).decode("utf-8", "replace")
        level = LogLevel.WARNING if msg.severity <= mavlink.MAV_SEVERITY_WARNING else LogLevel.INFO
        self._log(LogEvent(level, f"autopilot says: {text.rstrip(chr(0))}"))

    def _on_radio_status(self, msg: Any) -> None:
        if RADIO_STATUS_UNKNOWN in (msg.rssi, msg.noise):
            return
        self._events.append(
            LinkEvent(
                snr_db=(msg.rssi - msg.noise) / SIK_RSSI_UNITS_PER_DB,
                rsrp_dbm=msg.rssi / SIK_RSSI_UNITS_PER_DB - SIK_RSSI_OFFSET_DBM,
                source="RADIO_STATUS",
            )
        )

    _HANDLERS: dict[str, Callable[[FlightProtocol, Any], None]] = {
        "COMMAND_ACK": _on_command_ack,
        "LOCAL_POSITION_NED": _on_local_position,
        "ATTITUDE": _on_attitude,
        "GLOBAL_POSITION_INT": _on_global_position,
        "HOME_POSITION": _on_home_position,
        "SYS_STATUS": _on_sys_status,
        "STATUSTEXT": _on_statustext,
        "RADIO_STATUS": _on_radio_status,
    }

    def _count_garbage(self, kind: str, msg: Any) -> None:
        if kind.startswith("UNKNOWN_"):
            self.counters.unknown += 1
            self.counters.last_garbage = f"unknown message id {kind.removeprefix('UNKNOWN_')}"
        else:
            self.counters.malformed += 1
            self.counters.last_garbage = str(getattr(msg, "reason", kind))
        due = self._last_garbage_log_s is None or self._now - self._last_garbage_log_s >= GARBAGE_LOG_PERIOD_S
        if due:
            self._last_garbage_log_s = self._now
            self._log(
                LogEvent(
                    LogLevel.WARNING,
                    f"ignored {self.counters.malformed} malformed and {self.counters.unknown} unknown "
                    f"MAVLink messages so far (latest: {self.counters.last_garbage})",
                )
            )

    # --- watchdogs -----------------------------------------------------------------------

    def _watchdogs(self) -> None:
        config = self.config
        if self.state in TERMINAL_STATES and not self._streaming and self._sequence is None:
            return
        if self.heartbeat_s is None:
            assert self._start_s is not None
            if self._now - self._start_s > config.heartbeat_wait_s:
                self._fail(
                    f"no autopilot heartbeat within {config.heartbeat_wait_s} s on {config.connection}"
                )
            return
        silence_s = self._now - self.heartbeat_s
        if silence_s > config.heartbeat_lost_s:
            self._abort_sequence()
            self._stream_target = None
            self.last_error = (
                f"autopilot heartbeat lost for {silence_s:.1f} s (limit {config.heartbeat_lost_s} s): "
                "stopped sending setpoints and commands; the autopilot's own failsafe is in charge"
            )
            self._log(LogEvent(LogLevel.ERROR, self.last_error))
            self._set_state(BridgeState.LINK_LOST, "heartbeat lost")
            return
        if self.state in STREAM_STATES and not self._in_control_mode(heartbeat_only=True):
            hb = self.heartbeat
            assert hb is not None and self.autopilot is not None
            self._stream_target = None
            now_mode = mode_name(self.autopilot.autopilot, hb.custom_mode)
            self.last_error = (
                f"autopilot left {self._mode(ModeRole.CONTROL).name} (now {now_mode}, "
                f"{'armed' if hb.armed else 'disarmed'}): control handed back, setpoints stopped"
            )
            self._log(LogEvent(LogLevel.WARNING, self.last_error))
            self._set_state(BridgeState.OVERRIDDEN, "vehicle left the control mode")
            return
        if (
            self.state is BridgeState.FOLLOWING
            and self._planner_s is not None
            and self._now - self._planner_s > config.setpoint_timeout_s
        ):
            self._on_stale()

    def _on_stale(self) -> None:
        age_s = self._now - (self._planner_s or self._now)
        text = f"planner setpoints stale for {age_s:.1f} s (limit {self.config.setpoint_timeout_s} s)"
        self._hold_here()
        if self.failsafe_action is FailsafeAction.HOLD:
            self._log(LogEvent(LogLevel.WARNING, f"{text}: holding position"))
            self._set_state(BridgeState.HOLDING, "planner stale")
            return
        self._log(LogEvent(LogLevel.WARNING, f"{text}: {self.failsafe_action.value}"))
        self._run(self._failsafe())

    # --- flight sequences (generators advanced once per poll) -----------------------------

    def _run(self, sequence: Step) -> None:
        self._abort_sequence()
        self._sequence = sequence

    def _abort_sequence(self) -> None:
        if self._sequence is not None:
            self._sequence.close()
            self._sequence = None
        self._pending = None

    def _startup(self) -> Step:
        telemetry = TELEMETRY_MESSAGES[self.frame]
        for name in telemetry + STATUS_MESSAGES[self.frame]:
            rate_hz = self.config.telemetry_rate_hz if name in telemetry else self.config.status_rate_hz
            self.step = f"asking for {name} at {rate_hz} Hz"
            yield from self._command(
                mavlink.MAV_CMD_SET_MESSAGE_INTERVAL,
                float(message_id(name)),
                1e6 / rate_hz,
                required=False,
            )
        position_message = POSITION_MESSAGE[self.frame]
        self.step = f"waiting for {position_message}"
        yield from self._wait_until(
            lambda: self.telemetry.position is not None,
            self.config.position_wait_s,
            f"first {position_message}",
        )
        if self.frame is FrameChoice.GLOBAL:
            yield from self._home()
        if self.config.takeoff_at_start or self._planner_target is not None:
            yield from self._flight_start()
        else:
            self.step = "monitoring until the first setpoint"
            self._set_state(BridgeState.MONITORING, "position known; take-off waits for the first setpoint")

    def _home(self) -> Step:
        """Read HOME_POSITION, or ask for it with MAV_CMD_REQUEST_MESSAGE (confirmed by its ACK)."""
        if self.telemetry.home is None:
            self.step = "asking for HOME_POSITION"
            yield from self._command(mavlink.MAV_CMD_REQUEST_MESSAGE, float(message_id("HOME_POSITION")))
        self.step = "waiting for HOME_POSITION"
        yield from self._wait_until(
            lambda: self.telemetry.home is not None, self.config.home_wait_s, "HOME_POSITION"
        )

    def _flight_start(self) -> Step:
        self._set_state(BridgeState.STARTING, "taking off")
        assert self.autopilot is not None and self.telemetry.position is not None
        takeoff_point = _above(self._here(), self.takeoff_altitude_m)
        control = self._mode(ModeRole.CONTROL)
        if self.autopilot.autopilot is Autopilot.PX4:
            self.step = f"streaming setpoints for {self.config.offboard_prestream_s} s before OFFBOARD"
            self._stream_target = takeoff_point
            yield from self._wait_for(self.config.offboard_prestream_s)
            yield from self._set_mode(control)
            self.step = "arming"
            yield from self._command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
        else:
            yield from self._set_mode(control)
            self.step = "arming"
            yield from self._command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
            self.step = f"taking off to {self.takeoff_altitude_m:.2f} m"
            yield from self._command(mavlink.MAV_CMD_NAV_TAKEOFF, *([0.0] * 6), self.takeoff_altitude_m)
        self.step = f"climbing to {self.takeoff_altitude_m:.2f} m"
        yield from self._wait_until(
            self._airborne_in_control,
            self.config.takeoff_timeout_s,
            f"climb to {self.takeoff_altitude_m:.2f} m in {control.name}",
        )
        self._stream_target = takeoff_point
        if self._planner_target is not None:
            self._planner_s = self._now
            self._stream_target = self._planner_target
            self._set_state(BridgeState.FOLLOWING, "airborne; following the planner")
        else:
            self._set_state(
                BridgeState.READY, f"airborne at {self.takeoff_altitude_m:.2f} m; waiting for setpoints"
            )
        self.step = ""

    def _failsafe(self) -> Step:
        role = ROLE_OF_FAILSAFE[self.failsafe_action]
        self._set_state(BridgeState.FAILSAFE, f"planner stale: {self.failsafe_action.value}")
        accepted = yield from self._set_mode(self._mode(role), required=False)
        if accepted:
            self._stream_target = None
            self.step = f"vehicle in {self._mode(role).name}"
        else:
            self.last_error = f"{self._mode(role).name} refused: holding position instead"
            self._log(LogEvent(LogLevel.ERROR, self.last_error))
            self._set_state(BridgeState.HOLDING, "failsafe mode refused")

    def _exit(self, final: BridgeState, reason: str) -> Step:
        """Hand the vehicle to a safe mode (if it is ours), then stop the stream."""
        if self._vehicle_is_ours():
            self._set_state(BridgeState.EXITING, reason)
            armed = bool(self.heartbeat and self.heartbeat.armed)
            role = ROLE_OF_FAILSAFE[self.failsafe_action] if armed else ModeRole.HOLD
            if self._stream_target is None and self.telemetry.position is not None:
                self._hold_here()
            yield from self._set_mode(self._mode(role), required=False)
        self._stream_target = None
        self._set_state(final, reason)

    def _set_mode(self, mode: FlightMode, required: bool = True) -> Step:
        self.step = f"setting mode {mode.name}"
        accepted = yield from self._command(
            mavlink.MAV_CMD_DO_SET_MODE, *mode.set_mode_params(), required=required
        )
        if accepted and mode == self._mode(ModeRole.CONTROL):
            self._control_commanded = True
        elif accepted:
            self._control_commanded = False
        return accepted

    def _command(self, command: int, *params: float, required: bool = True) -> Step:
        """Send ``command`` until its COMMAND_ACK arrives; True if accepted.

        ``MAV_RESULT_TEMPORARILY_REJECTED`` means "try again later" (PX4 answers it to an
        OFFBOARD switch before it counts the setpoint stream, for example after packet loss
        broke the stream): the command is sent again every ``command_retry_s`` until the
        deadline. Any other refusal, or no ACK by the deadline, raises FlightError when
        ``required``, else it is logged and False is returned.
        """
        assert self.autopilot is not None
        config = self.config
        pending = _PendingCommand(command, enum_name("MAV_CMD", command), tuple(params), self._now)
        self._pending = pending
        target = Target(self.autopilot.system_id, self.autopilot.component_id)
        try:
            while True:
                if pending.result == mavlink.MAV_RESULT_ACCEPTED:
                    return True
                if pending.result == mavlink.MAV_RESULT_IN_PROGRESS:
                    pending.result, pending.in_progress = None, True
                elif pending.result == mavlink.MAV_RESULT_TEMPORARILY_REJECTED:
                    pending.result = None
                    pending.rejected += 1
                elif pending.result is not None:
                    text = f"{pending.name} refused: {enum_name('MAV_RESULT', pending.result)}"
                    return self._command_failed(text, required)
                if self._now - pending.started_s > config.command_timeout_s:
                    if pending.rejected:
                        text = (
                            f"{pending.name} refused: MAV_RESULT_TEMPORARILY_REJECTED {pending.rejected} "
                            f"times within {config.command_timeout_s} s"
                        )
                    else:
                        text = (
                            f"no COMMAND_ACK for {pending.name} within {config.command_timeout_s} s "
                            f"({pending.attempts} attempts)"
                        )
                    return self._command_failed(text, required)
                resend = (
                    pending.last_sent_s is None or self._now - pending.last_sent_s >= config.command_retry_s
                )
                if resend and not pending.in_progress:
                    self._outbox.append(command_long(target, command, pending.params, pending.attempts))
                    self.counters.commands_sent += 1
                    pending.attempts += 1
                    pending.last_sent_s = self._now
                yield
        finally:
            self._pending = None

    def _command_failed(self, text: str, required: bool) -> bool:
        if required:
            raise FlightError(text)
        self._log(LogEvent(LogLevel.WARNING, text))
        return False

    def _wait_until(self, condition: Callable[[], bool], timeout_s: float, what: str) -> Step:
        start_s = self._now
        while not condition():
            if self._now - start_s > timeout_s:
                raise FlightError(f"{what}: not done within {timeout_s} s")
            yield

    def _wait_for(self, duration_s: float) -> Step:
        end_s = self._now + duration_s
        while self._now < end_s:
            yield

    # --- helpers -------------------------------------------------------------------------

    @property
    def _streaming(self) -> bool:
        return self._stream_target is not None

    def _mode(self, role: ModeRole) -> FlightMode:
        assert self.autopilot is not None and self.autopilot.autopilot is not None
        return FLIGHT_MODES[self.autopilot.autopilot][role]

    def _in_control_mode(self, heartbeat_only: bool = False) -> bool:
        """Whether the vehicle is (or, having just accepted the mode, is about to be) ours."""
        hb = self.heartbeat
        reported = hb is not None and hb.custom_mode == self._mode(ModeRole.CONTROL).custom_mode
        if heartbeat_only:
            return reported and hb is not None and hb.armed
        return reported or self._control_commanded

    def _vehicle_is_ours(self) -> bool:
        """A supported autopilot that is (or was just commanded) in OFFBOARD / GUIDED."""
        known = self.autopilot is not None and self.autopilot.autopilot is not None
        return known and self._in_control_mode()

    def _airborne_in_control(self) -> bool:
        here = self._here()
        return (
            self._in_control_mode(heartbeat_only=True)
            and here is not None
            and _height_m(here) >= self.takeoff_altitude_m - self.config.altitude_tolerance_m
        )

    def _here(self) -> Point | None:
        """The latest reported position, in the protocol's frame."""
        position = self.telemetry.position
        if isinstance(position, PositionEvent):
            return position.position_ned_m.copy()
        return None if position is None else position.position

    def _as_point(self, target: npt.ArrayLike | GlobalPosition) -> Point:
        if self.frame is FrameChoice.GLOBAL:
            if not isinstance(target, GlobalPosition):
                raise ValueError(f"the global frame takes a GlobalPosition setpoint; got {target!r}")
            return target
        return np.asarray(target, dtype=np.float64).copy()

    def _hold_here(self) -> None:
        here = self._here()
        if here is not None:
            self._stream_target = here

    def _stream_if_due(self) -> None:
        if self._stream_target is None or self.autopilot is None or self.state is BridgeState.LINK_LOST:
            return
        if self._now < self._next_setpoint_s:
            return
        assert self._start_s is not None
        time_boot_ms = int((self._now - self._start_s) * 1000.0)
        target = Target(self.autopilot.system_id, self.autopilot.component_id)
        if isinstance(self._stream_target, GlobalPosition):
            self._outbox.append(global_position_target(target, time_boot_ms, self._stream_target))
        else:
            self._outbox.append(position_target(target, time_boot_ms, self._stream_target))
        self.counters.setpoints_sent += 1
        self._next_setpoint_s = _next_tick(
            self._next_setpoint_s, 1.0 / self.config.setpoint_rate_hz, self._now
        )

    def _fail(self, text: str) -> None:
        self.last_error = text
        self._log(LogEvent(LogLevel.ERROR, text))
        if self._vehicle_is_ours():
            self._run(self._exit(BridgeState.FAILED, "flight sequence failed"))
        else:
            self._abort_sequence()
            self._stream_target = None
            self._set_state(BridgeState.FAILED, "flight sequence failed")

    def _set_state(self, state: BridgeState, reason: str) -> None:
        if state is self.state:
            return
        self.state = state
        self._ignored_in = None
        if state in TERMINAL_STATES:
            self.step = ""
        self._events.append(StateEvent(state, reason))

    def _log(self, event: LogEvent) -> None:
        self._events.append(event)


def _above(here: Point | None, altitude_m: float) -> Point:
    """The point ``altitude_m`` above the reference (local origin or home) over ``here``."""
    assert here is not None
    if isinstance(here, GlobalPosition):
        return GlobalPosition(here.lat_deg, here.lon_deg, altitude_m)
    return np.array([here[0], here[1], -altitude_m])


def _height_m(here: Point) -> float:
    """Height of ``here`` above the reference (local origin or home), metres."""
    return here.relative_alt_m if isinstance(here, GlobalPosition) else -float(here[2])


def _next_tick(previous_s: float, period_s: float, now_s: float) -> float:
    """The next time of a steady-rate timer; after a stall it restarts from now, never bursts."""
    following = previous_s + period_s
    return following if following > now_s else now_s + period_s
