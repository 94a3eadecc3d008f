"""Search patterns as pure geometry in the ``map`` frame (x east, y north, metres).

* **Boustrophedon lanes** over a set of column centres: parallel lanes ``spacing_m`` apart, swept
  back and forth. The sweep direction is the one with the fewest lane segments, hence the
  fewest turns, among east, north and the directions of the edges of the set's convex hull:
  for a convex shape the number of lanes is its width across the sweep divided by the
  spacing, and the least width of a convex polygon is taken across one of its edges (Huang,
  "Optimal line-sweep-based decompositions for coverage algorithms", ICRA 2001).
* **Expanding square (SS)** and **sector search (VS)** around a datum, as the IAMSAR Manual
  Vol. II (IMO/ICAO, 2022 edition, section 5 "Search techniques and operations", search
  patterns) draws them: the expanding square starts at the datum, its legs grow by one track
  spacing S every second leg (S, S, 2S, 2S, 3S, ...), and every turn is 90 deg to the right; the
  sector search flies three equilateral triangles of side R that share the datum, every turn
  120 deg to the right, passing straight through the datum between them, and a second pattern,
  turned 30 deg to the right of the first, follows it.

Headings are compass-like but in ENU: degrees counter-clockwise from east (0 = east, 90 = north).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from sar_core.errors import ConfigError

XY = tuple[float, float]


@dataclass(frozen=True)
class Lanes:
    """A boustrophedon sweep: its direction, its segments in flying order, its turn count.

    Attributes:
        angle_deg: direction of the lanes, degrees counter-clockwise from east, in [0, 180).
        segments: each lane segment as (start, end) points, metres, in the order flown.
        turns: turns between segments (one per change of lane segment).
    """

    angle_deg: float
    segments: list[tuple[XY, XY]]

    @property
    def turns(self) -> int:
        return max(0, len(self.segments) - 1)


def _hull_edge_angles(points: npt.NDArray[np.float64]) -> list[float]:
    import shapely

    hull = shapely.convex_hull(shapely.multipoints(points))
    if hull.geom_type != "Polygon":
        return []
    ring = np.asarray(hull.exterior.coords)
    d = np.diff(ring, axis=0)
    return [math.degrees(math.atan2(dy, dx)) % 180.0 for dx, dy in d if math.hypot(dx, dy) > 0]


def _segments_at(
    points: npt.NDArray[np.float64], angle_deg: float, spacing_m: float, gap_m: float,
) -> list[list[tuple[float, float, float]]]:
    """Per lane band (in order across the sweep): its segments as (v, u_start, u_end)."""
    a = math.radians(angle_deg)
    u = points[:, 0] * math.cos(a) + points[:, 1] * math.sin(a)
    v = -points[:, 0] * math.sin(a) + points[:, 1] * math.cos(a)
    cell_m = gap_m / 2.0
    v0 = v.min() - cell_m / 2.0
    band = np.floor((v - v0) / spacing_m).astype(np.int64)
    lanes = []
    for b in np.unique(band):
        in_band = band == b
        bu, bv = u[in_band], v[in_band]
        order = np.argsort(bu)
        bu, bv = bu[order], bv[order]
        # A jump along the lane wider than gap_m (a notch of the shape) starts a new segment.
        cuts = np.flatnonzero(np.diff(bu) > gap_m) + 1
        segs = []
        for su, sv in zip(np.split(bu, cuts), np.split(bv, cuts), strict=True):
            segs.append(((float(sv.min()) + float(sv.max())) / 2.0, float(su[0]), float(su[-1])))
        lanes.append(segs)
    return lanes


def _to_xy(angle_deg: float, u: float, v: float) -> XY:
    a = math.radians(angle_deg)
    return (u * math.cos(a) - v * math.sin(a), u * math.sin(a) + v * math.cos(a))


def boustrophedon(
    points_xy_m: npt.ArrayLike, spacing_m: float, cell_m: float, start_xy_m: XY,
    angle_deg: float | None = None,
) -> Lanes:
    """Lanes over the column centres ``points_xy_m`` [n, 2], swept from the end nearest ``start_xy_m``.

    Args:
        points_xy_m: centres of the columns to sweep, metres.
        spacing_m: distance between lanes, metres (> 0).
        cell_m: column size, metres; a jump of more than two columns along a lane splits it.
        start_xy_m: where the UAV comes from (its take-off or present position).
        angle_deg: force the lane direction; None = the direction of fewest turns.

    Segments are flown in nearest-next order: from the current position, the nearest end of
    an unflown segment, then along it. On a convex shape that is the plain back-and-forth.
    """
    if not spacing_m > 0:
        raise ConfigError("spacing_m", spacing_m, "a lane spacing > 0 metres")
    points = np.asarray(points_xy_m, dtype=np.float64).reshape(-1, 2)
    if len(points) == 0:
        return Lanes(0.0 if angle_deg is None else angle_deg, [])
    gap_m = 2.0 * cell_m
    if angle_deg is None:
        candidates = sorted({0.0, 90.0, *(round(a, 6) for a in _hull_edge_angles(points))})
        scored = []
        for a in candidates:
            lanes = _segments_at(points, a, spacing_m, gap_m)
            n_segments = sum(len(s) for s in lanes)
            length = sum(e - s for segs in lanes for _, s, e in segs)
            scored.append((n_segments, round(length, 6), a))
        angle_deg = min(scored)[2]
    lanes = _segments_at(points, angle_deg, spacing_m, gap_m)
    todo = [(_to_xy(angle_deg, s, v), _to_xy(angle_deg, e, v)) for segs in lanes for v, s, e in segs]
    here = np.asarray(start_xy_m, dtype=np.float64)
    flown: list[tuple[XY, XY]] = []
    while todo:
        ends = np.array([[p, q] for p, q in todo])  # [m, 2 ends, 2]
        d = np.hypot(*(ends - here).transpose(2, 0, 1))
        m, end = np.unravel_index(int(np.argmin(d)), d.shape)
        p, q = todo.pop(int(m))
        seg = (p, q) if end == 0 else (q, p)
        flown.append(seg)
        here = np.asarray(seg[1])
    return Lanes(float(angle_deg), flown)


def expanding_square(
    datum_xy_m: XY, spacing_m: float, extent_m: float, first_heading_deg: float = 90.0,
) -> list[XY]:
    """Corners of an IAMSAR expanding square from the datum until it reaches ``extent_m`` out.

    Legs are S, S, 2S, 2S, 3S, ... (S = ``spacing_m``), each turn 90 deg to the right; the first
    leg flies along ``first_heading_deg``. The square grows until its half-side is at least
    ``extent_m``, so every point within ``extent_m`` of the datum (in the max norm) lies within
    S / 2 of a leg.
    """
    if not spacing_m > 0:
        raise ConfigError("spacing_m", spacing_m, "a track spacing > 0 metres")
    points = [(float(datum_xy_m[0]), float(datum_xy_m[1]))]
    heading = math.radians(first_heading_deg)
    leg = 0
    while True:
        length = spacing_m * (leg // 2 + 1)
        x, y = points[-1]
        points.append((x + length * math.cos(heading), y + length * math.sin(heading)))
        heading -= math.pi / 2.0  # a right turn in ENU
        leg += 1
        # After leg 2m the square has half-side about m*S/2 around the datum.
        if leg % 2 == 0 and (leg // 2) * spacing_m / 2.0 >= extent_m + spacing_m / 2.0:
            return points


def sector_search(
    datum_xy_m: XY, radius_m: float, first_heading_deg: float = 90.0, patterns: int = 2,
) -> list[XY]:
    """Turning points of an IAMSAR sector search: ``patterns`` x 3 triangles of side ``radius_m``.

    Each triangle: out from the datum along the heading, turn 120 deg right, across, turn 120 deg
    right, back through the datum; the next triangle continues straight on from there. A second
    pattern starts 30 deg to the right of the first. Returns the datum, then each turning point
    and each datum crossing, in order.
    """
    if not radius_m > 0:
        raise ConfigError("radius_m", radius_m, "a search radius > 0 metres")
    dx, dy = float(datum_xy_m[0]), float(datum_xy_m[1])
    points = [(dx, dy)]
    for p in range(patterns):
        heading = math.radians(first_heading_deg) - p * math.radians(30.0)
        for _ in range(3):
            x, y = points[-1]
            a = (dx + radius_m * math.cos(heading), dy + radius_m * math.sin(heading))
            heading -= math.radians(120.0)
            b = (a[0] + radius_m * math.cos(heading), a[1] + radius_m * math.sin(heading))
            heading -= math.radians(120.0)
            points.extend([a, b, (dx, dy)])
            # Straight through the datum: the next triangle's first leg keeps this heading.
    return points
