"""Benchmark: the distributed lockstep fleet (``fleet up``) against the naive floor, in the same run, against N.

    .venv/bin/python benchmarks/bench_distributed.py [--vehicles 10,20] [--duration S] [--repeats N]
        [--signing both|on|off] [--tiny] [--out DIR]

The product: ``fleet up`` in lockstep (physics, one process per vehicle, the
GCS, over a Zenoh router on loopback in this process) of Case 1 (5 vehicles)
and of the scale scenarios with ``--vehicles`` vehicles in all (one UAV and
N - 1 USVs: scale_scenario.py); its cost per tick is the physics loop's wall
time over its ticks. The floor (floor_node.py): as many processes exchanging
one ODOMETRY out and one HIL_ACTUATOR_CONTROLS back per vehicle per tick over
bare zenoh and pymavlink, no control math, the same number of ticks. Floor
and product run in turn, each size and signing (MAVLink 2 signing on and off,
both with a throwaway key) once a round, ``--repeats`` rounds; the ratio
product / floor is taken pair by pair. Wall time per tick is what lockstep
costs; the machine's load is in every row. Beside it, the frames a tick
brings into the processes: the product's from its run's counters (what the
physics and the vehicles received, and the launcher recorded; the GCS's few
left out), the floor's by construction (a state to each echo, a command
from each); and the wall time per tick over those frames, product over floor,
which says whether the product pays more per frame or sends more frames.
Writes runs/bench/distributed.json.
"""

from __future__ import annotations

import argparse
import json
import os
import secrets
import signal
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import zenoh

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from floor_node import router_config  # noqa: E402
from growth import fit_growth  # noqa: E402
from harness import BenchResult, add_common_arguments, figure, load_now  # noqa: E402
from scale_scenario import write_scale_scenario  # noqa: E402

from fleet.options import RunOptions  # noqa: E402
from comms.ports import free_port  # noqa: E402
from fleet.up import run_distributed  # noqa: E402

CASE1 = ROOT / "scenarios" / "case1.toml"
DT_S = 0.01
FLOOR = [sys.executable, str(ROOT / "benchmarks" / "floor_node.py")]
CHILD_TIMEOUT_S = 900.0


def floor_run(vehicles: int, ticks: int, signing: bool, scratch: Path) -> float:
    """Wall seconds per tick of the floor's exchange."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    key_args: list[str] = []
    if signing:
        key_file = scratch / "floor.key"
        key_file.write_text(secrets.token_hex(32), encoding="utf-8")
        os.chmod(key_file, 0o600)
        key_args = ["--key-file", str(key_file)]
    net = ["--connect", endpoint, *key_args]
    with zenoh.open(router_config(endpoint)):
        echoes = [subprocess.Popen([*FLOOR, "echo", "--sysid", str(i), *net], stdout=subprocess.DEVNULL)
                  for i in range(1, vehicles + 1)]
        try:
            done = subprocess.run([*FLOOR, "clock", "--vehicles", str(vehicles), "--ticks", str(ticks), *net],
                                  capture_output=True, text=True, timeout=CHILD_TIMEOUT_S)
            if done.returncode != 0:
                raise RuntimeError(f"the floor's clock failed ({done.returncode}): {done.stderr.strip()[-500:]}")
            for e in echoes:
                e.wait(timeout=60)
        finally:
            for e in echoes:
                if e.poll() is None:
                    e.send_signal(signal.SIGTERM)
                    e.wait(timeout=30)
    return json.loads(done.stdout.strip().splitlines()[-1])["wall_time_s"] / ticks


def product_run(scenario: Path, duration_s: float, signing: bool, scratch: Path) -> dict:
    """Wall seconds per tick of the physics loop of a lockstep ``fleet up`` run, and how it ended."""
    out = Path(tempfile.mkdtemp(dir=scratch))
    result = run_distributed(scenario, RunOptions(fleet_id=f"bench{os.getpid()}", signing=signing), duration_s, out)
    m = result.metrics
    ticks = round(duration_s / DT_S)
    received = (sum(r["transport"]["messages_received"] for r in m["vehicles"].values())
                + m["physics_transport"]["messages_received"] + m["tlog_frames"])
    return {"per_tick_s": m["wall_time_s"] / ticks, "frames_per_tick": received / ticks, "verdict": m["verdict"],
            "deadline_misses": m["lockstep_deadline_misses"], "complete": m["status"]["complete"]}


def floor_frames_per_tick(vehicles: int) -> int:
    """The floor's frames a tick: a state into each echo, a command from each into the clock."""
    return 2 * vehicles


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--vehicles", default="10,20",
                        help="sizes of the scale runs, vehicles in all, beside Case 1's 5 (default: %(default)s)")
    parser.add_argument("--case1", action=argparse.BooleanOptionalAction, default=True,
                        help="run Case 1 (5 vehicles) too (default: on)")
    parser.add_argument("--duration", type=float, default=5.0, help="sim seconds per run (default: %(default)s)")
    parser.add_argument("--repeats", type=int, default=3, help="rounds (default: %(default)s)")
    parser.add_argument("--signing", choices=("both", "on", "off"), default="both",
                        help="MAVLink 2 signing in product and floor (default: %(default)s)")
    add_common_arguments(parser)
    args = parser.parse_args(argv)
    if args.tiny:
        args.vehicles, args.case1, args.duration, args.repeats, args.signing = "2", False, 0.2, 1, "on"
    signings = {"both": [True, False], "on": [True], "off": [False]}[args.signing]
    ticks = round(args.duration / DT_S)
    bench = BenchResult("distributed", "distributed lockstep (fleet up) against the naive floor, in the same run",
                        {"vehicles": args.vehicles, "case1": args.case1, "duration_s": args.duration,
                         "ticks": ticks, "repeats": args.repeats, "signing": args.signing})
    with tempfile.TemporaryDirectory() as scratch_name:
        scratch = Path(scratch_name)
        sizes: list[tuple[str, int, Path]] = [("Case 1", 5, CASE1)] if args.case1 else []
        for n in [int(v) for v in args.vehicles.split(",") if v]:
            sizes.append((f"{n} vehicles", n, write_scale_scenario(scratch / f"scale{n - 1}.toml", n - 1,
                                                                   args.duration)))
        floors: dict[tuple[str, bool], list[float]] = {(label, s): [] for label, _, _ in sizes for s in signings}
        products: dict[tuple[str, bool], list[dict]] = {k: [] for k in floors}
        loads: dict[tuple[str, bool], list[dict]] = {k: [] for k in floors}
        for i in range(args.repeats):
            for label, n, path in sizes:
                for signing in signings:
                    floors[(label, signing)].append(floor_run(n, ticks, signing, scratch))
                    products[(label, signing)].append(product_run(path, args.duration, signing, scratch))
                    loads[(label, signing)].append(load_now())
                    f, p = floors[(label, signing)][-1], products[(label, signing)][-1]["per_tick_s"]
                    print(f"round {i + 1}, {label}, signing {'on' if signing else 'off'}: floor {1e3 * f:.2f} ms, "
                          f"product {1e3 * p:.2f} ms per tick, ratio {p / f:.2f}", flush=True)
    for label, n, _ in sizes:
        for signing in signings:
            f, p = floors[(label, signing)], products[(label, signing)]
            per_tick = [r["per_tick_s"] for r in p]
            notes = [f"verdicts {', '.join(sorted({r['verdict'] for r in p}))}"]
            misses = sum(r["deadline_misses"] or 0 for r in p)
            if misses:
                notes.append(f"{misses} lockstep deadline misses")
            bench.add_row(f"lockstep per tick, signing {'on' if signing else 'off'}", label,
                          {"vehicles": n, "ticks": ticks}, {
                              "product_ms_per_tick": figure([1e3 * x for x in per_tick], "ms"),
                              "floor_ms_per_tick": figure([1e3 * x for x in f], "ms"),
                              "product_over_floor": figure([x / y for x, y in zip(per_tick, f)], "x"),
                              "product_realtime_factor": figure([DT_S / x for x in per_tick], "x"),
                              "product_frames_per_tick": figure([r["frames_per_tick"] for r in p], "frames"),
                              "floor_frames_per_tick": figure([floor_frames_per_tick(n)] * len(f), "frames"),
                              "product_over_floor_per_frame": figure(
                                  [(r["per_tick_s"] / r["frames_per_tick"]) / (y / floor_frames_per_tick(n))
                                   for r, y in zip(p, f)], "x"),
                          }, notes, loads[(label, signing)])
    for signing in signings:
        points = [(n, statistics.median(r["per_tick_s"] for r in products[(label, signing)]),
                   statistics.median(floors[(label, signing)])) for label, n, _ in sizes]
        if len({n for n, _, _ in points}) >= 2:
            for which, column in (("product", 1), ("floor", 2)):
                fit = fit_growth([pt[0] for pt in points], [1e3 * pt[column] for pt in points],
                                 f"distributed {which} wall per tick, signing {'on' if signing else 'off'} (median)",
                                 "ms")
                fit["x"] = "vehicles"
                bench.add_fit(fit)
    if args.case1:
        for signing in signings:
            ratios = [r["per_tick_s"] / f for r, f in zip(products[("Case 1", signing)], floors[("Case 1", signing)])]
            bench.add_target(f"Case 1 lockstep per tick over the naive floor, signing {'on' if signing else 'off'}",
                             statistics.median(ratios), 1.3, "<=")
    bench.finish(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
