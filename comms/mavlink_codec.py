"""The fleet's typed messages as MAVLink 2 frames (pymavlink, common dialect).

One :class:`MavlinkCodec` is one MAVLink sender. ``encode(message)`` returns one
MAVLink 2 frame of a ``comms.messages`` message; ``decode(frame, ...)`` returns
the message, or raises :class:`CodecError` (a ValueError) and nothing else;
``round_trip(message)`` returns what ``decode(encode(message))`` returns without
building the frame, for the in-memory bus; ``frame_size(message)`` is the frame's
length. :func:`fence_items` and :func:`centres_from_fence_items` carry an
ObstacleSet as fence mission items; :meth:`MavlinkCodec.heartbeat` and
:func:`decode_heartbeat` are the HEARTBEAT helpers.

Which MAVLink message and fields carry each message, and the ENU/FLU <-> NED/FRD
conversions (made here and nowhere else), are in ``comms.mavlink_frames``.

Framing. Every frame the fleet sends is built by one function here (``_frame``:
header, CRC, signature block) and every frame it reads is checked by one
(``_unframe``: magic, flags, length, message id, CRC, payload), with the
dialect's own definitions (message ids, CRC_EXTRA, payload layouts), pymavlink's
CRC and the sizes of ``comms.mavlink_layout``. The fleet's messages go from
field values straight to a payload; any other message (HEARTBEAT, COMMAND_LONG,
the mission protocol, RADIO_STATUS) gets its payload from pymavlink's generated
serializer and comes back as the pymavlink object (:func:`decode_mavlink`).
This path, not pymavlink's ``pack`` and ``MAVLink.decode``, because it is 2-7
times faster per frame (benchmarks/bench_framing.py, docs/design.md); its frames
are byte for byte what pymavlink packs and its objects equal what pymavlink
decodes, which tests/test_mavlink_codec.py and tests/test_signing.py check.

Whose sysid. A vehicle's own messages (ActuatorCommand, PositionBroadcast,
ControllerTelemetry) go out with the vehicle's sysid as the frame's source
system, which is where MAVLink puts the sender, whatever codec encodes them;
the others go out with the codec's ``source_system`` (the physics' for the
states, the GCS's for the leader setpoint). ODOMETRY has no field for the
vehicle it describes: the key expression names it, and the receiver passes it
to ``decode`` together with the vehicle's state type, since a USV and a UAV
state cannot be told apart from the data (a UAV standing level at z = 0 looks
like a USV)::

    codec.decode(frame, sysid=3, state_type=UsvStateMsg)

Both arguments concern ODOMETRY only and are ignored for every other frame, so
a vehicle can bind its own once for everything it hears
(``functools.partial(codec.decode, sysid=3, state_type=UsvStateMsg)``); a
receiver of several vehicles' states (the recorder) takes them from each key.

Signing. A codec given a :class:`comms.signing.Signer` signs every frame it
makes (the MAVLink 2 signed flag, then the 13-byte signature block after the
CRC); without one it makes unsigned frames. Decoding reads signed and unsigned
frames alike and does not check signatures: that is the receiver's
:class:`comms.signing.Verifier`, before decoding (comms.wire does both).
``frame_size`` is the unsigned size; add ``SIGNATURE_LEN`` when the link signs.

Sequence numbers are kept per frame source system, so a codec that encodes for
several vehicles (the in-memory bus) numbers each one's frames as its own node
would.

Precision: floats travel as float32, times as integer microseconds
(``time_usec``) or milliseconds (``time_boot_ms``, LOCAL_POSITION_NED and
SET_POSITION_TARGET_LOCAL_NED). A copied field decodes to the float32 nearest
the value sent; so a quantized value k * step decodes to the float32 nearest
k * step, and ``comms.quantizer.quantize`` of it returns the sender's value
exactly. Quaternion-borne angles come back within about 2.4e-7 rad / cos(pitch),
the UAV's body-rotated velocity within 2^-24 |v| and its Euler-angle rates
within 4 * 2^-24 |rates| / cos(pitch). Decoded yaw, and the UAV's roll, are
wrapped to [-pi, pi) (the physics sends the UAV's yaw unwrapped). A UAV pitch
within 1e-4 rad of +-pi/2, where Euler-angle rates do not follow from body
rates (the plant's eq. 1 is singular there too), raises CodecError.
"""

from __future__ import annotations

import functools
import math
import struct
from collections.abc import Iterable, Sequence
from typing import Any, NamedTuple

from pymavlink.dialects.v20 import common as mavlink2

from comms.mavlink_frames import (CARRY, CONVERSION_ERRORS, FROM_WIRE, TO_WIRE, CodecError, Wire, carry_checked,
                                  valid_id)
from comms.mavlink_layout import (
    CHECKSUM_LEN,
    COMPID_OFFSET,
    HEADER_LEN,
    IFLAG_SIGNED,
    MAGIC_V2,
    MIN_FRAME_LEN,
    OVERHEAD_LEN,
    SEQUENCE_OFFSET,
    SIGNATURE_LEN,
    SYSID_OFFSET,
    announced_length,
    message_id,
)
from comms.messages import Message, ObstacleSet, UavStateMsg, UsvStateMsg
from comms.signing import Signer

__all__ = [
    "CodecError",
    "as_fence_carries",
    "FrameHeader",
    "Heartbeat",
    "MavlinkCodec",
    "centres_from_fence_items",
    "radii_from_fence_items",
    "UNSET_FENCE_RADIUS_M",
    "decode_heartbeat",
    "decode_mavlink",
    "fence_items",
    "frame_header",
]

LOCAL_INT_SCALE = 1e4  # MISSION_ITEM_INT x, y in a local frame: metres * 1e4 (common.xml)
# The radius an ObstacleSet without radii travels with (param1 must be positive). The fleet's senders (the
# GCS, a vehicle reporting its fence) always give each zone its R_olo; only hand-made sets go without.
UNSET_FENCE_RADIUS_M = 1.0

_HEADER = struct.Struct("<BBBBBBBHB")
_CHECKSUM = struct.Struct("<H")
_FLOAT32 = struct.Struct("<f")
_mcrf4xx = getattr(mavlink2, "mcrf4xx", None)  # fastcrc's CRC-16/MCRF4XX, when pymavlink found it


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


# --- framing: the one path every frame is built and read by ------------------------------------------


def _checksum(data: bytes, crc_extra: bytes) -> int:
    """MAVLink's X.25 CRC over the header without its magic byte and the payload, then CRC_EXTRA."""
    if _mcrf4xx is not None:
        return _mcrf4xx(crc_extra, _mcrf4xx(data, 0xFFFF))
    crc = mavlink2.x25crc(data)
    crc.accumulate(crc_extra)
    return crc.crc


def _frame(wire: Wire, payload: bytes, seq: int, sysid: int, compid: int, signer: Signer | None,
           link_id: int | None = None) -> bytes:
    payload = payload.rstrip(b"\x00") or b"\x00"  # MAVLink 2 drops trailing zeros, keeps one byte
    flags = IFLAG_SIGNED if signer is not None else 0
    header = _HEADER.pack(MAGIC_V2, len(payload), flags, 0, seq, sysid, compid, wire.msgid & 0xFFFF, wire.msgid >> 16)
    body = header[1:] + payload
    frame = header[:1] + body + _CHECKSUM.pack(_checksum(body, wire.crc_extra))
    return frame if signer is None else frame + signer.block(frame, link_id)


def _unframe(frame: Any) -> tuple[Any, int, int, int, int, tuple]:
    """(pymavlink message class, seq, sysid, compid, payload length, field values in wire order)."""
    if not isinstance(frame, (bytes, bytearray, memoryview)):
        raise CodecError(f"a frame is bytes, not {type(frame).__name__}")
    frame = bytes(frame)
    n = len(frame)
    if n < MIN_FRAME_LEN:
        raise CodecError(f"truncated frame: {n} bytes, a MAVLink 2 frame has at least {MIN_FRAME_LEN}")
    if frame[0] != MAGIC_V2:
        raise CodecError(f"not a MAVLink 2 frame: first byte 0x{frame[0]:02x}, expected 0x{MAGIC_V2:02x}")
    mlen, incompat = frame[1], frame[2]
    if incompat & ~IFLAG_SIGNED:
        raise CodecError(f"unknown incompatibility flags 0x{incompat:02x}")
    expected = announced_length(frame)
    if n < expected:
        raise CodecError(f"truncated frame: {n} bytes, its header announces {expected}")
    if n > expected:
        raise CodecError(f"{n - expected} bytes after the end of the frame (one frame per payload)")
    cls = mavlink2.mavlink_map.get(message_id(frame))
    if cls is None:
        raise CodecError(f"unknown message id {message_id(frame)}")
    end = n - (SIGNATURE_LEN if incompat else 0)  # one past the CRC
    if frame[end - 2] | frame[end - 1] << 8 != _checksum(frame[1:end - CHECKSUM_LEN], bytes((cls.crc_extra,))):
        raise CodecError(f"bad CRC in a {cls.msgname} frame")
    layout = cls.unpacker
    if mlen > layout.size:
        raise CodecError(f"{cls.msgname} payload of {mlen} bytes, longer than its {layout.size}")
    payload = frame[HEADER_LEN:end - CHECKSUM_LEN]
    if mlen < layout.size:
        payload += bytes(layout.size - mlen)
    return cls, frame[SEQUENCE_OFFSET], frame[SYSID_OFFSET], frame[COMPID_OFFSET], mlen, layout.unpack(payload)


@functools.lru_cache(maxsize=None)  # one entry per message class of the dialect at most
def _generic_wire(cls: Any) -> Wire:
    return Wire(cls.id, cls.msgname, bytes((cls.crc_extra,)), cls.unpacker)


def _mavlink_message(frame: bytes, cls: Any, seq: int, src: int, comp: int, mlen: int, values: tuple) -> Any:
    """The pymavlink message object of a frame :func:`_unframe` read, as ``MAVLink.decode`` builds it:
    the constructor's fields (arrays as lists, strings without their trailing zeros) and the frame's header."""
    by_name, i = {}, 0
    for name, length in zip(cls.ordered_fieldnames, cls.lengths):
        value = values[i]
        if isinstance(value, bytes):
            by_name[name] = value.rstrip(b"\x00")
            i += 1
        elif length == 1:
            by_name[name] = value
            i += 1
        else:
            by_name[name] = list(values[i:i + length])
            i += length
    try:
        msg = cls(*(by_name[name] for name in cls.fieldnames))
    except CONVERSION_ERRORS as exc:
        raise CodecError(f"cannot decode {cls.msgname}: {exc}") from exc
    signed = bool(frame[2] & IFLAG_SIGNED)
    msg._header = mavlink2.MAVLink_header(cls.id, frame[2], frame[3], mlen, seq, src, comp)
    msg._msgbuf = bytearray(frame)
    msg._payload = frame[HEADER_LEN:len(frame) - CHECKSUM_LEN - (SIGNATURE_LEN if signed else 0)]
    msg._crc = _CHECKSUM.unpack_from(frame, HEADER_LEN + mlen)[0]
    return msg


def frame_header(frame: bytes) -> FrameHeader:
    """The header of a valid MAVLink 2 frame of any common-dialect message; raises CodecError."""
    cls, seq, sysid, compid, mlen, _ = _unframe(frame)
    return FrameHeader(seq, sysid, compid, cls.id, mlen)


# --- messages ---------------------------------------------------------------------------------------


def _wire_values(source_system: int, message: Any) -> tuple[Wire, int, tuple]:
    to_wire = TO_WIRE.get(type(message))
    if to_wire is None:
        if isinstance(message, ObstacleSet):
            raise CodecError("an ObstacleSet travels as a fence mission, not one frame: use fence_items()")
        raise CodecError(f"{type(message).__name__} is not a fleet message")
    try:
        return to_wire(source_system, message)
    except CodecError:
        raise
    except CONVERSION_ERRORS as exc:
        raise CodecError(f"cannot encode {type(message).__name__}: {exc}") from exc


def _payload(wire: Wire, values: tuple, message: Any) -> bytes:
    try:
        return wire.layout.pack(*values)
    except CONVERSION_ERRORS as exc:  # e.g. a value outside the float32 range
        raise CodecError(f"cannot encode {type(message).__name__} as {wire.name}: {exc}") from exc


def _message(msgid: int, values: tuple, src: int, sysid: Any, state_type: Any) -> Message:
    try:
        return FROM_WIRE[msgid](values, src, sysid, state_type)
    except CodecError:
        raise
    except CONVERSION_ERRORS as exc:
        raise CodecError(f"cannot decode {mavlink2.mavlink_map[msgid].msgname}: {exc}") from exc


class MavlinkCodec:
    """A MAVLink 2 sender (``source_system``, ``source_component``, each 1..255) and the fleet's decoder.

    Every frame returned by :meth:`encode`, :meth:`encode_mavlink` or
    :meth:`heartbeat` takes the next sequence number of its source system,
    mod 256, and is signed by ``signer`` when one is given. Not thread-safe.
    """

    def __init__(self, source_system: int, source_component: int, signer: Signer | None = None) -> None:
        self.source_system = valid_id(source_system, "source_system")
        self.source_component = valid_id(source_component, "source_component")
        self.signer = signer
        self._sequences: dict[int, int] = {}
        self._mav = mavlink2.MAVLink(None, srcSystem=self.source_system, srcComponent=self.source_component)

    def next_sequence(self, source_system: int | None = None) -> int:
        """The sequence number of the next frame from ``source_system`` (by default this codec's)."""
        return self._sequences.get(self.source_system if source_system is None else source_system, 0)

    def _take_sequence(self, sysid: int) -> int:
        seq = self._sequences.get(sysid, 0)
        self._sequences[sysid] = (seq + 1) & 0xFF
        return seq

    def encode(self, message: Message, *, link_id: int | None = None) -> bytes:
        """One MAVLink 2 frame of ``message``; CodecError for a message it cannot carry.

        ``link_id``: the signature's link id, when not the signer's own."""
        wire, src, values = _wire_values(self.source_system, message)
        payload = _payload(wire, values, message)
        return _frame(wire, payload, self._take_sequence(src), src, self.source_component, self.signer, link_id)

    def decode(self, frame: bytes, *, sysid: int | None = None,
               state_type: type[UsvStateMsg] | type[UavStateMsg] | None = None) -> Message:
        """The message of one frame; CodecError, and no other exception, for anything else.

        ``sysid`` (the vehicle the key expression names) and ``state_type``
        (UsvStateMsg or UavStateMsg, the vehicle's kind) are required for an
        ODOMETRY frame, which carries neither, and ignored for any other: a
        vehicle's own messages carry its sysid as their source system.
        """
        return self.decode_with_source(frame, sysid=sysid, state_type=state_type)[1]

    def decode_with_source(self, frame: bytes, *, sysid: int | None = None,
                           state_type: type[UsvStateMsg] | type[UavStateMsg] | None = None) -> tuple[int, Message]:
        """(the frame's source system, :meth:`decode` of it): a receiver checks the sender of a state with it."""
        cls, _, src, _, _, values = _unframe(frame)
        if cls.id not in FROM_WIRE:
            raise CodecError(f"{cls.msgname} is not a fleet message")
        return src, _message(cls.id, values, src, sysid, state_type)

    def round_trip(self, message: Message) -> Message:
        """``decode(encode(message), sysid=<its sysid>, state_type=type(message))``, without the frame.

        It takes no sequence number. An ObstacleSet comes back with its centres
        and radii as fence items carry them (:func:`fence_items`, 1e-4 m, float32) and its time unchanged.
        """
        if isinstance(message, ObstacleSet):
            items = fence_items(message.centres_m, message.radii_m or UNSET_FENCE_RADIUS_M)
            radii = tuple(_FLOAT32.unpack(_FLOAT32.pack(item.param1))[0] for item in items)  # param1 is a float32
            return ObstacleSet(message.time_s, centres_from_fence_items(items), radii)
        carry = CARRY.get(type(message))  # the same values, rounding only the fields the message uses
        if carry is not None:
            return carry_checked(carry, message)
        wire, src, values = _wire_values(self.source_system, message)
        values = wire.layout.unpack(_payload(wire, values, message))
        return _message(wire.msgid, values, src, getattr(message, "sysid", None), type(message))

    def frame_size(self, message: Message) -> int:
        """Length in bytes of the unsigned frame of ``message`` (add SIGNATURE_LEN when signed); takes no
        sequence number."""
        wire, _, values = _wire_values(self.source_system, message)
        payload = _payload(wire, values, message).rstrip(b"\x00") or b"\x00"
        return OVERHEAD_LEN + len(payload)

    def encode_mavlink(self, msg: Any) -> bytes:
        """A frame of any pymavlink common-dialect message (a fence item, say) from this codec's source.

        pymavlink's generated serializer makes the payload (its ``pack``, unsigned: the one place
        that knows each message's fields); the frame around it is this module's, as for every frame."""
        try:
            payload = msg.pack(self._mav)[HEADER_LEN:-CHECKSUM_LEN]
        except (mavlink2.MAVError, *CONVERSION_ERRORS) as exc:
            raise CodecError(f"cannot encode {msg!r}: {exc}") from exc
        wire = _generic_wire(type(msg))
        return _frame(wire, payload, self._take_sequence(self.source_system), self.source_system,
                      self.source_component, self.signer)

    def heartbeat(self, mav_type: int, system_status: int, custom_mode: int, *,
                  autopilot: int = mavlink2.MAV_AUTOPILOT_GENERIC,
                  base_mode: int = mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED) -> bytes:
        """A HEARTBEAT frame (MAV_TYPE ``mav_type``, MAV_STATE ``system_status``) from this codec's source."""
        return self.encode_mavlink(mavlink2.MAVLink_heartbeat_message(
            mav_type, autopilot, base_mode, custom_mode, system_status, 3))


def decode_mavlink(frame: bytes) -> Any:
    """The pymavlink message object of a valid MAVLink 2 frame of any common-dialect message (equal to what
    pymavlink's ``MAVLink.decode`` gives); CodecError for anything else. Signatures are not checked here."""
    cls, seq, src, comp, mlen, values = _unframe(frame)
    return _mavlink_message(bytes(frame), cls, seq, src, comp, mlen, values)


def decode_heartbeat(frame: bytes) -> Heartbeat:
    """The fields of a HEARTBEAT frame; CodecError for anything else."""
    cls, _, src, comp, _, v = _unframe(frame)
    if cls is not mavlink2.MAVLink_heartbeat_message:
        raise CodecError(f"{cls.msgname} is not a HEARTBEAT")
    custom_mode, mav_type, autopilot, base_mode, system_status, _ = v
    return Heartbeat(src, comp, mav_type, autopilot, base_mode, custom_mode, system_status)


# --- obstacles as fence items -----------------------------------------------------------------------


def _local_int(metres: Any) -> int:
    try:
        value = round(metres * LOCAL_INT_SCALE)
    except CONVERSION_ERRORS as exc:
        raise CodecError(f"fence coordinate {metres!r} m: {exc}") from exc
    if not -(1 << 31) <= value < 1 << 31:
        raise CodecError(f"fence coordinate {metres!r} m does not fit MISSION_ITEM_INT (int32 of 1e-4 m)")
    return value


def fence_items(centres_m: Iterable[Sequence[float]], radius_m: float | Sequence[float], *,
                target_system: int = 0, target_component: int = 0) -> list[Any]:
    """One MISSION_ITEM_INT per circular exclusion zone, ``seq`` 0, 1, ...

    MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION, MAV_FRAME_LOCAL_NED, mission_type
    MAV_MISSION_TYPE_FENCE, param1 = ``radius_m`` (one for every zone, or one
    per centre), x = north and y = east in 1e-4 m (int32), z = 0.
    ``centres_m`` are scenario (x east, y north) pairs; target 0/0 addresses
    every system. pymavlink message objects, for the mission protocol (frame
    one with :meth:`MavlinkCodec.encode_mavlink`).
    """
    centres_m = list(centres_m)
    radii = list(radius_m) if isinstance(radius_m, (list, tuple)) else [radius_m] * len(centres_m)
    if len(radii) != len(centres_m):
        raise CodecError(f"{len(radii)} fence radii for {len(centres_m)} centres")
    for r in radii:
        if isinstance(r, bool) or not isinstance(r, (int, float)) or not math.isfinite(r) or r <= 0.0:
            raise CodecError(f"fence radius {r!r} m is not a positive number")
    items = []
    for seq, (centre, radius) in enumerate(zip(centres_m, radii)):
        try:
            x_m, y_m = centre
        except (TypeError, ValueError) as exc:
            raise CodecError(f"fence centre {centre!r} is not an (x, y) pair") from exc
        items.append(mavlink2.MAVLink_mission_item_int_message(
            target_system, target_component, seq, mavlink2.MAV_FRAME_LOCAL_NED,
            mavlink2.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION, 0, 1, float(radius), 0.0, 0.0, 0.0,
            _local_int(y_m), _local_int(x_m), 0.0, mavlink2.MAV_MISSION_TYPE_FENCE))
    return items


def as_fence_carries(centres: Iterable[Sequence[float]]) -> list[tuple[float, float]]:
    """``centres`` as fence items carry them (1e-4 m): where the vehicles of a wire-exact run see the buoys."""
    return list(centres_from_fence_items(fence_items(list(centres), UNSET_FENCE_RADIUS_M)))


def centres_from_fence_items(items: Iterable[Any]) -> tuple[tuple[float, float], ...]:
    """Scenario (x east, y north) centres of circular-exclusion fence items, in the order given."""
    centres = []
    for item in items:
        try:
            ok = (item.get_type() == "MISSION_ITEM_INT"
                  and item.command == mavlink2.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION
                  and item.frame == mavlink2.MAV_FRAME_LOCAL_NED
                  and item.mission_type == mavlink2.MAV_MISSION_TYPE_FENCE)
            centre = (item.y / LOCAL_INT_SCALE, item.x / LOCAL_INT_SCALE) if ok else None
        except CONVERSION_ERRORS as exc:
            raise CodecError(f"{item!r} is not a MISSION_ITEM_INT") from exc
        if centre is None:
            raise CodecError(f"{item!r} is not a circular exclusion zone in MAV_FRAME_LOCAL_NED")
        centres.append(centre)
    return tuple(centres)


def radii_from_fence_items(items: Iterable[Any]) -> tuple[float, ...]:
    """The radius (param1, m) of each circular-exclusion fence item; CodecError for one not positive."""
    radii = []
    for item in items:
        radius = getattr(item, "param1", None)
        if isinstance(radius, bool) or not isinstance(radius, (int, float)) or not math.isfinite(radius) \
                or radius <= 0.0:
            raise CodecError(f"fence radius {radius!r} m is not a positive number")
        radii.append(float(radius))
    return tuple(radii)
