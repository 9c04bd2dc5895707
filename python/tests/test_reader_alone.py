"""The reader without the native module (a trainer's install without Rust): it reads and
samples datasets as before, and gen_dataset.label says how to build what it needs.

scripts/test-python.sh installs the package a second time with no Rust on PATH and passes
that copy as GEN_DATASET_READER_SITE; without it the module is hidden from a fresh
interpreter instead.
"""

import os
import subprocess
import sys

CODE = r"""
import sys
if HIDE:
    sys.modules["gen_dataset._native"] = None   # importing it now fails, as when missing
import numpy as np
import gen_dataset as gd
assert not gd.has_native()
ds = gd.open(ROOT)
b = ds.sample(ds.shapes[0], 300, balance="label", seed=0)
assert b["xyz"].shape == (300, 3) and np.bincount(b["label"], minlength=3).tolist() == [100, 100, 100]
try:
    gd.label(np.zeros((3, 3), np.float32), np.array([[0, 1, 2]]), 4)
except ImportError as e:
    print(str(e))
else:
    raise SystemExit("label ran without the native module")
print("FILE", gd.__file__)
"""


def test_the_reader_works_and_label_says_how_to_build_without_the_native_module(single, tmp_path):
    site = os.environ.get("GEN_DATASET_READER_SITE")
    env = dict(os.environ)
    if site:
        env["PYTHONPATH"] = site
    code = f"HIDE = {not site}\nROOT = {str(single)!r}\n" + CODE
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                       cwd=tmp_path)   # not python/, whose sources `-c` would import first
    assert r.returncode == 0, r.stderr
    assert "pip install ./python" in r.stdout and "Rust toolchain" in r.stdout, r.stdout
    if site:
        assert r.stdout.split("FILE ")[1].strip().startswith(site), r.stdout
