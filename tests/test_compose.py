"""docker-compose.yml against the native launcher: both come from fleet.topology.fleet_processes.

No Docker engine is needed: the committed file is compared with what
fleet.compose renders, its services with the launcher's argv, and the router
entry point runs as a subprocess on 127.0.0.1 (multicast scouting off). Every
wait is on a condition with a timeout.
"""

from __future__ import annotations

import argparse
import contextlib
import ctypes
import json
import os
import platform
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import pytest
import zenoh

from comms.network import NetworkOpenError, add_network_arguments, open_session, zenoh_config
from fleet import cli as fleet_cli
from comms.signing_key import SigningKey, write_key_file
from comms.ports import free_port
from fleet import compose
from fleet.credentials import SECRETS_IN_CONTAINER
from fleet.options import RunOptions
from scenario.schema import Scenario, load_scenario
from fleet.topology import fleet_processes
from helpers import router_process

pytestmark = pytest.mark.timeout(60)

REPO_ROOT = Path(__file__).resolve().parent.parent
COMPOSE_FILE = REPO_ROOT / "docker-compose.yml"
SCENARIO_ON_HOST = "scenarios/case1.toml"
REGENERATE = f"python -m fleet.compose {SCENARIO_ON_HOST} > docker-compose.yml"
NETWORK_FLAGS = {"--mode": 1, "--connect": 1, "--listen": 1, "--config": 1,
                 "--multicast-scouting": 0, "--no-multicast-scouting": 0}
WAIT_S = 15.0


@pytest.fixture(scope="module")
def scenario() -> Scenario:
    return load_scenario(REPO_ROOT / SCENARIO_ON_HOST)


@pytest.fixture(scope="module")
def options() -> RunOptions:
    return RunOptions(fleet_id=compose.COMPOSE_FLEET_ID)


@pytest.fixture(scope="module")
def document(scenario: Scenario, options: RunOptions) -> dict[str, Any]:
    return compose.compose_document(compose.SCENARIO_IN_CONTAINER, scenario, options, scenario.time.duration_s,
                                    scenario_on_host=SCENARIO_ON_HOST)


def parse_generated_yaml(text: str) -> Any:
    """Read the subset fleet.compose writes: 2-space block mappings and sequences of JSON scalars."""
    root: dict[str, Any] = {}
    stack: list[tuple[int, Any]] = [(0, root)]
    pending: tuple[int, dict[str, Any], str] | None = None  # a "key:" whose block comes next
    for line in text.splitlines():
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        indent = len(line) - len(line.lstrip(" "))
        body = line.strip()
        if pending is not None:
            p_indent, parent, key = pending
            assert indent > p_indent, f"empty block under {key!r}"
            parent[key] = [] if body.startswith("- ") else {}
            stack.append((indent, parent[key]))
            pending = None
        while stack[-1][0] > indent:
            stack.pop()
        level, container = stack[-1]
        assert level == indent, f"bad indentation: {line!r}"
        if body.startswith("- "):
            container.append(json.loads(body[2:]))
        else:
            key, _, value = body.partition(":")
            if value.strip():
                container[key] = json.loads(value)
            else:
                pending = (indent, container, key)
    assert pending is None, "block key without a block at the end"
    return root


def strip_network(argv: list[str] | tuple[str, ...]) -> list[str]:
    out, skip = [], 0
    for arg in argv:
        if skip:
            skip -= 1
        elif arg in NETWORK_FLAGS:
            skip = NETWORK_FLAGS[arg]
        else:
            out.append(arg)
    return out


def network_config(service: dict[str, Any], secrets: dict[str, Path]) -> zenoh.Config:
    """The Zenoh configuration a service's command builds, with its --config file read from the host:
    a volume's source, or a compose secret (mounted at /run/secrets/<name>) from ``secrets``."""
    parser = argparse.ArgumentParser()
    add_network_arguments(parser)
    args, _ = parser.parse_known_args(service["command"])
    if args.config is not None:
        mounts = {v.split(":")[1]: REPO_ROOT / v.split(":")[0] for v in service["volumes"]}
        mounts.update({f"{SECRETS_IN_CONTAINER}/{name}": secrets[name] for name in service.get("secrets", [])})
        args.config = str(mounts[args.config])
    return zenoh_config(args)


def get(config: zenoh.Config, key: str) -> Any:
    return json.loads(config.get_json(key))


# -- (1) the committed file is what the topology renders -------------------------

def test_committed_compose_file_is_regenerated(scenario: Scenario, options: RunOptions) -> None:
    expected = compose.render_compose(compose.SCENARIO_IN_CONTAINER, scenario, options, scenario.time.duration_s,
                                      scenario_on_host=SCENARIO_ON_HOST)
    committed = COMPOSE_FILE.read_text(encoding="utf-8") if COMPOSE_FILE.exists() else ""
    assert committed == expected, f"docker-compose.yml is stale: regenerate it with `{REGENERATE}`"


def test_cli_prints_the_committed_file(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.chdir(REPO_ROOT)
    assert compose.main([SCENARIO_ON_HOST]) == 0
    assert capsys.readouterr().out == COMPOSE_FILE.read_text(encoding="utf-8"), f"regenerate with `{REGENERATE}`"


def test_yaml_text_means_the_document(document: dict[str, Any]) -> None:
    assert parse_generated_yaml(COMPOSE_FILE.read_text(encoding="utf-8")) == document


def test_pyyaml_reads_the_document(document: dict[str, Any]) -> None:
    yaml = pytest.importorskip("yaml", reason="PyYAML is not installed (the subset reader test still runs)")
    assert yaml.safe_load(COMPOSE_FILE.read_text(encoding="utf-8")) == document


# -- (2) compose runs what the launcher runs ------------------------------------

def test_one_service_per_fleet_process_plus_router(document: dict[str, Any], scenario: Scenario,
                                                   options: RunOptions) -> None:
    """The launcher's processes with the bridge (fleet up --bridge, with the compose bridge's flags), the physics
    as the recorder's child."""
    names = [p.name for p in fleet_processes(SCENARIO_ON_HOST, scenario, options, 1.0, "tcp/127.0.0.1:7447",
                                             bridge=compose.BRIDGE_FLAGS)]
    assert names[0] == "physics" and names[-1] == "bridge"
    assert list(document["services"]) == [compose.ROUTER_SERVICE, compose.RECORDER_SERVICE, *names[1:]]


def test_commands_equal_the_launchers_argv(document: dict[str, Any], scenario: Scenario, options: RunOptions) -> None:
    duration_s = scenario.time.duration_s
    native = fleet_processes(Path(SCENARIO_ON_HOST), scenario, options, duration_s, "tcp/127.0.0.1:41234",
                             bridge=compose.BRIDGE_FLAGS)
    for process in native[1:]:  # the physics is the recorder's: the next test
        service = document["services"][process.name]
        [volume] = service["volumes"]
        source, target, *mode = volume.split(":")
        assert (Path(source), mode) == (Path(SCENARIO_ON_HOST), ["ro"]), f"{process.name}: {volume}"
        # What `fleet up` runs is `sys.executable -m <argv>`; the container's python is `python`.
        launched = [SCENARIO_ON_HOST if arg == str(Path(SCENARIO_ON_HOST)) else arg for arg in process.argv]
        in_container = [SCENARIO_ON_HOST if arg == target else arg for arg in service["command"]]
        assert in_container[:2] == ["python", "-m"]
        assert strip_network(in_container[2:]) == strip_network(launched), process.name


def test_the_recorder_is_fleet_up_running_the_physics_as_a_spoke_of_the_router(document: dict[str, Any],
                                                                               scenario: Scenario) -> None:
    """`fleet up` as fleet's own parser reads the command: the physics only, the run's settings, its router a
    spoke of the router service, the compose secrets as shared credentials, the run folder in the runs volume
    (written as the host user of .env), no restart (a new physics would start at t = 0)."""
    recorder = document["services"][compose.RECORDER_SERVICE]
    assert recorder["command"][:2] == ["fleet", "up"]
    args = fleet_cli.build_parser().parse_args(recorder["command"][1:])
    assert args.processes == ["physics"] and args.connect == [compose.ROUTER_ENDPOINT]
    assert args.credentials == Path(SECRETS_IN_CONTAINER) and args.listen == compose.RECORDER_LISTEN
    assert (args.fleet_id, args.gains, args.controller, args.seed) == (compose.COMPOSE_FLEET_ID, "default", "proposed", 0)
    assert args.duration == scenario.time.duration_s and not args.realtime and args.signing and not args.no_figures
    assert args.out == Path(compose.RUNS_IN_CONTAINER) / scenario.name
    assert recorder["volumes"] == [f"./{SCENARIO_ON_HOST}:{compose.SCENARIO_IN_CONTAINER}:ro",
                                   f"{compose.RUNS_ON_HOST}:{compose.RUNS_IN_CONTAINER}"]
    assert recorder["user"].startswith("${FLEET_UID:?") and ":${FLEET_GID:?" in recorder["user"]
    assert recorder["restart"] == "no" and recorder["stop_signal"] == "SIGINT"
    assert recorder["depends_on"] == {compose.ROUTER_SERVICE: {"condition": "service_healthy"}}
    router = document["services"][compose.ROUTER_SERVICE]["command"]
    assert router[-3:] == ["--host-link", "--hub-of", compose.COMPOSE_FLEET_ID]  # the id the spoke's rules name
    for ignored in (".env", "runs/compose/case1/metrics.json"):
        assert subprocess.run(["git", "check-ignore", "-q", ignored], cwd=REPO_ROOT).returncode == 0, ignored


@pytest.fixture(scope="module")
def compose_secrets(tmp_path_factory: pytest.TempPathFactory, document: dict[str, Any]) -> dict[str, Path]:
    """What `fleet access-control ... --compose --out secrets` writes, by compose secret name."""
    folder = tmp_path_factory.mktemp("secrets")
    assert fleet_cli.main(["access-control", str(REPO_ROOT / SCENARIO_ON_HOST), "--compose", "--out", str(folder)]) == 0
    return {name: folder / Path(entry["file"]).name for name, entry in document["secrets"].items()}


def test_clients_connect_to_the_router_explicitly(document: dict[str, Any], compose_secrets: dict[str, Path]) -> None:
    services = document["services"]
    router = services[compose.ROUTER_SERVICE]
    router_config = network_config(router, compose_secrets)
    assert get(router_config, "mode") == "router"
    listen_ports = {e.rsplit(":", 1)[1] for e in get(router_config, "listen/endpoints")}
    assert get(router_config, "scouting/multicast/enabled") is False
    assert any(f", {port})" in router["healthcheck"]["test"][-1] for port in listen_ports)
    for name, service in services.items():
        restarts = name not in (compose.ROUTER_SERVICE, compose.RECORDER_SERVICE)  # a killed vehicle or GCS comes back
        assert service["restart"] == ("on-failure:3" if restarts else "no") and service["init"] is True
        if name in (compose.ROUTER_SERVICE, compose.RECORDER_SERVICE):  # the recorder's router: the test above
            continue
        config = network_config(service, compose_secrets)
        assert get(config, "mode") == "client", name
        assert get(config, "transport/auth/usrpwd/user") == name, name  # its own credentials, from its secret
        [endpoint] = get(config, "connect/endpoints")
        proto, host_port = endpoint.split("/", 1)
        host, port = host_port.rsplit(":", 1)
        assert (proto, host) == ("tcp", compose.ROUTER_SERVICE) and port in listen_ports, name
        assert get(config, "scouting/multicast/enabled") is False, name
        assert service["depends_on"] == {compose.ROUTER_SERVICE: {"condition": "service_healthy"}}, name
        assert service["stop_signal"] == "SIGINT", name
        assert all(v.endswith(":ro") for v in service["volumes"]), name
    assert not any("--multicast-scouting" in s["command"] for s in services.values())


def test_each_service_reads_only_its_own_secret(document: dict[str, Any], compose_secrets: dict[str, Path]) -> None:
    """The router gets the password dictionary, every fleet service its own client file, all from ./secrets/."""
    services = document["services"]
    assert services[compose.ROUTER_SERVICE]["secrets"] == ["credentials.txt"]
    # the recorder's router checks its physics' password (the dictionary), and starts it with its client file
    assert services[compose.RECORDER_SERVICE]["secrets"] == ["credentials.txt", "physics.json5"]
    for name, service in services.items():
        if name not in (compose.ROUTER_SERVICE, compose.RECORDER_SERVICE):
            assert service["secrets"] == [f"{name}.json5"], name
    assert set(document["secrets"]) == {s for service in services.values() for s in service["secrets"]}
    assert all(entry == {"file": f"./secrets/{name}"} for name, entry in document["secrets"].items())
    router = network_config(services[compose.ROUTER_SERVICE], compose_secrets)
    assert get(router, "transport/auth/usrpwd/dictionary_file") == f"{SECRETS_IN_CONTAINER}/credentials.txt"
    assert get(router, "access_control/enabled") is True
    assert get(router, "access_control/default_permission") == "deny"
    users = {line.split(":", 1)[0] for line in compose_secrets["credentials.txt"].read_text().splitlines()}
    assert set(services) - {compose.ROUTER_SERVICE, compose.RECORDER_SERVICE} | {"physics"} <= users
def test_fleet_services_sign_with_the_key_of_the_env_file(document: dict[str, Any], scenario: Scenario) -> None:
    """Signing on: each fleet service reads FLEET_SIGNING_KEY from the git-ignored env file, and no command
    line holds a key; --no-signing renders commands that say so and no env file."""
    ignored = subprocess.run(["git", "check-ignore", "-q", compose.SIGNING_ENV_FILE], cwd=REPO_ROOT)
    assert ignored.returncode == 0, f"{compose.SIGNING_ENV_FILE} must be git-ignored"
    fleet = {n: s for n, s in document["services"].items() if n != compose.ROUTER_SERVICE}
    for name, service in fleet.items():
        assert service["env_file"] == [compose.SIGNING_ENV_FILE], name
        assert not any("signing" in arg for arg in service["command"]), name
    assert "env_file" not in document["services"][compose.ROUTER_SERVICE]
    unsigned = compose.compose_document(compose.SCENARIO_IN_CONTAINER, scenario,
                                        RunOptions(fleet_id=compose.COMPOSE_FLEET_ID, signing=False), 1.0,
                                        scenario_on_host=SCENARIO_ON_HOST)
    for name, service in unsigned["services"].items():
        assert "env_file" not in service, name
        assert ("--no-signing" in service["command"]) == (name != compose.ROUTER_SERVICE), name


# -- (3) the router entry point -------------------------------------------------


@pytest.mark.parametrize("stop_signal", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_router_starts_relays_and_stops_on_signal(stop_signal: signal.Signals) -> None:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    with router_process("--listen", endpoint) as (router, said):
        assert endpoint in said, said
        client_args = argparse.Namespace(mode="client", connect=[endpoint])
        with open_session(zenoh_config(client_args)) as a, open_session(zenoh_config(client_args)) as b:
            heard = threading.Event()
            sub = b.declare_subscriber("compose/test", lambda sample: heard.set())
            deadline = time.monotonic() + WAIT_S
            while not heard.is_set() and time.monotonic() < deadline:
                a.put("compose/test", b"ping")  # again until b's subscription has reached the router
                heard.wait(0.1)
            sub.undeclare()
            assert heard.is_set(), "no sample relayed through the router"
        router.send_signal(stop_signal)
        assert router.wait(timeout=WAIT_S) == 0
        assert "stopped" in router.stderr.read()


_TGKILL = {"x86_64": 234, "aarch64": 131}  # the tgkill syscall's number (Linux), to signal one thread


def _signal_thread(pid: int, tid: int, sig: signal.Signals) -> None:
    """Send ``sig`` to thread ``tid`` of process ``pid`` only (tgkill), as the kernel may pick that thread
    for a signal sent to the process."""
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.syscall(_TGKILL[platform.machine()], pid, tid, int(sig)) != 0:
        raise OSError(ctypes.get_errno(), f"tgkill({pid}, {tid}, {sig.name})")


@pytest.mark.skipif(not sys.platform.startswith("linux") or platform.machine() not in _TGKILL,
                    reason="tgkill by syscall number: Linux on x86_64 or aarch64")
def test_the_router_stops_when_a_signal_lands_on_one_of_zenohs_threads() -> None:
    """SIGTERM taken by a thread other than the main one (docker stop's signal goes to the process; the
    kernel may give it to any thread that does not block it, and zenoh's do not): the router still stops,
    exit 0, within WAIT_S. Its main thread used to wait on its stop event without a timeout, and never
    woke to run Python's handler (it hung here every time; a CI run under load once hung on a plain
    SIGTERM)."""
    with router_process("--listen", f"tcp/127.0.0.1:{free_port()}") as (router, _):
        others = sorted(int(t) for t in os.listdir(f"/proc/{router.pid}/task") if int(t) != router.pid)
        assert others, "the router runs no thread but its main one"
        _signal_thread(router.pid, others[0], signal.SIGTERM)
        assert router.wait(timeout=WAIT_S) == 0
        assert "stopped" in router.stderr.read()


# -- (4) docker compose's own check, where it can run ---------------------------

def test_docker_compose_config_accepts_the_file() -> None:
    docker = shutil.which("docker")
    if docker is None:
        pytest.skip("no docker client on this machine")
    version = subprocess.run([docker, "compose", "version"], capture_output=True, text=True, timeout=30)
    if version.returncode != 0:
        reason = (version.stderr.strip().splitlines() or [f"exit {version.returncode}"])[0]
        pytest.skip(f"the docker compose plugin is not installed ({reason})")
    env_file = REPO_ROOT / compose.SIGNING_ENV_FILE
    made = not env_file.exists()  # compose reads the env file: a throwaway key for the check
    if made:
        write_key_file(env_file, SigningKey.generate(), as_env=True)
    try:
        check = subprocess.run([docker, "compose", "-f", str(COMPOSE_FILE), "config", "-q"], cwd=REPO_ROOT,
                               capture_output=True, text=True, timeout=60,
                               env={**os.environ, "FLEET_UID": str(os.getuid()), "FLEET_GID": str(os.getgid())})
    finally:
        if made:
            env_file.unlink()
    assert check.returncode == 0, check.stderr


def test_the_image_copies_every_package_the_project_installs():
    """The Dockerfile COPYs each top-level package pyproject.toml installs (a package left out builds an image
    whose every service fails at its first import)."""
    import tomllib

    include = tomllib.loads((REPO_ROOT / "pyproject.toml").read_text(encoding="utf-8"))["tool"]["setuptools"]["packages"]["find"]["include"]
    packages = {p.rstrip("*") for p in include}
    copied = {line.split()[1] for line in (REPO_ROOT / "Dockerfile").read_text(encoding="utf-8").splitlines()
              if line.startswith("COPY ") and len(line.split()) == 3}
    assert packages <= copied, f"not copied into the image: {sorted(packages - copied)}"


# -- (5) the split deployment: docker-compose.split.yml, one profile per host -------

SPLIT_FILE = REPO_ROOT / "docker-compose.split.yml"
SPOKES = {"host-b": ["usv3", "usv4"]}
REGENERATE_SPLIT = f"python -m fleet.compose {SCENARIO_ON_HOST} --spoke host-b=usv3,usv4 > docker-compose.split.yml"


@pytest.fixture(scope="module")
def split_document(scenario: Scenario, options: RunOptions) -> dict[str, Any]:
    from fleet.compose_split import split_compose_document

    return split_compose_document(compose.SCENARIO_IN_CONTAINER, scenario, options, scenario.time.duration_s, SPOKES,
                                  scenario_on_host=SCENARIO_ON_HOST)


def test_committed_split_file_is_regenerated(monkeypatch: pytest.MonkeyPatch,
                                             capsys: pytest.CaptureFixture[str], split_document) -> None:
    monkeypatch.chdir(REPO_ROOT)
    assert compose.main([SCENARIO_ON_HOST, "--spoke", "host-b=usv3,usv4"]) == 0
    committed = SPLIT_FILE.read_text(encoding="utf-8") if SPLIT_FILE.exists() else ""
    assert capsys.readouterr().out == committed, f"docker-compose.split.yml is stale: `{REGENERATE_SPLIT}`"
    assert parse_generated_yaml(committed) == split_document


def test_each_host_profile_runs_its_share_through_its_own_router(split_document, document) -> None:
    """The hub profile: the hub router and every process no spoke names; host-b: its router, usv3 and usv4.
    Each service is docker-compose.yml's but for its profile and, on a spoke, the router it connects to."""
    from fleet.compose_split import HUB_HOST, HUB_PROFILE

    services = split_document["services"]
    profile = {name: s["profiles"] for name, s in services.items()}
    spoke_router = f"{compose.ROUTER_SERVICE}-host-b"
    assert {n for n, p in profile.items() if p == ["host-b"]} == {spoke_router, "usv3", "usv4"}
    assert {n for n, p in profile.items() if p == [HUB_PROFILE]} == set(document["services"]) - {"usv3", "usv4"}
    for name, single in document["services"].items():
        if name == compose.ROUTER_SERVICE:
            continue
        service = {k: v for k, v in services[name].items() if k != "profiles"}
        if name in SPOKES["host-b"]:
            connect = service["command"][service["command"].index("--connect") + 1]
            assert connect == f"tcp/{spoke_router}:{compose.ROUTER_PORT}", name
            assert service["depends_on"] == {spoke_router: {"condition": "service_healthy"}}, name
            assert strip_network(service["command"]) == strip_network(single["command"]), name
            service = {k: v for k, v in service.items() if k not in ("command", "depends_on")}
            single = {k: v for k, v in single.items() if k not in ("command", "depends_on")}
        assert service == single, name
    hub, spoke = services[compose.ROUTER_SERVICE], services[spoke_router]
    assert hub["ports"] == [f"${{FLEET_HUB_ADDRESS:?set FLEET_HUB_ADDRESS to the hub host's address}}:7447:7447"]
    assert hub["command"][-3:] == ["--host-link", "--hub-of", compose.COMPOSE_FLEET_ID]
    assert "ports" not in spoke and spoke["extra_hosts"] == [f"{HUB_HOST}:{hub['ports'][0].rsplit(':', 2)[0]}"]
    assert spoke["secrets"] == ["credentials.txt", "peer-router.json5"]
    assert set(split_document["secrets"]) == {s for service in services.values() for s in service["secrets"]}


def test_the_split_routers_relay_both_ways_under_access_control(split_document, tmp_path: Path) -> None:
    """The hub and the spoke router entry points with the profiles' own split flags, on loopback, each with
    the fleet's access control (fleet access-control for the compose fleet id): physics on the hub reaches usv3
    on the spoke with its state, usv3 the recorder on the hub with its telemetry; a client without
    credentials cannot even connect to the spoke."""
    from comms import keys
    from fleet.compose_split import HUB_HOST

    services = split_document["services"]
    hub_port, spoke_port = free_port(), free_port()
    acl = tmp_path / "acl"
    hub_endpoint, spoke_endpoint = f"tcp/127.0.0.1:{hub_port}", f"tcp/127.0.0.1:{spoke_port}"
    assert fleet_cli.main(["access-control", str(REPO_ROOT / SCENARIO_ON_HOST), "--out", str(acl), "--fleet-id",
                           compose.COMPOSE_FLEET_ID, "--listen", hub_endpoint]) == 0

    def split_flags(service: dict[str, Any]) -> list[str]:
        command = service["command"]
        flags = command[command.index("--host-link"):]
        return [{f"tcp/{HUB_HOST}:{compose.ROUTER_PORT}": hub_endpoint,
                 f"{SECRETS_IN_CONTAINER}/peer-router.json5": str(acl / "peer-router.json5")}.get(a, a) for a in flags]

    with router_process("--config", str(acl / "router.json5"), "--listen", hub_endpoint,
                        *split_flags(services[compose.ROUTER_SERVICE])), \
            router_process("--config", str(acl / "router.json5"), "--listen", spoke_endpoint,
                           *split_flags(services[f"{compose.ROUTER_SERVICE}-host-b"])):

        def client(user: str, endpoint: str) -> zenoh.Session:
            return open_session(zenoh_config(argparse.Namespace(config=str(acl / f"{user}.json5"), connect=[endpoint])))

        fleet, usv3 = compose.COMPOSE_FLEET_ID, 4
        state, telemetry = keys.vehicle_key(fleet, usv3, keys.STATE), keys.vehicle_key(fleet, usv3, keys.TELEMETRY)
        with client("physics", hub_endpoint) as physics, client("usv3", spoke_endpoint) as vehicle, \
                client("recorder", hub_endpoint) as recorder:
            for sender, receiver, key in ((physics, vehicle, state), (vehicle, recorder, telemetry)):
                heard = threading.Event()
                sub = receiver.declare_subscriber(key, lambda sample: heard.set())
                deadline = time.monotonic() + WAIT_S
                while not heard.is_set() and time.monotonic() < deadline:
                    sender.put(key, b"frame")  # again until the subscription has crossed both routers
                    heard.wait(0.2)
                sub.undeclare()
                assert heard.is_set(), f"nothing on {key} crossed the routers"
        with pytest.raises(NetworkOpenError):
            open_session(zenoh_config(argparse.Namespace(mode="client", connect=[spoke_endpoint]))).close()


# -- (6) the recorder service, natively: compose's own commands write the run folder ---------

RECORDER_DURATION_S = 4.0
RECORDER_WAIT_S = 150.0  # a lockstep run of 4 s with its figures; the machine may be loaded


def _native(command: list[str], mounts: dict[str, str]) -> list[str]:
    """A service's command as this machine runs it: its interpreter, the volumes and secrets at their host paths."""
    head = [sys.executable, "-m", "fleet.cli"] if command[0] == "fleet" else [sys.executable]
    return head + [mounts.get(arg, arg) for arg in command[1:]]


@pytest.mark.timeout(240)
@pytest.mark.parametrize("layout", ["one-host", "split"])
def test_the_recorder_service_writes_the_run_folder_natively(scenario: Scenario, options: RunOptions,
                                                             tmp_path: Path, layout: str) -> None:
    """docker-compose.yml's commands (rendered for 4 s), run as processes: the router service with its hub flags,
    the recorder, the vehicles and the GCS, each with its own client file and the env file's signing key, the
    compose endpoints, scenario, secrets and runs volume mapped to loopback and host paths (the bridge is left
    out: its UDP target is the Docker host); "split" is docker-compose.split.yml's two profiles, usv3 and usv4
    behind host-b's router. The recorder ends with exit 0 and the run folder `fleet up --out` writes:
    metrics.json with verdict ok over the whole run, trajectory.npz, fleet.tlog, the figures, the .rrd."""
    from fleet.compose_split import HUB_HOST, spoke_router, split_compose_document

    if layout == "split":
        doc = split_compose_document(compose.SCENARIO_IN_CONTAINER, scenario, options, RECORDER_DURATION_S, SPOKES,
                                     scenario_on_host=SCENARIO_ON_HOST)
    else:
        doc = compose.compose_document(compose.SCENARIO_IN_CONTAINER, scenario, options, RECORDER_DURATION_S,
                                       scenario_on_host=SCENARIO_ON_HOST)
    services = doc["services"]
    routers_of = {name: f"tcp/127.0.0.1:{free_port()}" for name in services if name.startswith(compose.ROUTER_SERVICE)}
    acl, runs = tmp_path / "secrets", tmp_path / "runs"
    hub = routers_of[compose.ROUTER_SERVICE]
    assert fleet_cli.main(["access-control", str(REPO_ROOT / SCENARIO_ON_HOST), "--out", str(acl), "--fleet-id",
                           compose.COMPOSE_FLEET_ID, "--listen", hub]) == 0
    # the recorder's own router listens on its container's loopback; here, on a free port of this one, so a
    # fleet already running on this machine (on 7447, `fleet up`'s default) is not in its way
    mounts = {compose.SCENARIO_IN_CONTAINER: str(REPO_ROOT / SCENARIO_ON_HOST), f"tcp/{HUB_HOST}:7447": hub,
              compose.RECORDER_LISTEN: f"tcp/127.0.0.1:{free_port()}",
              compose.ROUTER_CONFIG_IN_CONTAINER: str(acl / "router.json5"), SECRETS_IN_CONTAINER: str(acl),
              compose.RUNS_IN_CONTAINER + f"/{scenario.name}": str(runs / scenario.name),
              **{f"tcp/{name}:{compose.ROUTER_PORT}": endpoint for name, endpoint in routers_of.items()},
              **{f"{SECRETS_IN_CONTAINER}/{p.name}": str(p) for p in acl.iterdir()}}
    assert layout == "one-host" or spoke_router("host-b") in routers_of
    key = SigningKey.generate()
    env = {**os.environ, "FLEET_SIGNING_KEY": key.secret.hex(), "PYTHONUNBUFFERED": "1"}
    logs = tmp_path / "logs"
    logs.mkdir()
    started: dict[str, subprocess.Popen] = {}
    with contextlib.ExitStack() as routers:  # stopped last, after the services that use them
        for name, endpoint in routers_of.items():
            routers.enter_context(router_process(*_native(services[name]["command"], mounts)[4:], "--listen", endpoint))
        try:
            for name in [n for n in services if n not in routers_of and n != "bridge"]:
                with open(logs / f"{name}.log", "w") as out:
                    started[name] = subprocess.Popen(_native(services[name]["command"], mounts), cwd=tmp_path,
                                                     env=env, stdout=out, stderr=subprocess.STDOUT)
            code = started[compose.RECORDER_SERVICE].wait(timeout=RECORDER_WAIT_S)
            said = (logs / f"{compose.RECORDER_SERVICE}.log").read_text(errors="replace")
            assert code == 0, said[-3000:]
        finally:
            for process in started.values():
                if process.poll() is None:
                    process.send_signal(signal.SIGINT)
            for process in started.values():
                try:
                    process.wait(timeout=WAIT_S)
                except subprocess.TimeoutExpired:
                    process.kill()
                    process.wait()
    folder = runs / scenario.name
    metrics = json.loads((folder / "metrics.json").read_text())
    assert metrics["verdict"] == "ok", metrics.get("verdict_reasons")
    assert metrics["transport"] == "zenoh" and metrics["lockstep_deadline_misses"] == 0
    assert metrics["sim_time_s"] == pytest.approx(RECORDER_DURATION_S, abs=0.02)
    assert set(metrics["processes_elsewhere"]) == {v.name for v in scenario.vehicles} | {"gcs"}
    assert metrics["tlog_frames"] > 0 and (folder / "fleet.tlog").stat().st_size > 0
    import numpy as np

    with np.load(folder / "trajectory.npz") as traj:
        assert traj["t_s"][-1] == pytest.approx(RECORDER_DURATION_S, abs=0.02)
    assert list(folder.glob("*.png")) and list(folder.glob("*.rrd"))
