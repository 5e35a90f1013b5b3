"""A vehicle process: the UAV autopilot or one USV controller on the fleet network.

    python -m vehicles SCENARIO --vehicle NAME [--gains default|paper] [--controller proposed|baseline]
                       [--no-quantization] [--lockstep | --realtime] [network flags]

It computes on every state the physics sends. In lockstep it first waits (up to
``--deadline-ms``) for what the same tick uses in memory: neighbours' broadcasts
of the previous tick, the leader setpoint when one is due, the fence.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable

from pymavlink.dialects.v20 import common as mavlink2

from comms import keys
from comms.cli import OneLineParser
from comms.network import NetworkConfigError, NetworkOpenError, add_network_arguments
from comms.runtime import (MAV_AUTOPILOT_GENERIC, MAV_STATE_ACTIVE, MAV_STATE_CRITICAL, ProcessBus, add_clock_arguments,
                           print_closing_report)
from comms.mission_protocol import FenceReceiver
from comms.schedule import every_ticks
from comms.validation import MessageBounds
from comms.wire import COMPONENT_ID, RadioStatusMsg
from comms.zenoh_bus import ZenohSubscription
from scenario.errors import FleetError
from scenario.link_options import add_link_arguments, link_settings, settings_scenario
from scenario.link_rates import leader_rate_hz
from scenario.links import node_links
from scenario.schema import GAIN_SET_NAMES, load_scenario
from vehicles.build import build_vehicle
from comms.messages import ObstacleSet
from vehicles.lockstep import LockstepInbox, fence_upload_ticks
from vehicles.node import VehicleNode
from vehicles.parameters import ParameterServer
from vehicles.physics_watch import PhysicsWatch
from comms.modes import Mode, base_mode, custom_mode
from vehicles.velocity_loop import CONTROLLERS

MAV_TYPES = {"uav": mavlink2.MAV_TYPE_QUADROTOR, "usv": mavlink2.MAV_TYPE_SURFACE_BOAT}
IDLE_WAIT_S = 0.2


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = OneLineParser(prog="python -m vehicles", description="One vehicle's controller process.")
    p.add_argument("scenario", help="scenario file (TOML)")
    who = p.add_mutually_exclusive_group(required=True)
    who.add_argument("--vehicle", metavar="NAME", help="vehicle name in the scenario")
    who.add_argument("--sysid", type=int, help="vehicle MAVLink system id in the scenario")
    p.add_argument("--gains", choices=GAIN_SET_NAMES, default="default", help="gain set (default: %(default)s)")
    p.add_argument("--controller", choices=CONTROLLERS, default="proposed", help="(default: %(default)s)")
    p.add_argument("--no-quantization", action="store_true", help="send unquantized actuator commands")
    p.add_argument("--seed", type=int, default=0, help="seed of the run's link model (default: %(default)s)")
    add_link_arguments(p)
    add_clock_arguments(p, "a tick's inputs (real time: compute on each state with what has arrived)")
    add_network_arguments(p)
    return p.parse_args(argv)


def _vehicle_name(scenario, args: argparse.Namespace) -> str:
    if args.vehicle is not None:
        names = [v.name for v in scenario.vehicles]
        if args.vehicle not in names:
            raise FleetError(f"no vehicle {args.vehicle!r} in {args.scenario}; vehicles: {', '.join(names)}")
        return args.vehicle
    for v in scenario.vehicles:
        if v.sysid == args.sysid:
            return v.name
    raise FleetError(f"no vehicle with sysid {args.sysid} in {args.scenario}")


def run(args: argparse.Namespace) -> int:
    scenario = settings_scenario(load_scenario(args.scenario), link_settings(args))
    name = _vehicle_name(scenario, args)
    node = build_vehicle(scenario, name, args.fleet_id, args.gains, args.controller, not args.no_quantization)
    me = scenario.vehicle(name)
    stored = [o for o in scenario.obstacles if o.appear_at_s == 0.0]
    stored_fence = [tuple(o.position_m) for o in stored]
    stored_radii = [o.radius_lower_m for o in stored]
    kinds = {v.sysid: v.kind for v in scenario.vehicles}
    period = scenario.time.control_period_s
    inbox = LockstepInbox(
        me.sysid, node.state_type, set(kinds), period, node.broadcast_every,
        every_ticks(leader_rate_hz(scenario), period),
        fence_upload_ticks([o.appear_at_s for o in scenario.obstacles], period),
    )
    links = node_links(scenario, args.seed, me.sysid, args.signing)
    misses = 0
    seen_first_state = False
    timing = ControlTiming(period, args.speed if args.realtime else None)
    physics = PhysicsWatch(scenario.failsafe.physics_timeout_s)
    parameters = ParameterServer(node, COMPONENT_ID)
    with ProcessBus(args, args.fleet_id, me.sysid, kinds, MAV_TYPES[me.kind],
                    MessageBounds.from_config(scenario.plausibility), autopilot=MAV_AUTOPILOT_GENERIC) as proc:
        # its own broadcasts are not for it (the inbox drops them): not delivered, so not decoded
        subs = {keys.parse_key(k)[2]: proc.bus.subscribe(k, remote_only=keys.parse_key(k)[2] == keys.POSITION)
                for k in node.subscriptions(args.fleet_id)}
        state_sub = subs[keys.STATE]
        mission = proc.bus.subscribe(keys.vehicle_key(args.fleet_id, me.sysid, keys.MISSION))
        reply_key = keys.vehicle_key(args.fleet_id, me.sysid, keys.MISSION_REPLY)
        param_requests = proc.bus.subscribe(keys.vehicle_key(args.fleet_id, me.sysid, keys.PARAM))
        param_reply_key = keys.vehicle_key(args.fleet_id, me.sysid, keys.PARAM_REPLY)
        radio_key = keys.vehicle_key(args.fleet_id, me.sysid, keys.RADIO)
        radio_period_s, radio_due_s = 1.0 / scenario.links.radio_status_rate_hz, None

        def fence_changed(centres) -> None:
            _fence_changed(proc, node, args.fleet_id, centres, fence.radii_m)
            inbox.fence_uploaded()

        fence = FenceReceiver(me.sysid, COMPONENT_ID, radius_m=stored_radii, fence=stored_fence,
                              on_fence=fence_changed)
        # as an autopilot keeps its fence in storage (as fence items carry it): a restarted one starts with it
        node.set_obstacles(fence.fence, stored_radii)

        def serve_requests() -> None:
            """Answer the mission and parameter protocols (also while a lockstep wait goes on)."""
            now = time.monotonic()
            for msg in [*(r for m in mission.drain() for r in fence.handle(m, now)), *fence.poll(now)]:
                proc.bus.publish(reply_key, msg)
            for msg in [r for m in param_requests.drain() for r in parameters.handle(m)]:
                proc.bus.publish(param_reply_key, msg)

        proc.system_status = MAV_STATE_ACTIVE
        _show_mode(proc, node)
        while not proc.stopping.is_set():
            proc.heartbeat()
            serve_requests()
            if inbox.next_state_time() is None:
                state_sub.wait(lambda pending: len(pending) > 0, IDLE_WAIT_S)
            for sub in subs.values():
                inbox.add(sub.drain())
            t = inbox.next_state_time(newest=args.realtime)
            if t is None:
                if physics.check(time.monotonic()):
                    proc.custom_mode = custom_mode(me.kind, Mode.HOLD)
                    proc.base_mode = base_mode(Mode.HOLD, node.armed)
                    proc.system_status = MAV_STATE_CRITICAL
                    proc.heartbeat(force=True)
                continue
            physics.state_seen(time.monotonic())
            if not seen_first_state:
                seen_first_state = True
                if t > 0.0:
                    inbox.have_fence = True  # joined a running fleet (restarted): the stored fence is in force
            if not args.realtime and not _wait_complete(inbox, subs, mission, serve_requests, t,
                                                        args.deadline_ms / 1000.0):
                misses += 1
                inbox.give_up(t)
            timing.record(t, time.perf_counter())
            heard = inbox.take(t)
            node.initialise(heard)  # from the first state the physics sends, before the state link acts on it
            for key, msg in node.step(heard if links is None else links.filter(heard, t), t):
                proc.bus.publish(key, msg)
            if radio_due_s is None or t >= radio_due_s:  # by sim time: a real-time vehicle may skip ticks
                lost, free_pct = (0, 100) if links is None else links.radio_summary()
                proc.bus.publish(radio_key, RadioStatusMsg(me.sysid, lost, free_pct))
                radio_due_s = t + radio_period_s - 0.5 * period
            _show_mode(proc, node)
        report = {"vehicle": name, "lockstep_input_misses": misses, "lockstep_absences": inbox.presence.report(),
                  **timing.summary(), "transport": proc.bus.totals(),
                  "signing": proc.signing_report(), **physics.report(), **parameters.report()}
        if links is not None:
            report["links"] = links.report()
        print_closing_report(report)
    return 0


def _show_mode(proc: ProcessBus, node: VehicleNode) -> None:
    """The HEARTBEAT's mode, armed flag and state as the node flies now (comms.modes)."""
    proc.custom_mode = node.custom_mode
    proc.base_mode = base_mode(node.flown_mode, node.armed)
    proc.system_status = MAV_STATE_CRITICAL if node.failsafe else MAV_STATE_ACTIVE


def _fence_changed(proc: ProcessBus, node: VehicleNode, fleet_id: str, centres, radii_m) -> None:
    """Use an uploaded fence (its zones' radii as their R_olo), and tell the recorder (on this vehicle's own
    fence key)."""
    node.set_obstacles(centres, radii_m)
    proc.bus.publish(keys.vehicle_key(fleet_id, node.sysid, keys.FENCE),
                     ObstacleSet(node.last_time_s or 0.0, tuple(tuple(c) for c in centres), tuple(radii_m)))


class ControlTiming:
    """Wall-clock periods between control steps, and states the vehicle never saw."""

    def __init__(self, control_period_s: float, speed: float | None) -> None:
        self.period_s = control_period_s
        self.expected_wall_s = control_period_s / speed if speed else None
        self.periods: list[float] = []
        self.skipped = 0
        self.steps = 0
        self._last: tuple[float, float] | None = None

    def record(self, sim_time_s: float, wall_s: float) -> None:
        self.steps += 1
        if self._last is not None:
            ticks = round((sim_time_s - self._last[0]) / self.period_s)
            self.skipped += max(0, ticks - 1)
            if ticks == 1:
                self.periods.append(wall_s - self._last[1])
        self._last = (sim_time_s, wall_s)

    def summary(self) -> dict:
        out = {"control_steps": self.steps, "missed_state_updates": self.skipped}
        if self.periods:
            p = sorted(self.periods)
            out["period_p50_ms"] = 1e3 * p[len(p) // 2]
            out["period_p99_ms"] = 1e3 * p[min(len(p) - 1, int(0.99 * len(p)))]
            if self.expected_wall_s:
                jitter = sorted(abs(x - self.expected_wall_s) for x in p)
                out["jitter_p50_ms"] = 1e3 * jitter[len(jitter) // 2]
                out["jitter_p99_ms"] = 1e3 * jitter[min(len(jitter) - 1, int(0.99 * len(jitter)))]
        return out


def _wait_complete(inbox: LockstepInbox, subs: dict[str, ZenohSubscription], mission: ZenohSubscription,
                   serve_requests: Callable[[], None], t: float, timeout_s: float) -> bool:
    """Gather messages, and answer the fence mission protocol, until tick ``t`` lacks nothing or the
    deadline passes."""
    deadline = time.monotonic() + timeout_s
    while True:
        serve_requests()
        for sub in subs.values():
            inbox.add(sub.drain())
        lacking = inbox.missing(t)
        if not lacking:
            return True
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            return False
        stream = lacking[0].split()[0]
        sub = mission if stream == "upload" else subs[_STREAM_OF[stream]]
        sub.wait(lambda pending: len(pending) > 0, remaining)


_STREAM_OF = {"fence": keys.FENCE, "leader": keys.LEADER, "position": keys.POSITION}


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    try:
        return run(args)
    except (FleetError, NetworkConfigError, NetworkOpenError) as exc:
        print(f"vehicles: error: {exc}", file=sys.stderr)
        return 2
