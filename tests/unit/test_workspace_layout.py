"""`ros2 run <pkg> <exe>` finds executables through the ament index: prove that it would."""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from ament_index_python.packages import get_package_prefix, get_package_share_directory

REPO = Path(__file__).resolve().parents[2]

EXECUTABLES = {
    "sar_core": [],
    "sar_planner": ["strategic_agent"],
    "sar_coverage": ["coverage_agent"],
    "sar_arbiter": ["arbiter"],
    "sar_network": ["ground_link"],
    "sar_ros": [],
    "sar_sim": ["uav_sim", "mavlink_bridge", "autopilot_emulator"],
    "sar_search": ["search_planner"],
    "sar_tools": ["sar-uav"],
}


def test_every_source_package_is_listed() -> None:
    found = {p.parent.name for p in (REPO / "src").glob("*/package.xml")}
    assert found == set(EXECUTABLES)


@pytest.mark.parametrize("package", sorted(EXECUTABLES))
def test_package_is_a_complete_ament_python_package(package: str) -> None:
    root = REPO / "src" / package
    manifest = ET.parse(root / "package.xml").getroot()
    assert manifest.get("format") == "3"
    assert manifest.findtext("name") == package
    assert manifest.find("export/build_type").text == "ament_python"
    assert (root / "resource" / package).is_file()
    assert (root / "setup.py").is_file()
    assert f"$base/lib/{package}" in (root / "setup.cfg").read_text()


@pytest.mark.parametrize("package", sorted(EXECUTABLES))
def test_ament_index_finds_package_and_its_executables(package: str) -> None:
    assert os.environ.get("AMENT_PREFIX_PATH"), "run the tests inside the workspace (make test)"
    prefix = Path(get_package_prefix(package))
    assert (prefix / "share" / package / "package.xml").is_file()
    assert Path(get_package_share_directory(package)) == prefix / "share" / package
    for exe in EXECUTABLES[package]:
        path = prefix / "lib" / package / exe
        assert path.is_file(), f"{path} missing: ros2 run {package} {exe} would fail"
        assert os.access(path, os.X_OK), f"{path} is not executable"
