#!/usr/bin/env python3
"""Writes the bad-input corpus of tests/bad/ (deterministic; rerun to regenerate).

files/    one mesh file per case, run together through the `files` layout
front3d/  scene JSON cases plus a tiny 3D-FUTURE model folder, run through `3d-front`
The expected outcome of every case is in expected.json, checked by tests/reliability.rs.
Cases that must be made at test time (10 million faces, unreadable files, non-UTF-8 names,
a full disk) are built by the tests themselves.
"""
import json
import re
import os
import random
import struct

HERE = os.path.dirname(os.path.abspath(__file__))
FILES = os.path.join(HERE, "files")
FRONT = os.path.join(HERE, "front3d")
FIXTURES = os.path.join(HERE, "..", "fixtures")

TETRA = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n"


def write(name, data):
    path = os.path.join(FILES, name)
    with open(path, "wb") as f:
        f.write(data.encode() if isinstance(data, str) else data)


def glb(doc, bin_bytes):
    j = json.dumps(doc, separators=(",", ":")).encode()
    j += b" " * (-len(j) % 4)
    b = bin_bytes + b"\0" * (-len(bin_bytes) % 4)
    body = struct.pack("<I", len(j)) + b"JSON" + j + struct.pack("<I", len(b)) + b"BIN\0" + b
    return b"glTF" + struct.pack("<II", 2, 12 + len(body)) + body


def triangle_doc(view0_len=36):
    return {
        "asset": {"version": "2.0"},
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3",
             "min": [0, 0, 0], "max": [1, 1, 0]},
            {"bufferView": 1, "componentType": 5125, "count": 3, "type": "SCALAR"},
        ],
        "bufferViews": [
            {"buffer": 0, "byteLength": view0_len},
            {"buffer": 0, "byteOffset": 36, "byteLength": 12},
        ],
        "buffers": [{"byteLength": 48}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
        "nodes": [{"mesh": 0}],
        "scenes": [{"nodes": [0]}],
        "scene": 0,
    }


TRI_BIN = struct.pack("<9f", 0, 0, 0, 1, 0, 0, 0, 1, 0) + struct.pack("<3I", 0, 1, 2)


def files():
    os.makedirs(FILES, exist_ok=True)
    write("good_tetrahedron.obj", TETRA)
    write("empty.obj", b"")
    rng = random.Random(9)
    write("binary_garbage.obj", bytes(rng.randrange(256) for _ in range(4096)))
    # Cut in the middle of a vertex line (no newline at the end).
    write("truncated_vertex_line.obj", TETRA[:0] + "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0")
    # Cut in the middle of the last face line.
    write("truncated_face_line.obj", TETRA[: TETRA.rindex("f 2 3 4") + 5])
    write("face_index_out_of_range.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2 7\n")
    write("face_index_zero.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n")
    write("face_index_negative_out_of_range.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf -1 -2 -3\nf -1 -2 -4\n")
    write("face_reference_not_a_number.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 x\n")
    write("nan_coordinate.obj", TETRA.replace("v 1 0 0", "v nan 0 0"))
    write("inf_coordinate.obj", TETRA.replace("v 0 1 0", "v 0 inf 0"))
    write("f32_overflow_coordinate.obj", TETRA.replace("v 0 0 1", "v 0 0 1e39"))
    # Finite but enormous: a whole shape at 1e30 scale is just other units ...
    write("huge_1e30_shape.obj", re.sub(r"(?m)^v .*$", lambda m: m.group(0).replace("1", "1e30"), TETRA))
    # ... but one vertex at 1e30 next to a unit-sized shape collapses it below one cell.
    write("huge_1e30_outlier.obj", TETRA + "v 1e30 0 0\nf 1 3 5\n")
    write("no_faces.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nl 1 2 3\n")
    write("all_faces_degenerate.obj", "v 0 0 0\nv 1 0 0\nv 2 0 0\nv 3 0 0\nf 1 2 3\nf 2 3 4\nf 1 1 2\n")
    write("single_triangle.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    # GLB cases, built from a one-triangle GLB.
    good = glb(triangle_doc(), TRI_BIN)
    write("glb_bad_magic.glb", b"gLTf" + good[4:])
    write("glb_truncated_file.glb", good[:-20])
    cut = good[:-20]
    write("glb_truncated_chunk.glb", cut[:8] + struct.pack("<I", len(cut)) + cut[12:])
    write("glb_view_past_buffer.glb", glb(triangle_doc(view0_len=64), TRI_BIN))
    write("glb_json_chunk_not_json.glb", glb(None, TRI_BIN).replace(b"null", b"nul!"))
    doc = triangle_doc()
    doc["buffers"][0]["uri"] = "missing.bin"
    write("gltf_missing_bin.gltf", json.dumps(doc, indent=1))
    draco = triangle_doc()
    draco["extensionsUsed"] = ["KHR_draco_mesh_compression"]
    draco["extensionsRequired"] = ["KHR_draco_mesh_compression"]
    draco["meshes"][0]["primitives"][0]["extensions"] = {
        "KHR_draco_mesh_compression": {"bufferView": 0, "attributes": {"POSITION": 0}}}
    draco["buffers"][0]["uri"] = "data:application/octet-stream;base64,AAAA"
    write("gltf_draco_only.gltf", json.dumps(draco, indent=1))
    write("gltf_malformed_json.gltf", '{"asset": {"version": "2.0"}, "meshes": [\n')
    write("ply_lying_header.ply",
          "ply\nformat ascii 1.0\nelement vertex 8\nproperty float x\nproperty float y\n"
          "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
          "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n")
    write("ply_face_index_out_of_range.ply",
          "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
          "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
          "0 0 0\n1 0 0\n0 1 0\n3 0 1 5\n")
    write("ply_binary_truncated.ply",
          b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\n"
          b"property float y\nproperty float z\nelement face 1\n"
          b"property list uchar int vertex_indices\nend_header\n" + struct.pack("<9f", 0, 0, 0, 1, 0, 0, 0, 1, 0)
          + b"\x03" + struct.pack("<I", 0))


def front3d():
    scenes = os.path.join(FRONT, "scenes")
    models = os.path.join(FRONT, "models")
    os.makedirs(scenes, exist_ok=True)
    os.makedirs(os.path.join(models, "tetra-model"), exist_ok=True)
    with open(os.path.join(models, "tetra-model", "raw_model.obj"), "w") as f:
        f.write(TETRA)

    def scene(name, children, furniture=None, text=None):
        doc = {
            "uid": name,
            "furniture": furniture if furniture is not None else [
                {"uid": "f/tetra", "jid": "tetra-model"},
                {"uid": "f/gone", "jid": "no-such-model"},
            ],
            "mesh": [{"uid": "m/floor", "type": "Floor",
                      "xyz": [0, 0, 0, 4, 0, 0, 4, 0, 4, 0, 0, 4],
                      "faces": [0, 2, 1, 0, 3, 2]}],
            "scene": {"room": [{"type": "LivingRoom", "instanceid": "LivingRoom-1",
                                "children": children}]},
        }
        with open(os.path.join(scenes, name + ".json"), "w") as f:
            f.write(text if text is not None else json.dumps(doc, indent=1))

    floor = {"ref": "m/floor", "pos": [0, 0, 0], "rot": [0, 0, 0, 1], "scale": [1, 1, 1]}
    tetra = {"ref": "f/tetra", "pos": [1, 0, 1], "rot": [0, 0.38268343, 0, 0.92387953], "scale": [1, 1, 1]}
    scene("good_scene", [floor, tetra])
    scene("missing_model", [floor, tetra, {"ref": "f/gone", "pos": [2, 0, 2], "rot": [0, 0, 0, 1]}])
    scene("unknown_ref", [floor, {"ref": "nobody/0", "pos": [0, 0, 0]}])
    scene("zero_quaternion", [floor, dict(tetra, rot=[0, 0, 0, 0])])
    scene("malformed", [], text='{"uid": "malformed", "scene": {"room": [ {"type": "Bedroom",\n')
    scene("only_missing_models", [{"ref": "f/gone", "pos": [2, 0, 2]}])


if __name__ == "__main__":
    files()
    front3d()
