"""Benchmark: the in-memory fleet (``fleet run``'s loop): Case 1 against the naive reference, and cost against N.

    .venv/bin/python benchmarks/bench_inmemory.py [--repeats N] [--duration S]
        [--vessels 5,20,50,100,200] [--scale-duration S] [--scale-repeats N] [--no-profile] [--tiny] [--out DIR]

First the check that makes the ratio mean something: the naive reference
(naive_fleet.py: the same controller and plant, plain Python loops) and the
product run Case 1 and a close-quarters variant for 3 s and must agree
(agreement.py gives the bounds). Then Case 1 (1 UAV + 4 USVs, 100 Hz),
product and reference in turn in this process, ``--repeats`` pairs: each
run's realtime factor (sim time over the loop's wall time), its CPU time per
tick (this process's, which other work on a shared machine weighs less) and,
pair by pair, the product's speed-up over the reference. With ``--profile``
one more Case 1 run under cProfile says how the product's own time splits by
package. Then the scale scenarios (scale_scenario.py: one UAV and N USVs,
N from ``--vessels``), the sizes in turn, ``--scale-repeats`` rounds; the
growth of CPU per tick from 20 to 200 vessels is fitted (growth.py). Writes
runs/bench/inmemory.json and prints the tables and the targets.
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from agreement import deviations, write_close_quarters  # noqa: E402
from growth import fit_growth  # noqa: E402
from harness import BenchResult, add_common_arguments, figure, load_now  # noqa: E402
from naive_fleet import run_naive  # noqa: E402
from scale_scenario import write_scale_scenario  # noqa: E402

from fleet.options import RunOptions  # noqa: E402
from fleet.run import run_in_memory  # noqa: E402
from scenario.schema import Scenario, load_scenario  # noqa: E402

CASE1 = ROOT / "scenarios" / "case1.toml"
PACKAGES = ("sim/", "vehicles/", "comms/", "gcs/", "fleet/", "scenario/")
FIT_RANGE = (20, 200)  # the issue's: per-step cost from 20 to 200 vessels


def time_product(s: Scenario, duration_s: float) -> dict:
    """One product run: wall and CPU time of its loop (the ticks after the first), and how it ended."""
    stamps: dict[int, tuple[float, float]] = {}

    def progress(done: int, total: int) -> None:
        if done == 1 or done == total:
            stamps[done] = (time.perf_counter(), time.process_time())

    result = run_in_memory(s, RunOptions(), duration_s, progress)
    ticks = result.metrics["ticks"]
    (w0, c0), (w1, c1) = stamps[1], stamps[ticks]
    timed = ticks - 1
    m = result.metrics
    return {"wall_s": w1 - w0, "cpu_s": c1 - c0, "ticks": timed, "sim_s": timed * s.time.control_period_s,
            "verdict": m["verdict"], "formation_error_final_max_m": m.get("formation_error_final_max_m")}


def time_naive(s: Scenario, duration_s: float) -> dict:
    wall0, cpu0 = time.perf_counter(), time.process_time()
    run = run_naive(s, duration_s)
    wall1, cpu1 = time.perf_counter(), time.process_time()
    ticks = len(run.t_s)
    return {"wall_s": wall1 - wall0, "cpu_s": cpu1 - cpu0, "ticks": ticks, "sim_s": ticks * s.time.control_period_s}


def speed_figures(runs: list[dict]) -> dict:
    return {
        "realtime_factor": figure([r["sim_s"] / r["wall_s"] for r in runs], "x"),
        "cpu_realtime_factor": figure([r["sim_s"] / r["cpu_s"] for r in runs], "x"),
        "cpu_per_tick_ms": figure([1e3 * r["cpu_s"] / r["ticks"] for r in runs], "ms"),
        "wall_per_tick_ms": figure([1e3 * r["wall_s"] / r["ticks"] for r in runs], "ms"),
    }


def profile_shares(s: Scenario, duration_s: float) -> dict:
    """Share (%) of the profiled own time of one product run spent in each package."""
    profile = cProfile.Profile()
    profile.enable()
    run_in_memory(s, RunOptions(), duration_s)
    profile.disable()
    stats = pstats.Stats(profile)
    total = sum(row[2] for row in stats.stats.values())
    shares = dict.fromkeys(PACKAGES, 0.0)
    for (filename, _, _), row in stats.stats.items():
        for prefix in PACKAGES:
            if f"/{prefix}" in filename:
                shares[prefix] += row[2]
    shares["other"] = total - sum(shares.values())
    return {f"share_{k.rstrip('/')}": figure([100.0 * v / total], "%") for k, v in shares.items()}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5, help="Case 1 pairs, product and reference (default: %(default)s)")
    parser.add_argument("--duration", type=float, default=40.0, help="sim seconds of each Case 1 run (default: %(default)s)")
    parser.add_argument("--vessels", default="5,20,50,100,200", help="USVs of the scale runs (default: %(default)s)")
    parser.add_argument("--scale-duration", type=float, default=10.0,
                        help="sim seconds of each scale run (default: %(default)s)")
    parser.add_argument("--scale-repeats", type=int, default=3, help="rounds over the sizes (default: %(default)s)")
    parser.add_argument("--profile", action=argparse.BooleanOptionalAction, default=True,
                        help="one profiled Case 1 run: where the product's time goes (default: on)")
    add_common_arguments(parser)
    args = parser.parse_args(argv)
    if args.tiny:
        args.repeats, args.duration, args.vessels, args.scale_duration, args.scale_repeats = 1, 1.0, "2,4", 0.5, 1
    vessels = [int(v) for v in args.vessels.split(",") if v]
    bench = BenchResult("inmemory", "the in-memory loop: Case 1 against the naive reference, cost against N",
                        {"case1_duration_s": args.duration, "case1_repeats": args.repeats, "vessels": vessels,
                         "scale_duration_s": args.scale_duration, "scale_repeats": args.scale_repeats})
    case1 = load_scenario(CASE1)
    run_in_memory(case1, RunOptions(), 0.5)  # load the compiled kernels before timing

    with tempfile.TemporaryDirectory() as scratch:
        checks = [deviations(case1), deviations(load_scenario(write_close_quarters(Path(scratch))))]
        scale = {n: load_scenario(write_scale_scenario(Path(scratch) / f"scale{n}.toml", n, args.scale_duration))
                 for n in vessels}
    for c in checks:
        bench.add_row("naive reference against the product", c["scenario"], {"sim_s": c["duration_s"]},
                      {"max_position_difference": figure([c["position_m"]], "m"),
                       "max_command_difference": figure([c["command_steps"]], "steps")},
                      [] if c["agrees"] else ["DISAGREES: the speed-up below compares unlike implementations"])
    agrees = all(c["agrees"] for c in checks)

    products, naives, case1_loads = [], [], []
    for i in range(args.repeats):
        products.append(time_product(case1, args.duration))
        naives.append(time_naive(case1, args.duration))
        case1_loads.append(load_now())
        print(f"Case 1 pair {i + 1}: product {products[-1]['sim_s'] / products[-1]['wall_s']:.1f}x, "
              f"reference {naives[-1]['sim_s'] / naives[-1]['wall_s']:.1f}x real time", flush=True)
    group = "Case 1 in memory (1 UAV + 4 USVs)"
    bench.add_row(group, "product", {"sim_s": args.duration}, speed_figures(products), loads=case1_loads)
    bench.add_row(group, "naive reference", {"sim_s": args.duration}, speed_figures(naives), loads=case1_loads)
    bench.add_row("Case 1: the product's speed-up over the naive reference, pair by pair", "speed-up",
                  {"pairs": args.repeats}, {
        "speedup_wall": figure([n["wall_s"] / p["wall_s"] for p, n in zip(products, naives)], "x"),
        "speedup_cpu": figure([n["cpu_s"] / p["cpu_s"] for p, n in zip(products, naives)], "x")}, loads=case1_loads)
    if args.profile:
        bench.add_row("where the product's own time goes (cProfile, Case 1)", "share by package",
                      {"sim_s": min(args.duration, 20.0)}, profile_shares(case1, min(args.duration, 20.0)))

    runs: dict[int, list[dict]] = {n: [] for n in vessels}
    loads: dict[int, list[dict]] = {n: [] for n in vessels}
    for i in range(args.scale_repeats):
        for n in vessels:
            runs[n].append(time_product(scale[n], args.scale_duration))
            loads[n].append(load_now())
            print(f"scale round {i + 1}, {n} vessels: {1e3 * runs[n][-1]['cpu_s'] / runs[n][-1]['ticks']:.2f} ms "
                  f"CPU per tick", flush=True)
    for n in vessels:
        verdicts = sorted({r["verdict"] for r in runs[n]})
        bench.add_row("in memory against N (1 UAV + N USVs)", f"{n} vessels",
                      {"vessels": n, "vehicles": n + 1, "sim_s": args.scale_duration},
                      {**speed_figures(runs[n]),
                       "cpu_per_tick_per_vehicle_us": figure([1e6 * r["cpu_s"] / r["ticks"] / (n + 1)
                                                              for r in runs[n]], "us")},
                      [f"verdict {', '.join(verdicts)}"], loads[n])

    in_range = [n for n in vessels if FIT_RANGE[0] <= n <= FIT_RANGE[1]]
    fit_sizes = in_range if len(in_range) >= 2 else [n for n in vessels if n > 1]
    fit = None
    if len(fit_sizes) >= 2:
        fit = fit_growth(fit_sizes, [statistics.median(1e3 * r["cpu_s"] / r["ticks"] for r in runs[n])
                                     for n in fit_sizes], "in-memory CPU per tick (median)", "ms")
        fit["x"] = "vessels"
        bench.add_fit(fit)

    def median_rtf(n: int) -> float | None:
        return statistics.median(r["sim_s"] / r["wall_s"] for r in runs[n]) if n in runs else None

    bench.add_target("Case 1 in memory, real time factor", statistics.median(p["sim_s"] / p["wall_s"] for p in products),
                     200.0, ">=")
    bench.add_target("Case 1 in memory, speed-up over the naive reference (pairwise, wall)",
                     statistics.median(n["wall_s"] / p["wall_s"] for p, n in zip(products, naives)), 15.0, ">=")
    bench.add_target("100 vessels in memory, real time factor", median_rtf(100), 20.0, ">=")
    bench.add_target("200 vessels in memory, real time factor", median_rtf(200), 1.0, ">=")
    if fit is not None and fit_sizes == in_range:
        bench.add_target(f"growth of CPU per tick, {fit_sizes[0]} to {fit_sizes[-1]} vessels: exponent "
                         f"(N log N: {fit['n_log_n_exponent']:.2f})", fit["exponent"], fit["n_log_n_exponent"], "<=")
    bench.finish(args.out)
    if not agrees:
        print("the naive reference disagrees with the product (see the first table): its ratio means nothing",
              file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
