"""``gcs view``'s command line and the keys it reads: what the ``gcs`` parser and the launcher's access control
need of it, without the viewer's own imports (numpy, rerun), which only ``gcs view`` itself loads
(:mod:`gcs.view`)."""

from __future__ import annotations

import argparse
from pathlib import Path

from comms import cli, keys

DEFAULT_GRPC_PORT = 9876  # rerun's own defaults
DEFAULT_WEB_PORT = 9090


def view_subscriptions(fleet_id: str) -> list[str]:
    """The key expressions ``gcs view`` subscribes with (``*/fence`` includes the GCS's ``all/fence``)."""
    return [keys.every_vehicle(fleet_id, keys.STATE), keys.every_vehicle(fleet_id, keys.TELEMETRY),
            keys.every_vehicle(fleet_id, keys.POSITION), keys.fleet_key(fleet_id, keys.LEADER),
            keys.every_vehicle(fleet_id, keys.FENCE)]


def add_parser(groups: argparse._SubParsersAction, common) -> None:
    """The ``view`` sub-command; ``common`` adds the scenario, --fleet-id and the network flags."""
    p = groups.add_parser("view", help="the fleet in the rerun viewer, live (spawned, served or saved)")
    common(p)
    out = p.add_argument_group("viewer")
    where = out.add_mutually_exclusive_group()
    where.add_argument("--spawn", action="store_true",
                       help="a native viewer on this machine, or the one listening on --grpc-port (the default)")
    where.add_argument("--serve", action="store_true",
                       help="serve gRPC on --grpc-port and the web viewer on --web-port")
    out.add_argument("--save", type=Path, metavar="FILE", help="also (or only) write the recording to FILE (.rrd)")
    out.add_argument("--grpc-port", type=_port, default=DEFAULT_GRPC_PORT,
                     help="the viewer's (--spawn) or the server's (--serve) gRPC port (default: %(default)s)")
    out.add_argument("--web-port", type=_port, default=DEFAULT_WEB_PORT,
                     help="--serve: the web viewer's HTTP port (default: %(default)s)")
    out.add_argument("--bind", default="127.0.0.1", metavar="IP",
                     help="--serve: the address the gRPC server listens on (default: %(default)s)")


def _port(text: str) -> int:
    port = cli.positive_int(text)
    if port > 65535:
        raise argparse.ArgumentTypeError(f"{text!r} is not a TCP port (1..65535)")
    return port


def outputs_of(args: argparse.Namespace):
    """The ViewerOutputs the flags ask for: a spawned viewer unless --serve, or --save alone, says otherwise."""
    from gcs.report.rerun_sinks import ViewerOutputs

    spawn = args.spawn or not (args.serve or args.save is not None)
    return ViewerOutputs(spawn=spawn, serve=args.serve, save=args.save, grpc_port=args.grpc_port,
                         web_port=args.web_port, bind=args.bind)
