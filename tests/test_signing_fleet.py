"""A rogue Zenoh session on a signed fleet: real processes on loopback, the launcher's router.

While `fleet up` runs 5 s of Case 1 in lockstep with signing on, a client
session of the same router publishes on the fleet's own keys, each cycle:
unsigned and wrongly signed actuator commands stamped for the tick the physics
waits for, COMMAND_LONG mode changes to HOLD, leader setpoints 100 m off,
fence snapshots and fence mission uploads, unsigned RADIO_STATUS as each
vehicle (65,000 frames lost, queue full) and as each vehicle's radio
component, and replays of the genuine signed
frames it overheard, on their own keys, on another vehicle's (actuator
commands, states), on another stream of their sender (its position
broadcasts on its actuator key) and on keys that name their sender in another
way than the fleet writes it (``fleet/F/02/actuator``). The trajectories must be those of the run without it (the
in-memory run carrying the same wire values, which a lockstep distributed run
equals to the last bit: tests/test_distributed.py), and the counters must show
the refusals; the launcher's tlog and ``frames_by_source`` hold only the frames
a receiver accepts. Every wait is on a condition with a timeout.
"""

from __future__ import annotations

import argparse
import json
import os
import threading
import time
from collections import defaultdict

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink2

from comms import keys
from comms.mavlink_codec import CodecError
from comms.messages import ActuatorCommand, LeaderSetpoint, ObstacleSet, VehicleCommand
from comms.modes import MAV_CMD_DO_SET_MODE, Mode, custom_mode
from comms.network import NetworkOpenError, open_session, zenoh_config
from comms.signing_key import SigningKey
from comms.wire import GCS_SYSID, PHYSICS_SYSID, FleetWire
from fleet.options import RunOptions
from fleet.run import run_in_memory
from scenario.schema import load_scenario
from comms.ports import free_port
from fleet.up import run_distributed
from helpers import ROOT

pytestmark = pytest.mark.slow

CASE1 = ROOT / "scenarios" / "case1.toml"
DURATION_S = 5.0
ATTACK_PERIOD_S = 0.01  # wall time between two rounds of forgeries
CONNECT_TIMEOUT_S = 60.0
MAX_ROUNDS = 3000
NON_CANONICAL = ("0{}", "+{}", " {}")  # ways of writing a sysid chunk that the fleet never writes
FORGED_RX_ERRORS, RADIO_RX_ERRORS = 65000, 12345


class Rogue(threading.Thread):
    """A Zenoh client that forges and replays frames on the fleet's keys until stopped."""

    def __init__(self, endpoint: str, fleet_id: str, vehicles: dict[int, str]) -> None:
        super().__init__(daemon=True)
        self.endpoint, self.fleet_id, self.vehicles = endpoint, fleet_id, vehicles
        self.stop = threading.Event()
        self.sent: dict[str, int] = defaultdict(int)
        self.error: BaseException | None = None
        self._lock = threading.Lock()
        self._heard: dict[str, bytes] = {}  # newest genuine payload per key
        self._fence: bytes | None = None
        self._reader = FleetWire(GCS_SYSID, vehicles)  # no key: reads signed frames unchecked
        wrong = SigningKey.generate()
        self._forgers = {"unsigned": {s: FleetWire(s, vehicles) for s in [*vehicles, GCS_SYSID]},
                         "wrong_key": {s: FleetWire(s, vehicles, wrong) for s in [*vehicles, GCS_SYSID]}}

    def run(self) -> None:
        try:
            self._attack()
        except BaseException as exc:  # reported by the test
            self.error = exc

    def _connect(self):
        args = argparse.Namespace(mode="client", connect=[self.endpoint])
        deadline = time.monotonic() + CONNECT_TIMEOUT_S
        while not self.stop.is_set() and time.monotonic() < deadline:
            try:
                return open_session(zenoh_config(args))
            except NetworkOpenError:
                self.stop.wait(0.1)  # the launcher has not opened its router yet
        return None

    def _overhear(self, sample) -> None:
        key = str(sample.key_expr)
        with self._lock:
            self._heard[key] = sample.payload.to_bytes()
            if key == keys.fleet_key(self.fleet_id, keys.FENCE) and self._fence is None:
                self._fence = self._heard[key]

    def _attack(self) -> None:
        session = self._connect()
        if session is None:
            return
        subs = []
        try:
            for stream in (keys.STATE, keys.ACTUATOR, keys.POSITION, keys.LEADER, keys.FENCE):
                subs.append(session.declare_subscriber(f"fleet/{self.fleet_id}/*/{stream}", self._overhear))
            for _ in range(MAX_ROUNDS):
                if self.stop.is_set():
                    break
                self._round(session)
                self.stop.wait(ATTACK_PERIOD_S)
        finally:
            for sub in subs:
                sub.undeclare()
            session.close()

    def _newest_command_time(self, heard: dict[str, bytes]) -> float | None:
        """The stamp of an actuator command overheard, read on its own key (the rogue's own forgeries,
        which it hears too, do not read as one)."""
        for key, payload in heard.items():
            if key.endswith("/" + keys.ACTUATOR):
                try:
                    return self._reader.decode(payload, key).time_s
                except CodecError:
                    continue
        return None

    def _round(self, session) -> None:
        with self._lock:
            heard = dict(self._heard)
            fence = self._fence
        t = self._newest_command_time(heard)
        if t is None:
            return  # the fleet is not running yet
        t += 0.01
        fid = self.fleet_id
        for kind, wires in self._forgers.items():
            for sysid, vehicle_kind in self.vehicles.items():
                values = (1e4, -1e4, 1e4, 1e4) if vehicle_kind == "uav" else (1e4, -1e4)
                self._put(session, kind, keys.vehicle_key(fid, sysid, keys.ACTUATOR),
                          wires[sysid].encode(ActuatorCommand(sysid, t, values)))
                self._put(session, kind, keys.vehicle_key(fid, sysid, keys.COMMAND), wires[GCS_SYSID].encode(
                    VehicleCommand(sysid, MAV_CMD_DO_SET_MODE,
                                   (float(mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED),
                                    float(custom_mode(vehicle_kind, Mode.HOLD)), 0, 0, 0, 0, 0),
                                   GCS_SYSID)))
                self._put(session, kind, keys.vehicle_key(fid, sysid, keys.MISSION), wires[GCS_SYSID].encode(
                    mavlink2.MAVLink_mission_count_message(sysid, 1, 1, mavlink2.MAV_MISSION_TYPE_FENCE)))
            gcs = wires[GCS_SYSID]
            self._put(session, kind, keys.fleet_key(fid, keys.LEADER),
                      gcs.encode(LeaderSetpoint(t, (100.0, -100.0), (5.0, 5.0), (0.0, 0.0))))
            self._put(session, kind, keys.fleet_key(fid, keys.FENCE),
                      gcs.encode(ObstacleSet(t, ((0.0, 0.0), (20.0, 0.0), (40.0, 0.0)))))
        for sysid in self.vehicles:
            radio_key = keys.vehicle_key(fid, sysid, keys.RADIO)
            self._put(session, "unsigned radio", radio_key, _radio_status(sysid, 1, FORGED_RX_ERRORS, 0))
            self._put(session, "radio component", radio_key,
                      _radio_status(sysid, mavlink2.MAV_COMP_ID_TELEMETRY_RADIO, RADIO_RX_ERRORS, 50))
        order = sorted(self.vehicles)
        for key, payload in heard.items():
            _, sender, stream = keys.parse_key(key)
            if sender.isdigit():  # and where the key names its sender otherwise: a new stream for a per-key check
                for form in NON_CANONICAL:
                    self._put(session, "non-canonical replay", f"fleet/{fid}/{form.format(sender)}/{stream}", payload)
            if stream == keys.POSITION:  # on its sender's actuator key: newer than its last actuator frame
                self._put(session, "cross-key replay", keys.vehicle_key(fid, int(sender), keys.ACTUATOR), payload)
                continue
            self._put(session, "replay", key, payload)
            if stream in (keys.ACTUATOR, keys.STATE):  # and on another vehicle's key, where it is a new stream
                other = order[(order.index(int(sender)) + 1) % len(order)]
                self._put(session, "cross-key replay", keys.vehicle_key(fid, other, stream), payload)
        if fence is not None:
            self._put(session, "replay", keys.fleet_key(fid, keys.FENCE), fence)

    def _put(self, session, kind: str, key: str, payload: bytes) -> None:
        session.put(key, payload)
        self.sent[f"{kind} {key.rsplit('/', 1)[-1]}"] += 1


def _radio_status(sysid: int, component: int, rx_errors: int, free_pct: int) -> bytes:
    """An unsigned RADIO_STATUS as ``sysid``'s ``component``."""
    mav = mavlink2.MAVLink(None, srcSystem=sysid, srcComponent=component)
    return mav.radio_status_encode(255, 255, free_pct, 255, 255, rx_errors, 0).pack(mav)


def test_a_rogue_peer_changes_nothing_and_every_refusal_is_counted(tmp_path):
    """Forged, unsigned, wrongly signed and replayed actuator commands, mode commands, leader setpoints and
    fence items leave the trajectories bit-identical to the run without the rogue; each target counts them."""
    scenario = load_scenario(CASE1)
    vehicles = {v.sysid: v.kind for v in scenario.vehicles}
    fleet_id = f"rogue{os.getpid()}"
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    rogue = Rogue(endpoint, fleet_id, vehicles)
    rogue.start()
    try:
        result = run_distributed(CASE1, RunOptions(fleet_id=fleet_id), DURATION_S, tmp_path, endpoint=endpoint)
    finally:
        rogue.stop.set()
        rogue.join(timeout=30)
    assert rogue.error is None, repr(rogue.error)
    for kind in ("unsigned", "wrong_key"):
        for stream in ("actuator", "command", "mission", "leader", "fence"):
            assert rogue.sent[f"{kind} {stream}"] > 0, (kind, stream, dict(rogue.sent))
    assert rogue.sent["replay actuator"] > 0 and rogue.sent["replay leader"] > 0 and rogue.sent["replay fence"] > 0
    assert rogue.sent["cross-key replay actuator"] > 0 and rogue.sent["cross-key replay state"] > 0
    assert rogue.sent["non-canonical replay actuator"] > 0 and rogue.sent["non-canonical replay state"] > 0
    assert rogue.sent["unsigned radio radio"] > 0 and rogue.sent["radio component radio"] > 0

    # the launcher recorded only what a receiver accepts: each genuine frame once, in its sender's order
    by_source = result.metrics["frames_by_source"]
    for sysid in (*vehicles, PHYSICS_SYSID, GCS_SYSID):
        counts = by_source[f"{sysid}/1"]
        assert counts["duplicates"] == 0 and counts["reordered"] == 0, (sysid, counts)
    radio_status = _tlog_radio_status(tmp_path / "fleet.tlog")
    assert {(s, c) for s, c, _ in radio_status} == {(s, c) for s in vehicles for c in (1, 68)}
    assert all(rx != FORGED_RX_ERRORS for s, c, rx in radio_status if c == 1)  # the vehicles' own, signed
    assert all(rx == RADIO_RX_ERRORS for s, c, rx in radio_status if c == 68)  # the radio's, apart
    refused = result.metrics["frames_refused"]
    assert refused["by_reason"]["non_canonical_key"] > 0 and refused["by_reason"]["unsigned"] > 0
    assert refused["by_reason"]["replay"] > 0 and refused["by_reason"]["bad_signature"] > 0
    records = [json.loads(line) for line in (tmp_path / refused["file"]).read_text().splitlines()]
    assert len(records) == refused["recorded"] > 0
    assert any(r["key"] == f"fleet/{fleet_id}/02/actuator" and r["reason"] == "non_canonical_key" for r in records)
    assert result.metrics["signing"]["accepted_unsigned"]["launcher"] > 0

    memory = run_in_memory(scenario, RunOptions(wire_fidelity=True), DURATION_S)
    assert result.metrics["lockstep_deadline_misses"] == 0
    assert np.array_equal(result.trajectory["position_m"], memory.trajectory["position_m"])
    finite = np.isfinite(memory.trajectory["command_quantized"])
    assert np.array_equal(result.trajectory["command_quantized"][finite],
                          memory.trajectory["command_quantized"][finite])

    signing = result.metrics["signing"]
    assert signing["enabled"] and signing["allowed_unsigned"] == ["RADIO_STATUS"]
    rejected = signing["rejected"]
    assert rejected["physics"]["unsigned"] > 0 and rejected["physics"]["bad_signature"] > 0
    assert rejected["physics"]["replay"] > 0  # overheard actuator commands sent again
    for name in ("uav", "usv1", "usv2", "usv3", "usv4"):  # commands, leader (the UAV), fence
        assert rejected[name]["unsigned"] > 0 and rejected[name]["bad_signature"] > 0, (name, rejected[name])
        assert rejected[name]["replay"] > 0, (name, rejected[name])  # the overheard fence and setpoints
    assert rejected["launcher"]["unsigned"] > 0 and rejected["launcher"]["bad_signature"] > 0
    assert rejected["launcher"]["replay"] > 0
    attacked = {key.rsplit("/", 1)[-1] for key in signing["launcher_rejected_by_key"]}
    assert {"actuator", "command", "mission", "leader", "fence"} <= attacked
    assert result.metrics["physics_transport"]["signature_rejected"] > 0


def _tlog_radio_status(path) -> list[tuple[int, int, int]]:
    """(sysid, component, rxerrors) of every RADIO_STATUS in a tlog, read with pymavlink."""
    from pymavlink import mavutil

    log = mavutil.mavlink_connection(str(path), dialect="common")
    out = []
    while (msg := log.recv_match(type="RADIO_STATUS")) is not None:
        out.append((msg.get_srcSystem(), msg.get_srcComponent(), msg.rxerrors))
    return out


def test_the_key_is_in_no_file_of_the_run_folder(tmp_path):
    """`fleet up --signing-key-file K`: nothing the run leaves (metrics, trajectory, tlog, figures' data, each
    process's logs/ output) holds the key, as hex or as its 32 bytes; the folder names only its key id."""
    import subprocess
    import sys

    key_file = tmp_path / "fleet.key"
    secret = bytes(range(7, 39))
    key_file.write_text(secret.hex() + "\n")
    key_file.chmod(0o600)
    out = tmp_path / "run"
    done = subprocess.run([sys.executable, "-m", "fleet.cli", "up", CASE1, "--out", str(out), "--duration", "1",
                           "--no-figures", "--listen", f"tcp/127.0.0.1:{free_port()}", "--fleet-id",
                           f"leak{os.getpid()}", "--signing-key-file", str(key_file)],
                          cwd=ROOT, capture_output=True, text=True, timeout=180)
    assert done.returncode == 0, done.stderr
    files = [p for p in out.rglob("*") if p.is_file()]
    assert {"metrics.json", "fleet.tlog", "physics.stderr", "usv1.stdout"} <= {p.name for p in files}
    for path in files:
        data = path.read_bytes()
        assert secret not in data and secret.hex().encode() not in data.lower(), path
    assert secret.hex() not in done.stdout + done.stderr
