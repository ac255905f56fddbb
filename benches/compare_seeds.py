#!/usr/bin/env python3
"""Compares two renderers' images of one scene, each rendered with several seeds, and
says whether they differ by more than their noise.

  python3 benches/compare_seeds.py --a A1.exr A2.exr ... --b B1.exr B2.exr ... [--top N]

Per pixel and channel it takes each side's mean over its seeds and the variance of
that mean (the seeds' spread / count), then reports the channel means, the relMSE of
mean A against mean B (halfway's measure: (a − b)² / (b² + 0.01), averaged), and the
relMSE the two noises alone would give, E[(a − b)²] = var_a + var_b, over the same
denominator: where the two agree, the ratio of the two is near 1. With few seeds the
spread misses what none of them found (a caustic that one path in 10⁵ reaches), so
the ratio is also given without the pixels that carry most of the difference.
Not a dependency of the renderer (numpy and OpenEXR)."""
import argparse

import numpy as np
import OpenEXR
import Imath


def load(path):
    f = OpenEXR.InputFile(path)
    dw = f.header()["dataWindow"]
    w, h = dw.max.x - dw.min.x + 1, dw.max.y - dw.min.y + 1
    pt = Imath.PixelType(Imath.PixelType.FLOAT)
    return np.stack([np.frombuffer(f.channel(c, pt), np.float32).reshape(h, w) for c in "RGB"], -1).astype(np.float64)


def side(paths):
    imgs = np.stack([load(p) for p in paths])
    return imgs.mean(0), imgs.var(0, ddof=1) / len(paths)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--a", nargs="+", required=True)
    ap.add_argument("--b", nargs="+", required=True)
    ap.add_argument("--top", type=int, default=10, help="pixels to leave out in the last line")
    args = ap.parse_args()
    a, va = side(args.a)
    b, vb = side(args.b)
    den = b * b + 0.01
    rel = (a - b) ** 2 / den
    noise = (va + vb) / den
    print("means  A", np.round(a.mean((0, 1)), 5), " B", np.round(b.mean((0, 1)), 5),
          " A/B − 1", np.round(a.mean((0, 1)) / b.mean((0, 1)) - 1, 5))
    print(f"relMSE {rel.mean():.3e}  expected from the noise of both {noise.mean():.3e}  ratio {rel.mean() / noise.mean():.2f}")
    print(f"noise alone: A {(va / den).mean():.3e}, B {(vb / den).mean():.3e}")
    per_pixel = rel.sum(-1)
    order = np.argsort(per_pixel.ravel())[::-1]
    keep = np.ones(per_pixel.size, bool)
    keep[order[: args.top]] = False
    keep = keep.reshape(per_pixel.shape)
    print(f"without the {args.top} pixels of largest difference: relMSE {rel[keep].mean():.3e}, "
          f"expected {noise[keep].mean():.3e}, ratio {rel[keep].mean() / noise[keep].mean():.2f}")
    for i in order[: min(args.top, 5)]:
        y, x = divmod(i, per_pixel.shape[1])
        print(f"  pixel ({x}, {y}): A {np.round(a[y, x], 3)} ± {np.round(np.sqrt(va[y, x]), 3)}, "
              f"B {np.round(b[y, x], 3)} ± {np.round(np.sqrt(vb[y, x]), 3)}")


if __name__ == "__main__":
    main()
