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


def on_clock_restart(node: Node, callback: Callable[[TimeJump], None]) -> JumpHandle:
    """Call ``callback(jump)`` after every backward jump of ``node``'s ROS time.

    Keep the returned handle for the node's life: the callback is removed when it is dropped.
    The callback runs in the executor thread that takes ``/clock``, so it must not block.
    """
    threshold = JumpThreshold(min_forward=None, min_backward=ANY_BACKWARD_JUMP, on_clock_change=False)
    return node.get_clock().create_jump_callback(threshold, post_callback=callback)
