"""The field metadata of config dataclasses: validation, flat-dict round trip, error text."""

from __future__ import annotations

from dataclasses import dataclass

import pytest
from sar_core.errors import ConfigError
from sar_core.params import check_fields, from_flat, spec, to_flat


@dataclass(frozen=True)
class Demo:
    rate_hz: float = spec(10.0, "A rate", "Hz", min_value=0.0, min_exclusive=True, max_value=100.0)
    count: int = spec(3, "A count", "", min_value=1)
    mode: str = spec("paper", "A mode", choices=("paper", "safe"))
    flag: bool = spec(False, "A flag")
    path: str = spec("", "A path")
    xy_m: list = spec([1.0, 2.0], "A pair", "m", min_value=0.0, length=2)

    def __post_init__(self) -> None:
        check_fields(self, "demo.")


def test_defaults_are_accepted_and_list_defaults_are_not_shared() -> None:
    a, b = Demo(), Demo()
    a.xy_m.append(3.0)
    assert b.xy_m == [1.0, 2.0]


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"rate_hz": 0.0}, "demo.rate_hz: got 0.0; accepted: a finite number in (0.0, 100.0]"),
        ({"rate_hz": float("nan")}, "demo.rate_hz: got nan; accepted: a finite number in (0.0, 100.0]"),
        ({"rate_hz": "0.3"}, "demo.rate_hz: got '0.3'; accepted: a finite number in (0.0, 100.0]"),
        ({"rate_hz": True}, "demo.rate_hz: got True; accepted: a finite number in (0.0, 100.0]"),
        ({"count": 0}, "demo.count: got 0; accepted: a finite number >= 1"),
        ({"count": 2.5}, "demo.count: got 2.5; accepted: a whole number >= 1"),
        ({"mode": "fast"}, "demo.mode: got 'fast'; accepted: one of paper, safe"),
        ({"flag": 1}, "demo.flag: got 1; accepted: true or false"),
        ({"path": 3}, "demo.path: got 3; accepted: text"),
        ({"xy_m": [1.0]}, "demo.xy_m: got [1.0]; accepted: a list of 2 values, each a finite number >= 0.0"),
        (
            {"xy_m": [1.0, -1.0]},
            "demo.xy_m: got [1.0, -1.0]; accepted: a list of 2 values, each a finite number >= 0.0",
        ),
        ({"xy_m": 4.0}, "demo.xy_m: got 4.0; accepted: a list of 2 values, each a finite number >= 0.0"),
    ],
)
def test_bad_values_name_field_value_and_range(kwargs: dict, message: str) -> None:
    with pytest.raises(ConfigError) as caught:
        Demo(**kwargs)
    assert str(caught.value) == message


def test_flat_round_trip_and_int_to_float() -> None:
    flat = {"demo.rate_hz": 5, "demo.mode": "safe", "other.x": 1}
    demo = from_flat(Demo, flat, "demo.")
    assert demo.rate_hz == 5.0 and isinstance(demo.rate_hz, float)
    assert demo.mode == "safe"
    assert from_flat(Demo, to_flat(demo, "demo."), "demo.") == demo


def test_unknown_key_is_refused() -> None:
    with pytest.raises(ConfigError, match="demo.rte_hz: got 1; accepted: one of demo.rate_hz"):
        from_flat(Demo, {"demo.rte_hz": 1}, "demo.")
