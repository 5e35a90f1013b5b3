"""A flood of garbage from a rogue Zenoh session: dropped, counted, and nothing else changes.

The garbage (random bytes, truncated frames, bad CRCs, frames with NaN,
absurd values, frames for another vehicle or from another sender) is checked
beforehand to be refused by the fleet's decoder on the key it is sent to, so
that each payload must show up exactly once in the receivers' ``decode_errors``
or ``rejected`` counters. Sessions talk TCP on 127.0.0.1 with multicast
scouting off; every wait is on a condition with a timeout; loops are bounded.
"""

from __future__ import annotations

import math
import os
import random
import threading
import time
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
import zenoh

from comms import keys
from comms.mavlink_codec import CodecError
from comms.messages import (
    ActuatorCommand,
    CommandAck,
    ControllerTelemetry,
    LeaderSetpoint,
    ObstacleSet,
    PositionBroadcast,
    UavStateMsg,
    UsvStateMsg,
    VehicleCommand,
)
from comms.mission_protocol import FenceUploader
from comms.network import NetworkOpenError, open_session
from comms.validation import MessageBounds, RejectedMessage
from comms.wire import GCS_SYSID, PHYSICS_SYSID, FleetWire, HeartbeatMsg
from comms.zenoh_bus import ZenohBus
from comms.ports import free_port
from fleet.options import RunOptions
from fleet.run import run_in_memory
from scenario.schema import load_scenario
from fleet.up import run_distributed

ROOT = Path(__file__).resolve().parents[1]
CASE1 = ROOT / "scenarios" / "case1.toml"
SCENARIO = load_scenario(CASE1)
BOUNDS = MessageBounds.from_config(SCENARIO.plausibility)
KINDS = {v.sysid: v.kind for v in SCENARIO.vehicles}
WAIT_S = 10.0



def session_config(mode: str, *, listen: str | None = None, connect: str | None = None) -> zenoh.Config:
    """A loopback session: ``mode``, the endpoints given, multicast scouting off."""
    config = zenoh.Config()
    config.insert_json5("mode", f'"{mode}"')
    for name, endpoint in (("listen", listen), ("connect", connect)):
        if endpoint is not None:
            config.insert_json5(f"{name}/endpoints", f'["{endpoint}"]')
    config.insert_json5("scouting/multicast/enabled", "false")
    return config


def _frame(sysid: int, message) -> bytes:
    return FleetWire(sysid, KINDS).encode(message)


def _state(sysid: int, **changes):
    if KINDS[sysid] == "usv":
        return UsvStateMsg(sysid, 1.0, 1.0, 2.0, 0.1, 0.5, 0.0, 0.0)._replace(**changes)
    base = UavStateMsg(sysid, 1.0, (0.0, 0.0, 8.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    return base._replace(**{k: (v, 0.0, 0.0) for k, v in changes.items()})


def garbage_plan(fleet_id: str, rng: random.Random) -> list[tuple[str, bytes]]:
    """(key, payload) pairs the fleet must refuse: unreadable bytes and readable frames it must not use."""
    plan: list[tuple[str, bytes]] = []
    sysids = sorted(KINDS)
    for s in sysids:
        other = next(o for o in sysids if o != s)
        channels = 4 if KINDS[s] == "uav" else 2
        k = {stream: keys.vehicle_key(fleet_id, s, stream) for stream in (
            keys.STATE, keys.ACTUATOR, keys.POSITION, keys.TELEMETRY, keys.COMMAND, keys.MISSION, keys.HEARTBEAT)}
        good_actuator = _frame(s, ActuatorCommand(s, 1.0, (1.0,) * channels))
        readable = [
            (k[keys.STATE], _frame(PHYSICS_SYSID, _state(s, **({"x_m": math.nan} if KINDS[s] == "usv"
                                                                 else {"position_m": math.nan})))),
            (k[keys.STATE], _frame(PHYSICS_SYSID, _state(s, **({"y_m": 1e6} if KINDS[s] == "usv"
                                                                 else {"velocity_m_s": 1e3})))),
            (k[keys.STATE], _frame(other, _state(s))),  # a state not from the physics
            (k[keys.ACTUATOR], _frame(s, ActuatorCommand(s, 1.0, (math.nan,) * channels))),
            (k[keys.ACTUATOR], _frame(s, ActuatorCommand(s, 1.0, (math.inf,) + (0.0,) * (channels - 1)))),
            (k[keys.ACTUATOR], _frame(other, ActuatorCommand(other, 1.0, (1.0,) * channels))),  # another vehicle's
            (k[keys.ACTUATOR], _frame(s, ActuatorCommand(s, 1.0, (1.0,) * (6 - channels)))),  # the other kind's
            (k[keys.POSITION], _frame(s, PositionBroadcast(s, 1.0, math.nan, 0.0, 0.0, 0.0, 0.0))),
            (k[keys.POSITION], _frame(other, PositionBroadcast(other, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0))),
            (k[keys.TELEMETRY], _frame(s, ControllerTelemetry(s, 1.0, (math.inf,), (0.0,), (0.0, 0.0)))),
            (k[keys.COMMAND], _frame(GCS_SYSID, VehicleCommand(other, 176, (1.0, 2.0, 0, 0, 0, 0, 0), GCS_SYSID))),
            (k[keys.COMMAND], _frame(GCS_SYSID, VehicleCommand(s, 400, (math.nan,) + (0.0,) * 6, GCS_SYSID))),
            (k[keys.MISSION], _frame(GCS_SYSID, FenceUploader(GCS_SYSID, 1, other, 1).start([], 3.0, 0.0)[0])),
            (k[keys.MISSION], _frame(GCS_SYSID, CommandAck(other, 176, 0, s))),
            (k[keys.HEARTBEAT], _frame(other, HeartbeatMsg(other, 10, 4, 1))),
        ]
        plan += readable
        for key in k.values():  # unreadable payloads on every key
            plan += [(key, rng.randbytes(rng.randrange(0, 120))), (key, good_actuator[:rng.randrange(1, 20)]),
                     (key, good_actuator[:-1] + bytes([good_actuator[-1] ^ 0x5A])),
                     (key, b"\xfd" + rng.randbytes(30))]
    leader_key, fence_key = keys.fleet_key(fleet_id, keys.LEADER), keys.fleet_key(fleet_id, keys.FENCE)
    plan += [
        (leader_key, _frame(GCS_SYSID, LeaderSetpoint(1.0, (0.0, 0.0), (math.nan, 0.0), (0.0, 0.0)))),
        (leader_key, _frame(GCS_SYSID, LeaderSetpoint(1.0, (0.0, 0.0), (0.0, 0.0), (1e4, 0.0)))),
        (leader_key, _frame(2, LeaderSetpoint(1.0, (0.0, 0.0), (1.2, 0.4), (0.0, 0.0)))),  # not from the GCS
        (leader_key, rng.randbytes(40)),
        (fence_key, _frame(2, ObstacleSet(0.0, ((10.0, 10.0),)))),  # not from the GCS
        (fence_key, _frame(GCS_SYSID, ObstacleSet(0.0, ((1e5, 0.0),)))),
        (fence_key, rng.randbytes(40)),
    ]
    return plan


def refused(key: str, payload: bytes) -> bool:
    try:
        FleetWire(254, KINDS, bounds=BOUNDS).decode(payload, key)
    except CodecError:
        return True
    return False


def test_the_garbage_plan_is_all_refused():
    plan = garbage_plan("flood", random.Random(1))
    assert len(plan) > 100
    assert [(k, p) for k, p in plan if not refused(k, p)] == []
    counts = Counter()
    for k, p in plan:
        try:
            FleetWire(254, KINDS, bounds=BOUNDS).decode(p, k)
        except RejectedMessage:
            counts["rejected"] += 1
        except CodecError:
            counts["decode_errors"] += 1
    assert counts["rejected"] > 50 and counts["decode_errors"] > 50  # both counters are exercised


def test_a_subscriber_counts_every_garbage_payload_and_still_gets_every_good_message():
    """5000 refused payloads interleaved with 500 good commands on one key, from one rogue publisher:
    the subscriber's drains return exactly the good ones, in order; its counters hold every refusal."""
    port = free_port()
    fleet_id = f"fl{os.getpid()}"
    key = keys.vehicle_key(fleet_id, 2, keys.ACTUATOR)
    plan = [(k, p) for k, p in garbage_plan(fleet_id, random.Random(2)) if k == key]
    rng = random.Random(3)
    wire = FleetWire(254, KINDS, bounds=BOUNDS)
    good = [ActuatorCommand(2, i * 0.01, (float(i % 7), -0.2)) for i in range(500)]
    sent = Counter()
    endpoint = f"tcp/127.0.0.1:{port}"
    with open_session(session_config("peer", listen=endpoint)) as listener_session, \
            open_session(session_config("peer", connect=endpoint, listen="tcp/127.0.0.1:0")) as rogue_session:
        victim = ZenohBus(listener_session, wire.encode, wire.decode, rejected=(RejectedMessage,))
        rogue = ZenohBus(rogue_session, bytes, lambda raw, k: raw)
        try:
            sub = victim.subscribe(key)
            assert rogue.wait_for_subscribers(key, WAIT_S)
            sender = FleetWire(2, KINDS)
            for i, message in enumerate(good):
                for _ in range(10):
                    _, payload = rng.choice(plan)
                    rogue.publish(key, payload)
                    sent["rejected" if isinstance(_refusal(wire, payload, key), RejectedMessage) else "decode_errors"] += 1
                rogue.publish(key, sender.encode(message))
            assert sub.wait_for_count(len(good), WAIT_S)
            received = sub.drain()
            counters = victim.counters()[key]
        finally:
            rogue.close()
            victim.close()
    assert received == [wire.round_trip(m) for m in good]
    assert counters["messages_received"] == len(good) + sum(sent.values())
    assert counters["decode_errors"] == sent["decode_errors"] > 1000
    assert counters["rejected"] == sent["rejected"] > 1000


def _refusal(wire: FleetWire, payload: bytes, key: str) -> Exception:
    try:
        wire.decode(payload, key)
    except CodecError as exc:
        return exc
    raise AssertionError(f"{key}: the payload was accepted")


class Rogue(threading.Thread):
    """Connects to the fleet's router, waits for the first state, publishes ``total`` refused payloads
    (the plan, round robin) on every key the fleet uses in batches of ``batch``, one batch each
    ``pace_sim_s`` of the fleet's sim time, counting them per key, and stays connected until ``stop``.
    A witness session counts the payloads the router delivers back to a subscriber: once it has them
    all, ``sim_time_when_delivered_s`` is the newest state time it has seen."""

    def __init__(self, endpoint: str, fleet_id: str, total: int, batch: int, pace_sim_s: float) -> None:
        super().__init__(daemon=True)
        self.endpoint, self.fleet_id, self.total = endpoint, fleet_id, total
        self.batch, self.pace_sim_s = batch, pace_sim_s
        self._delivered, self._newest_s = 0, 0.0
        self.plan = garbage_plan(fleet_id, random.Random(4))
        self._garbage = {(k, p) for k, p in self.plan}
        self._state_key = keys.vehicle_key(fleet_id, 2, keys.STATE)
        self._wire = FleetWire(254, KINDS)
        self.sent: Counter[str] = Counter()
        self.stop = threading.Event()
        self.error: BaseException | None = None
        self.flood_s: float | None = None
        self.sim_time_when_delivered_s: float | None = None

    def run(self) -> None:
        try:
            self._run()
        except BaseException as exc:  # reported to the test thread
            self.error = exc

    def _session(self) -> zenoh.Session:
        deadline = time.monotonic() + 60.0
        while True:
            try:
                return open_session(session_config("client", connect=self.endpoint))
            except NetworkOpenError:
                if time.monotonic() > deadline or self.stop.wait(0.2):
                    raise

    def _witnessed(self, raw: bytes, key: str) -> float | None:
        """None for a garbage payload, the sim time of a state of vehicle 2; ValueError (not queued) else."""
        if (key, raw) in self._garbage:
            return None
        if key == self._state_key:
            return self._wire.decode(raw, key).time_s
        raise ValueError("fleet traffic")

    def _run(self) -> None:
        with self._session() as session, self._session() as witness_session:
            bus = ZenohBus(session, bytes, lambda raw, key: raw)
            witness = ZenohBus(witness_session, bytes, self._witnessed)
            try:
                seen = witness.subscribe(f"fleet/{self.fleet_id}/**")
                if not seen.wait_for_count(1, 120.0):
                    raise AssertionError("the fleet never published a state")
                for key in {k for k, _ in self.plan}:
                    if not bus.wait_for_subscribers(key, WAIT_S):
                        raise AssertionError(f"nobody subscribes to {key}")
                started = time.perf_counter()
                deadline = time.monotonic() + 300.0
                for first in range(0, self.total, self.batch):
                    for i in range(first, min(self.total, first + self.batch)):
                        key, payload = self.plan[i % len(self.plan)]
                        bus.publish(key, payload)
                        self.sent[key] += 1
                    next_s = self._newest_s + self.pace_sim_s
                    while self._newest_s < next_s and time.monotonic() < deadline and not self.stop.is_set():
                        self._tally(seen, 1.0)
                self.flood_s = time.perf_counter() - started
                while self._delivered < self.total and time.monotonic() < deadline and not self.stop.is_set():
                    self._tally(seen, 1.0)
                if self._delivered == self.total:
                    self.sim_time_when_delivered_s = self._newest_s
                self.stop.wait(600.0)  # keep the session until the run is over
            finally:
                bus.close()
                witness.close()

    def _tally(self, seen, timeout_s: float) -> None:
        """Wait for what the witness heard; count the garbage delivered and the newest state time."""
        seen.wait_for_count(1, timeout_s)
        for item in seen.drain():
            if item is None:
                self._delivered += 1
            else:
                self._newest_s = max(self._newest_s, item)

    def sent_matching(self, key_exprs: list[str]) -> int:
        return sum(n for key, n in self.sent.items() if any(keys.key_matches(e, key) for e in key_exprs))


@pytest.mark.slow
def test_a_fleet_flooded_with_garbage_keeps_its_lockstep_and_its_trajectories(tmp_path):
    """10 000 refused payloads on every key of a running Case 1 fleet, 100 every 0.1 s of the first
    10 s of its 20 s of sim time (lockstep):
    no deadline is missed, the trajectories are the in-memory run's (1e-6 m), and the physics and every
    vehicle counted exactly the payloads sent on the keys they listen to."""
    duration_s, total = 20.0, 10_000
    fleet_id = f"flood{os.getpid()}"
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    rogue = Rogue(endpoint, fleet_id, total, batch=100, pace_sim_s=0.1)
    rogue.start()
    try:
        # unsigned: the decoders are what this exercises (tests/test_signing_fleet.py floods a signed fleet)
        result = run_distributed(CASE1, RunOptions(fleet_id=fleet_id, signing=False), duration_s, tmp_path,
                                 endpoint=endpoint)
    finally:
        rogue.stop.set()
        rogue.join(timeout=60.0)
    assert rogue.error is None, rogue.error
    assert sum(rogue.sent.values()) == total
    assert rogue.sim_time_when_delivered_s is not None, "the router did not deliver the whole flood"
    assert rogue.sim_time_when_delivered_s <= duration_s - 2.0, "the flood outlasted the run: counts would be partial"
    print(f"\nflood: {total} payloads sent over {rogue.flood_s:.2f} s of wall time, all delivered by sim time "
          f"{rogue.sim_time_when_delivered_s:.2f} s; the fleet ran {duration_s} s of sim time in "
          f"{result.metrics['wall_time_s']:.2f} s")

    memory = run_in_memory(SCENARIO, RunOptions(wire_fidelity=True), duration_s)
    assert result.metrics["lockstep_deadline_misses"] == 0
    assert np.abs(result.trajectory["position_m"] - memory.trajectory["position_m"]).max() <= 1e-6

    physics = result.metrics["physics_transport"]
    expected = rogue.sent_matching([keys.every_vehicle(fleet_id, keys.ACTUATOR),
                                    keys.every_vehicle(fleet_id, keys.HEARTBEAT)])
    assert physics["decode_errors"] + physics["rejected"] == expected > 1000
    assert physics["rejected"] > 0 and physics["decode_errors"] > 0
    for vehicle in SCENARIO.vehicles:
        report = result.metrics["vehicles"][vehicle.name]
        assert report["lockstep_input_misses"] == 0
        listens = [keys.vehicle_key(fleet_id, vehicle.sysid, keys.STATE), keys.every_vehicle(fleet_id, keys.POSITION),
                   keys.fleet_key(fleet_id, keys.LEADER), keys.fleet_key(fleet_id, keys.FENCE),
                   keys.vehicle_key(fleet_id, vehicle.sysid, keys.COMMAND),
                   keys.vehicle_key(fleet_id, vehicle.sysid, keys.MISSION)]
        dropped = report["transport"]["decode_errors"] + report["transport"]["rejected"]
        assert dropped == rogue.sent_matching(listens) > 500, vehicle.name
