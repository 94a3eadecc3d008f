"""Link budget: received power, RSRP per resource element, thermal noise and SNR, exact values."""

from __future__ import annotations

import math

import pytest
from sar_core.errors import ConfigError
from sar_core.link_budget import noise_power_dbm, received_power_dbm, resource_blocks, rsrp_dbm, snr_db


def test_resource_blocks_of_lte_bandwidths():
    assert [resource_blocks(b) for b in (1.4, 3.0, 5.0, 10.0, 15.0, 20.0)] == [6, 15, 25, 50, 75, 100]


def test_noise_power():
    # -174 dBm/Hz + 10 log10(10e6 Hz) + 9 dB = -174 + 70 + 9 = -95 dBm
    assert noise_power_dbm(10.0, 9.0) == pytest.approx(-95.0)
    # 20 MHz, NF 7: -174 + 73.0103 + 7 = -93.9897 dBm
    assert noise_power_dbm(20.0, 7.0) == pytest.approx(-93.9897, abs=1e-4)


def test_full_budget_exact_values():
    # P_rx = 46 + 8 + 0 - 2 - 120 - 3 = -71 dBm
    p_rx = received_power_dbm(
        46.0, 120.0, bs_gain_dbi=8.0, ue_gain_dbi=0.0, other_losses_db=2.0, shadowing_db=3.0
    )
    assert float(p_rx) == pytest.approx(-71.0)
    # RSRP = -71 - 10 log10(12 * 50) = -71 - 27.7815 = -98.7815 dBm
    assert float(rsrp_dbm(p_rx, 10.0)) == pytest.approx(-71.0 - 10.0 * math.log10(600.0))
    assert float(rsrp_dbm(p_rx, 10.0)) == pytest.approx(-98.7815, abs=1e-4)
    # SNR = -71 - (-95) = 24 dB
    assert float(snr_db(p_rx, 10.0, 9.0)) == pytest.approx(24.0)


def test_snr_equals_rsrp_minus_noise_per_subcarrier_share():
    p_rx = received_power_dbm(32.0, 110.0, 5.0)
    per_re_noise = noise_power_dbm(10.0, 9.0) - 10.0 * math.log10(600.0)
    assert float(snr_db(p_rx, 10.0, 9.0)) == pytest.approx(float(rsrp_dbm(p_rx, 10.0)) - per_re_noise)


def test_vectorised():
    got = received_power_dbm(30.0, [100.0, 110.0], [8.0, -22.0])
    assert got == pytest.approx([-62.0, -102.0])


@pytest.mark.parametrize("bad", [7.0, 0.0, "10"])
def test_unknown_bandwidth(bad):
    expected = "radio.bandwidth_mhz: got .*; accepted: one of 1.4, 3, 5, 10, 15, 20"
    with pytest.raises(ConfigError, match=expected):
        resource_blocks(bad)
