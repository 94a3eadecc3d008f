"""sar_tools.search_runner.SearchSpec: the commands and environments of the processes, no DDS.

Across hosts (``--hosts netns``) each UAV's stack must start on its own host and the planner on
the ground, with the environment that discovers beyond loopback; on one host nothing changes.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from sar_core.scenario import Scenario, load_scenario
from sar_tools.netns import DISCOVERY_ENVIRONMENT, HostLan, host_addresses
from sar_tools.search_runner import SearchSpec


@pytest.fixture(scope="module")
def scenario() -> Scenario:
    return load_scenario("900mhz-5pct")


def test_across_hosts_each_stack_starts_on_its_host_and_the_planner_on_the_ground(
    scenario: Scenario, tmp_path: Path
) -> None:
    spec = SearchSpec(scenario, 2, {}, one_process=True)
    assert spec.hosts() == ["ground", "uav1", "uav2"]
    lan = HostLan(4242, host_addresses(spec.hosts()))
    spec = SearchSpec(scenario, 2, {}, one_process=True, lan=lan)
    for n, mission in enumerate(spec.missions(tmp_path), start=1):
        (command,) = mission.group.commands.values()
        assert command[:4] == ["ip", "netns", "exec", f"sar-uav-4242-uav{n}"]
        assert command[4].endswith("/uav_stack") and f"__ns:=/uav{n}" in command
        assert {k: mission.group.env[k] for k in DISCOVERY_ENVIRONMENT} == {
            "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET", "FASTDDS_BUILTIN_TRANSPORTS": "UDPv4"}
    group = spec.planner_group(tmp_path)
    (planner,) = group.commands.values()
    assert planner[:4] == ["ip", "netns", "exec", "sar-uav-4242-ground"]
    assert planner[4].endswith("/search_planner") and group.env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SUBNET"


def test_on_one_host_the_processes_keep_to_loopback(scenario: Scenario, tmp_path: Path,
                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("FASTDDS_BUILTIN_TRANSPORTS", raising=False)
    spec = SearchSpec(scenario, 2, {})
    for mission in spec.missions(tmp_path):
        assert len(mission.group.commands) == 4
        for command in mission.group.commands.values():
            assert command[0] != "ip"
        assert mission.group.env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
        assert "FASTDDS_BUILTIN_TRANSPORTS" not in mission.group.env
    group = spec.planner_group(tmp_path)
    (planner,) = group.commands.values()
    assert planner[0] != "ip" and group.env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
