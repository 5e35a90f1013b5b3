"""Bad input never crashes a process and never reaches the physics or a controller.

* the wire (``FleetWire.decode``): each stream takes its own message from the
  sender its key names; a frame for another vehicle or from another sender, a
  message of another stream, NaN, infinity or a value beyond the scenario's
  ``[plausibility]`` bounds is refused (RejectedMessage), an unreadable
  payload is a decode error; the Zenoh bus counts the two apart;
* the physics, last line of defence: a finite command beyond the actuator
  limits is saturated, a non-finite or mis-sized one refused (the actuator
  holds its last command);
* a vehicle denies a mode or arm command with a parameter it cannot use;
* the command lines: a bad argument, file or vehicle name is one line on
  stderr and exit code 2, no traceback.
"""

from __future__ import annotations

import math
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink2

from comms import keys
from comms.mavlink_codec import CodecError
from comms.messages import (
    ActuatorCommand,
    CommandAck,
    ControllerTelemetry,
    LeaderSetpoint,
    ObstacleSet,
    PositionBroadcast,
    UavStateMsg,
    UsvStateMsg,
    VehicleCommand,
)
from comms.mission_protocol import FenceUploader
from comms.modes import MAV_CMD_COMPONENT_ARM_DISARM, MAV_CMD_DO_SET_MODE, MAV_RESULT_DENIED, Mode
from comms.validation import MessageBounds, RejectedMessage
from comms.wire import GCS_SYSID, PHYSICS_SYSID, FleetWire, HeartbeatMsg
from scenario.document import scenario_toml
from scenario.schema import load_scenario
from sim.build import build_physics
from vehicles.build import build_vehicle

ROOT = Path(__file__).resolve().parents[1]
CASE1 = ROOT / "scenarios" / "case1.toml"
SCENARIO = load_scenario(CASE1)
BOUNDS = MessageBounds.from_config(SCENARIO.plausibility)
KINDS = {v.sysid: v.kind for v in SCENARIO.vehicles}
UAV, USV, OTHER_USV = 1, 2, 3
F = "t"
RX = FleetWire(254, KINDS, bounds=BOUNDS)


def wire(sysid: int) -> FleetWire:
    return FleetWire(sysid, KINDS)


def key(sysid: int | str, stream: str) -> str:
    return f"fleet/{F}/{sysid}/{stream}"


def usv(**changes) -> UsvStateMsg:
    return UsvStateMsg(USV, 1.5, 10.0, 20.0, 0.3, 1.0, 0.2, 0.1)._replace(**changes)


def uav(**changes) -> UavStateMsg:
    return UavStateMsg(UAV, 1.5, (1.0, 2.0, 8.0), (1.0, 0.5, 0.0), (0.05, -0.02, 0.3), (0.0, 0.1, 0.0))._replace(**changes)


def leader(**changes) -> LeaderSetpoint:
    return LeaderSetpoint(1.5, (1.8, 0.6), (1.2, 0.4), (0.0, 0.0))._replace(**changes)


def mission_count(target: int) -> object:
    return FenceUploader(GCS_SYSID, 1, target, 1).start([(1.0, 2.0)], 3.0, 0.0)[0]


# (sender, key, message) of every stream, as the fleet sends it
GOOD = [
    (PHYSICS_SYSID, key(USV, keys.STATE), usv()),
    (PHYSICS_SYSID, key(UAV, keys.STATE), uav()),
    (USV, key(USV, keys.ACTUATOR), ActuatorCommand(USV, 1.5, (12.4, -0.6))),
    (UAV, key(UAV, keys.ACTUATOR), ActuatorCommand(UAV, 1.5, (252.8, 0.2, -0.4, 0.0))),
    (USV, key(USV, keys.POSITION), PositionBroadcast(USV, 1.5, 1.0, 2.0, 0.0, 0.5, -0.25)),
    (USV, key(USV, keys.TELEMETRY), ControllerTelemetry(USV, 1.5, (12.37, -0.61), (12.4, -0.6), (0.7, -0.2))),
    (GCS_SYSID, keys.fleet_key(F, keys.LEADER), leader()),
    (GCS_SYSID, keys.fleet_key(F, keys.FENCE), ObstacleSet(0.0, ((23.47, 15.58),), (3.0,))),
    (USV, key(USV, keys.FENCE), ObstacleSet(0.0, ((23.47, 15.58),), (3.0,))),
    (USV, key(USV, keys.HEARTBEAT), HeartbeatMsg(USV, mavlink2.MAV_TYPE_SURFACE_BOAT, 4, 1)),
    (GCS_SYSID, key(USV, keys.COMMAND), VehicleCommand(USV, MAV_CMD_DO_SET_MODE, (1.0, 5.0, 0, 0, 0, 0, 0), GCS_SYSID,
                                                       source_component=1)),
    (USV, key(USV, keys.COMMAND_ACK), CommandAck(USV, MAV_CMD_DO_SET_MODE, 0, 253)),
    (GCS_SYSID, key(USV, keys.MISSION), mission_count(USV)),
    (USV, key(USV, keys.MISSION_REPLY), mavlink2.MAVLink_mission_request_int_message(GCS_SYSID, 1, 0, 4)),
]


@pytest.mark.parametrize("src, k, message", GOOD, ids=[g[1].split("/", 2)[2] + "-" + type(g[2]).__name__ for g in GOOD])
def test_each_stream_takes_its_own_message_from_the_sender_its_key_names(src, k, message):
    decoded = RX.decode(wire(src).encode(message), k)
    if isinstance(message, mavlink2.MAVLink_message):
        assert decoded.get_type() == message.get_type() and decoded.get_srcSystem() == src
    elif isinstance(message, (HeartbeatMsg, VehicleCommand, CommandAck, ObstacleSet)):
        assert decoded == message  # no float32 rounding in these
    else:
        assert type(decoded) is type(message) and decoded == RX.round_trip(message)


def encoded(src: int, message) -> bytes:
    return wire(src).encode(message)


MISROUTED = [
    # a vehicle's own message on another vehicle's key, or claiming another sender
    ("actuator on another vehicle's key", encoded(USV, ActuatorCommand(USV, 1.5, (1.0, 2.0))), key(OTHER_USV, keys.ACTUATOR)),
    ("position on another vehicle's key", encoded(USV, PositionBroadcast(USV, 1.5, 1, 2, 0, 0, 0)),
     key(OTHER_USV, keys.POSITION)),
    ("telemetry on another vehicle's key", encoded(USV, ControllerTelemetry(USV, 1.5, (1.0,), (1.0,), (0.0, 0.0))),
     key(OTHER_USV, keys.TELEMETRY)),
    ("heartbeat from another sysid", encoded(USV, HeartbeatMsg(USV, 10, 4, 1)), key(OTHER_USV, keys.HEARTBEAT)),
    ("command for another vehicle", encoded(GCS_SYSID, VehicleCommand(USV, 176, (1.0,) * 7, 255)),
     key(OTHER_USV, keys.COMMAND)),
    ("ack from another vehicle", encoded(USV, CommandAck(USV, 176, 0, 255)), key(OTHER_USV, keys.COMMAND_ACK)),
    ("mission addressed to another vehicle", encoded(GCS_SYSID, mission_count(USV)), key(OTHER_USV, keys.MISSION)),
    ("mission reply from another vehicle",
     encoded(USV, mavlink2.MAVLink_mission_request_int_message(GCS_SYSID, 1, 0, 4)), key(OTHER_USV, keys.MISSION_REPLY)),
    ("a vehicle's fence report on another's key", encoded(USV, ObstacleSet(0.0, ((1.0, 2.0),))),
     key(OTHER_USV, keys.FENCE)),
    # senders the key does not allow
    ("a state not from the physics", encoded(OTHER_USV, usv()), key(USV, keys.STATE)),
    ("a leader setpoint not from the GCS", encoded(USV, leader()), keys.fleet_key(F, keys.LEADER)),
    ("a leader setpoint on a vehicle key", encoded(GCS_SYSID, leader()), key(USV, keys.LEADER)),
    ("a fleet-wide fence not from the GCS", encoded(USV, ObstacleSet(0.0, ((1.0, 2.0),))), keys.fleet_key(F, keys.FENCE)),
    # vehicles the fleet does not have
    ("a state for a sysid outside the fleet", encoded(PHYSICS_SYSID, usv(sysid=9)), key(9, keys.STATE)),
    ("an actuator command from outside the fleet", encoded(9, ActuatorCommand(9, 1.5, (1.0, 2.0))), key(9, keys.ACTUATOR)),
    ("a key chunk that is not written as a sysid", encoded(USV, ActuatorCommand(USV, 1.5, (1.0, 2.0))),
     key("02", keys.ACTUATOR)),
    # messages of another stream
    ("a position broadcast on the state key", encoded(PHYSICS_SYSID, PositionBroadcast(USV, 1.5, 1, 2, 0, 0, 0)),
     key(USV, keys.STATE)),
    ("a leader setpoint on the actuator key", encoded(USV, leader()), key(USV, keys.ACTUATOR)),
    ("a heartbeat on the command key", encoded(GCS_SYSID, HeartbeatMsg(GCS_SYSID, 6, 4, 0)), key(USV, keys.COMMAND)),
    ("an ack on the command key", encoded(USV, CommandAck(USV, 176, 0, 255)), key(USV, keys.COMMAND)),
    ("a command on the mission key", encoded(GCS_SYSID, VehicleCommand(USV, 176, (1.0,) * 7, 255)),
     key(USV, keys.MISSION)),
    # an actuator command with the other kind's channel count
    ("a UAV's four channels for a USV", encoded(USV, ActuatorCommand(USV, 1.5, (1.0, 2.0, 3.0, 4.0))),
     key(USV, keys.ACTUATOR)),
    ("a USV's two channels for the UAV", encoded(UAV, ActuatorCommand(UAV, 1.5, (1.0, 2.0))), key(UAV, keys.ACTUATOR)),
]


@pytest.mark.parametrize("frame, k", [m[1:] for m in MISROUTED], ids=[m[0] for m in MISROUTED])
def test_a_frame_the_key_does_not_name_is_rejected(frame, k):
    with pytest.raises(RejectedMessage):
        RX.decode(frame, k)


NAN, INF = math.nan, math.inf
IMPLAUSIBLE = [
    ("USV x NaN", PHYSICS_SYSID, usv(x_m=NAN), key(USV, keys.STATE)),
    ("USV surge inf", PHYSICS_SYSID, usv(surge_m_s=INF), key(USV, keys.STATE)),
    ("USV yaw NaN", PHYSICS_SYSID, usv(yaw_rad=NAN), key(USV, keys.STATE)),
    ("USV beyond position_max_m", PHYSICS_SYSID, usv(y_m=2 * BOUNDS.position_max_m), key(USV, keys.STATE)),
    ("USV beyond speed_max_m_s", PHYSICS_SYSID, usv(sway_m_s=-2 * BOUNDS.speed_max_m_s), key(USV, keys.STATE)),
    ("USV beyond angular_rate_max_rad_s", PHYSICS_SYSID, usv(yaw_rate_rad_s=2 * BOUNDS.angular_rate_max_rad_s),
     key(USV, keys.STATE)),
    ("USV beyond time_max_s", PHYSICS_SYSID, usv(time_s=2 * BOUNDS.time_max_s), key(USV, keys.STATE)),
    ("UAV altitude inf", PHYSICS_SYSID, uav(position_m=(0.0, 0.0, INF)), key(UAV, keys.STATE)),
    ("UAV attitude NaN", PHYSICS_SYSID, uav(attitude_rad=(NAN, 0.0, 0.0)), key(UAV, keys.STATE)),
    ("UAV velocity beyond", PHYSICS_SYSID, uav(velocity_m_s=(0.0, 500.0, 0.0)), key(UAV, keys.STATE)),
    ("UAV attitude rate beyond", PHYSICS_SYSID, uav(attitude_rate_rad_s=(0.0, 0.0, 1e3)), key(UAV, keys.STATE)),
    ("actuator NaN", USV, ActuatorCommand(USV, 1.5, (NAN, 0.0)), key(USV, keys.ACTUATOR)),
    ("actuator -inf", UAV, ActuatorCommand(UAV, 1.5, (100.0, 0.0, -INF, 0.0)), key(UAV, keys.ACTUATOR)),
    ("position z NaN", USV, PositionBroadcast(USV, 1.5, 1.0, 2.0, NAN, 0.0, 0.0), key(USV, keys.POSITION)),
    ("position beyond", USV, PositionBroadcast(USV, 1.5, 1e5, 2.0, 0.0, 0.0, 0.0), key(USV, keys.POSITION)),
    ("position velocity inf", USV, PositionBroadcast(USV, 1.5, 1.0, 2.0, 0.0, INF, 0.0), key(USV, keys.POSITION)),
    ("telemetry raw NaN", USV, ControllerTelemetry(USV, 1.5, (NAN, 0.0), (0.0, 0.0), (0.0, 0.0)),
     key(USV, keys.TELEMETRY)),
    ("leader position inf", GCS_SYSID, leader(position_m=(INF, 0.0)), keys.fleet_key(F, keys.LEADER)),
    ("leader velocity beyond", GCS_SYSID, leader(velocity_m_s=(0.0, 1e3)), keys.fleet_key(F, keys.LEADER)),
    ("leader acceleration beyond", GCS_SYSID, leader(acceleration_m_s2=(1e3, 0.0)), keys.fleet_key(F, keys.LEADER)),
    ("fence centre beyond", GCS_SYSID, ObstacleSet(0.0, ((2e4, 0.0),)), keys.fleet_key(F, keys.FENCE)),
    ("command param inf", GCS_SYSID, VehicleCommand(USV, MAV_CMD_DO_SET_MODE, (1.0, INF, 0, 0, 0, 0, 0), 253),
     key(USV, keys.COMMAND)),
    ("command param NaN", GCS_SYSID, VehicleCommand(USV, MAV_CMD_COMPONENT_ARM_DISARM, (NAN, 0, 0, 0, 0, 0, 0), 253),
     key(USV, keys.COMMAND)),
]


@pytest.mark.parametrize("src, message, k", [m[1:] for m in IMPLAUSIBLE], ids=[m[0] for m in IMPLAUSIBLE])
def test_non_finite_or_implausible_values_are_rejected(src, message, k):
    with pytest.raises(RejectedMessage):
        RX.decode(encoded(src, message), k)


def test_a_fence_item_beyond_the_bounds_is_rejected_but_a_bad_radius_is_left_to_the_protocol():
    """A MISSION_ITEM_INT far away never reaches the receiver; a NaN radius does, which answers INVALID_PARAM1."""
    item = mavlink2.MAVLink_mission_item_int_message(USV, 1, 0, mavlink2.MAV_FRAME_LOCAL_NED,
                                                     mavlink2.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION, 0, 1, 3.0, 0, 0, 0,
                                                     0, int(2e4 * 1e4), 0.0, 4)
    with pytest.raises(RejectedMessage, match="fence item"):
        RX.decode(encoded(GCS_SYSID, item), key(USV, keys.MISSION))
    item.param1 = NAN
    item.y = 0
    assert math.isnan(RX.decode(encoded(GCS_SYSID, item), key(USV, keys.MISSION)).param1)


def test_values_at_the_bounds_pass_and_just_beyond_are_rejected():
    """Bounds are inclusive: position_max_m itself passes, the next float32 beyond it does not."""
    edge = BOUNDS.position_max_m  # 10 000 m is exact in float32
    assert RX.decode(encoded(PHYSICS_SYSID, usv(x_m=edge)), key(USV, keys.STATE)).x_m == edge
    beyond = float(np.nextafter(np.float32(edge), np.float32(np.inf)))
    with pytest.raises(RejectedMessage):
        RX.decode(encoded(PHYSICS_SYSID, usv(x_m=beyond)), key(USV, keys.STATE))


def test_a_wire_without_bounds_still_refuses_every_non_finite_value():
    plain = FleetWire(254, KINDS)
    assert plain.decode(encoded(PHYSICS_SYSID, usv(x_m=1e30)), key(USV, keys.STATE)).x_m == pytest.approx(1e30)
    with pytest.raises(RejectedMessage):
        plain.decode(encoded(PHYSICS_SYSID, usv(x_m=INF)), key(USV, keys.STATE))


def test_unreadable_payloads_are_decode_errors_not_rejections():
    frame = encoded(USV, ActuatorCommand(USV, 1.5, (1.0, 2.0)))
    bad_crc = frame[:-1] + bytes([frame[-1] ^ 0xFF])
    unknown = frame[:7] + b"\xff\xff\xff" + frame[10:]
    for payload in (b"", b"\x00" * 40, frame[:-3], frame + b"\x01", bad_crc, unknown, "text"):
        with pytest.raises(CodecError) as info:
            RX.decode(payload, key(USV, keys.ACTUATOR))
        assert not isinstance(info.value, RejectedMessage)
    for odd_key in ("", "fleet/t/2", "fleet/t/2/nosuchstream", None):
        with pytest.raises(CodecError):
            RX.decode(frame, odd_key)


# -- the physics: saturate or refuse ------------------------------------------------------------------------


def _physics():
    return build_physics(SCENARIO, 0, F)


def _states(physics) -> np.ndarray:
    return np.concatenate([v.state for v in physics.vehicles.values()])


def test_the_physics_saturates_a_finite_command_beyond_the_actuator_limits():
    """A 1e6 N surge / -1e6 N m yaw command moves the hull exactly as the limits (150 N, -50 N m) do."""
    limits = (SCENARIO.usv_model.surge_force_max_n, -SCENARIO.usv_model.yaw_moment_max_n_m)
    huge, limited = _physics(), _physics()
    for _ in range(20):
        huge.step([ActuatorCommand(USV, huge.time_s, (1e6, -1e6))])
        limited.step([ActuatorCommand(USV, limited.time_s, limits)])
    assert np.array_equal(_states(huge), _states(limited))
    assert huge.vehicles[USV].command == limits
    assert huge.vehicles[USV].saturated_commands == 20 and limited.vehicles[USV].saturated_commands == 0
    assert huge.vehicles[USV].rejected_commands == 0


@pytest.mark.parametrize("bad", [(NAN, 0.0), (0.0, INF), (-INF, NAN), (10.0,), (10.0, 1.0, 0.0, 0.0)],
                         ids=["nan", "inf", "both", "one-channel", "four-channels"])
def test_the_physics_refuses_a_non_finite_or_mis_sized_command_and_holds_the_last(bad):
    refused, silent = _physics(), _physics()
    for p in (refused, silent):
        p.step([ActuatorCommand(USV, 0.0, (20.0, 1.0))])
    refused.step([ActuatorCommand(USV, refused.time_s, bad)])
    silent.step([])
    assert np.array_equal(_states(refused), _states(silent))
    assert np.all(np.isfinite(_states(refused)))
    v = refused.vehicles[USV]
    assert v.command == (20.0, 1.0) and v.rejected_commands == 1 and v.missed_commands == 1


def test_the_physics_ignores_and_counts_a_command_for_a_vehicle_it_does_not_have():
    p, q = _physics(), _physics()
    p.step([ActuatorCommand(99, 0.0, (1.0, 2.0))])
    q.step([])
    assert p.unknown_commands == 1 and np.array_equal(_states(p), _states(q))


# -- a vehicle's commands -------------------------------------------------------------------------------------


@pytest.mark.parametrize("params", [(1.0, INF, 0, 0, 0, 0, 0), (1.0, NAN, 0, 0, 0, 0, 0), (1.0, 1.5, 0, 0, 0, 0, 0),
                                    (1.0, -1.0, 0, 0, 0, 0, 0), (1.0, 1e300, 0, 0, 0, 0, 0)],
                         ids=["inf", "nan", "fraction", "negative", "huge"])
def test_a_vehicle_denies_a_mode_it_cannot_use_and_keeps_its_mode(params):
    node = build_vehicle(SCENARIO, "usv1", F, "default", "proposed", True)
    out = node.step([VehicleCommand(USV, MAV_CMD_DO_SET_MODE, params, 253)])
    assert [m.result for _, m in out] == [MAV_RESULT_DENIED] and node.mode == Mode.FORMATION


@pytest.mark.parametrize("arm", [2.0, NAN, INF, -1.0])
def test_a_vehicle_denies_an_arm_parameter_other_than_0_or_1(arm):
    node = build_vehicle(SCENARIO, "usv1", F, "default", "proposed", True)
    out = node.step([VehicleCommand(USV, MAV_CMD_COMPONENT_ARM_DISARM, (arm, 0, 0, 0, 0, 0, 0), 253)])
    assert [m.result for _, m in out] == [MAV_RESULT_DENIED] and node.armed


# -- the command lines ------------------------------------------------------------------------------------------


def _scenario_with(tmp_path: Path, name: str, old: str, new: str) -> str:
    text = scenario_toml(SCENARIO)  # Case 1 resolved: every key written out
    assert old in text
    path = tmp_path / name
    path.write_text(text.replace(old, new, 1), encoding="utf-8")
    return str(path)


def _bad_inputs(tmp_path: Path) -> list[tuple[list[str], str]]:
    py = [sys.executable, "-m"]
    malformed = tmp_path / "malformed.toml"
    malformed.write_text('schema_version = 1\n[time\n', encoding="utf-8")
    binary = tmp_path / "binary.toml"
    binary.write_bytes(b"\xff\xfe\x00\x01")
    unit = _scenario_with(tmp_path, "unit.toml", "position_max_m = 10000.0", "position_max_km = 10.0")
    sysid = _scenario_with(tmp_path, "sysid.toml", "sysid = 2\n", 'sysid = "two"\n')
    out = str(tmp_path / "out")
    c1 = str(CASE1)
    return [
        ([*py, "fleet.cli", "run", str(tmp_path / "nosuch.toml"), "--out", out], "cannot read"),
        ([*py, "fleet.cli", "run", str(malformed), "--out", out], "not valid TOML"),
        ([*py, "fleet.cli", "run", str(binary), "--out", out], "not UTF-8"),
        ([*py, "fleet.cli", "run", unit, "--out", out], "did you mean 'position_max_m'"),
        ([*py, "fleet.cli", "run", sysid, "--out", out], "vehicles[1].sysid"),
        ([*py, "fleet.cli", "run", c1, "--out", out, "--duration", "nan"], "--duration"),
        ([*py, "fleet.cli", "run", c1], "--out"),
        ([*py, "fleet.cli", "up", c1, "--out", out, "--fleet-id", "a/b"], "not a fleet id"),
        ([*py, "fleet.cli", "up", c1, "--out", out, "--listen", "tcp/nohost"], "--listen"),
        ([*py, "fleet.cli", "up", c1, "--out", out, "--processes", "usv1", "--bridge"], "no physics"),
        ([*py, "fleet.cli", "nosuch"], "invalid choice"),
        ([*py, "vehicles", c1, "--vehicle", "nosuch"], "no vehicle 'nosuch'"),
        ([*py, "vehicles", c1], "--vehicle"),
        ([*py, "vehicles", str(malformed), "--vehicle", "uav"], "not valid TOML"),
        ([*py, "sim", c1, "--duration", "inf"], "--duration"),
        ([*py, "sim", c1, "--realtime", "--speed", "0"], "--speed"),
        ([*py, "sim", unit], "position_max_km"),
        ([*py, "sim", c1, "--connect", "nonsense", "--no-signing"], "--connect"),
        ([*py, "gcs", "arm", c1, "--vehicle", "nosuch"], "unknown vehicle nosuch"),
        ([*py, "gcs", "status", c1, "--seconds", "-1"], "--seconds"),
        ([*py, "gcs", "mission", "start", c1, "--waypoints", str(tmp_path / "nosuch.csv")], "cannot read"),
        ([*py, "gcs", "mission", "start", c1, "--line", "1000", "0"], "would be refused"),
        ([*py, "gcs", "obstacle", "add", c1, "1", "nan"], "not a finite number"),
        ([*py, "gcs", "obstacle", "add", c1, "1e6", "0"], "would refuse a buoy"),
        ([*py, "gcs", "hold", c1, "--fleet-id", "*"], "not a fleet id"),
    ]


def test_bad_arguments_files_and_names_give_one_line_and_exit_2(tmp_path):
    """Every command line, every kind of bad input: exit 2, one line on stderr naming the problem, no traceback."""
    cases = _bad_inputs(tmp_path)
    running = [(subprocess.Popen(argv, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True), argv,
                expected) for argv, expected in cases]
    for process, argv, expected in running:
        _, stderr = process.communicate(timeout=120)
        lines = [line for line in stderr.splitlines() if line.strip()]
        where = " ".join(argv[2:])
        assert process.returncode == 2, (where, stderr)
        assert "Traceback" not in stderr, where
        assert len(lines) == 1, (where, stderr)
        assert expected in lines[0], (where, lines[0])


def test_fleet_up_on_a_port_another_fleet_holds_says_so_and_keeps_the_run_folder(tmp_path):
    """A second fleet started on the first's port (`fleet up`'s default, 7447, when one already runs): exit 2,
    no traceback, no line saying what starts or where its router is, its last line names the port in use and
    offers a free one for --listen; a run folder already at --out is left as it was (nothing in it overwritten
    or removed)."""
    out = tmp_path / "out"
    out.mkdir()
    earlier = {"metrics.json": b'{"verdict": "ok"}', "fleet.tlog": b"\x00" * 64}
    for name, data in earlier.items():
        (out / name).write_bytes(data)
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        done = subprocess.run([sys.executable, "-m", "fleet.cli", "up", str(CASE1), "--out", str(out), "--duration",
                               "1", "--no-figures", "--listen", f"tcp/127.0.0.1:{port}"],
                              cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert done.returncode == 2, done.stderr
    assert "Traceback" not in done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, lines  # nothing said before of a fleet that never ran
    last = lines[-1]
    assert f"127.0.0.1:{port}" in last and "Address already in use" in last, last
    assert "--listen tcp/127.0.0.1:" in last.split("e.g.")[-1], last
    assert sorted(p.name for p in out.iterdir()) == sorted(earlier)
    assert all((out / name).read_bytes() == data for name, data in earlier.items())
