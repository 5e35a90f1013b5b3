"""A buoy the scenario injects at run time reaches the vessels through the GCS, in memory and over Zenoh."""

from __future__ import annotations

import os
import tomllib
from pathlib import Path

import numpy as np
import pytest

from fleet.options import RunOptions
from fleet.run import run_in_memory
from scenario.schema import load_scenario, parse_scenario
from fleet.up import run_distributed

CASE1 = Path(__file__).resolve().parents[1] / "scenarios" / "case1.toml"
BUOY = (7.99, -7.85)  # 1 m outside the point USV4 passes at t = 18 s when there is no buoy
INJECTION = f'''
[[obstacles]]
name = "injected"
position_m = [{BUOY[0]}, {BUOY[1]}]
appear_at_s = 5.0
'''

pytestmark = pytest.mark.slow
RUN_S = 26.0  # USV4's closest pass by the injected buoy is at about 19 s


def _usv4_distance(traj) -> np.ndarray:
    i = list(traj["vehicle_ids"]).index("usv4")
    return np.linalg.norm(traj["position_m"][:, i, :2] - np.array(BUOY), axis=1)


def test_scheduled_buoy_appears_at_its_time_and_usv4_goes_round_it():
    """In memory: the buoy is in force from 5 s, USV4 keeps R_olo = 3 m from it; without it USV4 passes
    within 1.1 m of that point."""
    raw = tomllib.loads(CASE1.read_text() + INJECTION)
    injected = run_in_memory(parse_scenario(raw), RunOptions(), RUN_S)
    plain = run_in_memory(load_scenario(CASE1), RunOptions(), RUN_S)
    assert injected.trajectory["obstacles_since_s"].tolist() == [0.0, 0.0, 5.0]
    assert _usv4_distance(plain.trajectory).min() < 1.1
    assert 3.0 <= _usv4_distance(injected.trajectory).min() < 5.0
    assert injected.metrics["collisions"] == 0


def test_scheduled_buoy_is_uploaded_by_the_gcs_over_zenoh(tmp_path):
    """fleet up: the GCS mission uploads the buoy with the fence mission protocol at 5 s; USV4 keeps R_olo."""
    scenario = tmp_path / "injection.toml"
    scenario.write_text(CASE1.read_text() + INJECTION)
    result = run_distributed(scenario, RunOptions(fleet_id=f"inj{os.getpid()}"), RUN_S, tmp_path)
    since = dict(zip(map(tuple, result.trajectory["obstacles_xy_m"].tolist()),
                     result.trajectory["obstacles_since_s"].tolist()))
    assert 5.0 <= since[BUOY] < 7.0  # uploaded once sim time reached 5 s
    assert 3.0 <= _usv4_distance(result.trajectory).min() < 5.0
    assert result.metrics["collisions"] == 0
