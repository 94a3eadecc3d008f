"""The arbiter's record of one flight: steps, link samples, outage count and the outcome.

Pure Python (no rclpy): the arbiter node feeds it what it sees, and publishes what it says.

* A flight starts when a goal is accepted (``start``) and ends with one ``Outcome``.
* A *step* is one decision: the cell the UAV was in, the action flown from it, where the
  action came from, and the SNR measured at the pose the decision answered (filled in by
  ``record_link`` when the ``link`` sample with that stamp arrives, NaN until then).
* The final cell (goal or crash site) is recorded as a last step with no action.
* An *outage step* is a step whose measured link quantity is below its threshold: the SNR below
  ``radio.snr_threshold_db``, or in a network the SINR below ``radio.sinr_threshold_db``
  (``sar_core.link_quality``; the field is still called ``snr_db``).
* Arrival = the UAV is in the goal cell; crash = the UAV is in an occupied cell (a pose
  outside the region is a bad message, refused before it gets here); timed out =
  ``mission.max_steps`` decisions without arriving; stuck = the arbiter found no allowed move;
  failsafe = interrupted: the vehicle left the mission by itself (its link-loss failsafe,
  ``interrupt``).
"""

from __future__ import annotations

import enum
import math
from collections import OrderedDict, deque
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
from sar_core.errors import ConfigError
from sar_core.grid import Cell
from sar_core.params import check_fields, spec
from sar_core.world import World

PREFIX = "mission."
NS_PER_S = 1_000_000_000


@dataclass(frozen=True)
class MissionConfig:
    """Limits of one flight, as the arbiter enforces them (prefix ``mission.``)."""

    max_steps: int = spec(
        1000, "Step cap of one flight: after this many moves without arriving the flight is timed out",
        "steps", min_value=1, max_value=1_000_000,
    )
    reach_tolerance_m: float = spec(
        0.5, "Distance from the current setpoint within which the UAV counts as there, so that the next "
        "move is decided", "m", min_value=0.0, min_exclusive=True, max_value=1000.0,
    )
    revisit_window_steps: int = spec(
        8, "Safe mode: a move into one of the cells of the last N steps counts as a revisit", "steps",
        min_value=0, max_value=100_000,
    )
    pairing_window: int = spec(
        64, "Most recent pose stamps whose proposals and link samples are kept for pairing", "poses",
        min_value=1, max_value=100_000,
    )

    def __post_init__(self) -> None:
        check_fields(self, PREFIX)
        for name in ("max_steps", "revisit_window_steps", "pairing_window"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
                raise ConfigError(PREFIX + name, value, "a whole number")


class Outcome(enum.Enum):
    """State of the arbiter's flight; the last five end it."""

    IDLE = "idle"            # no goal yet
    FLYING = "flying"        # a goal is accepted; steps are being decided
    ARRIVED = "arrived"
    CRASHED = "crashed"
    TIMED_OUT = "timed_out"
    STUCK = "stuck"
    FAILSAFE = "failsafe"  # interrupted: the vehicle's link-loss failsafe took over (RTL, hold)

    @property
    def final(self) -> bool:
        return self not in (Outcome.IDLE, Outcome.FLYING)


@dataclass
class Step:
    """One decision of a flight (or its final cell, with ``action`` None)."""

    stamp_ns: int
    cell: Cell
    action: int | None
    source: str
    snr_db: float = math.nan


@dataclass
class MissionTracker:
    """Steps and outcome of the current flight over ``world``."""

    world: World
    config: MissionConfig
    snr_threshold_db: float
    outcome: Outcome = Outcome.IDLE
    goal_cell: Cell | None = None
    steps: list[Step] = field(default_factory=list)
    end_reason: str = ""
    _recent: deque[Cell] = field(init=False, repr=False)
    _links: OrderedDict[int, float] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self._recent = deque(maxlen=max(1, self.config.revisit_window_steps))
        # Link samples by stamp: a sample may arrive before or after the step it belongs to.
        self._links = OrderedDict()

    # --- events ------------------------------------------------------------------------

    def start(self, goal_cell: Cell) -> None:
        """Begin a new flight to ``goal_cell`` (a validated free cell); forgets the last one."""
        self.goal_cell = tuple(int(c) for c in goal_cell)  # type: ignore[assignment]
        self.steps = []
        self._recent.clear()
        self.outcome = Outcome.FLYING
        self.end_reason = ""

    def observe(self, cell: Cell, stamp_ns: int) -> Outcome:
        """The UAV is in ``cell`` (inside the region) at ``stamp_ns``: check crash and arrival."""
        if self.outcome is not Outcome.FLYING:
            return self.outcome
        if not self.world.is_free(cell):
            self._finish(Outcome.CRASHED, cell, stamp_ns, "entered an occupied cell")
        elif cell == self.goal_cell:
            self._finish(Outcome.ARRIVED, cell, stamp_ns, "reached the goal cell")
        return self.outcome

    def record_decision(self, stamp_ns: int, cell: Cell, action: int, source: str) -> Outcome:
        """A move was decided at ``cell`` for the pose stamped ``stamp_ns``."""
        if self.outcome is not Outcome.FLYING:
            raise ConfigError("outcome", self.outcome.value, "flying (a decision needs an ongoing flight)")
        snr_db = self._links.get(stamp_ns, math.nan)
        self.steps.append(Step(stamp_ns, tuple(cell), int(action), source, snr_db))  # type: ignore[arg-type]
        self._recent.append(tuple(cell))  # type: ignore[arg-type]
        if self.moves >= self.config.max_steps:
            self.outcome = Outcome.TIMED_OUT
            self.end_reason = f"no arrival after {self.config.max_steps} steps (mission.max_steps)"
        return self.outcome

    def record_link(self, stamp_ns: int, snr_db: float) -> bool:
        """A link sample measured at the pose ``stamp_ns``.

        It is attached to the step that answered that pose, now if the step exists, else when
        it is recorded (within ``mission.pairing_window`` poses). True if attached now.
        """
        self._links[stamp_ns] = float(snr_db)
        while len(self._links) > self.config.pairing_window:
            self._links.popitem(last=False)
        for step in reversed(self.steps):
            if step.stamp_ns == stamp_ns:
                step.snr_db = float(snr_db)
                return True
            if step.stamp_ns < stamp_ns:
                break
        return False

    def forget_link_samples(self) -> None:
        """Drop the link samples not yet attached: their stamps belong to a clock that restarted."""
        self._links.clear()

    def stop(self, reason: str) -> None:
        """End the flight because no move is allowed (every neighbour blocked)."""
        if self.outcome is Outcome.FLYING:
            self.outcome = Outcome.STUCK
            self.end_reason = reason

    def interrupt(self, reason: str) -> bool:
        """End the flight because the vehicle left it (a failsafe); True if a flight was under way.

        No final step is recorded: the vehicle flies on by itself, and its steps are not decisions.
        """
        if self.outcome is not Outcome.FLYING:
            return False
        self.outcome = Outcome.FAILSAFE
        self.end_reason = reason
        return True

    def _finish(self, outcome: Outcome, cell: Cell, stamp_ns: int, reason: str) -> None:
        snr_db = self._links.get(stamp_ns, math.nan)
        self.steps.append(Step(stamp_ns, tuple(cell), None, "final", snr_db))  # type: ignore[arg-type]
        self.outcome = outcome
        self.end_reason = reason

    # --- what the flight looks like -----------------------------------------------------

    @property
    def moves(self) -> int:
        """Decided moves so far (the final cell is not a move)."""
        return sum(1 for s in self.steps if s.action is not None)

    @property
    def outage_steps(self) -> int:
        """Steps whose measured SNR is below the threshold (steps without a sample not counted)."""
        return sum(1 for s in self.steps if s.snr_db < self.snr_threshold_db)

    @property
    def measured_steps(self) -> int:
        return sum(1 for s in self.steps if not math.isnan(s.snr_db))

    @property
    def flown_cells(self) -> list[Cell]:
        return [s.cell for s in self.steps]

    @property
    def flight_time_s(self) -> float:
        """Time from the first decision to the last recorded step, by the stamps (sim time)."""
        if len(self.steps) < 2:
            return 0.0
        return (self.steps[-1].stamp_ns - self.steps[0].stamp_ns) / NS_PER_S

    def revisits(self, next_cells: npt.NDArray[np.int64]) -> npt.NDArray[np.bool_]:
        """bool [A]: True where the next cell of an action is one of the recent steps' cells."""
        recent = set(self._recent) if self.config.revisit_window_steps > 0 else set()
        return np.array([tuple(int(v) for v in c) in recent for c in next_cells], dtype=bool)

    def summary(self) -> dict[str, object]:
        """The status values of the flight (JSON-able)."""
        return {
            "state": self.outcome.value,
            "goal": list(self.goal_cell) if self.goal_cell is not None else [],
            "steps": self.moves,
            "outage_steps": self.outage_steps,
            "measured_steps": self.measured_steps,
            "flight_time_s": round(self.flight_time_s, 3),
            "arrived": self.outcome is Outcome.ARRIVED,
            "crashed": self.outcome is Outcome.CRASHED,
            "end_reason": self.end_reason,
        }
