"""Search-pattern geometry: IAMSAR expanding square and sector search, boustrophedon lanes."""

from __future__ import annotations

import math

import numpy as np
import pytest
from sar_core.errors import ConfigError
from sar_search.patterns import boustrophedon, expanding_square, sector_search


def _headings_deg(points: list[tuple[float, float]]) -> np.ndarray:
    d = np.diff(np.asarray(points), axis=0)
    return np.degrees(np.arctan2(d[:, 1], d[:, 0]))


def _turns_deg(points: list[tuple[float, float]]) -> np.ndarray:
    """Signed heading change at each inner point, degrees in (-180, 180]; negative = right."""
    h = _headings_deg(points)
    return (np.diff(h) + 180.0) % 360.0 - 180.0


def test_expanding_square_legs_grow_by_one_spacing_every_second_leg_and_turn_right() -> None:
    spacing = 30.0
    points = expanding_square((500.0, 400.0), spacing, extent_m=100.0, first_heading_deg=90.0)
    legs = np.hypot(*np.diff(np.asarray(points), axis=0).T)
    expected = spacing * (np.arange(len(legs)) // 2 + 1)
    np.testing.assert_allclose(legs, expected)
    np.testing.assert_allclose(_turns_deg(points), -90.0)
    assert points[0] == (500.0, 400.0)
    assert _headings_deg(points)[0] == pytest.approx(90.0)


def test_expanding_square_passes_within_half_a_spacing_of_every_point_of_its_extent() -> None:
    spacing, extent = 30.0, 100.0
    points = np.asarray(expanding_square((0.0, 0.0), spacing, extent))
    axis = np.linspace(-extent, extent, 41)
    grid = np.stack(np.meshgrid(axis, axis), -1).reshape(-1, 2)
    a, b = points[:-1], points[1:]
    ab = b - a
    t = np.clip(((grid[:, None, :] - a[None]) * ab[None]).sum(-1) / (ab**2).sum(-1)[None], 0.0, 1.0)
    foot = a[None] + t[..., None] * ab[None]
    nearest = np.hypot(*(grid[:, None, :] - foot).transpose(2, 0, 1)).min(axis=1)
    assert nearest.max() <= spacing / 2.0 + 1e-9


def test_sector_search_is_three_equilateral_triangles_then_a_second_pattern_turned_30_deg_right() -> None:
    datum, radius = (200.0, 300.0), 80.0
    points = sector_search(datum, radius, first_heading_deg=0.0, patterns=2)
    assert len(points) == 1 + 2 * 3 * 3
    legs = np.hypot(*np.diff(np.asarray(points), axis=0).T)
    np.testing.assert_allclose(legs, radius)
    # Every third point is the datum again, and the track goes straight through it.
    for n in range(3, len(points), 3):
        assert points[n] == pytest.approx(datum)
    turns = _turns_deg(points)
    for n, turn in enumerate(turns, start=1):
        if n % 3 == 0 and n != 9:
            assert turn == pytest.approx(0.0, abs=1e-9)  # straight through the datum
        elif n % 3 != 0:
            assert turn == pytest.approx(-120.0)
    headings = _headings_deg(points)
    assert headings[0] == pytest.approx(0.0)
    assert headings[9] == pytest.approx(-30.0)  # the second pattern, 30 deg to the right


def test_boustrophedon_picks_the_direction_of_fewest_turns() -> None:
    xs, ys = np.meshgrid(np.arange(40) * 10.0 + 5.0, np.arange(12) * 10.0 + 5.0, indexing="ij")
    points = np.stack([xs.ravel(), ys.ravel()], 1)
    lanes = boustrophedon(points, 40.0, 10.0, (0.0, 0.0))
    assert lanes.angle_deg == 0.0 and lanes.turns == 2
    tall = boustrophedon(points[:, ::-1], 40.0, 10.0, (0.0, 0.0))
    assert tall.angle_deg == 90.0 and tall.turns == 2
    forced = boustrophedon(points, 40.0, 10.0, (0.0, 0.0), angle_deg=90.0)
    assert forced.turns == 9
    # Flown back and forth from the corner nearest the start.
    assert lanes.segments[0][0] == pytest.approx((5.0, 20.0))
    assert lanes.segments[1][0][0] == pytest.approx(395.0)


def test_pattern_inputs_are_checked() -> None:
    with pytest.raises(ConfigError, match="spacing_m"):
        expanding_square((0.0, 0.0), 0.0, 10.0)
    with pytest.raises(ConfigError, match="radius_m"):
        sector_search((0.0, 0.0), -1.0)
    with pytest.raises(ConfigError, match="spacing_m"):
        boustrophedon(np.zeros((3, 2)), math.nan, 10.0, (0.0, 0.0))
