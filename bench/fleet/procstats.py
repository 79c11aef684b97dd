"""Process statistics read from /proc: CPU seconds, peak and current RSS, what is left running,
and the memory the machine has available."""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterable
from dataclasses import dataclass

_TICK = os.sysconf("SC_CLK_TCK")


@dataclass
class ProcStat:
    cpu_s: float  # user + system, with reaped children (a planner subprocess)
    hwm_kb: int  # peak resident set (VmHWM)
    rss_kb: int


def proc_stat(pid: int) -> ProcStat | None:
    """CPU seconds and peak RSS of a process and the live members of its process group."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rpartition(")")[2].split()
    except OSError:
        return None
    # After ")": state is fields[0]; utime, stime, cutime, cstime are stat fields 14-17.
    cpu = sum(int(x) for x in fields[11:15]) / _TICK
    hwm, rss = status_kb(pid)
    for other in _group_members(pid):
        try:
            with open(f"/proc/{other}/stat") as f:
                of = f.read().rpartition(")")[2].split()
        except OSError:
            continue
        cpu += sum(int(x) for x in of[11:15]) / _TICK
        h, r = status_kb(other)
        hwm, rss = hwm + h, rss + r
    return ProcStat(cpu, hwm, rss)


def status_kb(pid: int) -> tuple[int, int]:
    hwm = rss = 0
    with contextlib.suppress(OSError), open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmHWM:"):
                hwm = int(line.split()[1])
            elif line.startswith("VmRSS:"):
                rss = int(line.split()[1])
    return hwm, rss


def _group_members(pgid: int) -> list[int]:
    """Processes of group `pgid` other than its leader."""
    out = []
    for d in os.listdir("/proc"):
        if not d.isdigit() or int(d) == pgid:
            continue
        try:
            with open(f"/proc/{d}/stat") as f:
                fields = f.read().rpartition(")")[2].split()
        except OSError:
            continue
        if int(fields[2]) == pgid and fields[0] != "Z":
            out.append(int(d))
    return out


def leftovers(groups: Iterable[int]) -> list[int]:
    """Live (non-zombie) processes still in any of these process groups."""
    gs = set(groups)
    out = []
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            with open(f"/proc/{d}/stat") as f:
                fields = f.read().rpartition(")")[2].split()
        except OSError:
            continue
        if int(fields[2]) in gs and fields[0] != "Z":
            out.append(int(d))
    return out


def mem_available_kb() -> int:
    with open("/proc/meminfo") as f:
        for line in f:
            if line.startswith("MemAvailable:"):
                return int(line.split()[1])
    return 0
