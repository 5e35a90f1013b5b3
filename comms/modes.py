"""The fleet's command vocabulary: flight modes (HEARTBEAT custom_mode) and the
MAV_CMD / MAV_RESULT numbers the vehicles understand."""

from __future__ import annotations

from enum import IntEnum

from pymavlink.dialects.v20 import common as mavlink2

MAV_CMD_DO_SET_MODE = mavlink2.MAV_CMD_DO_SET_MODE
MAV_CMD_COMPONENT_ARM_DISARM = mavlink2.MAV_CMD_COMPONENT_ARM_DISARM
MAV_RESULT_ACCEPTED = mavlink2.MAV_RESULT_ACCEPTED
MAV_RESULT_DENIED = mavlink2.MAV_RESULT_DENIED
MAV_RESULT_UNSUPPORTED = mavlink2.MAV_RESULT_UNSUPPORTED


class Mode(IntEnum):
    """Flight modes, sent as HEARTBEAT custom_mode and set with MAV_CMD_DO_SET_MODE (param2)."""

    STANDBY = 0
    FORMATION = 1
    HOLD = 2
