"""The distributed fleet: one OS process per node over Zenoh on loopback.

These start real processes (physics, five vehicles, the GCS mission) around a
Zenoh router in the launcher; every wait is on a condition with a timeout.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from pymavlink import mavutil

from comms.link_plan import STREAM_CLASSES
from fleet.options import RunOptions
from scenario.link_options import LinkSettings, settings_scenario
from fleet.run import run_in_memory
from scenario.schema import load_scenario
from comms.ports import free_port
from fleet.up import run_distributed

ROOT = Path(__file__).resolve().parents[1]
CASE1 = ROOT / "scenarios" / "case1.toml"
SIX_VESSELS = ROOT / "tests" / "data" / "six_vessels.toml"
EQUIVALENCE_S = 20.0
CLI_TIMEOUT_S = 300.0

pytestmark = pytest.mark.slow


def _fleet(*args: str) -> None:
    """One `fleet` command, as a user types it; it must succeed."""
    done = subprocess.run([sys.executable, "-m", "fleet.cli", *args], cwd=ROOT, capture_output=True, text=True,
                          timeout=CLI_TIMEOUT_S)
    assert done.returncode == 0, done.stderr[-3000:]


def _run_and_up(scenario: Path, out: Path, fleet_id: str) -> tuple[Path, Path]:
    """`fleet run SCENARIO` and `fleet up SCENARIO --lockstep` from the command line, 20 s each, with their
    defaults: (run folder, up folder)."""
    run_dir, up_dir = out / "run", out / "up"
    _fleet("run", str(scenario), "--out", str(run_dir), "--duration", f"{EQUIVALENCE_S:g}", "--no-figures")
    _fleet("up", str(scenario), "--lockstep", "--out", str(up_dir), "--duration", f"{EQUIVALENCE_S:g}",
           "--no-figures", "--fleet-id", fleet_id, "--listen", f"tcp/127.0.0.1:{free_port()}")
    return run_dir, up_dir


@pytest.fixture(scope="module")
def case1_runs(tmp_path_factory):
    return _run_and_up(CASE1, tmp_path_factory.mktemp("case1"), f"eq{os.getpid()}")


@pytest.fixture(scope="module")
def six_vessel_runs(tmp_path_factory):
    return _run_and_up(SIX_VESSELS, tmp_path_factory.mktemp("six"), f"six{os.getpid()}")


def test_the_six_vessel_scenario_is_not_case_1():
    """What the second equivalence run stands for: more than four vessels, offsets and buoy coordinates that
    no float32 or fence item carries exactly, a buoy injected mid-run, another graph."""
    six, case1 = load_scenario(SIX_VESSELS), load_scenario(CASE1)
    assert sum(v.kind == "usv" for v in six.vehicles) == 6
    assert any(not float(c).is_integer() for v in six.vehicles for c in v.formation_offset_m)
    assert any(round(c, 4) != c for o in six.obstacles for c in o.position_m)
    assert any(0.0 < o.appear_at_s < EQUIVALENCE_S for o in six.obstacles)
    assert six.graph.adjacency != case1.graph.adjacency


@pytest.mark.parametrize("runs", ["case1_runs", "six_vessel_runs"])
def test_fleet_run_is_the_lockstep_fleet_up_run_bit_for_bit(runs, request):
    """`fleet run` (by default every message as its MAVLink frame carries it) and `fleet up --lockstep`
    (over Zenoh, signed) write the same trajectory.npz, 20 s: every array equal, the positions' largest
    difference exactly 0. No tolerance: both compute the same float operations on the same values."""
    run_dir, up_dir = request.getfixturevalue(runs)
    metrics = json.loads((up_dir / "metrics.json").read_text())
    assert metrics["lockstep_deadline_misses"] == 0  # no wait ran into its deadline: the in-memory experiment
    assert metrics["signing"]["enabled"]  # signed, and no frame of the fleet's own refused
    assert metrics["signing"]["rejected_total"] == {"unsigned": 0, "bad_signature": 0, "replay": 0, "stale": 0}
    memory, zenoh = np.load(run_dir / "trajectory.npz"), np.load(up_dir / "trajectory.npz")
    assert sorted(memory.files) == sorted(zenoh.files)
    assert memory["t_s"].shape == (round(EQUIVALENCE_S * 100) + 1,)
    assert np.abs(memory["position_m"] - zenoh["position_m"]).max() == 0.0
    for name in memory.files:
        a, b = memory[name], zenoh[name]
        assert np.array_equal(a, b, equal_nan=a.dtype.kind == "f"), name


def test_tlog_opens_with_pymavlink_and_holds_every_heartbeat(case1_runs):
    """fleet.tlog parses with mavutil and holds HEARTBEATs from every vehicle, the physics and the GCS."""
    _, out = case1_runs
    log = mavutil.mavlink_connection(str(out / "fleet.tlog"))
    senders, types = set(), set()
    while (msg := log.recv_match()) is not None:
        types.add(msg.get_type())
        if msg.get_type() == "HEARTBEAT":
            senders.add(msg.get_srcSystem())
    assert {1, 2, 3, 4, 5, 250, 255} <= senders
    assert {"ODOMETRY", "HIL_ACTUATOR_CONTROLS", "LOCAL_POSITION_NED", "SET_POSITION_TARGET_LOCAL_NED"} <= types


def _fleet_processes(fleet_id: str) -> list[str]:
    done = subprocess.run(["pgrep", "-f", "--", f"fleet-id {fleet_id}"], capture_output=True, text=True)
    return done.stdout.split()


def test_sigint_stops_every_process_and_leaves_a_readable_tlog(tmp_path):
    """Ctrl-C on `fleet up` ends it with exit 130, no child left behind, a tlog that parses and the run folder
    of what was recorded, its status interrupted and its verdict incomplete."""
    fleet_id = f"sig{os.getpid()}"
    out = tmp_path / "run"
    launcher = subprocess.Popen([sys.executable, "-m", "fleet.cli", "up", str(CASE1), "--out", str(out),
                                 "--duration", "60", "--fleet-id", fleet_id, "--no-figures",
                                 "--listen", f"tcp/127.0.0.1:{free_port()}"],
                                cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    tlog = out / "fleet.tlog"
    deadline = time.monotonic() + 60.0
    while time.monotonic() < deadline and not (tlog.exists() and tlog.stat().st_size > 50_000):
        assert launcher.poll() is None, launcher.stderr.read()
        time.sleep(0.1)  # polling a file that another process writes; bounded by the deadline
    assert tlog.exists() and tlog.stat().st_size > 50_000
    assert len(_fleet_processes(fleet_id)) == 8  # the launcher, physics, five vehicles, the GCS
    launcher.send_signal(signal.SIGINT)
    _, stderr = launcher.communicate(timeout=30)
    assert launcher.returncode == 130, stderr
    assert "Traceback" not in stderr
    assert _fleet_processes(fleet_id) == []
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"]["interrupted"] and metrics["verdict"] == "incomplete"
    assert 0 < metrics["status"]["sim_time_recorded_s"] < 60.0
    assert np.load(out / "trajectory.npz")["t_s"][-1] == metrics["status"]["sim_time_recorded_s"]
    log = mavutil.mavlink_connection(str(tlog))
    count = 0
    while log.recv_match() is not None:
        count += 1
    assert count > 100


IMPAIRED_S = 3.0


def test_an_impaired_lockstep_run_over_zenoh_is_the_in_memory_experiment(tmp_path):
    """The same link model at each receiving process: 20 % loss on every stream class, and the 9.6k
    radio's latency, jitter and cap on the radio links, give the in-memory run's trajectories exactly and
    the same per-link counts. With seed 0 the state link loses the first state of two vehicles: each
    still acts from that tick on (vehicles/node.py, initialise), so no lockstep wait runs into its
    deadline; one that did would say so (lockstep_deadline_misses) and be another experiment."""
    text = CASE1.read_text() + '\n[links]\nneighbour = "radio_9k6"\nleader = "radio_9k6"\n'
    scenario_path = tmp_path / "case1_radio.toml"
    scenario_path.write_text(text)
    settings = LinkSettings(loss=0.2, streams=STREAM_CLASSES)
    zenoh_run = run_distributed(scenario_path, RunOptions(fleet_id=f"imp{os.getpid()}", links=settings),
                                IMPAIRED_S, tmp_path)
    memory = run_in_memory(settings_scenario(load_scenario(scenario_path), settings), RunOptions(links=settings),
                           IMPAIRED_S)
    assert zenoh_run.metrics["lockstep_deadline_misses"] == 0, "a lockstep wait ran into its deadline"
    assert np.abs(zenoh_run.trajectory["position_m"] - memory.trajectory["position_m"]).max() == 0.0
    assert zenoh_run.metrics["actuator_commands_missed"] == memory.metrics["actuator_commands_missed"] > 0
    for stream in ("state", "actuator", "neighbour", "leader"):
        z, m = zenoh_run.metrics["link_streams"][stream], memory.metrics["link_streams"][stream]
        assert (z["sent"], z["delivered"], z["lost"], z["queue_drops"]) == (
            m["sent"], m["delivered"], m["lost"], m["queue_drops"]), stream
    assert 0 < zenoh_run.metrics["link_streams"]["neighbour"]["lost"]


def test_the_real_time_collator_skips_a_tick_whose_state_never_came_and_stops_at_the_newest():
    """Real time: tick 1 lacks usv 3's state; it is released once states 5 ticks newer are in, with what
    it has; at the end (finished) nothing past the newest state is released."""
    from comms.messages import ControllerTelemetry, UsvStateMsg
    from fleet.up import TickCollator

    collator = TickCollator({2, 3}, 0.01, telemetry_wait_ticks=5)

    def tick(k: int, sysids: tuple[int, ...]) -> list:
        return [m for s in sysids for m in (UsvStateMsg(s, k * 0.01, 0, 0, 0, 0, 0, 0),
                                             ControllerTelemetry(s, k * 0.01, (0.0,), (0.0,), (0.0, 0.0)))]

    collator.add(tick(0, (2, 3)) + tick(1, (2,)))
    assert [k for k, _ in collator.ready()] == [0]
    collator.add([m for k in range(2, 7) for m in tick(k, (2, 3))])
    assert [k for k, _ in collator.ready()] == [1, 2, 3, 4, 5, 6]
    collator.finished = True
    assert collator.ready() == [] and collator.next_tick == 7
