"""fleet.metrics.safety_figures over a whole fleet at once equals its definition pair by pair."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from fleet import metrics
from fleet.metrics import SafetyRadii, safety_figures

RADII = SafetyRadii(collision_lower_m=1.5, obstacle_lower_m=1.0, usv_hull_radius_m=0.5, uav_body_radius_m=0.3,
                    obstacle_body_radius_m=0.4)


def _trajectory(rng: np.random.Generator, samples: int, usvs: int, uavs: int) -> dict[str, np.ndarray]:
    """Vessels wandering over a small patch, so that radii are entered and left many times; a vessel with no
    state for its first samples (NaN), as a recorder files one."""
    n = usvs + uavs
    steps = rng.normal(0.0, 0.3, (samples, n, 3))
    position = np.cumsum(steps, axis=0) + rng.uniform(-4.0, 4.0, (1, n, 3))
    position[:, usvs:, 2] = np.abs(position[:, usvs:, 2]) + 0.2
    position[:, :usvs, 2] = 0.0
    position[:7, 1] = np.nan
    hull = position[:, :, :2] + rng.normal(0.0, 0.1, (samples, n, 2))
    return {"vehicle_kinds": np.array(["usv"] * usvs + ["uav"] * uavs), "position_m": position,
            "hull_position_m": hull, "t_s": np.arange(samples) * 0.1,
            "obstacles_xy_m": np.array([[0.0, 0.0], [2.0, -1.0]]), "obstacles_since_s": np.array([0.0, 3.0]),
            "obstacles_until_s": np.array([np.inf, 12.0]), "obstacles_radius_lower_m": np.array([1.0, 2.0]),
            "obstacles_body_radius_m": np.array([0.4, 0.6])}


def _entries(d: np.ndarray, limit: float) -> int:
    below = [bool(x < limit) for x in d]
    return sum(1 for k, b in enumerate(below) if b and (k == 0 or not below[k - 1]))


def _smallest(d: np.ndarray) -> float:
    finite = [float(x) for x in d if math.isfinite(x)]
    return min(finite) if finite else math.inf


def _reference(traj: dict[str, np.ndarray], r: SafetyRadii) -> dict[str, float | int]:
    """The definition, pair by pair and series by series, with np.linalg.norm."""
    kinds = list(traj["vehicle_kinds"])
    usv = [i for i, k in enumerate(kinds) if k == "usv"]
    uav = [i for i, k in enumerate(kinds) if k == "uav"]
    hull, pos = traj["hull_position_m"], traj["position_m"]
    out = {"min_separation_m": math.inf, "min_separation_hand_point_m": math.inf, "radius_violations": 0,
           "collisions": 0, "min_obstacle_clearance_m": math.inf, "min_obstacle_margin_m": math.inf,
           "min_uav_hull_distance_m": math.inf}
    for i, j in itertools.combinations(usv, 2):
        d = np.linalg.norm(hull[:, i] - hull[:, j], axis=1)
        out["min_separation_m"] = min(out["min_separation_m"], _smallest(d))
        hand = np.linalg.norm(pos[:, i, :2] - pos[:, j, :2], axis=1)
        out["min_separation_hand_point_m"] = min(out["min_separation_hand_point_m"], _smallest(hand))
        out["radius_violations"] += _entries(d, r.collision_lower_m)
        out["collisions"] += _entries(d, 2 * r.usv_hull_radius_m)
    for c, since, until, lower, body in zip(traj["obstacles_xy_m"], traj["obstacles_since_s"],
                                            traj["obstacles_until_s"], traj["obstacles_radius_lower_m"],
                                            traj["obstacles_body_radius_m"]):
        present = (traj["t_s"] >= since) & (traj["t_s"] < until)
        for i in usv:
            d = np.linalg.norm(hull[present, i] - c, axis=1)
            out["min_obstacle_clearance_m"] = min(out["min_obstacle_clearance_m"], _smallest(d))
            out["min_obstacle_margin_m"] = min(out["min_obstacle_margin_m"], _smallest(d) - lower)
            out["radius_violations"] += _entries(d, lower)
            out["collisions"] += _entries(d, r.usv_hull_radius_m + body)
    for a in uav:
        for i in usv:
            surface = np.concatenate([hull[:, i], np.zeros((len(hull), 1))], axis=1)
            d = np.linalg.norm(pos[:, a] - surface, axis=1)
            out["min_uav_hull_distance_m"] = min(out["min_uav_hull_distance_m"], _smallest(d))
            out["collisions"] += _entries(d, r.uav_body_radius_m + r.usv_hull_radius_m)
    for a, b in itertools.combinations(uav, 2):
        out["collisions"] += _entries(np.linalg.norm(pos[:, a] - pos[:, b], axis=1), 2 * r.uav_body_radius_m)
    return out


@pytest.mark.parametrize("seed, usvs, uavs", [(1, 6, 1), (2, 12, 2), (3, 1, 1), (4, 0, 2)])
def test_the_whole_fleet_at_once_is_the_definition_pair_by_pair(monkeypatch, seed, usvs, uavs) -> None:
    monkeypatch.setattr(metrics, "PAIR_CHUNK_ELEMENTS", 1000)  # several chunks of pairs, and a part-filled last
    traj = _trajectory(np.random.default_rng(seed), 120, usvs, uavs)
    got = safety_figures(traj, RADII)
    want = _reference(traj, RADII)
    for key, value in want.items():
        expected = None if value == math.inf else value
        assert got[key] == expected, key  # the same floats, not within a tolerance
    if usvs >= 6:
        assert want["radius_violations"] > 10 and want["collisions"] > 0  # the walk did enter the radii
