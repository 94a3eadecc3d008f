"""``sar-uav link``: path loss for a geometry, the link at a scenario point, and one-line errors."""

from __future__ import annotations

import json

import pytest
from sar_tools.cli import main


def run_json(capsys, *argv: str) -> dict:
    assert main(["link", *argv, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_paper_model_at_uav_height_is_negative_with_warnings(capsys):
    assert main(["link", "--model", "cost231-hata", "--f-mhz", "900", "--h-bs-m", "60",
                 "--h-uav-m", "100", "--d2d-m", "1000"]) == 0
    out = capsys.readouterr().out
    assert "path loss: -129.27 dB" in out  # hR 100 m, d3D 1000.8 m
    assert "warning: f 900 MHz outside the COST-231 Hata validity range [1500, 2000] MHz" in out
    assert "warning: hR 100 m outside the COST-231 Hata validity range [1, 10] m" in out


def test_issue_example_in_json(capsys):
    # d3D = hypot(0, 1.5 - 60) = 58.5 m would not be 0.1 km; give d2D so that d3D = 100 m.
    report = run_json(capsys, "--model", "cost231-hata", "--f-mhz", "900", "--h-bs-m", "60",
                      "--h-uav-m", "1.5", "--d2d-m", str((100.0**2 - 58.5**2) ** 0.5))
    assert report["d3d_m"] == pytest.approx(100.0)
    assert report["pathloss_db"] == pytest.approx(88.6, abs=0.05)
    assert len(report["warnings"]) == 2  # f and d below their ranges


def test_combined_model_takes_the_condition(capsys):
    common = ("--model", "tr36777-uma-av", "--f-mhz", "2100", "--h-bs-m", "60",
              "--h-uav-m", "50", "--d2d-m", "500")
    los = run_json(capsys, *common)
    nlos = run_json(capsys, *common, "--condition", "nlos")
    assert los["condition"] == "los" and nlos["condition"] == "nlos"
    # d3D = hypot(500, 10) = 500.1 m: 28 + 22 log10(500.1) + 20 log10(2.1) = 93.8236 dB
    assert los["pathloss_db"] == pytest.approx(93.8236, abs=1e-3)
    assert nlos["pathloss_db"] > los["pathloss_db"] + 15.0
    assert nlos["shadow_sigma_db"] == 6.0 and nlos["warnings"] == []


def test_scenario_point_prints_los_rsrp_snr(capsys):
    assert main(["link", "--scenario", "900mhz-5pct", "--at", "800", "300", "55"]) == 0
    out = capsys.readouterr().out
    for text in ("cell [80, 30, 5]", "LoS: ", "RSRP: ", "SNR: ", "threshold 10 dB"):
        assert text in out
    report = run_json(capsys, "--scenario", "900mhz-5pct", "--at", "800", "300", "55")
    assert report["cell"] == [80, 30, 5] and report["model"] == "tr36777-uma-av"
    # SNR = RSRP + 10 log10(600 resource elements) - noise (-174 + 70 + 9 = -95 dBm)
    assert report["snr_db"] == pytest.approx(report["rsrp_dbm"] + 27.7815 + 95.0, abs=1e-3)
    assert isinstance(report["los"], bool) and report["solid"] is False


def test_scenario_point_with_another_model_and_band(capsys):
    report = run_json(capsys, "--scenario", "1800mhz-15pct", "--at", "500", "800", "75",
                      "--model", "cost231-hata-clamped", "--f-mhz", "2600")
    assert report["model"] == "cost231-hata-clamped" and report["f_mhz"] == 2600.0
    assert report["shadowing_db"] == 0.0
    assert any("hR" in w for w in report["warnings"])


def test_solid_point(capsys):
    report = run_json(capsys, "--scenario", "2100mhz-30pct", "--at", "505", "505", "5")
    assert report["solid"] is True and report["snr_db"] is None and report["outage"] is None


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--model", "nope", "--f-mhz", "900", "--h-uav-m", "1", "--d2d-m", "9"], "radio.model: got 'nope'"),
        (["--f-mhz", "900", "--h-uav-m", "10"], "--d2d-m: got None"),
        (["--f-mhz", "-5", "--h-uav-m", "10", "--d2d-m", "100"], "--f-mhz: got -5.0"),
        (["--f-mhz", "nan", "--h-uav-m", "10", "--d2d-m", "100"], "--f-mhz: got nan"),
        (["--f-mhz", "900", "--h-uav-m", "10", "--d2d-m", "100", "--h-bs-m", "0"], "--h-bs-m: got 0.0"),
        (["--at", "1", "2", "3"], "--at: got [1.0, 2.0, 3.0]; accepted: a point only together with"),
        (["--scenario", "900mhz-5pct"], "--at: got None"),
        (["--scenario", "900mhz-5pct", "--at", "1", "2", "3", "--d2d-m", "5"], "--d2d-m: got 5.0"),
        (["--scenario", "900mhz-5pct", "--at", "2000", "2", "3"], "position_m: got [2000.0, 2.0, 3.0]"),
        (["--scenario", "900mhz-5pct", "--at", "1", "2", "3", "--f-mhz", "1000"], "radio.f_mhz: got 1000.0"),
        (["--scenario", "no-such-scenario", "--at", "1", "2", "3"], "no-such-scenario"),
    ],
)
def test_user_errors_exit_2_with_one_line(capsys, argv, message):
    assert main(["link", *argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith("sar-uav link: error: ")
    assert message in err
    assert err.count("\n") == 1


def test_help(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["link", "--help"])
    assert exit_info.value.code == 0
    out = capsys.readouterr().out
    for flag in ("--model", "--f-mhz", "--h-bs-m", "--h-uav-m", "--d2d-m", "--scenario", "--at", "--json"):
        assert flag in out
    assert "tr36777-rma-av-nlos" in out
