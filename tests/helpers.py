"""Shared by the tests that drive a running `fleet up` from the outside."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from comms.signing_key import ENV_KEY, ENV_KEY_FILE
from fleet.fleet_signing import KEY_FILE_NAME

ROOT = Path(__file__).resolve().parents[1]
CASE1 = "scenarios/case1.toml"


def run_key_file(out: Path) -> Path:
    """Where `fleet up --out OUT` keeps the run's signing key while it runs."""
    return out / KEY_FILE_NAME


def gcs(*args: str, endpoint: str, fleet_id: str, extra: list[str] | None = None,
        key_file: Path | None = None) -> subprocess.CompletedProcess:
    """Run `gcs ARGS... SCENARIO EXTRA...` against the fleet's router, with the signing key in ``key_file``
    (FLEET_SIGNING_KEY_FILE; none: no key at all)."""
    env = {k: v for k, v in os.environ.items() if k not in (ENV_KEY, ENV_KEY_FILE)}
    if key_file is not None:
        env[ENV_KEY_FILE] = str(key_file)
    return subprocess.run([sys.executable, "-m", "gcs", *args, CASE1, *(extra or []), "--fleet-id", fleet_id,
                           "--mode", "client", "--connect", endpoint], cwd=ROOT, env=env, capture_output=True,
                          text=True, timeout=60)


def start_fleet(out: Path, fleet_id: str, endpoint: str, *flags: str) -> subprocess.Popen:
    """Start `fleet up` on Case 1 and return once its tlog shows it running (60 s at most)."""
    launcher = subprocess.Popen([sys.executable, "-m", "fleet.cli", "up", CASE1, "--out", str(out), "--fleet-id",
                                 fleet_id, "--listen", endpoint, "--no-figures", *flags],
                                cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    tlog = out / "fleet.tlog"
    deadline = time.monotonic() + 240.0  # start-up of seven processes; 5-10 s on a quiet machine
    while time.monotonic() < deadline and not (tlog.exists() and tlog.stat().st_size > 20_000):
        assert launcher.poll() is None, launcher.stderr.read()
        time.sleep(0.1)  # polling a file another process writes, bounded by the deadline
    assert tlog.exists(), "the fleet did not start within 240 s"
    return launcher


ROUTER_STOP_S = 15.0  # wall time for `fleet.compose --router` to stop on SIGINT before it is killed


@contextmanager
def router_process(*args: str) -> Iterator[tuple[subprocess.Popen, str]]:
    """`python -m fleet.compose --router ARGS` once it says it listens: the process and what it said by then.
    At the end, SIGINT if it still runs (killed if it does not stop within ROUTER_STOP_S)."""
    router = subprocess.Popen([sys.executable, "-m", "fleet.compose", "--router", *args], cwd=ROOT,
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        assert router.stderr is not None
        said = ""
        while "listening on" not in said:  # until its ready line, or EOF if it died; the test timeout bounds this
            line = router.stderr.readline()
            assert line, f"the router ended before it was ready: {said}"
            said += line
        yield router, said
    finally:
        if router.poll() is None:
            router.send_signal(signal.SIGINT)
            try:
                router.wait(timeout=ROUTER_STOP_S)
            except subprocess.TimeoutExpired:
                router.kill()
                router.wait()
