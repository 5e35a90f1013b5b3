"""The physics process: owns the clock, publishes every state, applies the commands.

    python -m sim SCENARIO [--lockstep | --realtime --speed X] [--duration S] [network flags]

Lockstep: a tick advances once every vehicle's command stamped with that tick
has arrived, or when ``--deadline-ms`` of wall time has passed (the actuator
then holds its last command); a vehicle that let the deadline pass is not
waited for again until a command of it arrives (comms.presence: a dead
controller must not cost the deadline every tick). Real time: the clock
follows the wall clock times ``--speed``; commands are whatever arrived.
Before the first tick it waits for a HEARTBEAT from every vehicle and the GCS.
At the end it prints one JSON line with its counters: ``lockstep_deadline_misses``
is the ticks whose wait ended at the deadline (0: every tick had every command the
in-memory run applies), ``actuator_commands_missed`` the (vehicle, tick) pairs an
actuator held its last command for, whatever the reason (lost on a modelled link
included).
"""

from __future__ import annotations

import argparse
import sys
import time

from pymavlink.dialects.v20 import common as mavlink2

from comms import keys
from comms.cli import OneLineParser, positive_float
from comms.mavlink_codec import CodecError
from comms.messages import ActuatorCommand
from comms.network import NetworkConfigError, NetworkOpenError, add_network_arguments
from comms.presence import Presence
from comms.runtime import MAV_STATE_ACTIVE, PHYSICS_DEADLINE_MS, ProcessBus, add_clock_arguments, print_closing_report
from comms.schedule import tick_of
from comms.validation import MessageBounds
from comms.wire import GCS_SYSID, PHYSICS_SYSID, HeartbeatMsg
from comms.zenoh_bus import ZenohSubscription
from scenario.errors import FleetError
from scenario.link_options import add_link_arguments, link_settings, settings_scenario
from scenario.links import node_links
from scenario.schema import load_scenario
from sim.build import build_physics
from sim.pace import Pace


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = OneLineParser(prog="python -m sim", description="The fleet's physics process.")
    p.add_argument("scenario", help="scenario file (TOML)")
    p.add_argument("--duration", type=positive_float, default=None, metavar="S", help="sim seconds (default: the scenario's)")
    p.add_argument("--seed", type=int, default=0, help="seed of the scenario's [randomization] and of the link "
                   "model (default: 0)")
    add_link_arguments(p)
    add_clock_arguments(p, "a tick's commands", PHYSICS_DEADLINE_MS)
    p.add_argument("--startup-timeout", type=positive_float, default=60.0, metavar="S",
                   help="wall time to wait for every process's HEARTBEAT (default: %(default)s)")
    add_network_arguments(p)
    return p.parse_args(argv)


def run(args: argparse.Namespace) -> dict:
    scenario = settings_scenario(load_scenario(args.scenario), link_settings(args))
    physics = build_physics(scenario, args.seed, args.fleet_id)
    links = node_links(scenario, args.seed, PHYSICS_SYSID, args.signing)
    physics.warm_up()
    kinds = {v.sysid: v.kind for v in scenario.vehicles}
    duration_s = scenario.time.duration_s if args.duration is None else args.duration
    ticks = int(round(duration_s / scenario.time.control_period_s))
    with ProcessBus(args, args.fleet_id, PHYSICS_SYSID, kinds, mavlink2.MAV_TYPE_GENERIC,
                    MessageBounds.from_config(scenario.plausibility)) as node:
        commands = node.bus.subscribe(keys.every_vehicle(args.fleet_id, keys.ACTUATOR))
        heartbeats = node.bus.subscribe(keys.every_vehicle(args.fleet_id, keys.HEARTBEAT))
        missing = wait_for_heartbeats(node, heartbeats, set(kinds) | {GCS_SYSID}, args.startup_timeout)
        if missing:
            raise FleetError(f"no HEARTBEAT from sysids {sorted(missing)} within {args.startup_timeout} s")
        node.system_status = MAV_STATE_ACTIVE
        node.heartbeat(force=True)
        started = time.perf_counter()
        pace = Pace(started, args.speed, physics.dt_s, node.stopping)
        command_wait_s = scenario.time.realtime_command_wait_ms / 1000.0
        presence = Presence()
        deadline_misses = 0
        unsendable = Unsendable()
        for key, msg in physics.states():
            unsendable.publish(node, key, msg)
        for _ in range(ticks):
            if node.stopping.is_set():
                break
            t = physics.time_s
            if args.realtime:
                pace.sleep_until_due(t + physics.dt_s)
            wait_s = command_wait_s if args.realtime else args.deadline_ms / 1000.0
            waited = [s for s in kinds if presence.waits_for(s)] or list(kinds)  # all gone: wait, not race
            if wait_s > 0.0:
                k = physics.tick
                if args.realtime and not commands.wait(lambda pending: _all_stamped(pending, k, physics.dt_s, waited),
                                                       0.0):
                    pace.waited_ticks += 1
                if not commands.wait(lambda pending: _all_stamped(pending, k, physics.dt_s, waited), wait_s) \
                        and not args.realtime:
                    deadline_misses += 1
            received = commands.drain()
            if wait_s > 0.0:
                stamped = _stamped(received, physics.tick, physics.dt_s)
                presence.gave_up_on(s for s in waited if s not in stamped)
                for m in received:
                    if isinstance(m, ActuatorCommand):
                        presence.heard(m.sysid)
            for key, msg in physics.step(received if links is None else links.filter(received, t)):
                unsendable.publish(node, key, msg)
            if args.realtime:
                pace.stepped(physics.time_s)
            node.heartbeat()
        wall_s = time.perf_counter() - started
        report = {
            "sim_time_s": physics.time_s,
            "wall_time_s": wall_s,
            "ticks": physics.tick,
            "lockstep_deadline_misses": deadline_misses,
            "actuator_commands_missed": sum(v.missed_commands for v in physics.vehicles.values()),
            "actuator_timeouts": physics.actuator_timeouts(),
            "lockstep_absences": presence.report(),
            "transport": node.bus.totals(),
            "signing": node.signing_report(),
            "links": {} if links is None else links.report(),
            "unsendable_states": unsendable.report(),
            **({"realtime": pace.report()} if args.realtime else {}),
        }
        print_closing_report(report)
        return report


class Unsendable:
    """States the wire cannot carry (a UAV tumbled through pitch +-90 degrees, where its Euler-angle rates have
    no MAVLink form): not sent, counted per sysid with the first sim time, and the physics goes on; the
    vehicle then flies on what it last heard, and the run's verdict says why."""

    def __init__(self) -> None:
        self.counts: dict[int, int] = {}
        self.first_s: dict[int, float] = {}

    def publish(self, node: ProcessBus, key: str, msg) -> None:
        try:
            node.bus.publish(key, msg)
        except CodecError:
            self.counts[msg.sysid] = self.counts.get(msg.sysid, 0) + 1
            self.first_s.setdefault(msg.sysid, msg.time_s)

    def report(self) -> dict[str, dict]:
        return {str(s): {"states": n, "first_sim_s": self.first_s[s]} for s, n in self.counts.items()}


def wait_for_heartbeats(node: ProcessBus, sub: ZenohSubscription, expected: set[int], timeout_s: float) -> set[int]:
    """Heartbeat until every sysid in ``expected`` has sent one; returns those still missing."""
    heard: set[int] = set()
    deadline = time.monotonic() + timeout_s
    while not expected <= heard and time.monotonic() < deadline and not node.stopping.is_set():
        node.heartbeat()
        sub.wait(lambda pending: expected <= heard | {m.sysid for m in pending if isinstance(m, HeartbeatMsg)},
                 min(0.2, max(0.0, deadline - time.monotonic())))
        heard.update(m.sysid for m in sub.drain() if isinstance(m, HeartbeatMsg))
    return expected - heard


def _stamped(pending, tick: int, dt_s: float) -> set[int]:
    """The vehicles with a command in ``pending`` stamped with ``tick`` (by tick: a stamp carries whole
    microseconds, which a control period need not be)."""
    return {m.sysid for m in pending if isinstance(m, ActuatorCommand) and tick_of(m.time_s, dt_s) == tick}


def _all_stamped(pending, tick: int, dt_s: float, sysids) -> bool:
    have = _stamped(pending, tick, dt_s)
    return len(have) >= len(sysids) and all(s in have for s in sysids)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    try:
        run(args)
    except (FleetError, NetworkConfigError, NetworkOpenError) as exc:
        print(f"sim: error: {exc}", file=sys.stderr)
        return 2
    return 0
