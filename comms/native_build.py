"""Build the compiled twins of :data:`comms.native.NATIVE_MODULES` into build/native/ with mypyc.

    python -m comms.native_build [--if-available]

Nothing is done when the build is current. The compiler's output goes to build/native.log. With
``--if-available`` a machine without mypyc or a C compiler (or a build that fails) gets one line saying
the project runs interpreted, and exit 0: ``make`` builds this way, so the two README commands work
anywhere. A failed build leaves no half-built directory: the new build replaces the old one only whole.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from comms.native import (BUILD_DIR, GROUP_NAME, MANIFEST_NAME, NATIVE_MODULES, ROOT, extension_suffix,
                          source_hashes, source_path, status)

LOG = BUILD_DIR.parent / "native.log"
MYPY_FLAGS = ("--follow-imports=silent", "--ignore-missing-imports")  # check the compiled modules, trust the rest


class NativeBuildError(RuntimeError):
    """The compiled modules could not be built (the reason, and where the log is)."""


def build(build_dir: Path = BUILD_DIR, log_path: Path = LOG) -> bool:
    """Compile the modules into ``build_dir`` unless it is current; True when it built."""
    if status(build_dir, environ={}).active:
        return False
    if importlib.util.find_spec("mypyc") is None:
        raise NativeBuildError("mypyc is not installed (it comes with the native extra: pip install -e '.[native]')")
    hashes = source_hashes()  # taken before compiling: a source edited meanwhile leaves the build stale, not wrong
    build_dir.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=build_dir.parent, prefix="native-") as scratch:
        out = Path(scratch) / "out"
        with open(log_path, "w") as log:
            done = subprocess.run([sys.executable, "-m", "comms.native_build", "--compile-into", str(out)],
                                  cwd=scratch, stdout=log, stderr=subprocess.STDOUT,
                                  env={**os.environ, "PYTHONPATH": str(ROOT)})
        if done.returncode != 0:
            raise NativeBuildError(f"mypyc failed (exit {done.returncode}); its output is in {log_path}")
        (out / MANIFEST_NAME).write_text(json.dumps({"ext_suffix": extension_suffix(), "modules": hashes}, indent=1))
        if build_dir.exists():
            shutil.rmtree(build_dir)
        os.replace(out, build_dir)
    return True


def _compile_into(out: Path) -> None:
    """The build itself, run in a scratch working directory (setuptools reads no pyproject.toml there)."""
    from mypyc.build import mypycify
    from setuptools import setup

    paths = [str(source_path(m)) for m in NATIVE_MODULES]
    extensions = mypycify([*MYPY_FLAGS, *paths], opt_level="3", group_name=GROUP_NAME, target_dir="c")
    setup(name="fleet-native", ext_modules=extensions,
          script_args=["build_ext", "--build-lib", str(out), "--build-temp", "obj"])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m comms.native_build", description=__doc__.splitlines()[0])
    parser.add_argument("--if-available", action="store_true",
                        help="where it cannot be built, say so in one line and exit 0 (the sources run)")
    parser.add_argument("--compile-into", type=Path, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.compile_into is not None:
        _compile_into(args.compile_into)
        return 0
    try:
        if build():
            print(f"compiled {len(NATIVE_MODULES)} modules into {BUILD_DIR.relative_to(ROOT)}/ (mypyc)")
    except NativeBuildError as exc:
        print(f"native build: {exc}; the project runs interpreted", file=sys.stderr)
        return 0 if args.if_available else 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
