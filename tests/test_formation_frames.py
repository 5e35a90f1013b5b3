"""Formation offsets in the world frame (the paper) or turned with the leader's heading (scenario.offsets,
vehicles/formation.py, gcs/recorder.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from comms.messages import UsvStateMsg
from fleet.options import RunOptions
from fleet.run import run_in_memory
from gcs.leader import CircleTrajectory
from gcs.recorder import RecordedVehicle, Recorder
from scenario.offsets import LEADER_HEADING, OffsetFrame
from scenario.schema import load_scenario
from vehicles.formation import AvoidanceRadii, FormationGuidance, FormationRole, GuidanceGains, LeaderEstimate

CIRCLE = '''
[leader]
path = "circle"
[leader.circle]
centre_m = [0.0, 60.0]
radius_m = 60.0
speed_m_s = 1.2
start_angle_rad = -1.5707963267948966
'''


def test_the_world_frame_leaves_offsets_as_they_are_and_the_heading_frame_turns_them():
    world, turning = OffsetFrame(), OffsetFrame(LEADER_HEADING, 0.05)
    world.follow((0.0, 1.0))
    turning.follow((0.0, 1.0))  # heading +y: ahead is +y, left is -x
    assert world.world(-7.0, 7.0) == (-7.0, 7.0)
    assert turning.world(-7.0, 7.0) == pytest.approx((-7.0, -7.0))
    turning.follow((0.01, 0.0))  # slower than 0.05 m/s: the heading is held
    assert turning.heading_rad == pytest.approx(math.pi / 2)


def test_a_pinned_vehicle_on_its_turned_offset_has_no_formation_error():
    """Leader heading +y, offset (-7, 7) in its frame: the slot is (-7, -7) from the leader. A vehicle there
    gets z = 0, so eq. (35) commands the leader's velocity (no observer estimate yet: rho = 0)."""
    role = FormationRole(2, (-7.0, 7.0), (), 1.0, False, ())
    gains = GuidanceGains((5.0, 5.0), 2.0, 20.0, 100.0, True, 1.0, offset_frame=LEADER_HEADING)
    guidance = FormationGuidance(role, gains, AvoidanceRadii(4.0, 8.0, 3.0, 5.0, 0.05))
    guidance.refresh(0.0)
    leader = LeaderEstimate((10.0, 20.0), (0.0, 1.2))
    command = guidance.step(0.0, (3.0, 13.0), (0.0, 1.2), leader, 0.01)
    assert guidance.last_error == pytest.approx((0.0, 0.0), abs=1e-12)
    assert command == pytest.approx((0.0, 1.2), abs=1e-9)


def test_the_recorder_measures_the_error_against_the_turned_offsets():
    """A hull held at the leader's slot (-7, 7) in the heading frame on a circle: error 0 in that frame,
    the distance to the world-frame slot in the world frame."""
    circle = CircleTrajectory((0.0, 60.0), 60.0, 1.2 / 60.0, -math.pi / 2)
    vehicles = [RecordedVehicle("usv1", "usv", 2, (-7.0, 7.0))]
    world = Recorder(vehicles, circle, 1.0, "f")
    turning = Recorder(vehicles, circle, 1.0, "f", offset_frame=LEADER_HEADING)
    for t in (0.0, 30.0, 60.0):
        sp = circle.sample(t)
        h = math.atan2(sp.velocity_m_s[1], sp.velocity_m_s[0])
        slot = (sp.position_m[0] - 7.0 * math.cos(h) - 7.0 * math.sin(h),
                sp.position_m[1] - 7.0 * math.sin(h) + 7.0 * math.cos(h))
        hull = (slot[0] - math.cos(h), slot[1] - math.sin(h))  # the hand point 1 m ahead is on the slot
        state = UsvStateMsg(2, t, hull[0], hull[1], h, 0.0, 0.0, 0.0)
        world.sample(t, [state])
        turning.sample(t, [state])
    assert np.allclose(turning.arrays()["formation_error_m"], 0.0, atol=1e-9)
    # |R(1.2) h - h| = 2 |h| sin(0.6): the heading at 60 s is 1.2 rad
    assert world.arrays()["formation_error_m"][-1, 0] == pytest.approx(2.0 * math.hypot(7.0, 7.0) * math.sin(0.6),
                                                                       rel=1e-9)


@pytest.mark.slow
@pytest.mark.parametrize("frame", ["world", "leader_heading"])
def test_on_a_circle_the_v_turns_with_the_leader_only_in_its_heading_frame(tmp_path, frame):
    """60 s round a 60 m circle at 1.2 m/s (the leader turns 1.2 rad): each vessel's place relative to the
    leader, in the leader's heading frame, is its offset turned back by -1.2 rad (world frame: usv1 ends
    4 m ahead of the leader) or the offset itself (heading frame: the V trails the leader). Bound 1 m: a
    quarter of R_lo (4 m); the two predictions for usv1 lie 11 m apart."""
    path = tmp_path / "circle.toml"
    path.write_text(f'[formation]\noffset_frame = "{frame}"\n' + CIRCLE, encoding="utf-8")
    s = load_scenario(path)
    traj = run_in_memory(s, RunOptions(), 60.0).trajectory
    heading = 1.2  # rad at 60 s: w t
    back = np.array([[math.cos(heading), math.sin(heading)], [-math.sin(heading), math.cos(heading)]])
    relative = (traj["position_m"][-1, :, :2] - traj["leader_position_m"][-1]) @ back.T
    offsets = np.array([v.formation_offset_m for v in s.vehicles])
    expected = offsets if frame == "leader_heading" else offsets @ back.T
    assert np.abs(relative - expected).max() < 1.0
    assert traj["formation_error_m"][-1].max() < 1.0
