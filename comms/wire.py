"""The fleet's messages on the Zenoh bus: MAVLink 2 frames, with the key as context.

:class:`FleetWire` gives :class:`comms.zenoh_bus.ZenohBus` its ``encode`` and
``decode``. A state frame (ODOMETRY) does not say which vehicle it describes:
the key does, and the scenario says whether that vehicle is a USV or a UAV.
The fence travels fleet-wide as one payload: a MISSION_COUNT followed by its
MISSION_ITEM_INT circular exclusion zones (the snapshot the GCS streams; the
acknowledged mission-protocol upload is a separate exchange).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import NamedTuple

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

PHYSICS_SYSID = 250
GCS_SYSID = 255
RECORDER_SYSID = 254
COMPONENT_ID = mavlink2.MAV_COMP_ID_AUTOPILOT1
FENCE_RADIUS_M = 1.0

_HEADER_AND_CRC = 12  # MAVLink 2: 10 header bytes + 2 CRC bytes around the payload
_SIGNATURE = 13
_SIGNED_FLAG = 0x01


class HeartbeatMsg(NamedTuple):
    """HEARTBEAT of one process: its MAV_TYPE and MAV_STATE."""

    sysid: int
    mav_type: int
    system_status: int
    custom_mode: int


class RadioStatusMsg(NamedTuple):
    """RADIO_STATUS of one vehicle's inbound radio links, as a SiK radio reports its own:
    ``rx_errors`` frames lost since start (modulo 65,536), ``tx_buffer_free_pct`` of the fullest
    bandwidth queue; RSSI and noise are not modelled (sent as 255, unknown)."""

    sysid: int
    rx_errors: int
    tx_buffer_free_pct: int


UNKNOWN_U8 = 255
STATE_TYPES = {"usv": UsvStateMsg, "uav": UavStateMsg}

# Streams whose key names the sender: a frame on fleet/<id>/<sysid>/<stream> must carry MAVLink
# source system <sysid>. The router's access control lets a role put only on its own keys; this
# makes the key, and so the access control, also settle who a message is from.
SENDER_KEYED = frozenset({keys.ACTUATOR, keys.POSITION, keys.TELEMETRY, keys.HEARTBEAT, keys.COMMAND_ACK,
                          keys.MISSION_REPLY, keys.FENCE, keys.RADIO})
_SOURCE_SYSTEM_OFFSET = 5  # MAVLink 2: magic, len, incompat flags, compat flags, seq, sysid


class FleetWire:
    """Encode and decode for one process (its MAVLink source system)."""

    def __init__(self, source_system: int, vehicle_kinds: Mapping[int, str]) -> None:
        self.codec = MavlinkCodec(source_system, COMPONENT_ID)
        self._state_types = {sysid: STATE_TYPES[kind] for sysid, kind in vehicle_kinds.items()}
        self._parser = mavlink2.MAVLink(None)

    def encode(self, message: Message | HeartbeatMsg) -> bytes:
        if isinstance(message, ObstacleSet):
            return self._encode_fence(message)
        if isinstance(message, HeartbeatMsg):
            return self.codec.heartbeat(message.mav_type, message.system_status, message.custom_mode)
        if isinstance(message, RadioStatusMsg):
            return self.codec.encode_mavlink(mavlink2.MAVLink_radio_status_message(
                UNKNOWN_U8, UNKNOWN_U8, message.tx_buffer_free_pct, UNKNOWN_U8, UNKNOWN_U8,
                message.rx_errors % 65536, 0))
        if isinstance(message, mavlink2.MAVLink_message):
            return self.codec.encode_mavlink(message)
        if isinstance(message, VehicleCommand):
            return self.codec.encode_mavlink(mavlink2.MAVLink_command_long_message(
                message.target_sysid, COMPONENT_ID, message.command, 0, *message.params))
        if isinstance(message, CommandAck):
            return self.codec.encode_mavlink(mavlink2.MAVLink_command_ack_message(
                message.command, message.result, 0, 0, message.target_sysid, 0))
        return self.codec.encode(message)

    def round_trip(self, message: Message) -> Message:
        """What a receiver of ``message`` gets from the wire, without building frames."""
        carried = self.codec.round_trip(message)
        if isinstance(carried, ObstacleSet):
            return ObstacleSet(0.0, carried.centres_m)
        return carried

    def decode(self, payload: bytes, key: str) -> Message | HeartbeatMsg:
        """The message on ``key``; CodecError (a ValueError) for anything unreadable."""
        try:
            _, sender, stream = keys.parse_key(key)
        except ValueError as exc:
            raise CodecError(str(exc)) from None
        if stream in SENDER_KEYED and sender.isdigit():
            _check_sender(payload, int(sender), key)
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
        if stream == keys.RADIO:
            header = frame_header(payload)
            try:
                msg = self._parser.decode(bytearray(payload))
            except mavlink2.MAVError as exc:
                raise CodecError(f"radio frame: {exc}") from None
            if msg.get_type() != "RADIO_STATUS":
                raise CodecError(f"{msg.get_type()} on the radio stream")
            return RadioStatusMsg(header.source_system, msg.rxerrors, msg.txbuf)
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


def _check_sender(payload: bytes, sysid: int, key: str) -> None:
    """CodecError unless every frame of ``payload`` has source system ``sysid`` (frames are checked by the decode)."""
    offset = 0
    while offset + _SOURCE_SYSTEM_OFFSET < len(payload):
        source = payload[offset + _SOURCE_SYSTEM_OFFSET]
        if source != sysid:
            raise CodecError(f"{key}: a frame from sysid {source} on the key of sysid {sysid}")
        offset += _HEADER_AND_CRC + payload[offset + 1] + (_SIGNATURE if payload[offset + 2] & _SIGNED_FLAG else 0)


def split_frames(payload: bytes) -> list[bytes]:
    """The MAVLink 2 frames of a payload that holds one or several, each checked."""
    frames = []
    offset = 0
    while offset < len(payload):
        if len(payload) < offset + 3:
            raise CodecError("fence payload ends inside a frame header")
        length = _HEADER_AND_CRC + payload[offset + 1]
        if payload[offset + 2] & _SIGNED_FLAG:
            length += _SIGNATURE
        frame = payload[offset:offset + length]
        frame_header(frame)  # checks the magic byte, the length and the CRC
        frames.append(frame)
        offset += length
    return frames
