"""Point clouds to IF-Net input grids (numpy only).

IF-Net's convention (Chibane et al. 2020, ``data_processing/voxelized_pointcloud_sampling.py``),
which NDF and 3PSDF's point-cloud completion reuse:

* the grid has ``res`` points per axis at ``numpy.linspace(-0.5, 0.5, res)``: the corners of the
  cube ``[-0.5, 0.5]^3`` every gen-dataset shape is normalised into are grid points, and the
  spacing is ``1 / (res - 1)``;
* its points are listed with ``numpy.meshgrid(x, x, x, indexing="ij")``: x slowest, z fastest,
  so the flat index of grid point ``(ix, iy, iz)`` is ``(ix * res + iy) * res + iz`` and the
  grid reshaped to ``(res, res, res)`` is indexed ``[ix, iy, iz]``;
* every input point sets the grid point nearest to it (IF-Net asks a KD-tree), to 1; points
  outside the cube set the nearest grid point on the cube's boundary;
* IF-Net's query points are passed to the network as ``grid_coords``: the positions times 2
  with x and z swapped, for ``torch.nn.functional.grid_sample`` on that grid
  (:func:`grid_coords`).

The nearest grid point along each axis is ``round((p + 0.5) * (res - 1))`` clipped to
``0..res-1``; exactly half-way (probability zero for sampled points) numpy rounds to even where
a KD-tree may pick either neighbour.
"""

from __future__ import annotations

from typing import Tuple

import numpy as np

#: The cube of IF-Net's grid, which is gen-dataset's cube.
BOUNDS: Tuple[float, float] = (-0.5, 0.5)


def grid_points(res: int, bounds: Tuple[float, float] = BOUNDS) -> np.ndarray:
    """The ``(res**3, 3)`` grid points in IF-Net's order (``create_grid_points_from_bounds``)."""
    x = np.linspace(bounds[0], bounds[1], res)
    X, Y, Z = np.meshgrid(x, x, x, indexing="ij")
    return np.column_stack([X.reshape(-1), Y.reshape(-1), Z.reshape(-1)])


def grid_indices(points: np.ndarray, res: int, bounds: Tuple[float, float] = BOUNDS) -> np.ndarray:
    """The ``(n, 3)`` integer indices ``(ix, iy, iz)`` of each point's nearest grid point."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    step = (bounds[1] - bounds[0]) / (res - 1)
    return np.clip(np.rint((p - bounds[0]) / step), 0, res - 1).astype(np.int64)


def voxelize(points: np.ndarray, res: int = 128, bounds: Tuple[float, float] = BOUNDS) -> np.ndarray:
    """IF-Net's input: a ``(res, res, res)`` uint8 grid, 1 at each point's nearest grid point.

    ``res`` is 128 or 256 in IF-Net and 3PSDF (any ``res >= 2`` works). Index it
    ``[ix, iy, iz]``; ``numpy.packbits(grid.reshape(-1))`` is IF-Net's compressed file form.
    """
    if res < 2:
        raise ValueError(f"res {res}: the grid needs at least 2 points per axis")
    idx = grid_indices(points, res, bounds)
    grid = np.zeros((res, res, res), dtype=np.uint8)
    grid[idx[:, 0], idx[:, 1], idx[:, 2]] = 1
    return grid


def grid_coords(points: np.ndarray) -> np.ndarray:
    """Query points as IF-Net feeds them to ``grid_sample``: ``2 * p`` with x and z swapped."""
    p = np.asarray(points, dtype=np.float32).reshape(-1, 3)
    return np.ascontiguousarray(2.0 * p[:, [2, 1, 0]])
