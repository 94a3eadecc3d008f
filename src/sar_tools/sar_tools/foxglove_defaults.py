"""Where the recorder's Foxglove live view listens unless told (``sar-uav mission --foxglove``).

A module of its own so that the command line reads these defaults without loading foxglove and
rosbags (``sar_tools.foxglove_live``), which only a mission with ``--foxglove`` needs.
"""

LOOPBACK = "127.0.0.1"
DEFAULT_PORT = 8765
