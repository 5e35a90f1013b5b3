"""MAVProxy, as a user drives it, on a fleet behind the bridge: `fleet up --realtime --access-control
--bridge`, `mavproxy.py --master tcp:...` fed its commands on stdin (`fence list`, `mode`, `disarm`,
`arm`, `param set`), each sent once MAVProxy has printed what the one before it should make it print;
then the fleet is stopped (Ctrl-C) and its tlog, written as it runs, is read back. Skips only when
MAVProxy is not installed (the test extra installs it)."""

from __future__ import annotations

import math
import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from helpers import CASE1, ROOT
from pymavlink import mavutil

from comms.ports import free_port
from gcs.geodetic import GeodeticFrame
from scenario.schema import load_scenario

pytest.importorskip("MAVProxy", reason="MAVProxy is not installed (pip install -e '.[test]' installs it)")
MAVPROXY = Path(sys.executable).with_name("mavproxy.py")

SCENARIO = load_scenario(ROOT / CASE1)
GEO = GeodeticFrame(SCENARIO.geodetic.origin_lat_deg, SCENARIO.geodetic.origin_lon_deg, SCENARIO.geodetic.origin_alt_m)
TARGET = 5  # usv4
STARTUP_S = 180.0  # wall time for a loaded machine to start the fleet and MAVProxy (its many modules)
REPLY_S = 60.0  # wall time for one command's answer to be printed
DURATION_S = 3600.0  # sim time: the test stops the fleet once MAVProxy is done


def both(first: str, second: str) -> str:
    """A pattern that matches when both are printed, in either order: MAVProxy shows a mode or an arming from
    the vehicle's HEARTBEAT, which may come before or after the COMMAND_ACK."""
    return rf"^(?=[\s\S]*{first})(?=[\s\S]*{second})"


class MavProxy:
    """A mavproxy.py process whose output is collected line by line."""

    def __init__(self, tcp_port: int, cwd: Path) -> None:
        self.process = subprocess.Popen(
            [sys.executable, str(MAVPROXY), "--master", f"tcp:127.0.0.1:{tcp_port}", "--target-system", str(TARGET),
             "--no-state"], cwd=cwd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
            text=True, env={**os.environ, "PYTHONUNBUFFERED": "1"})
        self.lines: list[str] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        for line in self.process.stdout:
            self.lines.append(line)

    def wait_for(self, pattern: str, start: int, timeout_s: float) -> re.Match:
        deadline = time.monotonic() + timeout_s
        while True:
            match = re.search(pattern, "".join(self.lines[start:]))
            if match:
                return match
            assert self.process.poll() is None, "".join(self.lines[-40:])
            assert time.monotonic() < deadline, f"MAVProxy printed no {pattern!r} in {timeout_s} s:\n" + "".join(
                self.lines[start:][-40:])
            time.sleep(0.1)  # polling another process's output, bounded by the deadline

    def command(self, text: str, expect: str | None, timeout_s: float = REPLY_S) -> re.Match | None:
        """Send one command; wait for ``expect`` in what MAVProxy prints after it (None: do not wait)."""
        start = len(self.lines)
        self.process.stdin.write(text + "\n")
        self.process.stdin.flush()
        return None if expect is None else self.wait_for(expect, start, timeout_s)

    def stop(self) -> None:
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=30)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()


def _wait_listening(port: int, launcher: subprocess.Popen, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while True:
        assert launcher.poll() is None, launcher.stderr.read()
        try:
            socket.create_connection(("127.0.0.1", port), timeout=1.0).close()
            return
        except OSError:
            assert time.monotonic() < deadline, f"the bridge did not listen on {port} within {timeout_s} s"
            time.sleep(0.2)  # polling a port another process opens, bounded by the deadline


def test_mavproxy_lists_the_fence_changes_modes_arms_and_sets_parameters(tmp_path: Path):
    """Under access control (the bridge on its own role's keys), unsigned MAVProxy with the bridge signing for
    it (--bridge-sign-for-gcs): `fence list` prints the scenario's two buoys on the map (within 1.2 cm);
    `mode LOITER` and `mode GUIDED` are acknowledged and shown; `disarm` and `arm throttle` too; `param set`
    of a gain is taken and of a failsafe timeout refused with ArduPilot's warning. The tlog has each."""
    tcp_port, out = free_port(), tmp_path / "run"
    launcher = subprocess.Popen(
        [sys.executable, "-m", "fleet.cli", "up", CASE1, "--out", str(out), "--fleet-id", f"mp{os.getpid()}",
         "--listen", f"tcp/127.0.0.1:{free_port()}", "--no-figures", "--realtime", "--duration", repr(DURATION_S),
         "--access-control", "--bridge-out", f"udp:127.0.0.1:{free_port()}", "--bridge-tcp-listen", str(tcp_port),
         "--bridge-sign-for-gcs"], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    mavproxy = None
    try:
        _wait_listening(tcp_port, launcher, STARTUP_S)
        mavproxy = MavProxy(tcp_port, tmp_path)
        mavproxy.wait_for(rf"Detected vehicle {TARGET}:1", 0, STARTUP_S)
        mavproxy.wait_for(r"Received \d+ parameters", 0, STARTUP_S)

        listed = mavproxy.command("fence list", r"(5004 0 \S+ \S+ .*\n){2}")
        buoys = [tuple(map(float, line.split()[2:4])) for line in listed.group(0).splitlines()]
        for (lat, lon), obstacle in zip(buoys, SCENARIO.obstacles):
            east, north, _ = GEO.to_local(lat, lon)
            assert math.dist((east, north), obstacle.position_m) < 0.012

        mavproxy.command("mode LOITER", both(r"DO_SET_MODE: ACCEPTED", r"Mode LOITER"))
        mavproxy.command("disarm", both(r"COMPONENT_ARM_DISARM: ACCEPTED", r"DISARMED"))
        mavproxy.command("arm throttle", both(r"COMPONENT_ARM_DISARM: ACCEPTED", r"\bARMED"))
        mavproxy.command("param set HOLD_GAIN 0.3", None)  # prints nothing when the vehicle takes it
        deadline = time.monotonic() + REPLY_S
        while float(mavproxy.command("param show HOLD_GAIN", r"HOLD_GAIN\s+(\S+)").group(1)) != pytest.approx(0.3):
            assert time.monotonic() < deadline, "MAVProxy never showed HOLD_GAIN 0.3"
            time.sleep(0.5)  # MAVProxy's cache takes the vehicle's PARAM_VALUE when it arrives
        mavproxy.command("param set FS_LDR_TOUT 9", r"Param write denied \(FS_LDR_TOUT\): read-only")
        mavproxy.command("mode GUIDED", both(r"DO_SET_MODE: ACCEPTED", r"Mode GUIDED"))
    finally:
        if mavproxy is not None:
            mavproxy.stop()
        if launcher.poll() is None:
            launcher.send_signal(signal.SIGINT)  # as Ctrl-C: the launcher stops every child
            try:
                launcher.communicate(timeout=120)
            except subprocess.TimeoutExpired:
                launcher.kill()
                launcher.wait()
    acks, values, texts, modes = [], [], [], []
    log = mavutil.mavlink_connection(str(out / "fleet.tlog"))
    while (msg := log.recv_match()) is not None:
        if msg.get_srcSystem() != TARGET:
            continue
        kind = msg.get_type()
        if kind == "COMMAND_ACK" and (msg.target_system, msg.target_component) == (255, 230) and msg.command in (
                mavutil.mavlink.MAV_CMD_DO_SET_MODE, mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM):
            acks.append((msg.command, msg.result))
        elif kind == "PARAM_VALUE" and msg.param_id in ("HOLD_GAIN", "FS_LDR_TOUT"):
            values.append((msg.param_id, round(msg.param_value, 6)))
        elif kind == "STATUSTEXT":
            texts.append(msg.text)
        elif kind == "HEARTBEAT" and (not modes or modes[-1] != mavutil.mode_string_v10(msg)):
            modes.append(mavutil.mode_string_v10(msg))
    accepted = mavutil.mavlink.MAV_RESULT_ACCEPTED
    assert acks == [(176, accepted), (400, accepted), (400, accepted), (176, accepted)]
    assert ("HOLD_GAIN", 0.3) in values and ("FS_LDR_TOUT", SCENARIO.failsafe.leader_timeout_s) in values
    assert "Param write denied (FS_LDR_TOUT): read-only" in texts
    assert modes[:3] == ["GUIDED", "LOITER", "GUIDED"]
