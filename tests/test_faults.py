"""Faults survived, nothing lost: processes of a running `fleet up` killed from the outside.

Every wait is on a condition with a timeout; the fleets run on loopback.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from helpers import CASE1, ROOT, run_key_file
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink2

from comms.modes import Mode, custom_mode
from comms.signing_key import ENV_KEY, ENV_KEY_FILE
from comms.wire import GCS_SYSID, PHYSICS_SYSID
from gcs.tlog import records as whole_tlog_records
from fleet.options import RunOptions
from fleet.run import run_in_memory
from scenario.schema import load_scenario
from comms.ports import free_port

pytestmark = pytest.mark.slow

MAGIC_V2 = 0xFD
ODOMETRY = mavlink2.MAVLINK_MSG_ID_ODOMETRY
TELEMETRY = mavlink2.MAVLINK_MSG_ID_DEBUG_FLOAT_ARRAY  # a vehicle's controller telemetry: what ends its outage
SIGNED = 0x01
STAMP_BYTES = 8
KIND_OF = {v.sysid: v.kind for v in load_scenario(ROOT / CASE1).vehicles}
OPEN_WATER = ROOT / "tests" / "data" / "case1_open_water.toml"  # Case 1 without its buoys
STAMP_LAG_S = 0.5  # how much later than its sender the launcher may stamp a frame in the tlog (a loaded machine)
# Wall time for seven processes to start (each imports zenoh and pymavlink, the physics numba and its compiled
# kernels) or one to start again: 5-10 s on a quiet machine; the bound only ends a test that would hang.
START_UP_S = 240.0


def tlog_records(path: Path) -> tuple[int, int]:
    """(complete records, bytes left over after the last complete one), walking the tlog's framing:
    an 8-byte stamp, then a MAVLink 2 frame (10-byte header, payload, 2-byte CRC, 13-byte signature if signed)."""
    data = path.read_bytes()
    offset = records = 0
    while offset + STAMP_BYTES + 3 <= len(data):
        frame = offset + STAMP_BYTES
        assert data[frame] == MAGIC_V2, f"record {records} at byte {offset} does not start a MAVLink 2 frame"
        size = 10 + data[frame + 1] + 2 + (13 if data[frame + 2] & SIGNED else 0)
        if frame + size > len(data):
            break
        offset = frame + size
        records += 1
    return records, len(data) - offset


class TlogFollower:
    """Reads a growing tlog as the launcher writes it: each sender's last frame and every HEARTBEAT
    (wall stamp, sysid, custom_mode, system_status). The launcher checked each frame's signature before writing it."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.offset = 0
        self.last_frame_s: dict[int, float] = {}
        self.heartbeats: list[tuple[float, int, int, int, float]] = []  # ..., and physics_sim_s when it came
        self.last_frame_sim_s: dict[int, float] = {}  # physics_sim_s when each sender's last frame came
        self.physics_sim_s = 0.0  # the newest state's sim time (ODOMETRY time_usec, the first payload field)
        self.telemetry_sim_s: dict[int, float] = {}  # each vehicle's newest telemetry stamp (time_usec, first too)

    def poll(self) -> int:
        """Read what was added; return how many bytes have been read in all."""
        if not self.path.exists():
            return 0
        with self.path.open("rb") as fh:
            fh.seek(self.offset)
            data = fh.read()
        at = 0  # where the whole records read so far end
        for at, stamp_s, frame in whole_tlog_records(data):
            sysid = frame[5]
            self.last_frame_s[sysid] = stamp_s
            self.last_frame_sim_s[sysid] = self.physics_sim_s
            msgid = int.from_bytes(frame[7:10], "little")
            payload = frame[10:10 + frame[1]]
            if msgid in (ODOMETRY, TELEMETRY):
                sim_s = int.from_bytes(payload[:8].ljust(8, b"\0"), "little") / 1e6
                if msgid == ODOMETRY and sysid == PHYSICS_SYSID:
                    self.physics_sim_s = max(self.physics_sim_s, sim_s)
                elif msgid == TELEMETRY:
                    self.telemetry_sim_s[sysid] = max(self.telemetry_sim_s.get(sysid, sim_s), sim_s)
            if msgid == 0:  # HEARTBEAT, its payload zero-trimmed
                payload = payload.ljust(9, b"\0")
                self.heartbeats.append((stamp_s, sysid, int.from_bytes(payload[:4], "little"), payload[7],
                                        self.physics_sim_s))
        self.offset += at
        return self.offset

    def first_heartbeat(self, sysid: int, after_s: float, mode: Mode, status: int) -> float | None:
        """The stamp of ``sysid``'s first HEARTBEAT after ``after_s`` with that mode and state, if any yet."""
        found = self._first_heartbeat(sysid, after_s, mode, status)
        return None if found is None else found[0]

    def first_heartbeat_sim_s(self, sysid: int, after_s: float, mode: Mode, status: int) -> float | None:
        """The newest state's sim time when that HEARTBEAT (:meth:`first_heartbeat`) came, if any yet."""
        found = self._first_heartbeat(sysid, after_s, mode, status)
        return None if found is None else found[4]

    def _first_heartbeat(self, sysid: int, after_s: float, mode: Mode, status: int):
        self.poll()
        number = custom_mode(KIND_OF[sysid], mode)
        return next((h for h in self.heartbeats if h[1] == sysid and h[0] > after_s and h[2] == number
                     and h[3] == status), None)


def wait_for(condition, timeout_s: float, what: str, every_s: float = 0.1) -> None:
    """Poll ``condition`` until it holds; fail naming ``what`` after ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < deadline, f"timed out after {timeout_s} s waiting for {what}"
        time.sleep(every_s)  # polling files another process writes, bounded by the deadline


def children_of(pid: int) -> dict[str, int]:
    """The launcher's children by fleet name (physics, gcs, or the vehicle's name), from /proc."""
    out = {}
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            children = (task / "children").read_text().split()
        except OSError:
            continue  # a thread that ended meanwhile
        for child in children:
            try:
                argv = Path(f"/proc/{child}/cmdline").read_bytes().split(b"\0")
            except OSError:
                continue  # ended and reaped meanwhile
            if b"-m" not in argv:
                continue  # ended, not yet reaped
            module = argv[argv.index(b"-m") + 1].decode()
            name = argv[argv.index(b"--vehicle") + 1].decode() if module == "vehicles" else module
            out["physics" if module == "sim" else name] = int(child)
    return out


def running(launcher: subprocess.Popen) -> bool:
    """True while the launcher runs; fails the test, with its output, once it has ended."""
    assert launcher.poll() is None, f"the run ended first (exit {launcher.returncode}): {launcher.stderr.read()[-600:]}"
    return True


def cmdline(pid: int) -> list[str]:
    return [a.decode() for a in Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0") if a]


def start_replacement(argv: list[str], out: Path) -> subprocess.Popen:
    """The same command as a process the launcher started, with the run's signing key from its folder.
    Its stderr goes to a file: a pipe nobody reads until the end could fill and stall it (and, through
    Zenoh's blocking congestion control, its publishers)."""
    env = {k: v for k, v in os.environ.items() if k not in (ENV_KEY, ENV_KEY_FILE)}
    with (out / f"replacement-{Path(argv[2]).name}.stderr").open("w") as stderr:
        return subprocess.Popen(argv, cwd=ROOT, env={**env, ENV_KEY_FILE: str(run_key_file(out))},
                                stdout=subprocess.PIPE, stderr=stderr, text=True)


def stop(process: subprocess.Popen | None) -> str:
    """SIGINT, then its output (its closing JSON line)."""
    if process is None:
        return ""
    if process.poll() is None:
        process.send_signal(signal.SIGINT)
    return process.communicate(timeout=30)[0]


def kill_child(launcher: subprocess.Popen, name: str) -> list[str]:
    """SIGKILL the launcher's child ``name``, wait until the launcher has reaped it; its command line."""
    pid = children_of(launcher.pid)[name]
    argv = cmdline(pid)
    os.kill(pid, signal.SIGKILL)
    wait_for(lambda: not Path(f"/proc/{pid}").exists(), 30, f"the launcher to reap {name}")
    return argv


def interrupt(launcher: subprocess.Popen) -> str:
    """Ctrl-C the launcher once the test has seen what it waited for: it writes the run folder of what it
    recorded and exits 130; returns its stderr. (A test that waited for the run's own end instead raced the
    fleet: on a loaded machine a replacement's start-up alone took longer than the rest of the run.)"""
    launcher.send_signal(signal.SIGINT)
    _, stderr = launcher.communicate(timeout=120)
    assert launcher.returncode == 130, stderr
    return stderr


def kill_if_running(launcher: subprocess.Popen) -> None:
    """A test's last word: SIGKILL the launcher's whole process group if it still runs."""
    if launcher.poll() is None:
        os.killpg(launcher.pid, signal.SIGKILL)
        launcher.communicate(timeout=30)


def launch(out: Path, *flags: str, scenario: str | Path = CASE1) -> subprocess.Popen:
    """`fleet up` on ``scenario`` (Case 1) in its own process group (so the test can kill it with all its
    children)."""
    return subprocess.Popen([sys.executable, "-m", "fleet.cli", "up", str(scenario), "--out", str(out), "--fleet-id",
                             f"faults{os.getpid()}", "--listen", f"tcp/127.0.0.1:{free_port()}", "--no-figures",
                             *flags], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)


def test_a_run_killed_with_sigkill_leaves_a_tlog_that_parses_to_its_last_record(tmp_path):
    """SIGKILL to the launcher and every child at once, mid-run: fleet.tlog still opens with mavutil and every
    record in it is whole (each is flushed to the OS as it is written, and the OS keeps what it was given), it
    holds at least the records counted just before the kill, and no metrics.json was left behind."""
    launcher = launch(tmp_path, "--duration", "60")
    tlog = tmp_path / "fleet.tlog"
    try:
        wait_for(lambda: launcher.poll() is None and tlog.exists() and tlog_records(tlog)[0] > 5000, START_UP_S,
                 "5000 frames in the tlog")
        before, _ = tlog_records(tlog)
    finally:
        os.killpg(launcher.pid, signal.SIGKILL)
        launcher.communicate(timeout=30)
    assert launcher.returncode == -signal.SIGKILL
    records, left_over = tlog_records(tlog)
    assert records >= before and left_over == 0  # no torn record, not even the last
    log = mavutil.mavlink_connection(str(tlog))
    parsed = bad = 0
    while (msg := log.recv_match()) is not None:
        if msg.get_type() == "BAD_DATA":
            bad += 1
        else:
            parsed += 1
    assert (parsed, bad) == (records, 0)
    assert not (tmp_path / "metrics.json").exists()


_ATOMIC_WRITER = """
import sys
from pathlib import Path
from fleet.output import write_json_atomic
path = Path(sys.argv[1])
for n in range(10**6):
    write_json_atomic(path, {"n": n, "samples": list(range(20000))})
    print(n, flush=True)
"""


@pytest.mark.timeout(60)  # bounds the blocking reads of the writer's progress lines
@pytest.mark.parametrize("writes_before_kill", [1, 3, 10])
def test_metrics_json_killed_mid_write_is_the_previous_complete_file(tmp_path, writes_before_kill):
    """A process SIGKILLed while it rewrites metrics.json (about 130 kB a write, back to back) leaves the last
    complete one: write_json_atomic writes a temporary file, fsyncs it and renames it into place."""
    path = tmp_path / "metrics.json"
    writer = subprocess.Popen([sys.executable, "-c", _ATOMIC_WRITER, str(path)], cwd=ROOT, stdout=subprocess.PIPE,
                              text=True)
    try:
        done = [int(writer.stdout.readline()) for _ in range(writes_before_kill)]
    finally:
        writer.kill()
        writer.communicate(timeout=30)
    data = json.loads(path.read_text())
    assert data["n"] >= done[-1] and data["samples"][-1] == 19999


def test_a_killed_physics_is_noticed_by_every_vehicle_and_reported_by_the_launcher(tmp_path):
    """SIGKILL to the physics of a real-time run: within physics_timeout_s (2 s of wall time) without a state
    (and up to 1 s more: the vehicle's idle wait and the launcher's 0.2 s loop, which stamps the tlog, lag
    under load; measured 2.009 s) every vehicle's HEARTBEAT says CRITICAL and HOLD (read back from the tlog), and
    the launcher writes the run folder of what it recorded and ends with the verdict incomplete (exit code 4),
    naming the physics, the signal, the sim time reached and the vehicles that noticed."""
    scenario = load_scenario(ROOT / CASE1)
    timeout_s = scenario.failsafe.physics_timeout_s
    launcher = launch(tmp_path, "--duration", "60", "--realtime", "--speed", "2")
    tlog = tmp_path / "fleet.tlog"
    try:
        wait_for(lambda: launcher.poll() is None and tlog.exists() and tlog_records(tlog)[0] > 3000, START_UP_S,
                 "3000 frames in the tlog")
        os.kill(children_of(launcher.pid)["physics"], signal.SIGKILL)
        _, stderr = launcher.communicate(timeout=60)
    finally:
        kill_if_running(launcher)
    assert launcher.returncode == 4, stderr
    assert "run incomplete" in stderr and "physics was killed by SIGKILL" in stderr
    assert "vehicles that reported it lost: uav, usv1, usv2, usv3, usv4" in stderr, stderr
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["verdict"] == "incomplete" and metrics["status"]["complete"] is False
    recorded_s = metrics["status"]["sim_time_recorded_s"]
    assert 0 < recorded_s < 60 and f"recorded {recorded_s:g} s of sim time of the 60 s asked for" in stderr
    log = mavutil.mavlink_connection(str(tlog))
    physics_last_s, critical_since_s = 0.0, {}
    while (msg := log.recv_match()) is not None:
        source = msg.get_srcSystem()
        if source == PHYSICS_SYSID:
            physics_last_s = msg._timestamp
        elif (msg.get_type() == "HEARTBEAT" and msg.system_status == mavutil.mavlink.MAV_STATE_CRITICAL
              and msg.custom_mode == custom_mode(KIND_OF[source], Mode.HOLD) and msg._timestamp > physics_last_s):
            critical_since_s.setdefault(source, msg._timestamp)
    assert set(critical_since_s) == {v.sysid for v in scenario.vehicles}
    delays = [t - physics_last_s for t in critical_since_s.values()]
    # tlog stamps are the launcher's receive times, which lag a sender by up to one loop (0.2 s) and more under load
    assert all(timeout_s - STAMP_LAG_S < d < timeout_s + 1.0 for d in delays), delays


ACTIVE, CRITICAL = mavutil.mavlink.MAV_STATE_ACTIVE, mavutil.mavlink.MAV_STATE_CRITICAL


def test_a_killed_gcs_leaves_the_uav_holding_and_a_new_gcs_takes_over(tmp_path):
    """SIGKILL to the GCS of a real-time run (speed 1): the UAV extrapolates the leader for leader_timeout_s
    (2 s), then its HEARTBEAT (1 Hz) says CRITICAL/HOLD; a new `gcs mission start` with the run's key brings
    it back to ACTIVE/FORMATION, and the run folder has the outage, from the GCS's last setpoint to the new
    GCS's first, in metrics.json."""
    scenario = load_scenario(ROOT / CASE1)
    uav = next(v.sysid for v in scenario.vehicles if v.kind == "uav")
    timeout_sim_s = scenario.failsafe.leader_timeout_s  # the UAV's leader timeout counts sim time
    launcher = launch(tmp_path, "--duration", repr(LONG_RUN_S), "--realtime", "--speed", "1")
    follow = TlogFollower(tmp_path / "fleet.tlog")
    replacement = None
    try:
        wait_for(lambda: launcher.poll() is None and follow.poll() > 200_000, START_UP_S,
                 "the fleet to run")
        gcs_pid = children_of(launcher.pid)["gcs"]
        argv = cmdline(gcs_pid)
        os.kill(gcs_pid, signal.SIGKILL)
        wait_for(lambda: follow.first_heartbeat(uav, follow.last_frame_s[GCS_SYSID], Mode.HOLD, CRITICAL), 30,
                 "the UAV to hold")
        gcs_last_frame_s, gcs_last_sim_s = follow.last_frame_s[GCS_SYSID], follow.last_frame_sim_s[GCS_SYSID]
        held_s = follow.first_heartbeat(uav, gcs_last_frame_s, Mode.HOLD, CRITICAL)
        held_sim_s = follow.first_heartbeat_sim_s(uav, gcs_last_frame_s, Mode.HOLD, CRITICAL)
        replacement = start_replacement(argv, tmp_path)
        wait_for(lambda: running(launcher) and follow.first_heartbeat(uav, held_s, Mode.FORMATION, ACTIVE)
                 and follow.last_frame_s[GCS_SYSID] > held_s, 60, "the UAV to rejoin the new GCS's leader")
        back_sim_s = follow.physics_sim_s
        wait_for(lambda: running(launcher) and follow.poll() and follow.physics_sim_s > back_sim_s + 2.0, 60,
                 "2 s of sim time with the new GCS")
        stderr = interrupt(launcher)
    finally:
        stop(replacement)
        kill_if_running(launcher)
    # in sim time (a loaded machine's real-time clock slips: in wall time the hold came 3.84 s after, once),
    # + one heartbeat period and slack; tlog stamps: see the physics test
    assert timeout_sim_s - STAMP_LAG_S < held_sim_s - gcs_last_sim_s < timeout_sim_s + 1.5, stderr
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    outages = metrics["process_outages"]
    assert [(o["process"], o["ended_by"]) for o in outages] == [("gcs", "was killed by SIGKILL")]
    gcs = outages[0]
    assert 0 < gcs["last_heard_sim_s"] < gcs["rejoined_sim_s"] < metrics["sim_time_s"]
    assert gcs["outage_sim_s"] == pytest.approx(gcs["rejoined_sim_s"] - gcs["last_heard_sim_s"])
    assert gcs["outage_sim_s"] > scenario.failsafe.leader_timeout_s  # the new GCS started after the UAV held
    assert metrics["status"]["interrupted"] and "gcs was killed by SIGKILL" in " ".join(metrics["status"]["notes"])


LONG_RUN_S = 600.0  # longer than any test waits: each ends its run with Ctrl-C once it has seen what it asks
OUTAGE_SIM_S = 20.0  # how long usv2's controller stays dead, in sim time
SETTLED_SIM_S = 38.0  # after the new usv2's first frame, when the fleet is compared with the undisturbed run
MEASURED_OUTAGE_SIM_S = 25.0  # the outage SETTLED_SIM_S was measured after (OUTAGE_SIM_S and a quick start-up)
# a replacement slow to start (a loaded machine) makes the outage longer in sim time: usv2 falls about
# 1.3 m further behind each second and closes its gap at about 1.2 m/s (seen: 30.4 s out, 41 m behind at the
# rejoin, within 1 m of the undisturbed run 33 s later); so this much more settling per second beyond 25 s
SETTLING_PER_OUTAGE_S = 1.5
UNAFFECTED = ("uav", "usv1", "usv3")  # neither usv2 nor usv4, whose only neighbour it is


def test_a_usv_killed_for_20_s_and_restarted_rejoins_without_dragging_the_fleet(tmp_path):
    """SIGKILL to usv2's controller early in a real-time run (speed 1); OUTAGE_SIM_S of sim time later, the
    same command again. Meanwhile its actuators go idle (actuator_timeout_s) and its hull drifts off its slot,
    and usv4, whose only neighbour it is, holds. The new process starts from its first state with fresh
    controller state; the others keep it out of their consensus until it is near its slot
    (rejoin_error_max_m), so the fleet is not dragged to it (without that policy, and with the hull driving on
    at its last command, a 28 s outage once pulled the whole formation, the UAV too, to 120 m of error). The
    run folder has the outage, from last heard to heard again, in metrics.json.

    Every wait is on sim time read from the tlog, and the run is ended by Ctrl-C once SETTLED_SIM_S have
    passed after the rejoin (more after a longer outage: SETTLING_PER_OUTAGE_S), so a loaded machine (a
    slipping real-time clock, a slow replacement start-up) only takes longer. Bounds against the undisturbed
    in-memory run (measured with a 25 s outage: usv2 33 m off before the rejoin; uav/usv1/usv3 within 1.9 m
    of undisturbed over 0-40 s; all within 0.46 m over the last 10 s; closest USVs 6.0 m; closest to a buoy
    3.78 m)."""
    scenario = load_scenario(ROOT / CASE1)
    usv2 = scenario.vehicle("usv2").sysid
    launcher = launch(tmp_path, "--duration", repr(LONG_RUN_S), "--realtime", "--speed", "1")
    follow = TlogFollower(tmp_path / "fleet.tlog")
    replacement = None
    try:
        wait_for(lambda: launcher.poll() is None and follow.poll() > 1_000_000, START_UP_S, "the fleet to run for a while")
        argv = kill_child(launcher, "usv2")
        follow.poll()
        gone_s, killed_sim_s = follow.last_frame_s[usv2], follow.physics_sim_s
        wait_for(lambda: running(launcher) and follow.poll() and follow.physics_sim_s > killed_sim_s + OUTAGE_SIM_S,
                 3 * OUTAGE_SIM_S + 30, "the outage to last its length")
        replacement = start_replacement(argv, tmp_path)
        wait_for(lambda: running(launcher) and follow.poll() and follow.last_frame_s[usv2] > gone_s + 1.0, START_UP_S,
                 "the new usv2's first frame")
        back_s, back_sim_s = follow.last_frame_s[usv2], follow.physics_sim_s
        outage_sim_s = back_sim_s - killed_sim_s
        settle_sim_s = SETTLED_SIM_S + SETTLING_PER_OUTAGE_S * max(0.0, outage_sim_s - MEASURED_OUTAGE_SIM_S)
        wait_for(lambda: all(follow.first_heartbeat(v.sysid, back_s, Mode.FORMATION, ACTIVE)
                             for v in scenario.vehicles), 30, "every vehicle back in formation")
        wait_for(lambda: running(launcher) and follow.poll() and follow.physics_sim_s > back_sim_s + settle_sim_s,
                 3 * settle_sim_s + 30, f"{settle_sim_s:.1f} s of sim time after the rejoin")
        interrupt(launcher)
    finally:
        report = stop(replacement)
        kill_if_running(launcher)
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    outages = metrics["process_outages"]
    assert [(o["process"], o["ended_by"]) for o in outages] == [("usv2", "was killed by SIGKILL")]
    assert outages[0]["outage_sim_s"] > OUTAGE_SIM_S
    assert metrics["actuator_timeouts"][str(usv2)] == 1
    assert metrics["verdict_reasons"] == ["interrupted (Ctrl-C or SIGTERM)"]  # neither unsafe nor diverged
    closing = json.loads(report.strip().splitlines()[-1])
    assert closing["vehicle"] == "usv2" and closing["control_steps"] > 0
    assert metrics["min_separation_m"] > scenario.avoidance.collision_radius_lower_m
    # the new process starts with its stored fence (it catches up past buoy 2 at about 2.3 times the cruise
    # speed; before it had the fence, it passed 2.88 m and 2.67 m from the buoy)
    assert metrics["min_obstacle_clearance_m"] > scenario.avoidance.obstacle_radius_lower_m

    trajectory = np.load(tmp_path / "trajectory.npz")
    recorded = trajectory["formation_error_m"]
    names = list(trajectory["vehicle_ids"])
    undisturbed = run_in_memory(scenario, RunOptions(), metrics["sim_time_s"]).trajectory["formation_error_m"]
    ticks_per_s = round(1.0 / scenario.time.control_period_s)
    rejoin_tick = int(outages[0]["rejoined_sim_s"] * ticks_per_s)
    assert recorded[:rejoin_tick, names.index("usv2")].max() > 15.0  # it really was far off
    assert (trajectory["mode"][rejoin_tick - 2 * ticks_per_s:rejoin_tick - ticks_per_s, names.index("usv2")]
            == -1).all()  # recorded as sending nothing while dead
    unaffected = [names.index(n) for n in UNAFFECTED]
    early = slice(0, 40 * ticks_per_s)  # from ~41 s Case 1's buoys part real-time runs from in-memory ones
    assert np.abs(recorded[early][:, unaffected] - undisturbed[early][:, unaffected]).max() <= 3.0
    n = min(len(recorded), len(undisturbed))
    last = slice(n - 10 * ticks_per_s, n)
    assert np.abs(recorded[last] - undisturbed[last]).max() <= 1.0


LOCKSTEP_OUTAGE_SIM_S = 5.0  # 500 ticks: at one physics deadline (1 s) a tick that alone would take 500 s
# After the rejoin: usv2 closing its gap, then the fleet settling. In open water (measured: usv2 back 10.2 m
# off after a 5.7 s outage) the whole fleet was within 1 m 12 s after the rejoin; Case 1's buoys, which this
# test ran past before, kept it 2-3.7 m off for a minute.
LOCKSTEP_RECOVERY_SIM_S = 35.0
CLOSING_M_S = 1.0  # how fast usv2 must at least close its gap (its thrust allows 1.5 m/s above the fleet's speed)


def test_a_lockstep_run_goes_on_without_a_killed_usv_at_full_rate_and_takes_it_back(tmp_path):
    """Lockstep (the default clock), Case 1 in open water, SIGKILL to usv2: the physics and every vehicle give
    up waiting for it after one deadline (comms.presence) instead of paying the deadline at every tick, so the
    fleet runs LOCKSTEP_OUTAGE_SIM_S on without it within a minute; the same command started again is waited
    for again from its first command. The run folder has the outage and one absence of usv2 in the counters.
    usv2 comes back as far off its slot as the fleet ran on meanwhile; usv1 and usv3, which hear it, take it
    back into their consensus once it is within [failsafe] rejoin_error_max_m (5 m) of its slot, and then feel
    its remaining error and its approach (measured: the whole fleet 1.2-3.8 m off 5 s after the rejoin):
    LOCKSTEP_RECOVERY_SIM_S after the rejoin the whole fleet is back within 1 m, or, if usv2 came back too far
    to close in that time at CLOSING_M_S, within what is left of that gap, and no vehicle's formation error
    was called divergence."""
    scenario = load_scenario(OPEN_WATER)
    usv2 = scenario.vehicle("usv2").sysid
    launcher = launch(tmp_path, "--duration", repr(LONG_RUN_S), scenario=OPEN_WATER)
    follow = TlogFollower(tmp_path / "fleet.tlog")
    replacement = None
    try:
        wait_for(lambda: launcher.poll() is None and follow.poll() > 1_000_000, START_UP_S, "the fleet to run for a while")
        argv = kill_child(launcher, "usv2")
        follow.poll()
        gone_s, killed_sim_s = follow.last_frame_s[usv2], follow.physics_sim_s
        wait_for(lambda: running(launcher) and follow.poll() and follow.physics_sim_s > killed_sim_s
                 + LOCKSTEP_OUTAGE_SIM_S, 60, f"the fleet to run {LOCKSTEP_OUTAGE_SIM_S} s of sim time without usv2")
        replacement = start_replacement(argv, tmp_path)
        wait_for(lambda: running(launcher) and follow.poll() and follow.last_frame_s[usv2] > gone_s + 1.0, START_UP_S,
                 "the new usv2's first frame")
        back_sim_s = follow.physics_sim_s
        wait_for(lambda: running(launcher) and follow.poll() and follow.physics_sim_s > back_sim_s
                 + LOCKSTEP_RECOVERY_SIM_S, 240, f"{LOCKSTEP_RECOVERY_SIM_S} s of sim time after the rejoin")
        interrupt(launcher)
    finally:
        stop(replacement)
        kill_if_running(launcher)
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    outage = metrics["process_outages"][0]
    assert (outage["process"], outage["ended_by"]) == ("usv2", "was killed by SIGKILL")
    assert outage["outage_sim_s"] > LOCKSTEP_OUTAGE_SIM_S
    assert 1 <= metrics["lockstep_absences"][str(usv2)] <= 3  # 1 for the kill; a slow first tick of the new one
    assert all(1 <= r["lockstep_absences"][str(usv2)] <= 3 for n, r in metrics["vehicles"].items() if n != "usv2")
    assert metrics["actuator_timeouts"][str(usv2)] == 1
    assert metrics["verdict_reasons"] == ["interrupted (Ctrl-C or SIGTERM)"], metrics["verdict_reasons"]
    error = {name: e["final"] for name, e in metrics["formation_error_m"].items()}
    trajectory = np.load(tmp_path / "trajectory.npz")
    names = list(trajectory["vehicle_ids"])
    rejoin_tick = int(outage["rejoined_sim_s"] / scenario.time.control_period_s)
    gap_at_rejoin_m = trajectory["formation_error_m"][rejoin_tick, names.index("usv2")]
    allowed_m = max(1.0, gap_at_rejoin_m - CLOSING_M_S * LOCKSTEP_RECOVERY_SIM_S)
    assert all(e < allowed_m for e in error.values()), (gap_at_rejoin_m, error)


def test_fleet_up_restarts_a_killed_usv_once_with_restart_killed_1_and_not_twice(tmp_path):
    """`fleet up --restart-killed 1` (lockstep): SIGKILL to usv2, the launcher starts it again 1 s later and it
    rejoins; SIGKILL to the replacement, and with its one restart used up it stays down. The run
    folder has both outages (the first ended by the rejoin, the second not) and one restart, and its verdict
    says usv2 is lost for good."""
    scenario = load_scenario(ROOT / CASE1)
    usv2 = scenario.vehicle("usv2").sysid
    launcher = launch(tmp_path, "--duration", repr(LONG_RUN_S), "--restart-killed", "1")
    follow = TlogFollower(tmp_path / "fleet.tlog")
    try:
        wait_for(lambda: launcher.poll() is None and follow.poll() > 1_000_000, START_UP_S, "the fleet to run for a while")
        first = children_of(launcher.pid)["usv2"]
        os.kill(first, signal.SIGKILL)
        wait_for(lambda: running(launcher) and children_of(launcher.pid).get("usv2", first) != first, 30,
                 "the launcher to start usv2 again")
        second = children_of(launcher.pid)["usv2"]
        follow.poll()
        # no older than any state the killed one saw or telemetry it sent: the launcher's floor
        restarted_sim_s = max(follow.physics_sim_s, follow.telemetry_sim_s.get(usv2, 0.0))
        # the launcher ends the outage at the replacement's first telemetry stamped later (a HEARTBEAT is not enough)
        wait_for(lambda: running(launcher) and follow.poll() and follow.telemetry_sim_s[usv2] > restarted_sim_s, 60,
                 "the restarted usv2's first telemetry")
        os.kill(second, signal.SIGKILL)
        wait_for(lambda: not Path(f"/proc/{second}").exists(), 30, "the launcher to reap the second usv2")
        follow.poll()
        killed_sim_s = follow.physics_sim_s
        wait_for(lambda: running(launcher) and follow.poll() and follow.physics_sim_s > killed_sim_s + 3.0, 60,
                 "3 s of sim time after the second kill")
        stderr = interrupt(launcher)
    finally:
        kill_if_running(launcher)
    assert "usv2 was killed by SIGKILL" in stderr and "was not heard again" in stderr  # lost for good: incomplete
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    outages = metrics["process_outages"]
    assert [(o["process"], o["pid"]) for o in outages] == [("usv2", first), ("usv2", second)]
    # the replacement may be killed right after its first telemetry: then it was last heard when it rejoined
    assert outages[0]["rejoined_sim_s"] is not None and outages[0]["rejoined_sim_s"] <= outages[1]["last_heard_sim_s"]
    assert outages[1]["rejoined_sim_s"] is None
    assert metrics["process_restarts"] == {"usv2": 1}


# A sitecustomize for the fleet's processes: in the physics only, closing its bus first sleeps HANG_S.
HANGING_CLOSE = '''
import sys
import time

if sys.orig_argv[1:3] == ["-m", "sim"]:  # the physics (site runs before sys.argv names the module)
    import comms.runtime

    _close = comms.runtime.ProcessBus.close

    def close(self):
        time.sleep({hang_s})
        _close(self)

    comms.runtime.ProcessBus.close = close
'''


def test_a_physics_whose_close_hangs_still_delivers_its_counters(tmp_path, monkeypatch):
    """Every process prints its closing report before its bus and Zenoh session close
    (comms.runtime.print_closing_report): a physics whose close hangs for 60 s (a sitecustomize on
    PYTHONPATH, in the physics only) still has its counters in metrics.json, the launcher stops it instead
    of waiting out the hang, and the run is whole. (Printed after the close, as
    before, the report never came within the launcher's 10 s: the counters were missing, as a CI run under
    load once lost them with a close that hung.)"""
    hook = tmp_path / "hook"
    hook.mkdir()
    (hook / "sitecustomize.py").write_text(HANGING_CLOSE.format(hang_s=60))
    monkeypatch.setenv("PYTHONPATH", str(hook))
    out = tmp_path / "run"
    launcher = launch(out, "--duration", "1")
    try:
        _, stderr = launcher.communicate(timeout=START_UP_S)
    finally:
        kill_if_running(launcher)
    assert launcher.returncode == 0, stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"]["processes"]["physics"].startswith("reported"), metrics["status"]
    assert metrics["verdict"] == "ok" and metrics["status"]["complete"]
    assert metrics["actuator_timeouts"] == {str(v.sysid): 0 for v in load_scenario(ROOT / CASE1).vehicles}
    assert metrics["lockstep_deadline_misses"] is not None and metrics["physics_transport"] is not None
