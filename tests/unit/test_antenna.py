"""TR 38.901 Table 7.3-1 sector element: table values, downtilt, best sector, side lobes above the mast."""

from __future__ import annotations

import numpy as np
import pytest
from sar_core.antenna import (
    angles_to_deg,
    best_sector_gain_dbi,
    element_gain_dbi,
    horizontal_attenuation_db,
    site_gain_dbi,
    vertical_attenuation_db,
)

SECTORS = (30.0, 150.0, 270.0)


@pytest.mark.parametrize(
    "zenith_deg, tilt_deg, expected_db",
    [
        (90.0, 0.0, 0.0),             # boresight
        (90.0 + 32.5, 0.0, -3.0),     # half the 3 dB beamwidth: -12 * 0.5^2 = -3 dB
        (90.0 + 65.0, 0.0, -12.0),    # a full beamwidth: -12 dB
        (96.0, 6.0, 0.0),             # the downtilted peak
        (90.0, 6.0, -12.0 * (6.0 / 65.0) ** 2),  # horizon with 6 deg tilt: -0.1022 dB
        (0.0, 6.0, -12.0 * (96.0 / 65.0) ** 2),  # straight up: -26.1757 dB
        (0.0, 20.0, -30.0),           # beyond 65 sqrt(2.5) = 102.8 deg off the peak: clipped at SLA_V
    ],
)
def test_vertical_cut(zenith_deg, tilt_deg, expected_db):
    assert float(vertical_attenuation_db(zenith_deg, tilt_deg)) == pytest.approx(expected_db, abs=1e-9)


@pytest.mark.parametrize(
    "phi_deg, expected_db",
    [(0.0, 0.0), (32.5, -3.0), (-32.5, -3.0), (65.0, -12.0), (180.0, -30.0), (360.0 + 32.5, -3.0)],
)
def test_horizontal_cut(phi_deg, expected_db):
    assert float(horizontal_attenuation_db(phi_deg)) == pytest.approx(expected_db, abs=1e-9)


def test_element_gain_table():
    assert float(element_gain_dbi(96.0, 0.0, 6.0)) == pytest.approx(8.0)          # G_max
    assert float(element_gain_dbi(96.0 + 32.5, 32.5, 6.0)) == pytest.approx(2.0)   # 8 - 3 - 3
    assert float(element_gain_dbi(96.0 + 65.0, 65.0, 6.0)) == pytest.approx(-16.0)  # 8 - 24
    assert float(element_gain_dbi(0.0, 0.0, 6.0)) == pytest.approx(8.0 - 26.1757, abs=1e-4)  # zenith
    assert float(element_gain_dbi(0.0, 40.0, 6.0)) == pytest.approx(-22.0)         # 8 - A_max 30
    assert float(element_gain_dbi(96.0, 180.0, 6.0)) == pytest.approx(-22.0)       # back lobe


def test_angles_from_the_antenna():
    points = [[100.0, 0.0, 60.0], [0.0, 0.0, 160.0], [0.0, -10.0, 50.0]]
    zenith, azimuth = angles_to_deg([0.0, 0.0, 60.0], points)
    assert zenith == pytest.approx([90.0, 0.0, 135.0])
    assert azimuth == pytest.approx([0.0, 0.0, -90.0])
    zenith, azimuth = angles_to_deg([1.0, 2.0, 3.0], [1.0, 2.0, 3.0])
    assert (float(zenith), float(azimuth)) == (90.0, 0.0)


def test_best_sector_serves_each_direction():
    # On a sector boresight the UAV gets the full gain; halfway between two sectors (60 deg off
    # both) it gets 8 - 12 (60/65)^2 = -2.2249 dBi plus the tilt loss at the horizon.
    tilt_loss = 12.0 * (6.0 / 65.0) ** 2
    got = best_sector_gain_dbi(90.0, [30.0, 150.0, -90.0, 90.0], SECTORS, 6.0)
    assert got[:3] == pytest.approx([8.0 - tilt_loss] * 3)
    assert float(got[3]) == pytest.approx(8.0 - 12.0 * (60.0 / 65.0) ** 2 - tilt_loss)


def test_uav_high_above_the_mast_sees_side_lobes():
    bs = np.array([500.0, 500.0, 60.0])
    above = site_gain_dbi(bs, [[505.0, 505.0, 95.0], [500.0, 500.0, 100.0]], SECTORS, 6.0)
    far = site_gain_dbi(bs, [[500.0 + 500.0 * np.cos(np.radians(30.0)), 500.0 + 250.0, 8.0]], SECTORS, 6.0)
    assert np.all(above <= -12.0)  # 20 dB or more below the 8 dBi peak
    # Straight up: A_V = -26.1757 dB, A_H = -12 (30/65)^2 = -2.5562 dB off the 30 deg sector: -20.7319 dBi.
    assert float(above[1]) == pytest.approx(-20.7319, abs=1e-4)
    assert float(far[0]) > 7.0
