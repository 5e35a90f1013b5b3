"""In memory, a position report reaches the sender's graph listeners and the peers it can matter to
(fleet.neighbourhood), and the run is the full-delivery run bit for bit."""

from __future__ import annotations

import pytest

from comms.bus import MemoryBus
from comms.messages import PositionBroadcast
from fleet import run as fleet_run
from fleet.options import RunOptions
from fleet.build import vehicle_for
from fleet.neighbourhood import Neighbourhood
from fleet.run import run_in_memory
from scenario.generate import FleetSpec, generate
from scenario.schema import load_scenario


@pytest.fixture(scope="module")
def line_fleet(tmp_path_factory):
    """1 UAV and 16 USVs on a chain in a line formation, 10 m apart: most pairs beyond R_hi + margin."""
    path = tmp_path_factory.mktemp("hood") / "line16.toml"
    path.write_text(generate(FleetSpec(usvs=16, graph="chain", formation="line", obstacles=2, seed=1)).text)
    return load_scenario(path)


def test_an_owned_subscription_hears_only_when_named_and_an_unowned_one_always():
    bus = MemoryBus(audience=lambda key, msg: {2} if key.endswith("position") else None)
    a, b, anyone = bus.subscribe("fleet/x/*/position", 2), bus.subscribe("fleet/x/*/position", 3), \
        bus.subscribe("fleet/x/*/position")
    report = PositionBroadcast(4, 0.0, 1.0, 2.0, 0.0, 0.0, 0.0)
    bus.publish("fleet/x/4/position", report)
    assert (a.drain(), b.drain(), anyone.drain()) == ([report], [], [report])


def test_the_narrowed_run_is_the_full_delivery_run_bit_for_bit(line_fleet, monkeypatch):
    narrowed = run_in_memory(line_fleet, RunOptions(), duration_s=6.0).trajectory
    monkeypatch.setattr(fleet_run, "_neighbourhood", lambda s, vehicles: None)
    full = run_in_memory(line_fleet, RunOptions(), duration_s=6.0).trajectory
    assert narrowed.keys() == full.keys()
    for key in full:
        assert narrowed[key].dtype == full[key].dtype and narrowed[key].tobytes() == full[key].tobytes(), key


def _report(sysid: int, x_m: float, vx_m_s: float = 0.0) -> PositionBroadcast:
    return PositionBroadcast(sysid, 0.0, x_m, 0.0, 0.0, vx_m_s, 0.0)


def test_a_far_peer_gets_no_report_a_near_one_and_the_graph_listeners_do(line_fleet):
    nodes = [vehicle_for(line_fleet, v.name, RunOptions()) for v in line_fleet.vehicles]
    hood = Neighbourhood(nodes, margin_m=1.0)
    usvs = [n.sysid for n in nodes if n.kind == "usv"]
    for k, sysid in enumerate(n.sysid for n in nodes):
        hood.audience("k", _report(sysid, 100.0 * k))  # everyone 100 m apart
    sender = usvs[5]
    hood.audience("k", _report(usvs[6], 100.0 * 6 + 8.5))  # within R_hi + 1 m (8 m + 1 m) of the sender
    hood.begin_tick()
    owners = hood.audience("k", _report(sender, 100.0 * 6))
    listeners = {n.sysid for n in nodes if sender in n.guidance.neighbour_ids}
    assert usvs[6] in owners and listeners <= owners
    assert not owners - listeners - {usvs[6]}


def test_a_peer_holding_an_old_report_gets_the_new_one_once_it_could_reach_it(line_fleet):
    """A ghost: usv b holds a report of a from when they were close; a leaves, b later sails to where a was."""
    nodes = [vehicle_for(line_fleet, v.name, RunOptions()) for v in line_fleet.vehicles]
    hood = Neighbourhood(nodes, margin_m=1.0)
    usvs = [n.sysid for n in nodes if n.kind == "usv"]
    a, b = usvs[0], usvs[10]  # not graph neighbours on the chain
    assert a not in nodes[[n.sysid for n in nodes].index(b)].guidance.neighbour_ids
    place = {s: 1000.0 + 100.0 * k for k, s in enumerate(n.sysid for n in nodes)}
    place[a], place[b] = 0.0, 5.0
    for sysid, x in place.items():
        hood.audience("k", _report(sysid, x))
    hood.begin_tick()
    assert b in hood.audience("k", _report(a, 0.0, vx_m_s=2.0))  # close: b hears a, moving at 2 m/s
    hood.audience("k", _report(b, 40.0))
    hood.begin_tick()
    assert b not in hood.audience("k", _report(a, 500.0))  # 40 m from a's old report: beyond 8 + 2 * 1 + 1 m
    hood.audience("k", _report(b, 10.5))
    hood.begin_tick()
    assert b in hood.audience("k", _report(a, 500.0))  # within it again: b takes a's new report
    hood.begin_tick()
    assert b not in hood.audience("k", _report(a, 500.0))  # and now holds where a really is
