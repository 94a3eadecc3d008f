"""A load process: floods ``link`` at a fixed rate, or times how fast poses are answered.

Run as a process of its own (``python link_flood.py --namespace /ns --out result.json ...``);
run it twice, once to flood and once (``--rate-hz 0 --time-answers``) to time, so that the
answers are timed by a process that does nothing else. From its first pose on, for
``--duration-s`` seconds (or, with ``--samples N``, until N samples are sent, ``--duration-s``
then being the deadline), it

* publishes ``link`` samples at ``--rate-hz`` (catching up when a timer tick is late), each
  stamped at the newest pose heard: the pose's own stamp for the first sample after a pose
  (it pairs with that pose, unless the simulator's sample came first), then that stamp plus
  1, 2, ... ns (samples of no pose: they wait in the bounded pairing windows and are
  dropped). The SNR is the radio model's measurement at the pose's position, as the
  simulator's; every ``--bad-every``-th sample has a NaN SNR, to be refused and counted;
* with ``--time-answers``, records on the steady clock when each pose and each answer to it
  (the two proposals and the setpoint, which carry the pose's stamp) arrive;
* writes the counts, the achieved rate and the answer latencies (p50, p99, max) as JSON.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections import OrderedDict
from pathlib import Path

import numpy as np
import rclpy
from geometry_msgs.msg import PoseStamped
from rclpy.clock import Clock, ClockType
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from sar_core.params import from_flat
from sar_core.radio_map import RadioConfig, compute_radio_map, measure
from sar_core.scenario import load_scenario
from sar_core.world import WorldConfig, build_world
from sar_ros.encoding import encode_link, ns_to_stamp, position_of, stamp_to_ns
from sar_ros.qos import COMMAND_QOS, SENSOR_QOS
from sensor_msgs.msg import JointState

TICK_S = 0.001
MAX_BURST = 50          # samples sent in one late tick at most (a stalled process does not burst)
KEPT_POSES = 10_000     # receipt times kept for matching answers
ANSWERS = ("strategic/proposal", "coverage/proposal", "setpoint")


class LinkFlood(Node):
    def __init__(self, args: argparse.Namespace) -> None:
        super().__init__("link_flood", namespace=args.namespace)
        flat = dict(load_scenario(args.scenario).flat)
        flat.update(json.loads(args.world))
        self.radio_map = compute_radio_map(build_world(from_flat(WorldConfig, flat, "world.")),
                                           from_flat(RadioConfig, flat, "radio."))
        self.rng = np.random.default_rng(args.seed)
        self.rate_hz, self.bad_every = args.rate_hz, args.bad_every
        self.pose: tuple[int, np.ndarray] | None = None
        self.offset_ns = 0
        self.sent = self.bad_sent = 0
        self.started_s: float | None = None
        self.max_gap_s = 0.0
        self._last_tick_s: float | None = None
        self.pose_times: OrderedDict[int, float] = OrderedDict()
        self.latencies_s: dict[str, list[float]] = {name: [] for name in ANSWERS}
        self.link_pub = self.create_publisher(JointState, "link", SENSOR_QOS)
        self.create_subscription(PoseStamped, "pose", self._on_pose, SENSOR_QOS)
        if args.time_answers:
            for name in ANSWERS:
                msg_type = PoseStamped if name == "setpoint" else JointState
                self.create_subscription(msg_type, name, lambda m, n=name: self._answer(n, m), COMMAND_QOS)
        if self.rate_hz > 0:
            self.create_timer(TICK_S, self._tick, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _on_pose(self, msg: PoseStamped) -> None:
        if self.started_s is None:
            self.started_s = time.monotonic()
        stamp_ns = stamp_to_ns(msg.header.stamp)
        self.pose_times[stamp_ns] = time.monotonic()
        while len(self.pose_times) > KEPT_POSES:
            self.pose_times.popitem(last=False)
        self.pose, self.offset_ns = (stamp_ns, position_of(msg)), 0

    def _answer(self, name: str, msg: JointState | PoseStamped) -> None:
        pose_s = self.pose_times.get(stamp_to_ns(msg.header.stamp))
        if pose_s is not None:
            self.latencies_s[name].append(max(0.0, time.monotonic() - pose_s))

    def _tick(self) -> None:
        if self.pose is None:
            return
        now_s = time.monotonic()
        if self._last_tick_s is not None:
            self.max_gap_s = max(self.max_gap_s, now_s - self._last_tick_s)
        self._last_tick_s = now_s
        due = int((now_s - (self.started_s or now_s)) * self.rate_hz) + 1 - self.sent
        for _ in range(min(due, MAX_BURST)):
            stamp_ns, position = self.pose
            snr_db, rsrp_dbm = measure(self.radio_map, position, self.rng)
            self.sent += 1
            if self.sent % self.bad_every == 0:
                snr_db = math.nan
                self.bad_sent += 1
            elif not (math.isfinite(snr_db) and math.isfinite(rsrp_dbm)):
                continue                          # inside a solid cell: the simulator sends none either
            self.link_pub.publish(encode_link(ns_to_stamp(stamp_ns + self.offset_ns), snr_db, rsrp_dbm))
            self.offset_ns += 1

    def result(self) -> dict[str, object]:
        elapsed_s = 0.0 if self.started_s is None else time.monotonic() - self.started_s
        latencies = {}
        for name, values in self.latencies_s.items():
            array = np.asarray(values) if values else np.zeros(1)
            latencies[name] = {"answers": len(values), "p50_s": float(np.percentile(array, 50)),
                               "p99_s": float(np.percentile(array, 99)), "max_s": float(array.max())}
        return {"sent": self.sent, "bad_sent": self.bad_sent, "elapsed_s": elapsed_s,
                "rate_hz": self.sent / elapsed_s if elapsed_s > 0 else 0.0, "max_tick_gap_s": self.max_gap_s,
                "poses_seen": len(self.pose_times), "latency": latencies}


def command(namespace: str, scenario: str, world: dict[str, object], rate_hz: float, duration_s: float,
            bad_every: int, out: Path, time_answers: bool = False, samples: int | None = None) -> list[str]:
    """The argv that runs this script with these options."""
    argv = [sys.executable, __file__, "--namespace", namespace, "--scenario", scenario,
            "--world", json.dumps(world), "--rate-hz", str(rate_hz), "--duration-s", str(duration_s),
            "--bad-every", str(bad_every), "--out", str(out)]
    if samples is not None:
        argv += ["--samples", str(samples)]
    return argv + (["--time-answers"] if time_answers else [])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--namespace", required=True)
    parser.add_argument("--scenario", required=True, help="scenario name or file (world and radio)")
    parser.add_argument("--world", default="{}", help="JSON object of world.* overrides")
    parser.add_argument("--rate-hz", type=float, default=1000.0, help="0: no flood")
    parser.add_argument("--time-answers", action="store_true", help="time the answers to each pose")
    parser.add_argument("--duration-s", type=float, default=60.0, help="from the first pose heard")
    parser.add_argument("--samples", type=int, default=None,
                        help="stop once this many samples are sent (--duration-s is then the deadline)")
    parser.add_argument("--bad-every", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", required=True)
    args = parser.parse_args()
    rclpy.init()
    node = LinkFlood(args)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        # A count, not a time, makes the same flood on a loaded machine as on a quiet one: the
        # sender keeps its rate only when it gets the CPU, and then simply takes longer.
        while node.started_s is None or (
            time.monotonic() - node.started_s < args.duration_s
            and (args.samples is None or node.sent < args.samples)
        ):
            executor.spin_once(timeout_sec=TICK_S)
        Path(args.out).write_text(json.dumps(node.result()))
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
