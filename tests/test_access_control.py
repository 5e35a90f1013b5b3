"""Access control on the fleet network: a router process with the generated ACL on loopback.

The router is `python -m fleet.compose --router --config <generated router.json5>` on
tcp/127.0.0.1:<free port>, multicast scouting off. Legitimate clients use their role's client
file; the rogue uses a USV's (usv1's) credentials, or none, or wrong ones. Every rogue
publication is followed, on the same session, by a legitimate marker: once the marker has
arrived, whatever the router would have relayed before it has arrived too, so the test
then asserts that none of the rogue's did. The same procedure against a router without
access control (the control case) sees every rogue message arrive, so the check can fail.
Every wait is on a condition with a timeout.
"""

from __future__ import annotations

import argparse
import json
import os
import stat
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest
import zenoh

from comms import keys
from comms.messages import ActuatorCommand, ObstacleSet, PositionBroadcast
from comms.network import NetworkOpenError, open_session, zenoh_config
from comms.validation import RejectedMessage
from comms.wire import GCS_SYSID, FleetWire, HeartbeatMsg, RadioStatusMsg
from comms.zenoh_bus import ZenohBus
from comms.ports import free_port
from fleet.access_control import (GCS, GCS_CLI, GCS_STATUS, GCS_VIEW, PHYSICS, RECORDER, VEHICLE_PUTS,
                                  fleet_roles)
from gcs.view_command import view_subscriptions
from fleet.options import RunOptions
from fleet.build import leader_trajectory
from fleet.credentials import PRIVATE_MODE, SECRETS_IN_CONTAINER, AccessControlFiles, render_router, write_access_control
from fleet.run import run_in_memory
from scenario.schema import Scenario, load_scenario
from fleet.topology import fleet_processes
from gcs.build import build_ground_control
from gcs.recorder import RecordedVehicle, Recorder
from helpers import router_process
from sim.build import build_physics
from vehicles.build import build_vehicle

pytestmark = pytest.mark.timeout(120)

REPO_ROOT = Path(__file__).resolve().parent.parent
CASE1 = REPO_ROOT / "scenarios" / "case1.toml"
COMMITTED_ROUTER = REPO_ROOT / "docker" / "zenoh-router-acl.json5"
WAIT_S = 10.0
ROGUE = "usv1"   # sysid 2 in Case 1 (the UAV is 1)
VICTIM = "usv2"  # sysid 3
FLEET = f"acl{os.getpid()}"



@pytest.fixture(scope="module")
def scenario() -> Scenario:
    return load_scenario(CASE1)


def sysid(scenario: Scenario, name: str) -> int:
    return scenario.vehicle(name).sysid


class Network:
    """A router on loopback, guarded (access control and credentials) or not, and sessions to it."""

    def __init__(self, endpoint: str, files: AccessControlFiles | None) -> None:
        self.endpoint = endpoint
        self.files = files
        self.sessions: list[zenoh.Session] = []

    def session(self, user: str) -> zenoh.Session:
        """A client session as ``user``: its client file when guarded, no credentials when not."""
        if self.files is not None:
            config = zenoh.Config.from_file(str(self.files.clients[user]))
        else:
            config = zenoh_config(argparse.Namespace(mode="client", connect=[self.endpoint]))
        session = open_session(config)
        self.sessions.append(session)
        return session

    def close(self) -> None:
        for s in self.sessions:
            s.close()


@contextmanager
def running_network(guarded: bool, scenario: Scenario, folder: Path) -> Iterator[Network]:
    """A router process with the generated access control (guarded) or a plain one."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    if guarded:
        files = write_access_control(scenario, FLEET, folder / "acl", connect=[endpoint], listen=[endpoint])
        args = ("--config", str(files.router_config))
    else:
        files, args = None, ("--listen", endpoint)
    with router_process(*args):
        net = Network(endpoint, files)
        try:
            yield net
        finally:
            net.close()


@pytest.fixture(params=[True, False], ids=["guarded", "unguarded"])
def network(request: pytest.FixtureRequest, scenario: Scenario, tmp_path: Path) -> Iterator[Network]:
    with running_network(request.param, scenario, tmp_path) as net:
        yield net


@pytest.fixture
def guarded(scenario: Scenario, tmp_path: Path) -> Iterator[Network]:
    with running_network(True, scenario, tmp_path) as net:
        yield net


class Heard:
    """Every (key, payload) a subscription received, with a condition to wait on."""

    def __init__(self, session: zenoh.Session, key_expr: str) -> None:
        self.items: list[tuple[str, bytes]] = []
        self._cond = threading.Condition()
        self.subscriber = session.declare_subscriber(key_expr, self._on_sample)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        with self._cond:
            self.items.append((str(sample.key_expr), sample.payload.to_bytes()))
            self._cond.notify_all()

    def wait(self, predicate: Callable[[list[tuple[str, bytes]]], bool], timeout_s: float = WAIT_S) -> bool:
        with self._cond:
            return self._cond.wait_for(lambda: predicate(self.items), timeout_s)

    def payloads(self) -> set[bytes]:
        with self._cond:
            return {p for _, p in self.items}


def put_until_heard(session: zenoh.Session, key: str, payload: bytes, heard: Heard) -> bool:
    """Put again (every 0.1 s, WAIT_S at most) until ``heard`` has the payload: the subscription is in place."""
    deadline = time.monotonic() + WAIT_S
    while time.monotonic() < deadline:
        session.put(key, payload)
        if heard.wait(lambda items: any(p == payload for _, p in items), 0.1):
            return True
    return False


def rogue_publications(scenario: Scenario) -> dict[str, bytes]:
    """What usv1 must not be able to publish: another vehicle's commands and broadcast, the GCS's
    leader setpoint and fence, the physics' state (of itself, even) and heartbeat."""
    victim = sysid(scenario, VICTIM)
    own = sysid(scenario, ROGUE)
    targets = [keys.vehicle_key(FLEET, victim, keys.COMMAND), keys.vehicle_key(FLEET, victim, keys.ACTUATOR),
               keys.vehicle_key(FLEET, victim, keys.MISSION), keys.vehicle_key(FLEET, victim, keys.POSITION),
               keys.fleet_key(FLEET, keys.LEADER), keys.fleet_key(FLEET, keys.FENCE),
               keys.vehicle_key(FLEET, own, keys.STATE), keys.vehicle_key(FLEET, victim, keys.STATE),
               keys.vehicle_key(FLEET, 250, keys.HEARTBEAT)]
    return {key: f"rogue {key}".encode() for key in targets}


# -- (1) publications -----------------------------------------------------------------

def test_the_rogues_publications_do_not_arrive(network: Network, scenario: Scenario) -> None:
    """Guarded: nothing usv1 puts on keys not its own reaches the recorder or usv2, while usv1's own
    marker after them does. Unguarded (control): every one of them arrives."""
    recorder = Heard(network.session(RECORDER), f"fleet/{FLEET}/**")
    victim = network.session(VICTIM)
    victim_heard = Heard(victim, keys.vehicle_key(FLEET, sysid(scenario, VICTIM), keys.COMMAND))
    rogue = network.session(ROGUE)
    own_actuator = keys.vehicle_key(FLEET, sysid(scenario, ROGUE), keys.ACTUATOR)
    assert put_until_heard(rogue, own_actuator, b"usv1 ready", recorder)
    assert put_until_heard(network.session(GCS_CLI), keys.vehicle_key(FLEET, sysid(scenario, VICTIM), keys.COMMAND),
                           b"gcs-cli command", victim_heard)

    rogue_payloads = rogue_publications(scenario)
    for key, payload in rogue_payloads.items():
        rogue.put(key, payload)
    rogue.put(own_actuator, b"usv1 marker")
    assert recorder.wait(lambda items: any(p == b"usv1 marker" for _, p in items)), "the marker did not arrive"

    arrived = set(rogue_payloads.values()) & (recorder.payloads() | victim_heard.payloads())
    if network.files is not None:
        assert arrived == set()
    else:
        assert arrived == set(rogue_payloads.values())


def test_every_role_reaches_the_recorder_on_its_own_keys(network: Network, scenario: Scenario) -> None:
    """The legitimate side of the same rules: each role's own keys get through."""
    recorder = Heard(network.session(RECORDER), f"fleet/{FLEET}/**")
    victim = sysid(scenario, VICTIM)
    legit = {
        PHYSICS: keys.vehicle_key(FLEET, victim, keys.STATE),
        GCS: keys.fleet_key(FLEET, keys.LEADER),
        GCS_CLI: keys.vehicle_key(FLEET, victim, keys.MISSION),
        GCS_STATUS: keys.vehicle_key(FLEET, 252, keys.HEARTBEAT),
        VICTIM: keys.vehicle_key(FLEET, victim, keys.TELEMETRY),
    }
    for user, key in legit.items():
        assert put_until_heard(network.session(user), key, f"{user} legit".encode(), recorder), user


def test_a_frame_forged_with_another_sysid_on_the_rogues_own_key_is_dropped(guarded: Network,
                                                                          scenario: Scenario) -> None:
    """usv1 may put on its own actuator key, so it puts there an actuator command whose MAVLink source
    system is usv2's: the router relays it (its own key) and the physics' decode rejects it, since a
    vehicle's own stream must come from the key's sysid; usv1's genuine command after it is kept."""
    kinds = {v.sysid: v.kind for v in scenario.vehicles}
    rogue_id, victim_id = sysid(scenario, ROGUE), sysid(scenario, VICTIM)
    physics_wire = FleetWire(250, kinds)
    with ZenohBus(guarded.session(PHYSICS), physics_wire.encode, physics_wire.decode,
                  rejected=(RejectedMessage,)) as physics, \
            ZenohBus(guarded.session(ROGUE), FleetWire(victim_id, kinds).encode, lambda raw, _key: raw) as forger, \
            ZenohBus(guarded.session(ROGUE), FleetWire(rogue_id, kinds).encode, lambda raw, _key: raw) as rogue:
        commands = physics.subscribe(keys.every_vehicle(FLEET, keys.ACTUATOR))
        own_key = keys.vehicle_key(FLEET, rogue_id, keys.ACTUATOR)
        assert forger.wait_for_subscribers(own_key, WAIT_S) and rogue.wait_for_subscribers(own_key, WAIT_S)
        forger.publish(own_key, ActuatorCommand(victim_id, 1.0, (150.0, 0.0)))
        rogue.publish(own_key, ActuatorCommand(rogue_id, 1.0, (10.0, 0.0)))
        assert commands.wait(lambda pending: any(m.sysid == rogue_id for m in pending), WAIT_S)
        # two sessions' frames may arrive in either order: wait for the forged one to have been received too
        deadline = time.monotonic() + WAIT_S
        while physics.counters().get(own_key, {}).get("messages_received", 0) < 2 and time.monotonic() < deadline:
            time.sleep(0.01)  # polling a counter zenoh's thread updates, bounded by the deadline
        assert commands.drain() == [ActuatorCommand(rogue_id, 1.0, (10.0, 0.0))]
        assert physics.counters()[own_key]["rejected"] == 1


def test_the_key_binds_the_sender_of_every_vehicle_stream(scenario: Scenario) -> None:
    """A frame with usv2's source system on each of usv1's own keys is rejected; usv1's own is read."""
    kinds = {v.sysid: v.kind for v in scenario.vehicles}
    rogue_id, victim_id = sysid(scenario, ROGUE), sysid(scenario, VICTIM)
    receiver, forger, genuine = FleetWire(250, kinds), FleetWire(victim_id, kinds), FleetWire(rogue_id, kinds)
    messages = {keys.ACTUATOR: ActuatorCommand(victim_id, 1.0, (1.0, 2.0)),
                keys.POSITION: PositionBroadcast(victim_id, 1.0, 1.0, 2.0, 0.0, 0.5, 0.5),
                keys.HEARTBEAT: HeartbeatMsg(victim_id, 11, 4, 0),
                keys.RADIO: RadioStatusMsg(victim_id, 3, 90),
                keys.FENCE: ObstacleSet(0.0, ((1.0, 2.0), (3.0, 4.0)))}
    for stream, message in messages.items():
        key = keys.vehicle_key(FLEET, rogue_id, stream)
        with pytest.raises(RejectedMessage, match="source system"):
            receiver.decode(forger.encode(message), key)
        honest = message._replace(sysid=rogue_id) if hasattr(message, "sysid") else message
        assert receiver.decode(genuine.encode(honest), key) is not None, stream
    fleet_fence = keys.fleet_key(FLEET, keys.FENCE)  # the fleet's fence: the GCS's, not a vehicle's
    with pytest.raises(RejectedMessage, match="source system"):
        receiver.decode(forger.encode(messages[keys.FENCE]), fleet_fence)
    assert receiver.decode(FleetWire(GCS_SYSID, kinds).encode(messages[keys.FENCE]), fleet_fence) is not None


# -- (2) subscriptions ----------------------------------------------------------------

def test_the_rogue_cannot_listen_to_another_vehicles_commands(network: Network, scenario: Scenario) -> None:
    """usv1 subscribes to usv2's commands: guarded, it hears none of those it would have heard before
    its own command (sent after them by the same GCS session); unguarded, it hears them."""
    rogue = network.session(ROGUE)
    eavesdrop = Heard(rogue, keys.vehicle_key(FLEET, sysid(scenario, VICTIM), keys.COMMAND))
    own = Heard(rogue, keys.vehicle_key(FLEET, sysid(scenario, ROGUE), keys.COMMAND))
    victim = Heard(network.session(VICTIM), keys.vehicle_key(FLEET, sysid(scenario, VICTIM), keys.COMMAND))
    gcs_cli = network.session(GCS_CLI)
    assert put_until_heard(gcs_cli, keys.vehicle_key(FLEET, sysid(scenario, VICTIM), keys.COMMAND), b"to usv2", victim)
    assert put_until_heard(gcs_cli, keys.vehicle_key(FLEET, sysid(scenario, ROGUE), keys.COMMAND), b"to usv1", own)
    gcs_cli.put(keys.vehicle_key(FLEET, sysid(scenario, VICTIM), keys.COMMAND), b"to usv2 again")
    gcs_cli.put(keys.vehicle_key(FLEET, sysid(scenario, ROGUE), keys.COMMAND), b"to usv1 again")
    assert own.wait(lambda items: any(p == b"to usv1 again" for _, p in items))
    if network.files is not None:
        assert eavesdrop.payloads() == set()
    else:  # two keys, two subscriptions, two callback threads: wait for it rather than assume the order
        assert eavesdrop.wait(lambda items: any(p == b"to usv2 again" for _, p in items))


def test_a_publisher_learns_of_its_subscribers(network: Network, scenario: Scenario) -> None:
    """`gcs hold` waits for the vehicle's subscription (a declared publisher's matching status)
    before it sends: under access control the gcs-cli user still learns of usv2's."""
    key = keys.vehicle_key(FLEET, sysid(scenario, VICTIM), keys.COMMAND)
    with ZenohBus(network.session(GCS_CLI), bytes, lambda raw, _key: raw) as gcs_cli:
        assert not gcs_cli.wait_for_subscribers(key, 0.5)  # nobody listens yet
        with ZenohBus(network.session(VICTIM), bytes, lambda raw, _key: raw) as victim:
            sub = victim.subscribe(key)
            assert gcs_cli.wait_for_subscribers(key, WAIT_S)
            gcs_cli.publish(key, b"hold")
            assert sub.wait_for_count(1, WAIT_S)
            assert sub.drain() == [b"hold"]


def test_gcs_status_hears_every_stream_that_carries_a_vehicles_sequence_numbers(guarded: Network,
                                                                                 scenario: Scenario) -> None:
    """Under access control gcs-status receives what usv2 puts on each of its own streams (actuator commands,
    telemetry, parameter replies...), not its heartbeats only: their sequence gaps are its loss count."""
    victim = sysid(scenario, VICTIM)
    status, sender = guarded.session(GCS_STATUS), guarded.session(VICTIM)
    for stream in VEHICLE_PUTS:  # each subscribed as gcs status does: a rule must include the very expression
        heard = Heard(status, keys.every_vehicle(FLEET, stream))
        key = keys.vehicle_key(FLEET, victim, stream)
        assert put_until_heard(sender, key, f"{stream} frame".encode(), heard), stream


def test_gcs_status_reads_the_fleet_with_its_own_credentials(guarded: Network, scenario: Scenario) -> None:
    """`gcs status --once` as gcs-status (its --config file) hears usv2's heartbeat; exit 0."""
    network = guarded
    victim = sysid(scenario, VICTIM)
    kinds = {v.sysid: v.kind for v in scenario.vehicles}
    stop = threading.Event()
    with ZenohBus(network.session(VICTIM), FleetWire(victim, kinds).encode, lambda raw, _key: raw) as bus:
        def beat() -> None:
            while not stop.wait(0.2):
                bus.publish(keys.vehicle_key(FLEET, victim, keys.HEARTBEAT), HeartbeatMsg(victim, 11, 4, 0))
        beater = threading.Thread(target=beat, daemon=True)
        beater.start()
        try:
            done = subprocess.run([sys.executable, "-m", "gcs", "status", str(CASE1), "--fleet-id", FLEET, "--once",
                                   "--seconds", "3", "--config", str(network.files.clients[GCS_STATUS]),
                                   "--no-signing"],  # this test's heartbeats are unsigned: ACL alone
                                  cwd=REPO_ROOT, capture_output=True, text=True, timeout=60)
        finally:
            stop.set()
            beater.join(timeout=WAIT_S)
    assert done.returncode == 0, done.stderr
    [row] = [line for line in done.stdout.splitlines() if line.split()[:2] == [VICTIM, str(victim)]]
    assert "never" not in row and "boat" in row, done.stdout


# -- (3) authentication ---------------------------------------------------------------

def test_no_wrong_or_unknown_credentials_are_refused(scenario: Scenario, tmp_path: Path) -> None:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    files = write_access_control(scenario, FLEET, tmp_path / "acl", connect=[endpoint], listen=[endpoint])
    with router_process("--config", str(files.router_config)):
        right = json.loads(zenoh.Config.from_file(str(files.clients[ROGUE])).get_json("transport/auth/usrpwd"))
        attempts = {"none": None, "wrong password": {"user": ROGUE, "password": right["password"][::-1]},
                    "unknown user": {"user": "mallory", "password": right["password"]}}
        for what, usrpwd in attempts.items():
            config = zenoh_config(argparse.Namespace(mode="client", connect=[endpoint]))
            if usrpwd is not None:
                config.insert_json5("transport/auth/usrpwd", json.dumps(usrpwd))
            with pytest.raises(NetworkOpenError):
                open_session(config).close()
                pytest.fail(f"{what}: the router admitted the session")
        open_session(zenoh.Config.from_file(str(files.clients[ROGUE]))).close()  # the right ones are admitted


# -- (4) the files --------------------------------------------------------------------

def test_files_are_private_and_passwords_fresh(scenario: Scenario, tmp_path: Path) -> None:
    endpoint = "tcp/127.0.0.1:7447"
    first = write_access_control(scenario, FLEET, tmp_path / "a", connect=[endpoint], listen=[endpoint])
    second = write_access_control(scenario, FLEET, tmp_path / "b", connect=[endpoint], listen=[endpoint])
    users = [r.user for r in fleet_roles(scenario, FLEET)]
    assert stat.S_IMODE(first.folder.stat().st_mode) == 0o700
    for path in [first.dictionary, *first.clients.values()]:
        assert stat.S_IMODE(path.stat().st_mode) == PRIVATE_MODE, path
    lines = first.dictionary.read_text().splitlines()
    passwords = dict(line.split(":", 1) for line in lines)
    assert list(passwords) == users and sorted(first.clients) == sorted(users)
    assert len(set(passwords.values())) == len(users) and all(len(p) == 48 for p in passwords.values())
    assert not set(passwords.values()) & set(dict(line.split(":", 1) for line in
                                                  second.dictionary.read_text().splitlines()).values())
    router_text = first.router_config.read_text()
    assert not any(p in router_text for p in passwords.values())
    for user, path in first.clients.items():
        usrpwd = json.loads(zenoh.Config.from_file(str(path)).get_json("transport/auth/usrpwd"))
        assert usrpwd == {"user": user, "password": passwords[user], "dictionary_file": None}


def test_no_password_on_a_command_line(scenario: Scenario, tmp_path: Path) -> None:
    endpoint = "tcp/127.0.0.1:7447"
    files = write_access_control(scenario, FLEET, tmp_path / "acl", connect=[endpoint], listen=[endpoint])
    passwords = [line.split(":", 1)[1] for line in files.dictionary.read_text().splitlines()]
    processes = fleet_processes(CASE1, scenario, RunOptions(fleet_id=FLEET), 1.0, endpoint,
                                client_configs={u: str(p) for u, p in files.clients.items()})
    for p in processes:
        assert p.argv[p.argv.index("--config") + 1] == str(files.clients[p.name])
        assert not any(pw in arg for pw in passwords for arg in p.argv), p.name


def test_committed_compose_router_is_regenerated(scenario: Scenario) -> None:
    from fleet import compose

    command = "fleet access-control scenarios/case1.toml --compose --print-router"
    expected = render_router(load_scenario(REPO_ROOT / "scenarios" / "case1.toml"), compose.COMPOSE_FLEET_ID,
                             [compose.ROUTER_LISTEN], f"{SECRETS_IN_CONTAINER}/credentials.txt", command)
    assert COMMITTED_ROUTER.read_text(encoding="utf-8") == expected, f"regenerate it: `{command} > {COMMITTED_ROUTER}`"


# -- (5) the rules against what the nodes declare ------------------------------------

def included(rule_exprs: tuple[str, ...], key_expr: str) -> bool:
    """``key_expr`` (a key, or with ``*`` chunks) is included in one of ``rule_exprs`` (``*``, ``**``)."""
    return any(keys.key_matches(rule, key_expr) for rule in rule_exprs)


def test_rules_cover_what_every_node_declares(scenario: Scenario) -> None:
    """The key expressions each node object subscribes with and the keys it publishes on are its role's
    (subscribing to fleet/F/*/position needs a rule including that very expression)."""
    roles = {r.user: r for r in fleet_roles(scenario, FLEET)}
    for v in scenario.vehicles:
        node = build_vehicle(scenario, v.name, FLEET, "default", "proposed", True)
        role = roles[v.name]
        assert all(included(role.subscribes, k) for k in node.subscriptions(FLEET)), v.name
        for key in (node.actuator_key, node.position_key, node.telemetry_key, node.ack_key):
            assert key in role.publishes, (v.name, key)
        others = [r for r in roles.values() if r.user != v.name]
        assert not any(key in r.publishes for r in others for key in (node.actuator_key, node.position_key))
    physics = build_physics(scenario, 0, FLEET)
    assert all(included(roles[PHYSICS].subscribes, k) for k in physics.subscriptions())
    assert {key for key, _ in physics.states()} <= set(roles[PHYSICS].publishes)
    ground = build_ground_control(scenario, FLEET)
    assert {ground.leader_key, ground.fence_key} <= set(roles[GCS].publishes)
    recorder = Recorder([RecordedVehicle(v.name, v.kind, v.sysid, tuple(v.formation_offset_m))
                         for v in scenario.vehicles], leader_trajectory(scenario), 0.0, FLEET)
    assert all(included(roles[RECORDER].subscribes, k) for k in recorder.subscriptions())
    assert all(included(roles[GCS_VIEW].subscribes, k) for k in view_subscriptions(FLEET))
    # every stream a vehicle puts carries its one sequence counter: gcs status counts loss from the gaps, so it
    # must read them all (one it may not read would show as that vehicle's loss)
    for stream in VEHICLE_PUTS:
        assert included(roles[GCS_STATUS].subscribes, keys.every_vehicle(FLEET, stream)), stream
    streams = {value for name, value in vars(keys).items()
               if name.isupper() and isinstance(value, str) and value != keys.ALL}
    for stream in streams:  # a new stream needs its rules
        assert any(k.endswith(f"/{stream}") for r in roles.values() for k in r.publishes), f"nobody puts {stream}"
    from gcs.bridge import subscriptions as bridge_subscriptions

    for v in scenario.vehicles:  # what the vehicle process subscribes beside its node: mission and param
        assert {keys.vehicle_key(FLEET, v.sysid, s) for s in (keys.MISSION, keys.PARAM)} <= set(roles[v.name].subscribes)
    assert all(included(roles["bridge"].subscribes, k) for k in bridge_subscriptions(FLEET))
    assert {keys.vehicle_key(FLEET, v.sysid, s) for v in scenario.vehicles
            for s in (keys.COMMAND, keys.MISSION, keys.PARAM)} <= set(roles["bridge"].publishes)
    state_writers = [r.user for r in roles.values() if any(k.endswith("/state") for k in r.publishes)]
    leader_writers = [r.user for r in roles.values() if ground.leader_key in r.publishes]
    assert (state_writers, leader_writers) == ([PHYSICS], [GCS])


# -- (6) the fleet under access control ------------------------------------------------

@pytest.mark.slow
def test_fleet_up_with_access_control_equals_the_in_memory_run(scenario: Scenario, tmp_path: Path) -> None:
    """`fleet up --access-control`: the launcher's in-process router applies the ACL; 3 s of Case 1 give the
    in-memory run's trajectories (tolerance 1e-6 m) with no lockstep miss, so every stream the fleet needs
    is allowed; the run folder holds the credentials, private."""
    from fleet.up import run_distributed

    duration_s = 3.0
    result = run_distributed(CASE1, RunOptions(fleet_id=f"{FLEET}up"), duration_s, tmp_path, access_control=True)
    memory = run_in_memory(scenario, RunOptions(wire_fidelity=True), duration_s)
    assert result.metrics["lockstep_deadline_misses"] == 0
    assert result.trajectory["t_s"].shape == memory.trajectory["t_s"].shape
    assert np.abs(result.trajectory["position_m"] - memory.trajectory["position_m"]).max() <= 1e-6
    folder = tmp_path / "access-control"
    assert stat.S_IMODE(folder.stat().st_mode) == 0o700
    assert stat.S_IMODE((folder / "credentials.txt").stat().st_mode) == PRIVATE_MODE
    assert {p.name for p in folder.iterdir()} >= {f"{v.name}.json5" for v in scenario.vehicles}
