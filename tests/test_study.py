"""``fleet study`` (fleet/study.py, fleet/claims.py): the claims judged from runs' metrics, the family built
from its axes, the command's files, and a member whose runs cannot be made keeping its row."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from fleet.claims import CLAIMS, judge, tally, trajectory_difference_m, where_table
from fleet.study import (Member, StudyJob, family_specs, file_members, generated_members, keep_metrics,
                         study_member)
from scenario.generate import FleetSpec

ROOT = Path(__file__).resolve().parents[1]
RUN = {"formation_error_rms_mean_m": 1.0, "formation_error_final_max_m": 0.2,
       "formation_error_after_transient_max_m": 3.0, "radius_violations": 0, "collisions": 0}


def test_each_claim_is_judged_from_the_runs_and_none_when_a_figure_is_missing():
    """The proposed run's figures below the baseline's hold (strictly: a tie does not), the quantized run
    within the tolerance holds (at the tolerance too), a radius entered or a contact breaks safety."""
    baseline = {**RUN, "formation_error_rms_mean_m": 0.9, "formation_error_final_max_m": 0.2}
    claims = judge({"proposed": RUN, "baseline": baseline}, 0.1, tolerance_m=0.1)
    assert claims == {"rms": False, "final": False, "after_transient_max": False, "quantized_close": True,
                      "safe": True}
    better = {**RUN, "formation_error_rms_mean_m": 0.5, "formation_error_final_max_m": 0.1,
              "formation_error_after_transient_max_m": 2.0, "radius_violations": 1}
    claims = judge({"proposed": better, "baseline": RUN}, 0.11, tolerance_m=0.1)
    assert claims == {"rms": True, "final": True, "after_transient_max": True, "quantized_close": False,
                      "safe": False}
    assert judge({"proposed": {**RUN, "formation_error_final_max_m": None}}, None, 0.1) == {
        "rms": None, "final": None, "after_transient_max": None, "quantized_close": None, "safe": True}


def test_the_trajectory_difference_is_the_largest_distance_of_one_vehicle_at_one_tick():
    """Two runs 0.3 m apart on one axis of one vehicle at one tick, 0.4 m on another axis at the same tick:
    0.5 m; over the ticks both recorded; NaN (no state yet) is skipped."""
    a = {"t_s": np.arange(5.0), "position_m": np.zeros((5, 2, 3))}
    b = {"t_s": np.arange(4.0), "position_m": np.zeros((4, 2, 3))}
    b["position_m"][2, 1] = (0.3, 0.4, 0.0)
    b["position_m"][0, 0] = np.nan
    a["position_m"][4, 0] = (9.0, 0.0, 0.0)  # only a recorded tick 4
    assert trajectory_difference_m(a, b) == pytest.approx(0.5)


def test_the_family_is_every_combination_and_one_layout_without_obstacles():
    specs = family_specs([(1, 4), (2, 12)], ["v"], ["chain", "knn"], ["line", "arc"], [0, 2], 3, 5, 10.0, "first")
    assert len(specs) == 2 * 2 * 2 * (1 + 3)
    assert {s.seed for s in specs if s.obstacles == 0} == {5}
    assert {s.seed for s in specs if s.obstacles == 2} == {5, 6, 7}


def test_the_where_table_counts_each_claim_in_all_and_per_value_of_an_axis_that_varies():
    records = [{"leader": leader, "size": "1x4", "claims": {c: value for c, _ in CLAIMS}}
               for leader, value in (("line", True), ("line", False), ("arc", True), ("arc", None))]
    lines = where_table(records, ["size", "leader"]).splitlines()
    assert lines[0].split()[1:] == ["all", "leader", "arc", "leader", "line"]  # size does not vary: no column
    assert lines[1].split()[-3:] == ["2/3", "1/1", "1/2"]
    assert tally([], "rms") == "-"


def test_scenario_files_are_members_once_per_run_seed_and_the_seed_draws_their_jitter(tmp_path):
    """--scenario FILE --seeds 2 --seed 1: two members, run seeds 1 and 2, named after the file and the seed;
    a jittered file's two starts differ, so do their figures; each run's metrics.json is kept."""
    members = file_members([ROOT / "scenarios" / "variants" / "case2-jitter.toml"], 2, 1)
    assert [(m.name, m.run_seed) for m in members] == [("case2-jitter-seed1", 1), ("case2-jitter-seed2", 2)]
    assert members[0].axes["size"] == "1x4" and members[0].axes["leader"] == "line_sine"
    job = StudyJob(0.5, "default", 0.1)
    records = [keep_metrics(tmp_path, study_member(job, m)) for m in members]
    assert all(r["error"] is None and "metrics" not in r for r in records)
    rms = [r["runs"]["proposed"]["formation_error_rms_mean_m"] for r in records]
    assert rms[0] != rms[1]
    for variant in ("proposed", "baseline", "unquantized"):
        kept = json.loads((tmp_path / "runs" / "case2-jitter-seed1" / variant / "metrics.json").read_text())
        assert kept["seed"] == 1 and kept["controller"] == ("baseline" if variant == "baseline" else "proposed")
        assert kept["quantization"] == (variant != "unquantized")


def test_a_member_the_generator_cannot_make_is_left_out_with_its_reason_and_the_others_are_made(tmp_path):
    """Case 2's sine is short along track for a 1 x 4 chain: three buoys do not fit on its path (measured: two
    do), so that member is left out, with the generator's reason naming --obstacles, and the rest written."""
    fits = FleetSpec(uavs=1, usvs=4, graph="chain", obstacles=2, leader="sine")
    too_many = FleetSpec(uavs=1, usvs=4, graph="chain", obstacles=3, leader="sine")
    members, left_out = generated_members([fits, too_many], tmp_path)
    assert [m.axes["obstacles"] for m in members] == [2] and members[0].scenario_path.is_file()
    assert [x["member"] for x in left_out] == [" ".join(too_many.argv())]
    assert "--obstacles" in left_out[0]["reason"] and "only 2 fit" in left_out[0]["reason"]


def test_a_member_whose_runs_cannot_be_made_keeps_its_row_with_the_error_and_no_claims(tmp_path):
    record = study_member(StudyJob(0.5, "default", 0.1),
                          Member("gone", tmp_path / "gone.toml", 0, {"size": "1x4"}))
    assert record["name"] == "gone" and "ScenarioError" in record["error"]
    assert record["claims"] == {c: None for c, _ in CLAIMS} and record["runs"] == {}


def _study(*args: str, timeout_s: float = 240.0) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "fleet.cli", "study", *args], capture_output=True, text=True,
                          timeout=timeout_s, cwd=ROOT)


def test_a_small_study_writes_its_family_runs_and_table(tmp_path):
    """Two generated members (no obstacles, one buoy), 3 s each, two at a time: the family's files, three
    metrics.json per member, study.json and .csv with a row each, the tally; exit code 0."""
    out = tmp_path / "study"
    done = _study("--sizes", "1x2", "--graphs", "chain", "--leaders", "line", "--obstacles", "0,1", "--duration",
                  "3", "--jobs", "2", "--no-figures", "--out", str(out))
    assert done.returncode == 0, done.stderr
    names = [p.stem for p in sorted((out / "family").glob("*.toml"))]
    assert names == ["gen-u1-s2-v-chain-line-o0-seed0", "gen-u1-s2-v-chain-line-o1-seed0"]
    for name in names:
        assert sorted(p.name for p in (out / "runs" / name).iterdir()) == ["baseline", "proposed", "unquantized"]
    study = json.loads((out / "study.json").read_text())
    assert [m["name"] for m in study["members"]] == names
    assert all(m["error"] is None and set(m["claims"]) == {c for c, _ in CLAIMS} for m in study["members"])
    assert len((out / "study.csv").read_text().splitlines()) == 3
    assert "proposed RMS < baseline's" in done.stdout


def test_the_study_figures_draw_every_member_and_claim(tmp_path):
    """From rows as study.csv holds them, one judged both ways and one not judged at all."""
    from fleet.study import flat_row
    from gcs.report.study_figures import draw_study_figures

    runs = {"proposed": RUN, "baseline": {**RUN, "formation_error_rms_mean_m": 2.0}, "unquantized": RUN}
    judged = {"name": "a", "size": "1x4", "formation": "v", "graph": "knn", "leader": "arc", "obstacles": 2,
              "seed": 0, "runs": runs, "quantization_difference_m": 0.01, "claims": judge(runs, 0.01, 0.1)}
    failed = {**judged, "name": "b", "leader": "line", "runs": {}, "quantization_difference_m": None,
              "claims": {c: None for c, _ in CLAIMS}}
    paths = draw_study_figures([flat_row(judged), flat_row(failed)], tmp_path, [c for c, _ in CLAIMS])
    assert [p.name for p in paths] == ["study_claims.png", "study_proposed_vs_baseline.png"]
    assert all(p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in paths)


@pytest.mark.parametrize("args, needle", [
    (["--sizes", "1y4"], "--sizes"),
    (["--graphs", "star"], "--graphs"),
    (["--obstacles", "-1"], "--obstacles"),
])
def test_bad_arguments_give_one_line_and_exit_2(tmp_path, capsys, args, needle):
    from fleet.cli import main

    with pytest.raises(SystemExit) as stopped:
        main(["study", *args, "--out", str(tmp_path / "never")])
    err = capsys.readouterr().err
    assert stopped.value.code == 2 and len(err.strip().splitlines()) == 1 and needle in err
    assert not (tmp_path / "never").exists()
