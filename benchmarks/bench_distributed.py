"""Benchmark: the distributed lockstep fleet against the transport floor, in the same run.

    .venv/bin/python benchmarks/bench_distributed.py [--duration S] [--repeats N]

Project: `fleet up` of Case 1 (physics, 1 UAV + 4 USV processes, the GCS) over a
Zenoh router on loopback, lockstep; its realtime factor is sim time over the
physics loop's wall time. Floor: the same number of processes exchanging only
one state frame out and one command frame back per vehicle per tick
(benchmarks/floor_node.py), no control math. Prints both, per tick and as
realtime factors, and their ratio. Both sign their frames (MAVLink 2 signing,
a throwaway key) unless ``--no-signing``.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import zenoh

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from comms.signing_key import ENV_KEY_FILE, SigningKey, write_key_file  # noqa: E402
from fleet.build import RunOptions  # noqa: E402
from fleet.up import free_port, run_distributed  # noqa: E402

VEHICLES = 5
DT_S = 0.01


def floor_run(ticks: int, signing: bool) -> float:
    """Wall seconds per tick of the floor pattern."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    config = zenoh.Config()
    config.insert_json5("mode", '"router"')
    config.insert_json5("listen/endpoints", json.dumps([endpoint]))
    config.insert_json5("scouting/multicast/enabled", "false")
    node = [sys.executable, str(ROOT / "benchmarks" / "floor_node.py")]
    net = ["--mode", "client", "--connect", endpoint] + ([] if signing else ["--no-signing"])
    with zenoh.open(config), tempfile.TemporaryDirectory() as key_dir:
        key_file = Path(key_dir) / "floor.key"
        write_key_file(key_file, SigningKey.generate())
        env = {**os.environ, ENV_KEY_FILE: str(key_file)}
        echoes = [subprocess.Popen(node + ["echo", "--sysid", str(i)] + net, env=env) for i in range(1, VEHICLES + 1)]
        try:
            done = subprocess.run(node + ["clock", "--vehicles", str(VEHICLES), "--ticks", str(ticks)] + net,
                                  capture_output=True, text=True, timeout=600, check=True, env=env)
        finally:
            for e in echoes:
                e.send_signal(signal.SIGINT)
            for e in echoes:
                e.wait(timeout=30)
    return json.loads(done.stdout.strip().splitlines()[-1])["wall_time_s"] / ticks


def project_run(duration_s: float, signing: bool) -> float:
    """Wall seconds per tick of the physics loop of a distributed Case 1 run."""
    with tempfile.TemporaryDirectory() as out:
        result = run_distributed(ROOT / "scenarios" / "case1.toml",
                                 RunOptions(fleet_id=f"bench{os.getpid()}", signing=signing), duration_s, Path(out))
    m = result.metrics
    if m["lockstep_deadline_misses"]:
        print(f"warning: {m['lockstep_deadline_misses']} lockstep deadline misses", file=sys.stderr)
    return m["wall_time_s"] / round(duration_s / DT_S)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=20.0, help="sim seconds per run (default: %(default)s)")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--signing", action=argparse.BooleanOptionalAction, default=True,
                        help="MAVLink 2 signing in both (default: on, as fleet up runs)")
    args = parser.parse_args()
    ticks = round(args.duration / DT_S)
    floors, projects = [], []
    for i in range(args.repeats):
        floors.append(floor_run(ticks, args.signing))
        projects.append(project_run(args.duration, args.signing))
        print(f"run {i + 1}: floor {1e3 * floors[-1]:.2f} ms/tick ({DT_S / floors[-1]:.1f}x), "
              f"project {1e3 * projects[-1]:.2f} ms/tick ({DT_S / projects[-1]:.1f}x), "
              f"ratio {projects[-1] / floors[-1]:.2f}")
    f, p = statistics.median(floors), statistics.median(projects)
    print(f"median: floor {1e3 * f:.2f} ms/tick = {DT_S / f:.1f}x real time; "
          f"project {1e3 * p:.2f} ms/tick = {DT_S / p:.1f}x real time; project/floor = {p / f:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
