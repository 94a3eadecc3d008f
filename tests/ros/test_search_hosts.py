"""``sar-uav search --hosts netns``: a two-UAV search across hosts, each a network namespace.

In the field each UAV's stack runs on its own companion computer. Here the command puts the
ground side (itself and the search_planner) and each UAV's stack (``--one-process``: one process
per UAV) in a network namespace of its own, joined by veth pairs to a bridge in a fourth
(sar_tools.netns), and DDS must discover them across the veths: inside a namespace a process has
only its own loopback and its veth, so a search that completes proves the discovery and the
traffic crossed them. The test checks where each process ran (``ip netns identify``), that the
search saw every searchable column, and that no namespace is left and no link of this namespace
changed, during the run or after it. A 40 m square corner of ``SMALL_WORLD`` (16 columns) at speed
factor 20, as test_search.py. Skips with the kernel's reason where namespaces are refused (not root).
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from helpers.procfs import pids_with_argument
from helpers.small_scenario import write_small_scenario
from sar_tools.netns import list_namespaces, namespace_name, netns_unavailable_reason

REASON = netns_unavailable_reason()
pytestmark = pytest.mark.skipif(bool(REASON), reason=REASON or "network namespaces available")

SCENARIO = "900mhz-5pct"
AREA = [0.0, 0.0, 40.0, 0.0, 40.0, 40.0, 0.0, 40.0]
SEARCH_TIMEOUT_S = 120.0
# Where each process must run: the runner and the planner on the ground, each stack on its UAV's host.
HOSTS = {"runner": "ground", "search_planner": "ground", "/uav1": "uav1", "/uav2": "uav2"}


def ip_output(*args: str) -> str:
    return subprocess.run(["ip", *args], capture_output=True, text=True, check=True).stdout


def netns_of(pid: int) -> str:
    """The named network namespace process ``pid`` is in ("" for none, or if it has ended)."""
    result = subprocess.run(["ip", "netns", "identify", str(pid)], capture_output=True, text=True)
    return result.stdout.strip()


def roles(scenario: Path, runner_pid: int) -> dict[str, int]:
    """This test's processes by role: the runner, the planner, each UAV's stack (by namespace)."""
    found = {}
    for pid in pids_with_argument(str(scenario)):
        try:
            argv = Path(f"/proc/{pid}/cmdline").read_bytes().decode().split("\0")
        except OSError:
            continue
        # A node's argv is the interpreter, then its executable (a Python entry-point script).
        executable = argv[1] if len(argv) > 1 else ""
        if pid == runner_pid:
            found["runner"] = pid
        elif executable.endswith("/search_planner"):
            found["search_planner"] = pid
        elif executable.endswith("/uav_stack"):
            found.update({ns: pid for ns in ("/uav1", "/uav2") if f"__ns:={ns}" in argv})
    return found


def test_a_two_uav_search_completes_across_network_namespaces(tmp_path: Path) -> None:
    scenario = write_small_scenario(SCENARIO, tmp_path / "small-900-hosts.yaml")
    report_path = tmp_path / "hosts.json"
    root_links = ip_output("-o", "link")
    command = [sys.executable, "-m", "sar_tools.cli", "search", "--scenario", str(scenario), "--uavs", "2",
               "--area", *map(str, AREA), "--speed-factor", "20", "--height-agl-m", "20", "--seed", "0",
               "--one-process", "--hosts", "netns", "--json", str(report_path),
               "--timeout-s", str(SEARCH_TIMEOUT_S)]
    log_path = tmp_path / "search.out"
    with log_path.open("w") as log:
        proc = subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT, text=True)
    where: dict[str, str] = {}
    try:
        # The planner starts once both stacks are ready: then every process is up.
        deadline = time.monotonic() + SEARCH_TIMEOUT_S
        while set(where) != set(HOSTS) and proc.poll() is None and time.monotonic() < deadline:
            where.update({role: name for role, pid in roles(scenario, proc.pid).items()
                          if role not in where and (name := netns_of(pid))})
            time.sleep(0.2)
        assert ip_output("-o", "link") == root_links
        assert proc.wait(timeout=SEARCH_TIMEOUT_S + 60) == 0, log_path.read_text()
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            proc.wait(timeout=30)
    assert where == {role: namespace_name(proc.pid, host) for role, host in HOSTS.items()}, \
        log_path.read_text()
    report = json.loads(report_path.read_text())
    assert report["searchable_cells"] > 0 and report["seen_cells"] == report["searchable_cells"]
    assert report["seen_pct"] == 100.0 and report["error"] == ""
    for uav in report["uavs"]:
        assert not uav["lost"] and uav["distance_m"] > 0.0
    assert report["target"]["detected_by"] in ("/uav1", "/uav2")
    # Nothing is left: no namespace of the run, no process, no change to this namespace's links.
    assert not [name for name in list_namespaces() if name.startswith(namespace_name(proc.pid, ""))]
    assert not pids_with_argument(str(scenario))
    assert ip_output("-o", "link") == root_links
