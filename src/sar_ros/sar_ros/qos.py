"""The named QoS profiles of the node suite, one per kind of data.

* telemetry (``pose``, ``odom``, ``link``): ``SENSOR_QOS``, best effort, newest sample wins;
* commands and events (``goal``, ``setpoint``, proposals, ``decision``): ``COMMAND_QOS``,
  reliable, depth 10, volatile;
* state that a late joiner needs (``status``, paths, markers, policy version):
  ``LATCHED_QOS``, reliable, transient local, depth 1;
* ``/clock``: ``CLOCK_QOS``, reliable depth 1, which matches rclpy's own best-effort
  ``/clock`` subscription (its TimeSource) as well as reliable subscribers.
"""

from __future__ import annotations

from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_sensor_data,
)

SENSOR_QOS: QoSProfile = qos_profile_sensor_data

COMMAND_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

LATCHED_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)

CLOCK_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
