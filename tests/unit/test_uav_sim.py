"""sar_sim.uav_sim: kinematics, crash detection, sim clock and channel change (no ROS)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from sar_core.errors import ConfigError
from sar_core.grid import Grid, GridConfig
from sar_core.world import World, WorldConfig
from sar_sim.uav_sim import (
    ChannelChange,
    SimConfig,
    UavSim,
    UavState,
    apply_channel_change,
    cells_on_segment,
    in_interference_zone,
    step_toward,
)

WORLD_CONFIG = WorldConfig(
    size_x_m=200.0, size_y_m=100.0, max_altitude_m=50.0, cell_size_m=10.0,
    takeoff_xy_m=[5.0, 5.0], bs_xy_m=[50.0, 50.0],
)


def make_world(solid: list[tuple[int, int, int]] = ()) -> World:
    """A flat 20 x 10 x 5 world with the given solid cells; take-off at cell (0, 0, 0)."""
    grid = Grid(WORLD_CONFIG.grid_config)
    occupied = np.zeros(grid.shape, dtype=bool)
    for cell in solid:
        occupied[cell] = True
    return World(
        config=WORLD_CONFIG, grid=grid, ground_height_m=np.zeros(grid.shape[:2]), occupied=occupied,
        takeoff_cell=(0, 0, 0), bs_position_m=np.array([50.0, 50.0, 60.0]),
    )


def test_config_defaults_and_derived_timing() -> None:
    config = SimConfig()
    assert config.max_speed_mps == 15.0
    assert config.step_ns == 100_000_000
    assert config.wall_period_s == pytest.approx(0.01)
    assert config.status_every_ticks == 5
    assert not config.channel_change.active
    assert SimConfig(pose_rate_hz=20.0, speed_factor=50.0).wall_period_s == pytest.approx(0.001)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("max_speed_mps", 0.0), ("max_speed_mps", -1.0), ("speed_factor", 0.0),
        ("pose_rate_hz", 9.0), ("bs_power_drop_db", -1.0), ("interference_radius_m", -5.0),
        ("interference_xy_m", [1.0]), ("seed", -1),
    ],
)
def test_config_refuses_bad_values_naming_the_field(field: str, value: object) -> None:
    with pytest.raises(ConfigError, match=f"^sim.{field}: got "):
        SimConfig(**{field: value})


def test_step_toward_moves_at_max_speed_and_stops_on_the_setpoint() -> None:
    start = np.array([0.0, 0.0, 0.0])
    target = np.array([30.0, 40.0, 0.0])
    np.testing.assert_allclose(step_toward(start, target, 15.0, 0.1), [0.9, 1.2, 0.0])
    np.testing.assert_array_equal(step_toward(np.array([29.5, 40.0, 0.0]), target, 15.0, 0.1), target)
    np.testing.assert_array_equal(step_toward(target, target, 15.0, 0.1), target)


def test_cells_on_segment_axis_aligned() -> None:
    grid = Grid(GridConfig(size_x_m=200.0, size_y_m=100.0, max_altitude_m=50.0))
    pieces = cells_on_segment(grid, [5.0, 5.0, 5.0], [25.0, 5.0, 5.0])
    assert [p[0] for p in pieces] == [(0, 0, 0), (1, 0, 0), (2, 0, 0)]
    assert [(p[1], p[2]) for p in pieces] == [(0.0, 0.25), (0.25, 0.75), (0.75, 1.0)]
    assert cells_on_segment(grid, [5.0, 5.0, 5.0], [6.0, 5.0, 5.0]) == [((0, 0, 0), 0.0, 1.0)]
    assert cells_on_segment(grid, [5.0, 5.0, 5.0], [5.0, 5.0, 5.0]) == [((0, 0, 0), 0.0, 1.0)]


def test_cells_on_segment_sees_a_cut_corner() -> None:
    grid = Grid(GridConfig(size_x_m=200.0, size_y_m=100.0, max_altitude_m=50.0))
    # From just below-left of the corner (10, 10) to just above-right of it, passing right of it:
    # the segment crosses x = 10 before y = 10, so it cuts through cell (1, 0).
    cells = [p[0] for p in cells_on_segment(grid, [9.0, 8.0, 5.0], [12.0, 11.0, 5.0])]
    assert cells == [(0, 0, 0), (1, 0, 0), (1, 1, 0)]


def test_flight_of_100_m_takes_the_right_sim_time() -> None:
    sim = UavSim(make_world(), SimConfig())
    np.testing.assert_array_equal(sim.position_m, [5.0, 5.0, 5.0])
    target = np.array([105.0, 5.0, 5.0])
    sim.set_setpoint(target)
    # 100 m at 15 m/s: 1.5 m per 0.1 s tick, 66 full ticks (99 m) and a last partial one.
    for _ in range(66):
        assert sim.step().state is UavState.FLYING
    np.testing.assert_allclose(sim.position_m, [104.0, 5.0, 5.0])
    np.testing.assert_allclose(sim.velocity_mps, [15.0, 0.0, 0.0])
    assert sim.step().state is UavState.IDLE
    np.testing.assert_array_equal(sim.position_m, target)
    assert sim.ticks == 67
    assert sim.now_ns == 6_700_000_000
    assert sim.distance_flown_m == pytest.approx(100.0)
    sim.step()
    np.testing.assert_array_equal(sim.velocity_mps, [0.0, 0.0, 0.0])


def test_sim_time_accumulates_across_a_rate_change() -> None:
    sim = UavSim(make_world(), SimConfig())
    sim.step()
    sim.config = dataclasses.replace(sim.config, pose_rate_hz=20.0)
    sim.step()
    assert sim.now_ns == 150_000_000


def test_entering_an_occupied_cell_is_a_crash_and_reset_recovers() -> None:
    sim = UavSim(make_world(solid=[(2, 0, 0)]), SimConfig())
    sim.set_setpoint([45.0, 5.0, 5.0])
    results = [sim.step() for _ in range(12)]
    crash_tick = next(i for i, r in enumerate(results) if r.crashed_now)
    # The face of the solid cell is at x = 20 m, 15 m from take-off: tick 10 ends on it
    # (touching is not entering), tick 11 crosses it.
    assert crash_tick == 10
    assert all(r.state is UavState.CRASHED for r in results[crash_tick:])
    assert sum(r.crashed_now for r in results) == 1
    assert sim.crash_cell == (2, 0, 0)
    assert sim.cell == (2, 0, 0)
    np.testing.assert_allclose(sim.position_m, [20.75, 5.0, 5.0])
    sim.set_setpoint([5.0, 5.0, 5.0])
    sim.step()
    np.testing.assert_allclose(sim.position_m, [20.75, 5.0, 5.0])
    sim.reset()
    assert (sim.state, sim.crash_cell, sim.setpoint_m) == (UavState.IDLE, None, None)
    np.testing.assert_array_equal(sim.position_m, [5.0, 5.0, 5.0])
    assert sim.ticks == 13


def test_cutting_the_corner_of_a_solid_cell_is_a_crash() -> None:
    sim = UavSim(make_world(solid=[(1, 0, 0)]), SimConfig(max_speed_mps=100.0))
    sim.position_m = np.array([9.0, 8.0, 5.0])
    sim.set_setpoint([12.0, 11.0, 5.0])
    assert sim.step().crashed_now
    assert sim.crash_cell == (1, 0, 0)


def test_power_drop_lowers_snr_and_rsrp() -> None:
    change = ChannelChange(bs_power_drop_db=6.0)
    snr, rsrp = apply_channel_change(10.0, -80.0, [0.0, 0.0, 0.0], change)
    assert (float(snr), float(rsrp)) == (4.0, -86.0)
    assert change.active


def test_interference_zone_lowers_snr_inside_its_cylinder_only() -> None:
    change = ChannelChange(interference_xy_m=(100.0, 100.0), interference_radius_m=50.0, interference_db=10.0)
    positions = np.array([[100.0, 100.0, 90.0], [130.0, 140.0, 5.0], [151.0, 100.0, 5.0]])
    np.testing.assert_array_equal(in_interference_zone(positions, change), [True, True, False])
    snr, rsrp = apply_channel_change([5.0, 5.0, 5.0], [-90.0, -90.0, -90.0], positions, change)
    np.testing.assert_array_equal(snr, [-5.0, -5.0, 5.0])
    np.testing.assert_array_equal(rsrp, [-90.0, -90.0, -90.0])
    assert not ChannelChange(interference_radius_m=50.0).active
    assert SimConfig(interference_radius_m=50.0, interference_db=3.0).channel_change.active


def test_channel_change_applies_to_whole_maps() -> None:
    grid = Grid(GridConfig(size_x_m=200.0, size_y_m=100.0, max_altitude_m=50.0))
    snr_map = np.zeros(grid.shape, dtype=np.float32)
    change = ChannelChange(
        bs_power_drop_db=1.0, interference_xy_m=(5.0, 5.0), interference_radius_m=1.0, interference_db=2.0
    )
    snr, _ = apply_channel_change(snr_map, snr_map, grid.centers_m(), change)
    assert snr.shape == grid.shape
    assert snr[0, 0, 3] == -3.0
    assert snr[1, 0, 3] == -1.0
