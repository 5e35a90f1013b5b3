"""Records one sample per control tick from the messages on the bus.

It listens to the physics states and the vehicles' telemetry, and computes the
formation error against the GCS's own leader trajectory, with the offsets read
as the vehicles read them (scenario.offsets: the world frame, or turned by the
leader's heading). Arrays follow docs/run-folder.md.
"""

from __future__ import annotations

import math
from array import array
from dataclasses import dataclass

import numpy as np

from comms import keys
from comms.frames import hand_point_kinematics
from comms.messages import ControllerTelemetry, Message, UavStateMsg, UsvStateMsg
from gcs.leader import Trajectory
from scenario.offsets import WORLD, OffsetFrame

CHANNELS = 4
USV_CHANNELS = ("surge_force_n", "yaw_moment_n_m", "", "")
UAV_CHANNELS = ("thrust_n", "roll_torque_n_m", "pitch_torque_n_m", "yaw_torque_n_m")
POSE_SLOTS = 10  # controlled point x, y, z; hull x, y; yaw; point velocity x, y; roll, pitch
_NO_CHANNELS = (math.nan,) * CHANNELS
_NO_VELOCITY = (math.nan, math.nan)


@dataclass(frozen=True, slots=True)
class RecordedVehicle:
    name: str
    kind: str
    sysid: int
    offset_m: tuple[float, float]


class Recorder:
    def __init__(self, vehicles: list[RecordedVehicle], leader: Trajectory, hand_point_distance_m: float,
                 fleet_id: str, telemetry_max_age_s: float = math.inf, offset_frame: str = WORLD,
                 heading_speed_min_m_s: float = 0.05) -> None:
        """A vehicle's last telemetry stands for the ticks it computed nothing (its commands are held by the
        actuators) until it is ``telemetry_max_age_s`` old: from then on (a dead controller, whose actuators
        have gone idle) the vehicle's command is NaN and its mode -1."""
        self.vehicles = vehicles
        self.telemetry_max_age_s = telemetry_max_age_s
        self.index = {v.sysid: i for i, v in enumerate(vehicles)}
        self.leader = leader
        self.hand_point_distance_m = hand_point_distance_m
        self.fleet_id = fleet_id
        # One sample's numbers go into flat typed arrays, not Python objects: a long run keeps no per-tick
        # containers alive for the cyclic GC to walk again and again (a 200-vessel run spent 17 % of its
        # time collecting when the recorder kept its rows as tuples and the telemetry messages).
        self._t_s = array("d")
        self._leader_m = array("d")
        self._heading_rad = array("d")
        self._poses = array("d")
        self._command = array("d")
        self._quantized = array("d")
        self._velocity_command = array("d")
        self._mode = array("h")
        self._states: dict[int, Message] = {}
        self._telemetry: dict[int, ControllerTelemetry] = {}
        self._offsets = OffsetFrame(offset_frame, heading_speed_min_m_s)

    def subscriptions(self) -> list[str]:
        return [keys.every_vehicle(self.fleet_id, keys.STATE), keys.every_vehicle(self.fleet_id, keys.TELEMETRY)]

    def sample(self, time_s: float, inbox: list[Message]) -> None:
        """File the messages and take one sample at ``time_s``."""
        for msg in inbox:
            if isinstance(msg, ControllerTelemetry):
                self._telemetry[msg.sysid] = msg
            elif isinstance(msg, (UsvStateMsg, UavStateMsg)):
                self._states[msg.sysid] = msg
        setpoint = self.leader.sample(time_s)
        leader = setpoint.position_m
        self._offsets.follow(setpoint.velocity_m_s)
        self._t_s.append(time_s)
        self._leader_m.extend(leader)
        self._heading_rad.append(self._offsets.heading_rad)
        for v in self.vehicles:
            self._poses.extend(self._pose(self._states.get(v.sysid)))
            tel = self._telemetry.get(v.sysid)
            if tel is not None and time_s - tel.time_s > self.telemetry_max_age_s:
                tel = None
            self._file_telemetry(tel)

    def _file_telemetry(self, tel: ControllerTelemetry | None) -> None:
        """One vehicle's command channels (NaN past its own, and all NaN with no telemetry) and mode."""
        if tel is None:
            self._command.extend(_NO_CHANNELS)
            self._quantized.extend(_NO_CHANNELS)
            self._velocity_command.extend(_NO_VELOCITY)
            self._mode.append(-1)
            return
        _file_channels(self._command, tel.command_raw, tel.sysid)
        _file_channels(self._quantized, tel.command_quantized, tel.sysid)
        self._velocity_command.extend(tel.velocity_command_m_s)
        self._mode.append(tel.mode)

    def _pose(self, st: Message | None) -> tuple:
        if isinstance(st, UsvStateMsg):
            px, py, vx, vy = hand_point_kinematics(st.x_m, st.y_m, st.yaw_rad, st.surge_m_s, st.sway_m_s,
                                                   st.yaw_rate_rad_s, self.hand_point_distance_m)
            return (px, py, 0.0, st.x_m, st.y_m, st.yaw_rad, vx, vy, 0.0, 0.0)
        if isinstance(st, UavStateMsg):
            x, y, z = st.position_m
            roll, pitch, yaw = st.attitude_rad
            return (x, y, z, x, y, yaw, st.velocity_m_s[0], st.velocity_m_s[1], roll, pitch)
        return (math.nan,) * POSE_SLOTS

    def arrays(self) -> dict[str, np.ndarray]:
        """The trajectory arrays of docs/run-folder.md (without scenario constants)."""
        t = np.array(self._t_s, dtype=float)
        shape = (len(t), len(self.vehicles))
        leader = np.array(self._leader_m, dtype=float).reshape(-1, 2)
        poses = np.array(self._poses, dtype=float).reshape(*shape, POSE_SLOTS)
        raw = np.array(self._command, dtype=float).reshape(*shape, CHANNELS)
        quant = np.array(self._quantized, dtype=float).reshape(*shape, CHANNELS)
        vcmd = np.array(self._velocity_command, dtype=float).reshape(*shape, 2)
        mode = np.array(self._mode, dtype=np.int16).reshape(shape)
        offsets = np.array([v.offset_m for v in self.vehicles])
        if self._offsets.turns:
            heading = np.array(self._heading_rad, dtype=float)
            c, s = np.cos(heading)[:, None], np.sin(heading)[:, None]
            turned = np.stack([c * offsets[None, :, 0] - s * offsets[None, :, 1],
                               s * offsets[None, :, 0] + c * offsets[None, :, 1]], axis=2)
            err_xy = poses[:, :, 0:2] - turned - leader[:, None, :]
        else:
            err_xy = poses[:, :, 0:2] - offsets[None, :, :] - leader[:, None, :]
        return {
            "t_s": t,
            "vehicle_ids": np.array([v.name for v in self.vehicles]),
            "vehicle_kinds": np.array([v.kind for v in self.vehicles]),
            "position_m": poses[:, :, 0:3],
            "hull_position_m": poses[:, :, 3:5],
            "yaw_rad": poses[:, :, 5],
            "attitude_rad": poses[:, :, [8, 9, 5]],
            "velocity_m_s": poses[:, :, 6:8],
            "velocity_command_m_s": vcmd,
            "formation_error_xy_m": err_xy,
            "formation_error_m": np.linalg.norm(err_xy, axis=2),
            "leader_position_m": leader,
            "command": raw,
            "command_quantized": quant,
            "mode": mode,
            "command_channels": np.array([UAV_CHANNELS if v.kind == "uav" else USV_CHANNELS for v in self.vehicles]),
        }


def _file_channels(into: array, values: tuple[float, ...], sysid: int) -> None:
    """``values`` and NaN up to CHANNELS."""
    if len(values) > CHANNELS:
        raise ValueError(f"vehicle {sysid} sent {len(values)} command channels; the recorder keeps {CHANNELS}")
    into.extend(values)
    into.extend(_NO_CHANNELS[len(values):])
