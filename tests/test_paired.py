"""benchmarks/paired.py, the docs' way of timing two whole commands against each other: it reports each
one's CPU time, the processes it waited for included, and the ratios pair by pair."""

from __future__ import annotations

import shlex
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BUSY = "import time; t = time.process_time()\nwhile time.process_time() - t < 0.3: pass"
SLEEP = "import time; time.sleep(0.3)"


def _rows(text: str) -> dict[str, list[float]]:
    """The figure rows of paired.py's table: label -> [min, median, max]."""
    rows = {}
    for line in text.splitlines():
        words = line.split()
        if words[:1] in (["A"], ["B"], ["A/B"]) and "exit" not in words:
            rows[" ".join(words[:-3])] = [float(w) for w in words[-3:]]
    return rows


def test_a_busy_command_costs_more_cpu_than_a_sleeping_one_and_its_child_counts():
    """A = a child process that burns 0.3 s of CPU (the command only waits for it), B = one that sleeps 0.3 s:
    A's CPU covers its child's (at least 0.3 s, where a tally of the command alone would be near 0), B's is
    its start-up only, both take at least 0.3 s of wall; the min <= median <= max of each row."""
    child = shlex.join([sys.executable, "-c", BUSY])
    done = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "paired.py"), "-n", "2", "--warmup", "0",
                           "--vs", shlex.join([sys.executable, "-c", SLEEP]), "--",
                           "sh", "-c", f"{child}; true"], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    rows = _rows(done.stdout)
    assert set(rows) == {"A cpu s", "A wall s", "B cpu s", "B wall s", "A/B cpu", "A/B wall"}, done.stdout
    assert all(lo <= mid <= hi for lo, mid, hi in rows.values())
    assert rows["A cpu s"][0] >= 0.3 and rows["B cpu s"][2] < 0.3
    assert rows["A wall s"][0] >= 0.3 and rows["B wall s"][0] >= 0.3
    assert rows["A/B cpu"][1] > 1.0
    assert "exit codes" not in done.stdout


def test_no_command_a_is_a_usage_error():
    done = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "paired.py"), "--vs", "true"],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and "COMMAND A" in done.stderr
