"""Scenario files: look-up by name or path, ROS parameter YAML parsing, and bad files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from sar_core.errors import ConfigError
from sar_core.scenario import (
    SECTIONS,
    check_sections,
    config_dirs,
    flatten,
    list_scenarios,
    load_scenario,
    parse_parameters,
)
from sar_core.world import WorldConfig

REPO_CONFIG = Path(__file__).resolve().parents[2] / "config"
PAPER = {"900mhz-5pct": (0.05, 900.0), "1800mhz-15pct": (0.15, 1800.0), "2100mhz-30pct": (0.30, 2100.0)}


@pytest.mark.parametrize("name", sorted(PAPER))
def test_paper_scenarios_load_by_name(name: str) -> None:
    scenario = load_scenario(name)
    density, f_mhz = PAPER[name]
    assert scenario.name == name
    assert scenario.path.is_file() and scenario.path.name == name + ".yaml"
    assert scenario.world.obstacle_density == density
    assert scenario.flat["radio.f_mhz"] == f_mhz
    assert scenario.flat["world.obstacle_density"] == density
    assert scenario.section(WorldConfig, "world.") == scenario.world


def test_paper_scenarios_have_their_own_seeds_and_the_paper_region() -> None:
    worlds = [load_scenario(name).world for name in PAPER]
    assert len({w.seed for w in worlds}) == 3
    for w in worlds:
        assert (w.size_x_m, w.size_y_m, w.max_altitude_m, w.cell_size_m) == (1000.0, 1000.0, 100.0, 10.0)
        assert w.bs_antenna_height_m == 60.0


def test_list_scenarios_includes_the_paper_scenarios() -> None:
    assert set(PAPER) <= set(list_scenarios())


def test_scenario_loads_by_path() -> None:
    scenario = load_scenario(REPO_CONFIG / "900mhz-5pct.yaml")
    assert scenario.name == "900mhz-5pct" and scenario.world.seed == load_scenario("900mhz-5pct").world.seed


def test_unknown_name_lists_the_available_scenarios() -> None:
    with pytest.raises(ConfigError) as caught:
        load_scenario("3500mhz-50pct")
    assert str(caught.value).startswith("scenario: got '3500mhz-50pct'; accepted: one of ")
    assert "1800mhz-15pct, 2100mhz-30pct" in str(caught.value)


def test_missing_yaml_path_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"^scenario: got '.*nothing\.yaml'; accepted: one of"):
        load_scenario(tmp_path / "nothing.yaml")


def test_config_dir_variable_comes_first(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / "900mhz-5pct.yaml").write_text(
        "/**:\n  ros__parameters:\n    world:\n      obstacle_density: 0.2\n")
    (tmp_path / "mine.yaml").write_text("/**:\n  ros__parameters:\n    world:\n      seed: 42\n")
    monkeypatch.setenv("SAR_UAV_CONFIG_DIR", str(tmp_path))
    assert load_scenario("900mhz-5pct").world.obstacle_density == 0.2
    assert load_scenario("mine").world.seed == 42
    assert "mine" in list_scenarios()


def test_unknown_key_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "typo.yaml"
    path.write_text("/**:\n  ros__parameters:\n    world:\n      obstacle_densty: 0.2\n")
    with pytest.raises(ConfigError, match=r"^world\.obstacle_densty: got 0\.2; accepted: one of world\."):
        load_scenario(path)


def test_a_section_of_no_node_is_refused_with_a_suggestion(tmp_path: Path) -> None:
    path = tmp_path / "typo.yaml"
    path.write_text("/**:\n  ros__parameters:\n    use_sim_time: true\n    strategc:\n      gamma: 0.9\n")
    expected = r"^strategc\.gamma: got 0\.9; accepted: a key of one of the sections world, radio, .*"
    with pytest.raises(ConfigError, match=expected + r"\(did you mean strategic\?\)$"):
        load_scenario(path)


def test_every_section_of_the_shipped_scenarios_is_known() -> None:
    for name in list_scenarios():
        check_sections(load_scenario(name).flat)
    assert {key.split(".")[0] for key in load_scenario("900mhz-5pct").flat} <= set(SECTIONS)


def test_bad_value_is_refused_with_its_field(tmp_path: Path) -> None:
    path = tmp_path / "dense.yaml"
    path.write_text("/**:\n  ros__parameters:\n    world:\n      obstacle_density: 0.9\n")
    with pytest.raises(ConfigError, match=r"^world\.obstacle_density: got 0\.9; accepted: a finite number"):
        load_scenario(path)


@pytest.mark.parametrize(
    "text",
    ["world:\n  seed: 1\n", "/**:\n  world:\n    seed: 1\n", "- 1\n- 2\n", "",
     "/**:\n  ros__parameters: 3\n"],
)
def test_files_without_ros_parameters_are_refused(tmp_path: Path, text: str) -> None:
    path = tmp_path / "plain.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=r"^scenario: got '.*plain\.yaml'; accepted: a ROS 2 parameter"):
        load_scenario(path)


def test_invalid_yaml_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "broken.yaml"
    path.write_text("/**:\n  ros__parameters:\n    world: [1,\n")
    with pytest.raises(ConfigError, match=r"^scenario: got '.*broken\.yaml'; accepted: valid YAML"):
        load_scenario(path)


def test_unreadable_file_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "binary.yaml"
    path.write_bytes(b"\xff\xfe\x00")
    with pytest.raises(ConfigError, match=r"^scenario: got '.*binary\.yaml'; accepted: a readable text file"):
        load_scenario(path)


def test_node_named_and_namespaced_sections_merge() -> None:
    text = (
        "/**:\n  ros__parameters:\n    world:\n      seed: 5\n"
        "strategic_agent:\n  ros__parameters:\n    strategic:\n      alpha: 0.8\n"
        "uav1:\n  coverage_agent:\n    ros__parameters:\n      coverage:\n        gamma: 0.5\n"
    )
    assert parse_parameters(text, "x") == {"world.seed": 5, "strategic.alpha": 0.8, "coverage.gamma": 0.5}


def test_one_key_with_two_values_is_refused() -> None:
    text = "/**:\n  ros__parameters:\n    world: {seed: 5}\nnode:\n  ros__parameters:\n    world: {seed: 6}\n"
    with pytest.raises(ConfigError, match=r"^world\.seed: got 6; accepted: one value per scenario"):
        parse_parameters(text, "x")


def test_flatten_nests_to_dotted_keys_and_keeps_lists() -> None:
    assert flatten({"world": {"seed": 1, "bs_xy_m": [1.0, 2.0]}, "radio": {"antenna": {"tilt_deg": 6}}}) == {
        "world.seed": 1, "world.bs_xy_m": [1.0, 2.0], "radio.antenna.tilt_deg": 6}


def test_relative_dem_path_is_taken_from_the_scenario_directory(tmp_path: Path) -> None:
    np.save(tmp_path / "dem.npy", np.array([[0.0, 1.0], [2.0, 3.0]]))
    path = tmp_path / "dem-scenario.yaml"
    path.write_text("/**:\n  ros__parameters:\n    world:\n      dem_path: dem.npy\n")
    assert load_scenario(path).world.dem_path == str(tmp_path / "dem.npy")


def test_relative_dem_path_follows_a_symlinked_scenario_to_its_real_directory(tmp_path: Path) -> None:
    real, installed = tmp_path / "real", tmp_path / "installed"
    real.mkdir()
    installed.mkdir()
    (real / "s.yaml").write_text("/**:\n  ros__parameters:\n    world:\n      dem_path: dem.npy\n")
    (installed / "s.yaml").symlink_to(real / "s.yaml")
    assert load_scenario(installed / "s.yaml").world.dem_path == str(real / "dem.npy")


def test_look_up_order_is_variable_then_install_then_repository(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from ament_index_python.packages import get_package_share_directory

    monkeypatch.setenv("SAR_UAV_CONFIG_DIR", str(tmp_path))
    share = Path(get_package_share_directory("sar_tools")) / "config"
    assert config_dirs() == [tmp_path, share, REPO_CONFIG]


def test_repository_config_is_found_without_the_ament_index(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("SAR_UAV_CONFIG_DIR", raising=False)
    monkeypatch.delenv("AMENT_PREFIX_PATH", raising=False)
    assert config_dirs() == [REPO_CONFIG]
    assert load_scenario("900mhz-5pct").path == REPO_CONFIG / "900mhz-5pct.yaml"
