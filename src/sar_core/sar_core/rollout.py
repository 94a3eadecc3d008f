"""Greedy flights of a learned policy on the grid, with a step cap and loop detection.

Episode End
    * ARRIVED: the UAV entered the goal cell (or started in it);
    * CRASHED: it entered an occupied cell;
    * LOOPING: it came back to a state it had already been in (including staying in
      place after an off-grid move); for a policy that is a deterministic function of the
      state this means it would circle forever, so the flight is stopped at once;
    * TIMED_OUT: ``max_steps`` moves without any of the above.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import Enum

import numpy as np
import numpy.typing as npt

from sar_core.errors import ConfigError
from sar_core.grid import Cell, Grid, GridConfig
from sar_core.motion import MotionConfig, path_time_s


class FlightOutcome(Enum):
    """How a greedy flight ended."""

    ARRIVED = "arrived"
    CRASHED = "crashed"
    TIMED_OUT = "timed_out"
    LOOPING = "looping"


@dataclass
class FlightRecord:
    """One flight: the cells in the order visited (start first) and what happened.

    ``snr_db[i]`` is the SNR of ``cells[i]`` (empty when no SNR map was given);
    ``steps`` = ``len(cells) - 1`` moves; ``path_length_m`` sums the centre-to-centre
    distances of the moves; ``flight_time_s`` their durations under the rollout's speed
    limits (``sar_core.motion``; NaN when none were given).
    """

    cells: list[Cell]
    outcome: FlightOutcome
    steps: int
    path_length_m: float
    snr_db: list[float] = field(default_factory=list)
    flight_time_s: float = math.nan

    @property
    def arrived(self) -> bool:
        return self.outcome is FlightOutcome.ARRIVED


def _state(name: str, value: int, n_states: int) -> int:
    if isinstance(value, bool) or int(value) != value or not 0 <= int(value) < n_states:
        raise ConfigError(name, value, f"a flat state index in [0, {n_states})")
    return int(value)


def greedy_rollout(
    choose_action: Callable[[int], int],
    next_state: npt.NDArray[np.int32],
    occupied_flat: npt.NDArray[np.bool_],
    start: int,
    goal: int,
    max_steps: int,
    snr_db_flat: npt.NDArray[np.floating] | None = None,
    grid: Grid | None = None,
    motion: MotionConfig | None = None,
) -> FlightRecord:
    """Fly ``choose_action`` from flat state ``start`` towards ``goal`` for at most ``max_steps`` moves.

    ``next_state`` [S, A] is the transition table, ``occupied_flat`` [S] the solid cells,
    ``snr_db_flat`` [S] an optional SNR map (dB). ``grid`` converts states to cells and
    metres (default: the default 100 x 100 x 10 grid of 10 m cells); its cell count must
    be S. ``motion`` gives the record's ``flight_time_s``. Raises ConfigError on inconsistent
    input or an action outside [0, A).
    """
    grid = Grid(GridConfig()) if grid is None else grid
    n_states, n_actions = next_state.shape
    if grid.n_cells != n_states or occupied_flat.shape != (n_states,):
        raise ConfigError("grid", grid.shape, f"a grid of {n_states} cells, as next_state and occupied_flat")
    if snr_db_flat is not None and snr_db_flat.shape != (n_states,):
        raise ConfigError("snr_db_flat", snr_db_flat.shape, f"shape ({n_states},)")
    if isinstance(max_steps, bool) or int(max_steps) != max_steps or max_steps < 0:
        raise ConfigError("max_steps", max_steps, "an integer >= 0")
    s = _state("start", start, n_states)
    g = _state("goal", goal, n_states)
    if occupied_flat[s]:
        raise ConfigError("start", grid.cell_of_index(s), "a free (not occupied) cell")
    states = [s]
    visited = {s}
    outcome = FlightOutcome.ARRIVED if s == g else FlightOutcome.TIMED_OUT
    while outcome is FlightOutcome.TIMED_OUT and len(states) <= max_steps:
        a = choose_action(s)
        if isinstance(a, bool) or not 0 <= int(a) < n_actions:
            raise ConfigError("action", a, f"an action index in [0, {n_actions})")
        s = int(next_state[s, int(a)])
        states.append(s)
        if occupied_flat[s]:
            outcome = FlightOutcome.CRASHED
        elif s == g:
            outcome = FlightOutcome.ARRIVED
        elif s in visited:
            outcome = FlightOutcome.LOOPING
        visited.add(s)
    cells = [grid.cell_of_index(i) for i in states]
    steps_m = np.diff(np.asarray(cells, dtype=float), axis=0) * grid.cell_size_m
    length_m = float(np.linalg.norm(steps_m, axis=1).sum()) if len(cells) > 1 else 0.0
    snr = [float(snr_db_flat[i]) for i in states] if snr_db_flat is not None else []
    time_s = math.nan if motion is None else path_time_s(cells, grid.cell_size_m, motion)
    return FlightRecord(
        cells=cells, outcome=outcome, steps=len(states) - 1, path_length_m=length_m, snr_db=snr,
        flight_time_s=time_s,
    )
