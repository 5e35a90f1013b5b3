"""The transport floor's two roles, for bench_distributed.py: the message pattern
of a lockstep tick with no control math.

    floor_node.py clock --vehicles N --ticks T [network flags]   # one state out per vehicle, waits for N commands
    floor_node.py echo --sysid I [network flags]                  # answers each state with one command
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from comms import keys  # noqa: E402
from comms.messages import ActuatorCommand, UsvStateMsg  # noqa: E402
from comms.network import add_network_arguments  # noqa: E402
from comms.runtime import ProcessBus  # noqa: E402
from comms.wire import PHYSICS_SYSID  # noqa: E402

FLEET = "floor"
DT_S = 0.01


def clock(args: argparse.Namespace) -> None:
    kinds = {i: "usv" for i in range(1, args.vehicles + 1)}
    with ProcessBus(args, FLEET, PHYSICS_SYSID, kinds, 0) as proc:
        commands = proc.bus.subscribe(keys.every_vehicle(FLEET, keys.ACTUATOR))
        heartbeats = proc.bus.subscribe(keys.every_vehicle(FLEET, keys.HEARTBEAT))
        deadline = time.monotonic() + 30.0
        seen: set[int] = set()
        while not set(kinds) <= seen and time.monotonic() < deadline:
            heartbeats.wait(lambda pending: len(pending) > 0, 0.5)
            seen.update(m.sysid for m in heartbeats.drain())
        started = time.perf_counter()
        for k in range(args.ticks):
            t = k * DT_S
            for sysid in kinds:
                proc.bus.publish(keys.vehicle_key(FLEET, sysid, keys.STATE),
                                 UsvStateMsg(sysid, t, 1.0, 2.0, 0.3, 1.2, 0.0, 0.01))
            commands.wait(lambda pending, t=t: len({m.sysid for m in pending if abs(m.time_s - t) < 1e-7})
                          >= len(kinds), 1.0)
            commands.drain()
        wall_s = time.perf_counter() - started
    print(json.dumps({"ticks": args.ticks, "wall_time_s": wall_s}))


def echo(args: argparse.Namespace) -> None:
    with ProcessBus(args, FLEET, args.sysid, {args.sysid: "usv"}, 0) as proc:
        states = proc.bus.subscribe(keys.vehicle_key(FLEET, args.sysid, keys.STATE))
        key = keys.vehicle_key(FLEET, args.sysid, keys.ACTUATOR)
        while not proc.stopping.is_set():
            proc.heartbeat()
            states.wait(lambda pending: len(pending) > 0, 0.2)
            for msg in states.drain():
                proc.bus.publish(key, ActuatorCommand(args.sysid, msg.time_s, (0.2, 0.4)))


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("role", choices=("clock", "echo"))
    p.add_argument("--vehicles", type=int, default=5)
    p.add_argument("--ticks", type=int, default=2000)
    p.add_argument("--sysid", type=int, default=1)
    add_network_arguments(p)
    args = p.parse_args()
    (clock if args.role == "clock" else echo)(args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
