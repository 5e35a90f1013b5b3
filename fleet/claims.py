"""The paper's claims, judged on one family member's runs, and where they hold over a family.

A member is run three times: the proposed controller with quantized inputs
(the paper's), the baseline with the same quantized inputs, and the proposed
controller without quantization. Its claims (None when a run is missing):

- ``rms``: the proposed controller's formation error RMS (mean over vehicles)
  is below the baseline's (the paper's Case 2 claim, Figs. 15-16);
- ``final``: its worst vehicle's error at the end is below the baseline's;
- ``after_transient_max``: its largest error after the transient
  (``report.transient_s``) is below the baseline's;
- ``quantized_close``: the quantized run's positions stay within the
  tolerance of the unquantized run's (Figs. 6-7: "track closely"; the
  tolerance is the study's, 0.1 m by default: a tenth of the hand-point
  distance, invisible at the scale of a trajectory figure);
- ``safe``: the proposed run enters no safety radius and no bodies touch (the
  paper's avoidance claim).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import numpy as np

CLAIMS = (
    ("rms", "proposed RMS < baseline's"),
    ("final", "proposed final error < baseline's"),
    ("after_transient_max", "proposed max after transient < baseline's"),
    ("quantized_close", "quantized within tolerance of unquantized"),
    ("safe", "proposed breaks no radius, touches nothing"),
)
COMPARED = {"rms": "formation_error_rms_mean_m", "final": "formation_error_final_max_m",
            "after_transient_max": "formation_error_after_transient_max_m"}
RUN_KEYS = ("formation_error_rms_mean_m", "formation_error_final_max_m", "formation_error_after_transient_max_m",
            "min_separation_m", "min_obstacle_clearance_m", "min_obstacle_margin_m", "min_uav_separation_m",
            "radius_violations", "collisions", "altitude_error_final_m", "verdict", "verdict_reasons", "wall_time_s")


def trajectory_difference_m(a: Mapping[str, np.ndarray], b: Mapping[str, np.ndarray]) -> float | None:
    """The largest distance between the two runs' positions of one vehicle at one tick (altitude included),
    over the ticks both recorded; None when they share none."""
    import numpy as np  # here: the study's command line (and `fleet --help`) loads no numpy

    n = min(len(a["t_s"]), len(b["t_s"]))
    if n == 0:
        return None
    gap = np.linalg.norm(np.asarray(a["position_m"][:n]) - np.asarray(b["position_m"][:n]), axis=2)
    finite = gap[np.isfinite(gap)]
    return float(finite.max()) if finite.size else None


def judge(runs: Mapping[str, Mapping[str, Any]], quantization_difference_m: float | None,
          tolerance_m: float) -> dict[str, bool | None]:
    """The claims of one member from its runs' metrics (``proposed``, ``baseline``, ``unquantized``)."""
    proposed, baseline = runs.get("proposed"), runs.get("baseline")
    claims: dict[str, bool | None] = {}
    for claim, key in COMPARED.items():
        p = None if proposed is None else proposed.get(key)
        b = None if baseline is None else baseline.get(key)
        claims[claim] = None if p is None or b is None else bool(p < b)
    claims["quantized_close"] = (None if quantization_difference_m is None
                                 else bool(quantization_difference_m <= tolerance_m))
    claims["safe"] = (None if proposed is None or proposed.get("radius_violations") is None
                      else proposed["radius_violations"] == 0 and proposed["collisions"] == 0)
    return claims


def tally(records: Sequence[Mapping[str, Any]], claim: str) -> str:
    """'7/9': members where ``claim`` holds, of those where it could be judged ('-' for none)."""
    judged = [r["claims"][claim] for r in records if r.get("claims") and r["claims"].get(claim) is not None]
    return f"{sum(judged)}/{len(judged)}" if judged else "-"


def where_table(records: Sequence[Mapping[str, Any]], axes: Sequence[str]) -> str:
    """One line per claim: how many members it holds for, in all and per value of each axis that varies."""
    columns: list[tuple[str, list[Mapping[str, Any]]]] = [("all", list(records))]
    for axis in axes:
        values = sorted({r[axis] for r in records}, key=lambda v: (str(type(v)), v))
        if len(values) > 1:
            columns += [(f"{axis} {v}", [r for r in records if r[axis] == v]) for v in values]
    width = max(len(name) for name, _ in columns)
    label = max(len(text) for _, text in CLAIMS)
    head = f"{'claim':<{label}}  " + "  ".join(f"{name:>{width}}" for name, _ in columns)
    lines = [head]
    for claim, text in CLAIMS:
        lines.append(f"{text:<{label}}  " + "  ".join(f"{tally(group, claim):>{width}}" for _, group in columns))
    return "\n".join(lines)


def member_line(record: Mapping[str, Any]) -> str:
    """One member on one line: its axes, the proposed and baseline figures, and each claim (+ holds, - not)."""
    runs = record.get("runs") or {}
    p, b = runs.get("proposed") or {}, runs.get("baseline") or {}

    def fmt(x: Any, spec: str = "6.3f") -> str:
        return "-" if x is None else format(x, spec)

    marks = "".join("?" if record.get("claims", {}).get(c) is None else "+" if record["claims"][c] else "-"
                    for c, _ in CLAIMS)
    return (f"{record['name'][:44]:<44} {fmt(p.get('formation_error_rms_mean_m'))} {fmt(b.get('formation_error_rms_mean_m'))} "
            f"{fmt(p.get('formation_error_final_max_m'))} {fmt(b.get('formation_error_final_max_m'))} "
            f"{fmt(p.get('formation_error_after_transient_max_m'), '6.2f')} "
            f"{fmt(b.get('formation_error_after_transient_max_m'), '6.2f')} "
            f"{fmt(record.get('quantization_difference_m'), '7.4f')} {p.get('verdict', '-'):>8} "
            f"{b.get('verdict', '-'):>8}  {marks}")


MEMBER_HEAD = (f"{'member':<44} {'rms P':>6} {'rms B':>6} {'fin P':>6} {'fin B':>6} {'max P':>6} {'max B':>6} "
               f"{'|dQ| m':>7} {'P':>8} {'B':>8}  claims ({', '.join(c for c, _ in CLAIMS)})")
