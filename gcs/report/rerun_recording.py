"""Write a run's trajectory as a rerun (.rrd) recording on a ``sim_time`` timeline.

Uses a private ``rr.RecordingStream`` saved straight to file (no viewer is
spawned) and the columnar ``send_columns`` API for the time series.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import rerun as rr

from gcs.report.figures import load_trajectory, stride_indices

__all__ = ["RECORDING_ARRAYS", "TIMELINE", "write_rerun_recording"]

TIMELINE = "sim_time"
RECORDING_ARRAYS = (
    "t_s", "vehicle_ids", "vehicle_kinds", "position_m", "velocity_m_s", "velocity_command_m_s",
    "formation_error_xy_m", "formation_error_m", "leader_position_m", "command", "command_quantized",
    "command_channels", "obstacles_xy_m", "obstacle_radius_lower_m", "obstacle_radius_upper_m",
)
MAX_TRAIL_FRAMES = 250
MAX_TRAIL_POINTS = 500
_PALETTE = np.array([[31, 119, 180], [255, 127, 14], [44, 160, 44], [214, 39, 40], [148, 103, 189],
                     [140, 86, 75], [227, 119, 194], [188, 189, 34], [23, 190, 207], [127, 127, 127]],
                    dtype=np.uint8)


def write_rerun_recording(trajectory: Mapping[str, np.ndarray], path: Path,
                          application_id: str = "uavusv_fleet") -> Path:
    """Save vehicles, trails, obstacles and error / command time series to ``path``; return it."""
    arrays = load_trajectory(trajectory, RECORDING_ARRAYS)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    rec = rr.RecordingStream(application_id)
    rec.save(path)
    try:
        times = rr.TimeColumn(TIMELINE, duration=np.asarray(arrays["t_s"], dtype=np.float64))
        ids = [_entity_part(v) for v in arrays["vehicle_ids"]]
        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True, strict=True)
        _log_obstacles(rec, arrays)
        _log_leader(rec, arrays, times)
        for v, vid in enumerate(ids):
            _log_vehicle(rec, arrays, times, v, vid)
            _log_series(rec, arrays, times, v, vid)
        rec.flush()
    finally:
        rec.disconnect()
    return path


def _entity_part(name: object) -> str:
    return re.sub(r"[^A-Za-z0-9_\-]", "_", str(name)) or "_"


def _color(v: int) -> np.ndarray:
    return _PALETTE[v % len(_PALETTE)]


def _with_altitude(xy: np.ndarray, z: float = 0.0) -> np.ndarray:
    return np.concatenate([xy, np.full((*xy.shape[:-1], 1), z)], axis=-1)


def _send_scalars(rec: rr.RecordingStream, entity: str, times: rr.TimeColumn, values: np.ndarray,
                  names: list[str], **series_style: object) -> None:
    """One Scalars entity with ``values`` (T,) or (T, n); series names/style are logged statically."""
    rec.log(entity, rr.SeriesLines(names=names, **series_style), static=True, strict=True)
    rec.send_columns(entity, indexes=[times],
                     columns=rr.Scalars.columns(scalars=np.asarray(values, dtype=np.float64)), strict=True)


def _log_obstacles(rec: rr.RecordingStream, arrays: dict[str, np.ndarray]) -> None:
    centres = arrays["obstacles_xy_m"]
    if not len(centres):
        return
    rec.log("world/obstacles", rr.Points3D(_with_altitude(centres), radii=0.3, colors=[0, 0, 0],
                                           labels=[f"obstacle {k}" for k in range(len(centres))]),
            static=True, strict=True)
    angle = np.linspace(0.0, 2.0 * np.pi, 73)
    unit = np.stack([np.cos(angle), np.sin(angle)], axis=1)
    for name, key, color in (("r_olo", "obstacle_radius_lower_m", [200, 30, 30]),
                             ("r_ohi", "obstacle_radius_upper_m", [230, 160, 30])):
        radius = float(arrays[key])
        strips = [_with_altitude(c + radius * unit) for c in centres]
        rec.log(f"world/obstacles/{name}", rr.LineStrips3D(strips, colors=color, radii=0.05),
                static=True, strict=True)


def _log_leader(rec: rr.RecordingStream, arrays: dict[str, np.ndarray], times: rr.TimeColumn) -> None:
    leader = _with_altitude(arrays["leader_position_m"])
    rec.log("world/leader", rr.Points3D.from_fields(radii=0.4, colors=[0, 0, 0], labels="leader"),
            static=True, strict=True)
    rec.send_columns("world/leader", indexes=[times], columns=rr.Points3D.columns(positions=leader), strict=True)
    rec.log("world/leader/path", rr.LineStrips3D([leader[stride_indices(len(leader))]], colors=[90, 90, 90],
                                                 radii=0.04), static=True, strict=True)


def _log_vehicle(rec: rr.RecordingStream, arrays: dict[str, np.ndarray], times: rr.TimeColumn,
                 v: int, vid: str) -> None:
    """Position as a moving point, plus its trail up to the current time as a line strip."""
    pos = np.asarray(arrays["position_m"][:, v, :], dtype=np.float64)
    entity = f"world/{vid}"
    rec.log(entity, rr.Points3D.from_fields(radii=0.5, colors=_color(v), labels=str(arrays["vehicle_ids"][v])),
            static=True, strict=True)
    rec.send_columns(entity, indexes=[times], columns=rr.Points3D.columns(positions=pos), strict=True)
    frames = stride_indices(len(pos), MAX_TRAIL_FRAMES)
    step = max(1, -(-len(pos) // MAX_TRAIL_POINTS))
    strips = [np.vstack([pos[: k + 1 : step], pos[k]]) for k in frames]
    rec.log(f"{entity}/trail", rr.LineStrips3D.from_fields(colors=_color(v), radii=0.08), static=True, strict=True)
    trail_times = rr.TimeColumn(TIMELINE, duration=np.asarray(arrays["t_s"][frames], dtype=np.float64))
    rec.send_columns(f"{entity}/trail", indexes=[trail_times],
                     columns=rr.LineStrips3D.columns(strips=strips), strict=True)


def _log_series(rec: rr.RecordingStream, arrays: dict[str, np.ndarray], times: rr.TimeColumn,
                v: int, vid: str) -> None:
    """Formation error, velocity vs guidance and every actuator channel (raw and quantized)."""
    error = np.column_stack([arrays["formation_error_xy_m"][:, v, :], arrays["formation_error_m"][:, v]])
    _send_scalars(rec, f"plots/formation_error/{vid}", times, error, ["e_x [m]", "e_y [m]", "|e| [m]"])
    velocity = np.column_stack([arrays["velocity_m_s"][:, v, :], arrays["velocity_command_m_s"][:, v, :]])
    _send_scalars(rec, f"plots/velocity/{vid}", times, velocity,
                  ["U [m/s]", "V [m/s]", "U_c [m/s]", "V_c [m/s]"])
    for c, channel in enumerate(arrays["command_channels"][v]):
        channel = str(channel)
        raw = arrays["command"][:, v, c]
        if not channel or np.isnan(raw).all():
            continue
        base = f"plots/command/{vid}/{_entity_part(channel)}"
        _send_scalars(rec, f"{base}/command", times, raw, [f"{channel} (before quantization)"])
        _send_scalars(rec, f"{base}/quantized", times, arrays["command_quantized"][:, v, c],
                      [f"{channel} (quantized)"], interpolation_mode="StepAfter")
