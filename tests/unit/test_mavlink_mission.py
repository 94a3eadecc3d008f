"""``sar-uav mission --mavlink``: how a simulated mission spec becomes one flown through the bridge."""

from __future__ import annotations

from pathlib import Path

import pytest
from sar_core.errors import ConfigError
from sar_core.scenario import load_scenario
from sar_tools.mission import AGENT_NODES, Mission, MissionSpec
from sar_tools.mission_client import MissionError
from sar_tools.mission_mavlink import (
    BRIDGE_NODE,
    SIMULATED_LINK,
    mavlink_spec,
    vehicle_line,
    vehicle_report,
)
from sar_tools.mission_runner import MISSION_NODES

SCENARIO = load_scenario("900mhz-5pct")


def simulated(**parameters: dict) -> MissionSpec:
    return MissionSpec(SCENARIO, (125.0, 55.0, 15.0), "/uav3", parameters=parameters)


def test_the_bridge_replaces_uav_sim_and_time_is_wall_time() -> None:
    spec = mavlink_spec(simulated(arbiter={"arbiter.mode": "paper"}), "udpin:127.0.0.1:14550")
    assert spec.nodes == (("sar_sim", "mavlink_bridge"), *MISSION_NODES[1:])
    assert spec.vehicle_node == BRIDGE_NODE
    assert spec.common["use_sim_time"] is False
    assert spec.parameters[BRIDGE_NODE] == {"mavlink.connection": "udpin:127.0.0.1:14550"}
    assert spec.parameters["arbiter"] == {"arbiter.mode": "paper"}
    assert spec.vehicle_check is not None
    assert spec.vehicle_check.ready_state == "ready"
    assert spec.vehicle_check.failed_states == {"failed", "link_lost", "overridden"}
    launches = spec.launches()
    assert [launch.executable for launch in launches] == [
        "mavlink_bridge",
        "strategic_agent",
        "coverage_agent",
        "arbiter",
    ]
    bridge_args = " ".join(launches[0].ros_args)
    assert "mavlink.connection:=udpin:127.0.0.1:14550" in bridge_args
    assert "use_sim_time:=false" in bridge_args and "__ns:=/uav3" in bridge_args
    assert all("use_sim_time:=false" in " ".join(launch.ros_args) for launch in launches)


def test_a_simulated_spec_is_unchanged() -> None:
    spec = simulated()
    assert spec.nodes == MISSION_NODES and spec.vehicle_node == "uav_sim" and spec.vehicle_check is None


def test_a_bad_connection_or_a_sim_option_is_refused() -> None:
    with pytest.raises(ConfigError, match="--mavlink: got 'nowhere'; accepted: udpin:HOST:PORT"):
        mavlink_spec(simulated(), "nowhere")
    with pytest.raises(
        ConfigError, match="--speed-factor: got .*; accepted: no sim.\\* option with --mavlink"
    ):
        mavlink_spec(simulated(uav_sim={"sim.speed_factor": 5.0}), "udpin:127.0.0.1:14550")


def test_the_report_says_which_vehicle_and_link_flew() -> None:
    status = {
        "autopilot": "px4",
        "link_source": "autopilot RADIO_STATUS",
        "state": "following",
        "last_error": "",
        "frame": "global",
    }
    vehicle = vehicle_report("udpin:127.0.0.1:14550", status)
    assert vehicle == {
        "kind": "mavlink",
        "connection": "udpin:127.0.0.1:14550",
        "autopilot": "px4",
        "frame": "global",
        "link_source": "autopilot RADIO_STATUS",
        "bridge_state": "following",
        "bridge_error": "",
    }
    assert vehicle_line(vehicle) == (
        "  vehicle        px4 via mavlink_bridge on udpin:127.0.0.1:14550 (bridge following, global frame); "
        "link: autopilot RADIO_STATUS"
    )
    simulated_vehicle = vehicle_report(None, {})
    assert simulated_vehicle == {"kind": "simulator", "link_source": SIMULATED_LINK}
    assert vehicle_line(simulated_vehicle) == f"  vehicle        uav_sim; link: {SIMULATED_LINK}"
    assert "no autopilot heard" in vehicle_line(vehicle_report("udpin:127.0.0.1:1", {}))


class StubClient:
    """Stands in for MissionClient: the nodes' last statuses, no DDS."""

    def __init__(self, statuses: dict[str, dict[str, str]]) -> None:
        self.statuses = statuses

    def state_of(self, node: str) -> str:
        return self.statuses.get(node, {}).get("state", "")

    def lacking(self, nodes: tuple[str, ...]) -> list[str]:
        return [f"{n}: not idle" for n in nodes if self.state_of(n) != "idle"]


def mission_seeing(bridge: dict[str, str], agents: str, tmp_path: Path) -> Mission:
    mission = Mission(mavlink_spec(simulated(), "udpin:127.0.0.1:14550"), tmp_path)
    statuses = {n: {"state": agents} for n in AGENT_NODES}
    mission.client = StubClient({**statuses, BRIDGE_NODE: bridge})  # type: ignore[assignment]
    return mission


def test_the_goal_waits_for_the_bridge_to_be_ready(tmp_path: Path) -> None:
    assert not mission_seeing({"state": "starting"}, "idle", tmp_path).ready()
    assert not mission_seeing({"state": "ready"}, "training", tmp_path).ready()
    assert mission_seeing({"state": "ready"}, "idle", tmp_path).ready()


@pytest.mark.parametrize("state", ["failed", "link_lost", "overridden"])
def test_a_bridge_failure_ends_the_mission_with_its_error(state: str, tmp_path: Path) -> None:
    bridge = {"state": state, "last_error": "MAV_CMD_COMPONENT_ARM_DISARM refused: MAV_RESULT_DENIED"}
    waiting = mission_seeing(bridge, "training", tmp_path)  # fails at once, not when the agents are done
    with pytest.raises(MissionError, match=f"^mavlink_bridge {state}: MAV_CMD_COMPONENT_ARM_DISARM refused"):
        waiting.ready()
    flying = mission_seeing(bridge, "flying", tmp_path)
    flying.goal_sent_at = 0.0
    with pytest.raises(MissionError, match=f"^mavlink_bridge {state}: "):
        flying.done()
