"""``gcs status``: a live table of the fleet, from HEARTBEATs and position broadcasts.

Per vehicle: MAV_TYPE, mode (the fleet's name of its HEARTBEAT custom_mode, comms.modes), MAV_STATE, position, formation error against the
scenario's leader at the broadcast's sim time, how long ago it was last heard,
the link loss of what it sends (from the MAVLink sequence numbers of every
stream it sends under its sysid, which share one counter), how
many frames on its heartbeat and position keys the signing policy refused,
and what its own RADIO_STATUS says of its inbound radio links: frames lost
there so far (the link model's losses, cuts and queue drops) and the free
share of its fullest bandwidth queue. Above the table, one line: signing on
or off, and those refusals per reason. Below it, one line per vehicle whose
radio component sent RADIO_STATUS (unsigned, as a SiK radio does): that is the
radio's report, not authenticated, and never shown as the vehicle's own.

Nothing heard: no table, an error naming the fleet id with a hint at why
(:func:`gcs.silence.silence_hint`), exit 3.
"""

from __future__ import annotations

import argparse
import itertools
import math
import sys
import time
from collections.abc import Iterable
from dataclasses import dataclass, field
from operator import itemgetter

from pymavlink.dialects.v20 import common as mavlink2

from comms import keys
from comms.loss import SequenceTracker
from comms.mavlink_codec import frame_header
from comms.messages import PositionBroadcast
from comms.modes import mode_of
from comms.runtime import ProcessBus
from comms.signing import REASONS
from comms.validation import MessageBounds
from comms.signing_key import signing_key
from comms.wire import GCS_STATUS_SYSID, FleetWire, HeartbeatMsg, RadioStatusMsg
from comms.zenoh_bus import ZenohBus
from scenario.schema import load_scenario
from gcs.build import leader_trajectory
from gcs.silence import EXIT_UNREACHABLE, silence_hint

# Every stream a vehicle sends under its own sysid: its MAVLink sequence numbers run across all of them
SEQUENCED_STREAMS = (keys.ACTUATOR, keys.POSITION, keys.TELEMETRY, keys.HEARTBEAT, keys.COMMAND_ACK,
                     keys.MISSION_REPLY, keys.PARAM_REPLY, keys.FENCE, keys.RADIO)
STATES = {3: "standby", 4: "active", 5: "failsafe"}
TYPES = {mavlink2.MAV_TYPE_QUADROTOR: "quadrotor", mavlink2.MAV_TYPE_SURFACE_BOAT: "boat"}


def status_subscriptions(fleet_id: str) -> list[str]:
    """The key expressions ``gcs status`` subscribes with: every stream that carries a vehicle's sequence
    numbers (its loss is counted from their gaps: a stream it may not read would show as loss), heartbeats,
    position broadcasts and radio reports among them."""
    return [keys.every_vehicle(fleet_id, s) for s in SEQUENCED_STREAMS]


def in_arrival_order(subscriptions: Iterable) -> list[tuple[int, object]]:
    """What ``subscriptions`` hold, ``(arrival number, item)`` pairs, drained and merged in the order they
    arrived. A vehicle's streams share one sequence counter: counted subscription by subscription, the
    frames of two drains more than half the counter's range apart (128 frames, about 0.4 s of a vehicle's
    streams) would count each other as lost, as a loaded machine's late drains did."""
    return sorted((entry for sub in subscriptions for entry in sub.drain()), key=itemgetter(0))


@dataclass
class Row:
    name: str
    sysid: int
    offset_m: tuple[float, float]
    kind: str = "usv"
    mav_type: int | None = None
    mode: int | None = None
    state: int | None = None
    position: PositionBroadcast | None = None
    error_m: float = math.nan
    heard_wall_s: float | None = None
    radio: RadioStatusMsg | None = None  # the vehicle's own report (signed, from its autopilot component)
    radio_component: RadioStatusMsg | None = None  # its radio's (MAV_COMP_ID_TELEMETRY_RADIO, unsigned)
    radio_component_reports: int = 0


@dataclass
class FleetTable:
    rows: dict[int, Row]
    loss: SequenceTracker = field(default_factory=SequenceTracker)
    signing_key_id: str | None = None
    rejected_by_reason: dict[str, int] = field(default_factory=dict)
    rejected_by_sysid: dict[int, int] = field(default_factory=dict)

    def signature_counts(self, by_reason: dict[str, int], bus_counters: list[dict[str, dict[str, int]]]) -> None:
        """Take the verifier's refusals per reason and the buses' ``signature_rejected`` per vehicle key."""
        self.rejected_by_reason = dict(by_reason)
        by_sysid: dict[int, int] = {}
        for counters in bus_counters:
            for key, c in counters.items():
                sysid = keys.canonical_sysid(keys.parse_key(key)[1])  # refused keys never reach the signing checks
                if sysid is not None:
                    by_sysid[sysid] = by_sysid.get(sysid, 0) + c.get("signature_rejected", 0)
        self.rejected_by_sysid = by_sysid

    def signing_line(self) -> str:
        if self.signing_key_id is None:
            return "signing: off (frames read unchecked)"
        counts = ", ".join(f"{r} {self.rejected_by_reason.get(r, 0)}" for r in REASONS)
        return f"signing: on, key {self.signing_key_id}; frames refused: {counts}"

    def heartbeat(self, hb: HeartbeatMsg, now_s: float) -> None:
        row = self.rows.get(hb.sysid)
        if row is not None:
            row.mav_type, row.mode, row.state, row.heard_wall_s = hb.mav_type, hb.custom_mode, hb.system_status, now_s

    def position(self, msg: PositionBroadcast, leader_xy: tuple[float, float], now_s: float) -> None:
        row = self.rows.get(msg.sysid)
        if row is not None:
            row.position, row.heard_wall_s = msg, now_s
            row.error_m = math.hypot(msg.x_m - row.offset_m[0] - leader_xy[0], msg.y_m - row.offset_m[1] - leader_xy[1])

    def radio(self, msg: RadioStatusMsg) -> None:
        row = self.rows.get(msg.sysid)
        if row is None:
            return
        if msg.from_radio:
            row.radio_component, row.radio_component_reports = msg, row.radio_component_reports + 1
        else:
            row.radio = msg

    @property
    def heard_any(self) -> bool:
        return any(r.heard_wall_s is not None for r in self.rows.values())

    def render(self, now_s: float) -> str:
        lines = [self.signing_line(),
                 f"{'vehicle':>8} {'sysid':>5} {'type':>9} {'mode':>9} {'state':>8} {'x [m]':>8} {'y [m]':>8} "
                 f"{'error [m]':>9} {'heard':>7} {'loss':>6} {'refused':>7} {'rx lost':>7} {'queue':>5}"]
        for row in self.rows.values():
            counts = self.loss.sources.get((row.sysid, mavlink2.MAV_COMP_ID_AUTOPILOT1))
            p = row.position
            flown = mode_of(row.kind, row.mode) if row.mode is not None else None
            mode = flown.value if flown is not None else "-"
            x, y = (f"{p.x_m:8.2f}", f"{p.y_m:8.2f}") if p else ("-", "-")
            heard = f"{now_s - row.heard_wall_s:6.1f}s" if row.heard_wall_s is not None else "never"
            loss = f"{100 * counts.loss_ratio:5.1f}%" if counts else "-"
            rx, queue = (str(row.radio.rx_errors), f"{100 - row.radio.tx_buffer_free_pct}%") if row.radio else ("-", "-")
            lines.append(f"{row.name:>8} {row.sysid:>5} {TYPES.get(row.mav_type, '-'):>9} {mode:>9} "
                         f"{STATES.get(row.state, '-'):>8} {x:>8} {y:>8} {row.error_m:9.2f} {heard:>7} {loss:>6} "
                         f"{self.rejected_by_sysid.get(row.sysid, 0):>7} {rx:>7} {queue:>5}")
        for row in self.rows.values():
            r = row.radio_component
            if r is not None:
                lines.append(f"{row.name:>8}: its radio component's RADIO_STATUS (unsigned, not the vehicle's own): "
                             f"rx lost {r.rx_errors}, queue {100 - r.tx_buffer_free_pct}%, "
                             f"{row.radio_component_reports} report(s)")
        return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    scenario = load_scenario(args.scenario)
    leader = leader_trajectory(scenario)
    table = FleetTable({v.sysid: Row(v.name, v.sysid, tuple(v.formation_offset_m), v.kind)
                        for v in scenario.vehicles})
    kinds = {v.sysid: v.kind for v in scenario.vehicles}
    with ProcessBus(args, args.fleet_id, GCS_STATUS_SYSID, kinds, mavlink2.MAV_TYPE_GCS,
                    MessageBounds.from_config(scenario.plausibility)) as proc:
        table.signing_key_id = proc.wire.key_id
        heartbeats = proc.bus.subscribe(keys.every_vehicle(args.fleet_id, keys.HEARTBEAT))
        radios = proc.bus.subscribe(keys.every_vehicle(args.fleet_id, keys.RADIO))
        framed = ZenohBus(proc.session, bytes, lambda raw, key: proc.wire.decode(raw, key))
        positions = framed.subscribe(keys.every_vehicle(args.fleet_id, keys.POSITION))
        # a second verifier: each has its own replay state, and these frames reach the first one too
        sequence_wire = FleetWire(GCS_STATUS_SYSID, kinds, signing_key(args))
        arrivals = itertools.count()  # one count over every header subscription (in_arrival_order)
        sequenced = ZenohBus(proc.session, bytes,
                             lambda raw, key: (next(arrivals), frame_header(sequence_wire.verify(raw, key))))
        headers = [sequenced.subscribe(k) for k in status_subscriptions(args.fleet_id)]
        started = next_draw = time.monotonic()
        live = not args.once
        try:
            while not proc.stopping.is_set():
                now = time.monotonic()
                if args.once and now - started >= args.seconds:
                    break
                positions.wait(lambda pending: len(pending) > 0, 0.2)
                now = time.monotonic()
                for hb in heartbeats.drain():
                    if isinstance(hb, HeartbeatMsg):
                        table.heartbeat(hb, now)
                for radio in radios.drain():
                    if isinstance(radio, RadioStatusMsg):
                        table.radio(radio)
                for _, header in in_arrival_order(headers):
                    table.loss.add(header.source_system, header.source_component, header.sequence)
                for msg in positions.drain():
                    table.position(msg, leader.sample(msg.time_s).position_m, now)
                table.signature_counts(proc.wire.rejections(), [proc.bus.counters(), framed.counters()])
                if live and now >= next_draw:
                    next_draw = now + 1.0
                    prefix = "\x1b[H\x1b[2J" if sys.stdout.isatty() else ""
                    print(prefix + (table.render(now) if table.heard_any
                                    else f"listening for fleet {args.fleet_id!r}: nothing heard yet"), flush=True)
        finally:
            framed.close()
            sequenced.close()
        hint = silence_hint(proc)
    if not table.heard_any:
        print(f"gcs: error: nothing heard from fleet {args.fleet_id!r}{hint}", file=sys.stderr)
        return EXIT_UNREACHABLE
    print(table.render(time.monotonic()))
    return 0
