"""The shipped scenario files: short files against the defaults, equal to the long files they replaced.

tests/data/before-defaults/ holds case1.toml and case2.toml as they were
before the schema had defaults (every key written out, the graph as the
paper's adjacency matrix): the rewritten files must resolve to the same
scenario, field by field, so they give the same trajectories.
"""

from __future__ import annotations

import dataclasses
import tomllib
from pathlib import Path

import pytest

from scenario.gains import DEFAULT_DEPARTURES, GainSet
from scenario.schema import load_scenario

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"
BEFORE = Path(__file__).resolve().parent / "data" / "before-defaults"


@pytest.mark.parametrize("name", ["case1", "case2"])
def test_a_rewritten_case_resolves_to_the_file_it_replaced(name):
    """Every field of the resolved scenario equals the one the full, pre-defaults file gives."""
    new = load_scenario(SCENARIOS / f"{name}.toml")
    old = load_scenario(BEFORE / f"{name}.toml")
    for field in dataclasses.fields(new):
        if field.name != "source":
            assert getattr(new, field.name) == getattr(old, field.name), field.name


@pytest.mark.parametrize("name", ["case1", "case2"])
def test_a_case_file_states_only_what_is_its_own(name):
    """The files are short: a handful of top-level entries, no model, gain, failsafe or link table."""
    doc = tomllib.loads((SCENARIOS / f"{name}.toml").read_text(encoding="utf-8"))
    assert set(doc) <= {"name", "description", "time", "leader", "obstacles", "report"}


def test_case2_equals_case1_except_leader_obstacles_duration_and_figures():
    """The paper: "the other initial conditions and control design parameters are chosen the same as the
    counterparts in Case 1"; the resolved scenarios differ in the documented fields only."""
    case1, case2 = load_scenario(SCENARIOS / "case1.toml"), load_scenario(SCENARIOS / "case2.toml")
    differ = {f.name for f in dataclasses.fields(case1) if getattr(case1, f.name) != getattr(case2, f.name)}
    assert differ == {"name", "description", "time", "leader", "obstacles", "report", "source"}
    assert dataclasses.replace(case1.time, duration_s=case2.time.duration_s) == case2.time
    assert dataclasses.replace(case1.report, first_figure_number=10) == case2.report
    assert case2.obstacles == ()


def test_default_gains_depart_from_the_paper_only_where_listed():
    """The default set is the paper's set with DEFAULT_DEPARTURES, each a real departure with its reason."""
    s = load_scenario(SCENARIOS / "case1.toml")
    for f in dataclasses.fields(GainSet):
        paper, default = getattr(s.gains.paper, f.name), getattr(s.gains.default, f.name)
        if f.name in DEFAULT_DEPARTURES:
            value, reason = DEFAULT_DEPARTURES[f.name]
            assert default == value and default != paper and reason, f.name
        else:
            assert default == paper, f.name


@pytest.mark.slow
def test_the_arc_fleet_of_its_own_runs_safely_in_its_turning_v():
    """scenarios/arc6.toml, the issue's new user's fleet (1 UAV + 6 USVs, edge-list graph, a vehicle's own
    gains, a buoy's own R_olo, the leader on an arc, offsets in its heading frame): 120 s in memory break no
    safety radius, each buoy held to its own R_olo, and every vessel ends within 1 m (a quarter of R_lo) of its
    slot in the turned V."""
    from fleet.options import RunOptions
    from fleet.run import run_in_memory

    s = load_scenario(SCENARIOS / "arc6.toml")
    assert [o.radius_lower_m for o in s.obstacles] == [3.0, 4.0, 3.0]
    result = run_in_memory(s, RunOptions())
    m = result.metrics
    assert m["verdict"] == "ok" and m["radius_violations"] == 0 and m["collisions"] == 0
    assert m["min_obstacle_margin_m"] >= 0.0 and m["min_separation_m"] >= s.avoidance.collision_radius_lower_m
    assert result.trajectory["formation_error_m"][-1].max() < 1.0
