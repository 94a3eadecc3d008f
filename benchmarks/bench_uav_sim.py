"""Measure the uav_sim node: start-up time, achieved sim/wall ratio and CPU use per speed factor.

Run: scripts/in-workspace python benchmarks/bench_uav_sim.py [--window-s S] [--factors 1 10 20 50]

Starts ``uav_sim`` from the colcon install (as ``ros2 run`` would) with the 900mhz-5pct scenario,
once per speed factor, and prints for each: the wall time from process start to the first
``/clock`` message, the sim seconds per wall second over the window (slope of the /clock stamps
against their receipt times) and the node's CPU time per wall second (from /proc).
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import rclpy
from ament_index_python.packages import get_package_prefix
from rclpy.executors import SingleThreadedExecutor
from rosgraph_msgs.msg import Clock
from sar_ros.encoding import stamp_to_ns
from sar_ros.qos import CLOCK_QOS

REPO = Path(__file__).resolve().parents[1]
SCENARIO = "900mhz-5pct"
START_TIMEOUT_S = 30.0
STOP_TIMEOUT_S = 5.0


def cpu_time_s(pid: int) -> float:
    """User + system CPU time of a process, seconds (Linux /proc)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def measure(factor: float, window_s: float) -> tuple[float, float, float]:
    exe = Path(get_package_prefix("sar_sim")) / "lib" / "sar_sim" / "uav_sim"
    command = [str(exe), "--ros-args", "--params-file", str(REPO / "config" / f"{SCENARIO}.yaml"),
               "-p", f"sim.speed_factor:={factor}"]
    node = rclpy.create_node("bench_clock_probe")
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    samples: list[tuple[float, int]] = []
    node.create_subscription(
        Clock, "/clock", lambda m: samples.append((time.monotonic(), stamp_to_ns(m.clock))), CLOCK_QOS
    )
    started = time.monotonic()
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                               start_new_session=True)
    try:
        while not samples:
            if time.monotonic() - started > START_TIMEOUT_S or process.poll() is not None:
                raise RuntimeError(f"uav_sim published no /clock within {START_TIMEOUT_S} s")
            executor.spin_once(timeout_sec=0.01)
        startup_s = samples[0][0] - started
        samples.clear()
        cpu_start, wall_start = cpu_time_s(process.pid), time.monotonic()
        while time.monotonic() - wall_start < window_s:
            executor.spin_once(timeout_sec=0.01)
        cpu_per_wall = (cpu_time_s(process.pid) - cpu_start) / (time.monotonic() - wall_start)
        wall = np.array([w for w, _ in samples])
        sim_s = np.array([ns for _, ns in samples]) / 1e9
        ratio = float(np.polyfit(wall - wall[0], sim_s - sim_s[0], 1)[0])
    finally:
        os.killpg(process.pid, signal.SIGINT)
        try:
            process.wait(timeout=STOP_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait()
        executor.shutdown()
        node.destroy_node()
    return startup_s, ratio, cpu_per_wall


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--window-s", type=float, default=5.0, help="window per speed factor, s (default 5)")
    parser.add_argument("--factors", type=float, nargs="+", default=[1.0, 10.0, 20.0, 50.0, 100.0])
    args = parser.parse_args()
    rclpy.init()
    try:
        print(f"uav_sim, scenario {SCENARIO}, pose rate 10 Hz sim time, window {args.window_s:g} s")
        print(f"{'speed factor':>12} {'start-up s':>10} {'sim s / wall s':>14} {'CPU s / wall s':>14}")
        for factor in args.factors:
            startup_s, ratio, cpu = measure(factor, args.window_s)
            print(f"{factor:12g} {startup_s:10.2f} {ratio:14.2f} {cpu:14.2f}")
    finally:
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
