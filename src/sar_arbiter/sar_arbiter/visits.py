"""Which agent proposals answer the state the UAV is in now: the arbiter's book of proposals.

Pure (no rclpy). Each agent proposes once per cell the UAV enters, when its table changes,
and again after a repeat period (``sar_ros.proposal_gate``); a proposal carries the state it
answers, the cell and the goal, and the stamp of the pose it was made for. The book keeps
each agent's newest proposal, and that proposal answers the current **visit** of a cell when

* its cell is the cell of the newest pose and its goal is the flight's goal, and
* its stamp is newer than the last pose seen in another cell: a proposal from an earlier
  visit of the same cell, before the UAV left it and came back, does not count.

Poses are best effort and proposals reliable, so a proposal may overtake the pose it answers:
it is kept, and answers the visit once that pose (or a later one in the same cell) arrives.
The decision at the setpoint then needs no round trip through the agents.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Generic, TypeVar

from sar_core.grid import Cell

P = TypeVar("P")


class ProposalBook(Generic[P]):
    """The newest proposal of each agent, and the visit of the cell the UAV is in."""

    def __init__(self, agents: Iterable[str]) -> None:
        self.agents = tuple(agents)
        self._newest: dict[str, tuple[int, Cell, Cell, P]] = {}
        self._cell: Cell | None = None
        self._goal: Cell | None = None
        self._last_pose_ns = -1
        self._visit_after_ns = -1      # the last pose seen in another cell

    @property
    def cell(self) -> Cell | None:
        """The cell of the newest pose (None before the first)."""
        return self._cell

    def pose(self, stamp_ns: int, cell: Cell) -> None:
        """A valid pose, newer than the last one, in ``cell``."""
        if cell != self._cell:
            self._visit_after_ns = self._last_pose_ns
            self._cell = cell
        self._last_pose_ns = stamp_ns

    def add(self, agent: str, stamp_ns: int, cell: Cell, goal: Cell, proposal: P) -> bool:
        """``agent``'s proposal for the pose stamped ``stamp_ns`` in ``cell``, flying to ``goal``.

        An older one than the held one is dropped. True if it answers the current visit now.
        """
        if agent not in self.agents:
            raise ValueError(f"agent: got {agent!r}; accepted: one of {', '.join(self.agents)}")
        held = self._newest.get(agent)
        if held is None or stamp_ns >= held[0]:
            self._newest[agent] = (stamp_ns, cell, goal, proposal)
        return self.answer(agent) is not None

    def answer(self, agent: str) -> P | None:
        """``agent``'s proposal for the current visit and goal, or None if it has not answered them."""
        held = self._newest.get(agent)
        if held is None or self._cell is None or self._goal is None:
            return None
        stamp_ns, cell, goal, proposal = held
        if cell == self._cell and goal == self._goal and stamp_ns > self._visit_after_ns:
            return proposal
        return None

    def start_flight(self, goal: Cell) -> None:
        """A flight to ``goal``: only proposals made for it count from now on."""
        self._goal = goal

    def restart_stamps(self) -> None:
        """The pose stamps start again from an earlier time (the clock source restarted)."""
        self._newest.clear()
        self._cell = None
        self._last_pose_ns = self._visit_after_ns = -1
