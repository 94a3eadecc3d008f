"""Test-run environment: DDS on loopback only, and a ROS domain of this run's own."""

from __future__ import annotations

import os

# Set before any test imports rclpy, so that every node (in this process or in the
# subprocesses that tests start, which inherit the environment) keeps to loopback and
# to a domain no other concurrent test run uses.
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("ROS_DOMAIN_ID", str(10 + os.getpid() % 90))
