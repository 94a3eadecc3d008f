"""Radio map: exact per-cell link budget on hand-built worlds, NLoS behind walls, measurements,
configuration errors, and the calibrated outage shares of the three paper scenarios."""

from __future__ import annotations

import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest
from sar_core.antenna import site_gain_dbi
from sar_core.errors import ConfigError
from sar_core.grid import Grid, GridConfig
from sar_core.link_budget import noise_power_dbm
from sar_core.params import from_flat
from sar_core.pathloss import free_space_db, get_model
from sar_core.radio_map import (
    RadioConfig,
    cell_link,
    compute_radio_arrays,
    compute_radio_map,
    fading_db,
    flyable_mask,
    measure,
)
from sar_core.scenario import load_scenario
from sar_core.world import build_world

GRID = Grid(GridConfig(size_x_m=200.0, size_y_m=100.0, max_altitude_m=50.0, cell_size_m=10.0))
BS_M = np.array([55.0, 55.0, 30.0])


def small_world(occupied: np.ndarray | None = None) -> SimpleNamespace:
    occ = np.zeros(GRID.shape, dtype=bool) if occupied is None else occupied
    ground = np.zeros(GRID.shape[:2])
    return SimpleNamespace(grid=GRID, occupied=occ, ground_height_m=ground, bs_position_m=BS_M)


def quiet(**changes) -> RadioConfig:
    return RadioConfig(shadowing=False, **changes)


def test_defaults_are_valid_and_documented():
    radio = RadioConfig()
    assert radio.model == "tr36777-uma-av"
    assert (radio.snr_threshold_db, radio.tx_power_dbm, radio.bandwidth_mhz) == (10.0, 32.0, 10.0)
    for f in dataclasses.fields(RadioConfig):
        assert f.metadata["description"]


def test_exact_budget_of_one_cell_in_free_space():
    radio = quiet(model="free-space", f_mhz=1800.0, tx_power_dbm=40.0)
    radio_map = compute_radio_map(small_world(), radio)
    cell = (15, 5, 2)
    centre = GRID.cell_center_m(cell)  # (155, 55, 25): d3D = hypot(100, 5) = 100.125 m
    d3d = float(np.linalg.norm(centre - BS_M))
    pathloss = float(free_space_db(1800.0, d3d))  # 77.55 dB
    gain = float(site_gain_dbi(BS_M, centre, radio.sector_azimuths_deg, radio.bs_downtilt_deg))
    received = 40.0 + gain + 0.0 - 2.0 - pathloss
    assert float(radio_map.pathloss_db[cell]) == pytest.approx(pathloss, abs=1e-4)
    assert float(radio_map.bs_gain_dbi[cell]) == pytest.approx(gain, abs=1e-4)
    assert float(radio_map.snr_db[cell]) == pytest.approx(received - noise_power_dbm(10.0, 9.0), abs=1e-3)
    assert float(radio_map.rsrp_dbm[cell]) == pytest.approx(received - 10.0 * np.log10(600.0), abs=1e-3)
    assert radio_map.snr_db.dtype == np.float32 and radio_map.rsrp_dbm.dtype == np.float32
    assert radio_map.los.all()


def test_solid_cells_are_nan_and_a_wall_makes_nlos():
    occ = np.zeros(GRID.shape, dtype=bool)
    occ[:, :, 0] = True          # ground layer
    occ[10, :, :4] = True        # a 40 m wall at x 100..110 m, the antenna is at 30 m
    radio_map = compute_radio_map(small_world(occ), quiet(model="tr36777-uma-av"))
    assert np.isnan(radio_map.snr_db[occ]).all() and not radio_map.los[occ].any()
    assert np.isfinite(radio_map.snr_db[~occ]).all()
    assert not radio_map.los[15, 5, 1] and radio_map.los[8, 5, 1]
    model = get_model("tr36777-uma-av")
    centre = GRID.cell_center_m((15, 5, 1))
    d2d, d3d = 100.0, float(np.linalg.norm(centre - BS_M))
    expected_nlos = float(model.pathloss_db(900.0, d2d, d3d, 30.0, 15.0, False))
    assert float(radio_map.pathloss_db[15, 5, 1]) == pytest.approx(expected_nlos, abs=1e-4)
    assert expected_nlos > float(model.pathloss_db(900.0, d2d, d3d, 30.0, 15.0, True)) + 10.0


def test_uav_height_is_taken_above_the_local_ground():
    world = small_world()
    world.ground_height_m = np.full(GRID.shape[:2], 3.0)
    world.bs_position_m = BS_M + [0.0, 0.0, 3.0]
    radio_map = compute_radio_map(world, quiet(model="cost231-hata"))
    centre = GRID.cell_center_m((15, 5, 1))  # 15 m above z = 0, 12 m above the ground
    d3d = float(np.linalg.norm(centre - world.bs_position_m))
    expected = float(get_model("cost231-hata").pathloss_db(900.0, 100.0, d3d, 30.0, 12.0))
    assert float(radio_map.pathloss_db[15, 5, 1]) == pytest.approx(expected, abs=1e-4)


def test_point_queries_use_the_cell_holding_the_position():
    radio_map = compute_radio_map(small_world(), quiet())
    assert radio_map.snr_at([151.0, 52.0, 21.0]) == float(radio_map.snr_db[15, 5, 2])
    assert radio_map.rsrp_at([159.9, 59.9, 29.9]) == float(radio_map.rsrp_dbm[15, 5, 2])
    with pytest.raises(ConfigError, match="position_m"):
        radio_map.snr_at([250.0, 5.0, 5.0])
    link = cell_link(radio_map, (15, 5, 2))
    assert link["cell"] == [15, 5, 2] and link["los"] is True and link["outage"] is False


def test_outage_share_counts_flyable_cells_below_threshold():
    occ = np.zeros(GRID.shape, dtype=bool)
    occ[:, :, 0] = True
    free = ~occ
    threshold_db = float(np.median(compute_radio_map(small_world(occ), quiet(tx_power_dbm=0.0)).snr_db[free]))
    radio_map = compute_radio_map(small_world(occ), quiet(tx_power_dbm=0.0, snr_threshold_db=threshold_db))
    expected = float((radio_map.snr_db[free] < threshold_db).mean())
    assert 0.0 < expected < 1.0
    assert radio_map.outage_share() == pytest.approx(expected)
    only_top = np.zeros_like(free)
    only_top[:, :, 4] = True
    top_share = float((radio_map.snr_db[:, :, 4] < threshold_db).mean())
    assert radio_map.outage_share(only_top) == pytest.approx(top_share)
    assert radio_map.outage_share(np.zeros_like(free)) == 0.0
    with pytest.raises(ConfigError, match="flyable"):
        radio_map.outage_share(np.zeros((2, 2, 2), dtype=bool))


def test_shadowing_is_seeded_and_scaled_by_the_model_sigma():
    world = small_world()
    a = compute_radio_map(world, RadioConfig(seed=3))
    b = compute_radio_map(world, RadioConfig(seed=3))
    c = compute_radio_map(world, RadioConfig(seed=4))
    assert np.array_equal(a.snr_db, b.snr_db)
    assert not np.array_equal(a.shadowing_db, c.shadowing_db)
    assert np.all(compute_radio_map(world, quiet()).shadowing_db == 0.0)
    # The paper's COST-231 has no shadowing sigma, so shadowing changes nothing there.
    assert np.all(compute_radio_map(world, RadioConfig(model="cost231-hata-clamped")).shadowing_db == 0.0)


def test_measurement_without_noise_is_the_map_value():
    radio_map = compute_radio_map(small_world(), quiet(fading="none", measurement_noise_std_db=0.0))
    snr, rsrp = measure(radio_map, [151.0, 52.0, 21.0], np.random.default_rng(0))
    assert (snr, rsrp) == (float(radio_map.snr_db[15, 5, 2]), float(radio_map.rsrp_dbm[15, 5, 2]))


def test_measurements_are_seeded_and_spread_as_configured():
    radio_map = compute_radio_map(small_world(), quiet(fading="none", measurement_noise_std_db=2.0))
    draws = np.array([measure(radio_map, [151.0, 52.0, 21.0], np.random.default_rng(s)) for s in range(2000)])
    again = measure(radio_map, [151.0, 52.0, 21.0], np.random.default_rng(5))
    assert tuple(draws[5]) == again
    assert draws[:, 0].mean() == pytest.approx(float(radio_map.snr_db[15, 5, 2]), abs=0.15)
    assert draws[:, 0].std() == pytest.approx(2.0, abs=0.1)
    offset = float(radio_map.snr_db[15, 5, 2] - radio_map.rsrp_dbm[15, 5, 2])
    assert np.allclose(draws[:, 0] - draws[:, 1], offset)


def test_fading_statistics():
    rng = np.random.default_rng(1)
    rayleigh = np.array([fading_db(None, rng) for _ in range(20000)])
    rician = np.array([fading_db(15.0, rng) for _ in range(20000)])
    # Mean linear power 1; Rayleigh in dB has mean -2.51 dB (-10 gamma / ln 10) and std 5.57 dB.
    assert np.mean(10.0 ** (rayleigh / 10.0)) == pytest.approx(1.0, abs=0.03)
    assert rayleigh.mean() == pytest.approx(-2.507, abs=0.1)
    assert rayleigh.std() == pytest.approx(5.57, abs=0.15)
    assert np.mean(10.0 ** (rician / 10.0)) == pytest.approx(1.0, abs=0.01)
    # K = 15 dB (31.6): std of the dB power about 4.34 sqrt(2 / K) = 1.09 dB.
    assert rician.std() == pytest.approx(1.09, abs=0.1)


@pytest.mark.parametrize(
    "changes, field",
    [
        ({"f_mhz": 1000.0}, "radio.f_mhz: got 1000.0; accepted: one of 900, 1800, 2100, 2600"),
        ({"f_mhz": float("nan")}, "radio.f_mhz"),
        ({"model": "okumura"}, "radio.model: got 'okumura'; accepted: one of free-space"),
        ({"bandwidth_mhz": 7.0}, "radio.bandwidth_mhz: got 7.0; accepted: one of 1.4, 3, 5, 10, 15, 20"),
        ({"tx_power_dbm": float("inf")}, "radio.tx_power_dbm"),
        ({"snr_threshold_db": 100.0}, "radio.snr_threshold_db: got 100.0; accepted: a finite number in"),
        ({"shadowing": "yes"}, "radio.shadowing: got 'yes'; accepted: true or false"),
        ({"seed": 1.5}, "radio.seed"),
        ({"seed": -1}, "radio.seed"),
        ({"fading": "nakagami"}, "radio.fading"),
        ({"sector_azimuths_deg": []}, "radio.sector_azimuths_deg"),
        ({"sector_azimuths_deg": [0.0, "east"]}, "radio.sector_azimuths_deg"),
        ({"noise_figure_db": True}, "radio.noise_figure_db"),
        ({"shadowing_decorrelation_m": -1.0}, "radio.shadowing_decorrelation_m"),
    ],
)
def test_bad_radio_config(changes, field):
    with pytest.raises(ConfigError, match=field.replace(".", r"\.").replace("(", r"\(")):
        RadioConfig(**changes)


def test_from_flat_refuses_unknown_keys():
    assert from_flat(RadioConfig, {"radio.f_mhz": 2100}, "radio.").f_mhz == 2100.0
    with pytest.raises(ConfigError, match="radio.power"):
        from_flat(RadioConfig, {"radio.power": 3.0}, "radio.")


def test_bad_world_arrays():
    with pytest.raises(ConfigError, match="occupied/ground_height_m"):
        compute_radio_arrays(GRID, np.zeros((3, 3, 3), bool), np.zeros(GRID.shape[:2]), BS_M, quiet())
    with pytest.raises(ConfigError, match="bs_position_m"):
        compute_radio_arrays(GRID, np.zeros(GRID.shape, bool), np.full(GRID.shape[:2], 40.0), BS_M, quiet())


# ----------------------------------------------------------------- calibration on the paper scenarios

SCENARIO_SHARES = {
    # scenario: (share in outage with the scenario's radio section, accepted band from the issue)
    "900mhz-5pct": (0.049, (0.0, 0.055)),
    "1800mhz-15pct": (0.146, (0.05, 0.20)),
    "2100mhz-30pct": (0.184, (0.15, 0.40)),
}


@pytest.fixture(scope="module")
def scenario_maps():
    out = {}
    for name in SCENARIO_SHARES:
        scenario = load_scenario(name)
        world = build_world(scenario.world)
        out[name] = (world, scenario.section(RadioConfig, "radio."), flyable_mask(world))
    return out


def test_calibrated_outage_shares(scenario_maps):
    for name, (expected, (lo, hi)) in SCENARIO_SHARES.items():
        world, radio, flyable = scenario_maps[name]
        share = compute_radio_map(world, radio).outage_share(flyable)
        assert share == pytest.approx(expected, abs=0.005), name
        assert lo <= share <= hi, name


def test_holes_come_from_physics(scenario_maps):
    shares = []
    for name in SCENARIO_SHARES:
        world, radio, flyable = scenario_maps[name]
        quiet_map = compute_radio_map(world, dataclasses.replace(radio, shadowing=False))
        shares.append(quiet_map.outage_share(flyable))
        # Without shadowing the holes are the far, obstructed cells: NLoS and farther than the covered ones.
        hole = quiet_map.outage_mask() & flyable
        covered = flyable & ~hole
        centres = world.grid.centers_m()
        d2d = np.hypot(centres[..., 0] - world.bs_position_m[0], centres[..., 1] - world.bs_position_m[1])
        assert not quiet_map.los[hole].any(), name
        assert d2d[hole].mean() > d2d[covered].mean() + 100.0, name
    assert 0.0 < shares[0] < shares[1] < shares[2]
    # The same world at a higher band has more holes: the frequency alone orders them.
    world, radio, flyable = scenario_maps["1800mhz-15pct"]
    by_band = [
        compute_radio_map(world, dataclasses.replace(radio, f_mhz=f, shadowing=False)).outage_share(flyable)
        for f in (900.0, 1800.0, 2100.0)
    ]
    assert by_band[0] < by_band[1] < by_band[2]
