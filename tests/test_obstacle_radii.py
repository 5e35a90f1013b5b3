"""A buoy's own radii: R_olo per obstacle in the scenario, carried by the fence (MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION
param1) to the vehicles, which derive its R_ohi with the scenario's band; the metrics hold each buoy to its own
R_olo (scenario/schema.py, comms/mavlink_codec.py, vehicles/formation.py, fleet/metrics.py)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from comms import keys
from comms.messages import ObstacleSet
from comms.mission_protocol import FenceReceiver, FenceUploader
from comms.wire import GCS_SYSID, FleetWire
from fleet.options import RunOptions
from fleet.run import run_in_memory
from fleet.up import run_distributed
from gcs.build import build_ground_control
from scenario.errors import ScenarioError
from scenario.schema import load_scenario

CASE1_TEXT = (Path(__file__).resolve().parents[1] / "scenarios" / "case1.toml").read_text(encoding="utf-8")
# Buoy 1 of Case 1 with R_olo 5 m (R_ohi 7 m: the scenario's 2 m band beyond it), buoy 2 as it is.
BIG_BUOY1 = CASE1_TEXT.replace('position_m = [23.47, 15.58]\n', 'position_m = [23.47, 15.58]\nradius_lower_m = 5.0\n')


def _scenario(tmp_path, text: str, name: str = "s.toml"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return load_scenario(path), path


def test_an_obstacle_takes_the_scenario_radii_unless_it_has_its_own(tmp_path):
    s, _ = _scenario(tmp_path, BIG_BUOY1)
    big, plain = s.obstacles
    assert (big.radius_lower_m, big.radius_upper_m(s.avoidance), big.body_radius_m) == (5.0, 7.0, 0.5)
    assert (plain.radius_lower_m, plain.radius_upper_m(s.avoidance)) == (3.0, 5.0)
    with pytest.raises(ScenarioError) as info:
        _scenario(tmp_path, BIG_BUOY1.replace("radius_lower_m = 5.0", "radius_lower_m = 5.0\nbody_radius_m = 6.0"))
    assert info.value.key == "obstacles[0].body_radius_m"


def test_the_gcs_fence_carries_each_radius_and_the_wire_keeps_it(tmp_path):
    """The tick-0 fence has one radius per buoy; as MISSION_ITEM_INT param1 it decodes to the same values,
    and an upload leaves them on the receiving vehicle."""
    s, _ = _scenario(tmp_path, BIG_BUOY1)
    (_, fence), = [(k, m) for k, m in build_ground_control(s, "f").step(0.0) if isinstance(m, ObstacleSet)]
    assert fence.radii_m == (5.0, 3.0)
    wire = FleetWire(GCS_SYSID, {v.sysid: v.kind for v in s.vehicles})
    decoded = FleetWire(2, {v.sysid: v.kind for v in s.vehicles}).decode(wire.encode(fence),
                                                                         keys.fleet_key("f", keys.FENCE))
    assert decoded.radii_m == (5.0, 3.0)
    assert np.allclose(decoded.centres_m, fence.centres_m, atol=1e-4)
    uploader, receiver = FenceUploader(GCS_SYSID, 1, 2, 1), FenceReceiver(2, 1)
    pending = uploader.start(fence.centres_m, fence.radii_m, 0.0)
    while pending:
        pending = [r for m in pending for r in (receiver.handle(m, 0.0) or uploader.handle(m, 0.0))]
    assert uploader.done and receiver.radii_m == (5.0, 3.0)


@pytest.mark.slow
def test_a_vessel_keeps_a_buoy_own_r_olo(tmp_path):
    """In memory, 40 s of Case 1: USV1 passes buoy 1 (R_olo 5 m) between 5 m and its R_ohi of 7 m; with the
    scenario's 3 m it passes inside 5 m (the field is what moves it out)."""
    s, _ = _scenario(tmp_path, BIG_BUOY1)
    big = run_in_memory(s, RunOptions(), 40.0)
    plain = run_in_memory(_scenario(tmp_path, CASE1_TEXT, "plain.toml")[0], RunOptions(), 40.0)

    def clearance(run) -> float:
        t = run.trajectory
        usv1 = list(t["vehicle_ids"]).index("usv1")
        return float(np.linalg.norm(t["hull_position_m"][:, usv1] - t["obstacles_xy_m"][0], axis=1).min())

    assert clearance(plain) < 5.0
    assert 5.0 <= clearance(big) < 7.0
    assert big.trajectory["obstacles_radius_lower_m"].tolist() == [5.0, 3.0]
    assert big.metrics["min_obstacle_margin_m"] >= 0.0 and big.metrics["radius_violations"] == 0


@pytest.mark.slow
def test_the_buoy_radius_reaches_the_vehicle_processes_over_zenoh(tmp_path):
    """fleet up, lockstep, 5 s with buoy 1 beside USV1's start (R_olo 5 m, 5.7 m from its hand point: inside
    its 7 m R_ohi, outside the scenario's 5 m): the vehicle processes (their stored fence and the GCS's tick-0 fence, each
    zone with its radius) give the in-memory run's trajectories (tolerance 1e-6 m, as the equivalence test),
    which differ from those with the scenario's radius."""
    text = BIG_BUOY1.replace("position_m = [23.47, 15.58]", "position_m = [-1.0, 10.0]")
    s, path = _scenario(tmp_path, text)
    (tmp_path / "run").mkdir()
    zenoh = run_distributed(path, RunOptions(fleet_id=f"rad{os.getpid()}"), 5.0, tmp_path / "run")
    memory = run_in_memory(s, RunOptions(wire_fidelity=True), 5.0)
    default = run_in_memory(_scenario(tmp_path, text.replace("radius_lower_m = 5.0\n", ""), "d.toml")[0],
                            RunOptions(wire_fidelity=True), 5.0)
    gap = np.nanmax(np.abs(zenoh.trajectory["position_m"] - memory.trajectory["position_m"]))
    assert gap <= 1e-6
    assert np.nanmax(np.abs(default.trajectory["position_m"] - memory.trajectory["position_m"])) > 1e-3
