"""One fleet over two hosts: two network namespaces (tests/netns.py), a Zenoh router in each.

Host A, the hub, runs the physics, the GCS, the launcher that records and the first half of the
vehicles, its router listening on A's address; host B runs the other vehicles behind its own router,
a spoke of A's (`fleet up --processes ... --connect tcp/A:7447`), as docs/deployment.md describes.
Both launchers sign with one key and apply access control with one set of files from
`fleet access-control`, so every frame the fleet needs crosses the hosts signed and allowed.

The scenarios are Case 1 and a hand-written fleet of eight (tests/data/fleet8.toml); any other is
added with ``FLEET_MULTIHOST_SCENARIOS=path[:path...]``, and the equivalence run lengthened with
``FLEET_MULTIHOST_DURATION_S`` (default 3 s; docs/scale.md runs a generated 50-vessel fleet so). Skipped where namespaces cannot be made
(not root, no ``ip netns``). Every wait is on a condition with a timeout.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from comms.signing_key import SigningKey, write_key_file
from fleet.options import RunOptions
from fleet.hosts import HOST_LINK_LEASE_MS, HOST_LINK_RETRY
from fleet.run import run_in_memory
from scenario.schema import Scenario, load_scenario
from tests.netns import HOST_A_ADDRESS, TwoHosts, Unavailable, two_hosts

ROOT = Path(__file__).resolve().parents[1]
CASE1 = ROOT / "scenarios" / "case1.toml"
SCENARIOS = [CASE1, ROOT / "tests" / "data" / "fleet8.toml",
             *(Path(p) for p in os.environ.get("FLEET_MULTIHOST_SCENARIOS", "").split(os.pathsep) if p)]
PORT = 7447  # each namespace is new: nothing else listens in it
HUB = f"tcp/{HOST_A_ADDRESS}:{PORT}"
EQUIVALENCE_S = float(os.environ.get("FLEET_MULTIHOST_DURATION_S", "3"))
# A deadline that passes changes the run (the physics holds a command): the equivalence asks that none does.
# On this shared 2-core machine processes were seen starved for many seconds under load (silences of up to
# 15 s at load 40-50), so the deadline is raised to one no process can be starved for within the test's own
# timeout and still finish: a miss is then a frame lost between the hosts, not a slow machine.
EQUIVALENCE_DEADLINE_MS = 60_000.0
RUN_TIMEOUT_S = 560.0  # a dozen processes starting on a loaded 2-core machine (seen: over 60 s at load 40)

pytestmark = [pytest.mark.slow, pytest.mark.timeout(600)]


@pytest.fixture
def hosts():
    try:
        made = two_hosts(f"{os.getpid() % 100000}")
    except Unavailable as exc:
        pytest.skip(f"no network namespaces here: {exc}")
    try:
        yield made
    finally:
        made.close()


@dataclass
class SplitFleet:
    """The two launchers of one fleet, started with :func:`start_split_fleet`."""

    a: subprocess.Popen
    b: subprocess.Popen
    out_a: Path
    out_b: Path
    here_a: list[str]
    here_b: list[str]

    def wait(self) -> tuple[dict, dict]:
        """Both launchers' exits, then A's metrics.json and B's host.json."""
        deadline = time.monotonic() + RUN_TIMEOUT_S
        for launcher, name in ((self.a, "A"), (self.b, "B")):
            _, err = launcher.communicate(timeout=max(1.0, deadline - time.monotonic()))
            assert launcher.returncode == 0, f"host {name}'s fleet up exited {launcher.returncode}: {err[-2000:]}"
        return (json.loads((self.out_a / "metrics.json").read_text()),
                json.loads((self.out_b / "host.json").read_text()))


def split(scenario: Scenario) -> tuple[list[str], list[str]]:
    """Host A: physics, GCS and the first half of the vehicles (the UAV among them); host B: the rest."""
    names = [v.name for v in scenario.vehicles]
    half = (len(names) + 1) // 2
    return ["physics", "gcs", *names[:half]], names[half:]


def start_split_fleet(hosts: TwoHosts, tmp_path: Path, scenario_path: Path, duration_s: float,
                      fleet_id: str, *flags: str) -> SplitFleet:
    scenario = load_scenario(scenario_path)
    key = tmp_path / "signing.key"
    write_key_file(key, SigningKey.generate())
    credentials = tmp_path / "credentials"
    subprocess.run([sys.executable, "-m", "fleet.cli", "access-control", str(scenario_path), "--out",
                    str(credentials), "--fleet-id", fleet_id], cwd=ROOT, check=True, capture_output=True, timeout=60)
    here_a, here_b = split(scenario)
    common = [sys.executable, "-m", "fleet.cli", "up", str(scenario_path), "--duration", repr(duration_s),
              "--fleet-id", fleet_id, "--signing-key-file", str(key), "--credentials", str(credentials),
              "--no-figures", *flags]
    out_a, out_b = tmp_path / "host-a", tmp_path / "host-b"
    a = subprocess.Popen(hosts.argv(hosts.a, *common, "--out", str(out_a), "--listen", HUB,
                                    "--processes", ",".join(here_a)),
                         cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    b = subprocess.Popen(hosts.argv(hosts.b, *common, "--out", str(out_b), "--listen", f"tcp/127.0.0.1:{PORT}",
                                    "--connect", HUB, "--processes", ",".join(here_b)),
                         cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    return SplitFleet(a, b, out_a, out_b, here_a, here_b)


def in_memory(scenario_path: Path, duration_s: float) -> dict[str, np.ndarray]:
    return run_in_memory(load_scenario(scenario_path), RunOptions(wire_fidelity=True), duration_s).trajectory


@pytest.mark.parametrize("scenario_path", SCENARIOS, ids=[p.stem for p in SCENARIOS])
def test_a_lockstep_fleet_over_two_hosts_is_the_in_memory_run(hosts: TwoHosts, tmp_path: Path,
                                                               scenario_path: Path) -> None:
    """Split over two hosts, signed and under access control on both routers, the fleet's lockstep run
    gives the in-memory run's trajectories (tolerance 1e-6 m, as tests/test_distributed.py: the wire
    carries float32, which the in-memory run with wire fidelity carries too) with no deadline missed and
    no frame refused; host B's processes report, none missing an input."""
    fleet = start_split_fleet(hosts, tmp_path, scenario_path, EQUIVALENCE_S, f"mh{os.getpid()}",
                              "--deadline-ms", repr(EQUIVALENCE_DEADLINE_MS))
    metrics, host_b = fleet.wait()
    assert metrics["processes_elsewhere"] == fleet.here_b
    assert metrics["lockstep_deadline_misses"] == 0
    assert metrics["signing"]["rejected_total"] == {"unsigned": 0, "bad_signature": 0, "replay": 0, "stale": 0}
    trajectory = np.load(fleet.out_a / "trajectory.npz")
    memory = in_memory(scenario_path, EQUIVALENCE_S)
    assert trajectory["t_s"].shape == memory["t_s"].shape
    assert np.abs(trajectory["position_m"] - memory["position_m"]).max() <= 1e-6
    assert host_b["problems"] == [] and host_b["last_tick_seen"]
    assert sorted(host_b["reports"]) == sorted(fleet.here_b)
    assert all(r["lockstep_input_misses"] == 0 for r in host_b["reports"].values())


LEASE_S = HOST_LINK_LEASE_MS / 1000.0
# The cut outlasts the routers' lease (the session closes on both sides, the path docs/deployment.md
# describes) and the vehicles' physics_timeout_s (2 s: they call the physics lost), each twice over
# for a loaded machine's scheduling.
CUT_S = 2 * max(LEASE_S, 2.0)
CUT_AFTER_TLOG_BYTES = 300_000  # host A's tlog holds about 1 s of Case 1 by then: the fleet is running
# Sim time to cover the cut and the rejoin at the fastest: the cut, the lease and the spoke's longest
# retry period, at 5x real time (the whole Case 1 fleet's lockstep measured 3.6x on a quiet machine,
# benchmarks/bench_distributed.py; three vehicles without host B's run faster), plus 10 s with host B back.
REJOINED_S = 10.0
CUT_RUN_S = 2.0 + (CUT_S + LEASE_S + HOST_LINK_RETRY["period_max_ms"] / 1000.0) * 5.0 + REJOINED_S


def test_a_cut_between_the_hosts_is_survived_and_the_vehicles_rejoin(hosts: TwoHosts, tmp_path: Path) -> None:
    """Case 1 split over two hosts; the link between them is cut for CUT_S of wall time, then restored.
    Survived: both launchers end by themselves, the run has its whole sim time and the verdict ok.
    Until the cut the run is the in-memory run (1e-6 m). The cut is in the records: the physics gave up
    on each of host B's vehicles after one deadline, the launcher heard none of them for at least the
    cut (less the 0.2 s it may take to drain a frame, 0.5 s allowed), each of them called the physics
    lost once. Recovered: each was heard again and, over at least the last REJOINED_S of the run, sent its
    telemetry for every tick (its recorded mode is never -1 there; the first frame after the cut may be
    one queued before it, so the rejoin is read from the record, not from that frame's stamp)."""
    fleet = start_split_fleet(hosts, tmp_path, CASE1, CUT_RUN_S, f"cut{os.getpid()}")
    tlog = fleet.out_a / "fleet.tlog"
    deadline = time.monotonic() + RUN_TIMEOUT_S
    while not (tlog.exists() and tlog.stat().st_size > CUT_AFTER_TLOG_BYTES):
        assert fleet.a.poll() is None and fleet.b.poll() is None, "a launcher ended before the fleet ran"
        assert time.monotonic() < deadline, "the fleet did not start"
        time.sleep(0.1)  # polling a file another process writes, bounded by the deadline
    hosts.cut()
    cut_at = time.monotonic()
    try:
        while time.monotonic() - cut_at < CUT_S:
            assert fleet.a.poll() is None, "host A's launcher ended during the cut"
            time.sleep(0.1)  # the cut's length is the experiment: its wall time, not a wait for an event
    finally:
        hosts.restore()
    metrics, host_b = fleet.wait()
    scenario = load_scenario(CASE1)
    sysid = {v.name: v.sysid for v in scenario.vehicles}
    assert metrics["sim_time_s"] == pytest.approx(CUT_RUN_S, abs=1e-6) and metrics["verdict"] == "ok", metrics["verdict_reasons"]
    silences = {}  # each vehicle's longest silence: the cut's (a loaded machine may add short ones)
    for s in sorted(metrics["silences"], key=lambda s: s["silent_wall_s"]):
        silences[s["process"]] = s
    trajectory = np.load(fleet.out_a / "trajectory.npz")
    names = list(trajectory["vehicle_ids"])
    for name in fleet.here_b:
        assert metrics["lockstep_absences"].get(str(sysid[name]), 0) >= 1, name
        silence = silences[name]
        assert silence["silent_wall_s"] >= CUT_S - 0.5, silence
        assert silence["heard_again_sim_s"] is not None, silence
        unheard = np.flatnonzero(trajectory["mode"][:, names.index(name)] < 0)  # ticks without its fresh telemetry
        assert unheard.size == 0 or trajectory["t_s"][unheard[-1]] < CUT_RUN_S - REJOINED_S, name
        assert host_b["reports"][name]["physics_outages"] == 1, host_b["reports"][name]
    assert host_b["problems"] == [] and host_b["last_tick_seen"]
    until = min(silences[name]["last_heard_sim_s"] for name in fleet.here_b)
    before = trajectory["t_s"] <= until + 1e-9
    memory = in_memory(CASE1, until + 0.5)
    assert before.sum() > 10, "the cut came before the fleet had run"
    assert np.abs(trajectory["position_m"][before] - memory["position_m"][:before.sum()]).max() <= 1e-6
