"""What ``sar-uav bench paper`` shows: the markdown table beside Table II, the README block, the PNGs.

* ``markdown_table``: one row per scenario and method, with the paper's Table II values in a
  row of their own above the scenario's methods; every figure is the mean over seeds with the
  half-width of its 95 % CI.
* ``write_readme``: replaces what lies between ``<!-- bench-paper:begin -->`` and
  ``<!-- bench-paper:end -->`` of a README with the table; nothing else in the file changes.
* ``render_bar_chart``: arrival, crash and outage per scenario, Table II beside each method.
* ``render_example_paths``: for each scenario, one destination flown by ``paper``, ``default``
  and ``min_outage`` over the coverage map of the layer the default flight spends most moves in.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from sar_tools.bench_paper import METHODS, SeedRun

BEGIN_MARKER = "<!-- bench-paper:begin -->"
END_MARKER = "<!-- bench-paper:end -->"

# The paper's Table II ("Trained Agents Evaluation Results"), per scenario, in %.
PAPER_TABLE_II: dict[str, dict[str, float]] = {
    "900mhz-5pct": {"arrival_pct": 100.0, "crash_pct": 0.0, "outage_pct": 1.0},
    "1800mhz-15pct": {"arrival_pct": 100.0, "crash_pct": 0.0, "outage_pct": 10.0},
    "2100mhz-30pct": {"arrival_pct": 90.0, "crash_pct": 10.0, "outage_pct": 25.0},
}
METHOD_COLOURS = {
    "table_ii": "0.35", "paper": "#ff7f0e", "default": "#1f77b4", "astar": "#9467bd", "min_outage": "#2ca02c",
    "min_longest_outage": "#17becf",
}
COLUMNS = (
    ("arrival_pct", "Arrival %", 1), ("crash_pct", "Crash %", 1), ("timeout_pct", "Timeout %", 1),
    ("outage_step_pct", "Outage steps %", 1), ("outage_flight_pct", "Outage flights %", 1),
    ("path_ratio_mean", "Path / A*", 3), ("extra_steps_mean", "Extra steps", 1),
    ("coverage_moves_mean", "Coverage moves", 1), ("longest_outage_s_mean", "Longest outage s", 1),
    ("failsafe_flight_pct", "Failsafe flights %", 1), ("handovers_mean", "Handovers", 1),
)


class MarkerError(Exception):
    """The README lacks the bench markers (or has them out of order)."""


def _cell(entry: Mapping[str, Any], key: str, digits: int) -> str:
    mean, half = entry.get(key), entry.get(key + "_ci95")
    if mean is None:
        return "n/a"
    text = f"{mean:.{digits}f}"
    return text if half is None else f"{text} ± {half:.{digits}f}"


def scenario_label(scenario: Mapping[str, Any]) -> str:
    return f"{scenario['f_mhz']:g} MHz, {100 * scenario['obstacle_density']:g} % obstacles"


def markdown_table(results: Mapping[str, Any], command: str = "") -> str:
    """The results of ``results_json`` as a markdown table with the Table II rows."""
    header = "| Scenario | Method | " + " | ".join(title for _, title, _ in COLUMNS) + " |"
    lines = [header, "|" + "---|" * (len(COLUMNS) + 2)]
    flights, seeds = 0, 0
    for scenario in results["scenarios"]:
        label = scenario_label(scenario)
        paper = PAPER_TABLE_II.get(scenario["name"])
        if paper is not None:
            row = {"arrival_pct": f"{paper['arrival_pct']:g}", "crash_pct": f"{paper['crash_pct']:g}",
                   "outage_step_pct": f"{paper['outage_pct']:g} ¹",
                   "outage_flight_pct": f"{paper['outage_pct']:g} ¹"}
            cells = [row.get(key, "–") for key, _, _ in COLUMNS]
            lines.append(f"| {label} | Table II (paper) | " + " | ".join(cells) + " |")
        for method in METHODS:
            entry = scenario["methods"][method]
            flights, seeds = int(entry["flights"]), int(entry["seeds"])
            cells = [_cell(entry, key, digits) for key, _, digits in COLUMNS]
            lines.append(f"| {'' if paper is not None else label} | {method} | " + " | ".join(cells) + " |")
    per_seed = flights // max(seeds, 1)
    notes = [
        "",
        f"{per_seed} random reachable destinations per seed, {seeds} seed(s) per scenario; "
        "mean ± half-width of the 95 % confidence interval over seeds (Student's t; none for one seed). "
        "Outage = a move into a cell whose SNR is below the threshold, on the scenario's radio map "
        "(the ground truth of every method). Path / A*, extra steps: arrived flights only. "
        "Longest outage: the longest run of consecutive outage cells, in s of flight time; failsafe "
        "flights: those with a run longer than sim.link_loss_timeout_s (5 s, ArduPilot FS_GCS_TIMEOUT), "
        "counted, not flown; handovers: A3 (3 dB, 160 ms) between the sectors.",
        "¹ Table II has one \"Outage Events\" figure per scenario; the paper's text reads it as the "
        "share of flights (1 %, 10 %) and of locations (25 %). It is shown under both outage columns.",
    ]
    if command:
        notes.append(f"Command: `{command}`")
    return "\n".join(lines + notes) + "\n"


def check_markers(path: str | os.PathLike[str]) -> tuple[str, int, int]:
    """(text, begin, end) of the README at ``path``: where its two bench markers are.

    Raises MarkerError if either marker is missing or the end comes first, and OSError
    (FileNotFoundError, ...) if the file cannot be read.
    """
    text = Path(path).read_text(encoding="utf-8")
    begin, end = text.find(BEGIN_MARKER), text.find(END_MARKER)
    if begin < 0 or end < 0 or end < begin:
        raise MarkerError(
            f"{path}: no '{BEGIN_MARKER}' ... '{END_MARKER}' block to write the table into; "
            "add both markers, in this order, where the table belongs"
        )
    return text, begin, end


def write_readme(path: str | os.PathLike[str], block: str) -> None:
    """Put ``block`` between the bench markers of the README at ``path``; nothing else changes.

    Raises MarkerError (see ``check_markers``; the file is not touched then) or OSError.
    """
    text, begin, end = check_markers(path)
    start = begin + len(BEGIN_MARKER)
    Path(path).write_text(text[:start] + "\n" + block.rstrip("\n") + "\n" + text[end:], encoding="utf-8")


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def render_bar_chart(results: Mapping[str, Any], path: str | os.PathLike[str]) -> None:
    """Arrival, crash and outage-step % per scenario: Table II and every method, with 95 % CIs."""
    plt = _pyplot()
    scenarios = results["scenarios"]
    panels = (("arrival_pct", "Arrival %"), ("crash_pct", "Crash %"), ("outage_step_pct", "Outage steps %"))
    series = ["table_ii", *METHODS]
    width = 0.8 / len(series)
    fig, axes = plt.subplots(1, len(panels), figsize=(15, 4.2))
    x = np.arange(len(scenarios))
    for ax, (key, title) in zip(axes, panels, strict=True):
        for n, name in enumerate(series):
            if name == "table_ii":
                paper_key = "outage_pct" if key == "outage_step_pct" else key
                values = [PAPER_TABLE_II.get(s["name"], {}).get(paper_key, np.nan) for s in scenarios]
                errors = [0.0] * len(scenarios)
                label = "Table II (paper)"
            else:
                values = [s["methods"][name][key] for s in scenarios]
                values = [np.nan if v is None else v for v in values]
                errors = [s["methods"][name].get(key + "_ci95") or 0.0 for s in scenarios]
                label = name
            ax.bar(x + (n - (len(series) - 1) / 2) * width, values, width, yerr=errors, capsize=2,
                   color=METHOD_COLOURS[name], label=label)
        ax.set_title(title)
        ax.set_xticks(x, [scenario_label(s).replace(", ", "\n") for s in scenarios])
        ax.grid(axis="y", alpha=0.3)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=len(series), fontsize=9)
    fig.suptitle("sar-uav bench paper: the paper's Table II beside this project's methods "
                 "(95 % CI over seeds)")
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    fig.savefig(path, dpi=110)
    plt.close(fig)


def example_destination(run: SeedRun) -> int:
    """Index of the flight to draw: the first destination whose A* path enters outage and that
    ``default`` and ``min_outage`` both reached (else the first destination)."""
    astar, default = run.of("astar"), run.of("default")
    for n, (a, d) in enumerate(zip(astar, default, strict=True)):
        if d.record.arrived and any(v < run.snr_threshold_db for v in a.record.snr_db[1:]):
            return n
    return 0


def render_example_paths(runs: Sequence[SeedRun], path: str | os.PathLike[str]) -> None:
    """One panel per scenario (its seed-0 run, which must carry ``maps``): paths over coverage."""
    plt = _pyplot()
    from matplotlib.colors import ListedColormap

    shown = [r for r in runs if r.maps is not None]
    fig, axes = plt.subplots(1, max(len(shown), 1), figsize=(5.2 * max(len(shown), 1), 5.4), squeeze=False)
    for ax, run in zip(axes[0], shown, strict=False):
        n = example_destination(run)
        flights = {m: run.of(m)[n] for m in ("paper", "default", "min_outage")}
        layers = [c[2] for c in flights["default"].record.cells]
        k = int(np.bincount(layers).argmax())
        assert run.maps is not None
        snr = run.maps.snr_db[:, :, k]
        solid = run.maps.occupied[:, :, k]
        with np.errstate(invalid="ignore"):
            classes = np.where(solid, 2, np.where(snr >= run.snr_threshold_db, 0, 1))
        ax.imshow(classes.T, origin="lower", cmap=ListedColormap(["#e8f1fa", "#f4a3a3", "0.55"]),
                  vmin=0, vmax=2, interpolation="nearest")
        for method, flight in flights.items():
            cells = np.asarray(flight.record.cells)
            out = sum(1 for v in flight.record.snr_db[1:] if v < run.snr_threshold_db)
            ax.plot(cells[:, 0], cells[:, 1], color=METHOD_COLOURS[method], lw=1.8,
                    label=f"{method}: {flight.record.outcome.value}, {flight.record.steps} moves, "
                          f"{out} in outage")
        start, goal = flights["default"].record.cells[0], flights["default"].destination_cell
        ax.plot(*start[:2], "k^", ms=8, label="take-off")
        ax.plot(*goal[:2], "k*", ms=11, label=f"destination {list(goal)}")
        ax.set_title(f"{run.scenario}, seed {run.seed}: layer k = {k} (red = outage, grey = solid)",
                     fontsize=9)
        ax.set_xlabel("i (east, cells)")
        ax.set_ylabel("j (north, cells)")
        ax.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
