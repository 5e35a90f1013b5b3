"""What every benchmark shares: the machine it ran on, one JSON schema, one table printer.

A benchmark builds one :class:`BenchResult`: its parameters, then rows (one
measured setting each: a group, a label, the setting's parameters and its
figures, each a :func:`figure` of the repeated samples), then the targets it
judges; :meth:`BenchResult.finish` adds the load at the end, writes
``<out>/<name>.json`` and prints the table. The JSON (``SCHEMA``)::

    {"schema": "uavusv-fleet-bench/1", "benchmark": NAME, "description": ..., "command": [...],
     "started_utc": ..., "finished_utc": ..., "code": {"commit": ..., "dirty": ...},
     "machine": {"cores": ..., "cpu_model": ..., "memory_gib": ..., "python": ..., "packages": {...}},
     "load": {"start": LOAD, "end": LOAD}, "parameters": {...},
     "rows": [{"group": ..., "label": ..., "params": {...}, "figures": {NAME: FIGURE},
               "load": {"load_1min": MEDIAN, "load_1min_min": ..., "load_1min_max": ..., "samples": [LOAD]},
               "notes": [...]}],
     "targets": [{"target": ..., "measured": ..., "threshold": ..., "comparison": ">=" | "<=", "met": ...}],
     "fits": [...]}                  # bench_inmemory and bench_distributed: growth against N
    FIGURE = {"unit": ..., "median": ..., "min": ..., "max": ..., "samples": [...]}
    LOAD = {"load_1min": ..., "load_5min": ..., "load_15min": ..., "runnable": ..., "cores": ...}

The machine is shared: every row carries the load average read after each
of its samples, and the table prints their median, so a figure is read
beside the load it ran under.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import statistics
import subprocess
import sys
from importlib import metadata
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
SCHEMA = "uavusv-fleet-bench/1"
DEFAULT_OUT = ROOT / "runs" / "bench"
PACKAGES = ("numpy", "numba", "eclipse-zenoh", "pymavlink", "msgspec")


def add_common_arguments(parser: argparse.ArgumentParser) -> None:
    """``--out`` and ``--tiny``, which every benchmark takes."""
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT,
                        help="folder for the JSON (default: runs/bench)")
    parser.add_argument("--tiny", action="store_true",
                        help="the smallest sizes and runs (CI: checks the benchmark runs and writes its JSON; "
                             "its figures mean nothing)")


def figure(samples: list[float], unit: str) -> dict[str, Any]:
    """Repeated measurements of one figure: median, min, max and every sample."""
    values = [float(x) for x in samples]
    if not values:
        raise ValueError("a figure needs at least one sample")
    return {"unit": unit, "median": statistics.median(values), "min": min(values), "max": max(values),
            "samples": values}


def load_now() -> dict[str, Any]:
    """The load average and the runnable tasks now (/proc/loadavg), with the cores this process may use."""
    one, five, fifteen = os.getloadavg()
    runnable = None
    try:
        runnable = int(Path("/proc/loadavg").read_text().split()[3].split("/")[0])
    except (OSError, IndexError, ValueError):
        pass
    return {"load_1min": one, "load_5min": five, "load_15min": fifteen, "runnable": runnable,
            "cores": len(os.sched_getaffinity(0))}


def summarise_loads(loads: list[dict[str, Any]]) -> dict[str, Any]:
    """The load a setting was measured under: the median, least and greatest 1-minute load average over its
    samples, and each sample's reading."""
    ones = [x["load_1min"] for x in loads]
    return {"load_1min": statistics.median(ones), "load_1min_min": min(ones), "load_1min_max": max(ones),
            "samples": loads}


def machine() -> dict[str, Any]:
    """The machine and the software the figures came from."""
    cpu_model = None
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu_model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    memory_gib = None
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemTotal:"):
                memory_gib = round(int(line.split()[1]) / 2**20, 1)
    except OSError:
        pass
    packages = {}
    for name in PACKAGES:
        try:
            packages[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            packages[name] = None
    from comms import native  # the project's modules: compiled or interpreted (comms/native.py)

    return {"cores": os.cpu_count(), "cores_usable": len(os.sched_getaffinity(0)), "cpu_model": cpu_model,
            "memory_gib": memory_gib, "platform": platform.platform(), "python": platform.python_version(),
            "packages": packages, "native": native.current().reason}


def code_version() -> dict[str, Any]:
    """The commit the benchmark ran on, and whether the work tree differed from it."""
    def git(*args: str) -> str | None:
        try:
            done = subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True, timeout=30)
        except (OSError, subprocess.TimeoutExpired):
            return None
        return done.stdout.strip() if done.returncode == 0 else None

    status = git("status", "--porcelain", "--untracked-files=no")
    return {"commit": git("rev-parse", "HEAD"), "dirty": None if status is None else bool(status)}


def _utc_now() -> str:
    return datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")


class BenchResult:
    """One benchmark's result, filled as it measures."""

    def __init__(self, name: str, description: str, parameters: dict[str, Any]) -> None:
        self.data: dict[str, Any] = {
            "schema": SCHEMA, "benchmark": name, "description": description, "command": [sys.executable, *sys.argv],
            "started_utc": _utc_now(), "finished_utc": None, "code": code_version(), "machine": machine(),
            "load": {"start": load_now(), "end": None}, "parameters": parameters, "rows": [], "targets": [],
            "fits": [],
        }

    @property
    def name(self) -> str:
        return self.data["benchmark"]

    def add_row(self, group: str, label: str, params: dict[str, Any], figures: dict[str, dict[str, Any]],
                notes: list[str] | None = None, loads: list[dict[str, Any]] | None = None) -> dict[str, Any]:
        """One measured setting; ``loads``: :func:`load_now` read after each of its samples (default: now)."""
        row = {"group": group, "label": label, "params": params, "figures": figures,
               "load": summarise_loads(loads or [load_now()]), "notes": list(notes or ())}
        self.data["rows"].append(row)
        return row

    def add_target(self, target: str, measured: float | None, threshold: float, comparison: str) -> None:
        """A target of the issue, judged on a measured figure (None: not measured in this run)."""
        if comparison not in (">=", "<="):
            raise ValueError(f"comparison {comparison!r}: expected '>=' or '<='")
        met = None if measured is None else (measured >= threshold if comparison == ">=" else measured <= threshold)
        self.data["targets"].append({"target": target, "measured": measured, "threshold": threshold,
                                     "comparison": comparison, "met": met})

    def add_fit(self, fit: dict[str, Any]) -> None:
        self.data["fits"].append(fit)

    def finish(self, out_dir: Path) -> Path:
        """Write ``out_dir/<name>.json`` and print the table; returns the file."""
        self.data["finished_utc"] = _utc_now()
        self.data["load"]["end"] = load_now()
        out_dir.mkdir(parents=True, exist_ok=True)
        path = out_dir / f"{self.name}.json"
        path.write_text(json.dumps(self.data, indent=1) + "\n", encoding="utf-8")
        print(format_result(self.data))
        print(f"\nwritten: {path}")
        return path


# ---------------------------------------------------------------- the table printer

def _number(x: float | None) -> str:
    if x is None:
        return "-"
    if x == 0:
        return "0"
    a = abs(x)
    if float(x).is_integer() and a < 1e6:
        return f"{x:.0f}"
    if a >= 100:
        return f"{x:.0f}"
    if a >= 10:
        return f"{x:.1f}"
    if a >= 1:
        return f"{x:.2f}"
    if a >= 0.01:
        return f"{x:.3f}"
    return f"{x:.2g}"


def format_figure(f: dict[str, Any] | None) -> str:
    """median (min-max): one cell; a single sample prints alone."""
    if f is None:
        return ""
    if f["min"] == f["max"]:
        return _number(f["median"])
    return f"{_number(f['median'])} ({_number(f['min'])}-{_number(f['max'])})"


def _params_text(params: dict[str, Any]) -> str:
    return ", ".join(f"{k} {v}" for k, v in params.items())


def format_rows(rows: list[dict[str, Any]], markdown: bool = False) -> str:
    """One table per group: a row per setting, a column per figure (its unit in the header), and the load."""
    out: list[str] = []
    groups: dict[str, list[dict[str, Any]]] = {}
    for row in rows:
        groups.setdefault(row["group"], []).append(row)
    for group, members in groups.items():
        names: list[str] = []
        units: dict[str, str] = {}
        for row in members:
            for name, f in row["figures"].items():
                if name not in names:
                    names.append(name)
                    units[name] = f["unit"]
        noted = any(row["notes"] for row in members)
        header = ["setting", *[f"{n} [{units[n]}]" if units[n] else n for n in names], "load 1 min (median)",
                  *(["notes"] if noted else [])]
        cells = [[row["label"] + (f" ({_params_text(row['params'])})" if row["params"] else ""),
                  *[format_figure(row["figures"].get(n)) for n in names], _number(row["load"]["load_1min"]),
                  *(["; ".join(row["notes"])] if noted else [])]
                 for row in members]
        out.append(_table(group, header, cells, markdown))
    return "\n\n".join(out)


def format_targets(targets: list[dict[str, Any]], markdown: bool = False) -> str:
    cells = [[t["target"], _number(t["measured"]), f"{t['comparison']} {_number(t['threshold'])}",
              {True: "met", False: "not met", None: "not measured"}[t["met"]]] for t in targets]
    return _table("targets", ["target", "measured", "needs", "verdict"], cells, markdown)


def format_result(data: dict[str, Any], markdown: bool = False) -> str:
    """The whole result: its rows' tables, its targets, the load and machine it ran on."""
    m, load = data["machine"], data["load"]
    end = load["end"] or load["start"]
    lines = [f"{data['benchmark']}: {data['description']}",
             f"machine: {m['cores']} cores ({m['cpu_model']}), {m['memory_gib']} GiB, Python {m['python']}, "
             f"the project {m.get('native', 'interpreted (before compiled modules)')}; "
             f"load average {_number(load['start']['load_1min'])} at the start, {_number(end['load_1min'])} at "
             f"the end; commit {(data['code']['commit'] or '?')[:10]}{' (dirty)' if data['code']['dirty'] else ''}"]
    text = "\n".join(lines) + "\n\n" + format_rows(data["rows"], markdown)
    if data["targets"]:
        text += "\n\n" + format_targets(data["targets"], markdown)
    for fit in data.get("fits", []):
        text += "\n\n" + format_fit(fit)
    return text


def format_fit(fit: dict[str, Any]) -> str:
    models = ", ".join(f"{name} {_number(m['rms_log_residual'])}" for name, m in fit["models"].items())
    return (f"growth of {fit['figure']} over N = {fit['n']}: cost ~ N^{fit['exponent']:.2f} "
            f"(N log N over this range is N^{fit['n_log_n_exponent']:.2f}); best model {fit['best_model']} "
            f"(rms log residual: {models})")


def _table(title: str, header: list[str], cells: list[list[str]], markdown: bool) -> str:
    if markdown:
        lines = [f"**{title}**", "", "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        lines += ["| " + " | ".join(row) + " |" for row in cells]
        return "\n".join(lines)
    widths = [max(len(str(r[i])) for r in [header, *cells]) for i in range(len(header))]
    lines = [title, "  ".join(h.ljust(w) for h, w in zip(header, widths))]
    lines += ["  ".join(str(c).ljust(w) for c, w in zip(row, widths)) for row in cells]
    return "\n".join(lines)
