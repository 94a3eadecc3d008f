"""What Linux says about a process: resident memory, threads, children (read from /proc)."""

from __future__ import annotations

from pathlib import Path

PROC = Path("/proc")


def _status_field(pid: int, key: str) -> int:
    for line in (PROC / str(pid) / "status").read_text().splitlines():
        if line.startswith(key + ":"):
            return int(line.split()[1])
    raise KeyError(f"{key} not in /proc/{pid}/status")


def rss_kib(pid: int) -> int:
    """Resident set size (VmRSS), KiB."""
    return _status_field(pid, "VmRSS")


def thread_count(pid: int) -> int:
    """Threads of the process (entries of /proc/<pid>/task)."""
    return sum(1 for _ in (PROC / str(pid) / "task").iterdir())


def children(pid: int) -> list[int]:
    """Live (not zombie) processes whose parent is ``pid``."""
    found = []
    for entry in PROC.iterdir():
        if not entry.name.isdigit():
            continue
        try:
            # The command name (field 2) is in parentheses and may hold spaces: split after it.
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        state, ppid = fields[0], int(fields[1])
        if ppid == pid and state != "Z":
            found.append(int(entry.name))
    return sorted(found)


def pids_with_argument(argument: str) -> list[int]:
    """Live processes with ``argument`` as one of their command-line arguments."""
    wanted = argument.encode()
    found = []
    for entry in PROC.iterdir():
        if not entry.name.isdigit():
            continue
        try:
            argv = (entry / "cmdline").read_bytes().split(b"\0")
            state = (entry / "stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if wanted in argv and state != "Z":
            found.append(int(entry.name))
    return sorted(found)
