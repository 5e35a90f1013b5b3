"""Case 1 through impaired links, in memory: what the fleet does under loss, cuts and caps."""

from __future__ import annotations

import dataclasses
import tomllib
from pathlib import Path

import numpy as np
import pytest

from comms.link_plan import STREAM_CLASSES
from fleet.options import RunOptions
from scenario.link_options import LinkSettings, Outage, settings_scenario
from comms.modes import Mode, custom_mode
from fleet.run import run_in_memory
from scenario.schema import load_scenario, parse_scenario
from tests.helpers import CASE1

HOLD = custom_mode("usv", Mode.HOLD)  # the trajectory's mode array holds HEARTBEAT custom_mode numbers
SHORT_S = 20.0


def _run(settings: LinkSettings, duration_s: float, scenario=None, seed: int = 0):
    s = settings_scenario(scenario or load_scenario(CASE1), settings)
    return run_in_memory(s, RunOptions(seed=seed, links=settings), duration_s)


@pytest.fixture(scope="module")
def baseline():
    return run_in_memory(load_scenario(CASE1), RunOptions(), 60.0)


def _case1_with_links(**links) -> dict:
    """scenarios/case1.toml as a dict, its [links] table updated with ``links``."""
    raw = tomllib.loads(Path(CASE1).read_text())
    raw["links"] = {**raw.get("links", {}), **links}
    return raw


def test_a_links_table_that_impairs_no_class_changes_nothing():
    """A [links] table unlike the defaults in every key that is not an impairment (rate window, budget share,
    RADIO_STATUS rate, a profile defined but crossed by no class): every class is still "perfect", so the model
    predicts the run without it, bit for bit, with no link report. (Case 1 takes the default [links]: a table
    of only "perfect" classes would compare a run with itself.)"""
    raw = _case1_with_links(rate_window_s=5.0, budget_share=0.5, radio_status_rate_hz=4.0,
                            profiles=[{"name": "unused", "loss": "bernoulli", "loss_probability": 0.5}])
    retuned = parse_scenario(raw)
    case1 = load_scenario(CASE1)
    for key in ("rate_window_s", "budget_share", "radio_status_rate_hz", "profiles"):
        assert getattr(retuned.links, key) != getattr(case1.links, key), key
    off = run_in_memory(case1, RunOptions(), SHORT_S)
    on = run_in_memory(retuned, RunOptions(), SHORT_S)
    assert "links" not in on.metrics and "link_streams" not in on.metrics
    np.testing.assert_array_equal(on.trajectory["position_m"], off.trajectory["position_m"])
    np.testing.assert_array_equal(on.trajectory["command"], off.trajectory["command"])


FILE_CUT_S, FILE_CUT_LENGTH_S, FILE_RUN_S = 5.0, 2.0, 10.0


def test_an_outage_in_the_scenario_file_changes_the_run_where_and_as_the_model_says():
    """[[links.outages]] cuts every radio link of usv4 for 2 s from t = 5 s. The model says: until the cut
    the links are perfect, so every trajectory equals the run without the table, bit for bit, up to and
    including t = 5 s; then usv4's 100 Hz broadcasts to its 4 peers and theirs to it are cut,
    2 x 4 x 100 x 2 = 1,600 frames, and the GCS's 10 Hz setpoints to it, 20, nothing else lost; usv4 (whose
    one graph neighbour is usv2) holds once
    its neighbour has been silent for neighbour_timeout_s, within a control period either way, until
    the links are back; and from then on the run differs from the uncut one."""
    raw = _case1_with_links(outages=[{"vehicle": "usv4", "start_s": FILE_CUT_S, "duration_s": FILE_CUT_LENGTH_S}])
    cut_scenario = parse_scenario(raw)
    cut = run_in_memory(cut_scenario, RunOptions(), FILE_RUN_S)
    uncut = run_in_memory(load_scenario(CASE1), RunOptions(), FILE_RUN_S)
    t, period = cut.trajectory["t_s"], cut_scenario.time.control_period_s
    before = t <= FILE_CUT_S + 1e-9
    pos, pos_uncut = cut.trajectory["position_m"], uncut.trajectory["position_m"]
    np.testing.assert_array_equal(pos[before], pos_uncut[before])
    assert not np.array_equal(pos[~before], pos_uncut[~before])
    streams = cut.metrics["link_streams"]
    assert streams["neighbour"]["cut"] == 2 * 4 * 100 * FILE_CUT_LENGTH_S
    assert streams["leader"]["cut"] == cut_scenario.leader.setpoint_rate_hz * FILE_CUT_LENGTH_S  # the GCS's to usv4
    assert all(s["lost"] == s["cut"] and s["queue_drops"] == 0 for s in streams.values())  # nothing but the cut
    start, end = _held_interval(cut.trajectory, "usv4")
    timeout_s = cut_scenario.failsafe.neighbour_timeout_s
    assert abs(start - (FILE_CUT_S + timeout_s)) <= period + 1e-9, start
    assert end <= FILE_CUT_S + FILE_CUT_LENGTH_S + period + 1e-9, end
    assert _held_interval(uncut.trajectory, "usv4") is None


def test_lossless_links_through_the_filter_change_nothing():
    """Every class modelled (Bernoulli 0): every frame counted, the run bit-identical to the unmodelled one."""
    off = run_in_memory(load_scenario(CASE1), RunOptions(), SHORT_S)
    on = _run(LinkSettings(loss=0.0, streams=STREAM_CLASSES), SHORT_S)
    np.testing.assert_array_equal(on.trajectory["position_m"], off.trajectory["position_m"])
    assert set(on.metrics["link_streams"]) == {"state", "actuator", "neighbour", "leader"}
    assert all(t["delivered_ratio"] == 1.0 for t in on.metrics["link_streams"].values())


@pytest.fixture(scope="module")
def lossy():
    return _run(LinkSettings(loss=0.2, streams=STREAM_CLASSES), 80.0)


def test_twenty_percent_loss_on_every_link_is_safe_and_keeps_the_formation(lossy):
    m = lossy.metrics
    assert m["collisions"] == 0
    assert m["min_separation_m"] > 4.0 and m["min_obstacle_clearance_m"] > 3.0  # R_lo, R_olo
    assert m["formation_error_after_transient_max_m"] < 6.0  # the Case 1 bound of tests/test_closed_loop.py
    assert m["formation_error_final_max_m"] < 0.3


def test_measured_loss_matches_the_configured_twenty_percent(lossy):
    for stream, t in lossy.metrics["link_streams"].items():
        n = t["sent"]
        four_sigma = 4 * (0.2 * 0.8 / n) ** 0.5  # 0.0045 for the 128,000 neighbour frames, 0.065 for 600 setpoints
        assert abs(t["lost"] / n - 0.2) < four_sigma, stream
        assert t["queue_drops"] == 0 and t["delivered"] + t["lost"] == n


CUT_S, CUT_LENGTH_S = 30.0, 5.0


def _held_interval(traj, name: str) -> tuple[float, float] | None:
    t = traj["t_s"]
    held = t[traj["mode"][:, list(traj["vehicle_ids"]).index(name)] == HOLD]
    return (float(held.min()), float(held.max())) if held.size else None


def test_a_vessel_cut_off_for_five_seconds_holds_within_a_second_and_rejoins(baseline):
    """usv4 (whose one graph neighbour is usv2) loses every radio link for 5 s."""
    run = _run(LinkSettings(outages=(Outage("usv4", CUT_S, CUT_LENGTH_S),)), 60.0)
    traj, base = run.trajectory, baseline.trajectory
    t = traj["t_s"]
    names = list(traj["vehicle_ids"])
    me = names.index("usv4")
    start, end = _held_interval(traj, "usv4")
    assert start - CUT_S <= 1.0 + 1e-9  # hold within 1 s of the cut (measured: 1.00 s, neighbour_timeout_s)
    assert end <= CUT_S + CUT_LENGTH_S + 0.05  # formation again as soon as the links are back
    assert np.all(traj["mode"][(t >= start) & (t <= end), me] == HOLD)
    err, err_base = traj["formation_error_m"], base["formation_error_m"]
    assert abs(err[-1, me] - err_base[-1, me]) < 0.1  # rejoined: where the uncut run is, at 60 s
    window = (t >= CUT_S) & (t <= CUT_S + CUT_LENGTH_S + 10.0)
    for j, name in enumerate(names):
        if j == me:
            continue
        assert _held_interval(traj, name) is None, name  # nobody else holds
        assert err[window, j].max() <= err_base[window, j].max() + 0.1, name  # no worse than uncut
        assert abs(err[-1, j] - err_base[-1, j]) < 0.1, name
    assert run.metrics["collisions"] == 0
    cut = run.metrics["link_streams"]["neighbour"]["cut"]
    assert cut == 2 * 4 * 100 * CUT_LENGTH_S  # usv4's broadcasts to 4 vehicles and theirs to it, 100 Hz, 5 s


def test_a_vehicle_whose_only_neighbour_is_cut_off_holds_too():
    """usv2 cut: usv4, which hears only usv2, has no link left and holds; the others do not."""
    run = _run(LinkSettings(outages=(Outage("usv2", CUT_S, CUT_LENGTH_S),)), 40.0)
    for name in ("usv2", "usv4"):
        start, end = _held_interval(run.trajectory, name)
        assert start - CUT_S <= 1.0 + 1e-9 and end <= CUT_S + CUT_LENGTH_S + 0.05, name
    for name in ("uav", "usv1", "usv3"):
        assert _held_interval(run.trajectory, name) is None, name
    assert run.metrics["collisions"] == 0


def test_the_9k6_radio_profile_stays_safe_and_within_its_cap():
    run = _run(LinkSettings(profile="radio_9k6"), 80.0)
    m = run.metrics
    assert m["collisions"] == 0 and m["min_obstacle_clearance_m"] > 3.0 and m["min_separation_m"] > 4.0
    assert m["formation_error_final_max_m"] < 0.3
    for name, link in m["links"].items():
        assert link["bps_peak"] <= 7680.0, name  # the profile's 7,680 frame bit/s
        assert link["queue_drops"] == 0, name  # the rates were fitted to the cap


def test_senders_fit_their_rate_to_a_cap_instead_of_overflowing_its_queue():
    fitted = _run(LinkSettings(bandwidth_bps=2400.0), SHORT_S)
    s = load_scenario(CASE1)
    unfitted_scenario = s.with_overrides(links=dataclasses.replace(s.links, budget_share=0.0))
    unfitted = _run(LinkSettings(bandwidth_bps=2400.0), SHORT_S, scenario=unfitted_scenario)
    assert fitted.metrics["link_streams"]["neighbour"]["queue_drops"] == 0
    assert unfitted.metrics["link_streams"]["neighbour"]["queue_drops"] > 0
    for link in fitted.metrics["links"].values():
        assert link["bps_peak"] <= 2400.0 and link["bps_mean"] <= 0.8 * 2400.0 + 1e-6
    for link in unfitted.metrics["links"].values():  # saturated: the bucket's bound, rate + depth / window
        assert link["bps_peak"] <= 2400.0 + 2240.0 / link["window_s"]
    assert fitted.metrics["collisions"] == 0
