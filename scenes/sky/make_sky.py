#!/usr/bin/env python3
"""Writes sky.hdr: a 512 × 256 equirectangular environment (Radiance RGBE, run-length
encoded) of a clear sky with a small hot sun, made here so that the project ships a
real HDR map it may redistribute.

Image coordinates: row 0 is the zenith and row 255 the nadir (elevation falls linearly
from +90° to −90° down the rows), and the columns sweep the full circle of azimuth.
- Sky (elevation > 0): a blue zenith fading to a pale horizon, brighter towards the sun.
- Ground (elevation < 0): a uniform grey-brown, radiance 0.12.
- Sun: a disc of angular radius 0.75° and radiance 5000 centred at column 320 (u =
  0.625 of the width) and elevation 35°: four texels that give a horizontal surface
  half its light (1.35 of an irradiance of 2.77, in luminance).

Run from anywhere: python3 scenes/sky/make_sky.py. The file is committed; the script is
how it was made and how to change it."""
import math, os

HERE = os.path.dirname(os.path.abspath(__file__))
WIDTH, HEIGHT = 512, 256
SUN_U, SUN_ELEVATION, SUN_RADIUS, SUN_RADIANCE = 0.625, 35.0, 0.75, 5000.0


def direction(u, elevation):
    """A unit vector for azimuth fraction u and elevation in degrees (z up here; only
    angles between directions matter to this script)."""
    phi, el = 2 * math.pi * u, math.radians(elevation)
    return (math.cos(el) * math.cos(phi), math.cos(el) * math.sin(phi), math.sin(el))


SUN = direction(SUN_U, SUN_ELEVATION)


def radiance(u, elevation):
    d = direction(u, elevation)
    cos_sun = sum(a * b for a, b in zip(d, SUN))
    angle = math.degrees(math.acos(max(-1.0, min(1.0, cos_sun))))
    if angle <= SUN_RADIUS:
        return (SUN_RADIANCE, SUN_RADIANCE * 0.95, SUN_RADIANCE * 0.85)
    if elevation < 0:
        return (0.12, 0.11, 0.09)
    t = 1 - math.sin(math.radians(elevation))  # 0 at the zenith, 1 at the horizon
    zenith, horizon = (0.20, 0.35, 0.80), (0.75, 0.80, 0.90)
    sky = [z + (h - z) * t ** 2 for z, h in zip(zenith, horizon)]
    glow = 1 + 2.0 * math.exp(-angle / 10.0)  # forward scattering around the sun
    return tuple(c * glow for c in sky)


def rgbe(rgb):
    v = max(rgb)
    if v < 1e-32:
        return (0, 0, 0, 0)
    m, e = math.frexp(v)
    scale = m * 256.0 / v
    return tuple(int(c * scale) for c in rgb) + (e + 128,)


def rle(values):
    """One component of a scanline, run-length encoded as Radiance's new format
    encodes it: runs of 3 to 127 equal bytes as (128 + n, value), the rest as
    literal groups of up to 128 bytes (n, bytes…)."""
    out, i, n = bytearray(), 0, len(values)
    while i < n:
        run = 1
        while i + run < n and run < 127 and values[i + run] == values[i]:
            run += 1
        if run >= 3:
            out += bytes((128 + run, values[i]))
            i += run
            continue
        start = i
        while i < n and i - start < 128:
            if i + 2 < n and values[i] == values[i + 1] == values[i + 2]:
                break
            i += 1
        out += bytes((i - start,)) + bytes(values[start:i])
    return out


def main():
    out = bytearray(b"#?RADIANCE\n# halfway scenes/sky/make_sky.py\nFORMAT=32-bit_rle_rgbe\n\n")
    out += f"-Y {HEIGHT} +X {WIDTH}\n".encode()
    for row in range(HEIGHT):
        elevation = 90.0 - 180.0 * (row + 0.5) / HEIGHT
        texels = [rgbe(radiance((col + 0.5) / WIDTH, elevation)) for col in range(WIDTH)]
        out += bytes((2, 2, WIDTH >> 8, WIDTH & 255))
        for k in range(4):
            out += rle([t[k] for t in texels])
    with open(os.path.join(HERE, "sky.hdr"), "wb") as f:
        f.write(out)


if __name__ == "__main__":
    main()
