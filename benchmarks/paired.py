"""Two whole commands timed in turn, A B A B ..., and A over B pair by pair.

    .venv/bin/python benchmarks/paired.py [-n RUNS] [--warmup N] --vs 'COMMAND B' -- COMMAND A [ARG ...]

Each run's CPU time is the user and system time of the command and of every
process it waited for (``os.wait4``'s accounting, as ``/usr/bin/time``
reports it), its wall time from its start to its reaping. The figures are
medians with their min and max; the ratios are taken within each pair, A's
run over the B run beside it, so that a shared machine whose speed drifts
over minutes moves both alike. This is how the project's "x over y, n pairs"
figures are measured (docs/performance.md). ``--warmup`` runs of each are
made first and not counted. B is one string split as a shell splits words;
neither command gets a shell (write ``sh -c '...'`` for one that needs it).
Both run with empty input and their output thrown away, each in its own
process group, which is killed after the run so nothing it left behind runs
into the next. Exit status 0 once every run was made (a command's own exit
codes are printed, not judged), 2 for unusable arguments.
"""

from __future__ import annotations

import argparse
import os
import shlex
import signal
import statistics
import subprocess
import sys
import time


def timed_run(argv: list[str]) -> tuple[float, float, int]:
    """One run of ``argv``: (CPU seconds, wall seconds, exit code)."""
    start = time.perf_counter()
    process = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL, start_new_session=True)
    _, status, usage = os.wait4(process.pid, 0)
    wall_s = time.perf_counter() - start
    process.returncode = os.waitstatus_to_exitcode(status)  # reaped here: Popen must not wait for it again
    try:
        os.killpg(process.pid, signal.SIGKILL)  # whatever the command left running in its group
    except ProcessLookupError:
        pass
    return usage.ru_utime + usage.ru_stime, wall_s, process.returncode


def spread(values: list[float]) -> str:
    return f"{min(values):10.4g} {statistics.median(values):10.4g} {max(values):10.4g}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("-n", "--runs", type=int, default=5, help="counted runs of each (default: %(default)s)")
    parser.add_argument("--warmup", type=int, default=1, help="uncounted runs of each first (default: %(default)s)")
    parser.add_argument("--vs", required=True, metavar="COMMAND_B", help="the command A is compared with")
    parser.add_argument("command", nargs=argparse.REMAINDER, help="-- COMMAND A [ARG ...]")
    args = parser.parse_args(argv)
    command_a = args.command[1:] if args.command[:1] == ["--"] else args.command
    command_b = shlex.split(args.vs)
    if not command_a or not command_b or args.runs < 1 or args.warmup < 0:
        parser.error("give -n >= 1, --warmup >= 0, --vs 'COMMAND B' and -- COMMAND A")
    runs: dict[str, list[tuple[float, float, int]]] = {"A": [], "B": []}
    for i in range(args.warmup + args.runs):
        for name, command in (("A", command_a), ("B", command_b)):
            result = timed_run(command)
            if i >= args.warmup:
                runs[name].append(result)
        print(f"pair {i + 1} of {args.warmup + args.runs}{' (warm-up)' if i < args.warmup else ''}",
              file=sys.stderr, flush=True)
    print(f"{'':12} {'min':>10} {'median':>10} {'max':>10}   ({args.runs} pairs)")
    for name in ("A", "B"):
        print(f"{name} cpu s      {spread([r[0] for r in runs[name]])}")
        print(f"{name} wall s     {spread([r[1] for r in runs[name]])}")
    for index, label in ((0, "cpu"), (1, "wall")):
        ratios = [a[index] / b[index] for a, b in zip(runs["A"], runs["B"]) if b[index] > 0]
        print(f"A/B {label:<8} {spread(ratios)}")
    for name in ("A", "B"):
        codes = sorted({r[2] for r in runs[name]})
        if codes != [0]:
            print(f"{name} exit codes: {codes}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
