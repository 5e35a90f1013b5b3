"""docker-compose for a fleet split over hosts: one compose profile per host (docs/deployment.md).

    python -m fleet.compose scenarios/case1.toml --spoke host-b=usv3,usv4 > docker-compose.split.yml
    FLEET_HUB_ADDRESS=10.0.0.1 docker compose -f docker-compose.split.yml --profile hub up      # on host A
    FLEET_HUB_ADDRESS=10.0.0.1 docker compose -f docker-compose.split.yml --profile host-b up   # on host B

The services are those of docker-compose.yml (fleet/compose.py, from the same process list), each in
the profile of the host it runs on: ``hub`` holds the hub router, the recorder (the launcher and the
physics, writing the run folder), the GCS and every process no ``--spoke`` names; each spoke holds
its own router and its processes. The hub router publishes its port on ``FLEET_HUB_ADDRESS``, the
address the spokes reach it at; a spoke's router connects to it there (``fleet-hub``, mapped to that
address by ``extra_hosts``) with the peer-router password from its compose secret, and is published
on no host port: its clients are the containers of its own profile. Each process connects to its own
host's router. Every router takes the host link's lease and retry (``--host-link``); the hub takes the
Zenoh id the spokes' access control knows it by (``--hub-of``).
"""

from __future__ import annotations

from typing import Any

from fleet import compose
from fleet.access_control import PEER_ROUTER
from fleet.options import RunOptions
from fleet.credentials import DICTIONARY_FILE, SECRETS_IN_CONTAINER, client_file_name
from scenario.errors import FleetError
from scenario.schema import Scenario

HUB_PROFILE = "hub"
HUB_HOST = "fleet-hub"  # the name a spoke's router reaches the hub router by (extra_hosts)
HUB_ADDRESS = "${FLEET_HUB_ADDRESS:?set FLEET_HUB_ADDRESS to the hub host's address}"


def spoke_router(spoke: str) -> str:
    return f"{compose.ROUTER_SERVICE}-{spoke}"


def split_compose_document(scenario_path_in_container: str, scenario: Scenario, options: RunOptions,
                           duration_s: float, spokes: dict[str, list[str]], *,
                           scenario_on_host: str | None = None) -> dict[str, Any]:
    """docker-compose.yml's document with its services in profiles: ``hub`` and one per spoke, whose
    processes ``spokes`` names."""
    single = compose.compose_document(scenario_path_in_container, scenario, options, duration_s,
                                      scenario_on_host=scenario_on_host)
    names = [name for name in single["services"] if name != compose.ROUTER_SERVICE]
    movable = [name for name in names if name != compose.RECORDER_SERVICE]  # the recorder runs the physics
    placed = [n for processes in spokes.values() for n in processes]
    for name in placed:
        if name not in movable:
            raise FleetError(f"--spoke: {name!r} is not one of the fleet's processes a spoke can run "
                             f"({', '.join(movable)}; the physics runs in the hub's recorder)")
    if len(set(placed)) < len(placed):
        raise FleetError("--spoke: a process is placed on two spokes")
    host_of = {name: spoke for spoke, processes in spokes.items() for name in processes}
    services: dict[str, Any] = {}
    hub = dict(single["services"][compose.ROUTER_SERVICE])
    hub["ports"] = [f"{HUB_ADDRESS}:{compose.ROUTER_PORT}:{compose.ROUTER_PORT}"]
    services[compose.ROUTER_SERVICE] = {"profiles": [HUB_PROFILE], **hub}
    for spoke in spokes:
        router = dict(single["services"][compose.ROUTER_SERVICE])
        router.pop("ports")
        router["command"] = [*compose.ROUTER_COMMAND, "--host-link", "--connect", f"tcp/{HUB_HOST}:{compose.ROUTER_PORT}",
                             "--peer-credentials", f"{SECRETS_IN_CONTAINER}/{client_file_name(PEER_ROUTER)}"]
        router["secrets"] = [DICTIONARY_FILE, client_file_name(PEER_ROUTER)]
        router["extra_hosts"] = [f"{HUB_HOST}:{HUB_ADDRESS}"]
        services[spoke_router(spoke)] = {"profiles": [spoke], **router}
    for name in names:
        service = dict(single["services"][name])
        spoke = host_of.get(name)
        if spoke is not None:
            router = spoke_router(spoke)
            service["command"] = [f"tcp/{router}:{compose.ROUTER_PORT}" if arg == compose.ROUTER_ENDPOINT else arg
                                  for arg in service["command"]]
            service["depends_on"] = {router: {"condition": "service_healthy"}}
        services[name] = {"profiles": [spoke or HUB_PROFILE], **service}
    secrets = dict(single["secrets"])
    secrets[client_file_name(PEER_ROUTER)] = {"file": f"{compose.SECRETS_ON_HOST}/{client_file_name(PEER_ROUTER)}"}
    return {"name": f"{single['name']}-split", "services": services, "secrets": secrets}


def render_split_compose(scenario_path_in_container: str, scenario: Scenario, options: RunOptions, duration_s: float,
                         spokes: dict[str, list[str]], *, scenario_on_host: str, command: str) -> str:
    doc = split_compose_document(scenario_path_in_container, scenario, options, duration_s, spokes,
                                 scenario_on_host=scenario_on_host)
    profiles = [HUB_PROFILE, *spokes]
    header = [
        f"# Generated by `{command}`: do not edit by hand.",
        "# docker-compose.yml's services (fleet/topology.py::fleet_processes), split over hosts: one compose",
        "# profile per host (fleet/compose_split.py, docs/deployment.md); tests/test_compose.py fails when the",
        "# committed file is not what it renders.",
        "#",
        f"# Scenario {scenario_on_host}; fleet id {options.fleet_id!r}, {duration_s!r} s, lockstep clock.",
        f"# Profiles: {', '.join(profiles)}. The hub router publishes 7447 on FLEET_HUB_ADDRESS; each spoke's router",
        f"# connects to it there as {PEER_ROUTER!r}. Every host needs the same secrets/ and docker/signing.env:",
        "#",
        f"#     {compose.SECRETS_COMMAND.format(scenario=scenario_on_host.removeprefix('./'))}",
        f"#     {compose.ROUTER_ACL_COMMAND.format(scenario=scenario_on_host.removeprefix('./'))}",
        f"#     {compose.SIGNING_KEYGEN}",
        *(f"#     FLEET_HUB_ADDRESS=10.0.0.1 docker compose -f docker-compose.split.yml --profile {p} up --build"
          + ("   # on the hub host" if p == HUB_PROFILE else f"   # on {p}") for p in profiles),
    ]
    return "\n".join(header) + "\n" + "\n".join(compose._yaml_lines(doc, 0)) + "\n"


def parse_spoke(text: str) -> tuple[str, list[str]]:
    """``host-b=usv3,usv4`` -> ("host-b", ["usv3", "usv4"])."""
    name, sep, processes = text.partition("=")
    names = [p.strip() for p in processes.split(",") if p.strip()]
    if not sep or not name or not names or not compose._PLAIN_KEY.match(name):
        raise ValueError(f"--spoke {text!r}: expected NAME=PROCESS[,PROCESS...], e.g. host-b=usv3,usv4")
    return name, names
