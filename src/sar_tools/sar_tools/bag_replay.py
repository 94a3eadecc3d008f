"""What a bag of ``sar-uav mission --record`` says about its flight, read with rosbags (its own
CDR decoder and message classes: no ROS graph, no rclpy node).

``read_flight`` reads the bag's custom_data (scenario text and name, namespace, speed factor,
MAVLink connection, as the runner put them there), the goal, and, from the goal to the arbiter's
final status, the messages the runner's own client node took its report from, in the order they
were received: every node's ``status``, and ``decision``, ``pose`` and ``link`` fed into a
``FlightTrace`` as ``MissionClient`` feeds its own. ``sar-uav replay`` turns them into the
report with the same builder, so nothing is simulated again.
"""

from __future__ import annotations

import contextlib
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import yaml
from rosbags.rosbag2 import Reader, ReaderError
from sar_core.errors import ConfigError
from sar_core.grid import Grid
from sar_core.scenario import Scenario, load_scenario
from sar_ros.encoding import decode_link, stamp_to_ns

from sar_tools.bag_writer import TYPESTORE
from sar_tools.flight_trace import FlightTrace
from sar_tools.mission_client import FINAL_STATES, REFUSED_STATE
from sar_tools.recorder_node import CUSTOM_DATA_PREFIX

NS_PER_S = 1e9
# What the runner's client subscribes to (sar_tools.mission_client), relative to the namespace.
TOPICS = ("goal", "status", "decision", "pose", "link")


class BagError(ValueError):
    """The directory is no complete bag of ``sar-uav mission --record``."""


@dataclass
class RecordedFlight:
    """The runner's view of one flight, from its bag. Times are receive times, ns since epoch."""

    scenario: Scenario
    namespace: str
    speed_factor: float | None
    mavlink: str | None
    goal_m: tuple[float, float, float] | None = None
    statuses: dict[str, dict[str, str]] = field(default_factory=dict)
    trace: FlightTrace | None = None
    start_ns: int = 0
    goal_ns: int | None = None
    final_ns: int | None = None
    end_ns: int = 0

    def wall_times_s(self) -> tuple[float, float, float]:
        """(start-up, flight, total) seconds as the bag saw them: recorder start to goal, goal to
        the arbiter's final status, first to last message."""
        goal = self.goal_ns if self.goal_ns is not None else self.start_ns
        final = self.final_ns if self.final_ns is not None else self.end_ns
        return ((goal - self.start_ns) / NS_PER_S, (final - goal) / NS_PER_S,
                (self.end_ns - self.start_ns) / NS_PER_S)


def read_flight(bag_dir: str | Path, arbiter_node: str = "arbiter") -> RecordedFlight:
    """The flight recorded in ``bag_dir``; BagError when it is missing, incomplete or not ours."""
    path = Path(bag_dir)
    if not path.is_dir():
        raise BagError(f"{path}: no such bag directory")
    if not (path / "metadata.yaml").is_file():
        raise BagError(
            f"{path} has no metadata.yaml: the recording did not finish (recorder killed?); its .mcap "
            "can still be read up to its last complete chunk with an MCAP reader (docs/recording.md)"
        )
    try:
        with Reader(path) as reader:
            flight = _flight_of(path, _custom_data(path))
            topic = {c.topic: c for c in reader.connections}
            names = {name: _topic(flight.namespace, name) for name in TOPICS}
            # rosbags' end_time is one past the last message.
            flight.start_ns, flight.end_ns = reader.start_time, reader.end_time - 1
            trace = flight.trace = FlightTrace(Grid(flight.scenario.world.grid_config))
            wanted = [topic[t] for t in names.values() if t in topic]
            for connection, timestamp, data in reader.messages(connections=wanted):
                if flight.final_ns is not None:
                    break
                msg = TYPESTORE.deserialize_cdr(data, connection.msgtype)
                if connection.topic == names["goal"] and flight.goal_ns is None:
                    p = msg.pose.position
                    flight.goal_m, flight.goal_ns = (float(p.x), float(p.y), float(p.z)), timestamp
                    trace.start()
                elif connection.topic == names["status"]:
                    for status in msg.status:
                        values = flight.statuses[status.name] = {kv.key: kv.value for kv in status.values}
                        if status.name == arbiter_node:
                            trace.on_mode(timestamp / NS_PER_S, values.get("decision_mode", ""),
                                          values.get("degraded", ""))
                    state = flight.statuses.get(arbiter_node, {}).get("state", "")
                    if flight.goal_ns is not None and (state in FINAL_STATES or state == REFUSED_STATE):
                        flight.final_ns = timestamp
                        trace.stop()
                elif connection.topic == names["decision"]:
                    trace.on_decision_json(msg.data)
                elif connection.topic == names["pose"]:
                    p = msg.pose.position
                    trace.on_pose(stamp_to_ns(msg.header.stamp), (p.x, p.y, p.z))
                elif connection.topic == names["link"]:
                    with contextlib.suppress(ConfigError):  # the client keeps measured values only
                        sample = decode_link(msg)
                        # As the live runner: the SINR when the link carries it (a network).
                        trace.on_link(sample.stamp_ns, sample.outage_quantity_db)
    except ReaderError as error:
        raise BagError(f"{path}: not a readable rosbag2 bag ({error})") from error
    return flight


def _custom_data(path: Path) -> dict[str, str]:
    """metadata.yaml's custom_data (rosbag2 metadata version 6 on)."""
    try:
        info = yaml.safe_load((path / "metadata.yaml").read_text(encoding="utf-8"))
        custom = info["rosbag2_bagfile_information"].get("custom_data") or {}
    except (OSError, yaml.YAMLError, KeyError, TypeError, AttributeError) as error:
        raise BagError(f"{path}/metadata.yaml: not rosbag2 metadata ({error})") from error
    return {str(k): str(v) for k, v in custom.items()}


def _topic(namespace: str, name: str) -> str:
    return f"{namespace}/{name}"


def _flight_of(path: Path, custom: dict[str, str]) -> RecordedFlight:
    def value(key: str) -> str:
        return custom.get(CUSTOM_DATA_PREFIX + key, "")

    text, name = value("scenario_yaml"), value("scenario")
    if not text or not name:
        raise BagError(f"{path}: not recorded by `sar-uav mission --record` (no scenario in its custom_data)")
    with tempfile.TemporaryDirectory(prefix="sar-uav-replay-") as tmp:
        scenario_file = Path(tmp) / f"{name}.yaml"
        scenario_file.write_text(text, encoding="utf-8")
        scenario = load_scenario(scenario_file)
    speed = value("speed_factor")
    return RecordedFlight(scenario=scenario, namespace=value("namespace"),
                          speed_factor=float(speed) if speed else None, mavlink=value("mavlink") or None)
