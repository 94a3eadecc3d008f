"""The bridge's I/O: a pymavlink connection and the FlightProtocol, run in a thread of their own.

``MavlinkBridge`` owns the connection. Its thread reads every available message without
blocking (``recv_match(blocking=False)``), feeds the protocol, sends what the protocol asks
for, hands the events to a callback, then waits on the connection's file descriptor for at
most ``mavlink.io_poll_s``. The ROS executor never waits on MAVLink: setpoints are handed in
(``submit_setpoint``) and the status is read (``status_values``) under a short lock.

This module is also where ``map`` (ENU) meets the autopilot's frames: positions go through
``sar_sim.frames``, local NED with the origin resolved by ``mission_geometry``, or (with a
geographic origin, ``mavlink.frame`` global) latitude/longitude/height above the home that
``home_reference`` accepted.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from pymavlink import mavutil
from sar_core.errors import ConfigError
from sar_core.geo import GeoOrigin, altitude_amsl_m, to_geographic
from sar_core.scenario import load_scenario
from sar_core.world import build_world

from sar_sim.frames import GlobalPosition, enu_to_global, enu_to_ned, global_to_enu, ned_to_enu
from sar_sim.mavlink_config import FrameChoice, MavlinkConfig, load_signing_key
from sar_sim.mavlink_messages import HomePosition, mavlink
from sar_sim.mavlink_protocol import (
    BridgeState,
    Event,
    FlightError,
    FlightProtocol,
    GlobalPositionEvent,
    LogEvent,
    LogLevel,
    PositionEvent,
)

Vector3 = npt.NDArray[np.float64]
_LOG = logging.getLogger(__name__)


@dataclass(frozen=True)
class MissionGeometry:
    """Where the autopilot's local origin is in ``map``, and the take-off altitude above it."""

    origin_enu_m: tuple[float, float, float]
    takeoff_altitude_m: float


def mission_geometry(world: Any, config: MavlinkConfig) -> MissionGeometry:
    """The origin and take-off altitude for a ``sar_core.world.World``.

    With ``origin_at_takeoff`` the vehicle stands on the ground at the centre of the world's
    take-off cell (as the simulated UAV starts there), so that is the local origin; otherwise
    ``origin_enu_m``. A ``takeoff_altitude_m`` of 0 climbs to the centre of the take-off
    cell, where the simulated UAV flies its first step from.
    """
    cell = world.takeoff_cell
    centre = world.grid.cell_center_m(cell)
    if config.origin_at_takeoff:
        ground_m = float(world.ground_height_m[cell[0], cell[1]])
        origin = (float(centre[0]), float(centre[1]), ground_m)
    else:
        origin = tuple(float(v) for v in config.origin_enu_m)
    altitude_m = config.takeoff_altitude_m or float(centre[2]) - origin[2]
    lowest_m = 2.0 * config.altitude_tolerance_m
    if altitude_m < lowest_m:
        raise ConfigError(
            "mavlink.takeoff_altitude_m",
            config.takeoff_altitude_m,
            f"an altitude of at least 2 x mavlink.altitude_tolerance_m ({lowest_m} m) above the local "
            f"origin (this one resolves to {altitude_m:.2f} m)",
        )
    return MissionGeometry(origin, altitude_m)  # type: ignore[arg-type]


def expected_home(origin: GeoOrigin, geometry: MissionGeometry) -> HomePosition:
    """Where the world expects the autopilot's home: its take-off point in WGS84 and AMSL."""
    x, y, z = geometry.origin_enu_m
    lon, lat = to_geographic(origin, x, y)
    return HomePosition(float(lat), float(lon), float(altitude_amsl_m(origin, z)))


def expected_home_of_scenario(name_or_path: str) -> HomePosition:
    """The home the bridge expects for a scenario (its world's take-off point, with the
    scenario's ``mavlink.*`` values): where ``autopilot_emulator --scenario`` puts its vehicle.

    Raises ConfigError for a world without a geographic origin.
    """
    scenario = load_scenario(name_or_path)
    origin = scenario.world.origin
    if origin is None:
        raise ConfigError(
            "--scenario", name_or_path, "a scenario whose world has world.origin_lat_deg/lon_deg/alt_m"
        )
    geometry = mission_geometry(build_world(scenario.world), scenario.section(MavlinkConfig, "mavlink."))
    return expected_home(origin, geometry)


@dataclass(frozen=True)
class HomeReference:
    """The autopilot's home as the bridge flies with it (global frame).

    Attributes:
        home: the HOME_POSITION as reported.
        position_enu_m: where that is in ``map``: (x, y) from its latitude and longitude, z the
            world's ground at the take-off point (the vehicle armed standing on it).
        horizontal_offset_m: horizontal distance from the expected take-off point, metres.
        vertical_offset_m: reported home altitude minus the world's ground there (AMSL), metres.
        reference_alt_amsl_m: altitude AMSL that heights above home start from in every
            conversion: the world's ground at the take-off point, not the GPS altitude of home.
        takeoff_altitude_m: take-off (mission) altitude above home, metres.
    """

    home: HomePosition
    position_enu_m: tuple[float, float, float]
    horizontal_offset_m: float
    vertical_offset_m: float
    reference_alt_amsl_m: float
    takeoff_altitude_m: float


def home_reference(
    home: HomePosition, origin: GeoOrigin, geometry: MissionGeometry, config: MavlinkConfig
) -> HomeReference:
    """Accept the autopilot's home (with its offset) or refuse it (FlightError saying why).

    The world expects home at ``geometry.origin_enu_m`` (the ground under the take-off cell's
    centre, or ``mavlink.origin_enu_m``). Within ``mavlink.home_tolerance_m`` horizontally and
    ``mavlink.home_alt_tolerance_m`` vertically the offset is flown: positions are absolute in
    latitude and longitude, so a home a few metres off shifts nothing horizontally, and heights
    above home are taken from the world's ground there (the vehicle stands on it; a GPS altitude
    is metres off). Beyond either tolerance the home is refused: the vehicle is not where the
    mission starts, or the world's origin is wrong, and a plan for that world could fly it into
    terrain. docs/mavlink.md ("Home") has the reasoning.
    """
    expected = np.asarray(geometry.origin_enu_m, dtype=np.float64)
    reference_alt_m = float(altitude_amsl_m(origin, expected[2]))
    position = global_to_enu(GlobalPosition(home.lat_deg, home.lon_deg, 0.0), origin, reference_alt_m)
    horizontal_m = float(np.hypot(*(position[:2] - expected[:2])))
    vertical_m = home.alt_amsl_m - reference_alt_m
    expected_text = (
        f"the world's take-off point ({expected[0]:.1f}, {expected[1]:.1f}) m in map, ground at "
        f"{reference_alt_m:.2f} m AMSL"
    )
    if horizontal_m > config.home_tolerance_m:
        raise FlightError(
            f"home ({home.lat_deg:.7f}, {home.lon_deg:.7f}) is {horizontal_m:.1f} m from {expected_text} "
            f"(limit mavlink.home_tolerance_m = {config.home_tolerance_m} m): wrong world origin, "
            "wrong scenario, or the vehicle is not in the take-off cell"
        )
    if abs(vertical_m) > config.home_alt_tolerance_m:
        raise FlightError(
            f"home altitude {home.alt_amsl_m:.2f} m AMSL is {vertical_m:+.1f} m from {expected_text} "
            f"(limit mavlink.home_alt_tolerance_m = {config.home_alt_tolerance_m} m): wrong "
            "world.origin_alt_m or terrain, or the autopilot's altitude is off"
        )
    return HomeReference(
        home=home,
        position_enu_m=(float(position[0]), float(position[1]), float(expected[2])),
        horizontal_offset_m=horizontal_m,
        vertical_offset_m=vertical_m,
        reference_alt_amsl_m=reference_alt_m,
        takeoff_altitude_m=geometry.takeoff_altitude_m,
    )


@dataclass(frozen=True)
class PoseEvent:
    """A LOCAL_POSITION_NED in ``map``: position (m), velocity (m/s) and yaw (rad), all ENU, and
    the autopilot's timestamp of it (ms since boot)."""

    position_enu_m: Vector3
    velocity_enu_mps: Vector3
    yaw_enu_rad: float
    time_boot_ms: int


BridgeEvent = Event | PoseEvent


class MavlinkBridge:
    """A FlightProtocol over a real pymavlink connection, in a daemon thread.

    ``on_event`` is called from the bridge thread with every event of the protocol, with
    positions already converted to ``map`` (PoseEvent instead of PositionEvent). It must not
    block for long; publishing a ROS message is fine.

    With ``geo_origin`` (the world's geographic origin) the bridge flies in MAVLink's global
    frames (GLOBAL_POSITION_INT, SET_POSITION_TARGET_GLOBAL_INT, heights above home); without
    it, in local NED.
    """

    def __init__(
        self,
        config: MavlinkConfig,
        geometry: MissionGeometry,
        on_event: Callable[[BridgeEvent], None],
        clock: Callable[[], float] = time.monotonic,
        geo_origin: GeoOrigin | None = None,
    ) -> None:
        self.config = config
        self.geometry = geometry
        self.geo_origin = geo_origin
        self.home: HomeReference | None = None
        self._on_event = on_event
        self._clock = clock
        self._early_setpoints = 0
        if geo_origin is None:
            self._protocol = FlightProtocol(config, geometry.takeoff_altitude_m)
        else:
            self._protocol = FlightProtocol(
                config, geometry.takeoff_altitude_m, FrameChoice.GLOBAL, self._accept_home
            )
        self._lock = threading.Lock()
        self._halt = threading.Event()
        self.io_error = ""
        key = load_signing_key(config.signing_key_file) if config.signing_key_file else None
        self._connection = mavutil.mavlink_connection(
            config.connection,
            baud=config.baud,
            source_system=config.system_id,
            source_component=config.component_id,
        )
        if key is not None:
            self._connection.setup_signing(key, sign_outgoing=True, allow_unsigned_callback=None)
        self._thread = threading.Thread(target=self._run, name="mavlink-bridge", daemon=True)

    # --- called from other threads -----------------------------------------------------------

    def start(self) -> MavlinkBridge:
        self._thread.start()
        return self

    def submit_setpoint(self, position_enu_m: npt.ArrayLike, yaw_enu_rad: float = 0.0) -> None:
        """A planner setpoint in ``map`` (checked by the caller to be finite and in the region).

        In the global frame a setpoint before the home is known cannot be turned into a height
        above home: it is dropped with a warning (the planner sees no pose before take-off).
        """
        if self.geo_origin is None:
            position_ned, _ = enu_to_ned(position_enu_m, yaw_enu_rad, self.geometry.origin_enu_m)
            with self._lock:
                self._protocol.set_setpoint(position_ned, self._clock())
            return
        with self._lock:
            home = self.home
            if home is not None:
                target = enu_to_global(position_enu_m, self.geo_origin, home.reference_alt_amsl_m)
                self._protocol.set_setpoint(target, self._clock())
                return
            self._early_setpoints += 1
            first = self._early_setpoints == 1
        if first:
            self._emit(LogEvent(LogLevel.WARNING, "setpoints dropped until the autopilot's home is known"))

    def status_values(self) -> dict[str, Any]:
        with self._lock:
            values = self._protocol.status_values()
            home = self.home
        values["connection"] = self.config.connection
        values["origin_enu_m"] = list(self.geometry.origin_enu_m)
        if home is not None:
            values.update(
                home_enu_m=[round(v, 3) for v in home.position_enu_m],
                home_offset_m=round(home.horizontal_offset_m, 3),
                home_alt_offset_m=round(home.vertical_offset_m, 3),
            )
        if self.io_error:
            values["io_error"] = self.io_error
        return values

    @property
    def state(self) -> BridgeState:
        with self._lock:
            return self._protocol.state

    def stop(self, timeout_s: float) -> bool:
        """Hand the vehicle to a safe mode (see FlightProtocol.request_stop), then close.

        Returns True if the protocol finished within ``timeout_s``; the connection is closed
        either way.
        """
        with self._lock:
            self._protocol.request_stop(self._clock())
        deadline_s = self._clock() + timeout_s
        finished = False
        while self._thread.is_alive() and self._clock() < deadline_s:
            with self._lock:
                finished = self._protocol.finished
            if finished:
                break
            time.sleep(self.config.io_poll_s)
        self._halt.set()
        if self._thread.is_alive():
            self._thread.join(timeout_s)
        self._connection.close()
        return finished

    # --- the bridge thread -----------------------------------------------------------------

    def _run(self) -> None:
        connection = self._connection
        while not self._halt.is_set():
            try:
                with self._lock:
                    now_s = self._clock()
                    while (msg := connection.recv_match(blocking=False)) is not None:
                        self._protocol.handle(msg, now_s)
                    outgoing = self._protocol.poll(now_s)
                    events = self._protocol.take_events()
                for msg in outgoing:
                    connection.mav.send(msg)
            except (OSError, mavlink.MAVError) as error:
                # A serial port unplugged or a socket gone: nothing more can be sent, and the
                # autopilot's own link-loss failsafe takes over.
                self.io_error = f"MAVLink connection {self.config.connection} failed: {error}"
                with self._lock:
                    self._protocol.abort(self.io_error, self._clock())
                    events = self._protocol.take_events()
                for event in events:
                    self._emit(event)
                return
            for event in events:
                try:
                    self._emit(event)
                except Exception:
                    # A fault in the consumer (the ROS side) must not silence the setpoint
                    # stream or the watchdogs: it is logged with its traceback, the loop goes on.
                    _LOG.exception("the bridge's event callback failed on %r", event)
            connection.select(self.config.io_poll_s)

    def _accept_home(self, home: HomePosition) -> float:
        """The protocol's home_check (called in the bridge thread, under the lock)."""
        assert self.geo_origin is not None
        self.home = home_reference(home, self.geo_origin, self.geometry, self.config)
        return self.home.takeoff_altitude_m

    def _emit(self, event: Event) -> None:
        if isinstance(event, PositionEvent):
            origin = self.geometry.origin_enu_m
            position, yaw = ned_to_enu(event.position_ned_m, event.yaw_ned_rad, origin)
            velocity, _ = ned_to_enu(event.velocity_ned_mps)
            self._on_event(PoseEvent(position, velocity, yaw, event.time_boot_ms))
        elif isinstance(event, GlobalPositionEvent):
            home = self.home
            if home is None or self.geo_origin is None:
                return  # no height reference yet; no pose is shown before take-off anyway
            position = global_to_enu(event.position, self.geo_origin, home.reference_alt_amsl_m)
            _, yaw = ned_to_enu(np.zeros(3), event.yaw_ned_rad)
            velocity, _ = ned_to_enu(event.velocity_ned_mps)
            self._on_event(PoseEvent(position, velocity, yaw, event.time_boot_ms))
        else:
            self._on_event(event)
