"""Which of the arbiter's inputs have gone silent, on the steady (wall) clock.

Pure (no rclpy). The arbiter node tells ``InputWatch`` when a valid new pose or a proposal
arrives and when a flight starts or ends, with the steady-clock time in seconds, and asks it
what the arbiter may do (``DecisionMode``):

* the **vehicle** (``uav_sim`` or ``mavlink_bridge``) is silent when no valid new pose has
  arrived for more than ``arbiter.vehicle_timeout_s`` (or none since the watch started):
  the arbiter holds, because a decision needs a fresh pose;
* an **agent** is silent, during a flight, when a pose has waited more than
  ``arbiter.proposal_timeout_s`` for that agent's next proposal. An agent proposes only
  when a pose arrives, but not at every pose: once per cell entered, per new table, and at
  least once per ``proposal.repeat_period_s`` (``sar_ros.proposal_gate``), which keep well
  below the timeout, so a live agent answers some pose within it. It is measured from the
  poses, not between proposals, so the same timeout holds at any pose rate. A silent
  strategic agent makes the arbiter hold (it never moves without a path to the goal); a
  silent coverage agent makes it decide on the strategic proposal alone
  (``Source.FALLBACK``).

An agent that is training (a new goal's table, a re-plan) is silent too: either way it has
no proposal to wait for. An agent whose own ``status`` says it is training
(``announce(agent, False)``; the node feeds the coverage agent's state ``training``) is silent
at once during a flight, without the timeout: at a new goal the coverage agent trains its goal
table for seconds to minutes, and waiting ``proposal_timeout_s`` for it delayed every flight's
first setpoint by that much. It is waited for again from its next proposal or its status
saying it answers.

A proposal can overtake the pose it answers (poses are best effort, proposals reliable), so
each agent's newest answered stamp is kept: a pose that is already answered starts no wait.
A wait restarts at the first pose after a proposal, and a silence is measured up to the
newest pose: while no pose arrives an agent has nothing to answer, so a stalled vehicle is
never taken for silent agents, and a pose after a gap longer than the timeout starts the
waits again. A silence is thus noticed up to one pose period late.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

from sar_core.errors import ConfigError

STRATEGIC = "strategic"
COVERAGE = "coverage"
AGENTS = (STRATEGIC, COVERAGE)


class DecisionMode(enum.Enum):
    """What the arbiter decides with, given which inputs are heard."""

    COMBINED = "combined"              # both agents' proposals (the normal case)
    STRATEGIC_ONLY = "strategic-only"  # the coverage agent is silent: Source.FALLBACK decisions
    HOLDING = "holding"                # no decision: the strategic agent or the vehicle is silent


@dataclass(frozen=True)
class InputsState:
    """The inputs' state at one moment."""

    mode: DecisionMode
    reason: str                        # "" when combined; else which input is silent, for how long
    vehicle_silent: bool
    silent_agents: tuple[str, ...]     # agents silent during the flight, in ``AGENTS`` order


class InputWatch:
    """Arrival times of the arbiter's inputs and the deadlines they are held to (seconds)."""

    def __init__(self, proposal_timeout_s: float, vehicle_timeout_s: float, now_s: float) -> None:
        self.configure(proposal_timeout_s, vehicle_timeout_s)
        self._started_s = now_s
        self._last_pose_s: float | None = None
        self._flying = False
        self._waiting_since: dict[str, float | None] = dict.fromkeys(AGENTS)
        self._answered_ns: dict[str, int] = dict.fromkeys(AGENTS, -1)
        self._training: dict[str, bool] = dict.fromkeys(AGENTS, False)

    def configure(self, proposal_timeout_s: float, vehicle_timeout_s: float) -> None:
        """New deadlines (both > 0), applied from the next ``state`` on."""
        deadlines = {"proposal_timeout_s": proposal_timeout_s, "vehicle_timeout_s": vehicle_timeout_s}
        for name, value in deadlines.items():
            if not value > 0.0:
                raise ConfigError(f"arbiter.{name}", value, "a finite number > 0")
        self.proposal_timeout_s = float(proposal_timeout_s)
        self.vehicle_timeout_s = float(vehicle_timeout_s)

    # --- events --------------------------------------------------------------------------

    def start_clock(self, now_s: float) -> None:
        """The node can hear its inputs from ``now_s`` on: the vehicle's silence counts from there
        until its first pose (not from the start of a constructor that took seconds)."""
        self._started_s = now_s

    def start_flight(self) -> None:
        """A goal was accepted: from now on each pose waits for both agents' proposals."""
        self._flying = True
        self._waiting_since = dict.fromkeys(AGENTS)

    def end_flight(self) -> None:
        """The flight ended: nothing is expected from the agents any more."""
        self._flying = False
        self._waiting_since = dict.fromkeys(AGENTS)

    def pose(self, stamp_ns: int, now_s: float) -> None:
        """A valid pose, newer than the last one, arrived at ``now_s``."""
        stalled = self._last_pose_s is not None and now_s - self._last_pose_s > self.proposal_timeout_s
        self._last_pose_s = now_s
        if not self._flying:
            return
        for agent in AGENTS:
            if stalled and self._waiting_since[agent] is not None:
                # No pose came for longer than the timeout: the agents had nothing to answer.
                self._waiting_since[agent] = now_s
            elif self._waiting_since[agent] is None and stamp_ns > self._answered_ns[agent]:
                self._waiting_since[agent] = now_s

    def proposal(self, agent: str, stamp_ns: int) -> None:
        """``agent`` answered the pose stamped ``stamp_ns``."""
        self._answered_ns[agent] = max(self._answered_ns[agent], stamp_ns)
        self._waiting_since[agent] = None
        self._training[agent] = False

    def announce(self, agent: str, answering: bool) -> None:
        """``agent``'s status says whether it answers poses (False: training); kept across flights."""
        if agent not in self._training:
            raise ConfigError("agent", agent, "one of " + ", ".join(AGENTS))
        self._training[agent] = not answering

    def restart_stamps(self) -> None:
        """The pose stamps start again from an earlier time (the simulator restarted)."""
        self._answered_ns = dict.fromkeys(AGENTS, -1)

    # --- queries -------------------------------------------------------------------------

    def vehicle_silence_s(self, now_s: float) -> float:
        """Seconds since the last valid pose (since the start if none came yet)."""
        return now_s - (self._started_s if self._last_pose_s is None else self._last_pose_s)

    def agent_silence_s(self, agent: str, now_s: float) -> float:
        """Seconds the oldest unanswered pose has waited for ``agent``, up to the newest pose (0: none waits).

        Measured to the newest pose, not to ``now_s``: the agents answer poses, so while none
        arrives (the vehicle is silent, which has its own deadline) they cannot be late.
        """
        since = self._waiting_since[agent]
        if since is None or self._last_pose_s is None:
            return 0.0
        return max(0.0, min(now_s, self._last_pose_s) - since)

    def vehicle_silent(self, now_s: float) -> bool:
        return self.vehicle_silence_s(now_s) > self.vehicle_timeout_s

    def agent_silent(self, agent: str, now_s: float) -> bool:
        return self._flying and (
            self._training[agent] or self.agent_silence_s(agent, now_s) > self.proposal_timeout_s
        )

    def state(self, now_s: float) -> InputsState:
        """The decision mode at ``now_s`` and why."""
        silent = tuple(a for a in AGENTS if self.agent_silent(a, now_s))
        reasons = [
            f"{a} agent training (its status)" if self._training[a]
            else f"{a} agent silent for {self.agent_silence_s(a, now_s):.1f} s"
            for a in silent
        ]
        vehicle_silent = self.vehicle_silent(now_s)
        if vehicle_silent:
            heard = "no pose yet" if self._last_pose_s is None else "no fresh pose"
            reasons.insert(0, f"vehicle silent for {self.vehicle_silence_s(now_s):.1f} s ({heard})")
        if vehicle_silent or STRATEGIC in silent:
            mode = DecisionMode.HOLDING
        elif COVERAGE in silent:
            mode = DecisionMode.STRATEGIC_ONLY
        else:
            return InputsState(DecisionMode.COMBINED, "", False, ())
        return InputsState(mode, f"{mode.value}: " + "; ".join(reasons), vehicle_silent, silent)
