"""mavlink.* parameters: defaults, accepted connections, refused values, the signing key file."""

from __future__ import annotations

from pathlib import Path

import pytest
from sar_core.errors import ConfigError
from sar_core.params import from_flat
from sar_sim.mavlink_config import PREFIX, MavlinkConfig, check_connection, load_signing_key


def test_defaults_are_valid_and_documented() -> None:
    config = MavlinkConfig()
    assert config.connection == "udpin:127.0.0.1:14550"
    assert config.heartbeat_rate_hz == 1.0
    assert config.component_id == 191  # MAV_COMP_ID_ONBOARD_COMPUTER
    assert config.failsafe_action == "hold"


@pytest.mark.parametrize(
    "connection",
    [
        "udpin:127.0.0.1:14550",
        "udpout:127.0.0.1:14551",
        "udp:0.0.0.0:14550",
        "tcp:127.0.0.1:5760",
        "tcpin:127.0.0.1:5761",
        "/dev/ttyACM0",
        "/dev/serial/by-id/usb-ArduPilot",
        "COM3",
    ],
)
def test_accepted_connections(connection: str) -> None:
    check_connection("mavlink.connection", connection)
    assert MavlinkConfig(connection=connection).connection == connection


@pytest.mark.parametrize(
    "connection",
    [
        "",
        "127.0.0.1:14550",
        "udpin:127.0.0.1",
        "udpin::14550",
        "udpin:127.0.0.1:0",
        "udpin:127.0.0.1:70000",
        "udpin:127.0.0.1:port",
        "serial:/dev/ttyACM0",
        "ttyACM0",
    ],
)
def test_refused_connections(connection: str) -> None:
    with pytest.raises(ConfigError, match=r"^mavlink.connection: got .*; accepted: udpin:HOST:PORT"):
        MavlinkConfig(connection=connection)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("setpoint_rate_hz", 2.0),  # PX4 needs more than 2 Hz
        ("offboard_prestream_s", 1.0),  # PX4 needs more than 1 s
        ("failsafe_action", "crash"),
        ("heartbeat_lost_s", 0.0),
        ("system_id", 0),
        ("link_source", "sonar"),
        ("origin_enu_m", [0.0, 0.0]),
    ],
)
def test_refused_values_name_the_field(field: str, value: object) -> None:
    with pytest.raises(ConfigError, match=f"^mavlink.{field}: got "):
        MavlinkConfig(**{field: value})


def test_retry_period_must_fit_in_the_command_deadline() -> None:
    with pytest.raises(
        ConfigError, match=r"mavlink.command_retry_s: got 6.0; accepted: at most mavlink.command_timeout_s"
    ):
        MavlinkConfig(command_retry_s=6.0, command_timeout_s=5.0)


def test_from_flat_refuses_a_misspelt_parameter() -> None:
    assert from_flat(MavlinkConfig, {"mavlink.baud": 115200}, PREFIX).baud == 115200
    with pytest.raises(ConfigError, match="mavlink.bauds"):
        from_flat(MavlinkConfig, {"mavlink.bauds": 115200}, PREFIX)


def test_signing_key_file(tmp_path: Path) -> None:
    key_file = tmp_path / "key"
    key_file.write_text("00" * 31 + "ff\n")
    assert load_signing_key(str(key_file)) == bytes(31) + b"\xff"


@pytest.mark.parametrize(
    ("content", "reason"),
    [
        ("abcd", "found 2 bytes"),
        ("zz" * 32, "non-hexadecimal"),
        ("00" * 33, "found 33 bytes"),
        (None, "No such file"),
    ],
)
def test_bad_signing_key_files_are_refused(tmp_path: Path, content: str | None, reason: str) -> None:
    key_file = tmp_path / "key"
    if content is not None:
        key_file.write_text(content)
    with pytest.raises(ConfigError, match="mavlink.signing_key_file: got") as error:
        load_signing_key(str(key_file))
    assert reason in str(error.value)
