"""The in-memory loop's CPU time per tick for one scenario, printed alone: to compare two checkouts in turn.

    .venv/bin/python benchmarks/loop_cpu.py SCENARIO.toml [--duration S] [--checkout DIR]
    .venv/bin/python benchmarks/loop_cpu.py --vessels N [--duration S] [--checkout DIR]   # scale_scenario.py's

Times the ticks after the first, as bench_inmemory.py does (this process's CPU, which other work on a
shared machine weighs less than wall time), and prints milliseconds per tick. ``--checkout`` runs the
project of another checkout (its sources and compiled modules) under this script, so that two commits
can be timed in turn, both on the machine of the same minutes (docs/performance.md):

    for pair in 1 2 3; do for c in . OLD_CHECKOUT; do .venv/bin/python benchmarks/loop_cpu.py --vessels 200 --duration 10 --checkout $c; done; done
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

BENCHMARKS = Path(__file__).resolve().parent


def loop_cpu_per_tick_ms(scenario_path: Path, duration_s: float | None) -> float:
    """CPU ms per tick of the run's ticks after the first (the project imported from sys.path)."""
    from fleet.options import RunOptions
    from fleet.run import run_in_memory
    from scenario.schema import load_scenario

    stamps: dict[int, float] = {}

    def progress(done: int, total: int) -> None:
        if done == 1 or done == total:
            stamps[done] = time.process_time()

    result = run_in_memory(load_scenario(scenario_path), RunOptions(), duration_s, progress)
    ticks = result.metrics["ticks"]
    if ticks < 2:
        raise SystemExit("loop_cpu: the run has fewer than 2 ticks; give a longer --duration")
    return 1e3 * (stamps[ticks] - stamps[1]) / (ticks - 1)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("scenario", nargs="?", type=Path, help="scenario file (TOML)")
    p.add_argument("--vessels", type=int, help="scale_scenario.py's fleet of 1 UAV and N USVs instead")
    p.add_argument("--duration", type=float, default=None, help="sim time in s (default: the scenario's)")
    p.add_argument("--checkout", type=Path, default=BENCHMARKS.parent,
                   help="root of the checkout whose project runs (default: this one)")
    args = p.parse_args(argv)
    if (args.scenario is None) == (args.vessels is None):
        p.error("give a scenario file or --vessels N, not both")
    sys.path.insert(0, str(BENCHMARKS))
    sys.path.insert(0, str(args.checkout.resolve()))
    from scale_scenario import write_scale_scenario

    with tempfile.TemporaryDirectory() as tmp:
        path = args.scenario or write_scale_scenario(Path(tmp) / f"scale{args.vessels}.toml", args.vessels)
        print(f"{loop_cpu_per_tick_ms(path.resolve(), args.duration):.4f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
