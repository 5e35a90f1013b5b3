"""The recorder's arrays from a hand-written message sequence (gcs/recorder.py, docs/run-folder.md): the
channels a vehicle sends and NaN past them, a vehicle that sent nothing, telemetry past its age."""

from __future__ import annotations

import math

import numpy as np
import pytest

from comms.messages import ControllerTelemetry, UavStateMsg, UsvStateMsg
from gcs.leader import LeaderTrajectory
from gcs.recorder import CHANNELS, RecordedVehicle, Recorder

LINE = LeaderTrajectory((0.0, 0.0), (1.0, 0.5), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0))
VEHICLES = [RecordedVehicle("uav", "uav", 1, (0.0, 0.0)), RecordedVehicle("usv1", "usv", 2, (-5.0, 0.0)),
            RecordedVehicle("usv2", "usv", 3, (-5.0, 5.0))]


def _recorder() -> Recorder:
    return Recorder(VEHICLES, LINE, hand_point_distance_m=0.5, fleet_id="f", telemetry_max_age_s=0.25)


def _uav_state(t_s: float) -> UavStateMsg:
    return UavStateMsg(1, t_s, (1.0 + t_s, 2.0, 3.0), (0.5, -0.5, 0.0), (0.1, -0.2, 0.3), (0.0, 0.0, 0.0))


def test_each_sample_files_the_latest_messages_and_nan_where_a_vehicle_sent_nothing():
    rec = _recorder()
    rec.sample(0.0, [_uav_state(0.0), UsvStateMsg(2, 0.0, -5.0, 0.0, 0.0, 1.0, 0.0, 0.0),
                     ControllerTelemetry(1, 0.0, (9.0, 0.1, 0.2, 0.3), (9.5, 0.0, 0.25, 0.25), (0.7, 0.8), 3),
                     ControllerTelemetry(2, 0.0, (1.5, -0.2), (1.4, -0.25), (1.0, 0.1), 1)])
    rec.sample(0.1, [_uav_state(0.1)])  # usv1 sent nothing this tick: its last messages stand
    a = rec.arrays()
    assert a["t_s"].tolist() == [0.0, 0.1]
    assert a["leader_position_m"].tolist() == [[0.0, 0.0], [0.1, 0.05]]
    assert a["position_m"][:, 0].tolist() == [[1.0, 2.0, 3.0], [1.1, 2.0, 3.0]]
    assert a["attitude_rad"][0, 0].tolist() == [0.1, -0.2, 0.3]
    assert a["position_m"][1, 1].tolist() == [-4.5, 0.0, 0.0]  # the hand point, 0.5 m ahead of the hull
    assert a["hull_position_m"][1, 1].tolist() == [-5.0, 0.0]
    assert np.isnan(a["position_m"][:, 2]).all()  # usv2: no state ever
    assert a["command"][1, 0].tolist() == [9.0, 0.1, 0.2, 0.3]
    assert a["command_quantized"][1, 1, :2].tolist() == [1.4, -0.25]
    assert np.isnan(a["command"][:, 1, 2:]).all() and np.isnan(a["command_quantized"][:, 1, 2:]).all()
    assert a["velocity_command_m_s"][1, 1].tolist() == [1.0, 0.1]
    assert a["mode"].tolist() == [[3, 1, -1], [3, 1, -1]]
    assert a["mode"].dtype == np.int16
    assert np.isnan(a["command"][:, 2]).all() and np.isnan(a["velocity_command_m_s"][:, 2]).all()
    assert a["formation_error_m"][1, 1] == pytest.approx(math.hypot(-4.5 + 5.0 - 0.1, -0.05))


def test_telemetry_older_than_its_age_limit_is_no_command():
    rec = _recorder()
    rec.sample(0.0, [ControllerTelemetry(2, 0.0, (1.5, -0.2), (1.4, -0.25), (1.0, 0.1), 1)])
    rec.sample(0.25, [])
    rec.sample(0.3, [])
    a = rec.arrays()
    assert a["mode"][:, 1].tolist() == [1, 1, -1]
    assert a["command"][:2, 1, 0].tolist() == [1.5, 1.5] and np.isnan(a["command"][2, 1]).all()
    assert np.isnan(a["velocity_command_m_s"][2, 1]).all()


def test_no_samples_give_empty_arrays_of_the_right_shape():
    a = _recorder().arrays()
    assert a["position_m"].shape == (0, 3, 3)
    assert a["command"].shape == (0, 3, CHANNELS) and a["mode"].shape == (0, 3)


def test_more_command_channels_than_the_recorder_keeps_is_an_error():
    rec = _recorder()
    too_many = (0.0,) * (CHANNELS + 1)
    with pytest.raises(ValueError, match="command channels"):
        rec.sample(0.0, [ControllerTelemetry(2, 0.0, too_many, too_many, (0.0, 0.0), 1)])
