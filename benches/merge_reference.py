#!/usr/bin/env python3
"""Averages independent renders (equal spp, different seeds) into a reference and
estimates its noise from their spread: with K halves x_k and mean m, the mean's
variance per pixel is Σ(x_k − m)² / (K(K − 1)); its relMSE contribution is that over
(m² + 0.01), averaged (the normalisation of `halfway compare`).

  python3 benches/merge_reference.py OUT.exr OUT.json "COMMAND" IN1.exr IN2.exr ...
"""
import json, sys

import numpy as np
import OpenEXR, Imath


def read(path):
    f = OpenEXR.InputFile(path)
    dw = f.header()["dataWindow"]
    w, h = dw.max.x - dw.min.x + 1, dw.max.y - dw.min.y + 1
    chans = [np.frombuffer(f.channel(c, Imath.PixelType(Imath.PixelType.FLOAT)), np.float32)
             for c in "RGB"]
    return w, h, np.stack(chans, -1).reshape(h, w, 3).astype(np.float64)


def main():
    out, meta, command, inputs = sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[4:]
    imgs = [read(p) for p in inputs]
    w, h = imgs[0][0], imgs[0][1]
    assert all((i[0], i[1]) == (w, h) for i in imgs), "sizes differ"
    x = np.stack([i[2] for i in imgs])
    k = len(imgs)
    m = x.mean(0)
    var = ((x - m) ** 2).sum(0) / (k * (k - 1))
    noise = float((var / (m * m + 0.01)).mean())
    hdr = OpenEXR.Header(w, h)
    hdr["channels"] = {c: Imath.Channel(Imath.PixelType(Imath.PixelType.FLOAT)) for c in "RGB"}
    # `halfway bench` reads it and reports the noise every comparison includes.
    hdr["halfway/noiseRelMSE"] = f"{noise:e}".encode()
    o = OpenEXR.OutputFile(out, hdr)
    o.writePixels({c: m[..., i].astype(np.float32).tobytes() for i, c in enumerate("RGB")})
    o.close()
    with open(meta, "w") as f:
        json.dump({"renders": k, "noise_relmse": noise, "mean_rgb": m.mean((0, 1)).tolist(),
                   "resolution": [w, h], "command": command}, f, indent=1)
        f.write("\n")
    print(f"{out}: {k} renders averaged, noise relMSE {noise:.3e}")


main()
