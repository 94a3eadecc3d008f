"""sar_tools.netns: host names and addresses (pure), and real namespaces made and removed (root).

The tests that make namespaces skip, with the kernel's reason, where it refuses them (not root, a
container without CAP_NET_ADMIN). Every namespace here is named ``sar-uav-<pid>-...`` and removed
in a ``finally``; nothing is made in this process's own network namespace.
"""

from __future__ import annotations

import os
import subprocess
import sys

import pytest
from sar_core.errors import ConfigError
from sar_tools.netns import (
    BRIDGE_INTERFACE,
    HOST_INTERFACE,
    HostLan,
    NetnsUnavailable,
    entered,
    host_addresses,
    list_namespaces,
    namespace_name,
    netns_unavailable_reason,
    owner_pid,
    remove_stale,
)

REASON = netns_unavailable_reason()
needs_netns = pytest.mark.skipif(bool(REASON), reason=REASON or "network namespaces available")


def ip_output(*args: str) -> str:
    return subprocess.run(["ip", *args], capture_output=True, text=True, check=True).stdout


def test_hosts_get_the_subnets_addresses_in_order() -> None:
    assert host_addresses(["ground", "uav1", "uav2"]) == {
        "ground": "10.213.0.1/24", "uav1": "10.213.0.2/24", "uav2": "10.213.0.3/24"}
    assert host_addresses(["a", "b"], "10.9.0.0/30") == {"a": "10.9.0.1/30", "b": "10.9.0.2/30"}


@pytest.mark.parametrize("hosts", [[], ["uav1", "uav1"], ["Uav1"], ["lan"], ["uav-1"], ["a" * 16]])
def test_bad_host_names_are_refused_naming_the_field(hosts: list[str]) -> None:
    with pytest.raises(ConfigError, match="^hosts: got"):
        host_addresses(hosts)


def test_more_hosts_than_the_subnet_holds_are_refused() -> None:
    with pytest.raises(ConfigError, match=r"1\.\.2 of them"):
        host_addresses(["a", "b", "c"], "10.9.0.0/30")


def test_names_carry_the_owners_pid() -> None:
    name = namespace_name(4242, "uav3")
    assert name == "sar-uav-4242-uav3" and owner_pid(name) == 4242
    assert owner_pid("sar-uav-x-uav3") is None and owner_pid("other-4242-uav3") is None
    assert owner_pid("sar-uav-4242-") is None


def dead_pid() -> int:
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    return child.pid


@needs_netns
def test_a_lan_is_made_inside_its_namespaces_and_removed_whole() -> None:
    root_links = ip_output("-o", "link")
    lan = HostLan(os.getpid(), host_addresses(["ground", "uav1"]))
    try:
        lan.create()
        assert set(lan.namespaces()) <= set(list_namespaces())
        assert "10.213.0.2/24" in ip_output("-n", lan.namespace("uav1"), "-o", "addr", "show", HOST_INTERFACE)
        bridged = ip_output("-n", lan.bridge_namespace, "-o", "link", "show", "master", BRIDGE_INTERFACE)
        assert {line.split()[1].split("@")[0] for line in bridged.splitlines()} == {"ground", "uav1"}
        # This namespace's own links never change: the veths are made inside the namespaces.
        assert ip_output("-o", "link") == root_links
        with entered(lan.namespace("uav1")):
            assert "10.213.0.2/24" in ip_output("-o", "addr")
        assert "10.213.0." not in ip_output("-o", "addr")
    finally:
        assert lan.remove() == []
    assert not set(lan.namespaces()) & set(list_namespaces())
    assert ip_output("-o", "link") == root_links


@needs_netns
def test_a_failed_create_removes_what_it_made() -> None:
    lan = HostLan(os.getpid(), host_addresses(["ground", "uav1"]))
    subprocess.run(["ip", "netns", "add", lan.namespace("uav1")], check=True)
    try:
        with pytest.raises(NetnsUnavailable, match="ip netns add sar-uav-"):
            lan.create()
        assert not set(lan.namespaces()) & set(list_namespaces())
    finally:
        lan.remove()


@needs_netns
def test_stale_namespaces_of_dead_runs_are_removed_and_live_ones_kept() -> None:
    stale, live = namespace_name(dead_pid(), "uav1"), namespace_name(os.getppid(), "uav1")
    for name in (stale, live):
        subprocess.run(["ip", "netns", "add", name], check=True)
    try:
        assert stale in remove_stale()
        names = list_namespaces()
        assert stale not in names and live in names
    finally:
        for name in (stale, live):
            subprocess.run(["ip", "netns", "delete", name], capture_output=True, check=False)
