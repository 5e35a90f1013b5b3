"""Benchmark: what the link model costs the in-memory run (target: within 1.2x of no link model).

    .venv/bin/python benchmarks/bench_links.py [--repeats N] [--duration S] [--tiny] [--out DIR]

Case 1, interleaved in one process so every setting sees the same machine load:
no link model; 20 % Bernoulli loss on the radio links (neighbour, leader,
command); 20 % on every stream class; the radio_9k6 profile (loss, latency,
jitter, cap, in-order) on the radio links. For each run: this process's CPU
time (other work on a shared machine weighs less on it than on wall time) and
the loop's wall time; per setting their ratios to the run without links of the
same repeat. Writes runs/bench/links.json.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from harness import BenchResult, add_common_arguments, figure, load_now  # noqa: E402

from comms.link_plan import STREAM_CLASSES  # noqa: E402
from fleet.options import RunOptions  # noqa: E402
from fleet.run import run_in_memory  # noqa: E402
from scenario.link_options import LinkSettings, settings_scenario  # noqa: E402
from scenario.schema import load_scenario  # noqa: E402

SCENARIO = Path(__file__).resolve().parents[1] / "scenarios" / "case1.toml"
BASE = "no link model"
SETTINGS = {
    BASE: LinkSettings(),
    "20% loss, radio links": LinkSettings(loss=0.2),
    "20% loss, every class": LinkSettings(loss=0.2, streams=STREAM_CLASSES),
    "radio_9k6, radio links": LinkSettings(profile="radio_9k6"),
}
TARGET_RATIO = 1.2


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--duration", type=float, default=30.0, help="sim seconds per run (default: %(default)s)")
    add_common_arguments(parser)
    args = parser.parse_args(argv)
    if args.tiny:
        args.repeats, args.duration = 1, 0.5
    bench = BenchResult("links", "what the link model costs Case 1 in memory, settings interleaved",
                        {"duration_s": args.duration, "repeats": args.repeats})
    base = load_scenario(SCENARIO)
    scenarios = {name: settings_scenario(base, s) for name, s in SETTINGS.items()}
    for name, s in SETTINGS.items():
        run_in_memory(scenarios[name], RunOptions(links=s), 0.5)  # load the compiled kernels before timing
    walls: dict[str, list[float]] = {name: [] for name in SETTINGS}
    cpus: dict[str, list[float]] = {name: [] for name in SETTINGS}
    loads: dict[str, list[dict]] = {name: [] for name in SETTINGS}
    for i in range(args.repeats):
        for name, s in SETTINGS.items():
            cpu_start = time.process_time()
            wall = run_in_memory(scenarios[name], RunOptions(links=s), args.duration).metrics["wall_time_s"]
            cpus[name].append(time.process_time() - cpu_start)
            walls[name].append(wall)
            loads[name].append(load_now())
            print(f"repeat {i + 1} {name:>24}: {cpus[name][-1]:.3f} s CPU, {wall:.3f} s wall", flush=True)
    for name in SETTINGS:
        figures = {"cpu": figure(cpus[name], "s"), "wall": figure(walls[name], "s"),
                   "realtime_factor": figure([args.duration / w for w in walls[name]], "x")}
        if name != BASE:
            figures["cpu_over_no_links"] = figure([c / b for c, b in zip(cpus[name], cpus[BASE])], "x")
            figures["wall_over_no_links"] = figure([w / b for w, b in zip(walls[name], walls[BASE])], "x")
        bench.add_row("Case 1 in memory with link models", name, {"sim_s": args.duration}, figures,
                      loads=loads[name])
    for row in bench.data["rows"]:
        if "cpu_over_no_links" in row["figures"]:
            bench.add_target(f"link model cost, {row['label']} (CPU, pairwise)",
                             row["figures"]["cpu_over_no_links"]["median"], TARGET_RATIO, "<=")
    bench.finish(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
