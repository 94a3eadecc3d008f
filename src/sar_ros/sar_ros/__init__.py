"""rclpy glue shared by the nodes: parameters declared from the core config dataclasses, QoS profiles, topic names and message encodings."""
