"""Independent posed vertices for the loader's animation tests.

Reads each case's glTF with pygltflib, samples its animations, applies morph targets
and skins as the glTF 2.0 specification states them (§3.7.2.2, §3.7.3, Appendix C),
and writes every mesh instance's world-space positions, normals and tangents, in the order a
pre-order walk of the scene's nodes meets them, to expected.json. Written apart from
the Rust loader, in numpy and double precision, to check it vertex by vertex.

    pip install pygltflib numpy
    python3 tests/data/animation/pose_reference.py
"""
import base64
import json
from pathlib import Path

import numpy as np
import pygltflib

HERE = Path(__file__).parent
ROOT = HERE.parent.parent.parent
CORPUS = ROOT / "tests/corpus/blender-roundtrip"

COMPONENTS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}
DTYPES = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}


class File:
    def __init__(self, path):
        self.path = Path(path)
        self.g = pygltflib.GLTF2().load(str(path))
        # pygltflib's Node has no `weights`: those are read from the JSON itself.
        self.json = json.loads(self.path.read_text())
        self.buffers = []
        for b in self.g.buffers:
            if b.uri is None:
                self.buffers.append(self.g.binary_blob())
            elif b.uri.startswith("data:"):
                self.buffers.append(base64.b64decode(b.uri.split(",", 1)[1]))
            else:
                self.buffers.append((self.path.parent / b.uri).read_bytes())

    def view(self, index, offset, count, dtype, n):
        v = self.g.bufferViews[index]
        data = self.buffers[v.buffer]
        start = (v.byteOffset or 0) + offset
        size = np.dtype(dtype).itemsize * n
        stride = v.byteStride or size
        rows = [np.frombuffer(data, dtype, n, start + i * stride) for i in range(count)]
        return np.array(rows).reshape(count, n)

    def read(self, index):
        a = self.g.accessors[index]
        n = COMPONENTS[a.type]
        dtype = DTYPES[a.componentType]
        if a.bufferView is None:
            raw = np.zeros((a.count, n), dtype)
        else:
            raw = self.view(a.bufferView, a.byteOffset or 0, a.count, dtype, n).copy()
        if a.sparse:
            s = a.sparse
            idx = self.view(s.indices.bufferView, s.indices.byteOffset or 0, s.count, DTYPES[s.indices.componentType], 1)[:, 0]
            val = self.view(s.values.bufferView, s.values.byteOffset or 0, s.count, dtype, n)
            raw[idx] = val
        out = raw.astype(np.float64)
        if a.normalized:
            out = {np.int8: lambda x: np.maximum(x / 127.0, -1.0), np.uint8: lambda x: x / 255.0,
                   np.int16: lambda x: np.maximum(x / 32767.0, -1.0), np.uint16: lambda x: x / 65535.0}[dtype](out)
        return out


def quat_to_matrix(q):
    x, y, z, w = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def trs(t, r, s):
    m = np.eye(4)
    m[:3, :3] = quat_to_matrix(r) * np.asarray(s)[None, :]
    m[:3, 3] = t
    return m


def sample(times, values, interp, t, is_rotation, width):
    """Appendix C of the specification, written out."""
    k_count = len(times)
    if interp == "CUBICSPLINE":
        v = values.reshape(k_count, 3, width)
        key = lambda k: v[k, 1]
    else:
        v = values.reshape(k_count, width)
        key = lambda k: v[k]
    if t <= times[0] or k_count == 1:
        out = key(0)
    elif t >= times[-1]:
        out = key(k_count - 1)
    else:
        k = int(np.searchsorted(times, t, side="right")) - 1
        t0, t1 = times[k], times[k + 1]
        td = t1 - t0
        u = (t - t0) / td
        if interp == "STEP":
            out = key(k)
        elif interp == "LINEAR":
            a, b = key(k), key(k + 1)
            if is_rotation:
                a = a / np.linalg.norm(a)
                b = b / np.linalg.norm(b)
                d = float(np.dot(a, b))
                if d < 0:
                    b, d = -b, -d
                if d > 1 - 1e-12:
                    out = a + u * (b - a)
                else:
                    th = np.arccos(min(d, 1.0))
                    out = (np.sin((1 - u) * th) * a + np.sin(u * th) * b) / np.sin(th)
            else:
                out = (1 - u) * a + u * b
        else:
            p0, m0 = v[k, 1], v[k, 2] * td
            p1, m1 = v[k + 1, 1], v[k + 1, 0] * td
            out = ((2 * u**3 - 3 * u**2 + 1) * p0 + (u**3 - 2 * u**2 + u) * m0
                   + (-2 * u**3 + 3 * u**2) * p1 + (u**3 - u**2) * m1)
    out = np.array(out, dtype=np.float64)
    if is_rotation:
        out = out / np.linalg.norm(out)
    return out


def pose(f, animation, time):
    g = f.g
    local = []
    weights = []
    animated = [False] * len(g.nodes)
    t_r_s = []
    for i, n in enumerate(g.nodes):
        node_weights = f.json["nodes"][i].get("weights")
        t_r_s.append([np.array(n.translation or [0, 0, 0], float), np.array(n.rotation or [0, 0, 0, 1], float),
                      np.array(n.scale or [1, 1, 1], float)])
        weights.append(None if node_weights is None else np.array(node_weights, float))
    if animation is not None:
        chosen = range(len(g.animations)) if animation == "all" else [
            next((i for i, a in enumerate(g.animations) if a.name == animation), None)
            if not isinstance(animation, int) else animation]
        for ai in chosen:
            a = g.animations[ai]
            for c in a.channels:
                s = a.samplers[c.sampler]
                times = f.read(s.input)[:, 0]
                values = f.read(s.output).reshape(-1)
                path = c.target.path
                width = {"translation": 3, "scale": 3, "rotation": 4}.get(path)
                if width is None:
                    mesh = g.meshes[g.nodes[c.target.node].mesh]
                    width = len(mesh.primitives[0].targets)
                v = sample(times, values, s.interpolation or "LINEAR", time, path == "rotation", width)
                node = c.target.node
                if path == "weights":
                    weights[node] = v
                else:
                    animated[node] = True
                    t_r_s[node][["translation", "rotation", "scale"].index(path)] = v
    for i, n in enumerate(g.nodes):
        if n.matrix is not None and not animated[i]:
            local.append(np.array(n.matrix, float).reshape(4, 4).T)
        else:
            t, r, s = t_r_s[i]
            local.append(trs(t, r / np.linalg.norm(r), s))
    parent = {}
    for i, n in enumerate(g.nodes):
        for c in n.children or []:
            parent[c] = i

    def world(i):
        m = local[i]
        while i in parent:
            i = parent[i]
            m = local[i] @ m
        return m

    out_p, out_n, out_t = [], [], []

    def emit(p, nr, tg):
        unit = lambda v: v / np.maximum(np.linalg.norm(v, axis=1, keepdims=True), 1e-300)
        out_p.extend(p.tolist())
        out_n.extend(unit(nr).tolist() if nr is not None else [[0.0, 0.0, 0.0]] * len(p))
        out_t.extend(unit(tg).tolist() if tg is not None else [[0.0, 0.0, 0.0]] * len(p))

    def visit(i):
        n = g.nodes[i]
        if n.mesh is not None:
            mesh = g.meshes[n.mesh]
            w = weights[i] if weights[i] is not None else (np.array(mesh.weights, float) if mesh.weights else None)
            parts = []
            for prim in mesh.primitives:
                a = prim.attributes
                p = f.read(a.POSITION)
                nr = f.read(a.NORMAL) if a.NORMAL is not None else None
                if nr is not None:
                    nr = nr / np.maximum(np.linalg.norm(nr, axis=1, keepdims=True), 1e-300)
                tg = f.read(a.TANGENT)[:, :3] if a.TANGENT is not None else None
                for ti, tgt in enumerate(prim.targets or []):
                    wt = 0.0 if w is None or ti >= len(w) else w[ti]
                    if wt == 0.0:
                        continue
                    if tgt.get("POSITION") is not None:
                        p = p + wt * f.read(tgt["POSITION"])
                    if nr is not None and tgt.get("NORMAL") is not None:
                        nr = nr + wt * f.read(tgt["NORMAL"])
                    if tg is not None and tgt.get("TANGENT") is not None:
                        tg = tg + wt * f.read(tgt["TANGENT"])
                if n.skin is not None:
                    skin = g.skins[n.skin]
                    ibm = f.read(skin.inverseBindMatrices).reshape(-1, 4, 4).transpose(0, 2, 1) \
                        if skin.inverseBindMatrices is not None else np.array([np.eye(4)] * len(skin.joints))
                    jm = np.array([world(j) @ ibm[k] for k, j in enumerate(skin.joints)])
                    mats = np.zeros((len(p), 4, 4))
                    k = 0
                    while getattr(a, f"JOINTS_{k}", None) is not None:
                        jj = f.read(getattr(a, f"JOINTS_{k}")).astype(int)
                        ww = f.read(getattr(a, f"WEIGHTS_{k}"))
                        for c in range(4):
                            mats += ww[:, c, None, None] * jm[jj[:, c]]
                        k += 1
                    p = np.einsum("vij,vj->vi", mats[:, :3, :3], p) + mats[:, :3, 3]
                    if nr is not None:
                        nm = np.linalg.inv(mats[:, :3, :3]).transpose(0, 2, 1)
                        nr = np.einsum("vij,vj->vi", nm, nr)
                    if tg is not None:
                        tg = np.einsum("vij,vj->vi", mats[:, :3, :3], tg)
                    emit(p, nr, tg)
                else:
                    # EXT_mesh_gpu_instancing: each instance's TRS after the node's own.
                    inst = (f.json["nodes"][i].get("extensions") or {}).get("EXT_mesh_gpu_instancing")
                    mats = [world(i)]
                    if inst:
                        at = inst["attributes"]
                        get = lambda k, d: f.read(at[k]) if k in at else None
                        tt, rr, ss = get("TRANSLATION", 3), get("ROTATION", 4), get("SCALE", 3)
                        count = len(next(x for x in (tt, rr, ss) if x is not None))
                        mats = [world(i) @ trs(tt[k] if tt is not None else [0, 0, 0],
                                              rr[k] / np.linalg.norm(rr[k]) if rr is not None else [0, 0, 0, 1],
                                              ss[k] if ss is not None else [1, 1, 1]) for k in range(count)]
                    parts.append((p, nr, tg, mats))
            # Instances come mesh by mesh: every primitive of an instance, then the next.
            if parts:
                for k in range(len(parts[0][3])):
                    for p, nr, tg, mats in parts:
                        m = mats[k]
                        emit(p @ m[:3, :3].T + m[:3, 3],
                             None if nr is None else nr @ np.linalg.inv(m[:3, :3]),
                             None if tg is None else tg @ m[:3, :3].T)
        for c in n.children or []:
            visit(c)

    for r in g.scenes[g.scene or 0].nodes:
        visit(r)
    return out_p, out_n, out_t


CASES = [
    ("tests/data/animation/rigged.gltf", None, 0.0),
    ("tests/data/animation/rigged.gltf", "Pose", 0.4),
    ("tests/data/animation/rigged.gltf", "Pose", 1.7),
    ("tests/data/animation/rigged.gltf", "Pose", 3.0),
    ("tests/data/animation/rigged.gltf", "Box", 0.7),
    ("tests/data/animation/rigged.gltf", "Box", 1.1),
    ("tests/data/animation/rigged.gltf", "all", 1.3),
    ("03_skinned_cylinder", None, 0.0),
    ("03_skinned_cylinder", 0, 0.55),
    ("03_skinned_cylinder", 0, 1.37),
    ("01_morphed_cube", 0, 0.3),
    ("01_morphed_cube", 0, 0.95),
    ("01_cs_morph", 0, 0.5),
    ("03_all_animations", "all", 0.7),
    ("03_all_animations", "all", 1.6),
    ("06_parent-inverse-anim", "all", 0.9),
    ("07_nla-anim", "Action1", 1.2),
]

cases = []
for file, animation, time in CASES:
    path = ROOT / file if file.endswith(".gltf") else CORPUS / file / f"{file}.gltf"
    f = File(path)
    p, n, t = pose(f, animation, time)
    r = lambda rows: [[round(c, 9) for c in row] for row in rows]
    cases.append({"file": str(path.relative_to(ROOT)), "animation": animation, "time": time,
                  "positions": r(p), "normals": r(n), "tangents": r(t)})
(HERE / "expected.json").write_text(json.dumps({"cases": cases}) + "\n")
print(f"{len(cases)} cases, {sum(len(c['positions']) for c in cases)} vertices")
