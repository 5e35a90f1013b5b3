"""The fleet's processes, in one place: what ``fleet up`` starts and what
docker-compose runs are both read from :func:`fleet_processes`.

:func:`view_process` is the one more child of ``fleet up --view``: the live
rerun viewer feed, ``gcs view``. It is no compose service: a viewer needs the
operator's screen or a browser port, so against compose it runs on the host,
``gcs view SCENARIO --fleet-id compose --mode client --connect tcp/127.0.0.1:7447
--config secrets/gcs-view.json5``, as ``gcs status`` does."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from fleet.access_control import GCS_VIEW
from fleet.options import RunOptions
from scenario.schema import Scenario


@dataclass(frozen=True, slots=True)
class FleetProcess:
    """One node: its name and its ``python -m`` arguments (module first)."""

    name: str
    role: str
    argv: tuple[str, ...]


def fleet_processes(scenario_path: Path | str, scenario: Scenario, options: RunOptions, duration_s: float,
                    endpoint: str, realtime: bool = False, speed: float = 1.0,
                    client_configs: Mapping[str, str] | None = None,
                    bridge: Sequence[str] | None = None, deadline_ms: float | None = None) -> list[FleetProcess]:
    """Physics, one process per vehicle, the GCS mission and, when ``bridge`` is given (its own flags,
    e.g. ``("--tcp-listen", "5760")``; () for its defaults), the bridge to stock ground stations
    (role "bridge", last), as clients of the router at ``endpoint``.

    ``client_configs`` gives a process (by name) a Zenoh ``--config`` file: its credentials
    under access control (fleet/credentials.py), so no secret is on a command line.
    ``deadline_ms`` is the physics's lockstep deadline, the vehicles' half of it, as their defaults
    are (default: those)."""
    net = ("--fleet-id", options.fleet_id, "--mode", "client", "--connect", endpoint)
    if not options.signing:
        net += ("--no-signing",)  # with signing on, each process finds the key in its environment
    clock = ("--realtime",) if realtime else ("--lockstep",)
    physics_clock = clock if deadline_ms is None else (*clock, "--deadline-ms", repr(deadline_ms))
    vehicle_clock = clock if deadline_ms is None else (*clock, "--deadline-ms", repr(deadline_ms / 2))
    path = str(scenario_path)
    links = options.links.to_argv()
    seed = ("--seed", str(options.seed))

    def config(name: str) -> tuple[str, ...]:
        return ("--config", client_configs[name]) if client_configs is not None else ()

    processes = [FleetProcess("physics", "physics", ("sim", path, "--duration", repr(duration_s), *seed,
                                                     "--speed", repr(speed), *physics_clock, *links, *net,
                                                     *config("physics")))]
    for v in scenario.vehicles:
        argv = ("vehicles", path, "--vehicle", v.name, "--gains", options.gains, "--controller", options.controller,
                "--speed", repr(speed), *seed, *vehicle_clock, *links, *net, *config(v.name))
        if not options.quantization:
            argv += ("--no-quantization",)
        processes.append(FleetProcess(v.name, v.kind, argv))
    processes.append(FleetProcess("gcs", "gcs", ("gcs", "mission", "start", path, *links, *net, *config("gcs"))))
    if bridge is not None:
        processes.append(FleetProcess("bridge", "bridge", ("gcs", "bridge", path, *bridge, *net, *config("bridge"))))
    return processes


VIEW = GCS_VIEW  # the process is named after its access-control role, as every fleet process is


def view_process(scenario_path: Path | str, options: RunOptions, endpoint: str, mode: str, grpc_port: int,
                 web_port: int, client_config: str | None = None) -> FleetProcess:
    """``gcs view`` of the fleet at ``endpoint``: ``mode`` "spawn" (a viewer on this screen) or "serve"
    (gRPC on ``grpc_port``, the web viewer on ``web_port``)."""
    argv = ("gcs", "view", str(scenario_path), f"--{mode}", "--grpc-port", str(grpc_port), "--web-port", str(web_port),
            "--fleet-id", options.fleet_id, "--mode", "client", "--connect", endpoint)
    if not options.signing:
        argv += ("--no-signing",)
    return FleetProcess(VIEW, VIEW, argv + (("--config", client_config) if client_config is not None else ()))
