"""Search missions: the planning core (pure numpy, no rclpy); see ``sar_search.plan``."""

from sar_search.plan import (
    PATTERNS,
    SearchPlan,
    SensorConfig,
    UavSpec,
    gap_waypoints,
    load_area_geojson,
    plan_search,
    reassign_lost,
    seen_columns,
    track_through,
)

__all__ = [
    "PATTERNS", "SearchPlan", "SensorConfig", "UavSpec", "gap_waypoints", "load_area_geojson",
    "plan_search", "reassign_lost", "seen_columns", "track_through",
]
