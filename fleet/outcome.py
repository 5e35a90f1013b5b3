"""A run's outcome from its trajectory, for either transport: metrics.json's figures, the status (whole
or not, and why), the verdict, and the constants trajectory.npz carries beside the samples."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from comms.mavlink_codec import as_fence_carries
from fleet import metrics
from fleet.options import RunOptions
from fleet.verdict import HealthLimits, verdict
from scenario.schema import Scenario, obstacle_radius_upper_m


@dataclass(frozen=True, slots=True)
class RunResult:
    trajectory: dict[str, np.ndarray]
    metrics: dict[str, Any]


def run_metrics(scenario: Scenario, options: RunOptions, traj: dict[str, np.ndarray], wall_s: float) -> dict[str, Any]:
    """The metrics.json of a run from its trajectory (both transports)."""
    sim_time_s = float(traj["t_s"][-1] - traj["t_s"][0]) if len(traj["t_s"]) else 0.0
    return {
        "scenario": scenario.name,
        "controller": options.controller,
        "gains": options.gains,
        "quantization": options.quantization and scenario.quantization.enabled,
        "quantization_step": quantization_steps(scenario, options),
        "seed": options.seed,
        "transport": "memory",
        "wire": "mavlink" if options.wire_fidelity else "ideal",  # what the messages carried (docs/run-folder.md)
        "sim_time_s": sim_time_s,
        "wall_time_s": wall_s,
        "realtime_factor": sim_time_s / wall_s if wall_s > 0 else None,
        "control_rate_hz": scenario.time.control_rate_hz,
        **metrics.safety_figures(traj, safety_radii(scenario)),
        **metrics.formation_figures(traj, scenario.report.transient_s),
        **metrics.altitude_figures(traj),
    }


def safety_radii(s: Scenario) -> metrics.SafetyRadii:
    a = s.avoidance
    return metrics.SafetyRadii(a.collision_radius_lower_m, a.obstacle_radius_lower_m, a.usv_hull_radius_m,
                               a.uav_body_radius_m, a.obstacle_body_radius_m)


def health_limits(s: Scenario) -> HealthLimits:
    h, a = s.health, s.avoidance
    return HealthLimits(s.report.transient_s, h.formation_error_max_m, h.formation_recovery_window_s,
                        h.uav_altitude_min_m, h.uav_tilt_max_rad,
                        s.plausibility.speed_max_m_s, a.collision_radius_lower_m, a.obstacle_radius_lower_m)


def run_status(traj: dict[str, np.ndarray], duration_s: float, problems: list[str], notes: list[str] | None = None,
               interrupted: bool = False, **extra: Any) -> dict[str, Any]:
    """What happened to a run: whether it is the whole experiment (``complete``), the sim time it recorded
    against the duration asked for, what makes it incomplete (``problems``) and what else is worth knowing
    (``notes``)."""
    t = traj["t_s"]
    recorded_s = float(t[-1]) if len(t) else 0.0
    problems = list(problems)
    if recorded_s < duration_s - 1e-6 and not any(p.startswith(("interrupted", "stopped")) for p in problems):
        problems.append(f"recorded {recorded_s:g} s of sim time of the {duration_s:g} s asked for")
    return {"complete": not problems, "interrupted": interrupted, "sim_time_recorded_s": recorded_s,
            "duration_s": duration_s, "problems": problems, "notes": list(notes or ()), **extra}


def conclude(scenario: Scenario, traj: dict[str, np.ndarray], result: dict[str, Any], status: dict[str, Any]) -> None:
    """Add the run's ``status``, ``verdict`` and ``verdict_reasons`` to its metrics."""
    v, reasons = verdict(traj, result, status, health_limits(scenario))
    result.update(status=status, verdict=v, verdict_reasons=reasons)


def scenario_constants(s: Scenario, fence_as_carried: bool = True) -> dict[str, np.ndarray]:
    """The run's constants; the buoys' centres as the fence carries them (1e-4 m, what the vehicles
    avoid) unless ``fence_as_carried`` is False (the idealised in-memory run)."""
    a = s.avoidance
    centres = [tuple(o.position_m) for o in s.obstacles]
    if fence_as_carried:
        centres = as_fence_carries(centres)
    return {
        "altitude_target_m": np.array([v.altitude_target_m if v.kind == "uav" else np.nan for v in s.vehicles],
                                      dtype=float),
        "obstacles_xy_m": np.array(centres, dtype=float).reshape(-1, 2),
        "obstacles_since_s": np.array([o.appear_at_s for o in s.obstacles], dtype=float),
        "obstacles_until_s": np.full(len(s.obstacles), np.inf),  # a scenario's obstacles stay to the end
        **obstacle_radii(s, centres, [o.radius_lower_m for o in s.obstacles]),
        "obstacle_radius_lower_m": np.array(a.obstacle_radius_lower_m),
        "obstacle_radius_upper_m": np.array(a.obstacle_radius_upper_m),
        "collision_radius_lower_m": np.array(a.collision_radius_lower_m),
        "collision_radius_upper_m": np.array(a.collision_radius_upper_m),
    }


def obstacle_radii(s: Scenario, centres: list[tuple[float, float]], radii_lower_m: list[float | None]
                   ) -> dict[str, np.ndarray]:
    """Each obstacle's R_olo (None: the scenario's), its R_ohi and its body radius (the scenario obstacle's at
    that centre, else the scenario's default), as trajectory arrays."""
    a = s.avoidance
    body = {tuple(o.position_m): o.body_radius_m for o in s.obstacles}  # the scenario's centres, and as carried
    body.update(zip(as_fence_carries(list(body)), list(body.values())))
    lower = [a.obstacle_radius_lower_m if r is None else float(r) for r in radii_lower_m]
    return {
        "obstacles_radius_lower_m": np.array(lower, dtype=float),
        "obstacles_radius_upper_m": np.array([obstacle_radius_upper_m(r, a.obstacle_radius_lower_m,
                                                                      a.obstacle_radius_upper_m) for r in lower],
                                             dtype=float),
        "obstacles_body_radius_m": np.array([body.get(tuple(c), a.obstacle_body_radius_m) for c in centres],
                                            dtype=float),
    }


def quantization_steps(s: Scenario, options: RunOptions) -> dict[str, float]:
    q = s.quantization
    on = options.quantization and q.enabled
    return {
        "usv_surge_force_step_n": q.usv_surge_force_step_n if on else 0.0,
        "usv_yaw_moment_step_n_m": q.usv_yaw_moment_step_n_m if on else 0.0,
        "uav_thrust_step_n": q.uav_thrust_step_n if on else 0.0,
        "uav_torque_step_n_m": q.uav_torque_step_n_m if on else 0.0,
        "neighbour_position_step_m": q.neighbour_position_step_m,
        "neighbour_velocity_step_m_s": q.neighbour_velocity_step_m_s,
    }
