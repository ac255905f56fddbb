#!/usr/bin/env python3
"""Writes furnace.gltf: the inside of a closed sphere (radius 1, an icosphere of 1280
triangles) whose Lambertian surface has albedo 0.5 and emits radiance 1 on both sides,
seen from a camera at the centre. Every point inside has radiance Le / (1 − ρ) = 2."""
import base64, json, math, struct

def icosphere(levels):
    t = (1 + 5 ** 0.5) / 2
    v = [(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0), (0, -1, t), (0, 1, t),
         (0, -1, -t), (0, 1, -t), (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)]
    v = [tuple(c / math.sqrt(sum(x * x for x in p)) for c in p) for p in v]
    f = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4),
         (11, 10, 2), (10, 7, 6), (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8),
         (3, 8, 9), (4, 9, 5), (2, 4, 11), (6, 2, 10), (8, 6, 7), (9, 8, 1)]
    for _ in range(levels):
        cache, nf = {}, []
        def mid(a, b):
            key = (min(a, b), max(a, b))
            if key not in cache:
                p = [(v[a][i] + v[b][i]) / 2 for i in range(3)]
                n = math.sqrt(sum(x * x for x in p))
                v.append(tuple(x / n for x in p))
                cache[key] = len(v) - 1
            return cache[key]
        for a, b, c in f:
            ab, bc, ca = mid(a, b), mid(b, c), mid(c, a)
            nf += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
        f = nf
    return v, f

v, f = icosphere(3)
pos = b"".join(struct.pack("<3f", *p) for p in v)
idx = b"".join(struct.pack("<3I", *t) for t in f)
buf = pos + idx
mins = [min(p[i] for p in v) for i in range(3)]
maxs = [max(p[i] for p in v) for i in range(3)]
doc = {
    "asset": {"version": "2.0", "generator": "halfway scenes/furnace/make_furnace.py"},
    "extensionsUsed": ["KHR_materials_specular"],
    "scene": 0,
    "scenes": [{"nodes": [0, 1]}],
    "nodes": [{"name": "sphere", "mesh": 0}, {"name": "camera", "camera": 0}],
    "cameras": [{"type": "perspective", "perspective": {"yfov": 1.2, "aspectRatio": 1.0, "znear": 0.001}}],
    "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1, "material": 0}]}],
    "materials": [{
        "name": "furnace wall", "doubleSided": True,
        "pbrMetallicRoughness": {"baseColorFactor": [0.5, 0.5, 0.5, 1], "metallicFactor": 0, "roughnessFactor": 1},
        "emissiveFactor": [1, 1, 1],
        "extensions": {"KHR_materials_specular": {"specularFactor": 0}},
    }],
    "buffers": [{"byteLength": len(buf), "uri": "data:application/octet-stream;base64," + base64.b64encode(buf).decode()}],
    "bufferViews": [
        {"buffer": 0, "byteOffset": 0, "byteLength": len(pos), "target": 34962},
        {"buffer": 0, "byteOffset": len(pos), "byteLength": len(idx), "target": 34963},
    ],
    "accessors": [
        {"bufferView": 0, "componentType": 5126, "count": len(v), "type": "VEC3", "min": mins, "max": maxs},
        {"bufferView": 1, "componentType": 5125, "count": 3 * len(f), "type": "SCALAR"},
    ],
}
with open(__file__.replace("make_furnace.py", "furnace.gltf"), "w") as out:
    json.dump(doc, out, indent=1)
