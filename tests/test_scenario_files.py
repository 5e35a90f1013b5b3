"""The shipped scenario files: Case 2 is Case 1 with only what the paper changes."""

from __future__ import annotations

import tomllib
from pathlib import Path

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
CASE2_CHANGES = {"name", "description", "time", "leader", "obstacles", "report"}


def _toml(name: str) -> dict:
    return tomllib.loads((SCENARIOS / f"{name}.toml").read_text(encoding="utf-8"))


def test_case2_equals_case1_except_leader_obstacles_duration_and_figures():
    """Every table except the documented differences is identical in both files."""
    case1, case2 = _toml("case1"), _toml("case2")
    assert set(case1) == set(case2) | {"obstacles"} or set(case1) == set(case2)
    for key in set(case1) - CASE2_CHANGES:
        assert case1[key] == case2[key], key
    assert case1["time"]["control_rate_hz"] == case2["time"]["control_rate_hz"]


def test_default_gains_list_only_departures_from_the_paper():
    """[gains.default] names only keys of [gains.paper], each with a different value."""
    gains = _toml("case1")["gains"]
    for key, value in gains["default"].items():
        assert key in gains["paper"], key
        assert gains["paper"][key] != value, key
