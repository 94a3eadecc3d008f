"""Which quantity decides outage (sar_core.link_quality), the link message's network entries and
the simulated UE of a network (sar_sim.network_link)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from sar_core.errors import ConfigError
from sar_core.grid import Grid, GridConfig
from sar_core.link_quality import link_quality_map, outage_threshold_db, quality_name
from sar_core.network_map import compute_network_arrays
from sar_core.radio_map import RadioConfig, compute_radio_arrays
from sar_core.sites import single_site_network
from sar_ros.encoding import decode_link, encode_link, ns_to_stamp
from sar_sim.network_link import NetworkLink

GRID = Grid(GridConfig(size_x_m=120.0, size_y_m=40.0, max_altitude_m=30.0, cell_size_m=10.0))


def test_the_network_decides_by_sinr_the_single_site_by_snr() -> None:
    single = RadioConfig()
    network = dataclasses.replace(single, sites_file="sites.csv")
    assert (quality_name(single), outage_threshold_db(single)) == ("snr_db", single.snr_threshold_db)
    assert (quality_name(network), outage_threshold_db(network)) == ("sinr_db", network.sinr_threshold_db)


def test_single_site_sector_rsrp_has_the_best_sector_of_the_radio_map() -> None:
    radio = RadioConfig(shadowing=False)
    occupied = np.zeros(GRID.shape, dtype=bool)
    ground = np.zeros(GRID.shape[:2])
    radio_map = compute_radio_arrays(GRID, occupied, ground, (55.0, 15.0, 30.0), radio)
    world = type("W", (), {"grid": GRID, "occupied": occupied, "ground_height_m": ground})()
    quality = link_quality_map(world, radio, radio_map)
    assert quality.network is None and quality.quantity == "snr_db"
    cells = np.argwhere(~occupied)
    per_sector = quality.sector_rsrp_dbm(cells)
    assert per_sector.shape == (cells.shape[0], 3)
    np.testing.assert_allclose(per_sector.max(axis=1), radio_map.rsrp_dbm[tuple(cells.T)], atol=1e-3)


def test_link_message_carries_sinr_and_the_serving_cell_in_a_network_only() -> None:
    plain = decode_link(encode_link(ns_to_stamp(7), 12.0, -90.0))
    assert math.isnan(plain.sinr_db) and plain.serving_cell == -1
    assert plain.quality_db("snr_db") == 12.0
    net = decode_link(encode_link(ns_to_stamp(7), 50.0, -70.0, -2.5, 4))
    assert (net.sinr_db, net.serving_cell, net.quality_db("sinr_db")) == (-2.5, 4, -2.5)
    bad = encode_link(ns_to_stamp(7), 50.0, -70.0, -2.5, 4)
    bad.position[3] = 1.5
    with pytest.raises(ConfigError, match="link.serving_cell"):
        decode_link(bad)


def two_site_map(radio: RadioConfig):
    one = single_site_network((15.0, 15.0), 25.0, [0.0], 0.0, 46.0, 2100.0)
    other = single_site_network((105.0, 15.0), 25.0, [180.0], 0.0, 46.0, 2100.0)
    network = dataclasses.replace(
        one, site_ids=("a", "b"), site_xy_m=np.vstack([one.site_xy_m, other.site_xy_m]),
        site_height_m=np.array([25.0, 25.0]), site_line=(2, 3), sector_site=np.array([0, 1]),
        azimuth_deg=np.array([0.0, 180.0]), downtilt_deg=np.zeros(2), tx_power_dbm=np.full(2, 46.0),
        carrier_mhz=np.full(2, 2100.0), sector_line=(2, 3),
    )
    occupied = np.zeros(GRID.shape, dtype=bool)
    return compute_network_arrays(GRID, occupied, np.zeros(GRID.shape[:2]), network, radio)


def test_a_flight_between_two_sites_hands_over_once_after_the_time_to_trigger() -> None:
    radio = RadioConfig(shadowing=False, fading="none", measurement_noise_std_db=0.0)
    nmap = two_site_map(radio)
    link = NetworkLink(nmap)
    rng = np.random.default_rng(0)
    samples = [link.measure(0.1 * t, (25.0 + 0.7 * t, 15.0, 15.0), rng) for t in range(101)]
    serving = [s.serving_cell for s in samples]
    assert serving[0] == 0 and serving[-1] == 1
    assert link.handover.handovers == 1 and link.handover.ping_pongs == 0
    # Held past the midpoint by the 3 dB offset: the old sector served, so its SINR fell below 0.
    switch = serving.index(1)
    assert samples[switch - 1].sinr_db < 0.0 < samples[-1].sinr_db
    assert samples[0].snr_db > samples[0].sinr_db
