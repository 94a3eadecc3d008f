"""MAVLink vocabulary of the bridge and the emulator: dialect, ids, type masks, modes, heartbeats.

Pure: builds and reads pymavlink message objects, sends nothing. Importing it selects
MAVLink 2 before any connection is opened (needed for signing, spoken by ArduPilot and PX4).
Message ids are looked up by name (``message_id``), never ``eval``'d.

Flight modes (``FLIGHT_MODES``): ArduPilot Copter custom modes GUIDED 4, LOITER 5, RTL 6,
LAND 9; PX4 custom main/sub modes OFFBOARD 6, AUTO.LOITER 4/3, AUTO.RTL 4/5, AUTO.LAND 4/6,
reported in HEARTBEAT.custom_mode as ``main << 16 | sub << 24``.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum, StrEnum
from typing import Any

import numpy as np
import numpy.typing as npt
from pymavlink import mavutil

from sar_sim.frames import GlobalPosition

# MAVLink 2 is needed for signing (and is what ArduPilot and PX4 speak). pymavlink picks the
# wire version from MAVLINK20 when the dialect is loaded; it flips it the same way itself
# when it meets a MAVLink 2 frame, so doing it here up front is the library's own idiom.
if mavutil.mavlink.WIRE_PROTOCOL_VERSION != "2.0":
    os.environ["MAVLINK20"] = "1"
    mavutil.set_dialect(mavutil.current_dialect)
mavlink = mavutil.mavlink

Vector3 = npt.NDArray[np.float64]

# SET_POSITION_TARGET_LOCAL_NED type mask: use x, y, z; ignore velocity, acceleration, yaw
# and yaw rate (0x0DF8). The planner's setpoints are positions only.
TYPE_MASK_POSITION_ONLY = (
    mavlink.POSITION_TARGET_TYPEMASK_VX_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_VY_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_VZ_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_AX_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_AY_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_AZ_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_YAW_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
)
TYPE_MASK_POSITION_IGNORED = (
    mavlink.POSITION_TARGET_TYPEMASK_X_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_Y_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_Z_IGNORE
)

# Units of MAVLink's global messages (common.xml, https://mavlink.io/en/messages/common.html):
# latitudes and longitudes in degE7 (int32), GLOBAL_POSITION_INT and HOME_POSITION altitudes in
# mm (int32), their velocities in cm/s (int16); SET_POSITION_TARGET_GLOBAL_INT's alt is a float
# in metres.
DEG_E7_PER_DEG = 1e7
MM_PER_M = 1000.0
CM_PER_M = 100.0

# SiK telemetry radios report RSSI and noise in units of 1.9 per dB, offset by 127 dBm.
SIK_RSSI_UNITS_PER_DB = 1.9
SIK_RSSI_OFFSET_DBM = 127.0
RADIO_STATUS_UNKNOWN = 255


def message_id(name: str) -> int:
    """The MAVLink message id of ``name`` ("LOCAL_POSITION_NED"), looked up, never eval'd."""
    return int(getattr(mavlink, f"MAVLINK_MSG_ID_{name}"))


def enum_name(enum: str, value: int) -> str:
    """The symbolic name of ``value`` in MAVLink enum ``enum`` ("MAV_RESULT" 4 -> "MAV_RESULT_FAILED")."""
    entry = mavlink.enums.get(enum, {}).get(int(value))
    return entry.name if entry is not None else f"{enum} {int(value)}"


# --- autopilots, heartbeats and flight modes -------------------------------------------------


class Autopilot(StrEnum):
    ARDUPILOT = "ardupilot"
    PX4 = "px4"


AUTOPILOT_OF_MAV_AUTOPILOT = {
    mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA: Autopilot.ARDUPILOT,
    mavlink.MAV_AUTOPILOT_PX4: Autopilot.PX4,
}


@dataclass(frozen=True)
class AutopilotHeartbeat:
    """The fields of an autopilot's HEARTBEAT that the bridge uses."""

    system_id: int
    component_id: int
    mav_autopilot: int
    vehicle_type: int
    base_mode: int
    custom_mode: int
    system_status: int

    @property
    def autopilot(self) -> Autopilot | None:
        """ArduPilot, PX4, or None for any other flight stack."""
        return AUTOPILOT_OF_MAV_AUTOPILOT.get(self.mav_autopilot)

    @property
    def armed(self) -> bool:
        return bool(self.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)


def parse_heartbeat(msg: Any) -> AutopilotHeartbeat | None:
    """The AutopilotHeartbeat of a HEARTBEAT message, or None if it is not from an autopilot.

    Ground stations, companion computers (this bridge included), cameras and gimbals send
    heartbeats with ``autopilot = MAV_AUTOPILOT_INVALID``; they are not vehicles to fly.
    """
    if msg.get_type() != "HEARTBEAT" or msg.autopilot == mavlink.MAV_AUTOPILOT_INVALID:
        return None
    return AutopilotHeartbeat(
        system_id=msg.get_srcSystem(),
        component_id=msg.get_srcComponent(),
        mav_autopilot=msg.autopilot,
        vehicle_type=msg.type,
        base_mode=msg.base_mode,
        custom_mode=msg.custom_mode,
        system_status=msg.system_status,
    )


class ModeRole(Enum):
    """Why the bridge puts the vehicle in a mode."""

    CONTROL = "control"  # follows SET_POSITION_TARGET_LOCAL_NED: GUIDED / OFFBOARD
    HOLD = "hold"
    RTL = "rtl"
    LAND = "land"


# PX4 custom mode: main mode in bits 16-23 of HEARTBEAT.custom_mode, sub mode in bits 24-31.
PX4_MAIN_MODE_AUTO = 4
PX4_MAIN_MODE_OFFBOARD = 6
PX4_SUB_MODE_AUTO_LOITER = 3
PX4_SUB_MODE_AUTO_RTL = 5
PX4_SUB_MODE_AUTO_LAND = 6
ARDUPILOT_COPTER_GUIDED = 4
ARDUPILOT_COPTER_LOITER = 5
ARDUPILOT_COPTER_RTL = 6
ARDUPILOT_COPTER_LAND = 9


def px4_custom_mode(main_mode: int, sub_mode: int = 0) -> int:
    """HEARTBEAT.custom_mode of a PX4 main/sub mode (OFFBOARD: 6 << 16)."""
    return (main_mode << 16) | (sub_mode << 24)


@dataclass(frozen=True)
class FlightMode:
    """A flight mode, as set by MAV_CMD_DO_SET_MODE and as reported in HEARTBEAT.custom_mode.

    ``main`` is ArduPilot's custom mode number or PX4's custom main mode; ``sub`` is PX4's
    custom sub mode (0 for ArduPilot).
    """

    name: str
    autopilot: Autopilot
    main: int
    sub: int = 0

    @property
    def custom_mode(self) -> int:
        if self.autopilot is Autopilot.PX4:
            return px4_custom_mode(self.main, self.sub)
        return self.main

    def set_mode_params(self) -> tuple[float, float, float]:
        """Params 1-3 of MAV_CMD_DO_SET_MODE: base mode flag, custom (main) mode, sub mode."""
        return (float(mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(self.main), float(self.sub))


FLIGHT_MODES: dict[Autopilot, dict[ModeRole, FlightMode]] = {
    Autopilot.ARDUPILOT: {
        ModeRole.CONTROL: FlightMode("GUIDED", Autopilot.ARDUPILOT, ARDUPILOT_COPTER_GUIDED),
        ModeRole.HOLD: FlightMode("LOITER", Autopilot.ARDUPILOT, ARDUPILOT_COPTER_LOITER),
        ModeRole.RTL: FlightMode("RTL", Autopilot.ARDUPILOT, ARDUPILOT_COPTER_RTL),
        ModeRole.LAND: FlightMode("LAND", Autopilot.ARDUPILOT, ARDUPILOT_COPTER_LAND),
    },
    Autopilot.PX4: {
        ModeRole.CONTROL: FlightMode("OFFBOARD", Autopilot.PX4, PX4_MAIN_MODE_OFFBOARD),
        ModeRole.HOLD: FlightMode("AUTO.LOITER", Autopilot.PX4, PX4_MAIN_MODE_AUTO, PX4_SUB_MODE_AUTO_LOITER),
        ModeRole.RTL: FlightMode("AUTO.RTL", Autopilot.PX4, PX4_MAIN_MODE_AUTO, PX4_SUB_MODE_AUTO_RTL),
        ModeRole.LAND: FlightMode("AUTO.LAND", Autopilot.PX4, PX4_MAIN_MODE_AUTO, PX4_SUB_MODE_AUTO_LAND),
    },
}


def mode_name(autopilot: Autopilot | None, custom_mode: int) -> str:
    """A readable name of a HEARTBEAT custom mode ("GUIDED", "OFFBOARD", "custom 65536")."""
    for mode in FLIGHT_MODES.get(autopilot, {}).values() if autopilot is not None else ():
        if mode.custom_mode == custom_mode:
            return mode.name
    return f"custom {custom_mode}"


# --- messages the bridge sends ----------------------------------------------------------------


@dataclass(frozen=True)
class Target:
    system_id: int
    component_id: int


def companion_heartbeat() -> Any:
    """The HEARTBEAT of a companion computer (not an autopilot, so others ignore it as a vehicle)."""
    return mavlink.MAVLink_heartbeat_message(
        type=mavlink.MAV_TYPE_ONBOARD_CONTROLLER,
        autopilot=mavlink.MAV_AUTOPILOT_INVALID,
        base_mode=0,
        custom_mode=0,
        system_status=mavlink.MAV_STATE_ACTIVE,
        mavlink_version=3,
    )


def command_long(target: Target, command: int, params: Sequence[float], confirmation: int) -> Any:
    """A COMMAND_LONG; ``confirmation`` counts the retransmissions (0 for the first)."""
    p = list(params) + [0.0] * (7 - len(params))
    return mavlink.MAVLink_command_long_message(
        target.system_id,
        target.component_id,
        command,
        min(confirmation, 255),
        *p,
    )


def position_target(target: Target, time_boot_ms: int, position_ned_m: Vector3) -> Any:
    """A position-only SET_POSITION_TARGET_LOCAL_NED in MAV_FRAME_LOCAL_NED."""
    x, y, z = (float(v) for v in position_ned_m)
    return mavlink.MAVLink_set_position_target_local_ned_message(
        time_boot_ms & 0xFFFFFFFF,
        target.system_id,
        target.component_id,
        mavlink.MAV_FRAME_LOCAL_NED,
        TYPE_MASK_POSITION_ONLY,
        x,
        y,
        z,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
    )


def global_position_target(target: Target, time_boot_ms: int, position: GlobalPosition) -> Any:
    """A position-only SET_POSITION_TARGET_GLOBAL_INT in MAV_FRAME_GLOBAL_RELATIVE_ALT_INT.

    lat_int / lon_int in degE7, alt in metres above home (ArduPilot GUIDED, PX4 OFFBOARD).
    """
    return mavlink.MAVLink_set_position_target_global_int_message(
        time_boot_ms & 0xFFFFFFFF,
        target.system_id,
        target.component_id,
        mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        TYPE_MASK_POSITION_ONLY,
        round(position.lat_deg * DEG_E7_PER_DEG),
        round(position.lon_deg * DEG_E7_PER_DEG),
        float(position.relative_alt_m),
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
    )


# --- global messages the bridge reads ----------------------------------------------------------


@dataclass(frozen=True)
class HomePosition:
    """HOME_POSITION in SI units: WGS84 latitude and longitude (degrees), altitude AMSL (m)."""

    lat_deg: float
    lon_deg: float
    alt_amsl_m: float


def parse_home_position(msg: Any) -> HomePosition:
    """The HomePosition of a HOME_POSITION message (latitude/longitude degE7, altitude mm)."""
    return HomePosition(
        msg.latitude / DEG_E7_PER_DEG, msg.longitude / DEG_E7_PER_DEG, msg.altitude / MM_PER_M
    )


def parse_global_position(msg: Any) -> tuple[GlobalPosition, Vector3]:
    """Position (height above home, from relative_alt) and NED velocity (m/s) of a GLOBAL_POSITION_INT.

    Raises ValueError for a latitude or longitude out of range.
    """
    position = GlobalPosition(
        msg.lat / DEG_E7_PER_DEG, msg.lon / DEG_E7_PER_DEG, msg.relative_alt / MM_PER_M
    )
    velocity = np.array([msg.vx, msg.vy, msg.vz], dtype=np.float64) / CM_PER_M
    return position, velocity
