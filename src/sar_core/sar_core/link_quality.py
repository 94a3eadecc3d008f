"""Which link quantity decides an outage: the network's SINR when the scenario has one, else the SNR.

A scenario with ``radio.sites_file`` is a cellular network (``sar_core.network_map``): its UAV is
cut off by interference, so outage is SINR below ``radio.sinr_threshold_db``. Without one it is
the paper's single base station, and outage stays SNR below ``radio.snr_threshold_db``, exactly
as before networks existed. Every node and benchmark asks this module, so that the simulator,
the coverage agent, the arbiter, the mission report and ``bench paper`` count the same outages.

Pure numpy, no rclpy.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from sar_core import antenna
from sar_core.network_map import NetworkMap, compute_network_map
from sar_core.radio_map import RadioConfig, RadioMap

SINR = "sinr_db"
SNR = "snr_db"


def uses_network(radio: RadioConfig) -> bool:
    """True when the scenario gives a network (``radio.sites_file``): outage is then by SINR."""
    return bool(radio.sites_file)


def quality_name(radio: RadioConfig) -> str:
    """``"sinr_db"`` in a network, else ``"snr_db"``: the entry of ``link`` that decides outage."""
    return SINR if uses_network(radio) else SNR


def outage_threshold_db(radio: RadioConfig) -> float:
    """The outage threshold of the quantity of ``quality_name``, dB."""
    return float(radio.sinr_threshold_db if uses_network(radio) else radio.snr_threshold_db)


@dataclass(frozen=True, eq=False)
class LinkQualityMap:
    """The predicted outage quantity of every cell, [nx, ny, nz], NaN in solid cells.

    Attributes:
        quantity: ``"sinr_db"`` or ``"snr_db"``.
        value_db: float32, the network's SINR (serving sector) or the single site's SNR, dB.
        threshold_db: outage below this, dB.
        radio_map: the single-site map (always there: the paper's quantities).
        network: the network map, None without ``radio.sites_file``.
    """

    quantity: str
    value_db: npt.NDArray[np.float32]
    threshold_db: float
    radio_map: RadioMap
    network: NetworkMap | None

    def outage_mask(self) -> npt.NDArray[np.bool_]:
        """bool: free cells whose quantity is below the threshold."""
        with np.errstate(invalid="ignore"):
            return self.value_db < self.threshold_db

    def sector_rsrp_dbm(self, cells: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """RSRP (dBm) of every sector at ``cells`` [n, 3] (i, j, k): [n, n_sectors].

        In a network the network map's; for the single site its best-sector RSRP with the
        best sector's gain replaced by each sector's own (TR 38.901 element), so that A3
        handover between the sectors of the paper's mast can be counted too.
        """
        idx = tuple(np.asarray(cells, dtype=np.int64).reshape(-1, 3).T)
        if self.network is not None:
            return self.network.sector_rsrp_dbm[(slice(None), *idx)].T.astype(np.float64)
        rm = self.radio_map
        config = rm.config
        points = rm.grid.centers_m()[idx]
        zenith, azimuth = antenna.angles_to_deg(rm.bs_position_m, points)
        own = np.stack([
            antenna.element_gain_dbi(zenith, azimuth - a, config.bs_downtilt_deg)
            for a in config.sector_azimuths_deg
        ], axis=1)
        base = (rm.rsrp_dbm[idx] - rm.bs_gain_dbi[idx]).astype(np.float64)
        return base[:, None] + own


def link_quality_map(world: Any, radio: RadioConfig, radio_map: RadioMap) -> LinkQualityMap:
    """The map of ``quality_name(radio)`` for a ``World`` and its single-site ``radio_map``."""
    if not uses_network(radio):
        return LinkQualityMap(SNR, radio_map.snr_db, outage_threshold_db(radio), radio_map, None)
    network = compute_network_map(world, radio)
    return LinkQualityMap(SINR, network.sinr_db, outage_threshold_db(radio), radio_map, network)
