"""``sar-uav mission --geojson``: the flown track and the coverage holes of a mission as GeoJSON.

The track is the report's flown cells (their centres, one Point per step with its SNR), the
holes are the radio map's outage cells in every layer the track passed through, and the
region, base station and take-off come with them (``sar_core.geojson``).
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from typing import Any

from sar_core.geojson import (
    feature_collection,
    hole_features,
    require_origin,
    site_features,
    track_features,
    write_geojson,
)
from sar_core.radio_map import RadioMap
from sar_core.world import World

from sar_tools.cli import UserError

__all__ = ["flight_collection", "require_origin", "write_flight_geojson"]

STEP_KEYS = ("cell", "snr_db", "map_snr_db", "source")
TRACK_KEYS = ("scenario", "namespace", "outcome", "arrived", "path_length_m", "outage_pct",
              "snr_threshold_db", "goal_m")


def flight_collection(report: Mapping[str, Any], world: World, radio_map: RadioMap) -> dict[str, Any]:
    """The FeatureCollection of a mission report (``mission_report.build_report``) over its world."""
    flown = report["flown"]
    steps = [{key: step.get(key) for key in STEP_KEYS} for step in flown]
    layers = {int(step["cell"][2]) for step in flown}
    return feature_collection([
        *site_features(world),
        *track_features(world, [step["position_m"] for step in flown], steps,
                        {key: report.get(key) for key in TRACK_KEYS}),
        *hole_features(world, radio_map.outage_mask() & ~world.occupied, layers),  # flyable holes only
    ])


def write_flight_geojson(
    path: str | os.PathLike[str], report: Mapping[str, Any], world: World, radio_map: RadioMap
) -> None:
    """Write ``flight_collection`` to ``path``; an unwritable path is a UserError (one line, exit 2)."""
    collection = flight_collection(report, world, radio_map)
    try:
        write_geojson(path, collection)
    except OSError as error:
        raise UserError(f"cannot write {path}: {error.strerror or error}") from error
