"""``fleet access-control``: write a fleet's Zenoh router configuration, dictionary and client files.

    fleet access-control SCENARIO --out DIR [--fleet-id ID] [--connect EP] [--listen EP]
    fleet access-control scenarios/case1.toml --compose --out secrets     # what docker-compose.yml mounts
    fleet access-control scenarios/case1.toml --compose --print-router > docker/zenoh-router-acl.json5

The files and their modes are fleet.credentials'; ``--compose`` takes docker-compose.yml's settings
from fleet.compose.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from fleet.access_control import GCS_STATUS
from fleet.credentials import (
    CONTAINER_MODE,
    DICTIONARY_FILE,
    LOCAL_ENDPOINT,
    PRIVATE_MODE,
    SECRETS_IN_CONTAINER,
    render_router,
    write_access_control,
)
from scenario.errors import FleetError
from scenario.schema import load_scenario


def add_command(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("access-control", help="write a fleet's Zenoh router ACL, credentials and client files")
    p.add_argument("scenario", type=Path, help="scenario file (TOML), e.g. scenarios/case1.toml")
    p.add_argument("--out", type=Path, default=None, help="folder to write (created mode 0700)")
    p.add_argument("--fleet-id", default=None, help="fleet id (default: demo, or docker-compose's with --compose)")
    p.add_argument("--connect", action="append", default=None, metavar="ENDPOINT",
                   help=f"the router endpoint the clients connect to (default: {LOCAL_ENDPOINT}, "
                        "or docker-compose's router service with --compose)")
    p.add_argument("--listen", action="append", default=None, metavar="ENDPOINT",
                   help=f"where the router listens (default: {LOCAL_ENDPOINT}, or docker-compose's with --compose)")
    p.add_argument("--compose", action="store_true",
                   help="docker-compose.yml's settings: its fleet id and endpoints, the dictionary at "
                        f"{SECRETS_IN_CONTAINER}/{DICTIONARY_FILE}, files readable by the containers' user")
    p.add_argument("--print-router", action="store_true",
                   help="with --compose: print the router configuration (no secret) instead of writing files")
    p.set_defaults(handler=cmd_access_control)


def cmd_access_control(args: argparse.Namespace) -> int:
    from fleet import compose  # on use: it loads zenoh, which parsing every other fleet command does without

    scenario = load_scenario(args.scenario)
    preset = args.compose
    fleet_id = args.fleet_id or (compose.COMPOSE_FLEET_ID if preset else "demo")
    connect = args.connect or [compose.ROUTER_ENDPOINT if preset else LOCAL_ENDPOINT]
    listen = args.listen or [compose.ROUTER_LISTEN if preset else LOCAL_ENDPOINT]
    dictionary = f"{SECRETS_IN_CONTAINER}/{DICTIONARY_FILE}" if preset else None
    command = " ".join(["fleet access-control", args.scenario.as_posix(), *(["--compose"] if preset else []),
                        *([f"--fleet-id {args.fleet_id}"] if args.fleet_id else []),
                        *(f"--connect {e}" for e in args.connect or []), *(f"--listen {e}" for e in args.listen or [])])
    if args.print_router:
        if dictionary is None:
            raise FleetError("--print-router prints docker-compose's router: give --compose too "
                             "(elsewhere the router names the dictionary written with it: use --out)")
        sys.stdout.write(render_router(scenario, fleet_id, listen, dictionary, f"{command} --print-router"))
        return 0
    if args.out is None:
        raise FleetError("--out DIR is required (or --compose --print-router)")
    files = write_access_control(scenario, fleet_id, args.out, connect=connect, listen=listen,
                                 dictionary_file=dictionary, file_mode=CONTAINER_MODE if preset else PRIVATE_MODE,
                                 command=f"{command} --out {args.out.as_posix()}")
    print(f"router:      {files.router_config}")
    print(f"dictionary:  {files.dictionary}")
    print(f"clients:     {', '.join(str(p) for p in files.clients.values())}")
    host = f" --connect tcp/127.0.0.1:{compose.ROUTER_PORT}" if preset else ""  # compose's router, from the host
    print(f"e.g. gcs status {args.scenario} --fleet-id {fleet_id} --config {files.clients[GCS_STATUS]}{host}")
    return 0
