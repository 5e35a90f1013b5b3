"""The physics node: owns the clock, integrates every vehicle, publishes states.

Each :meth:`step` applies the newest actuator command of each vehicle (an
actuator with no new command holds its last one, and the miss is counted),
saturates it to the actuator limits, integrates one control period in
``substeps`` RK4 steps, and returns the state messages stamped with the new time.
The vehicles of a kind that share their plant parameters and disturbance are
stepped together (:class:`PlantBatch`): their states and held commands are rows
of two arrays, and one compiled call steps them all, vehicle by vehicle with
the same equations (a call per vehicle cost more than the step itself).

Bad commands, the last line of defence behind the wire's checks: a finite
value beyond its actuator's limits is saturated to the limit (as an actuator
does; counted in ``saturated_commands``); a command with the wrong number of
channels or a value that is not finite is refused, the actuator holds its last
command (counted in ``rejected_commands``, and as a miss); a command for a
vehicle the physics does not have is ignored (``Physics.unknown_commands``).

A dead controller: an actuator that has had no new command for
``actuator_timeout_s`` of sim time goes to its idle command (the one it
started with: zero thrust and moment), as an ESC or thruster driver does on
signal loss, until commands come again; counted in ``actuator_timeouts``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from comms import keys
from comms.frames import wrap_angle_rad
from comms.messages import ActuatorCommand, Message, UavStateMsg, UsvStateMsg
from sim.disturbances import zero
from sim.uav import UavParams, UavState, uav_rk4_steps
from sim.usv import UsvParams, UsvState, usv_rk4_steps

_STEPPERS = {"usv": usv_rk4_steps, "uav": uav_rk4_steps}
_DISTURBANCE_DIMS = {"usv": 2, "uav": 3}


@dataclass(frozen=True, slots=True)
class ActuatorLimits:
    lower: tuple[float, ...]
    upper: tuple[float, ...]

    def clamp(self, values: tuple[float, ...]) -> tuple[float, ...]:
        return tuple([min(hi, max(lo, v)) for v, lo, hi in zip(values, self.lower, self.upper)])


class SimVehicle:
    """One simulated vehicle: its state, plant parameters, actuator limits and held command.

    ``state`` and the held command are arrays that a :class:`PlantBatch` turns into rows of its own
    (views), so both are written in place, never rebound."""

    def __init__(self, sysid: int, kind: str, state: tuple, params: UsvParams | UavParams,
                 limits: ActuatorLimits, command: tuple[float, ...], key: str,
                 disturbance: Callable[[float], np.ndarray] | None = None) -> None:
        self.sysid = sysid
        self.kind = kind
        self.state = np.array(state, dtype=np.float64)
        self.params = params
        self.packed_params = params.packed()
        self.limits = limits
        self.command = tuple(command)
        self.idle_command = self.command
        self._command_array = np.array(self.command, dtype=np.float64)
        self.key = key
        self.disturbance = disturbance if disturbance is not None else zero(_DISTURBANCE_DIMS[kind])
        self.fresh = False
        self.missed_commands = 0
        self.saturated_commands = 0
        self.rejected_commands = 0
        self.last_command_s = 0.0
        self.timed_out = False
        self.actuator_timeouts = 0

    def hold(self, command: tuple[float, ...]) -> bool:
        """Saturate and hold a new actuator command; False (and the last one kept) if it is refused:
        a channel count other than this vehicle's, or a value that is not finite."""
        if len(command) != len(self.command):
            self.rejected_commands += 1
            return False
        for value in command:
            if not math.isfinite(value):
                self.rejected_commands += 1
                return False
        clamped = self.limits.clamp(command)
        if clamped != tuple(command):
            self.saturated_commands += 1
        self._set(clamped)
        return True

    def _set(self, command: tuple[float, ...]) -> None:
        self.command = command
        self._command_array[:] = command

    def check_timeout(self, now_s: float, timeout_s: float) -> None:
        """Go idle once no command has come for ``timeout_s`` (once per silence)."""
        if not self.timed_out and now_s - self.last_command_s >= timeout_s:
            self.timed_out = True
            self.actuator_timeouts += 1
            self._set(self.idle_command)

    def named_state(self) -> UsvState | UavState:
        values = self.state.tolist()
        return UsvState(*values) if self.kind == "usv" else UavState(*values)


class PlantBatch:
    """Vehicles of one kind with the same plant parameters and disturbance, stepped by one compiled call.

    Takes over each member's ``state`` and held command as a row of its own arrays (the members keep
    views of their rows)."""

    def __init__(self, members: list[SimVehicle]) -> None:
        first = members[0]
        self.members = members
        self.stepper = _STEPPERS[first.kind]
        self.disturbance = first.disturbance
        self.params = first.packed_params
        self.states = np.array([v.state for v in members], dtype=np.float64)
        self.commands = np.array([v._command_array for v in members], dtype=np.float64)
        for row, v in enumerate(members):
            v.state = self.states[row]
            v._command_array = self.commands[row]

    @staticmethod
    def key(v: SimVehicle) -> tuple:
        """What vehicles must share to be stepped together."""
        return (v.kind, id(v.disturbance), tuple(v.packed_params.tolist()))

    def warm_up(self, t_s: float) -> None:
        """Run the stepper once on copies of the states (loads it from numba's cache)."""
        w = self.disturbance(t_s)
        self.stepper(t_s, self.states.copy(), self.commands, w, w, w, self.params, 0.0)

    def advance(self, t_s: float, dt_s: float) -> None:
        """One RK4 step of every member with its held command and the disturbance sampled where RK4 needs it."""
        w = self.disturbance
        self.stepper(t_s, self.states, self.commands, w(t_s), w(t_s + 0.5 * dt_s), w(t_s + dt_s), self.params, dt_s)


def plant_batches(vehicles: list[SimVehicle]) -> list[PlantBatch]:
    """The vehicles grouped by :meth:`PlantBatch.key`, in the order each group first appears."""
    groups: dict[tuple, list[SimVehicle]] = {}
    for v in vehicles:
        groups.setdefault(PlantBatch.key(v), []).append(v)
    return [PlantBatch(members) for members in groups.values()]


class Physics:
    def __init__(self, vehicles: list[SimVehicle], dt_s: float, substeps: int, fleet_id: str, t0_s: float = 0.0,
                 actuator_timeout_s: float | None = None) -> None:
        self.vehicles = {v.sysid: v for v in vehicles}
        self.batches = plant_batches(vehicles)
        self.actuator_timeout_s = actuator_timeout_s
        for v in vehicles:
            v.last_command_s = t0_s  # the initial command counts as given at the start
        self.dt_s = dt_s
        self.substeps = substeps
        self.time_s = t0_s
        self.tick = 0
        self.fleet_id = fleet_id
        self.unknown_commands = 0

    def warm_up(self) -> None:
        """Load the compiled kernels (from numba's cache) before the clock starts."""
        for batch in self.batches:
            batch.warm_up(self.time_s)

    def actuator_timeouts(self) -> dict[str, int]:
        """Per sysid (as text, for JSON): how often its actuators went idle for want of a command."""
        return {str(s): v.actuator_timeouts for s, v in self.vehicles.items()}

    def subscriptions(self) -> list[str]:
        return [keys.every_vehicle(self.fleet_id, keys.ACTUATOR)]

    def states(self) -> list[tuple[str, Message]]:
        """State messages of every vehicle at the current time."""
        return [(v.key, _state_message(v, self.time_s)) for v in self.vehicles.values()]

    def step(self, inbox: list[Message]) -> list[tuple[str, Message]]:
        for msg in inbox:
            if isinstance(msg, ActuatorCommand):
                v = self.vehicles.get(msg.sysid)
                if v is None:
                    self.unknown_commands += 1
                elif v.hold(msg.values):
                    v.fresh, v.timed_out, v.last_command_s = True, False, self.time_s
        h = self.dt_s / self.substeps
        for v in self.vehicles.values():
            if not v.fresh:
                v.missed_commands += 1
                if self.actuator_timeout_s is not None:
                    v.check_timeout(self.time_s, self.actuator_timeout_s)
            v.fresh = False
        for k in range(self.substeps):
            for batch in self.batches:
                batch.advance(self.time_s + k * h, h)
        self.tick += 1
        self.time_s = self.tick * self.dt_s
        return self.states()


def _state_message(v: SimVehicle, t_s: float) -> Message:
    s = v.state.tolist()
    if v.kind == "usv":
        return UsvStateMsg(v.sysid, t_s, s[0], s[1], wrap_angle_rad(s[2]), s[3], s[4], s[5])
    return UavStateMsg(v.sysid, t_s, (s[0], s[1], s[2]), (s[3], s[4], s[5]), (s[6], s[7], s[8]), (s[9], s[10], s[11]))


def initial_usv_state(x_m: float, y_m: float, yaw_rad: float) -> UsvState:
    return UsvState(x_m, y_m, yaw_rad, 0.0, 0.0, 0.0)


def initial_uav_state(x_m: float, y_m: float, z_m: float, yaw_rad: float) -> UavState:
    return UavState(x_m, y_m, z_m, 0.0, 0.0, 0.0, 0.0, 0.0, yaw_rad, 0.0, 0.0, 0.0)
