#!/usr/bin/env python3
"""Packs a .gltf and the files it references into one .glb: every buffer becomes part
of the binary chunk and every image a bufferView with its MIME type, so the fuzzer's
GLB seeds exercise the binary container and the embedded-image decoders.

usage: pack_glb.py IN.gltf OUT.glb [MAX_BYTES]   (skips, exit 0, when larger)
"""
import base64
import json
import os
import struct
import sys


def read_uri(base, uri):
    if uri.startswith("data:"):
        return base64.b64decode(uri.split(",", 1)[1])
    with open(os.path.join(base, uri), "rb") as f:
        return f.read()


def tiny_png(w=4, h=4):
    """A w×h RGBA PNG written by hand (no imaging library needed)."""
    import zlib

    def chunk(kind, data):
        c = struct.pack(">I", len(data)) + kind + data
        return c + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    rows = b"".join(
        b"\0" + b"".join(bytes((x * 60, y * 60, 128, 255)) for x in range(w)) for y in range(h)
    )
    ihdr = struct.pack(">IIBBBBB", w, h, 8, 6, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(rows)) + chunk(b"IEND", b"")


def main():
    src, dst = sys.argv[1], sys.argv[2]
    limit = int(sys.argv[3]) if len(sys.argv) > 3 else 1 << 20
    glb = pack(src, False)
    if len(glb) > limit:
        # Too big with its own images (textures dominate): try with tiny stand-ins.
        glb = pack(src, True)
    if len(glb) <= limit:
        with open(dst, "wb") as f:
            f.write(glb)


def pack(src, tiny_images):
    base = os.path.dirname(src)
    doc = json.load(open(src))
    blob = bytearray()
    offsets = []
    for b in doc.get("buffers", []):
        data = read_uri(base, b["uri"]) if "uri" in b else b""
        while len(blob) % 4:
            blob.append(0)
        offsets.append(len(blob))
        blob += data[: b.get("byteLength", len(data))]
    for v in doc.get("bufferViews", []):
        v["byteOffset"] = v.get("byteOffset", 0) + offsets[v["buffer"]]
        v["buffer"] = 0
    views = doc.setdefault("bufferViews", [])
    for img in doc.get("images", []):
        if "uri" not in img:
            continue
        uri = img.pop("uri")
        data = tiny_png() if tiny_images else read_uri(base, uri)
        if tiny_images:
            uri = "tiny.png"
        while len(blob) % 4:
            blob.append(0)
        views.append({"buffer": 0, "byteOffset": len(blob), "byteLength": len(data)})
        img["bufferView"] = len(views) - 1
        img["mimeType"] = "image/jpeg" if uri.lower().endswith((".jpg", ".jpeg")) else "image/png"
        blob += data
    while len(blob) % 4:
        blob.append(0)
    if not views:
        doc.pop("bufferViews")
    doc["buffers"] = [{"byteLength": len(blob)}] if blob else []
    if not doc["buffers"]:
        doc.pop("buffers")
    js = json.dumps(doc, separators=(",", ":")).encode()
    js += b" " * (-len(js) % 4)
    chunks = struct.pack("<II", len(js), 0x4E4F534A) + js
    if blob:
        chunks += struct.pack("<II", len(blob), 0x004E4942) + bytes(blob)
    total = 12 + len(chunks)
    return struct.pack("<III", 0x46546C67, 2, total) + chunks


if __name__ == "__main__":
    main()
