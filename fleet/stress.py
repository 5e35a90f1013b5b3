"""``fleet stress``: a grid of link impairments run in parallel, tabulated, plotted, gated.

The grid is every ``--loss`` value times every ``--bandwidth-bps`` value
times ``--seeds`` seeds (``--seed`` .. ``--seed + N - 1``); ``--burst``,
``--latency-ms``, ``--jitter-ms``, ``--profile``, ``--outage`` and
``--link-streams`` apply to every run. Each run is one in-memory (or Zenoh)
run; its record in ``stress.json`` is its settings and every key of its
metrics.json, its ``verdict`` included (fleet/verdict.py). A run whose worker
failed keeps its row: its settings, ``error`` and the verdict ``incomplete``.
The table counts the verdicts per setting, and the command exits with the
worst verdict's code (0 only when every run is ``ok``; 1 unsafe, 3 diverged,
4 incomplete).
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import functools
import itertools
import os
import sys
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from fleet.options import RunOptions
from fleet.cluster import cluster_sweep
from scenario.link_options import LinkSettings, settings_scenario
from fleet.output import prepare_folder, write_json_atomic
from fleet.pool import run_pool
from fleet.verdicts import EXIT_CODES, INCOMPLETE, VERDICTS, worst_of
from scenario.schema import load_scenario

WARM_UP_S = 0.05


@dataclasses.dataclass(frozen=True, slots=True)
class StressRun:
    """One grid point and seed."""

    index: int
    links: LinkSettings
    seed: int


@dataclasses.dataclass(frozen=True, slots=True)
class StressJob:
    """What every run of a sweep shares."""

    scenario_path: Path
    duration_s: float | None
    gains: str
    controller: str
    quantization: bool
    transport: str
    out_dir: Path


def grid(args: argparse.Namespace) -> list[StressRun]:
    """Every (loss, bandwidth) setting times every seed, in that order."""
    losses: Sequence[float | None] = args.loss or (None,)
    bandwidths: Sequence[float | None] = args.bandwidth_bps or (None,)
    runs = []
    for loss, bandwidth in itertools.product(losses, bandwidths):
        settings = LinkSettings(args.profile, loss, args.burst, args.latency_ms, args.jitter_ms, bandwidth,
                                args.link_streams, tuple(args.outage))
        for seed in range(args.seed, args.seed + args.seeds):
            runs.append(StressRun(len(runs), settings, seed))
    return runs


def settings_of(job: StressJob, run: StressRun) -> dict[str, Any]:
    return {"run": run.index, **run.links.label(), "seed": run.seed, "transport_requested": job.transport}


def run_one(job: StressJob, run: StressRun) -> dict[str, Any]:
    """One run's record: its settings, then the keys of its metrics.json; or, when the run could
    not be made at all (a bad setting, a fleet that could not start), its settings, ``error`` and the
    verdict ``incomplete``: the sweep goes on."""
    try:
        return {**settings_of(job, run), **_metrics(job, run)}
    except Exception as exc:  # any failure of one run is that run's result, not the sweep's
        return failed_record(job, run, f"{type(exc).__name__}: {exc}")


def failed_record(job: StressJob, run: StressRun, error: str) -> dict[str, Any]:
    return {**settings_of(job, run), "error": error, "verdict": INCOMPLETE, "verdict_reasons": [f"run failed: {error}"]}


def _metrics(job: StressJob, run: StressRun) -> dict[str, Any]:
    options = RunOptions(gains=job.gains, controller=job.controller, quantization=job.quantization, seed=run.seed,
                         fleet_id=f"stress{os.getpid()}x{run.index}", links=run.links)
    if job.transport == "zenoh":
        from fleet.up import run_distributed

        result = run_distributed(job.scenario_path, options, job.duration_s)
    else:
        from fleet.run import run_in_memory

        scenario = settings_scenario(load_scenario(job.scenario_path), run.links)
        result = run_in_memory(scenario, options, job.duration_s)
    return result.metrics


def run_grid(job: StressJob, runs: list[StressRun], jobs: int, cluster: str | None = None) -> list[dict[str, Any]]:
    """Every run, ``jobs`` at a time on the local fork pool (fleet.pool), or on the Dask cluster whose scheduler
    is at ``cluster`` (fleet/cluster.py), with a progress bar; records in grid order. In memory on the local
    pool, the compiled kernels are loaded once, here, before the workers fork."""
    if cluster is None:
        warm_up = ((lambda: run_one(dataclasses.replace(job, duration_s=WARM_UP_S), runs[0]))
                   if job.transport == "memory" else None)
        return run_pool(functools.partial(run_one, job), runs, jobs, functools.partial(failed_record, job), "stress",
                        warm_up)
    return cluster_sweep(functools.partial(run_one, job), runs, cluster, functools.partial(failed_record, job),
                         "stress")


def radio_figures(record: dict[str, Any]) -> tuple[float | None, float | None]:
    """(delivered ratio, delivered bytes/s) over every modelled link of the run."""
    streams = record.get("link_streams") or {}
    sent = sum(s["sent"] for s in streams.values())
    delivered = sum(s["delivered"] for s in streams.values())
    rates = [s["bytes_per_s"] for s in streams.values() if s.get("bytes_per_s") is not None]
    return (delivered / sent if sent else None), (sum(rates) if rates else None)


CSV_COLUMNS = ("run", "seed", "profile", "loss", "burst", "latency_ms", "jitter_ms", "bandwidth_bps",
               "formation_error_rms_mean_m", "formation_error_after_transient_max_m", "formation_error_final_max_m",
               "min_separation_m", "min_obstacle_clearance_m", "collisions", "delivered_ratio", "bytes_per_s",
               "wall_time_s", "verdict", "verdict_reasons", "error")


def flat_row(record: dict[str, Any]) -> dict[str, Any]:
    delivered, rate = radio_figures(record)
    row = {k: record.get(k) for k in CSV_COLUMNS}
    burst = record.get("burst")
    row["error"] = record.get("error")
    row.update(burst=None if burst is None else "{p_good_to_bad},{p_bad_to_good},{loss_good},{loss_bad}".format(**burst),
               delivered_ratio=delivered, bytes_per_s=rate, verdict_reasons="; ".join(record.get("verdict_reasons", ())))
    return row


def write_csv(path: Path, rows: Iterable[dict[str, Any]]) -> None:
    with path.open("w", newline="", encoding="utf-8") as fh:
        writer = csv.DictWriter(fh, fieldnames=CSV_COLUMNS)
        writer.writeheader()
        for row in rows:
            writer.writerow({k: ("" if v is None else v) for k, v in row.items()})


def setting_key(row: dict[str, Any]) -> tuple:
    return tuple(row[k] for k in ("profile", "loss", "burst", "latency_ms", "jitter_ms", "bandwidth_bps"))


def table(rows: list[dict[str, Any]]) -> str:
    """One line per setting: means over its seeds, the worst separation and clearance, summed collisions,
    and how many of its runs got each verdict."""
    groups: dict[tuple, list[dict[str, Any]]] = {}
    for row in rows:
        groups.setdefault(setting_key(row), []).append(row)
    head = (f"{'loss':>5} {'bw bit/s':>9} {'seeds':>5} {'rms m':>6} {'max m':>6} {'final m':>7} {'sep m':>6} "
            f"{'clear m':>7} {'coll':>4} {'deliv':>6} {'bytes/s':>8}  verdicts")
    lines = [head]
    for (profile, loss, burst, latency, jitter, bandwidth), group in groups.items():
        def mean(key: str) -> float | None:
            values = [g[key] for g in group if g[key] is not None]
            return sum(values) / len(values) if values else None

        def worst(key: str) -> float | None:
            values = [g[key] for g in group if g[key] is not None]
            return min(values) if values else None

        lines.append(f"{_fmt(loss, '5.2f'):>5} {_fmt(bandwidth, '9.0f'):>9} {len(group):>5} "
                     f"{_fmt(mean('formation_error_rms_mean_m'), '6.3f')} "
                     f"{_fmt(mean('formation_error_after_transient_max_m'), '6.2f')} "
                     f"{_fmt(mean('formation_error_final_max_m'), '7.3f')} {_fmt(worst('min_separation_m'), '6.2f')} "
                     f"{_fmt(worst('min_obstacle_clearance_m'), '7.2f')} "
                     f"{sum(g['collisions'] or 0 for g in group):>4} "
                     f"{_fmt(mean('delivered_ratio'), '6.3f')} {_fmt(mean('bytes_per_s'), '8.0f')}  "
                     + verdict_counts(group)
                     + (f"  ({sum(1 for g in group if g['error'])} failed)" if any(g["error"] for g in group) else ""))
    common = rows[0]
    extras = [f"{k} {common[k]}" for k in ("profile", "burst", "latency_ms", "jitter_ms") if common[k] is not None]
    if extras:
        lines.append("every run: " + ", ".join(extras))
    return "\n".join(lines)


def verdict_counts(group: list[dict[str, Any]]) -> str:
    """'ok 3' or 'ok 2, diverged 1': how many runs of a setting got each verdict, best first."""
    counts = {v: sum(1 for g in group if g["verdict"] == v) for v in VERDICTS}
    return ", ".join(f"{v} {n}" for v, n in counts.items() if n)


def _fmt(value: float | None, spec: str) -> str:
    return "-" if value is None else format(value, spec)


def add_stress_command(sub: argparse._SubParsersAction, add_run_options, positive_int) -> None:
    from scenario.link_options import add_link_arguments
    from vehicles.velocity_loop import CONTROLLERS

    p = sub.add_parser("stress", help="run a grid of link impairments and gate on the runs' verdicts",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_run_options(p, links=False)
    p.add_argument("--controller", choices=CONTROLLERS, default="proposed",
                   help="velocity-level controller (default: %(default)s)")
    add_link_arguments(p, lists=True)
    p.add_argument("--seeds", type=positive_int, default=1, help="seeds per setting (default: %(default)s)")
    p.add_argument("--transport", choices=("memory", "zenoh"), default="memory",
                   help="in-memory runs, or one process per node over Zenoh (default: %(default)s)")
    p.add_argument("--jobs", type=positive_int, default=os.cpu_count() or 1,
                   help="runs at a time (default: the number of cores, %(default)s)")
    p.add_argument("--cluster", default=None, metavar="ADDRESS",
                   help="run the grid on the Dask distributed cluster whose scheduler is there, e.g. "
                        "tcp://10.0.0.5:8786, instead of a local pool (--jobs unused; pip install '.[cluster]', "
                        "docs/deployment.md)")
    p.set_defaults(handler=cmd_stress)


def cmd_stress(args: argparse.Namespace) -> int:
    scenario = load_scenario(args.scenario)
    runs = grid(args)
    settings_scenario(scenario, runs[0].links)  # a bad profile or vehicle name fails here, before any run
    out = prepare_folder(args.out)
    scenario_path = Path(args.scenario).resolve() if args.cluster else Path(args.scenario)  # as every worker sees it
    job = StressJob(scenario_path, args.duration, args.gains, args.controller, not args.no_quantization,
                    args.transport, out)
    where = f"on the cluster at {args.cluster}" if args.cluster else f"{min(args.jobs, len(runs))} at a time"
    print(f"stress: {len(runs)} runs of {scenario.name} ({args.transport}, {where})", file=sys.stderr)
    records = run_grid(job, runs, args.jobs, args.cluster)
    rows = [flat_row(r) for r in records]
    for record, row in zip(records, rows):
        record.update(delivered_ratio=row["delivered_ratio"], bytes_per_s=row["bytes_per_s"])
    write_json_atomic(out / "stress.json", {"scenario": scenario.name, "runs": records})
    write_csv(out / "stress.csv", rows)
    print(table(rows))
    if not args.no_figures:
        from gcs.report.stress_figures import draw_stress_figures

        for path in draw_stress_figures(rows, out, scenario):
            print(f"figure:  {path}")
    print(f"results: {out / 'stress.json'}, {out / 'stress.csv'}")
    for r in records:
        if r["verdict"] != "ok":
            print(f"{r['verdict'].upper()} run {r['run']} (loss {r['loss']}, bandwidth {r['bandwidth_bps']}, "
                  f"seed {r['seed']}): " + "; ".join(r["verdict_reasons"]), file=sys.stderr)
    return EXIT_CODES[worst_of([r["verdict"] for r in records])]
