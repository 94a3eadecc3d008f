"""sar_network.bearer: the SINR -> up/down, CQI, loss and delay mapping of the operator's link."""

from __future__ import annotations

import math

import numpy as np
import pytest
from sar_core.errors import ConfigError
from sar_network.bearer import (
    CQI_EFFICIENCY,
    CQI_SINR_10PCT_BLER_DB,
    TARGET_BLER,
    BearerModel,
    effective_sinr_db,
)
from sar_network.config import GroundLinkConfig

N_RB_10MHZ = 50
OUTAGE_DB = -6.0


def model(**fields: object) -> BearerModel:
    return BearerModel(GroundLinkConfig(**fields), N_RB_10MHZ, OUTAGE_DB)  # type: ignore[arg-type]


def test_sinr_is_used_when_present_else_the_snr_against_its_own_threshold() -> None:
    assert effective_sinr_db({"snr_db": 40.0, "sinr_db": 1.5}, 10.0, OUTAGE_DB) == 1.5
    # SNR at its threshold (10 dB) sits at the SINR outage threshold: both go down at their own edge.
    assert effective_sinr_db({"snr_db": 10.0}, 10.0, OUTAGE_DB) == OUTAGE_DB
    assert effective_sinr_db({"snr_db": 13.0}, 10.0, OUTAGE_DB) == OUTAGE_DB + 3.0
    assert effective_sinr_db({"rsrp_dbm": -80.0}, 10.0, OUTAGE_DB) is None
    assert effective_sinr_db({"sinr_db": math.nan}, 10.0, OUTAGE_DB) is None


def test_down_below_the_outage_threshold_up_at_it() -> None:
    m = model()
    assert not m.state(OUTAGE_DB - 0.01).up
    assert not m.state(None).up
    state = m.state(OUTAGE_DB)
    assert state.up and state.cqi == 1
    assert m.loss_probability(m.state(-10.0), 100) == 1.0


def test_link_adaptation_picks_the_highest_cqi_at_or_below_the_sinr() -> None:
    m = model()
    for cqi, threshold in enumerate(CQI_SINR_10PCT_BLER_DB, start=1):
        if threshold >= OUTAGE_DB:
            assert m.state(float(threshold)).cqi == cqi
            # At the threshold the first transmission fails 10 % of the time (the CQI definition).
            assert m.bler(float(threshold), cqi) == pytest.approx(TARGET_BLER)
    assert m.state(40.0).cqi == 15
    assert m.state(40.0).bits_per_tti == pytest.approx(50 * 12 * 14 * 0.75 * 0.5 * CQI_EFFICIENCY[-1])


def test_loss_falls_and_delay_shrinks_as_the_sinr_rises() -> None:
    m = model()
    sinrs = [-6.0, -3.0, 0.0, 5.0, 10.0, 20.0]
    losses = [m.loss_probability(m.state(s), 1000) for s in sinrs]
    delays = [m.mean_delay_ms(m.state(s), 1000) for s in sinrs]
    # Within one CQI the loss falls with the margin; across CQIs the rate rises (fewer blocks).
    assert 0.0 < m.loss_probability(m.state(-5.0), 1000) < m.loss_probability(m.state(-6.0), 1000)
    assert delays == sorted(delays, reverse=True)
    # With 4 HARQ transmissions an up link loses almost nothing: the outages are what cost.
    assert all(0.0 < p < 1e-6 for p in losses)
    assert delays[-1] == pytest.approx(20.0 + 1.0, abs=1.0)   # core delay + one block


def test_more_harq_transmissions_lose_less() -> None:
    few, many = model(harq_max_transmissions=1), model(harq_max_transmissions=4)
    assert few.loss_probability(few.state(-6.0), 1000) > 10 * many.loss_probability(many.state(-6.0), 1000)


def test_sampled_loss_matches_the_loss_probability() -> None:
    m = model(harq_max_transmissions=1)
    state = m.state(-6.0)
    rng = np.random.default_rng(3)
    draws = [m.sample(state, 1000, rng) for _ in range(4000)]
    lost = np.mean([d.lost for d in draws])
    assert lost == pytest.approx(m.loss_probability(state, 1000), abs=0.03)
    assert all(d.airtime_ms == m.blocks(state, 1000) for d in draws)


def test_bad_config_names_the_field() -> None:
    with pytest.raises(ConfigError, match="ground_link.resource_share"):
        GroundLinkConfig(resource_share=0.0)
    with pytest.raises(ConfigError, match="ground_link.ground_domain_id"):
        GroundLinkConfig(ground_domain_id=233)
