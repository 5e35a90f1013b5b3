"""Write a run folder: metrics.json (atomically), trajectory.npz, figures, .rrd."""

from __future__ import annotations

import json
import os
import tempfile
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


def write_json_atomic(path: Path, data: Mapping[str, Any]) -> Path:
    """Write JSON to a temporary file in the same folder, then rename it into place."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            json.dump(data, fh, indent=2, sort_keys=False)
            fh.write("\n")
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def write_trajectory(path: Path, trajectory: Mapping[str, np.ndarray]) -> Path:
    import numpy as np  # here: `fleet --help` and the commands that write no trajectory need no numpy

    np.savez_compressed(path, **trajectory)
    return path


def write_pictures(out_dir: Path, trajectory: Mapping[str, np.ndarray], first_figure_number: int) -> list[Path]:
    """The paper's seven figures for this run and its rerun recording."""
    from gcs.report.figures import draw_run_figures
    from gcs.report.rerun_recording import write_rerun_recording

    figures = draw_run_figures(trajectory, out_dir, first_figure_number)
    return [*figures, write_rerun_recording(trajectory, out_dir / "recording.rrd")]
