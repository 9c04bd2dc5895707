"""Builds the gen-dataset Python package: the reader (pure Python), and with Rust the native
module gen_dataset._native (gen_dataset.label) and the ``gen-dataset`` command.

The metadata is in pyproject.toml; this file holds what a declaration cannot say (issue 40):

- With ``cargo`` on PATH the two Rust parts are built (``cargo --release``, in the repository's
  target/ so they reuse what ``cargo build --release`` compiled) and a failure fails the install.
  Without cargo, or with ``GEN_DATASET_NO_RUST=1``, the reader alone is installed.
- Either way one line says so on the console, also under pip, which hides a build's output
  unless ``-v`` is given or the build fails: the line goes to the stderr of the process that
  started the build (pip, ``python -m build``, uv) when that is not already ours and is a
  terminal, a pipe or a file opened for appending (else to /dev/tty when there is one).
- The ``build/`` folder is emptied before each build, so a module compiled by an earlier build
  never ships in a wheel built without Rust.

scripts/build-wheel.sh makes the wheel a PyPI user installs (manylinux, stripped).
"""

import os
import shutil
import stat
import sys
from pathlib import Path

from setuptools import setup
from setuptools.command.build import build

HERE = Path(__file__).resolve().parent
ROOT_MANIFEST = HERE.parent / "Cargo.toml"   # the gen-dataset crate (the binary)
NATIVE_MANIFEST = HERE / "native" / "Cargo.toml"


def say(message):
    """Prints ``gen-dataset: message`` where the person installing sees it (see the docstring)."""
    line = f"gen-dataset: {message}\n"
    sys.stderr.write(line)
    sys.stderr.flush()
    parent = os.getppid()
    for path in (f"/proc/{parent}/fd/2", "/dev/tty"):
        try:
            st = os.stat(path)
            if os.path.samestat(st, os.fstat(sys.stderr.fileno())):
                return   # the same file as ours: already shown
            if stat.S_ISREG(st.st_mode) and not parent_appends(parent):
                continue   # a log file written at the parent's own offset: ours would clash
            with open(path, "a") as out:
                out.write(line)
            return
        except OSError:
            continue


def parent_appends(pid):
    """Whether the parent's stderr was opened for appending (``2>>log``): then lines written
    through another opening land after its own, never over them."""
    try:
        for entry in Path(f"/proc/{pid}/fdinfo/2").read_text().splitlines():
            if entry.startswith("flags:"):
                return bool(int(entry.split()[1], 8) & os.O_APPEND)
    except (OSError, ValueError):
        pass
    return False


def rust_parts():
    """The Rust extension and binary to build, or [] with the reason said on the console."""
    if os.environ.get("GEN_DATASET_NO_RUST") == "1":
        return [], "GEN_DATASET_NO_RUST=1"
    if shutil.which("cargo") is None:
        return [], "no cargo on PATH"
    if not ROOT_MANIFEST.is_file() or not NATIVE_MANIFEST.is_file():
        return [], f"no Rust sources beside {HERE} (python/ was copied out of the repository)"
    from setuptools_rust import Binding, RustBin, RustExtension, Strip

    return [
        RustExtension("gen_dataset._native", str(NATIVE_MANIFEST), binding=Binding.PyO3,
                      py_limited_api=True, strip=Strip.All),
        RustBin("gen-dataset", str(ROOT_MANIFEST), args=["--bin", "gen-dataset"],
                strip=Strip.All),
    ], None


class CleanBuild(build):
    """``build`` that first empties the build folder (no stale ``_native`` in a new wheel)."""

    def run(self):
        for folder in (self.build_lib, self.build_scripts, self.build_temp):
            if folder and Path(folder).resolve().is_relative_to(HERE / "build"):
                shutil.rmtree(folder, ignore_errors=True)
        if RUST:
            say("compiling the Rust library, gen_dataset._native and the gen-dataset command "
                "with cargo --release: about 10 minutes on 2 cores with an empty target/, "
                "seconds once `cargo build --release` has run (pip -v shows cargo)")
        super().run()


RUST, WHY_NOT = rust_parts()
if not RUST and "egg_info" not in sys.argv and "dist_info" not in sys.argv:
    say(f"{WHY_NOT}: installing the reader alone, without gen_dataset.label and the "
        "gen-dataset command (the PyPI wheel has both; with Rust: pip install ./python)")

setup(
    rust_extensions=RUST,
    cmdclass={"build": CleanBuild},
)
