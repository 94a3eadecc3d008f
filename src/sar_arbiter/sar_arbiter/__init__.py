"""Arbiter (paper Algorithm 3) that combines the two agents' proposals into setpoints, and its ROS 2 node."""
