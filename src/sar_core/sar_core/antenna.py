"""Base-station sector antenna: the 3GPP TR 38.901 Table 7.3-1 element pattern.

One element per sector, with electrical downtilt; a site has several sectors (three by
default) and a UAV is served by the sector that gives it the highest gain. Angles:

* zenith angle theta: 0 deg straight up, 90 deg at the horizon, 180 deg straight down;
* azimuth phi: ENU, counter-clockwise from east (+x), like a ROS yaw, in degrees;
* downtilt: positive tilts the main lobe below the horizon.

Table 7.3-1 (with the downtilt applied as a shift of the vertical cut, as in TR 36.814 Table
A.2.1.1-2):

    A_V(theta) = -min(12 ((theta - 90 - tilt) / theta_3dB)^2, SLA_V)
    A_H(phi)   = -min(12 (phi / phi_3dB)^2, A_max)
    A(theta, phi) = G_max - min(-(A_V + A_H), A_max)

with theta_3dB = phi_3dB = 65 deg, SLA_V = 30 dB, A_max = 30 dB, G_max = 8 dBi. A UAV high
above the mast therefore sees the -30 dB side-lobe floor (-22 dBi).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class ElementPattern:
    """The TR 38.901 Table 7.3-1 element parameters (defaults are the table's values)."""

    theta_3db_deg: float = 65.0
    phi_3db_deg: float = 65.0
    sla_v_db: float = 30.0
    a_max_db: float = 30.0
    g_max_dbi: float = 8.0


TR38901_ELEMENT = ElementPattern()


def vertical_attenuation_db(
    zenith_deg: npt.ArrayLike, downtilt_deg: float, pattern: ElementPattern = TR38901_ELEMENT
) -> FloatArray:
    """A_V: the vertical-cut gain relative to the peak, dB (<= 0)."""
    t = (np.asarray(zenith_deg, dtype=np.float64) - 90.0 - downtilt_deg) / pattern.theta_3db_deg
    return -np.minimum(12.0 * t**2, pattern.sla_v_db)


def horizontal_attenuation_db(
    azimuth_off_boresight_deg: npt.ArrayLike, pattern: ElementPattern = TR38901_ELEMENT
) -> FloatArray:
    """A_H: the horizontal-cut gain relative to the peak, dB (<= 0); the angle is wrapped to [-180, 180)."""
    phi = (np.asarray(azimuth_off_boresight_deg, dtype=np.float64) + 180.0) % 360.0 - 180.0
    return -np.minimum(12.0 * (phi / pattern.phi_3db_deg) ** 2, pattern.a_max_db)


def element_gain_dbi(
    zenith_deg: npt.ArrayLike,
    azimuth_off_boresight_deg: npt.ArrayLike,
    downtilt_deg: float,
    pattern: ElementPattern = TR38901_ELEMENT,
) -> FloatArray:
    """Element gain towards (theta, phi) in dBi: G_max - min(-(A_V + A_H), A_max)."""
    a_v = vertical_attenuation_db(zenith_deg, downtilt_deg, pattern)
    a_h = horizontal_attenuation_db(azimuth_off_boresight_deg, pattern)
    return pattern.g_max_dbi - np.minimum(-(a_v + a_h), pattern.a_max_db)


def angles_to_deg(
    bs_position_m: npt.ArrayLike, points_m: npt.ArrayLike
) -> tuple[FloatArray, FloatArray]:
    """Zenith and ENU azimuth (deg) of each point [..., 3] seen from the antenna at ``bs_position_m``.

    A point exactly at the antenna gets zenith 90 deg and azimuth 0 deg.
    """
    delta = np.asarray(points_m, dtype=np.float64) - np.asarray(bs_position_m, dtype=np.float64)
    horizontal = np.hypot(delta[..., 0], delta[..., 1])
    zenith = np.degrees(np.arctan2(horizontal, delta[..., 2]))
    zenith = np.where((horizontal == 0.0) & (delta[..., 2] == 0.0), 90.0, zenith)
    azimuth = np.degrees(np.arctan2(delta[..., 1], delta[..., 0]))
    return zenith, azimuth


def best_sector_gain_dbi(
    zenith_deg: npt.ArrayLike,
    azimuth_deg: npt.ArrayLike,
    sector_azimuths_deg: Sequence[float],
    downtilt_deg: float,
    pattern: ElementPattern = TR38901_ELEMENT,
) -> FloatArray:
    """Gain of the best-serving sector towards each direction, dBi.

    ``sector_azimuths_deg`` are the sector boresights (ENU, counter-clockwise from east).
    """
    zenith = np.asarray(zenith_deg, dtype=np.float64)
    azimuth = np.asarray(azimuth_deg, dtype=np.float64)
    best = np.full(np.broadcast(zenith, azimuth).shape, -np.inf)
    for boresight in sector_azimuths_deg:
        best = np.maximum(best, element_gain_dbi(zenith, azimuth - boresight, downtilt_deg, pattern))
    return best


def site_gain_dbi(
    bs_position_m: npt.ArrayLike,
    points_m: npt.ArrayLike,
    sector_azimuths_deg: Sequence[float],
    downtilt_deg: float,
    pattern: ElementPattern = TR38901_ELEMENT,
) -> FloatArray:
    """Best-sector gain (dBi) of the site at ``bs_position_m`` towards each point [..., 3]."""
    zenith, azimuth = angles_to_deg(bs_position_m, points_m)
    return best_sector_gain_dbi(zenith, azimuth, sector_azimuths_deg, downtilt_deg, pattern)
