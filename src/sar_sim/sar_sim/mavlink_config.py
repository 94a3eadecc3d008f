"""Parameters ``mavlink.*`` of the MAVLink bridge, and the signing key file they name.

Pure (no pymavlink, no rclpy): the bridge node declares one ROS parameter per field, and
``sar-uav mission --mavlink`` passes them on. docs/mavlink.md has the table.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path

from sar_core.errors import ConfigError
from sar_core.params import check_fields, spec

PREFIX = "mavlink."
SIGNING_KEY_BYTES = 32

_NETWORK_PREFIXES = ("udpin:", "udpout:", "udp:", "tcp:", "tcpin:")
_SERIAL_DEVICE = re.compile(r"(/dev/\S+|COM\d+)")
CONNECTION_ACCEPTED = (
    "udpin:HOST:PORT, udpout:HOST:PORT, udp:HOST:PORT, tcp:HOST:PORT, tcpin:HOST:PORT "
    "or a serial device (/dev/ttyACM0, COM3) with mavlink.baud"
)


def check_connection(name: str, connection: str) -> None:
    """Raise ConfigError unless ``connection`` is a pymavlink connection string we support."""
    if connection.startswith(_NETWORK_PREFIXES):
        parts = connection.split(":")
        if len(parts) == 3 and parts[1] and parts[2].isdigit() and 0 < int(parts[2]) < 65536:
            return
    elif _SERIAL_DEVICE.fullmatch(connection):
        return
    raise ConfigError(name, connection, CONNECTION_ACCEPTED)


class FailsafeAction(StrEnum):
    """What the bridge makes the vehicle do when the planner's setpoints go stale."""

    HOLD = "hold"
    RTL = "rtl"
    LAND = "land"


class FrameChoice(StrEnum):
    """``mavlink.frame``: which MAVLink frames carry positions and setpoints."""

    AUTO = "auto"  # global when the world has a geographic origin, else local NED
    GLOBAL = "global"  # GLOBAL_POSITION_INT in, SET_POSITION_TARGET_GLOBAL_INT out, heights above home
    LOCAL_NED = "local_ned"  # LOCAL_POSITION_NED in, SET_POSITION_TARGET_LOCAL_NED out (no GPS needed)


def resolve_frame(choice: str, world_has_origin: bool) -> FrameChoice:
    """The frame a bridge flies in: GLOBAL or LOCAL_NED, never AUTO.

    Raises ConfigError for ``global`` in a world without a geographic origin (there is no way to
    turn latitudes into ``map`` positions).
    """
    frame = FrameChoice(choice)
    if frame is FrameChoice.AUTO:
        return FrameChoice.GLOBAL if world_has_origin else FrameChoice.LOCAL_NED
    if frame is FrameChoice.GLOBAL and not world_has_origin:
        raise ConfigError(
            PREFIX + "frame",
            choice,
            "auto or local_ned in a world without world.origin_lat_deg/origin_lon_deg/origin_alt_m "
            "(global needs the world's geographic origin)",
        )
    return frame


@dataclass(frozen=True)
class MavlinkConfig:
    """Parameters ``mavlink.*`` of the bridge (and of the MAVLink side of ``sar-uav mission``)."""

    connection: str = spec(
        "udpin:127.0.0.1:14550",
        "pymavlink connection to the autopilot: udpin:/udpout:/tcp:HOST:PORT or a serial device",
    )
    baud: int = spec(
        57600, "Serial baud rate (serial devices only)", "bit/s", min_value=1200, max_value=12000000
    )
    system_id: int = spec(
        1,
        "MAVLink system id of this companion computer (normally the vehicle's own)",
        min_value=1,
        max_value=255,
    )
    component_id: int = spec(
        191,
        "MAVLink component id of this companion computer (191 = MAV_COMP_ID_ONBOARD_COMPUTER)",
        min_value=1,
        max_value=255,
    )
    autopilot_system_id: int = spec(
        0,
        "System id of the autopilot to fly; 0 = the first autopilot heard",
        min_value=0,
        max_value=255,
    )
    heartbeat_rate_hz: float = spec(
        1.0,
        "Rate of this companion computer's own HEARTBEAT",
        "Hz",
        min_value=0.0,
        min_exclusive=True,
        max_value=50.0,
    )
    heartbeat_wait_s: float = spec(
        30.0,
        "Deadline for the first autopilot HEARTBEAT",
        "s",
        min_value=0.0,
        min_exclusive=True,
        max_value=3600.0,
    )
    heartbeat_lost_s: float = spec(
        3.0,
        "Autopilot heartbeat silence after which the bridge stops sending and reports",
        "s",
        min_value=0.0,
        min_exclusive=True,
        max_value=60.0,
    )
    command_timeout_s: float = spec(
        5.0,
        "Deadline for the COMMAND_ACK of a command (all attempts together)",
        "s",
        min_value=0.0,
        min_exclusive=True,
        max_value=120.0,
    )
    command_retry_s: float = spec(
        1.0,
        "A command is sent again after this long without a COMMAND_ACK",
        "s",
        min_value=0.0,
        min_exclusive=True,
        max_value=120.0,
    )
    position_wait_s: float = spec(
        30.0,
        "Deadline for the first LOCAL_POSITION_NED (GLOBAL_POSITION_INT in the global frame)",
        "s",
        min_value=0.0,
        min_exclusive=True,
        max_value=3600.0,
    )
    takeoff_at_start: bool = spec(
        True,
        "Arm and take off as soon as the autopilot is ready; false = monitor until the first setpoint",
    )
    takeoff_altitude_m: float = spec(
        0.0,
        "Take-off (mission) altitude above the autopilot's local origin (global frame: above home); "
        "0 = the centre of the world's take-off cell",
        "m",
        min_value=0.0,
        max_value=10000.0,
    )
    takeoff_timeout_s: float = spec(
        60.0,
        "Deadline for reaching the take-off altitude",
        "s",
        min_value=0.0,
        min_exclusive=True,
        max_value=3600.0,
    )
    altitude_tolerance_m: float = spec(
        0.5,
        "Take-off counts as done within this distance below the take-off altitude",
        "m",
        min_value=0.0,
        min_exclusive=True,
        max_value=100.0,
    )
    setpoint_rate_hz: float = spec(
        10.0,
        "Rate of the setpoint stream, SET_POSITION_TARGET_LOCAL_NED or _GLOBAL_INT "
        "(PX4 needs more than 2 Hz)",
        "Hz",
        min_value=2.0,
        min_exclusive=True,
        max_value=100.0,
    )
    setpoint_timeout_s: float = spec(
        5.0,
        "Planner setpoints older than this are stale and trigger the failsafe action",
        "s",
        min_value=0.0,
        min_exclusive=True,
        max_value=3600.0,
    )
    failsafe_action: str = spec(
        "hold",
        "What to do when planner setpoints go stale (and when the bridge stops)",
        choices=[a.value for a in FailsafeAction],
    )
    offboard_prestream_s: float = spec(
        1.5,
        "PX4: setpoints are streamed this long before switching to OFFBOARD (PX4 needs > 1 s)",
        "s",
        min_value=1.0,
        min_exclusive=True,
        max_value=60.0,
    )
    telemetry_rate_hz: float = spec(
        10.0,
        "Rate asked of the autopilot for LOCAL_POSITION_NED (global: GLOBAL_POSITION_INT) and ATTITUDE "
        "(the pose rate)",
        "Hz",
        min_value=0.0,
        min_exclusive=True,
        max_value=100.0,
    )
    status_rate_hz: float = spec(
        1.0,
        "Rate asked for SYS_STATUS (and GLOBAL_POSITION_INT in the local frame), and of the status topic",
        "Hz",
        min_value=0.0,
        min_exclusive=True,
        max_value=50.0,
    )
    origin_at_takeoff: bool = spec(
        True,
        "The autopilot's local origin is on the ground below the centre of the world's take-off cell; "
        "false = origin_enu_m",
    )
    origin_enu_m: list[float] = spec(
        [0.0, 0.0, 0.0],
        "Position in map (ENU) of the autopilot's local NED origin, if not origin_at_takeoff",
        "m",
        length=3,
    )
    frame: str = spec(
        "auto",
        "MAVLink frames of positions and setpoints: global (GLOBAL_POSITION_INT, "
        "SET_POSITION_TARGET_GLOBAL_INT, heights above home), local_ned (no GPS needed), or auto "
        "(global when the world has world.origin_*)",
        choices=[f.value for f in FrameChoice],
    )
    home_wait_s: float = spec(
        10.0,
        "Global frame: deadline for HOME_POSITION (asked for with MAV_CMD_REQUEST_MESSAGE if not sent)",
        "s",
        min_value=0.0,
        min_exclusive=True,
        max_value=3600.0,
    )
    home_tolerance_m: float = spec(
        5.0,
        "Global frame: largest horizontal distance between the autopilot's home and the world's "
        "take-off point (the local origin) that is flown; farther is refused",
        "m",
        min_value=0.0,
        max_value=1000.0,
    )
    home_alt_tolerance_m: float = spec(
        10.0,
        "Global frame: largest difference between the home altitude (AMSL) and the world's ground "
        "under the take-off point that is flown; larger is refused",
        "m",
        min_value=0.0,
        max_value=1000.0,
    )
    signing_key_file: str = spec(
        "",
        "File holding the MAVLink 2 signing key (64 hex digits); empty = no signing",
    )
    link_source: str = spec(
        "auto",
        "Source of the link topic: the autopilot's RADIO_STATUS, the radio model at the reported "
        "position (hardware in the loop), auto (RADIO_STATUS once reported, else the model) or none",
        choices=["auto", "autopilot", "radio_model", "none"],
    )
    link_seed: int = spec(
        0,
        "Seed of the measurement noise of the radio-model (hardware-in-the-loop) link",
        min_value=0,
        max_value=2**32 - 1,
    )
    io_poll_s: float = spec(
        0.005,
        "Longest wait of the bridge's I/O thread for incoming bytes between its timers",
        "s",
        min_value=0.0,
        min_exclusive=True,
        max_value=1.0,
    )

    def __post_init__(self) -> None:
        check_fields(self, PREFIX)
        check_connection("mavlink.connection", self.connection)
        if self.command_retry_s > self.command_timeout_s:
            raise ConfigError(
                "mavlink.command_retry_s",
                self.command_retry_s,
                f"at most mavlink.command_timeout_s ({self.command_timeout_s} s)",
            )


def load_signing_key(path: str, field_name: str = "mavlink.signing_key_file") -> bytes:
    """The 32-byte MAVLink 2 signing key stored as 64 hex digits in the file ``path``.

    MAVProxy's ``signing setup PASSPHRASE`` uses SHA-256(PASSPHRASE) as the key; write its
    hex digest to the file to share a key with it (docs/mavlink.md).
    """
    accepted = (
        f"a readable file holding the {SIGNING_KEY_BYTES}-byte key as {2 * SIGNING_KEY_BYTES} hex digits"
    )
    try:
        text = Path(path).read_text(encoding="ascii").strip()
        key = bytes.fromhex(text)
    except (OSError, UnicodeDecodeError, ValueError) as error:
        raise ConfigError(field_name, path, f"{accepted} ({error})") from error
    if len(key) != SIGNING_KEY_BYTES:
        raise ConfigError(field_name, path, f"{accepted} (found {len(key)} bytes)")
    return key
