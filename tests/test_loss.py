"""Link loss from MAVLink sequence numbers: gaps are losses, late or repeated frames are not."""

from __future__ import annotations

from comms.loss import SequenceTracker


def _feed(seqs: list[int]) -> SequenceTracker:
    tracker = SequenceTracker()
    for s in seqs:
        tracker.add(2, 1, s % 256)
    return tracker


def test_in_order_frames_across_the_wrap_lose_nothing():
    """0..599 (wrapping at 256 twice): all received, none lost."""
    counts = _feed(list(range(600))).sources[(2, 1)]
    assert (counts.received, counts.lost, counts.late) == (600, 0, 0)


def test_a_gap_counts_its_frames_as_lost():
    """Frames 10..14 missing out of 0..99: 5 lost, loss ratio 5 %."""
    counts = _feed([s for s in range(100) if not 10 <= s < 15]).sources[(2, 1)]
    assert counts.lost == 5 and abs(counts.loss_ratio - 0.05) < 1e-12


def test_a_reordered_frame_is_late_not_255_lost():
    """..., 5, 7, 6, 8, ...: frame 6 arrives late; nothing is lost in the end (pymavlink would count 255)."""
    counts = _feed([0, 1, 2, 3, 4, 5, 7, 6, 8, 9]).sources[(2, 1)]
    assert (counts.received, counts.lost, counts.reordered, counts.duplicates) == (10, 0, 1, 0)


def test_a_duplicate_is_late_and_sources_are_separate():
    """A repeated frame counts once as late; another (sysid, compid) has its own counter."""
    tracker = _feed([0, 1, 1, 2])
    tracker.add(3, 1, 200)
    assert tracker.sources[(2, 1)].late == 1 and tracker.sources[(2, 1)].lost == 0
    assert tracker.sources[(3, 1)].received == 1


def test_an_old_duplicate_is_told_from_a_reordered_frame():
    """0..9 then 3 again (a duplicate from the past), and 10, 12, 11 (11 reordered): 0 lost."""
    counts = _feed([*range(10), 3, 10, 12, 11]).sources[(2, 1)]
    assert (counts.lost, counts.reordered, counts.duplicates) == (0, 1, 1)
    assert counts.loss_ratio == 0.0


def test_loss_ratio_over_a_long_lossy_reordered_stream():
    """3,000 frames, every 10th dropped, pairs swapped every 7th: exactly 300 lost, 10 %."""
    seqs = [s for s in range(3000) if s % 10 != 5]
    for i in range(0, len(seqs) - 1, 7):
        seqs[i], seqs[i + 1] = seqs[i + 1], seqs[i]
    counts = _feed(seqs).sources[(2, 1)]
    assert counts.lost == 300 and counts.duplicates == 0 and abs(counts.loss_ratio - 0.1) < 1e-12


class _Held:
    """A subscription's queue as gcs status drains it: ``(arrival number, sequence)`` pairs."""

    def __init__(self) -> None:
        self.items: list[tuple[int, int]] = []

    def drain(self) -> list[tuple[int, int]]:
        out, self.items = self.items, []
        return out


def test_gcs_status_counts_a_late_drain_of_three_streams_in_arrival_order():
    """One vehicle's three streams share its sequence counter (actuator, telemetry, position in turn, 300
    frames a second); a drain 0.6 s late holds 60 of each. Merged in arrival order nothing is lost; taken
    subscription by subscription, as gcs status did, a loaded machine's late drain showed most of it lost
    (75 % measured on a loopback fleet whose status loop was delayed 0.6 s a drain)."""
    from gcs.status import in_arrival_order

    streams = [_Held(), _Held(), _Held()]
    merged, one_by_one = SequenceTracker(), SequenceTracker()
    arrival = 0
    for _drain in range(5):
        for _ in range(60):
            for stream in streams:
                stream.items.append((arrival, arrival % 256))
                arrival += 1
        held = [list(s.items) for s in streams]
        for _, seq in in_arrival_order(streams):
            merged.add(2, 1, seq)
        for items in held:
            for _, seq in items:
                one_by_one.add(2, 1, seq)
    assert merged.sources[(2, 1)].received == 900 and merged.sources[(2, 1)].lost == 0
    assert all(not s.items for s in streams)  # drained
    assert one_by_one.sources[(2, 1)].loss_ratio > 0.3  # what the merge is for
