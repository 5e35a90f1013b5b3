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
