"""Does the naive reference (naive_fleet.py) compute the product's trajectory? The check behind the ratio.

Both run the same scenario for a short time, the product through ``fleet
run``'s loop (with the in-memory bus carrying float64, not the wire's
float32), and every vehicle's hull position (a UAV's position), at every
tick, and every quantized actuator command are compared.

The bounds. The reference repeats the product's arithmetic in the product's
order, so today the two agree to the last bit; the bounds leave room for a
product that orders its float operations differently (a batched core), and no
room for a different controller or plant:

- ``COMMAND_TOLERANCE_STEPS``: no quantized command may differ by half a
  quantization step or more, i.e. not one step may differ. A rounding
  difference delta flips a step only when the command lies within delta of
  the step's edge, chance 2 delta / k for a step k: with delta near 1e-12 N
  (1e-16 relative of commands up to 150 N, amplified a thousandfold by the
  loop) and k = 0.2 N that is 1e-11 per channel and tick, 4e-8 over the
  check's 300 ticks of 12 channels.
- ``POSITION_TOLERANCE_M`` (1e-6 m): float64 rounding of positions near 100 m
  is about 1e-14 m per operation, a few hundred operations a tick, 300 ticks
  in a stable closed loop: about 1e-9 m, a thousand times below the bound.
  One quantization step (0.2 N on a 25.8 kg hull) held for one tick moves a
  hull by 0.5 * (0.2 / 25.8) * 0.01^2 = 3.9e-7 m and by 1.2e-6 m one tick
  later, so a single step's difference two ticks before the end already
  exceeds the bound, and a different equation far sooner.

``CLOSE_QUARTERS`` is Case 1's fleet and graph with usv3 started 5 m from
usv1 (inside R_hi = 8 m) and a buoy 3.9 m ahead of usv1's hand point (inside
R_ohi = 5 m), so both potential fields act within the check's 3 s; Case 1
itself reaches its first buoy only near t = 25 s.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from fleet.options import RunOptions
from fleet.run import run_in_memory
from naive_fleet import run_naive
from scenario.schema import Scenario

POSITION_TOLERANCE_M = 1e-6
COMMAND_TOLERANCE_STEPS = 0.5
CHECK_DURATION_S = 3.0

CLOSE_QUARTERS = """\
name = "close-quarters"
description = "Case 1's fleet and graph; usv3 starts 5 m from usv1 and a buoy lies 3.9 m ahead of usv1"

[time]
duration_s = 3.0

[[vehicles]]
name = "uav"
kind = "uav"
sysid = 1

[[vehicles]]
name = "usv1"
kind = "usv"
sysid = 2
formation_offset_m = [-7.0, 7.0]
initial_yaw_rad = 0.32175

[[vehicles]]
name = "usv2"
kind = "usv"
sysid = 3
formation_offset_m = [-7.0, -7.0]
initial_yaw_rad = 0.32175

[[vehicles]]
name = "usv3"
kind = "usv"
sysid = 4
formation_offset_m = [-14.0, 14.0]
initial_position_m = [-11.0, 10.0, 0.0]
initial_yaw_rad = 0.32175

[[vehicles]]
name = "usv4"
kind = "usv"
sysid = 5
formation_offset_m = [-14.0, -14.0]
initial_yaw_rad = 0.32175

[[obstacles]]
name = "ahead-of-usv1"
position_m = [-2.5, 8.8]
"""


def write_close_quarters(folder: Path) -> Path:
    path = folder / "close-quarters.toml"
    path.write_text(CLOSE_QUARTERS, encoding="utf-8")
    return path


def deviations(s: Scenario, duration_s: float = CHECK_DURATION_S) -> dict[str, Any]:
    """The largest differences between the product's and the reference's runs of ``s``: positions (m) and
    quantized commands (in quantization steps of the channel), over every vehicle and tick."""
    product = run_in_memory(s, RunOptions(wire_fidelity=False), duration_s).trajectory
    naive = run_naive(s, duration_s)
    ids = [str(x) for x in product["vehicle_ids"]]
    if len(product["t_s"]) != len(naive.t_s):
        raise AssertionError(f"{s.name}: the product recorded {len(product['t_s'])} ticks, the reference "
                             f"{len(naive.t_s)}")
    q = s.quantization
    position_m, command_steps = 0.0, 0.0
    for i, name in enumerate(naive.names):
        j = ids.index(name)
        states = np.array([row[i] for row in naive.states])
        commands = np.array([row[i] for row in naive.commands])
        if s.vehicle(name).kind == "usv":
            got = product["hull_position_m"][:, j, :]
            want = states[:, :2]
            steps = np.array([q.usv_surge_force_step_n, q.usv_yaw_moment_step_n_m])
        else:
            got = product["position_m"][:, j, :]
            want = states[:, :3]
            steps = np.array([q.uav_thrust_step_n] + [q.uav_torque_step_n_m] * 3)
        position_m = max(position_m, float(np.max(np.abs(got - want))))
        sent = product["command_quantized"][:, j, :commands.shape[1]]
        command_steps = max(command_steps, float(np.max(np.abs(sent - commands) / steps)))
    return {"scenario": s.name, "duration_s": duration_s, "position_m": position_m,
            "command_steps": command_steps,
            "agrees": position_m <= POSITION_TOLERANCE_M and command_steps < COMMAND_TOLERANCE_STEPS}
