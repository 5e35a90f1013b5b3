"""The launcher's FrameLog: what a receiver accepts goes into the tlog, what it refuses is counted and kept apart."""

from __future__ import annotations

import json

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink2

from comms import keys
from comms.messages import ActuatorCommand, PositionBroadcast
from comms.signing_key import SigningKey
from comms.wire import RECORDER_SYSID, FleetWire
from fleet import frame_log
from fleet.frame_log import REFUSED_FILE_NAME, FrameLog
from gcs.tlog import TlogWriter
from gcs.tlog import records as tlog_records

KINDS = {1: "uav", 2: "usv"}
FLEET = "log"
KEY = SigningKey.from_passphrase("frame log tests")


def actuator_key(chunk: str = "2") -> str:
    return f"fleet/{FLEET}/{chunk}/{keys.ACTUATOR}"


def screen(log: FrameLog, payload: bytes, key: str):
    """What the launcher does with one payload: its Zenoh callback verifies it (a refusal raises, for the bus
    to count), its loop takes it; the message, or None when refused."""
    try:
        key, payload = log.verifier()(payload, key)
    except ValueError:  # what the bus counts: RejectedMessage, SignatureRejected, CodecError
        return None
    return log.take(key, payload)


def test_only_accepted_frames_reach_the_tlog_and_refused_ones_are_recorded_apart_with_their_reason(tmp_path):
    """A genuine frame: in the tlog, counted for its source. The same frame again (a replay), on fleet/F/02/...
    (a key the fleet does not write), unsigned, or from another sender than its key names: none in the tlog or
    in frames_by_source; each counted under its reason and written to refused-frames.jsonl with its key."""
    tlog = TlogWriter(tmp_path / "fleet.tlog")
    log = FrameLog(FleetWire(RECORDER_SYSID, KINDS, KEY), tlog, tmp_path / REFUSED_FILE_NAME)
    vehicle = FleetWire(2, KINDS, KEY)
    genuine = vehicle.encode(ActuatorCommand(2, 0.0, (1.0, 2.0)))
    later = vehicle.encode(ActuatorCommand(2, 0.01, (1.0, 2.0)))
    offered = [(genuine, actuator_key()), (genuine, actuator_key()), (later, actuator_key("02")),
               (FleetWire(2, KINDS).encode(ActuatorCommand(2, 0.02, (1.0, 2.0))), actuator_key()),
               (FleetWire(1, KINDS, KEY).encode(ActuatorCommand(1, 0.0, (1.0, 2.0, 3.0, 4.0))), actuator_key()),
               (later, actuator_key()), (b"\xfd\x01garbage", actuator_key())]
    for payload, key in offered:
        screen(log, payload, key)
    log.close()
    tlog.close()

    by_source = log.links(1.0)
    assert set(by_source) == {"2/1"} and by_source["2/1"]["received"] == 2  # genuine, later
    assert by_source["2/1"]["duplicates"] == by_source["2/1"]["reordered"] == 0
    read = mavutil.mavlink_connection(str(tmp_path / "fleet.tlog"), dialect="common")
    stamps = []
    while (msg := read.recv_match(type="HIL_ACTUATOR_CONTROLS")) is not None:
        stamps.append(msg.time_usec)
    assert stamps == [0, 10_000]

    report = log.refused_report()
    assert report["by_reason"] == {"non_canonical_key": 1, "unsigned": 1, "bad_signature": 0, "replay": 2,
                                   "stale": 0, "rejected": 0, "decode_error": 1}
    assert report["total"] == 5 and report["recorded"] == 5 and report["file"] == REFUSED_FILE_NAME
    records = [json.loads(line) for line in (tmp_path / REFUSED_FILE_NAME).read_text().splitlines()]
    assert [r["reason"] for r in records] == ["replay", "non_canonical_key", "unsigned", "replay", "decode_error"]
    assert records[1]["key"] == actuator_key("02") and bytes.fromhex(records[1]["payload_hex"]) == later
    assert all(r["payload_bytes"] == len(bytes.fromhex(r["payload_hex"])) for r in records)


def test_a_frame_read_but_refused_is_rejected_and_a_clean_run_leaves_no_refused_file(tmp_path):
    """Without signing: a position broadcast from vehicle 1 on vehicle 2's key is read and refused (rejected);
    a log that refused nothing writes no file and names none."""
    log = FrameLog(FleetWire(RECORDER_SYSID, KINDS), None, tmp_path / REFUSED_FILE_NAME)
    clean = FrameLog(FleetWire(RECORDER_SYSID, KINDS), None, tmp_path / "clean.jsonl")
    frame = FleetWire(1, KINDS).encode(PositionBroadcast(1, 0.0, 1.0, 2.0, 0.0, 0.0, 0.0))
    assert screen(log, frame, f"fleet/{FLEET}/2/{keys.POSITION}") is None
    assert screen(log, frame, f"fleet/{FLEET}/1/{keys.POSITION}").sysid == 1
    assert log.refused_report()["by_reason"]["rejected"] == 1
    assert clean.refused_report() == {"total": 0, "by_reason": dict.fromkeys(frame_log.REASONS, 0), "recorded": 0,
                                      "file": None, "records_per_reason_max": frame_log.RECORDS_PER_REASON}
    assert not (tmp_path / "clean.jsonl").exists()


def test_past_the_cap_refused_payloads_are_counted_not_written(tmp_path, monkeypatch):
    """A flood: after RECORDS_PER_REASON records of one reason the rest are only counted; another reason still
    gets its own records; a refusal after close is counted only."""
    monkeypatch.setattr(frame_log, "RECORDS_PER_REASON", 3)
    log = FrameLog(FleetWire(RECORDER_SYSID, KINDS), None, tmp_path / REFUSED_FILE_NAME)
    for i in range(10):
        log.refused(actuator_key("02"), bytes([i]) * 400, "non_canonical_key", "a key the fleet does not write")
    log.refused(actuator_key(), b"\x00", "decode_error", "unreadable")
    log.close()
    log.refused(actuator_key(), b"\x00", "decode_error", "unreadable")
    report = log.refused_report()
    assert report["by_reason"]["non_canonical_key"] == 10 and report["by_reason"]["decode_error"] == 2
    assert report["recorded"] == 4
    records = [json.loads(line) for line in (tmp_path / REFUSED_FILE_NAME).read_text().splitlines()]
    assert [r["reason"] for r in records] == ["non_canonical_key"] * 3 + ["decode_error"]
    assert records[0]["payload_bytes"] == 400 and len(records[0]["payload_hex"]) == 2 * 280  # cut to one frame


@pytest.mark.parametrize("chunk", ["02", "+2", " 2"])
def test_the_launcher_takes_no_frame_from_a_key_naming_its_sender_otherwise(tmp_path, chunk):
    """The same genuine RADIO_STATUS on fleet/F/2/radio is accepted; on the same stream under another
    spelling of 2 it is refused before the signing policy (no signing reason counted)."""
    wire = FleetWire(RECORDER_SYSID, KINDS, KEY)
    log = FrameLog(wire, None, tmp_path / REFUSED_FILE_NAME)
    mav = mavlink2.MAVLink(None, srcSystem=2, srcComponent=mavlink2.MAV_COMP_ID_TELEMETRY_RADIO)
    radio = mav.radio_status_encode(255, 255, 90, 255, 255, 3, 0).pack(mav)
    assert screen(log, radio, f"fleet/{FLEET}/{chunk}/{keys.RADIO}") is None
    assert screen(log, radio, f"fleet/{FLEET}/2/{keys.RADIO}").from_radio
    assert log.refused_report()["by_reason"]["non_canonical_key"] == 1
    assert wire.rejections() == {"unsigned": 0, "bad_signature": 0, "replay": 0, "stale": 0}
    assert wire.accepted_unsigned() == 1


def test_a_batch_goes_into_the_tlog_in_order_each_frame_its_own_record_refused_ones_left_out(tmp_path):
    """take_all, as the launcher's loop calls it with what one wake-up drained: the accepted frames in their
    order, each a whole stamped record that pymavlink reads back; the refused one in between left out."""
    tlog = TlogWriter(tmp_path / "fleet.tlog")
    log = FrameLog(FleetWire(RECORDER_SYSID, KINDS, KEY), tlog, tmp_path / REFUSED_FILE_NAME)
    vehicle = FleetWire(2, KINDS, KEY)
    batch = [(actuator_key(), vehicle.encode(ActuatorCommand(2, 0.01 * i, (float(i), 0.0)))) for i in range(3)]
    batch.insert(1, (actuator_key(), b"\xfd\x01garbage"))
    messages = log.take_all(batch)
    log.close()
    tlog.close()
    assert [m is None for m in messages] == [False, True, False, False]
    assert tlog.frames == 3
    read = mavutil.mavlink_connection(str(tmp_path / "fleet.tlog"), dialect="common")
    frames = []
    while (msg := read.recv_match(type="HIL_ACTUATOR_CONTROLS")) is not None:
        frames.append(msg.controls[0])
    assert frames == [0.0, 1.0, 2.0]


def test_a_batch_given_arrival_times_stamps_each_frame_with_its_own(tmp_path):
    """The launcher reads a batch of frames at one wake-up, up to RECORD_WAIT_S after the first arrived: each
    record carries the wall time its payload arrived (to the microsecond), not the time of the write."""
    tlog = TlogWriter(tmp_path / "fleet.tlog")
    log = FrameLog(FleetWire(RECORDER_SYSID, KINDS, KEY), tlog, tmp_path / REFUSED_FILE_NAME)
    vehicle = FleetWire(2, KINDS, KEY)
    batch = [(actuator_key(), vehicle.encode(ActuatorCommand(2, 0.01 * i, (float(i), 0.0)))) for i in range(3)]
    arrived = [1_700_000_000.25, 1_700_000_000.5, 1_700_000_000.125]
    log.take_all(batch, arrived)
    log.close()
    tlog.close()
    stamps = [stamp_s for _, stamp_s, _ in tlog_records((tmp_path / "fleet.tlog").read_bytes())]
    assert stamps == pytest.approx(arrived, abs=1e-6)
