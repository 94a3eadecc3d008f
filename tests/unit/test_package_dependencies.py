"""Every package's manifest names what its code imports, so that ``rosdep install`` on a real
Jazzy install brings it (a module missing from package.xml works here, where requirements.txt
installs everything, and fails there at the first import)."""

from __future__ import annotations

import ast
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
PACKAGES = sorted(p.parent for p in (REPO / "src").glob("*/package.xml"))

# Python module -> rosdep key, where the two differ.
ROSDEP_KEY = {
    "numpy": "python3-numpy",
    "numba": "python3-numba",
    "yaml": "python3-yaml",
    "pyproj": "python3-pyproj",
    "rasterio": "python3-rasterio",
    "shapely": "python3-shapely",
    "matplotlib": "python3-matplotlib",
    "tqdm": "python3-tqdm",
    "pymavlink": "python3-pymavlink",
}
# No rosdep key known for these: they come from PyPI (requirements.txt), and the manifest says so
# in a comment naming them.
PIP_ONLY = {"rosbags", "foxglove"}


def imported_modules(package_dir: Path) -> set[str]:
    """Top-level names of the modules imported by a package's code and launch files."""
    sources = [*(package_dir / package_dir.name).rglob("*.py"), *(package_dir / "launch").glob("*.py")]
    names: set[str] = set()
    for source in sources:
        for node in ast.walk(ast.parse(source.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                names.update(alias.name.split(".")[0] for alias in node.names)
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names.add(node.module.split(".")[0])
    return {name for name in names if name not in sys.stdlib_module_names and name != package_dir.name}


@pytest.mark.parametrize("package_dir", PACKAGES, ids=lambda p: p.name)
def test_every_imported_module_is_an_exec_depend(package_dir: Path) -> None:
    manifest_text = (package_dir / "package.xml").read_text(encoding="utf-8")
    manifest = ET.fromstring(manifest_text)
    declared = {e.text for tag in ("exec_depend", "depend") for e in manifest.iter(tag)}
    missing = []
    for module in sorted(imported_modules(package_dir)):
        if module in PIP_ONLY:
            if module not in manifest_text:
                missing.append(f"{module} (PyPI only: name it in a comment)")
        elif ROSDEP_KEY.get(module, module) not in declared:
            missing.append(ROSDEP_KEY.get(module, module))
    assert not missing, f"{package_dir.name}/package.xml lacks <exec_depend> for: {', '.join(missing)}"


# The node packages: none imports another (house style); a helper two of them need lives in
# sar_core (pure) or sar_ros (rclpy glue). sar_tools, which starts them all, may import them.
NODE_PACKAGES = {"sar_planner", "sar_coverage", "sar_arbiter", "sar_sim", "sar_search", "sar_network"}


@pytest.mark.parametrize("package", sorted(NODE_PACKAGES))
def test_a_node_package_imports_no_other_node_package(package: str) -> None:
    others = imported_modules(REPO / "src" / package) & (NODE_PACKAGES - {package})
    assert not others, f"{package} imports {sorted(others)}: move what both need to sar_core or sar_ros"
