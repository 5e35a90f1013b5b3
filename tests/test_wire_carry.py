"""The in-memory bus carries what the wire carries, bit for bit.

``MavlinkCodec.round_trip`` (what ``fleet run`` puts every message through)
rounds only the fields a message uses; each case here holds it to
``decode(encode(message))`` through a real frame, compared bit for bit: every
float by its IEEE-754 bytes (so 0.0 and -0.0, which ``==`` takes as equal but
``atan2`` does not, must agree too), every other value and every type exactly.
No tolerance: the claim is equality.
"""

from __future__ import annotations

import math
import struct

import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from comms.mavlink_codec import MavlinkCodec
from comms.mavlink_frames import Carry, CodecError
from comms.messages import (
    ActuatorCommand,
    ControllerTelemetry,
    LeaderSetpoint,
    ObstacleSet,
    PositionBroadcast,
    UavStateMsg,
    UsvStateMsg,
)

PHYSICS_SYSID = 250
finite = dict(allow_nan=False, allow_infinity=False)
any_float = st.floats(-3e38, 3e38, **finite) | st.sampled_from([0.0, -0.0, math.nan, 1e-45, -1e-45, 3.4e38, -3.4e38])
values = st.floats(-1e6, 1e6, **finite) | st.sampled_from([0.0, -0.0, math.nan, 1e-40, -1e-40])
angles = st.floats(-4 * math.pi, 4 * math.pi, **finite) | st.sampled_from(
    [0.0, -0.0, math.pi, -math.pi, math.pi / 2, -math.pi / 2, 3 * math.pi / 2])
pitches = st.floats(-1.5706, 1.5706, **finite) | st.sampled_from([0.0, -0.0, 1.5706, -1.5706])
times = st.floats(0.0, 1e5, **finite) | st.sampled_from([0.0, 0.01 * 1514, 0.07, 4294967.295])
sysids = st.integers(1, 255)


def bits(value: object) -> object:
    """``value`` with every float replaced by its 8 bytes, so == compares bit patterns."""
    if isinstance(value, float):
        return ("f", struct.pack("<d", value))
    if isinstance(value, tuple):
        return (type(value).__name__, tuple(bits(v) for v in value))
    return (type(value).__name__, value)


def assert_carried_as_framed(message) -> None:
    codec = MavlinkCodec(PHYSICS_SYSID, 1)
    frame = codec.encode(message)
    if isinstance(message, (UsvStateMsg, UavStateMsg)):
        decoded = codec.decode(frame, sysid=message.sysid, state_type=type(message))
    else:
        decoded = codec.decode(frame)
    assert bits(codec.round_trip(message)) == bits(decoded)


@settings(max_examples=400, deadline=None)
@given(sysids, times, values, values, angles, values, values, values)
@example(2, 0.0, 0.0, 0.0, math.pi / 2, 0.0, 0.0, 0.0)  # yaw_ned 0: sin(half) = 0.0, w * z = 0.0
@example(2, 0.0, -0.0, -0.0, -math.pi / 2, -0.0, -0.0, -0.0)
@example(2, 0.0, 0.0, 0.0, 3 * math.pi / 2, 0.0, 0.0, 0.0)  # yaw_ned -pi: a negative zero may enter atan2
def test_usv_state(sysid, t, x, y, yaw, surge, sway, yaw_rate):
    assert_carried_as_framed(UsvStateMsg(sysid, t, x, y, yaw, surge, sway, yaw_rate))


@settings(max_examples=400, deadline=None)
@given(sysids, times, st.tuples(values, values, values), st.tuples(values, values, values),
       st.tuples(angles, pitches, angles), st.tuples(values, values, values))
@example(1, 0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
@example(1, 0.0, (-0.0, -0.0, -0.0), (-0.0, -0.0, -0.0), (-0.0, -0.0, -math.pi), (-0.0, -0.0, -0.0))
def test_uav_state(sysid, t, position, velocity, attitude, attitude_rate):
    assert_carried_as_framed(UavStateMsg(sysid, t, position, velocity, attitude, attitude_rate))


@settings(max_examples=300, deadline=None)
@given(sysids, times, st.lists(any_float, max_size=16))
def test_actuator_command(sysid, t, channel_values):
    assert_carried_as_framed(ActuatorCommand(sysid, t, tuple(channel_values)))


@settings(max_examples=300, deadline=None)
@given(sysids, times, values, values, values, values, values)
def test_position_broadcast(sysid, t, x, y, z, vx, vy):
    assert_carried_as_framed(PositionBroadcast(sysid, t, x, y, z, vx, vy))


@settings(max_examples=300, deadline=None)
@given(times, st.tuples(values, values), st.tuples(values, values), st.tuples(values, values))
def test_leader_setpoint(t, position, velocity, acceleration):
    assert_carried_as_framed(LeaderSetpoint(t, position, velocity, acceleration))


@settings(max_examples=300, deadline=None)
@given(sysids, times, st.lists(any_float, max_size=8), st.lists(any_float, max_size=8),
       st.tuples(values, values), st.integers(0, 255))
def test_controller_telemetry(sysid, t, raw, quantized, velocity_command, mode):
    assert_carried_as_framed(ControllerTelemetry(sysid, t, tuple(raw), tuple(quantized), velocity_command, mode))


def test_the_in_memory_carry_is_the_codecs_round_trip_and_its_errors_are_codec_errors():
    """fleet.run's carry (comms.mavlink_frames.Carry, compiled): a carried type gives the codec's round trip,
    any other goes to the fallback, and a malformed message raises CodecError, as the codec's would."""
    codec = MavlinkCodec(PHYSICS_SYSID, 1)
    others: list[object] = []
    carry = Carry(lambda message: others.append(message) or message)
    report = PositionBroadcast(3, 1.25, 10.1, -4.3, 0.0, 0.7, -0.2)
    assert bits(carry(report)) == bits(codec.round_trip(report))
    obstacles = ObstacleSet(0.0, ((1.0, 2.0),), (3.0,))
    assert carry(obstacles) is obstacles and others == [obstacles]
    for malformed in (PositionBroadcast(3, 1.25, "ten", 0.0, 0.0, 0.0, 0.0), ActuatorCommand(2, 0.0, (1e39,)),
                      ActuatorCommand(0.5, 0.0, (1.0,))):
        with pytest.raises(CodecError) as raised:
            carry(malformed)
        with pytest.raises(CodecError) as framed:
            codec.round_trip(malformed)
        assert str(raised.value) == str(framed.value)
