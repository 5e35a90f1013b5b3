"""The in-memory fleet: every node in one process on a :class:`MemoryBus`, lockstep.

One tick at sim time t_k: the GCS publishes; every vehicle drains what it has
heard (so a neighbour's broadcast from tick k-1 is used at tick k, whatever the
vehicles' order) and publishes its command, broadcast and telemetry; the
recorder samples; the physics applies the commands and publishes the states at
t_k+1.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable

from comms.bus import MemoryBus
from comms.messages import Message
from comms.link_plan import NodeLinks
from comms.wire import PHYSICS_SYSID, RECORDER_SYSID, FleetWire
from fleet.build import ground_control_for, physics_for, vehicle_for
from fleet.neighbourhood import NARROW_FROM_VEHICLES, Neighbourhood, reach_margin_m
from fleet.options import RunOptions
from fleet.outcome import RunResult, conclude, run_metrics, run_status, scenario_constants
from scenario.links import fleet_links, links_report
from vehicles.node import VehicleNode
from scenario.schema import Scenario
from gcs.build import build_recorder

ProgressCallback = Callable[[int, int], None]
log = logging.getLogger(__name__)


def _publish(bus: MemoryBus, out: list[tuple[str, Message]]) -> None:
    for key, msg in out:
        bus.publish(key, msg)


def run_in_memory(scenario: Scenario, options: RunOptions, duration_s: float | None = None,
                  progress: ProgressCallback | None = None) -> RunResult:
    """Run the scenario and return its trajectory and metrics."""
    duration_s = scenario.time.duration_s if duration_s is None else duration_s
    vehicles = [vehicle_for(scenario, v.name, options) for v in scenario.vehicles]
    links = fleet_links(scenario, options.seed, options.signing)
    narrow = links is None and len(vehicles) >= NARROW_FROM_VEHICLES  # a link model sees every frame
    hood = _neighbourhood(scenario, vehicles) if narrow else None
    bus = MemoryBus(carry=_wire_carry(scenario) if options.wire_fidelity else None,
                    audience=None if hood is None else hood.audience)
    physics = physics_for(scenario, options)
    physics_inbox = _subscribe_all(bus, physics.subscriptions())
    gcs = ground_control_for(scenario, options)
    raw_inboxes = [_subscribe_all(bus, v.subscriptions(options.fleet_id), v.sysid) for v in vehicles]
    recorder = build_recorder(scenario, options.fleet_id)
    recorder_inbox = _subscribe_all(bus, recorder.subscriptions())
    inboxes = [_initialising(node, inbox) for node, inbox in zip(vehicles, raw_inboxes)]
    if links is not None:
        inboxes = [_through(links.receiver(v.sysid), inbox) for v, inbox in zip(scenario.vehicles, inboxes)]
        physics_inbox = _through(links.receiver(PHYSICS_SYSID), physics_inbox)
    ticks = int(round(duration_s / scenario.time.control_period_s)) + 1
    report_every = max(1, ticks // 100)
    physics.warm_up()
    first_states = physics.states()
    if hood is not None:
        hood.seed([msg for _, msg in first_states], max(v.setup.usv_hand_point_distance_m for v in vehicles))
    _publish(bus, first_states)
    started = time.perf_counter()
    stopped, interrupted = None, False
    t = physics.time_s
    try:
        for k in range(ticks):
            t = physics.time_s
            _publish(bus, gcs.step(t))
            heard = [drain(t) for drain in inboxes]
            if hood is not None:
                hood.begin_tick()
            for node, inbox in zip(vehicles, heard):
                _publish(bus, node.step(inbox, t))
            recorder.sample(t, recorder_inbox())
            if k < ticks - 1:
                _publish(bus, physics.step(physics_inbox(t)))
            if progress is not None and (k % report_every == 0 or k == ticks - 1):
                progress(k + 1, ticks)
    except KeyboardInterrupt:
        stopped, interrupted = f"interrupted (Ctrl-C) at t = {t:g} s", True
    except Exception as exc:  # the run so far is kept and judged incomplete; the traceback goes to the log
        log.error("the in-memory run stopped at t = %g s", t, exc_info=True)
        stopped = f"stopped at t = {t:g} s by {type(exc).__name__}: {exc}"
    wall_s = time.perf_counter() - started
    traj = recorder.arrays()
    traj.update(scenario_constants(scenario, fence_as_carried=options.wire_fidelity))
    result = run_metrics(scenario, options, traj, wall_s)
    result.update(ticks=ticks, messages_published=bus.published,
                  lockstep_deadline_misses=0,  # nothing waits on a wall clock in memory
                  actuator_commands_missed=sum(v.missed_commands for v in physics.vehicles.values()),
                  actuator_timeouts=physics.actuator_timeouts())
    if links is not None:
        result.update(links_report(links.reports(), result["sim_time_s"]))
    conclude(scenario, traj, result, run_status(traj, duration_s, [stopped] if stopped else [],
                                                interrupted=interrupted))
    return RunResult(traj, result)


def _wire_carry(s: Scenario) -> Callable[[Message], Message]:
    """Round-trip every message through the MAVLink codec, as the Zenoh transport does."""
    return FleetWire(RECORDER_SYSID, {v.sysid: v.kind for v in s.vehicles}).round_trip


def _neighbourhood(s: Scenario, vehicles: list[VehicleNode]) -> Neighbourhood:
    """Who hears each position report in memory (fleet.neighbourhood), its margin from the scenario."""
    every = max(v.broadcast_every for v in vehicles)
    return Neighbourhood(vehicles, reach_margin_m(s.plausibility.speed_max_m_s, s.time.control_period_s, every))


def _subscribe_all(bus: MemoryBus, key_exprs: list[str], owner: int | None = None) -> Callable[..., list[Message]]:
    """A drain of every subscription; it takes (and ignores) the sim time, as :func:`_through`'s does."""
    subs = [bus.subscribe(k, owner) for k in key_exprs]

    def drain(_now_s: float = 0.0) -> list[Message]:
        out: list[Message] = []
        for s in subs:
            out.extend(s.drain())
        return out

    return drain


def _initialising(node: VehicleNode, drain: Callable[..., list[Message]]) -> Callable[..., list[Message]]:
    """``drain``, whose messages also initialise ``node`` until it has a state (VehicleNode.initialise: the
    first state the physics sends, before the links), as the vehicle process does."""
    def initialising(now_s: float = 0.0) -> list[Message]:
        heard = drain(now_s)
        if node.last_state is None:
            node.initialise(heard)
        return heard

    return initialising


def _through(links: NodeLinks, drain: Callable[..., list[Message]]) -> Callable[[float], list[Message]]:
    """``drain``, with what it returns passed through the receiver's links at sim time ``now_s``."""
    def filtered(now_s: float) -> list[Message]:
        return links.filter(drain(), now_s)

    return filtered
