"""The naive floor of bench_distributed.py: a lockstep tick's messages and nothing else, on bare zenoh and pymavlink.

    floor_node.py clock --vehicles N --ticks T --connect ENDPOINT [--key-file FILE]
    floor_node.py echo --sysid I --connect ENDPOINT [--key-file FILE]

Per tick the clock (the physics' place, sysid 250) publishes one ODOMETRY
frame to each vehicle and waits for each vehicle's HIL_ACTUATOR_CONTROLS
stamped with that tick's time; each echo (a vehicle's place) answers every
state it gets with one command. Frames are packed and read by pymavlink
(common dialect; ``MAVLink.decode`` of each zenoh sample, one whole frame),
signed and checked with pymavlink's MAVLink 2 signing when ``--key-file`` names a
key (64 hex digits), and carried by zenoh sessions in client mode, a declared
publisher per key and a FIFO subscriber read with blocking ``recv``. No
project code: this is what the exchange costs written the plain way, the floor
the product's lockstep is measured against. The clock prints one JSON line,
``{"ticks": T, "wall_time_s": ...}``, the wall time of its ticks; an empty
sample on a vehicle's state key tells its echo to end.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import zenoh
from pymavlink.dialects.v20 import common as mavlink2

PREFIX = "floor"
CLOCK_SYSID = 250
COMPONENT = 1
DT_US = 10_000  # a 100 Hz tick
SIGNING_EPOCH_UNIX_S = 1420070400  # MAVLink 2 signing timestamps count 10 us from 2015-01-01
READY_EVERY_S = 0.1
STARTUP_TIMEOUT_S = 120.0
UNKNOWN_COVARIANCE = [math.nan] + [0.0] * 20


def session_config(endpoint: str) -> zenoh.Config:
    """A client of the benchmark's router at ``endpoint``."""
    config = zenoh.Config()
    config.insert_json5("mode", '"client"')
    config.insert_json5("connect/endpoints", json.dumps([endpoint]))
    config.insert_json5("scouting/multicast/enabled", "false")
    return config


def router_config(endpoint: str) -> zenoh.Config:
    """The benchmark's router, listening on ``endpoint``."""
    config = zenoh.Config()
    config.insert_json5("mode", '"router"')
    config.insert_json5("listen/endpoints", json.dumps([endpoint]))
    config.insert_json5("scouting/multicast/enabled", "false")
    return config


def mavlink(sysid: int, key: bytes | None) -> mavlink2.MAVLink:
    """A pymavlink MAVLink 2 sender and receiver, signing and checking with ``key`` when given."""
    mav = mavlink2.MAVLink(None, srcSystem=sysid, srcComponent=COMPONENT)
    if key is not None:
        mav.signing.secret_key = key
        mav.signing.link_id = sysid % 256
        mav.signing.timestamp = int((time.time() - SIGNING_EPOCH_UNIX_S) * 100_000)
        mav.signing.sign_outgoing = True
    return mav


def pack(mav: mavlink2.MAVLink, message: mavlink2.MAVLink_message) -> bytes:
    """The frame of ``message``, numbered as ``MAVLink.send`` numbers it."""
    frame = message.pack(mav)
    mav.seq = (mav.seq + 1) % 256
    return frame


def read_key(path: Path | None) -> bytes | None:
    return None if path is None else bytes.fromhex(path.read_text(encoding="utf-8").strip())


def clock(args: argparse.Namespace) -> None:
    key = read_key(args.key_file)
    mav = mavlink(CLOCK_SYSID, key)
    sysids = range(1, args.vehicles + 1)
    with zenoh.open(session_config(args.connect)) as session:
        publishers = {i: session.declare_publisher(f"{PREFIX}/{i}/state") for i in sysids}
        commands = session.declare_subscriber(f"{PREFIX}/*/actuator")
        ready = session.declare_subscriber(f"{PREFIX}/*/ready")
        seen: set[str] = set()
        deadline = time.monotonic() + STARTUP_TIMEOUT_S
        while len(seen) < args.vehicles:
            if time.monotonic() > deadline:
                raise SystemExit(f"floor clock: only {len(seen)} of {args.vehicles} echoes ready after "
                                 f"{STARTUP_TIMEOUT_S:g} s")
            sample = ready.try_recv()
            if sample is None:
                time.sleep(0.01)  # start-up only: the echoes announce themselves every READY_EVERY_S
                continue
            seen.add(str(sample.key_expr))
        started = time.perf_counter()
        for k in range(args.ticks):
            t_us = k * DT_US
            for i, publisher in publishers.items():
                publisher.put(pack(mav, mav.odometry_encode(
                    t_us, mavlink2.MAV_FRAME_LOCAL_NED, mavlink2.MAV_FRAME_BODY_FRD, 1.0, 2.0, 0.0,
                    [0.98877, 0.0, 0.0, 0.14944], 1.2, 0.0, 0.0, 0.0, 0.0, 0.01, UNKNOWN_COVARIANCE, UNKNOWN_COVARIANCE)))
            answered: set[int] = set()
            while len(answered) < args.vehicles:
                command = mav.decode(bytearray(commands.recv().payload.to_bytes()))
                if command.time_usec == t_us:
                    answered.add(command.get_srcSystem())
        wall_s = time.perf_counter() - started
        for publisher in publishers.values():
            publisher.put(b"")
    print(json.dumps({"ticks": args.ticks, "wall_time_s": wall_s}), flush=True)


def echo(args: argparse.Namespace) -> None:
    key = read_key(args.key_file)
    mav = mavlink(args.sysid, key)
    controls = [0.2, 0.4] + [0.0] * 14
    with zenoh.open(session_config(args.connect)) as session:
        states = session.declare_subscriber(f"{PREFIX}/{args.sysid}/state")
        command = session.declare_publisher(f"{PREFIX}/{args.sysid}/actuator")
        ready = session.declare_publisher(f"{PREFIX}/{args.sysid}/ready")
        sample = None
        announced = 0.0
        deadline = time.monotonic() + STARTUP_TIMEOUT_S
        while sample is None:
            now = time.monotonic()
            if now > deadline:
                raise SystemExit(f"floor echo {args.sysid}: no state within {STARTUP_TIMEOUT_S:g} s")
            if now - announced >= READY_EVERY_S:
                ready.put(b"ready")
                announced = now
            sample = states.try_recv()
            if sample is None:
                time.sleep(0.005)  # start-up only: until the clock's first state
        while True:
            payload = sample.payload.to_bytes()
            if not payload:
                break
            state = mav.decode(bytearray(payload))
            command.put(pack(mav, mav.hil_actuator_controls_encode(state.time_usec, controls, 0, 0)))
            sample = states.recv()


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("role", choices=("clock", "echo"))
    p.add_argument("--vehicles", type=int, default=5, help="clock: echoes to wait for (default: %(default)s)")
    p.add_argument("--ticks", type=int, default=2000, help="clock: ticks to run (default: %(default)s)")
    p.add_argument("--sysid", type=int, default=1, help="echo: its vehicle (default: %(default)s)")
    p.add_argument("--connect", required=True, help="the router's endpoint, e.g. tcp/127.0.0.1:7447")
    p.add_argument("--key-file", type=Path, default=None, help="sign and check with this key (64 hex digits); "
                   "without it, unsigned")
    args = p.parse_args(argv)
    (clock if args.role == "clock" else echo)(args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
