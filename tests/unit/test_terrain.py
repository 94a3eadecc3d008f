"""Terrain: fractal synthesis and bilinear resampling, with exact values."""

from __future__ import annotations

import numpy as np
import pytest
from sar_core.terrain import fractal_heightmap, quantize_heights, resample_bilinear


def test_fractal_heightmap_spans_the_relief_and_is_seeded() -> None:
    first = fractal_heightmap((30, 20), 25.0, 0.3, np.random.default_rng(5))
    again = fractal_heightmap((30, 20), 25.0, 0.3, np.random.default_rng(5))
    other = fractal_heightmap((30, 20), 25.0, 0.3, np.random.default_rng(6))
    assert first.shape == (30, 20) and first.dtype == np.float64
    assert first.min() == 0.0 and first.max() == pytest.approx(25.0, abs=1e-9)
    assert first.tobytes() == again.tobytes()
    assert not np.array_equal(first, other)


def test_fractal_heights_are_whole_millimetres() -> None:
    heights = fractal_heightmap((16, 16), 20.0, 0.5, np.random.default_rng(1))
    assert np.allclose(heights * 1000.0, np.round(heights * 1000.0), atol=1e-6)


def test_zero_relief_is_flat() -> None:
    assert np.all(fractal_heightmap((8, 4), 0.0, 0.3, np.random.default_rng(1)) == 0.0)


def test_quantize_heights_rounds_to_the_millimetre() -> None:
    assert quantize_heights([1.23449, 1.2346, -0.0004]).tolist() == [1.234, 1.235, 0.0]


def test_upsampling_two_by_two_is_bilinear_with_clamped_edges() -> None:
    # Output centres fall at input positions -0.25 (clamped to 0), 0.25, 0.75, 1.25 (clamped to 1).
    samples = np.array([[0.0, 10.0], [20.0, 30.0]])
    along_x = np.array([0.0, 5.0, 15.0, 20.0])
    along_y = np.array([0.0, 2.5, 7.5, 10.0])
    assert np.array_equal(resample_bilinear(samples, (4, 4)), along_x[:, None] + along_y[None, :])


def test_downsampling_averages_neighbour_pairs() -> None:
    samples = np.arange(8.0).reshape(4, 2)
    # x: 4 -> 2 puts the output centres at input positions 0.5 and 2.5; y: 2 -> 1 at 0.5.
    assert resample_bilinear(samples, (2, 1)).tolist() == [[1.5], [5.5]]


def test_equal_shapes_return_the_samples_unchanged() -> None:
    samples = np.random.default_rng(0).uniform(0.0, 50.0, size=(5, 7))
    assert np.array_equal(resample_bilinear(samples, (5, 7)), samples)


def test_a_plane_is_reproduced_exactly_between_the_outer_centres() -> None:
    x, y = np.meshgrid(np.arange(4.0), np.arange(3.0), indexing="ij")
    plane = 2.0 * x + 3.0 * y
    out = resample_bilinear(plane, (8, 6))
    # Interior output centres (not clamped) lie on the same plane, in input-index units.
    u = (np.arange(8) + 0.5) * 0.5 - 0.5
    v = (np.arange(6) + 0.5) * 0.5 - 0.5
    expected = 2.0 * u[:, None] + 3.0 * v[None, :]
    assert np.allclose(out[1:-1, 1:-1], expected[1:-1, 1:-1], atol=1e-12)
