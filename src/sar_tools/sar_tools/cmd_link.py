"""``sar-uav link``: path loss of a model for a given geometry, or the link at a point of a scenario.

    sar-uav link --model M --f-mhz F --h-bs-m H --h-uav-m H --d2d-m D [--condition los|nlos] [--json]
    sar-uav link --scenario NAME --at X Y Z [--model M] [--f-mhz F] [--json]

The first form prints the path loss in dB, the model's shadow-fading sigma and every validity
warning. The second builds the scenario's world and radio map and prints, for the cell that holds
the ENU point (metres), LoS, path loss, antenna gain, shadowing, RSRP, SNR and whether it is in outage.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
from typing import Any

import numpy as np
from sar_core.errors import ConfigError
from sar_core.pathloss import MODEL_NAMES, get_model
from sar_core.radio_map import RadioConfig, cell_link, compute_radio_map


def register(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    parser = subparsers.add_parser(
        "link",
        help="path loss of a radio model, or LoS/RSRP/SNR at a point of a scenario",
        description=__doc__.split("\n\n")[0],
        epilog="Models: " + ", ".join(MODEL_NAMES),
    )
    parser.add_argument("--model", help=f"path-loss model (default {RadioConfig().model}, or the scenario's)")
    parser.add_argument("--f-mhz", type=float, help="carrier frequency, MHz")
    parser.add_argument("--h-bs-m", type=float, help="base-station antenna height (default 60), m")
    parser.add_argument("--h-uav-m", type=float, help="UAV height above the ground, m")
    parser.add_argument("--d2d-m", type=float, help="horizontal distance base station - UAV, m")
    parser.add_argument(
        "--condition", choices=("los", "nlos"), default="los",
        help="LoS state for the combined models without a scenario (default los)",
    )
    parser.add_argument("--scenario", help="scenario name or YAML path (config/<name>.yaml)")
    parser.add_argument(
        "--at", type=float, nargs=3, metavar=("X", "Y", "Z"), help="ENU point in the scenario, m"
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.set_defaults(func=run)
    return parser


def _finite(name: str, value: float | None, accepted: str, positive: bool = False) -> float:
    if value is None or not math.isfinite(value) or (positive and value <= 0) or (not positive and value < 0):
        raise ConfigError(name, value, accepted)
    return float(value)


def geometry_report(args: argparse.Namespace) -> dict[str, Any]:
    """Path loss of ``args.model`` for the geometry given on the command line."""
    model = get_model(args.model or RadioConfig().model)
    f_mhz = _finite("--f-mhz", args.f_mhz, "a carrier frequency > 0 MHz (required without --scenario)", True)
    h_bs = _finite("--h-bs-m", 60.0 if args.h_bs_m is None else args.h_bs_m, "a height > 0 m", True)
    h_uav = _finite("--h-uav-m", args.h_uav_m, "a height >= 0 m (required without --scenario)")
    d2d = _finite("--d2d-m", args.d2d_m, "a distance >= 0 m (required without --scenario)")
    d3d = math.hypot(d2d, h_uav - h_bs)
    los = args.condition == "los"
    pathloss = float(model.pathloss_db(f_mhz, d2d, d3d, h_bs, h_uav, los))
    return {
        "model": model.name,
        "description": model.description,
        "f_mhz": f_mhz,
        "h_bs_m": h_bs,
        "h_uav_m": h_uav,
        "d2d_m": d2d,
        "d3d_m": d3d,
        "condition": args.condition if model.uses_los else None,
        "pathloss_db": pathloss,
        "shadow_sigma_db": float(model.shadow_sigma_db(h_uav, los)),
        "warnings": model.validity_warnings(f_mhz, d2d, d3d, h_bs, h_uav),
    }


def scenario_report(args: argparse.Namespace) -> dict[str, Any]:
    """LoS, path loss, RSRP and SNR of the scenario's radio map at the cell holding ``args.at``."""
    from sar_core.scenario import load_scenario
    from sar_core.world import build_world

    for flag, value in (("--h-bs-m", args.h_bs_m), ("--h-uav-m", args.h_uav_m), ("--d2d-m", args.d2d_m)):
        if value is not None:
            raise ConfigError(flag, value, "nothing with --scenario (the geometry comes from --at)")
    if args.at is None:
        raise ConfigError("--at", None, "an ENU point X Y Z in metres (required with --scenario)")
    scenario = load_scenario(args.scenario)
    radio = scenario.section(RadioConfig, "radio.")
    changes = {k: v for k, v in (("model", args.model), ("f_mhz", args.f_mhz)) if v is not None}
    if "model" in changes:
        get_model(changes["model"])
    radio = dataclasses.replace(radio, **changes)
    world = build_world(scenario.world)
    cell = world.grid.cell_of(args.at)
    radio_map = compute_radio_map(world, radio)
    centre = world.grid.cell_center_m(cell)
    bs = world.bs_position_m
    h_bs = float(bs[2] - world.ground_height_m[world.grid.cell_of((bs[0], bs[1], 0.0))[:2]])
    h_uav = float(centre[2] - world.ground_height_m[cell[0], cell[1]])
    d2d = float(math.hypot(centre[0] - bs[0], centre[1] - bs[1]))
    d3d = float(math.hypot(d2d, centre[2] - bs[2]))
    link = cell_link(radio_map, cell)
    solid = bool(world.occupied[cell])
    warnings = [] if solid else get_model(radio.model).validity_warnings(radio.f_mhz, d2d, d3d, h_bs, h_uav)
    report: dict[str, Any] = {
        "scenario": scenario.name,
        "model": radio.model,
        "f_mhz": radio.f_mhz,
        "at_m": [float(v) for v in args.at],
        "cell_center_m": centre.tolist(),
        "solid": solid,
        "h_bs_m": h_bs,
        "h_uav_m": h_uav,
        "d2d_m": d2d,
        "d3d_m": d3d,
        "snr_threshold_db": radio.snr_threshold_db,
        **link,
        "warnings": warnings,
    }
    if solid:
        report["outage"] = None
    return {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in report.items()}


def _fmt(value: Any, unit: str = "") -> str:
    if value is None:
        return "n/a"
    if isinstance(value, (float, np.floating)):
        return f"{value:.2f}{(' ' + unit) if unit else ''}"
    return str(value)


def print_human(report: dict[str, Any]) -> None:
    if "scenario" in report:
        print(f"scenario {report['scenario']}: {report['model']} at {report['f_mhz']:g} MHz")
        print(f"point {report['at_m']} m -> cell {report['cell']} (centre {report['cell_center_m']} m)")
        if report["solid"]:
            print("the cell is solid (terrain or obstacle): no link")
    else:
        print(f"model {report['model']}: {report['description']}")
        condition = f", {report['condition'].upper()}" if report["condition"] else ""
        print(f"f {report['f_mhz']:g} MHz{condition}")
    print(
        f"hBS {_fmt(report['h_bs_m'], 'm')}, hUAV {_fmt(report['h_uav_m'], 'm')}, "
        f"d2D {_fmt(report['d2d_m'], 'm')}, d3D {_fmt(report['d3d_m'], 'm')}"
    )
    print(f"path loss: {_fmt(report['pathloss_db'], 'dB')}")
    if "scenario" in report:
        if not report["solid"]:
            print(f"LoS: {'yes' if report['los'] else 'no'}")
            gain, shadow = _fmt(report["bs_gain_dbi"], "dBi"), _fmt(report["shadowing_db"], "dB")
            print(f"antenna gain: {gain}, shadowing: {shadow}")
            print(f"RSRP: {_fmt(report['rsrp_dbm'], 'dBm')}")
            state = "OUTAGE" if report["outage"] else "ok"
            threshold = report["snr_threshold_db"]
            print(f"SNR: {_fmt(report['snr_db'], 'dB')} (threshold {threshold:g} dB: {state})")
    else:
        print(f"shadow-fading sigma: {_fmt(report['shadow_sigma_db'], 'dB')}")
    for warning in report["warnings"]:
        print(f"warning: {warning}")


def run(args: argparse.Namespace) -> int:
    if args.scenario is None and args.at is not None:
        raise ConfigError("--at", args.at, "a point only together with --scenario NAME")
    report = scenario_report(args) if args.scenario is not None else geometry_report(args)
    if args.json:
        print(json.dumps(report, sort_keys=True))
    else:
        print_human(report)
    return 0
