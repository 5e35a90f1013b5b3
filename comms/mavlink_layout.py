"""The MAVLink 2 frame layout: every size and constant of a frame, in one place.

    magic (1) | payload length (1) | incompat flags (1) | compat flags (1) | seq (1)
    | sysid (1) | compid (1) | msgid (3, little-endian) | payload (1..255) | CRC (2)
    | signature block (13, when the signed flag is set): link id (1), timestamp (6), signature (6)

Values pymavlink's dialect names are taken from it; the rest (the CRC's two
bytes and the block's parts) are the MAVLink 2 serialization spec's. The
codec (comms.mavlink_codec), the signing checks (comms.signing), the wire's
payload splitting (comms.wire) and the link model's sizes (comms.link_model)
read them from here.
"""

from __future__ import annotations

from pymavlink.dialects.v20 import common as mavlink2

MAGIC_V2 = mavlink2.PROTOCOL_MARKER_V2  # 0xFD
HEADER_LEN = mavlink2.HEADER_LEN_V2  # 10: magic to msgid
CHECKSUM_LEN = 2
OVERHEAD_LEN = HEADER_LEN + CHECKSUM_LEN  # 12 bytes around every payload
MAX_PAYLOAD_LEN = 255
IFLAG_SIGNED = mavlink2.MAVLINK_IFLAG_SIGNED
SIGNATURE_LEN = mavlink2.MAVLINK_SIGNATURE_BLOCK_LEN  # 13
SIGNATURE_LINK_ID_LEN = 1
SIGNATURE_TIMESTAMP_LEN = 6
SIGNATURE_HASH_LEN = 6  # the first 6 bytes of the SHA-256
MIN_FRAME_LEN = OVERHEAD_LEN + 1  # MAVLink 2 drops trailing zero bytes of a payload but keeps one
MAX_FRAME_LEN = OVERHEAD_LEN + MAX_PAYLOAD_LEN + SIGNATURE_LEN  # 280

# Byte offsets in the header
LENGTH_OFFSET = 1
FLAGS_OFFSET = 2
SEQUENCE_OFFSET = 4
SYSID_OFFSET = 5
COMPID_OFFSET = 6
MSGID_OFFSET = 7


def is_signed(frame: bytes | bytearray | memoryview) -> bool:
    """Whether a frame's header sets the signed flag (its signature may not be appended yet)."""
    return bool(frame[FLAGS_OFFSET] & IFLAG_SIGNED)


def announced_length(frame: bytes | bytearray | memoryview, offset: int = 0) -> int:
    """The length the header at ``offset`` announces: 12 + payload length, + 13 when the signed flag is set.

    Reads bytes ``offset + 1`` and ``offset + 2`` only (IndexError if the buffer ends before them)."""
    return (OVERHEAD_LEN + frame[offset + LENGTH_OFFSET]
            + (SIGNATURE_LEN if frame[offset + FLAGS_OFFSET] & IFLAG_SIGNED else 0))


def message_id(frame: bytes | bytearray | memoryview) -> int:
    """The 24-bit message id of a header."""
    return frame[MSGID_OFFSET] | frame[MSGID_OFFSET + 1] << 8 | frame[MSGID_OFFSET + 2] << 16


def frames_by_length(payload: bytes) -> list[bytes]:
    """The frames of a payload holding one or several, split by their announced lengths; nothing is checked
    (IndexError if it ends inside a header): a payload a decode has checked, or for the caller to check."""
    if len(payload) > FLAGS_OFFSET and announced_length(payload) == len(payload):
        return [payload]
    frames, offset = [], 0
    while offset < len(payload):
        length = announced_length(payload, offset)
        frames.append(payload[offset:offset + length])
        offset += length
    return frames
