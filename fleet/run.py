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
from dataclasses import dataclass
from typing import Any

import numpy as np

from comms.bus import MemoryBus
from comms.messages import Message
from comms.link_plan import NodeLinks
from comms.mavlink_codec import as_fence_carries
from comms.wire import PHYSICS_SYSID, RECORDER_SYSID, FleetWire
from fleet import metrics
from fleet.neighbourhood import NARROW_FROM_VEHICLES, Neighbourhood, reach_margin_m
from fleet.verdict import HealthLimits, verdict
from scenario.links import fleet_links, links_report
from fleet.build import RunOptions, ground_control_for, physics_for, vehicle_for
from vehicles.node import VehicleNode
from scenario.schema import Scenario, obstacle_radius_upper_m
from gcs.build import build_recorder

ProgressCallback = Callable[[int, int], None]
log = logging.getLogger(__name__)


@dataclass(frozen=True, slots=True)
class RunResult:
    trajectory: dict[str, np.ndarray]
    metrics: dict[str, Any]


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


def run_metrics(scenario: Scenario, options: RunOptions, traj: dict[str, np.ndarray], wall_s: float) -> dict[str, Any]:
    """The metrics.json of a run from its trajectory (both transports)."""
    sim_time_s = float(traj["t_s"][-1] - traj["t_s"][0]) if len(traj["t_s"]) else 0.0
    return {
        "scenario": scenario.name,
        "controller": options.controller,
        "gains": options.gains,
        "quantization": options.quantization and scenario.quantization.enabled,
        "quantization_step": quantization_steps(scenario, options),
        "seed": options.seed,
        "transport": "memory",
        "wire": "mavlink" if options.wire_fidelity else "ideal",  # what the messages carried (docs/run-folder.md)
        "sim_time_s": sim_time_s,
        "wall_time_s": wall_s,
        "realtime_factor": sim_time_s / wall_s if wall_s > 0 else None,
        "control_rate_hz": scenario.time.control_rate_hz,
        **metrics.safety_figures(traj, safety_radii(scenario)),
        **metrics.formation_figures(traj, scenario.report.transient_s),
        **metrics.altitude_figures(traj),
    }


def safety_radii(s: Scenario) -> metrics.SafetyRadii:
    a = s.avoidance
    return metrics.SafetyRadii(a.collision_radius_lower_m, a.obstacle_radius_lower_m, a.usv_hull_radius_m,
                               a.uav_body_radius_m, a.obstacle_body_radius_m)


def health_limits(s: Scenario) -> HealthLimits:
    h, a = s.health, s.avoidance
    return HealthLimits(s.report.transient_s, h.formation_error_max_m, h.formation_recovery_window_s,
                        h.uav_altitude_min_m, h.uav_tilt_max_rad,
                        s.plausibility.speed_max_m_s, a.collision_radius_lower_m, a.obstacle_radius_lower_m)


def run_status(traj: dict[str, np.ndarray], duration_s: float, problems: list[str], notes: list[str] | None = None,
               interrupted: bool = False, **extra: Any) -> dict[str, Any]:
    """What happened to a run: whether it is the whole experiment (``complete``), the sim time it recorded
    against the duration asked for, what makes it incomplete (``problems``) and what else is worth knowing
    (``notes``)."""
    t = traj["t_s"]
    recorded_s = float(t[-1]) if len(t) else 0.0
    problems = list(problems)
    if recorded_s < duration_s - 1e-6 and not any(p.startswith(("interrupted", "stopped")) for p in problems):
        problems.append(f"recorded {recorded_s:g} s of sim time of the {duration_s:g} s asked for")
    return {"complete": not problems, "interrupted": interrupted, "sim_time_recorded_s": recorded_s,
            "duration_s": duration_s, "problems": problems, "notes": list(notes or ()), **extra}


def conclude(scenario: Scenario, traj: dict[str, np.ndarray], result: dict[str, Any], status: dict[str, Any]) -> None:
    """Add the run's ``status``, ``verdict`` and ``verdict_reasons`` to its metrics."""
    v, reasons = verdict(traj, result, status, health_limits(scenario))
    result.update(status=status, verdict=v, verdict_reasons=reasons)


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


def scenario_constants(s: Scenario, fence_as_carried: bool = True) -> dict[str, np.ndarray]:
    """The run's constants; the buoys' centres as the fence carries them (1e-4 m, what the vehicles
    avoid) unless ``fence_as_carried`` is False (the idealised in-memory run)."""
    a = s.avoidance
    centres = [tuple(o.position_m) for o in s.obstacles]
    if fence_as_carried:
        centres = as_fence_carries(centres)
    return {
        "altitude_target_m": np.array([v.altitude_target_m if v.kind == "uav" else np.nan for v in s.vehicles],
                                      dtype=float),
        "obstacles_xy_m": np.array(centres, dtype=float).reshape(-1, 2),
        "obstacles_since_s": np.array([o.appear_at_s for o in s.obstacles], dtype=float),
        "obstacles_until_s": np.full(len(s.obstacles), np.inf),  # a scenario's obstacles stay to the end
        **obstacle_radii(s, centres, [o.radius_lower_m for o in s.obstacles]),
        "obstacle_radius_lower_m": np.array(a.obstacle_radius_lower_m),
        "obstacle_radius_upper_m": np.array(a.obstacle_radius_upper_m),
        "collision_radius_lower_m": np.array(a.collision_radius_lower_m),
        "collision_radius_upper_m": np.array(a.collision_radius_upper_m),
    }


def obstacle_radii(s: Scenario, centres: list[tuple[float, float]], radii_lower_m: list[float | None]
                   ) -> dict[str, np.ndarray]:
    """Each obstacle's R_olo (None: the scenario's), its R_ohi and its body radius (the scenario obstacle's at
    that centre, else the scenario's default), as trajectory arrays."""
    a = s.avoidance
    body = {tuple(o.position_m): o.body_radius_m for o in s.obstacles}  # the scenario's centres, and as carried
    body.update(zip(as_fence_carries(list(body)), list(body.values())))
    lower = [a.obstacle_radius_lower_m if r is None else float(r) for r in radii_lower_m]
    return {
        "obstacles_radius_lower_m": np.array(lower, dtype=float),
        "obstacles_radius_upper_m": np.array([obstacle_radius_upper_m(r, a.obstacle_radius_lower_m,
                                                                      a.obstacle_radius_upper_m) for r in lower],
                                             dtype=float),
        "obstacles_body_radius_m": np.array([body.get(tuple(c), a.obstacle_body_radius_m) for c in centres],
                                            dtype=float),
    }


def quantization_steps(s: Scenario, options: RunOptions) -> dict[str, float]:
    q = s.quantization
    on = options.quantization and q.enabled
    return {
        "usv_surge_force_step_n": q.usv_surge_force_step_n if on else 0.0,
        "usv_yaw_moment_step_n_m": q.usv_yaw_moment_step_n_m if on else 0.0,
        "uav_thrust_step_n": q.uav_thrust_step_n if on else 0.0,
        "uav_torque_step_n_m": q.uav_torque_step_n_m if on else 0.0,
        "neighbour_position_step_m": q.neighbour_position_step_m,
        "neighbour_velocity_step_m_s": q.neighbour_velocity_step_m_s,
    }
