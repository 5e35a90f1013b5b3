"""The fleet's messages on the Zenoh bus: MAVLink 2 frames, with the key as context.

:class:`FleetWire` gives :class:`comms.zenoh_bus.ZenohBus` its ``encode`` and
``decode``. A state frame (ODOMETRY) does not say which vehicle it describes:
the key does, and the scenario says whether that vehicle is a USV or a UAV.
The fence travels fleet-wide as one payload: a MISSION_COUNT followed by its
MISSION_ITEM_INT circular exclusion zones (the snapshot the GCS streams; the
acknowledged mission-protocol upload is a separate exchange).

What ``decode`` accepts on each stream of ``fleet/<id>/<sysid>/<stream>``
(anything else raises :class:`comms.validation.RejectedMessage`), on a key
the fleet writes (:func:`comms.keys.parse_fleet_key`: any other, such as
``fleet/<id>/02/actuator``, raises :class:`NonCanonicalKey` before a frame
is looked at):

============== ===================================== ==============================================
stream         message                               sender / target the key fixes
============== ===================================== ==============================================
state          ODOMETRY of the vehicle's kind         <sysid> a vehicle of the fleet, source = physics
actuator       HIL_ACTUATOR_CONTROLS, its channels    source = <sysid>, a vehicle of the fleet
position       LOCAL_POSITION_NED                     source = <sysid>, a vehicle of the fleet
telemetry      DEBUG_FLOAT_ARRAY "ctrl"               source = <sysid>, a vehicle of the fleet
heartbeat      HEARTBEAT                              source = <sysid>
command        COMMAND_LONG, COMMAND_INT, SET_MODE    target = <sysid>, a vehicle of the fleet
command_ack    COMMAND_ACK, AUTOPILOT_VERSION         source = <sysid>, a vehicle of the fleet
mission        a mission-protocol message             target = <sysid> (or 0), a vehicle of the fleet
mission_reply  a mission-protocol message             source = <sysid>, a vehicle of the fleet
param          PARAM_REQUEST_LIST, _READ, PARAM_SET   target = <sysid> (or 0), a vehicle of the fleet
param_reply    PARAM_VALUE, PARAM_ERROR, STATUSTEXT   source = <sysid>, a vehicle of the fleet
leader         SET_POSITION_TARGET_LOCAL_NED          <sysid> = all, source = the GCS
fence          MISSION_COUNT + MISSION_ITEM_INTs      all: source = the GCS; <sysid>: source = <sysid>
radio          RADIO_STATUS                           source = <sysid>, component 1 or its radio (68)
============== ===================================== ==============================================

and every decoded message passes :func:`comms.validation.check` with the
wire's bounds (finite values, physically plausible magnitudes).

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
Unsigned, only a RADIO_STATUS from the radio component of the vehicle a
radio key names passes (``RadioStatusMsg.from_radio``; docs/security.md).
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from functools import lru_cache
from typing import TYPE_CHECKING, Any, NamedTuple

from pymavlink.dialects.v20 import common as mavlink2

from comms import keys
from comms.mavlink_codec import (
    CodecError,
    Heartbeat,
    MavlinkCodec,
    centres_from_fence_items,
    radii_from_fence_items,
    UNSET_FENCE_RADIUS_M,
    decode_heartbeat,
    decode_mavlink,
    fence_items,
    frame_header,
)
from comms.messages import (
    ActuatorCommand,
    CommandAck,
    ControllerTelemetry,
    LeaderSetpoint,
    Message,
    ObstacleSet,
    PositionBroadcast,
    UavStateMsg,
    UsvStateMsg,
    VehicleCommand,
)
from comms.validation import ACTUATOR_CHANNELS, MessageBounds, RejectedMessage, check
from comms.mavlink_layout import SIGNATURE_LEN, announced_length, frames_by_length
from comms.signing import REASONS, Expected, Signer, Verifier

if TYPE_CHECKING:
    from comms.signing_key import SigningKey

# The fleet's own MAVLink ids besides its vehicles' (docs/security.md, "Link ids"): no vehicle may take one.
PHYSICS_SYSID = 250
GCS_VIEW_SYSID = 249  # gcs view (it sends nothing)
BRIDGE_SYSID = 251  # gcs bridge (stock ground stations)
GCS_STATUS_SYSID = 252  # gcs status
GCS_CLI_SYSID = 253  # gcs arm|disarm|hold|resume|obstacle
RECORDER_SYSID = 254  # the fleet up launcher (it sends nothing)
GCS_SYSID = 255  # gcs mission start
RESERVED_SYSIDS = {GCS_VIEW_SYSID: "gcs view", PHYSICS_SYSID: "the physics", BRIDGE_SYSID: "gcs bridge",
                   GCS_STATUS_SYSID: "gcs status", GCS_CLI_SYSID: "gcs commands",
                   RECORDER_SYSID: "the launcher's recorder", GCS_SYSID: "the GCS"}
COMPONENT_ID = mavlink2.MAV_COMP_ID_AUTOPILOT1
RADIO_COMPONENT_ID = mavlink2.MAV_COMP_ID_TELEMETRY_RADIO  # a SiK radio's RADIO_STATUS comes from it, unsigned

# Streams on fleet/<id>/<sysid>/... that only <sysid> itself sends.
SENDER_KEYED = frozenset({keys.ACTUATOR, keys.POSITION, keys.TELEMETRY, keys.HEARTBEAT, keys.COMMAND_ACK,
                          keys.MISSION_REPLY, keys.PARAM_REPLY, keys.FENCE, keys.RADIO})
_MISSION_IDS = frozenset(cls.id for cls in mavlink2.mavlink_map.values() if cls.msgname.startswith("MISSION_"))
STREAM_MESSAGE_IDS = {
    keys.STATE: frozenset({mavlink2.MAVLINK_MSG_ID_ODOMETRY}),
    keys.ACTUATOR: frozenset({mavlink2.MAVLINK_MSG_ID_HIL_ACTUATOR_CONTROLS}),
    keys.POSITION: frozenset({mavlink2.MAVLINK_MSG_ID_LOCAL_POSITION_NED}),
    keys.TELEMETRY: frozenset({mavlink2.MAVLINK_MSG_ID_DEBUG_FLOAT_ARRAY}),
    keys.HEARTBEAT: frozenset({mavlink2.MAVLINK_MSG_ID_HEARTBEAT}),
    keys.COMMAND: frozenset({mavlink2.MAVLINK_MSG_ID_COMMAND_LONG, mavlink2.MAVLINK_MSG_ID_COMMAND_INT,
                             mavlink2.MAVLINK_MSG_ID_SET_MODE}),
    keys.COMMAND_ACK: frozenset({mavlink2.MAVLINK_MSG_ID_COMMAND_ACK, mavlink2.MAVLINK_MSG_ID_AUTOPILOT_VERSION}),
    keys.LEADER: frozenset({mavlink2.MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED}),
    keys.FENCE: frozenset({mavlink2.MAVLINK_MSG_ID_MISSION_COUNT, mavlink2.MAVLINK_MSG_ID_MISSION_ITEM_INT}),
    keys.MISSION: _MISSION_IDS,
    keys.MISSION_REPLY: _MISSION_IDS,
    keys.RADIO: frozenset({mavlink2.MAVLINK_MSG_ID_RADIO_STATUS}),
    keys.PARAM: frozenset({mavlink2.MAVLINK_MSG_ID_PARAM_REQUEST_LIST, mavlink2.MAVLINK_MSG_ID_PARAM_REQUEST_READ,
                           mavlink2.MAVLINK_MSG_ID_PARAM_SET}),
    keys.PARAM_REPLY: frozenset({mavlink2.MAVLINK_MSG_ID_PARAM_VALUE, mavlink2.MAVLINK_MSG_ID_PARAM_ERROR,
                                 mavlink2.MAVLINK_MSG_ID_STATUSTEXT}),
}


class NonCanonicalKey(RejectedMessage):
    """A key the fleet does not write (:func:`comms.keys.parse_fleet_key`): refused before any frame on it
    is checked or read."""


class HeartbeatMsg(NamedTuple):
    """HEARTBEAT of one process: its MAV_TYPE, MAV_STATE, mode and MAV_AUTOPILOT (a vehicle: GENERIC;
    the physics and the ground tools, which are no autopilot: INVALID, as MAVLink asks of a GCS)."""

    sysid: int
    mav_type: int
    system_status: int
    custom_mode: int
    base_mode: int = mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    autopilot: int = mavlink2.MAV_AUTOPILOT_INVALID


class RadioStatusMsg(NamedTuple):
    """RADIO_STATUS of one vehicle's inbound radio links, as a SiK radio reports its own:
    ``rx_errors`` frames lost since start (modulo 65,536), ``tx_buffer_free_pct`` of the fullest
    bandwidth queue; RSSI and noise are not modelled (sent as 255, unknown).

    ``from_radio``: sent by the radio component (MAV_COMP_ID_TELEMETRY_RADIO, as a SiK radio injects
    it, unsigned) rather than by the vehicle itself; never the vehicle's own report of its links."""

    sysid: int
    rx_errors: int
    tx_buffer_free_pct: int
    from_radio: bool = False


UNKNOWN_U8 = 255
STATE_TYPES = {"usv": UsvStateMsg, "uav": UavStateMsg}
MISSION_MESSAGES = ("MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_REQUEST_INT", "MISSION_REQUEST",
                    "MISSION_REQUEST_LIST", "MISSION_ACK", "MISSION_CLEAR_ALL")
PARAM_REQUESTS = ("PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_SET")
PARAM_REPLIES = ("PARAM_VALUE", "PARAM_ERROR", "STATUSTEXT")


class FleetWire:
    """Encode and decode for one process (its MAVLink source system), signed when given a key."""

    def __init__(self, source_system: int, vehicle_kinds: Mapping[int, str], key: SigningKey | None = None,
                 bounds: MessageBounds = MessageBounds()) -> None:
        self.key_id = key.key_id if key is not None else None
        self._verifier = Verifier(key.secret) if key is not None else None
        signer = Signer(key.secret, link_id=source_system) if key is not None else None
        self.codec = MavlinkCodec(source_system, COMPONENT_ID, signer)
        self.bounds = bounds
        self._state_types = {sysid: STATE_TYPES[kind] for sysid, kind in vehicle_kinds.items()}
        self._channels = {sysid: ACTUATOR_CHANNELS[kind] for sysid, kind in vehicle_kinds.items()}
        self._readers = {
            keys.STATE: self._read_state,
            keys.ACTUATOR: functools.partial(self._read_own, ActuatorCommand),
            keys.POSITION: functools.partial(self._read_own, PositionBroadcast),
            keys.TELEMETRY: functools.partial(self._read_own, ControllerTelemetry),
            keys.LEADER: self._read_leader,
            keys.FENCE: self._read_fence,
            keys.HEARTBEAT: self._read_heartbeat,
            keys.COMMAND: self._read_command,
            keys.COMMAND_ACK: self._read_command_ack,
            keys.MISSION: self._read_mission,
            keys.MISSION_REPLY: self._read_mission_reply,
            keys.PARAM: self._read_param,
            keys.PARAM_REPLY: self._read_param_reply,
            keys.RADIO: self._read_radio,
        }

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

    def accepted_unsigned(self) -> int:
        """Frames the verifier let in unsigned (RADIO_STATUS from a radio component; 0 without signing)."""
        return self._verifier.accepted_unsigned if self._verifier is not None else 0

    def verify(self, payload: bytes, key: str) -> bytes:
        """``payload`` when ``key`` is one the fleet writes and each of its frames passes the signing policy
        on it (the policy only with the fleet's key).

        NonCanonicalKey (a RejectedMessage) for any other key, before any frame is looked at, so a
        frame replayed on ``fleet/F/02/actuator`` is never taken for the first of a new stream;
        SignatureRejected for a refused frame, CodecError for one that cannot be split out.
        """
        expected = expected_on(key)
        if self._verifier is None:
            return payload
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
            return self.codec.heartbeat(message.mav_type, message.system_status, message.custom_mode,
                                        autopilot=message.autopilot, base_mode=message.base_mode)
        if isinstance(message, RadioStatusMsg):
            return self.codec.encode_mavlink(mavlink2.MAVLink_radio_status_message(
                UNKNOWN_U8, UNKNOWN_U8, message.tx_buffer_free_pct, UNKNOWN_U8, UNKNOWN_U8,
                message.rx_errors % 65536, 0))
        if isinstance(message, mavlink2.MAVLink_message):
            return self.codec.encode_mavlink(message)
        if isinstance(message, VehicleCommand):
            if message.command == mavlink2.MAVLINK_MSG_ID_SET_MODE:
                return self.codec.encode_mavlink(mavlink2.MAVLink_set_mode_message(
                    message.target_sysid, int(message.params[0]), int(message.params[1])))
            return self.codec.encode_mavlink(mavlink2.MAVLink_command_long_message(
                message.target_sysid, COMPONENT_ID, message.command, 0, *message.params))
        if isinstance(message, CommandAck):
            return self.codec.encode_mavlink(mavlink2.MAVLink_command_ack_message(
                message.command, message.result, 0, 0, message.target_sysid, message.target_component))
        if isinstance(message, (UsvStateMsg, UavStateMsg)):
            return self.codec.encode(message, link_id=message.sysid)  # the state key takes only this link id
        return self.codec.encode(message)

    def round_trip(self, message: Message) -> Message:
        """What a receiver of ``message`` gets from the wire, without building frames."""
        carried = self.codec.round_trip(message)
        if isinstance(carried, ObstacleSet):
            return ObstacleSet(0.0, carried.centres_m, carried.radii_m)
        return carried

    def decode(self, payload: bytes, key: str) -> Message | HeartbeatMsg:
        """The message on ``key``, verified when the wire has the fleet's key; CodecError (a ValueError)
        and no other exception otherwise: SignatureRejected for a frame the signing policy refuses,
        RejectedMessage for a readable one refused (see :meth:`decode_verified`)."""
        if not isinstance(key, str):
            raise CodecError(f"a key is a string, not {type(key).__name__}")
        if not isinstance(payload, (bytes, bytearray, memoryview)):
            raise CodecError(f"a payload is bytes, not {type(payload).__name__}")
        return self.decode_verified(self.verify(bytes(payload), key), key)

    def decode_verified(self, payload: bytes, key: str) -> Message | HeartbeatMsg:
        """The message on ``key`` of a payload :meth:`verify` has passed.

        A payload that is not one readable frame of the stream's message raises
        CodecError; a readable one refused raises its subclass RejectedMessage:
        a sender or target other than the key names (see the module docstring),
        a vehicle not in this fleet, another message than the stream carries,
        or values :func:`comms.validation.check` refuses.
        """
        _, sysid, stream = fleet_key_parts(key)
        message = self._readers[stream](bytes(payload), key, sysid)
        check(message, self.bounds)
        return message

    # -- one reader per stream: (payload, key, the key's sysid or None) -> message ----------------------

    def _vehicle(self, key: str, sysid: int | None) -> int:
        """The key's sysid when it names a vehicle of this fleet, else RejectedMessage."""
        if sysid is None or sysid not in self._state_types:
            raise RejectedMessage(f"{key}: names no vehicle of this fleet")
        return sysid

    def _read_state(self, payload: bytes, key: str, sysid: int | None) -> Message:
        sysid = self._vehicle(key, sysid)
        source, message = self.codec.decode_with_source(payload, sysid=sysid, state_type=self._state_types[sysid])
        _expect_type(message, self._state_types[sysid], key)
        _expect(source, PHYSICS_SYSID, "source system", key)
        return message

    def _read_own(self, expected: type, payload: bytes, key: str, sysid: int | None) -> Message:
        """A vehicle's own message (actuator, position, telemetry): its frame's source is the key's vehicle."""
        sysid = self._vehicle(key, sysid)
        message = self.codec.decode(payload)
        _expect_type(message, expected, key)
        _expect(message.sysid, sysid, "source system", key)
        if expected is ActuatorCommand:
            _expect(len(message.values), self._channels[sysid], "actuator channel count", key)
        return message

    def _read_leader(self, payload: bytes, key: str, sysid: int | None) -> Message:
        if sysid is not None:
            raise RejectedMessage(f"{key}: the leader stream is fleet-wide (all)")
        source, message = self.codec.decode_with_source(payload)
        _expect_type(message, LeaderSetpoint, key)
        _expect(source, GCS_SYSID, "source system", key)
        return message

    def _read_fence(self, payload: bytes, key: str, sysid: int | None) -> ObstacleSet:
        """The GCS's snapshot on ``all/fence``, or a vehicle's report of its own fence on ``<sysid>/fence``."""
        messages = [decode_mavlink(f) for f in split_frames(payload)]
        if not messages or messages[0].get_type() != "MISSION_COUNT" or messages[0].count != len(messages) - 1:
            raise RejectedMessage(f"{key}: not a MISSION_COUNT followed by its items")
        expected = GCS_SYSID if sysid is None else self._vehicle(key, sysid)
        for m in messages:
            _expect(m.get_srcSystem(), expected, "source system", key)
        return ObstacleSet(0.0, centres_from_fence_items(messages[1:]), radii_from_fence_items(messages[1:]))

    def _read_heartbeat(self, payload: bytes, key: str, sysid: int | None) -> HeartbeatMsg:
        hb: Heartbeat = decode_heartbeat(payload)
        _expect(hb.source_system, sysid, "source system", key)
        return HeartbeatMsg(hb.source_system, hb.mav_type, hb.system_status, hb.custom_mode, hb.base_mode,
                            hb.autopilot)

    def _read_radio(self, payload: bytes, key: str, sysid: int | None) -> RadioStatusMsg:
        """A vehicle's RADIO_STATUS of its own inbound links (its frame's source is the key's vehicle), from
        the vehicle (component 1) or from its radio (MAV_COMP_ID_TELEMETRY_RADIO, ``from_radio``)."""
        msg = self._mavlink(payload, key)
        _expect_name(msg, ("RADIO_STATUS",), key)
        _expect(msg.get_srcSystem(), self._vehicle(key, sysid), "source system", key)
        component = msg.get_srcComponent()
        if component not in (COMPONENT_ID, RADIO_COMPONENT_ID):
            raise RejectedMessage(f"{key}: source component {component}, expected the vehicle's "
                                  f"({COMPONENT_ID}) or its radio's ({RADIO_COMPONENT_ID})")
        return RadioStatusMsg(msg.get_srcSystem(), msg.rxerrors, msg.txbuf, component == RADIO_COMPONENT_ID)

    def _read_command(self, payload: bytes, key: str, sysid: int | None) -> VehicleCommand:
        """COMMAND_LONG and COMMAND_INT as their command and seven parameters (COMMAND_INT's x and y are
        the integers it carries); SET_MODE as command SET_MODE_MESSAGE with (base mode, custom mode)."""
        msg = self._mavlink(payload, key)
        _expect_name(msg, ("COMMAND_LONG", "COMMAND_INT", "SET_MODE"), key)
        _expect(msg.target_system, self._vehicle(key, sysid), "target system", key)
        kind = msg.get_type()
        if kind == "SET_MODE":
            command, params = mavlink2.MAVLINK_MSG_ID_SET_MODE, (float(msg.base_mode), float(msg.custom_mode),
                                                                 0.0, 0.0, 0.0, 0.0, 0.0)
        elif kind == "COMMAND_INT":
            command, params = msg.command, (msg.param1, msg.param2, msg.param3, msg.param4, float(msg.x),
                                            float(msg.y), msg.z)
        else:
            command, params = msg.command, (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5,
                                            msg.param6, msg.param7)
        return VehicleCommand(msg.target_system, command, params, msg.get_srcSystem(),
                              source_component=msg.get_srcComponent())

    def _read_command_ack(self, payload: bytes, key: str, sysid: int | None) -> CommandAck | Any:
        """A COMMAND_ACK, or the AUTOPILOT_VERSION a command asked for (a pymavlink message)."""
        msg = self._mavlink(payload, key)
        _expect_name(msg, ("COMMAND_ACK", "AUTOPILOT_VERSION"), key)
        _expect(msg.get_srcSystem(), self._vehicle(key, sysid), "source system", key)
        if msg.get_type() == "AUTOPILOT_VERSION":
            return msg
        return CommandAck(msg.get_srcSystem(), msg.command, msg.result, msg.target_system,
                          target_component=msg.target_component)

    def _read_mission(self, payload: bytes, key: str, sysid: int | None) -> Any:
        """GCS -> the key's vehicle: addressed to it or to every system (0)."""
        msg = self._mavlink(payload, key)
        _expect_name(msg, MISSION_MESSAGES, key)
        vehicle = self._vehicle(key, sysid)
        if msg.target_system not in (0, vehicle):
            raise RejectedMessage(f"{key}: target system {msg.target_system}, the key names {vehicle}")
        return msg

    def _read_mission_reply(self, payload: bytes, key: str, sysid: int | None) -> Any:
        msg = self._mavlink(payload, key)
        _expect_name(msg, MISSION_MESSAGES, key)
        _expect(msg.get_srcSystem(), self._vehicle(key, sysid), "source system", key)
        return msg

    def _read_param(self, payload: bytes, key: str, sysid: int | None) -> Any:
        """GCS -> the key's vehicle: a parameter request, addressed to it or to every system (0)."""
        msg = self._mavlink(payload, key)
        _expect_name(msg, PARAM_REQUESTS, key)
        vehicle = self._vehicle(key, sysid)
        if msg.target_system not in (0, vehicle):
            raise RejectedMessage(f"{key}: target system {msg.target_system}, the key names {vehicle}")
        return msg

    def _read_param_reply(self, payload: bytes, key: str, sysid: int | None) -> Any:
        msg = self._mavlink(payload, key)
        _expect_name(msg, PARAM_REPLIES, key)
        _expect(msg.get_srcSystem(), self._vehicle(key, sysid), "source system", key)
        return msg

    def _mavlink(self, payload: bytes, key: str) -> Any:
        """The pymavlink message of one frame (checked: the magic byte, the length, the CRC), or CodecError."""
        try:
            return decode_mavlink(payload)
        except CodecError as exc:
            raise CodecError(f"{key}: {exc}") from None

    def _encode_fence(self, fence: ObstacleSet) -> bytes:
        items = fence_items(fence.centres_m, fence.radii_m or UNSET_FENCE_RADIUS_M)
        count = mavlink2.MAVLink_mission_count_message(0, 0, len(items), mavlink2.MAV_MISSION_TYPE_FENCE)
        return b"".join(self.codec.encode_mavlink(m) for m in [count, *items])


def _expect(value: Any, expected: Any, what: str, key: str) -> None:
    if value != expected:
        raise RejectedMessage(f"{key}: {what} {value}, expected {expected}")


def _expect_type(message: Any, expected: type, key: str) -> None:
    if type(message) is not expected:
        raise RejectedMessage(f"{key}: a {type(message).__name__}, the stream carries {expected.__name__}")


def _expect_name(msg: Any, names: tuple[str, ...], key: str) -> None:
    if msg.get_type() not in names:
        raise RejectedMessage(f"{key}: a {msg.get_type()}, the stream carries {' or '.join(names)}")


@lru_cache(maxsize=4096)  # bounded: keys come from the network (a refused key is not cached)
def fleet_key_parts(key: str) -> tuple[str, int | None, str]:
    """:func:`comms.keys.parse_fleet_key`, refusing any key the fleet does not write with NonCanonicalKey."""
    try:
        return keys.parse_fleet_key(key)
    except ValueError as exc:
        raise NonCanonicalKey(str(exc)) from None


@lru_cache(maxsize=4096)
def expected_on(key: str) -> Expected:
    """What a signed frame on ``key`` must be: its stream's messages, from its own vehicle or link; on a
    vehicle's radio key, RADIO_STATUS may also come unsigned from that vehicle's radio component.
    NonCanonicalKey for a key the fleet does not write."""
    _, sysid, stream = fleet_key_parts(key)
    return Expected(source_system=sysid if stream in SENDER_KEYED else None,
                    link_id=sysid if stream == keys.STATE else None,
                    message_ids=STREAM_MESSAGE_IDS[stream],
                    unsigned_component=RADIO_COMPONENT_ID if stream == keys.RADIO else None)


def _one_frame(payload: bytes) -> bool:
    """Whether ``payload`` is as long as the one frame its first header announces."""
    return len(payload) >= 3 and len(payload) == announced_length(payload)


def split_frames(payload: bytes) -> list[bytes]:
    """The MAVLink 2 frames of a payload that holds one or several, each checked; CodecError if any is not."""
    if not isinstance(payload, (bytes, bytearray, memoryview)):
        raise CodecError(f"a payload is bytes, not {type(payload).__name__}")
    try:
        frames = frames_by_length(bytes(payload))
    except IndexError:
        raise CodecError("fence payload ends inside a frame header") from None
    for frame in frames:
        frame_header(frame)  # checks the magic byte, the length and the CRC
    return frames
