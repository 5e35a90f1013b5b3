"""The compiled twins of the hot modules: mypyc builds them from the same sources into build/native/.

``make`` builds them (``python -m comms.native_build``; it needs a C compiler and mypyc, the ``native``
extra). Each package that has some (comms, fleet, gcs, sim, vehicles) calls :func:`activate` from its
``__init__``: when the build is current (every module below hashes as it did when it was compiled, for
this interpreter), build/native/<package> goes ahead of the sources on the package's ``__path__`` and
its compiled modules are imported instead. Otherwise the sources run interpreted, exactly as without a build,
and a stale build says so once (a RuntimeWarning). ``FLEET_NATIVE=0`` runs the sources whatever is built.

The compiled modules compute the same floats as the sources (C doubles and the same libm, in the same
order): tests/test_native.py holds a run of each to the other bit for bit. The list is the loop of an
in-memory run (a vehicle process, the physics and the GCS use theirs too); a module goes in only if
mypy checks it clean, and not one whose globals a test replaces (a compiled module calls its own
functions directly).
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
import sysconfig
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import NamedTuple

NATIVE_MODULES = (
    "comms.bus",
    "comms.frames",
    "comms.link_model",
    "comms.link_plan",
    "comms.mavlink_frames",
    "comms.quantizer",
    "comms.schedule",
    "fleet.neighbourhood",
    "fleet.tick",
    "gcs.leader",
    "gcs.recorder",
    "sim.disturbances",
    "sim.physics",
    "vehicles.altitude",
    "vehicles.attitude",
    "vehicles.command_filter",
    "vehicles.formation",
    "vehicles.hand_point",
    "vehicles.node",
    "vehicles.observer",
    "vehicles.potential_field",
    "vehicles.rbf",
    "vehicles.sliding_mode",
    "vehicles.uav_autopilot",
    "vehicles.uav_predictor",
    "vehicles.usv_controller",
    "vehicles.velocity_loop",
)
ROOT = Path(__file__).resolve().parent.parent
BUILD_DIR = ROOT / "build" / "native"
MANIFEST_NAME = "manifest.json"
DISABLE_ENV = "FLEET_NATIVE"
GROUP_NAME = "fleet_native"  # mypyc's shared library of the modules: fleet_native__mypyc, in BUILD_DIR


class NativeStatus(NamedTuple):
    active: bool
    reason: str  # what runs, and why: shown by benchmarks/harness.py and in the warning
    stale: bool = False  # a build is there but its sources changed since (warned of once)


def source_path(module: str, root: Path = ROOT) -> Path:
    return root.joinpath(*module.split(".")).with_suffix(".py")


def source_hashes(root: Path = ROOT) -> dict[str, str | None]:
    """sha256 of each compiled module's source (None for one that cannot be read)."""
    hashes: dict[str, str | None] = {}
    for module in NATIVE_MODULES:
        try:
            hashes[module] = hashlib.sha256(source_path(module, root).read_bytes()).hexdigest()
        except OSError:
            hashes[module] = None
    return hashes


def extension_suffix() -> str:
    """The interpreter's extension-module suffix: a build is for one interpreter and platform."""
    return str(sysconfig.get_config_var("EXT_SUFFIX") or "")


def status(build_dir: Path = BUILD_DIR, root: Path = ROOT, environ: Mapping[str, str] = os.environ) -> NativeStatus:
    """Whether the compiled modules in ``build_dir`` can stand in for the sources under ``root``."""
    if environ.get(DISABLE_ENV) == "0":
        return NativeStatus(False, f"interpreted ({DISABLE_ENV}=0)")
    manifest = build_dir / MANIFEST_NAME
    try:
        built = json.loads(manifest.read_text())
    except FileNotFoundError:
        return NativeStatus(False, "interpreted (no compiled build: make builds one)")
    except (OSError, ValueError) as exc:
        return NativeStatus(False, f"interpreted (unreadable {manifest}: {exc})")
    if not isinstance(built, dict) or built.get("ext_suffix") != extension_suffix():
        return NativeStatus(False, f"interpreted (the build in {build_dir} is for another interpreter)")
    modules = built.get("modules") if isinstance(built.get("modules"), dict) else {}
    stale = sorted(m for m, h in source_hashes(root).items() if h is None or modules.get(m) != h)
    if stale:
        return NativeStatus(False, f"interpreted (stale build: {', '.join(stale)} changed since it was compiled; "
                                   f"make compiles it again)", stale=True)
    return NativeStatus(True, f"compiled ({len(NATIVE_MODULES)} modules, mypyc)")


_current: NativeStatus | None = None


def current() -> NativeStatus:
    """This process's :func:`status`, worked out once."""
    global _current
    if _current is None:
        _current = status()
        if _current.active and str(BUILD_DIR) not in sys.path:
            sys.path.append(str(BUILD_DIR))  # where the compiled modules find their shared library
        elif _current.stale:
            warnings.warn(f"the compiled modules are not used: {_current.reason}", RuntimeWarning, stacklevel=3)
    return _current


def activate(package: str, path: list[str]) -> None:
    """Put ``package``'s compiled modules ahead of its sources on its ``__path__`` when the build is current."""
    if current().active:
        path.insert(0, str(BUILD_DIR / package))
