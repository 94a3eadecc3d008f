"""`sar-uav world`: help, JSON summary, export, figure, and user errors as one line with exit code 2."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from sar_core.scenario import load_scenario
from sar_core.world import build_world, world_hash
from sar_core.world_io import load_npz
from sar_tools.cli import main

TINY = """/**:
  ros__parameters:
    world:
      seed: 4
      size_x_m: 200.0
      size_y_m: 200.0
      max_altitude_m: 50.0
      min_agl_m: 0.0
      cell_size_m: 10.0
      obstacle_density: {density}
      takeoff_xy_m: [15.0, 15.0]
      bs_xy_m: [100.0, 100.0]
    radio:
      f_mhz: 1800.0
"""


@pytest.fixture
def tiny(tmp_path: Path) -> Path:
    path = tmp_path / "tiny.yaml"
    path.write_text(TINY.format(density=0.2))
    return path


def run_json(capsys: pytest.CaptureFixture[str], *argv: str) -> dict:
    assert main(["world", *argv, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_help_lists_the_options(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as caught:
        main(["world", "--help"])
    assert caught.value.code == 0
    out = capsys.readouterr().out
    for option in ("--scenario", "--png", "--export", "--altitude-m", "--json"):
        assert option in out
    assert "900mhz-5pct" in out


def test_json_summary_of_a_small_scenario(tiny: Path, capsys: pytest.CaptureFixture[str]) -> None:
    summary = run_json(capsys, "--scenario", str(tiny), "--altitude-m", "20")
    world = build_world(load_scenario(tiny).world)
    assert summary["scenario"] == "tiny"
    assert summary["shape"] == [20, 20, 5]
    assert summary["obstacle_columns"] == math.floor(0.2 * 400 + 0.5) == 80
    assert summary["obstacle_density_achieved"] == 0.2
    assert summary["world_hash"] == world_hash(world)
    assert summary["takeoff_cell"] == list(world.takeoff_cell)
    assert summary["bs_position_m"] == world.bs_position_m.tolist()
    assert summary["coverage_altitude_m"] == 25.0
    assert [b["f_mhz"] for b in summary["bands"]] == [900.0, 1800.0, 2100.0, 2600.0]
    assert [b["scenario_band"] for b in summary["bands"]] == [False, True, False, False]
    for band in summary["bands"]:
        assert 0.0 <= band["outage_share_flyable"] <= 1.0 and 0.0 <= band["outage_share_layer"] <= 1.0
    assert 0.0 < summary["reachable_share"] <= 1.0
    assert summary["written"] == []


def test_json_summary_of_a_paper_scenario(capsys: pytest.CaptureFixture[str]) -> None:
    summary = run_json(capsys, "--scenario", "1800mhz-15pct")
    assert summary["shape"] == [100, 100, 10]
    assert summary["obstacle_columns"] == 1500
    assert summary["obstacle_density_achieved"] == 0.15
    assert summary["reachable_share"] > 0.99


def test_scenario_name_found_through_the_config_dir(
    tiny: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("SAR_UAV_CONFIG_DIR", str(tiny.parent))
    assert run_json(capsys, "--scenario", "tiny")["path"] == str(tiny)


def test_export_round_trips(tiny: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "world.npz"
    summary = run_json(capsys, "--scenario", str(tiny), "--export", str(out))
    assert summary["written"] == [str(out)]
    loaded = load_npz(out)
    assert world_hash(loaded.world) == summary["world_hash"]
    assert loaded.snr_db.dtype == np.float32 and loaded.snr_db.shape == (20, 20, 5)
    assert np.array_equal(np.isnan(loaded.snr_db), loaded.world.occupied)
    assert loaded.radio_flat["radio.f_mhz"] == 1800.0


def test_png_is_written_and_text_summary_printed(
    tiny: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    png = tmp_path / "world.png"
    assert main(["world", "--scenario", str(tiny), "--png", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    out = capsys.readouterr().out
    assert "80 columns = 20.00% of the ground columns" in out
    assert "<- scenario band" in out
    assert f"wrote {png}" in out


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--scenario", "no-such-scenario"], "scenario: got 'no-such-scenario'; accepted: one of"),
        (["--altitude-m", "50"], "--altitude-m: got 50.0; accepted: a height in [0, 50) metres"),
        (["--altitude-m", "nan"], "--altitude-m: got nan"),
        (["--export", "/nonexistent-dir/w.npz"], "cannot write /nonexistent-dir/w.npz: No such"),
    ],
)
def test_user_errors_are_one_line_with_exit_code_2(
    tiny: Path, argv: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    if "--scenario" not in argv:
        argv = ["--scenario", str(tiny), *argv]
    assert main(["world", *argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith("sar-uav world: error: " + message)
    assert err.count("\n") == 1 and "Traceback" not in err


@pytest.mark.parametrize(
    ("line", "message"),
    [
        ("      obstacle_density: 0.7\n", "world.obstacle_density: got 0.7; accepted: a finite number in"),
        ("      bs_xy_m: [500.0, 100.0]\n", "world.bs_xy_m: got [500.0, 100.0]; accepted: x in [0, 200.0)"),
        ("      cell_size_m: -10.0\n", "world.cell_size_m: got -10.0; accepted: a finite number in (0.0"),
        ("      dem_path: missing.asc\n", "world.dem_path: got '"),
        ("      colour: blue\n", "world.colour: got 'blue'; accepted: one of world."),
    ],
)
def test_bad_scenario_values_are_one_line_with_exit_code_2(
    tmp_path: Path, line: str, message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    text = TINY.format(density=0.2)
    key = line.split(":")[0]
    kept = [row for row in text.splitlines(keepends=True) if row.split(":")[0] != key]
    kept.insert(kept.index("    world:\n") + 1, line)
    path = tmp_path / "bad.yaml"
    path.write_text("".join(kept))
    assert main(["world", "--scenario", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("sar-uav world: error: " + message)
    assert err.count("\n") == 1 and "Traceback" not in err


def test_missing_scenario_option_is_an_argparse_error(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as caught:
        main(["world"])
    assert caught.value.code == 2
    assert "--scenario" in capsys.readouterr().err
