"""Faults survived, nothing lost: processes of a running `fleet up` killed from the outside.

Every wait is on a condition with a timeout; the fleets run on loopback.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from helpers import CASE1, ROOT
from pymavlink import mavutil

from fleet.up import free_port

pytestmark = pytest.mark.slow

MAGIC_V2 = 0xFD
SIGNED = 0x01
STAMP_BYTES = 8


def tlog_records(path: Path) -> tuple[int, int]:
    """(complete records, bytes left over after the last complete one), walking the tlog's framing:
    an 8-byte stamp, then a MAVLink 2 frame (10-byte header, payload, 2-byte CRC, 13-byte signature if signed)."""
    data = path.read_bytes()
    offset = records = 0
    while offset + STAMP_BYTES + 3 <= len(data):
        frame = offset + STAMP_BYTES
        assert data[frame] == MAGIC_V2, f"record {records} at byte {offset} does not start a MAVLink 2 frame"
        size = 10 + data[frame + 1] + 2 + (13 if data[frame + 2] & SIGNED else 0)
        if frame + size > len(data):
            break
        offset = frame + size
        records += 1
    return records, len(data) - offset


def wait_for(condition, timeout_s: float, what: str, every_s: float = 0.1) -> None:
    """Poll ``condition`` until it holds; fail naming ``what`` after ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < deadline, f"timed out after {timeout_s} s waiting for {what}"
        time.sleep(every_s)  # polling files another process writes, bounded by the deadline


def launch(out: Path, *flags: str) -> subprocess.Popen:
    """`fleet up` on Case 1 in its own process group (so the test can kill it with all its children)."""
    return subprocess.Popen([sys.executable, "-m", "fleet.cli", "up", CASE1, "--out", str(out), "--fleet-id",
                             f"faults{os.getpid()}", "--listen", f"tcp/127.0.0.1:{free_port()}", "--no-figures",
                             *flags], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)


def test_a_run_killed_with_sigkill_leaves_a_tlog_that_parses_to_its_last_record(tmp_path):
    """SIGKILL to the launcher and every child at once, mid-run: fleet.tlog still opens with mavutil and every
    record in it is whole (each is flushed to the OS as it is written, and the OS keeps what it was given), it
    holds at least the records counted just before the kill, and no metrics.json was left behind."""
    launcher = launch(tmp_path, "--duration", "60")
    tlog = tmp_path / "fleet.tlog"
    try:
        wait_for(lambda: launcher.poll() is None and tlog.exists() and tlog_records(tlog)[0] > 5000, 90,
                 "5000 frames in the tlog")
        before, _ = tlog_records(tlog)
    finally:
        os.killpg(launcher.pid, signal.SIGKILL)
        launcher.communicate(timeout=30)
    assert launcher.returncode == -signal.SIGKILL
    records, left_over = tlog_records(tlog)
    assert records >= before and left_over == 0  # no torn record, not even the last
    log = mavutil.mavlink_connection(str(tlog))
    parsed = bad = 0
    while (msg := log.recv_match()) is not None:
        if msg.get_type() == "BAD_DATA":
            bad += 1
        else:
            parsed += 1
    assert (parsed, bad) == (records, 0)
    assert not (tmp_path / "metrics.json").exists()


_ATOMIC_WRITER = """
import sys
from pathlib import Path
from fleet.output import write_json_atomic
path = Path(sys.argv[1])
for n in range(10**6):
    write_json_atomic(path, {"n": n, "samples": list(range(20000))})
    print(n, flush=True)
"""


@pytest.mark.timeout(60)  # bounds the blocking reads of the writer's progress lines
@pytest.mark.parametrize("writes_before_kill", [1, 3, 10])
def test_metrics_json_killed_mid_write_is_the_previous_complete_file(tmp_path, writes_before_kill):
    """A process SIGKILLed while it rewrites metrics.json (about 130 kB a write, back to back) leaves the last
    complete one: write_json_atomic writes a temporary file, fsyncs it and renames it into place."""
    path = tmp_path / "metrics.json"
    writer = subprocess.Popen([sys.executable, "-c", _ATOMIC_WRITER, str(path)], cwd=ROOT, stdout=subprocess.PIPE,
                              text=True)
    try:
        done = [int(writer.stdout.readline()) for _ in range(writes_before_kill)]
    finally:
        writer.kill()
        writer.communicate(timeout=30)
    data = json.loads(path.read_text())
    assert data["n"] >= done[-1] and data["samples"][-1] == 19999
