"""The `gcs` command line against a running `fleet up` (processes over Zenoh on loopback)."""

from __future__ import annotations

import os
import signal

import pytest
from helpers import gcs, run_key_file, start_fleet

from comms.signing_key import SigningKey, write_key_file
from fleet.up import free_port

pytestmark = pytest.mark.slow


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
    rows = {line.split()[0]: line.split() for line in done.stdout.strip().splitlines()[-5:]}
    assert set(rows) == {"uav", "usv1", "usv2", "usv3", "usv4"}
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
    rows = {line.split()[0]: line.split() for line in status.stdout.strip().splitlines()[-5:]}
    assert rows["usv1"][3] == "hold" and rows["usv2"][3] == "formation"
    resume = gcs("resume", "--vehicle", "usv1", endpoint=endpoint, fleet_id=fleet_id, key_file=key)
    assert resume.returncode == 0 and "usv1: resume accepted" in resume.stdout


def test_unknown_vehicle_and_unreachable_fleet_give_clear_errors(fleet):
    """An unknown vehicle is refused with exit 2 naming the fleet's vehicles; a fleet id nobody uses gives exit 3."""
    endpoint, fleet_id, key = fleet
    bad = gcs("hold", "--vehicle", "usv9", endpoint=endpoint, fleet_id=fleet_id, key_file=key)
    assert bad.returncode == 2 and "unknown vehicle usv9" in bad.stderr and "Traceback" not in bad.stderr
    gone = gcs("arm", "--timeout", "0.3", "--retries", "1", endpoint=endpoint, fleet_id="nobody-here", key_file=key)
    assert gone.returncode == 3 and "answered" in gone.stderr



def test_status_shows_signing_on_with_no_frame_refused(fleet):
    """The line above the table names the fleet's key and counts refusals per reason; every row refused 0."""
    endpoint, fleet_id, key = fleet
    done = gcs("status", "--once", "--seconds", "1.5", endpoint=endpoint, fleet_id=fleet_id, key_file=key)
    lines = done.stdout.strip().splitlines()
    assert lines[-7] == (f"signing: on, key {SigningKey.from_file(key, 'test').key_id}; frames refused: "
                         "unsigned 0, bad_signature 0, replay 0, stale 0")
    assert all(line.split()[10] == "0" for line in lines[-5:])  # the refused column


def test_a_tool_without_the_key_is_told_and_one_with_another_key_is_not_obeyed(fleet, tmp_path):
    """No key: exit 2 naming where a key comes from. Another key: the vehicle refuses the HOLD, so nobody
    answers (exit 3) and usv1 stays in formation."""
    endpoint, fleet_id, key = fleet
    keyless = gcs("hold", "--vehicle", "usv1", endpoint=endpoint, fleet_id=fleet_id)
    assert keyless.returncode == 2 and "FLEET_SIGNING_KEY_FILE" in keyless.stderr
    wrong = tmp_path / "wrong.key"
    write_key_file(wrong, SigningKey.generate())
    forged = gcs("hold", "--vehicle", "usv1", "--timeout", "0.5", "--retries", "2", endpoint=endpoint,
                 fleet_id=fleet_id, key_file=wrong)
    assert forged.returncode == 3 and "usv1: hold no answer" in forged.stdout, forged.stdout + forged.stderr
    status = gcs("status", "--once", "--seconds", "1.5", endpoint=endpoint, fleet_id=fleet_id, key_file=key)
    rows = {line.split()[0]: line.split() for line in status.stdout.strip().splitlines()[-5:]}
    assert rows["usv1"][3] == "formation"
