"""sar_tools.mission_ground: the --ground-domain checks, the SNR the ground missed, the summary line."""

from __future__ import annotations

import json
import math

import pytest
from sar_core.errors import ConfigError
from sar_tools.cli import main
from sar_tools.flight_trace import TraceStep
from sar_tools.mission import MissionSpec
from sar_tools.mission_ground import check_ground_domain, fill_missing_snr, ground_line


@pytest.mark.parametrize(("domain", "options", "accepted"), [
    (233, {}, r"a ROS domain id in \[0, 232\]"),
    (7, {}, "a domain other than the UAV nodes' own"),
    (8, {"--record": True, "--mavlink": False}, "no --record with it"),
])
def test_a_bad_ground_domain_is_refused_naming_the_option(domain: int, options: dict[str, bool],
                                                          accepted: str) -> None:
    with pytest.raises(ConfigError, match=rf"--ground-domain: got {domain}; accepted: {accepted}"):
        check_ground_domain(domain, 7, options)
    check_ground_domain(8, 7, {"--record": False})


def test_the_command_refuses_it_before_any_node_starts(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["mission", "--scenario", "900mhz-5pct", "--ground-domain", "300"]) == 2
    assert "--ground-domain: got 300" in capsys.readouterr().err


def test_the_spec_adds_ground_link_with_its_domain(tmp_path: object) -> None:
    from sar_core.scenario import load_scenario

    spec = MissionSpec(load_scenario("900mhz-5pct"), (5.0, 5.0, 5.0), "/uav3", ground_domain_id=140)
    last = spec.launches()[-1]
    assert (last.package, last.executable) == ("sar_network", "ground_link")
    assert "ground_link.ground_domain_id:=140" in last.ros_args and "__ns:=/uav3" in last.ros_args
    assert [launch.executable for launch in MissionSpec(spec.scenario, spec.goal_m).launches()] == [
        "uav_sim", "strategic_agent", "coverage_agent", "arbiter"]


def test_steps_the_ground_missed_take_the_arbiter_snr_where_the_cell_agrees() -> None:
    steps = [TraceStep(1, (0, 0, 0), "strategic", 20.0), TraceStep(2, (1, 0, 0), "coverage"),
             TraceStep(3, (2, 0, 0), "strategic")]
    arbiter = {"flown_cells": json.dumps([[0, 0, 0], [1, 0, 0], [9, 9, 9]]),
               "step_snr_db": json.dumps([21.0, 4.5, 7.0])}
    filled = fill_missing_snr(steps, arbiter)
    assert [s.snr_db for s in filled[:2]] == [20.0, 4.5]    # measured kept, missing filled
    assert math.isnan(filled[2].snr_db)                      # another cell: left missing
    assert fill_missing_snr(steps, {}) == steps


def test_ground_line() -> None:
    assert ground_line(None) == ""
    line = ground_line({"telemetry_delivered_pct": 95.5, "longest_gap_s": 0.7, "pose_age_ms_p50": 31.0,
                        "pose_age_ms_p99": None, "link_outages": 2})
    assert "95.5 % delivered" in line and "p99 ?" in line and "2 link outages" in line
