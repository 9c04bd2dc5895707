#!/usr/bin/env python3
"""Label rules v1 of gen-dataset, written the way a competent researcher would in Python.

This is the baseline of the side-by-side benchmark (scripts/bench/compare.sh). It implements
schemas/README.md "Label semantics, version 1" with the best tools a Python researcher has:

- trimesh to read the mesh; numpy for cleaning (bit-exact weld, degenerate and duplicate faces)
  and for the fit normalisation (centre the bounding box, longest side to 1 - 2 * margin);
- a numpy-vectorised, breadth-first octree with the exact separating-axis triangle-box test
  (13 axes, touching counts), applied to whole levels of (cell, triangle) pairs at once;
- Open3D's RaycastingScene (Embree) for closest points: it gives the *global* closest triangle
  of every signed corner. Rules v1 want the closest point among the triangles of the surface
  cells touching the corner (the local rule). The two agree whenever the global closest point
  lies strictly inside the cube of side two finest cells centred on the corner: that cube is the
  union of the eight finest cells around the corner, so the triangle carrying the point overlaps
  one of them, is a surface cell's triangle, and no local candidate can be closer. Those corners
  take Open3D's triangle; the others (and every corner with `--closest numpy`) evaluate their
  local candidate triangles with a vectorised closest-point-on-triangle in float64;
- the sign: the angle-weighted pseudo-normal of the closest feature (face, edge, vertex), label 0
  if the signed distance is negative, else 1; null corners (every touching leaf empty) get label 2;
- pyarrow for the Parquet output (zstd), columns as in gen-dataset's points table.

`--closest global` is the cheaper variant most Python pipelines use (and not rules v1): Open3D's
global closest point for every signed corner, no local candidates, the sign from the closest
triangle's face normal (no pseudo-normals). Same octree, corners, null rule and output.

Usage: py3psdf.py -i MESH -o OUT --depth D [--closest open3d|numpy|global] [--margin 0.05]
Prints one JSON line with stage seconds and counts on stdout.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

INSIDE, OUTSIDE, NULL = 0, 1, 2
SLACK = 1e-12  # widening of boxes above the finest level, as in gen-dataset
CHUNK = 1 << 21  # (cell, triangle) pairs per vectorised batch: bounds the temporaries


# --------------------------------------------------------------------------- load, clean


def load_mesh(path: str) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (float32, as a float32 parser would give them) and triangles (int64)."""
    import trimesh

    mesh = trimesh.load(path, force="mesh", process=False, maintain_order=True, skip_materials=True)
    v = np.asarray(mesh.vertices, dtype=np.float64).astype(np.float32)
    f = np.asarray(mesh.faces, dtype=np.int64)
    return v, f


def clean(v: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Weld bit-identical vertices, drop degenerate and repeated faces, drop unused vertices."""
    if len(f) and (f.min() < 0 or f.max() >= len(v)):
        bad = int(np.nonzero((f < 0) | (f >= len(v)))[0][0])
        raise ValueError(f"face {bad} refers to a vertex outside 0..{len(v)}")
    if not np.isfinite(v[np.unique(f)]).all():
        raise ValueError("a face uses a vertex with a non-finite coordinate")
    v = v + np.float32(0.0)  # -0.0 and 0.0 weld
    packed = np.ascontiguousarray(v).view(np.dtype((np.void, 12))).ravel()
    _, first, inv = np.unique(packed, return_index=True, return_inverse=True)
    f = inv.reshape(-1)[f]
    pos = v[first].astype(np.float64)
    repeat = (f[:, 0] == f[:, 1]) | (f[:, 1] == f[:, 2]) | (f[:, 0] == f[:, 2])
    a, b, c = pos[f[:, 0]], pos[f[:, 1]], pos[f[:, 2]]
    zero = ~np.any(np.cross(b - a, c - a) != 0.0, axis=1)
    f = f[~(repeat | zero)]
    # Same three vertices in the same cyclic order: keep the first.
    r = np.argmin(f, axis=1)
    canon = np.stack([f[np.arange(len(f)), (r + s) % 3] for s in range(3)], axis=1)
    _, keep = np.unique(canon, axis=0, return_index=True)
    f = f[np.sort(keep)]
    used, f = np.unique(f, return_inverse=True)
    f = f.reshape(-1, 3)
    if len(f) == 0:
        raise ValueError("no faces left after cleaning")
    return pos[used].astype(np.float32), f


def normalise(v32: np.ndarray, margin: float) -> np.ndarray:
    """Fit: centre the bounding box, scale its longest side to 1 - 2 * margin (float64)."""
    v = v32.astype(np.float64)
    lo, hi = v.min(axis=0), v.max(axis=0)
    extent = (hi - lo).max()
    if not extent > 0.0:
        raise ValueError("the mesh has zero size")
    scale = (1.0 - 2.0 * margin) / extent
    offset = -((lo + hi) * 0.5) * scale
    return v * scale + offset


# --------------------------------------------------------------------------- geometry


def tri_box(a, b, c, lo, hi):
    """Exact separating-axis test of triangles (a, b, c) against closed boxes [lo, hi].

    All arguments are (P, 3) float64; returns (P,) bool. Same arithmetic as Akenine-Möller's
    test in gen-dataset, so the decisions at touching configurations are the same.
    """
    cen = (lo + hi) * 0.5
    h = (hi - lo) * 0.5
    hx, hy, hz = h[:, 0], h[:, 1], h[:, 2]
    v0, v1, v2 = a - cen, b - cen, c - cen
    mn = np.minimum(np.minimum(v0, v1), v2)
    mx = np.maximum(np.maximum(v0, v1), v2)
    ok = ~(np.any(mn > h, axis=1) | np.any(mx < -h, axis=1))
    idx = np.nonzero(ok)[0]
    if len(idx) == 0:
        return ok
    v0, v1, v2 = v0[idx], v1[idx], v2[idx]
    hx, hy, hz = hx[idx], hy[idx], hz[idx]
    x0, y0, z0 = v0[:, 0], v0[:, 1], v0[:, 2]
    x1, y1, z1 = v1[:, 0], v1[:, 1], v1[:, 2]
    x2, y2, z2 = v2[:, 0], v2[:, 1], v2[:, 2]
    e = [(x1 - x0, y1 - y0, z1 - z0), (x2 - x1, y2 - y1, z2 - z1), (x0 - x2, y0 - y2, z0 - z2)]
    keep = np.ones(len(idx), dtype=bool)

    def sep(p0, p1, p2, r):
        return (np.minimum(np.minimum(p0, p1), p2) > r) | (np.maximum(np.maximum(p0, p1), p2) < -r)

    for ex, ey, ez in e:
        # axis (0, -ez, ey)
        keep &= ~sep(-ez * y0 + ey * z0, -ez * y1 + ey * z1, -ez * y2 + ey * z2,
                     hy * np.abs(ez) + hz * np.abs(ey))
        # axis (ez, 0, -ex)
        keep &= ~sep(ez * x0 + -ex * z0, ez * x1 + -ex * z1, ez * x2 + -ex * z2,
                     hx * np.abs(ez) + hz * np.abs(ex))
        # axis (-ey, ex, 0)
        keep &= ~sep(-ey * x0 + ex * y0, -ey * x1 + ex * y1, -ey * x2 + ex * y2,
                     hx * np.abs(ey) + hy * np.abs(ex))
    (ax, ay, az), (bx, by, bz) = e[0], e[1]
    nx = ay * bz - by * az
    ny = az * bx - bz * ax
    nz = ax * by - bx * ay
    r = hx * np.abs(nx) + hy * np.abs(ny) + hz * np.abs(nz)
    d = nx * x0 + ny * y0 + nz * z0
    keep &= ~((d > r) | (d < -r))
    ok[idx] = keep
    return ok


def _dot(u, w):
    return u[:, 0] * w[:, 0] + u[:, 1] * w[:, 1] + u[:, 2] * w[:, 2]


def closest_on_triangles(p, a, b, c):
    """Closest points of p on triangles (a, b, c), all (N, 3) float64 (Ericson's regions).

    Returns q (N, 3), squared distance (N,), feature kind (N,) 0 vertex / 1 edge / 2 face,
    and feature index (N,) (vertex 0..2; edge 0 = ab, 1 = bc, 2 = ca).
    """
    n = len(p)
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = _dot(ab, ap), _dot(ac, ap)
    bp = p - b
    d3, d4 = _dot(ab, bp), _dot(ac, bp)
    cp = p - c
    d5, d6 = _dot(ab, cp), _dot(ac, cp)
    vc = d1 * d4 - d3 * d2
    vb = d5 * d2 - d1 * d6
    va = d3 * d6 - d5 * d4
    q = np.empty_like(p)
    kind = np.full(n, -1, dtype=np.int8)
    fidx = np.zeros(n, dtype=np.int8)
    free = np.ones(n, dtype=bool)

    def take(mask, qv, k, i):
        nonlocal free
        m = free & mask
        q[m] = qv if np.ndim(qv) == 1 else qv[m]
        kind[m] = k
        fidx[m] = i
        free &= ~m

    with np.errstate(divide="ignore", invalid="ignore"):
        take((d1 <= 0) & (d2 <= 0), a, 0, 0)
        take((d3 >= 0) & (d4 <= d3), b, 0, 1)
        den = d1 - d3
        m = (vc <= 0) & (d1 >= 0) & (d3 <= 0) & (den > 0)
        take(m, a + ab * (d1 / den)[:, None], 1, 0)
        take((d6 >= 0) & (d5 <= d6), c, 0, 2)
        den = d2 - d6
        m = (vb <= 0) & (d2 >= 0) & (d6 <= 0) & (den > 0)
        take(m, a + ac * (d2 / den)[:, None], 1, 2)
        den = (d4 - d3) + (d5 - d6)
        m = (va <= 0) & ((d4 - d3) >= 0) & ((d5 - d6) >= 0) & (den > 0)
        take(m, b + (c - b) * ((d4 - d3) / den)[:, None], 1, 1)
        s = va + vb + vc
        m = (s > 0) & (va >= 0) & (vb >= 0) & (vc >= 0)
        take(m, a + ab * (vb / s)[:, None] + ac * (vc / s)[:, None], 2, 0)
    # Vertex regions already hold a, b, c in q through `take`; fix up the rest (degenerate).
    for r in np.nonzero(free)[0]:
        q[r], kind[r], fidx[r] = _degenerate(p[r], (a[r], b[r], c[r]))
    dq = p - q
    dist2 = dq[:, 0] * dq[:, 0] + dq[:, 1] * dq[:, 1] + dq[:, 2] * dq[:, 2]
    return q, dist2, kind, fidx


def _degenerate(p, verts):
    best = (verts[0], np.sum((p - verts[0]) ** 2), 0, 0)
    for i in range(3):
        s, e = verts[i], verts[(i + 1) % 3]
        d = e - s
        l2 = float(d @ d)
        if l2 > 0:
            t = min(max(float((p - s) @ d) / l2, 0.0), 1.0)
            qq, k, ii = (s, 0, i) if t <= 0 else (e, 0, (i + 1) % 3) if t >= 1 else (s + d * t, 1, i)
        else:
            qq, k, ii = s, 0, i
        d2 = float(np.sum((p - qq) ** 2))
        if d2 < best[1]:
            best = (qq, d2, k, ii)
    return best[0], best[2], best[3]


def _unit(x):
    n = np.sqrt(_dot(x, x))
    with np.errstate(divide="ignore", invalid="ignore"):
        r = 1.0 / n
    good = np.isfinite(r) & (r > 0)
    out = np.zeros_like(x)
    out[good] = x[good] * r[good, None]
    return out


def pseudo_normals(pos, f):
    """Face normals, edge normals (T, 3, 3) and angle-weighted vertex normals."""
    a, b, c = pos[f[:, 0]], pos[f[:, 1]], pos[f[:, 2]]
    face = _unit(np.cross(b - a, c - a))
    vert = np.zeros_like(pos)
    corners = (a, b, c)
    for k in range(3):
        u = _unit(corners[(k + 1) % 3] - corners[k])
        w = _unit(corners[(k + 2) % 3] - corners[k])
        ang = np.arccos(np.clip(_dot(u, w), -1.0, 1.0))
        np.add.at(vert, f[:, k], face * ang[:, None])
    vert = _unit(vert)
    ea = f[:, [0, 1, 2]].ravel()
    eb = f[:, [1, 2, 0]].ravel()
    key = np.minimum(ea, eb) * len(pos) + np.maximum(ea, eb)
    _, inv = np.unique(key, return_inverse=True)
    sums = np.zeros((inv.max() + 1, 3))
    np.add.at(sums, inv, np.repeat(face, 3, axis=0))
    edge = _unit(sums)[inv].reshape(-1, 3, 3)
    return face, edge, vert


# --------------------------------------------------------------------------- octree

BITS = np.array([[c & 1, (c >> 1) & 1, (c >> 2) & 1] for c in range(8)], dtype=np.int64)


def build_octree(pos, f, depth):
    """Breadth-first octree. Returns surface cell minima (M, 3), their (cell, tri) pairs sorted
    by cell then triangle, and empty leaves (minima, levels)."""
    A, B, C = pos[f[:, 0]], pos[f[:, 1]], pos[f[:, 2]]
    tlo = np.minimum(np.minimum(A, B), C)
    thi = np.maximum(np.maximum(A, B), C)
    h = 1.0 / (1 << depth)
    root_lo = np.full((len(f), 3), -0.5 - SLACK)
    root_hi = np.full((len(f), 3), 0.5 + SLACK)
    pair_tri = np.nonzero(tri_box(A, B, C, root_lo, root_hi))[0]
    pair_cell = np.zeros(len(pair_tri), dtype=np.int64)
    cells = np.zeros((1, 3), dtype=np.int64)
    empty_min, empty_lvl = [], []
    if len(pair_tri) == 0:
        return np.zeros((0, 3), np.int64), (np.zeros(0, np.int64), np.zeros(0, np.int64)), (
            np.zeros((1, 3), np.int64), np.zeros(1, np.int64))
    for level in range(depth):
        half = 1 << (depth - level - 1)
        last = level + 1 == depth
        keys, tris = [], []
        for s in range(0, len(pair_tri), CHUNK):
            pc, pt = pair_cell[s:s + CHUNK], pair_tri[s:s + CHUNK]
            cmin = cells[pc]
            mid = (cmin + half) * h - 0.5
            low_ok = tlo[pt] <= mid
            high_ok = thi[pt] >= mid
            cand = np.ones((len(pt), 8), dtype=bool)
            for ch in range(8):
                for ax in range(3):
                    cand[:, ch] &= high_ok[:, ax] if BITS[ch, ax] else low_ok[:, ax]
            pi, ci = np.nonzero(cand)
            t = pt[pi]
            lo = (cmin[pi] + half * BITS[ci]) * h - 0.5
            hi = lo + half * h
            if not last:
                lo, hi = lo - SLACK, hi + SLACK
            ok = tri_box(A[t], B[t], C[t], lo, hi)
            keys.append(pc[pi[ok]] * 8 + ci[ok])
            tris.append(t[ok])
        key = np.concatenate(keys)
        tri = np.concatenate(tris)
        child, inv = np.unique(key, return_inverse=True)
        occupied = np.zeros(len(cells) * 8, dtype=bool)
        occupied[child] = True
        free = np.nonzero(~occupied)[0]
        empty_min.append(cells[free // 8] + half * BITS[free % 8])
        empty_lvl.append(np.full(len(free), level + 1, dtype=np.int64))
        cells = cells[child // 8] + half * BITS[child % 8]
        pair_cell, pair_tri = inv.reshape(-1), tri
    order = np.lexsort((pair_tri, pair_cell))
    return cells, (pair_cell[order], pair_tri[order]), (
        np.concatenate(empty_min), np.concatenate(empty_lvl))


# --------------------------------------------------------------------------- labels

CORNER_OFFSETS = BITS  # the eight corners of a unit cell


def corner_keys(mins, size, n1):
    """Keys (k * n1 + j) * n1 + i of the eight corners of cells with minima `mins`."""
    c = mins[:, None, :] + CORNER_OFFSETS[None, :, :] * np.asarray(size).reshape(-1, 1, 1)
    c = c.reshape(-1, 3)
    return (c[:, 2] * n1 + c[:, 1]) * n1 + c[:, 0]


def local_closest(p_keys, surf_keys, offsets, pair_tri, pos, f, n, n1, h):
    """Closest candidate triangle per corner among the triangles of its surface cells."""
    i = p_keys % n1
    j = (p_keys // n1) % n1
    k = p_keys // (n1 * n1)
    best_t = np.empty(len(p_keys), dtype=np.int64)
    for s in range(0, len(p_keys), CHUNK // 8):
        ii, jj, kk = i[s:s + CHUNK // 8], j[s:s + CHUNK // 8], k[s:s + CHUNK // 8]
        corner, cell = [], []
        for dx, dy, dz in CORNER_OFFSETS:
            ci, cj, ck = ii - dx, jj - dy, kk - dz
            inside = (ci >= 0) & (cj >= 0) & (ck >= 0) & (ci < n) & (cj < n) & (ck < n)
            ck_ = (ck * n + cj) * n + ci
            pos_ = np.searchsorted(surf_keys, ck_)
            pos_ = np.minimum(pos_, len(surf_keys) - 1)
            hit = inside & (surf_keys[pos_] == ck_)
            corner.append(np.nonzero(hit)[0])
            cell.append(pos_[hit])
        corner = np.concatenate(corner)
        cell = np.concatenate(cell)
        cnt = offsets[cell + 1] - offsets[cell]
        rep = np.repeat(np.arange(len(cell)), cnt)
        start = np.repeat(offsets[cell] - np.cumsum(cnt) + cnt, cnt)
        tri = pair_tri[start + np.arange(len(rep))]
        cor = corner[rep]
        pair = np.unique(cor * len(f) + tri)  # sorted by corner, then triangle; deduplicated
        cor, tri = pair // len(f), pair % len(f)
        kk_ = kk[cor]
        pts = np.stack([ii[cor], jj[cor], kk_], axis=1) * h - 0.5
        _, d2, _, _ = closest_on_triangles(pts, pos[f[tri, 0]], pos[f[tri, 1]], pos[f[tri, 2]])
        order = np.lexsort((d2, cor))  # stable: equal distances keep the lower triangle first
        cor_o = cor[order]
        first = np.ones(len(order), dtype=bool)
        first[1:] = cor_o[1:] != cor_o[:-1]
        best_t[s + cor_o[first]] = tri[order[first]]
    return best_t


def label(pos, f, depth, closest="open3d"):
    """All leaf corners of the octree of (pos, f) with labels, sdf and levels; stage times."""
    times = {}
    t0 = time.perf_counter()
    n = 1 << depth
    n1 = n + 1
    h = 1.0 / n
    cells, (pair_cell, pair_tri), (emin, elvl) = build_octree(pos, f, depth)
    times["octree"] = time.perf_counter() - t0

    t1 = time.perf_counter()
    if closest == "global":
        a, b, c = pos[f[:, 0]], pos[f[:, 1]], pos[f[:, 2]]
        face, edge, vert = _unit(np.cross(b - a, c - a)), None, None
    else:
        face, edge, vert = pseudo_normals(pos, f)
    signed = np.unique(corner_keys(cells, 1, n1))
    ekeys = corner_keys(emin, 1 << (depth - elvl), n1)
    elev = np.repeat(elvl, 8)
    order = np.lexsort((elev, ekeys))
    ekeys, elev = ekeys[order], elev[order]
    last = np.ones(len(ekeys), dtype=bool)
    last[:-1] = ekeys[1:] != ekeys[:-1]
    ekeys, elev = ekeys[last], elev[last]  # max level per empty-leaf corner
    null = ~np.isin(ekeys, signed, assume_unique=True)
    nkeys, nlev = ekeys[null], elev[null]

    p = np.stack([signed % n1, (signed // n1) % n1, signed // (n1 * n1)], axis=1) * h - 0.5
    if closest == "global":
        sdf = _global_face_sdf(pos, f, face, p)
    else:
        sdf = _rules_v1_sdf(pos, f, (face, edge, vert), p, signed, closest, depth, cells,
                            (pair_cell, pair_tri), times)
    keys = np.concatenate([signed, nkeys])
    lab = np.concatenate([np.where(sdf < 0, INSIDE, OUTSIDE), np.full(len(nkeys), NULL)])
    lev = np.concatenate([np.full(len(signed), depth), nlev])
    sd = np.concatenate([sdf, np.full(len(nkeys), np.nan)])
    order = np.argsort(keys, kind="stable")
    keys = keys[order]
    out = {
        "i": (keys % n1).astype(np.uint16),
        "j": ((keys // n1) % n1).astype(np.uint16),
        "k": (keys // (n1 * n1)).astype(np.uint16),
        "level": lev[order].astype(np.uint8),
        "label": lab[order].astype(np.uint8),
        "sdf": sd[order].astype(np.float32),
    }
    times["label"] = time.perf_counter() - t1
    out["_surface_cells"] = len(cells)
    out["_empty_leaves"] = len(emin)
    return out, times


def _global_face_sdf(pos, f, face, p):
    """The cheaper variant: Open3D's global closest point, signed by that face's normal."""
    import open3d as o3d

    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(pos.astype(np.float32)),
                        o3d.core.Tensor(f.astype(np.uint32)))
    ans = scene.compute_closest_points(o3d.core.Tensor(p.astype(np.float32)))
    tri = ans["primitive_ids"].numpy().astype(np.int64)
    q = ans["points"].numpy().astype(np.float64)
    d = np.sqrt(_dot(p - q, p - q))
    return np.where(_dot(face[tri], p - q) < 0.0, -d, d)


def _rules_v1_sdf(pos, f, normals, p, signed, closest, depth, cells, pairs, times):
    """Rules v1: the local closest point (Open3D where it provably agrees), pseudo-normal sign."""
    face, edge, vert = normals
    pair_cell, pair_tri = pairs
    n = 1 << depth
    n1 = n + 1
    h = 1.0 / n
    surf_keys = (cells[:, 2] * n + cells[:, 1]) * n + cells[:, 0]
    so = np.argsort(surf_keys)
    remap = np.empty(len(so), dtype=np.int64)
    remap[so] = np.arange(len(so))
    pc = remap[pair_cell]
    po = np.lexsort((pair_tri, pc))
    pc, pt = pc[po], pair_tri[po]
    offsets = np.zeros(len(cells) + 1, dtype=np.int64)
    np.add.at(offsets, pc + 1, 1)
    offsets = np.cumsum(offsets)
    surf_keys = surf_keys[so]

    tri = np.full(len(signed), -1, dtype=np.int64)
    if closest == "open3d":
        import open3d as o3d

        scene = o3d.t.geometry.RaycastingScene()
        scene.add_triangles(o3d.core.Tensor(pos.astype(np.float32)),
                            o3d.core.Tensor(f.astype(np.uint32)))
        ans = scene.compute_closest_points(o3d.core.Tensor(p.astype(np.float32)))
        tg = ans["primitive_ids"].numpy().astype(np.int64)
        q, _, _, _ = closest_on_triangles(p, pos[f[tg, 0]], pos[f[tg, 1]], pos[f[tg, 2]])
        inside = np.all(np.abs(q - p) < h * (1.0 - 1e-9), axis=1)
        tri[inside] = tg[inside]
        times["open3d_share"] = float(inside.mean()) if len(inside) else 1.0
    rest = np.nonzero(tri < 0)[0]
    if len(rest):
        tri[rest] = local_closest(signed[rest], surf_keys, offsets, pt, pos, f, n, n1, h)
    q, d2, kind, fidx = closest_on_triangles(p, pos[f[tri, 0]], pos[f[tri, 1]], pos[f[tri, 2]])
    nrm = np.where((kind == 2)[:, None], face[tri], 0.0)
    e = kind == 1
    nrm[e] = edge[tri[e], fidx[e]]
    v = kind == 0
    nrm[v] = vert[f[tri[v], fidx[v]]]
    zero = ~np.any(nrm != 0.0, axis=1)
    nrm[zero] = face[tri[zero]]
    d = np.sqrt(d2)
    return np.where(_dot(nrm, p - q) < 0.0, -d, d)


def write_parquet(out_dir, shape_id, cols, depth):
    import pyarrow as pa
    import pyarrow.parquet as pq

    os.makedirs(os.path.join(out_dir, "points"), exist_ok=True)
    n = len(cols["label"])
    table = pa.table({
        "shape_id": pa.DictionaryArray.from_arrays(pa.array(np.zeros(n, np.int32)), pa.array([shape_id])),
        "i": cols["i"], "j": cols["j"], "k": cols["k"],
        "level": cols["level"], "label": cols["label"], "sdf": cols["sdf"],
    })
    table = table.replace_schema_metadata({"py3psdf.depth": str(depth)})
    path = os.path.join(out_dir, "points", "part-00000-000.parquet")
    pq.write_table(table, path, compression="zstd", compression_level=3, row_group_size=max(n, 1))
    return path


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-i", "--input", required=True)
    ap.add_argument("-o", "--output", required=True)
    ap.add_argument("-d", "--depth", type=int, required=True)
    ap.add_argument("--margin", type=float, default=0.05)
    ap.add_argument("--closest", choices=["open3d", "numpy", "global"], default="open3d",
                    help="open3d: Embree closest points where they provably equal the local "
                    "rule, numpy for the rest; numpy: local candidates for every corner; "
                    "global: the cheaper variant (global closest point, face-normal sign)")
    a = ap.parse_args(argv)
    if not 1 <= a.depth <= 15:
        ap.error("depth must be in 1..=15")
    t_start = time.perf_counter()
    times = {}
    t = time.perf_counter()
    import pyarrow.parquet  # noqa: F401 - imports are a stage of their own
    import trimesh  # noqa: F401

    if a.closest in ("open3d", "global"):
        import open3d  # noqa: F401
    times["import"] = time.perf_counter() - t
    t = time.perf_counter()
    try:
        v, f = load_mesh(a.input)
    except Exception as e:  # noqa: BLE001 - one clear line for a bad file
        print(f"py3psdf: {a.input}: cannot read the mesh: {e}", file=sys.stderr)
        return 2
    times["load"] = time.perf_counter() - t
    t = time.perf_counter()
    try:
        v, f = clean(v, f)
    except ValueError as e:
        print(f"py3psdf: {a.input}: {e}", file=sys.stderr)
        return 1
    times["clean"] = time.perf_counter() - t
    t = time.perf_counter()
    pos = normalise(v, a.margin)
    times["normalise"] = time.perf_counter() - t
    cols, st = label(pos, f, a.depth, a.closest)
    times.update(st)
    t = time.perf_counter()
    shape_id = os.path.splitext(os.path.basename(a.input))[0]
    write_parquet(a.output, shape_id, cols, a.depth)
    times["write"] = time.perf_counter() - t
    wall = time.perf_counter() - t_start
    counts = np.bincount(cols["label"], minlength=3)
    print(json.dumps({
        "tool": "py3psdf", "input": a.input, "depth": a.depth, "closest": a.closest,
        "faces": int(len(f)), "points": int(len(cols["label"])),
        "counts": [int(x) for x in counts], "surface_cells": cols["_surface_cells"],
        "empty_leaves": cols["_empty_leaves"], "stage_seconds": times, "wall_seconds": wall,
    }))
    return 0


if __name__ == "__main__":
    sys.exit(main())
