"""Notice when a node's ROS time goes backwards: the simulator that publishes ``/clock`` restarted.

A restarted ``uav_sim`` starts its sim time from 0 again, so the pose stamps that follow are
older than the last ones a node has seen. The nodes refuse older-stamped poses as stale, which
would refuse every pose of the new run; ``on_clock_restart`` lets them start the stamp order
again. Only a node with ``use_sim_time`` sees such a jump; wall time never goes backwards.
"""

from __future__ import annotations

from collections.abc import Callable

from rclpy.clock import JumpHandle, JumpThreshold, TimeJump
from rclpy.duration import Duration
from rclpy.node import Node

ANY_BACKWARD_JUMP = Duration(nanoseconds=-1)
# A duplicated or reordered pose is at most a tick or two older than the newest one; this many
# consecutive poses more than this far behind, each newer than the one before, are a pose
# stream that started again.
RESTART_MARGIN_NS = 1_000_000_000
RESTART_RUN_POSES = 5


def on_clock_restart(node: Node, callback: Callable[[float], None]) -> JumpHandle:
    """Call ``callback(back_s)`` after every backward jump of ``node``'s ROS time (``back_s`` > 0).

    Keep the returned handle for the node's life: the callback is removed when it is dropped.
    The callback runs in the executor thread that takes ``/clock``, so it must not block.
    """
    threshold = JumpThreshold(min_forward=None, min_backward=ANY_BACKWARD_JUMP, on_clock_change=False)

    def after_jump(jump: TimeJump) -> None:
        callback(-jump.delta.nanoseconds / 1e9)

    return node.get_clock().create_jump_callback(threshold, post_callback=after_jump)


class StaleRun:
    """Consecutive poses far behind the newest one taken, each newer than the one before.

    Pure bookkeeping, the second line of restart detection after ``on_clock_restart``: a pose
    source whose stamps start again while the node's ROS time does not jump back (a node on
    wall time beside a restarted simulator, or the new /clock reaching the node after its
    poses) would otherwise have every pose refused as stale until the new run's stamps pass
    the old run's. A duplicated or reordered pose is at most a tick or two old;
    ``RESTART_RUN_POSES`` increasing poses more than ``RESTART_MARGIN_NS`` behind are a stream
    that started again. Call ``clear`` whenever a pose is taken as new.
    """

    def __init__(self, length: int = RESTART_RUN_POSES, margin_ns: int = RESTART_MARGIN_NS) -> None:
        self.length = length
        self.margin_ns = margin_ns
        self.clear()

    def clear(self) -> None:
        self._count = 0
        self._previous_ns: int | None = None

    def restarted(self, stamp_ns: int, newest_ns: int) -> float | None:
        """A stale pose stamped ``stamp_ns``: seconds the stream went back if it restarted, else None."""
        if stamp_ns >= newest_ns - self.margin_ns:
            self.clear()
            return None
        increasing = self._previous_ns is not None and stamp_ns > self._previous_ns
        self._count = self._count + 1 if increasing else 1
        self._previous_ns = stamp_ns
        if self._count < self.length:
            return None
        self.clear()
        return (newest_ns - stamp_ns) / 1e9



class StampOrder:
    """The newest pose stamp a node took: which poses are new, and which restart the stream.

    A node asks ``restart_of`` first (and starts its stamp order again when it answers), then
    ``take``: a pose no newer than the newest one taken is stale or repeated, and refused.
    """

    def __init__(self) -> None:
        self.newest_ns = -1
        self._stale_run = StaleRun()

    def restart_of(self, stamp_ns: int) -> float | None:
        """Seconds the pose stream went back if the pose stamped ``stamp_ns`` restarts it, else None."""
        if stamp_ns > self.newest_ns:
            return None
        return self._stale_run.restarted(stamp_ns, self.newest_ns)

    def take(self, stamp_ns: int) -> bool:
        """True (and the newest stamp now) if ``stamp_ns`` is newer than every stamp taken."""
        if stamp_ns <= self.newest_ns:
            return False
        self.newest_ns = stamp_ns
        self._stale_run.clear()
        return True

    def reset(self) -> None:
        """Start again (a restarted clock or pose source): the next pose is new, whatever its stamp."""
        self.newest_ns = -1
        self._stale_run.clear()
