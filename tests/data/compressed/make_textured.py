"""Writes textured_<format>.gltf: a unit quad whose base colour is crate.<format>,
each requiring the extension its image needs (no PNG fallback)."""
import base64
import json
import struct
from pathlib import Path

here = Path(__file__).parent
pos = [(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)]
uv = [(0, 1), (1, 1), (1, 0), (0, 0)]
idx = [0, 1, 2, 0, 2, 3]
blob = b"".join(struct.pack("<3f", *p) for p in pos) + b"".join(struct.pack("<2f", *t) for t in uv) \
    + b"".join(struct.pack("<H", i) for i in idx)
uri = "data:application/octet-stream;base64," + base64.b64encode(blob).decode()

for fmt, image, mime, ext in [
    ("png", "crate.png", "image/png", None),
    ("webp_lossless", "crate_lossless.webp", "image/webp", "EXT_texture_webp"),
    ("webp_lossy", "crate_lossy.webp", "image/webp", "EXT_texture_webp"),
    ("ktx2_etc1s", "crate_etc1s.ktx2", "image/ktx2", "KHR_texture_basisu"),
    ("ktx2_uastc", "crate_uastc.ktx2", "image/ktx2", "KHR_texture_basisu"),
]:
    texture = {"source": 0} if ext is None else {"extensions": {ext: {"source": 0}}}
    doc = {
        "asset": {"version": "2.0", "generator": "halfway tests/data/compressed/make_textured.py"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "TEXCOORD_0": 1}, "indices": 2, "material": 0}]}],
        "materials": [{"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}, "metallicFactor": 0}}],
        "textures": [texture],
        "images": [{"uri": image, "mimeType": mime}],
        "buffers": [{"byteLength": len(blob), "uri": uri}],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": 48, "target": 34962},
            {"buffer": 0, "byteOffset": 48, "byteLength": 32, "target": 34962},
            {"buffer": 0, "byteOffset": 80, "byteLength": 12, "target": 34963},
        ],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3", "min": [-1, -1, 0], "max": [1, 1, 0]},
            {"bufferView": 1, "componentType": 5126, "count": 4, "type": "VEC2"},
            {"bufferView": 2, "componentType": 5123, "count": 6, "type": "SCALAR"},
        ],
    }
    if ext:
        doc["extensionsUsed"] = [ext]
        doc["extensionsRequired"] = [ext]
    (here / f"textured_{fmt}.gltf").write_text(json.dumps(doc, indent=1) + "\n")
