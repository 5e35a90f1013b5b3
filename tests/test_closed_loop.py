"""Closed-loop behaviour of whole scenarios, in memory (the paper's Section 5 claims).

Bounds are the project's statement of what the default gains achieve, set with
margin over the measured figures quoted in docs/reproduction.md.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from fleet.options import RunOptions
from fleet.outcome import RunResult
from fleet.run import run_in_memory
from scenario.schema import load_scenario

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"

pytestmark = pytest.mark.slow


def _run(name: str, **options) -> RunResult:
    return run_in_memory(load_scenario(SCENARIOS / f"{name}.toml"), RunOptions(**options))


@pytest.fixture(scope="module")
def case1() -> RunResult:
    return _run("case1")


@pytest.fixture(scope="module")
def case1_unquantized() -> RunResult:
    return _run("case1", quantization=False)


def test_case1_keeps_every_safety_radius(case1):
    """No USV pair closer than R_lo = 4 m and no USV closer than R_olo = 3 m to a buoy, ever."""
    m = case1.metrics
    assert m["min_separation_m"] >= 4.0
    assert m["min_obstacle_clearance_m"] >= 3.0
    assert m["collisions"] == 0


def test_case1_vessel_deviates_round_a_buoy_and_returns(case1):
    """The vessel nearest buoy 1 leaves its slot while passing it (error rises above 1.5 m)
    and comes back (below half that peak within 20 s of the pass)."""
    traj = case1.trajectory
    t = traj["t_s"]
    buoy = traj["obstacles_xy_m"][0]
    usv = [i for i, k in enumerate(traj["vehicle_kinds"]) if k == "usv"]
    distance = np.linalg.norm(traj["position_m"][:, usv, :2] - buoy, axis=2)
    nearest = usv[int(np.argmin(distance.min(axis=0)))]
    k_pass = int(np.argmin(distance.min(axis=1)))
    err = traj["formation_error_m"][:, nearest]
    window = (t > t[k_pass] - 5.0) & (t < t[k_pass] + 10.0)
    peak = err[window].max()
    assert peak > 1.5
    later = (t > t[k_pass] + 10.0) & (t < t[k_pass] + 20.0)
    assert err[later].min() < 0.5 * peak


def test_case1_formation_error_bounded_after_transient_and_small_at_the_end(case1):
    """After 15 s every error stays under 6 m (avoidance included); at 80 s all are under 0.3 m."""
    m = case1.metrics
    assert m["formation_error_after_transient_max_m"] < 6.0
    assert m["formation_error_final_max_m"] < 0.3


def test_case1_uav_altitude_converges(case1):
    """The UAV climbs from 0 m to its 8 m target and stays within 0.15 m of it after 15 s."""
    traj = case1.trajectory
    z = traj["position_m"][:, 0, 2]
    settled = traj["t_s"] >= 15.0
    assert np.abs(z[settled] - 8.0).max() < 0.15
    assert case1.metrics["altitude_error_final_m"] < 0.15


def test_case1_quantized_and_unquantized_inputs_stay_close(case1, case1_unquantized):
    """With the paper's step k = 0.2, quantized and unquantized runs differ by under 0.05 m anywhere."""
    a, b = case1.trajectory, case1_unquantized.trajectory
    gap = np.linalg.norm(a["position_m"] - b["position_m"], axis=2)
    assert gap.max() < 0.05
    quantized = a["command_quantized"][:, 1:, :2]
    step = 0.2
    assert np.allclose(quantized / step, np.round(quantized / step), atol=1e-9)


def test_case1_paper_gains_cannot_keep_the_obstacle_clearance():
    """The printed K = 0.1 bounds the corrective speed below the leader's 1.26 m/s: a vessel
    passes inside R_olo of a buoy (the reason the default gain set departs from the paper)."""
    m = _run("case1", gains="paper").metrics
    assert m["min_obstacle_clearance_m"] < 3.0
    assert m["collisions"] > 0


def test_case2_proposed_controller_beats_the_baseline():
    """Case 2: the proposed controller's mean formation error RMS is below the baseline's."""
    proposed = _run("case2", controller="proposed").metrics
    baseline = _run("case2", controller="baseline").metrics
    assert proposed["formation_error_rms_mean_m"] < baseline["formation_error_rms_mean_m"]
    assert proposed["collisions"] == baseline["collisions"] == 0
