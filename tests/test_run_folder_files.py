"""How the run folder's files are written (fleet/output.py): trajectory.npz is what numpy.load reads back
exactly, and a write that fails leaves the previous file and no temporary one; the files take the umask's
permissions like any other the run writes."""

from __future__ import annotations

import os
import stat

import numpy as np
import pytest

from fleet.output import write_json_atomic, write_trajectory


def _arrays() -> dict[str, np.ndarray]:
    rng = np.random.default_rng(3)
    values = rng.normal(size=(50, 4, 3))
    values[3, 1] = np.nan
    mode = rng.integers(-1, 3, size=(50, 4)).astype(np.int16)
    return {"t_s": np.arange(50) * 0.01, "position_m": values, "mode": mode,
            "vehicle_ids": np.array(["uav", "usv1", "usv2", "usv3"]), "obstacle_radius_lower_m": np.array(2.0)}


def test_the_trajectory_reads_back_array_for_array_and_the_same_bytes_each_time(tmp_path):
    arrays = _arrays()
    first, second = write_trajectory(tmp_path / "a.npz", arrays), write_trajectory(tmp_path / "b.npz", arrays)
    with np.load(first) as back:
        assert list(back.keys()) == list(arrays)
        for name, values in arrays.items():
            assert back[name].dtype == values.dtype and back[name].shape == values.shape, name
            assert back[name].tobytes() == values.tobytes(), name
    assert first.read_bytes() == second.read_bytes()  # no time stamp in the zip: a run's bytes are its arrays'


def test_a_failed_trajectory_write_keeps_the_previous_file_and_leaves_no_temporary(tmp_path):
    path = write_trajectory(tmp_path / "trajectory.npz", _arrays())
    before = path.read_bytes()
    with pytest.raises(ValueError):
        write_trajectory(path, {**_arrays(), "broken": np.array([object()])})  # pickled objects are refused
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["trajectory.npz"]


def test_the_files_take_the_umask_permissions(tmp_path):
    old = os.umask(0o022)
    try:
        npz = write_trajectory(tmp_path / "trajectory.npz", _arrays())
        metrics = write_json_atomic(tmp_path / "metrics.json", {"verdict": "ok"})
    finally:
        os.umask(old)
    for path in (npz, metrics):
        assert stat.S_IMODE(path.stat().st_mode) == 0o644, path
