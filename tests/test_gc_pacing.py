"""fleet.gc_pacing: the in-memory loop's young-generation threshold, raised for the loop and restored."""

from __future__ import annotations

import gc

import pytest
from helpers import CASE1, ROOT

from fleet.gc_pacing import young_collections_rarer
from fleet.options import RunOptions
from fleet.run import run_in_memory
from scenario.schema import load_scenario


@pytest.fixture
def thresholds():
    before = gc.get_threshold()
    yield
    gc.set_threshold(*before)


def test_the_young_threshold_is_raised_inside_and_every_threshold_restored_after(thresholds):
    gc.set_threshold(700, 11, 12)
    with young_collections_rarer(5000):
        assert gc.get_threshold() == (5000, 11, 12)
    assert gc.get_threshold() == (700, 11, 12)


def test_a_higher_threshold_already_set_is_kept(thresholds):
    gc.set_threshold(90000, 10, 10)
    with young_collections_rarer(5000):
        assert gc.get_threshold() == (90000, 10, 10)
    assert gc.get_threshold() == (90000, 10, 10)


def test_the_thresholds_are_restored_when_the_loop_raises(thresholds):
    gc.set_threshold(700, 10, 10)
    with pytest.raises(KeyboardInterrupt):
        with young_collections_rarer(5000):
            raise KeyboardInterrupt
    assert gc.get_threshold() == (700, 10, 10)


def test_an_in_memory_run_leaves_the_thresholds_as_it_found_them(thresholds):
    """fleet.run's loop runs under the raised threshold (seen from inside a tick) and gives it back."""
    gc.set_threshold(700, 10, 10)
    seen = []
    run_in_memory(load_scenario(ROOT / CASE1), RunOptions(), 0.05,
                  progress=lambda done, total: seen.append(gc.get_threshold()))
    assert seen and all(t[0] >= 5000 for t in seen)
    assert gc.get_threshold() == (700, 10, 10)
