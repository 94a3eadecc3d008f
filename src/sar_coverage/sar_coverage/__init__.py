"""Real-time Adaptive Agent (paper Algorithm 2): Q-learning of cellular coverage with online retraining
from live SNR, and its ROS 2 node.
"""
