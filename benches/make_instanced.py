"""Writes a scene of N instances of one mesh of about M triangles, placed by
EXT_mesh_gpu_instancing on a grid (random rotations and scales), lit by a sun:
the load-time and memory figures of BENCHMARKS.md ("Instancing"). With N = 1 the
mesh is a plain node, without the extension (the compressed-file figures start
from it).

    python3 benches/make_instanced.py OUT.glb --instances N --triangles M
"""
import argparse
import json
import math
import random
import struct

ap = argparse.ArgumentParser()
ap.add_argument("out")
ap.add_argument("--instances", type=int, required=True)
ap.add_argument("--triangles", type=int, required=True)
a = ap.parse_args()

# A latitude-longitude sphere of about the triangles asked for.
rings = max(2, int(math.sqrt(a.triangles / 2)))
segs = max(3, a.triangles // (2 * rings))
pos = []
for i in range(rings + 1):
    th = math.pi * i / rings
    for j in range(segs + 1):
        ph = 2 * math.pi * j / segs
        pos.append((math.sin(th) * math.cos(ph), math.cos(th), math.sin(th) * math.sin(ph)))
idx = []
for i in range(rings):
    for j in range(segs):
        a0 = i * (segs + 1) + j
        b0 = a0 + segs + 1
        if i > 0:
            idx += [a0, a0 + 1, b0]
        if i < rings - 1:
            idx += [a0 + 1, b0 + 1, b0]
side = math.ceil(math.sqrt(a.instances))
rng = random.Random(1)
tr, ro, sc = [], [], []
for k in range(a.instances):
    x, z = k % side, k // side
    tr.append((3.0 * (x - side / 2), 0.0, 3.0 * (z - side / 2)))
    h = rng.uniform(0, math.pi)
    ro.append((0.0, math.sin(h), 0.0, math.cos(h)))
    s = rng.uniform(0.5, 1.2)
    sc.append((s, s, s))

blob = bytearray()
views, accessors = [], []


def add(fmt, rows, type_, ctype=5126, minmax=False, target=None):
    while len(blob) % 4:
        blob.append(0)
    start = len(blob)
    for r in rows:
        blob.extend(struct.pack("<" + fmt, *r))
    views.append({"buffer": 0, "byteOffset": start, "byteLength": len(blob) - start})
    if target:
        views[-1]["target"] = target
    acc = {"bufferView": len(views) - 1, "componentType": ctype, "count": len(rows), "type": type_}
    if minmax:
        acc["min"] = [min(r[i] for r in rows) for i in range(len(rows[0]))]
        acc["max"] = [max(r[i] for r in rows) for i in range(len(rows[0]))]
    accessors.append(acc)
    return len(accessors) - 1


P = add("fff", pos, "VEC3", minmax=True, target=34962)
N = add("fff", pos, "VEC3", target=34962)
I = add("I", [(i,) for i in idx], "SCALAR", ctype=5125, target=34963)
if a.instances > 1:
    T = add("fff", tr, "VEC3")
    R = add("ffff", ro, "VEC4")
    S = add("fff", sc, "VEC3")
    mesh_node = {"mesh": 0, "extensions": {"EXT_mesh_gpu_instancing": {"attributes": {"TRANSLATION": T, "ROTATION": R, "SCALE": S}}}}
else:
    mesh_node = {"mesh": 0}
doc = {
    "asset": {"version": "2.0", "generator": "halfway benches/make_instanced.py"},
    "extensionsUsed": (["EXT_mesh_gpu_instancing"] if a.instances > 1 else []) + ["KHR_lights_punctual"],
    "extensions": {"KHR_lights_punctual": {"lights": [{"type": "directional", "intensity": 3}]}},
    "scene": 0,
    "scenes": [{"nodes": [0, 1]}],
    "nodes": [
        mesh_node,
        {"rotation": [-0.3826834, 0, 0, 0.9238795], "extensions": {"KHR_lights_punctual": {"light": 0}}},
    ],
    "meshes": [{"primitives": [{"attributes": {"POSITION": P, "NORMAL": N}, "indices": I}]}],
    "buffers": [{"byteLength": len(blob)}],
    "bufferViews": views,
    "accessors": accessors,
}
js = json.dumps(doc).encode()
js += b" " * (-len(js) % 4)
blob += b"\0" * (-len(blob) % 4)
with open(a.out, "wb") as f:
    f.write(b"glTF" + struct.pack("<II", 2, 12 + 8 + len(js) + 8 + len(blob)))
    f.write(struct.pack("<I", len(js)) + b"JSON" + js)
    f.write(struct.pack("<I", len(blob)) + b"BIN\0" + bytes(blob))
print(f"{a.out}: {a.instances} instances of {len(idx) // 3} triangles")
