"""Path-loss models between the base-station antenna and a UAV, in dB (vectorised numpy).

Every model is a function of the carrier frequency ``f_mhz``, the 2-D (ground) and 3-D
distances ``d2d_m``/``d3d_m`` between the antennas, the base-station antenna height
``h_bs_m`` and the UAV height ``h_ut_m`` (both above their local ground), and a boolean
``los`` that says whether the direct ray is clear (decided from geometry by ``sar_core.los``).

Models (see ``MODELS`` and ``get_model``):

* ``free-space``: Friis free-space loss on the 3-D distance.
* ``cost231-hata``: the paper's Eq. (2)-(3), literally. Taken literally at UAV heights it is
  meaningless: the mobile-height term alpha grows by 2.5-3 dB per metre, so the loss drops
  below free space above about 10 m and turns negative above about 40-50 m
  (-129 dB at 900 MHz, hR 100 m, d 1 km). Kept for reproducing the paper.
* ``cost231-hata-clamped``: the paper's model in a usable form (hR clamped to [1, 10] m,
  free-space loss on the 3-D distance as a floor).
* ``tr36777-{uma,rma}-av-{los,nlos}``: 3GPP TR 36.777 Annex B aerial-UE path loss
  (Table B-2), which falls back to TR 38.901 Table 7.4.1-1 (UMa, RMa) below 22.5 m / 10 m.
* ``tr36777-uma-av`` and ``tr36777-rma-av``: pick the LoS or NLoS formula per cell from ``los``.

Units follow the name suffixes; TR formulas use fc in GHz and distances in metres internally.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from sar_core.errors import ConfigError

FloatArray = npt.NDArray[np.float64]
ArrayLike = npt.ArrayLike

SPEED_OF_LIGHT_M_S = 299_792_458.0
# TR 38.901 writes its breakpoint distances with c = 3.0e8 m/s.
C_3GPP_M_S = 3.0e8
# Distances below 1 m are clamped so that log10 stays finite right at the antenna.
MIN_DISTANCE_M = 1.0

# COST-231 Hata validity range (COST Action 231 final report, ch. 4.4; the ranges the issue cites).
COST231_F_MHZ = (1500.0, 2000.0)
COST231_HB_M = (30.0, 200.0)
COST231_HR_M = (1.0, 10.0)
COST231_D_KM = (1.0, 20.0)
# The clamped variant extrapolates the Hata distance law below 1 km (the paper's whole region
# lies inside 0.71 km of the base station) but not below 20 m, where free space rules anyway.
COST231_CLAMPED_MIN_D_KM = 0.02

# Heights up to which TR 36.777 Annex B falls back to the terrestrial TR 38.901 formulas.
UMA_AV_TERRESTRIAL_MAX_H_M = 22.5
RMA_AV_TERRESTRIAL_MAX_H_M = 10.0
# TR 38.901 Table 7.4.1-1 RMa defaults: average building height and street width.
RMA_BUILDING_HEIGHT_M = 5.0
RMA_STREET_WIDTH_M = 20.0
# TR 38.901 Table 7.4.1-1 NOTE 1: effective environment height (the deterministic choice hE = 1 m).
UMA_ENVIRONMENT_HEIGHT_M = 1.0


def _arr(x: ArrayLike) -> FloatArray:
    return np.asarray(x, dtype=np.float64)


def _require_positive(name: str, value: ArrayLike) -> FloatArray:
    a = _arr(value)
    if not np.all(np.isfinite(a)) or np.any(a <= 0.0):
        shown = a.tolist() if a.size <= 8 else f"array with min {np.nanmin(a)}"
        raise ConfigError(name, shown, "finite numbers > 0")
    return a


# --------------------------------------------------------------------------- free space


def free_space_db(f_mhz: ArrayLike, d3d_m: ArrayLike) -> FloatArray:
    """Friis free-space path loss 20 log10(4 pi d f / c), dB.

    ``f_mhz`` > 0 in MHz, ``d3d_m`` in metres (clamped to >= 1 m).
    """
    f_hz = _require_positive("f_mhz", f_mhz) * 1e6
    d = np.maximum(_arr(d3d_m), MIN_DISTANCE_M)
    return 20.0 * np.log10(4.0 * np.pi * d * f_hz / SPEED_OF_LIGHT_M_S)


# --------------------------------------------------------------------------- COST-231 Hata


def cost231_alpha_db(f_mhz: ArrayLike, h_r_m: ArrayLike) -> FloatArray:
    """The paper's Eq. (3): alpha = (1.1 log f - 0.7) hR - (1.56 log f - 0.8), dB."""
    log_f = np.log10(_arr(f_mhz))
    return (1.1 * log_f - 0.7) * _arr(h_r_m) - (1.56 * log_f - 0.8)


def cost231_hata_db(
    f_mhz: ArrayLike, h_b_m: ArrayLike, h_r_m: ArrayLike, d_km: ArrayLike, c_m_db: float = 0.0
) -> FloatArray:
    """COST-231 Hata exactly as the paper's Eq. (2)-(3), dB.

    L = 46.3 + 33.9 log f - 13.82 log hB - alpha + (44.9 - 6.55 log hB) log d + Cm

    with f in MHz, hB (base-station antenna height) and hR (mobile height) in metres, d in km
    and Cm in dB (0 dB for medium cities and suburbs, 3 dB for metropolitan centres). No range is
    enforced: call ``cost231_validity_warnings`` to learn where the model is extrapolated.
    """
    f = _require_positive("f_mhz", f_mhz)
    h_b = _require_positive("h_bs_m", h_b_m)
    d = _require_positive("d_km", d_km)
    log_hb = np.log10(h_b)
    return (
        46.3
        + 33.9 * np.log10(f)
        - 13.82 * log_hb
        - cost231_alpha_db(f, h_r_m)
        + (44.9 - 6.55 * log_hb) * np.log10(d)
        + c_m_db
    )


def _range_warning(
    name: str, unit: str, values: ArrayLike, bounds: tuple[float, float], model: str
) -> list[str]:
    a = _arr(values)
    lo, hi = bounds
    out = a[(a < lo) | (a > hi)]
    if out.size == 0:
        return []
    got = f"{out.min():g}" if out.min() == out.max() else f"{out.min():g}..{out.max():g}"
    return [f"{name} {got} {unit} outside the {model} validity range [{lo:g}, {hi:g}] {unit}"]


def cost231_validity_warnings(
    f_mhz: ArrayLike, h_b_m: ArrayLike, h_r_m: ArrayLike, d_km: ArrayLike
) -> list[str]:
    """One warning per input outside the COST-231 Hata validity range (empty list if none).

    Ranges: f 1500-2000 MHz, hB 30-200 m, hR 1-10 m, d 1-20 km.
    """
    model = "COST-231 Hata"
    return (
        _range_warning("f", "MHz", f_mhz, COST231_F_MHZ, model)
        + _range_warning("hB", "m", h_b_m, COST231_HB_M, model)
        + _range_warning("hR", "m", h_r_m, COST231_HR_M, model)
        + _range_warning("d", "km", d_km, COST231_D_KM, model)
    )


def cost231_hata_clamped_db(
    f_mhz: ArrayLike, d3d_m: ArrayLike, h_b_m: ArrayLike, h_r_m: ArrayLike, c_m_db: float = 0.0
) -> FloatArray:
    """The paper's model made usable at UAV heights, dB.

    * hR is clamped to the model's range [1, 10] m, so a UAV higher than 10 m is treated like a
      10 m mobile (the literal alpha term would otherwise subtract 2.5-3 dB per metre);
    * d is the 3-D distance in km, clamped below at 0.02 km: the Hata distance law is
      extrapolated below its 1 km bound, as the paper does in its 1 km^2 region;
    * free-space loss on the 3-D distance is a floor (no model may predict less loss than free space).
    """
    d_km = np.clip(_arr(d3d_m) / 1000.0, COST231_CLAMPED_MIN_D_KM, COST231_D_KM[1])
    h_r = np.clip(_arr(h_r_m), *COST231_HR_M)
    hata = cost231_hata_db(f_mhz, h_b_m, h_r, d_km, c_m_db)
    return np.maximum(hata, free_space_db(f_mhz, d3d_m))


# --------------------------------------------------------------------------- TR 38.901 terrestrial


def tr38901_uma_los_db(
    f_mhz: ArrayLike, d2d_m: ArrayLike, d3d_m: ArrayLike, h_bs_m: ArrayLike, h_ut_m: ArrayLike
) -> FloatArray:
    """TR 38.901 Table 7.4.1-1, UMa LoS (valid 1.5 m <= hUT <= 22.5 m, 10 m <= d2D <= 5 km), dB.

    PL1 = 28.0 + 22 log10(d3D) + 20 log10(fc)                          for d2D <= d'BP
    PL2 = 28.0 + 40 log10(d3D) + 20 log10(fc) - 9 log10(d'BP^2 + (hBS - hUT)^2)   beyond,
    with d'BP = 4 (hBS - hE)(hUT - hE) fc / c (NOTE 1) and hE = 1 m.
    """
    fc_ghz = _require_positive("f_mhz", f_mhz) / 1000.0
    d3d = np.maximum(_arr(d3d_m), MIN_DISTANCE_M)
    h_bs, h_ut = _arr(h_bs_m), _arr(h_ut_m)
    h_e = UMA_ENVIRONMENT_HEIGHT_M
    d_bp = 4.0 * np.maximum(h_bs - h_e, 0.0) * np.maximum(h_ut - h_e, 0.0) * fc_ghz * 1e9 / C_3GPP_M_S
    pl1 = 28.0 + 22.0 * np.log10(d3d) + 20.0 * np.log10(fc_ghz)
    pl2 = (
        28.0 + 40.0 * np.log10(d3d) + 20.0 * np.log10(fc_ghz)
        - 9.0 * np.log10(np.maximum(d_bp**2 + (h_bs - h_ut) ** 2, MIN_DISTANCE_M))
    )
    return np.where(_arr(d2d_m) <= d_bp, pl1, pl2)


def tr38901_uma_nlos_db(
    f_mhz: ArrayLike, d2d_m: ArrayLike, d3d_m: ArrayLike, h_bs_m: ArrayLike, h_ut_m: ArrayLike
) -> FloatArray:
    """TR 38.901 Table 7.4.1-1, UMa NLoS = max(PL_UMa-LOS, PL'_UMa-NLOS), dB.

    PL' = 13.54 + 39.08 log10(d3D) + 20 log10(fc) - 0.6 (hUT - 1.5).
    """
    fc_ghz = _require_positive("f_mhz", f_mhz) / 1000.0
    d3d = np.maximum(_arr(d3d_m), MIN_DISTANCE_M)
    nlos = 13.54 + 39.08 * np.log10(d3d) + 20.0 * np.log10(fc_ghz) - 0.6 * (_arr(h_ut_m) - 1.5)
    return np.maximum(tr38901_uma_los_db(f_mhz, d2d_m, d3d_m, h_bs_m, h_ut_m), nlos)


def _rma_pl1(d3d: FloatArray, fc_ghz: FloatArray, h: float) -> FloatArray:
    return (
        20.0 * np.log10(40.0 * np.pi * d3d * fc_ghz / 3.0)
        + min(0.03 * h**1.72, 10.0) * np.log10(d3d)
        - min(0.044 * h**1.72, 14.77)
        + 0.002 * np.log10(h) * d3d
    )


def tr38901_rma_los_db(
    f_mhz: ArrayLike, d2d_m: ArrayLike, d3d_m: ArrayLike, h_bs_m: ArrayLike, h_ut_m: ArrayLike
) -> FloatArray:
    """TR 38.901 Table 7.4.1-1, RMa LoS (valid 10 m <= d2D <= 10 km, 1 m <= hUT <= 10 m), dB.

    PL1 = 20 log10(40 pi d3D fc / 3) + min(0.03 h^1.72, 10) log10(d3D)
          - min(0.044 h^1.72, 14.77) + 0.002 log10(h) d3D                for d2D <= dBP
    PL2 = PL1(dBP) + 40 log10(d3D / dBP)                                  beyond,
    with dBP = 2 pi hBS hUT fc / c (NOTE 5) and h = 5 m average building height.
    """
    fc_ghz = _require_positive("f_mhz", f_mhz) / 1000.0
    d3d = np.maximum(_arr(d3d_m), MIN_DISTANCE_M)
    h = RMA_BUILDING_HEIGHT_M
    d_bp = np.maximum(2.0 * np.pi * _arr(h_bs_m) * _arr(h_ut_m) * fc_ghz * 1e9 / C_3GPP_M_S, MIN_DISTANCE_M)
    pl1 = _rma_pl1(d3d, fc_ghz, h)
    pl2 = _rma_pl1(d_bp, fc_ghz, h) + 40.0 * np.log10(d3d / d_bp)
    return np.where(_arr(d2d_m) <= d_bp, pl1, pl2)


def tr38901_rma_nlos_db(
    f_mhz: ArrayLike, d2d_m: ArrayLike, d3d_m: ArrayLike, h_bs_m: ArrayLike, h_ut_m: ArrayLike
) -> FloatArray:
    """TR 38.901 Table 7.4.1-1, RMa NLoS = max(PL_RMa-LOS, PL'_RMa-NLOS), dB.

    PL' = 161.04 - 7.1 log10(W) + 7.5 log10(h) - (24.37 - 3.7 (h/hBS)^2) log10(hBS)
          + (43.42 - 3.1 log10(hBS)) (log10(d3D) - 3) + 20 log10(fc)
          - (3.2 (log10(11.75 hUT))^2 - 4.97),   W = 20 m, h = 5 m.
    """
    fc_ghz = _require_positive("f_mhz", f_mhz) / 1000.0
    d3d = np.maximum(_arr(d3d_m), MIN_DISTANCE_M)
    h_bs = _require_positive("h_bs_m", h_bs_m)
    h_ut = np.maximum(_arr(h_ut_m), MIN_DISTANCE_M)
    h, w = RMA_BUILDING_HEIGHT_M, RMA_STREET_WIDTH_M
    nlos = (
        161.04 - 7.1 * np.log10(w) + 7.5 * np.log10(h)
        - (24.37 - 3.7 * (h / h_bs) ** 2) * np.log10(h_bs)
        + (43.42 - 3.1 * np.log10(h_bs)) * (np.log10(d3d) - 3.0)
        + 20.0 * np.log10(fc_ghz)
        - (3.2 * np.log10(11.75 * h_ut) ** 2 - 4.97)
    )
    return np.maximum(tr38901_rma_los_db(f_mhz, d2d_m, d3d_m, h_bs_m, h_ut_m), nlos)


# --------------------------------------------------------------------------- TR 36.777 aerial


def _fs_term_db(fc_ghz: FloatArray) -> FloatArray:
    # 20 log10(40 pi fc / 3): free-space loss at 1 m with fc in GHz and c = 3e8 m/s.
    return 20.0 * np.log10(40.0 * np.pi * fc_ghz / 3.0)


def tr36777_uma_av_los_db(
    f_mhz: ArrayLike, d2d_m: ArrayLike, d3d_m: ArrayLike, h_bs_m: ArrayLike, h_ut_m: ArrayLike
) -> FloatArray:
    """TR 36.777 Table B-2, UMa-AV LoS, dB.

    1.5 m <= hUT <= 22.5 m: TR 38.901 UMa LoS (``tr38901_uma_los_db``);
    22.5 m < hUT <= 300 m, d2D <= 4 km: PL = 28.0 + 22 log10(d3D) + 20 log10(fc) (no breakpoint).
    """
    fc_ghz = _require_positive("f_mhz", f_mhz) / 1000.0
    d3d = np.maximum(_arr(d3d_m), MIN_DISTANCE_M)
    h_ut = np.maximum(_arr(h_ut_m), 1.5)
    aerial = 28.0 + 22.0 * np.log10(d3d) + 20.0 * np.log10(fc_ghz)
    ground = tr38901_uma_los_db(f_mhz, d2d_m, d3d_m, h_bs_m, h_ut)
    return np.where(h_ut > UMA_AV_TERRESTRIAL_MAX_H_M, aerial, ground)


def tr36777_uma_av_nlos_db(
    f_mhz: ArrayLike, d2d_m: ArrayLike, d3d_m: ArrayLike, h_bs_m: ArrayLike, h_ut_m: ArrayLike
) -> FloatArray:
    """TR 36.777 Table B-2, UMa-AV NLoS, dB.

    1.5 m <= hUT <= 22.5 m: TR 38.901 UMa NLoS (``tr38901_uma_nlos_db``);
    22.5 m < hUT (the table states 10-100 m; used here up to 300 m), d2D <= 4 km:
    PL = -17.5 + (46 - 7 log10(hUT)) log10(d3D) + 20 log10(40 pi fc / 3).
    As in TR 38.901 the NLoS loss is never below the LoS loss (the max only acts at d3D < ~15 m).
    """
    fc_ghz = _require_positive("f_mhz", f_mhz) / 1000.0
    d3d = np.maximum(_arr(d3d_m), MIN_DISTANCE_M)
    h_ut = np.maximum(_arr(h_ut_m), 1.5)
    aerial = -17.5 + (46.0 - 7.0 * np.log10(h_ut)) * np.log10(d3d) + _fs_term_db(fc_ghz)
    aerial = np.maximum(aerial, tr36777_uma_av_los_db(f_mhz, d2d_m, d3d_m, h_bs_m, h_ut))
    ground = tr38901_uma_nlos_db(f_mhz, d2d_m, d3d_m, h_bs_m, h_ut)
    return np.where(h_ut > UMA_AV_TERRESTRIAL_MAX_H_M, aerial, ground)


def tr36777_rma_av_los_db(
    f_mhz: ArrayLike, d2d_m: ArrayLike, d3d_m: ArrayLike, h_bs_m: ArrayLike, h_ut_m: ArrayLike
) -> FloatArray:
    """TR 36.777 Table B-2, RMa-AV LoS, dB.

    1.5 m <= hUT <= 10 m: TR 38.901 RMa LoS (``tr38901_rma_los_db``);
    10 m < hUT <= 300 m, d2D <= 10 km:
    PL = max(23.9 - 1.8 log10(hUT), 20) log10(d3D) + 20 log10(40 pi fc / 3).
    """
    fc_ghz = _require_positive("f_mhz", f_mhz) / 1000.0
    d3d = np.maximum(_arr(d3d_m), MIN_DISTANCE_M)
    h_ut = np.maximum(_arr(h_ut_m), 1.5)
    aerial = np.maximum(23.9 - 1.8 * np.log10(h_ut), 20.0) * np.log10(d3d) + _fs_term_db(fc_ghz)
    ground = tr38901_rma_los_db(f_mhz, d2d_m, d3d_m, h_bs_m, h_ut)
    return np.where(h_ut > RMA_AV_TERRESTRIAL_MAX_H_M, aerial, ground)


def tr36777_rma_av_nlos_db(
    f_mhz: ArrayLike, d2d_m: ArrayLike, d3d_m: ArrayLike, h_bs_m: ArrayLike, h_ut_m: ArrayLike
) -> FloatArray:
    """TR 36.777 Table B-2, RMa-AV NLoS, dB.

    1.5 m <= hUT <= 10 m: TR 38.901 RMa NLoS (``tr38901_rma_nlos_db``);
    10 m < hUT <= 300 m, d2D <= 10 km:
    PL = max(PL_RMa-AV-LOS, -12 + (35 - 5.3 log10(hUT)) log10(d3D) + 20 log10(40 pi fc / 3)).
    """
    fc_ghz = _require_positive("f_mhz", f_mhz) / 1000.0
    d3d = np.maximum(_arr(d3d_m), MIN_DISTANCE_M)
    h_ut = np.maximum(_arr(h_ut_m), 1.5)
    nlos = -12.0 + (35.0 - 5.3 * np.log10(h_ut)) * np.log10(d3d) + _fs_term_db(fc_ghz)
    aerial = np.maximum(tr36777_rma_av_los_db(f_mhz, d2d_m, d3d_m, h_bs_m, h_ut), nlos)
    ground = tr38901_rma_nlos_db(f_mhz, d2d_m, d3d_m, h_bs_m, h_ut)
    return np.where(h_ut > RMA_AV_TERRESTRIAL_MAX_H_M, aerial, ground)


# --------------------------------------------------------------------------- shadow-fading sigmas


def uma_av_sigma_db(h_ut_m: ArrayLike, los: ArrayLike) -> FloatArray:
    """Shadow-fading std of UMa-AV, dB: TR 36.777 Table B-3 above 22.5 m
    (LoS 4.64 exp(-0.0066 hUT), NLoS 6), TR 38.901 Table 7.4.1-1 below (LoS 4, NLoS 6)."""
    h = _arr(h_ut_m)
    aerial = h > UMA_AV_TERRESTRIAL_MAX_H_M
    los_sigma = np.where(aerial, 4.64 * np.exp(-0.0066 * h), 4.0)
    return np.where(np.asarray(los, dtype=bool), los_sigma, 6.0)


def rma_av_sigma_db(h_ut_m: ArrayLike, los: ArrayLike) -> FloatArray:
    """Shadow-fading std of RMa-AV, dB: TR 36.777 Table B-3 above 10 m
    (LoS 4.2 exp(-0.0046 hUT), NLoS 6), TR 38.901 Table 7.4.1-1 below
    (LoS 4, the before-breakpoint value that applies in a region this small; NLoS 8)."""
    h = _arr(h_ut_m)
    aerial = h > RMA_AV_TERRESTRIAL_MAX_H_M
    los_sigma = np.where(aerial, 4.2 * np.exp(-0.0046 * h), 4.0)
    nlos_sigma = np.where(aerial, 6.0, 8.0)
    return np.where(np.asarray(los, dtype=bool), los_sigma, nlos_sigma)


def _zero_sigma(h_ut_m: ArrayLike, los: ArrayLike) -> FloatArray:
    return np.zeros(np.broadcast(_arr(h_ut_m), np.asarray(los)).shape)


# --------------------------------------------------------------------------- registry

PathLossFn = Callable[[ArrayLike, ArrayLike, ArrayLike, ArrayLike, ArrayLike], FloatArray]
SigmaFn = Callable[[ArrayLike, ArrayLike], FloatArray]
WarnFn = Callable[[ArrayLike, ArrayLike, ArrayLike, ArrayLike, ArrayLike], list[str]]


@dataclass(frozen=True)
class PathLossModel:
    """A named path-loss model with its shadow-fading sigma and validity check.

    ``los_fn``/``nlos_fn`` are the same function for single-condition models; combined
    models choose per element from the ``los`` mask.
    """

    name: str
    description: str
    los_fn: PathLossFn
    nlos_fn: PathLossFn
    sigma_fn: SigmaFn
    warn_fn: WarnFn

    @property
    def uses_los(self) -> bool:
        """True if the LoS flag changes the result (combined models)."""
        return self.los_fn is not self.nlos_fn

    def pathloss_db(
        self,
        f_mhz: float,
        d2d_m: ArrayLike,
        d3d_m: ArrayLike,
        h_bs_m: ArrayLike,
        h_ut_m: ArrayLike,
        los: ArrayLike = True,
    ) -> FloatArray:
        """Path loss in dB for every element (broadcast over the array arguments)."""
        pl_los = self.los_fn(f_mhz, d2d_m, d3d_m, h_bs_m, h_ut_m)
        if not self.uses_los:
            return pl_los
        pl_nlos = self.nlos_fn(f_mhz, d2d_m, d3d_m, h_bs_m, h_ut_m)
        return np.where(np.asarray(los, dtype=bool), pl_los, pl_nlos)

    def shadow_sigma_db(self, h_ut_m: ArrayLike, los: ArrayLike = True) -> FloatArray:
        """Log-normal shadow-fading standard deviation in dB for every element."""
        return self.sigma_fn(h_ut_m, los)

    def validity_warnings(
        self, f_mhz: float, d2d_m: ArrayLike, d3d_m: ArrayLike, h_bs_m: ArrayLike, h_ut_m: ArrayLike
    ) -> list[str]:
        """Human-readable warnings for every input outside the model's stated validity."""
        return self.warn_fn(f_mhz, d2d_m, d3d_m, h_bs_m, h_ut_m)


def _cost231_raw(f_mhz, d2d_m, d3d_m, h_bs_m, h_ut_m) -> FloatArray:
    d_km = np.maximum(_arr(d3d_m), MIN_DISTANCE_M) / 1000.0
    return cost231_hata_db(f_mhz, h_bs_m, h_ut_m, d_km)


def _cost231_clamped(f_mhz, d2d_m, d3d_m, h_bs_m, h_ut_m) -> FloatArray:
    return cost231_hata_clamped_db(f_mhz, d3d_m, h_bs_m, h_ut_m)


def _free_space(f_mhz, d2d_m, d3d_m, h_bs_m, h_ut_m) -> FloatArray:
    return free_space_db(f_mhz, d3d_m)


def _warn_cost231(f_mhz, d2d_m, d3d_m, h_bs_m, h_ut_m) -> list[str]:
    return cost231_validity_warnings(f_mhz, h_bs_m, h_ut_m, _arr(d3d_m) / 1000.0)


def _warn_cost231_clamped(f_mhz, d2d_m, d3d_m, h_bs_m, h_ut_m) -> list[str]:
    notes = cost231_validity_warnings(f_mhz, h_bs_m, h_ut_m, _arr(d3d_m) / 1000.0)
    return [n + " (clamped model: hR clamped to [1, 10] m, free-space floor)" for n in notes]


def _warn_none(f_mhz, d2d_m, d3d_m, h_bs_m, h_ut_m) -> list[str]:
    return []


def _warn_tr36777(max_d2d_m: float, bs_range: tuple[float, float] | None, model: str) -> WarnFn:
    def warn(f_mhz, d2d_m, d3d_m, h_bs_m, h_ut_m) -> list[str]:
        notes = _range_warning("f", "MHz", f_mhz, (500.0, 6000.0), model)
        notes += _range_warning("hUT", "m", h_ut_m, (1.5, 300.0), model)
        notes += _range_warning("d2D", "m", d2d_m, (0.0, max_d2d_m), model)
        if bs_range is not None:
            notes += _range_warning("hBS", "m", h_bs_m, bs_range, model)
        return notes

    return warn


_UMA_WARN = _warn_tr36777(4000.0, None, "TR 36.777 UMa-AV")
_RMA_WARN = _warn_tr36777(10000.0, (10.0, 150.0), "TR 36.777 RMa-AV")

MODELS: dict[str, PathLossModel] = {
    m.name: m
    for m in (
        PathLossModel("free-space", "Friis free-space loss on the 3-D distance",
                      _free_space, _free_space, _zero_sigma, _warn_none),
        PathLossModel("cost231-hata", "COST-231 Hata exactly as the paper's Eq. (2)-(3), no clamping",
                      _cost231_raw, _cost231_raw, _zero_sigma, _warn_cost231),
        PathLossModel("cost231-hata-clamped", "COST-231 Hata, hR clamped to [1, 10] m, free-space floor",
                      _cost231_clamped, _cost231_clamped, _zero_sigma, _warn_cost231_clamped),
        PathLossModel("tr36777-uma-av-los", "3GPP TR 36.777 Table B-2 UMa-AV, LoS formula",
                      tr36777_uma_av_los_db, tr36777_uma_av_los_db,
                      lambda h, los: uma_av_sigma_db(h, np.ones_like(_arr(h), dtype=bool)), _UMA_WARN),
        PathLossModel("tr36777-uma-av-nlos", "3GPP TR 36.777 Table B-2 UMa-AV, NLoS formula",
                      tr36777_uma_av_nlos_db, tr36777_uma_av_nlos_db,
                      lambda h, los: uma_av_sigma_db(h, np.zeros_like(_arr(h), dtype=bool)), _UMA_WARN),
        PathLossModel("tr36777-uma-av", "3GPP TR 36.777 UMa-AV, LoS or NLoS from the geometric ray",
                      tr36777_uma_av_los_db, tr36777_uma_av_nlos_db, uma_av_sigma_db, _UMA_WARN),
        PathLossModel("tr36777-rma-av-los", "3GPP TR 36.777 Table B-2 RMa-AV, LoS formula",
                      tr36777_rma_av_los_db, tr36777_rma_av_los_db,
                      lambda h, los: rma_av_sigma_db(h, np.ones_like(_arr(h), dtype=bool)), _RMA_WARN),
        PathLossModel("tr36777-rma-av-nlos", "3GPP TR 36.777 Table B-2 RMa-AV, NLoS formula",
                      tr36777_rma_av_nlos_db, tr36777_rma_av_nlos_db,
                      lambda h, los: rma_av_sigma_db(h, np.zeros_like(_arr(h), dtype=bool)), _RMA_WARN),
        PathLossModel("tr36777-rma-av", "3GPP TR 36.777 RMa-AV, LoS or NLoS from the geometric ray",
                      tr36777_rma_av_los_db, tr36777_rma_av_nlos_db, rma_av_sigma_db, _RMA_WARN),
    )
}
MODEL_NAMES: tuple[str, ...] = tuple(MODELS)


def get_model(name: str) -> PathLossModel:
    """The registered model called ``name``; ConfigError listing the names otherwise."""
    try:
        return MODELS[name]
    except (KeyError, TypeError):
        raise ConfigError("radio.model", name, "one of " + ", ".join(MODEL_NAMES)) from None
