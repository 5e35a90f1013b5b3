"""The fleet's typed messages as MAVLink 2 frames (common dialect).

One :class:`MavlinkCodec` is one MAVLink sender: ``encode`` turns a message of
``comms.messages`` into one MAVLink 2 frame, ``decode`` turns a frame back into
the message, ``round_trip`` gives what ``decode(encode(m))`` gives without
building the frame (for the in-memory bus). Frames are converted here and only
here between the scenario frame (ENU, body FLU) and MAVLink's (local NED, body
FRD); the conversions are in ``comms.mavlink_frames``.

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
                                                  raw..., quantized..., v_north, v_east], rest 0
ObstacleSet         MISSION_ITEM_INT, one a zone  see :func:`fence_items` (mission protocol)
=================== ============================= ==============================================

Times: ``time_usec`` = round(time_s * 1e6) (ODOMETRY, HIL_ACTUATOR_CONTROLS,
DEBUG_FLOAT_ARRAY), ``time_boot_ms`` = round(time_s * 1e3) (LOCAL_POSITION_NED,
SET_POSITION_TARGET_LOCAL_NED).

Whose sysid: a vehicle's own messages (actuator, position, telemetry) go out
with the vehicle's sysid as the frame's source system, which is where MAVLink
puts the sender, whatever codec encodes them. The other messages go out with
the codec's ``source_system`` (the physics for the states, the GCS for the
leader). ODOMETRY has no field for the vehicle it is about: the key expression
tells the receiver, which passes it to ``decode`` with the state type
(``decode(frame, sysid=3, state_type=UsvStateMsg)``); a USV and a UAV state are
not distinguishable from the data (a UAV level on the ground looks like a USV).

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

Precision: floats travel as float32. A field that is copied (positions, USV
body velocities, actuator values, ...) decodes to the float32 nearest the sent
value; a quantized value k * step decodes to the float32 nearest k * step, and
``comms.quantizer.quantize`` of it gives back the sender's value exactly.
Quaternion-borne angles are within about 2.4e-7 rad / cos(pitch); the UAV's
rotated velocity and rates within 2^-24 |v| and 4 * 2^-24 |rates| / cos(pitch)
(tests/test_mavlink_codec.py states and checks each). Decoded yaw (and the
UAV's roll) are wrapped to [-pi, pi). A UAV pitch within 1e-4 rad of +-pi/2,
where Euler-angle rates do not follow from body rates, is refused.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Iterable, Sequence
from typing import Any, NamedTuple

from pymavlink.dialects.v20 import common as mavlink2

from comms.mavlink_frames import (
    body_rates_from_euler_rates,
    euler_enu_to_ned,
    euler_from_quaternion,
    euler_ned_to_enu,
    euler_rates_enu_to_ned,
    euler_rates_from_body_rates,
    quaternion_from_euler,
    rotate,
    rotate_transposed,
    rotation_from_quaternion,
    yaw_enu_to_ned,
    yaw_ned_to_enu,
)
from comms.messages import (
    ActuatorCommand,
    ControllerTelemetry,
    LeaderSetpoint,
    Message,
    ObstacleSet,
    PositionBroadcast,
    UavStateMsg,
    UsvStateMsg,
)

__all__ = [
    "CodecError",
    "FrameHeader",
    "Heartbeat",
    "MavlinkCodec",
    "centres_from_fence_items",
    "decode_heartbeat",
    "fence_items",
    "frame_header",
]

MAGIC_V2 = 0xFD
HEADER_LEN = 10
CHECKSUM_LEN = 2
MIN_FRAME_LEN = HEADER_LEN + 1 + CHECKSUM_LEN  # MAVLink 2 never truncates the first payload byte
MAX_ACTUATOR_CHANNELS = 16
TELEMETRY_NAME = "ctrl"
TELEMETRY_ARRAY_ID = 1
TELEMETRY_CAPACITY = 58 - 4  # two counts and the two velocity components
LEADER_TYPE_MASK = mavlink2.POSITION_TARGET_TYPEMASK_YAW_IGNORE | mavlink2.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
ACTUATOR_MODE = mavlink2.MAV_MODE_FLAG_SAFETY_ARMED | mavlink2.MAV_MODE_FLAG_HIL_ENABLED
MIN_COS_PITCH = 1e-4  # |pitch| up to pi/2 - 1e-4 rad
LOCAL_INT_SCALE = 1e4  # MISSION_ITEM_INT x, y in a local frame: metres * 1e4

_LOCAL_NED = mavlink2.MAV_FRAME_LOCAL_NED
_BODY_FRD = mavlink2.MAV_FRAME_BODY_FRD
_LEADER_USED_BITS = 0x3FF  # position, velocity, acceleration ignore bits and FORCE_SET must be clear
_NAN = math.nan
_COVARIANCES_UNKNOWN = (_NAN,) + (0.0,) * 20 + (_NAN,) + (0.0,) * 20
_TELEMETRY_NAME_B = TELEMETRY_NAME.encode()


class CodecError(ValueError):
    """A frame that is not a valid fleet message, or a message that cannot be framed."""


class FrameHeader(NamedTuple):
    sequence: int
    source_system: int
    source_component: int
    message_id: int
    payload_length: int


class Heartbeat(NamedTuple):
    source_system: int
    source_component: int
    mav_type: int
    autopilot: int
    base_mode: int
    custom_mode: int
    system_status: int


class _Wire(NamedTuple):
    msgid: int
    name: str
    crc_extra: bytes
    layout: struct.Struct  # the payload in wire order, extensions included


def _wire(cls: Any) -> _Wire:
    return _Wire(cls.id, cls.msgname, bytes((cls.crc_extra,)), cls.unpacker)


_ODOMETRY = _wire(mavlink2.MAVLink_odometry_message)
_ACTUATORS = _wire(mavlink2.MAVLink_hil_actuator_controls_message)
_POSITION = _wire(mavlink2.MAVLink_local_position_ned_message)
_SETPOINT = _wire(mavlink2.MAVLink_set_position_target_local_ned_message)
_DEBUG_ARRAY = _wire(mavlink2.MAVLink_debug_float_array_message)

_HEADER = struct.Struct("<BBBBBBBHB")
_CHECKSUM = struct.Struct("<H")
_F4 = struct.Struct("<4f")

_mcrf4xx = getattr(mavlink2, "mcrf4xx", None)  # fastcrc's CRC-16/MCRF4XX when pymavlink found it


def _checksum(data: bytes | memoryview, crc_extra: bytes) -> int:
    """MAVLink's X.25 CRC of header (without the magic byte) and payload, then the message's CRC_EXTRA."""
    if _mcrf4xx is not None:
        return _mcrf4xx(crc_extra, _mcrf4xx(data, 0xFFFF))
    crc = mavlink2.x25crc(bytes(data))
    crc.accumulate(crc_extra)
    return crc.crc


def _frame(wire: _Wire, payload: bytes, seq: int, sysid: int, compid: int) -> bytes:
    payload = payload.rstrip(b"\x00") or b"\x00"  # MAVLink 2 drops trailing zeros but keeps one byte
    header = _HEADER.pack(MAGIC_V2, len(payload), 0, 0, seq, sysid, compid, wire.msgid & 0xFFFF, wire.msgid >> 16)
    body = header[1:] + payload
    return header[:1] + body + _CHECKSUM.pack(_checksum(body, wire.crc_extra))


def _unframe(frame: Any) -> tuple[Any, int, int, int, int, tuple]:
    """(pymavlink message class, seq, sysid, compid, payload length, payload values in wire order) of one frame."""
    if not isinstance(frame, (bytes, bytearray, memoryview)):
        raise CodecError(f"a frame is bytes, not {type(frame).__name__}")
    frame = bytes(frame)
    n = len(frame)
    if n < MIN_FRAME_LEN:
        raise CodecError(f"truncated frame: {n} bytes, a MAVLink 2 frame has at least {MIN_FRAME_LEN}")
    if frame[0] != MAGIC_V2:
        raise CodecError(f"not a MAVLink 2 frame: first byte 0x{frame[0]:02x}, expected 0xfd")
    mlen, incompat = frame[1], frame[2]
    if incompat & mavlink2.MAVLINK_IFLAG_SIGNED:
        raise CodecError("signed frames are not supported")
    if incompat:
        raise CodecError(f"unknown incompatibility flags 0x{incompat:02x}")
    expected = HEADER_LEN + mlen + CHECKSUM_LEN
    if n < expected:
        raise CodecError(f"truncated frame: {n} bytes, its header announces {expected}")
    if n > expected:
        raise CodecError(f"{n - expected} bytes after the frame's end (one frame per payload)")
    msgid = frame[7] | frame[8] << 8 | frame[9] << 16
    cls = mavlink2.mavlink_map.get(msgid)
    if cls is None:
        raise CodecError(f"unknown message id {msgid}")
    crc = frame[n - 2] | frame[n - 1] << 8
    if crc != _checksum(frame[1:n - 2], bytes((cls.crc_extra,))):
        raise CodecError(f"bad CRC in a {cls.msgname} frame")
    layout = cls.unpacker
    if mlen > layout.size:
        raise CodecError(f"{cls.msgname} payload of {mlen} bytes, longer than its {layout.size}")
    payload = frame[HEADER_LEN:n - 2]
    if mlen < layout.size:
        payload += bytes(layout.size - mlen)
    return cls, frame[4], frame[5], frame[6], mlen, layout.unpack(payload)


def frame_header(frame: bytes) -> FrameHeader:
    """Header fields of a valid MAVLink 2 frame (any common-dialect message); raises CodecError."""
    cls, seq, sysid, compid, mlen, _ = _unframe(frame)
    return FrameHeader(seq, sysid, compid, cls.id, mlen)


# --- field helpers -------------------------------------------------------------------------------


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


def _valid_sysid(sysid: Any, what: str) -> int:
    if isinstance(sysid, bool) or not isinstance(sysid, int) or not 1 <= sysid <= 255:
        raise CodecError(f"{what} {sysid!r} is not a MAVLink system id (1..255)")
    return sysid


def _attitude(q: Sequence[float]) -> tuple[float, float, float, tuple]:
    """NED/FRD (roll, pitch, yaw) and R_ned_frd of a (float32) quaternion, the same on both sides of the wire."""
    roll, pitch, yaw = euler_from_quaternion(*q)
    if math.cos(pitch) < MIN_COS_PITCH:
        raise CodecError(f"pitch {pitch!r} rad is within {MIN_COS_PITCH} rad of +-pi/2: "
                         "Euler-angle rates do not follow from body rates there")
    return roll, pitch, yaw, rotation_from_quaternion(*q)


# --- message -> wire values (wire order) and back ------------------------------------------------
# Each _to_* returns (wire, source system of the frame, values); each _from_* takes the values,
# the frame's source system and decode's sysid / state_type arguments.


def _to_usv(codec: MavlinkCodec, m: UsvStateMsg) -> tuple[_Wire, int, tuple]:
    _valid_sysid(m.sysid, "UsvStateMsg.sysid")
    half = 0.5 * yaw_enu_to_ned(m.yaw_rad)
    return _ODOMETRY, codec.source_system, (
        _usec(m.time_s), m.y_m, m.x_m, 0.0,
        math.cos(half), 0.0, 0.0, math.sin(half),
        m.surge_m_s, -m.sway_m_s, 0.0,
        0.0, 0.0, -m.yaw_rate_rad_s,
        *_COVARIANCES_UNKNOWN, _LOCAL_NED, _BODY_FRD, 0, mavlink2.MAV_ESTIMATOR_TYPE_UNKNOWN, 0)


def _to_uav(codec: MavlinkCodec, m: UavStateMsg) -> tuple[_Wire, int, tuple]:
    _valid_sysid(m.sysid, "UavStateMsg.sysid")
    x, y, z = m.position_m
    vx, vy, vz = m.velocity_m_s
    # Rotate with the float32 quaternion the receiver will hold, so that it rotates back exactly.
    q = _F4.unpack(_F4.pack(*quaternion_from_euler(*euler_enu_to_ned(*m.attitude_rad))))
    roll, pitch, _, r_ned_frd = _attitude(q)
    v_frd = rotate_transposed(r_ned_frd, (vy, vx, -vz))
    w_frd = body_rates_from_euler_rates(roll, pitch, *euler_rates_enu_to_ned(*m.attitude_rate_rad_s))
    return _ODOMETRY, codec.source_system, (
        _usec(m.time_s), y, x, -z, *q, *v_frd, *w_frd,
        *_COVARIANCES_UNKNOWN, _LOCAL_NED, _BODY_FRD, 0, mavlink2.MAV_ESTIMATOR_TYPE_UNKNOWN, 0)


def _from_odometry(v: tuple, src: int, sysid: Any, state_type: Any) -> Message:
    if v[56] != _LOCAL_NED or v[57] != _BODY_FRD:
        raise CodecError(f"ODOMETRY in frames {v[56]}/{v[57]}, expected LOCAL_NED/BODY_FRD")
    if state_type is not UsvStateMsg and state_type is not UavStateMsg:
        raise CodecError("an ODOMETRY frame needs state_type=UsvStateMsg or UavStateMsg (the vehicle's kind)")
    if sysid is None:
        raise CodecError("an ODOMETRY frame does not carry the vehicle's sysid: pass sysid= from the key")
    sysid = _valid_sysid(sysid, "sysid")
    if state_type is UsvStateMsg:
        _, _, yaw = euler_from_quaternion(*v[4:8])
        return UsvStateMsg(sysid=sysid, time_s=v[0] / 1e6, x_m=v[2], y_m=v[1], yaw_rad=yaw_ned_to_enu(yaw),
                           surge_m_s=v[8], sway_m_s=-v[9], yaw_rate_rad_s=-v[13])
    roll, pitch, yaw, r_ned_frd = _attitude(v[4:8])
    v_n, v_e, v_d = rotate(r_ned_frd, v[8:11])
    rates = euler_rates_from_body_rates(roll, pitch, *v[11:14])
    return UavStateMsg(sysid=sysid, time_s=v[0] / 1e6,
                       position_m=(v[2], v[1], -v[3]),
                       velocity_m_s=(v_e, v_n, -v_d),
                       attitude_rad=euler_ned_to_enu(roll, pitch, yaw),
                       attitude_rate_rad_s=euler_rates_enu_to_ned(*rates))


def _to_actuators(codec: MavlinkCodec, m: ActuatorCommand) -> tuple[_Wire, int, tuple]:
    values = tuple(m.values)
    n = len(values)
    if n > MAX_ACTUATOR_CHANNELS:
        raise CodecError(f"{n} actuator values, HIL_ACTUATOR_CONTROLS carries {MAX_ACTUATOR_CHANNELS}")
    return _ACTUATORS, _valid_sysid(m.sysid, "ActuatorCommand.sysid"), (
        _usec(m.time_s), n << 8, *values, *(0.0,) * (MAX_ACTUATOR_CHANNELS - n), ACTUATOR_MODE)


def _from_actuators(v: tuple, src: int, sysid: Any, state_type: Any) -> Message:
    n = (v[1] >> 8) & 0xFF
    if n > MAX_ACTUATOR_CHANNELS:
        raise CodecError(f"HIL_ACTUATOR_CONTROLS announces {n} channels, it has {MAX_ACTUATOR_CHANNELS}")
    return ActuatorCommand(sysid=_sender(src, sysid), time_s=v[0] / 1e6, values=tuple(v[2:2 + n]))


def _to_position(codec: MavlinkCodec, m: PositionBroadcast) -> tuple[_Wire, int, tuple]:
    return _POSITION, _valid_sysid(m.sysid, "PositionBroadcast.sysid"), (
        _msec(m.time_s), m.y_m, m.x_m, -m.z_m, m.vy_m_s, m.vx_m_s, _NAN)


def _from_position(v: tuple, src: int, sysid: Any, state_type: Any) -> Message:
    return PositionBroadcast(sysid=_sender(src, sysid), time_s=v[0] / 1e3, x_m=v[2], y_m=v[1], z_m=-v[3],
                             vx_m_s=v[5], vy_m_s=v[4])


def _to_setpoint(codec: MavlinkCodec, m: LeaderSetpoint) -> tuple[_Wire, int, tuple]:
    (px, py), (vx, vy), (ax, ay) = m.position_m, m.velocity_m_s, m.acceleration_m_s2
    return _SETPOINT, codec.source_system, (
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


def _to_telemetry(codec: MavlinkCodec, m: ControllerTelemetry) -> tuple[_Wire, int, tuple]:
    raw, quantized = tuple(m.command_raw), tuple(m.command_quantized)
    vx, vy = m.velocity_command_m_s
    if len(raw) + len(quantized) > TELEMETRY_CAPACITY:
        raise CodecError(f"{len(raw)} + {len(quantized)} command values, DEBUG_FLOAT_ARRAY holds {TELEMETRY_CAPACITY}")
    data = (float(len(raw)), float(len(quantized)), *raw, *quantized, vy, vx)
    return _DEBUG_ARRAY, _valid_sysid(m.sysid, "ControllerTelemetry.sysid"), (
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
    return ControllerTelemetry(sysid=_sender(src, sysid), time_s=v[0] / 1e6, command_raw=tuple(v[5:a]),
                               command_quantized=tuple(v[a:b]), velocity_command_m_s=(v[b + 1], v[b]))


def _sender(src: int, sysid: Any) -> int:
    """A vehicle's own message: its sysid is the frame's source system (checked against the key's, if given)."""
    if sysid is not None and sysid != src:
        raise CodecError(f"frame from system {src} where system {sysid!r} was expected")
    return src


_ENCODERS: dict[type, Any] = {
    UsvStateMsg: _to_usv,
    UavStateMsg: _to_uav,
    ActuatorCommand: _to_actuators,
    PositionBroadcast: _to_position,
    LeaderSetpoint: _to_setpoint,
    ControllerTelemetry: _to_telemetry,
}
_DECODERS: dict[int, Any] = {
    _ODOMETRY.msgid: _from_odometry,
    _ACTUATORS.msgid: _from_actuators,
    _POSITION.msgid: _from_position,
    _SETPOINT.msgid: _from_setpoint,
    _DEBUG_ARRAY.msgid: _from_telemetry,
}
# What a malformed message or a foreign frame's odd values can raise inside the conversions.
_CONVERSION_ERRORS = (struct.error, TypeError, ValueError, ArithmeticError, IndexError, AttributeError)


def _wire_values(codec: MavlinkCodec, message: Any) -> tuple[_Wire, int, tuple]:
    to_wire = _ENCODERS.get(type(message))
    if to_wire is None:
        if isinstance(message, ObstacleSet):
            raise CodecError("an ObstacleSet is a fence mission, not one frame: use fence_items()")
        raise CodecError(f"{type(message).__name__} is not a fleet message")
    try:
        return to_wire(codec, message)
    except CodecError:
        raise
    except _CONVERSION_ERRORS as exc:
        raise CodecError(f"cannot encode {type(message).__name__}: {exc}") from exc


def _payload(wire: _Wire, values: tuple, message: Any) -> bytes:
    try:
        return wire.layout.pack(*values)
    except _CONVERSION_ERRORS as exc:  # e.g. a value outside the float32 range
        raise CodecError(f"cannot encode {type(message).__name__} as {wire.name}: {exc}") from exc


def _message(wire_values: tuple, msgid: int, src: int, sysid: Any, state_type: Any) -> Message:
    try:
        return _DECODERS[msgid](wire_values, src, sysid, state_type)
    except CodecError:
        raise
    except _CONVERSION_ERRORS as exc:
        raise CodecError(f"cannot decode {mavlink2.mavlink_map[msgid].msgname}: {exc}") from exc


class MavlinkCodec:
    """One MAVLink 2 sender (``source_system``, ``source_component``) and the decoder of the fleet's frames.

    It keeps one sequence number per frame source system (a vehicle's own
    messages go out under the vehicle's sysid, see the module notes), each
    incremented mod 256 by every frame :meth:`encode`, :meth:`heartbeat` or
    :meth:`encode_mavlink` returns. Not thread-safe.
    """

    def __init__(self, source_system: int, source_component: int) -> None:
        self.source_system = _valid_sysid(source_system, "source_system")
        if isinstance(source_component, bool) or not isinstance(source_component, int) \
                or not 1 <= source_component <= 255:
            raise CodecError(f"source_component {source_component!r} is not a MAVLink component id (1..255)")
        self.source_component = source_component
        self._sequences: dict[int, int] = {}
        self._mav = mavlink2.MAVLink(None, srcSystem=source_system, srcComponent=source_component)

    def next_sequence(self, source_system: int | None = None) -> int:
        """The sequence number the next frame from ``source_system`` (default: this codec's) will carry."""
        return self._sequences.get(self.source_system if source_system is None else source_system, 0)

    def _take_sequence(self, sysid: int) -> int:
        seq = self._sequences.get(sysid, 0)
        self._sequences[sysid] = (seq + 1) & 0xFF
        return seq

    def encode(self, message: Message) -> bytes:
        """One MAVLink 2 frame of ``message``; raises CodecError for what it cannot carry."""
        wire, src, values = _wire_values(self, message)
        payload = _payload(wire, values, message)
        return _frame(wire, payload, self._take_sequence(src), src, self.source_component)

    def decode(self, frame: bytes, *, sysid: int | None = None,
               state_type: type[UsvStateMsg] | type[UavStateMsg] | None = None) -> Message:
        """The message of one frame; raises CodecError, and nothing else, for anything that is not one.

        ``sysid``: the vehicle the key expression names. Required for ODOMETRY
        (which does not carry it); for a vehicle's own messages, checked against
        the frame's source system. ``state_type``: the vehicle's state message
        class, required for ODOMETRY. Both are ignored for the leader setpoint.
        """
        cls, _, src, _, _, values = _unframe(frame)
        if cls.id not in _DECODERS:
            raise CodecError(f"{cls.msgname} is not a fleet message")
        return _message(values, cls.id, src, sysid, state_type)

    def round_trip(self, message: Message) -> Message:
        """What ``decode(encode(message), sysid=..., state_type=type(message))`` returns, without framing.

        It consumes no sequence number. An ObstacleSet, which travels as a fence
        mission, comes back with its centres as the fence items carry them
        (:func:`fence_items`, to 1e-4 m) and its time unchanged.
        """
        if isinstance(message, ObstacleSet):
            return ObstacleSet(time_s=message.time_s,
                               centres_m=centres_from_fence_items(fence_items(message.centres_m, 1.0)))
        wire, src, values = _wire_values(self, message)
        layout = wire.layout
        values = layout.unpack(_payload(wire, values, message))
        sysid = getattr(message, "sysid", None)
        return _message(values, wire.msgid, src, sysid, type(message))

    def frame_size(self, message: Message) -> int:
        """Bytes of the frame :meth:`encode` would return (consumes no sequence number)."""
        wire, _, values = _wire_values(self, message)
        payload = _payload(wire, values, message).rstrip(b"\x00") or b"\x00"
        return HEADER_LEN + len(payload) + CHECKSUM_LEN

    def encode_mavlink(self, msg: Any) -> bytes:
        """Frame any pymavlink common-dialect message (e.g. a fence item) under this codec's identity."""
        try:
            self._mav.seq = self.next_sequence()
            frame = msg.pack(self._mav)
        except (mavlink2.MAVError, *_CONVERSION_ERRORS) as exc:
            raise CodecError(f"cannot encode {msg!r}: {exc}") from exc
        self._take_sequence(self.source_system)
        return frame

    def heartbeat(self, mav_type: int, system_status: int, custom_mode: int, *,
                  autopilot: int = mavlink2.MAV_AUTOPILOT_GENERIC,
                  base_mode: int = mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED) -> bytes:
        """A HEARTBEAT frame (MAV_TYPE ``mav_type``, MAV_STATE ``system_status``) from this codec's source."""
        return self.encode_mavlink(mavlink2.MAVLink_heartbeat_message(
            mav_type, autopilot, base_mode, custom_mode, system_status, 3))


def decode_heartbeat(frame: bytes) -> Heartbeat:
    """The fields of a HEARTBEAT frame; raises CodecError for any other frame."""
    cls, _, src, comp, _, v = _unframe(frame)
    if cls is not mavlink2.MAVLink_heartbeat_message:
        raise CodecError(f"{cls.msgname} is not a HEARTBEAT")
    custom_mode, mav_type, autopilot, base_mode, system_status, _ = v
    return Heartbeat(src, comp, mav_type, autopilot, base_mode, custom_mode, system_status)


# --- obstacles as fence items ---------------------------------------------------------------------


def _local_int(metres: float) -> int:
    try:
        value = round(metres * LOCAL_INT_SCALE)
    except (TypeError, ValueError, OverflowError) as exc:
        raise CodecError(f"fence coordinate {metres!r} m: {exc}") from exc
    if not -(1 << 31) <= value < 1 << 31:
        raise CodecError(f"fence coordinate {metres!r} m does not fit MISSION_ITEM_INT (int32 of 1e-4 m)")
    return value


def fence_items(centres_m: Iterable[Sequence[float]], radius_m: float, *,
                target_system: int = 0, target_component: int = 0) -> list[Any]:
    """One MISSION_ITEM_INT per exclusion zone, seq 0, 1, ...: MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION in
    MAV_FRAME_LOCAL_NED, mission_type FENCE, param1 = radius (m), x = north, y = east in 1e-4 m, z = 0.

    ``centres_m`` are scenario (x east, y north) pairs; target 0/0 is every system.
    """
    if not isinstance(radius_m, (int, float)) or not math.isfinite(radius_m) or radius_m <= 0.0:
        raise CodecError(f"fence radius {radius_m!r} m is not a positive number")
    items = []
    for seq, centre in enumerate(centres_m):
        try:
            x_m, y_m = centre
        except (TypeError, ValueError) as exc:
            raise CodecError(f"fence centre {centre!r} is not an (x, y) pair") from exc
        items.append(mavlink2.MAVLink_mission_item_int_message(
            target_system, target_component, seq, _LOCAL_NED, mavlink2.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION,
            0, 1, float(radius_m), 0.0, 0.0, 0.0, _local_int(y_m), _local_int(x_m), 0.0,
            mavlink2.MAV_MISSION_TYPE_FENCE))
    return items


def centres_from_fence_items(items: Iterable[Any]) -> tuple[tuple[float, float], ...]:
    """Scenario (x east, y north) centres of circular-exclusion fence items, in the order given."""
    centres = []
    for item in items:
        try:
            ok = (item.get_type() == "MISSION_ITEM_INT"
                  and item.command == mavlink2.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION
                  and item.frame == _LOCAL_NED and item.mission_type == mavlink2.MAV_MISSION_TYPE_FENCE)
            if ok:
                centres.append((item.y / LOCAL_INT_SCALE, item.x / LOCAL_INT_SCALE))
        except (AttributeError, TypeError) as exc:
            raise CodecError(f"{item!r} is not a MISSION_ITEM_INT") from exc
        if not ok:
            raise CodecError(f"{item!r} is not a circular exclusion zone in MAV_FRAME_LOCAL_NED")
    return tuple(centres)
