"""The LTE bearer of the operator's link: from the quality on ``link`` to packet loss and delay (pure).

The mapping follows what an LTE bearer does with a given SINR (docs/ground-link.md, "Mapping"):

1. *Effective SINR.* ``sinr_db`` when the sample has it (a network scenario); else the SNR
   moved onto the SINR scale by its threshold, ``sinr_threshold + (snr - snr_threshold)``, so
   that both kinds of scenario go down exactly at their own outage threshold.
2. *Up or down.* Down below ``radio.sinr_threshold_db`` (-6 dB, the LTE out-of-sync
   convention), which lies just above the 10 % BLER point of the most robust CQI (-6.7 dB).
3. *Link adaptation.* The scheduler picks the highest CQI whose 10 % BLER SINR is at or below
   the effective SINR (``CQI_SINR_10PCT_BLER_DB``), and sends ``CQI_EFFICIENCY`` bits per
   resource element (3GPP TS 36.213 Table 7.2.3-1).
4. *BLER waterfall.* First-transmission BLER of that CQI: ``1 / (1 + exp(k (s - s50)))``, with
   ``s50`` placed so that the BLER is 10 % at the CQI's threshold. HARQ with chase combining:
   attempt n decodes at ``s + 10 log10(n)``; a transport block is lost after
   ``harq_max_transmissions`` failures.
5. *A message* of L bytes takes ``ceil(8 L / bits_per_tti)`` transport blocks of 1 ms; it is lost
   when any of them is, and arrives after its airtime, the HARQ retransmissions of its slowest
   block (``harq_rtt_ms`` each) and ``core_delay_ms``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from sar_network.config import GroundLinkConfig

# SINR (dB) at which each CQI 1..15 reaches 10 % BLER on an AWGN channel, SISO (link-level
# results of the Vienna LTE simulator, as tabulated by Kawser et al. 2012 and used by many
# system-level studies); rounded to 0.1 dB.
CQI_SINR_10PCT_BLER_DB = np.array(
    [-6.7, -4.7, -2.3, 0.2, 2.4, 4.3, 5.9, 8.1, 10.3, 11.7, 14.1, 16.3, 18.7, 21.0, 22.7]
)
# Bits per resource element of CQI 1..15 (3GPP TS 36.213 Table 7.2.3-1, 4-bit CQI table).
CQI_EFFICIENCY = np.array(
    [0.1523, 0.2344, 0.3770, 0.6016, 0.8770, 1.1758, 1.4766, 1.9141,
     2.4063, 2.7305, 3.3223, 3.9023, 4.5234, 5.1152, 5.5547]
)
TARGET_BLER = 0.1
"""First-transmission BLER that LTE link adaptation aims at (the CQI definition of TS 36.213 7.2.3)."""
SUBCARRIERS_PER_RB = 12
SYMBOLS_PER_TTI = 14
TTI_MS = 1.0
MS_PER_NS = 1e-6


def effective_sinr_db(
    values: Mapping[str, float], snr_threshold_db: float, sinr_threshold_db: float
) -> float | None:
    """The SINR the mapping uses: ``sinr_db`` if present, else the SNR shifted by its threshold;
    None when the sample has neither or it is not finite."""
    if "sinr_db" in values:
        sinr = float(values["sinr_db"])
    elif "snr_db" in values:
        sinr = sinr_threshold_db + float(values["snr_db"]) - snr_threshold_db
    else:
        return None
    return sinr if math.isfinite(sinr) else None


@dataclass(frozen=True)
class LinkState:
    """What the bearer can do at one SINR: down, or up with a CQI, a rate and per-attempt BLERs."""

    up: bool
    sinr_db: float
    cqi: int = 0
    bits_per_tti: float = 0.0
    attempt_bler: tuple[float, ...] = ()

    @property
    def residual_bler(self) -> float:
        """Probability that one transport block fails every HARQ attempt."""
        return float(np.prod(self.attempt_bler)) if self.up else 1.0


DOWN = LinkState(up=False, sinr_db=-math.inf)


@dataclass(frozen=True)
class Transmission:
    """One message sent over an up link: airtime, HARQ delay, whether it was lost (ms, sim time)."""

    airtime_ms: float
    harq_delay_ms: float
    lost: bool


class BearerModel:
    """The mapping above for one bearer: ``n_rb`` resource blocks, outage at ``outage_sinr_db``."""

    def __init__(self, config: GroundLinkConfig, n_rb: int, outage_sinr_db: float) -> None:
        self.config = config
        self.outage_sinr_db = float(outage_sinr_db)
        self.res_per_tti = (n_rb * SUBCARRIERS_PER_RB * SYMBOLS_PER_TTI
                            * (1.0 - config.control_overhead) * config.resource_share)

    def bler(self, sinr_db: float, cqi: int) -> float:
        """First-transmission BLER of ``cqi`` (1..15) at ``sinr_db``: 10 % at the CQI's threshold."""
        k = self.config.bler_slope_per_db
        s50 = CQI_SINR_10PCT_BLER_DB[cqi - 1] - math.log(1.0 / TARGET_BLER - 1.0) / k
        return 1.0 / (1.0 + math.exp(min(700.0, k * (sinr_db - s50))))

    def state(self, sinr_db: float | None) -> LinkState:
        """Down when there is no SINR or it is below the outage threshold, else up at its CQI."""
        if sinr_db is None or not math.isfinite(sinr_db) or sinr_db < self.outage_sinr_db:
            return DOWN
        cqi = max(1, int(np.searchsorted(CQI_SINR_10PCT_BLER_DB, sinr_db, side="right")))
        blers = tuple(self.bler(sinr_db + 10.0 * math.log10(n), cqi)
                      for n in range(1, self.config.harq_max_transmissions + 1))
        return LinkState(True, float(sinr_db), cqi, self.res_per_tti * CQI_EFFICIENCY[cqi - 1], blers)

    def blocks(self, state: LinkState, size_bytes: int) -> int:
        """Transport blocks (1 ms each) a message of ``size_bytes`` needs on an up link."""
        return max(1, math.ceil(8 * size_bytes / state.bits_per_tti))

    def loss_probability(self, state: LinkState, size_bytes: int) -> float:
        """Probability that a message is lost: any of its blocks fails every HARQ attempt (1 when down)."""
        if not state.up:
            return 1.0
        # 1 - (1 - r)^n without the cancellation that rounds a residual BLER of 1e-17 to 0.
        return -math.expm1(self.blocks(state, size_bytes) * math.log1p(-state.residual_bler))

    def mean_delay_ms(self, state: LinkState, size_bytes: int) -> float:
        """Mean one-way delay of a message that arrives: airtime, mean HARQ retransmissions of one
        block, core delay (the slowest of many blocks is not averaged here: docs table only)."""
        if not state.up:
            return math.inf
        survive, retx = 1.0, 0.0
        for bler in state.attempt_bler[:-1]:
            survive *= bler
            retx += survive
        airtime_ms = self.blocks(state, size_bytes) * TTI_MS
        return airtime_ms + retx * self.config.harq_rtt_ms + self.config.core_delay_ms

    def sample(self, state: LinkState, size_bytes: int, rng: np.random.Generator) -> Transmission:
        """Draw one message's HARQ outcome per block: airtime, the slowest block's retransmission
        delay, and whether a block failed every attempt."""
        blocks = self.blocks(state, size_bytes)
        fails = rng.random((blocks, len(state.attempt_bler))) < np.asarray(state.attempt_bler)
        # Attempts of a block = 1 + the failures before its first success.
        decoded = ~fails
        first_ok = np.where(decoded.any(axis=1), decoded.argmax(axis=1), len(state.attempt_bler))
        lost = bool((first_ok >= len(state.attempt_bler)).any())
        retransmissions = int(first_ok[first_ok < len(state.attempt_bler)].max(initial=0))
        return Transmission(blocks * TTI_MS, retransmissions * self.config.harq_rtt_ms, lost)
