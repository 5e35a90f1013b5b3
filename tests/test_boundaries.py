"""Package boundaries: controllers (vehicles/) never import the simulator (sim/), nor the other way,
and the packages stand in layers, each importing only those below it.

A controller must work against a real vehicle, so it sees the plant only
through messages; the physics must not know the controllers. The layers,
bottom up (docs/design.md): ``comms`` (messages, wire, buses), ``scenario``
(the schema and everything a process reads from a scenario file), then
``sim``, ``vehicles`` and ``gcs`` side by side, and the launcher ``fleet`` on
top: nothing below it imports it.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parent.parent


def imported_modules(source: str, package_parts: list[str]) -> list[tuple[int, str]]:
    """(line, absolute module name) of every import in ``source``.

    ``package_parts`` is the package the module lives in (e.g. ["vehicles"]),
    used to resolve relative imports. ``from X import Y`` yields X and X.Y (Y
    may be a module). Literal ``importlib.import_module("...")`` and
    ``__import__("...")`` calls count too.
    """
    found: list[tuple[int, str]] = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found.extend((node.lineno, alias.name) for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package_parts[: len(package_parts) - (node.level - 1)]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            found.append((node.lineno, module))
            found.extend((node.lineno, f"{module}.{alias.name}" if module else alias.name) for alias in node.names)
        elif isinstance(node, ast.Call) and node.args and isinstance(node.args[0], ast.Constant):
            func = node.func
            name = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", "")
            if name in ("import_module", "__import__") and isinstance(node.args[0].value, str):
                found.append((node.lineno, node.args[0].value))
    return found


def _is_within(module: str, package: str) -> bool:
    return module == package or module.startswith(package + ".")


def offenders(package: str, forbidden: str) -> list[str]:
    files = sorted((REPO_ROOT / package).rglob("*.py"))
    assert files, f"no .py files under {package}/"
    bad = []
    for path in files:
        rel = path.relative_to(REPO_ROOT)
        for line, module in imported_modules(path.read_text(encoding="utf-8"), list(rel.parts[:-1])):
            if _is_within(module, forbidden):
                bad.append(f"{rel}:{line} imports {module}")
    return bad


LAYERS = {
    "comms": (),
    "scenario": ("comms",),
    "sim": ("comms", "scenario"),
    "vehicles": ("comms", "scenario"),
    "gcs": ("comms", "scenario"),
    "fleet": ("comms", "scenario", "sim", "vehicles", "gcs"),
}
FORBIDDEN = [(package, other) for package, allowed in LAYERS.items() for other in LAYERS
             if other != package and other not in allowed]


@pytest.mark.parametrize(("package", "forbidden"), FORBIDDEN, ids=[f"{p}-does-not-import-{f}" for p, f in FORBIDDEN])
def test_package_imports_only_the_layers_below_it(package, forbidden):
    """No .py file under one package imports a package it may not (directly, relatively or via importlib):
    vehicles/ and sim/ never each other, nothing below the launcher imports fleet/."""
    assert offenders(package, forbidden) == []


def test_the_layer_check_fails_on_a_process_that_imports_the_launcher(tmp_path, monkeypatch):
    """The check is not vacuous: a vehicles/ module importing fleet/ is named as an offender."""
    (tmp_path / "vehicles").mkdir()
    (tmp_path / "vehicles" / "bad.py").write_text("from fleet.up import run_distributed\n", encoding="utf-8")
    monkeypatch.setitem(globals(), "REPO_ROOT", tmp_path)
    assert offenders("vehicles", "fleet") == ["vehicles/bad.py:1 imports fleet.up",
                                              "vehicles/bad.py:1 imports fleet.up.run_distributed"]


def test_boundary_checker_recognises_every_import_form():
    """The checker finds import, from-import, relative and importlib forms, and ignores look-alike names."""
    source = (
        "import sim.usv\n"
        "from sim import physics\n"
        "from .. import sim\n"
        "import importlib\n"
        "importlib.import_module('sim.uav')\n"
        "import simulation\n"
        "from simple import sim_helper\n"
    )
    hits = [(line, m) for line, m in imported_modules(source, ["vehicles", "sub"]) if _is_within(m, "sim")]
    # "from .. import sim" inside vehicles.sub resolves to vehicles.sim (not the sim package), so it is not a hit.
    assert hits == [(1, "sim.usv"), (2, "sim"), (2, "sim.physics"), (5, "sim.uav")]
    assert (3, "vehicles.sim") in imported_modules(source, ["vehicles", "sub"])


def _loaded_heavy_modules(*modules: str, heavy: tuple[str, ...] = ("numba", "llvmlite", "scipy")) -> list[str]:
    """Which of ``heavy`` importing ``modules`` loads, in a fresh interpreter."""
    probe = (f"import sys, {', '.join(modules)}; "
             f"print(' '.join(m for m in {heavy!r} if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", probe], cwd=REPO_ROOT, capture_output=True, text=True,
                         timeout=60, check=True)
    return out.stdout.split()


def test_a_vehicle_process_loads_no_compiler_no_scipy_and_no_numpy():
    """The vehicle program (``python -m vehicles``) imports neither numba nor scipy nor numpy, directly or
    through another module: a vehicle's arithmetic is small enough for plain floats, and numba's start-up (its
    import, its target's registries, which import scipy.linalg) cost each vehicle process about 1.1 s
    of CPU and 120 MiB resident before it computed anything; numpy, which only an impaired link's random
    streams need (comms.link_model loads it when it makes one), cost 0.17 s of CPU and 13 MiB more (importing
    vehicles.process, 0.45 s against 0.28 s)."""
    assert _loaded_heavy_modules("vehicles.process", heavy=("numba", "llvmlite", "scipy", "numpy")) == []


def test_the_gcs_command_line_and_its_mission_process_load_no_numpy():
    """``gcs`` (its parser, every sub-command's arguments) and ``gcs mission start``, the fleet's GCS process,
    import neither numpy nor the simulator: of the gcs tools only ``gcs view`` loads numpy, when it runs
    (gcs.view_command is the viewer's command line without it). Importing gcs.mission took 0.39 s of CPU
    with numpy, 0.22 s without."""
    probe = "import gcs.cli, gcs.mission; gcs.cli.build_parser()"
    out = subprocess.run([sys.executable, "-c", probe + "; import sys; print(' '.join(m for m in "
                          "('numpy', 'numba', 'scipy', 'rerun') if m in sys.modules))"],
                         cwd=REPO_ROOT, capture_output=True, text=True, timeout=60, check=True)
    assert out.stdout.split() == []


def test_the_fleet_command_line_and_the_launcher_load_no_simulator():
    """``fleet`` parsing its arguments and ``fleet up`` (the launcher, which runs the physics as a child)
    import neither numba nor scipy: only the commands that run a fleet in memory load the simulator
    (fleet.run, imported where they run it)."""
    assert _loaded_heavy_modules("fleet.cli", "fleet.commands", "fleet.up") == []


def test_the_fleet_command_line_loads_no_numpy():
    """``fleet`` building its parser (every sub-command's arguments, what ``fleet --help`` does) imports no
    numpy: the verdicts' codes live apart from the judging (fleet.verdicts), and the run folder's writer and
    the study's claims load numpy where they compute. It cost ``fleet --help`` 60 ms of imports."""
    probe = ("import sys, fleet.cli; fleet.cli.build_parser(); "
             "print(' '.join(m for m in ('numpy', 'numba', 'scipy') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", probe], cwd=REPO_ROOT, capture_output=True, text=True, timeout=60,
                         check=True)
    assert out.stdout.split() == []
