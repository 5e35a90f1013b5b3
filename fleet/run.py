"""The in-memory fleet: every node in one process on a :class:`MemoryBus`, lockstep.

Each tick is fleet.tick's (the GCS, then every vehicle on what it heard, the
recorder, the physics); this module builds the nodes, runs the ticks and
judges the run.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable

from comms.bus import MemoryBus, MemorySubscription
from comms.mavlink_frames import Carry
from comms.messages import Message
from comms.wire import PHYSICS_SYSID, RECORDER_SYSID, FleetWire
from fleet.build import ground_control_for, physics_for, vehicle_for
from fleet.gc_pacing import young_collections_rarer
from fleet.neighbourhood import NARROW_FROM_VEHICLES, Neighbourhood, reach_margin_m
from fleet.options import RunOptions
from fleet.tick import FleetTick, Inbox, publish_all
from fleet.outcome import RunResult, conclude, run_metrics, run_status, scenario_constants
from scenario.links import fleet_links, links_report
from vehicles.node import VehicleNode
from scenario.schema import Scenario
from gcs.build import build_recorder

ProgressCallback = Callable[[int, int], None]
log = logging.getLogger(__name__)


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
    physics_inbox = Inbox(_subscribe(bus, physics.subscriptions()))
    gcs = ground_control_for(scenario, options)
    inboxes = [Inbox(_subscribe(bus, v.subscriptions(options.fleet_id), v.sysid), v) for v in vehicles]
    recorder = build_recorder(scenario, options.fleet_id)
    recorder_inbox = Inbox(_subscribe(bus, recorder.subscriptions()))
    if links is not None:
        for v, inbox in zip(scenario.vehicles, inboxes):
            inbox.links = links.receiver(v.sysid)
        physics_inbox.links = links.receiver(PHYSICS_SYSID)
    fleet = FleetTick(bus, gcs, vehicles, inboxes, hood, recorder, recorder_inbox, physics, physics_inbox)
    ticks = int(round(duration_s / scenario.time.control_period_s)) + 1
    report_every = max(1, ticks // 100)
    physics.warm_up()
    first_states = physics.states()
    if hood is not None:
        hood.seed([msg for _, msg in first_states], max(v.setup.usv_hand_point_distance_m for v in vehicles))
    publish_all(bus, first_states)
    started = time.perf_counter()
    stopped, interrupted = None, False
    t = physics.time_s
    try:
        with young_collections_rarer():
            for k in range(ticks):
                t = physics.time_s
                fleet.step(t, last=k == ticks - 1)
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
    return Carry(FleetWire(RECORDER_SYSID, {v.sysid: v.kind for v in s.vehicles}).round_trip)


def _neighbourhood(s: Scenario, vehicles: list[VehicleNode]) -> Neighbourhood:
    """Who hears each position report in memory (fleet.neighbourhood), its margin from the scenario."""
    every = max(v.broadcast_every for v in vehicles)
    return Neighbourhood(vehicles, reach_margin_m(s.plausibility.speed_max_m_s, s.time.control_period_s, every))


def _subscribe(bus: MemoryBus, key_exprs: list[str], owner: int | None = None) -> list[MemorySubscription]:
    return [bus.subscribe(k, owner) for k in key_exprs]
