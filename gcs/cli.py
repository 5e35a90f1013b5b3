"""The ``gcs`` command line: drive a running fleet.

    gcs mission start SCENARIO              stream the leader and the fence on sim time
    gcs status SCENARIO [--once]            live table of the fleet
    gcs view SCENARIO [--spawn | --serve] [--save FILE]   the fleet in the rerun viewer, live
    gcs arm|disarm|hold|resume SCENARIO [--vehicle NAME ...]
    gcs obstacle add SCENARIO X Y | remove SCENARIO INDEX | list SCENARIO | clear SCENARIO
    gcs bridge SCENARIO [--out udp:HOST:PORT] [--udp-listen [HOST:]PORT] [--tcp-listen [HOST:]PORT]
                                            the fleet for stock ground stations (docs/bridge.md)

Every sub-command takes the network flags (--mode, --connect, --listen,
--config) and --fleet-id. Exit codes: 0 done, 1 a vehicle refused, 2 bad input,
3 fleet unreachable (no Zenoh session could be opened, or nothing answered) or a
vehicle did not answer.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from comms.cli import OneLineParser, finite_float, fleet_id, positive_float, positive_int
from comms.network import NetworkConfigError, NetworkOpenError, add_network_arguments
from scenario.errors import FleetError
from scenario.link_options import add_link_arguments
from gcs.silence import EXIT_UNREACHABLE, NoAnswer
from gcs.view_command import add_parser as add_view

ACTIONS = ("arm", "disarm", "hold", "resume")


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", help="scenario file (TOML) of the running fleet")
    p.add_argument("--fleet-id", type=fleet_id, default="demo", help="fleet id in the key expressions (default: %(default)s)")
    add_network_arguments(p)


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog="gcs", description="Ground control for a running fleet.",
                                     epilog="exit codes: 0 done, 1 refused, 2 bad input, 3 unreachable "
                                            "(no session, or no answer)")
    groups = parser.add_subparsers(dest="group", required=True)
    mission = groups.add_parser("mission", help="the leader trajectory").add_subparsers(dest="action", required=True)
    start = mission.add_parser("start", help="stream the leader (the scenario's, or one given here) and the fence")
    _common(start)
    shape = start.add_mutually_exclusive_group()
    shape.add_argument("--line", nargs=2, type=finite_float, metavar=("VX", "VY"),
                       help="a straight line from --origin at (VX, VY) m/s")
    shape.add_argument("--sine", nargs=4, type=finite_float, metavar=("VX", "VY", "AMPLITUDE_Y", "FREQUENCY_Y"),
                       help="(VX, VY) m/s plus AMPLITUDE_Y sin(FREQUENCY_Y t) m on y, from --origin")
    shape.add_argument("--circle", nargs=5, type=finite_float,
                       metavar=("CX", "CY", "RADIUS", "SPEED", "START_ANGLE"),
                       help="round the circle of centre (CX, CY) m and RADIUS m at SPEED m/s (> 0 counter-clockwise) "
                            "from START_ANGLE rad")
    shape.add_argument("--waypoints", type=Path, metavar="FILE",
                       help="CSV t_s,x_m,y_m (or x_m,y_m with --speed-m-s), straight lines between")
    shape.add_argument("--plan", type=Path, metavar="FILE.plan",
                       help="a QGroundControl plan: its waypoints are the leader's path at --speed-m-s, its "
                            "geofence's exclusion circles the buoys (docs/bridge.md)")
    start.add_argument("--speed-m-s", type=positive_float, default=None, metavar="V",
                       help="the leader's speed along an x_m,y_m --waypoints file, or a --plan (default for a "
                            "plan: the scenario leader's)")
    start.add_argument("--origin", nargs=2, type=finite_float, default=(0.0, 0.0), metavar=("X", "Y"),
                       help="start of --line/--sine in m (default: 0 0)")
    add_link_arguments(start)  # the fleet's link settings: the leader rate is fitted to the leader links' cap
    status = groups.add_parser("status", help="live table of the fleet")
    _common(status)
    status.add_argument("--once", action="store_true", help="listen for --seconds, print one table, exit")
    status.add_argument("--seconds", type=positive_float, default=2.0, help="with --once: how long to listen (default: 2)")
    add_view(groups, _common)
    obstacle = groups.add_parser("obstacle", help="buoys, with the fence mission protocol")
    ops = obstacle.add_subparsers(dest="op", required=True)
    helps = {"add": "add a buoy at (X, Y) m in the scenario frame, on every vehicle",
             "remove": "remove buoy INDEX (as gcs obstacle list numbers them)",
             "list": "the fence of one vehicle (the first USV unless --vehicle)", "clear": "remove every buoy"}
    for op, text in helps.items():
        p = ops.add_parser(op, help=text)
        _common(p)
        p.add_argument("--vehicle", action="append", metavar="NAME", help="a vehicle (repeatable; default: all)")
        p.add_argument("--timeout", type=positive_float, default=1.5, help="mission protocol timeout in s (default: 1.5)")
        p.add_argument("--deadline", type=positive_float, default=20.0, help="seconds for the whole transfer (default: 20)")
    ops.choices["add"].add_argument("x", type=finite_float, help="x (east) in m")
    ops.choices["add"].add_argument("y", type=finite_float, help="y (north) in m")
    ops.choices["add"].add_argument("--radius-m", type=positive_float, default=None, metavar="R",
                                    help="its R_olo, the fence item's radius (default: the scenario's)")
    ops.choices["remove"].add_argument("index", type=int)
    bridge = groups.add_parser("bridge", help="the fleet for stock ground stations: MAVLink over UDP and TCP "
                                              "(docs/bridge.md)")
    _common(bridge)
    bridge.add_argument("--out", action="append", metavar="udp:HOST:PORT",
                        help="send to a ground station listening there, and answer whoever talks back "
                             "(repeatable; default: udp:127.0.0.1:14550 when no --out is given)")
    bridge.add_argument("--udp-listen", action="append", metavar="[HOST:]PORT",
                        help="a UDP port ground stations send to first (repeatable; HOST default 127.0.0.1)")
    bridge.add_argument("--tcp-listen", action="append", metavar="[HOST:]PORT",
                        help="a TCP port ground stations connect to, as SITL's 5760 (repeatable)")
    bridge.add_argument("--stream-rate-hz", type=positive_float, default=4.0,
                        help="each telemetry message's rate until a ground station sets it (default: 4)")
    bridge.add_argument("--sign-for-gcs", action="store_true",
                        help="let unsigned ground stations command a signed fleet: the bridge signs for them "
                             "(logged; default: they may only read)")
    bridge.add_argument("--gcs-signing", action=argparse.BooleanOptionalAction, default=True,
                        help="sign what goes to ground stations when the bridge has the key (default: on)")
    for action in ACTIONS:
        p = groups.add_parser(action, help=f"{action} vehicles (COMMAND_LONG, answered by COMMAND_ACK)")
        _common(p)
        p.add_argument("--vehicle", action="append", metavar="NAME", help="a vehicle (repeatable; default: all)")
        p.add_argument("--timeout", type=positive_float, default=1.0, help="seconds to wait for each ACK (default: 1)")
        p.add_argument("--retries", type=positive_int, default=3, help="sends before giving up (default: 3)")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        if args.group == "mission":
            from gcs.mission import start
            return start(args)
        if args.group == "obstacle":
            from gcs.obstacles import run as obstacles
            return obstacles(args)
        if args.group == "status":
            from gcs.status import run as status
            return status(args)
        if args.group == "view":
            from gcs.view import run as view
            return view(args)
        if args.group == "bridge":
            from gcs.bridge import run as bridge
            return bridge(args)
        from gcs.commands import run as command
        args.action = args.group
        return command(args)
    except (NoAnswer, NetworkOpenError) as exc:
        print(f"gcs: error: {exc}", file=sys.stderr)
        return EXIT_UNREACHABLE
    except (FleetError, NetworkConfigError) as exc:
        print(f"gcs: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
