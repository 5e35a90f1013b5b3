"""``gcs view``: the running fleet in the rerun viewer, live, at sim time.

    gcs view SCENARIO --fleet-id ID [--spawn | --serve [--bind IP] [--web-port N]] [--save FILE]
             [--grpc-port N] [network flags]

A listener on the bus, as ``gcs status`` is (signed like every gcs tool: the
fleet's key from ``--signing-key-file`` or ``$FLEET_SIGNING_KEY_FILE``): it
subscribes to every vehicle's state, telemetry, position broadcast and fence
report, the leader and the GCS's fence, and logs them with
:class:`gcs.report.rerun_live.LiveFeed` to a spawned viewer (the default), a
served gRPC and web viewer, and/or an .rrd file (gcs/report/rerun_sinks.py),
under the blueprint of the run-folder recording. It sends nothing. It runs
until SIGINT or SIGTERM (``fleet up --view`` stops it with the fleet), then
sends what it still holds, closes the outputs (an .rrd gets its footer) and
prints its closing report, one JSON line, as every fleet process does.
Exit codes: 0, 2 for bad input or an output it cannot open, 3 when it heard
nothing from the fleet.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np
from pymavlink.dialects.v20 import common as mavlink2

from comms.runtime import ProcessBus
from comms.validation import MessageBounds, RejectedMessage
from comms.wire import GCS_VIEW_SYSID
from comms.zenoh_bus import ZenohBus
from gcs.build import leader_trajectory
from gcs.fence_history import FenceHistory
from gcs.recorder import RecordedVehicle
from gcs.silence import EXIT_UNREACHABLE
from gcs.view_command import outputs_of, view_subscriptions
from scenario.errors import FleetError
from scenario.offsets import OffsetFrame
from scenario.schema import Scenario, load_scenario

APPLICATION_ID = "uavusv_fleet"
FLUSH_PERIOD_S = 0.2  # wall time between sends to the viewer: a fifth of a second of lag, one call per entity


def scene_extent_m(scenario: Scenario) -> np.ndarray:
    """Points (N, 2) the top view must show: every formation slot along the scenario's leader path and the
    obstacles."""
    leader = leader_trajectory(scenario)
    times = np.linspace(0.0, scenario.time.duration_s, 200)
    path = np.array([leader.sample(float(t)).position_m for t in times])
    offsets = np.array([v.formation_offset_m for v in scenario.vehicles], dtype=float)
    slots = (path[:, None, :] + offsets[None, :, :]).reshape(-1, 2)
    return np.concatenate([slots, np.array([o.position_m for o in scenario.obstacles], dtype=float).reshape(-1, 2)])


def run(args: argparse.Namespace) -> int:
    import rerun as rr  # here, not at the top: every other gcs command would pay for importing rerun

    from gcs.report import rerun_layout as layout
    from gcs.report.rerun_live import LiveFeed
    from gcs.report.rerun_sinks import ViewerError, open_sinks

    scenario = load_scenario(args.scenario)
    vehicles = [RecordedVehicle(v.name, v.kind, v.sysid, tuple(v.formation_offset_m)) for v in scenario.vehicles]
    kinds = {v.sysid: v.kind for v in scenario.vehicles}
    rec = rr.RecordingStream(APPLICATION_ID)
    blueprint = layout.blueprint([v.name for v in vehicles], layout.top_view_eye(scene_extent_m(scenario)))
    try:
        lines = open_sinks(rec, outputs_of(args), blueprint)
    except ViewerError as exc:
        raise FleetError(str(exc)) from None
    rec.send_recording_name(f"fleet {args.fleet_id} ({scenario.name}), live")
    feed = LiveFeed(rec, vehicles, scenario.known_model.usv_hand_point_distance_m,
                    {v.sysid: v.altitude_target_m for v in scenario.vehicles if v.kind == "uav"},
                    (scenario.avoidance.obstacle_radius_lower_m, scenario.avoidance.obstacle_radius_upper_m),
                    FenceHistory.of_scenario(kinds, scenario.obstacles),
                    OffsetFrame(scenario.formation.offset_frame, scenario.formation.heading_speed_min_m_s))
    try:
        with ProcessBus(args, args.fleet_id, GCS_VIEW_SYSID, kinds, mavlink2.MAV_TYPE_GCS,
                        MessageBounds.from_config(scenario.plausibility)) as proc:
            keyed = ZenohBus(proc.session, bytes, lambda raw, key: (key, proc.wire.decode(raw, key)),
                             rejected=(RejectedMessage,))
            try:
                subscriptions = [keyed.subscribe(k) for k in view_subscriptions(args.fleet_id)]
                for line in lines:  # once listening: from here on it hears the fleet
                    print(f"gcs view: {line}", flush=True)
                _follow(proc, subscriptions, feed)
            finally:
                keyed.close()
    finally:
        feed.flush()
        rec.flush()
        rec.disconnect()
    print(json.dumps({"view": "gcs view", "messages_logged": feed.messages, "newest_sim_time_s": feed.newest_s,
                      "signing": proc.signing_report()}), flush=True)  # the closing report, as every fleet process
    if feed.newest_s is None:
        print(f"gcs: error: nothing heard from fleet {args.fleet_id!r}", file=sys.stderr)
        return EXIT_UNREACHABLE
    return 0


def _follow(proc: ProcessBus, subscriptions: list, feed) -> None:
    """Feed what the subscriptions hear until the process is asked to stop, sending every FLUSH_PERIOD_S."""
    next_flush = time.monotonic() + FLUSH_PERIOD_S
    while True:
        stopping = proc.stopping.is_set()
        subscriptions[0].wait(lambda pending: len(pending) > 0, FLUSH_PERIOD_S)
        for sub in subscriptions:
            for key, message in sub.drain():
                feed.add(key, message)
        if stopping:
            return
        if time.monotonic() >= next_flush:
            feed.flush()
            next_flush = time.monotonic() + FLUSH_PERIOD_S
