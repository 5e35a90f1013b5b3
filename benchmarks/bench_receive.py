"""Benchmark: a receiver's CPU per zenoh sample, Python callback against a FIFO channel read.

    .venv/bin/python benchmarks/bench_receive.py [--messages N] [--rate HZ] [--repeats R] [--tiny] [--out DIR]

A router in this process; a sender process puts ``--messages`` 60-byte
payloads, paced at ``--rate`` a second over five keys (about what the
launcher of a Case 1 lockstep fleet hears); a receiver process takes them in
its main thread one of two ways, in turn, ``--repeats`` rounds:

- ``callback``: the way every fleet process receives (comms/zenoh_bus.py): a
  ``zenoh.handlers.Callback`` run in zenoh's thread appends the payload and its
  key to a queue under a condition, which wakes the main thread;
- ``channel``: the way the naive floor of bench_distributed.py receives
  (benchmarks/floor_node.py): a ``zenoh.handlers.FifoChannel`` the main thread
  reads with blocking ``recv``; no Python runs in zenoh's thread.

Each figure is the receiver's CPU time (user + system, every thread) from
its first sample to the sender's end marker, over the samples. No decode, no
verification: what taking a sample into Python costs. Writes
runs/bench/receive.json.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import threading
import time
from collections import deque
from pathlib import Path

import zenoh

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from floor_node import router_config, session_config  # noqa: E402
from harness import BenchResult, add_common_arguments, figure  # noqa: E402

from comms.ports import free_port  # noqa: E402

MODES = ("callback", "channel")
KEYS = 5
PAYLOAD_BYTES = 60  # a sample's sequence number, then zeros
PROBE = b"p"  # before the stream: the sender's probes, which the receiver answers on READY_KEY
LAST = b""  # after the stream, on a data key; then the end marker
READY_KEY = "receive/ready"
END_KEY = "receive/end"
DATA_KEYS = "receive/data/**"
CHANNEL_CAPACITY = 1 << 17  # more than any run sends: the sender never blocks on a full channel
STARTUP_TIMEOUT_S = 120.0
RUN_TIMEOUT_S = 300.0


class _Count:
    """What the receiver took: probes answered with a ready (once every data key has brought one), then the
    stream counted and timed from its first sample."""

    def __init__(self, session: zenoh.Session) -> None:
        self.session = session
        self.probed: set[str] = set()
        self.samples = 0
        self.cpu0: float | None = None

    def take(self, raw: bytes, key: str) -> None:
        if raw == PROBE:
            self.probed.add(key)
            if len(self.probed) == KEYS:
                self.session.put(READY_KEY, b"")  # again at every later probe: a lost ready is said again
            return
        if self.cpu0 is None:
            self.cpu0 = time.process_time()
        self.samples += 1


def receive(mode: str, endpoint: str) -> None:
    """The receiver: print ``{"samples": N, "cpu_s": S}``, from its first sample to the end marker."""
    session = zenoh.open(session_config(endpoint))
    count = _Count(session)
    if mode == "callback":
        cond, queue, ended = threading.Condition(threading.Lock()), deque(), threading.Event()

        def on_sample(sample: zenoh.Sample) -> None:
            item = (sample.payload.to_bytes(), str(sample.key_expr))
            with cond:
                queue.append(item)
                cond.notify_all()

        subs = [session.declare_subscriber(DATA_KEYS, zenoh.handlers.Callback(on_sample, lambda: None)),
                session.declare_subscriber(END_KEY, zenoh.handlers.Callback(lambda _sample: ended.set(),
                                                                            lambda: None))]
        # the stream ends at its LAST sample, which the data subscription's thread hands over after every other:
        # the end marker has a subscription, and so a thread, of its own and may be handed over first
        last_seen = False
        while not last_seen:
            with cond:
                while not queue:
                    if not cond.wait(RUN_TIMEOUT_S):
                        raise SystemExit(f"bench_receive: no sample for {RUN_TIMEOUT_S:.0f} s")
                items = list(queue)
                queue.clear()
            for raw, key in items:
                if raw == LAST:
                    last_seen = True
                else:
                    count.take(raw, key)
        ended.wait(RUN_TIMEOUT_S)
    else:
        data = session.declare_subscriber(DATA_KEYS, zenoh.handlers.FifoChannel(CHANNEL_CAPACITY))
        end = session.declare_subscriber(END_KEY, zenoh.handlers.FifoChannel(1))
        subs = [data, end]
        while True:
            sample = data.recv()
            raw, key = sample.payload.to_bytes(), str(sample.key_expr)
            if raw == LAST:  # the sender's last data sample: the end marker follows
                end.recv()
                break
            count.take(raw, key)
    cpu_s = time.process_time() - (count.cpu0 or time.process_time())
    for s in subs:
        s.undeclare()
    session.close()
    print(json.dumps({"samples": count.samples, "cpu_s": cpu_s}), flush=True)


def send(endpoint: str, messages: int, rate_hz: float) -> None:
    """The sender: a probe on every data key until the receiver says it has heard one on each (so no
    sample of the stream meets a route still being set up), then ``messages`` payloads paced at
    ``rate_hz``, then an empty payload on the data keys and the end marker."""
    session = zenoh.open(session_config(endpoint))
    ready = session.declare_subscriber(READY_KEY, zenoh.handlers.FifoChannel(1 << 10))
    publishers = [session.declare_publisher(f"receive/data/{i}", congestion_control=zenoh.CongestionControl.BLOCK)
                  for i in range(KEYS)]
    end = session.declare_publisher(END_KEY, congestion_control=zenoh.CongestionControl.BLOCK)
    deadline = time.monotonic() + STARTUP_TIMEOUT_S
    while ready.try_recv() is None:
        if time.monotonic() > deadline:
            raise SystemExit("bench_receive: the receiver never said it had heard every data key")
        for p in publishers:
            p.put(PROBE)
        time.sleep(0.02)  # the probes' pace, until the receiver answers (bounded by the deadline)
    period_s, next_s = 1.0 / rate_hz, time.perf_counter()
    for k in range(messages):
        publishers[k % KEYS].put(k.to_bytes(8, "little") + bytes(PAYLOAD_BYTES - 8))
        next_s += period_s
        pause = next_s - time.perf_counter()
        if pause > 0:
            time.sleep(pause)  # the pace of the stream is the experiment
    publishers[0].put(LAST)
    end.put(b"")
    time.sleep(0.5)  # let the last samples leave before the session closes
    session.close()


def one_round(mode: str, messages: int, rate_hz: float) -> dict:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    here = [sys.executable, str(Path(__file__).resolve())]
    with zenoh.open(router_config(endpoint)):
        receiver = subprocess.Popen([*here, "--receiver", mode, "--endpoint", endpoint], stdout=subprocess.PIPE,
                                    text=True)
        try:
            subprocess.run([*here, "--sender", "--endpoint", endpoint, "--messages", str(messages),
                            "--rate", repr(rate_hz)], check=True, timeout=RUN_TIMEOUT_S)
            out, _ = receiver.communicate(timeout=RUN_TIMEOUT_S)
        finally:
            if receiver.poll() is None:
                receiver.kill()
                receiver.wait()
    return json.loads(out.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--messages", type=int, default=20_000)
    parser.add_argument("--rate", type=float, default=3000.0, help="samples a second (default: %(default)s)")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--receiver", choices=MODES, help=argparse.SUPPRESS)
    parser.add_argument("--sender", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--endpoint", help=argparse.SUPPRESS)
    add_common_arguments(parser)
    args = parser.parse_args(argv)
    if args.receiver:
        receive(args.receiver, args.endpoint)
        return 0
    if args.sender:
        send(args.endpoint, args.messages, args.rate)
        return 0
    if args.tiny:
        args.messages, args.repeats = 500, 1
    bench = BenchResult("receive", "a receiver's CPU per zenoh sample: Python callback against a FIFO channel read",
                        {"messages": args.messages, "rate_hz": args.rate, "repeats": args.repeats})
    per_sample: dict[str, list[float]] = {m: [] for m in MODES}
    for _ in range(args.repeats):
        for mode in MODES:
            run = one_round(mode, args.messages, args.rate)
            if run["samples"] != args.messages:
                raise SystemExit(f"bench_receive: the {mode} receiver took {run['samples']} of {args.messages} samples")
            per_sample[mode].append(1e6 * run["cpu_s"] / run["samples"])
    for mode in MODES:
        bench.add_row("receiver CPU per sample", mode, {}, {"cpu_per_sample": figure(per_sample[mode], "us")})
    ratios = [c / f for c, f in zip(per_sample["callback"], per_sample["channel"])]
    bench.add_row("receiver CPU per sample", "callback over channel, round by round", {},
                  {"ratio": figure(ratios, "x")})
    bench.finish(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
