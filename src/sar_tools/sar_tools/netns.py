"""Hosts on one machine: Linux network namespaces joined by veth pairs to a bridge, for multi-host runs.

In the field each UAV's stack runs on its own companion computer and the planner on the ground
station, and DDS must discover them across a network. ``host_lan`` rehearses that on one machine
(``sar-uav search --hosts netns``): one network namespace per host, each with a veth pair whose
other end is on a bridge in a namespace of its own (the "switch", or the radio network), and an
address in ``LAN_SUBNET`` on the host's end. Nothing is created in the caller's namespace: the
veths are made inside the namespaces, so no address or route of the machine changes and no
traffic leaves the namespaces. Deleting a namespace deletes its veth ends, so removing the
namespaces removes everything.

Names are ``sar-uav-<pid>-<host>`` (the pid of the process that made them), so a run killed
with SIGKILL, which has no chance to remove its namespaces, leaves names whose pid is dead:
``remove_stale`` (called by ``host_lan`` before it creates any) deletes those.

Needs root (CAP_NET_ADMIN and CAP_SYS_ADMIN) and ``ip`` (iproute2). No rclpy here.
"""

from __future__ import annotations

import contextlib
import ctypes
import ipaddress
import os
import re
import shutil
import subprocess
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass

from sar_core.errors import ConfigError

NAME_PREFIX = "sar-uav-"
LAN_SUBNET = "10.213.0.0/24"
BRIDGE_HOST = "lan"
# The host's end of its veth inside its namespace, and the bridge (both are namespace-local names).
HOST_INTERFACE = "eth0"
BRIDGE_INTERFACE = "br0"
_HOST_NAME = re.compile(r"[a-z][a-z0-9]{0,14}")
_CLONE_NEWNET = 0x40000000
IP_TIMEOUT_S = 10.0

# What a DDS process inside the namespaces needs to find the others (docs/search.md, "Across hosts"):
# - discovery beyond loopback: LOCALHOST (what every other run uses, so that tests and runs on a shared
#   machine never talk to the network) would keep each host to its own loopback and find nothing;
#   SUBNET multicasts on the namespace's only other interface, the veth to the bridge, which reaches the
#   test's own hosts and nothing else;
# - UDP only: Fast DDS would carry data between processes of one machine through shared memory, which
#   real hosts do not share; over UDPv4 every byte crosses the veths as it would cross the radio.
DISCOVERY_ENVIRONMENT: Mapping[str, str] = {
    "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET",
    "FASTDDS_BUILTIN_TRANSPORTS": "UDPv4",
}


class NetnsUnavailable(RuntimeError):
    """The kernel or the tools refuse network namespaces here (not root, no ``ip``, a container
    without CAP_NET_ADMIN / CAP_SYS_ADMIN)."""


def namespace_name(pid: int, host: str) -> str:
    return f"{NAME_PREFIX}{pid}-{host}"


def owner_pid(name: str) -> int | None:
    """The pid in a ``sar-uav-<pid>-<host>`` name; None for a name of another kind."""
    match = re.fullmatch(re.escape(NAME_PREFIX) + r"(\d+)-[a-z][a-z0-9]*", name)
    return int(match.group(1)) if match else None


def host_addresses(hosts: Sequence[str], subnet: str = LAN_SUBNET) -> dict[str, str]:
    """Each host's address, in order from the subnet's first usable one, as ``address/prefixlen``."""
    network = ipaddress.ip_network(subnet)
    usable = list(network.hosts())
    if not hosts or len(set(hosts)) != len(hosts) or len(hosts) > len(usable):
        raise ConfigError("hosts", list(hosts), f"distinct names, 1..{len(usable)} of them for {subnet}")
    for host in hosts:
        if not _HOST_NAME.fullmatch(host) or host == BRIDGE_HOST:
            raise ConfigError("hosts", host, f"lower-case letters and digits, 1-15, starting with a letter, "
                                             f"not {BRIDGE_HOST!r}")
    return {host: f"{usable[n]}/{network.prefixlen}" for n, host in enumerate(hosts)}


def _ip(*args: str) -> subprocess.CompletedProcess[str]:
    try:
        return subprocess.run(["ip", *args], capture_output=True, text=True, timeout=IP_TIMEOUT_S,
                              check=False)
    except FileNotFoundError as error:
        raise NetnsUnavailable("'ip' (iproute2) is not installed") from error


def _ip_checked(*args: str) -> None:
    result = _ip(*args)
    if result.returncode != 0:
        raise NetnsUnavailable(f"ip {' '.join(args)}: {result.stderr.strip() or f'exit {result.returncode}'}")


def list_namespaces() -> list[str]:
    """The names of the machine's named network namespaces (``ip netns list``)."""
    result = _ip("netns", "list")
    if result.returncode != 0:
        raise NetnsUnavailable(f"ip netns list: {result.stderr.strip()}")
    return [line.split()[0] for line in result.stdout.splitlines() if line.strip()]


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def remove_stale() -> list[str]:
    """Delete the namespaces that a dead ``sar-uav`` run left behind; returns their names."""
    stale = [name for name in list_namespaces()
             if (pid := owner_pid(name)) is not None and pid != os.getpid() and not _pid_alive(pid)]
    for name in stale:
        _ip("netns", "delete", name)
    return stale


def netns_unavailable_reason() -> str:
    """Why network namespaces cannot be made here, or "" when they can (a namespace is made and removed)."""
    if shutil.which("ip") is None:
        return "'ip' (iproute2) is not installed"
    name = namespace_name(os.getpid(), "probe")
    result = _ip("netns", "add", name)
    if result.returncode != 0:
        return (f"the kernel refuses network namespaces (ip netns add: {result.stderr.strip()}); needs root "
                "(CAP_NET_ADMIN and CAP_SYS_ADMIN)")
    _ip("netns", "delete", name)
    return ""


@dataclass(frozen=True)
class HostLan:
    """Hosts (network namespaces) on one bridge: their namespace names and addresses."""

    pid: int
    addresses: Mapping[str, str]          # host -> "10.213.0.1/24"

    @property
    def hosts(self) -> list[str]:
        return list(self.addresses)

    def namespace(self, host: str) -> str:
        if host not in self.addresses:
            raise ConfigError("host", host, f"one of {', '.join(self.addresses)}")
        return namespace_name(self.pid, host)

    @property
    def bridge_namespace(self) -> str:
        return namespace_name(self.pid, BRIDGE_HOST)

    def namespaces(self) -> list[str]:
        return [self.bridge_namespace, *(self.namespace(h) for h in self.addresses)]

    def address(self, host: str) -> str:
        """The host's address without the prefix length."""
        self.namespace(host)
        return self.addresses[host].split("/")[0]

    def exec_prefix(self, host: str) -> tuple[str, ...]:
        """The argv prefix that runs a command on ``host``: ``ip netns exec`` execs it in place (same
        pid, so signals and the parent-death signal reach the command itself)."""
        return ("ip", "netns", "exec", self.namespace(host))

    def create(self) -> None:
        """Make the bridge namespace and each host's namespace, veth and address (NetnsUnavailable
        when the kernel refuses; what was made is removed first)."""
        try:
            self._create()
        except BaseException:
            self.remove()
            raise

    def _create(self) -> None:
        bridge = self.bridge_namespace
        _ip_checked("netns", "add", bridge)
        _ip_checked("-n", bridge, "link", "add", BRIDGE_INTERFACE, "type", "bridge")
        _ip_checked("-n", bridge, "link", "set", "dev", BRIDGE_INTERFACE, "up")
        for host, address in self.addresses.items():
            namespace = self.namespace(host)
            _ip_checked("netns", "add", namespace)
            _ip_checked("-n", namespace, "link", "set", "dev", "lo", "up")
            # Both ends are made inside the namespaces: the caller's namespace never holds a veth.
            _ip_checked("link", "add", "name", HOST_INTERFACE, "netns", namespace, "type", "veth",
                        "peer", "name", host, "netns", bridge)
            _ip_checked("-n", bridge, "link", "set", "dev", host, "master", BRIDGE_INTERFACE, "up")
            _ip_checked("-n", namespace, "addr", "add", address, "dev", HOST_INTERFACE)
            _ip_checked("-n", namespace, "link", "set", "dev", HOST_INTERFACE, "up")

    def remove(self) -> list[str]:
        """Delete every namespace of this LAN (their veths go with them); returns the ones that stay."""
        present = set(list_namespaces())
        for name in self.namespaces():
            if name in present:
                _ip("netns", "delete", name)
        left = set(list_namespaces())
        return [name for name in self.namespaces() if name in left]


@contextlib.contextmanager
def host_lan(hosts: Sequence[str], subnet: str = LAN_SUBNET) -> Iterator[HostLan]:
    """A ``HostLan`` of ``hosts``, created now and removed when the block ends, however it ends.

    Namespaces left by dead runs are removed first (``remove_stale``).
    """
    lan = HostLan(os.getpid(), host_addresses(hosts, subnet))
    remove_stale()
    lan.create()
    try:
        yield lan
    finally:
        left = lan.remove()
        if left:
            raise NetnsUnavailable(f"could not remove the network namespaces {', '.join(left)}")


_LIBC = ctypes.CDLL(None, use_errno=True)


def _setns(fd: int) -> None:
    if _LIBC.setns(fd, _CLONE_NEWNET) != 0:
        errno = ctypes.get_errno()
        raise NetnsUnavailable(f"setns: {os.strerror(errno)}")


@contextlib.contextmanager
def entered(namespace: str) -> Iterator[None]:
    """Run the calling thread in ``namespace`` for the block, then back in its own.

    A network namespace belongs to a thread, and threads started inside the block (DDS's) inherit
    it: enter before the rclpy context is made, and leave after it is shut down.
    """
    own = os.open("/proc/thread-self/ns/net", os.O_RDONLY)
    try:
        target = os.open(f"/run/netns/{namespace}", os.O_RDONLY)
        try:
            _setns(target)
        finally:
            os.close(target)
        try:
            yield
        finally:
            _setns(own)
    finally:
        os.close(own)
