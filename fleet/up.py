"""``fleet up``: the distributed fleet, one OS process per node, over Zenoh.

The launcher opens the fleet's Zenoh router (in this process: nothing to
install), starts the physics, one process per vehicle and the GCS mission as
clients of it, records every state and telemetry frame into the same run
folder as ``fleet run`` plus ``fleet.tlog``, and stops every child when the
physics finishes, on Ctrl-C or on SIGTERM. A vehicle or the GCS killed by a
signal mid-run is an outage, recorded in the metrics: the run goes on without
it, and a replacement may join (docs/security.md#faults); a child that exits on
its own, or the physics ending early, ends the run with a FleetError. With signing on (the default) every
process signs with the run's key (fleet.fleet_signing) and the launcher checks
every frame it hears as a receiver does (fleet.frame_log): the tlog, the records and
``frames_by_source`` hold only frames that pass; the refused ones are counted and
recorded apart (``refused-frames.jsonl``).
"""

from __future__ import annotations

import logging
import signal
import sys
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import zenoh

from comms import keys
from comms.ports import free_port
from comms.network import zenoh_reason
from comms.validation import MessageBounds, RejectedMessage
from comms.wire import GCS_SYSID, RECORDER_SYSID, FleetWire
from comms.zenoh_bus import ZenohBus
from fleet.options import RunOptions
from fleet.child_logs import ChildLogs
from fleet.children import Child, RestartSchedule, child_environment, child_status, closing_report, finish
from fleet.collator import TickCollator
from fleet.credentials import AccessControlFiles, run_folder_access_control, shared_access_control
from fleet.frame_log import REFUSED_FILE_NAME, FrameLog
from fleet.hosts import host_share, launcher_router_config
from fleet.silences import SilenceLog
from scenario.errors import FleetError
from fleet.fleet_signing import FleetKey, fleet_key, signing_metrics
from fleet.outcome import RunResult, conclude, obstacle_radii, run_metrics, run_status, scenario_constants
from scenario.link_options import settings_scenario
from fleet.outages import OutageLog, exit_description
from scenario.link_rates import scenario_link_plan
from scenario.links import links_report
from scenario.schema import Scenario, load_scenario
from fleet.topology import VIEW, FleetProcess, fleet_processes, view_process
from gcs.build import build_recorder
from gcs.fence_history import FenceHistory
from gcs.tlog import TlogWriter

PHYSICS = "physics"
GRACE_S = 3.0
CHILD_CHECK_S = 0.05  # how often the launcher looks for ended children (at most: when the loop wakes)
# The launcher records frames in batches: it wakes when RECORD_BATCH_FRAMES are pending (1-2 ticks of Case 1,
# whose tick brings about 21) or RECORD_WAIT_S has passed, not at every frame; nothing waits for its recording
RECORD_BATCH_FRAMES = 32
RECORD_WAIT_S = 0.2
RESTART_BACKOFF_S = 1.0  # a killed child is started again this long after the launcher saw it end (past outages.SETTLE_S)
REALTIME_TELEMETRY_WAIT_TICKS = 50
log = logging.getLogger(__name__)


def physics_done(physics: Child) -> bool:
    return physics.process is not None and physics.process.poll() is not None


def _checked_into_tlog(frames: FrameLog, drained: list[tuple[str, bytes, float, float]]) -> list:
    """What the launcher's raw bus drained, ``(key, payload, arrival monotonic s, arrival Unix s)``, through
    :meth:`FrameLog.take_all`: each accepted frame into the tlog stamped with its arrival; the messages."""
    return frames.take_all([(key, payload) for key, payload, _, _ in drained],
                           [arrived_unix_s for *_, arrived_unix_s in drained])


def run_distributed(scenario_path: Path, options: RunOptions, duration_s: float | None = None,
                    out_dir: Path | None = None, realtime: bool = False, speed: float = 1.0,
                    timeout_s: float = 600.0, endpoint: str | None = None,
                    signing: FleetKey | None = None, access_control: bool = False,
                    restart_killed: int = 0, view: str | None = None,
                    bridge: Sequence[str] | None = None, processes: Sequence[str] | None = None,
                    connect: Sequence[str] = (), credentials: Path | None = None,
                    deadline_ms: float | None = None, announce: Callable[[], None] | None = None) -> RunResult:
    """Run the scenario as a fleet of processes; return the same result as ``run_in_memory``.

    The router listens on ``endpoint`` (default: a free loopback port), where
    ``gcs`` and other tools can connect while the fleet runs. ``signing`` is the
    run's key (default: as ``options.signing`` says, a fresh one if none is configured).
    With ``access_control`` it admits only the users of fresh credentials written to
    ``out_dir/access-control`` and lets each put and subscribe only where its
    role may (fleet/access_control.py); each child gets its own client file.
    A vehicle or the GCS killed by a signal is started again, ``RESTART_BACKOFF_S``
    later, up to ``restart_killed`` times each (as compose's ``restart: on-failure``). ``view`` ("spawn" or
    "serve") starts ``gcs view`` too, before the others, and with ``bridge`` (its flags) the bridge to stock
    ground stations runs alongside (logs/bridge.*): both outside the run's bookkeeping, their end ends nothing.

    A fleet split over hosts (fleet/hosts.py, docs/deployment.md): ``processes`` names those
    started here (the physics among them: this launcher records), the others are started by
    other hosts' launchers and waited for as the physics waits for any; ``connect`` makes this
    launcher's router a spoke of the hub router there; ``credentials`` is the folder of access-control
    files every host shares (implies ``access_control``). ``deadline_ms`` is the lockstep deadline of the
    physics (the vehicles get half of it; default: the processes' own, 1000 ms). ``announce`` is called once
    the router is open, before any child starts (the command line says there where the fleet can be reached:
    a router that cannot open is one error line, with nothing said before it)."""
    with signing if signing is not None else fleet_key(options.signing, out_dir) as run_key:
        return _run_fleet(scenario_path, options, duration_s, out_dir, realtime, speed, timeout_s, endpoint, run_key,
                          access_control, restart_killed, view, bridge, processes, connect, credentials,
                          deadline_ms, announce)


def _run_fleet(scenario_path: Path, options: RunOptions, duration_s: float | None, out_dir: Path | None,
               realtime: bool, speed: float, timeout_s: float, endpoint: str | None, signing: FleetKey,
               access_control: bool, restart_killed: int, view: str | None,
               bridge: Sequence[str] | None, processes: Sequence[str] | None,
               connect: Sequence[str], credentials: Path | None, deadline_ms: float | None,
               announce: Callable[[], None] | None) -> RunResult:
    scenario = settings_scenario(load_scenario(scenario_path), options.links)
    duration_s = scenario.time.duration_s if duration_s is None else duration_s
    endpoint = endpoint or f"tcp/127.0.0.1:{free_port()}"
    acl = fleet_access_control(scenario, options.fleet_id, out_dir, endpoint, access_control, credentials,
                               processes is not None or bool(connect))
    every = fleet_processes(scenario_path, scenario, options, duration_s, endpoint, realtime, speed,
                            {u: str(f) for u, f in acl.clients.items()} if acl is not None else None, bridge, deadline_ms)
    share = host_share([p for p in every if p.role != "bridge"], processes)  # a bridge runs beside its launcher
    if not share.runs(PHYSICS):
        raise FleetError("the launcher that runs the physics records the run: a host without it runs "
                         "fleet.remote_host.run_processes")
    if acl is not None:
        acl.require([p.name for p in share.here] + [p.name for p in every if p.role == "bridge"]
                    + ([VIEW] if view is not None else []))
    config = launcher_router_config(scenario, options.fleet_id, endpoint, connect, acl, share.split)
    kinds = {v.sysid: v.kind for v in scenario.vehicles}
    wire = FleetWire(RECORDER_SYSID, kinds, signing.key, bounds=MessageBounds.from_config(scenario.plausibility))
    try:
        session = zenoh.open(config)
    except zenoh.ZError as exc:
        reason = zenoh_reason(exc)
        hint = (f"; another fleet or Zenoh router is listening there: give this one --listen with a free port, e.g. "
                f"--listen tcp/127.0.0.1:{free_port()}" if "Address already in use" in reason else "")
        raise FleetError(f"cannot open the fleet's router on {endpoint}: {reason}{hint}") from None
    if announce is not None:
        announce()
    tlog = TlogWriter(out_dir / "fleet.tlog") if out_dir is not None else None
    frames = FrameLog(wire, tlog, out_dir / REFUSED_FILE_NAME if out_dir is not None else None)
    verify = frames.verifier()
    # each frame with its arrival (wall) time, taken in zenoh's callback: a launcher that falls behind a loaded
    # machine's fleet still times the silences (fleet/silences.py) by when frames came, not when it read them
    raw_bus = ZenohBus(session, bytes, lambda raw, key: (*verify(raw, key), time.monotonic(), time.time()),
                       rejected=(RejectedMessage,))
    children = [Child(p.name, [sys.executable, "-m", *p.argv]) for p in share.here]
    physics = next(c for c in children if c.name == PHYSICS)
    restartable = [c for c in children if c is not physics]
    viewers = [_viewer(scenario_path, options, endpoint, view, acl)] if view is not None else []
    bridges = [Child(p.name, [sys.executable, "-m", *p.argv]) for p in every if p.role == "bridge"]
    helpers = viewers + bridges  # not the run's: their end ends nothing
    raw = raw_bus.subscribe(f"fleet/{options.fleet_id}/**")  # before the try below: its finally drains it
    logs = ChildLogs(out_dir)
    stop = threading.Event()
    previous = {sig: signal.signal(sig, lambda *_: stop.set()) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        fences = FenceHistory.of_scenario(kinds, scenario.obstacles)
        recorder = build_recorder(scenario, options.fleet_id, telemetry_max_age_s=scenario.failsafe.actuator_timeout_s)
        collator = TickCollator(set(kinds), scenario.time.control_period_s,
                                telemetry_wait_ticks=REALTIME_TELEMETRY_WAIT_TICKS if realtime else None)
        last_tick = int(round(duration_s / scenario.time.control_period_s))
        child_env = child_environment(signing.child_env)
        for child in viewers + children + bridges:  # the viewer first: it hears the fleet from its first tick
            child.process = logs.start(child.name, child.argv, child_env)
        started = time.monotonic()
        grace_deadline = None
        outages = OutageLog()
        sysids = {**{v.name: v.sysid for v in scenario.vehicles}, "gcs": GCS_SYSID}
        silences = SilenceLog({s: n for n, s in sysids.items()}, scenario.failsafe.physics_timeout_s)
        restarts = RestartSchedule(restart_killed, RESTART_BACKOFF_S)
        problems: list[str] = []
        told: set[str] = set()  # viewers whose early end was said

        def take(drained: list[tuple[str, bytes, float, float]]) -> None:
            """Through the launcher's checks into the tlog, and what the recorder, the outage and silence logs
            and the fence history need, to them."""
            messages = _checked_into_tlog(frames, drained)  # None: refused
            for (key, _, arrived_s, _), message in zip(drained, messages):
                stream = key.rsplit("/", 1)[-1]
                if message is None or stream not in (keys.STATE, keys.TELEMETRY, keys.FENCE, keys.LEADER):
                    continue
                if stream in (keys.TELEMETRY, keys.LEADER):
                    sender = GCS_SYSID if stream == keys.LEADER else message.sysid
                    outages.heard(sender, message.time_s, arrived_s)
                    silences.heard(sender, message.time_s, arrived_s)
                if stream == keys.LEADER:
                    continue
                if stream == keys.FENCE:
                    heard_s = max(collator.newest_state_tick, 0) * scenario.time.control_period_s  # newest sim time
                    fences.heard(key, message.centres_m, heard_s, message.radii_m)
                else:
                    collator.add([message])

        next_check_s = started
        try:
            while collator.next_tick <= last_tick and not stop.is_set():
                raw.wait(lambda pending: len(pending) >= RECORD_BATCH_FRAMES, RECORD_WAIT_S)
                take(raw.drain())
                for tick, msgs in collator.ready():
                    recorder.sample(tick * scenario.time.control_period_s, msgs)
                now = time.monotonic()
                if now >= next_check_s:  # the children, at most every CHILD_CHECK_S: not once per wake-up
                    next_check_s = now + CHILD_CHECK_S
                    # one look at each child for the whole check: a vehicle killed between two looks was taken
                    # for one that ended on its own, before its outage was recorded, and ended the run
                    looked = [(c.process, c.process.poll()) for c in children]
                    ended = {id(process) for process, code in looked if code is not None}
                    for c in restartable:
                        if id(c.process) in ended and c.process.returncode < 0 and not outages.recorded(c.process):
                            newest_state_s = (collator.newest_state_tick * scenario.time.control_period_s
                                              if collator.newest_state_tick >= 0 else None)
                            outages.ended(c.name, c.process, sysids[c.name], now, started, newest_state_s)
                            restarts.killed(c.name, now)
                        if restarts.due(c.name, now):
                            c.process = logs.start(c.name, c.argv, child_env)
                    _tell_if_viewer_ended(viewers, logs, told)
                    if grace_deadline is None and any(code is not None and not outages.recorded(process)
                                                      for process, code in looked):
                        grace_deadline = now + GRACE_S  # a child has ended: what is in flight may still arrive
                        if physics.process.returncode not in (None, 0):
                            grace_deadline += scenario.failsafe.physics_timeout_s  # time for the vehicles to notice
                collator.silent = outages.down()  # a rejoin is heard in take()
                if grace_deadline is not None and physics_done(physics) and collator.telemetry_wait_ticks is not None:
                    collator.finished = True  # real time: nothing newer will come to wait for
                if now - started > timeout_s:
                    problems.append(f"the launcher's timeout of {timeout_s:g} s of wall time passed")
                    break
                if grace_deadline is not None and now > grace_deadline:
                    break
            take(raw.drain())  # what came before the end and a launcher behind a loaded machine had not read yet
        except Exception as exc:  # the run so far is kept and judged incomplete; the traceback goes to the log
            log.error("the launcher stopped recording", exc_info=True)
            problems.append(f"the launcher stopped recording: {type(exc).__name__}: {exc}")
        collator.finished = True  # what is still held waits for nothing more
        for tick, msgs in collator.ready():
            recorder.sample(tick * scenario.time.control_period_s, msgs)
        wall_s = time.monotonic() - started
    finally:
        finish(children + helpers, logs)
        logs.collect(children + helpers)
        signal.signal(signal.SIGINT, previous[signal.SIGINT])
        signal.signal(signal.SIGTERM, previous[signal.SIGTERM])
        _checked_into_tlog(frames, raw.drain())
        frames.close()
        if tlog is not None:
            tlog.close()
        raw_bus.close()
        session.close()
    for c in bridges:  # not the run's, but its user asked for it
        if not c.killed_by_launcher and c.process.returncode not in (0, -signal.SIGINT, 130):
            log.warning("the %s ended early, exit %s: see logs/%s.stderr", c.name, c.process.returncode, c.name)
    physics_counters = closing_report(physics.stdout) or {}
    vehicle_names = {v.name for v in scenario.vehicles}
    vehicle_reports = {c.name: r for c in children
                       if c.name in vehicle_names and (r := closing_report(c.stdout)) is not None}
    links_enabled = scenario_link_plan(scenario, options.seed).enabled
    traj = recorder.arrays()
    traj.update(scenario_constants(scenario))
    traj.update(fences.arrays())
    traj.update(obstacle_radii(scenario, [tuple(c) for c in traj["obstacles_xy_m"]], fences.radii_lower_m()))
    metrics = run_metrics(scenario, options, traj, physics_counters.get("wall_time_s", wall_s))
    metrics.update(transport="zenoh", clock="realtime" if realtime else "lockstep",
                   lockstep_deadline_misses=_deadline_misses(physics_counters, vehicle_reports),
                   actuator_commands_missed=physics_counters.get("actuator_commands_missed"),
                   actuator_timeouts=physics_counters.get("actuator_timeouts"),
                   lockstep_absences=physics_counters.get("lockstep_absences"),
                   unsendable_states=physics_counters.get("unsendable_states"),
                   realtime_clock=physics_counters.get("realtime"),
                   launcher_wall_time_s=wall_s, physics_transport=physics_counters.get("transport"),
                   tlog_frames=tlog.frames if tlog is not None else None,
                   vehicles=vehicle_reports, process_outages=outages.records(), process_restarts=dict(restarts.counts),
                   processes_elsewhere=[p.name for p in share.elsewhere],
                   silences=silences.records(),
                   frames_by_source=frames.links(metrics["sim_time_s"]), frames_refused=frames.refused_report(),
                   signing=signing_metrics(signing, wire.rejections(), {
                       "physics": physics_counters.get("signing", {}),
                       **{name: r.get("signing", {}) for name, r in vehicle_reports.items()}}, raw_bus.counters(),
                       wire.accepted_unsigned()))
    if links_enabled:
        metrics.update(links_report([physics_counters.get("links", {}),
                                     *(r.get("links", {}) for r in vehicle_reports.values())], metrics["sim_time_s"]))
    conclude(scenario, traj, metrics, _fleet_status(physics, children, share.elsewhere, outages, vehicle_reports, traj,
                                                    duration_s, problems, interrupted=stop.is_set()))
    return RunResult(traj, metrics)


def _viewer(scenario_path: Path, options: RunOptions, endpoint: str, mode: str, acl) -> Child:
    """The ``gcs view`` child, on free ports when it serves (the address goes to stderr)."""
    grpc_port, web_port = free_port(), free_port()
    p = view_process(scenario_path, options, endpoint, mode, grpc_port, web_port,
                     str(acl.clients[VIEW]) if acl is not None else None)
    if mode == "serve":
        print(f"fleet {options.fleet_id}: gcs view serves rerun+http://127.0.0.1:{grpc_port}/proxy and the web "
              f"viewer on http://127.0.0.1:{web_port}", file=sys.stderr)
    return Child(p.name, [sys.executable, "-m", *p.argv])


def _tell_if_viewer_ended(viewers: list[Child], logs: ChildLogs, told: set[str]) -> None:
    """Say once, on stderr, that ``gcs view`` ended while the fleet runs on (no display, a port in use)."""
    for v in viewers:
        if v.process is not None and v.process.poll() is not None and v.name not in told:
            told.add(v.name)
            error = logs.path(v.name, "stderr").read_text(errors="replace").strip().splitlines()
            print(f"gcs view ended ({exit_description(v.process.returncode)}), the fleet runs on"
                  + (f": {error[-1]}" if error else ""), file=sys.stderr)


def _deadline_misses(physics_counters: dict, vehicle_reports: dict[str, dict]) -> int | None:
    """The lockstep waits that ran into their deadline, the physics' and the vehicles' (None when the
    physics sent no closing report): above 0 the run is no longer the in-memory experiment."""
    physics = physics_counters.get("lockstep_deadline_misses")
    if physics is None:
        return None
    return physics + sum(r.get("lockstep_input_misses", 0) for r in vehicle_reports.values())


def _fleet_status(physics: Child, children: list[Child], elsewhere: list[FleetProcess], outages: OutageLog,
                  vehicle_reports: dict[str, dict], traj: dict[str, np.ndarray], duration_s: float,
                  launcher_problems: list[str], interrupted: bool) -> dict:
    """The run's status: what became of each process, and what makes the run incomplete."""
    problems, notes, processes = list(launcher_problems), [], {}
    if interrupted:
        problems.append("interrupted (Ctrl-C or SIGTERM)")
    for p in elsewhere:
        processes[p.name] = "started on another host (its closing report is there)"
    for c in children:
        if outages.recorded(c.process):
            processes[c.name] = "killed mid-run (an outage: see process_outages)"
            continue
        described, problem, note = child_status(c)
        processes[c.name] = described
        if problem is not None:
            problems.append(problem)
        if note is not None:
            notes.append(note)
    if physics.process is not None and physics.process.returncode not in (0, -signal.SIGINT, 130, None) \
            and not physics.killed_by_launcher:
        noticed = [n for n, r in vehicle_reports.items() if r.get("physics_outages")]
        problems.append(f"the physics ended early; vehicles that reported it lost: {', '.join(noticed) or 'none'}")
    for sysid, u in (closing_report(physics.stdout) or {}).get("unsendable_states", {}).items():
        notes.append(f"the physics could not send {u['states']} states of sysid {sysid} (from t = "
                     f"{u['first_sim_s']:g} s): a tumbled attitude has no MAVLink form")
    for o in outages.records():
        when = f"at sim time {o['last_heard_sim_s']:g} s" if o["last_heard_sim_s"] is not None else "before it was heard"
        if o["rejoined_sim_s"] is None:
            problems.append(f"{o['process']} {o['ended_by']} {when} and was not heard again")
        else:
            notes.append(f"{o['process']} {o['ended_by']} {when}, back at {o['rejoined_sim_s']:g} s")
    return run_status(traj, duration_s, problems, notes, interrupted=interrupted, processes=processes)


def fleet_access_control(scenario: Scenario, fleet_id: str, out_dir: Path | None, endpoint: str,
                         access_control: bool, credentials: Path | None, split: bool) -> AccessControlFiles | None:
    """The run's access-control files: those every host of a split fleet shares (``credentials``), fresh ones
    in the run folder (``access_control``), or none."""
    if credentials is None and access_control and split:
        raise FleetError("--access-control on a fleet over hosts: every host needs the same passwords; write them "
                         "once with `fleet access-control SCENARIO --out DIR` and give each host --credentials DIR")
    if credentials is not None:
        return shared_access_control(scenario, credentials)
    return run_folder_access_control(scenario, fleet_id, out_dir, endpoint) if access_control else None
