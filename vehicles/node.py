"""What every vehicle controller shares: inbox handling, broadcasts, output.

A node's :meth:`step` takes the messages received since its last step and
returns ``(key, message)`` pairs to publish. It acts on the newest state
message; with none, it only files what it heard, unless told the tick's sim
time: then it acts on the last state heard, as an autopilot whose sensor
sample was lost runs its loop on the last one (a zero-order hold; the UAV
autopilot moves it on to that time, vehicles/uav_predictor.py). A state,
setpoint or neighbour report older than one already heard (reordered on a
link) is not used.
"""

from __future__ import annotations

import math
from typing import Any

from comms import keys
from comms.messages import (
    ActuatorCommand,
    CommandAck,
    ControllerTelemetry,
    LeaderSetpoint,
    Message,
    ObstacleSet,
    PositionBroadcast,
    VehicleCommand,
)
from comms.modes import Mode, custom_mode
from comms.quantizer import quantize, quantize_all
from comms.schedule import every_ticks, is_due, tick_of
from vehicles.commands import execute
from vehicles.config import VehicleSetup
from vehicles.formation import FormationGuidance, LeaderEstimate
from vehicles.rbf import RbfFeatures
from vehicles.velocity_loop import VelocityLoop


class VehicleNode:
    """Actuator commands are limited to the vehicle's own actuator limits (the
    scenario's, as configured on a real autopilot); with ``smc_anti_windup`` the
    velocity loop holds its integrals while a command does not fit.

    Modes: FORMATION follows the guidance law; HOLD keeps the controlled point
    where it was when the hold began; STANDBY (or disarmed) sends zero actuator
    commands. Commands (mode, arming, the messages a GCS requests) are answered as
    :mod:`vehicles.commands` says, each with a COMMAND_ACK. A vehicle holds on its own (a failsafe,
    ``failsafe`` says why) when the leader it is pinned to has sent nothing for
    ``leader_timeout_s``, or when every link it had (leader and neighbours) is
    gone; it rejoins the formation when they return. With no state newer than
    ``state_max_age_s`` it holds blind ("state stale"): a vehicle that ``flies_blind``
    (the UAV) holds on its predicted state, any other stops its actuators."""

    state_type: type = object
    flies_blind = False  # with a stale state: keep controlling on the predicted state (True), or stop the actuators

    def __init__(self, setup: VehicleSetup, fleet_id: str) -> None:
        self.setup = setup
        sysid = setup.vehicle.sysid
        self.sysid = sysid
        self.kind = setup.vehicle.kind
        self.guidance = FormationGuidance(setup.role, setup.guidance, setup.radii)
        features = RbfFeatures(setup.rbf_centres_per_input, setup.rbf_input_span, setup.rbf_width)
        self.velocity_loop = VelocityLoop(setup.controller, setup.sliding_mode, features,
                                          setup.command_filter_time_constant_s)
        self.leader: LeaderSetpoint | None = None
        self.mode = Mode.FORMATION
        self.armed = True
        self.failsafe: str | None = None
        self.state_stale = False
        self.hold_point: tuple[float, float] | None = None
        self.last_time_s: float | None = None
        self.last_state: Any = None  # the newest state heard: a state_type (UsvStateMsg or UavStateMsg)
        self.broadcast_every = every_ticks(1.0 / setup.broadcast_period_s, setup.control_period_s)
        self.actuator_key = keys.vehicle_key(fleet_id, sysid, keys.ACTUATOR)
        self.position_key = keys.vehicle_key(fleet_id, sysid, keys.POSITION)
        self.telemetry_key = keys.vehicle_key(fleet_id, sysid, keys.TELEMETRY)
        self.ack_key = keys.vehicle_key(fleet_id, sysid, keys.COMMAND_ACK)

    def subscriptions(self, fleet_id: str) -> list[str]:
        """Key expressions this vehicle listens to."""
        return [
            keys.vehicle_key(fleet_id, self.sysid, keys.STATE),
            keys.every_vehicle(fleet_id, keys.POSITION),
            keys.fleet_key(fleet_id, keys.LEADER),
            keys.fleet_key(fleet_id, keys.FENCE),
            keys.vehicle_key(fleet_id, self.sysid, keys.COMMAND),
        ]

    def initialise(self, heard: list[Message]) -> None:
        """Before the first state: take the newest state in ``heard`` (what the physics sent, before any
        state link model acts on it) as the last one heard, as an autopilot's estimator is initialised
        before it flies. From then on the vehicle acts at every tick it is given, whatever its sensor link
        loses or delays, so a lockstep peer never waits for a command or a broadcast that is not coming.
        (A project choice: without it a vehicle whose first states were lost sent nothing, and lockstep
        gave up on it, then raced its next messages.)"""
        if self.last_state is not None:
            return
        for msg in heard:
            if isinstance(msg, self.state_type) and (self.last_state is None or msg.time_s >= self.last_state.time_s):
                self.last_state = msg

    def step(self, inbox: list[Message], now_s: float | None = None) -> list[tuple[str, Message]]:
        """Act on the newest state heard; with ``now_s`` (the tick's sim time), act at ``now_s``
        even when this tick's state sample was lost, on the last one heard (a zero-order hold)."""
        state: Any = None
        acks: list[tuple[str, Message]] = []
        for msg in inbox:
            if isinstance(msg, PositionBroadcast):
                self.guidance.heard(msg.sysid, msg.time_s, msg.x_m, msg.y_m, msg.vx_m_s, msg.vy_m_s)
            elif isinstance(msg, self.state_type):
                if state is None or msg.time_s >= state.time_s:
                    state = msg
            elif isinstance(msg, LeaderSetpoint):
                if self.leader is None or msg.time_s >= self.leader.time_s:
                    self.leader = msg  # a reordered, older setpoint is not taken
            elif isinstance(msg, ObstacleSet):
                self.set_obstacles(msg.centres_m, msg.radii_m)
            elif isinstance(msg, VehicleCommand) and msg.target_sysid == self.sysid:
                result, replies = execute(self, msg)
                acks.append((self.ack_key, CommandAck(self.sysid, msg.command, result, msg.source_sysid,
                                                      target_component=msg.source_component)))
                acks += [(self.ack_key, reply) for reply in replies]
        if state is not None and (self.last_state is None or state.time_s >= self.last_state.time_s):
            self.last_state = state
        if self.last_state is None or (state is None and now_s is None):
            return acks
        t = self.last_state.time_s if now_s is None else now_s
        state = self.last_state if self.last_state.time_s == t else self.state_at(t)
        dt = self.setup.control_period_s if self.last_time_s is None else t - self.last_time_s
        dt = min(dt, self.setup.control_step_max_s)  # a vehicle that fell behind must not overstep its observers
        self.last_time_s = t
        self.state_stale = t - self.last_state.time_s > self.setup.state_max_age_s
        raw, velocity_command, position, velocity = self.control(state, dt)
        if not self.armed or self.mode == Mode.STANDBY or (self.state_stale and not self.flies_blind):
            raw = tuple(0.0 for _ in raw)
        limited = tuple([min(hi, max(lo, v)) for v, lo, hi in zip(raw, self.setup.actuator_lower,
                                                                  self.setup.actuator_upper)])
        self.velocity_loop.saturated = self.setup.anti_windup and limited != raw
        raw = limited
        quantized = quantize_all(raw, self.setup.actuator_steps)
        self.sent(t, quantized)
        out: list[tuple[str, Message]] = [*acks,
            (self.actuator_key, ActuatorCommand(self.sysid, t, quantized)),
            (self.telemetry_key, ControllerTelemetry(self.sysid, t, raw, quantized, velocity_command,
                                                     self.custom_mode)),
        ]
        if is_due(tick_of(t, self.setup.control_period_s), self.broadcast_every):
            step = self.setup.position_step_m
            vstep = self.setup.velocity_step_m_s
            out.append((self.position_key, PositionBroadcast(
                self.sysid, t, quantize(position[0], step), quantize(position[1], step), quantize(position[2], step),
                quantize(velocity[0], vstep), quantize(velocity[1], vstep),
            )))
        return out

    @property
    def flown_mode(self) -> Mode:
        """The mode the vehicle flies: its mode, or HOLD during a failsafe."""
        return Mode.HOLD if self.failsafe else self.mode

    @property
    def custom_mode(self) -> int:
        """:attr:`flown_mode` as the HEARTBEAT's custom_mode (comms.modes: ArduPilot's number)."""
        return custom_mode(self.kind, self.flown_mode)

    def state_at(self, time_s: float) -> Any:
        """The last state heard, taken as the state at ``time_s`` (a zero-order hold; the UAV predicts)."""
        return self.last_state._replace(time_s=time_s)

    def sent(self, time_s: float, command: tuple[float, ...]) -> None:
        """The actuator command sent at ``time_s`` (for a predictor; nothing by default)."""

    def set_obstacles(self, centres_m, radii_m=()) -> None:
        """The circular exclusion zones now in force: centres and their R_olo (none: the scenario's)."""
        self.guidance.obstacles = [tuple(c) for c in centres_m]
        own = [float(r) for r in radii_m] if len(radii_m) == len(centres_m) else []
        default = self.setup.radii.obstacle_lower_m
        self.guidance.obstacle_radii_m = [] if all(r == default for r in own) else own  # the scenario's: one sum

    def apply_setup(self, setup: VehicleSetup) -> None:
        """Take new gains and radii (a parameter changed) from the next step on, keeping every
        controller's state: the guidance's and observer's gains, the radii, the velocity loop's gains;
        the hold reads its gains from the setup."""
        self.setup = setup
        self.guidance.gains = setup.guidance
        self.guidance.radii = setup.radii
        self.guidance.observer.k1_per_s = setup.guidance.observer_k1_per_s
        self.guidance.observer.k2_per_s2 = setup.guidance.observer_k2_per_s2
        self.velocity_loop.set_gains(setup.sliding_mode)

    def arm(self, arm: bool) -> None:
        """Arm or disarm; re-arming restarts the velocity loop's integrators and estimates."""
        if arm and not self.armed:
            self.velocity_loop.reset()
        self.armed = arm

    def velocity_command(self, time_s: float, p: tuple[float, float], v: tuple[float, float],
                         dt_s: float) -> tuple[float, float] | None:
        """The guidance command in FORMATION, the hold command in HOLD or a failsafe."""
        self.guidance.refresh(time_s)
        self.failsafe = self._failsafe_reason(time_s)
        if self.failsafe is None and self.mode == Mode.FORMATION:
            self.hold_point = None
            return self.guidance.step(time_s, p, v, self.leader_at(time_s), dt_s)
        if self.hold_point is None:
            self.hold_point = p
        s = self.setup
        ex, ey = p[0] - self.hold_point[0], p[1] - self.hold_point[1]
        scale = s.hold_gain_per_s
        speed = scale * math.hypot(ex, ey)
        if speed > s.hold_speed_max_m_s:
            scale *= s.hold_speed_max_m_s / speed
        return (-scale * ex, -scale * ey)

    def _failsafe_reason(self, time_s: float) -> str | None:
        if self.state_stale:
            return "state stale"
        pinned = self.setup.role.leader_weight > 0.0
        if pinned and self.leader is not None and time_s - self.leader.time_s > self.setup.leader_timeout_s:
            return "leader lost"
        g = self.guidance
        if not pinned and g.any_stale and g.lost_neighbours and not g.fresh & g.neighbour_ids:
            return "links lost"
        return None

    def leader_at(self, time_s: float) -> LeaderEstimate | None:
        """The last leader setpoint extrapolated to ``time_s`` (constant acceleration)."""
        sp = self.leader
        if sp is None:
            return None
        tau = time_s - sp.time_s
        (px, py), (vx, vy), (ax, ay) = sp.position_m, sp.velocity_m_s, sp.acceleration_m_s2
        return LeaderEstimate(
            (px + vx * tau + 0.5 * ax * tau * tau, py + vy * tau + 0.5 * ay * tau * tau),
            (vx + ax * tau, vy + ay * tau),
        )

    def control(self, state: Any, dt_s: float) -> tuple[
        tuple[float, ...], tuple[float, float], tuple[float, float, float], tuple[float, float]
    ]:
        """(raw actuator command, velocity command, own controlled point, its horizontal velocity)."""
        raise NotImplementedError
