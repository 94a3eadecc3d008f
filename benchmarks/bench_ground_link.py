"""What the operator gets through ground_link, and what the bridge costs, at several speed factors.

Starts uav_sim (the 200 x 200 m small world over a paper scenario, hovering at take-off) and
ground_link in this run's ROS domain, and a GroundObserver (the mission runner's) in the ground
domain; for each speed factor it counts, over ``--sim-s`` seconds of sim time, the telemetry
delivered against the link's up time, the pose age p50/p99 at the ground (sim ms), and the CPU
time of ground_link per wall second. A second observer in the UAV's own domain measures the
same pose age without the bridge (``direct_pose_age_ms_*``): the share of the machine and DDS.
An outage of ``--outage-s`` (sim) is forced in the middle with uav_sim's ``sim.bs_power_drop_db``.

    scripts/in-workspace python benchmarks/bench_ground_link.py --speed-factors 1,10,20
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.srv import SetParameters
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sar_tools.mission_ground import GroundObserver
from sar_tools.mission_runner import find_executable

REPO = Path(__file__).resolve().parents[1]
SMALL_WORLD = {
    "world.seed": 5, "world.size_x_m": 200.0, "world.size_y_m": 200.0, "world.max_altitude_m": 30.0,
    "world.bs_xy_m": [100.0, 100.0], "world.takeoff_xy_m": [5.0, 5.0], "world.obstacle_density": 0.1,
    "world.obstacle_max_height_m": 40.0, "world.terrain_relief_m": 5.0,
}
CLK_TCK = os.sysconf("SC_CLK_TCK")
SPINS_PER_ROUND = 10


def _args(values: dict[str, object]) -> list[str]:
    out = []
    for k, v in values.items():
        text = str(v).lower() if isinstance(v, bool) else str(v)
        out += ["-p", f"{k}:={text}"]
    return out


def _cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLK_TCK


def _start(package: str, exe: str, scenario: Path, parameters: dict[str, object],
           log: Path) -> subprocess.Popen[bytes]:
    command = [str(find_executable(package, exe)), "--ros-args", "--params-file", str(scenario),
               *_args(parameters)]
    with open(log, "w") as out:
        return subprocess.Popen(command, stdout=out, stderr=subprocess.STDOUT)


def run(speed: float, scenario: Path, ground_domain: int, sim_s: float, outage_s: float,
        log_dir: Path) -> dict[str, object]:
    sim = _start("sar_sim", "uav_sim", scenario, {**SMALL_WORLD, "sim.speed_factor": speed},
                 log_dir / f"sim-{speed}.log")
    link = _start("sar_network", "ground_link", scenario,
                  {"use_sim_time": True, "ground_link.ground_domain_id": ground_domain},
                  log_dir / f"link-{speed}.log")
    ground_ctx = Context()
    rclpy.init(context=ground_ctx, domain_id=ground_domain)
    observer = GroundObserver("", ground_ctx, clock_domain_id=rclpy.get_default_context().get_domain_id())
    ground_exec = SingleThreadedExecutor(context=ground_ctx)
    ground_exec.add_node(observer)
    uav = rclpy.create_node("bench_uav")
    uav_exec = SingleThreadedExecutor()
    uav_exec.add_node(uav)
    # uav_sim's own pose publisher is best effort: so must this reader be.
    best_effort = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=200,
                             reliability=ReliabilityPolicy.BEST_EFFORT, durability=DurabilityPolicy.VOLATILE)
    direct = GroundObserver("", rclpy.get_default_context(), stream_qos=best_effort)
    direct.destroy_subscription(next(s for s in direct.subscriptions if s.topic_name == "/telemetry"))
    uav_exec.add_node(direct)
    client = uav.create_client(SetParameters, "uav_sim/set_parameters")
    statuses: list[dict[str, str]] = []
    qos = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
    observer.create_subscription(DiagnosticArray, "status", lambda m: statuses.append(
        {kv.key: kv.value for kv in m.status[0].values}) if m.status[0].name == "ground_link" else None, qos)

    def spin(seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            # One callback per spin_once: several per round on each side, so neither falls behind.
            for _ in range(SPINS_PER_ROUND):
                ground_exec.spin_once(timeout_sec=0.0)
                uav_exec.spin_once(timeout_sec=0.0)
            ground_exec.spin_once(timeout_sec=0.002)

    def sim_now() -> float:
        return float(statuses[-1]["sim_time_s"]) if statuses else 0.0

    def set_drop(db: float) -> None:
        parameter = Parameter("sim.bs_power_drop_db", value=db).to_parameter_msg()
        req = SetParameters.Request(parameters=[parameter])
        future = client.call_async(req)
        end = time.monotonic() + 10
        while not future.done() and time.monotonic() < end:
            spin(0.01)

    try:
        deadline = time.monotonic() + 60
        while not (statuses and statuses[-1].get("state") == "up") and time.monotonic() < deadline:
            spin(0.05)
        client.wait_for_service(timeout_sec=10)
        observer.start()
        direct.start()
        start_sim, cpu0, wall0 = sim_now(), _cpu_s(link.pid), time.monotonic()
        first = dict(statuses[-1])
        while sim_now() < start_sim + (sim_s - outage_s) / 2:
            spin(0.02)
        set_drop(200.0)
        t = sim_now()
        while sim_now() < t + outage_s:
            spin(0.02)
        set_drop(0.0)
        while sim_now() < start_sim + sim_s:
            spin(0.02)
        spin(0.2)
        cpu_per_wall = (_cpu_s(link.pid) - cpu0) / (time.monotonic() - wall0)
        report = observer.report(statuses[-1])
        report["clock_rate"] = round(observer.clock.rate, 2)
        baseline = direct.reception.summary(0)
        report["direct_pose_age_ms_p50"] = baseline["pose_age_ms_p50"]
        report["direct_pose_age_ms_p99"] = baseline["pose_age_ms_p99"]
        up_s = float(statuses[-1]["up_time_s"]) - float(first["up_time_s"])
        return {"speed_factor": speed, **report, "up_s": round(up_s, 2),
                "ground_link_cpu_per_wall_s": round(cpu_per_wall, 3)}
    finally:
        observer.destroy_node()
        direct.destroy_node()
        uav.destroy_node()
        rclpy.try_shutdown(context=ground_ctx)
        for p in (link, sim):
            p.terminate()
            p.wait(timeout=10)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", default="1800mhz-15pct")
    parser.add_argument("--speed-factors", default="1,10,20")
    parser.add_argument("--sim-s", type=float, default=20.0)
    parser.add_argument("--outage-s", type=float, default=5.0)
    parser.add_argument("--ground-domain", type=int,
                        default=int(os.environ.get("ROS_DOMAIN_ID", "0") or 0) + 1)
    args = parser.parse_args()
    rclpy.init()
    scenario = REPO / "config" / f"{args.scenario}.yaml"
    with tempfile.TemporaryDirectory() as tmp:
        for speed in (float(s) for s in args.speed_factors.split(",")):
            result = run(speed, scenario, args.ground_domain, args.sim_s, args.outage_s, Path(tmp))
            print(" ".join(f"{k}={v}" for k, v in result.items()), flush=True)
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
