#!/usr/bin/env python3
"""Writes a glTF scene as a Mitsuba 3 scene, to time Mitsuba on the same scene side by side.

  python3 benches/mitsuba_export.py SCENE.gltf OUT_DIR [--spp N] [--res N]
      [--env FILE.hdr [--env-rotate DEG] [--env-strength K] [--env-replicate K] | --env-color R,G,B]

OUT_DIR/mitsuba.xml and OUT_DIR/meshes/*.ply. Only materials whose meaning is the same in
both renderers are accepted (the unambiguous subset of ../shared/scenes/README.md):
Lambertian (KHR_materials_specular 0), perfect mirror (metallic 1, roughness 0, white),
smooth glass (transmission 1, roughness 0, KHR_materials_volume, KHR_materials_ior) and
emitters (KHR_materials_emissive_strength; one-sided unless doubleSided), and halfway's
environment options as Mitsuba's `envmap` (or `constant`) emitter. Anything else,
a glossy floor say, is refused with the material's name: the two renderers' glossy
models differ, so their images would. Not a dependency of the renderer (numpy only)."""
import argparse, base64, json, math, os, struct, sys

import numpy as np

COMPONENTS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}
DTYPES = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}


def fail(path, what):
    sys.exit(f"mitsuba_export: {path}: {what}")


def load_buffers(doc, path):
    out = []
    for b in doc["buffers"]:
        uri = b.get("uri", "")
        if uri.startswith("data:"):
            out.append(base64.b64decode(uri.split(",", 1)[1]))
        else:
            with open(os.path.join(os.path.dirname(path), uri), "rb") as f:
                out.append(f.read())
    return out


def accessor(doc, buffers, i):
    a = doc["accessors"][i]
    v = doc["bufferViews"][a["bufferView"]]
    n = COMPONENTS[a["type"]]
    dt = np.dtype(DTYPES[a["componentType"]])
    start = v.get("byteOffset", 0) + a.get("byteOffset", 0)
    stride = v.get("byteStride", n * dt.itemsize)
    raw = buffers[v["buffer"]]
    rows = [np.frombuffer(raw, dt, n, start + k * stride) for k in range(a["count"])]
    return np.array(rows).reshape(a["count"], n)


def node_matrix(node):
    if "matrix" in node:
        return np.array(node["matrix"], dtype=float).reshape(4, 4).T
    t = np.eye(4)
    t[:3, 3] = node.get("translation", [0, 0, 0])
    x, y, z, w = node.get("rotation", [0, 0, 0, 1])
    r = np.eye(4)
    r[:3, :3] = [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                 [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                 [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]
    s = np.diag(list(node.get("scale", [1, 1, 1])) + [1])
    return t @ r @ s


def bsdf_xml(path, m, mid):
    """Mitsuba BSDF (and emitter) for glTF material `m`, or exits naming it."""
    name = m.get("name", f"material {mid}")
    pbr = m.get("pbrMetallicRoughness", {})
    base = pbr.get("baseColorFactor", [1, 1, 1, 1])[:3]
    metallic = pbr.get("metallicFactor", 1.0)
    rough = pbr.get("roughnessFactor", 1.0)
    ext = m.get("extensions", {})
    spec = ext.get("KHR_materials_specular", {}).get("specularFactor", 1.0)
    trans = ext.get("KHR_materials_transmission", {}).get("transmissionFactor", 0.0)
    two = m.get("doubleSided", False)
    rgb = ", ".join(f"{c:.6g}" for c in base)
    if trans == 1.0 and rough == 0.0 and metallic == 0.0 and "KHR_materials_volume" in ext:
        ior = ext.get("KHR_materials_ior", {}).get("ior", 1.5)
        inner = f'<bsdf type="dielectric" id="m{mid}"><float name="int_ior" value="{ior}"/>' \
                f'<float name="ext_ior" value="1.0"/></bsdf>'
        return inner, None
    if metallic == 1.0 and rough == 0.0 and base == [1, 1, 1] and trans == 0.0:
        inner = f'<bsdf type="conductor" id="m{mid}"><string name="material" value="none"/></bsdf>'
    elif metallic == 0.0 and spec == 0.0 and trans == 0.0:
        inner = f'<bsdf type="diffuse" id="m{mid}"><rgb name="reflectance" value="{rgb}"/></bsdf>'
    else:
        fail(path, f"material '{name}' is not Lambertian, a mirror or smooth glass "
                   "(metallic, roughness, specular or transmission): its meaning differs between renderers")
    if two:
        plain = inner.replace(f' id="m{mid}"', "")
        inner = f'<bsdf type="twosided" id="m{mid}">{plain}</bsdf>'
    emitter = None
    e = m.get("emissiveFactor", [0, 0, 0])
    if max(e) > 0:
        if two:
            fail(path, f"emitter '{name}' is double-sided: Mitsuba's area lights emit on one side")
        k = ext.get("KHR_materials_emissive_strength", {}).get("emissiveStrength", 1.0)
        emitter = ", ".join(f"{c * k:.6g}" for c in e)
    return inner, emitter


def environment_xml(args):
    """halfway's environment as a Mitsuba emitter. Mitsuba's envmap reads direction d
    at u = atan2(d.x, -d.z) / 2pi, halfway at u = 1/2 + atan2(d.z, d.x) / 2pi (both
    +Y up, v = acos(d.y) / pi): the same texel once Mitsuba's map is turned 90 degrees
    about +Y, and both turn right-handedly by --env-rotate on top of that."""
    if args.env and args.env_color:
        sys.exit("mitsuba_export: --env and --env-color exclude each other")
    if args.env_color:
        rgb = ", ".join(f"{float(c) * args.env_strength:.6g}" for c in args.env_color.split(","))
        return [f'<emitter type="constant"><rgb name="radiance" value="{rgb}"/></emitter>']
    if not args.env:
        return []
    path = os.path.abspath(args.env)
    if args.env_replicate > 1:
        path = replicated_map(path, args.env_replicate, args.out)
    return [f'<emitter type="envmap"><string name="filename" value="{path}"/>'
            f'<float name="scale" value="{args.env_strength:.9g}"/>'
            f'<transform name="to_world"><rotate y="1" angle="{90.0 + args.env_rotate:.9g}"/></transform>'
            f'</emitter>']


def replicated_map(path, k, out):
    """The map with each texel repeated k x k times, as OUT/env.exr: Mitsuba's envmap
    filters bilinearly, halfway looks texels up nearest; on the repeated map the two
    differ only within half a fine texel of each coarse texel's edge (reads the map
    with Mitsuba itself)."""
    import mitsuba as mi
    mi.set_variant("scalar_rgb")
    img = np.array(mi.Bitmap(path).convert(mi.Bitmap.PixelFormat.RGB, mi.Struct.Type.Float32, False))
    img = np.repeat(np.repeat(img, k, axis=0), k, axis=1)
    dst = os.path.join(os.path.abspath(out), "env.exr")
    mi.Bitmap(np.ascontiguousarray(img, dtype=np.float32)).write(dst)
    return dst


def write_ply(path, p, n, tris):
    with open(path, "wb") as f:
        head = ["ply", "format binary_little_endian 1.0", f"element vertex {len(p)}",
                "property float x", "property float y", "property float z"]
        if n is not None:
            head += ["property float nx", "property float ny", "property float nz"]
        head += [f"element face {len(tris)}", "property list uchar int vertex_indices", "end_header"]
        f.write(("\n".join(head) + "\n").encode())
        verts = p if n is None else np.hstack([p, n])
        f.write(verts.astype("<f4").tobytes())
        for t in tris:
            f.write(struct.pack("<B3i", 3, *map(int, t)))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scene")
    ap.add_argument("out")
    ap.add_argument("--spp", type=int, default=64)
    ap.add_argument("--res", type=int, default=256)
    ap.add_argument("--env", help="an equirectangular .hdr or .exr, as halfway's --env")
    ap.add_argument("--env-rotate", type=float, default=0.0)
    ap.add_argument("--env-strength", type=float, default=1.0)
    ap.add_argument("--env-color", help="R,G,B: a uniform environment, as halfway's --env-color")
    ap.add_argument("--env-replicate", type=int, default=1, metavar="K",
                    help="give Mitsuba the map with each texel repeated K x K times, so that its "
                         "bilinear lookup matches halfway's nearest one (needs the mitsuba module)")
    args = ap.parse_args()
    with open(args.scene) as f:
        doc = json.load(f)
    buffers = load_buffers(doc, args.scene)
    os.makedirs(os.path.join(args.out, "meshes"), exist_ok=True)
    mats = [bsdf_xml(args.scene, m, i) for i, m in enumerate(doc.get("materials", []))]
    shapes, sensor = [], None
    roots = doc["scenes"][doc.get("scene", 0)]["nodes"]
    stack = [(i, np.eye(4)) for i in roots]
    while stack:
        ni, parent = stack.pop()
        node = doc["nodes"][ni]
        world = parent @ node_matrix(node)
        stack += [(c, world) for c in node.get("children", [])]
        if "camera" in node:
            cam = doc["cameras"][node["camera"]]
            if cam["type"] != "perspective":
                fail(args.scene, "only perspective cameras are exported")
            o, fwd, up = world[:3, 3], -world[:3, 2], world[:3, 1]
            fov = math.degrees(cam["perspective"]["yfov"])
            t = o + fwd
            sensor = (f'<sensor type="perspective"><string name="fov_axis" value="y"/>'
                      f'<float name="fov" value="{fov:.6g}"/>'
                      f'<transform name="to_world"><lookat origin="{o[0]:.9g}, {o[1]:.9g}, {o[2]:.9g}" '
                      f'target="{t[0]:.9g}, {t[1]:.9g}, {t[2]:.9g}" up="{up[0]:.9g}, {up[1]:.9g}, {up[2]:.9g}"/>'
                      f'</transform><sampler type="independent"><integer name="sample_count" value="$spp"/>'
                      f'</sampler><film type="hdrfilm"><integer name="width" value="$res"/>'
                      f'<integer name="height" value="$res"/><string name="pixel_format" value="rgb"/>'
                      f'<rfilter type="box"/></film></sensor>')
        if "mesh" not in node:
            continue
        for k, prim in enumerate(doc["meshes"][node["mesh"]]["primitives"]):
            if prim.get("mode", 4) != 4:
                fail(args.scene, f"node '{node.get('name', ni)}': only triangle lists are exported")
            p = accessor(doc, buffers, prim["attributes"]["POSITION"]).astype(float)
            p = (np.hstack([p, np.ones((len(p), 1))]) @ world.T)[:, :3]
            n = None
            if "NORMAL" in prim["attributes"]:
                normal = np.linalg.inv(world[:3, :3]).T
                n = accessor(doc, buffers, prim["attributes"]["NORMAL"]).astype(float) @ normal.T
                n /= np.linalg.norm(n, axis=1, keepdims=True)
            idx = accessor(doc, buffers, prim["indices"]).ravel() if "indices" in prim else np.arange(len(p))
            tris = idx.reshape(-1, 3)
            if np.linalg.det(world[:3, :3]) < 0:
                tris = tris[:, [0, 2, 1]]
            fname = f"meshes/node{ni}_{k}.ply"
            write_ply(os.path.join(args.out, fname), p, n, tris)
            mid = prim.get("material")
            if mid is None:
                fail(args.scene, f"node '{node.get('name', ni)}' has no material")
            emitter = mats[mid][1]
            em = f'<emitter type="area"><rgb name="radiance" value="{emitter}"/></emitter>' if emitter else ""
            flat = '' if n is not None else '<boolean name="face_normals" value="true"/>'
            shapes.append(f'<shape type="ply"><string name="filename" value="{fname}"/>{flat}'
                          f'<ref id="m{mid}"/>{em}</shape>')
    if sensor is None:
        fail(args.scene, "no camera")
    xml = ['<?xml version="1.0" encoding="utf-8"?>',
           f"<!-- {os.path.basename(args.scene)} for Mitsuba 3, written by benches/mitsuba_export.py -->",
           '<scene version="3.0.0">', f'<default name="spp" value="{args.spp}"/>',
           f'<default name="res" value="{args.res}"/>', '<default name="max_depth" value="64"/>',
           '<integrator type="path"><integer name="max_depth" value="$max_depth"/></integrator>', sensor]
    xml += [m[0] for m in mats] + shapes + environment_xml(args) + ["</scene>"]
    with open(os.path.join(args.out, "mitsuba.xml"), "w") as f:
        f.write("\n".join(xml) + "\n")
    print(f"{args.out}/mitsuba.xml: {len(shapes)} shapes, {len(mats)} materials")


if __name__ == "__main__":
    main()
