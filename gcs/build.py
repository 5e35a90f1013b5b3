"""Build the ground-control node of a scenario."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from scenario.link_rates import leader_rate_hz
from scenario.schema import Scenario
from gcs.leader import CircleTrajectory, GroundControl, LeaderTrajectory, Trajectory
from gcs.waypoints import WaypointTrajectory

if TYPE_CHECKING:
    from gcs.recorder import Recorder


def leader_trajectory(s: Scenario) -> Trajectory:
    """The scenario's virtual leader p_L(t), in the form its ``leader.path`` names."""
    lc = s.leader
    if lc.path == "circle" and lc.circle is not None:
        c = lc.circle
        return CircleTrajectory(tuple(c.centre_m), c.radius_m, c.angular_rate_rad_s, c.start_angle_rad)
    if lc.path == "waypoints" and lc.waypoints is not None:
        return WaypointTrajectory.at_speed(list(lc.waypoints.points_m), lc.waypoints.speed_m_s)
    return LeaderTrajectory(tuple(lc.origin_m), tuple(lc.velocity_m_s), tuple(lc.sine_amplitude_m),
                            tuple(lc.sine_frequency_rad_s), tuple(lc.sine_phase_rad))


def build_recorder(s: Scenario, fleet_id: str, telemetry_max_age_s: float = math.inf) -> Recorder:
    """The recorder of a run: the scenario's vehicles, leader and offsets (scenario.offsets)."""
    from gcs.recorder import RecordedVehicle, Recorder  # it loads numpy, which the GCS process never needs

    return Recorder([RecordedVehicle(v.name, v.kind, v.sysid, tuple(v.formation_offset_m)) for v in s.vehicles],
                    leader_trajectory(s), s.known_model.usv_hand_point_distance_m, fleet_id,
                    telemetry_max_age_s=telemetry_max_age_s, offset_frame=s.formation.offset_frame,
                    heading_speed_min_m_s=s.formation.heading_speed_min_m_s)


def build_ground_control(s: Scenario, fleet_id: str) -> GroundControl:
    """The GCS node streaming the scenario's leader and fence."""
    return GroundControl(leader_trajectory(s), leader_rate_hz(s),
                         [(tuple(o.position_m), o.appear_at_s, o.radius_lower_m) for o in s.obstacles], fleet_id,
                         s.time.control_period_s)
