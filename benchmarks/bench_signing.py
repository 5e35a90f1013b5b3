"""Benchmark: what MAVLink 2 signing costs per frame, encode + sign and verify + decode.

    .venv/bin/python benchmarks/bench_signing.py [--frames N] [--repeats R]

For the fleet's busiest frames (ODOMETRY states, HIL_ACTUATOR_CONTROLS
commands, LOCAL_POSITION_NED broadcasts) and a HEARTBEAT (the pymavlink
packing path), FleetWire.encode and FleetWire.decode are timed with and
without the key; each figure is the best of R repeats of N frames, in
microseconds per frame. Decoding a signed frame includes the signature check
and the replay window (every frame a new timestamp, as on the wire).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from comms import keys  # noqa: E402
from comms.messages import ActuatorCommand, PositionBroadcast, UsvStateMsg  # noqa: E402
from comms.signing_key import SigningKey  # noqa: E402
from comms.wire import PHYSICS_SYSID, FleetWire, HeartbeatMsg  # noqa: E402

KINDS = {2: "usv"}
CASES = [
    ("ODOMETRY (state)", PHYSICS_SYSID, keys.vehicle_key("bench", 2, keys.STATE),
     UsvStateMsg(2, 12.34, 5.0, -3.0, 0.7, 1.2, 0.05, 0.01)),
    ("HIL_ACTUATOR_CONTROLS", 2, keys.vehicle_key("bench", 2, keys.ACTUATOR), ActuatorCommand(2, 12.34, (80.0, -4.5))),
    ("LOCAL_POSITION_NED", 2, keys.vehicle_key("bench", 2, keys.POSITION),
     PositionBroadcast(2, 12.34, 5.0, -3.0, 0.0, 1.1, 0.4)),
    ("HEARTBEAT", 2, keys.vehicle_key("bench", 2, keys.HEARTBEAT), HeartbeatMsg(2, 11, 4, 1)),
]


def best_us(run, frames: int, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        started = time.perf_counter()
        run()
        best = min(best, time.perf_counter() - started)
    return 1e6 * best / frames


def measure(sysid: int, key: str, message, signing_key: SigningKey | None, frames: int, repeats: int):
    sender = FleetWire(sysid, KINDS, signing_key)
    encode_us = best_us(lambda: [sender.encode(message) for _ in range(frames)], frames, repeats)
    decode_us = float("inf")
    for _ in range(repeats):  # fresh frames and a fresh receiver each repeat: no replay
        payloads = [sender.encode(message) for _ in range(frames)]
        receiver = FleetWire(PHYSICS_SYSID if sysid != PHYSICS_SYSID else 3, KINDS, signing_key)
        decode_us = min(decode_us, best_us(lambda: [receiver.decode(p, key) for p in payloads], frames, 1))
    return encode_us, decode_us, len(payloads[0])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=20_000)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    key = SigningKey.generate()
    print(f"{'frame':>22} {'bytes':>11} {'encode us':>17} {'decode us':>17} {'signing adds us':>16}")
    print(f"{'':>22} {'plain/sign':>11} {'plain / signed':>17} {'plain / verified':>17} {'enc + dec':>16}")
    for name, sysid, topic, message in CASES:
        e0, d0, n0 = measure(sysid, topic, message, None, args.frames, args.repeats)
        e1, d1, n1 = measure(sysid, topic, message, key, args.frames, args.repeats)
        print(f"{name:>22} {n0:>5}/{n1:<5} {e0:>8.2f} / {e1:<6.2f} {d0:>8.2f} / {d1:<6.2f} {e1 - e0 + d1 - d0:>16.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
