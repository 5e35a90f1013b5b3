"""docker-compose for the fleet, generated from :func:`fleet.topology.fleet_processes`.

    python -m fleet.compose scenarios/case1.toml > docker-compose.yml   # regenerate the compose file
    python -m fleet.compose --router [network flags]                    # the router service's entry point

Every fleet process of ``fleet up`` becomes one service (``fleet up --view``'s
viewer does not: fleet/topology.py says why), named after it, with
the launcher's own ``python -m`` argv as its command, a client of the
``zenoh-router`` service at ``tcp/zenoh-router:7447`` (Docker networks carry
no UDP multicast, so every endpoint is explicit); all but the physics. The
physics runs in the ``recorder`` service, a child of the launcher itself:
``fleet up --processes physics --connect tcp/zenoh-router:7447`` (the recorder's
router a spoke of the ``zenoh-router`` hub, as one host of a split fleet is,
fleet/hosts.py), which writes the run folder (metrics.json, trajectory.npz,
figures, the .rrd, fleet.tlog) into the bind mount ``./runs/compose`` as the
native ``fleet up`` does, and ends with the run's exit code (0 ok, 1 unsafe,
3 diverged, 4 incomplete). It writes as the host user whose ids
``FLEET_UID``/``FLEET_GID`` give (a ``.env`` beside the compose file), so the
folder is the operator's, not the image's uid 10001. The router runs with access
control (``docker/zenoh-router-acl.json5``, the committed one for case1's fleet;
another fleet writes its own with ``fleet access-control SCENARIO --compose
--print-router``); each service gets its own client file, with its password, as
a compose secret from ``secrets/`` (written by ``fleet access-control SCENARIO
--compose --out secrets``). ``tests/test_compose.py``
fails when the committed ``docker-compose.yml`` differs from what this module
renders, so a change to the topology must be regenerated.

Signing is on: every fleet service reads ``FLEET_SIGNING_KEY`` from the env
file ``docker/signing.env`` (kept out of git; make it with
``python -m comms.signing_key keygen docker/signing.env --env``). An env file
rather than a compose secret because compose mounts a file secret with the
host file's owner and mode, which the image's user (uid 10001) cannot read
from a 0600 file. ``--no-signing`` renders a fleet that does not sign.
"""

from __future__ import annotations

import argparse
import json
import re
import signal
import sys
import threading
from pathlib import Path, PurePosixPath
from typing import Any

import zenoh

from comms.network import (NetworkConfigError, NetworkOpenError, add_network_arguments, open_session, zenoh_config,
                           zenoh_reason)
from fleet.access_control import PHYSICS, hub_router_id
from fleet.options import RunOptions
from fleet.credentials import DICTIONARY_FILE, SECRETS_IN_CONTAINER, client_file_name
from scenario.errors import FleetError
from scenario.link_options import add_link_arguments, link_settings, settings_scenario
from scenario.schema import GAIN_SET_NAMES, Scenario, load_scenario
from fleet.hosts import host_link_settings
from fleet.topology import fleet_processes
from vehicles.velocity_loop import CONTROLLERS

ROUTER_SERVICE = "zenoh-router"
ROUTER_PORT = 7447
ROUTER_ENDPOINT = f"tcp/{ROUTER_SERVICE}:{ROUTER_PORT}"
ROUTER_LISTEN = f"tcp/0.0.0.0:{ROUTER_PORT}"
# How often the router's main thread wakes while it waits for SIGINT or SIGTERM. The kernel may hand the signal
# to any thread, zenoh's too; then only a main thread that wakes runs Python's handler (an untimed wait slept on).
SIGNAL_POLL_S = 0.2
ROUTER_CONFIG_ON_HOST = "./docker/zenoh-router-acl.json5"
ROUTER_CONFIG_IN_CONTAINER = "/fleet/zenoh-router-acl.json5"
SECRETS_ON_HOST = "./secrets"
SECRETS_COMMAND = "fleet access-control {scenario} --compose --out secrets"
ROUTER_ACL_COMMAND = f"fleet access-control {{scenario}} --compose --print-router > {ROUTER_CONFIG_ON_HOST.removeprefix('./')}"
SCENARIO_IN_CONTAINER = "/fleet/scenario.toml"
IMAGE = "uavusv-fleet:local"
COMPOSE_FLEET_ID = "compose"
SIGNING_ENV_FILE = "./docker/signing.env"
# The bridge service: SITL's TCP port on the host's loopback, and UDP to a ground station on the host
# (QGroundControl listens on 14550); Docker on Linux names the host only with this extra_hosts entry.
BRIDGE_TCP_PORT = 5760
BRIDGE_FLAGS = ("--out", "udp:host.docker.internal:14550", "--tcp-listen", f"0.0.0.0:{BRIDGE_TCP_PORT}")
HOST_GATEWAY = "host.docker.internal:host-gateway"
SIGNING_KEYGEN = f"python -m comms.signing_key keygen {SIGNING_ENV_FILE.removeprefix('./')} --env"

# The recorder: the launcher with the physics as its child (the module docstring), its own router on its loopback
RECORDER_SERVICE = "recorder"
RECORDER_LISTEN = "tcp/127.0.0.1:7447"
RUNS_ON_HOST = "./runs/compose"
RUNS_IN_CONTAINER = "/runs"
RUN_AS_HOST_USER = ("${FLEET_UID:?set FLEET_UID and FLEET_GID to your ids in .env (docs/deployment.md)}:"
                    "${FLEET_GID:?set FLEET_UID and FLEET_GID to your ids in .env (docs/deployment.md)}")
# the folder made first, as the operator: a bind mount's missing source is made by the Docker daemon, as root
HOST_USER_ENV = ("mkdir -p runs/compose && printf 'FLEET_UID=%s\\nFLEET_GID=%s\\n' \"$(id -u)\" \"$(id -g)\" "
                 "> .env")

# A vehicle or the GCS that dies (a kill: exit 137) starts again and rejoins, as `fleet up --restart-killed 3`
# does; the physics is the clock and does not (a new one would start at t = 0); neither does the router.
RESTART_KILLED = "on-failure:3"

ROUTER_COMMAND = ("python", "-m", "fleet.compose", "--router", "--config", ROUTER_CONFIG_IN_CONTAINER)


def hub_flags(fleet_id: str) -> tuple[str, ...]:
    """The router service's flags as the hub of its spokes (the recorder's router, a split fleet's hosts)."""
    return ("--host-link", "--hub-of", fleet_id)


_HEALTHCHECK = f"import socket; socket.create_connection(('127.0.0.1', {ROUTER_PORT}), 1).close()"


def compose_document(scenario_path_in_container: str, scenario: Scenario, options: RunOptions, duration_s: float,
                     router_endpoint: str = ROUTER_ENDPOINT, *, scenario_on_host: str | None = None) -> dict[str, Any]:
    """The compose document: the router service, then one service per fleet process.

    ``scenario_on_host`` is the volume's source (default: the path the scenario was loaded from).
    """
    host = _relative_source(scenario_on_host if scenario_on_host is not None else scenario.source)
    common: dict[str, Any] = {"image": IMAGE, "build": ".", "init": True, "restart": "no"}
    services: dict[str, Any] = {ROUTER_SERVICE: {
        **common,
        "command": [*ROUTER_COMMAND, *hub_flags(options.fleet_id)],  # the recorder's router is its spoke
        "volumes": [f"{ROUTER_CONFIG_ON_HOST}:{ROUTER_CONFIG_IN_CONTAINER}:ro"],
        "secrets": [DICTIONARY_FILE],
        "ports": [f"127.0.0.1:{ROUTER_PORT}:{ROUTER_PORT}"],
        "healthcheck": {"test": ["CMD", "python", "-c", _HEALTHCHECK], "interval": "1s", "timeout": "2s",
                        "retries": 30},
    }}
    processes = fleet_processes(scenario_path_in_container, scenario, options, duration_s, router_endpoint,
                                bridge=BRIDGE_FLAGS)
    credentials = {p.name: f"{SECRETS_IN_CONTAINER}/{client_file_name(p.name)}" for p in processes}
    signing = {"env_file": [SIGNING_ENV_FILE]} if options.signing else {}
    services[RECORDER_SERVICE] = {
        **common,
        "command": list(recorder_command(scenario_path_in_container, scenario, options, duration_s, router_endpoint)),
        "user": RUN_AS_HOST_USER,
        **signing,
        "depends_on": {ROUTER_SERVICE: {"condition": "service_healthy"}},
        "volumes": [f"{host}:{scenario_path_in_container}:ro", f"{RUNS_ON_HOST}:{RUNS_IN_CONTAINER}"],
        "secrets": [DICTIONARY_FILE, client_file_name(PHYSICS)],  # its own router's list of users; the physics'
        "stop_signal": "SIGINT",
    }
    for p in fleet_processes(scenario_path_in_container, scenario, options, duration_s, router_endpoint,
                             client_configs=credentials, bridge=BRIDGE_FLAGS):
        if p.role == PHYSICS:
            continue  # the recorder's child
        services[p.name] = {
            **common,
            "command": ["python", "-m", *p.argv],
            **signing,
            "depends_on": {ROUTER_SERVICE: {"condition": "service_healthy"}},
            "volumes": [f"{host}:{scenario_path_in_container}:ro"],
            "secrets": [client_file_name(p.name)],
            "stop_signal": "SIGINT",
            "restart": RESTART_KILLED,
            **({"ports": [f"127.0.0.1:{BRIDGE_TCP_PORT}:{BRIDGE_TCP_PORT}"], "extra_hosts": [HOST_GATEWAY]}
               if p.role == "bridge" else {}),
        }
    names = [DICTIONARY_FILE, *(client_file_name(p.name) for p in processes)]  # the physics' for the recorder
    return {"name": f"uavusv-fleet-{scenario.name}", "services": services,
            "secrets": {name: {"file": f"{SECRETS_ON_HOST}/{name}"} for name in names}}


def recorder_command(scenario_path_in_container: str, scenario: Scenario, options: RunOptions, duration_s: float,
                     router_endpoint: str = ROUTER_ENDPOINT) -> tuple[str, ...]:
    """The recorder service's command: ``fleet up`` starting the physics only, its router a spoke of the hub at
    ``router_endpoint``, with the compose secrets as shared credentials, writing ``/runs/<scenario>``."""
    argv = ("fleet", "up", scenario_path_in_container, "--out", f"{RUNS_IN_CONTAINER}/{scenario.name}",
            "--duration", repr(duration_s), "--gains", options.gains, "--controller", options.controller,
            "--seed", str(options.seed), *options.links.to_argv(), "--lockstep", "--fleet-id", options.fleet_id,
            "--processes", PHYSICS, "--listen", RECORDER_LISTEN, "--connect", router_endpoint,
            "--credentials", SECRETS_IN_CONTAINER)
    if not options.quantization:
        argv += ("--no-quantization",)
    return argv if options.signing else (*argv, "--no-signing")


def render_compose(scenario_path_in_container: str, scenario: Scenario, options: RunOptions, duration_s: float,
                   router_endpoint: str = ROUTER_ENDPOINT, *, scenario_on_host: str | None = None,
                   command: str | None = None) -> str:
    """The compose document as YAML text, under a header naming the command that generated it."""
    doc = compose_document(scenario_path_in_container, scenario, options, duration_s, router_endpoint,
                           scenario_on_host=scenario_on_host)
    host = _relative_source(scenario_on_host if scenario_on_host is not None else scenario.source)
    command = command or f"python -m fleet.compose {host.removeprefix('./')} > docker-compose.yml"
    header = [
        f"# Generated by `{command}`: do not edit by hand.",
        "# It is built from fleet/topology.py::fleet_processes, the process list `fleet up` starts, and",
        "# tests/test_compose.py fails when the committed file is not what it renders: regenerate after",
        "# changing the topology.",
        "#",
        f"# Scenario {host}, mounted read-only at {scenario_path_in_container}; fleet id {options.fleet_id!r},",
        f"# {duration_s!r} s, gains {options.gains}, controller {options.controller}, quantization "
        f"{'on' if options.quantization else 'off'}, seed {options.seed}, lockstep clock.",
        "# Docker networks carry no UDP multicast: multicast scouting is off and every client connects",
        f"# to {ROUTER_ENDPOINT} explicitly (the router also listens on 127.0.0.1:{ROUTER_PORT} of the host).",
        f"# Access control ({ROUTER_CONFIG_ON_HOST.removeprefix('./')}, docs/security.md): the router admits only the",
        "# fleet's users and lets each put and subscribe only on its own keys; each service reads its password",
        f"# from its compose secret. Write them first (into {SECRETS_ON_HOST.removeprefix('./')}/, which git ignores),",
        "# and the router's list of users, which is this fleet's (the committed one is case1's):",
        "#",
        f"#     {SECRETS_COMMAND.format(scenario=host.removeprefix('./'))}",
        f"#     {ROUTER_ACL_COMMAND.format(scenario=host.removeprefix('./'))}",
        "# The recorder service is the launcher with the physics as its child: it writes the run folder into",
        f"# {RUNS_ON_HOST.removeprefix('./')}/{scenario.name} as the host user FLEET_UID:FLEET_GID of .env, as `fleet up --out` does:",
        "#",
        f"#     {HOST_USER_ENV}",
        f"# The bridge service serves stock ground stations (docs/bridge.md): MAVProxy on tcp:127.0.0.1:{BRIDGE_TCP_PORT},",
        "# QGroundControl on the host's UDP 14550.",
        *_signing_header(options.signing),
        f"#     docker compose up --build --exit-code-from {RECORDER_SERVICE}   # ends with the run; exits with its verdict",
    ]
    return "\n".join(header) + "\n" + "\n".join(_yaml_lines(doc, 0)) + "\n"


def _signing_header(signing: bool) -> list[str]:
    """The header's lines on signing, down to the commands that start the fleet."""
    if not signing:
        return ["# MAVLink 2 signing off (--no-signing): frames go unsigned and are read unchecked.", "#"]
    return [f"# MAVLink 2 signing on: every fleet service reads FLEET_SIGNING_KEY from {SIGNING_ENV_FILE} "
            "(git ignores it);",
            f"# make it once with `{SIGNING_KEYGEN}`; tools on the host need the same key.",
            "#",
            f"#     {SIGNING_KEYGEN}"]


# -- a YAML writer for this document: block mappings and sequences, JSON scalars -----

_PLAIN_KEY = re.compile(r"^[A-Za-z_][A-Za-z0-9_.-]*$")


def _yaml_lines(value: Any, indent: int) -> list[str]:
    pad = " " * indent
    lines: list[str] = []
    if isinstance(value, dict):
        for key, item in value.items():
            if not isinstance(key, str) or not _PLAIN_KEY.match(key):
                raise ValueError(f"compose key {key!r}: not a plain YAML key")
            if isinstance(item, (dict, list)) and item:
                lines += [f"{pad}{key}:", *_yaml_lines(item, indent + 2)]
            else:
                lines.append(f"{pad}{key}: {_scalar(item)}")
    elif isinstance(value, list):
        for item in value:
            if isinstance(item, (dict, list)):
                raise ValueError("compose document: nested sequences are not written")
            lines.append(f"{pad}- {_scalar(item)}")
    else:
        raise ValueError(f"compose document: a {type(value).__name__} is not a block")
    return lines


def _scalar(value: Any) -> str:
    """JSON text, which YAML reads as the same value (strings always double-quoted)."""
    if value is None or isinstance(value, (bool, int, float, str)) or value in ({}, []):
        return json.dumps(value)
    raise ValueError(f"compose document: cannot write {value!r}")


def _relative_source(path: str) -> str:
    """A volume source relative to the compose file (the repository root), as ``./...``."""
    p = Path(path)
    if p.is_absolute():
        try:
            p = p.resolve().relative_to(Path.cwd().resolve())
        except ValueError:
            return p.as_posix()
    text = PurePosixPath(p.as_posix()).as_posix()
    return text if text.startswith(("./", "../")) else f"./{text}"


# -- the router service ---------------------------------------------------------

def router_main(argv: list[str] | None = None) -> int:
    """A Zenoh router until SIGINT or SIGTERM: listens on tcp/0.0.0.0:7447 unless told otherwise."""
    parser = argparse.ArgumentParser(prog="python -m fleet.compose --router",
                                     description="The fleet's Zenoh router (multicast scouting off by default).")
    add_network_arguments(parser, signing=False)
    split = parser.add_argument_group("a fleet split over hosts (docs/deployment.md)")
    split.add_argument("--host-link", action="store_true",
                       help="the lease and connect retry of a router that links hosts (fleet/hosts.py)")
    split.add_argument("--hub-of", metavar="FLEET_ID", default=None,
                       help="this router is that fleet's hub: it takes the Zenoh id its spokes' access control "
                            "knows it by")
    split.add_argument("--peer-credentials", metavar="FILE", default=None,
                       help="a spoke's router: the peer-router client file whose user and password it opens its "
                            "session to the hub with")
    args = parser.parse_args(argv)
    if args.mode not in (None, "router"):
        parser.error(f"--mode {args.mode}: the router runs in router mode")
    args.mode = "router"
    if args.listen is None and args.config is None:
        args.listen = [ROUTER_LISTEN]
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    try:
        config = zenoh_config(args)
        split_router(config, args.host_link, args.hub_of, args.peer_credentials)
        session = open_session(config)
    except (NetworkConfigError, NetworkOpenError) as exc:
        print(f"zenoh-router: error: {exc}", file=sys.stderr)
        return 2
    try:
        print(f"zenoh-router: listening on {config.get_json('listen/endpoints')}", file=sys.stderr, flush=True)
        while not stop.wait(SIGNAL_POLL_S):
            pass
    finally:
        session.close()
    print("zenoh-router: stopped", file=sys.stderr, flush=True)
    return 0


def split_router(config: zenoh.Config, host_link: bool, hub_of: str | None, peer_credentials: str | None) -> None:
    """The router entry point's settings for a fleet over hosts (fleet/hosts.py): the host link's lease and
    retry, the hub's Zenoh id, a spoke's user and password from its peer-router client file."""
    if host_link:
        host_link_settings(config)
    if hub_of is not None:
        config.insert_json5("id", json.dumps(hub_router_id(hub_of)))
    if peer_credentials is not None:
        try:
            auth = json.loads(zenoh.Config.from_file(peer_credentials).get_json("transport/auth/usrpwd"))
        except zenoh.ZError as exc:
            raise NetworkConfigError(f"--peer-credentials {peer_credentials!r}: {zenoh_reason(exc)}") from None
        if not auth.get("user") or not auth.get("password"):
            raise NetworkConfigError(f"--peer-credentials {peer_credentials!r}: no user and password in it")
        config.insert_json5("transport/auth/usrpwd/user", json.dumps(auth["user"]))
        config.insert_json5("transport/auth/usrpwd/password", json.dumps(auth["password"]))


# -- the command line -----------------------------------------------------------

def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if "--router" in argv:
        argv.remove("--router")
        return router_main(argv)
    p = argparse.ArgumentParser(prog="python -m fleet.compose",
                                description="Print the fleet's docker-compose.yml for a scenario.")
    p.add_argument("scenario", help="scenario file on the host, relative to the repository root")
    p.add_argument("--duration", type=float, default=None, metavar="S", help="sim seconds (default: the scenario's)")
    p.add_argument("--gains", choices=GAIN_SET_NAMES, default="default")
    p.add_argument("--controller", choices=CONTROLLERS, default="proposed")
    p.add_argument("--no-quantization", action="store_true")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--fleet-id", default=COMPOSE_FLEET_ID)
    p.add_argument("--signing", action=argparse.BooleanOptionalAction, default=True,
                   help=f"MAVLink 2 signing, key from {SIGNING_ENV_FILE} (default: on)")
    p.add_argument("--spoke", action="append", default=[], metavar="NAME=PROCESSES",
                   help="a host of a split fleet and the processes it runs, e.g. host-b=usv3,usv4 (repeatable): "
                        "print docker-compose.split.yml, one profile per host (fleet/compose_split.py)")
    add_link_arguments(p)
    args = p.parse_args(argv)
    links = link_settings(args)
    try:
        scenario = settings_scenario(load_scenario(args.scenario), links)
    except FleetError as exc:
        print(f"fleet.compose: error: {exc}", file=sys.stderr)
        return 2
    options = RunOptions(gains=args.gains, controller=args.controller, quantization=not args.no_quantization,
                         seed=args.seed, fleet_id=args.fleet_id, signing=args.signing, links=links)
    duration_s = scenario.time.duration_s if args.duration is None else args.duration
    link_keys = {"profile", "loss", "burst", "latency_ms", "jitter_ms", "bandwidth_bps", "link_streams", "outage",
                 "spoke"}
    given = [("--no-" if v is False else "--") + k.replace("_", "-") + ("" if isinstance(v, bool) else f" {v}")
             for k, v in vars(args).items() if k != "scenario" and k not in link_keys and v != p.get_default(k)]
    if args.spoke:
        from fleet.compose_split import parse_spoke, render_split_compose

        try:
            spokes = dict(parse_spoke(text) for text in args.spoke)
            command = " ".join(["python -m fleet.compose", args.scenario, *given, *links.to_argv(),
                                *(f"--spoke {text}" for text in args.spoke), "> docker-compose.split.yml"])
            sys.stdout.write(render_split_compose(SCENARIO_IN_CONTAINER, scenario, options, duration_s, spokes,
                                                  scenario_on_host=args.scenario, command=command))
        except (ValueError, FleetError) as exc:
            print(f"fleet.compose: error: {exc}", file=sys.stderr)
            return 2
        return 0
    command = " ".join(["python -m fleet.compose", args.scenario, *given, *links.to_argv(), "> docker-compose.yml"])
    sys.stdout.write(render_compose(SCENARIO_IN_CONTAINER, scenario, options, duration_s,
                                    scenario_on_host=args.scenario, command=command))
    return 0


if __name__ == "__main__":
    sys.exit(main())
