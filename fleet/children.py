"""The launcher's children, finished by their reports rather than by their exits.

Every fleet process prints one JSON line when it is done: its closing report
(counters, timing, what it refused). A child that has printed it has delivered
everything the run needs from it. At the end the launcher asks every child to
stop (SIGINT) and waits until each has either exited or delivered its report.
A child that reported but has not exited after ``EXIT_GRACE_S`` more is
killed: not a failure, its work is in (a loaded machine can keep a process
from exiting for many seconds after its last useful act). A child that did
neither within ``STOP_TIMEOUT_S`` is killed too, and the run then lacks its
report and says so (:func:`child_status`).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time
from collections import defaultdict
from dataclasses import dataclass

from fleet.child_logs import ChildLogs
from fleet.outages import exit_description

# Each fleet process computes on one thread; numpy's OpenBLAS starts a pool of one thread per core at import,
# which on a host of a dozen such processes only costs CPU (0.15 s against 0.32 s to import numpy here, measured):
# one BLAS thread each, unless the operator set it (as Ray does for its workers with OMP_NUM_THREADS)
BLAS_THREADS_ENV = {"OPENBLAS_NUM_THREADS": "1"}

STOP_TIMEOUT_S = 10.0
EXIT_GRACE_S = 2.0
POLL_S = 0.05  # how often the log files are read for a report while children stop


def child_environment(extra: dict[str, str]) -> dict[str, str]:
    """The environment a launcher starts its children with: its own, unbuffered output, one BLAS thread (unless
    set already), then ``extra`` (the signing key's variables)."""
    return {**BLAS_THREADS_ENV, **os.environ, "PYTHONUNBUFFERED": "1", **extra}


@dataclass
class Child:
    name: str
    argv: list[str]
    process: subprocess.Popen | None = None
    stdout: str = ""
    stderr: str = ""
    killed_by_launcher: bool = False


class RestartSchedule:
    """A child killed by a signal is started again ``backoff_s`` after the launcher saw it end, up to ``limit``
    times each (as compose's ``restart: on-failure``); ``counts`` is how often each was, for the metrics."""

    def __init__(self, limit: int, backoff_s: float) -> None:
        self.limit = limit
        self.backoff_s = backoff_s
        self.counts: dict[str, int] = defaultdict(int)
        self._due: dict[str, float] = {}

    def killed(self, name: str, now_s: float) -> None:
        """``name`` was seen killed at ``now_s``: due again ``backoff_s`` later if it has a restart left (said
        again while it is due, nothing changes)."""
        if name not in self._due and self.counts[name] < self.limit:
            self.counts[name] += 1
            self._due[name] = now_s + self.backoff_s

    def due(self, name: str, now_s: float) -> bool:
        """Whether ``name`` is to be started now; True once per restart."""
        if name in self._due and now_s >= self._due[name]:
            del self._due[name]
            return True
        return False

    @property
    def pending(self) -> bool:
        """A restart is scheduled and has not happened yet."""
        return bool(self._due)


def closing_report(output: str) -> dict | None:
    """The last JSON object line of a child's output, or None when it printed none (or only half of one)."""
    for line in reversed(output.strip().splitlines()):
        if line.startswith("{"):
            try:
                report = json.loads(line)
            except json.JSONDecodeError:
                return None
            return report if isinstance(report, dict) else None
    return None


def finish(children: list[Child], logs: ChildLogs) -> None:
    """Stop every child still running: SIGINT, then wait for its exit or its report, then kill what is left."""
    for c in children:
        if c.process is not None and c.process.poll() is None:
            c.process.send_signal(signal.SIGINT)
    deadline = time.monotonic() + STOP_TIMEOUT_S
    reported_at: dict[str, float] = {}
    while True:
        now = time.monotonic()
        running = [c for c in children if c.process is not None and c.process.poll() is None]
        for c in running:
            if c.name not in reported_at and closing_report(logs.output_since_start(c.name)) is not None:
                reported_at[c.name] = now
        waiting = [c for c in running if c.name not in reported_at or now - reported_at[c.name] < EXIT_GRACE_S]
        if not running or not waiting or now >= deadline:
            break
        time.sleep(POLL_S)  # a child's report is a line in its log file: read it again shortly
    for c in children:
        if c.process is not None and c.process.poll() is None:
            c.process.kill()
            c.killed_by_launcher = True
            c.process.wait()


def child_status(c: Child) -> tuple[str, str | None, str | None]:
    """(what became of the child, a problem that makes the run incomplete, a note): read after
    :func:`finish` and :meth:`ChildLogs.collect`. A child that delivered nothing more than its report lacks
    is only noted: the run's records are whole, its closing counters are missing from metrics.json."""
    reported = closing_report(c.stdout) is not None
    code = c.process.returncode if c.process is not None else None
    if code is None:
        return "never started", f"{c.name} never started", None
    if c.killed_by_launcher:
        if reported:
            return "reported, then killed by the launcher (it did not exit in time)", None, None
        return ("killed by the launcher without a report", None,
                f"{c.name} neither exited nor reported within {STOP_TIMEOUT_S:g} s of the stop: its counters "
                "are missing")
    ended = exit_description(code)
    if code in (0, -signal.SIGINT, 130):
        if reported:
            return f"reported, {ended}", None, None
        return ended, None, f"{c.name} {ended} without a report: its counters are missing"
    tail = c.stderr.strip()[-300:]
    return ended, f"{c.name} {ended}" + (f": {tail}" if tail else ""), None
