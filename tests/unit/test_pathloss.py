"""Path-loss models: hand-computed values, the failure of literal COST-231 at UAV heights, the registry."""

from __future__ import annotations

import math

import numpy as np
import pytest
from sar_core.errors import ConfigError
from sar_core.pathloss import (
    MODEL_NAMES,
    cost231_alpha_db,
    cost231_hata_clamped_db,
    cost231_hata_db,
    cost231_validity_warnings,
    free_space_db,
    get_model,
    rma_av_sigma_db,
    tr36777_rma_av_los_db,
    tr36777_rma_av_nlos_db,
    tr36777_uma_av_los_db,
    tr36777_uma_av_nlos_db,
    tr38901_rma_los_db,
    tr38901_rma_nlos_db,
    tr38901_uma_los_db,
    tr38901_uma_nlos_db,
    uma_av_sigma_db,
)

# ----------------------------------------------------------------- COST-231 Hata, the paper's Eq. (2)-(3)
# L = 46.3 + 33.9 log f - 13.82 log hB - alpha + (44.9 - 6.55 log hB) log d + Cm
# alpha = (1.1 log f - 0.7) hR - (1.56 log f - 0.8)
HATA_CASES = [
    # 900 MHz, hB 60 m, hR 1.5 m, d 0.1 km (the issue's example):
    #   log 900 = 2.954243; 33.9 * 2.954243 = 100.1488; log 60 = 1.778151; 13.82 * 1.778151 = 24.5741
    #   alpha = (3.249667 - 0.7) * 1.5 - (4.608619 - 0.8) = 3.824501 - 3.808619 = 0.0159
    #   (44.9 - 6.55 * 1.778151) * log 0.1 = 33.2531 * -1 = -33.2531
    #   L = 46.3 + 100.1488 - 24.5741 - 0.0159 - 33.2531 = 88.6057
    (900.0, 60.0, 1.5, 0.1, 0.0, 88.6057),
    # 1800 MHz, hB 30 m, hR 1.5 m, d 1 km:
    #   33.9 * log 1800 (3.255273) = 110.3537; 13.82 * log 30 (1.477121) = 20.4138
    #   alpha = (3.580800 - 0.7) * 1.5 - (5.078226 - 0.8) = 4.321200 - 4.278226 = 0.0430; log 1 = 0
    #   L = 46.3 + 110.3537 - 20.4138 - 0.0430 = 136.1969
    (1800.0, 30.0, 1.5, 1.0, 0.0, 136.1969),
    # 2100 MHz, hB 60 m, hR 10 m, d 2 km, Cm 3 dB:
    #   33.9 * log 2100 (3.322219) = 112.6232; 13.82 * log 60 = 24.5741
    #   alpha = (3.654441 - 0.7) * 10 - (5.182662 - 0.8) = 29.5444 - 4.3827 = 25.1618
    #   33.2531 * log 2 (0.301030) = 10.0102
    #   L = 46.3 + 112.6232 - 24.5741 - 25.1618 + 10.0102 + 3 = 122.1975
    (2100.0, 60.0, 10.0, 2.0, 3.0, 122.1975),
    # 900 MHz, hB 60 m, hR 100 m, d 1 km: alpha = 2.549667 * 100 - 3.808619 = 251.1581
    #   L = 46.3 + 100.1488 - 24.5741 - 251.1581 + 0 = -129.2834 (negative: meaningless)
    (900.0, 60.0, 100.0, 1.0, 0.0, -129.2834),
]


@pytest.mark.parametrize("f_mhz, h_b_m, h_r_m, d_km, c_m_db, expected_db", HATA_CASES)
def test_cost231_matches_hand_computed_values(f_mhz, h_b_m, h_r_m, d_km, c_m_db, expected_db):
    assert float(cost231_hata_db(f_mhz, h_b_m, h_r_m, d_km, c_m_db)) == pytest.approx(expected_db, abs=0.05)


def test_cost231_issue_example_is_88_6_db():
    assert float(cost231_hata_db(900.0, 60.0, 1.5, 0.1)) == pytest.approx(88.6, abs=0.05)


def test_cost231_is_vectorised():
    got = cost231_hata_db(np.array([900.0, 1800.0]), 60.0, 1.5, np.array([[0.1], [1.0]]))
    assert got.shape == (2, 2)
    assert got[0, 0] == pytest.approx(88.6057, abs=1e-3)


def test_literal_cost231_falls_2_5_to_3_db_per_metre_of_uav_height():
    slopes = [float(cost231_alpha_db(f, 11.0) - cost231_alpha_db(f, 10.0)) for f in (900.0, 1800.0, 2100.0)]
    # d alpha / d hR = 1.1 log f - 0.7: 2.55 (900), 2.88 (1800), 2.95 (2100) dB per metre.
    assert slopes == pytest.approx([2.5497, 2.8808, 2.9544], abs=1e-3)
    heights = np.arange(1.0, 101.0)
    loss = cost231_hata_db(900.0, 60.0, heights, 1.0)
    assert np.all(np.diff(loss) == pytest.approx(-2.5497, abs=1e-3))


@pytest.mark.parametrize("f_mhz", [900.0, 1800.0, 2100.0])
def test_literal_cost231_drops_below_free_space_above_about_10_m(f_mhz):
    heights = np.arange(1.0, 101.0)
    d3d_m = np.hypot(1000.0, heights - 60.0)
    below = cost231_hata_db(f_mhz, 60.0, heights, d3d_m / 1000.0) < free_space_db(f_mhz, d3d_m)
    first_below_m = heights[np.argmax(below)]
    assert 10.0 <= first_below_m <= 15.0
    assert np.all(below[heights >= first_below_m])


@pytest.mark.parametrize("f_mhz", [900.0, 1800.0, 2100.0])
def test_literal_cost231_is_negative_above_40_to_50_m(f_mhz):
    heights = np.arange(1.0, 101.0)
    loss = cost231_hata_db(f_mhz, 60.0, heights, 1.0)
    first_negative_m = heights[np.argmax(loss < 0)]
    assert 40.0 <= first_negative_m <= 50.0


def test_literal_cost231_at_100_m_is_minus_129_db():
    assert float(cost231_hata_db(900.0, 60.0, 100.0, 1.0)) == pytest.approx(-129.28, abs=0.05)


def test_validity_warnings_name_each_exceeded_input():
    assert cost231_validity_warnings(1800.0, 60.0, 5.0, 2.0) == []
    notes = cost231_validity_warnings(900.0, 20.0, [1.5, 100.0], 0.1)
    assert len(notes) == 4
    assert notes[0].startswith("f 900 MHz outside") and "[1500, 2000] MHz" in notes[0]
    assert notes[1].startswith("hB 20 m outside") and "[30, 200] m" in notes[1]
    assert notes[2].startswith("hR 100 m outside") and "[1, 10] m" in notes[2]
    assert notes[3].startswith("d 0.1 km outside") and "[1, 20] km" in notes[3]


def test_clamped_cost231_clamps_height_and_floors_at_free_space():
    d3d_m = np.hypot(1000.0, 100.0 - 60.0)
    # A UAV at 100 m is treated like a 10 m mobile (d on the 3-D distance).
    expected = float(cost231_hata_db(900.0, 60.0, 10.0, d3d_m / 1000.0))
    assert float(cost231_hata_clamped_db(900.0, d3d_m, 60.0, 100.0)) == pytest.approx(expected, abs=1e-9)
    # Close to the mast the Hata law falls below free space, and the floor takes over.
    near_m = 30.0
    assert float(cost231_hata_clamped_db(900.0, near_m, 60.0, 10.0)) == pytest.approx(
        float(free_space_db(900.0, near_m)), abs=1e-9
    )
    heights = np.arange(1.0, 101.0)
    d3d = np.hypot(700.0, heights - 60.0)
    assert np.all(cost231_hata_clamped_db(2100.0, d3d, 60.0, heights) >= free_space_db(2100.0, d3d))


def test_free_space_hand_value():
    # 20 log10(4 pi * 1000 m * 900e6 Hz / 299792458 m/s) = 20 log10(37725.0) = 91.5326 dB
    assert float(free_space_db(900.0, 1000.0)) == pytest.approx(91.5326, abs=1e-3)


# ------------------------------------------------- TR 36.777 Table B-2 / TR 38.901 Table 7.4.1-1


def test_uma_av_aerial_formulas():
    # LoS, hUT 50 m > 22.5 m, d3D 500 m: 28 + 22 log10(500) + 20 log10(2.1) = 28 + 59.3773 + 6.4444 = 93.8217
    assert float(tr36777_uma_av_los_db(2100.0, 500.0, 500.0, 60.0, 50.0)) == pytest.approx(93.8217, abs=1e-3)
    # NLoS: -17.5 + (46 - 7 log10 50) log10 500 + 20 log10(40 pi 2.1 / 3)
    #     = -17.5 + (46 - 11.8927) * 2.69897 + 38.8855 = 113.4405
    got = float(tr36777_uma_av_nlos_db(2100.0, 500.0, 500.0, 60.0, 50.0))
    assert got == pytest.approx(113.4405, abs=1e-3)


def test_rma_av_aerial_formulas():
    # LoS, hUT 40 m > 10 m: max(23.9 - 1.8 log10 40, 20) log10 300 + 20 log10(40 pi 0.9 / 3)
    #     = 21.0163 * 2.47712 + 31.5310 = 83.5865
    assert float(tr36777_rma_av_los_db(900.0, 300.0, 300.0, 60.0, 40.0)) == pytest.approx(83.5865, abs=1e-3)
    # NLoS: max(LoS, -12 + (35 - 5.3 log10 40) log10 300 + 31.5310)
    #     = -12 + 26.5091 * 2.47712 + 31.5310 = 85.1928
    assert float(tr36777_rma_av_nlos_db(900.0, 300.0, 300.0, 60.0, 40.0)) == pytest.approx(85.1928, abs=1e-3)


def test_uma_terrestrial_below_22_5_m():
    d3d = math.hypot(200.0, 50.0)  # 206.155 m; d'BP = 4 * 59 * 9 * 1.8e9 / 3e8 = 12744 m > d2D: PL1
    # PL1 = 28 + 22 log10(206.155) + 20 log10(1.8) = 28 + 50.9059 + 5.1055 = 84.0114... (exact 84.0177)
    assert float(tr38901_uma_los_db(1800.0, 200.0, d3d, 60.0, 10.0)) == pytest.approx(84.0177, abs=1e-3)
    assert float(tr36777_uma_av_los_db(1800.0, 200.0, d3d, 60.0, 10.0)) == pytest.approx(84.0177, abs=1e-3)
    # NLoS' = 13.54 + 39.08 log10(206.155) + 20 log10(1.8) - 0.6 (10 - 1.5) = 103.9842
    assert float(tr38901_uma_nlos_db(1800.0, 200.0, d3d, 60.0, 10.0)) == pytest.approx(103.9842, abs=1e-3)
    assert float(tr36777_uma_av_nlos_db(1800.0, 200.0, d3d, 60.0, 10.0)) == pytest.approx(103.9842, abs=1e-3)


def test_uma_terrestrial_beyond_breakpoint():
    # hUT 2 m: d'BP = 4 * 59 * 1 * 0.9e9 / 3e8 = 708 m < d2D 1000 m: PL2
    # = 28 + 40 log10(1001.68) + 20 log10(0.9) - 9 log10(708^2 + 58^2) = 28 + 120.0291 - 0.9151 - 51.3268
    d3d = math.hypot(1000.0, 58.0)
    assert float(tr38901_uma_los_db(900.0, 1000.0, d3d, 60.0, 2.0)) == pytest.approx(95.7873, abs=1e-3)


def test_rma_terrestrial_below_10_m():
    d3d = math.hypot(300.0, 55.0)  # 305 m; dBP = 2 pi 60 * 5 * 0.9e9 / 3e8 = 5655 m: PL1
    # PL1 = 20 log10(40 pi 305 0.9 / 3) + min(0.03 * 5^1.72, 10) log10 305 - min(0.044 * 5^1.72, 14.77)
    #       + 0.002 log10(5) 305 = 81.2166 + 0.4779 * 2.4843 - 0.7009 + 0.4263 = 82.1253
    assert float(tr38901_rma_los_db(900.0, 300.0, d3d, 60.0, 5.0)) == pytest.approx(82.1253, abs=1e-3)
    # NLoS' = 161.04 - 7.1 log 20 + 7.5 log 5 - (24.37 - 3.7 (5/60)^2) log 60
    #         + (43.42 - 3.1 log 60)(log 305 - 3) + 20 log 0.9 - (3.2 (log 58.75)^2 - 4.97) = 88.2489
    assert float(tr38901_rma_nlos_db(900.0, 300.0, d3d, 60.0, 5.0)) == pytest.approx(88.2489, abs=1e-3)
    assert float(tr36777_rma_av_nlos_db(900.0, 300.0, d3d, 60.0, 5.0)) == pytest.approx(88.2489, abs=1e-3)


def test_nlos_is_never_below_los():
    heights = np.arange(1.5, 300.0, 3.5)
    for d2d in (5.0, 50.0, 500.0, 3000.0):
        d3d = np.hypot(d2d, heights - 60.0)
        for los_fn, nlos_fn in ((tr36777_uma_av_los_db, tr36777_uma_av_nlos_db),
                                (tr36777_rma_av_los_db, tr36777_rma_av_nlos_db)):
            assert np.all(nlos_fn(2100.0, d2d, d3d, 60.0, heights) >= los_fn(2100.0, d2d, d3d, 60.0, heights))


def test_shadow_sigmas_follow_table_b3():
    assert uma_av_sigma_db([10.0, 100.0], [True, True]) == pytest.approx([4.0, 4.64 * math.exp(-0.66)])
    assert uma_av_sigma_db([10.0, 100.0], [False, False]) == pytest.approx([6.0, 6.0])
    assert rma_av_sigma_db([5.0, 100.0], [True, True]) == pytest.approx([4.0, 4.2 * math.exp(-0.46)])
    assert rma_av_sigma_db([5.0, 100.0], [False, False]) == pytest.approx([8.0, 6.0])


# ----------------------------------------------------------------- registry


def test_registry_holds_the_required_models():
    required = ("cost231-hata", "cost231-hata-clamped", "tr36777-uma-av-los", "tr36777-uma-av-nlos",
                "tr36777-rma-av-los", "tr36777-rma-av-nlos", "tr36777-uma-av", "tr36777-rma-av", "free-space")
    for name in required:
        assert name in MODEL_NAMES
        assert get_model(name).name == name


def test_combined_model_picks_by_los_mask():
    model = get_model("tr36777-uma-av")
    got = model.pathloss_db(2100.0, [500.0, 500.0], [500.0, 500.0], 60.0, [50.0, 50.0], [True, False])
    assert got == pytest.approx([93.8217, 113.4405], abs=1e-3)
    assert model.uses_los and not get_model("tr36777-uma-av-los").uses_los
    sigma = model.shadow_sigma_db([50.0, 50.0], [True, False])
    assert sigma == pytest.approx([4.64 * math.exp(-0.33), 6.0])


def test_single_condition_models_ignore_the_mask():
    model = get_model("tr36777-rma-av-nlos")
    los = model.pathloss_db(900.0, 300.0, 300.0, 60.0, 40.0, True)
    nlos = model.pathloss_db(900.0, 300.0, 300.0, 60.0, 40.0, False)
    assert float(los) == float(nlos) == pytest.approx(85.1928, abs=1e-3)


def test_model_warnings():
    assert get_model("cost231-hata").validity_warnings(1800.0, 2000.0, 2000.0, 60.0, 5.0) == []
    notes = get_model("cost231-hata-clamped").validity_warnings(900.0, 500.0, 500.0, 60.0, 50.0)
    assert len(notes) == 3 and all("clamped" in n for n in notes)
    assert get_model("tr36777-uma-av").validity_warnings(900.0, 500.0, 500.0, 60.0, 50.0) == []
    notes = get_model("tr36777-uma-av").validity_warnings(900.0, 5000.0, 5000.0, 60.0, 400.0)
    assert [n.split()[0] for n in notes] == ["hUT", "d2D"]


def test_unknown_model_lists_the_names():
    expected = "radio.model: got 'nope'; accepted: one of free-space, cost231-hata, cost231-hata-clamped"
    with pytest.raises(ConfigError, match=expected):
        get_model("nope")


@pytest.mark.parametrize("bad", [0.0, -5.0, float("nan"), float("inf")])
def test_non_positive_or_non_finite_inputs_are_refused(bad):
    with pytest.raises(ConfigError, match="f_mhz"):
        free_space_db(bad, 100.0)
    with pytest.raises(ConfigError, match="d_km"):
        cost231_hata_db(900.0, 60.0, 1.5, bad)
    with pytest.raises(ConfigError, match="h_bs_m"):
        cost231_hata_db(900.0, bad, 1.5, 1.0)
