"""Which way Blender's Cycles turns an equirectangular environment map, in glTF's frame:
the check behind the mapping of src/environment.rs (the image's middle column faces
+X, a quarter further +Z, its top row +Y).

  blender -b -P benches/env_orientation.py

It writes a 64 × 32 Radiance map (run-length encoded RGBE, by scenes/sky/make_sky.py's
encoder) whose band at u = 1/2 is red, at u = 3/4 green and at u = 1/4 blue, with white
top rows; renders a narrow camera at the origin looking along glTF's +X, +Z, −Z, −X and
+Y (Blender's importer maps glTF (x, y, z) to Blender (x, −z, y)); and exits non-zero
unless each view sees the colour the mapping says."""
import os, sys, tempfile

import bpy, mathutils

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "scenes", "sky"))
import make_sky  # noqa: E402

W, H = 64, 32
EXPECTED = {"+X": "red", "+Z": "green", "-Z": "blue", "-X": "grey", "+Y": "white"}
GLTF = {"+X": (1, 0, 0), "+Z": (0, 0, 1), "-Z": (0, 0, -1), "-X": (-1, 0, 0), "+Y": (0, 1, 0)}


def texel(row, col):
    u = (col + 0.5) / W
    if row < 4:
        return (1.0, 1.0, 1.0)
    for centre, colour in [(0.5, (1.0, 0.0, 0.0)), (0.75, (0.0, 1.0, 0.0)), (0.25, (0.0, 0.0, 1.0))]:
        if abs(u - centre) < 0.06:
            return colour
    return (0.1, 0.1, 0.1)


def write_map(path):
    out = bytearray(b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n") + f"-Y {H} +X {W}\n".encode()
    for row in range(H):
        texels = [make_sky.rgbe(texel(row, col)) for col in range(W)]
        out += bytes((2, 2, W >> 8, W & 255))
        for k in range(4):
            out += make_sky.rle([t[k] for t in texels])
    with open(path, "wb") as f:
        f.write(out)


def name_of(rgb):
    r, g, b = rgb
    if min(rgb) > 0.6:
        return "white"
    if max(rgb) < 0.5:
        return "grey"
    return "red" if r > max(g, b) else "green" if g > max(r, b) else "blue"


def main():
    tmp = tempfile.mkdtemp()
    hdr = os.path.join(tmp, "orientation.hdr")
    write_map(hdr)
    scene = bpy.context.scene
    for o in list(bpy.data.objects):
        bpy.data.objects.remove(o)
    world = bpy.data.worlds.new("orientation")
    scene.world = world
    world.use_nodes = True
    env = world.node_tree.nodes.new("ShaderNodeTexEnvironment")
    env.image = bpy.data.images.load(hdr)
    env.interpolation = "Closest"
    world.node_tree.links.new(env.outputs["Color"], world.node_tree.nodes["Background"].inputs["Color"])
    cam_data = bpy.data.cameras.new("camera")
    cam_data.angle = 0.2
    cam = bpy.data.objects.new("camera", cam_data)
    scene.collection.objects.link(cam)
    scene.camera = cam
    scene.render.engine = "CYCLES"
    scene.cycles.samples = 4
    scene.cycles.use_denoising = False
    scene.render.resolution_x = scene.render.resolution_y = 4
    failed = False
    for view, g in GLTF.items():
        d = mathutils.Vector((g[0], -g[2], g[1]))
        cam.rotation_euler = d.to_track_quat("-Z", "X" if abs(g[1]) > 0.9 else "Y").to_euler()
        scene.render.filepath = os.path.join(tmp, f"view{view}.png")
        bpy.ops.render.render(write_still=True)
        px = list(bpy.data.images.load(scene.render.filepath).pixels)
        n = len(px) // 4
        mean = [sum(px[i::4]) / n for i in range(3)]
        seen = name_of(mean)
        ok = seen == EXPECTED[view]
        failed |= not ok
        print(f"glTF {view}: sees {seen} (mean {[round(c, 2) for c in mean]}), expected {EXPECTED[view]}: {'ok' if ok else 'WRONG'}")
    sys.exit(1 if failed else 0)


main()
