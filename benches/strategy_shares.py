#!/usr/bin/env python3
"""Which strategy carries which light: renders with --write-strategies and prints, per
path length, each strategy's share of the image's mean (weighted images) and the mean
of its unweighted image. Needs `pip install OpenEXR numpy`.
Usage: python3 benches/strategy_shares.py HALFWAY SCENE WIDTH SPP WEIGHTS DEPTH"""
import os, subprocess, sys, tempfile
import numpy as np, OpenEXR

halfway, scene, width, spp, weights, depth = sys.argv[1:7]
d = tempfile.mkdtemp()
subprocess.run([halfway, "render", scene, "-o", os.path.join(d, "full.exr"), "--integrator", "bdpt",
                "--weights", weights, "--width", width, "--spp", spp, "--write-strategies", d,
                "--strategy-depth", depth, "-q"], check=True)

def mean(name):
    f = OpenEXR.File(os.path.join(d, name))
    return float(f.parts[0].channels["RGB"].pixels.mean())

total = mean("full.exr")
print(f"| path length n (bounces) | " + " | ".join(f"t = {t}" for t in range(1, int(depth) + 3)) + " |")
print("|---" * (int(depth) + 3) + "|")
for n in range(2, int(depth) + 3):
    cells = []
    for t in range(1, int(depth) + 3):
        s = n - t
        if s < 0:
            cells.append("")
            continue
        w, u = mean(f"s{s}_t{t}.exr"), mean(f"s{s}_t{t}_unweighted.exr")
        cells.append(f"{100 * w / total:.1f}% ({u:.4f})")
    print(f"| {n} ({n - 2}) | " + " | ".join(cells) + " |")
print(f"\nimage mean {total:.4f}; each cell: the weighted image's share of it (the unweighted image's mean)")
