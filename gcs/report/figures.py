"""Redraw the paper's figures (Figs. 3-9 / 10-16) from run-folder trajectories.

Everything is drawn with the object API on an Agg canvas: no window is ever
opened and the global pyplot state is left untouched.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle

__all__ = [
    "FIGURE_STEMS",
    "MAX_POINTS_PER_LINE",
    "REQUIRED_ARRAYS",
    "draw_comparison_figures",
    "draw_run_figures",
    "figure_names",
    "load_trajectory",
    "series_panels",
    "stride_indices",
    "trajectory_legend",
]

MAX_POINTS_PER_LINE = 2000
DPI = 110
# A fleet of more vehicles than STACKED_VEHICLES_MAX gets, in each time-series figure, one panel per vehicle
# kind (the median and the min-max band over its vehicles) and the SHOWN_WORST vehicles of the largest final
# formation error, not a panel per vehicle (63 vehicles made figures 10,208 pixels high, 20 s to draw).
# The trajectory figure of such a fleet colours each path by its kind, with one legend entry a kind, and
# leaves out the snapshots between start and end (152 vehicles made a legend taller than the plot, and a
# star of snapshot lines through the fleet).
STACKED_VEHICLES_MAX = 12
SHOWN_WORST = 6
_KIND_COLORS = {"uav": "tab:red", "usv": "tab:blue"}
FIGURE_STEMS = (
    "trajectories",
    "velocity_longitudinal",
    "velocity_lateral",
    "input_longitudinal",
    "input_lateral",
    "error_longitudinal",
    "error_lateral",
)
# name -> expected shape; "T", "V", "C" count samples, vehicles and command channels; None is any size.
_SHAPES: dict[str, tuple[Any, ...]] = {
    "t_s": ("T",),
    "vehicle_ids": ("V",),
    "vehicle_kinds": ("V",),
    "position_m": ("T", "V", 3),
    "velocity_m_s": ("T", "V", 2),
    "velocity_command_m_s": ("T", "V", 2),
    "formation_error_xy_m": ("T", "V", 2),
    "formation_error_m": ("T", "V"),
    "leader_position_m": ("T", 2),
    "command": ("T", "V", "C"),
    "command_quantized": ("T", "V", "C"),
    "command_channels": ("V", "C"),
    "obstacles_xy_m": (None, 2),
    "obstacle_radius_lower_m": (),
    "obstacle_radius_upper_m": (),
}
REQUIRED_ARRAYS = tuple(name for name in _SHAPES if name != "formation_error_m")
OBSTACLE_RADII = ("obstacles_radius_lower_m", "obstacles_radius_upper_m")  # per obstacle, when the run has them
_COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple",
           "tab:brown", "tab:pink", "tab:olive", "tab:cyan", "tab:gray")


def load_trajectory(trajectory: Mapping[str, Any],
                    names: Sequence[str] = REQUIRED_ARRAYS) -> dict[str, np.ndarray]:
    """Copy the named arrays out of ``trajectory`` and check them against the run-folder contract.

    Raises KeyError naming the missing arrays, ValueError naming a badly shaped one.
    """
    missing = [name for name in names if name not in trajectory]
    if missing:
        raise KeyError(f"trajectory is missing required array(s): {', '.join(missing)}")
    arrays = {name: np.asarray(trajectory[name]) for name in names}
    arrays.update({name: np.asarray(trajectory[name]) for name in OBSTACLE_RADII if name in trajectory})
    if "obstacles_xy_m" in arrays and arrays["obstacles_xy_m"].size == 0:
        arrays["obstacles_xy_m"] = np.zeros((0, 2))
    sizes = {"T": arrays["t_s"].shape[0] if "t_s" in arrays else None,
             "V": arrays["vehicle_ids"].shape[0] if "vehicle_ids" in arrays else None,
             "C": arrays["command_channels"].shape[-1] if "command_channels" in arrays else None}
    for name, arr in arrays.items():
        if name not in _SHAPES:
            continue
        expected = tuple(sizes.get(d, d) if isinstance(d, str) else d for d in _SHAPES[name])
        if arr.ndim != len(expected) or any(e is not None and e != s for e, s in zip(expected, arr.shape)):
            raise ValueError(f"trajectory array {name!r} has shape {arr.shape}, expected "
                             f"{tuple('*' if e is None else e for e in expected)}")
    if sizes["T"] == 0:
        raise ValueError("trajectory array 't_s' is empty")
    if sizes["C"] is not None and sizes["C"] < 2:
        raise ValueError(f"trajectory array 'command_channels' has {sizes['C']} channel(s), expected at least 2")
    return arrays


def figure_names(first_figure_number: int) -> list[str]:
    """The seven file names written for one run, numbered from ``first_figure_number``."""
    return [f"fig{first_figure_number + k:02d}_{stem}.png" for k, stem in enumerate(FIGURE_STEMS)]


def draw_run_figures(trajectory: Mapping[str, np.ndarray], out_dir: Path,
                     first_figure_number: int = 3, progress: Callable[[int, int], None] | None = None) -> list[Path]:
    """Draw the seven paper figures for one run into ``out_dir``; return the written paths. ``progress``, when
    given, is called with (figures written, seven) after each."""
    return _draw_all({"": load_trajectory(trajectory)}, Path(out_dir), first_figure_number, progress)


def draw_comparison_figures(runs: Mapping[str, Mapping[str, np.ndarray]], out_dir: Path,
                            first_figure_number: int = 10) -> list[Path]:
    """Draw the seven figures overlaying several runs of one scenario (keys are run labels)."""
    if not runs:
        raise ValueError("draw_comparison_figures needs at least one run")
    loaded = {str(label): load_trajectory(traj) for label, traj in runs.items()}
    ids = [list(map(str, arrays["vehicle_ids"])) for arrays in loaded.values()]
    if any(other != ids[0] for other in ids[1:]):
        raise ValueError(f"runs do not share the same vehicles: {dict(zip(loaded, ids))}")
    return _draw_all(loaded, Path(out_dir), first_figure_number)


# ---------------------------------------------------------------- figure set


@dataclass(frozen=True)
class _Line:
    """One quantity drawn in every vehicle subplot of a time-series figure."""

    key: str
    channel: int
    label: str
    color: str
    style: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class _SeriesSpec:
    """A per-vehicle time-series figure."""

    lines: tuple[_Line, ...]
    ylabel: str
    channel: int | None = None  # command channel whose name titles each subplot
    zero_line: bool = False


_CMD_STYLE = {"linestyle": "--", "linewidth": 1.0, "alpha": 0.85}
_RAW_STYLE = {"linewidth": 0.9, "alpha": 0.8}
_QUANT_STYLE = {"linewidth": 1.1, "drawstyle": "steps-post"}


def _velocity_spec(axis: int, name: str) -> _SeriesSpec:
    return _SeriesSpec(lines=(_Line("velocity_m_s", axis, name, "tab:blue"),
                              _Line("velocity_command_m_s", axis, f"{name}_c (guidance)", "tab:orange", _CMD_STYLE)),
                       ylabel=f"{name} [m/s]")


def _input_spec(channel: int) -> _SeriesSpec:
    return _SeriesSpec(lines=(_Line("command", channel, "before quantization", "tab:blue", _RAW_STYLE),
                              _Line("command_quantized", channel, "after quantization", "tab:red", _QUANT_STYLE)),
                       ylabel="", channel=channel)


def _error_spec(axis: int, name: str) -> _SeriesSpec:
    return _SeriesSpec(lines=(_Line("formation_error_xy_m", axis, name, "tab:blue"),),
                       ylabel=f"{name} [m]", zero_line=True)


_SERIES_SPECS = (
    _velocity_spec(0, "U"),
    _velocity_spec(1, "V"),
    _input_spec(0),
    _input_spec(1),
    _error_spec(0, "e_x"),
    _error_spec(1, "e_y"),
)


def _draw_all(runs: dict[str, dict[str, np.ndarray]], out_dir: Path, first: int,
              progress: Callable[[int, int], None] | None = None) -> list[Path]:
    out_dir.mkdir(parents=True, exist_ok=True)
    panels = series_panels(runs)
    paths = []
    for name, spec in zip(figure_names(first), (None, *_SERIES_SPECS)):
        fig = _trajectory_figure(runs) if spec is None else _series_figure(runs, spec, panels)
        fig.savefig(out_dir / name, dpi=DPI)
        paths.append(out_dir / name)
        if progress is not None:
            progress(len(paths), len(FIGURE_STEMS))
    return paths


def _new_figure(size: tuple[float, float], layout: Literal["constrained", "tight"] | None = None) -> Figure:
    fig = Figure(figsize=size, layout=layout)
    FigureCanvasAgg(fig)
    return fig


def stride_indices(n: int, max_points: int = MAX_POINTS_PER_LINE) -> np.ndarray:
    """Indices 0, s, 2s, ... (plus the last sample) keeping at most ~``max_points`` samples."""
    step = max(1, -(-n // max_points))
    idx = np.arange(0, n, step)
    return idx if idx[-1] == n - 1 else np.append(idx, n - 1)


def _is_multi(runs: Mapping[str, Any]) -> bool:
    return len(runs) > 1 or next(iter(runs)) != ""


def _channel_label(name: str) -> str:
    for suffix, unit in (("_n_m", "N m"), ("_n", "N")):
        if name.endswith(suffix):
            return f"{name[: -len(suffix)].replace('_', ' ')} [{unit}]"
    return name.replace("_", " ") or "(unused)"


@dataclass(frozen=True)
class SeriesPanel:
    """One subplot of a time-series figure: a vehicle, or every vehicle of a kind (``title`` names them)."""

    members: tuple[int, ...]
    title: str
    fleet: bool = False


def _is_large(arrays: Mapping[str, np.ndarray]) -> bool:
    """More vehicles than STACKED_VEHICLES_MAX: drawn by kind, not vehicle by vehicle."""
    return len(arrays["vehicle_ids"]) > STACKED_VEHICLES_MAX


def series_panels(runs: Mapping[str, Mapping[str, np.ndarray]]) -> list[SeriesPanel]:
    """The subplots of every time-series figure: one per vehicle, or past STACKED_VEHICLES_MAX vehicles one
    per kind and the SHOWN_WORST vehicles of the largest final formation error (in any of ``runs``; a
    vehicle with none, NaN, counts as the worst), worst first."""
    first = next(iter(runs.values()))
    ids = [str(v) for v in first["vehicle_ids"]]
    if not _is_large(first):
        return [SeriesPanel((v,), ids[v]) for v in range(len(ids))]
    kinds = [str(k) for k in first["vehicle_kinds"]]
    panels = []
    for kind in dict.fromkeys(kinds):
        members = tuple(v for v, k in enumerate(kinds) if k == kind)
        panels.append(SeriesPanel(members, f"all {len(members)} {kind}: median, min-max band", fleet=True))
    final_m = np.max([np.nan_to_num(np.hypot(*arrays["formation_error_xy_m"][-1].T), nan=np.inf)
                      for arrays in runs.values()], axis=0)
    worst = np.argsort(-final_m, kind="stable")[:SHOWN_WORST]
    for rank, v in enumerate(worst.tolist(), start=1):
        panels.append(SeriesPanel((v,), f"{ids[v]}: final formation error {final_m[v]:.2f} m "
                                   f"(the worst {rank} of {len(ids)})"))
    return panels


def _series_figure(runs: dict[str, dict[str, np.ndarray]], spec: _SeriesSpec, panels: list[SeriesPanel]) -> Figure:
    first = next(iter(runs.values()))
    multi = _is_multi(runs)
    n_labels = len(runs) * len(spec.lines)
    ncol = min(len(runs), 3) if multi else n_labels
    legend_h = 0.45 + 0.2 * -(-n_labels // ncol)
    width, height = 8.0, 1.45 * len(panels) + 0.8 + legend_h
    fig = _new_figure((width, height))  # fixed margins in inches: constrained layout doubles the drawing time
    fig.subplots_adjust(left=0.95 / width, right=1 - 0.2 / width, bottom=0.5 / height,
                        top=1 - legend_h / height, hspace=0.55)
    axes = fig.subplots(len(panels), 1, sharex=True, squeeze=False)[:, 0]
    for r, (run_label, arrays) in enumerate(runs.items()):
        idx = stride_indices(len(arrays["t_s"]))
        t = arrays["t_s"][idx]
        for line in spec.lines:
            data = arrays[line.key][idx, :, line.channel]
            color = _COLORS[r % len(_COLORS)] if multi else line.color
            label = f"{run_label}: {line.label}" if multi else line.label
            for panel, ax in zip(panels, axes):
                if panel.fleet:
                    _draw_band(ax, t, data[:, list(panel.members)], color, label, line.style)
                else:
                    ax.plot(t, data[:, panel.members[0]], color=color, label=label, **line.style)
    for panel, ax in zip(panels, axes):
        if spec.channel is None:
            ax.set_title(panel.title, loc="left", fontsize=9)
            ax.set_ylabel(spec.ylabel)
        else:
            channel = str(first["command_channels"][panel.members[0], spec.channel])
            ax.set_title(f"{panel.title}: {channel or '(no channel)'}", loc="left", fontsize=9)
            ax.set_ylabel(_channel_label(channel))
        if spec.zero_line:
            ax.axhline(0.0, color="0.6", linewidth=0.7, zorder=0)
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("t [s]")
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, 1.0), ncol=ncol, fontsize=9,
               frameon=False)
    return fig


def _draw_band(ax: Axes, t: np.ndarray, data: np.ndarray, color: str, label: str, style: dict[str, Any]) -> None:
    """The median of ``data``'s columns as a line and their min-max as a band (NaN columns left out)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # a sample where every vehicle is NaN stays NaN
        median, low, high = np.nanmedian(data, axis=1), np.nanmin(data, axis=1), np.nanmax(data, axis=1)
    ax.fill_between(t, low, high, color=color, alpha=0.2, linewidth=0.0,
                    step="post" if style.get("drawstyle") == "steps-post" else None)
    ax.plot(t, median, color=color, label=label, **style)


# ---------------------------------------------------------------- trajectories


def _trajectory_figure(runs: dict[str, dict[str, np.ndarray]]) -> Figure:
    """One x-y panel per run, stacked along the short side of the scenario's extent."""
    xmin, xmax, ymin, ymax = _xy_extent(runs.values())
    aspect = (ymax - ymin) / (xmax - xmin)
    n = len(runs)
    wide = aspect < 1.0
    short = float(np.clip(8.0 * min(aspect, 1.0 / aspect), 2.6, 8.0))
    panel_w, panel_h = (8.0, short) if wide else (short * 7.0 / 8.0, 7.0)
    rows, cols = (n, 1) if wide else (1, n)
    legend_h, legend_w = (0.9, 0.0) if wide else (0.0, 1.7)
    fig = _new_figure((cols * panel_w + legend_w + 0.8, rows * (panel_h + 0.6) + legend_h), layout="constrained")
    axes = fig.subplots(rows, cols, squeeze=False).ravel()
    for ax, (label, arrays) in zip(axes, runs.items()):
        _trajectory_panel(ax, arrays)
        ax.update_datalim([(xmin, ymin), (xmax, ymax)])
        ax.margins(0.0)
        if label:
            ax.set_title(label)
    handles = trajectory_legend(runs)
    if wide:
        fig.legend(handles=handles, loc="outside lower center", ncol=min(len(handles), 6), fontsize=9)
    else:
        fig.legend(handles=handles, loc="outside right upper", fontsize=9)
    return fig


def _xy_extent(runs: Iterable[dict[str, np.ndarray]], pad: float = 0.06) -> tuple[float, float, float, float]:
    """Padded bounding box of every path, the leader and the obstacles' outer circles."""
    points = []
    for arrays in runs:
        upper = _obstacle_radii(arrays)[1][:, None]
        obstacles = arrays["obstacles_xy_m"]
        points += [arrays["position_m"][:, :, :2].reshape(-1, 2), arrays["leader_position_m"],
                   obstacles - upper, obstacles + upper]
    xy = np.concatenate(points)
    xy = xy[np.isfinite(xy).all(axis=1)]
    if not len(xy):
        return -1.0, 1.0, -1.0, 1.0
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    margin = pad * max(float((hi - lo).max()), 1.0)
    return lo[0] - margin, hi[0] + margin, lo[1] - margin, hi[1] + margin


def _path_colors(arrays: Mapping[str, np.ndarray]) -> list[str]:
    """A colour per vehicle: its own in a small fleet, its kind's in a large one."""
    if _is_large(arrays):
        return [_KIND_COLORS.get(str(k), "tab:gray") for k in arrays["vehicle_kinds"]]
    return [_COLORS[v % len(_COLORS)] for v in range(len(arrays["vehicle_ids"]))]


def _trajectory_panel(ax: Axes, arrays: dict[str, np.ndarray]) -> None:
    """x-y paths, leader, start/end markers, obstacles with R_olo/R_ohi and, in a small fleet, formation
    snapshots; a large fleet's paths are thinner, and its leader is drawn over them."""
    idx = stride_indices(len(arrays["t_s"]))
    pos = arrays["position_m"][:, :, :2]
    leader = arrays["leader_position_m"]
    large = _is_large(arrays)
    line_w, marker, alpha = (0.7, 3.0, 0.7) if large else (1.4, 6.0, 1.0)
    ax.plot(leader[idx, 0], leader[idx, 1], "k--", linewidth=1.2, zorder=8 if large else 2)
    for v, color in enumerate(_path_colors(arrays)):
        ax.plot(pos[idx, v, 0], pos[idx, v, 1], color=color, linewidth=line_w, alpha=alpha, zorder=3)
        ax.plot(*pos[0, v], "o", color=color, markersize=marker, zorder=4)
        ax.plot(*pos[-1, v], "s", color=color, markersize=marker, zorder=4)
    _draw_obstacles(ax, arrays)
    if not large:
        _draw_snapshots(ax, arrays)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)


def _obstacle_radii(arrays: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Each obstacle's R_olo and R_ohi (a run folder from before per-obstacle radii: the scenario's)."""
    count = len(arrays["obstacles_xy_m"])
    lower = arrays.get("obstacles_radius_lower_m", np.full(count, float(arrays["obstacle_radius_lower_m"])))
    upper = arrays.get("obstacles_radius_upper_m", np.full(count, float(arrays["obstacle_radius_upper_m"])))
    return np.asarray(lower, dtype=float).reshape(count), np.asarray(upper, dtype=float).reshape(count)


def _draw_obstacles(ax: Axes, arrays: dict[str, np.ndarray]) -> None:
    for centre, lower, upper in zip(arrays["obstacles_xy_m"], *_obstacle_radii(arrays)):
        ax.plot(*centre, "kx", markersize=7, zorder=5)
        ax.add_patch(Circle(tuple(centre), lower, fill=False, color="k", linewidth=1.0, zorder=5))
        ax.add_patch(Circle(tuple(centre), upper, fill=False, color="k", linestyle="--", linewidth=0.9, zorder=5))


def _snapshot_indices(n: int) -> list[int]:
    return sorted({round(q * (n - 1)) for q in (0.0, 0.25, 0.5, 0.75, 1.0)})


def _draw_snapshots(ax: Axes, arrays: dict[str, np.ndarray]) -> None:
    """Formation shape every quarter of the run: USV polygon; one UAV joined to each USV, several UAVs
    a polygon of their own (dashed)."""
    kinds = np.array([str(k) for k in arrays["vehicle_kinds"]])
    usv = np.flatnonzero(kinds != "uav")
    uav = np.flatnonzero(kinds == "uav")
    for k in _snapshot_indices(len(arrays["t_s"])):
        xy = arrays["position_m"][k, :, :2]
        ring = usv if len(usv) >= 2 else np.arange(len(xy))
        _draw_ring(ax, xy, ring, linestyle="-")
        if len(uav) >= 2 and len(usv) >= 2:
            _draw_ring(ax, xy, uav, linestyle="--")
        for u in uav if len(uav) == 1 and len(usv) else ():
            for s in usv:
                ax.plot(*np.stack([xy[u], xy[s]]).T, color="0.55", linewidth=0.6, linestyle=":", zorder=6)
        ax.scatter(xy[:, 0], xy[:, 1], s=14, c=[_COLORS[v % len(_COLORS)] for v in range(len(xy))],
                   edgecolors="k", linewidths=0.4, zorder=7)
        top = xy[:, 1].max()
        ax.annotate(f"t={arrays['t_s'][k]:.4g} s", (xy[:, 0].mean(), top), textcoords="offset points",
                    xytext=(0, 6), ha="center", fontsize=7, color="0.25", zorder=8)


def _draw_ring(ax: Axes, xy: np.ndarray, members: np.ndarray, linestyle: str) -> None:
    """The members' positions joined in order of their angle round their centre (skipping NaN)."""
    members = members[np.isfinite(xy[members]).all(axis=1)]
    if len(members) < 2:
        return
    centre = xy[members].mean(axis=0)
    order = members[np.argsort(np.arctan2(*(xy[members] - centre).T[::-1]))]
    loop = xy[np.append(order, order[0])]
    ax.plot(loop[:, 0], loop[:, 1], color="0.35", linewidth=0.9, linestyle=linestyle, zorder=6)


def trajectory_legend(runs: Mapping[str, Mapping[str, np.ndarray]]) -> list[Line2D]:
    """An entry per vehicle in a small fleet, per kind (with its count) in a large one; then the markers."""
    arrays = next(iter(runs.values()))
    if _is_large(arrays):
        kinds = [str(k) for k in arrays["vehicle_kinds"]]
        handles = [Line2D([], [], color=_KIND_COLORS.get(kind, "tab:gray"), linewidth=1.4,
                          label=f"{kinds.count(kind)} {kind.upper()}{'' if kinds.count(kind) == 1 else 's'}")
                   for kind in sorted(set(kinds))]
    else:
        handles = [Line2D([], [], color=color, linewidth=1.4, label=str(vid))
                   for vid, color in zip(arrays["vehicle_ids"], _path_colors(arrays))]
    handles += [
        Line2D([], [], color="k", linestyle="--", label="leader"),
        Line2D([], [], color="0.4", marker="o", linestyle="", label="start"),
        Line2D([], [], color="0.4", marker="s", linestyle="", label="end"),
    ]
    if not _is_large(arrays):
        handles.append(Line2D([], [], color="0.35", linewidth=0.9, label="formation snapshot"))
    if len(arrays["obstacles_xy_m"]):
        handles += [
            Line2D([], [], color="k", marker="x", linestyle="", label="obstacle"),
            Line2D([], [], color="k", linewidth=1.0, label=r"$R_{olo}$"),
            Line2D([], [], color="k", linewidth=0.9, linestyle="--", label=r"$R_{ohi}$"),
        ]
    return handles
