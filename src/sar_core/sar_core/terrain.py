"""Terrain surfaces: seeded fractal heightmaps and bilinear resampling of elevation grids.

All heightmaps here are indexed ``[i, j]`` with ``i`` along x (east) and ``j`` along y
(north), the same layout as ``World.ground_height_m``; value ``[i, j]`` is the surface
height at the centre of column ``(i, j)``, metres above the region's datum (z = 0).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

# Heights are rounded to this step so that last-bit differences between FFT builds cannot
# move a cell across the surface and change a world's hash.
HEIGHT_QUANTUM_M = 1e-3


def quantize_heights(height_m: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """Heights rounded to ``HEIGHT_QUANTUM_M`` (1 mm), as float64."""
    return np.round(np.asarray(height_m, dtype=np.float64) / HEIGHT_QUANTUM_M) * HEIGHT_QUANTUM_M


def fractal_heightmap(
    shape_xy: tuple[int, int],
    relief_m: float,
    roughness: float,
    rng: np.random.Generator,
) -> npt.NDArray[np.float64]:
    """A fractional-Brownian-motion surface by spectral synthesis, scaled to ``relief_m``.

    Random Fourier coefficients with amplitude ``|f|**-(H + 1)`` (power spectrum
    ``|f|**-(2H + 2)``), Hurst exponent ``H = 1 - roughness``, are transformed back to
    space. The surface is synthesised on a grid twice as large in each direction and
    cropped, so that it does not wrap around at the region's edges.

    Args:
        shape_xy: (nx, ny) number of columns, each >= 1.
        relief_m: max - min of the returned surface, metres, >= 0 (0 gives a flat surface).
        roughness: in [0, 1]; 0 gives smooth rolling hills, 1 a rough, jagged surface.
        rng: the generator that draws the Fourier coefficients (consumed).

    Returns:
        float64 [nx, ny] with minimum 0 and maximum ``relief_m`` (to 1 mm).
    """
    nx, ny = shape_xy
    big_x, big_y = 2 * nx, 2 * ny
    fx = np.fft.fftfreq(big_x)[:, None]
    fy = np.fft.rfftfreq(big_y)[None, :]
    radius = np.hypot(fx, fy)
    hurst = 1.0 - roughness
    amplitude = np.zeros_like(radius)
    nonzero = radius > 0.0
    amplitude[nonzero] = radius[nonzero] ** -(hurst + 1.0)
    coefficients = amplitude * (
        rng.standard_normal(radius.shape) + 1j * rng.standard_normal(radius.shape)
    )
    surface = np.fft.irfft2(coefficients, s=(big_x, big_y))[:nx, :ny]
    span = float(surface.max() - surface.min())
    if relief_m == 0.0 or span == 0.0:
        return np.zeros((nx, ny))
    return quantize_heights((surface - surface.min()) * (relief_m / span))


def resample_bilinear(
    samples: npt.NDArray[np.float64], shape_xy: tuple[int, int]
) -> npt.NDArray[np.float64]:
    """Resample a [mx, my] grid of cell-centred samples onto an [nx, ny] grid of the same extent.

    Both grids cover the same rectangle; sample ``(a, b)`` sits at the centre of its cell,
    ``((a + 0.5) / mx, (b + 0.5) / my)`` in units of the extent, and so does output cell
    ``(i, j)``. Values between sample centres are bilinear; beyond the outermost centres
    they are held constant (edge clamping). Equal shapes return the samples unchanged.

    Args:
        samples: float [mx, my], mx >= 2 and my >= 2, finite.
        shape_xy: (nx, ny) of the output, each >= 1.
    """
    src = np.asarray(samples, dtype=np.float64)
    out = src
    for axis, n_out in enumerate(shape_xy):
        out = _resample_axis(out, axis, n_out)
    return out


def _resample_axis(values: npt.NDArray[np.float64], axis: int, n_out: int) -> npt.NDArray[np.float64]:
    n_in = values.shape[axis]
    if n_in == n_out:
        return values
    # Position of each output centre in input-index units (input centres at 0 .. n_in-1).
    u = np.clip((np.arange(n_out) + 0.5) * (n_in / n_out) - 0.5, 0.0, n_in - 1.0)
    lo = np.minimum(np.floor(u).astype(np.int64), n_in - 2)
    t = u - lo
    shape = [1] * values.ndim
    shape[axis] = n_out
    t = t.reshape(shape)
    return np.take(values, lo, axis=axis) * (1.0 - t) + np.take(values, lo + 1, axis=axis) * t
