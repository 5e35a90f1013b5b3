"""Several UAVs in one scenario: the schema takes any number of each kind in any order, each UAV with its own
altitude target; the metrics hold each UAV to its own target and count UAVs touching; the verdict judges
every UAV; the vehicles and the figures take the fleet as it is."""

from __future__ import annotations

import numpy as np
import pytest

from fleet.metrics import SafetyRadii, altitude_figures, safety_figures
from fleet.outcome import scenario_constants
from fleet.verdict import HealthLimits, verdict
from scenario.errors import ScenarioError
from scenario.schema import parse_scenario
from vehicles.config import vehicle_setup

RADII = SafetyRadii(collision_lower_m=4.0, obstacle_lower_m=3.0, usv_hull_radius_m=0.65, uav_body_radius_m=0.75,
                    obstacle_body_radius_m=0.5)


def _fleet(**uav2) -> dict:
    """A USV listed first, then two UAVs (the second with ``uav2``'s keys), a chain pinned at uav1."""
    return {
        "uav_mission": {"altitude_target_m": 9.0},
        "vehicles": [
            {"name": "usv1", "kind": "usv", "sysid": 3, "formation_offset_m": [-7.0, 0.0]},
            {"name": "uav1", "kind": "uav", "sysid": 1},
            {"name": "uav2", "kind": "uav", "sysid": 2, "formation_offset_m": [-14.0, 0.0], **uav2},
        ],
        "graph": {"pinned": ["uav1"], "edges": [{"from": "uav1", "to": "usv1"}, {"from": "usv1", "to": "uav2"}]},
    }


def test_a_fleet_lists_its_kinds_in_any_order_and_each_uav_flies_to_its_own_altitude():
    """The order is the file's (the trajectory's vehicle order); a UAV without a target takes the mission's,
    and the controller of each UAV is handed its own."""
    s = parse_scenario(_fleet(altitude_target_m=12.5))
    assert [v.name for v in s.vehicles] == ["usv1", "uav1", "uav2"]
    assert [v.altitude_target_m for v in s.vehicles] == [None, 9.0, 12.5]
    assert vehicle_setup(s, "uav1", "default", "proposed", True).altitude_target_m == 9.0
    assert vehicle_setup(s, "uav2", "default", "proposed", True).altitude_target_m == 12.5
    assert np.array_equal(scenario_constants(s)["altitude_target_m"], [np.nan, 9.0, 12.5], equal_nan=True)


def test_a_usv_with_an_altitude_target_and_an_empty_fleet_are_refused_naming_the_key():
    doc = _fleet()
    doc["vehicles"][0]["altitude_target_m"] = 5.0
    with pytest.raises(ScenarioError) as err:
        parse_scenario(doc)
    assert str(err.value) == "vehicles[0].altitude_target_m = 5.0: usv1 is a USV: only a UAV has an altitude target"
    with pytest.raises(ScenarioError, match=r"^vehicles = \[\]: a fleet needs at least one vehicle"):
        parse_scenario({"vehicles": [], "graph": {"pinned": []}})


def _two_uavs(samples: int = 101) -> dict[str, np.ndarray]:
    """Two UAVs and a USV at 10 Hz: the UAVs level at 8 m and 10 m, 10 m apart horizontally."""
    t = np.linspace(0.0, (samples - 1) / 10.0, samples)
    position = np.zeros((samples, 3, 3))
    position[:, 0] = (0.0, 0.0, 8.0)
    position[:, 1] = (10.0, 0.0, 10.0)
    position[:, 2] = (0.0, 20.0, 0.0)
    return {"t_s": t, "vehicle_ids": np.array(["uav1", "uav2", "usv1"]),
            "vehicle_kinds": np.array(["uav", "uav", "usv"]), "position_m": position,
            "hull_position_m": position[:, :, :2].copy(), "velocity_m_s": np.zeros((samples, 3, 2)),
            "attitude_rad": np.zeros((samples, 3, 3)), "formation_error_m": np.zeros((samples, 3)),
            "altitude_target_m": np.array([8.0, 10.5, np.nan]), "obstacles_xy_m": np.zeros((0, 2))}


def test_each_uav_is_held_to_its_own_altitude_target_and_the_worst_is_the_headline():
    """uav1 sits on its 8 m target, uav2 0.5 m under its 10.5 m: the errors are those, independently of each
    other; a run folder from before several UAVs (one target for the one UAV) reads the same way."""
    figures = altitude_figures(_two_uavs())
    assert figures == {"altitude_error_final_m": 0.5, "altitude_error_final_per_uav_m": {"uav1": 0.0, "uav2": 0.5}}
    one = _two_uavs()
    one["altitude_target_m"] = np.array(8.0)
    assert altitude_figures(one)["altitude_error_final_per_uav_m"] == {"uav1": 0.0, "uav2": 2.0}


def test_two_uavs_touching_are_a_collision_and_their_closest_approach_is_reported():
    """The UAVs 10.2 m apart (centres, altitude included) touch nothing; brought to 1.2 m, under twice the
    0.75 m body radius, they touch once; the verdict then says unsafe."""
    traj = _two_uavs()
    apart = safety_figures(traj, RADII)
    assert apart["min_uav_separation_m"] == pytest.approx(np.hypot(10.0, 2.0))
    assert apart["collisions"] == 0
    traj["position_m"][40:60, 1] = (0.0, 0.0, 9.2)
    close = safety_figures(traj, RADII)
    assert close["min_uav_separation_m"] == pytest.approx(1.2)
    assert close["collisions"] == 1
    limits = HealthLimits(transient_s=15.0, formation_error_max_m=20.0, formation_recovery_window_s=5.0,
                          uav_altitude_min_m=-0.5, uav_tilt_max_rad=1.0, speed_max_m_s=100.0, collision_lower_m=4.0,
                          obstacle_lower_m=3.0)
    assert verdict(traj, close, {"problems": []}, limits) == ("unsafe", ["1 contacts between bodies"])


def test_every_uav_is_judged_for_altitude_and_tilt():
    """The second UAV, not the first, falls below the sea surface and tilts: the reasons name it."""
    traj = _two_uavs()
    traj["position_m"][50, 1, 2] = -1.0
    traj["attitude_rad"][60, 1, 1] = 1.3
    limits = HealthLimits(transient_s=15.0, formation_error_max_m=20.0, formation_recovery_window_s=5.0,
                          uav_altitude_min_m=-0.5, uav_tilt_max_rad=1.0, speed_max_m_s=100.0, collision_lower_m=4.0,
                          obstacle_lower_m=3.0)
    v, reasons = verdict(traj, safety_figures(traj, RADII), {"problems": []}, limits)
    assert v == "diverged"
    assert reasons == ["uav2 at altitude -1 m at t = 5.00 s (below the limit -0.5 m)",
                       "uav2 tilted 1.3 rad at t = 6.00 s (limit 1 rad)"]


def test_the_trajectory_figure_draws_a_fleet_with_several_uavs(tmp_path):
    """The seven figures come out for two UAVs and a USV (the UAVs drawn as a polygon of their own)."""
    from gcs.report.figures import draw_run_figures

    traj = _two_uavs()
    n = len(traj["t_s"])
    traj.update(velocity_command_m_s=np.zeros((n, 3, 2)), formation_error_xy_m=np.zeros((n, 3, 2)),
                leader_position_m=np.zeros((n, 2)), command=np.zeros((n, 3, 4)), command_quantized=np.zeros((n, 3, 4)),
                command_channels=np.array([["thrust_n", "roll_torque_n_m", "pitch_torque_n_m", "yaw_torque_n_m"]] * 2
                                          + [["surge_force_n", "yaw_moment_n_m", "", ""]]),
                obstacle_radius_lower_m=np.array(3.0), obstacle_radius_upper_m=np.array(5.0))
    assert len(draw_run_figures(traj, tmp_path)) == 7
