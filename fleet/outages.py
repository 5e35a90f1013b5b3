"""Outages of a `fleet up` run: a vehicle or GCS process killed by a signal, and its return.

A process ended by a signal (SIGKILL, the OS's out-of-memory killer, an
operator) is an outage, not the end of the run. Its frames still in flight
arrive within milliseconds, so what the launcher hears from that MAVLink
system in the ``SETTLE_S`` of wall time after it saw the process end is
still the old process's; the first newer message after that is a
replacement's (starting one takes seconds: Python, Zenoh, the compiled
kernels), and the outage ends at its sim stamp.
"""

from __future__ import annotations

import signal
from dataclasses import dataclass

SETTLE_S = 0.5


def exit_description(returncode: int) -> str:
    """'exited with code 2', 'was killed by SIGKILL' (Popen gives -N for a process ended by signal N)."""
    if returncode >= 0:
        return f"exited with code {returncode}"
    try:
        return f"was killed by {signal.Signals(-returncode).name}"
    except ValueError:
        return f"was killed by signal {-returncode}"


@dataclass
class Outage:
    process: str
    pid: int
    sysid: int
    ended_by: str
    launcher_wall_s: float
    last_heard_sim_s: float | None
    settle_until_wall_s: float
    rejoined_sim_s: float | None = None

    def record(self) -> dict:
        """The metrics.json entry: sim times in s (None: never heard again, or never heard)."""
        outage = (None if self.rejoined_sim_s is None or self.last_heard_sim_s is None
                  else self.rejoined_sim_s - self.last_heard_sim_s)
        return {"process": self.process, "pid": self.pid, "sysid": self.sysid, "ended_by": self.ended_by,
                "launcher_wall_s": self.launcher_wall_s, "last_heard_sim_s": self.last_heard_sim_s,
                "rejoined_sim_s": self.rejoined_sim_s, "outage_sim_s": outage}


class OutageLog:
    """What the launcher heard last from each system (sim stamps), and the outages of its processes."""

    def __init__(self) -> None:
        self.newest_sim_s: dict[int, float] = {}
        self.outages: list[Outage] = []

    def recorded(self, pid: int) -> bool:
        """True when the process ``pid`` has ended by a signal and its outage is recorded."""
        return any(o.pid == pid for o in self.outages)

    def heard(self, sysid: int, sim_time_s: float, now_wall_s: float) -> None:
        """A message stamped ``sim_time_s`` from ``sysid``: the old process's, or the first of a replacement."""
        outage = next((o for o in self.outages if o.sysid == sysid and o.rejoined_sim_s is None), None)
        if outage is not None:
            if now_wall_s <= outage.settle_until_wall_s:
                outage.last_heard_sim_s = max(outage.last_heard_sim_s or sim_time_s, sim_time_s)
            elif outage.last_heard_sim_s is None or sim_time_s > outage.last_heard_sim_s:
                outage.rejoined_sim_s = sim_time_s
        self.newest_sim_s[sysid] = max(self.newest_sim_s.get(sysid, sim_time_s), sim_time_s)

    def ended(self, name: str, pid: int, sysid: int, returncode: int, now_wall_s: float,
              started_wall_s: float) -> None:
        """The process ``name`` (``pid``, MAVLink system ``sysid``) ended by a signal."""
        self.outages.append(Outage(name, pid, sysid, exit_description(returncode), now_wall_s - started_wall_s,
                                   self.newest_sim_s.get(sysid), now_wall_s + SETTLE_S))

    def down(self) -> set[int]:
        """The sysids whose process ended and has not been heard again."""
        return {o.sysid for o in self.outages if o.rejoined_sim_s is None}

    def records(self) -> list[dict]:
        return [o.record() for o in self.outages]
