"""A stock ground station on a running fleet: `fleet up --bridge`, and pymavlink's mavutil connected
as QGroundControl is (udpin, the bridge sending to it, unsigned: the bridge signs for it) and as a
client of SITL's TCP port is (tcp, signing with the fleet's key). One lockstep run of Case 1; every
wait is on a condition with a timeout, in sim time where it is about the fleet (GLOBAL_POSITION_INT's
time_boot_ms is the sim time), and the run folder is checked once the fixture has ended the run with
Ctrl-C (when usv3 is past the new buoy and usv4 back in formation)."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
from helpers import CASE1, ROOT, run_key_file
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink2

from comms.modes import ARDUPILOT_MODES, Mode, custom_mode
from comms.signing_key import SigningKey
from comms.ports import free_port
from gcs.geodetic import GeodeticFrame
from scenario.schema import load_scenario
from vehicles.build import build_vehicle
from vehicles.parameters import ParameterServer, as_float32

SCENARIO = load_scenario(ROOT / CASE1)
GEO = GeodeticFrame(SCENARIO.geodetic.origin_lat_deg, SCENARIO.geodetic.origin_lon_deg, SCENARIO.geodetic.origin_alt_m)
DURATION_S = 600.0  # sim time: longer than the steps; the fixture ends the run with Ctrl-C once they are done
UAV, USV1, USV3, USV4 = 1, 2, 4, 5
R_OLO_M = SCENARIO.avoidance.obstacle_radius_lower_m
LEAD_S = 12.0  # the new buoy goes where usv3 should be this much sim time after the upload
INSIDE_M = 1.5  # ... and this far inside its path, as the scenario's own buoys (scenarios/case1.toml)
BEYOND_M = 15.0  # the run goes on until usv3's slot is this far past the buoy (the test asks 5 m of its hull)
STARTUP_S = 120.0  # wall time for a loaded machine to start the fleet (eight processes, the physics' numba caches)
STEP_S = 30.0  # wall time for one exchange with the fleet (a few frames; loaded-machine margin)
HOLD_BEFORE_S, HOLD_AFTER_S = 2.0, 3.0  # sim time in LOITER before and after HOLD_GAIN changes
NEW_HOLD_GAIN = 0.2


class Gcs:
    """One mavutil connection, pumped: the newest message per (source, type) and every COMMAND_ACK."""

    def __init__(self, device: str, component: int, key: bytes | None = None) -> None:
        self.m = mavutil.mavlink_connection(device, source_system=255, source_component=component)
        if key is not None:
            self.m.setup_signing(key, sign_outgoing=True, link_id=9)
        self.newest: dict[tuple[int, str], object] = {}
        self.log: list[object] = []

    def pump(self, until, timeout_s: float, what: str):
        deadline = time.monotonic() + timeout_s
        while True:
            result = until()
            if result:
                return result
            assert time.monotonic() < deadline, f"timed out after {timeout_s} s waiting for {what}"
            msg = self.m.recv_match(blocking=True, timeout=0.2)
            if msg is not None and msg.get_type() != "BAD_DATA":
                self.newest[(msg.get_srcSystem(), msg.get_type())] = msg
                self.log.append(msg)

    def sim_time_s(self, sysid: int = UAV) -> float:
        g = self.newest.get((sysid, "GLOBAL_POSITION_INT"))
        return -1.0 if g is None else g.time_boot_ms / 1e3

    def first(self, predicate, start: int = 0):
        return next((m for m in self.log[start:] if predicate(m)), None)


def _nominal(offset_m, t_s: float) -> tuple[float, float]:
    vx, vy = SCENARIO.leader.velocity_m_s
    return vx * t_s + offset_m[0], vy * t_s + offset_m[1]


@dataclass
class Run:
    out: Path
    heartbeats: dict = field(default_factory=dict)
    facts: dict = field(default_factory=dict)


def _download_fence(gcs: Gcs, target: int) -> list:
    start = len(gcs.log)
    gcs.m.mav.mission_request_list_send(target, 1, mission_type=mavlink2.MAV_MISSION_TYPE_FENCE)
    count = gcs.pump(lambda: gcs.first(lambda m: m.get_type() == "MISSION_COUNT" and m.get_srcSystem() == target,
                                       start), STEP_S, f"MISSION_COUNT from {target}")
    items = []
    for seq in range(count.count):
        at = len(gcs.log)
        gcs.m.mav.mission_request_int_send(target, 1, seq, mission_type=mavlink2.MAV_MISSION_TYPE_FENCE)
        items.append(gcs.pump(lambda: gcs.first(lambda m: m.get_type() == "MISSION_ITEM_INT" and m.seq == seq
                                                and m.get_srcSystem() == target, at), STEP_S, f"fence item {seq}"))
    gcs.m.mav.mission_ack_send(target, 1, mavlink2.MAV_MISSION_ACCEPTED, mission_type=mavlink2.MAV_MISSION_TYPE_FENCE)
    return items


def _ack(gcs: Gcs, sysid: int, command: int, start: int):
    return gcs.pump(lambda: gcs.first(lambda m: m.get_type() == "COMMAND_ACK" and m.get_srcSystem() == sysid
                                      and m.command == command, start), STEP_S, f"COMMAND_ACK {command} from {sysid}")


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> Run:
    out = tmp_path_factory.mktemp("bridged")
    udp_port, tcp_port, router = free_port(), free_port(), f"tcp/127.0.0.1:{free_port()}"
    launcher = subprocess.Popen(
        [sys.executable, "-m", "fleet.cli", "up", CASE1, "--out", str(out), "--fleet-id", f"br{os.getpid()}",
         "--listen", router, "--no-figures", "--duration", repr(DURATION_S), "--bridge-out",
         f"udp:127.0.0.1:{udp_port}", "--bridge-tcp-listen", str(tcp_port), "--bridge-sign-for-gcs"],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    result = Run(out)
    facts = result.facts
    try:
        qgc = Gcs(f"udpin:127.0.0.1:{udp_port}", 190)
        qgc.pump(lambda: {s for s, t in qgc.newest if t == "HEARTBEAT"} >= {v.sysid for v in SCENARIO.vehicles},
                 STARTUP_S, "a HEARTBEAT from every vehicle")
        result.heartbeats = {s: m for (s, t), m in qgc.newest.items() if t == "HEARTBEAT"}
        key = SigningKey.from_file(run_key_file(out), "run key").secret
        tcp = Gcs(f"tcp:127.0.0.1:{tcp_port}", 191, key)

        # positions that move, on the map and in the local frame
        qgc.pump(lambda: qgc.sim_time_s(USV1) > 0.0, STEP_S, "GLOBAL_POSITION_INT")
        first = qgc.newest[(USV1, "GLOBAL_POSITION_INT")]
        qgc.pump(lambda: qgc.sim_time_s(USV1) >= first.time_boot_ms / 1e3 + 3.0, STEP_S, "3 s of sim time")
        facts["positions"] = (first, qgc.newest[(USV1, "GLOBAL_POSITION_INT")])
        facts["pairs"] = [(g, n) for g in qgc.log if g.get_type() == "GLOBAL_POSITION_INT"
                          for n in qgc.log if n.get_type() == "LOCAL_POSITION_NED"
                          and (n.get_srcSystem(), n.time_boot_ms) == (g.get_srcSystem(), g.time_boot_ms)]

        # the parameter list of usv2 over the signed TCP link
        tcp.m.mav.param_request_list_send(3, 0)
        facts["params"] = tcp.pump(lambda: (lambda got: got if got and len(got) == next(iter(got.values())).param_count
                                            else None)({m.param_id: m for m in tcp.log if m.get_type() == "PARAM_VALUE"
                                                        and m.get_srcSystem() == 3}), STEP_S, "every PARAM_VALUE")

        # the fence of usv1, then a new buoy uploaded to the UAV (as a ground station's selected vehicle)
        facts["fence"] = _download_fence(tcp, USV1)
        t_upload = qgc.sim_time_s(USV3)
        centre = _nominal(SCENARIO.vehicle("usv3").formation_offset_m, t_upload + LEAD_S)
        vx, vy = SCENARIO.leader.velocity_m_s
        speed = math.hypot(vx, vy)
        centre = (centre[0] - INSIDE_M * vy / speed, centre[1] + INSIDE_M * vx / speed)  # to the left, inside
        circles = [tuple(o.position_m) for o in SCENARIO.obstacles] + [centre]
        start = len(qgc.log)
        qgc.m.mav.mission_count_send(UAV, 1, len(circles), mission_type=mavlink2.MAV_MISSION_TYPE_FENCE)
        for seq, (x, y) in enumerate(circles):
            qgc.pump(lambda: qgc.first(lambda m: m.get_type() == "MISSION_REQUEST_INT" and m.seq == seq, start),
                     STEP_S, f"MISSION_REQUEST_INT {seq}")
            lat, lon = GEO.to_e7(x, y)
            qgc.m.mav.mission_item_int_send(UAV, 1, seq, mavlink2.MAV_FRAME_GLOBAL,
                                           mavlink2.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION, 0, 1, R_OLO_M, 0, 0, 0,
                                           lat, lon, 0.0, mission_type=mavlink2.MAV_MISSION_TYPE_FENCE)
        facts["upload_ack"] = qgc.pump(lambda: qgc.first(lambda m: m.get_type() == "MISSION_ACK", start), STEP_S,
                                       "the upload's MISSION_ACK")
        deadline = time.monotonic() + STEP_S
        while len(_download_fence(tcp, USV3)) != len(circles):  # the bridge spreads it to the other vehicles
            assert time.monotonic() < deadline, "the new buoy never reached usv3"
        facts.update(centre=centre, t_upload=t_upload, t_spread=qgc.sim_time_s(USV3))

        # usv4 to LOITER as pymavlink's set_mode sends it (MAV_CMD_DO_SET_MODE), a gain changed, back with SET_MODE
        qgc.m.target_system, qgc.m.target_component, qgc.m.sysid = USV4, 1, USV4
        start = len(qgc.log)
        qgc.m.set_mode("LOITER")
        facts["loiter_ack"] = _ack(qgc, USV4, mavlink2.MAV_CMD_DO_SET_MODE, start)
        qgc.pump(lambda: mavutil.mode_string_v10(qgc.newest[(USV4, "HEARTBEAT")]) == "LOITER", STEP_S,
                 "usv4's HEARTBEAT in LOITER")
        t_hold = qgc.sim_time_s(USV4)
        qgc.pump(lambda: qgc.sim_time_s(USV4) >= t_hold + HOLD_BEFORE_S, STEP_S, "time in LOITER")
        at = len(tcp.log)
        tcp.m.mav.param_set_send(USV4, 1, b"HOLD_GAIN", NEW_HOLD_GAIN, mavlink2.MAV_PARAM_TYPE_REAL32)
        facts["hold_gain"] = tcp.pump(lambda: tcp.first(lambda m: m.get_type() == "PARAM_VALUE"
                                                        and m.param_id == "HOLD_GAIN" and m.get_srcSystem() == USV4,
                                                        at), STEP_S, "HOLD_GAIN's PARAM_VALUE")
        t_set = qgc.sim_time_s(USV4)
        qgc.pump(lambda: qgc.sim_time_s(USV4) >= t_set + HOLD_AFTER_S, STEP_S, "time in LOITER after the change")
        start = len(qgc.log)
        qgc.m.mav.set_mode_send(USV4, mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, custom_mode("usv", Mode.FORMATION))
        facts["guided_ack"] = _ack(qgc, USV4, mavlink2.MAVLINK_MSG_ID_SET_MODE, start)
        passed_s = max(t_upload + LEAD_S + BEYOND_M / speed, qgc.sim_time_s(USV4) + HOLD_AFTER_S)
        qgc.pump(lambda: qgc.sim_time_s(USV3) >= passed_s, 4 * (passed_s - qgc.sim_time_s(USV3)) + STEP_S,
                 "usv3 past the new buoy")
        launcher.send_signal(signal.SIGINT)  # as Ctrl-C: the launcher writes the run folder of what it recorded
        stdout, stderr = launcher.communicate(timeout=120)
        assert launcher.returncode == 130, stderr[-2000:]
    finally:
        if launcher.poll() is None:
            launcher.kill()
            launcher.wait()
    return result


def test_every_vehicle_heartbeats_with_its_type_armed_flag_and_mode_name(run: Run):
    """As pymavlink names them (the tables MAVProxy and QGroundControl use): a quadrotor and four boats, all
    armed, all GUIDED (formation), autopilot GENERIC."""
    for v in SCENARIO.vehicles:
        hb = run.heartbeats[v.sysid]
        assert hb.type == (mavlink2.MAV_TYPE_QUADROTOR if v.kind == "uav" else mavlink2.MAV_TYPE_SURFACE_BOAT)
        assert hb.base_mode & mavlink2.MAV_MODE_FLAG_SAFETY_ARMED and hb.autopilot == mavlink2.MAV_AUTOPILOT_GENERIC
        assert mavutil.mode_string_v10(hb) == "GUIDED"


def test_global_position_moves_and_agrees_with_the_local_position(run: Run):
    """usv1's GLOBAL_POSITION_INT moves over 3 s of sim time as far as the run recorded its hull moving between
    the same two times, within 3 cm (1e-7 deg of latitude is 1.1 cm, at each end), and that is a real motion
    (over 0.3 m: it starts at rest on its slot and the fleet sets off at 1.26 m/s); every GLOBAL_POSITION_INT
    put back on the tangent plane is its LOCAL_POSITION_NED of the same time within 2 cm (LOCAL_POSITION_NED
    is float32)."""
    a, b = run.facts["positions"]
    moved = math.dist(GEO.from_e7(a.lat, a.lon), GEO.from_e7(b.lat, b.lon))
    t = np.load(run.out / "trajectory.npz")
    hull = t["hull_position_m"][:, list(t["vehicle_ids"]).index("usv1"), :2]
    at = [int(np.argmin(np.abs(t["t_s"] - m.time_boot_ms / 1e3))) for m in (a, b)]
    assert moved > 0.3
    assert abs(moved - float(np.linalg.norm(hull[at[1]] - hull[at[0]]))) < 0.03
    assert len(run.facts["pairs"]) >= 5
    for g, n in run.facts["pairs"]:
        east, north = GEO.from_e7(g.lat, g.lon)
        assert math.hypot(east - n.y, north - n.x) < 0.02


def test_the_parameter_list_is_the_vehicles_own(run: Run):
    """usv2's list over the signed TCP link: every parameter, each the value its own table holds."""
    server = ParameterServer(build_vehicle(SCENARIO, "usv2", "x", "default", "proposed", True), 1)
    params = run.facts["params"]
    assert sorted(params) == sorted(p.name for p in server.params)
    assert all(params[p.name].param_value == as_float32(server.value(p.name)) for p in server.params)


def test_the_fence_downloads_as_the_scenarios_buoys_on_the_map(run: Run):
    items = run.facts["fence"]
    assert [(i.command, i.frame, i.mission_type) for i in items] == [
        (mavlink2.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION, mavlink2.MAV_FRAME_GLOBAL, mavlink2.MAV_MISSION_TYPE_FENCE)] * 2
    for item, obstacle in zip(items, SCENARIO.obstacles):
        assert math.dist(GEO.from_e7(item.x, item.y), obstacle.position_m) < 0.012


def test_a_buoy_uploaded_to_one_vehicle_reaches_the_vessels_and_one_passes_it_outside_r_olo(run: Run):
    """The UAV accepts the upload, the bridge spreads it to usv3, and usv3, whose nominal path passes 1.5 m from
    the buoy, keeps its hand point at R_olo or more from it from the moment it has the fence, and passes it
    (from 5 m before to 5 m beyond it along the leader's track)."""
    assert run.facts["upload_ack"].type == mavlink2.MAV_MISSION_ACCEPTED
    t = np.load(run.out / "trajectory.npz")
    # the new buoy as the vessels hold it (the map's 1e-7 deg keep it within 1.2 cm); the upload carries the
    # scenario's buoys too, through the map, so the fleet's obstacles after it are all three anew, x-sorted
    added = t["obstacles_since_s"] > 0.0
    centres = t["obstacles_xy_m"][added]
    centre = centres[np.argmin(np.linalg.norm(centres - np.array(run.facts["centre"]), axis=1))]
    assert tuple(centre) == pytest.approx(run.facts["centre"], abs=0.012)
    names = list(t["vehicle_ids"])
    hand = t["position_m"][:, names.index("usv3"), :2]
    after = t["t_s"] >= run.facts["t_spread"]
    assert np.linalg.norm(hand[after] - centre, axis=1).min() >= R_OLO_M
    track = np.array(SCENARIO.leader.velocity_m_s) / np.linalg.norm(SCENARIO.leader.velocity_m_s)
    along = (hand[after] - centre) @ track
    assert along.min() < -5.0 and along.max() > 5.0


def test_a_mode_change_as_stock_tools_send_it_is_acknowledged_and_flown(run: Run):
    """DO_SET_MODE (pymavlink's set_mode) and SET_MODE (acknowledged as command 11, as ArduPilot does) are
    ACCEPTED; the trajectory's mode array shows one stretch of LOITER (5), which holds the moment the vehicle
    took the gain sent while the test saw it loiter, and GUIDED (15) before and after it."""
    assert run.facts["loiter_ack"].result == run.facts["guided_ack"].result == mavlink2.MAV_RESULT_ACCEPTED
    t = np.load(run.out / "trajectory.npz")
    mode = t["mode"][:, list(t["vehicle_ids"]).index("usv4")]
    held = np.flatnonzero(mode == custom_mode("usv", Mode.HOLD))
    assert len(held) > 0 and np.all(np.diff(held) == 1)  # one stretch
    assert set(mode[:held[0]]) == set(mode[held[-1] + 1:]) == {custom_mode("usv", Mode.FORMATION)}
    [change] = json.loads((run.out / "metrics.json").read_text())["vehicles"]["usv4"]["parameter_changes"]
    assert t["t_s"][held[0]] <= change["sim_time_s"] < t["t_s"][held[-1]]


def test_a_gain_set_in_flight_changes_the_vehicles_command_by_its_law(run: Run):
    """The hold law (vehicles.node): velocity command = -gain (p - p_hold), at most hold_speed_max_m_s, with
    p_hold the hand point where the hold began. From the trajectory: the scenario's gain up to the tick the
    vehicle took HOLD_GAIN (metrics.json records it), NEW_HOLD_GAIN from the next; both as float32 travels
    (1e-4 m/s covers the telemetry's float32 of a 1 m/s command and of 50 m positions)."""
    assert run.facts["hold_gain"].param_value == pytest.approx(NEW_HOLD_GAIN)
    metrics = json.loads((run.out / "metrics.json").read_text())
    [change] = metrics["vehicles"]["usv4"]["parameter_changes"]
    assert (change["name"], change["old"], change["requester"]) == ("HOLD_GAIN", SCENARIO.failsafe.hold_gain_per_s,
                                                                    [255, 191])
    assert change["new"] == pytest.approx(NEW_HOLD_GAIN)
    t = np.load(run.out / "trajectory.npz")
    me = list(t["vehicle_ids"]).index("usv4")
    held = np.flatnonzero(t["mode"][:, me] == custom_mode("usv", Mode.HOLD))
    p = t["position_m"][held, me, :2]
    command = np.linalg.norm(t["velocity_command_m_s"][held, me], axis=1)
    offset = np.linalg.norm(p - p[0], axis=1)
    gain = np.where(t["t_s"][held] <= change["sim_time_s"] + 1e-9, SCENARIO.failsafe.hold_gain_per_s, change["new"])
    expected = np.minimum(gain * offset, SCENARIO.failsafe.hold_speed_max_m_s)
    assert np.abs(command - expected).max() < 1e-4
    assert (gain == change["new"]).sum() > 100 and (gain != change["new"]).sum() > 100  # both laws were flown


def test_mavflightmodes_names_the_projects_modes_in_the_tlog(run: Run):
    """pymavlink's mavflightmodes.py on fleet.tlog follows the first vehicle it hears and names its modes with
    ArduPilot's tables: only the fleet's own names appear (the physics and the ground tools say autopilot
    INVALID, so it never follows them); read per vehicle, usv4's LOITER is there too."""
    script = Path(sys.executable).with_name("mavflightmodes.py")
    text = subprocess.run([sys.executable, str(script), str(run.out / "fleet.tlog")], capture_output=True, text=True,
                          timeout=300, check=True).stdout
    names = {name for kind in ARDUPILOT_MODES.values() for _, name in kind.values()}
    assert "GUIDED" in text and not any(bad in text for bad in ("ACRO", "MANUAL", "Mode("))
    shown = {line.split()[0] for line in text.split("Time per mode:")[1].splitlines() if line.strip()}
    assert shown <= names
    log = mavutil.mavlink_connection(str(run.out / "fleet.tlog"))
    modes: dict[int, set[str]] = {}
    while (msg := log.recv_match(type="HEARTBEAT")) is not None:
        if log.probably_vehicle_heartbeat(msg):
            modes.setdefault(msg.get_srcSystem(), set()).add(mavutil.mode_string_v10(msg))
    assert set(modes) == {v.sysid for v in SCENARIO.vehicles}
    assert modes[USV4] == {"GUIDED", "LOITER"} and all(m == {"GUIDED"} for s, m in modes.items() if s != USV4)
