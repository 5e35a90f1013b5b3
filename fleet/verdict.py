"""A run's health verdict: ``ok``, ``unsafe``, ``diverged`` or ``incomplete``, with every reason.

- ``incomplete``: the run is not the whole experiment (a process lost for good,
  sim time short of the duration asked for, the run stopped by an error or by
  Ctrl-C); its figures cover what was recorded.
- ``diverged``: a formation error past ``[health] formation_error_max_m``
  that has not shrunk over the last ``formation_recovery_window_s`` (a vessel
  closing on its slot is recovering), once the vehicle has flown the formation
  for the report's transient (from the start, and again each time it
  re-enters the formation: after a hold, by command or failsafe, or a restart
  of its process; its error while holding or down is not divergence); at any
  time a UAV below
  ``uav_altitude_min_m`` or tilted past ``uav_tilt_max_rad``, or a vehicle
  faster than ``[plausibility] speed_max_m_s``.
- ``unsafe``: a safety radius entered (R_lo between hulls, R_olo between a hull
  and a buoy) or bodies in contact (``collisions``).
- ``ok``: none of these.

When several hold the verdict is the worst (incomplete, then diverged, then
unsafe); the reasons list them all. Every run command exits with the verdict's
code (:data:`EXIT_CODES`), so a script or CI job cannot take a broken run for a
good one.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from comms.modes import Mode, custom_mode
from fleet.verdicts import DIVERGED, EXIT_CODES, INCOMPLETE, OK, UNSAFE, VERDICTS, worst_of

__all__ = ["DIVERGED", "EXIT_CODES", "INCOMPLETE", "OK", "UNSAFE", "VERDICTS", "HealthLimits", "divergence",
           "verdict", "worst_of"]


@dataclass(frozen=True, slots=True)
class HealthLimits:
    """What ``diverged`` means for a scenario (its ``[health]`` and ``[plausibility]``) and its safety radii."""

    transient_s: float
    formation_error_max_m: float
    formation_recovery_window_s: float
    uav_altitude_min_m: float
    uav_tilt_max_rad: float
    speed_max_m_s: float
    collision_lower_m: float
    obstacle_lower_m: float


def verdict(traj: Mapping[str, np.ndarray], metrics: Mapping[str, Any], status: Mapping[str, Any],
            limits: HealthLimits) -> tuple[str, list[str]]:
    """(verdict, reasons) of a run from its trajectory, its safety metrics and its status."""
    found: dict[str, list[str]] = {INCOMPLETE: list(status.get("problems", ())), DIVERGED: divergence(traj, limits),
                                   UNSAFE: _unsafety(metrics, limits)}
    worst = next((v for v in reversed(VERDICTS) if found.get(v)), OK)
    return worst, [reason for v in (INCOMPLETE, DIVERGED, UNSAFE) for reason in found[v]]


def divergence(traj: Mapping[str, np.ndarray], limits: HealthLimits) -> list[str]:
    """One reason per vehicle and criterion that the run broke, with when and how far."""
    t = traj["t_s"]
    names = [str(n) for n in traj["vehicle_ids"]]
    reasons = []
    error = traj["formation_error_m"]
    window = _samples(t, limits.formation_recovery_window_s)
    for i, name in enumerate(names):
        if "mode" in traj:  # its HEARTBEAT custom_mode: GUIDED is formation, numbered by the vehicle's kind
            flying = traj["mode"][:, i] == custom_mode(str(traj["vehicle_kinds"][i]), Mode.FORMATION)
        else:
            flying = np.ones(len(t), dtype=bool)
        e = np.where(_settled_in_formation(t, flying, limits.transient_s) & _not_shrinking(error[:, i], window),
                     error[:, i], np.nan)
        k = _first_above(e, limits.formation_error_max_m)
        if k is not None:
            reasons.append(f"{name} formation error {error[k, i]:.3g} m at t = {t[k]:.2f} s in formation, not "
                           f"shrinking over {limits.formation_recovery_window_s:g} s (limit "
                           f"{limits.formation_error_max_m:g} m after the {limits.transient_s:g} s transient)")
        speed = np.linalg.norm(traj["velocity_m_s"][:, i, :], axis=1)
        k = _first_above(speed, limits.speed_max_m_s)
        if k is not None:
            reasons.append(f"{name} speed {speed[k]:.3g} m/s at t = {t[k]:.2f} s "
                           f"(plausibility limit {limits.speed_max_m_s:g} m/s)")
    for i, kind in enumerate(traj["vehicle_kinds"]):
        if kind != "uav":
            continue
        z = traj["position_m"][:, i, 2]
        k = _first_above(-z, -limits.uav_altitude_min_m)
        if k is not None:
            reasons.append(f"{names[i]} at altitude {z[k]:.3g} m at t = {t[k]:.2f} s "
                           f"(below the limit {limits.uav_altitude_min_m:g} m)")
        attitude = traj.get("attitude_rad")
        if attitude is not None:
            roll, pitch = attitude[:, i, 0], attitude[:, i, 1]
            tilt = np.arccos(np.clip(np.cos(roll) * np.cos(pitch), -1.0, 1.0))
            k = _first_above(tilt, limits.uav_tilt_max_rad)
            if k is not None:
                reasons.append(f"{names[i]} tilted {tilt[k]:.3g} rad at t = {t[k]:.2f} s "
                               f"(limit {limits.uav_tilt_max_rad:g} rad)")
    return reasons


def _samples(t: np.ndarray, span_s: float) -> int:
    """How many samples of ``t`` (evenly spaced) span ``span_s``."""
    if len(t) < 2:
        return 1
    return max(1, int(round(span_s / ((t[-1] - t[0]) / (len(t) - 1)))))


def _not_shrinking(e: np.ndarray, window: int) -> np.ndarray:
    """Where the error is no smaller than ``window`` samples before (at the start: compared with the first)."""
    before = np.concatenate([np.full(min(window, len(e)), e[0] if len(e) else np.nan), e[:-window]])[:len(e)]
    return e >= before


def _settled_in_formation(t: np.ndarray, flying: np.ndarray, transient_s: float) -> np.ndarray:
    """Where a vehicle has flown the formation without a break for at least ``transient_s`` (counted from
    t = 0 at the start)."""
    entered = np.zeros(len(t))
    since = t[0] if len(t) else 0.0
    for k in range(len(t)):
        if not flying[k]:
            since = np.inf
        elif since == np.inf:
            since = t[k]
        entered[k] = since
    return flying & (t - entered >= transient_s)


def _unsafety(metrics: Mapping[str, Any], limits: HealthLimits) -> list[str]:
    reasons = []
    sep, clear = metrics.get("min_separation_m"), metrics.get("min_obstacle_clearance_m")
    if sep is not None and sep < limits.collision_lower_m:
        reasons.append(f"hulls {sep:.2f} m apart (R_lo {limits.collision_lower_m:g} m)")
    margin = metrics.get("min_obstacle_margin_m")  # each buoy against its own R_olo
    if margin is not None and margin < 0.0:
        reasons.append(f"a hull {-margin:.2f} m inside a buoy's R_olo (closest hull to a buoy {clear:.2f} m)")
    elif margin is None and clear is not None and clear < limits.obstacle_lower_m:
        reasons.append(f"a hull {clear:.2f} m from a buoy (R_olo {limits.obstacle_lower_m:g} m)")
    if metrics.get("collisions"):
        reasons.append(f"{metrics['collisions']} contacts between bodies")
    return reasons


def _first_above(x: np.ndarray, limit: float) -> int | None:
    """The first index where ``x`` exceeds ``limit`` (NaN never does), or None."""
    above = np.flatnonzero(np.nan_to_num(x, nan=-np.inf) > limit)
    return int(above[0]) if above.size else None
