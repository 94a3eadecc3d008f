"""A scenario's relative data file is found wherever a node starts (sar_core.data_files).

``ros2 launch`` and ``ros2 run --params-file`` hand the nodes the YAML's values as written, so
``radio.sites_file: sites/uma-7site-2km.csv`` reaches uav_sim relative, in the user's directory.
"""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from sar_core.data_files import scenario_data_file
from sar_core.errors import ConfigError
from sar_core.network_map import network_of
from sar_core.params import from_flat
from sar_core.radio_map import RadioConfig
from sar_core.scenario import find_scenario, flatten
from sar_core.world import WorldConfig


def as_a_node_reads_it(name: str) -> dict:
    """The flat parameters of a scenario file as a node gets them: no path made absolute."""
    document = yaml.safe_load(find_scenario(name).read_text(encoding="utf-8"))
    return flatten(document["/**"]["ros__parameters"])


def test_the_network_of_a_scenario_loads_from_any_working_directory(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    flat = as_a_node_reads_it("uma-7site-2km")
    assert flat["radio.sites_file"] == "sites/uma-7site-2km.csv"
    monkeypatch.chdir(tmp_path)
    network = network_of(from_flat(WorldConfig, flat, "world."), from_flat(RadioConfig, flat, "radio."))
    assert len(network.sector_line) == 21  # 7 sites x 3 sectors


def test_a_file_in_the_working_directory_comes_first(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / "sites").mkdir()
    (tmp_path / "sites" / "uma-7site-2km.csv").write_text("mine\n")
    monkeypatch.chdir(tmp_path)
    assert scenario_data_file("sites/uma-7site-2km.csv").resolve() == tmp_path / "sites" / "uma-7site-2km.csv"


def test_a_file_found_nowhere_is_refused_naming_the_field(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    assert scenario_data_file("sites/none.csv") == Path("sites/none.csv")
    with pytest.raises(ConfigError, match="radio.sites_file"):
        network_of(WorldConfig(), RadioConfig(sites_file="sites/none.csv"))
