"""Outages of a `fleet up` run: a vehicle or GCS process killed by a signal, and its return.

A process ended by a signal (SIGKILL, the OS's out-of-memory killer, an
operator) is an outage, not the end of the run. Its frames still in flight
arrive within milliseconds, so what the launcher hears from that MAVLink
system in the ``SETTLE_S`` of wall time after it saw the process end is
still the old process's. After that, the first message stamped later than
both the old process's last and the newest physics state the launcher had
seen when it saw the process end (a dead process computed nothing newer;
a replacement, started later, acts on later states) is a replacement's, and
the outage ends at its sim stamp: the outages of that system still open end
there.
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
    popen: object  # the ended process's Popen (its identity: a pid may be reused)
    pid: int
    sysid: int
    ended_by: str
    launcher_wall_s: float
    last_heard_sim_s: float | None
    newest_state_sim_s: float | None
    settle_until_wall_s: float
    rejoined_sim_s: float | None = None

    def is_replacement(self, sim_time_s: float) -> bool:
        """True for a message stamped ``sim_time_s`` that the ended process cannot have sent."""
        floor = max((s for s in (self.last_heard_sim_s, self.newest_state_sim_s) if s is not None), default=None)
        return floor is None or sim_time_s > floor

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

    def recorded(self, popen: object) -> bool:
        """True when the process ``popen`` has ended by a signal and its outage is recorded."""
        return any(o.popen is popen for o in self.outages)

    def heard(self, sysid: int, sim_time_s: float, now_wall_s: float) -> None:
        """A message stamped ``sim_time_s`` from ``sysid``: an ended process's, or the first of a replacement."""
        open_ = [o for o in self.outages if o.sysid == sysid and o.rejoined_sim_s is None]
        if open_:
            latest = open_[-1]
            if now_wall_s <= latest.settle_until_wall_s:
                latest.last_heard_sim_s = (sim_time_s if latest.last_heard_sim_s is None
                                           else max(latest.last_heard_sim_s, sim_time_s))
            elif latest.is_replacement(sim_time_s):
                for o in open_:
                    o.rejoined_sim_s = sim_time_s
        self.newest_sim_s[sysid] = max(self.newest_sim_s.get(sysid, sim_time_s), sim_time_s)

    def ended(self, name: str, popen, sysid: int, now_wall_s: float, started_wall_s: float,
              newest_state_sim_s: float | None) -> None:
        """The process ``popen`` of ``name`` (MAVLink system ``sysid``) ended by a signal, when the newest
        physics state the launcher had was stamped ``newest_state_sim_s``."""
        self.outages.append(Outage(name, popen, popen.pid, sysid, exit_description(popen.returncode),
                                   now_wall_s - started_wall_s, self.newest_sim_s.get(sysid), newest_state_sim_s,
                                   now_wall_s + SETTLE_S))

    def down(self) -> set[int]:
        """The sysids whose process ended and has not been heard again."""
        return {o.sysid for o in self.outages if o.rejoined_sim_s is None}

    def records(self) -> list[dict]:
        return [o.record() for o in self.outages]
