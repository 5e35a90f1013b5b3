"""Benchmark: where a lockstep fleet's CPU goes, process by process.

    .venv/bin/python benchmarks/bench_cpu_split.py [--duration S] [--settle S] [--window S] [--repeats N]
        [--tiny] [--out DIR]

Runs `fleet up SCENARIO --lockstep --no-figures` (Case 1: physics, one
process per vehicle, the GCS, and the launcher, which holds the Zenoh router
and records the run) as a user starts it, waits until its states in
fleet.tlog reach ``--settle`` seconds of sim time, then reads each process's CPU time (utime + stime from
/proc, every thread) at the start and the end of a ``--window`` of wall
time, and the sim time the physics' states in fleet.tlog reached at both.
Per process: its share of one core over the window and its CPU per tick;
and the fleet's total. A lockstep tick can be no shorter than the total CPU
per tick over the machine's cores. Writes runs/bench/cpu_split.json.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fleet_processes import descendants  # noqa: E402
from harness import BenchResult, add_common_arguments, figure, load_now  # noqa: E402
from pymavlink.dialects.v20 import common as mavlink2  # noqa: E402

from comms.mavlink_layout import HEADER_LEN, LENGTH_OFFSET, SYSID_OFFSET, message_id  # noqa: E402
from comms.wire import PHYSICS_SYSID  # noqa: E402
from comms.ports import free_port  # noqa: E402
from gcs import tlog  # noqa: E402
from scenario.schema import load_scenario  # noqa: E402

CASE1 = ROOT / "scenarios" / "case1.toml"
ODOMETRY = mavlink2.MAVLINK_MSG_ID_ODOMETRY
CLOCK_TICKS_S = os.sysconf("SC_CLK_TCK")
START_UP_S = 240.0  # wall time for the fleet's processes to start on a loaded machine


def newest_state_sim_s(path: Path) -> float:
    """The newest physics state's sim time in the tlog at ``path`` (ODOMETRY time_usec, its first payload field)."""
    newest = 0.0
    for _, _, frame in tlog.records(path.read_bytes() if path.exists() else b""):
        if frame[SYSID_OFFSET] == PHYSICS_SYSID and message_id(frame) == ODOMETRY:
            payload = frame[HEADER_LEN:HEADER_LEN + frame[LENGTH_OFFSET]]
            newest = max(newest, int.from_bytes(payload[:8].ljust(8, b"\0"), "little") / 1e6)
    return newest


def process_name(pid: int, launcher_pid: int) -> str | None:
    """launcher, physics, gcs or the vehicle's name, from the command line; None for another process."""
    if pid == launcher_pid:
        return "launcher"
    try:
        argv = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
    except OSError:
        return None
    if b"-m" not in argv:
        return None
    module = argv[argv.index(b"-m") + 1].decode()
    if module == "vehicles":
        return argv[argv.index(b"--vehicle") + 1].decode()
    return {"sim": "physics", "gcs": "gcs"}.get(module, module)


def cpu_seconds(launcher_pid: int) -> dict[str, float]:
    """Each fleet process's CPU seconds so far (user + system, all its threads)."""
    out = {}
    for pid in descendants(launcher_pid):
        name = process_name(pid, launcher_pid)
        try:
            fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if name is not None:
            out[name] = (int(fields[11]) + int(fields[12])) / CLOCK_TICKS_S
    return out


def measure(scenario: Path, duration_s: float, settle_s: float, window_s: float, scratch: Path
            ) -> tuple[dict[str, float], float, float]:
    """One run: (CPU seconds per process over the window, wall seconds of the window, sim seconds in it)."""
    out = scratch / "run"
    launcher = subprocess.Popen([sys.executable, "-m", "fleet.cli", "up", str(scenario), "--lockstep", "--no-figures",
                                 "--duration", repr(duration_s), "--out", str(out),
                                 "--listen", f"tcp/127.0.0.1:{free_port()}"],  # not 7447: a fleet may be on it
                                cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + START_UP_S
        while newest_state_sim_s(out / "fleet.tlog") < settle_s:  # start-up and the first ticks: not measured
            if launcher.poll() is not None or time.monotonic() > deadline:
                raise SystemExit(f"the fleet did not reach {settle_s:g} s of sim time: {launcher.stderr.read()[-2000:]}")
            time.sleep(0.1)  # polling a file the launcher writes, bounded by the deadline
        before, sim_before, wall_before = cpu_seconds(launcher.pid), newest_state_sim_s(out / "fleet.tlog"), time.monotonic()
        deadline = wall_before + window_s
        while time.monotonic() < deadline and launcher.poll() is None:
            time.sleep(0.1)
        after, sim_after, wall_after = cpu_seconds(launcher.pid), newest_state_sim_s(out / "fleet.tlog"), time.monotonic()
        if launcher.poll() is not None:
            raise SystemExit(f"the fleet ended before the window did (raise --duration): {launcher.stderr.read()[-2000:]}")
        launcher.wait(timeout=duration_s * 60 + 300)
    finally:
        if launcher.poll() is None:
            launcher.kill()
            launcher.wait()
    spent = {name: after[name] - before[name] for name in after if name in before}
    return spent, wall_after - wall_before, sim_after - sim_before


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", type=Path, default=CASE1)
    parser.add_argument("--duration", type=float, default=60.0, help="sim seconds of the run (default: %(default)s)")
    parser.add_argument("--settle", type=float, default=5.0,
                        help="sim seconds the fleet runs before the window opens (default: %(default)s)")
    parser.add_argument("--window", type=float, default=10.0, help="wall seconds measured (default: %(default)s)")
    parser.add_argument("--repeats", type=int, default=2, help="runs (default: %(default)s)")
    add_common_arguments(parser)
    args = parser.parse_args(argv)
    if args.tiny:
        args.duration, args.settle, args.window, args.repeats = 8.0, 0.5, 1.0, 1
    bench = BenchResult("cpu_split", f"CPU per process of a lockstep `fleet up` of {args.scenario.name}, "
                        f"over {args.window:g} s of wall time from {args.settle:g} s of sim time",
                        {"scenario": args.scenario.name, "duration_s": args.duration, "settle_s": args.settle,
                         "window_s": args.window, "repeats": args.repeats})
    share: dict[str, list[float]] = {}
    per_tick: dict[str, list[float]] = {}
    loads = []
    period_s = load_scenario(args.scenario).time.control_period_s
    for _ in range(args.repeats):
        with tempfile.TemporaryDirectory(prefix="bench-cpu-") as scratch:
            spent, wall_s, sim_s = measure(args.scenario, args.duration, args.settle, args.window, Path(scratch))
        loads.append(load_now())
        ticks = max(sim_s / period_s, 1.0)
        spent["all"] = sum(spent.values())
        for name, cpu_s in spent.items():
            share.setdefault(name, []).append(100.0 * cpu_s / wall_s)
            per_tick.setdefault(name, []).append(1000.0 * cpu_s / ticks)
    for name in sorted(share, key=lambda n: (n == "all", -max(share[n]))):
        bench.add_row("per process", name, {}, {"share_of_a_core": figure(share[name], "%"),
                                                 "cpu_per_tick": figure(per_tick[name], "ms")}, loads=loads)
    bench.finish(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
