"""The wheel a PyPI user installs (scripts/build-wheel.sh, issue 40): installed with pip into a
fresh venv, with no Rust on PATH and outside the source tree, it brings the ``gen-dataset``
command and ``gen_dataset.label``; its tag is abi3 and manylinux, its ELF files are stripped,
and its metadata offers the ``views`` and ``torch`` extras.

scripts/test-python.sh builds the wheel and passes it as GEN_DATASET_WHEEL; without it these
tests skip, unless GEN_DATASET_REQUIRE_NATIVE is set, when they fail.
"""

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from conftest import REPO

WHEEL = os.environ.get("GEN_DATASET_WHEEL")
if not WHEEL:
    if os.environ.get("GEN_DATASET_REQUIRE_NATIVE"):
        raise RuntimeError("GEN_DATASET_REQUIRE_NATIVE is set but GEN_DATASET_WHEEL is not")
    pytest.skip("no wheel (scripts/test-python.sh builds one with scripts/build-wheel.sh)",
                allow_module_level=True)

LABEL = r"""
import numpy as np, gen_dataset as gd
print("FILE", gd.__file__)
v = np.array([[-1, -1, -1], [1, -1, -1], [1, 1, -1], [-1, 1, -1],
              [-1, -1, 1], [1, -1, 1], [1, 1, 1], [-1, 1, 1]], np.float32)
f = np.array([[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7], [0, 1, 5], [0, 5, 4],
              [1, 2, 6], [1, 6, 5], [2, 3, 7], [2, 7, 6], [3, 0, 4], [3, 4, 7]])
rows = gd.label(v, f, 4)
labels = np.bincount(rows["label"], minlength=3).tolist()
print("LABELS", labels)
assert labels[0] > 0 and labels[1] > 0, labels   # inside and outside cells of a closed box
"""


def no_rust_path():
    """PATH without the folders that hold rustc or cargo."""
    keep = [d for d in os.environ["PATH"].split(os.pathsep)
            if d and not (Path(d, "cargo").exists() or Path(d, "rustc").exists())]
    return os.pathsep.join(keep)


@pytest.fixture(scope="module")
def venv(tmp_path_factory):
    """A fresh venv with the wheel and its dependencies installed by pip (from PyPI or pip's
    cache), made and used with no Rust on PATH."""
    root = tmp_path_factory.mktemp("wheel-venv")
    env = {k: v for k, v in os.environ.items()
           if k not in ("PYTHONPATH", "GEN_DATASET_BIN", "CARGO_TARGET_DIR")}
    env["PATH"] = no_rust_path()
    base = getattr(sys, "_base_executable", sys.executable)
    subprocess.run([base, "-m", "venv", str(root / "venv")], check=True, env=env)
    py = root / "venv" / "bin" / "python"
    r = subprocess.run([str(py), "-m", "pip", "install", "--quiet", "--progress-bar", "off",
                        WHEEL], capture_output=True, text=True, env=env, cwd=root)
    assert r.returncode == 0, f"pip install {WHEEL} failed:\n{r.stdout}\n{r.stderr}"
    env["PATH"] = f"{root / 'venv' / 'bin'}{os.pathsep}{env['PATH']}"
    return root, env


def test_the_wheel_is_abi3_manylinux_and_stripped():
    name = Path(WHEEL).name
    assert "-cp39-abi3-" in name and "manylinux" in name, name
    with zipfile.ZipFile(WHEEL) as z:
        names = z.namelist()
        elves = [n for n in names if n.endswith("_native.abi3.so") or n.endswith("scripts/gen-dataset")]
        assert len(elves) == 2, names
        for n in elves:
            data = z.read(n)
            assert data[:4] == b"\x7fELF", n
            assert b".symtab" not in data, f"{n} is not stripped (it has a .symtab section)"
        meta = next(n for n in names if n.endswith(".dist-info/METADATA"))
        text = z.read(meta).decode()
    assert "Provides-Extra: views" in text and "Provides-Extra: torch" in text, text
    assert 'Requires-Dist: pillow>=9; extra == "views"' in text, text


def test_the_venv_has_the_gen_dataset_command(venv):
    root, env = venv
    assert shutil.which("cargo", path=env["PATH"]) is None
    cmd = shutil.which("gen-dataset", path=env["PATH"])
    assert cmd is not None and Path(cmd).parent == root / "venv" / "bin", cmd
    work = root / "run"
    work.mkdir()
    r = subprocess.run(["gen-dataset", "--depth", "5", "--progress", "quiet"], cwd=work, env=env,
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert (work / "dataset" / "manifest.json").is_file(), sorted(p.name for p in work.iterdir())
    assert list((work / "dataset").glob("points/*.parquet")) or \
        list((work / "dataset").rglob("*.parquet")), "no shard written"


def test_gen_dataset_label_works_from_the_venv(venv):
    root, env = venv
    r = subprocess.run([str(root / "venv" / "bin" / "python"), "-c", LABEL], cwd=root, env=env,
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    file = next(line.split(" ", 1)[1] for line in r.stdout.splitlines() if line.startswith("FILE"))
    assert Path(file).is_relative_to(root / "venv"), file    # not the source tree
    assert not Path(file).is_relative_to(REPO), file
