"""The benchmarks' results in one place: every table, the targets, and the plot of cost against N.

    .venv/bin/python benchmarks/report.py [--results runs/bench] [--markdown] [--plot FILE.png]

Reads every ``*.json`` the benchmarks wrote into ``--results`` (harness.py's
schema) and prints their tables and targets, as text or, with ``--markdown``,
as the tables docs/performance.md carries. ``--plot`` (default
runs/bench/scaling.png) draws the cost per tick against the fleet's size on
log-log axes: the in-memory loop's CPU time per tick against the vessels
(bench_inmemory.py), the distributed lockstep's wall time per tick against the
vehicles, product and naive floor, signing on and off (bench_distributed.py);
each with its fitted power law and, in memory, the N, N log N and N^2 models
through the same points (growth.py).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from harness import DEFAULT_OUT, SCHEMA, format_result  # noqa: E402
from growth import MODELS  # noqa: E402

ORDER = ("inmemory", "distributed", "cpu_split", "realtime", "links", "signing", "receive", "scenario_load")


def read_results(folder: Path) -> dict[str, dict[str, Any]]:
    """Every benchmark result in ``folder``, by benchmark name, in ORDER first."""
    found = {}
    for path in sorted(folder.glob("*.json")):
        data = json.loads(path.read_text(encoding="utf-8"))
        if isinstance(data, dict) and data.get("schema") == SCHEMA:
            found[data["benchmark"]] = data
    return dict(sorted(found.items(), key=lambda kv: ORDER.index(kv[0]) if kv[0] in ORDER else len(ORDER)))


def _points(rows: list[dict], group_prefix: str, figure: str, size_param: str) -> list[tuple[float, dict]]:
    return sorted((row["params"][size_param], row["figures"][figure]) for row in rows
                  if row["group"].startswith(group_prefix) and figure in row["figures"])


def plot(results: dict[str, dict[str, Any]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker
    import numpy as np

    fig, axes = plt.subplots(1, 2, figsize=(12, 4.8))
    memory, distributed = results.get("inmemory"), results.get("distributed")
    memory_sizes: set[float] = set()
    distributed_sizes: set[float] = set()
    ax = axes[0]
    if memory is not None:
        pts = _points(memory["rows"], "in memory against N", "cpu_per_tick_ms", "vessels")
        n = np.array([p[0] for p in pts], dtype=float)
        memory_sizes.update(n)
        med = np.array([p[1]["median"] for p in pts])
        err = np.array([[p[1]["median"] - p[1]["min"] for p in pts], [p[1]["max"] - p[1]["median"] for p in pts]])
        ax.errorbar(n, med, yerr=err, fmt="o", color="k", capsize=3, label="measured (median, min-max)")
        for fit in memory.get("fits", []):
            xs = np.geomspace(min(fit["n"]), max(fit["n"]), 50)
            ax.plot(xs, fit["prefactor"] * xs ** fit["exponent"], "k-",
                    label=f"fit {min(fit['n']):g}-{max(fit['n']):g}: N^{fit['exponent']:.2f}")
            for (name, model), style in zip(fit["models"].items(), (":", "--", "-.")):
                ax.plot(xs, model["prefactor"] * MODELS[name](xs), style, color="tab:blue", alpha=0.7,
                        label=f"{name} (rms log residual {model['rms_log_residual']:.2f})")
        ax.set_title(f"in memory: CPU per tick (load {memory['load']['start']['load_1min']:.1f})")
    ax.set_xlabel("vessels (USVs; one UAV besides)")
    ax.set_ylabel("CPU time per 10 ms tick [ms]")
    ax = axes[1]
    if distributed is not None:
        for signing, colour in (("on", "tab:red"), ("off", "tab:green")):
            group = f"lockstep per tick, signing {signing}"
            for which, marker in (("product", "o"), ("floor", "s")):
                pts = _points(distributed["rows"], group, f"{which}_ms_per_tick", "vehicles")
                if not pts:
                    continue
                n = np.array([p[0] for p in pts], dtype=float)
                distributed_sizes.update(n)
                med = np.array([p[1]["median"] for p in pts])
                err = np.array([[p[1]["median"] - p[1]["min"] for p in pts],
                                [p[1]["max"] - p[1]["median"] for p in pts]])
                fits = [f for f in distributed.get("fits", [])
                        if f["figure"].startswith(f"distributed {which}") and f"signing {signing}" in f["figure"]]
                label = f"{which}, signing {signing}" + (f": N^{fits[0]['exponent']:.2f}" if fits else "")
                ax.errorbar(n, med, yerr=err, fmt=marker, color=colour, capsize=3, label=label,
                            mfc="none" if which == "floor" else colour)
                if fits:
                    xs = np.geomspace(min(fits[0]["n"]), max(fits[0]["n"]), 50)
                    ax.plot(xs, fits[0]["prefactor"] * xs ** fits[0]["exponent"],
                            "-" if which == "product" else "--", color=colour, alpha=0.7)
        ax.axhline(10.0, color="grey", lw=0.8)
        ax.text(ax.get_xlim()[0], 10.0, " real time (10 ms)", va="bottom", color="grey", fontsize=8)
        ax.set_title(f"distributed lockstep: wall per tick (load {distributed['load']['start']['load_1min']:.1f})")
    ax.set_xlabel("vehicles (processes besides the physics and the GCS)")
    ax.set_ylabel("wall time per 10 ms tick [ms]")
    for ax, sizes in zip(axes, (memory_sizes, distributed_sizes)):
        ax.set_xscale("log")
        ax.set_yscale("log")
        if sizes:
            ax.set_xticks(sorted(sizes), [f"{x:g}" for x in sorted(sizes)])
            ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.yaxis.set_major_formatter(matplotlib.ticker.FuncFormatter(lambda y, _: f"{y:g}"))
        ax.grid(True, which="both", alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
    machine = next(iter(results.values()))["machine"] if results else {}
    fig.suptitle(f"cost against N, {machine.get('cores')} cores ({machine.get('cpu_model')}); "
                 "benchmarks/report.py", fontsize=9)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--results", type=Path, default=DEFAULT_OUT, help="folder of the JSON (default: runs/bench)")
    parser.add_argument("--markdown", action="store_true", help="print the tables as Markdown")
    parser.add_argument("--plot", type=Path, default=DEFAULT_OUT / "scaling.png",
                        help="where to draw cost against N (default: runs/bench/scaling.png)")
    args = parser.parse_args(argv)
    results = read_results(args.results)
    if not results:
        parser.error(f"--results {args.results}: no benchmark JSON there (run make bench first)")
    print("\n\n".join(format_result(data, args.markdown) for data in results.values()))
    plot(results, args.plot)
    print(f"\nplot: {args.plot}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
