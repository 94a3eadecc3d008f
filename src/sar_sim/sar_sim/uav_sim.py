"""The simulated UAV and its radio link, without ROS: kinematics, crashes, sim clock, channel change.

Kinematics
    A point mass that flies in a straight line toward its setpoint at ``max_speed_mps``
    (15 m/s, Table I of the paper) and stops on it, slowed along the line where its climb or
    descent would exceed ``max_climb_mps`` / ``max_descent_mps`` (``sar_core.motion``: the
    move costs the planners use); no acceleration limits, because the planner only needs the
    time a cell-to-cell move takes.

Crash
    Entering an occupied cell of the world (terrain or obstacle). Every cell the straight
    segment of a step passes through is checked, so a step cannot cut the corner of a
    solid cell. A crashed UAV stays where it entered the solid cell until ``reset``.

Sim clock
    Time advances in fixed steps of ``1 / pose_rate_hz`` sim seconds, one per tick; ticks
    are driven at ``pose_rate_hz * speed_factor`` per wall second, so sim time runs
    ``speed_factor`` times faster than wall time (as long as the machine keeps up).

Channel change
    Two run-time changes to the link the UAV measures (``ChannelChange``): a drop of the
    base-station transmit power, which lowers SNR and RSRP alike, and an interference zone,
    a vertical cylinder (all altitudes) inside which the SNR falls by ``interference_db``
    while the RSRP, the power received from the serving base station, is unchanged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

import numpy as np
import numpy.typing as npt
from sar_core.grid import Cell, Grid
from sar_core.link_failsafe import FAILSAFE_ACTIONS, LinkLossConfig
from sar_core.motion import segment_speed_mps
from sar_core.params import check_fields, spec
from sar_core.world import World

PREFIX = "sim."
NS_PER_S = 1_000_000_000


@dataclass(frozen=True)
class SimConfig(LinkLossConfig):
    """Parameters ``sim.<name>`` of the simulator node; the speed limits (max_speed_mps,
    max_climb_mps, max_descent_mps) are MotionConfig's, declared once there for the sim and the agents,
    and link_loss_timeout_s is LinkLossConfig's, declared once for the sim and the arbiter."""

    publish_clock: bool = spec(True, "Publish sim time on /clock (other nodes run with use_sim_time)")
    speed_factor: float = spec(
        10.0, "Sim seconds per wall second (faster than real time when > 1)",
        min_value=0.0, min_exclusive=True, max_value=1000.0,
    )
    pose_rate_hz: float = spec(
        10.0, "Rate of pose, odom, link and /clock, in sim time", "Hz",
        min_value=10.0, max_value=1000.0,
    )
    status_rate_hz: float = spec(
        2.0, "Rate of the periodic status message, in sim time (also sent on every event)", "Hz",
        min_value=0.0, min_exclusive=True, max_value=100.0,
    )
    seed: int = spec(0, "Seed of the link measurement noise and fading", min_value=0, max_value=2**32 - 1)
    bs_power_drop_db: float = spec(
        0.0, "Channel change: drop of the base-station transmit power (lowers SNR and RSRP)", "dB",
        min_value=0.0, max_value=200.0,
    )
    interference_xy_m: list[float] = spec(
        [500.0, 500.0], "Channel change: centre (x east, y north) of the interference zone", "m",
        min_value=0.0, length=2,
    )
    interference_radius_m: float = spec(
        0.0, "Channel change: radius of the interference zone, a vertical cylinder (0 = no zone)", "m",
        min_value=0.0, max_value=100000.0,
    )
    interference_db: float = spec(
        0.0, "Channel change: SNR drop inside the interference zone (RSRP unchanged)", "dB",
        min_value=0.0, max_value=200.0,
    )
    link_loss_action: str = spec(
        "rtl", "Link-loss failsafe action: rtl (back to take-off along the flown track), hold (hover "
        "in place) or none (count the event, keep flying)", choices=FAILSAFE_ACTIONS,
    )

    def __post_init__(self) -> None:
        check_fields(self, PREFIX)

    @property
    def step_ns(self) -> int:
        """Sim time of one tick, nanoseconds."""
        return round(NS_PER_S / self.pose_rate_hz)

    @property
    def wall_period_s(self) -> float:
        """Wall time between ticks, seconds."""
        return 1.0 / (self.pose_rate_hz * self.speed_factor)

    @property
    def status_every_ticks(self) -> int:
        """Ticks between periodic status messages (at least 1)."""
        return max(1, round(self.pose_rate_hz / self.status_rate_hz))

    @property
    def channel_change(self) -> ChannelChange:
        return ChannelChange(
            bs_power_drop_db=self.bs_power_drop_db,
            interference_xy_m=(float(self.interference_xy_m[0]), float(self.interference_xy_m[1])),
            interference_radius_m=self.interference_radius_m,
            interference_db=self.interference_db,
        )


@dataclass(frozen=True)
class ChannelChange:
    """A change of the radio channel relative to the radio model (all zero = no change)."""

    bs_power_drop_db: float = 0.0
    interference_xy_m: tuple[float, float] = (0.0, 0.0)
    interference_radius_m: float = 0.0
    interference_db: float = 0.0

    @property
    def active(self) -> bool:
        zone = self.interference_radius_m > 0.0 and self.interference_db > 0.0
        return self.bs_power_drop_db > 0.0 or zone


def in_interference_zone(position_m: npt.ArrayLike, change: ChannelChange) -> npt.NDArray[np.bool_]:
    """True where a position ([..., 3] or [..., 2], metres) lies inside the interference cylinder."""
    p = np.asarray(position_m, dtype=np.float64)
    dx = p[..., 0] - change.interference_xy_m[0]
    dy = p[..., 1] - change.interference_xy_m[1]
    return np.hypot(dx, dy) <= change.interference_radius_m


def apply_channel_change(
    snr_db: npt.ArrayLike, rsrp_dbm: npt.ArrayLike, position_m: npt.ArrayLike, change: ChannelChange
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """SNR (dB) and RSRP (dBm) at ``position_m`` ([..., 3], metres) under ``change``.

    Works on single values or whole maps (for example ``grid.centers_m()`` with the radio
    map's ``snr_db``), so that a benchmark can compute the changed channel the UAV sees.
    """
    snr = np.asarray(snr_db, dtype=np.float64) - change.bs_power_drop_db
    rsrp = np.asarray(rsrp_dbm, dtype=np.float64) - change.bs_power_drop_db
    if change.interference_radius_m > 0.0 and change.interference_db > 0.0:
        snr = snr - change.interference_db * in_interference_zone(position_m, change)
    return snr, rsrp


def step_toward(
    position_m: npt.NDArray[np.float64],
    setpoint_m: npt.NDArray[np.float64],
    max_speed_mps: float,
    dt_s: float,
) -> npt.NDArray[np.float64]:
    """Position after ``dt_s`` of straight flight toward ``setpoint_m`` at ``max_speed_mps`` (stops on it)."""
    delta = setpoint_m - position_m
    distance_m = float(np.linalg.norm(delta))
    reach_m = max_speed_mps * dt_s
    if distance_m <= reach_m:
        return setpoint_m.copy()
    return position_m + delta * (reach_m / distance_m)


def cells_on_segment(
    grid: Grid, start_m: npt.ArrayLike, end_m: npt.ArrayLike
) -> list[tuple[Cell, float, float]]:
    """The cells the segment start -> end passes through, in order, with their [t_in, t_out] in [0, 1].

    Exact: the segment is cut at every cell boundary plane it crosses, and each piece lies in
    one cell (found from the piece's midpoint). Both ends must lie inside the region.
    """
    p0 = np.asarray(start_m, dtype=np.float64)
    p1 = np.asarray(end_m, dtype=np.float64)
    delta = p1 - p0
    c = grid.cell_size_m
    cuts = [0.0, 1.0]
    for d in range(3):
        if delta[d] == 0.0:
            continue
        lo, hi = sorted((p0[d], p1[d]))
        planes = np.arange(math.floor(lo / c) + 1, math.ceil(hi / c)) * c
        cuts.extend(((planes - p0[d]) / delta[d]).tolist())
    ts = np.unique(np.clip(cuts, 0.0, 1.0))
    pieces: list[tuple[Cell, float, float]] = []
    if ts.size == 1:
        return [(grid.cell_of(p0), 0.0, 1.0)]
    for t_in, t_out in zip(ts[:-1], ts[1:], strict=True):
        cell = grid.cell_of(p0 + delta * (0.5 * (t_in + t_out)))
        if pieces and pieces[-1][0] == cell:
            pieces[-1] = (cell, pieces[-1][1], float(t_out))
        else:
            pieces.append((cell, float(t_in), float(t_out)))
    return pieces


class UavState(Enum):
    """What the simulated UAV is doing."""

    IDLE = "idle"          # on its setpoint (or none given yet)
    FLYING = "flying"      # moving toward its setpoint
    CRASHED = "crashed"    # entered a solid cell; stays there until reset


@dataclass(frozen=True)
class StepResult:
    """Outcome of one tick."""

    state: UavState
    crashed_now: bool
    """True only on the tick the crash happened."""


class UavSim:
    """The UAV in a world: fly toward a setpoint, detect crashes, reset to take-off.

    The sim clock lives here too, so that kinematics and stamps share one time base.
    """

    def __init__(self, world: World, config: SimConfig) -> None:
        self.world = world
        self.config = config
        self.takeoff_m = world.grid.cell_center_m(world.takeoff_cell)
        self.ticks = 0
        self.now_ns = 0
        """Sim time, nanoseconds since the simulator started (steps add up, so that a change of
        ``pose_rate_hz`` at run time never makes time jump)."""
        self.reset()

    def reset(self) -> None:
        """Back to the take-off cell centre, at rest, not crashed. The sim clock keeps running."""
        self.position_m = self.takeoff_m.copy()
        self.velocity_mps = np.zeros(3)
        self.setpoint_m: npt.NDArray[np.float64] | None = None
        self.state = UavState.IDLE
        self.crash_cell: Cell | None = None
        self.distance_flown_m = 0.0

    @property
    def cell(self) -> Cell:
        return self.world.grid.cell_of(self.position_m)

    def set_setpoint(self, setpoint_m: npt.ArrayLike) -> None:
        """Fly toward ``setpoint_m`` (ENU, metres, inside the region; the caller validates it)."""
        self.setpoint_m = np.asarray(setpoint_m, dtype=np.float64).copy()

    def step(self) -> StepResult:
        """Advance the sim clock by one tick and the UAV by the flight of that tick."""
        self.ticks += 1
        self.now_ns += self.config.step_ns
        dt_s = self.config.step_ns / NS_PER_S
        if self.state is UavState.CRASHED or self.setpoint_m is None:
            self.velocity_mps = np.zeros(3)
            return StepResult(self.state, False)
        start = self.position_m
        speed_mps = segment_speed_mps(self.setpoint_m - start, self.config.motion)
        end = step_toward(start, self.setpoint_m, speed_mps, dt_s)
        for cell, t_in, t_out in cells_on_segment(self.world.grid, start, end):
            if self.world.solid[cell]:
                # Stop inside the solid cell, so that the pose shows the crash cell too.
                self.position_m = start + (end - start) * (0.5 * (t_in + t_out))
                self.distance_flown_m += float(np.linalg.norm(self.position_m - start))
                self.velocity_mps = np.zeros(3)
                self.state = UavState.CRASHED
                self.crash_cell = cell
                return StepResult(self.state, True)
        self.velocity_mps = (end - start) / dt_s
        self.distance_flown_m += float(np.linalg.norm(end - start))
        self.position_m = end
        self.state = UavState.IDLE if np.array_equal(end, self.setpoint_m) else UavState.FLYING
        return StepResult(self.state, False)
