"""Write a run folder: metrics.json (atomically), trajectory.npz, figures, .rrd."""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from scenario.errors import FleetError

if TYPE_CHECKING:
    import numpy as np


def prepare_folder(out_dir: Path) -> Path:
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise FleetError(f"cannot create output folder {out_dir}: {exc.strerror}") from None
    return out_dir


def _beside(path: Path) -> Path:
    """The temporary file a writer fills before renaming it to ``path``: in the same folder, named by this
    process, created with the umask's permissions as the file it becomes (mkstemp's are 0600)."""
    return path.with_name(f".{path.name}.{os.getpid()}.tmp")


def write_json_atomic(path: Path, data: Mapping[str, Any]) -> Path:
    """Write JSON to a temporary file in the same folder, then rename it into place."""
    tmp = _beside(path)
    try:
        with open(tmp, "w", encoding="utf-8") as fh:
            json.dump(data, fh, indent=2, sort_keys=False)
            fh.write("\n")
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


# zlib's fastest level: a 63-vehicle 80 s trajectory (98 MB of arrays) took 1.5 s to write at it against
# 4.9 s at numpy's savez_compressed's default, for a file 5 % larger (50.5 MB against 48.1 MB)
TRAJECTORY_COMPRESSLEVEL = 1


def write_trajectory(path: Path, trajectory: Mapping[str, np.ndarray]) -> Path:
    """``trajectory`` as an .npz (what numpy.load reads: a zip of .npy files, deflated), written to a temporary
    file in the same folder and renamed into place, so that an interrupted write leaves no partial file."""
    import zipfile

    import numpy as np  # here: `fleet --help` and the commands that write no trajectory need no numpy

    tmp = _beside(path)
    try:
        with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=TRAJECTORY_COMPRESSLEVEL) as zf:
            for name, values in trajectory.items():
                with zf.open(f"{name}.npy", "w", force_zip64=True) as member:
                    np.lib.format.write_array(member, np.asanyarray(values), allow_pickle=False)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def write_pictures(out_dir: Path, trajectory: Mapping[str, np.ndarray], first_figure_number: int) -> list[Path]:
    """The paper's seven figures for this run and its rerun recording, with a progress bar over the eight
    files (a large fleet's take seconds)."""
    from fleet.progress import ProgressBar
    from gcs.report.figures import FIGURE_STEMS, draw_run_figures
    from gcs.report.rerun_recording import write_rerun_recording

    files = len(FIGURE_STEMS) + 1
    with ProgressBar("figures", unit="file") as bar:
        figures = draw_run_figures(trajectory, out_dir, first_figure_number,
                                   progress=lambda done, _figures: bar.update(done, files))
        recording = write_rerun_recording(trajectory, out_dir / "recording.rrd")
        bar.update(files, files)
    return [*figures, recording]
