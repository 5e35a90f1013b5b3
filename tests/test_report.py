"""Tests for gcs.report: the paper figures and the rerun recording of a run folder."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from matplotlib import image as mpimg

from gcs.report.figures import (
    FIGURE_STEMS,
    SHOWN_WORST,
    STACKED_VEHICLES_MAX,
    draw_comparison_figures,
    draw_run_figures,
    figure_names,
    series_panels,
    stride_indices,
    trajectory_legend,
)
from gcs.report.rerun_recording import write_rerun_recording
from rrd_helpers import blueprint_columns, blueprint_value, latest_at, timed_rows

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
UAV_CHANNELS = ("thrust_n", "roll_torque_n_m", "pitch_torque_n_m", "yaw_torque_n_m")
USV_CHANNELS = ("surge_force_n", "yaw_moment_n_m", "", "")


def make_trajectory(n_samples: int = 400, n_usv: int = 4, seed: int = 0,
                    error_scale: float = 1.0) -> dict[str, np.ndarray]:
    """A contract-conforming trajectory: a straight leader path past one obstacle."""
    rng = np.random.default_rng(seed)
    v = n_usv + 1
    t = np.linspace(0.0, 40.0, n_samples)
    leader = np.stack([2.5 * t, np.zeros_like(t)], axis=1)
    angles = np.linspace(0.0, 2.0 * np.pi, n_usv, endpoint=False) + np.pi / 4
    offsets = np.vstack([[0.0, 0.0], 6.0 * np.stack([np.cos(angles), np.sin(angles)], axis=1)])
    start_err = error_scale * rng.uniform(-4.0, 4.0, size=(v, 2))
    error = start_err[None] * np.exp(-t / 6.0)[:, None, None]
    error[:, :, 1] += 3.0 * np.exp(-(((leader[:, 0] - 50.0) / 8.0) ** 2))[:, None]  # swerve at the obstacle
    xy = leader[:, None, :] + offsets[None] + error
    altitude = np.zeros((n_samples, v))
    altitude[:, 0] = 10.0 * (1.0 - np.exp(-t / 4.0))
    velocity = np.gradient(xy, t, axis=0)
    command = np.full((n_samples, v, 4), np.nan)
    command[:, :, 0] = 40.0 * np.gradient(velocity[:, :, 0], t, axis=0) + 20.0
    command[:, :, 1] = 15.0 * np.gradient(velocity[:, :, 1], t, axis=0)
    command[:, 0, 2:] = 0.3 * np.sin(t)[:, None]
    quantized = np.where(np.isnan(command), np.nan, np.round(command / 2.0) * 2.0)
    channels = np.array([UAV_CHANNELS] + [USV_CHANNELS] * n_usv)
    return {
        "t_s": t,
        "vehicle_ids": np.array(["uav"] + [f"usv{i + 1}" for i in range(n_usv)]),
        "vehicle_kinds": np.array(["uav"] + ["usv"] * n_usv),
        "position_m": np.concatenate([xy, altitude[:, :, None]], axis=2),
        "hull_position_m": xy.copy(),
        "yaw_rad": np.arctan2(velocity[:, :, 1], velocity[:, :, 0]),
        "velocity_m_s": velocity,
        "velocity_command_m_s": velocity + 0.3 * np.exp(-t / 3.0)[:, None, None],
        "formation_error_xy_m": error,
        "formation_error_m": np.linalg.norm(error, axis=2),
        "leader_position_m": leader,
        "command": command,
        "command_quantized": quantized,
        "command_channels": channels,
        "altitude_target_m": np.array(10.0),
        "obstacles_xy_m": np.array([[50.0, 3.0]]),
        "obstacle_radius_lower_m": np.array(2.0),
        "obstacle_radius_upper_m": np.array(4.0),
        "collision_radius_lower_m": np.array(1.0),
        "collision_radius_upper_m": np.array(2.0),
    }


@pytest.fixture(scope="module")
def trajectory() -> dict[str, np.ndarray]:
    return make_trajectory()


def assert_valid_pngs(paths: list[Path]) -> None:
    for path in paths:
        assert path.read_bytes()[:8] == PNG_SIGNATURE, path
        pixels = mpimg.imread(path)
        assert pixels.shape[0] >= 300 and pixels.shape[1] >= 300, (path, pixels.shape)
        assert pixels[..., :3].std() > 0.01, f"{path} looks blank"


def test_figure_names_follow_the_paper_numbering() -> None:
    assert figure_names(3)[0] == "fig03_trajectories.png"
    assert figure_names(10)[-1] == "fig16_error_lateral.png"
    assert len(FIGURE_STEMS) == 7


def test_draw_run_figures_writes_seven_pngs(tmp_path: Path, trajectory: dict[str, np.ndarray]) -> None:
    paths = draw_run_figures(trajectory, tmp_path, first_figure_number=3)
    assert [p.name for p in paths] == figure_names(3)
    assert sorted(p.name for p in tmp_path.iterdir()) == figure_names(3)
    assert_valid_pngs(paths)


def test_drawing_reports_its_progress_figure_by_figure(tmp_path: Path, trajectory: dict[str, np.ndarray]) -> None:
    calls: list[tuple[int, int]] = []
    paths = draw_run_figures(trajectory, tmp_path, progress=lambda done, total: calls.append((done, total)))
    assert calls == [(k, len(FIGURE_STEMS)) for k in range(1, len(paths) + 1)] and len(paths) == len(FIGURE_STEMS)


def test_draw_run_figures_from_npz_numbered_for_case2(tmp_path: Path, trajectory: dict[str, np.ndarray]) -> None:
    np.savez_compressed(tmp_path / "trajectory.npz", **trajectory)
    with np.load(tmp_path / "trajectory.npz") as npz:
        paths = draw_run_figures(npz, tmp_path / "figs", first_figure_number=10)
    assert [p.name for p in paths] == figure_names(10)
    assert paths[0].name == "fig10_trajectories.png" and paths[-1].name == "fig16_error_lateral.png"
    assert all(p.is_file() for p in paths)


def test_draw_comparison_figures_writes_fig10_to_fig16(tmp_path: Path, trajectory: dict[str, np.ndarray]) -> None:
    runs = {"proposed": trajectory, "baseline": make_trajectory(n_samples=300, seed=1, error_scale=2.0)}
    paths = draw_comparison_figures(runs, tmp_path)
    assert [p.name for p in paths] == [f"fig{n}_{stem}.png" for n, stem in zip(range(10, 17), FIGURE_STEMS)]
    assert sorted(p.name for p in tmp_path.iterdir()) == figure_names(10)
    assert_valid_pngs(paths)


def test_comparison_rejects_runs_with_different_vehicles(tmp_path: Path,
                                                          trajectory: dict[str, np.ndarray]) -> None:
    with pytest.raises(ValueError, match="same vehicles"):
        draw_comparison_figures({"a": trajectory, "b": make_trajectory(n_usv=2)}, tmp_path)


@pytest.mark.parametrize("missing", ["command_quantized", "obstacles_xy_m", "t_s"])
def test_missing_array_is_named(tmp_path: Path, trajectory: dict[str, np.ndarray], missing: str) -> None:
    broken = {k: v for k, v in trajectory.items() if k != missing}
    with pytest.raises(KeyError, match=missing):
        draw_run_figures(broken, tmp_path)
    with pytest.raises(KeyError, match=missing):
        write_rerun_recording(broken, tmp_path / "recording.rrd")
    assert not any(tmp_path.iterdir())


def test_badly_shaped_array_is_named(tmp_path: Path, trajectory: dict[str, np.ndarray]) -> None:
    broken = dict(trajectory, velocity_m_s=trajectory["velocity_m_s"][:-1])
    with pytest.raises(ValueError, match="velocity_m_s"):
        draw_run_figures(broken, tmp_path)


def test_a_small_fleet_gets_a_panel_per_vehicle(trajectory: dict[str, np.ndarray]) -> None:
    panels = series_panels({"": trajectory})
    assert [p.members for p in panels] == [(v,) for v in range(5)] and not any(p.fleet for p in panels)


def test_a_large_fleet_gets_its_kinds_and_its_worst_vehicles(tmp_path: Path) -> None:
    """Past STACKED_VEHICLES_MAX vehicles: a band per kind, then the vehicles of the largest final error,
    worst first (a vehicle with no error, NaN, first of all); the figures stay the height of a small fleet's."""
    large = make_trajectory(n_samples=120, n_usv=39)
    final = large["formation_error_xy_m"][-1]
    final[:] = 0.01
    final[7] = (3.0, 4.0)  # 5 m
    final[20] = (0.0, 2.0)
    final[33, 0] = np.nan
    panels = series_panels({"": large})
    assert [p.fleet for p in panels] == [True, True] + [False] * SHOWN_WORST
    assert panels[0].members == (0,) and panels[1].members == tuple(range(1, 40))
    assert [p.members[0] for p in panels[2:5]] == [33, 7, 20]
    assert panels[3].title.startswith("usv7: final formation error 5.00 m (the worst 2 of 40)")
    small = make_trajectory(n_samples=120, n_usv=STACKED_VEHICLES_MAX - 1)
    heights = {}
    for name, traj in (("large", large), ("small", small)):
        paths = draw_run_figures(traj, tmp_path / name)
        assert_valid_pngs(paths)
        heights[name] = mpimg.imread(paths[1]).shape[0]
    assert heights["large"] < heights["small"]


def test_a_large_fleets_trajectories_are_told_apart_by_kind_not_by_vehicle() -> None:
    """Past STACKED_VEHICLES_MAX vehicles the trajectory figure's legend names each kind with its count (no
    entry a vehicle, no snapshots); a small fleet keeps an entry a vehicle and its formation snapshots."""
    large = make_trajectory(n_samples=120, n_usv=39)
    labels = [h.get_label() for h in trajectory_legend({"": large})]
    assert labels[:2] == ["1 UAV", "39 USVs"]
    assert "formation snapshot" not in labels and not any(label.startswith("usv") for label in labels)
    assert {"leader", "start", "end", "obstacle"} <= set(labels)
    small = make_trajectory(n_samples=120, n_usv=STACKED_VEHICLES_MAX - 1)
    labels = [h.get_label() for h in trajectory_legend({"": small})]
    assert labels[:STACKED_VEHICLES_MAX] == [str(v) for v in small["vehicle_ids"]]
    assert "formation snapshot" in labels


def test_stride_downsampling_keeps_raw_samples() -> None:
    idx = stride_indices(10_000, 2000)
    assert len(idx) <= 2001 and idx[0] == 0 and idx[-1] == 9999
    assert len(set(np.diff(idx[:-1]))) == 1
    np.testing.assert_array_equal(stride_indices(5, 2000), np.arange(5))


def test_write_rerun_recording(tmp_path: Path, trajectory: dict[str, np.ndarray]) -> None:
    import rerun as rr

    path = write_rerun_recording(trajectory, tmp_path / "recording.rrd")
    assert path == tmp_path / "recording.rrd"
    assert path.stat().st_size > 10_000
    chunks = list(rr.chunk.RrdReader(path).stream())
    entities = {chunk.entity_path for chunk in chunks}
    for expected in ("/world/uav", "/world/usv1/trail", "/world/usv1/target", "/world/obstacles",
                     "/world/obstacles/r_olo", "/world/obstacles/r_ohi", "/world/leader", "/world/leader/trail",
                     "/plots/formation_error/usv4", "/plots/velocity/usv2/measured", "/plots/velocity/usv2/command",
                     "/plots/command/uav/thrust_n/quantized", "/plots/command/usv1/surge_force_n/command"):
        assert expected in entities, sorted(entities)
    uav_rows = [c for c in chunks if c.entity_path == "/world/uav" and not c.is_static]
    assert all(c.timeline_names == ["sim_time"] for c in uav_rows)
    assert sum(c.num_rows for c in uav_rows) == len(trajectory["t_s"])
    usv1_channels = {e.split("/")[4] for e in entities if e.startswith("/plots/command/usv1/")}
    assert usv1_channels == {"surge_force_n", "yaw_moment_n_m"}  # NaN-padded channels are skipped


def test_targets_are_the_leader_plus_the_offsets(tmp_path: Path, trajectory: dict[str, np.ndarray]) -> None:
    """world/<v>/target is p - e = p_L + h_i: for the synthetic trajectory, the leader plus the offset it
    was built from (float32 on the wire of rerun: 1e-4 m at 100 m)."""
    path = write_rerun_recording(trajectory, tmp_path / "recording.rrd")
    rows = timed_rows(path, "/world/usv2/target", "Points3D:positions")
    assert len(rows) == len(trajectory["t_s"])
    offset = 6.0 * np.array([np.cos(np.pi / 2 + np.pi / 4), np.sin(np.pi / 2 + np.pi / 4)])
    for k in (0, 200, 399):
        expected = trajectory["leader_position_m"][k] + offset
        np.testing.assert_allclose(rows[k][1][0][:2], expected, atol=1e-4)
        assert rows[k][1][0][2] == 0.0


def test_obstacles_appear_and_disappear_at_their_sim_times(tmp_path: Path,
                                                           trajectory: dict[str, np.ndarray]) -> None:
    """An obstacle in force from 10 s to 25 s is drawn only then, with both its rings; the one in force
    throughout is drawn throughout (latest-at of the .rrd read back, as the viewer shows it)."""
    timed = dict(trajectory, obstacles_xy_m=np.array([[50.0, 3.0], [20.0, -4.0]]),
                 obstacles_since_s=np.array([0.0, 10.0]), obstacles_until_s=np.array([np.inf, 25.0]))
    path = write_rerun_recording(timed, tmp_path / "recording.rrd")
    centres = timed_rows(path, "/world/obstacles", "Points3D:positions")
    rings = timed_rows(path, "/world/obstacles/r_olo", "LineStrips3D:strips")
    assert [t for t, _ in centres] == [0.0, 10.0, 25.0] == [t for t, _ in rings]
    for time_s, expected in ((0.0, [[50.0, 3.0]]), (9.99, [[50.0, 3.0]]), (10.0, [[50.0, 3.0], [20.0, -4.0]]),
                             (24.99, [[50.0, 3.0], [20.0, -4.0]]), (25.0, [[50.0, 3.0]]), (40.0, [[50.0, 3.0]])):
        shown = latest_at(centres, time_s)
        assert [p[:2] for p in shown] == expected, time_s
        assert len(latest_at(rings, time_s)) == len(expected), time_s
    radius = np.linalg.norm(np.array(latest_at(rings, 12.0)[1])[:, :2] - [20.0, -4.0], axis=1)
    np.testing.assert_allclose(radius, 2.0, atol=1e-5)  # R_olo of the trajectory, float32 points


def test_obstacles_with_radii_of_their_own_are_drawn_with_them(tmp_path: Path,
                                                               trajectory: dict[str, np.ndarray]) -> None:
    """Per-obstacle R_olo and R_ohi arrays, when the trajectory has them, size each obstacle's circles; a
    badly sized one is named."""
    own = dict(trajectory, obstacles_xy_m=np.array([[50.0, 3.0], [20.0, -4.0]]),
               obstacles_radius_lower_m=np.array([2.0, 1.5]), obstacles_radius_upper_m=np.array([4.0, 2.5]))
    path = write_rerun_recording(own, tmp_path / "recording.rrd")
    for entity, expected in (("/world/obstacles/r_olo", (2.0, 1.5)), ("/world/obstacles/r_ohi", (4.0, 2.5))):
        strips = latest_at(timed_rows(path, entity, "LineStrips3D:strips"), 0.0)
        for strip, centre, radius in zip(strips, own["obstacles_xy_m"], expected):
            np.testing.assert_allclose(np.linalg.norm(np.array(strip)[:, :2] - centre, axis=1), radius, atol=1e-5)
    with pytest.raises(ValueError, match="obstacles_radius_upper_m"):
        write_rerun_recording(dict(own, obstacles_radius_upper_m=np.array([4.0])), tmp_path / "bad.rrd")
    assert not (tmp_path / "bad.rrd").exists()


def test_recording_opens_on_the_top_view_beside_the_time_series(tmp_path: Path,
                                                                trajectory: dict[str, np.ndarray]) -> None:
    """The .rrd carries its blueprint: a 3D view whose eye looks straight down (north up) and shows each
    trail's history up to the cursor, and time series views."""
    path = write_rerun_recording(trajectory, tmp_path / "recording.rrd")
    columns = blueprint_columns(path)
    eyes = [e for e, cols in columns.items() if e.endswith("/EyeControls3D")]
    assert len(eyes) == 1
    eye = np.array(blueprint_value(path, "/EyeControls3D", "EyeControls3D:position")).ravel()
    target = np.array(blueprint_value(path, "/EyeControls3D", "EyeControls3D:look_target")).ravel()
    up = np.array(blueprint_value(path, "/EyeControls3D", "EyeControls3D:eye_up")).ravel()
    assert eye[:2] == pytest.approx(target[:2]) and eye[2] > 100.0 and target[2] == 0.0  # the scene spans 100 m
    assert up.tolist() == [0.0, 1.0, 0.0]
    trails = {e for e, cols in columns.items() if "VisibleTimeRanges:ranges" in cols}
    assert {e.split("/overrides")[1] for e in trails} == {
        f"/world/{v}/trail/visualizers" for v in [*trajectory["vehicle_ids"], "leader"]}
    kinds = [e for e, cols in columns.items() if "ViewBlueprint:class_identifier" in cols]
    assert len(kinds) == 1 + 1 + 2 * len(trajectory["vehicle_ids"])  # top view, errors, velocity and commands


def test_rerun_recording_grows_with_samples(tmp_path: Path) -> None:
    small = write_rerun_recording(make_trajectory(n_samples=200), tmp_path / "small.rrd")
    large = write_rerun_recording(make_trajectory(n_samples=2000), tmp_path / "large.rrd")
    assert large.stat().st_size > 2 * small.stat().st_size
