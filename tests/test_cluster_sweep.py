"""`fleet stress --cluster ADDRESS` and `fleet study --cluster ADDRESS`: a sweep on a Dask distributed cluster
gives the rows of the local pool.

The test starts its own cluster on loopback, as docs/deployment.md starts one on several machines: a
`dask scheduler` on a free port (it writes its address to a scheduler file) and a `dask worker` with
two worker processes of one thread. Skipped where the `cluster` extra is not installed. Every wait
is on a condition with a timeout.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

distributed = pytest.importorskip("distributed", reason="the cluster extra is not installed: pip install '.[cluster]'")

ROOT = Path(__file__).resolve().parents[1]
CASE1 = "scenarios/case1.toml"
START_TIMEOUT_S = 120.0  # two worker processes importing numpy, numba and the project on a loaded 2-core machine
GRID = ["--loss", "0,0.3", "--bandwidth-bps", "9600,2400", "--duration", "2", "--no-figures"]
# What differs between two runs of the same records: how long they took, and where the pool ran them.
WALL_CLOCK_KEYS = {"wall_time_s", "realtime_factor"}

pytestmark = pytest.mark.timeout(300)


def _dask(*args: str, scheduler_file: Path, log: Path) -> subprocess.Popen:
    command = shutil.which("dask", path=str(Path(sys.executable).parent)) or "dask"
    return subprocess.Popen([command, *args, "--scheduler-file", str(scheduler_file)], cwd=ROOT,
                            stdout=subprocess.DEVNULL, stderr=log.open("w"))


@pytest.fixture(scope="module")
def scheduler_address(tmp_path_factory):
    folder = tmp_path_factory.mktemp("dask")
    scheduler_file = folder / "scheduler.json"
    scheduler = _dask("scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                      scheduler_file=scheduler_file, log=folder / "scheduler.log")
    worker = _dask("worker", "--nworkers", "2", "--nthreads", "1", "--no-dashboard", "--host", "127.0.0.1",
                   scheduler_file=scheduler_file, log=folder / "worker.log")
    try:
        deadline = time.monotonic() + START_TIMEOUT_S
        while not scheduler_file.exists():
            assert scheduler.poll() is None, (folder / "scheduler.log").read_text()
            assert time.monotonic() < deadline, "the scheduler wrote no scheduler file"
            time.sleep(0.1)  # polling a file another process writes, bounded by the deadline
        address = json.loads(scheduler_file.read_text())["address"]
        with distributed.Client(address, timeout=START_TIMEOUT_S) as client:
            client.wait_for_workers(2, timeout=max(1.0, deadline - time.monotonic()))
        yield address
    finally:
        for process in (worker, scheduler):
            process.terminate()
        for process in (worker, scheduler):
            try:
                process.wait(timeout=30)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()


def _sweep(out: Path, *where: str) -> list[dict]:
    done = subprocess.run([sys.executable, "-m", "fleet.cli", "stress", CASE1, *GRID, "--out", str(out), *where],
                          cwd=ROOT, capture_output=True, text=True, timeout=240)
    assert done.returncode == 0, done.stderr[-2000:]
    return json.loads((out / "stress.json").read_text())["runs"]


def test_a_sweep_on_a_cluster_gives_the_rows_of_the_local_pool(scheduler_address: str, tmp_path: Path) -> None:
    """A 2 x 2 grid of 2 s runs on the two-worker cluster and with `--jobs 2`: the same records, key for key,
    but for the wall-clock timings; every run computed (no failed row)."""
    local = _sweep(tmp_path / "local", "--jobs", "2")
    remote = _sweep(tmp_path / "cluster", "--cluster", scheduler_address)
    assert len(local) == len(remote) == 4
    for a, b in zip(local, remote):
        assert "error" not in a and "error" not in b
        assert {k: v for k, v in a.items() if k not in WALL_CLOCK_KEYS} == \
            {k: v for k, v in b.items() if k not in WALL_CLOCK_KEYS}, a["run"]


def _study(out: Path, *where: str) -> dict:
    done = subprocess.run([sys.executable, "-m", "fleet.cli", "study", "--scenario", CASE1, "--seeds", "2",
                           "--duration", "2", "--no-figures", "--out", str(out), *where],
                          cwd=ROOT, capture_output=True, text=True, timeout=240)
    assert done.returncode == 0, done.stderr[-2000:]
    return json.loads((out / "study.json").read_text())


def _without_wall_clock(value):
    if isinstance(value, dict):
        return {k: _without_wall_clock(v) for k, v in value.items() if k not in WALL_CLOCK_KEYS}
    if isinstance(value, list):
        return [_without_wall_clock(v) for v in value]
    return value


def test_a_study_on_a_cluster_gives_the_records_and_metrics_of_the_local_pool(scheduler_address: str,
                                                                              tmp_path: Path) -> None:
    """Case 1 with run seeds 0 and 1, 2 s, on the cluster and with `--jobs 2`: the same study records (claims,
    figures, verdicts) but for wall-clock timings, and each of the six runs' metrics.json written here by the
    launcher from what the tasks brought back, equal likewise."""
    local = _study(tmp_path / "local", "--jobs", "2")
    remote = _study(tmp_path / "cluster", "--cluster", scheduler_address)
    assert [m["name"] for m in remote["members"]] == ["case1-seed0", "case1-seed1"]
    assert all(m["error"] is None for m in remote["members"])
    assert _without_wall_clock(local) == _without_wall_clock(remote)
    kept = sorted(p.relative_to(tmp_path / "cluster") for p in (tmp_path / "cluster").rglob("metrics.json"))
    assert len(kept) == 6
    for path in kept:
        a, b = (json.loads((tmp_path / where / path).read_text()) for where in ("local", "cluster"))
        assert _without_wall_clock(a) == _without_wall_clock(b), path


def test_an_unreachable_cluster_is_one_line_and_exit_2(tmp_path: Path) -> None:
    """No scheduler at the address: one line naming it, and exit 2."""
    from comms.ports import free_port

    address = f"tcp://127.0.0.1:{free_port()}"
    done = subprocess.run([sys.executable, "-m", "fleet.cli", "stress", CASE1, *GRID, "--out",
                           str(tmp_path / "never"), "--cluster", address], cwd=ROOT, capture_output=True, text=True,
                          timeout=120, env={**os.environ, "DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT": "5s"})
    assert done.returncode == 2, done.stderr[-2000:]
    assert address in done.stderr and "Traceback" not in done.stderr
