"""The radio map of a cellular network: per-sector RSRP, best server, SINR and SNR of every cell.

For every site of a ``sar_core.sites.Network`` (one mast, any number of sectors and carriers):

1. one LoS ray set from its antenna to every free cell centre (``sar_core.los``), shared by its sectors;
2. the path loss of ``radio.model`` per carrier (``sar_core.pathloss``), with the UAV height
   above its local ground and the antenna height above the ground at the site;
3. shadowing per site: a unit field ``sqrt(rho) c + sqrt(1 - rho) u_site`` from one common and one
   own seeded field, so that two sites' shadowing correlates with rho = 0.5 and one site's sectors
   share theirs (TR 36.814 Table A.2.1.1-2: correlation 0.5 between sites, 1 between sectors);
   scaled by the model's sigma for the site's LoS state of the cell and its height;
4. per sector, the TR 38.901 element (``sar_core.antenna``) towards the cell with the sector's
   azimuth and downtilt, and the link budget with the sector's transmit power.

Then per cell: the serving sector is the best server (highest RSRP over every sector and
carrier), and

    SINR = S / (load_factor * sum of the other co-channel sectors' received power + N)

with S the serving sector's received power and N the thermal noise plus noise figure over the
channel (``radio.bandwidth_mhz``, the same for every carrier). Sectors on another carrier than
the serving one do not interfere. ``load_factor`` 0 gives the SNR of the serving sector.

Pure numpy (the LoS kernel is numba); no rclpy. Solid cells hold NaN (float), -1 (serving) and 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from sar_core import antenna, link_budget
from sar_core.data_files import scenario_data_file
from sar_core.errors import ConfigError
from sar_core.grid import Grid
from sar_core.los import los_points
from sar_core.pathloss import get_model
from sar_core.radio_map import RadioConfig
from sar_core.shadowing import correlated_unit_fields
from sar_core.sites import Network, load_sites, single_site_network

# TR 36.814 Table A.2.1.1-2: shadowing correlation between sites 0.5, between a site's sectors 1.0.
INTER_SITE_SHADOWING_CORRELATION = 0.5


@dataclass(frozen=True, eq=False)
class NetworkMap:
    """Per-cell downlink of a network; arrays are [nx, ny, nz] unless said otherwise.

    Attributes:
        config: the RadioConfig it was computed with (load factor, threshold, link budget).
        grid: the grid of the world.
        network: the sectors.
        sector_rsrp_dbm: float32 [n_sectors, nx, ny, nz], RSRP of every sector, dBm.
        serving_sector: int16, the best server (row of the sites file); -1 in solid cells.
        rsrp_dbm: float32, RSRP of the serving sector, dBm.
        sinr_db: float32, wideband SINR of the serving sector at ``config.load_factor``, dB.
        snr_db: float32, the serving sector's SNR (no interference), dB.
        sites_in_los: uint8, number of sites whose ray to the cell centre is clear.
        noise_dbm: thermal noise plus noise figure over the channel, dBm.
    """

    config: RadioConfig
    grid: Grid
    network: Network
    sector_rsrp_dbm: npt.NDArray[np.float32]
    serving_sector: npt.NDArray[np.int16]
    rsrp_dbm: npt.NDArray[np.float32]
    sinr_db: npt.NDArray[np.float32]
    snr_db: npt.NDArray[np.float32]
    sites_in_los: npt.NDArray[np.uint8]
    noise_dbm: float

    def sinr_at(self, position_m: npt.ArrayLike) -> float:
        """SINR (dB) of the cell holding an ENU position; NaN in a solid cell."""
        return float(self.sinr_db[self.grid.cell_of(position_m)])

    def serving_at(self, position_m: npt.ArrayLike) -> int:
        """Serving sector of the cell holding an ENU position; -1 in a solid cell."""
        return int(self.serving_sector[self.grid.cell_of(position_m)])

    def sector_rsrp_at(self, position_m: npt.ArrayLike) -> npt.NDArray[np.float32]:
        """RSRP (dBm) of every sector at the cell holding an ENU position, [n_sectors]."""
        i, j, k = self.grid.cell_of(position_m)
        return self.sector_rsrp_dbm[:, i, j, k].copy()

    def outage_mask(
        self, threshold_db: float | None = None, interference: bool = True
    ) -> npt.NDArray[np.bool_]:
        """bool: free cells whose SINR (SNR with ``interference`` False) is below the threshold
        (default ``radio.sinr_threshold_db``)."""
        threshold = self.config.sinr_threshold_db if threshold_db is None else threshold_db
        with np.errstate(invalid="ignore"):
            return (self.sinr_db if interference else self.snr_db) < threshold

    def outage_share(
        self,
        flyable: npt.NDArray[np.bool_] | None = None,
        threshold_db: float | None = None,
        interference: bool = True,
    ) -> float:
        """Share of the ``flyable`` cells (default: every free cell) in outage, in [0, 1]."""
        if flyable is None:
            flyable = ~np.isnan(self.sinr_db)
        flyable = np.asarray(flyable, dtype=bool)
        if flyable.shape != self.sinr_db.shape:
            raise ConfigError(
                "flyable", list(flyable.shape), f"a bool array of shape {list(self.sinr_db.shape)}"
            )
        n = int(flyable.sum())
        return float((self.outage_mask(threshold_db, interference) & flyable).sum() / n) if n else 0.0


def network_of(world_config: Any, radio: RadioConfig) -> Network:
    """The network of a scenario: ``radio.sites_file`` when given, else the single site of
    ``world.bs_*`` with the sectors, tilt, power and band of ``radio.*``."""
    if radio.sites_file:
        sites_file = str(scenario_data_file(radio.sites_file))
        return load_sites(sites_file, world_config.size_x_m, world_config.size_y_m, world_config.origin)
    return single_site_network(
        world_config.bs_site_xy_m,
        world_config.bs_antenna_height_m,
        radio.sector_azimuths_deg,
        radio.bs_downtilt_deg,
        radio.tx_power_dbm,
        radio.f_mhz,
    )


def compute_network_map(world: Any, radio: RadioConfig, network: Network | None = None) -> NetworkMap:
    """The network map of a ``sar_core.world.World`` (its grid, solid cells and ground_height_m)."""
    if network is None:
        network = network_of(world.config, radio)
    solid = getattr(world, "solid", world.occupied)
    return compute_network_arrays(world.grid, solid, world.ground_height_m, network, radio)


def site_antenna_positions_m(
    grid: Grid, occupied: npt.NDArray[np.bool_], ground_height_m: npt.NDArray[np.float64], network: Network
) -> npt.NDArray[np.float64]:
    """ENU antenna position of every site [n_sites, 3]; ConfigError (the site's line) for an antenna
    inside terrain or an obstacle, where it could radiate nowhere."""
    positions = np.empty((network.n_sites, 3))
    nz = grid.shape[2]
    for s in range(network.n_sites):
        x, y = network.site_xy_m[s]
        i, j, _ = grid.cell_of((x, y, 0.0))
        z = float(ground_height_m[i, j] + network.site_height_m[s])
        k = int(math.floor(z / grid.cell_size_m))
        if k < nz and occupied[i, j, k]:
            top = (np.flatnonzero(occupied[i, j])[-1] + 1) * grid.cell_size_m - ground_height_m[i, j]
            raise ConfigError(
                f"radio.sites_file {network.source} line {network.site_line[s]}, column height_m",
                float(network.site_height_m[s]),
                f"an antenna above the solid cells at its site {network.site_ids[s]!r} "
                f"(they reach {top:.1f} m above its ground; move the site or raise the mast)",
            )
        positions[s] = (x, y, z)
    return positions


def compute_network_arrays(
    grid: Grid,
    occupied: npt.NDArray[np.bool_],
    ground_height_m: npt.NDArray[np.float64],
    network: Network,
    radio: RadioConfig,
) -> NetworkMap:
    """The network map from plain arrays (see the module docstring)."""
    occ = np.ascontiguousarray(occupied, dtype=bool)
    ground = np.asarray(ground_height_m, dtype=np.float64)
    if occ.shape != grid.shape or ground.shape != grid.shape[:2]:
        raise ConfigError(
            "occupied/ground_height_m",
            [list(occ.shape), list(ground.shape)],
            f"shapes {list(grid.shape)} and {list(grid.shape[:2])}",
        )
    antennas = site_antenna_positions_m(grid, occ, ground, network)
    free = ~occ
    p = grid.centers_m()[free]
    h_ut_m = p[:, 2] - np.broadcast_to(ground[:, :, None], occ.shape)[free]
    model = get_model(radio.model)
    received = np.empty((network.n_sectors, p.shape[0]))
    sites_in_los = np.zeros(p.shape[0], dtype=np.uint8)
    if radio.shadowing:
        # Field 0 is common to every site, field s + 1 is site s's own.
        rngs = [
            np.random.default_rng(s) for s in np.random.SeedSequence(radio.seed).spawn(network.n_sites + 1)
        ]
        fields = correlated_unit_fields(occ.shape, grid.cell_size_m, radio.shadowing_decorrelation_m, rngs)
        common = math.sqrt(INTER_SITE_SHADOWING_CORRELATION) * fields[0][free]
    for s in range(network.n_sites):
        bs = antennas[s]
        h_bs_m = float(network.site_height_m[s])
        los = los_points(occ, grid.cell_size_m, bs, p)
        sites_in_los += los
        d2d_m = np.hypot(p[:, 0] - bs[0], p[:, 1] - bs[1])
        d3d_m = np.hypot(d2d_m, p[:, 2] - bs[2])
        zenith, azimuth = antenna.angles_to_deg(bs, p)
        if radio.shadowing:
            unit = common + math.sqrt(1.0 - INTER_SITE_SHADOWING_CORRELATION) * fields[s + 1][free]
            shadow = unit * model.shadow_sigma_db(h_ut_m, los)
        else:
            shadow = 0.0
        pathloss: dict[float, npt.NDArray[np.float64]] = {}
        for sector in np.flatnonzero(network.sector_site == s):
            f_mhz = float(network.carrier_mhz[sector])
            if f_mhz not in pathloss:
                pl = model.pathloss_db(f_mhz, d2d_m, d3d_m, h_bs_m, h_ut_m, los)
                pathloss[f_mhz] = pl + radio.cost231_cm_db if radio.model.startswith("cost231") else pl
            gain = antenna.element_gain_dbi(
                zenith, azimuth - network.azimuth_deg[sector], float(network.downtilt_deg[sector])
            )
            received[sector] = link_budget.received_power_dbm(
                float(network.tx_power_dbm[sector]),
                pathloss[f_mhz],
                gain,
                radio.ue_gain_dbi,
                radio.other_losses_db,
                shadow,
            )
    serving, sinr, snr = _serving_sinr(received, network.carrier_mhz, radio)
    rsrp = link_budget.rsrp_dbm(received, radio.bandwidth_mhz)
    columns = np.arange(p.shape[0])

    def scatter(values: npt.ArrayLike, dtype: Any, fill: Any) -> npt.NDArray[Any]:
        values = np.asarray(values)
        out = np.full(values.shape[:-1] + occ.shape, fill, dtype=dtype)
        out[(slice(None),) * (values.ndim - 1) + (free,)] = values
        return out

    return NetworkMap(
        config=radio,
        grid=grid,
        network=network,
        sector_rsrp_dbm=scatter(rsrp, np.float32, np.nan),
        serving_sector=scatter(serving, np.int16, -1),
        rsrp_dbm=scatter(rsrp[serving, columns], np.float32, np.nan),
        sinr_db=scatter(sinr, np.float32, np.nan),
        snr_db=scatter(snr, np.float32, np.nan),
        sites_in_los=scatter(sites_in_los, np.uint8, 0),
        noise_dbm=link_budget.noise_power_dbm(radio.bandwidth_mhz, radio.noise_figure_db),
    )


def _serving_sinr(
    received_dbm: npt.NDArray[np.float64], carrier_mhz: npt.NDArray[np.float64], radio: RadioConfig
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Best server, SINR and SNR (dB) per column of ``received_dbm`` [n_sectors, n_points]."""
    columns = np.arange(received_dbm.shape[1])
    serving = np.argmax(received_dbm, axis=0)
    signal_dbm = received_dbm[serving, columns]
    noise_mw = 10.0 ** (link_budget.noise_power_dbm(radio.bandwidth_mhz, radio.noise_figure_db) / 10.0)
    # Powers relative to the serving one (<= 1), so that no sum overflows or loses the noise.
    relative = 10.0 ** ((received_dbm - signal_dbm) / 10.0)
    carriers, carrier_index = np.unique(carrier_mhz, return_inverse=True)
    totals = np.stack([relative[carrier_index == c].sum(axis=0) for c in range(carriers.size)])
    interference = np.maximum(totals[carrier_index[serving], columns] - 1.0, 0.0)
    noise_relative = noise_mw / 10.0 ** (signal_dbm / 10.0)
    sinr = -10.0 * np.log10(radio.load_factor * interference + noise_relative)
    snr = signal_dbm - 10.0 * math.log10(noise_mw)
    return serving, sinr, snr


def sector_sinr_db(
    sector_rsrp_dbm: npt.ArrayLike, serving: int, carrier_mhz: npt.ArrayLike, radio: RadioConfig
) -> float:
    """SINR (dB) of sector ``serving`` from one sample of every sector's RSRP (dBm, [n_sectors]).

    The same formula as the map, for the sector a UE is actually served by (A3's hysteresis may
    keep it on a sector that is no longer the best server); NaN RSRP counts as no signal.
    """
    rsrp = np.asarray(sector_rsrp_dbm, dtype=np.float64)
    carriers = np.asarray(carrier_mhz, dtype=np.float64)
    if rsrp.shape != carriers.shape or not 0 <= serving < rsrp.size:
        raise ConfigError("serving", serving, f"a sector in [0, {rsrp.size}) with one RSRP per sector")
    if not math.isfinite(rsrp[serving]):
        return -math.inf
    n_re = link_budget.SUBCARRIERS_PER_RB * link_budget.resource_blocks(radio.bandwidth_mhz)
    noise_re_dbm = link_budget.noise_power_dbm(
        radio.bandwidth_mhz, radio.noise_figure_db
    ) - 10.0 * math.log10(n_re)
    others = (carriers == carriers[serving]) & np.isfinite(rsrp)
    others[serving] = False
    relative = 10.0 ** ((rsrp[others] - rsrp[serving]) / 10.0)
    noise_relative = 10.0 ** ((noise_re_dbm - rsrp[serving]) / 10.0)
    return float(-10.0 * math.log10(radio.load_factor * relative.sum() + noise_relative))
