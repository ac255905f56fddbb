#!/usr/bin/env python3
"""Variants of the shipped living room for BENCHMARKS.md's measurements (not shipped: they
are generated where they are measured).

  python3 benches/scene_variants.py million OUT.gltf
      room-direct with a 1,000,000-triangle sphere on the table (peak memory)
  python3 benches/scene_variants.py unused OUT.gltf
      room-direct with two materials no triangle uses: one textured, one alpha-blended
      (a scene must not pay for features it does not use)
  python3 benches/scene_variants.py diffuse-floor OUT.gltf
      room-indirect with a Lambertian floor of the same colour: only materials that mean
      the same in Mitsuba 3 (benches/mitsuba_export.py), to time it side by side"""
import base64, os, struct, sys, zlib

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "scenes"))
import make_scenes  # noqa: E402


def png_rgba(w, h, pixel):
    """A tiny RGBA PNG (no dependency): `pixel(x, y)` gives 4 bytes."""
    raw = b"".join(b"\0" + b"".join(bytes(pixel(x, y)) for x in range(w)) for y in range(h))
    def chunk(tag, data):
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data))
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 6, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b""))


def million(b):
    grey = make_scenes.lambert(b, "dense sphere", (0.6, 0.6, 0.6))
    # 2·rings·segments − 2·segments triangles: 1,000,000 for 501 × 1000 + 1000 … close
    # enough; the count is printed by `halfway info`.
    b.sphere("dense sphere", (0.2, 0.95, -0.7), 0.2, grey, 501, 1000)


def unused(path):
    """Adds the two unused materials to the written file."""
    import json
    with open(path) as f:
        doc = json.load(f)
    png = png_rgba(64, 64, lambda x, y: (255 * ((x // 8 + y // 8) % 2), 128, 64, 128))
    doc["images"] = [{"uri": "data:image/png;base64," + base64.b64encode(png).decode()}]
    doc["textures"] = [{"source": 0}]
    doc["materials"] += [
        {"name": "unused textured", "pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}},
        {"name": "unused blend", "alphaMode": "BLEND",
         "pbrMetallicRoughness": {"baseColorFactor": [1, 1, 1, 0.5], "baseColorTexture": {"index": 0}}},
    ]
    with open(path, "w") as f:
        json.dump(doc, f, indent=1)
        f.write("\n")


def diffuse_floor(path):
    """Makes the written file's glossy floor Lambertian (same base colour)."""
    import json
    with open(path) as f:
        doc = json.load(f)
    for m in doc["materials"]:
        if m["name"] == "slightly glossy floor":
            m["name"] = "diffuse floor"
            m["pbrMetallicRoughness"]["roughnessFactor"] = 1.0
            m.setdefault("extensions", {})["KHR_materials_specular"] = {"specularFactor": 0.0}
    with open(path, "w") as f:
        json.dump(doc, f, indent=1)
        f.write("\n")


if __name__ == "__main__":
    kind, out = sys.argv[1], sys.argv[2]
    if kind == "million":
        make_scenes.living_room("room-direct", True, path=out, extra=million)
    elif kind == "unused":
        make_scenes.living_room("room-direct", True, path=out)
        unused(out)
    elif kind == "diffuse-floor":
        make_scenes.living_room("room-indirect", False, path=out)
        diffuse_floor(out)
    else:
        sys.exit(f"unknown variant {kind}: million, unused or diffuse-floor")
