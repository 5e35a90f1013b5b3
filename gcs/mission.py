"""``gcs mission start``: stream the virtual leader and the fence on sim time.

The GCS follows the physics clock from one vehicle's states (as a ground
station follows telemetry) and, for every tick in order, publishes what the
in-memory ground station would: the setpoint on each leader tick and the fence
on the first; a buoy the scenario injects later (``appear_at_s``) it uploads to
every vehicle with the fence mission protocol. A GCS that joins a running
fleet (one that replaces a GCS that died) starts at the tick it first sees and
leaves the fence in force on the vehicles as it is (an operator's buoys
included); a buoy the scenario injects later it uploads as the first GCS would.
With ``--plan`` (gcs.plan, a QGroundControl plan) the plan's waypoints are the leader and its exclusion
circles the fence (each its own R_olo), announced on the first tick or, joining a running fleet, uploaded.
"""

from __future__ import annotations

import argparse
import math
import time

from pymavlink.dialects.v20 import common as mavlink2

from comms import keys
from comms.messages import ObstacleSet, UavStateMsg, UsvStateMsg
from comms.mission_protocol import FenceUploader
from comms.runtime import MAV_STATE_ACTIVE, ProcessBus, print_closing_report
from comms.schedule import tick_of
from comms.validation import MessageBounds, RejectedMessage, check
from comms.wire import GCS_SYSID
from scenario.errors import FleetError
from scenario.link_options import link_settings, settings_scenario
from scenario.schema import Scenario, load_scenario
from gcs.build import build_ground_control
from gcs.fence_link import FenceTransfers
from gcs.geodetic import GeodeticFrame
from gcs.leader import CircleTrajectory, GroundControl, LeaderTrajectory, Trajectory
from gcs.plan import Plan, read_plan
from gcs.waypoints import WaypointTrajectory

IDLE_WAIT_S = 0.2
UPLOAD_POLL_S = 0.01  # during an upload: how long a reply is waited for before the states are looked at again


def chosen_trajectory(args: argparse.Namespace) -> Trajectory | None:
    """The trajectory given on the command line, or None for the scenario's."""
    origin = tuple(getattr(args, "origin", (0.0, 0.0)))
    if getattr(args, "line", None):
        return LeaderTrajectory(origin, tuple(args.line), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0))
    if getattr(args, "sine", None):
        vx, vy, amplitude, frequency = args.sine
        return LeaderTrajectory(origin, (vx, vy), (0.0, amplitude), (0.0, frequency), (0.0, 0.0))
    if getattr(args, "circle", None):
        cx, cy, radius, speed, start_angle = args.circle
        if radius <= 0.0 or speed == 0.0:
            raise FleetError(f"--circle: radius {radius!r} m must be positive and speed {speed!r} m/s not 0")
        return CircleTrajectory((cx, cy), radius, speed / radius, start_angle)
    if getattr(args, "waypoints", None):
        return WaypointTrajectory.from_csv(args.waypoints, getattr(args, "speed_m_s", None))
    return None


def chosen_plan(args: argparse.Namespace, scenario: Scenario) -> tuple[Plan, float] | None:
    """The --plan, read in the scenario's frame, with the leader's speed along it (--speed-m-s, default the
    scenario leader's); None without one."""
    if getattr(args, "plan", None) is None:
        return None
    g = scenario.geodetic
    plan = read_plan(args.plan, GeodeticFrame(g.origin_lat_deg, g.origin_lon_deg, g.origin_alt_m))
    speed = args.speed_m_s if args.speed_m_s is not None else math.hypot(*scenario.leader.velocity_m_s)
    if speed <= 0.0:
        raise FleetError(f"--plan {args.plan}: the scenario's leader stands still: give --speed-m-s")
    try:
        check(ObstacleSet(0.0, plan.obstacles_m, plan.radii_m), MessageBounds.from_config(scenario.plausibility))
    except RejectedMessage as exc:
        raise FleetError(f"--plan {args.plan}: the vehicles would refuse its fence: {exc}") from None
    return plan, speed


def check_trajectory(trajectory: Trajectory, scenario: Scenario) -> None:
    """FleetError unless the vehicles would take every setpoint the trajectory gives over the
    scenario's duration (comms.validation with the scenario's [plausibility] bounds)."""
    bounds = MessageBounds.from_config(scenario.plausibility)
    period_s = 1.0 / scenario.leader.setpoint_rate_hz
    for k in range(int(scenario.time.duration_s / period_s) + 1):
        try:
            check(trajectory.sample(k * period_s), bounds)
        except RejectedMessage as exc:
            raise FleetError(f"the leader at t = {k * period_s:g} s would be refused by the vehicles: {exc}") from None


def _upload(uploads: FenceTransfers, kinds: dict[int, str], centres, radius_m) -> None:
    now = time.monotonic()
    for sysid in kinds:
        machine = uploads.machine(FenceUploader, sysid, 1.5)
        uploads.begin(sysid, machine, machine.start(centres, radius_m, now))


def joins_running_fleet(first_ticks: list[int]) -> bool:
    """Whether the first states a GCS hears (their ticks) are those of a fleet already running.

    The GCS subscribes to states before its first HEARTBEAT, and the physics waits for that heartbeat
    before tick 0: the fleet's first GCS hears tick 0, even when it drains later ticks with it."""
    return bool(first_ticks) and min(first_ticks) > 0


def ground_control(args: argparse.Namespace, scenario: Scenario) -> tuple[GroundControl, Plan | None]:
    """The GCS node of the command line: the scenario's leader and buoys, or the trajectory given (checked
    against what the vehicles take), or the --plan's waypoints and buoys (which replace the scenario's)."""
    gcs = build_ground_control(scenario, args.fleet_id)
    trajectory = chosen_trajectory(args)
    chosen = chosen_plan(args, scenario)
    plan = chosen[0] if chosen is not None else None
    if chosen is not None:
        trajectory = WaypointTrajectory.at_speed(list(plan.waypoints_m), chosen[1])
        gcs.schedule = [(centre, 0.0, radius) for centre, radius in zip(plan.obstacles_m, plan.radii_m)]
    if trajectory is not None:
        check_trajectory(trajectory, scenario)
        gcs.trajectory = trajectory
    return gcs, plan


def start(args: argparse.Namespace) -> int:
    scenario = settings_scenario(load_scenario(args.scenario), link_settings(args))
    gcs, plan = ground_control(args, scenario)
    period = scenario.time.control_period_s
    kinds = {v.sysid: v.kind for v in scenario.vehicles}
    next_tick = 0
    radius_m = scenario.avoidance.obstacle_radius_lower_m
    with ProcessBus(args, args.fleet_id, GCS_SYSID, kinds, mavlink2.MAV_TYPE_GCS,
                    MessageBounds.from_config(scenario.plausibility)) as proc:
        uploads = FenceTransfers(proc, args.fleet_id)
        clock_vehicle = scenario.vehicles[0].sysid  # the sim time of one vehicle's states is the fleet's clock
        states = proc.bus.subscribe(keys.vehicle_key(args.fleet_id, clock_vehicle, keys.STATE))
        proc.system_status = MAV_STATE_ACTIVE
        while not proc.stopping.is_set():
            proc.heartbeat()
            if uploads.active:  # answer each vehicle at once: a lockstep vehicle waits for the upload
                uploads.replies.wait(lambda pending: len(pending) > 0, UPLOAD_POLL_S)
            else:
                states.wait(lambda pending: len(pending) > 0, IDLE_WAIT_S)
            ticks = [tick_of(m.time_s, period) for m in states.drain() if isinstance(m, (UsvStateMsg, UavStateMsg))]
            newest = max(ticks, default=-1)
            if next_tick == 0 and joins_running_fleet(ticks):
                next_tick = newest  # a GCS replaced: the past setpoints are of no use
                gcs.join(next_tick * period)
                if plan is not None:  # the running fleet holds another fence: the plan's replaces it
                    _upload(uploads, kinds, plan.obstacles_m, plan.radii_m)
            while next_tick <= newest:
                for key, msg in gcs.step(next_tick * period):
                    if isinstance(msg, ObstacleSet) and next_tick > 0:
                        _upload(uploads, kinds, msg.centres_m, msg.radii_m or radius_m)  # an injected buoy
                    else:
                        proc.bus.publish(key, msg)
                next_tick += 1
            uploads.service()
        print_closing_report({"process": "gcs", "ticks_streamed": next_tick, "transport": proc.bus.totals(),
                              "signing": proc.signing_report()})
    return 0
