"""`gcs view` and `fleet up --view`: the fleet live in rerun, served and read back; its refusals."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest
from helpers import CASE1, ROOT, gcs, run_key_file, start_fleet
from rrd_helpers import latest_at, timed_rows

from comms.ports import free_port
from gcs.report.rerun_recording import write_rerun_recording

BUOY = (7.99, -7.85)
RERUN = Path(sys.executable).with_name("rerun")
F32 = 1e-5  # rerun keeps positions as float32


def start_rerun(*args: str, cwd: Path) -> subprocess.Popen:
    """The rerun CLI in a session of its own: .venv/bin/rerun is a Python script that runs the rerun binary
    as its child, so signals go to the whole group (:func:`signal_rerun`)."""
    return subprocess.Popen([str(RERUN), *args], cwd=cwd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            start_new_session=True)


def signal_rerun(process: subprocess.Popen, sig: int) -> None:
    try:
        os.killpg(process.pid, sig)
    except ProcessLookupError:
        pass


def end_rerun(process: subprocess.Popen | None) -> None:
    """Kill what is left of a rerun CLI started by :func:`start_rerun`, the binary included."""
    if process is not None:
        signal_rerun(process, signal.SIGKILL)
        process.wait()


def shown(rows: list, time_s: float) -> bool:
    """Whether the buoy is among the obstacles drawn at ``time_s``."""
    centres = np.array([p[:2] for p in latest_at(rows, time_s) or []]).reshape(-1, 2)
    return bool(len(centres)) and bool((np.abs(centres - BUOY) < F32).all(axis=1).any())


def interval(rows: list) -> tuple[float, float]:
    """(first time the buoy is drawn, first later time it is not); asserts it comes once and goes once."""
    flags = [shown(rows, t) for t, _ in rows]
    assert flags.count(True) >= 1 and not flags[0], flags
    first = flags.index(True)
    assert True not in flags[first:][flags[first:].index(False):], flags  # never back after it went
    return rows[first][0], rows[first + flags[first:].index(False)][0]


def wait_for_line(path: Path, pattern: str, timeout_s: float) -> re.Match:
    """The first match of ``pattern`` in the file another process writes, within ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        match = re.search(pattern, path.read_text()) if path.exists() else None
        if match:
            return match
        time.sleep(0.1)  # polling a file another process writes, bounded by the deadline
    raise AssertionError(f"no {pattern!r} in {path} within {timeout_s} s")


@pytest.mark.slow
def test_fleet_up_view_serves_the_fleet_and_a_buoy_shows_only_while_in_force(tmp_path):
    """`fleet up --view serve` (lockstep): the web viewer answers over HTTP and `rerun URL --save` reads the
    served stream back. A buoy `gcs obstacle add` puts in and `gcs obstacle remove` takes out is in the
    trajectory with 0 < obstacles_since_s < obstacles_until_s, the run-folder recording draws it exactly
    over that interval, and the live one over its own, which overlaps it (each listener stamps a fence
    change with the newest state it has heard, so the two may differ by their lags)."""
    fleet_id = f"view{os.getpid()}"
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    out = tmp_path / "run"
    launcher = start_fleet(out, fleet_id, endpoint, "--duration", "900", "--view", "serve")
    reader = None
    try:
        log = out / "logs" / "gcs-view.stdout"
        grpc_url = wait_for_line(log, r"gRPC: (rerun\+http://\S+/proxy)", 60.0).group(1)
        web_url = wait_for_line(log, r"web viewer: (http://\S+)", 60.0).group(1)
        reader = start_rerun(grpc_url, "--save", str(tmp_path / "served.rrd"), "--port", str(free_port()),
                             "--bind", "127.0.0.1", cwd=tmp_path)
        with urllib.request.urlopen(web_url, timeout=30) as page:
            assert page.status == 200 and b"rerun" in page.read().lower()
        key = run_key_file(out)
        added = gcs("obstacle", "add", endpoint=endpoint, fleet_id=fleet_id, extra=[str(BUOY[0]), str(BUOY[1])],
                    key_file=key)
        assert added.returncode == 0 and added.stdout.count("MAV_MISSION_ACCEPTED") == 5, added.stdout + added.stderr
        removed = gcs("obstacle", "remove", endpoint=endpoint, fleet_id=fleet_id, extra=["2"], key_file=key)
        assert removed.returncode == 0 and removed.stdout.count("MAV_MISSION_ACCEPTED") == 5, removed.stderr
        launcher.send_signal(signal.SIGINT)  # the run is kept (interrupted); the view stops with it
        _, stderr = launcher.communicate(timeout=120)
        assert launcher.returncode == 130, stderr
        _, reader_err = reader.communicate(timeout=60)  # it saves until the served stream ends
        assert reader.returncode == 0, reader_err
    finally:
        if launcher.poll() is None:
            launcher.kill()
            launcher.wait()
        end_rerun(reader)
    traj = dict(np.load(out / "trajectory.npz"))
    k = int(np.flatnonzero((np.abs(traj["obstacles_xy_m"] - BUOY) < 1e-9).all(axis=1))[0])
    since_s, until_s = traj["obstacles_since_s"][k], traj["obstacles_until_s"][k]
    assert 0.0 < since_s < until_s < traj["t_s"][-1] + 0.01, (since_s, until_s)
    folder = timed_rows(write_rerun_recording(traj, tmp_path / "recording.rrd"), "/world/obstacles",
                        "Points3D:positions")
    assert interval(folder) == pytest.approx((since_s, until_s))
    live_since, live_until = interval(timed_rows(tmp_path / "served.rrd", "/world/obstacles", "Points3D:positions"))
    assert live_since < until_s and since_s < live_until
    states = timed_rows(tmp_path / "served.rrd", "/world/usv4", "Points3D:positions")
    assert states[0][0] == 0.0 and len(states) >= 0.9 * len(traj["t_s"])  # the view started before tick 0


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the display check is Linux's (X11 or Wayland)")
def test_gcs_view_without_a_display_refuses_to_spawn_in_one_line():
    """No DISPLAY or WAYLAND_DISPLAY and no viewer on the port: exit 2, one line naming --spawn and the way out."""
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    done = subprocess.run([sys.executable, "-m", "gcs", "view", CASE1, "--spawn", "--grpc-port", str(free_port()),
                           "--mode", "client", "--connect", f"tcp/127.0.0.1:{free_port()}", "--no-signing"],
                          cwd=ROOT, env=env, capture_output=True, text=True, timeout=60)
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "--spawn: no display" in lines[0] and "--serve" in lines[0], done.stderr


@pytest.mark.filterwarnings("ignore:RRD file has no footer")  # the stand-in viewer saves a stream, footerless
def test_gcs_view_spawn_uses_the_viewer_already_listening(tmp_path):
    """--spawn with a viewer already on --grpc-port (here rerun's own headless server, saving what it gets)
    connects to it instead of starting one: the blueprint and the styles arrive; with no fleet it exits 3."""
    port = free_port()
    viewer = start_rerun("--port", str(port), "--bind", "127.0.0.1", "--save", str(tmp_path / "got.rrd"),
                         cwd=tmp_path)
    try:
        deadline = time.monotonic() + 30.0
        while time.monotonic() < deadline and not _listening(port):
            time.sleep(0.1)  # waiting for the stand-in viewer's port, bounded by the deadline
        view = subprocess.Popen([sys.executable, "-m", "gcs", "view", CASE1, "--spawn", "--grpc-port", str(port),
                                 "--mode", "peer", "--listen", f"tcp/127.0.0.1:{free_port()}", "--no-signing"],
                                cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        assert view.stdout is not None
        first = view.stdout.readline()  # printed once the outputs are open (pytest-timeout bounds the wait)
        assert f"viewer: rerun+http://127.0.0.1:{port}/proxy" in first, first
        view.send_signal(signal.SIGINT)
        _, stderr = view.communicate(timeout=60)
        assert view.returncode == 3 and "nothing heard" in stderr, stderr
        # the hosting server writes its --save file as the stream comes (it needs no Ctrl-C for that, and under
        # load it once ignored two): wait, bounded, until the file holds the blueprint and the styles
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline and not _saved_view(tmp_path / "got.rrd"):
            time.sleep(0.2)
        assert _saved_view(tmp_path / "got.rrd"), "the blueprint and the styles did not reach the viewer"
    finally:
        end_rerun(viewer)


def _saved_view(path: Path) -> bool:
    """Whether ``path`` (a viewer's --save file, maybe still being written) holds the blueprint and usv4's
    trail style."""
    import warnings

    import rerun as rr

    if not path.is_file() or path.stat().st_size == 0:
        return False
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a file still being written has no footer yet
        try:
            reader = rr.chunk.RrdReader(path)
            return bool(reader.blueprints()) and "/world/usv4/trail" in {c.entity_path for c in reader.stream()}
        except (OSError, RuntimeError, ValueError):  # a partly written last message: not there yet
            return False


def _listening(port: int) -> bool:
    import socket

    try:
        socket.create_connection(("127.0.0.1", port), 0.5).close()
        return True
    except OSError:
        return False
