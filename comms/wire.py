"""The fleet's messages on the Zenoh bus: MAVLink 2 frames, with the key as context.

:class:`FleetWire` gives :class:`comms.zenoh_bus.ZenohBus` its ``encode`` and
``decode``. A state frame (ODOMETRY) does not say which vehicle it describes:
the key does, and the scenario says whether that vehicle is a USV or a UAV.
The fence travels fleet-wide as one payload: a MISSION_COUNT followed by its
MISSION_ITEM_INT circular exclusion zones (the snapshot the GCS streams; the
acknowledged mission-protocol upload is a separate exchange).

Signing (docs/security.md). A wire given the fleet's key signs every frame it
encodes, with its source system as the link id (one link per process: every
process has its own sysid), and :meth:`FleetWire.decode` first puts every frame
of a payload through the :class:`comms.signing.Verifier` with the key as the
channel: a frame it refuses raises :class:`comms.signing.SignatureRejected`
(a CodecError), which the Zenoh bus counts as ``signature_rejected``. Each key
also says what may travel on it (:func:`expected_on`): its stream's message
ids; on a vehicle's own streams (actuator, position, telemetry, heartbeat,
command ack, mission reply, its fence) only that sysid sends; a state names no
vehicle, so the physics signs each vehicle's state with that vehicle's sysid
as the link id, and a state key takes only that link id. A signed frame that
does not fit its key was taken from another key: refused as a replay. Without
a key the wire sends unsigned frames and reads signed ones unchecked.
"""

from __future__ import annotations

from collections.abc import Mapping
from functools import lru_cache
from typing import TYPE_CHECKING, NamedTuple

from pymavlink.dialects.v20 import common as mavlink2

from comms import keys
from comms.mavlink_codec import (
    CodecError,
    Heartbeat,
    MavlinkCodec,
    centres_from_fence_items,
    decode_heartbeat,
    fence_items,
    frame_header,
)
from comms.messages import CommandAck, Message, ObstacleSet, UavStateMsg, UsvStateMsg, VehicleCommand
from comms.signing import REASONS, SIGNATURE_LEN, Expected, Signer, Verifier

if TYPE_CHECKING:
    from comms.signing_key import SigningKey

PHYSICS_SYSID = 250
GCS_SYSID = 255
RECORDER_SYSID = 254
COMPONENT_ID = mavlink2.MAV_COMP_ID_AUTOPILOT1
FENCE_RADIUS_M = 1.0

_HEADER_AND_CRC = 12  # MAVLink 2: 10 header bytes + 2 CRC bytes around the payload
_SIGNED_FLAG = mavlink2.MAVLINK_IFLAG_SIGNED
# Streams on fleet/<id>/<sysid>/... that only <sysid> itself sends.
SENDER_KEYED = frozenset({keys.ACTUATOR, keys.POSITION, keys.TELEMETRY, keys.HEARTBEAT, keys.COMMAND_ACK,
                          keys.MISSION_REPLY, keys.FENCE})
_MISSION_IDS = frozenset(cls.id for cls in mavlink2.mavlink_map.values() if cls.msgname.startswith("MISSION_"))
STREAM_MESSAGE_IDS = {
    keys.STATE: frozenset({mavlink2.MAVLINK_MSG_ID_ODOMETRY}),
    keys.ACTUATOR: frozenset({mavlink2.MAVLINK_MSG_ID_HIL_ACTUATOR_CONTROLS}),
    keys.POSITION: frozenset({mavlink2.MAVLINK_MSG_ID_LOCAL_POSITION_NED}),
    keys.TELEMETRY: frozenset({mavlink2.MAVLINK_MSG_ID_DEBUG_FLOAT_ARRAY}),
    keys.HEARTBEAT: frozenset({mavlink2.MAVLINK_MSG_ID_HEARTBEAT}),
    keys.COMMAND: frozenset({mavlink2.MAVLINK_MSG_ID_COMMAND_LONG}),
    keys.COMMAND_ACK: frozenset({mavlink2.MAVLINK_MSG_ID_COMMAND_ACK}),
    keys.LEADER: frozenset({mavlink2.MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED}),
    keys.FENCE: frozenset({mavlink2.MAVLINK_MSG_ID_MISSION_COUNT, mavlink2.MAVLINK_MSG_ID_MISSION_ITEM_INT}),
    keys.MISSION: _MISSION_IDS,
    keys.MISSION_REPLY: _MISSION_IDS,
}


class HeartbeatMsg(NamedTuple):
    """HEARTBEAT of one process: its MAV_TYPE and MAV_STATE."""

    sysid: int
    mav_type: int
    system_status: int
    custom_mode: int


STATE_TYPES = {"usv": UsvStateMsg, "uav": UavStateMsg}


class FleetWire:
    """Encode and decode for one process (its MAVLink source system), signed when given a key."""

    def __init__(self, source_system: int, vehicle_kinds: Mapping[int, str], key: SigningKey | None = None) -> None:
        self.key_id = key.key_id if key is not None else None
        self._verifier = Verifier(key.secret) if key is not None else None
        signer = Signer(key.secret, link_id=source_system) if key is not None else None
        self.codec = MavlinkCodec(source_system, COMPONENT_ID, signer)
        self._state_types = {sysid: STATE_TYPES[kind] for sysid, kind in vehicle_kinds.items()}
        self._parser = mavlink2.MAVLink(None)

    @property
    def signed(self) -> bool:
        """True when this wire signs what it sends and verifies what it reads."""
        return self._verifier is not None

    def frame_size(self, message: Message) -> int:
        """Bytes of the frame that carries ``message``, the signature included when the wire signs."""
        return self.codec.frame_size(message) + (SIGNATURE_LEN if self.signed else 0)

    def rejections(self) -> dict[str, int]:
        """Frames the verifier refused, per reason (all 0 without signing)."""
        return self._verifier.rejected() if self._verifier is not None else dict.fromkeys(REASONS, 0)

    def verify(self, payload: bytes, key: str) -> bytes:
        """``payload`` when each of its frames passes the signing policy on ``key`` (no-op without a key).

        SignatureRejected for a refused frame, CodecError for one that cannot be split out.
        """
        if self._verifier is None:
            return payload
        expected = expected_on(key)
        if _one_frame(payload):
            self._verifier.check(payload, key, expected)
        else:
            for frame in split_frames(payload):
                self._verifier.check(frame, key, expected)
        return payload

    def encode(self, message: Message | HeartbeatMsg) -> bytes:
        if isinstance(message, ObstacleSet):
            return self._encode_fence(message)
        if isinstance(message, HeartbeatMsg):
            return self.codec.heartbeat(message.mav_type, message.system_status, message.custom_mode)
        if isinstance(message, mavlink2.MAVLink_message):
            return self.codec.encode_mavlink(message)
        if isinstance(message, VehicleCommand):
            return self.codec.encode_mavlink(mavlink2.MAVLink_command_long_message(
                message.target_sysid, COMPONENT_ID, message.command, 0, *message.params))
        if isinstance(message, CommandAck):
            return self.codec.encode_mavlink(mavlink2.MAVLink_command_ack_message(
                message.command, message.result, 0, 0, message.target_sysid, 0))
        if isinstance(message, (UsvStateMsg, UavStateMsg)):
            return self.codec.encode(message, link_id=message.sysid)  # the state key takes only this link id
        return self.codec.encode(message)

    def round_trip(self, message: Message) -> Message:
        """What a receiver of ``message`` gets from the wire, without building frames."""
        carried = self.codec.round_trip(message)
        if isinstance(carried, ObstacleSet):
            return ObstacleSet(0.0, carried.centres_m)
        return carried

    def decode(self, payload: bytes, key: str) -> Message | HeartbeatMsg:
        """The message on ``key``, verified; SignatureRejected or CodecError (ValueErrors) otherwise."""
        return self.decode_verified(self.verify(payload, key), key)

    def decode_verified(self, payload: bytes, key: str) -> Message | HeartbeatMsg:
        """The message on ``key`` of a payload :meth:`verify` has passed; CodecError for anything unreadable."""
        try:
            _, sender, stream = keys.parse_key(key)
        except ValueError as exc:
            raise CodecError(str(exc)) from None
        if stream == keys.FENCE:
            return self._decode_fence(payload)
        if stream in (keys.MISSION, keys.MISSION_REPLY):
            frame_header(payload)
            try:
                return self._parser.decode(bytearray(payload))
            except mavlink2.MAVError as exc:
                raise CodecError(f"mission frame: {exc}") from None
        if stream in (keys.COMMAND, keys.COMMAND_ACK):
            return self._decode_command(payload)
        if stream == keys.HEARTBEAT:
            hb: Heartbeat = decode_heartbeat(payload)
            return HeartbeatMsg(hb.source_system, hb.mav_type, hb.system_status, hb.custom_mode)
        if stream == keys.STATE:
            sysid = int(sender) if sender.isdigit() else -1
            state_type = self._state_types.get(sysid)
            if state_type is None:
                raise CodecError(f"{key}: no vehicle with sysid {sender} in this fleet")
            return self.codec.decode(payload, sysid=sysid, state_type=state_type)
        return self.codec.decode(payload)

    def _decode_command(self, payload: bytes) -> VehicleCommand | CommandAck:
        header = frame_header(payload)
        try:
            msg = self._parser.decode(bytearray(payload))
        except mavlink2.MAVError as exc:
            raise CodecError(f"command frame: {exc}") from None
        if msg.get_type() == "COMMAND_LONG":
            return VehicleCommand(msg.target_system, msg.command, (msg.param1, msg.param2, msg.param3, msg.param4,
                                                                  msg.param5, msg.param6, msg.param7),
                                  header.source_system)
        if msg.get_type() == "COMMAND_ACK":
            return CommandAck(header.source_system, msg.command, msg.result, msg.target_system)
        raise CodecError(f"{msg.get_type()} on a command stream")

    def _encode_fence(self, fence: ObstacleSet) -> bytes:
        items = fence_items(fence.centres_m, FENCE_RADIUS_M)
        count = mavlink2.MAVLink_mission_count_message(0, 0, len(items), mavlink2.MAV_MISSION_TYPE_FENCE)
        return b"".join(self.codec.encode_mavlink(m) for m in [count, *items])

    def _decode_fence(self, payload: bytes) -> ObstacleSet:
        frames = split_frames(payload)
        try:
            messages = [self._parser.decode(bytearray(f)) for f in frames]
        except mavlink2.MAVError as exc:
            raise CodecError(f"fence payload: {exc}") from None
        if not messages or messages[0].get_type() != "MISSION_COUNT" or messages[0].count != len(messages) - 1:
            raise CodecError("fence payload is not a MISSION_COUNT followed by its items")
        return ObstacleSet(0.0, centres_from_fence_items(messages[1:]))


@lru_cache(maxsize=4096)  # bounded: keys come from the network
def expected_on(key: str) -> Expected:
    """What a signed frame on ``key`` must be: its stream's messages, from its own vehicle or link."""
    try:
        _, sender, stream = keys.parse_key(key)
    except ValueError as exc:
        raise CodecError(str(exc)) from None
    sysid = int(sender) if sender.isdigit() else None
    return Expected(source_system=sysid if stream in SENDER_KEYED else None,
                    link_id=sysid if stream == keys.STATE else None,
                    message_ids=STREAM_MESSAGE_IDS.get(stream, frozenset()))


def _one_frame(payload: bytes) -> bool:
    """Whether ``payload`` is as long as the one frame its first header announces."""
    return len(payload) >= 3 and len(payload) == (
        _HEADER_AND_CRC + payload[1] + (SIGNATURE_LEN if payload[2] & _SIGNED_FLAG else 0))


def split_frames(payload: bytes) -> list[bytes]:
    """The MAVLink 2 frames of a payload that holds one or several, each checked."""
    frames = []
    offset = 0
    while offset < len(payload):
        if len(payload) < offset + 3:
            raise CodecError("fence payload ends inside a frame header")
        length = _HEADER_AND_CRC + payload[offset + 1]
        if payload[offset + 2] & _SIGNED_FLAG:
            length += SIGNATURE_LEN
        frame = payload[offset:offset + length]
        frame_header(frame)  # checks the magic byte, the length and the CRC
        frames.append(frame)
        offset += length
    return frames
