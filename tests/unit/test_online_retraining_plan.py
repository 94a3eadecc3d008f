"""The pure parts of the online-retraining experiment (sar_tools.online_retraining): plan checks,
the channel change as uav_sim parameters, reading a final arbiter status, outage counts."""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest
from sar_core.errors import ConfigError
from sar_core.grid import Grid, GridConfig
from sar_core.scenario import load_scenario
from sar_sim.uav_sim import ChannelChange, SimConfig
from sar_tools.online_retraining import FlownFlight, Phase, RetrainingPlan, change_parameters, changed_snr_map

ZONE = ChannelChange(interference_xy_m=(220.0, 220.0), interference_radius_m=60.0, interference_db=40.0)


@pytest.fixture(scope="module")
def scenario():  # noqa: ANN201
    return load_scenario("900mhz-5pct")


def final_status(cells: list[list[int]], snr: list[float | None], sources: list[str]) -> dict[str, str]:
    return {"state": "arrived", "flown_cells": json.dumps(cells), "step_snr_db": json.dumps(snr),
            "step_sources": json.dumps(sources)}


def test_a_plan_counts_its_flights_and_their_phases(scenario) -> None:  # noqa: ANN001
    plan = RetrainingPlan(scenario, (405.0, 405.0, 35.0), ZONE, flights_before=2, flights_after=3)
    assert plan.flights == 5
    assert [plan.phase(i) for i in range(5)] == [Phase.BEFORE, Phase.BEFORE, Phase.CHANGE, Phase.AFTER,
                                                 Phase.AFTER]
    default = RetrainingPlan(scenario, (405.0, 405.0, 35.0), ZONE)
    assert (default.flights_before, default.flights_after, default.change_at_step) == (0, 4, 5)
    assert default.phase(0) is Phase.CHANGE


@pytest.mark.parametrize(("overrides", "message"), [
    ({"flights_before": -1}, "flights_before: got -1; accepted: a whole number >= 0"),
    ({"flights_after": 0}, "flights_after: got 0; accepted: a whole number >= 1"),
    ({"flights_after": 2.0}, "flights_after: got 2.0; accepted: a whole number >= 1"),
    ({"flights_before": True}, "flights_before: got True; accepted: a whole number >= 0"),
    ({"change_at_step": -2}, "change_at_step: got -2; accepted: a whole number >= 0"),
    ({"change": ChannelChange()}, "accepted: an active channel change (a power drop or a zone)"),
    ({"change": ChannelChange(interference_radius_m=50.0)}, "accepted: an active channel change"),
    ({"change": ChannelChange(interference_radius_m=50.0, interference_db=300.0)},
     "sim.interference_db: got 300.0; accepted: a finite number in [0.0, 200.0]"),
    ({"goal_m": (1.0, math.nan, 3.0)}, "goal_m: got (1.0, nan, 3.0); accepted: three finite coordinates"),
    ({"goal_m": (1.0, 2.0)}, "goal_m: got (1.0, 2.0); accepted: three finite coordinates"),
    ({"coverage_parameters": {"online.enabled": True}},
     "coverage_parameters: got 'online.enabled'; accepted: other parameters"),
])
def test_a_bad_plan_is_refused_naming_the_field(scenario, overrides: dict, message: str) -> None:  # noqa: ANN001
    values = {"scenario": scenario, "goal_m": (405.0, 405.0, 35.0), "change": ZONE, **overrides}
    with pytest.raises(ConfigError, match=re.escape(message)):
        RetrainingPlan(**values)


def test_the_change_is_uav_sims_parameters_and_they_validate() -> None:
    values = change_parameters(ZONE)
    assert values == {"sim.bs_power_drop_db": 0.0, "sim.interference_xy_m": [220.0, 220.0],
                      "sim.interference_radius_m": 60.0, "sim.interference_db": 40.0}
    # The same names and values build a valid SimConfig whose change is the one asked for.
    config = SimConfig(**{k.removeprefix("sim."): v for k, v in values.items()})
    assert config.channel_change == ZONE


def test_changed_map_drops_the_snr_inside_the_zone_only() -> None:
    grid = Grid(GridConfig(size_x_m=400.0, size_y_m=400.0, max_altitude_m=20.0, cell_size_m=10.0))
    snr = np.full(grid.shape, 25.0, dtype=np.float32)
    after = changed_snr_map(snr, grid, ZONE)
    assert after[21, 21, 0] == -15.0 and after[21, 21, 1] == -15.0      # centre (215, 215) m, every layer
    assert after[27, 21, 0] == -15.0                                   # 55.2 m from the centre
    assert after[28, 21, 0] == 25.0                                    # 65.0 m: outside
    assert after[0, 0, 0] == 25.0


def test_a_final_status_gives_the_flight_and_its_measured_outage_steps() -> None:
    status = final_status([[5, 5, 1], [6, 5, 1], [7, 5, 1], [7, 6, 1]], [12.0, 9.5, None, 10.0],
                          ["coverage", "strategic", "coverage"])
    flight = FlownFlight.from_status(2, Phase.AFTER, status, 10.0, (3, 9))
    assert flight.cells == ((5, 5, 1), (6, 5, 1), (7, 5, 1), (7, 6, 1))
    assert flight.steps == 3 and flight.measured_steps == 3
    assert flight.outage_steps == 1            # 9.5 dB; the missing sample is not counted; 10.0 is not below
    assert (flight.policy_version_start, flight.policy_version_end) == (3, 9)
    assert flight.moves_from("coverage") == 2 and flight.outcome == "arrived" and flight.phase is Phase.AFTER
    snr_map = np.full((10, 10, 2), 20.0)
    snr_map[6, 5, 1] = 5.0
    snr_map[5, 5, 1] = 0.0                     # take-off: not an entered cell
    assert flight.model_outage_cells(snr_map, 10.0) == 1
    assert flight.model_outage_cells(snr_map, 10.0, first_step=2) == 0     # from the change on
    assert flight.model_outage_cells(snr_map, 10.0, first_step=0) == 1     # take-off never counts


@pytest.mark.parametrize("status", [
    {"state": "flying"},
    {"state": "arrived", "flown_cells": "not json", "step_snr_db": "[]"},
    {"state": "arrived", "flown_cells": "[[1, 2, 3]]", "step_snr_db": "[\"loud\"]"},
])
def test_a_status_that_is_not_a_final_one_is_refused(status: dict[str, str]) -> None:
    with pytest.raises(ConfigError, match="status: got .*; accepted: a final arbiter status"):
        FlownFlight.from_status(0, Phase.BEFORE, status, 10.0, (0, 0))
