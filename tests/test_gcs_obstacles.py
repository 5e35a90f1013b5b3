"""`gcs obstacle` against a running `fleet up`: a buoy added at run time changes a vessel's path."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest
from helpers import gcs, run_key_file, start_fleet

from comms.ports import free_port

pytestmark = pytest.mark.slow
RUN_S = 26.0  # sim (and wall) time: USV4's closest pass by the buoy is at about 19 s (in memory, added at 5 s)


def test_buoy_added_during_the_mission_makes_the_nearest_vessel_deviate(tmp_path):
    """`gcs obstacle add` during a running mission reaches every vehicle by the fence mission protocol;
    USV4, which passes 1 m from that point without the buoy (tests/test_obstacle_injection.py), deviates
    and keeps R_olo = 3 m from it."""
    fleet_id = f"buoy{os.getpid()}"
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    out = tmp_path / "run"
    launcher = start_fleet(out, fleet_id, endpoint, "--duration", repr(RUN_S), "--realtime", "--speed", "1")
    buoy = (7.99, -7.85)  # 1 m outside the point USV4 passes at t = 18 s when there is no buoy
    key = run_key_file(out)
    added = gcs("obstacle", "add", endpoint=endpoint, fleet_id=fleet_id, extra=[str(buoy[0]), str(buoy[1])],
                key_file=key)
    assert added.returncode == 0, added.stdout + added.stderr
    assert added.stdout.count("MAV_MISSION_ACCEPTED") == 5
    listed = gcs("obstacle", "list", endpoint=endpoint, fleet_id=fleet_id, extra=["--vehicle", "usv4"], key_file=key)
    assert "3 obstacle(s)" in listed.stdout and "7.990" in listed.stdout
    _, stderr = launcher.communicate(timeout=120)
    assert launcher.returncode == 0, stderr
    traj = np.load(out / "trajectory.npz")
    usv4 = list(traj["vehicle_ids"]).index("usv4")
    distance = np.linalg.norm(traj["position_m"][:, usv4, :2] - np.array(buoy), axis=1)
    assert 3.0 <= distance.min() < 5.0  # inside the avoidance ring, outside R_olo
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["collisions"] == 0 and len(traj["obstacles_xy_m"]) == 3
    assert set(metrics["signing"]["rejected_total"].values()) == {0}  # the signed uploads all passed
    assert traj["obstacles_since_s"][2] < traj["t_s"][int(np.argmin(distance))] - 5.0  # added well before the pass
