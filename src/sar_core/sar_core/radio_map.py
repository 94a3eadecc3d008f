"""The radio map: LoS, path loss, RSRP and SNR of every cell of the grid, and noisy measurements.

``compute_radio_map(world, radio)`` evaluates the downlink from the base-station antenna to the
centre of every free cell:

1. LoS from geometry (``sar_core.los``): the ray through terrain and obstacles;
2. path loss of ``radio.model`` (``sar_core.pathloss``) on the 2-D/3-D distances, with the UAV
   height taken above its local ground and the antenna height above the ground at the site;
   combined models use the LoS formula where the ray is clear and the NLoS one where it is blocked;
3. optional spatially correlated log-normal shadowing (``sar_core.shadowing``) with the model's
   sigma for the cell's LoS state and height;
4. the best-sector TR 38.901 element gain (``sar_core.antenna``) and the link budget
   (``sar_core.link_budget``).

Solid cells hold NaN in every float array and False in ``los``. Point queries (``snr_at``,
``rsrp_at``) return the value of the cell that holds the position (no interpolation: the
planners work on cells, and interpolating across solid cells would invent values).
``measure`` adds fast fading and measurement noise to that value, from a caller's generator.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from sar_core import antenna, link_budget
from sar_core.errors import ConfigError
from sar_core.grid import Cell, Grid
from sar_core.los import los_map
from sar_core.params import check_fields, spec
from sar_core.pathloss import MODEL_NAMES, get_model
from sar_core.shadowing import correlated_unit_field, shadowing_db

PREFIX = "radio."
BANDS_MHZ = (900.0, 1800.0, 2100.0, 2600.0)
FADING_CHOICES = ("none", "rician", "rayleigh")


@dataclass(frozen=True)
class RadioConfig:
    """Radio model and link budget of the base station -> UAV downlink (ROS parameters ``radio.<name>``).

    The defaults are the calibrated values documented in docs/radio.md; the scenario files set
    the band (``f_mhz``) and anything that differs per scenario.
    """

    model: str = spec(
        "tr36777-uma-av", "Path-loss model (see docs/radio.md); 'cost231-hata-clamped' is the paper mode",
        choices=MODEL_NAMES,
    )
    f_mhz: float = spec(
        900.0, "Carrier frequency: one of the bands 900, 1800, 2100, 2600 MHz", "MHz",
        min_value=900.0, max_value=2600.0,
    )
    snr_threshold_db: float = spec(
        10.0, "A cell whose SNR is below this is a coverage hole (outage)", "dB",
        min_value=-20.0, max_value=60.0,
    )
    tx_power_dbm: float = spec(
        32.0, "Base-station transmit power over the whole channel (per sector)", "dBm",
        min_value=-30.0, max_value=70.0,
    )
    bandwidth_mhz: float = spec(
        10.0, "LTE channel bandwidth: 1.4, 3, 5, 10, 15 or 20 MHz", "MHz", min_value=1.4, max_value=20.0,
    )
    noise_figure_db: float = spec(9.0, "UAV receiver noise figure", "dB", min_value=0.0, max_value=30.0)
    ue_gain_dbi: float = spec(0.0, "UAV antenna gain", "dBi", min_value=-30.0, max_value=30.0)
    other_losses_db: float = spec(
        2.0, "Cable, connector and body losses of the link", "dB", min_value=0.0, max_value=100.0,
    )
    bs_downtilt_deg: float = spec(
        6.0, "Electrical downtilt of the sector antennas (positive = below the horizon)", "deg",
        min_value=-90.0, max_value=90.0,
    )
    sector_azimuths_deg: list[float] = spec(
        [30.0, 150.0, 270.0], "Boresight azimuths of the sectors, ENU counter-clockwise from east", "deg",
        min_value=-360.0, max_value=360.0,
    )
    cost231_cm_db: float = spec(
        0.0, "COST-231 Hata correction Cm (0 suburban/medium city, 3 metropolitan)", "dB",
        min_value=0.0, max_value=3.0,
    )
    shadowing: bool = spec(True, "Add spatially correlated log-normal shadowing (the model's sigma)")
    shadowing_decorrelation_m: float = spec(
        50.0, "Decorrelation distance of the shadowing (TR 38.901 Table 7.5-6 UMa NLoS: 50 m)", "m",
        min_value=0.0, max_value=10000.0,
    )
    fading: str = spec("rician", "Fast fading of simulated measurements", choices=FADING_CHOICES)
    rician_k_los_db: float = spec(
        15.0, "Rician K-factor of measurements in LoS cells (TR 36.777 B.1.3: 15 dB)", "dB",
        min_value=-30.0, max_value=40.0,
    )
    rician_k_nlos_db: float = spec(
        6.0, "Rician K-factor of measurements in NLoS cells", "dB", min_value=-30.0, max_value=40.0,
    )
    measurement_noise_std_db: float = spec(
        1.0, "Standard deviation of the measurement error of SNR and RSRP", "dB",
        min_value=0.0, max_value=20.0,
    )
    seed: int = spec(0, "Seed of the shadowing field", min_value=0, max_value=2**32 - 1)
    sites_file: str = spec(
        "", "Network as a CSV, one row per sector (docs/radio.md, 'Networks'); relative to the scenario "
        "file; empty = the single site of world.bs_xy_m with the sectors, power and band above",
    )
    load_factor: float = spec(
        0.5, "Share of the co-channel sectors' power that interferes (their resource utilisation)",
        min_value=0.0, max_value=1.0,
    )
    sinr_threshold_db: float = spec(
        -6.0, "A cell of a network (radio.sites_file) whose SINR is below this is in outage", "dB",
        min_value=-20.0, max_value=30.0,
    )
    a3_offset_db: float = spec(
        3.0, "A3 handover: a neighbour must be this much stronger than the serving sector (RSRP)", "dB",
        min_value=0.0, max_value=30.0,
    )
    time_to_trigger_s: float = spec(
        0.16, "A3 handover: the neighbour must stay stronger this long (flight time)", "s",
        min_value=0.0, max_value=5.12,
    )

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            _check_type(f, getattr(self, f.name))
        check_fields(self, PREFIX)
        if not any(math.isclose(self.f_mhz, band) for band in BANDS_MHZ):
            bands = ", ".join(f"{b:g}" for b in BANDS_MHZ)
            raise ConfigError(PREFIX + "f_mhz", self.f_mhz, f"one of {bands} (MHz)")
        link_budget.resource_blocks(self.bandwidth_mhz)
        if len(self.sector_azimuths_deg) < 1:
            raise ConfigError(
                PREFIX + "sector_azimuths_deg", self.sector_azimuths_deg, "a list of >= 1 azimuths in degrees"
            )
        object.__setattr__(self, "sector_azimuths_deg", [float(a) for a in self.sector_azimuths_deg])


def _check_type(f: dataclasses.Field, value: Any) -> None:
    default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
    name = PREFIX + f.name
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise ConfigError(name, value, "true or false")
    elif isinstance(default, str):
        if not isinstance(value, str):
            choices = f.metadata["choices"]
            accepted = "one of " + ", ".join(choices) if choices else "a text (file path)"
            raise ConfigError(name, value, accepted)
    elif isinstance(value, bool):
        raise ConfigError(name, value, "a number, not true/false")
    elif isinstance(default, int):
        if not isinstance(value, int):
            raise ConfigError(name, value, "a whole number in [0, 4294967295]")
    elif isinstance(default, list):
        if not isinstance(value, (list, tuple)) or any(isinstance(v, bool) for v in value):
            raise ConfigError(name, value, "a list of finite numbers")


@dataclass(frozen=True, eq=False)
class RadioMap:
    """Per-cell downlink quality; arrays are [nx, ny, nz], NaN (False for ``los``) in solid cells.

    Attributes:
        config: the RadioConfig it was computed with.
        grid: the grid of the world.
        bs_position_m: ENU position of the base-station antenna, m.
        los: bool, the ray from the antenna to the cell centre is clear.
        pathloss_db: float32, path loss of the model (without shadowing), dB.
        shadowing_db: float32, shadow fading (positive = extra loss), dB; 0 when disabled.
        bs_gain_dbi: float32, best-sector antenna gain towards the cell centre, dBi.
        rsrp_dbm: float32, reference-signal received power (one resource element), dBm.
        snr_db: float32, wideband SNR, dB.
        noise_dbm: thermal noise plus noise figure over the channel, dBm.
    """

    config: RadioConfig
    grid: Grid
    bs_position_m: npt.NDArray[np.float64]
    los: npt.NDArray[np.bool_]
    pathloss_db: npt.NDArray[np.float32]
    shadowing_db: npt.NDArray[np.float32]
    bs_gain_dbi: npt.NDArray[np.float32]
    rsrp_dbm: npt.NDArray[np.float32]
    snr_db: npt.NDArray[np.float32]
    noise_dbm: float

    def snr_at(self, position_m: npt.ArrayLike) -> float:
        """SNR (dB) of the cell holding an ENU position; NaN in a solid cell; ConfigError outside."""
        return float(self.snr_db[self.grid.cell_of(position_m)])

    def rsrp_at(self, position_m: npt.ArrayLike) -> float:
        """RSRP (dBm) of the cell holding an ENU position; NaN in a solid cell; ConfigError outside."""
        return float(self.rsrp_dbm[self.grid.cell_of(position_m)])

    def outage_mask(self) -> npt.NDArray[np.bool_]:
        """bool [nx, ny, nz]: free cells whose SNR is below the threshold."""
        with np.errstate(invalid="ignore"):
            return self.snr_db < self.config.snr_threshold_db

    def outage_share(self, flyable: npt.NDArray[np.bool_] | None = None) -> float:
        """Share of the ``flyable`` cells (default: all free cells) in outage, in [0, 1]."""
        if flyable is None:
            flyable = ~np.isnan(self.snr_db)
        flyable = np.asarray(flyable, dtype=bool)
        if flyable.shape != self.snr_db.shape:
            shape = list(self.snr_db.shape)
            raise ConfigError("flyable", list(flyable.shape), f"a bool array of shape {shape}")
        n = int(flyable.sum())
        return float((self.outage_mask() & flyable).sum() / n) if n else 0.0


def compute_radio_arrays(
    grid: Grid,
    occupied: npt.NDArray[np.bool_],
    ground_height_m: npt.NDArray[np.float64],
    bs_position_m: npt.ArrayLike,
    radio: RadioConfig,
) -> RadioMap:
    """The radio map from plain arrays: ``occupied`` [nx, ny, nz], ``ground_height_m`` [nx, ny] (m above
    z = 0) and the antenna position (3,) in ENU metres."""
    occ = np.ascontiguousarray(occupied, dtype=bool)
    ground = np.asarray(ground_height_m, dtype=np.float64)
    if occ.shape != grid.shape or ground.shape != grid.shape[:2]:
        raise ConfigError(
            "occupied/ground_height_m", [list(occ.shape), list(ground.shape)],
            f"shapes {list(grid.shape)} and {list(grid.shape[:2])}",
        )
    bs = np.asarray(bs_position_m, dtype=np.float64)
    bs_i, bs_j, _ = grid.cell_of((bs[0], bs[1], 0.0))
    h_bs_m = float(bs[2] - ground[bs_i, bs_j])
    if not h_bs_m > 0.0:
        raise ConfigError("bs_position_m", bs.tolist(), "an antenna above the ground at its site")

    centres = grid.centers_m()
    free = ~occ
    p = centres[free]
    h_ut_m = p[:, 2] - np.broadcast_to(ground[:, :, None], occ.shape)[free]
    d2d_m = np.hypot(p[:, 0] - bs[0], p[:, 1] - bs[1])
    d3d_m = np.hypot(d2d_m, p[:, 2] - bs[2])
    los = los_map(occ, grid.cell_size_m, bs)
    los_free = los[free]

    model = get_model(radio.model)
    pl = model.pathloss_db(radio.f_mhz, d2d_m, d3d_m, h_bs_m, h_ut_m, los_free)
    if radio.model.startswith("cost231"):
        pl = pl + radio.cost231_cm_db
    gain = antenna.site_gain_dbi(bs, p, radio.sector_azimuths_deg, radio.bs_downtilt_deg)
    if radio.shadowing:
        unit = correlated_unit_field(
            occ.shape, grid.cell_size_m, radio.shadowing_decorrelation_m, np.random.default_rng(radio.seed)
        )[free]
        shadow = shadowing_db(unit, model.shadow_sigma_db(h_ut_m, los_free))
    else:
        shadow = np.zeros_like(pl)
    received = link_budget.received_power_dbm(
        radio.tx_power_dbm, pl, gain, radio.ue_gain_dbi, radio.other_losses_db, shadow
    )

    def scatter(values: npt.ArrayLike) -> npt.NDArray[np.float32]:
        out = np.full(occ.shape, np.nan, dtype=np.float32)
        out[free] = values
        return out

    return RadioMap(
        config=radio,
        grid=grid,
        bs_position_m=bs,
        los=los,
        pathloss_db=scatter(pl),
        shadowing_db=scatter(shadow),
        bs_gain_dbi=scatter(gain),
        rsrp_dbm=scatter(link_budget.rsrp_dbm(received, radio.bandwidth_mhz)),
        snr_db=scatter(link_budget.snr_db(received, radio.bandwidth_mhz, radio.noise_figure_db)),
        noise_dbm=link_budget.noise_power_dbm(radio.bandwidth_mhz, radio.noise_figure_db),
    )


def compute_radio_map(world: Any, radio: RadioConfig) -> RadioMap:
    """The radio map of a ``sar_core.world.World``.

    Uses only its ``grid``, ``solid`` (terrain and obstacles: the air outside the flight band
    does not block a ray), ``ground_height_m`` and ``bs_position_m``.
    """
    solid = getattr(world, "solid", world.occupied)
    return compute_radio_arrays(world.grid, solid, world.ground_height_m, world.bs_position_m, radio)


def fading_db(k_factor_db: float | None, rng: np.random.Generator) -> float:
    """One draw of the fast-fading power gain in dB (mean linear power 1).

    ``k_factor_db`` None is Rayleigh; otherwise Rician with that K-factor.
    """
    k = 0.0 if k_factor_db is None else 10.0 ** (k_factor_db / 10.0)
    scatter = complex(rng.standard_normal(), rng.standard_normal()) * math.sqrt(0.5 / (k + 1.0))
    h = math.sqrt(k / (k + 1.0)) + scatter
    return 10.0 * math.log10(max(abs(h) ** 2, 1e-12))


def measure(radio_map: RadioMap, position_m: npt.ArrayLike, rng: np.random.Generator) -> tuple[float, float]:
    """A simulated (snr_db, rsrp_dbm) measurement at an ENU position.

    The cell's value plus one fast-fading draw (per ``radio.fading``: Rician with the LoS or NLoS
    K-factor of the cell, Rayleigh, or none) plus Gaussian measurement noise of
    ``radio.measurement_noise_std_db``; the same offset applies to SNR and RSRP, which move
    together with the received power. NaN in a solid cell.
    """
    cell = radio_map.grid.cell_of(position_m)
    cfg = radio_map.config
    if cfg.fading == "none":
        offset = 0.0
    elif cfg.fading == "rayleigh":
        offset = fading_db(None, rng)
    else:
        offset = fading_db(cfg.rician_k_los_db if radio_map.los[cell] else cfg.rician_k_nlos_db, rng)
    offset += cfg.measurement_noise_std_db * rng.standard_normal()
    return float(radio_map.snr_db[cell]) + offset, float(radio_map.rsrp_dbm[cell]) + offset


def flyable_mask(world: Any, reachable: bool = True) -> npt.NDArray[np.bool_]:
    """Free cells, restricted to those reachable from take-off when ``reachable`` (6-connectivity)."""
    free = ~np.asarray(world.occupied, dtype=bool)
    if not reachable:
        return free
    from sar_core.reachability import reachable_mask

    return reachable_mask(world) & free


def cell_link(radio_map: RadioMap, cell: Cell) -> dict[str, Any]:
    """Every quantity of one cell as a plain dict (for CLIs and logs)."""
    idx = tuple(int(c) for c in cell)
    return {
        "cell": list(idx),
        "los": bool(radio_map.los[idx]),
        "pathloss_db": float(radio_map.pathloss_db[idx]),
        "shadowing_db": float(radio_map.shadowing_db[idx]),
        "bs_gain_dbi": float(radio_map.bs_gain_dbi[idx]),
        "rsrp_dbm": float(radio_map.rsrp_dbm[idx]),
        "snr_db": float(radio_map.snr_db[idx]),
        "outage": bool(radio_map.snr_db[idx] < radio_map.config.snr_threshold_db),
    }
