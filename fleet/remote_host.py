"""``fleet up --processes ...`` on a host without the physics: this host's share of a split fleet.

The launcher that runs the physics records the run (fleet/up.py); this one opens its host's router
(fleet/hosts.py: a spoke with ``--connect HUB``), starts its processes as clients of it, starts a
killed one again as ``fleet up --restart-killed`` does, and ends when the run has: once the physics's
last tick has reached this host (the state of its last tick, for one of its vehicles) and each of its
vehicles has sent its telemetry of that tick, or ``GRACE_S`` after that state; on Ctrl-C or SIGTERM;
or at its timeout (a physics that never finishes, a link that never returns). It stops its
processes as ``fleet up`` does and writes ``host.json`` into the run folder: what became of each
process, its closing report, and the problems that make this host's share incomplete.
"""

from __future__ import annotations

import signal
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path

import zenoh

from comms import keys
from comms.messages import ControllerTelemetry, UavStateMsg, UsvStateMsg
from comms.network import zenoh_reason
from comms.schedule import tick_of
from comms.validation import MessageBounds
from comms.wire import RECORDER_SYSID, FleetWire
from comms.zenoh_bus import ZenohBus
from fleet.options import RunOptions
from fleet.child_logs import ChildLogs
from fleet.children import Child, RestartSchedule, child_environment, child_status, closing_report, finish
from fleet.fleet_signing import FleetKey, fleet_key
from fleet.hosts import host_share, launcher_router_config
from fleet.output import write_json_atomic
from fleet.topology import fleet_processes
from fleet.up import GRACE_S, RESTART_BACKOFF_S, fleet_access_control
from scenario.errors import FleetError
from scenario.link_options import settings_scenario
from scenario.schema import load_scenario

HOST_REPORT = "host.json"
POLL_S = 0.2  # longest wait for a frame before the children are looked at again


def run_processes(scenario_path: Path, options: RunOptions, processes: Sequence[str], *,
                  duration_s: float | None = None, out_dir: Path | None = None, realtime: bool = False,
                  speed: float = 1.0, timeout_s: float = 600.0, endpoint: str = "tcp/127.0.0.1:7447",
                  signing: FleetKey | None = None, access_control: bool = False, restart_killed: int = 0,
                  connect: Sequence[str] = (), credentials: Path | None = None,
                  deadline_ms: float | None = None) -> dict:
    """Run ``processes`` (the physics not among them) until the run ends (module docstring); return the
    host report, also written to ``out_dir/host.json``."""
    with signing if signing is not None else fleet_key(options.signing, out_dir) as run_key:
        return _run(scenario_path, options, processes, duration_s, out_dir, realtime, speed, timeout_s, endpoint,
                    run_key, access_control, restart_killed, connect, credentials, deadline_ms)


def _run(scenario_path: Path, options: RunOptions, processes: Sequence[str], duration_s: float | None,
         out_dir: Path | None, realtime: bool, speed: float, timeout_s: float, endpoint: str, signing: FleetKey,
         access_control: bool, restart_killed: int, connect: Sequence[str], credentials: Path | None,
         deadline_ms: float | None) -> dict:
    scenario = settings_scenario(load_scenario(scenario_path), options.links)
    duration_s = scenario.time.duration_s if duration_s is None else duration_s
    period_s = scenario.time.control_period_s
    acl = fleet_access_control(scenario, options.fleet_id, out_dir, endpoint, access_control, credentials, True)
    share = host_share(fleet_processes(scenario_path, scenario, options, duration_s, endpoint, realtime, speed,
                                       {u: str(f) for u, f in acl.clients.items()} if acl is not None else None,
                                       deadline_ms=deadline_ms), processes)
    if share.runs("physics"):
        raise FleetError("this host runs the physics: its launcher records the run (fleet.up.run_distributed)")
    if acl is not None:
        acl.require(p.name for p in share.here)
    kinds = {v.sysid: v.kind for v in scenario.vehicles}
    local = {v.sysid for v in scenario.vehicles if share.runs(v.name)}
    watched = local or {scenario.vehicles[0].sysid}  # the states of its own vehicles cross the link anyway
    try:
        session = zenoh.open(launcher_router_config(scenario, options.fleet_id, endpoint, connect, acl, True))
    except zenoh.ZError as exc:
        raise FleetError(f"cannot open this host's router on {endpoint}: {zenoh_reason(exc)}") from None
    wire = FleetWire(RECORDER_SYSID, kinds, signing.key, bounds=MessageBounds.from_config(scenario.plausibility))
    bus = ZenohBus(session, bytes, lambda raw, key: (key, wire.verify(raw, key)))
    subs = [bus.subscribe(keys.vehicle_key(options.fleet_id, s, keys.STATE)) for s in sorted(watched)]
    subs += [bus.subscribe(keys.vehicle_key(options.fleet_id, s, keys.TELEMETRY)) for s in sorted(local)]
    children = [Child(p.name, [sys.executable, "-m", *p.argv]) for p in share.here]
    logs = ChildLogs(out_dir)
    stop = threading.Event()
    previous = {sig: signal.signal(sig, lambda *_: stop.set()) for sig in (signal.SIGINT, signal.SIGTERM)}
    last_tick = int(round(duration_s / period_s))
    problems: list[str] = []
    restarts = RestartSchedule(restart_killed, RESTART_BACKOFF_S)
    final_state_wall_s: float | None = None
    finished_telemetry: set[int] = set()
    started = time.monotonic()
    try:
        child_env = child_environment(signing.child_env)
        for child in children:
            child.process = logs.start(child.name, child.argv, child_env)
        while not stop.is_set():
            subs[0].wait(lambda pending: len(pending) > 0, POLL_S)
            for sub in subs:
                for key, payload in sub.drain():
                    try:
                        message = wire.decode_verified(payload, key)
                    except ValueError:
                        continue
                    if tick_of(message.time_s, period_s) < last_tick:
                        continue
                    if isinstance(message, (UsvStateMsg, UavStateMsg)) and final_state_wall_s is None:
                        final_state_wall_s = time.monotonic()
                    elif isinstance(message, ControllerTelemetry):
                        finished_telemetry.add(message.sysid)
            now = time.monotonic()
            for c in children:
                if c.process.poll() is not None and c.process.returncode < 0:
                    restarts.killed(c.name, now)
                if restarts.due(c.name, now):
                    c.process = logs.start(c.name, c.argv, child_env)
            if final_state_wall_s is not None and (local <= finished_telemetry or now > final_state_wall_s + GRACE_S):
                break
            if all(c.process.poll() is not None for c in children) and not restarts.pending:
                problems.append("every process of this host ended before the run did")
                break
            if now - started > timeout_s:
                problems.append(f"the launcher's timeout of {timeout_s:g} s of wall time passed before the "
                                "physics's last tick reached this host")
                break
    finally:
        finish(children, logs)
        logs.collect(children)
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        bus.close()
        session.close()
    if stop.is_set():
        problems.append("interrupted (Ctrl-C or SIGTERM)")
    statuses, reports = {}, {}
    for c in children:
        described, problem, _ = child_status(c)
        statuses[c.name] = described
        if problem is not None:
            problems.append(problem)
        if (report := closing_report(c.stdout)) is not None:
            reports[c.name] = report
    report = {"fleet_id": options.fleet_id, "processes": statuses, "processes_elsewhere":
              [p.name for p in share.elsewhere], "reports": reports, "process_restarts": dict(restarts.counts),
              "last_tick_seen": final_state_wall_s is not None, "wall_time_s": time.monotonic() - started,
              "problems": problems, "interrupted": stop.is_set()}
    if out_dir is not None:
        write_json_atomic(out_dir / HOST_REPORT, report)
    return report
