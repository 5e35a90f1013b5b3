"""Benchmark: the real-time fleet (``fleet up --realtime --speed 1``) against N, alone and beside a second fleet,
and the memory of each process.

    .venv/bin/python benchmarks/bench_realtime.py [--vehicles 10,20] [--duration S] [--repeats N]
        [--beside | --no-beside] [--tiny] [--out DIR]

Each run is the ``fleet up`` command itself, in real time at speed 1, of Case 1
(5 vehicles) and of the scale scenarios with ``--vehicles`` vehicles in all
(scale_scenario.py), and with ``--beside`` Case 1 once more while a second
Case 1 fleet runs on the same machine. From each run's metrics.json: per
vehicle ``control_steps``, ``missed_state_updates`` (states a vehicle never
computed on because a newer one had come) and ``jitter_p99_ms`` (the control
period's deviation from 10 ms, 99th percentile); from the physics'
``realtime_clock``, the ticks it waited for a late command (up to
``time.realtime_command_wait_ms``) and the slip of its clock behind real time.
Missed updates are counted as a share of all the states the vehicles were sent
(computed on or missed). While a fleet runs, every process of it is read from
/proc each ``SAMPLE_EVERY_S``: its peak resident set (VmHWM) and its peak
proportional set (Pss of smaps_rollup: shared pages split among the processes
sharing them). Writes runs/bench/realtime.json.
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
import threading
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fleet_processes import descendants  # noqa: E402
from harness import BenchResult, add_common_arguments, figure, load_now  # noqa: E402
from scale_scenario import write_scale_scenario  # noqa: E402

from comms.ports import free_port  # noqa: E402
from scenario.schema import load_scenario  # noqa: E402

CASE1 = ROOT / "scenarios" / "case1.toml"
FLEET = [sys.executable, "-m", "fleet.cli", "up"]
SAMPLE_EVERY_S = 0.5
RUN_TIMEOUT_S = 900.0
STOP_TIMEOUT_S = 60.0
BACKGROUND_DURATION_S = 3600.0  # the second fleet runs until it is stopped


# ---------------------------------------------------------------- the processes of a fleet, from /proc

def _kb(text: str, field: str) -> int | None:
    for line in text.splitlines():
        if line.startswith(field):
            return int(line.split()[1])
    return None


def role(argv: list[str], kinds: dict[str, str]) -> str | None:
    """What a fleet process is, from its command line: physics, uav, usv, gcs or launcher."""
    if "-m" in argv:
        module = argv[argv.index("-m") + 1] if argv.index("-m") + 1 < len(argv) else ""
        if module == "sim":
            return "physics"
        if module == "gcs":
            return "gcs"
        if module == "fleet.cli":
            return "launcher"
        if module == "vehicles" and "--vehicle" in argv:
            return kinds.get(argv[argv.index("--vehicle") + 1])
    return None


class MemorySampler:
    """Samples every process of a fleet (the launcher and what it started) until stopped."""

    def __init__(self, launcher_pid: int, kinds: dict[str, str]) -> None:
        self.launcher_pid = launcher_pid
        self.kinds = kinds
        self.peaks: dict[int, dict] = {}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def __enter__(self) -> MemorySampler:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join(timeout=30)

    def _run(self) -> None:
        while not self._stop.is_set():
            self.sample()
            self._stop.wait(SAMPLE_EVERY_S)

    def sample(self) -> None:
        for pid in descendants(self.launcher_pid):
            try:
                argv = Path(f"/proc/{pid}/cmdline").read_bytes().decode(errors="replace").split("\0")
                status = Path(f"/proc/{pid}/status").read_text()
                rollup = Path(f"/proc/{pid}/smaps_rollup").read_text()
            except OSError:
                continue  # ended between the listing and the read
            which = role(argv, self.kinds)
            hwm, pss = _kb(status, "VmHWM:"), _kb(rollup, "Pss:")
            if which is None or hwm is None or pss is None:
                continue
            peak = self.peaks.setdefault(pid, {"role": which, "rss_kb": 0, "pss_kb": 0})
            peak["rss_kb"] = max(peak["rss_kb"], hwm)
            peak["pss_kb"] = max(peak["pss_kb"], pss)


# ---------------------------------------------------------------- runs

def start_fleet(scenario: Path, out: Path, duration_s: float) -> subprocess.Popen:
    out.mkdir(parents=True, exist_ok=True)
    log = open(out.parent / f"{out.name}.log", "wb")  # noqa: SIM115 - closed with the process below
    process = subprocess.Popen([*FLEET, str(scenario), "--out", str(out), "--realtime", "--speed", "1",
                                "--duration", repr(duration_s), "--no-figures",
                                "--listen", f"tcp/127.0.0.1:{free_port()}"],
                               cwd=ROOT, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    process.log = log  # type: ignore[attr-defined]
    return process


def stop_fleet(process: subprocess.Popen) -> None:
    """Ctrl-C the launcher (it stops its children and writes its folder); kill its group if it does not end."""
    if process.poll() is None:
        process.send_signal(signal.SIGINT)
        try:
            process.wait(timeout=STOP_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait(timeout=STOP_TIMEOUT_S)
    process.log.close()  # type: ignore[attr-defined]


def realtime_run(scenario: Path, duration_s: float, scratch: Path, beside: Path | None) -> dict:
    """One measured real-time run (and, with ``beside``, a second fleet of that scenario running meanwhile)."""
    kinds = {v.name: v.kind for v in load_scenario(scenario).vehicles}
    background = start_fleet(beside, Path(tempfile.mkdtemp(dir=scratch)) / "beside", BACKGROUND_DURATION_S) \
        if beside is not None else None
    out = Path(tempfile.mkdtemp(dir=scratch)) / "run"
    try:
        measured = start_fleet(scenario, out, duration_s)
        try:
            with MemorySampler(measured.pid, kinds) as memory:
                measured.wait(timeout=RUN_TIMEOUT_S)
        finally:
            stop_fleet(measured)
    finally:
        if background is not None:
            stop_fleet(background)
    metrics_path = out / "metrics.json"
    if not metrics_path.exists():
        log = (out.parent / "run.log").read_text(errors="replace")[-800:]
        raise RuntimeError(f"fleet up wrote no metrics.json (exit {measured.returncode}): {log}")
    m = json.loads(metrics_path.read_text())
    vehicles = m.get("vehicles") or {}
    steps = sum(v.get("control_steps", 0) for v in vehicles.values())
    missed = sum(v.get("missed_state_updates", 0) for v in vehicles.values())
    jitter = [v["jitter_p99_ms"] for v in vehicles.values() if "jitter_p99_ms" in v]
    clock = m.get("realtime_clock") or {}
    return {"missed_percent": 100.0 * missed / (steps + missed) if steps + missed else None,
            "jitter_p99_worst_ms": max(jitter) if jitter else None,
            "jitter_p99_median_ms": statistics.median(jitter) if jitter else None,
            "ticks_waited": clock.get("ticks_waited_for_commands"), "slip_s": clock.get("slip_s"),
            "realtime_factor": m.get("realtime_factor"), "verdict": m.get("verdict"),
            "vehicles_reported": len(vehicles), "memory": list(memory.peaks.values())}


def _figure(runs: list[dict], key: str, unit: str) -> dict | None:
    values = [r[key] for r in runs if r[key] is not None]
    return figure(values, unit) if values else None


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--vehicles", default="10,20",
                        help="sizes of the scale runs, vehicles in all, beside Case 1's 5 (default: %(default)s)")
    parser.add_argument("--duration", type=float, default=10.0, help="sim seconds per run (default: %(default)s)")
    parser.add_argument("--repeats", type=int, default=2, help="rounds (default: %(default)s)")
    parser.add_argument("--beside", action=argparse.BooleanOptionalAction, default=True,
                        help="Case 1 once more beside a second Case 1 fleet (default: on)")
    add_common_arguments(parser)
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as scratch_name:
        scratch = Path(scratch_name)
        if args.tiny:
            args.duration, args.repeats = 0.5, 1
            tiny = write_scale_scenario(scratch / "scale1.toml", 1, args.duration)
            sizes = [("2 vehicles beside a second fleet", 2, tiny, tiny)]  # a fleet alone is the same path
        else:
            sizes = [("Case 1", 5, CASE1, None)]
            if args.beside:
                sizes.append(("Case 1 beside a second Case 1 fleet", 5, CASE1, CASE1))
            for n in [int(v) for v in args.vehicles.split(",") if v]:
                sizes.append((f"{n} vehicles", n, write_scale_scenario(scratch / f"scale{n - 1}.toml", n - 1,
                                                                       args.duration), None))
        bench = BenchResult("realtime", "fleet up --realtime --speed 1: missed state updates, jitter, the clock's "
                                        "waits and slip, and the memory of each process",
                            {"vehicles": args.vehicles, "duration_s": args.duration, "repeats": args.repeats,
                             "beside": args.beside, "speed": 1.0})
        runs: dict[str, list[dict]] = {label: [] for label, _, _, _ in sizes}
        loads: dict[str, list[dict]] = {label: [] for label, _, _, _ in sizes}
        for i in range(args.repeats):
            for label, _, path, beside in sizes:
                runs[label].append(realtime_run(path, args.duration, scratch, beside))
                loads[label].append(load_now())
                r = runs[label][-1]
                print(f"round {i + 1}, {label}: {r['missed_percent']}% missed, jitter p99 worst "
                      f"{r['jitter_p99_worst_ms']} ms, waited {r['ticks_waited']} ticks, slip {r['slip_s']} s",
                      flush=True)
    for label, n, _, _ in sizes:
        r = runs[label]
        figures = {name: f for name, f in (
            ("missed_state_updates", _figure(r, "missed_percent", "%")),
            ("jitter_p99_worst_vehicle", _figure(r, "jitter_p99_worst_ms", "ms")),
            ("jitter_p99_median_vehicle", _figure(r, "jitter_p99_median_ms", "ms")),
            ("ticks_waited_for_commands", _figure(r, "ticks_waited", "ticks")),
            ("clock_slip", _figure(r, "slip_s", "s")),
            ("realtime_factor", _figure(r, "realtime_factor", "x"))) if f is not None}
        reported = min(x["vehicles_reported"] for x in r)
        notes = [f"verdicts {', '.join(sorted({str(x['verdict']) for x in r}))}"]
        if reported < n:
            notes.append(f"only {reported} of {n} vehicles reported their timing")
        bench.add_row("real time, speed 1", label, {"vehicles": n, "sim_s": args.duration}, figures, notes,
                      loads[label])
        memory = [p for x in r for p in x["memory"]]
        by_role = {}
        for which in ("usv", "uav", "physics", "gcs", "launcher"):
            mine = [p for p in memory if p["role"] == which]
            if mine:
                by_role[f"{which}_rss"] = figure([p["rss_kb"] / 1024 for p in mine], "MiB")
                by_role[f"{which}_pss"] = figure([p["pss_kb"] / 1024 for p in mine], "MiB")
        if by_role:
            bench.add_row("memory per process (peak while the fleet runs; min-max over processes and rounds)", label,
                          {"vehicles": n}, by_role, loads=loads[label])
    for label, target, key, threshold in (
            ("20 vehicles", "20 vehicles at speed 1: missed state updates", "missed_percent", 1.0),
            ("20 vehicles", "20 vehicles at speed 1: jitter p99 of the worst vehicle", "jitter_p99_worst_ms", 2.0),
            ("Case 1 beside a second Case 1 fleet", "Case 1 beside a second fleet: missed state updates",
             "missed_percent", 1.0)):
        if label in runs:
            values = [x[key] for x in runs[label] if x[key] is not None]
            bench.add_target(target, statistics.median(values) if values else None, threshold, "<=")
    bench.finish(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
