"""The `gcs` command line against a running `fleet up` (processes over Zenoh on loopback)."""

from __future__ import annotations

import argparse
import os
import signal
import threading

import pytest
from helpers import gcs, run_key_file, start_fleet
from pymavlink.dialects.v20 import common as mavlink2

from comms import keys
from comms.network import open_session, zenoh_config
from comms.signing_key import SigningKey, write_key_file
from comms.ports import free_port

pytestmark = pytest.mark.slow

VEHICLES = ("uav", "usv1", "usv2", "usv3", "usv4")  # sysids 1..5 in scenarios/case1.toml
TABLE_COLUMNS = 13


def table_rows(stdout: str) -> dict[str, list[str]]:
    """The rows of `gcs status`'s table, by vehicle name."""
    rows = {}
    for line in stdout.splitlines():
        fields = line.split()
        if len(fields) == TABLE_COLUMNS and fields[0] in VEHICLES:
            rows[fields[0]] = fields
    return rows


@pytest.fixture(scope="module")
def fleet(tmp_path_factory):
    fleet_id = f"gcs{os.getpid()}"
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    out = tmp_path_factory.mktemp("gcs")
    launcher = start_fleet(out, fleet_id, endpoint, "--duration", "200", "--realtime", "--speed", "1",
                           "--loss", "0.1", "--link-streams", "neighbour")
    yield endpoint, fleet_id, run_key_file(out)
    launcher.send_signal(signal.SIGINT)
    launcher.communicate(timeout=30)


def test_status_lists_every_vehicle_with_its_type_and_mode(fleet):
    """`gcs status --once` prints one row per vehicle, each heard, a quadrotor and four boats in formation,
    each reporting (RADIO_STATUS) frames lost on its inbound links: the fleet runs with 10 % loss on the
    neighbour broadcasts, 400 frames/s into each vehicle, for seconds before this."""
    endpoint, fleet_id, key = fleet
    done = gcs("status", "--once", "--seconds", "2.5", endpoint=endpoint, fleet_id=fleet_id, key_file=key)
    assert done.returncode == 0, done.stderr
    rows = table_rows(done.stdout)
    assert set(rows) == set(VEHICLES)
    assert rows["uav"][2] == "quadrotor" and all(rows[f"usv{i}"][2] == "boat" for i in range(1, 5))
    assert all(r[3] == "formation" and r[4] == "active" for r in rows.values())
    assert all(int(r[11]) > 0 and r[12] == "0%" for r in rows.values())  # rx lost, queue fill (no cap)
    # the wire loses nothing on loopback (the model drops inside the receivers): sequence-number loss ~0,
    # counted over every stream a vehicle sends (its frames share one sequence counter)
    assert all(float(r[9].rstrip("%")) < 1.0 for r in rows.values()), done.stdout


def test_hold_and_resume_are_acknowledged_and_show_in_status(fleet):
    """`gcs hold --vehicle usv1` is accepted and the heartbeat reports hold; `gcs resume` brings it back."""
    endpoint, fleet_id, key = fleet
    hold = gcs("hold", "--vehicle", "usv1", endpoint=endpoint, fleet_id=fleet_id, key_file=key)
    assert hold.returncode == 0, hold.stdout + hold.stderr
    assert "usv1: hold accepted" in hold.stdout
    status = gcs("status", "--once", "--seconds", "2.5", endpoint=endpoint, fleet_id=fleet_id, key_file=key)
    rows = table_rows(status.stdout)
    assert rows["usv1"][3] == "hold" and rows["usv2"][3] == "formation"
    resume = gcs("resume", "--vehicle", "usv1", endpoint=endpoint, fleet_id=fleet_id, key_file=key)
    assert resume.returncode == 0 and "usv1: resume accepted" in resume.stdout


def test_unknown_vehicle_and_unreachable_fleet_give_clear_errors(fleet):
    """An unknown vehicle is refused with exit 2 naming the fleet's vehicles; a fleet id nobody uses gives
    exit 3 and the hint that nothing at all was heard, and `gcs status` prints no table for it; a router
    nobody listens on is exit 3 too (`--help`: 3 unreachable)."""
    endpoint, fleet_id, key = fleet
    bad = gcs("hold", "--vehicle", "usv9", endpoint=endpoint, fleet_id=fleet_id, key_file=key)
    assert bad.returncode == 2 and "unknown vehicle usv9" in bad.stderr and "Traceback" not in bad.stderr
    gone = gcs("arm", "--timeout", "0.3", "--retries", "1", endpoint=endpoint, fleet_id="nobody-here", key_file=key)
    assert gone.returncode == 3 and "answered" in gone.stderr and "nothing at all was heard" in gone.stderr
    silent = gcs("status", "--once", "--seconds", "1", endpoint=endpoint, fleet_id="nobody-here", key_file=key)
    assert silent.returncode == 3 and silent.stdout == "", silent.stdout
    assert silent.stderr.splitlines() == ["gcs: error: nothing heard from fleet 'nobody-here'; nothing at all "
                                          "was heard from fleet 'nobody-here': check --fleet-id and --connect"]
    nobody = gcs("status", "--once", "--seconds", "1", endpoint=f"tcp/127.0.0.1:{free_port()}", fleet_id=fleet_id,
                 key_file=key)
    assert nobody.returncode == 3 and "cannot open the Zenoh session" in nobody.stderr, nobody.stderr
    assert len(nobody.stderr.splitlines()) == 1 and nobody.stdout == ""



def test_status_shows_signing_on_with_no_frame_refused(fleet):
    """The line above the table names the fleet's key and counts refusals per reason; every row refused 0."""
    endpoint, fleet_id, key = fleet
    done = gcs("status", "--once", "--seconds", "1.5", endpoint=endpoint, fleet_id=fleet_id, key_file=key)
    assert done.stdout.splitlines()[0] == (f"signing: on, key {SigningKey.from_file(key, 'test').key_id}; "
                                           "frames refused: unsigned 0, bad_signature 0, replay 0, stale 0")
    rows = table_rows(done.stdout)
    assert set(rows) == set(VEHICLES) and all(r[10] == "0" for r in rows.values())  # the refused column


def test_a_tool_without_the_key_is_told_and_one_with_another_key_is_not_obeyed(fleet, tmp_path):
    """No key: exit 2 naming where a key comes from. Another key: the vehicle refuses the HOLD, so nobody
    answers (exit 3), the tool says the heartbeats it heard were signed with another key, and usv1 stays in
    formation; `gcs status` with that key shows no table and says the same. Each listens at least 2 s: two
    heartbeat periods, or one and the second the status tests give a new subscription to reach the senders."""
    endpoint, fleet_id, key = fleet
    keyless = gcs("hold", "--vehicle", "usv1", endpoint=endpoint, fleet_id=fleet_id)
    assert keyless.returncode == 2 and "FLEET_SIGNING_KEY_FILE" in keyless.stderr
    wrong = tmp_path / "wrong.key"
    write_key_file(wrong, SigningKey.generate())
    forged = gcs("hold", "--vehicle", "usv1", "--timeout", "1", "--retries", "2", endpoint=endpoint,
                 fleet_id=fleet_id, key_file=wrong)
    assert forged.returncode == 3 and "usv1: hold no answer" in forged.stdout, forged.stdout + forged.stderr
    assert "signed with another key" in forged.stderr, forged.stderr  # the vehicles' heartbeats, refused
    blind = gcs("status", "--once", "--seconds", "2.5", endpoint=endpoint, fleet_id=fleet_id, key_file=wrong)
    assert blind.returncode == 3 and blind.stdout == "" and "signed with another key" in blind.stderr
    status = gcs("status", "--once", "--seconds", "1.5", endpoint=endpoint, fleet_id=fleet_id, key_file=key)
    assert table_rows(status.stdout)["usv1"][3] == "formation"


class RadioForger(threading.Thread):
    """A client of the fleet's router, without the key, putting unsigned RADIO_STATUS every 20 ms: as usv1's
    autopilot (65,000 frames lost, queue full) on usv1's radio key, and as usv2's radio component on usv2's."""

    PERIOD_S, MAX_ROUNDS = 0.02, 1000

    def __init__(self, endpoint: str, fleet_id: str) -> None:
        super().__init__(daemon=True)
        self.session = open_session(zenoh_config(argparse.Namespace(mode="client", connect=[endpoint])))
        self.fleet_id = fleet_id
        self.stop = threading.Event()
        self.sent = 0

    @staticmethod
    def frame(sysid: int, component: int, rx_errors: int, free_pct: int) -> bytes:
        mav = mavlink2.MAVLink(None, srcSystem=sysid, srcComponent=component)
        return mav.radio_status_encode(255, 255, free_pct, 255, 255, rx_errors, 0).pack(mav)

    def run(self) -> None:
        as_usv1 = self.frame(2, 1, 65000, 0)
        as_radio = self.frame(3, mavlink2.MAV_COMP_ID_TELEMETRY_RADIO, 12345, 50)
        for _ in range(self.MAX_ROUNDS):
            if self.stop.wait(self.PERIOD_S):
                break
            self.session.put(keys.vehicle_key(self.fleet_id, 2, keys.RADIO), as_usv1)
            self.session.put(keys.vehicle_key(self.fleet_id, 3, keys.RADIO), as_radio)
            self.sent += 1


def test_a_forged_radio_status_is_never_shown_as_the_vehicles_own_and_a_radios_is_shown_apart(fleet):
    """Unsigned RADIO_STATUS put on a running fleet's radio keys, 50 per second through the whole `gcs status`:
    as usv1 itself it is refused (usv1's row keeps its own signed report, its refused column counts them);
    as usv2's radio component it is shown on a line of its own, never in usv2's row."""
    endpoint, fleet_id, key = fleet
    forger = RadioForger(endpoint, fleet_id)
    forger.start()
    try:
        done = gcs("status", "--once", "--seconds", "2.5", endpoint=endpoint, fleet_id=fleet_id, key_file=key)
    finally:
        forger.stop.set()
        forger.join(timeout=10)
        forger.session.close()
    assert done.returncode == 0 and forger.sent > 0, done.stderr
    rows = table_rows(done.stdout)
    assert rows["usv1"][11] != "65000" and rows["usv1"][12] == "0%", rows["usv1"]  # its own: no cap, no full queue
    assert int(rows["usv1"][10]) > 0  # the forgeries, refused as unsigned
    assert rows["usv2"][11] != "12345" and rows["usv2"][12] == "0%", rows["usv2"]
    apart = [line for line in done.stdout.splitlines() if "radio component" in line]
    assert len(apart) == 1 and apart[0].split(":")[0].strip() == "usv2", done.stdout
    assert "rx lost 12345, queue 50%" in apart[0]
    assert "unsigned 0," not in done.stdout.splitlines()[0]  # the signing line counts the refusals
