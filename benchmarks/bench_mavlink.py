"""MAVLink bridge latencies over UDP loopback against the autopilot emulator; prints figures.

Run: scripts/in-workspace python benchmarks/bench_mavlink.py [--autopilot px4] [--samples N]

Both ends run in this process, each in its own thread, over real sockets on 127.0.0.1:

* handshake: time from start to READY (airborne at the take-off altitude), which is mostly
  the emulator's climb and, for PX4, the setpoint stream required before OFFBOARD;
* setpoint latency: ``submit_setpoint`` (what the node does on a ``setpoint`` message) to
  the emulator parsing the SET_POSITION_TARGET_LOCAL_NED that carries it;
* telemetry latency: the emulator packing a LOCAL_POSITION_NED to the bridge handing the
  converted PoseEvent to its callback (what the node publishes as ``pose``).

Printed: p50 / p99 / max in milliseconds over N samples each.
"""

from __future__ import annotations

import argparse
import socket
import threading
import time
from typing import Any

import numpy as np
from sar_sim.autopilot_emulator import EmulatedAutopilot, EmulatorConfig, EmulatorServer
from sar_sim.mavlink_bridge import MavlinkBridge, MissionGeometry, PoseEvent
from sar_sim.mavlink_config import MavlinkConfig
from sar_sim.mavlink_protocol import BridgeState

SETPOINT_SPACING_S = 0.02  # between two setpoints: faster than the 10 Hz stream
DEADLINE_S = 30.0


class RecordingAutopilot(EmulatedAutopilot):
    """The emulator, noting when each setpoint arrived and when each position was packed."""

    def __init__(self, config: EmulatorConfig) -> None:
        super().__init__(config)
        self.setpoint_arrivals: dict[float, float] = {}  # NED y (east) tag of a setpoint -> arrival (s)
        self.position_sent: dict[int, float] = {}  # time_boot_ms -> packing time (s)

    def handle(self, msg: Any, now_s: float) -> None:
        if msg.get_type() == "SET_POSITION_TARGET_LOCAL_NED":
            self.setpoint_arrivals.setdefault(round(msg.y, 3), time.monotonic())
        super().handle(msg, now_s)

    def poll(self, now_s: float) -> list[Any]:
        out = super().poll(now_s)
        for msg in out:
            if not isinstance(msg, bytes) and msg.get_type() == "LOCAL_POSITION_NED":
                self.position_sent[msg.time_boot_ms] = time.monotonic()
        return out


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def percentiles_ms(samples_s: list[float]) -> str:
    ms = np.asarray(samples_s) * 1e3
    p50, p99 = np.percentile(ms, [50, 99])
    return f"p50 {p50:6.2f}  p99 {p99:6.2f}  max {ms.max():6.2f} ms (n={ms.size})"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--autopilot", choices=("ardupilot", "px4"), default="px4")
    parser.add_argument("--samples", type=int, default=500)
    args = parser.parse_args()

    port = free_port()
    config = EmulatorConfig(
        autopilot=args.autopilot, connection=f"udpout:127.0.0.1:{port}", position_rate_hz=50.0
    )
    server = EmulatorServer(config)
    server.emulator = RecordingAutopilot(config)
    pose_times: dict[int, float] = {}  # time_boot_ms -> hand-over to the callback (s)
    lock = threading.Lock()
    start_s = time.monotonic()

    def on_event(event: Any) -> None:
        if isinstance(event, PoseEvent):
            with lock:
                pose_times.setdefault(event.time_boot_ms, time.monotonic())

    bridge_config = MavlinkConfig(connection=f"udpin:127.0.0.1:{port}", telemetry_rate_hz=50.0)
    with server:
        bridge = MavlinkBridge(bridge_config, MissionGeometry((0.0, 0.0, 0.0), 5.0), on_event).start()
        try:
            while bridge.state is not BridgeState.READY:
                assert time.monotonic() - start_s < DEADLINE_S, f"no take-off: {bridge.status_values()}"
                time.sleep(0.001)
            ready_s = time.monotonic() - start_s
            sent: dict[float, float] = {}
            for i in range(args.samples):
                x = round(1.0 + i * 0.001, 3)  # the east coordinate tags the setpoint (NED y)
                sent[x] = time.monotonic()
                bridge.submit_setpoint([x, 0.0, 5.0])
                time.sleep(SETPOINT_SPACING_S)
            time.sleep(0.2)
        finally:
            bridge.stop(timeout_s=5.0)
    with server.locked():
        arrivals = dict(server.emulator.setpoint_arrivals)
        packed = dict(server.emulator.position_sent)
    setpoint_latency = [arrivals[x] - t for x, t in sent.items() if x in arrivals]
    with lock:
        telemetry_latency = [t - packed[ms] for ms, t in pose_times.items() if ms in packed]
    print(f"{args.autopilot}: READY after {ready_s:.2f} s (take-off 5.0 m at {config.climb_rate_mps} m/s)")
    lost = len(sent) - len(setpoint_latency)
    print(f"setpoint  -> autopilot : {percentiles_ms(setpoint_latency)}; lost {lost}")
    print(f"telemetry -> PoseEvent : {percentiles_ms(telemetry_latency)}")


if __name__ == "__main__":
    main()
