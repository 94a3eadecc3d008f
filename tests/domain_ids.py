"""ROS domain ids for test runs: each concurrent run on one machine holds its own (tests/conftest.py)."""

from __future__ import annotations

import fcntl
import os
import tempfile
from pathlib import Path
from typing import TextIO


def claim_free_domain_id(first: int = 10, last: int = 99, lock_dir: Path | None = None) -> tuple[int, TextIO]:
    """A ROS domain id no other test run on this machine holds, and the open lock file that holds it.

    Each candidate id has a lock file; the run keeps an exclusive ``flock`` on the one it claims
    until the process ends (the kernel drops it however the run ends, kill -9 included), so two
    concurrent runs (CI jobs, pytest-xdist workers, a developer's run beside CI) never share a
    domain. Picking ``10 + pid % 90`` alone collided when two pids agreed modulo 90. Starts at an
    id derived from the pid so that concurrent runs rarely contend for the same lock.
    """
    lock_dir = lock_dir or Path(tempfile.gettempdir()) / "sar-uav-ros-domains"
    lock_dir.mkdir(exist_ok=True)
    count = last - first + 1
    start = os.getpid() % count
    for offset in range(count):
        domain_id = first + (start + offset) % count
        handle = open(lock_dir / f"{domain_id}.lock", "w")  # noqa: SIM115 (held open for the run)
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.close()
            continue
        return domain_id, handle
    raise RuntimeError(f"every ROS domain id in {first}..{last} is held by another test run ({lock_dir})")
