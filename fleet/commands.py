"""Sub-commands of ``fleet``: ``run`` (one in-memory run) and ``compare``
(the proposed controller against the baseline, the paper's Case 2)."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from comms import cli
from comms.network import NetworkConfigError, validate_endpoint
from fleet.options import RunOptions
from fleet.access_control import GCS_STATUS
from fleet.credentials import RUN_FOLDER_NAME, client_file_name
from fleet.access_control_command import add_command as add_access_control_command
from scenario.errors import FleetError
from scenario.link_options import add_link_arguments, link_settings, settings_scenario
from fleet.output import prepare_folder, write_json_atomic, write_pictures, write_trajectory
from fleet.progress import ProgressBar
from scenario.schema import GAIN_SET_NAMES, Scenario, load_scenario
from fleet.scenario_command import add_scenario_command
from fleet.stress import add_stress_command
from fleet.study import add_study_command
from fleet.verdicts import EXIT_CODES, worst_of
from vehicles.velocity_loop import CONTROLLERS

if TYPE_CHECKING:
    from fleet.outcome import RunResult


def add_commands(sub: argparse._SubParsersAction) -> None:
    run = sub.add_parser("run", help="run a scenario in memory and write its run folder")
    _add_run_options(run)
    run.add_argument("--controller", choices=CONTROLLERS, default="proposed",
                     help="velocity-level controller (default: %(default)s)")
    _add_ideal_wire(run)
    run.set_defaults(handler=cmd_run)
    compare = sub.add_parser("compare", help="run the proposed and the baseline controller on one scenario")
    _add_run_options(compare)
    _add_ideal_wire(compare)
    compare.set_defaults(handler=cmd_compare)
    up = sub.add_parser("up", help="run the fleet as one process per node over Zenoh, and record it")
    _add_run_options(up)
    up.add_argument("--controller", choices=CONTROLLERS, default="proposed",
                    help="velocity-level controller (default: %(default)s)")
    clock = up.add_mutually_exclusive_group()
    clock.add_argument("--lockstep", action="store_true", help="lockstep clock (the default)")
    clock.add_argument("--realtime", action="store_true", help="real-time clock")
    up.add_argument("--speed", type=cli.positive_float, default=1.0, help="real-time speed factor (default: %(default)s)")
    up.add_argument("--deadline-ms", type=cli.positive_float, default=None, metavar="MS",
                    help="lockstep: wall time the physics waits for a tick's commands, the vehicles half of it for "
                         "their inputs (default: 1000; more for slow links between hosts or a starved machine)")
    up.add_argument("--fleet-id", type=cli.fleet_id, default=None, help="fleet id in the key expressions (default: a fresh one)")
    up.add_argument("--listen", type=_listen_endpoint, default="tcp/127.0.0.1:7447", metavar="ENDPOINT",
                    help="where the fleet's Zenoh router listens, for gcs and other tools (default: %(default)s)")
    up.add_argument("--access-control", action="store_true",
                    help="the router admits only the fleet's users (fresh passwords in OUT/access-control) and lets "
                         "each role put and subscribe only on its own keys (docs/security.md)")
    up.add_argument("--restart-killed", type=cli.nonnegative_int, default=0, metavar="N",
                    help="start a vehicle or the GCS killed by a signal again, 1 s later, up to N times each "
                         "(default: %(default)s, never; docs/security.md#faults)")
    up.add_argument("--bridge", action="store_true",
                    help="also run the bridge to stock ground stations (gcs bridge: UDP to 127.0.0.1:14550 unless "
                         "--bridge-out is given; docs/bridge.md)")
    up.add_argument("--bridge-out", action="append", metavar="udp:HOST:PORT",
                    help="the bridge sends there (repeatable; implies --bridge)")
    up.add_argument("--bridge-tcp-listen", action="append", metavar="[HOST:]PORT",
                    help="the bridge takes TCP connections there, as SITL's 5760 (repeatable; implies --bridge)")
    up.add_argument("--bridge-sign-for-gcs", action="store_true",
                    help="the bridge signs for unsigned ground stations so they may command (implies --bridge)")
    split = up.add_argument_group("a fleet split over hosts (docs/deployment.md)")
    split.add_argument("--processes", type=_process_names, default=None, metavar="NAMES",
                       help="start only these of the fleet's processes here, comma-separated (physics, gcs, the "
                            "vehicles' names); the others are started by other hosts' `fleet up` (default: all)")
    split.add_argument("--connect", type=_connect_endpoint, action="append", default=[], metavar="ENDPOINT",
                       help="this host's router joins the fleet's hub router there, e.g. tcp/10.0.0.1:7447 "
                            "(repeatable; default: none, this router is the hub)")
    split.add_argument("--credentials", type=Path, default=None, metavar="DIR",
                       help="access control with the files `fleet access-control SCENARIO --out DIR` wrote once "
                            "for every host of the fleet, instead of fresh ones (implies --access-control)")
    up.add_argument("--signing", action=argparse.BooleanOptionalAction, default=True,
                    help="MAVLink 2 signing on every link (default: on; --no-signing for tools that cannot sign)")
    up.add_argument("--signing-key-file", type=Path, default=None, metavar="FILE",
                    help="the fleet's key, 64 hex digits (default: $FLEET_SIGNING_KEY_FILE, $FLEET_SIGNING_KEY, "
                         "else a fresh key in the run folder, removed at the end)")
    up.add_argument("--view", nargs="?", const="spawn", choices=("spawn", "serve"), default=None,
                    help="also start `gcs view`, the fleet live in rerun: a viewer on this screen (spawn, the "
                         "default) or served to a browser on free ports (serve; the address is printed)")
    up.set_defaults(handler=cmd_up)
    add_stress_command(sub, _add_run_options, cli.positive_int)
    add_study_command(sub, cli.positive_int, cli.positive_float)
    add_access_control_command(sub)
    add_scenario_command(sub)


def _add_run_options(p: argparse.ArgumentParser, links: bool = True) -> None:
    p.add_argument("scenario", type=Path, help="scenario file (TOML), e.g. scenarios/case1.toml")
    p.add_argument("--out", type=Path, required=True, help="run folder to write")
    p.add_argument("--duration", type=cli.positive_float, default=None, metavar="S",
                   help="sim time to run in seconds (default: the scenario's time.duration_s)")
    p.add_argument("--gains", choices=GAIN_SET_NAMES, default="default",
                   help="gain set: the paper's printed values or the project's default (default: %(default)s)")
    p.add_argument("--no-quantization", action="store_true", help="send the unquantized commands to the actuators")
    p.add_argument("--seed", type=int, default=0, help="seed of the scenario's [randomization] (default: %(default)s)")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures and the .rrd recording")
    if links:
        add_link_arguments(p)


def _add_ideal_wire(p: argparse.ArgumentParser) -> None:
    p.add_argument("--ideal-wire", action="store_true",
                   help="hand messages over in full float64 precision; by default every message carries what its "
                        "MAVLink frame carries (float32 fields, whole us/ms stamps, fence centres to 1e-4 m), so the "
                        "run is the lockstep `fleet up` run bit for bit")


def _listen_endpoint(text: str) -> str:
    try:
        return validate_endpoint(text, flag="--listen")
    except NetworkConfigError as exc:
        raise argparse.ArgumentTypeError(str(exc).removeprefix("--listen ")) from None


def _connect_endpoint(text: str) -> str:
    try:
        return validate_endpoint(text, flag="--connect")
    except NetworkConfigError as exc:
        raise argparse.ArgumentTypeError(str(exc).removeprefix("--connect ")) from None


def _process_names(text: str) -> list[str]:
    names = [n.strip() for n in text.split(",") if n.strip()]
    if not names:
        raise argparse.ArgumentTypeError(f"{text!r}: name at least one process, e.g. physics,gcs,uav")
    return names


def _options(args: argparse.Namespace, controller: str) -> RunOptions:
    return RunOptions(gains=args.gains, controller=controller, quantization=not args.no_quantization, seed=args.seed,
                      wire_fidelity=not args.ideal_wire, links=link_settings(args))


def _load(args: argparse.Namespace) -> Scenario:
    """The scenario with the command line's link settings."""
    return settings_scenario(load_scenario(args.scenario), link_settings(args))


def _run(args: argparse.Namespace, scenario: Scenario, controller: str) -> RunResult:
    from fleet.run import run_in_memory  # the simulator and the controllers: only the commands that run in memory

    with ProgressBar(f"{scenario.name} {controller}") as bar:
        return run_in_memory(scenario, _options(args, controller), args.duration, progress=bar.update)


def _write_run_folder(args: argparse.Namespace, out: Path, scenario: Scenario, result: RunResult) -> None:
    """trajectory.npz, metrics.json, the figures and the recording (a run too short to draw has none),
    and the summary."""
    write_trajectory(out / "trajectory.npz", result.trajectory)
    write_json_atomic(out / "metrics.json", result.metrics)
    drawable = len(result.trajectory["t_s"]) >= 2
    pictures = ([] if args.no_figures or not drawable
                else write_pictures(out, result.trajectory, scenario.report.first_figure_number))
    print_summary(result, out, pictures)


def exit_code(*results: RunResult) -> int:
    """The worst verdict's exit code (each verdict but ok also said on stderr); 130 when a run was interrupted
    (its folder is written all the same)."""
    for r in results:
        if r.metrics["verdict"] != "ok":
            print(f"fleet: {r.metrics['controller']} run {r.metrics['verdict']}: {'; '.join(r.metrics['verdict_reasons'])}",
                  file=sys.stderr)
    if any(r.metrics["status"].get("interrupted") for r in results):
        return 130
    return EXIT_CODES[worst_of([r.metrics["verdict"] for r in results])]


def cmd_run(args: argparse.Namespace) -> int:
    scenario = _load(args)
    out = prepare_folder(args.out)
    result = _run(args, scenario, args.controller)
    _write_run_folder(args, out, scenario, result)
    return exit_code(result)


def cmd_up(args: argparse.Namespace) -> int:
    from comms.signing_key import SigningConfigError
    from fleet.fleet_signing import fleet_key
    from fleet.up import run_distributed

    scenario = _load(args)
    if args.processes is not None and "physics" not in args.processes and (
            _bridge_flags(args) is not None or args.view is not None):
        raise FleetError("--bridge and --view run beside the launcher that records (the host with the physics); "
                         "this host's --processes has no physics")
    out = prepare_folder(args.out)
    fleet_id = args.fleet_id or f"up{os.getpid()}"
    options = RunOptions(gains=args.gains, controller=args.controller, quantization=not args.no_quantization,
                         seed=args.seed, fleet_id=fleet_id, signing=args.signing, links=link_settings(args))
    try:
        signing = fleet_key(args.signing, out, args.signing_key_file)
    except SigningConfigError as exc:
        raise FleetError(str(exc)) from None
    bridge = _bridge_flags(args)

    def announce() -> None:
        """What starts and where the fleet can be reached, once its router is open."""
        if args.processes is None:
            print(f"fleet {fleet_id}: starting physics, {len(scenario.vehicles)} vehicles and the GCS",
                  file=sys.stderr)
        else:
            print(f"fleet {fleet_id}: starting {', '.join(args.processes)} here; the others on other hosts",
                  file=sys.stderr)
        client_folder = args.credentials if args.credentials is not None else out / RUN_FOLDER_NAME
        credentials = (f" --config {client_folder / client_file_name(GCS_STATUS)}"
                       if args.access_control or args.credentials is not None else "")
        print(f"fleet {fleet_id}: router on {args.listen}" + (f", a spoke of {', '.join(args.connect)}"
                                                              if args.connect else "")
              + f"; e.g. gcs status {args.scenario} --fleet-id {fleet_id} --mode client --connect {args.listen}"
              + credentials, file=sys.stderr)
        print(f"fleet {fleet_id}: {signing.describe()}", file=sys.stderr)
        if bridge is not None:
            print(f"fleet {fleet_id}: bridge to ground stations: {' '.join(bridge) or 'udp:127.0.0.1:14550'} "
                  "(docs/bridge.md)", file=sys.stderr)

    common = dict(realtime=args.realtime, speed=args.speed, endpoint=args.listen, signing=signing,
                  access_control=args.access_control, restart_killed=args.restart_killed, connect=args.connect,
                  credentials=args.credentials, deadline_ms=args.deadline_ms)
    if args.processes is not None and "physics" not in args.processes:
        from fleet.remote_host import HOST_REPORT, run_processes

        announce()
        report = run_processes(args.scenario, options, args.processes, duration_s=args.duration, out_dir=out,
                               **common)
        for name, status in report["processes"].items():
            print(f"{name}: {status}")
        print(f"host:       {out / HOST_REPORT}" + (f"; problems: {'; '.join(report['problems'])}"
                                                    if report["problems"] else ""))
        return 130 if report["interrupted"] else EXIT_CODES["incomplete"] if report["problems"] else 0
    result = run_distributed(args.scenario, options, args.duration, out, processes=args.processes, view=args.view,
                             bridge=bridge, announce=announce, **common)
    _write_run_folder(args, out, scenario, result)
    print(f"tlog:       {out / 'fleet.tlog'} ({result.metrics['tlog_frames']} frames)")
    return exit_code(result)


def _bridge_flags(args: argparse.Namespace) -> tuple[str, ...] | None:
    """The bridge's own flags from fleet up's --bridge-* flags, or None without a bridge."""
    from gcs.bridge_links import parse_endpoint

    for out in args.bridge_out or []:
        parse_endpoint("out", out)  # one line and exit 2 now, not a bridge that fails to start
    for port in args.bridge_tcp_listen or []:
        parse_endpoint("tcp-listen", port)
    flags = tuple(f for out in args.bridge_out or [] for f in ("--out", out))
    flags += tuple(f for port in args.bridge_tcp_listen or [] for f in ("--tcp-listen", port))
    flags += ("--sign-for-gcs",) if args.bridge_sign_for_gcs else ()
    return flags if (args.bridge or flags) else None


def cmd_compare(args: argparse.Namespace) -> int:
    from gcs.report.figures import draw_comparison_figures

    scenario = _load(args)
    out = prepare_folder(args.out)
    results = {}
    for controller in CONTROLLERS:
        sub = prepare_folder(out / controller)
        result = _run(args, scenario, controller)
        write_trajectory(sub / "trajectory.npz", result.trajectory)
        write_json_atomic(sub / "metrics.json", result.metrics)
        results[controller] = result
    pictures = [] if args.no_figures else draw_comparison_figures(
        {k: r.trajectory for k, r in results.items()}, out, scenario.report.first_figure_number)
    summary = {k: {key: r.metrics[key] for key in COMPARISON_KEYS} for k, r in results.items()}
    write_json_atomic(out / "comparison.json", summary)
    for k, r in results.items():
        print(f"{k:>9}: formation error RMS (mean over vehicles) {_fmt(r.metrics['formation_error_rms_mean_m'], 3)} m, "
              f"final max {_fmt(r.metrics['formation_error_final_max_m'], 3)} m, collisions {r.metrics['collisions']}, "
              f"verdict {_verdict_line(r.metrics)}")
    print(f"comparison: {out / 'comparison.json'}")
    if pictures:
        print(f"figures:    {out}/fig*.png")
    return exit_code(*results.values())


COMPARISON_KEYS = ("formation_error_rms_mean_m", "formation_error_final_max_m", "min_separation_m",
                   "min_obstacle_clearance_m", "collisions", "verdict", "verdict_reasons")


def print_summary(result: RunResult, out: Path, pictures: list[Path]) -> None:
    m = result.metrics
    lines = [
        f"scenario {m['scenario']}  controller {m['controller']}  gains {m['gains']}  quantization {'on' if m['quantization'] else 'off'}",
        f"sim time {m['sim_time_s']:.1f} s in {m['wall_time_s']:.2f} s wall ({_fmt(m['realtime_factor'], 1)}x real time, {m['transport']}"
        f"{', ideal wire' if m.get('wire') == 'ideal' else ''})",
        f"hull centres: min USV separation {_fmt(m['min_separation_m'])} m, min obstacle clearance "
        f"{_fmt(m['min_obstacle_clearance_m'])} m (hand points {_fmt(m['min_separation_hand_point_m'])} m, "
        f"{_fmt(m['min_obstacle_clearance_hand_point_m'])} m); radius violations {m['radius_violations']}, "
        f"collisions {m['collisions']}",
        f"formation error: final max {_fmt(m['formation_error_final_max_m'], 3)} m, after {m['transient_s']:.0f} s "
        f"max {_fmt(m['formation_error_after_transient_max_m'])} m; altitude error {_fmt(m['altitude_error_final_m'], 3)} m",
        f"verdict {_verdict_line(m)}",
        f"metrics:    {out / 'metrics.json'}",
        f"trajectory: {out / 'trajectory.npz'}",
    ]
    for stream, t in (m.get("link_streams") or {}).items():
        lines.insert(-2, f"links {stream}: {100 * t['delivered_ratio']:.1f} % delivered over {t['links']} links "
                         f"(lost {t['lost']}, of which cut {t['cut']}, queue drops {t['queue_drops']}; "
                         f"busiest link peak {t['bps_peak_max']:.0f} bit/s)")
    if pictures:
        lines.append(f"figures:    {out}/fig*.png ({len(pictures) - 1} PNG), recording: {out / 'recording.rrd'}")
    print("\n".join(lines), file=sys.stdout)


def _verdict_line(m: dict) -> str:
    """'ok', or the verdict with its reasons; a note or two of the status after them."""
    text = m["verdict"] + (f" ({'; '.join(m['verdict_reasons'])})" if m["verdict_reasons"] else "")
    notes = m["status"].get("notes") or []
    return text + (f"; notes: {'; '.join(notes)}" if notes else "")


def _fmt(x: float | None, digits: int = 2) -> str:
    return "n/a" if x is None else f"{x:.{digits}f}"
