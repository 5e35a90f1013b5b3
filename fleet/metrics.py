"""Headline figures of a run, computed from its trajectory arrays.

Safety is measured where the bodies are: a USV's hull centre (``hull_position_m``),
the UAV's centre (its position, altitude included), a buoy's centre. The
controllers keep their radii at the hand points (the paper's controlled point,
1 m ahead of a hull), so the hand-point figures are given beside, named so.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

PAIR_CHUNK_ELEMENTS = 4_000_000  # samples x vessel pairs computed at once (32 MB a float64 array)


@dataclass(frozen=True, slots=True)
class SafetyRadii:
    """The safety radii a run is held to (R_lo, R_olo) and the body radii that make contact."""

    collision_lower_m: float
    obstacle_lower_m: float
    usv_hull_radius_m: float
    uav_body_radius_m: float
    obstacle_body_radius_m: float


def violations(distance_m: np.ndarray, limit_m: float, time_axis: int = 0) -> int:
    """How many times a distance series enters the region below ``limit_m``; for an array of several
    series (time along ``time_axis``), the sum over them."""
    below = np.moveaxis(distance_m < limit_m, time_axis, 0)
    if below.size == 0:  # nothing recorded: a run that never started is judged incomplete, not here
        return 0
    return int(np.count_nonzero(below[0])) + int(np.count_nonzero(below[1:] & ~below[:-1]))


def safety_figures(traj: dict[str, np.ndarray], radii: SafetyRadii) -> dict[str, Any]:
    """Closest USV pair and closest USV-buoy approach at the hull centres (and at the hand points), the
    UAVs' closest approach to a hull and to each other (their centres, altitude included), how often a
    safety radius was entered (``radius_violations``) and how often bodies touched (``collisions``: hull
    circles overlapping, a hull touching a buoy's body, a UAV's body sphere touching a hull's or another
    UAV's)."""
    kinds = traj["vehicle_kinds"]
    usv = [i for i, k in enumerate(kinds) if k == "usv"]
    uav = [i for i, k in enumerate(kinds) if k == "uav"]
    hull = traj["hull_position_m"]
    hand = traj["position_m"][:, :, :2]
    figures = {"radius_violations": 0, "collisions": 0}
    sep = {"hull": np.inf, "hand": np.inf}
    for d, d_hand in zip(_pair_distances(hull, usv), _pair_distances(hand, usv)):  # (pairs, samples) each
        sep["hull"] = min(sep["hull"], _min(d))
        sep["hand"] = min(sep["hand"], _min(d_hand))
        figures["radius_violations"] += violations(d, radii.collision_lower_m, time_axis=1)
        figures["collisions"] += violations(d, 2.0 * radii.usv_hull_radius_m, time_axis=1)
    clear = {"hull": np.inf, "hand": np.inf}
    margin = np.inf
    count = len(traj["obstacles_xy_m"])
    since = traj.get("obstacles_since_s", np.zeros(count))
    until = traj.get("obstacles_until_s", np.full(count, np.inf))
    lower = traj.get("obstacles_radius_lower_m", np.full(count, radii.obstacle_lower_m))
    body = traj.get("obstacles_body_radius_m", np.full(count, radii.obstacle_body_radius_m))
    for centre, since_s, until_s, lower_m, body_m in zip(traj["obstacles_xy_m"], since, until, lower, body):
        present = (traj["t_s"] >= since_s) & (traj["t_s"] < until_s)
        if not present.any() or not usv:
            continue
        d = _distances(hull[present][:, usv], centre)
        clear["hull"] = min(clear["hull"], _min(d))
        clear["hand"] = min(clear["hand"], _min(_distances(hand[present][:, usv], centre)))
        margin = min(margin, _min(d) - float(lower_m))
        figures["radius_violations"] += violations(d, float(lower_m))
        figures["collisions"] += violations(d, radii.usv_hull_radius_m + float(body_m))
    uav_sep = np.inf
    for a, b in itertools.combinations(uav, 2):  # UAVs keep apart by their altitudes and offsets (no field)
        d = _distances(traj["position_m"][:, a, :], traj["position_m"][:, b, :])
        uav_sep = min(uav_sep, _min(d))
        figures["collisions"] += violations(d, 2.0 * radii.uav_body_radius_m)
    uav_clear = np.inf
    surface = np.concatenate([hull[:, usv], np.zeros((len(hull), len(usv), 1))], axis=2)
    for a in uav:
        if not usv:
            break
        d = _distances(traj["position_m"][:, a, None, :], surface)
        uav_clear = min(uav_clear, _min(d))
        figures["collisions"] += violations(d, radii.uav_body_radius_m + radii.usv_hull_radius_m)
    return {
        "min_separation_m": _finite_or_none(sep["hull"]),
        "min_obstacle_clearance_m": _finite_or_none(clear["hull"]),
        "min_obstacle_margin_m": _finite_or_none(margin),  # the closest hull to a buoy less that buoy's R_olo
        "min_separation_hand_point_m": _finite_or_none(sep["hand"]),
        "min_obstacle_clearance_hand_point_m": _finite_or_none(clear["hand"]),
        "min_uav_hull_distance_m": _finite_or_none(uav_clear),
        "min_uav_separation_m": _finite_or_none(uav_sep),
        **figures,
    }


def formation_figures(traj: dict[str, np.ndarray], transient_s: float) -> dict[str, Any]:
    err = traj["formation_error_m"]
    t = traj["t_s"]
    settled = t >= transient_s
    per_vehicle = {}
    for i, name in enumerate(traj["vehicle_ids"]):
        e = err[:, i]
        per_vehicle[str(name)] = {
            "rms": _nan_rms(e),
            "max": _nan_max(e),
            "final": _finite_or_none(float(e[-1])) if len(e) else None,
            "max_after_transient": _nan_max(e[settled]) if settled.any() else None,
            "rms_after_transient": _nan_rms(e[settled]) if settled.any() else None,
        }
    finals = [v["final"] for v in per_vehicle.values() if v["final"] is not None]
    after = [v["max_after_transient"] for v in per_vehicle.values() if v["max_after_transient"] is not None]
    rms = [v["rms"] for v in per_vehicle.values() if v["rms"] is not None]
    return {
        "formation_error_m": per_vehicle,
        "formation_error_final_max_m": max(finals) if finals else None,
        "formation_error_after_transient_max_m": max(after) if after else None,
        "formation_error_rms_mean_m": float(np.mean(rms)) if rms else None,
        "transient_s": transient_s,
    }


def altitude_figures(traj: dict[str, np.ndarray]) -> dict[str, Any]:
    """Each UAV's altitude error at the end against its own target (``altitude_target_m`` per vehicle; a
    run folder from before several UAVs has one target for the UAV), and the worst of them."""
    kinds = traj["vehicle_kinds"]
    targets = np.broadcast_to(np.asarray(traj["altitude_target_m"], dtype=float), (len(kinds),))
    per_uav: dict[str, float | None] = {}
    for i, (name, kind) in enumerate(zip(traj["vehicle_ids"], kinds)):
        if kind == "uav":
            final = abs(traj["position_m"][-1, i, 2] - targets[i]) if len(traj["t_s"]) else np.nan
            per_uav[str(name)] = _finite_or_none(float(final))
    finite = [e for e in per_uav.values() if e is not None]
    return {"altitude_error_final_m": max(finite) if finite else None, "altitude_error_final_per_uav_m": per_uav}


def _distances(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """|a - b| over the last axis, as np.linalg.norm(a - b, axis=-1) computes it (the same floats), for
    arrays of points that broadcast: every pair of a fleet at once instead of pair by pair."""
    diff = a - b
    return np.sqrt(np.add.reduce(diff * diff, axis=-1))


def _pair_distances(points_m: np.ndarray, members: list[int]) -> Iterator[np.ndarray]:
    """The distances of every pair of ``members`` in ``points_m`` (samples, vehicles, 2) at every sample,
    as (pairs, samples) arrays of at most PAIR_CHUNK_ELEMENTS, pairs in itertools.combinations order:
    the floats of _distances pair by pair, but over whole rows of one vehicle at a time."""
    pairs = np.array(list(itertools.combinations(members, 2)), dtype=np.intp).reshape(-1, 2)
    x = np.ascontiguousarray(points_m[:, :, 0].T)  # (vehicles, samples)
    y = np.ascontiguousarray(points_m[:, :, 1].T)
    step = max(1, PAIR_CHUNK_ELEMENTS // max(1, len(points_m)))
    for start in range(0, max(1, len(pairs)), step):
        i, j = pairs[start:start + step, 0], pairs[start:start + step, 1]
        dx, dy = x[i] - x[j], y[i] - y[j]
        yield np.sqrt(dx * dx + dy * dy)


def _min(d: np.ndarray) -> float:
    """The smallest finite distance (a vehicle with no state yet is NaN there), or inf."""
    smallest = float(np.fmin.reduce(d, axis=None)) if d.size else np.inf  # fmin passes over NaN
    return smallest if np.isfinite(smallest) else np.inf


def _nan_max(e: np.ndarray) -> float | None:
    finite = e[np.isfinite(e)]
    return float(finite.max()) if finite.size else None


def _nan_rms(e: np.ndarray) -> float | None:
    finite = e[np.isfinite(e)]
    return float(np.sqrt(np.mean(finite * finite))) if finite.size else None


def _finite_or_none(x: float) -> float | None:
    return float(x) if np.isfinite(x) else None
