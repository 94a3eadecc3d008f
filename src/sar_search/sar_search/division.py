"""Division of the area among the UAVs into contiguous parts of balanced work.

Method: DARP's idea (Kapoutsis, Chatzichristofis & Kosmatopoulos, "DARP: Divide Areas
Algorithm for Optimal Multi-Robot Coverage Path Planning", J. Intell. Robot. Syst. 86, 2017):
every column goes to the UAV whose weighted distance to it is least, and the weights are
iterated until each UAV's share of the work matches its target. Two changes make the parts
contiguous by construction, so DARP's connectivity repair step is not needed:

* the distance is geodesic, the cost of the cheapest path through the area's own columns
  (4-neighbours), not straight-line, so a part never jumps across a notch of the polygon. Each
  column costs 1 plus a small seeded jitter (below ``JITTER``): with plain step counts the
  bisector of two diagonal sites is a whole quadrant of ties, so the shares could only move in
  large chunks, while the jitter spreads the differences so that a column at a time can move;
* the weight is additive, ``d_r(x) - w_r``, not multiplicative. If column x goes to UAV r,
  every column y on a shortest path from r's site to x has ``d_r(y) = d_r(x) - d(x, y)`` while
  ``d_s(y) >= d_s(x) - d(x, y)`` for every other s, so y goes to r too: each part is star-shaped
  around its site along shortest paths, hence connected (ties break to the lower index, which
  keeps the argument exact).

Step counts leave whole lines of ties (two sites in a row have the same difference of
distances all along the line between them), so the weights alone move the shares in lines
of columns. The last columns move one at a time across the border (``_refine``): a column
goes to a neighbouring part with less work only when the columns of its own part around it
stay connected without it (a local test on its 3 x 3 neighbourhood, which is enough to keep
the whole part connected), so the parts stay contiguous.

The sites are spread over the area first (farthest-point sampling, then a few Lloyd steps)
and only then matched to the UAVs by take-off distance, so a team that takes off from one
point still gets compact parts. Boustrophedon cell decomposition (Choset 2000) was the other
option: its cells follow the obstacle topology, and grouping whole cells into N balanced sets
is a bin-packing problem with a coarse grain, while the weights here balance column by column.

The work of a column is 1 if it must be searched (``work`` mask), 0 otherwise; the target
share of a UAV is proportional to its usable flight time (endurance less the return reserve).
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

UNREACHED = np.iinfo(np.int32).max
MAX_BALANCE_ITERATIONS = 300
LLOYD_STEPS = 6
JITTER = 0.05


def geodesic_steps(mask: npt.NDArray[np.bool_], source: tuple[int, ...]) -> npt.NDArray[np.int32]:
    """int32, mask's shape: face-neighbour steps from ``source`` through ``mask`` (4-neighbours in
    2-D, 6 in 3-D); UNREACHED elsewhere."""
    dist = np.full(mask.shape, UNREACHED, dtype=np.int32)
    if not mask[source]:
        return dist
    frontier = np.zeros(mask.shape, dtype=bool)
    frontier[source] = True
    reached = frontier.copy()
    step = 0
    axes = range(mask.ndim)
    ahead = [tuple(slice(1, None) if a == axis else slice(None) for a in axes) for axis in axes]
    behind = [tuple(slice(None, -1) if a == axis else slice(None) for a in axes) for axis in axes]
    while frontier.any():
        dist[frontier] = step
        grown = np.zeros_like(frontier)
        for hi, lo in zip(ahead, behind, strict=True):
            grown[hi] |= frontier[lo]
            grown[lo] |= frontier[hi]
        frontier = grown & mask & ~reached
        reached |= frontier
        step += 1
    return dist


def geodesic_cost(
    mask: npt.NDArray[np.bool_], source: tuple[int, int], cost: npt.NDArray[np.float64],
) -> npt.NDArray[np.float64]:
    """float [nx, ny]: cost of the cheapest 4-neighbour path from ``source`` through ``mask``,
    each column entered costing ``cost`` there; inf outside the reach. Vectorised relaxation,
    repeated until nothing improves (about the region's diameter in rounds)."""
    dist = np.full(mask.shape, np.inf)
    if not mask[source]:
        return dist
    dist[source] = 0.0
    entry = np.where(mask, cost, np.inf)
    while True:
        best = dist.copy()
        np.minimum(best[1:, :], dist[:-1, :] + entry[1:, :], out=best[1:, :])
        np.minimum(best[:-1, :], dist[1:, :] + entry[:-1, :], out=best[:-1, :])
        np.minimum(best[:, 1:], dist[:, :-1] + entry[:, 1:], out=best[:, 1:])
        np.minimum(best[:, :-1], dist[:, 1:] + entry[:, :-1], out=best[:, :-1])
        if np.array_equal(best, dist):
            return dist
        dist = best


def components(mask: npt.NDArray[np.bool_]) -> list[npt.NDArray[np.bool_]]:
    """The 4-connected components of ``mask``, largest first."""
    left = mask.copy()
    parts = []
    while left.any():
        seed = np.unravel_index(int(np.argmax(left)), left.shape)
        part = geodesic_steps(left, (int(seed[0]), int(seed[1]))) != UNREACHED
        parts.append(part)
        left &= ~part
    return sorted(parts, key=lambda p: -int(p.sum()))


def _spread_sites(region: npt.NDArray[np.bool_], n: int, rng: np.random.Generator) -> list[tuple[int, int]]:
    cols = np.argwhere(region)
    first = cols[rng.integers(len(cols))]
    sites = [(int(first[0]), int(first[1]))]
    nearest = geodesic_steps(region, sites[0]).astype(np.int64)
    while len(sites) < n:
        far = np.flatnonzero(nearest == nearest[region].max())
        pick = np.unravel_index(int(rng.choice(far[region.ravel()[far]])), region.shape)
        sites.append((int(pick[0]), int(pick[1])))
        nearest = np.minimum(nearest, geodesic_steps(region, sites[-1]))
    for _ in range(LLOYD_STEPS):
        dist = np.stack([geodesic_steps(region, s) for s in sites])
        owner = np.argmin(dist, axis=0)
        moved = []
        for r in range(n):
            members = np.argwhere(region & (owner == r))
            if len(members) == 0:
                moved.append(sites[r])
                continue
            centre = members.mean(axis=0)
            best = members[int(np.argmin(((members - centre) ** 2).sum(axis=1)))]
            moved.append((int(best[0]), int(best[1])))
        if moved == sites:
            break
        sites = moved
    return sites


def _match_sites(
    sites: Sequence[tuple[int, int]], starts_ij: npt.NDArray[np.float64],
) -> list[tuple[int, int]]:
    """Sites reordered so that site r is UAV r's: least total take-off -> site distance."""
    s = np.asarray(sites, dtype=np.float64)
    cost = np.hypot(starts_ij[:, None, 0] - s[None, :, 0], starts_ij[:, None, 1] - s[None, :, 1])
    n = len(sites)
    if n <= 7:
        best = min(itertools.permutations(range(n)), key=lambda p: sum(cost[r, p[r]] for r in range(n)))
    else:
        best, free = [], set(range(n))
        for r in range(n):
            pick = min(free, key=lambda q: cost[r, q])
            best.append(pick)
            free.remove(pick)
    return [sites[best[r]] for r in range(n)]


def balance(
    dist: npt.NDArray[np.float64], region: npt.NDArray[np.bool_], work: npt.NDArray[np.bool_],
    targets: npt.NDArray[np.float64],
) -> npt.NDArray[np.int32]:
    """int32 [nx, ny]: owner of each region column, argmin_r (dist_r - w_r) with balanced weights.

    ``dist`` is [n, nx, ny] geodesic costs from each site; ``targets`` the work each UAV should get.
    """
    n = dist.shape[0]
    d = np.where(region[None], dist, np.inf)
    weights = np.zeros(n)
    best, best_error = None, np.inf
    cells = work & region
    for _ in range(MAX_BALANCE_ITERATIONS):
        owner = np.argmin(d - weights[:, None, None], axis=0).astype(np.int32)
        counts = np.bincount(owner[cells], minlength=n).astype(np.float64)
        error = counts - targets
        worst = float(np.abs(error).max())
        if worst < best_error:
            best, best_error = owner, worst
        if worst <= 1.0:
            break
        # Columns gained per unit of weight ~ the length of the part's border, about twice the
        # square root of its size for a compact part: step by it, damped.
        weights -= 0.5 * error / (2.0 * np.sqrt(np.maximum(counts, 1.0)))
        weights -= weights.mean()
    assert best is not None
    owner = np.where(region, best, -1).astype(np.int32)
    return _refine(owner, region, work, targets, d - weights[:, None, None])


def _keeps_connected(part: npt.NDArray[np.bool_], i: int, j: int) -> bool:
    """True if the part's 4-neighbours of (i, j) stay 4-connected within its 3 x 3 ring without it."""
    nx, ny = part.shape
    ring = [(-1, -1), (-1, 0), (-1, 1), (0, 1), (1, 1), (1, 0), (1, -1), (0, -1)]
    inside = [0 <= i + a < nx and 0 <= j + b < ny and bool(part[i + a, j + b]) for a, b in ring]
    # Walk round the ring: runs of part cells, each joined through corners only if the edge
    # cells beside them are part cells too (4-connectivity).
    edges = [n for n in (1, 3, 5, 7) if inside[n]]
    if len(edges) <= 1:
        return True
    runs, current = [], []
    start = next(n for n in range(8) if not inside[n]) if not all(inside) else 0
    for step in range(8):
        n = (start + step) % 8
        if inside[n] and not (n % 2 == 0 and not (inside[(n - 1) % 8] and inside[(n + 1) % 8])):
            current.append(n)
        elif current:
            runs.append(current)
            current = []
    if current:
        runs.append(current)
    holding = [r for r in runs if any(n in (1, 3, 5, 7) for n in r)]
    return len(holding) == 1


def _refine(
    owner: npt.NDArray[np.int32], region: npt.NDArray[np.bool_], work: npt.NDArray[np.bool_],
    targets: npt.NDArray[np.float64], score: npt.NDArray[np.float64],
) -> npt.NDArray[np.int32]:
    """Move single work columns across borders, from more work to less, keeping parts connected."""
    n = len(targets)
    owner = owner.copy()
    cells = work & region
    for _ in range(int(cells.sum())):
        counts = np.bincount(owner[cells], minlength=n).astype(np.float64)
        error = counts - targets
        moved = False
        for r in np.argsort(-error):
            if error[r] <= 0.5:
                break
            mine = owner == r
            for s in np.argsort(error):
                if error[r] - error[s] <= 1.0 or s == r:
                    continue
                theirs = owner == s
                near = np.zeros_like(theirs)
                near[1:, :] |= theirs[:-1, :]
                near[:-1, :] |= theirs[1:, :]
                near[:, 1:] |= theirs[:, :-1]
                near[:, :-1] |= theirs[:, 1:]
                candidates = np.argwhere(mine & near & cells)
                # Nearest to flipping first: the least margin of r's score over s's.
                margin = score[s][tuple(candidates.T)] - score[r][tuple(candidates.T)]
                for i, j in candidates[np.argsort(margin, kind="stable")]:
                    if mine.sum() > 1 and _keeps_connected(mine, int(i), int(j)):
                        owner[i, j] = s
                        moved = True
                        break
                if moved:
                    break
            if moved:
                break
        if not moved:
            break
    return owner


def divide(
    area: npt.NDArray[np.bool_], work: npt.NDArray[np.bool_], starts_ij: Sequence[tuple[float, float]],
    shares: Sequence[float], rng: np.random.Generator,
) -> npt.NDArray[np.int32]:
    """int32 [nx, ny]: index of the UAV owning each area column, -1 outside the area.

    Args:
        area: bool [nx, ny], the columns to divide.
        work: bool [nx, ny], the columns that count as work (searchable).
        starts_ij: each UAV's take-off column (i, j), as floats.
        shares: each UAV's relative share of the work, > 0.
        rng: breaks the ties of the site sampling.

    The largest connected piece of the area is divided; any other piece (a polygon rasterised
    into islands) goes whole to the UAV with the least work per share so far.
    """
    n = len(starts_ij)
    owner = np.full(area.shape, -1, dtype=np.int32)
    pieces = components(area)
    if not pieces:
        return owner
    main = pieces[0]
    share = np.asarray(shares, dtype=np.float64)
    share = share / share.sum()
    sites = _spread_sites(main, n, rng) if main.sum() >= n else [tuple(np.argwhere(main)[0])] * n
    sites = _match_sites(sites, np.asarray(starts_ij, dtype=np.float64))
    cost = 1.0 + JITTER * rng.random(area.shape)
    dist = np.stack([geodesic_cost(main, s, cost) for s in sites])
    total = float((work & main).sum())
    owner = balance(dist, main, work, share * total)
    for piece in pieces[1:]:
        load = np.array([(work & (owner == r)).sum() for r in range(n)]) / share
        owner[piece] = int(np.argmin(load))
    return owner
