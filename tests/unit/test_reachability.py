"""Reachability from take-off (6- and 26-connected flood fill) and destination sampling."""

from __future__ import annotations

from collections import deque

import numpy as np
import pytest
from sar_core.errors import ConfigError
from sar_core.grid import Grid
from sar_core.reachability import is_reachable, neighbour_offsets, reachable_mask, sample_destinations
from sar_core.world import World, WorldConfig, build_world


def hand_world(occupied: np.ndarray, takeoff: tuple[int, int, int]) -> World:
    nx, ny, nz = occupied.shape
    config = WorldConfig(size_x_m=10.0 * nx, size_y_m=10.0 * ny, max_altitude_m=10.0 * nz, cell_size_m=10.0,
                         takeoff_xy_m=[5.0, 5.0], bs_xy_m=[5.0, 5.0])
    return World(config=config, grid=Grid(config.grid_config), ground_height_m=np.zeros((nx, ny)),
                 occupied=occupied, takeoff_cell=takeoff, bs_position_m=np.array([5.0, 5.0, 60.0]))


def reference_fill(world: World, connectivity: int) -> np.ndarray:
    offsets = [tuple(int(v) for v in row) for row in neighbour_offsets(connectivity)]
    reached = np.zeros(world.shape, dtype=bool)
    reached[world.takeoff_cell] = True
    queue = deque([world.takeoff_cell])
    while queue:
        cell = queue.popleft()
        for step in offsets:
            nxt = tuple(c + s for c, s in zip(cell, step, strict=True))
            if world.is_free(nxt) and not reached[nxt]:
                reached[nxt] = True
                queue.append(nxt)
    return reached


def test_a_wall_cuts_a_corridor() -> None:
    world = hand_world(np.array([False, False, True, False, False]).reshape(5, 1, 1), (0, 0, 0))
    assert reachable_mask(world).ravel().tolist() == [True, True, False, False, False]
    assert reachable_mask(world, 26).ravel().tolist() == [True, True, False, False, False]


def test_diagonal_gap_is_crossed_only_with_26_connectivity() -> None:
    occupied = np.array([[False, True], [True, False]]).reshape(2, 2, 1)
    world = hand_world(occupied, (0, 0, 0))
    assert reachable_mask(world, 6)[:, :, 0].tolist() == [[True, False], [False, False]]
    assert reachable_mask(world, 26)[:, :, 0].tolist() == [[True, False], [False, True]]


def test_neighbour_offsets() -> None:
    assert sorted(map(tuple, neighbour_offsets(6).tolist())) == [
        (-1, 0, 0), (0, -1, 0), (0, 0, -1), (0, 0, 1), (0, 1, 0), (1, 0, 0)]
    assert len(neighbour_offsets(26)) == 26
    with pytest.raises(ConfigError, match=r"^connectivity: got 8; accepted: 6 \(faces\) or 26"):
        neighbour_offsets(8)


@pytest.mark.parametrize(("connectivity", "solid_share"), [(6, 0.45), (26, 0.75)])
def test_flood_fill_matches_a_plain_breadth_first_search(connectivity: int, solid_share: float) -> None:
    # Dense enough that some free cells are cut off, so the test can tell the fills apart.
    occupied = np.random.default_rng(4).random((12, 9, 5)) < solid_share
    occupied[0, 0, 0] = False
    world = hand_world(occupied, (0, 0, 0))
    mask = reachable_mask(world, connectivity)
    assert np.array_equal(mask, reference_fill(world, connectivity))
    assert 1 < mask.sum() < (~occupied).sum()


@pytest.mark.parametrize("density", [0.05, 0.15, 0.3])
def test_default_worlds_are_almost_fully_reachable(density: float) -> None:
    world = build_world(WorldConfig(obstacle_density=density))
    mask = reachable_mask(world)
    assert mask[world.takeoff_cell]
    assert not np.any(mask & world.occupied)
    assert mask.sum() / (~world.occupied).sum() > 0.99


def test_is_reachable() -> None:
    world = hand_world(np.array([False, False, True, False]).reshape(4, 1, 1), (0, 0, 0))
    assert is_reachable(world, (1, 0, 0))
    assert not is_reachable(world, (2, 0, 0))
    assert not is_reachable(world, (3, 0, 0))
    assert not is_reachable(world, (9, 0, 0))
    assert is_reachable(world, (1, 0, 0), reachable=reachable_mask(world))


def test_destinations_are_reachable_free_far_enough_and_seeded() -> None:
    world = build_world(WorldConfig(obstacle_density=0.3))
    mask = reachable_mask(world)
    picks = sample_destinations(world, 200, np.random.default_rng(9), min_distance_m=300.0, reachable=mask)
    assert picks == sample_destinations(world, 200, np.random.default_rng(9), min_distance_m=300.0)
    takeoff_m = world.grid.cell_center_m(world.takeoff_cell)
    for cell in picks:
        assert all(isinstance(c, int) for c in cell)
        assert mask[cell] and not world.occupied[cell] and cell != world.takeoff_cell
        assert np.linalg.norm(world.grid.cell_center_m(cell) - takeoff_m) >= 300.0


def test_distinct_destinations_and_their_limit() -> None:
    world = hand_world(np.array([False, False, False, True]).reshape(4, 1, 1), (0, 0, 0))
    picks = sample_destinations(world, 2, np.random.default_rng(0), distinct=True)
    assert sorted(picks) == [(1, 0, 0), (2, 0, 0)]
    assert sample_destinations(world, 0, np.random.default_rng(0)) == []
    with pytest.raises(ConfigError, match=r"^n: got 3; accepted: at most 2 distinct reachable destinations"):
        sample_destinations(world, 3, np.random.default_rng(0), distinct=True)


def test_destination_errors() -> None:
    world = hand_world(np.array([False, False, False, True]).reshape(4, 1, 1), (0, 0, 0))
    rng = np.random.default_rng(0)
    with pytest.raises(ConfigError, match=r"^min_distance_m: got 25\.0; accepted: at most 20\.0 m"):
        sample_destinations(world, 1, rng, min_distance_m=25.0)
    with pytest.raises(ConfigError, match=r"^n: got -1; accepted: a whole number >= 0"):
        sample_destinations(world, -1, rng)
    with pytest.raises(ConfigError, match=r"^n: got 1\.5"):
        sample_destinations(world, 1.5, rng)
    with pytest.raises(ConfigError, match=r"^min_distance_m: got nan"):
        sample_destinations(world, 1, rng, min_distance_m=float("nan"))
    walled = hand_world(np.array([False, True]).reshape(2, 1, 1), (0, 0, 0))
    with pytest.raises(ConfigError, match=r"^world: got 'no free cell reachable from take-off'"):
        sample_destinations(walled, 1, rng)
