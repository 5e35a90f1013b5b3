"""Figures of a ``fleet stress`` sweep: formation error and clearance against loss and bandwidth.

One line per value of the other axis; the band around a line spans its seeds
(min to max), the line is their mean. Dashed horizontal lines mark the safety
radii. Object API on an Agg canvas, as :mod:`gcs.report.figures`.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import NullFormatter

DPI = 110
PANELS = (
    ("formation_error_rms_mean_m", "formation error RMS, mean over vehicles (m)"),
    ("formation_error_after_transient_max_m", "formation error after the transient, max (m)"),
    ("min_obstacle_clearance_m", "closest USV-buoy approach (m)"),
    ("min_separation_m", "closest USV pair (m)"),
)


def _series(rows: Sequence[dict[str, Any]], x_key: str, line_key: str, y_key: str):
    """{line value: (xs, mean, lo, hi)} over the rows, x sorted."""
    lines: dict[Any, dict[float, list[float]]] = {}
    for r in rows:
        x, y = r[x_key], r[y_key]
        if x is None or y is None:
            continue
        lines.setdefault(r[line_key], {}).setdefault(float(x), []).append(float(y))
    out = {}
    for line, points in lines.items():
        xs = sorted(points)
        ys = [points[x] for x in xs]
        out[line] = (np.array(xs), np.array([np.mean(v) for v in ys]), np.array([min(v) for v in ys]),
                     np.array([max(v) for v in ys]))
    return out


def _figure(rows, x_key: str, x_label: str, line_key: str, line_label: str, radii: dict[str, float],
            title: str, log_x: bool) -> Figure:
    fig = Figure(figsize=(11, 7.5), dpi=DPI)
    FigureCanvasAgg(fig)
    axes = fig.subplots(2, 2)
    for ax, (y_key, y_label) in zip(axes.flat, PANELS):
        for line, (xs, mean, lo, hi) in sorted(_series(rows, x_key, line_key, y_key).items(),
                                               key=lambda item: (item[0] is None, item[0] or 0)):
            label = f"{line_label} {'none' if line is None else format(line, 'g')}"
            (drawn,) = ax.plot(xs, mean, marker="o", label=label)
            if np.any(hi > lo):
                ax.fill_between(xs, lo, hi, color=drawn.get_color(), alpha=0.2, linewidth=0)
        if y_key in radii:
            ax.axhline(radii[y_key], color="red", linestyle="--", linewidth=1, label="safety radius")
        if log_x:
            ax.set_xscale("log")
            ticks = sorted({float(r[x_key]) for r in rows if r[x_key] is not None})
            ax.set_xticks(ticks, [f"{t / 1000:g}k" for t in ticks])
            ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_xlabel(x_label)
        ax.set_ylabel(y_label)
        ax.grid(True, alpha=0.3)
    axes.flat[0].legend(fontsize="small")
    fig.suptitle(title)
    fig.tight_layout()
    return fig


# (file stem, x key, x label, line key, line label, log x axis)
AXES = (
    ("stress_loss", "loss", "Bernoulli loss probability per frame", "bandwidth_bps", "cap (bit/s)", False),
    ("stress_bandwidth", "bandwidth_bps", "bandwidth cap per link (bit/s)", "loss", "loss", True),
)


def draw_stress_figures(rows: Sequence[dict[str, Any]], out_dir: Path, scenario: Any) -> list[Path]:
    """stress_loss.png when the sweep has several losses, stress_bandwidth.png when several caps."""
    a = scenario.avoidance
    radii = {"min_obstacle_clearance_m": a.obstacle_radius_lower_m, "min_separation_m": a.collision_radius_lower_m}
    seeds = len({r["seed"] for r in rows})
    written = []
    for stem, x_key, x_label, line_key, line_label, log_x in AXES:
        if len({r[x_key] for r in rows if r[x_key] is not None}) < 2:
            continue
        against = "loss" if x_key == "loss" else "bandwidth"
        fig = _figure(rows, x_key, x_label, line_key, line_label, radii,
                      f"{scenario.name}: against {against} ({seeds} seed(s), band = min-max over seeds)", log_x)
        path = out_dir / f"{stem}.png"
        fig.savefig(path)
        written.append(path)
    return written
