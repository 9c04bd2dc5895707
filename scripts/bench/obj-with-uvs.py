#!/usr/bin/env python3
"""Adds texture coordinates and materials to a plain OBJ (v and f lines, e.g. the output of
examples/subdivide), for the OBJ loading benchmark (scripts/bench/obj-uvs.sh, issue 16):

    obj-with-uvs.py IN.obj OUT.obj [FACES_PER_MATERIAL]

OUT.obj gets `mtllib OUT.mtl`, one `vt` per vertex (a planar projection onto x, y of the
bounding box, written after its `v`, as exporters do), faces `f a/a b/b c/c` (every tenth
one with relative references `f -i/-i ...`), and a `usemtl` every FACES_PER_MATERIAL faces
(default 5000) cycling through four materials; OUT.mtl defines three of them (one with
`map_Kd` of a 4x4 checker PNG written next to it, two with `Kd` and `d`), so the fourth gets
the neutral material and a warning, as in real files.
"""
import struct
import sys
import zlib
from pathlib import Path


def png_checker(path):
    """A 4x4 RGB checker (red, green, blue, white) as PNG, with the standard library."""
    colours = [(255, 0, 0), (0, 255, 0), (0, 0, 255), (255, 255, 255)]
    rows = b"".join(
        b"\0" + b"".join(bytes(colours[(x // 2) + 2 * (y // 2)]) for x in range(4))
        for y in range(4)
    )

    def chunk(kind, data):
        body = kind + data
        return struct.pack(">I", len(data)) + body + struct.pack(">I", zlib.crc32(body))

    ihdr = struct.pack(">IIBBBBB", 4, 4, 8, 2, 0, 0, 0)
    png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(rows))
    path.write_bytes(png + chunk(b"IEND", b""))


def main():
    src, out = Path(sys.argv[1]), Path(sys.argv[2])
    per_material = int(sys.argv[3]) if len(sys.argv) > 3 else 5000
    lo, hi = [float("inf")] * 2, [float("-inf")] * 2
    with src.open() as f:
        for line in f:
            if line.startswith("v "):
                x, y = (float(w) for w in line.split()[1:3])
                lo = [min(lo[0], x), min(lo[1], y)]
                hi = [max(hi[0], x), max(hi[1], y)]
    span = [max(hi[i] - lo[i], 1e-12) for i in range(2)]
    mtl = out.with_suffix(".mtl")
    png_checker(out.with_name(out.stem + "_checker.png"))
    mtl.write_text(
        f"newmtl textured\nKd 1 1 1\nmap_Kd {out.stem}_checker.png\n\n"
        "newmtl red\nKd 0.8 0.1 0.1\n\nnewmtl glass\nKd 0.2 0.4 0.9\nd 0.5\n"
    )
    names = ["textured", "red", "glass", "undefined"]
    verts = faces = 0
    with src.open() as f, out.open("w") as w:
        w.write(f"mtllib {mtl.name}\n")
        for line in f:
            if line.startswith("v "):
                verts += 1
                x, y = (float(v) for v in line.split()[1:3])
                u, v = (x - lo[0]) / span[0], (y - lo[1]) / span[1]
                w.write(f"{line.rstrip()}\nvt {u:.6f} {v:.6f}\n")
            elif line.startswith("f "):
                if faces % per_material == 0:
                    w.write(f"usemtl {names[(faces // per_material) % len(names)]}\n")
                refs = [int(r.split("/")[0]) for r in line.split()[1:]]
                if faces % 10 == 0:
                    refs = [r - verts - 1 for r in refs]  # relative: -1 is the last vertex
                w.write("f " + " ".join(f"{r}/{r}" for r in refs) + "\n")
                faces += 1
            else:
                w.write(line)
    print(f"{out}: {verts} vertices with UVs, {faces} faces, {len(names)} materials")


if __name__ == "__main__":
    main()
