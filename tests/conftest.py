"""Test-run environment: DDS on loopback only, a ROS domain and a radio-map cache of this run's own."""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
from collections.abc import Iterator
from pathlib import Path

import pytest
from domain_ids import claim_free_domain_id

# Set before any test imports rclpy, so that every node (in this process or in the
# subprocesses that tests start, which inherit the environment) keeps to loopback and
# to a domain no other concurrent test run uses. A pytest-xdist worker inherits the values its
# controller chose (``_CHOSEN_BY`` names the process that chose them), so each worker takes a
# domain and a cache of its own: two workers in one domain would see each other's nodes.
_CHOSEN_BY = "SAR_UAV_TEST_ENV_CHOSEN_BY"
_inherited = os.environ.get(_CHOSEN_BY, str(os.getpid())) != str(os.getpid())
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
if "ROS_DOMAIN_ID" not in os.environ or _inherited:
    _DOMAIN_ID, _DOMAIN_LOCK = claim_free_domain_id()
    os.environ["ROS_DOMAIN_ID"] = str(_DOMAIN_ID)
# The nodes share one radio map per machine through a cache directory (sar_core.radio_map_cache);
# a run of its own starts empty, so no test passes on a map another run left behind.
_own_cache = "SAR_UAV_CACHE_DIR" not in os.environ or _inherited
_OWN_CACHE_DIR = tempfile.mkdtemp(prefix="sar-uav-test-cache-") if _own_cache else None
if _OWN_CACHE_DIR is not None:
    os.environ["SAR_UAV_CACHE_DIR"] = _OWN_CACHE_DIR
os.environ[_CHOSEN_BY] = str(os.getpid())


def pytest_sessionfinish(session: object, exitstatus: int) -> None:
    if _OWN_CACHE_DIR is not None:
        shutil.rmtree(_OWN_CACHE_DIR, ignore_errors=True)


def _tmpfs(mount_point: Path, options: str) -> Iterator[Path]:
    """``mount_point`` created and mounted as a tmpfs with ``options`` (needs root), unmounted after."""
    mount_point.mkdir()
    subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(mount_point)], check=True)
    try:
        yield mount_point
    finally:
        subprocess.run(["umount", "-l", str(mount_point)], check=True)


@pytest.fixture
def full_disk(tmp_path: Path) -> Iterator[Path]:
    """A 64 KiB tmpfs: a bag or a table fills it within its first writes."""
    yield from _tmpfs(tmp_path / "small", "size=64k")


@pytest.fixture
def read_only_dir(tmp_path: Path) -> Iterator[Path]:
    """A directory on a read-only tmpfs."""
    yield from _tmpfs(tmp_path / "ro", "size=64k,ro")
