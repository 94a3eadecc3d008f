"""Downlink link budget: received power, RSRP and SNR from the path loss (all in dB units).

    P_rx  [dBm] = P_tx + G_bs + G_ue - L_other - PL - S
    RSRP  [dBm] = P_rx - 10 log10(12 N_RB)                  (power of one resource element)
    N     [dBm] = -174 + 10 log10(B_Hz) + NF                 (thermal noise in the channel)
    SNR   [dB]  = P_rx - N

with P_tx the base-station transmit power spread evenly over the 12 N_RB subcarriers of the
LTE channel, G_bs the sector element gain towards the UAV, G_ue the UAV antenna gain, L_other
cable and other fixed losses, PL the path loss, S the shadow fading (positive = extra loss),
B the channel bandwidth and NF the UAV receiver noise figure. The SNR is wideband (full
channel, full load, no interference), so SNR = RSRP - (N - 10 log10(12 N_RB)).
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from sar_core.errors import ConfigError

THERMAL_NOISE_DBM_PER_HZ = -174.0
SUBCARRIERS_PER_RB = 12

# LTE channel bandwidths (MHz) and their numbers of resource blocks (3GPP TS 36.101 Table 5.6-1).
LTE_RESOURCE_BLOCKS: dict[float, int] = {1.4: 6, 3.0: 15, 5.0: 25, 10.0: 50, 15.0: 75, 20.0: 100}


def resource_blocks(bandwidth_mhz: float) -> int:
    """N_RB of an LTE channel bandwidth; ConfigError for a bandwidth that is not an LTE one."""
    for bw, n_rb in LTE_RESOURCE_BLOCKS.items():
        if isinstance(bandwidth_mhz, (int, float)) and math.isclose(bandwidth_mhz, bw):
            return n_rb
    raise ConfigError(
        "radio.bandwidth_mhz", bandwidth_mhz, "one of " + ", ".join(f"{b:g}" for b in LTE_RESOURCE_BLOCKS)
    )


def noise_power_dbm(bandwidth_mhz: float, noise_figure_db: float) -> float:
    """Thermal noise power in the channel plus the receiver noise figure, dBm."""
    return THERMAL_NOISE_DBM_PER_HZ + 10.0 * math.log10(bandwidth_mhz * 1e6) + noise_figure_db


def received_power_dbm(
    tx_power_dbm: float,
    pathloss_db: npt.ArrayLike,
    bs_gain_dbi: npt.ArrayLike = 0.0,
    ue_gain_dbi: float = 0.0,
    other_losses_db: float = 0.0,
    shadowing_db: npt.ArrayLike = 0.0,
) -> npt.NDArray[np.float64]:
    """Total received power over the channel, dBm."""
    return (
        tx_power_dbm + np.asarray(bs_gain_dbi, dtype=np.float64) + ue_gain_dbi - other_losses_db
        - np.asarray(pathloss_db, dtype=np.float64) - np.asarray(shadowing_db, dtype=np.float64)
    )


def rsrp_dbm(received_dbm: npt.ArrayLike, bandwidth_mhz: float) -> npt.NDArray[np.float64]:
    """Reference-signal received power: the received power of one of the 12 N_RB resource elements, dBm."""
    n_re = SUBCARRIERS_PER_RB * resource_blocks(bandwidth_mhz)
    return np.asarray(received_dbm, dtype=np.float64) - 10.0 * math.log10(n_re)


def snr_db(
    received_dbm: npt.ArrayLike, bandwidth_mhz: float, noise_figure_db: float
) -> npt.NDArray[np.float64]:
    """Wideband signal-to-noise ratio, dB."""
    return np.asarray(received_dbm, dtype=np.float64) - noise_power_dbm(bandwidth_mhz, noise_figure_db)
