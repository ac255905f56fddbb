"""Writes rigged.gltf: a skinned, morphed column and an animated box, built to exercise
what the loader's posing must get right (two joint sets of different component types,
normalized weights, a sparse morph target, morph weights animated by CUBICSPLINE,
rotations by LINEAR (slerp) and CUBICSPLINE from normalized shorts, STEP translation,
a matrix parent nothing animates, a skinned node whose own transform is ignored, and
three instances of one mesh by EXT_mesh_gpu_instancing).

    python3 tests/data/animation/make_rigged.py && gltf-validator tests/data/animation/rigged.gltf
"""
import base64
import json
import math
import struct
from pathlib import Path

blob = bytearray()
views = []
accessors = []


def add(data: bytes, target=None):
    while len(blob) % 4:
        blob.append(0)
    views.append({"buffer": 0, "byteOffset": len(blob), "byteLength": len(data)})
    if target:
        views[-1]["target"] = target
    blob.extend(data)
    return len(views) - 1


def accessor(fmt, ctype, type_, rows, normalized=False, target=None, minmax=False):
    data = b"".join(struct.pack("<" + fmt, *r) for r in rows)
    a = {"bufferView": add(data, target), "componentType": ctype, "count": len(rows), "type": type_}
    if normalized:
        a["normalized"] = True
    if minmax:
        n = len(rows[0])
        a["min"] = [min(r[i] for r in rows) for i in range(n)]
        a["max"] = [max(r[i] for r in rows) for i in range(n)]
    accessors.append(a)
    return len(accessors) - 1


FLOAT, U8, U16, I16 = 5126, 5121, 5123, 5122

# The column: 4 rings of 4 vertices at heights 0, 1, 2, 3, radius 0.25.
pos, nrm, tan, j0, w0, j1, w1 = [], [], [], [], [], [], []
for ring in range(4):
    for k in range(4):
        a = k * math.pi / 2
        pos.append((0.25 * math.cos(a), float(ring), 0.25 * math.sin(a)))
        nrm.append((math.cos(a), 0.0, math.sin(a)))
        tan.append((-math.sin(a), 0.0, math.cos(a), 1.0 if k % 2 == 0 else -1.0))
        # Set 0 (bytes, normalized byte weights): ring 0 all root, then blends.
        lo = [(0, 0, 0, 0), (0, 1, 0, 0), (1, 2, 0, 0), (2, 0, 0, 0)][ring]
        wl = [(255, 0, 0, 0), (128, 127, 0, 0), (100, 80, 0, 0), (200, 0, 0, 0)][ring]
        j0.append(lo)
        w0.append(wl)
        # Set 1 (shorts, float weights): what set 0 leaves.
        rest = 1.0 - sum(wl) / 255.0
        j1.append((0, 0, 0, 0))
        w1.append((rest, 0.0, 0.0, 0.0))
idx = []
for ring in range(3):
    for k in range(4):
        a, b = ring * 4 + k, ring * 4 + (k + 1) % 4
        c, d = a + 4, b + 4
        idx += [a, c, b, b, c, d]

P = accessor("fff", FLOAT, "VEC3", pos, target=34962, minmax=True)
N = accessor("fff", FLOAT, "VEC3", nrm, target=34962)
T = accessor("ffff", FLOAT, "VEC4", tan, target=34962)
J0 = accessor("BBBB", U8, "VEC4", j0, target=34962)
W0 = accessor("BBBB", U8, "VEC4", w0, normalized=True, target=34962)
J1 = accessor("HHHH", U16, "VEC4", j1, target=34962)
W1 = accessor("ffff", FLOAT, "VEC4", w1, target=34962)
I = accessor("H", U16, "SCALAR", [(i,) for i in idx], target=34963)

# Morph target 0: sparse, pushes the top ring out along x.
sp_idx = [12, 13, 14, 15]
sp_val = [(0.5, 0.0, 0.0), (0.5, 0.1, 0.0), (0.5, 0.0, 0.0), (0.5, -0.1, 0.0)]
iv = add(struct.pack("<4H", *sp_idx))
vv = add(b"".join(struct.pack("<3f", *v) for v in sp_val))
accessors.append({
    "componentType": FLOAT, "count": 16, "type": "VEC3",
    "min": [0.0, -0.1, 0.0], "max": [0.5, 0.1, 0.0],
    "sparse": {"count": 4, "indices": {"bufferView": iv, "componentType": U16},
               "values": {"bufferView": vv}},
})
M0 = len(accessors) - 1
# Morph target 1: every vertex up by 0.2 and its normal and tangent tilted.
d1 = [(0.0, 0.2, 0.0)] * 16
M1 = accessor("fff", FLOAT, "VEC3", d1, minmax=True)
M1N = accessor("fff", FLOAT, "VEC3", [(0.0, 0.3, 0.0)] * 16)
M1T = accessor("fff", FLOAT, "VEC3", [(0.0, 0.0, 0.2)] * 16)

# Joints: root at the origin, mid at y=1, tip at y=2 (children chain).
def inverse_translation(y):
    return (1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, -y, 0, 1)
IBM = accessor("16f", FLOAT, "MAT4", [inverse_translation(0), inverse_translation(1), inverse_translation(2)])

# The box.
bpos = [(x, y, z) for x in (-0.3, 0.3) for y in (-0.3, 0.3) for z in (-0.3, 0.3)]
bidx = [0, 1, 3, 0, 3, 2, 4, 6, 7, 4, 7, 5, 0, 4, 5, 0, 5, 1, 2, 3, 7, 2, 7, 6, 0, 2, 6, 0, 6, 4, 1, 5, 7, 1, 7, 3]
BP = accessor("fff", FLOAT, "VEC3", bpos, target=34962, minmax=True)
BI = accessor("H", U16, "SCALAR", [(i,) for i in bidx], target=34963)

# Animation "Pose".
times3 = [(0.0,), (1.0,), (2.5,)]
TIN = accessor("f", FLOAT, "SCALAR", times3, minmax=True)
def qz(deg):
    h = math.radians(deg) / 2
    return (0.0, 0.0, math.sin(h), math.cos(h))
ROT_ROOT = accessor("ffff", FLOAT, "VEC4", [qz(0), qz(40), qz(-170)])
# Mid translation, CUBICSPLINE: (in, value, out) per key.
mid_tr = [(0, 0, 0), (0, 1, 0), (0.5, 0, 0),
          (0.2, 0, 0), (0.3, 1.2, 0), (0, 0, 0.4),
          (0, 0, -1), (0, 0.8, 0.2), (0, 0, 0)]
TR_MID = accessor("fff", FLOAT, "VEC3", mid_tr)
# Tip rotation about X, LINEAR, as normalized shorts.
def qx16(deg):
    h = math.radians(deg) / 2
    return (round(math.sin(h) * 32767), 0, 0, round(math.cos(h) * 32767))
ROT_TIP = accessor("hhhh", I16, "VEC4", [qx16(0), qx16(-60), qx16(30)], normalized=True)
# Morph weights, CUBICSPLINE, two targets: 3 keys × (in, value, out) × 2.
wts = [(0.0,), (0.0,), (0.0,), (0.0,), (1.0,), (0.0,),
       (0.5,), (-0.5,), (1.0,), (0.3,), (0.0,), (0.0,),
       (0.0,), (0.0,), (0.2,), (0.9,), (0.0,), (0.0,)]
WTS = accessor("f", FLOAT, "SCALAR", wts)

# Animation "Box".
times2 = [(0.5,), (2.0,)]
TIN2 = accessor("f", FLOAT, "SCALAR", times2, minmax=True)
BOX_TR = accessor("fff", FLOAT, "VEC3", [(2.0, 0.0, 0.0), (2.0, 1.5, -1.0)])
def qy(deg):
    h = math.radians(deg) / 2
    return (0.0, math.sin(h), 0.0, math.cos(h))
# CUBICSPLINE rotation: (in, value, out) per key, tangents in quaternion units/s.
box_rot = [(0, 0, 0, 0), qy(10), (0, 0.3, 0, 0), (0, 0.1, 0, 0), qy(120), (0, 0, 0, 0)]
BOX_ROT = accessor("ffff", FLOAT, "VEC4", box_rot)
BOX_SC = accessor("fff", FLOAT, "VEC3", [(1.0, 1.0, 1.0), (0.5, 2.0, 1.0)])

# Three instances of the box under the matrix node (EXT_mesh_gpu_instancing), the
# rotations as normalized shorts.
INST_T = accessor("fff", FLOAT, "VEC3", [(0, 0, 0), (1, 0, 0), (0, 0.5, 2)])
def qy16(deg):
    h = math.radians(deg) / 2
    return (0, round(math.sin(h) * 32767), 0, round(math.cos(h) * 32767))
INST_R = accessor("hhhh", I16, "VEC4", [qy16(0), qy16(45), qy16(-100)], normalized=True)
INST_S = accessor("fff", FLOAT, "VEC3", [(1, 1, 1), (0.5, 0.5, 0.5), (1, 3, 1)])

gltf = {
    "asset": {"version": "2.0", "generator": "halfway tests/data/animation/make_rigged.py"},
    "extensionsUsed": ["EXT_mesh_gpu_instancing"],
    "scene": 0,
    "scenes": [{"nodes": [0, 4, 5]}],
    "nodes": [
        {"name": "root", "children": [1], "rotation": list(qz(5))},
        {"name": "mid", "translation": [0, 1, 0], "children": [2]},
        {"name": "tip", "translation": [0, 1, 0]},
        {"name": "column", "mesh": 0, "skin": 0},
        # The skinned node sits under a moved parent: neither transform applies.
        {"name": "frame", "matrix": [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 5, 5, 5, 1], "children": [3, 6]},
        {"name": "box", "mesh": 1, "translation": [2, 0, 0], "rotation": list(qy(10)), "scale": [1, 1, 1]},
        {"name": "box under the matrix", "mesh": 1, "translation": [0, -5, -7],
         "extensions": {"EXT_mesh_gpu_instancing": {"attributes": {
             "TRANSLATION": INST_T, "ROTATION": INST_R, "SCALE": INST_S}}}},
    ],
    "meshes": [
        {"name": "column", "weights": [0.25, 0.0], "primitives": [{
            "attributes": {"POSITION": P, "NORMAL": N, "TANGENT": T, "JOINTS_0": J0, "WEIGHTS_0": W0,
                           "JOINTS_1": J1, "WEIGHTS_1": W1},
            "indices": I,
            "targets": [{"POSITION": M0}, {"POSITION": M1, "NORMAL": M1N, "TANGENT": M1T}],
        }]},
        {"name": "box", "primitives": [{"attributes": {"POSITION": BP}, "indices": BI}]},
    ],
    "skins": [{"joints": [0, 1, 2], "inverseBindMatrices": IBM, "skeleton": 0}],
    "animations": [
        {"name": "Pose",
         "samplers": [
             {"input": TIN, "output": ROT_ROOT, "interpolation": "LINEAR"},
             {"input": TIN, "output": TR_MID, "interpolation": "CUBICSPLINE"},
             {"input": TIN, "output": ROT_TIP},
             {"input": TIN, "output": WTS, "interpolation": "CUBICSPLINE"},
         ],
         "channels": [
             {"sampler": 0, "target": {"node": 0, "path": "rotation"}},
             {"sampler": 1, "target": {"node": 1, "path": "translation"}},
             {"sampler": 2, "target": {"node": 2, "path": "rotation"}},
             {"sampler": 3, "target": {"node": 3, "path": "weights"}},
         ]},
        {"name": "Box",
         "samplers": [
             {"input": TIN2, "output": BOX_TR, "interpolation": "STEP"},
             {"input": TIN2, "output": BOX_ROT, "interpolation": "CUBICSPLINE"},
             {"input": TIN2, "output": BOX_SC},
         ],
         "channels": [
             {"sampler": 0, "target": {"node": 5, "path": "translation"}},
             {"sampler": 1, "target": {"node": 5, "path": "rotation"}},
             {"sampler": 2, "target": {"node": 5, "path": "scale"}},
         ]},
    ],
    "bufferViews": views,
    "accessors": accessors,
    "buffers": [{"byteLength": len(blob),
                 "uri": "data:application/octet-stream;base64," + base64.b64encode(bytes(blob)).decode()}],
}
out = Path(__file__).with_name("rigged.gltf")
out.write_text(json.dumps(gltf, indent=1) + "\n")
print(out)
