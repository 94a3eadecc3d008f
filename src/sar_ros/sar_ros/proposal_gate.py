"""When an agent publishes a proposal: once per cell the UAV enters, when its table changes, and again
after a repeat period while the UAV stays in the cell.

Pure (no rclpy). A proposal answers a *state*: the cell the UAV is in and the goal, under the
agent's current table. Poses arrive at 10 Hz of sim time (100 Hz wall at the default speed
factor) and the UAV spends several of them in each 10 m cell; answering every one would send
the same row over and over. The gate lets a pose through when

* its cell differs from the cell of the previous pose the agent saw (a new visit, also a
  return to a cell left before), or
* the agent's table changed since its last proposal (a new goal's table, a re-plan, an online
  refresh of the coverage policy), so that the arbiter holds the agent's newest row, or
* ``proposal.repeat_period_s`` of wall time passed since the last proposal. This is the
  agent's heartbeat: the arbiter counts an agent silent when a pose waited
  ``arbiter.proposal_timeout_s`` for its next proposal (``sar_arbiter.liveness``), so a live
  agent must answer some pose within that time also while the UAV stays in one cell. It also
  repairs a proposal lost because a (re)started arbiter had not matched the agent's
  publisher yet (the topic is volatile): a hovering UAV would otherwise never be answered.

The arbiter keeps each agent's newest proposal and decides as soon as the UAV is at its
setpoint, with no round trip through the agents (``sar_arbiter.visits``).
"""

from __future__ import annotations

from collections.abc import Hashable
from dataclasses import dataclass

from sar_core.grid import Cell
from sar_core.params import check_fields, spec

PREFIX = "proposal."


@dataclass(frozen=True)
class ProposalConfig:
    """When an agent proposes (ROS parameters ``proposal.*`` of both agents)."""

    repeat_period_s: float = spec(
        0.1, "Wall time after which the proposal for the cell the UAV is still in is sent again: the "
        "agent's heartbeat (keep it well below arbiter.proposal_timeout_s)", "s",
        min_value=0.0, min_exclusive=True, max_value=60.0,
    )

    def __post_init__(self) -> None:
        check_fields(self, PREFIX)


class ProposalGate:
    """Says which poses an agent answers (see the module docstring)."""

    def __init__(self, config: ProposalConfig | None = None) -> None:
        self.config = config or ProposalConfig()
        self._last_cell: Cell | None = None
        self._proposed: tuple[Cell, Hashable] | None = None
        self._proposed_s = 0.0

    def should_propose(self, cell: Cell, table_version: Hashable, now_s: float) -> bool:
        """True if the pose in ``cell``, at steady-clock time ``now_s`` (s), gets a proposal.

        ``table_version`` names the table the agent would answer from; any change of it is a
        new table. Call it for each valid, new pose the agent can answer; a True answer is
        taken to be published.
        """
        entered = cell != self._last_cell
        self._last_cell = cell
        due = now_s - self._proposed_s >= self.config.repeat_period_s
        if entered or due or self._proposed != (cell, table_version):
            self._proposed = (cell, table_version)
            self._proposed_s = now_s
            return True
        return False

    def reset(self) -> None:
        """Forget what was proposed (a goal message, a restarted clock source): the next pose is answered."""
        self._last_cell = None
        self._proposed = None
