"""The USV controller: hand-point formation guidance, velocity loop, actuator map."""

from __future__ import annotations

from comms.messages import UsvStateMsg
from vehicles.hand_point import hand_point_kinematics, hand_point_to_actuators
from vehicles.node import VehicleNode


class UsvController(VehicleNode):
    state_type = UsvStateMsg

    def control(self, state: UsvStateMsg, dt_s: float):
        s = self.setup
        px, py, vx, vy = hand_point_kinematics(
            state.x_m, state.y_m, state.yaw_rad, state.surge_m_s, state.sway_m_s, state.yaw_rate_rad_s,
            s.usv_hand_point_distance_m,
        )
        command = self.velocity_command(state.time_s, (px, py), (vx, vy), dt_s)
        if command is None:
            return (0.0, 0.0), (0.0, 0.0), (px, py, 0.0), (vx, vy)
        input_gain = 1.0 / s.usv_surge_mass_kg
        fx, fy = self.velocity_loop.step((vx, vy), command, input_gain, dt_s)
        raw = hand_point_to_actuators(fx, fy, state.yaw_rad, s.usv_surge_mass_kg, s.usv_yaw_inertia_kg_m2,
                                      s.usv_hand_point_distance_m)
        return raw, command, (px, py, 0.0), (vx, vy)
