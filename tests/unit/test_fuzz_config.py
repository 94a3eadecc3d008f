"""Property-based tests of the configuration loader (issue 7, section 6).

Random ROS-parameter-YAML documents (random sections, known and unknown keys, values of every
YAML kind: null, flags, integers far beyond 64 bits, NaN, inf, text, nested lists and
mappings, recursive aliases), and random raw text, go through ``load_scenario`` /
``parse_parameters`` and then ``Scenario.section`` of every config dataclass of the
project. Each either gives a config that validates again, or raises ``ConfigError`` whose
field names the offending key; no other exception ever escapes.

Hypothesis runs derandomized (the examples are a function of the test, so CI sees the same
inputs every run) with a bounded number of examples so that the file takes a few seconds.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import pytest
import yaml
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from sar_arbiter.decision import ArbiterConfig
from sar_arbiter.mission_tracker import MissionConfig
from sar_core.errors import ConfigError
from sar_core.params import check_fields, field_specs, from_flat
from sar_core.radio_map import RadioConfig
from sar_core.scenario import PARAMS_KEY, load_scenario, parse_parameters
from sar_core.store_config import StoreConfig
from sar_core.world import WorldConfig
from sar_coverage.coverage_agent import CoverageConfig
from sar_coverage.radio_map_estimate import RadioEstimateConfig
from sar_planner.strategic_agent import StrategicConfig
from sar_sim.autopilot_emulator import EmulatorConfig
from sar_sim.mavlink_config import MavlinkConfig
from sar_sim.uav_sim import SimConfig

SECTIONS: tuple[tuple[type, str], ...] = (
    (WorldConfig, "world."), (RadioConfig, "radio."), (SimConfig, "sim."),
    (StrategicConfig, StrategicConfig.PREFIX), (CoverageConfig, CoverageConfig.PREFIX),
    (RadioEstimateConfig, "radio_estimate."), (StoreConfig, "store."), (ArbiterConfig, "arbiter."),
    (MissionConfig, "mission."), (MavlinkConfig, "mavlink."), (EmulatorConfig, "emulator."),
)
SECTION_NAMES = [prefix[:-1] for _, prefix in SECTIONS]

DOCUMENT_EXAMPLES = 200
TEXT_EXAMPLES = 100
FLAT_EXAMPLES = 200
FUZZ = settings(
    derandomize=True, database=None, deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)


def _field_values() -> list[Any]:
    """Defaults, bounds and just-outside-bounds of every field: values that often pass."""
    values: list[Any] = []
    for cls, _ in SECTIONS:
        for f in field_specs(cls):
            default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
            values.append(default)
            for bound in (f.metadata.get("min_value"), f.metadata.get("max_value")):
                if bound is not None:
                    values += [bound, bound - 1, bound + 1]
            values += list(f.metadata.get("choices") or ())
    return values


FIELD_NAMES = sorted({f.name for cls, _ in SECTIONS for f in field_specs(cls)})
HUGE = [10**400, -(10**400), 2**63, 2**64, -(2**63) - 1]
scalars = st.one_of(
    st.none(), st.booleans(),
    st.integers(min_value=-(2**70), max_value=2**70), st.sampled_from(HUGE),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=12),
    st.sampled_from(_field_values()),
)
values = st.recursive(
    scalars,
    lambda children: st.lists(children, max_size=3)
    | st.dictionaries(st.sampled_from(FIELD_NAMES) | st.text(max_size=5), children, max_size=2),
    max_leaves=5,
)
section_bodies = st.dictionaries(
    st.sampled_from(FIELD_NAMES) | st.text(max_size=8) | st.integers(-3, 3) | st.booleans(),
    values, max_size=5,
)
parameters = st.dictionaries(
    st.sampled_from(SECTION_NAMES) | st.text(max_size=6), section_bodies | values, max_size=4,
)
documents = st.one_of(
    st.builds(lambda p: {"/**": {PARAMS_KEY: p}}, parameters),
    st.builds(lambda n, p: {n: {PARAMS_KEY: p}}, st.text(min_size=1, max_size=8), parameters),
    st.builds(lambda p, q: {"/**": {PARAMS_KEY: p}, "arbiter": {PARAMS_KEY: q}}, parameters, parameters),
    values,
)


def _check_outcome(build: Any) -> Any:
    """Call ``build()``: a result, or a ConfigError that names a field; anything else fails."""
    try:
        return build()
    except ConfigError as error:
        assert isinstance(error.field, str)
        assert str(error).startswith(f"{error.field}: got ")
        return error


def _every_section(flat: dict[str, Any]) -> None:
    for cls, prefix in SECTIONS:
        config = _check_outcome(lambda cls=cls, prefix=prefix: from_flat(cls, flat, prefix))
        if isinstance(config, ConfigError):
            assert config.field.startswith(prefix), config
        else:
            check_fields(config, prefix)  # what was built validates again


RECURSIVE_MAPPING = "/**: {ros__parameters: &a {world: {x: *a}}}"
RECURSIVE_LIST = "/**: {ros__parameters: {world: {takeoff_xy_m: &a [1.0, *a]}}}"
HUGE_INT = "1" + "0" * 400


@settings(FUZZ, max_examples=DOCUMENT_EXAMPLES)
@given(document=documents)
@example(document={"/**": {PARAMS_KEY: {"world": {"seed": 10**400}}}})
@example(document={"/**": {PARAMS_KEY: {"world": {"size_x_m": 10**400}}}})
@example(document={"/**": {PARAMS_KEY: {"world": {"takeoff_xy_m": [10**400, 1.0]}}}})
@example(document={"/**": {PARAMS_KEY: {"world": {"dem_path": "terrain\x00.npy"}}}})
@example(document={"/**": {PARAMS_KEY: {"world": {"dem_path": "x" * 5000}}}})
@example(document={"/**": {PARAMS_KEY: {"radio": {"f_mhz": [[900.0]]}}}})
def test_random_scenario_documents_load_or_name_the_bad_field(tmp_path: Path, document: Any) -> None:
    path = tmp_path / "fuzz.yaml"
    path.write_text(yaml.safe_dump(document, allow_unicode=True), encoding="utf-8")
    scenario = _check_outcome(lambda: load_scenario(path))
    if isinstance(scenario, ConfigError):
        return
    assert all(isinstance(key, str) for key in scenario.flat)
    check_fields(scenario.world, "world.")
    _every_section(scenario.flat)


@settings(FUZZ, max_examples=TEXT_EXAMPLES)
@given(text=st.text(max_size=120) | st.builds(
    lambda head, tail: f"/**:\n  {PARAMS_KEY}:\n    {head}: {tail}\n",
    st.text(max_size=20), st.text(max_size=40),
))
@example(text=RECURSIVE_MAPPING)
@example(text=RECURSIVE_LIST)
@example(text=f"/**: {{{PARAMS_KEY}: {{world: {{seed: {HUGE_INT}}}}}}}")
@example(text=f"/**: {{{PARAMS_KEY}: {{world: {{bs_xy_m: [{HUGE_INT}, 1]}}}}}}")
@example(text="/**: {ros__parameters: {world: {seed: 2020-01-01}}}")
@example(text="? [1, 2]\n: 3\n")
def test_random_text_parses_or_is_refused(text: str) -> None:
    flat = _check_outcome(lambda: parse_parameters(text, "fuzz.yaml"))
    if isinstance(flat, ConfigError):
        return
    assert all(isinstance(key, str) for key in flat)
    _every_section(flat)


flat_values = st.one_of(values, st.tuples(scalars, scalars))


@settings(FUZZ, max_examples=FLAT_EXAMPLES)
@given(
    section=st.sampled_from(SECTIONS),
    names=st.lists(st.sampled_from(FIELD_NAMES) | st.text(max_size=6), max_size=4),
    data=st.data(),
)
def test_from_flat_builds_a_valid_config_or_names_the_field(section, names, data) -> None:
    cls, prefix = section
    flat = {prefix + name: data.draw(flat_values) for name in names}
    config = _check_outcome(lambda: from_flat(cls, flat, prefix))
    if isinstance(config, ConfigError):
        assert config.field.startswith(prefix), config
        return
    check_fields(config, prefix)
    for f in field_specs(cls):
        value = getattr(config, f.name)
        if isinstance(value, float):
            assert math.isfinite(value)


@pytest.mark.parametrize(("cls", "prefix"), SECTIONS)
def test_every_section_builds_from_its_defaults(cls: type, prefix: str) -> None:
    check_fields(from_flat(cls, {}, prefix), prefix)
