"""Stream rates fitted to the bandwidth the scenario declares for its links.

A sender on a capped link (a token bucket of ``rate_bps``) sends no faster
than ``links.budget_share`` of the tightest cap among its receivers carries,
in whole control ticks, so it does not overflow the radio's queue; an
uncapped link keeps the nominal rate. The frame length charged is the full
MAVLink 2 frame of the stream's message (its payload untruncated, the worst
case). A coarser quantization would not help: the fields are float32 and keep
their width whatever their resolution, so the rate is the only knob.
Every process derives the same rates from the same scenario.
"""

from __future__ import annotations

import math

from comms.link_plan import LinkPlan
from comms.mavlink_codec import MavlinkCodec
from comms.messages import LeaderSetpoint, PositionBroadcast
from comms.wire import COMPONENT_ID, GCS_SYSID
from fleet.link_schema import link_plan
from fleet.scenario import Scenario

_CODEC = MavlinkCodec(GCS_SYSID, COMPONENT_ID)
POSITION_FRAME_BYTES = _CODEC.frame_size(PositionBroadcast(1, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0))
LEADER_FRAME_BYTES = _CODEC.frame_size(LeaderSetpoint(1.0, (1.0, 1.0), (1.0, 1.0), (1.0, 1.0)))


def scenario_link_plan(s: Scenario, seed: int) -> LinkPlan:
    return link_plan(s.links, {v.name: v.sysid for v in s.vehicles}, seed)


def _whole_ticks(rate_hz: float, nominal_hz: float, control_period_s: float) -> float:
    """``rate_hz`` rounded down to a whole number of ticks between messages (the nominal if not below it)."""
    if rate_hz >= nominal_hz:
        return nominal_hz
    every = max(1, math.ceil(1.0 / (rate_hz * control_period_s) - 1e-9))
    return 1.0 / (every * control_period_s)


def broadcast_rate_hz(s: Scenario, sysid: int) -> float:
    """The position broadcast rate of vehicle ``sysid``."""
    nominal = s.communication.position_broadcast_rate_hz
    others = [v.sysid for v in s.vehicles if v.sysid != sysid]
    rate = scenario_link_plan(s, 0).fitted_rate_hz("neighbour", sysid, others, POSITION_FRAME_BYTES, nominal,
                                                   s.links.budget_share)
    return _whole_ticks(rate, nominal, s.time.control_period_s)


def leader_rate_hz(s: Scenario) -> float:
    """The GCS's leader setpoint rate."""
    nominal = s.leader.setpoint_rate_hz
    rate = scenario_link_plan(s, 0).fitted_rate_hz("leader", GCS_SYSID, [v.sysid for v in s.vehicles],
                                                   LEADER_FRAME_BYTES, nominal, s.links.budget_share)
    return _whole_ticks(rate, nominal, s.time.control_period_s)
