"""Strategic Planning Agent (paper Algorithm 1): goal-conditioned Q-learning of short collision-free
paths, and its ROS 2 node.
"""
