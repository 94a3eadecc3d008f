"""Training-reward curves as PNG (the paper's Fig. 4 and Fig. 5)."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import numpy.typing as npt


def moving_average(values: npt.ArrayLike, window: int) -> npt.NDArray[np.float64]:
    """Trailing mean over up to ``window`` values (shorter at the start), same length as ``values``."""
    x = np.asarray(values, dtype=np.float64)
    if x.ndim != 1:
        raise ValueError("moving_average needs a 1-D series")
    window = max(1, int(window))
    csum = np.concatenate([[0.0], np.cumsum(x)])
    idx = np.arange(1, x.size + 1)
    lo = np.maximum(idx - window, 0)
    return (csum[idx] - csum[lo]) / (idx - lo)


def render_reward_curves(
    path: str,
    curves: Mapping[str, npt.ArrayLike],
    title: str,
    ylabel: str = "average reward per episode",
    window: int | None = None,
) -> None:
    """Write one PNG with a smoothed curve per label.

    ``curves`` maps a legend label to the per-episode values; each is drawn as a trailing
    moving average over ``window`` episodes (default: 2 % of the longest series, >= 1).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    longest = max((np.asarray(v).size for v in curves.values()), default=1)
    window = max(1, longest // 50) if window is None else window
    fig, ax = plt.subplots(figsize=(7.0, 4.2), dpi=120)
    for label, values in curves.items():
        y = moving_average(values, window)
        ax.plot(np.arange(1, y.size + 1), y, label=label, linewidth=1.4)
    ax.axhline(0.0, color="0.6", linewidth=0.8)
    ax.set_xlabel("episode")
    ax.set_ylabel(f"{ylabel} (moving average of {window})")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
