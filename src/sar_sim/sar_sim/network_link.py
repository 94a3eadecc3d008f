"""The simulated UAV's UE in a cellular network: measured RSRP per sector, A3 handover, SINR.

Per sample at an ENU position and flight time:

1. every sector's RSRP of the cell holding the position (``NetworkMap.sector_rsrp_dbm``) plus
   independent Gaussian measurement noise (``radio.measurement_noise_std_db``): what the UE
   reports, and what the A3 state machine (``sar_core.handover``, offset ``radio.a3_offset_db``,
   time-to-trigger ``radio.time_to_trigger_s`` of flight time) decides the serving sector from;
2. the serving sector's signal gets one fast-fading draw (``radio.fading``: Rician with the LoS
   K-factor where at least one site is in LoS of the cell, the NLoS one elsewhere; Rayleigh; or
   none) and its measurement noise; the interferers keep their mean power (the sum of many
   sectors fades much less than one);
3. SINR of the serving sector (``network_map.sector_sinr_db``, the map's formula for the sector
   actually served, which A3's hysteresis may keep after it stopped being the best server),
   SNR of the serving sector and its RSRP.

Pure numpy; the caller's seeded generator draws the noise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from sar_core.handover import A3Handover
from sar_core.network_map import NetworkMap, sector_sinr_db
from sar_core.radio_map import fading_db

from sar_core import link_budget


@dataclass(frozen=True)
class NetworkSample:
    """One measurement: the serving sector's SINR (dB), SNR (dB), RSRP (dBm) and index."""

    sinr_db: float
    snr_db: float
    rsrp_dbm: float
    serving_cell: int


class NetworkLink:
    """The UE of one flight: ``measure`` each sample in time order; ``reset`` for a new flight."""

    def __init__(self, network_map: NetworkMap) -> None:
        self.map = network_map
        config = network_map.config
        n_re = link_budget.SUBCARRIERS_PER_RB * link_budget.resource_blocks(config.bandwidth_mhz)
        # SNR of one resource element = SNR over the channel: RSRP minus the noise per element.
        self._noise_re_dbm = network_map.noise_dbm - 10.0 * math.log10(n_re)
        self.reset()

    def reset(self) -> None:
        config = self.map.config
        self.handover = A3Handover(
            self.map.network.n_sectors, config.a3_offset_db, config.time_to_trigger_s
        )

    def measure(
        self, time_s: float, position_m: npt.ArrayLike, rng: np.random.Generator
    ) -> NetworkSample | None:
        """The sample at ``position_m`` and flight time ``time_s``; None in a solid cell (no signal)."""
        cell = self.map.grid.cell_of(position_m)
        rsrp = self.map.sector_rsrp_dbm[(slice(None), *cell)].astype(np.float64)
        if not np.isfinite(rsrp).any():
            return None
        config = self.map.config
        reported = rsrp + config.measurement_noise_std_db * rng.standard_normal(rsrp.size)
        serving = self.handover.step(time_s, reported)
        if config.fading == "none":
            fade = 0.0
        elif config.fading == "rayleigh":
            fade = fading_db(None, rng)
        else:
            los = self.map.sites_in_los[cell] > 0
            fade = fading_db(config.rician_k_los_db if los else config.rician_k_nlos_db, rng)
        measured = rsrp.copy()
        measured[serving] = reported[serving] + fade
        sinr = sector_sinr_db(measured, serving, self.map.network.carrier_mhz, config)
        rsrp_dbm = float(measured[serving])
        return NetworkSample(sinr, rsrp_dbm - self._noise_re_dbm, rsrp_dbm, int(serving))
