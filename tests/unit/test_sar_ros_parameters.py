"""sar_ros.parameters without a node: descriptors, type coercion and candidate configs."""

from __future__ import annotations

import array
import dataclasses
from dataclasses import dataclass

import pytest
from rclpy.parameter import Parameter
from sar_core.errors import ConfigError
from sar_core.params import check_fields, field_specs, spec
from sar_ros.parameters import (
    ConfigSection,
    candidate_config,
    check_no_unknown_overrides,
    coerce_value,
    descriptor_for,
)


@dataclass(frozen=True)
class DemoConfig:
    speed_mps: float = spec(15.0, "Top speed", "m/s", min_value=0.0, min_exclusive=True, max_value=50.0)
    count: int = spec(3, "How many", min_value=1)
    enabled: bool = spec(True, "Switch")
    mode: str = spec("a", "Mode", choices=("a", "b"))
    path: str = spec("", "A file")
    xy_m: list = spec([1.0, 2.0], "A point", "m", min_value=0.0, length=2)

    def __post_init__(self) -> None:
        check_fields(self, "demo.")
        if self.count > 5 and not self.enabled:
            raise ConfigError("demo.count", self.count, "<= 5 while demo.enabled is false")


FIELDS = {f.name: f for f in field_specs(DemoConfig)}


def test_descriptor_carries_description_units_and_range() -> None:
    d = descriptor_for(FIELDS["speed_mps"])
    assert d.description == "Top speed [m/s]"
    assert d.additional_constraints == "units: m/s; accepted: a finite number in (0.0, 50.0]"
    assert d.dynamic_typing and not d.read_only
    assert descriptor_for(FIELDS["path"], read_only=True).additional_constraints == "free text"
    assert descriptor_for(FIELDS["path"], read_only=True).read_only
    assert descriptor_for(FIELDS["mode"]).additional_constraints == "accepted: one of a, b"


@pytest.mark.parametrize(
    ("name", "value", "expected"),
    [
        ("speed_mps", 60, 60.0),
        ("speed_mps", 2.5, 2.5),
        ("count", 4, 4),
        ("enabled", False, False),
        ("mode", "b", "b"),
        ("xy_m", array.array("d", [3.0, 4.0]), [3.0, 4.0]),
        ("xy_m", [3, 4], [3.0, 4.0]),
        ("xy_m", (3.0, 4.0), [3.0, 4.0]),
    ],
)
def test_coerce_accepts_compatible_values(name: str, value: object, expected: object) -> None:
    result = coerce_value("demo." + name, value, FIELDS[name])
    assert result == expected
    assert type(result) is type(expected)


@pytest.mark.parametrize(
    ("name", "value"),
    [
        ("speed_mps", "fast"),
        ("speed_mps", True),
        ("count", 2.0),
        ("count", True),
        ("enabled", 1),
        ("mode", 3),
        ("path", 1.0),
        ("xy_m", 3.0),
        ("xy_m", ["a", "b"]),
    ],
)
def test_coerce_refuses_wrong_types_naming_the_field(name: str, value: object) -> None:
    with pytest.raises(ConfigError, match=f"^demo.{name}: got "):
        coerce_value("demo." + name, value, FIELDS[name])


def test_candidate_applies_changes_and_keeps_the_rest() -> None:
    current = DemoConfig()
    new = candidate_config(current, "demo.", {"demo.speed_mps": 10, "demo.xy_m": [5, 6]})
    assert new == dataclasses.replace(current, speed_mps=10.0, xy_m=[5.0, 6.0])
    assert current.speed_mps == 15.0


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"demo.speed_mps": -1.0}, "demo.speed_mps: got -1.0; accepted: a finite number in (0.0, 50.0]"),
        ({"demo.speed_mps": 0.0}, "demo.speed_mps: got 0.0; accepted: a finite number in (0.0, 50.0]"),
        ({"demo.mode": "c"}, "demo.mode: got 'c'; accepted: one of a, b"),
        ({"demo.xy_m": [1.0]}, "demo.xy_m: got [1.0]; accepted: a list of 2 values"),
        (
            {"demo.count": 6, "demo.enabled": False},
            "demo.count: got 6; accepted: <= 5 while demo.enabled is false",
        ),
        ({"demo.nope": 1}, "demo.nope: got 1; accepted: one of demo.speed_mps"),
    ],
)
def test_candidate_refuses_with_the_config_error_text(changes: dict, message: str) -> None:
    with pytest.raises(ConfigError) as err:
        candidate_config(DemoConfig(), "demo.", changes)
    assert str(err.value).startswith(message)


class _StartedWith:
    """Stands in for a node: what rclpy keeps of its --params-file / -p overrides, and its warnings."""

    def __init__(self, **overrides: object) -> None:
        dotted = {name.replace("__", "."): value for name, value in overrides.items()}
        self._parameter_overrides = {name: Parameter(name, value=value) for name, value in dotted.items()}
        self.warnings: list[str] = []

    def get_logger(self) -> _StartedWith:
        return self

    def warning(self, message: str) -> None:
        self.warnings.append(message)


def test_an_override_naming_no_field_of_a_section_is_refused_with_a_suggestion() -> None:
    sections = [ConfigSection(DemoConfig, "demo.")]
    with pytest.raises(ConfigError, match=r"^demo.sped_mps: got 3.0; accepted: a parameter of demo.\* "
                                          r"\(did you mean demo.speed_mps\?\); the section has demo.count, "):
        check_no_unknown_overrides(_StartedWith(demo__sped_mps=3.0), sections)  # type: ignore[arg-type]


def test_overrides_of_fields_and_of_the_projects_other_sections_are_left_alone() -> None:
    node = _StartedWith(world__speed_mps=3.0, use_sim_time=True, sim__anything=1, qos_overrides__x=2)
    check_no_unknown_overrides(node, [ConfigSection(DemoConfig, "world.")])  # type: ignore[arg-type]
    assert node.warnings == []


def test_a_section_of_no_node_is_warned_about_with_a_suggestion() -> None:
    node = _StartedWith(strategc__gamma=0.9, demo__speed_mps=3.0)
    check_no_unknown_overrides(node, [ConfigSection(DemoConfig, "demo.")])  # type: ignore[arg-type]
    assert len(node.warnings) == 2 and node.warnings[1].startswith(
        "parameter strategc.gamma is ignored: not a key of one of the sections world, radio, strategic,"
    )
    assert node.warnings[1].endswith("(did you mean strategic?)")
