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
    assert (counts.received, counts.lost, counts.late) == (10, 0, 1)


def test_a_duplicate_is_late_and_sources_are_separate():
    """A repeated frame counts once as late; another (sysid, compid) has its own counter."""
    tracker = _feed([0, 1, 1, 2])
    tracker.add(3, 1, 200)
    assert tracker.sources[(2, 1)].late == 1 and tracker.sources[(2, 1)].lost == 0
    assert tracker.sources[(3, 1)].received == 1
