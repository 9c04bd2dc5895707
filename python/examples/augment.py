"""A torch-free training loop skeleton with fresh 3PSDF labels every epoch.

Each epoch the mesh is rotated and scaled at random, labelled in memory by
``gen_dataset.label`` (the generator's own Rust code; no Parquet in between) in a worker
thread while the previous epoch trains, and balanced batches (a third inside, outside and
null) are drawn from the labelled corners. ``label`` releases the GIL, so a thread is a real
worker; ``threads`` splits the cores between the labelling worker and the training step, as
one would between DataLoader workers (each call gets its own pool: several workers never
oversubscribe the cores).

    python python/examples/augment.py tests/fixtures/classic/spot_triangulated.obj \
        --depth 7 --epochs 3 --batch 4096

Needs the native module (``pip install ./python`` with a Rust toolchain) and numpy.
"""

import argparse
import concurrent.futures
import os

import numpy as np

import gen_dataset as gd


def random_rotation(rng):
    """A rotation drawn uniformly (QR of a Gaussian matrix, signs fixed, det +1)."""
    q, r = np.linalg.qr(rng.standard_normal((3, 3)))
    q = q * np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return q


def augmented_labels(vertices, faces, depth, epoch, seed, threads):
    """The labels of the mesh rotated and scaled at random for `epoch`; the cube frame is
    refitted to the moved mesh (the default normalisation), so the transform in the result
    maps the augmented mesh into the cube."""
    rng = np.random.default_rng([seed, epoch])
    moved = (vertices @ random_rotation(rng).T) * rng.uniform(0.8, 1.2)
    # The shape id seeds surface clouds and sample sets: one per epoch gives fresh ones.
    return gd.label(moved, faces, depth, threads=threads, shape_id=f"augment/{epoch}")


def batches(labelled, batch, steps, seed):
    """`steps` batches of `batch` corners, balanced over inside / outside / null."""
    arrays = {k: labelled[k] for k in ("xyz", "sdf", "label")}
    for step in range(steps):
        drawn = gd.sample(arrays, batch, balance="label", seed=[seed, step])
        yield drawn["xyz"], np.nan_to_num(drawn["sdf"]), drawn["label"]


def train_step(xyz, sdf, label):
    """Stands in for the model: returns a number so the loop has something to report."""
    return float(np.mean(np.abs(sdf[label != 2]))) if np.any(label != 2) else 0.0


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("mesh", help="a mesh file gen-dataset reads (OBJ, glTF/GLB, PLY)")
    p.add_argument("--depth", type=int, default=7)
    p.add_argument("--epochs", type=int, default=3)
    p.add_argument("--batch", type=int, default=4096)
    p.add_argument("--steps", type=int, default=8, help="batches per epoch")
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args(argv)

    vertices, faces, _ = gd.load_mesh(a.mesh)
    worker_threads = max(1, (os.cpu_count() or 2) - 1)   # leave a core to the training step
    with concurrent.futures.ThreadPoolExecutor(max_workers=1) as worker:
        def submit(e):
            return worker.submit(augmented_labels, vertices, faces, a.depth, e, a.seed,
                                 worker_threads)

        pending = submit(0)
        for epoch in range(a.epochs):
            labelled = pending.result()
            if epoch + 1 < a.epochs:
                pending = submit(epoch + 1)      # labels the next epoch while this one trains
            losses = [train_step(*b) for b in batches(labelled, a.batch, a.steps,
                                                       [a.seed, epoch])]
            counts = labelled["stats"]["counts"]
            print(f"epoch {epoch}: {len(labelled['label'])} corners (inside {counts[0]}, "
                  f"outside {counts[1]}, null {counts[2]}), "
                  f"{labelled['stats']['seconds']['total']:.2f} s to label, "
                  f"mean |sdf| {np.mean(losses):.4f}")


if __name__ == "__main__":
    main()
