"""Export a world (and its radio map) to a NumPy ``.npz`` archive, and load it back.

Arrays of the archive (all in the ENU ``map`` frame, metres, cell order [nx, ny, nz]):

==================  ==============  =========================================================
name                dtype / shape   meaning
==================  ==============  =========================================================
occupied            bool [nx,ny,nz] True = solid (terrain or obstacle)
ground_height_m     f8 [nx,ny]      terrain surface height above z = 0 at column centres
obstacle_height_m   f8 [nx,ny]      obstacle column height above the ground, 0 = none
                                    (absent for a world assembled by hand)
cell_size_m         f8 ()           cell edge
origin_m            f8 (3,)         ENU position of the grid's corner (0, 0, 0)
takeoff_cell        i8 (3,)         (i, j, k) of the take-off cell
bs_position_m       f8 (3,)         base-station antenna position
snr_db              f4 [nx,ny,nz]   SNR at each cell centre (only with a radio map)
rsrp_dbm            f4 [nx,ny,nz]   RSRP at each cell centre (only with a radio map)
los                 bool [nx,ny,nz] line of sight to the antenna (only with a radio map)
config_json         str ()          {"world": {world.* params}, "radio": {radio.* params} | null}
world_hash          str ()          ``world_hash`` of the exported world
==================  ==============  =========================================================
"""

from __future__ import annotations

import json
import os
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from sar_core.errors import ConfigError
from sar_core.grid import Grid
from sar_core.params import from_flat, to_flat
from sar_core.world import PREFIX, World, WorldConfig, solid_below, world_hash

RADIO_PREFIX = "radio."
RADIO_ARRAYS = {"snr_db": np.float32, "rsrp_dbm": np.float32, "los": np.bool_}


@dataclass(frozen=True, eq=False)
class WorldExport:
    """What ``load_npz`` gives back: the world, the radio arrays present, and the radio params."""

    world: World
    radio_arrays: dict[str, npt.NDArray[Any]]
    radio_flat: dict[str, Any] | None

    @property
    def snr_db(self) -> npt.NDArray[np.float32] | None:
        return self.radio_arrays.get("snr_db")


def export_npz(
    path: str | os.PathLike[str], world: World, radio_map: Any = None, radio_config: Any = None
) -> None:
    """Write ``world`` (and the ``snr_db``/``rsrp_dbm``/``los`` arrays of ``radio_map``) to ``path``.

    ``radio_config`` is a config dataclass with the ``radio.`` prefix; its parameters go into
    ``config_json``. The file is written whole or not at all (temporary file, then rename).
    """
    arrays: dict[str, Any] = {
        "occupied": world.occupied,
        "ground_height_m": world.ground_height_m,
        "cell_size_m": np.float64(world.grid.cell_size_m),
        "origin_m": np.zeros(3),
        "takeoff_cell": np.asarray(world.takeoff_cell, dtype=np.int64),
        "bs_position_m": world.bs_position_m,
        "config_json": np.str_(json.dumps({
            "world": to_flat(world.config, PREFIX),
            "radio": None if radio_config is None else to_flat(radio_config, RADIO_PREFIX),
        })),
        "world_hash": np.str_(world_hash(world)),
    }
    if world.obstacle_height_m is not None:
        arrays["obstacle_height_m"] = world.obstacle_height_m
    if radio_map is not None:
        for name, dtype in RADIO_ARRAYS.items():
            if getattr(radio_map, name, None) is not None:
                arrays[name] = np.asarray(getattr(radio_map, name), dtype=dtype)
    target = Path(path)
    partial = target.with_name(target.name + ".partial")
    with open(partial, "wb") as stream:
        np.savez_compressed(stream, **arrays)
    os.replace(partial, target)


def load_npz(path: str | os.PathLike[str]) -> WorldExport:
    """Load an archive written by ``export_npz``; the world's hash is checked against the stored one."""
    try:
        with np.load(path, allow_pickle=False) as archive:
            data = {name: archive[name] for name in archive.files}
    except (OSError, ValueError, zipfile.BadZipFile) as error:
        raise ConfigError(
            "npz", str(path), f"a readable .npz written by sar-uav world --export ({error})"
        ) from error
    missing = [name for name in ("occupied", "ground_height_m", "takeoff_cell", "bs_position_m",
                                 "config_json", "world_hash") if name not in data]
    if missing:
        raise ConfigError("npz", str(path), "an archive with the arrays " + ", ".join(missing))
    config = json.loads(str(data["config_json"]))
    world_config = from_flat(WorldConfig, config["world"], PREFIX)
    obstacle_m = data.get("obstacle_height_m")
    for array in (data["ground_height_m"], data["occupied"], data["bs_position_m"], obstacle_m):
        if array is not None:
            array.setflags(write=False)
    world = World(
        config=world_config,
        grid=Grid(world_config.grid_config),
        ground_height_m=data["ground_height_m"],
        occupied=data["occupied"],
        takeoff_cell=tuple(int(c) for c in data["takeoff_cell"]),
        bs_position_m=data["bs_position_m"],
        obstacle_height_m=obstacle_m,
        # Terrain and obstacles, which the band's mask in occupied hides: they follow from the arrays.
        solid_mask=None if obstacle_m is None else solid_below(
            Grid(world_config.grid_config), data["ground_height_m"] + obstacle_m),
    )
    if world_hash(world) != str(data["world_hash"]):
        raise ConfigError(
            "npz", str(path), "an archive whose arrays match its world_hash (this one was altered)"
        )
    radio_arrays = {name: data[name] for name in RADIO_ARRAYS if name in data}
    return WorldExport(world=world, radio_arrays=radio_arrays, radio_flat=config.get("radio"))
