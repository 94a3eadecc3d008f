"""The UAV's moves on the cell grid: six axis moves by default, 26 neighbours optionally.

Action Space
    ``Discrete(6)``: one cell along +x (east), -x, +y (north), -y, +z (up), -z, in that
    order (``Action`` values 0..5). With ``connectivity=26`` the six axis moves keep
    indices 0..5 and the 20 diagonal moves follow as indices 6..25, in lexicographic
    order of their (dx, dy, dz) offsets, so a 6-action policy reads the same in both sets.
"""

from __future__ import annotations

import itertools
from enum import IntEnum

import numpy as np
import numpy.typing as npt

from sar_core.errors import ConfigError


class Action(IntEnum):
    """The six axis moves; the value is the column of the action in a Q-table."""

    PLUS_X = 0
    MINUS_X = 1
    PLUS_Y = 2
    MINUS_Y = 3
    PLUS_Z = 4
    MINUS_Z = 5


ACTION_NAMES: tuple[str, ...] = ("+x", "-x", "+y", "-y", "+z", "-z")
CONNECTIVITIES: tuple[int, ...] = (6, 26)

_AXIS_DELTAS = np.array(
    [[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], dtype=np.int64
)
_DIAGONAL_DELTAS = np.array(
    [d for d in itertools.product((-1, 0, 1), repeat=3) if sum(map(abs, d)) >= 2], dtype=np.int64
)


def check_connectivity(connectivity: int, field: str = "connectivity") -> int:
    """Return ``connectivity`` if it is 6 or 26, else raise ConfigError naming ``field``."""
    if isinstance(connectivity, bool) or connectivity not in CONNECTIVITIES:
        raise ConfigError(field, connectivity, "6 (axis moves) or 26 (axis and diagonal moves)")
    return int(connectivity)


def action_deltas(connectivity: int = 6) -> npt.NDArray[np.int64]:
    """Cell offsets (dx, dy, dz) of every action, shape [A, 3], A = 6 or 26.

    Row ``a`` is the move of action ``a``; rows 0..5 are always the ``Action`` moves.
    """
    check_connectivity(connectivity)
    if connectivity == 6:
        return _AXIS_DELTAS.copy()
    return np.concatenate([_AXIS_DELTAS, _DIAGONAL_DELTAS])


def action_names(connectivity: int = 6) -> tuple[str, ...]:
    """Human-readable name of every action, e.g. "+x" or "+x-y+z" for a diagonal move."""
    names = list(ACTION_NAMES)
    for delta in action_deltas(connectivity)[len(ACTION_NAMES):]:
        parts = (f"{'+' if d > 0 else '-'}{axis}" for d, axis in zip(delta, "xyz", strict=True) if d != 0)
        names.append("".join(parts))
    return tuple(names)


def step_lengths_m(cell_size_m: float, connectivity: int = 6) -> npt.NDArray[np.float64]:
    """Length of every action's move in metres (cell size times 1, sqrt 2 or sqrt 3)."""
    return cell_size_m * np.linalg.norm(action_deltas(connectivity), axis=1)
