"""rclpy glue shared by the nodes.

Parameters declared from the core config dataclasses, QoS profiles, topic names, message
encodings and the common ``main``.
"""
