"""The compiled twins of the hot modules (comms/native.py): used only when current, and the same run."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from comms import native
from comms.native import MANIFEST_NAME, NATIVE_MODULES, ROOT, extension_suffix, source_hashes, status

RUN_TIMEOUT_S = 240.0  # one short fleet run on a loaded 2-core machine


def _manifest(build_dir: Path, **changes: object) -> Path:
    build_dir.mkdir(parents=True, exist_ok=True)
    manifest = {"ext_suffix": extension_suffix(), "modules": source_hashes(), **changes}
    (build_dir / MANIFEST_NAME).write_text(json.dumps(manifest))
    return build_dir


def test_a_build_that_matches_the_sources_is_used(tmp_path: Path) -> None:
    assert status(_manifest(tmp_path), environ={}) == (True, f"compiled ({len(NATIVE_MODULES)} modules, mypyc)", False)


def test_no_build_runs_the_sources(tmp_path: Path) -> None:
    active, reason, stale = status(tmp_path / "nothing", environ={})
    assert not active and not stale and "no compiled build" in reason


def test_a_changed_source_makes_the_build_stale(tmp_path: Path) -> None:
    hashes = source_hashes()
    hashes["vehicles.node"] = "0" * 64
    active, reason, stale = status(_manifest(tmp_path, modules=hashes), environ={})
    assert not active and stale and "vehicles.node" in reason and "comms.bus" not in reason


def test_a_build_for_another_interpreter_is_not_used(tmp_path: Path) -> None:
    active, reason, stale = status(_manifest(tmp_path, ext_suffix=".cpython-399-elsewhere.so"), environ={})
    assert not active and not stale and "another interpreter" in reason


def test_an_unreadable_manifest_runs_the_sources(tmp_path: Path) -> None:
    tmp_path.joinpath(MANIFEST_NAME).write_text("{not json")
    active, reason, stale = status(tmp_path, environ={})
    assert not active and not stale and "unreadable" in reason


def test_fleet_native_0_runs_the_sources_whatever_is_built(tmp_path: Path) -> None:
    active, reason, stale = status(_manifest(tmp_path), environ={"FLEET_NATIVE": "0"})
    assert not active and not stale and "FLEET_NATIVE=0" in reason


def test_every_compiled_module_has_its_source() -> None:
    assert all(native.source_path(m).is_file() for m in NATIVE_MODULES)
    assert len(set(NATIVE_MODULES)) == len(NATIVE_MODULES)


def _run(scenario: Path, out: Path, links: tuple[str, ...], *, compiled: bool) -> dict[str, np.ndarray]:
    env = {**os.environ, "FLEET_NATIVE": "1" if compiled else "0"}
    probe = subprocess.run([sys.executable, "-c", "import vehicles.node, comms.bus; "
                            "print(vehicles.node.__file__, comms.bus.__file__)"],
                           env=env, cwd=ROOT, capture_output=True, text=True, timeout=RUN_TIMEOUT_S, check=True)
    assert all(f.endswith(".so") == compiled for f in probe.stdout.split()), probe.stdout
    subprocess.run([sys.executable, "-m", "fleet.cli", "run", str(scenario), "--duration", "4", "--out", str(out),
                    "--no-figures", *links], env=env, cwd=ROOT, capture_output=True, timeout=RUN_TIMEOUT_S, check=True)
    with np.load(out / "trajectory.npz") as data:
        return {k: data[k] for k in data.files}


@pytest.mark.slow
@pytest.mark.parametrize("scenario, links", [("scenarios/case1.toml", ()), ("tests/data/six_vessels.toml", ()),
                                             ("scenarios/case1.toml", ("--profile", "radio_9k6"))])
def test_the_compiled_run_is_the_interpreted_run_bit_for_bit(tmp_path: Path, scenario: str,
                                                              links: tuple[str, ...]) -> None:
    if not native.current().active:
        pytest.skip(f"no current compiled build here: {native.current().reason}")
    compiled = _run(ROOT / scenario, tmp_path / "compiled", links, compiled=True)
    interpreted = _run(ROOT / scenario, tmp_path / "interpreted", links, compiled=False)
    assert compiled.keys() == interpreted.keys()
    different = [k for k in compiled
                 if not np.array_equal(compiled[k], interpreted[k], equal_nan=compiled[k].dtype.kind == "f")]
    assert different == []
    assert len(compiled["t_s"]) > 300  # the run did run: 4 s at the recorder's rate
