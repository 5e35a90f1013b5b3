"""The health verdict of a run (fleet/verdict.py), from synthetic trajectories: each criterion trips on its
own, the worst verdict wins, and a vehicle that is not flying the formation is not counted as diverging."""

from __future__ import annotations

import numpy as np
import pytest

from comms.modes import Mode, custom_mode
from fleet.verdict import EXIT_CODES, HealthLimits, verdict, worst_of

LIMITS = HealthLimits(transient_s=15.0, formation_error_max_m=20.0, formation_recovery_window_s=5.0,
                      uav_altitude_min_m=-0.5, uav_tilt_max_rad=1.0, speed_max_m_s=100.0, collision_lower_m=4.0,
                      obstacle_lower_m=3.0)
SAFE = {"min_separation_m": 9.5, "min_obstacle_clearance_m": 3.6, "collisions": 0}
COMPLETE = {"complete": True, "problems": []}


def _trajectory(samples: int = 301) -> dict[str, np.ndarray]:
    """A UAV and a USV at 10 Hz (301 samples: 30 s), in formation, level, 8 m up, error 0.1 m."""
    t = np.linspace(0.0, (samples - 1) / 10.0, samples)
    position = np.zeros((samples, 2, 3))
    position[:, 0, 2] = 8.0
    return {"t_s": t, "vehicle_ids": np.array(["uav", "usv1"]), "vehicle_kinds": np.array(["uav", "usv"]),
            "position_m": position, "velocity_m_s": np.full((samples, 2, 2), 1.0),
            "attitude_rad": np.zeros((samples, 2, 3)), "formation_error_m": np.full((samples, 2), 0.1),
            "mode": np.array([[custom_mode("uav", Mode.FORMATION), custom_mode("usv", Mode.FORMATION)]] * samples,
                             dtype=np.int16)}


def test_a_healthy_run_is_ok():
    assert verdict(_trajectory(), SAFE, COMPLETE, LIMITS) == ("ok", [])


def test_each_divergence_criterion_trips_with_when_and_how_far():
    traj = _trajectory()
    traj["formation_error_m"][200:, 1] = 25.0  # from t = 20 s, after the transient, and staying
    traj["position_m"][100, 0, 2] = -0.7  # t = 10 s
    traj["attitude_rad"][50, 0, 0] = 1.2  # t = 5 s, tilt = roll
    traj["velocity_m_s"][60, 1] = (90.0, 90.0)  # 127 m/s
    v, reasons = verdict(traj, SAFE, COMPLETE, LIMITS)
    assert v == "diverged"
    assert reasons == ["usv1 formation error 25 m at t = 20.00 s in formation, not shrinking over 5 s "
                       "(limit 20 m after the 15 s transient)",
                       "usv1 speed 127 m/s at t = 6.00 s (plausibility limit 100 m/s)",
                       "uav at altitude -0.7 m at t = 10.00 s (below the limit -0.5 m)",
                       "uav tilted 1.2 rad at t = 5.00 s (limit 1 rad)"]


def test_a_formation_error_during_a_transient_or_out_of_formation_is_not_divergence():
    """A large error before report.transient_s (the fleet gathering) does not count, nor one while the vehicle
    holds or its process is down (mode HOLD or -1), nor on its way back for a transient after it re-enters the
    formation; once it has flown the formation that long again, it counts."""
    traj = _trajectory(samples=401)  # 40 s
    traj["formation_error_m"][100, 1] = 50.0  # t = 10 s: the transient
    traj["formation_error_m"][160:, 1] = 30.0  # from t = 16 s, 30 m away ...
    traj["mode"][160:170, 1] = custom_mode("usv", Mode.HOLD)  # ... holding, then
    traj["mode"][170:180, 1] = -1  # ... its process down, then back in formation from t = 18 s
    traj["formation_error_m"][325:, 1] = 0.1  # back in its slot at t = 32.5 s, 14.5 s after re-entering
    assert verdict(traj, SAFE, COMPLETE, LIMITS) == ("ok", [])
    traj["formation_error_m"][335, 1] = 30.0  # away again at t = 33.5 s: it has flown 15.5 s in formation
    assert verdict(traj, SAFE, COMPLETE, LIMITS) == ("diverged", [
        "usv1 formation error 30 m at t = 33.50 s in formation, not shrinking over 5 s (limit 20 m after the 15 s "
        "transient)"])


def test_a_vessel_closing_on_its_slot_past_the_limit_is_recovering_not_diverged():
    """Past the transient with 25 m to go, but closing at 1.5 m/s: every error is smaller than 5 s before, so it
    is recovering; once it stops closing (stuck at 26 m from the sample at t = 14.4 s), it is diverged one
    window later."""
    traj = _trajectory(samples=401)
    t = traj["t_s"]
    traj["formation_error_m"][:, 1] = np.maximum(0.1, 40.0 - 1.5 * np.maximum(t - 5.0, 0.0))  # 40 m at 5 s, 0 at 32 s
    assert verdict(traj, SAFE, COMPLETE, LIMITS) == ("ok", [])
    traj["formation_error_m"][:, 1] = np.maximum(26.0, traj["formation_error_m"][:, 1])
    v, reasons = verdict(traj, SAFE, COMPLETE, LIMITS)
    assert v == "diverged" and reasons[0].startswith("usv1 formation error 26 m at t = 19.40 s")


@pytest.mark.parametrize(("metrics", "reason"), [
    ({**SAFE, "min_separation_m": 3.9}, "hulls 3.90 m apart (R_lo 4 m)"),
    ({**SAFE, "min_obstacle_clearance_m": 2.5}, "a hull 2.50 m from a buoy (R_olo 3 m)"),
    ({**SAFE, "collisions": 2}, "2 contacts between bodies"),
])
def test_a_safety_radius_entered_or_a_contact_is_unsafe(metrics, reason):
    assert verdict(_trajectory(), metrics, COMPLETE, LIMITS) == ("unsafe", [reason])


def test_the_worst_verdict_wins_and_every_reason_is_kept():
    traj = _trajectory()
    traj["attitude_rad"][50, 0, 1] = 2.0
    status = {"complete": False, "problems": ["usv1 was killed by SIGKILL at sim time 3 s and was not heard again"]}
    v, reasons = verdict(traj, {**SAFE, "collisions": 1}, status, LIMITS)
    assert v == "incomplete"
    assert reasons[0].startswith("usv1 was killed") and "tilted" in reasons[1] and "contacts" in reasons[2]
    assert worst_of(["ok", "unsafe", "diverged"]) == "diverged" and worst_of([]) == "ok"
    assert [EXIT_CODES[v] for v in ("ok", "unsafe", "diverged", "incomplete")] == [0, 1, 3, 4]


def test_a_run_that_recorded_nothing_gets_its_metrics_and_is_incomplete():
    """A launcher that heard no state (its fleet never reached it: a router that refused its spoke) still writes
    metrics.json: every figure computed from zero samples, the verdict incomplete, not a traceback."""
    from pathlib import Path

    from fleet.options import RunOptions
    from fleet.outcome import conclude, obstacle_radii, run_metrics, run_status, scenario_constants
    from gcs.build import build_recorder
    from gcs.fence_history import FenceHistory
    from scenario.schema import load_scenario

    scenario = load_scenario(Path(__file__).resolve().parent.parent / "scenarios" / "case1.toml")
    traj = build_recorder(scenario, "f").arrays()
    traj.update(scenario_constants(scenario))
    fences = FenceHistory.of_scenario({v.sysid: v.kind for v in scenario.vehicles}, scenario.obstacles)
    traj.update(fences.arrays())
    traj.update(obstacle_radii(scenario, [tuple(c) for c in traj["obstacles_xy_m"]], fences.radii_lower_m()))
    metrics = run_metrics(scenario, RunOptions(), traj, 1.0)
    conclude(scenario, traj, metrics, run_status(traj, 4.0, []))
    assert metrics["sim_time_s"] == 0.0 and metrics["radius_violations"] == 0 and metrics["collisions"] == 0
    assert (metrics["verdict"], metrics["verdict_reasons"]) == ("incomplete", ["recorded 0 s of sim time of the 4 s "
                                                                               "asked for"])
