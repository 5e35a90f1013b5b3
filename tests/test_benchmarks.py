"""The benchmarks at their tiny size (CI's small version of ``make bench``), and the naive reference's agreement.

Nothing here is about speed: each benchmark runs with ``--tiny`` and must
exit 0 and write its JSON in the harness's schema (benchmarks/harness.py),
with every row's figures well formed; the report must read them all and
draw its plot. The naive reference (benchmarks/naive_fleet.py) must compute
the product's trajectory within the bounds benchmarks/agreement.py derives,
and a reference with one small term of the plant left out must not.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import time
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parent.parent
BENCHMARKS = REPO_ROOT / "benchmarks"
sys.path.insert(0, str(BENCHMARKS))

import agreement  # noqa: E402
import naive_fleet  # noqa: E402

from scenario.schema import load_scenario  # noqa: E402

NAMES = ("inmemory", "distributed", "cpu_split", "realtime", "links", "signing", "receive", "scenario_load")
SCRIPT = {name: BENCHMARKS / f"bench_{name}.py" for name in NAMES}
TIMEOUT_S = 280.0  # a hung benchmark, not a slow one: under pytest's own 300 s; the slowest alone took 72 s at load 47
FIGURE_KEYS = {"unit", "median", "min", "max", "samples"}
TOP_KEYS = {"schema", "benchmark", "description", "command", "started_utc", "finished_utc", "code", "machine",
            "load", "parameters", "rows", "targets", "fits"}

pytestmark = pytest.mark.bench


@pytest.fixture(scope="module")
def tiny_results(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, subprocess.CompletedProcess]]:
    """Every benchmark's tiny run, all started at once (they wait mostly on start-up), into one folder."""
    out = tmp_path_factory.mktemp("bench")
    logs = {name: open(out / f"{name}.log", "w+") for name in NAMES}  # noqa: SIM115 - closed below
    processes = {name: subprocess.Popen([sys.executable, str(SCRIPT[name]), "--tiny", "--out", str(out)],
                                        cwd=REPO_ROOT, stdout=logs[name], stderr=subprocess.STDOUT)
                 for name in NAMES}
    deadline = time.monotonic() + TIMEOUT_S
    done = {}
    try:
        for name, p in processes.items():
            p.wait(timeout=max(1.0, deadline - time.monotonic()))
            logs[name].seek(0)
            done[name] = subprocess.CompletedProcess(p.args, p.returncode, logs[name].read(), "")
    finally:
        for name, p in processes.items():
            if p.poll() is None:
                p.kill()
                p.wait()
            logs[name].close()
    return out, done


@pytest.mark.parametrize("name", NAMES)
def test_tiny_benchmark_writes_its_json(tiny_results, name: str) -> None:
    """Exit 0, and the JSON has the schema's keys, the machine and load it ran under, and well-formed rows."""
    out, done = tiny_results
    assert done[name].returncode == 0, done[name].stdout[-3000:]
    data = json.loads((out / f"{name}.json").read_text())
    assert TOP_KEYS <= set(data), TOP_KEYS - set(data)
    assert data["schema"] == "uavusv-fleet-bench/1" and data["benchmark"] == name
    assert data["machine"]["cores"] >= 1 and data["load"]["start"]["load_1min"] >= 0
    assert data["load"]["end"] is not None
    assert data["rows"], "no rows"
    for row in data["rows"]:
        assert {"group", "label", "params", "figures", "load", "notes"} <= set(row)
        assert row["load"]["samples"], row["label"]
        assert row["figures"], row["label"]
        for fname, f in row["figures"].items():
            assert set(f) == FIGURE_KEYS, (row["label"], fname)
            assert f["samples"] and all(math.isfinite(x) for x in f["samples"]), (row["label"], fname)
            assert f["min"] <= f["median"] <= f["max"], (row["label"], fname)
    for target in data["targets"]:
        assert {"target", "measured", "threshold", "comparison", "met"} <= set(target)
    assert "written:" in done[name].stdout


def test_tiny_results_carry_what_each_benchmark_is_for(tiny_results) -> None:
    """The figures the issue asks for are there: the reference's agreement and the speed-up, cost against N
    with its fit, product and floor per tick and the frames a tick brings, missed updates, jitter, the clock's waits and the memory per
    process; and a sample's receive cost both ways."""
    out, _ = tiny_results
    rows = {name: json.loads((out / f"{name}.json").read_text()) for name in NAMES}
    memory = rows["inmemory"]
    figures = {f for r in memory["rows"] for f in r["figures"]}
    assert {"max_position_difference", "speedup_wall", "cpu_per_tick_ms", "realtime_factor"} <= figures
    assert memory["fits"] and {"exponent", "models", "best_model", "n_log_n_exponent"} <= set(memory["fits"][0])
    distributed = {f for r in rows["distributed"]["rows"] for f in r["figures"]}
    assert {"product_ms_per_tick", "floor_ms_per_tick", "product_over_floor"} <= distributed
    frames = [r["figures"] for r in rows["distributed"]["rows"]]
    # the floor's frames by construction, 2 a vehicle; the product's more (telemetry, broadcasts, the recording)
    assert all(f["floor_frames_per_tick"]["median"] == 2 * r["params"]["vehicles"]
               for f, r in zip(frames, rows["distributed"]["rows"]))
    assert all(f["product_frames_per_tick"]["median"] > f["floor_frames_per_tick"]["median"] for f in frames)
    assert all(f["product_over_floor_per_frame"]["median"] > 0 for f in frames)
    realtime = rows["realtime"]["rows"]
    timing = {f for r in realtime for f in r["figures"]}
    assert {"missed_state_updates", "jitter_p99_worst_vehicle", "ticks_waited_for_commands", "clock_slip"} <= timing
    assert {"usv_rss", "uav_rss", "physics_rss"} <= timing
    assert any("beside" in r["label"] for r in realtime)
    assert {"callback", "channel"} <= {r["label"] for r in rows["receive"]["rows"]}


def test_report_reads_every_result_and_plots(tiny_results, tmp_path: Path) -> None:
    out, _ = tiny_results
    png = tmp_path / "scaling.png"
    done = subprocess.run([sys.executable, str(BENCHMARKS / "report.py"), "--results", str(out), "--plot", str(png),
                           "--markdown"], cwd=REPO_ROOT, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    for name in NAMES:
        assert f"{name}:" in done.stdout
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_naive_reference_computes_the_products_trajectory(tiny_results) -> None:
    """The tiny in-memory benchmark's check, Case 1 and the close-quarters variant (both potential fields
    acting) for 3 s each: within agreement.py's bounds (derived there: rounding allowed, not one
    quantization step)."""
    out, _ = tiny_results
    rows = [r for r in json.loads((out / "inmemory.json").read_text())["rows"]
            if r["group"] == "naive reference against the product"]
    assert {r["label"] for r in rows} == {"case1", "close-quarters"}
    for r in rows:
        assert r["params"]["sim_s"] == agreement.CHECK_DURATION_S
        assert r["figures"]["max_position_difference"]["max"] <= agreement.POSITION_TOLERANCE_M, r
        assert r["figures"]["max_command_difference"]["max"] < agreement.COMMAND_TOLERANCE_STEPS, r


def test_agreement_check_catches_a_small_equation_error(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    """A reference whose USV plant lacks the 1.0948 r^2 term of f_mu (Table 1's smallest surge coupling) must
    fail the check within the same 3 s: the bounds are tight enough to see a wrong equation."""
    exact = naive_fleet.usv_derivative

    def without_coupling(x, u, w, p):
        d = exact(x, u, w, p)
        d[3] -= p[12] * x[5] * x[5] / p[0]
        return d

    monkeypatch.setattr(naive_fleet, "usv_derivative", without_coupling)
    d = agreement.deviations(load_scenario(agreement.write_close_quarters(tmp_path)))
    assert not d["agrees"], d


def test_loop_cpu_times_the_checkout_it_is_given(tmp_path: Path) -> None:
    """benchmarks/loop_cpu.py prints one positive CPU time per tick, for this checkout and, with --checkout,
    for the project of another root (here a copy that says where it was imported from)."""
    done = subprocess.run([sys.executable, str(BENCHMARKS / "loop_cpu.py"), "--vessels", "2", "--duration", "0.1"],
                          cwd=REPO_ROOT, capture_output=True, text=True, timeout=TIMEOUT_S)
    assert done.returncode == 0, done.stderr
    assert float(done.stdout) > 0.0
    other = tmp_path / "other"
    (other / "fleet").mkdir(parents=True)
    (other / "fleet" / "__init__.py").write_text("raise ImportError('fleet from the other checkout')\n")
    done = subprocess.run([sys.executable, str(BENCHMARKS / "loop_cpu.py"), "--vessels", "2", "--duration", "0.1",
                           "--checkout", str(other)], cwd=REPO_ROOT, capture_output=True, text=True,
                          timeout=TIMEOUT_S)
    assert done.returncode != 0 and "fleet from the other checkout" in done.stderr
