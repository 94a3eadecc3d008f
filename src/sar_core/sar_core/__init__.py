"""Pure numpy core shared by every node: grid world, radio model, tabular Q-learning, exact reference
planners. Never imports rclpy.
"""
