#!/usr/bin/env python3
"""Writes the generated test scenes, each as one self-contained .gltf (data-URI buffer):

  caustic/caustic.gltf      a closed room, one small area light, a smooth glass sphere that
                            focuses it into a caustic on the floor (delta vertices, s = 0 and
                            t = 1 paths that path tracing can hardly find)
  mirror-caustic/mirror-caustic.gltf
                            the caustic behind the camera, seen only in a mirror: paths
                            no join can make (vcm's merging finds them)
  glossy/glossy.gltf        the same room with rough metal spheres, a glossy floor, the area
                            light and a point light (no delta surfaces: every strategy can
                            sample every path but those ending on the point light)
  room-indirect/room-indirect.gltf
                            a living-room-sized room (coloured diffuse walls, slightly glossy
                            floor, a box and a glass sphere) lit by a panel facing the ceiling,
                            so that nearly all light is indirect (the paper's Fig. 10 case)
  room-direct/room-direct.gltf
                            the same room with the panel facing down (direct light dominates)
  spot/spot.gltf            a Lambertian floor under a KHR_lights_punctual spot light: direct
                            light only, known in closed form (tests/render_spot.rs)

Run from anywhere: python3 scenes/make_scenes.py. The files are committed; the script is how
they were made and how to change them."""
import base64, json, math, os, struct

HERE = os.path.dirname(os.path.abspath(__file__))


def sub(a, b): return [a[i] - b[i] for i in range(3)]
def add(a, b): return [a[i] + b[i] for i in range(3)]
def mul(a, s): return [x * s for x in a]
def cross(a, b): return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
def norm(a):
    l = math.sqrt(sum(x * x for x in a))
    return [x / l for x in a]


class Builder:
    def __init__(self):
        self.buf = bytearray()
        self.views, self.accessors, self.meshes, self.nodes, self.materials = [], [], [], [], []
        self.lights, self.cameras = [], []
        self.used = set()

    def _view(self, data, target):
        while len(self.buf) % 4:
            self.buf.append(0)
        self.views.append({"buffer": 0, "byteOffset": len(self.buf), "byteLength": len(data), "target": target})
        self.buf += data
        return len(self.views) - 1

    def material(self, name, base=(0.7, 0.7, 0.7), metallic=0.0, roughness=1.0, specular=None,
                 emissive=None, strength=1.0, transmission=None, ior=None, double_sided=True):
        m = {"name": name, "doubleSided": double_sided,
             "pbrMetallicRoughness": {"baseColorFactor": list(base) + [1.0], "metallicFactor": metallic,
                                      "roughnessFactor": roughness}}
        ext = {}
        if specular is not None:
            ext["KHR_materials_specular"] = {"specularFactor": specular}
        if emissive is not None:
            m["emissiveFactor"] = list(emissive)
            if strength != 1.0:
                ext["KHR_materials_emissive_strength"] = {"emissiveStrength": strength}
        if transmission is not None:
            ext["KHR_materials_transmission"] = {"transmissionFactor": transmission}
            ext["KHR_materials_volume"] = {"thicknessFactor": 1.0}
        if ior is not None:
            ext["KHR_materials_ior"] = {"ior": ior}
        if ext:
            m["extensions"] = ext
            self.used |= set(ext)
        self.materials.append(m)
        return len(self.materials) - 1

    def mesh(self, name, positions, triangles, material, normals=None):
        pos = b"".join(struct.pack("<3f", *p) for p in positions)
        idx = b"".join(struct.pack("<3I", *t) for t in triangles)
        attrs = {}
        pv = self._view(pos, 34962)
        self.accessors.append({"bufferView": pv, "componentType": 5126, "count": len(positions), "type": "VEC3",
                               "min": [min(p[i] for p in positions) for i in range(3)],
                               "max": [max(p[i] for p in positions) for i in range(3)]})
        attrs["POSITION"] = len(self.accessors) - 1
        if normals is not None:
            nv = self._view(b"".join(struct.pack("<3f", *n) for n in normals), 34962)
            self.accessors.append({"bufferView": nv, "componentType": 5126, "count": len(normals), "type": "VEC3"})
            attrs["NORMAL"] = len(self.accessors) - 1
        iv = self._view(idx, 34963)
        self.accessors.append({"bufferView": iv, "componentType": 5125, "count": 3 * len(triangles), "type": "SCALAR"})
        self.meshes.append({"name": name, "primitives": [{"attributes": attrs, "indices": len(self.accessors) - 1,
                                                          "material": material}]})
        self.nodes.append({"name": name, "mesh": len(self.meshes) - 1})

    def quad(self, name, corner, e1, e2, material):
        """A parallelogram; its front (counter-clockwise) normal is e1 × e2."""
        p = [corner, add(corner, e1), add(add(corner, e1), e2), add(corner, e2)]
        self.mesh(name, p, [(0, 1, 2), (0, 2, 3)], material)

    def box(self, name, center, size, angle_y, material):
        """An axis-aligned box rotated by angle_y (radians) about +Y, faces outward."""
        c, s = math.cos(angle_y), math.sin(angle_y)
        hx, hy, hz = (x / 2 for x in size)
        def pt(x, y, z):
            return [center[0] + c * x + s * z, center[1] + y, center[2] - s * x + c * z]
        v = [pt(x, y, z) for x in (-hx, hx) for y in (-hy, hy) for z in (-hz, hz)]
        # Vertex index = 4·[x>0] + 2·[y>0] + [z>0]; each face counter-clockwise from outside.
        faces = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
        tris = [t for a, b, c_, d in faces for t in ((a, b, c_), (a, c_, d))]
        self.mesh(name, v, tris, material)

    def sphere(self, name, center, radius, material, rings=48, segments=96):
        """A UV sphere with exact normals (smooth shading)."""
        pos, nrm, tris = [], [], []
        for i in range(rings + 1):
            th = math.pi * i / rings
            for j in range(segments + 1):
                ph = 2 * math.pi * j / segments
                n = [math.sin(th) * math.cos(ph), math.cos(th), math.sin(th) * math.sin(ph)]
                nrm.append(n)
                pos.append(add(center, mul(n, radius)))
        for i in range(rings):
            for j in range(segments):
                a, b = i * (segments + 1) + j, (i + 1) * (segments + 1) + j
                if i != 0:
                    tris.append((a, a + 1, b))
                if i != rings - 1:
                    tris.append((a + 1, b + 1, b))
        self.mesh(name, pos, tris, material, nrm)

    def point_light(self, name, position, color, intensity):
        self.used.add("KHR_lights_punctual")
        self.lights.append({"type": "point", "color": list(color), "intensity": intensity})
        self.nodes.append({"name": name, "translation": list(position),
                           "extensions": {"KHR_lights_punctual": {"light": len(self.lights) - 1}}})

    def spot_light(self, name, position, rotation, color, intensity, inner, outer):
        """rotation: the node's quaternion [x, y, z, w]; the spot points along its −Z."""
        self.used.add("KHR_lights_punctual")
        self.lights.append({"type": "spot", "color": list(color), "intensity": intensity,
                            "spot": {"innerConeAngle": inner, "outerConeAngle": outer}})
        self.nodes.append({"name": name, "translation": list(position), "rotation": list(rotation),
                           "extensions": {"KHR_lights_punctual": {"light": len(self.lights) - 1}}})

    def camera(self, eye, target, yfov, aspect=1.0):
        f = norm(sub(target, eye))
        r = norm(cross(f, [0, 1, 0]))
        u = cross(r, f)
        # Columns: local X = right, Y = up, Z = −forward (glTF cameras look down −Z).
        m = r + [0] + u + [0] + mul(f, -1) + [0] + list(eye) + [1]
        self.cameras.append({"type": "perspective",
                             "perspective": {"yfov": yfov, "aspectRatio": aspect, "znear": 0.01}})
        self.nodes.append({"name": "camera", "camera": len(self.cameras) - 1, "matrix": m})

    def write(self, path, generator):
        doc = {"asset": {"version": "2.0", "generator": generator},
               "scene": 0, "scenes": [{"nodes": list(range(len(self.nodes)))}],
               "nodes": self.nodes, "meshes": self.meshes, "materials": self.materials,
               "cameras": self.cameras, "accessors": self.accessors, "bufferViews": self.views,
               "buffers": [{"byteLength": len(self.buf),
                            "uri": "data:application/octet-stream;base64," + base64.b64encode(bytes(self.buf)).decode()}]}
        if self.used:
            doc["extensionsUsed"] = sorted(self.used)
        if self.lights:
            doc["extensions"] = {"KHR_lights_punctual": {"lights": self.lights}}
        os.makedirs(os.path.dirname(path), exist_ok=True)
        with open(path, "w") as out:
            json.dump(doc, out, indent=1)
            out.write("\n")


def room(b, lo, hi, walls):
    """The inside of an axis-aligned box: each quad's front faces the interior."""
    (x0, y0, z0), (x1, y1, z1) = lo, hi
    dx, dy, dz = x1 - x0, y1 - y0, z1 - z0
    b.quad("floor", [x0, y0, z0], [0, 0, dz], [dx, 0, 0], walls["floor"])
    b.quad("ceiling", [x0, y1, z0], [dx, 0, 0], [0, 0, dz], walls["ceiling"])
    b.quad("back wall", [x0, y0, z0], [dx, 0, 0], [0, dy, 0], walls["back"])
    b.quad("front wall", [x0, y0, z1], [0, dy, 0], [dx, 0, 0], walls["front"])
    b.quad("left wall", [x0, y0, z0], [0, dy, 0], [0, 0, dz], walls["left"])
    b.quad("right wall", [x1, y0, z0], [0, 0, dz], [0, dy, 0], walls["right"])


def lambert(b, name, rgb):
    return b.material(name, base=rgb, specular=0.0)


def small_room(b, floor=None):
    white = lambert(b, "white", (0.7, 0.7, 0.7))
    walls = {"floor": floor if floor is not None else white, "ceiling": white, "back": white, "front": white,
             "left": lambert(b, "red", (0.6, 0.12, 0.1)), "right": lambert(b, "green", (0.15, 0.5, 0.12))}
    room(b, (-1, 0, -1), (1, 2, 1), walls)


def ceiling_light(b, center, size, strength, facing_down=True):
    light = b.material("light", base=(0, 0, 0), specular=0.0, emissive=(1.0, 0.9, 0.75), strength=strength,
                       double_sided=False)
    s = size / 2
    if facing_down:
        b.quad("light", [center[0] - s, center[1], center[2] - s], [2 * s, 0, 0], [0, 0, 2 * s], light)
    else:
        b.quad("light", [center[0] - s, center[1], center[2] - s], [0, 0, 2 * s], [2 * s, 0, 0], light)


def caustic():
    b = Builder()
    small_room(b)
    ceiling_light(b, (0.35, 1.98, -0.45), 0.5, 12.0)
    glass = b.material("glass", base=(1, 1, 1), roughness=0.0, transmission=1.0, ior=1.5)
    b.sphere("glass sphere", (-0.05, 0.5, -0.2), 0.3, glass)
    b.box("box", (-0.6, 0.25, -0.55), (0.4, 0.5, 0.4), 0.4, lambert(b, "box", (0.7, 0.7, 0.7)))
    b.camera((0, 1.45, 0.95), (0, 0.35, -0.3), 1.0)
    b.write(os.path.join(HERE, "caustic", "caustic.gltf"), "halfway scenes/make_scenes.py (caustic)")


def mirror_caustic():
    """A glass sphere's caustic on the floor behind the camera, seen only in a mirror
    on the far wall: camera, mirror, floor, glass, light is specular-diffuse-specular,
    a path no join can make (the mirror stops light tracing, the glass stops next-event
    estimation), so only the eye walk's emitter hits, or merging, find it."""
    b = Builder()
    small_room(b)
    ceiling_light(b, (0.0, 1.98, 0.6), 0.2, 60.0)
    glass = b.material("glass", base=(1, 1, 1), roughness=0.0, transmission=1.0, ior=1.5)
    b.sphere("glass sphere", (0.0, 0.62, 0.6), 0.25, glass)
    mirror = b.material("mirror", base=(0.95, 0.95, 0.95), metallic=1.0, roughness=0.0)
    b.quad("mirror", [-0.8, 0.05, -0.98], [1.6, 0, 0], [0, 1.85, 0], mirror)
    b.camera((0, 1.2, 0.2), (0, 0.85, -1.0), 0.8)
    b.write(os.path.join(HERE, "mirror-caustic", "mirror-caustic.gltf"),
            "halfway scenes/make_scenes.py (mirror-caustic)")


def glossy():
    b = Builder()
    floor = b.material("glossy floor", base=(0.45, 0.45, 0.45), roughness=0.35)
    small_room(b, floor)
    ceiling_light(b, (0.0, 1.98, -0.2), 0.4, 12.0)
    b.point_light("point light", (-0.55, 1.5, 0.4), (1.0, 0.95, 0.9), 0.6)
    gold = b.material("rough gold", base=(0.95, 0.7, 0.35), metallic=1.0, roughness=0.3)
    steel = b.material("rougher steel", base=(0.75, 0.75, 0.78), metallic=1.0, roughness=0.6)
    b.sphere("gold sphere", (-0.4, 0.35, -0.3), 0.35, gold, 32, 64)
    b.sphere("steel sphere", (0.45, 0.3, -0.1), 0.3, steel, 32, 64)
    b.camera((0, 1.2, 0.95), (0, 0.5, -0.5), 1.0)
    b.write(os.path.join(HERE, "glossy", "glossy.gltf"), "halfway scenes/make_scenes.py (glossy)")


def living_room(name, facing_down, path=None, extra=None):
    """`extra(b)` adds to the scene before it is written (to `path`, else the shipped one)."""
    b = Builder()
    white = lambert(b, "white plaster", (0.72, 0.72, 0.7))
    floor = b.material("slightly glossy floor", base=(0.5, 0.38, 0.25), roughness=0.45)
    walls = {"floor": floor, "ceiling": white, "back": lambert(b, "blue wall", (0.25, 0.35, 0.6)),
             "front": white, "left": lambert(b, "terracotta wall", (0.65, 0.3, 0.2)), "right": white}
    room(b, (-2, 0, -2), (2, 2.6, 2), walls)
    # A lamp: an emitting panel on a thin stand, facing the ceiling (indirect) or the floor.
    ceiling_light(b, (0.6, 1.9, -0.6), 0.5, 40.0, facing_down)
    dark = lambert(b, "lamp body", (0.05, 0.05, 0.05))
    b.box("lamp shade", (0.6, 1.88, -0.6), (0.54, 0.03, 0.54), 0.0, dark) if not facing_down else None
    b.box("lamp stand", (0.6, 0.94, -0.6), (0.05, 1.88, 0.05), 0.0, dark)
    b.box("table", (-0.6, 0.35, -0.7), (1.0, 0.7, 0.7), 0.3, lambert(b, "table", (0.6, 0.6, 0.55)))
    glass = b.material("glass", base=(1, 1, 1), roughness=0.0, transmission=1.0, ior=1.5)
    b.sphere("glass sphere", (-0.6, 0.95, -0.7), 0.25, glass, 32, 64)
    b.box("cabinet", (1.4, 0.5, 0.6), (0.6, 1.0, 1.2), 0.0, lambert(b, "cabinet", (0.3, 0.45, 0.3)))
    b.camera((-0.3, 1.4, 1.9), (0.1, 0.9, -1.0), 1.0, 1.0)
    if extra is not None:
        extra(b)
    b.write(path or os.path.join(HERE, name, name + ".gltf"), f"halfway scenes/make_scenes.py ({name})")


def spot():
    """A Lambertian floor (albedo 0.5) under one spot light pointing straight down from
    1 m: nothing else, so the image is direct light only and has a closed form."""
    b = Builder()
    floor = lambert(b, "floor", (0.5, 0.5, 0.5))
    b.quad("floor", [-2, 0, -2], [0, 0, 4], [4, 0, 0], floor)
    h = math.sqrt(0.5)
    b.spot_light("spot", (0, 1, 0), (-h, 0, 0, h), (1, 1, 1), 5.0, 0.3, 0.6)
    b.camera((0, 2.2, 1.6), (0, 0, 0), 0.9)
    b.write(os.path.join(HERE, "spot", "spot.gltf"), "halfway scenes/make_scenes.py (spot)")


def env_furnace():
    """No light of its own, for a uniform environment: a white Lambertian sphere, a
    rough white dielectric sphere and a white Lambertian floor. Under radiance 1 from
    every direction every pixel is 1 (the white furnace)."""
    b = Builder()
    white = lambert(b, "white", (1, 1, 1))
    rough_glass = b.material("rough white glass", base=(1, 1, 1), roughness=0.3, transmission=1.0, ior=1.5)
    b.quad("floor", [-1.5, 0, -1.5], [0, 0, 3], [3, 0, 0], white)
    b.sphere("white sphere", (-0.45, 0.4, 0), 0.4, white, 32, 64)
    b.sphere("rough glass sphere", (0.45, 0.4, 0), 0.4, rough_glass, 32, 64)
    b.camera((0, 1.0, 2.2), (0, 0.35, 0), 0.8)
    b.write(os.path.join(HERE, "env-furnace", "env-furnace.gltf"), "halfway scenes/make_scenes.py (env-furnace)")


def env_object():
    """An object shot for an environment (no light of its own): a grey ground, a
    diffuse orange sphere, a mirror sphere and a glass sphere."""
    b = Builder()
    ground = lambert(b, "ground", (0.5, 0.5, 0.5))
    b.quad("ground", [-3, 0, -3], [0, 0, 6], [6, 0, 0], ground)
    b.sphere("diffuse sphere", (-0.9, 0.4, 0), 0.4, lambert(b, "orange", (0.8, 0.35, 0.1)), 32, 64)
    mirror = b.material("mirror", base=(1, 1, 1), metallic=1.0, roughness=0.0)
    b.sphere("mirror sphere", (0, 0.4, -0.3), 0.4, mirror, 32, 64)
    glass = b.material("glass", base=(1, 1, 1), roughness=0.0, transmission=1.0, ior=1.5)
    b.sphere("glass sphere", (0.9, 0.4, 0.1), 0.4, glass, 32, 64)
    b.camera((0, 1.1, 3.0), (0, 0.35, 0), 0.7)
    b.write(os.path.join(HERE, "env-object", "env-object.gltf"), "halfway scenes/make_scenes.py (env-object)")


def env_interior():
    """A closed room lit only through a window in its +X wall: under scenes/sky/sky.hdr
    the sun (up 35°, between +X and +Z) falls through it onto the floor."""
    b = Builder()
    white = lambert(b, "white plaster", (0.72, 0.72, 0.7))
    floor = lambert(b, "wooden floor", (0.5, 0.38, 0.25))
    (x0, y0, z0), (x1, y1, z1) = (-2, 0, -2), (2, 2.6, 2)
    dx, dy, dz = x1 - x0, y1 - y0, z1 - z0
    b.quad("floor", [x0, y0, z0], [0, 0, dz], [dx, 0, 0], floor)
    b.quad("ceiling", [x0, y1, z0], [dx, 0, 0], [0, 0, dz], white)
    b.quad("back wall", [x0, y0, z0], [dx, 0, 0], [0, dy, 0], lambert(b, "blue wall", (0.25, 0.35, 0.6)))
    b.quad("front wall", [x0, y0, z1], [0, dy, 0], [dx, 0, 0], white)
    b.quad("left wall", [x0, y0, z0], [0, dy, 0], [0, 0, dz], lambert(b, "terracotta wall", (0.65, 0.3, 0.2)))
    # The +X wall around a window z in [-0.2, 1.2], y in [1.0, 2.0].
    wz0, wz1, wy0, wy1 = -0.2, 1.2, 1.0, 2.0
    b.quad("right wall", [x1, y0, z0], [0, 0, wz0 - z0], [0, dy, 0], white)
    b.quad("right wall", [x1, y0, wz1], [0, 0, z1 - wz1], [0, dy, 0], white)
    b.quad("right wall", [x1, y0, wz0], [0, 0, wz1 - wz0], [0, wy0 - y0, 0], white)
    b.quad("right wall", [x1, wy1, wz0], [0, 0, wz1 - wz0], [0, y1 - wy1, 0], white)
    b.box("table", (-0.6, 0.35, -0.7), (1.0, 0.7, 0.7), 0.3, lambert(b, "table", (0.6, 0.6, 0.55)))
    b.box("cabinet", (-1.4, 0.5, 0.6), (0.6, 1.0, 1.2), 0.0, lambert(b, "cabinet", (0.3, 0.45, 0.3)))
    b.camera((-1.2, 1.4, 1.8), (0.8, 0.8, -0.8), 1.0, 1.0)
    b.write(os.path.join(HERE, "env-interior", "env-interior.gltf"), "halfway scenes/make_scenes.py (env-interior)")


if __name__ == "__main__":
    env_furnace()
    env_object()
    env_interior()
    spot()
    caustic()
    mirror_caustic()
    glossy()
    living_room("room-indirect", facing_down=False)
    living_room("room-direct", facing_down=True)
