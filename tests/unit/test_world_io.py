"""World export to .npz and back: names, dtypes, shapes, round trip, and refused archives."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from sar_core.errors import ConfigError
from sar_core.grid import Grid
from sar_core.world import World, WorldConfig, build_world, world_hash
from sar_core.world_io import export_npz, load_npz

SMALL = WorldConfig(size_x_m=200.0, size_y_m=300.0, max_altitude_m=50.0, cell_size_m=10.0,
                    takeoff_xy_m=[15.0, 15.0], bs_xy_m=[100.0, 150.0], obstacle_density=0.2, seed=8)


@dataclass(frozen=True)
class FakeRadioConfig:
    f_mhz: float = 1800.0
    snr_threshold_db: float = -5.0


def fake_radio_map(world: World) -> SimpleNamespace:
    rng = np.random.default_rng(0)
    return SimpleNamespace(
        snr_db=rng.normal(10.0, 5.0, world.shape).astype(np.float32),
        rsrp_dbm=rng.normal(-90.0, 5.0, world.shape).astype(np.float32),
        los=rng.random(world.shape) < 0.5,
    )


def test_export_writes_the_documented_arrays(tmp_path: Path) -> None:
    world = build_world(SMALL)
    radio = fake_radio_map(world)
    path = tmp_path / "world.npz"
    export_npz(path, world, radio, FakeRadioConfig())
    with np.load(path, allow_pickle=False) as archive:
        assert archive["occupied"].dtype == np.bool_ and archive["occupied"].shape == (20, 30, 5)
        assert archive["snr_db"].dtype == np.float32 and archive["snr_db"].shape == (20, 30, 5)
        assert np.array_equal(archive["snr_db"], radio.snr_db)
        assert archive["rsrp_dbm"].dtype == np.float32 and archive["los"].dtype == np.bool_
        assert archive["ground_height_m"].shape == (20, 30)
        assert float(archive["cell_size_m"]) == 10.0
        assert archive["origin_m"].tolist() == [0.0, 0.0, 0.0]
        assert archive["takeoff_cell"].tolist() == list(world.takeoff_cell)
        assert archive["bs_position_m"].tolist() == world.bs_position_m.tolist()
        config = json.loads(str(archive["config_json"]))
        assert config["world"]["world.obstacle_density"] == 0.2
        assert config["radio"] == {"radio.f_mhz": 1800.0, "radio.snr_threshold_db": -5.0}
        assert str(archive["world_hash"]) == world_hash(world)
    assert not (tmp_path / "world.npz.partial").exists()


def test_load_round_trips_the_world_and_radio_arrays(tmp_path: Path) -> None:
    world = build_world(SMALL)
    radio = fake_radio_map(world)
    export_npz(tmp_path / "w.npz", world, radio, FakeRadioConfig())
    loaded = load_npz(tmp_path / "w.npz")
    assert world_hash(loaded.world) == world_hash(world)
    assert loaded.world.config == world.config
    assert loaded.world.takeoff_cell == world.takeoff_cell
    for name in ("ground_height_m", "occupied", "obstacle_height_m", "bs_position_m"):
        assert getattr(loaded.world, name).tobytes() == getattr(world, name).tobytes()
    assert np.array_equal(loaded.snr_db, radio.snr_db)
    assert set(loaded.radio_arrays) == {"snr_db", "rsrp_dbm", "los"}
    assert loaded.radio_flat == {"radio.f_mhz": 1800.0, "radio.snr_threshold_db": -5.0}


def test_export_without_radio_and_of_a_hand_built_world(tmp_path: Path) -> None:
    config = WorldConfig(size_x_m=20.0, size_y_m=10.0, max_altitude_m=10.0, cell_size_m=10.0,
                         takeoff_xy_m=[5.0, 5.0], bs_xy_m=[15.0, 5.0])
    world = World(config=config, grid=Grid(config.grid_config), ground_height_m=np.zeros((2, 1)),
                  occupied=np.array([False, True]).reshape(2, 1, 1), takeoff_cell=(0, 0, 0),
                  bs_position_m=np.array([15.0, 5.0, 60.0]))
    export_npz(tmp_path / "hand.npz", world)
    loaded = load_npz(tmp_path / "hand.npz")
    assert loaded.snr_db is None and loaded.radio_flat is None
    assert loaded.world.obstacle_height_m is None
    assert world_hash(loaded.world) == world_hash(world)


def test_an_altered_archive_is_refused(tmp_path: Path) -> None:
    world = build_world(SMALL)
    export_npz(tmp_path / "w.npz", world)
    with np.load(tmp_path / "w.npz") as archive:
        data = dict(archive)
    data["occupied"] = ~data["occupied"]
    np.savez(tmp_path / "altered.npz", **data)
    with pytest.raises(ConfigError, match=r"^npz: got '.*altered\.npz'; accepted: an archive whose arrays"):
        load_npz(tmp_path / "altered.npz")


def test_missing_or_foreign_archives_are_refused(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"^npz: got '.*none\.npz'; accepted: a readable \.npz"):
        load_npz(tmp_path / "none.npz")
    (tmp_path / "text.npz").write_text("hello")
    with pytest.raises(ConfigError, match=r"^npz: got '.*text\.npz'; accepted: a readable \.npz"):
        load_npz(tmp_path / "text.npz")
    np.savez(tmp_path / "other.npz", occupied=np.zeros((2, 2, 2), dtype=bool))
    with pytest.raises(ConfigError, match=r"accepted: an archive with the arrays ground_height_m, takeoff"):
        load_npz(tmp_path / "other.npz")
