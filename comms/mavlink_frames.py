"""How each fleet message maps onto MAVLink fields, and the frame conversions that takes.

The private half of comms/mavlink_codec.py (which holds the framing and the public
API); nothing else in the project imports this module, and nothing else sees NED.

Mapping (ENU (x, y, z) -> NED (north, east, down) = (y, x, -z)):

=================== ============================= ==============================================
message             MAVLink message               fields
=================== ============================= ==============================================
UsvStateMsg         ODOMETRY (physics -> vehicle) frame_id LOCAL_NED, child_frame_id BODY_FRD;
                                                  x, y, z = y, x, 0; q = yaw rotation by
                                                  pi/2 - yaw; vx, vy, vz = surge, -sway, 0;
                                                  roll/pitch speed 0, yawspeed = -yaw rate
UavStateMsg         ODOMETRY (physics -> vehicle) x, y, z = y, x, -z; q of the NED/FRD ZYX
                                                  angles (roll, -pitch, pi/2 - yaw); vx, vy, vz
                                                  = earth velocity rotated into body FRD;
                                                  roll/pitch/yawspeed = body FRD angular
                                                  velocity of the Euler-angle rates
ActuatorCommand     HIL_ACTUATOR_CONTROLS         controls[0..n) = values (N, N m), rest 0;
                                                  flags bits 8-15 = n; mode = armed | HIL
PositionBroadcast   LOCAL_POSITION_NED            x, y, z = y, x, -z; vx, vy = vy, vx; vz = NaN
LeaderSetpoint      SET_POSITION_TARGET_LOCAL_NED LOCAL_NED, target 0/0 (broadcast), type_mask
                                                  YAW_IGNORE | YAW_RATE_IGNORE; z, vz, afz = 0
ControllerTelemetry DEBUG_FLOAT_ARRAY             name "ctrl", array_id 1, data = [n_raw, n_q,
                                                  raw..., quantized..., v_north, v_east, mode], rest 0
ObstacleSet         MISSION_ITEM_INT, one a zone  see :func:`fence_items` (mission protocol)
=================== ============================= ==============================================

Departures from the fields' conventions, on purpose:

* HIL_ACTUATOR_CONTROLS ``controls`` are documented as normalised -1..1 with a
  channel map set by the simulated hardware. Here they are the physical values
  the vehicle commands, in the plant's own channel convention (USV: surge force
  N, yaw moment N m counter-clockwise from above; UAV: thrust N, roll, pitch,
  yaw torques N m about body FLU), because the paper's input quantization acts
  on those: a quantized force of k * 0.2 N must reach the plant as that force,
  which no normalisation to -1..1 would keep exact. The channel count goes in
  the ``flags`` bits 8-15, which the dialect leaves undefined (only bit 0,
  LOCKSTEP, is), so that a command whose last channels are 0 keeps its length.
* DEBUG_FLOAT_ARRAY is free-form by definition; the layout above is ours.
* LOCAL_POSITION_NED ``vz`` is NaN: a position broadcast has no vertical speed.
* ODOMETRY covariances are "unknown" (first element NaN, as the field asks),
  estimator_type UNKNOWN: the physics sends its state, not an estimate.

Frames. Scenario (the rest of the project): earth ENU (x east, y north, z up), yaw
from +x (east) towards +y (north), counter-clockwise seen from above; body FLU
(forward, left, up); attitude as ZYX Euler angles, R_enu_flu = Rz(yaw) Ry(pitch) Rx(roll).

MAVLink: earth local NED (north, east, down), body FRD (forward, right, down),
R_ned_frd = Rz(yaw) Ry(pitch) Rx(roll) with the NED/FRD angles.

The two are related by fixed axis permutations,

    R_ned_frd = T_ned_enu R_enu_flu T_flu_frd,
    T_ned_enu = [[0, 1, 0], [1, 0, 0], [0, 0, -1]] = Rx(pi) Rz(-pi/2),
    T_flu_frd = diag(1, -1, -1) = Rx(pi),

and conjugating Rz(a) and Ry(b) by Rx(pi) negates their angles, so
R_ned_frd = Rz(pi/2 - yaw) Ry(-pitch) Rx(roll): roll is kept, pitch negated,
yaw_ned = pi/2 - yaw_enu. Rates follow: Euler-angle rates (roll, -pitch, -yaw);
body rates about (forward, right, down) are (p, -q, -r). Every map here is its
own inverse. tests/test_mavlink_codec.py checks them against rotation matrices.

Quaternions are (w, x, y, z), as MAVLink's ``q`` fields; the functions that read
one accept any non-zero scale (a float32 quaternion is not exactly unit).
"""

from __future__ import annotations

import math
import operator
import struct
from collections.abc import Callable
from typing import Any, NamedTuple

from pymavlink.dialects.v20 import common as mavlink2

from comms.frames import wrap_angle_rad
from comms.messages import (
    ActuatorCommand,
    ControllerTelemetry,
    LeaderSetpoint,
    Message,
    PositionBroadcast,
    UavStateMsg,
    UsvStateMsg,
)

HALF_PI = 0.5 * math.pi

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]
Mat3 = tuple[Vec3, Vec3, Vec3]


def enu_to_ned(x_east: float, y_north: float, z_up: float) -> Vec3:
    """(north, east, down) of an ENU vector: a permutation and one sign, exact in floating point."""
    return (y_north, x_east, -z_up)


def ned_to_enu(north: float, east: float, down: float) -> Vec3:
    """(x east, y north, z up) of a NED vector (the inverse of :func:`enu_to_ned`)."""
    return (east, north, -down)


def flu_to_frd(forward: float, left: float, up: float) -> Vec3:
    """(forward, right, down) of an FLU vector; also maps FLU body rates to FRD ones."""
    return (forward, -left, -up)


def frd_to_flu(forward: float, right: float, down: float) -> Vec3:
    """(forward, left, up) of an FRD vector (the inverse of :func:`flu_to_frd`)."""
    return (forward, -right, -down)


def yaw_enu_to_ned(yaw_enu_rad: float) -> float:
    """Heading from north towards east of a yaw from east towards north, in [-pi, pi)."""
    return wrap_angle_rad(HALF_PI - yaw_enu_rad)


def yaw_ned_to_enu(yaw_ned_rad: float) -> float:
    """Yaw from east towards north of a heading from north towards east, in [-pi, pi)."""
    return wrap_angle_rad(HALF_PI - yaw_ned_rad)


def _wrapped(angle_rad: float) -> float:
    """``angle_rad`` itself when already in [-pi, pi) (wrap_angle_rad would round it), else wrapped."""
    return angle_rad if -math.pi <= angle_rad < math.pi else wrap_angle_rad(angle_rad)


def euler_enu_to_ned(roll_rad: float, pitch_rad: float, yaw_rad: float) -> Vec3:
    """NED/FRD ZYX angles of the ENU/FLU ZYX angles: (roll, -pitch, pi/2 - yaw), roll and yaw in [-pi, pi)."""
    return (_wrapped(roll_rad), -pitch_rad, yaw_enu_to_ned(yaw_rad))


def euler_ned_to_enu(roll_rad: float, pitch_rad: float, yaw_rad: float) -> Vec3:
    """ENU/FLU ZYX angles of the NED/FRD ZYX angles (the inverse of :func:`euler_enu_to_ned`)."""
    return (_wrapped(roll_rad), -pitch_rad, yaw_ned_to_enu(yaw_rad))


def euler_rates_enu_to_ned(roll_rate: float, pitch_rate: float, yaw_rate: float) -> Vec3:
    """NED/FRD Euler-angle rates of ENU/FLU ones (its own inverse)."""
    return (roll_rate, -pitch_rate, -yaw_rate)


def quaternion_from_euler(roll_rad: float, pitch_rad: float, yaw_rad: float) -> Quat:
    """Unit quaternion (w, x, y, z) of Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr = math.cos(0.5 * roll_rad), math.sin(0.5 * roll_rad)
    cp, sp = math.cos(0.5 * pitch_rad), math.sin(0.5 * pitch_rad)
    cy, sy = math.cos(0.5 * yaw_rad), math.sin(0.5 * yaw_rad)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


def euler_from_quaternion(w: float, x: float, y: float, z: float) -> Vec3:
    """ZYX (roll, pitch, yaw) of a quaternion of any non-zero scale; pitch in [-pi/2, pi/2].

    Every argument below is homogeneous of degree 2 in q, so no normalisation is
    needed; pitch is taken with atan2 against cos(pitch) = |(R00, R10)|, which
    stays accurate near +-pi/2 where asin would not. Raises ZeroDivisionError for q = 0.
    """
    ww, xx, yy, zz = w * w, x * x, y * y, z * z
    if ww + xx + yy + zz == 0.0:
        raise ZeroDivisionError("zero quaternion")
    r00 = ww + xx - yy - zz
    r10 = 2.0 * (x * y + w * z)
    return (
        math.atan2(2.0 * (w * x + y * z), ww + zz - xx - yy),
        math.atan2(2.0 * (w * y - x * z), math.hypot(r00, r10)),
        math.atan2(r10, r00),
    )


def rotation_from_quaternion(w: float, x: float, y: float, z: float) -> Mat3:
    """Rotation matrix (rows) of a quaternion of any non-zero scale: orthogonal to rounding."""
    s = 2.0 / (w * w + x * x + y * y + z * z)
    xx, yy, zz = s * x * x, s * y * y, s * z * z
    xy, xz, yz = s * x * y, s * x * z, s * y * z
    wx, wy, wz = s * w * x, s * w * y, s * w * z
    return (
        (1.0 - yy - zz, xy - wz, xz + wy),
        (xy + wz, 1.0 - xx - zz, yz - wx),
        (xz - wy, yz + wx, 1.0 - xx - yy),
    )


def rotate(r: Mat3, v: Vec3) -> Vec3:
    """R v."""
    a, b, c = r
    return (a[0] * v[0] + a[1] * v[1] + a[2] * v[2],
            b[0] * v[0] + b[1] * v[1] + b[2] * v[2],
            c[0] * v[0] + c[1] * v[1] + c[2] * v[2])


def rotate_transposed(r: Mat3, v: Vec3) -> Vec3:
    """R^T v."""
    a, b, c = r
    return (a[0] * v[0] + b[0] * v[1] + c[0] * v[2],
            a[1] * v[0] + b[1] * v[1] + c[1] * v[2],
            a[2] * v[0] + b[2] * v[1] + c[2] * v[2])


def body_rates_from_euler_rates(roll_rad: float, pitch_rad: float,
                                roll_rate: float, pitch_rate: float, yaw_rate: float) -> Vec3:
    """Body angular velocity (p, q, r) of ZYX Euler-angle rates (same form in ENU/FLU and NED/FRD)."""
    cr, sr = math.cos(roll_rad), math.sin(roll_rad)
    cp, sp = math.cos(pitch_rad), math.sin(pitch_rad)
    return (
        roll_rate - sp * yaw_rate,
        cr * pitch_rate + sr * cp * yaw_rate,
        -sr * pitch_rate + cr * cp * yaw_rate,
    )


def euler_rates_from_body_rates(roll_rad: float, pitch_rad: float, p: float, q: float, r: float) -> Vec3:
    """ZYX Euler-angle rates of a body angular velocity; singular at pitch = +-pi/2 (divides by cos pitch)."""
    cr, sr = math.cos(roll_rad), math.sin(roll_rad)
    cp, sp = math.cos(pitch_rad), math.sin(pitch_rad)
    a = (sr * q + cr * r) / cp
    return (p + sp * a, cr * q - sr * r, a)


# --- messages <-> MAVLink field values -----------------------------------------------------------

MAX_ACTUATOR_CHANNELS = 16
TELEMETRY_NAME = "ctrl"
TELEMETRY_ARRAY_ID = 1
TELEMETRY_CAPACITY = 58 - 5  # DEBUG_FLOAT_ARRAY data[58] less two counts, two velocity components, the mode
LEADER_TYPE_MASK = mavlink2.POSITION_TARGET_TYPEMASK_YAW_IGNORE | mavlink2.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
ACTUATOR_MODE = mavlink2.MAV_MODE_FLAG_SAFETY_ARMED | mavlink2.MAV_MODE_FLAG_HIL_ENABLED
MIN_COS_PITCH = 1e-4  # a UAV pitch up to pi/2 - 1e-4 rad travels

_LOCAL_NED = mavlink2.MAV_FRAME_LOCAL_NED
_BODY_FRD = mavlink2.MAV_FRAME_BODY_FRD
_LEADER_USED_BITS = 0x3FF  # position, velocity, acceleration ignore bits and FORCE_SET must be clear
_NAN = math.nan
_COVARIANCES_UNKNOWN = (_NAN,) + (0.0,) * 20 + (_NAN,) + (0.0,) * 20
_TELEMETRY_NAME_B = TELEMETRY_NAME.encode()
_F4 = struct.Struct("<4f")


class CodecError(ValueError):
    """A frame that is not a valid fleet message, or a message that cannot be framed."""


class Wire(NamedTuple):
    """What framing needs of one MAVLink message type."""

    msgid: int
    name: str
    crc_extra: bytes
    layout: struct.Struct  # the payload in wire (size-sorted) order, extensions included


def _wire(cls: Any) -> Wire:
    return Wire(cls.id, cls.msgname, bytes((cls.crc_extra,)), cls.unpacker)


ODOMETRY = _wire(mavlink2.MAVLink_odometry_message)
HIL_ACTUATOR_CONTROLS = _wire(mavlink2.MAVLink_hil_actuator_controls_message)
LOCAL_POSITION_NED = _wire(mavlink2.MAVLink_local_position_ned_message)
SET_POSITION_TARGET_LOCAL_NED = _wire(mavlink2.MAVLink_set_position_target_local_ned_message)
DEBUG_FLOAT_ARRAY = _wire(mavlink2.MAVLink_debug_float_array_message)


def _usec(time_s: float) -> int:
    t = round(time_s * 1e6)
    if not 0 <= t < 1 << 64:
        raise CodecError(f"time {time_s!r} s does not fit a uint64 count of microseconds")
    return t


def _msec(time_s: float) -> int:
    t = round(time_s * 1e3)
    if not 0 <= t < 1 << 32:
        raise CodecError(f"time {time_s!r} s does not fit a uint32 count of milliseconds")
    return t


def valid_id(value: Any, what: str) -> int:
    """A MAVLink system or component id (1..255, any integer type), as an int, or CodecError."""
    try:
        ident = operator.index(value)
    except TypeError:
        ident = 0
    if isinstance(value, bool) or not 1 <= ident <= 255:
        raise CodecError(f"{what} {value!r} is not a MAVLink id (1..255)")
    return ident


def _attitude(q: tuple) -> tuple[float, float, float, Mat3]:
    """NED/FRD (roll, pitch, yaw) and R_ned_frd of a float32 quaternion: the same on both sides of the wire."""
    roll, pitch, yaw = euler_from_quaternion(*q)
    if math.cos(pitch) < MIN_COS_PITCH:
        raise CodecError(f"pitch {pitch!r} rad is within {MIN_COS_PITCH} rad of +-pi/2, where "
                         "Euler-angle rates do not follow from body rates")
    return roll, pitch, yaw, rotation_from_quaternion(*q)


# Each _to_* returns (wire, source system of the frame, field values in wire order); each _from_*
# takes those values, the frame's source system (a vehicle's own messages: its sysid) and decode's
# sysid and state_type arguments (used by ODOMETRY only). The _to_* and _carry_* take the message as
# Any: compiled (comms/native.py), a read of a typed field checks the field's type, and a message may
# carry its id as any integer type (numpy's too), as the interpreted codec has always taken.


def _to_usv(source_system: int, m: Any) -> tuple[Wire, int, tuple]:
    valid_id(m.sysid, "UsvStateMsg.sysid")  # not on the wire, but the receiver must be able to name it
    half = 0.5 * yaw_enu_to_ned(m.yaw_rad)
    return ODOMETRY, source_system, (
        _usec(m.time_s), m.y_m, m.x_m, 0.0,
        math.cos(half), 0.0, 0.0, math.sin(half),
        m.surge_m_s, -m.sway_m_s, 0.0,
        0.0, 0.0, -m.yaw_rate_rad_s,
        *_COVARIANCES_UNKNOWN, _LOCAL_NED, _BODY_FRD, 0, mavlink2.MAV_ESTIMATOR_TYPE_UNKNOWN, 0)


def _to_uav(source_system: int, m: Any) -> tuple[Wire, int, tuple]:
    valid_id(m.sysid, "UavStateMsg.sysid")
    x, y, z = m.position_m
    vx, vy, vz = m.velocity_m_s
    # Rotate with the float32 quaternion the receiver will hold, so that it rotates back exactly.
    q = _F4.unpack(_F4.pack(*quaternion_from_euler(*euler_enu_to_ned(*m.attitude_rad))))
    roll, pitch, _, r_ned_frd = _attitude(q)
    v_frd = rotate_transposed(r_ned_frd, enu_to_ned(vx, vy, vz))
    w_frd = body_rates_from_euler_rates(roll, pitch, *euler_rates_enu_to_ned(*m.attitude_rate_rad_s))
    return ODOMETRY, source_system, (
        _usec(m.time_s), y, x, -z, *q, *v_frd, *w_frd,
        *_COVARIANCES_UNKNOWN, _LOCAL_NED, _BODY_FRD, 0, mavlink2.MAV_ESTIMATOR_TYPE_UNKNOWN, 0)


def _from_odometry(v: tuple, src: int, sysid: Any, state_type: Any) -> Message:
    if v[56] != _LOCAL_NED or v[57] != _BODY_FRD:
        raise CodecError(f"ODOMETRY in frames {v[56]}/{v[57]}, expected LOCAL_NED/BODY_FRD")
    if state_type is not UsvStateMsg and state_type is not UavStateMsg:
        raise CodecError("an ODOMETRY frame needs state_type=UsvStateMsg or UavStateMsg (the vehicle's kind)")
    if sysid is None:
        raise CodecError("an ODOMETRY frame does not carry the vehicle's sysid: pass sysid= from the key")
    sysid = valid_id(sysid, "sysid")
    if state_type is UsvStateMsg:
        _, _, yaw = euler_from_quaternion(*v[4:8])
        return UsvStateMsg(sysid=sysid, time_s=v[0] / 1e6, x_m=v[2], y_m=v[1], yaw_rad=yaw_ned_to_enu(yaw),
                           surge_m_s=v[8], sway_m_s=-v[9], yaw_rate_rad_s=-v[13])
    roll, pitch, yaw, r_ned_frd = _attitude(v[4:8])
    return UavStateMsg(sysid=sysid, time_s=v[0] / 1e6,
                       position_m=ned_to_enu(*v[1:4]),
                       velocity_m_s=ned_to_enu(*rotate(r_ned_frd, v[8:11])),
                       attitude_rad=euler_ned_to_enu(roll, pitch, yaw),
                       attitude_rate_rad_s=euler_rates_enu_to_ned(*euler_rates_from_body_rates(roll, pitch, *v[11:14])))


def _to_actuators(source_system: int, m: Any) -> tuple[Wire, int, tuple]:
    values = tuple(m.values)
    n = len(values)
    if n > MAX_ACTUATOR_CHANNELS:
        raise CodecError(f"{n} actuator values, HIL_ACTUATOR_CONTROLS carries {MAX_ACTUATOR_CHANNELS}")
    return HIL_ACTUATOR_CONTROLS, valid_id(m.sysid, "ActuatorCommand.sysid"), (
        _usec(m.time_s), n << 8, *values, *(0.0,) * (MAX_ACTUATOR_CHANNELS - n), ACTUATOR_MODE)


def _from_actuators(v: tuple, src: int, sysid: Any, state_type: Any) -> Message:
    n = (v[1] >> 8) & 0xFF
    if n > MAX_ACTUATOR_CHANNELS:
        raise CodecError(f"HIL_ACTUATOR_CONTROLS announces {n} channels, it has {MAX_ACTUATOR_CHANNELS}")
    return ActuatorCommand(sysid=src, time_s=v[0] / 1e6, values=tuple(v[2:2 + n]))


def _to_position(source_system: int, m: Any) -> tuple[Wire, int, tuple]:
    return LOCAL_POSITION_NED, valid_id(m.sysid, "PositionBroadcast.sysid"), (
        _msec(m.time_s), *enu_to_ned(m.x_m, m.y_m, m.z_m), m.vy_m_s, m.vx_m_s, _NAN)


def _from_position(v: tuple, src: int, sysid: Any, state_type: Any) -> Message:
    x, y, z = ned_to_enu(*v[1:4])
    return PositionBroadcast(sysid=src, time_s=v[0] / 1e3, x_m=x, y_m=y, z_m=z,
                             vx_m_s=v[5], vy_m_s=v[4])


def _to_setpoint(source_system: int, m: Any) -> tuple[Wire, int, tuple]:
    (px, py), (vx, vy), (ax, ay) = m.position_m, m.velocity_m_s, m.acceleration_m_s2
    return SET_POSITION_TARGET_LOCAL_NED, source_system, (
        _msec(m.time_s), py, px, 0.0, vy, vx, 0.0, ay, ax, 0.0, 0.0, 0.0,
        LEADER_TYPE_MASK, 0, 0, _LOCAL_NED)


def _from_setpoint(v: tuple, src: int, sysid: Any, state_type: Any) -> Message:
    if v[15] != _LOCAL_NED:
        raise CodecError(f"SET_POSITION_TARGET_LOCAL_NED in frame {v[15]}, expected LOCAL_NED")
    if v[12] & _LEADER_USED_BITS:
        raise CodecError(f"SET_POSITION_TARGET_LOCAL_NED type_mask 0x{v[12]:x} ignores position, velocity "
                         "or acceleration (or sets force): not a leader setpoint")
    return LeaderSetpoint(time_s=v[0] / 1e3, position_m=(v[2], v[1]), velocity_m_s=(v[5], v[4]),
                          acceleration_m_s2=(v[8], v[7]))


def _to_telemetry(source_system: int, m: Any) -> tuple[Wire, int, tuple]:
    raw, quantized = tuple(m.command_raw), tuple(m.command_quantized)
    vx, vy = m.velocity_command_m_s
    if len(raw) + len(quantized) > TELEMETRY_CAPACITY:
        raise CodecError(f"{len(raw)} + {len(quantized)} command values, DEBUG_FLOAT_ARRAY holds {TELEMETRY_CAPACITY}")
    data = (float(len(raw)), float(len(quantized)), *raw, *quantized, vy, vx, float(m.mode))
    return DEBUG_FLOAT_ARRAY, valid_id(m.sysid, "ControllerTelemetry.sysid"), (
        _usec(m.time_s), TELEMETRY_ARRAY_ID, _TELEMETRY_NAME_B, *data, *(0.0,) * (58 - len(data)))


def _from_telemetry(v: tuple, src: int, sysid: Any, state_type: Any) -> Message:
    if v[1] != TELEMETRY_ARRAY_ID or v[2].rstrip(b"\x00") != _TELEMETRY_NAME_B:
        raise CodecError(f"DEBUG_FLOAT_ARRAY {v[2]!r}/{v[1]} is not controller telemetry")
    n_raw, n_q = v[3], v[4]
    if not (n_raw.is_integer() and n_q.is_integer() and n_raw >= 0 and n_q >= 0
            and n_raw + n_q <= TELEMETRY_CAPACITY):
        raise CodecError(f"controller telemetry with counts {n_raw!r}, {n_q!r}")
    a = 5 + int(n_raw)
    b = a + int(n_q)
    mode = v[b + 2]
    if not (mode.is_integer() and 0 <= mode <= 255):
        raise CodecError(f"controller telemetry with mode {mode!r}")
    return ControllerTelemetry(sysid=src, time_s=v[0] / 1e6, command_raw=tuple(v[5:a]),
                               command_quantized=tuple(v[a:b]), velocity_command_m_s=(v[b + 1], v[b]),
                               mode=int(mode))


TO_WIRE: dict[type, Any] = {
    UsvStateMsg: _to_usv,
    UavStateMsg: _to_uav,
    ActuatorCommand: _to_actuators,
    PositionBroadcast: _to_position,
    LeaderSetpoint: _to_setpoint,
    ControllerTelemetry: _to_telemetry,
}
FROM_WIRE: dict[int, Any] = {
    ODOMETRY.msgid: _from_odometry,
    HIL_ACTUATOR_CONTROLS.msgid: _from_actuators,
    LOCAL_POSITION_NED.msgid: _from_position,
    SET_POSITION_TARGET_LOCAL_NED.msgid: _from_setpoint,
    DEBUG_FLOAT_ARRAY.msgid: _from_telemetry,
}


# --- what a receiver gets, without the frame -------------------------------------------------------
# Each _carry_* returns exactly what _from_*(unpack(pack(_to_*(m)))) returns, bit for bit (the same
# conversions, and the float32 rounding of the same fields by the same struct format), but rounds only
# the fields the message uses, not the whole payload: the in-memory bus carries every message this way
# (tests/test_wire_carry.py holds each against decode(encode(m))). Errors are those of the _to_*: the
# codec turns the rest of what a malformed message raises into CodecError.

_F32_STRUCTS: dict[int, struct.Struct] = {}


def _f32(*values: Any) -> tuple[float, ...]:
    """``values`` rounded to float32 as a MAVLink float field carries them (OverflowError beyond its range)."""
    layout = _F32_STRUCTS.get(len(values))
    if layout is None:
        layout = _F32_STRUCTS[len(values)] = struct.Struct(f"<{len(values)}f")
    return layout.unpack(layout.pack(*values))


def _carry_usv(m: Any) -> UsvStateMsg:
    sysid = valid_id(m.sysid, "UsvStateMsg.sysid")
    half = 0.5 * yaw_enu_to_ned(m.yaw_rad)
    north, east, w, z, surge, right, yawspeed = _f32(m.y_m, m.x_m, math.cos(half), math.sin(half), m.surge_m_s,
                                                     -m.sway_m_s, -m.yaw_rate_rad_s)
    _, _, yaw = euler_from_quaternion(w, 0.0, 0.0, z)
    return UsvStateMsg(sysid, _usec(m.time_s) / 1e6, east, north, yaw_ned_to_enu(yaw), surge, -right, -yawspeed)


def _carry_uav(m: Any) -> UavStateMsg:
    sysid = valid_id(m.sysid, "UavStateMsg.sysid")
    x, y, z = m.position_m
    vx, vy, vz = m.velocity_m_s
    q = _F4.unpack(_F4.pack(*quaternion_from_euler(*euler_enu_to_ned(*m.attitude_rad))))
    roll, pitch, yaw, r_ned_frd = _attitude(q)  # what the receiver computes from the same float32 quaternion
    v_frd = rotate_transposed(r_ned_frd, enu_to_ned(vx, vy, vz))
    w_frd = body_rates_from_euler_rates(roll, pitch, *euler_rates_enu_to_ned(*m.attitude_rate_rad_s))
    time_s = _usec(m.time_s) / 1e6
    north, east, down, *carried = _f32(y, x, -z, *v_frd, *w_frd)
    return UavStateMsg(sysid, time_s, ned_to_enu(north, east, down),
                       ned_to_enu(*rotate(r_ned_frd, (carried[0], carried[1], carried[2]))),
                       euler_ned_to_enu(roll, pitch, yaw),
                       euler_rates_enu_to_ned(*euler_rates_from_body_rates(roll, pitch, *carried[3:6])))


def _carry_actuators(m: Any) -> ActuatorCommand:
    values = tuple(m.values)
    if len(values) > MAX_ACTUATOR_CHANNELS:
        raise CodecError(f"{len(values)} actuator values, HIL_ACTUATOR_CONTROLS carries {MAX_ACTUATOR_CHANNELS}")
    sysid = valid_id(m.sysid, "ActuatorCommand.sysid")
    return ActuatorCommand(sysid, _usec(m.time_s) / 1e6, _f32(*values))


def _carry_position(m: Any) -> PositionBroadcast:
    sysid = valid_id(m.sysid, "PositionBroadcast.sysid")
    time_s = _msec(m.time_s) / 1e3
    north, east, down, v_north, v_east = _f32(*enu_to_ned(m.x_m, m.y_m, m.z_m), m.vy_m_s, m.vx_m_s)
    x, y, z = ned_to_enu(north, east, down)
    return PositionBroadcast(sysid, time_s, x, y, z, v_east, v_north)


def _carry_setpoint(m: Any) -> LeaderSetpoint:
    (px, py), (vx, vy), (ax, ay) = m.position_m, m.velocity_m_s, m.acceleration_m_s2
    time_s = _msec(m.time_s) / 1e3
    py, px, vy, vx, ay, ax = _f32(py, px, vy, vx, ay, ax)
    return LeaderSetpoint(time_s, (px, py), (vx, vy), (ax, ay))


def _carry_telemetry(m: Any) -> ControllerTelemetry:
    raw, quantized = tuple(m.command_raw), tuple(m.command_quantized)
    vx, vy = m.velocity_command_m_s
    if len(raw) + len(quantized) > TELEMETRY_CAPACITY:
        raise CodecError(f"{len(raw)} + {len(quantized)} command values, DEBUG_FLOAT_ARRAY holds {TELEMETRY_CAPACITY}")
    sysid = valid_id(m.sysid, "ControllerTelemetry.sysid")
    time_s = _usec(m.time_s) / 1e6
    data = _f32(*raw, *quantized, vy, vx, float(m.mode))
    a, b = len(raw), len(raw) + len(quantized)
    mode = data[b + 2]
    if not (mode.is_integer() and 0 <= mode <= 255):
        raise CodecError(f"controller telemetry with mode {mode!r}")
    return ControllerTelemetry(sysid, time_s, data[0:a], data[a:b], (data[b + 1], data[b]), int(mode))


CARRY: dict[type, Any] = {
    UsvStateMsg: _carry_usv,
    UavStateMsg: _carry_uav,
    ActuatorCommand: _carry_actuators,
    PositionBroadcast: _carry_position,
    LeaderSetpoint: _carry_setpoint,
    ControllerTelemetry: _carry_telemetry,
}

# What a malformed message, or odd values in a foreign frame, can raise inside the conversions (the codec
# turns it into CodecError).
CONVERSION_ERRORS = (struct.error, TypeError, ValueError, ArithmeticError, IndexError, AttributeError)


def carry_checked(carry: Any, message: Any) -> Any:
    """``carry(message)``, with any error a malformed message raises as CodecError."""
    try:
        return carry(message)
    except CodecError:
        raise
    except CONVERSION_ERRORS as exc:
        raise CodecError(f"cannot encode {type(message).__name__}: {exc}") from exc


class Carry:
    """What a receiver of a message gets from the wire (the in-memory bus's ``carry``): its type's CARRY
    function, ``otherwise(message)`` for the rest (``otherwise`` being a codec's round trip)."""

    def __init__(self, otherwise: Callable[[Any], Any]) -> None:
        self.otherwise = otherwise

    def __call__(self, message: Any) -> Any:
        carry = CARRY.get(type(message))
        if carry is None:
            return self.otherwise(message)
        return carry_checked(carry, message)
