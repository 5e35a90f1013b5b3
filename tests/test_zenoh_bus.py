"""The Zenoh transport: comms.zenoh_bus.ZenohBus and the network flags of comms.network.

Sessions talk over TCP on 127.0.0.1 only, on ports found free by binding a
socket to port 0, with multicast scouting off (the flags' default), so no test
sends or hears traffic beyond the loopback. Every wait is on a condition with a
timeout; nothing sleeps a fixed time.
"""

from __future__ import annotations

import argparse
import json
import logging
import socket
import subprocess
import sys
import textwrap
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import pytest
import zenoh

from comms.network import (
    NetworkConfigError,
    NetworkOpenError,
    add_network_arguments,
    open_session,
    zenoh_config,
)
from comms.zenoh_bus import COUNTER_NAMES, ZenohBus
from comms.ports import free_port

pytestmark = pytest.mark.timeout(60)

REPO_ROOT = Path(__file__).resolve().parent.parent
WAIT_S = 2.0  # upper bound of every wait that is expected to succeed


# -- a trivial codec: json of a small dataclass ------------------------------

@dataclass(frozen=True)
class Note:
    sender: str
    seq: int


def encode(note: Note) -> bytes:
    return json.dumps({"sender": note.sender, "seq": note.seq}).encode()


def decode(raw: bytes, key: str = "") -> Note:
    try:
        fields = json.loads(raw)  # JSONDecodeError and UnicodeDecodeError are ValueErrors
        return Note(str(fields["sender"]), int(fields["seq"]))
    except (KeyError, TypeError) as exc:
        raise ValueError(f"not a Note: {raw!r}") from exc


# -- helpers and fixtures -----------------------------------------------------


def parse(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    add_network_arguments(parser)
    return parser.parse_args(argv)


def get(config: zenoh.Config, key: str) -> object:
    return json.loads(config.get_json(key))


class Net:
    """Opens sessions from command-line flags and buses on them; closes them all at teardown."""

    def __init__(self) -> None:
        self.sessions: list[zenoh.Session] = []
        self.buses: list[ZenohBus] = []
        self.port = 0  # the listening port of the last peer_pair

    def session(self, *argv: str) -> zenoh.Session:
        session = open_session(zenoh_config(parse(list(argv))))
        self.sessions.append(session)
        return session

    def bus(self, session: zenoh.Session, decoder=decode) -> ZenohBus:
        bus = ZenohBus(session, encode, decoder)
        self.buses.append(bus)
        return bus

    def peer_pair(self) -> tuple[ZenohBus, ZenohBus]:
        """Two peers: one listening on a free loopback port, the other connecting to it."""
        port = self.port = free_port()
        a = self.session("--listen", f"tcp/127.0.0.1:{port}")
        b = self.session("--listen", "tcp/127.0.0.1:0", "--connect", f"tcp/127.0.0.1:{port}")
        return self.bus(a), self.bus(b)

    def close(self) -> None:
        for bus in reversed(self.buses):
            bus.close()
        for session in reversed(self.sessions):
            session.close()


@pytest.fixture
def net():
    n = Net()
    try:
        yield n
    finally:
        n.close()


def notes(sender: str, seqs) -> list[Note]:
    return [Note(sender, i) for i in seqs]


# -- delivery -----------------------------------------------------------------

def test_two_peers_on_loopback_exchange_messages_both_ways(net):
    a, b = net.peer_pair()
    from_a = b.subscribe("test/a/*")
    from_b = a.subscribe("test/b/*")
    assert a.wait_for_subscribers("test/a/x", WAIT_S)
    assert b.wait_for_subscribers("test/b/y", WAIT_S)

    for note in notes("a", range(3)):
        a.publish("test/a/x", note)
    b.publish("test/b/y", Note("b", 7))

    assert from_a.wait_for_count(3, WAIT_S)
    assert from_b.wait_for_count(1, WAIT_S)
    assert from_a.drain() == notes("a", range(3))
    assert from_b.drain() == [Note("b", 7)]


def test_router_relays_between_two_clients(net):
    port = free_port()
    net.session("--mode", "router", "--listen", f"tcp/127.0.0.1:{port}")
    a = net.bus(net.session("--mode", "client", "--connect", f"tcp/127.0.0.1:{port}"))
    b = net.bus(net.session("--mode", "client", "--connect", f"tcp/127.0.0.1:{port}"))
    at_a = a.subscribe("fleet/t/*/actuator")
    at_b = b.subscribe("fleet/t/all/**")
    assert b.wait_for_subscribers("fleet/t/2/actuator", WAIT_S)
    assert a.wait_for_subscribers("fleet/t/all/leader", WAIT_S)

    b.publish("fleet/t/2/actuator", Note("b", 1))
    a.publish("fleet/t/all/leader", Note("a", 2))

    assert at_a.wait_for_count(1, WAIT_S) and at_b.wait_for_count(1, WAIT_S)
    assert at_a.drain() == [Note("b", 1)]
    assert at_b.drain() == [Note("a", 2)]


def test_remote_only_subscription_hears_other_sessions_not_its_own(net):
    a, b = net.peer_pair()
    everything, others = a.subscribe("test/*/x"), a.subscribe("test/*/x", remote_only=True)
    assert b.wait_for_subscribers("test/b/x", WAIT_S) and a.wait_for_subscribers("test/a/x", WAIT_S)
    a.publish("test/a/x", Note("a", 1))
    b.publish("test/b/x", Note("b", 2))
    assert everything.wait_for_count(2, WAIT_S) and others.wait_for_count(1, WAIT_S)
    assert sorted(everything.drain(), key=lambda n: n.seq) == [Note("a", 1), Note("b", 2)]
    assert others.drain() == [Note("b", 2)]


def test_order_per_publisher_is_preserved_and_drain_returns_each_message_once(net):
    a, b = net.peer_pair()
    c = net.bus(net.session("--listen", "tcp/127.0.0.1:0", "--connect", f"tcp/127.0.0.1:{net.port}"))
    sub = b.subscribe("test/**")
    for bus, key in ((a, "test/a/1"), (a, "test/a/2"), (c, "test/c/1")):
        assert bus.wait_for_subscribers(key, WAIT_S)

    n = 300
    for i in range(n):  # three publishers, interleaved
        a.publish("test/a/1", Note("a1", i))
        a.publish("test/a/2", Note("a2", i))
        c.publish("test/c/1", Note("c1", i))
    assert sub.wait_for_count(3 * n, WAIT_S)
    got = sub.drain()
    assert len(got) == 3 * n
    for sender in ("a1", "a2", "c1"):
        assert [m.seq for m in got if m.sender == sender] == list(range(n))
    assert sub.drain() == []

    a.publish("test/a/1", Note("a1", n))
    assert sub.wait_for_count(1, WAIT_S)
    assert sub.drain() == [Note("a1", n)]
    assert sub.pending() == 0


def test_ping_pong_in_lockstep_never_loses_a_wakeup(net):
    """Each side waits for the other's message before sending the next: 200 round trips."""
    a, b = net.peer_pair()
    pings, pongs = b.subscribe("test/ping"), a.subscribe("test/pong")
    assert a.wait_for_subscribers("test/ping", WAIT_S) and b.wait_for_subscribers("test/pong", WAIT_S)
    rounds = 200
    echoed: list[int] = []

    def echo() -> None:
        while len(echoed) < rounds and pings.wait_for_count(1, WAIT_S):
            for note in pings.drain():
                echoed.append(note.seq)
                b.publish("test/pong", Note("b", note.seq))

    worker = threading.Thread(target=echo)
    worker.start()
    try:
        for i in range(rounds):
            a.publish("test/ping", Note("a", i))
            assert pongs.wait(lambda pending: len(pending) >= 1, WAIT_S), f"round {i} timed out"
            assert pongs.drain() == [Note("b", i)]
    finally:
        worker.join(2 * WAIT_S)
    assert echoed == list(range(rounds))


# -- bad payloads and counters ------------------------------------------------

def test_bad_payloads_are_counted_and_dropped(net):
    a, b = net.peer_pair()
    sub = b.subscribe("test/bad")
    assert a.wait_for_subscribers("test/bad", WAIT_S)
    raw = net.sessions[0].declare_publisher("test/bad")  # a's session, bypassing the codec
    try:
        raw.put(b"\xff\xfe not json")
        raw.put(b'{"sender": "a"}')  # json, but not a Note
        a.publish("test/bad", Note("a", 3))  # same key, from the bus's own publisher
        assert sub.wait(lambda pending: any(m.seq == 3 for m in pending), WAIT_S)
    finally:
        raw.undeclare()

    assert sub.drain() == [Note("a", 3)]
    counts = b.counters()["test/bad"]
    assert counts["decode_errors"] == 2
    assert counts["messages_received"] == 3


def test_frames_the_signing_policy_refuses_are_counted_apart_from_unreadable_ones(net):
    """signature_rejected counts refused frames (unsigned, wrong key, replayed), decode_errors garbage."""
    from comms.messages import ActuatorCommand
    from comms.signing_key import SigningKey
    from comms.wire import FleetWire

    key = SigningKey.generate()
    a, _ = net.peer_pair()
    receiver = FleetWire(250, {2: "usv"}, key)
    b = net.bus(net.sessions[1], decoder=receiver.decode)
    sub = b.subscribe("fleet/t/2/actuator")
    assert a.wait_for_subscribers("fleet/t/2/actuator", WAIT_S)
    good = FleetWire(2, {2: "usv"}, key).encode(ActuatorCommand(2, 0.5, (1.0, 2.0)))
    raw = net.sessions[0].declare_publisher("fleet/t/2/actuator")
    try:
        raw.put(FleetWire(2, {2: "usv"}).encode(ActuatorCommand(2, 0.0, (9.0, 9.0))))
        raw.put(FleetWire(2, {2: "usv"}, SigningKey.generate()).encode(ActuatorCommand(2, 0.0, (9.0, 9.0))))
        raw.put(good)
        raw.put(good)  # replayed
        raw.put(b"\xfd not a frame")
        raw.put(FleetWire(2, {2: "usv"}, key).encode(ActuatorCommand(2, 1.0, (3.0, 4.0))))
        assert sub.wait(lambda pending: any(m.time_s == 1.0 for m in pending), WAIT_S)
    finally:
        raw.undeclare()
    assert sub.drain() == [ActuatorCommand(2, 0.5, (1.0, 2.0)), ActuatorCommand(2, 1.0, (3.0, 4.0))]
    counts = b.counters()["fleet/t/2/actuator"]
    assert (counts["messages_received"], counts["signature_rejected"], counts["decode_errors"]) == (6, 3, 1)
    assert receiver.rejections() == {"unsigned": 1, "bad_signature": 1, "replay": 1, "stale": 0}


def test_decode_raising_something_else_is_counted_logged_and_the_callback_survives(net, caplog):
    def fragile(raw: bytes, key: str) -> Note:
        note = decode(raw)
        if note.seq < 0:
            raise RuntimeError("codec bug")
        return note

    port = free_port()
    a = net.bus(net.session("--listen", f"tcp/127.0.0.1:{port}"))
    b = net.bus(net.session("--listen", "tcp/127.0.0.1:0", "--connect", f"tcp/127.0.0.1:{port}"),
                decoder=fragile)
    sub = b.subscribe("test/x")
    assert a.wait_for_subscribers("test/x", WAIT_S)
    with caplog.at_level(logging.ERROR, logger="comms.zenoh_bus"):
        a.publish("test/x", Note("a", -1))
        a.publish("test/x", Note("a", 1))
        assert sub.wait_for_count(1, WAIT_S)
    assert sub.drain() == [Note("a", 1)]
    assert b.counters()["test/x"]["decode_errors"] == 1
    assert any("decode raised" in r.getMessage() for r in caplog.records)


def test_counters_add_up_on_both_sides(net):
    a, b = net.peer_pair()
    sub = b.subscribe("test/*")
    sent = {"test/one": notes("a", range(5)), "test/two": notes("a", range(100, 112))}
    for key in sent:
        assert a.wait_for_subscribers(key, WAIT_S)
    for key, batch in sent.items():
        for note in batch:
            a.publish(key, note)
    assert sub.wait_for_count(sum(map(len, sent.values())), WAIT_S)
    sub.drain()

    out, into = a.counters(), b.counters()
    for key, batch in sent.items():
        size = sum(len(encode(n)) for n in batch)
        assert out[key] == {"messages_sent": len(batch), "bytes_sent": size,
                            "messages_received": 0, "bytes_received": 0, "decode_errors": 0, "rejected": 0,
                            "signature_rejected": 0}
        assert into[key] == {"messages_sent": 0, "bytes_sent": 0,
                             "messages_received": len(batch), "bytes_received": size, "decode_errors": 0,
                             "rejected": 0, "signature_rejected": 0}
    assert set(a.totals()) == set(COUNTER_NAMES)
    assert a.totals()["bytes_sent"] == b.totals()["bytes_received"] == sum(
        len(encode(n)) for batch in sent.values() for n in batch)
    # a snapshot is a plain dict, detached from the bus
    out["test/one"]["messages_sent"] = -1
    assert a.counters()["test/one"]["messages_sent"] == 5


# -- wait ---------------------------------------------------------------------

def test_wait_returns_true_as_soon_as_the_predicate_holds(net):
    a, b = net.peer_pair()
    sub = b.subscribe("test/tick")
    assert a.wait_for_subscribers("test/tick", WAIT_S)
    senders = ["1", "2", "3"]

    def publish_tick() -> None:
        for s in senders:
            a.publish("test/tick", Note(s, 42))

    worker = threading.Thread(target=publish_tick)
    start = time.monotonic()
    worker.start()
    try:
        done = sub.wait(lambda pending: {m.sender for m in pending if m.seq == 42} >= set(senders), 10.0)
        elapsed = time.monotonic() - start
    finally:
        worker.join(WAIT_S)
    assert done
    assert elapsed < WAIT_S  # well before its 10 s timeout
    assert sorted(m.sender for m in sub.drain()) == senders

    # a predicate that already holds returns at once, even with nothing arriving
    start = time.monotonic()
    assert sub.wait(lambda pending: True, 10.0)
    assert time.monotonic() - start < 0.5


def test_wait_returns_false_at_the_timeout(net):
    a, b = net.peer_pair()
    sub = b.subscribe("test/never")
    start = time.monotonic()
    assert not sub.wait(lambda pending: len(pending) > 0, 0.3)
    elapsed = time.monotonic() - start
    assert 0.3 <= elapsed < WAIT_S
    assert not sub.wait_for_count(1, 0.0)


def test_a_waiter_for_a_batch_is_woken_once_it_is_complete_not_by_each_message(net):
    """The predicate is evaluated as each message arrives, on zenoh's callback thread, and the waiting thread
    is woken once it holds: a wait for 20 messages, sent one by one, calls its predicate on the waiting thread
    twice (on entry and on the wake-up), not once for each, and returns with all 20 pending."""
    a, b = net.peer_pair()
    sub = b.subscribe("test/batch")
    assert a.wait_for_subscribers("test/batch", WAIT_S)
    waiter = threading.get_ident()
    calls_on_waiter = 0

    def twenty(pending) -> bool:
        nonlocal calls_on_waiter
        calls_on_waiter += threading.get_ident() == waiter
        return len(pending) >= 20

    observer = b.subscribe("test/batch")  # the sender sends the next message once this one has heard the last

    def send_one_by_one() -> None:
        for i, note in enumerate(notes("a", range(20))):
            a.publish("test/batch", note)
            observer.wait_for_count(i + 1, WAIT_S)

    sender = threading.Thread(target=send_one_by_one)
    sender.start()
    try:
        assert sub.wait(twenty, WAIT_S)
    finally:
        sender.join(WAIT_S)
    assert calls_on_waiter <= 2
    assert sub.drain() == notes("a", range(20))


def test_wait_returns_false_when_the_subscription_is_closed(net):
    a, b = net.peer_pair()
    sub = b.subscribe("test/never")
    closer = threading.Timer(0.05, sub.close)
    start = time.monotonic()
    closer.start()
    try:
        assert not sub.wait(lambda pending: False, 10.0)
    finally:
        closer.join(WAIT_S)
    assert time.monotonic() - start < WAIT_S


# -- lifecycle and keys -------------------------------------------------------

def test_close_undeclares_everything(net):
    a, b = net.peer_pair()
    b.subscribe("test/k")
    b.publish("test/other", Note("b", 0))
    assert a.wait_for_subscribers("test/k", WAIT_S)

    b.close()
    assert a.wait_for_subscribers("test/k", WAIT_S, present=False)
    with pytest.raises(RuntimeError, match="closed"):
        b.publish("test/other", Note("b", 1))
    with pytest.raises(RuntimeError, match="closed"):
        b.subscribe("test/k")
    b.close()  # idempotent
    assert b.closed


def test_publish_and_subscribe_reject_bad_keys(net):
    a, _ = net.peer_pair()
    with pytest.raises(ValueError, match="concrete key"):
        a.publish("test/*", Note("a", 0))
    with pytest.raises(ValueError, match="empty chunks"):
        a.publish("test//x", Note("a", 0))
    with pytest.raises(ValueError, match="cannot subscribe"):
        a.subscribe("test/x/")


def test_a_process_that_forgets_to_close_still_exits():
    """zenoh-python keeps a non-daemon thread per Python callback; the bus's shutdown hook undeclares it."""
    script = textwrap.dedent(f"""
        import zenoh
        from comms.network import open_session, zenoh_config
        from comms.zenoh_bus import ZenohBus
        import argparse
        args = argparse.Namespace(listen=["tcp/127.0.0.1:0"])
        bus = ZenohBus(open_session(zenoh_config(args)), bytes, lambda raw, key: bytes(raw))
        sub = bus.subscribe("test/k")
        bus.publish("test/k", b"x")
        assert sub.wait_for_count(1, {WAIT_S})
        print("done")
    """)
    result = subprocess.run([sys.executable, "-c", script], cwd=REPO_ROOT, capture_output=True,
                            text=True, timeout=20)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "done"


# -- network flags --------------------------------------------------------------

def test_network_flags_defaults_are_peer_without_multicast():
    config = zenoh_config(parse([]))
    assert get(config, "mode") == "peer"
    assert get(config, "scouting/multicast/enabled") is False


def test_network_flags_reach_the_config():
    config = zenoh_config(parse([
        "--mode", "client", "--connect", "tcp/127.0.0.1:7447", "--connect", "tcp/[::1]:7448",
        "--listen", "tcp/127.0.0.1:0", "--multicast-scouting",
    ]))
    assert get(config, "mode") == "client"
    assert get(config, "connect/endpoints") == ["tcp/127.0.0.1:7447", "tcp/[::1]:7448"]
    assert get(config, "listen/endpoints") == ["tcp/127.0.0.1:0"]
    assert get(config, "scouting/multicast/enabled") is True


@pytest.mark.parametrize("flag", ["--connect", "--listen"])
@pytest.mark.parametrize("endpoint", [
    "nonsense", "tcp/127.0.0.1", "tcp/127.0.0.1:99999", "tcp/:7447", "foo/127.0.0.1:7447",
    "tcp/127.0.0.1:x", " tcp/127.0.0.1:7447", "",
])
def test_a_bad_endpoint_is_one_clear_error(flag, endpoint):
    with pytest.raises(NetworkConfigError) as err:
        zenoh_config(parse([flag, endpoint]))
    message = str(err.value)
    assert message.startswith(f"{flag} {endpoint!r}: ")
    assert "\n" not in message and ".rs" not in message


def test_port_zero_is_for_listening_only():
    zenoh_config(parse(["--listen", "tcp/127.0.0.1:0"]))
    with pytest.raises(NetworkConfigError, match="out of range 1..65535"):
        zenoh_config(parse(["--connect", "tcp/127.0.0.1:0"]))


def test_a_missing_config_file_is_one_clear_error(tmp_path):
    missing = tmp_path / "nope.json5"
    with pytest.raises(NetworkConfigError, match=r"--config .*nope\.json5.*cannot read it: No such file"):
        zenoh_config(parse(["--config", str(missing)]))


def test_an_invalid_config_file_is_one_clear_error(tmp_path):
    broken = tmp_path / "broken.json5"
    broken.write_text("{ mode: ")
    with pytest.raises(NetworkConfigError, match=r"not a valid Zenoh configuration: line 1, column 9") as err:
        zenoh_config(parse(["--config", str(broken)]))
    assert "\n" not in str(err.value)
    wrong = tmp_path / "wrong.json5"
    wrong.write_text("{ mode: 'banana' }")
    with pytest.raises(NetworkConfigError, match="unknown variant `banana`"):
        zenoh_config(parse(["--config", str(wrong)]))


def test_flags_override_the_config_file_which_overrides_the_defaults(tmp_path):
    path = tmp_path / "zenoh.json5"
    path.write_text(textwrap.dedent("""
        // a standard Zenoh configuration file
        {
          mode: "client",
          connect: { endpoints: ["tcp/127.0.0.1:7447"] },
          scouting: { multicast: { enabled: true } },
        }
    """))
    from_file = zenoh_config(parse(["--config", str(path)]))
    assert get(from_file, "mode") == "client"
    assert get(from_file, "connect/endpoints") == ["tcp/127.0.0.1:7447"]
    assert get(from_file, "scouting/multicast/enabled") is True

    flags = zenoh_config(parse(["--config", str(path), "--mode", "peer", "--no-multicast-scouting",
                                "--connect", "tcp/127.0.0.1:7500"]))
    assert get(flags, "mode") == "peer"
    assert get(flags, "connect/endpoints") == ["tcp/127.0.0.1:7500"]
    assert get(flags, "scouting/multicast/enabled") is False


def test_a_client_needs_somewhere_to_connect():
    with pytest.raises(NetworkConfigError, match="--mode client: needs a router"):
        zenoh_config(parse(["--mode", "client"]))


def test_failing_to_open_is_one_clear_error():
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        with pytest.raises(NetworkOpenError, match="Address already in use") as err:
            open_session(zenoh_config(parse(["--listen", f"tcp/127.0.0.1:{port}"])))
        assert "\n" not in str(err.value) and ".rs" not in str(err.value)
    nobody = free_port()
    with pytest.raises(NetworkOpenError, match="Unable to connect"):
        open_session(zenoh_config(parse(["--mode", "client", "--connect", f"tcp/127.0.0.1:{nobody}"])))
