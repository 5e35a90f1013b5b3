"""The UAV autopilot: formation guidance and velocity loop in the horizontal plane,
the adaptive altitude controller, and the thrust/attitude inner loop."""

from __future__ import annotations

from comms.messages import UavStateMsg
from vehicles.altitude import AdaptiveAltitudeController
from vehicles.attitude import ThrustAttitudeLoop
from vehicles.config import VehicleSetup
from vehicles.node import VehicleNode
from vehicles.rbf import RbfFeatures
from vehicles.uav_predictor import UavStatePredictor


class UavAutopilot(VehicleNode):
    state_type = UavStateMsg
    flies_blind = True  # a quadrotor with its thrust cut falls: it holds, level, on its predicted state

    def __init__(self, setup: VehicleSetup, fleet_id: str) -> None:
        super().__init__(setup, fleet_id)
        features = RbfFeatures(setup.rbf_centres_per_input, setup.rbf_input_span, setup.rbf_width)
        self.altitude = AdaptiveAltitudeController(setup.altitude, features, setup.uav_mass_kg, setup.gravity_m_s2)
        self.inner_loop = ThrustAttitudeLoop(setup.attitude, setup.uav_inertia_kg_m2)
        self.predictor = UavStatePredictor(setup.uav_mass_kg, setup.uav_inertia_kg_m2, setup.gravity_m_s2,
                                           setup.control_period_s)

    def state_at(self, time_s: float) -> UavStateMsg:
        """The last state moved on to ``time_s`` with the nominal model and the commands sent since."""
        return self.predictor.predict(self.last_state, time_s)

    def sent(self, time_s: float, command: tuple[float, ...]) -> None:
        self.predictor.sent(time_s, command)

    def control(self, state: UavStateMsg, dt_s: float):
        s = self.setup
        x, y, z = state.position_m
        vx, vy, vz = state.velocity_m_s
        command = self.velocity_command(state.time_s, (x, y), (vx, vy), dt_s)
        if command is None:
            fx = fy = 0.0
            command = (0.0, 0.0)
        else:
            fx, fy = self.velocity_loop.step((vx, vy), command, 1.0 / s.uav_mass_kg, dt_s)
        fz = self.altitude.step(z, vz, s.altitude_target_m, 0.0, 0.0, dt_s)
        raw = self.inner_loop.step((fx, fy, fz), state.attitude_rad, state.attitude_rate_rad_s, s.yaw_target_rad)
        return raw, command, (x, y, z), (vx, vy)
