#!/usr/bin/env python3
"""The share of a renderer's CPU time spent inside Embree, measured in place: halfway's
integrators and, with --mitsuba, Mitsuba 3's vectorised path tracer on the same scene
(--mitsuba-variants llvm_ad_rgb,scalar_rgb adds its one-path-at-a-time build);
with --cycles, Blender's Cycles (a scalar path tracer, like halfway's integrators) on the
glTF itself, through Blender's importer (benches/cycles_share.py).

benches/embree_share.c (built here with cc) is preloaded into each renderer. It counts
the rays handed to Embree's trace calls (active lanes of Mitsuba's packets) and the
time spent inside them. A renderer whose shading, sampling and weighting cost nothing
would spend all of its CPU time in Embree. For Mitsuba the
window is one render after a warm-up render (its JIT compilation); for halfway it is
the whole process, whose scene load and BVH build are a few hundredths of a second at
these sample counts.

Usage (Embree build of halfway; Mitsuba as in benches/mitsuba_cornell.py):
  DRJIT_LIBLLVM_PATH=/usr/lib/x86_64-linux-gnu/libLLVM-19.so python3 benches/embree_share.py \\
      --halfway ./target/release/halfway --scene scenes/cornell-box/cornell-box.gltf \\
      --mitsuba scenes/cornell-box/mitsuba/mitsuba.xml --cycles blender --width 256 --spp 64
Prints a Markdown table. Not a dependency of the renderer."""
import argparse, os, re, subprocess, sys, tempfile

from blender_env import blender_env, cycles_command

HERE = os.path.dirname(os.path.abspath(__file__))

MITSUBA_CHILD = r"""
import ctypes, sys, time
import mitsuba as mi, drjit as dr
xml, spp, res, variant = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
mi.set_variant(variant)
shim = ctypes.CDLL(None)
scene = mi.load_file(xml, res=res)
img = mi.render(scene, spp=4); dr.eval(img); dr.sync_thread()  # JIT warm-up
shim.shim_reset()
t = time.time()
# Kernels run asynchronously: wait for the render to finish inside the window.
img = mi.render(scene, spp=spp, seed=3); dr.eval(img); dr.sync_thread()
shim.shim_report(b"mitsuba")
print(f"samples={res * res * spp} seconds={time.time() - t:.4f}")
"""


def parse(text, tag):
    m = re.search(rf"embree-share {tag}: (.*)", text)
    if not m:
        sys.exit(f"no embree-share line for {tag}:\n{text}")
    return {k: float(v) for k, v in (kv.split("=") for kv in m.group(1).split())}


def run(cmd, env):
    p = subprocess.run(cmd, capture_output=True, text=True, env=env)
    if p.returncode != 0:
        sys.exit(f"failed (exit {p.returncode}): {' '.join(cmd)}\n{p.stdout[-2000:]}{p.stderr}")
    return p.stdout + p.stderr


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--halfway", default="./target/release/halfway",
                    help="the binary, or several separated by commas (alternated, named by file name)")
    ap.add_argument("--scene", required=True)
    ap.add_argument("--mitsuba", help="Mitsuba 3 XML of the same scene (benches/mitsuba_export.py)")
    ap.add_argument("--mitsuba-variants", default="llvm_ad_rgb",
                    help="Mitsuba variants to run, comma-separated: llvm_ad_rgb (8 paths per "
                         "instruction), scalar_rgb (one path at a time)")
    ap.add_argument("--cycles", metavar="BLENDER",
                    help="Blender binary whose Cycles renders the glTF too (Debian's blender 3.4)")
    ap.add_argument("--width", type=int, default=256)
    ap.add_argument("--spp", type=int, default=64)
    ap.add_argument("--integrators", default="pt,bdpt")
    ap.add_argument("--repeats", type=int, default=1)
    a = ap.parse_args()
    tmp = tempfile.mkdtemp()
    shim = os.path.join(tmp, "embree_share.so")
    subprocess.run(["cc", "-O2", "-shared", "-fPIC", "-o", shim,
                    os.path.join(HERE, "embree_share.c"), "-ldl"], check=True)
    rows = []
    binaries = a.halfway.split(",")
    for r in range(a.repeats):
        for integrator in a.integrators.split(","):
            for binary in binaries:
                env = dict(os.environ, LD_PRELOAD=shim)
                out = run([binary, "render", a.scene, "-o", os.path.join(tmp, "out.exr"),
                           "--width", str(a.width), "--height", str(a.width), "--spp", str(a.spp),
                           "--integrator", integrator, "--weights", "power", "--accel", "embree",
                           "--seed", str(r + 1)], env)
                samples = a.width * a.width * a.spp
                name = f"halfway `{integrator}/power`"
                if len(binaries) > 1:
                    name += f" ({os.path.basename(binary)})"
                rows.append((name, samples, parse(out, "process")))
        if a.mitsuba:
            import mitsuba
            lib = os.path.join(os.path.dirname(mitsuba.__file__), "libembree3.so")
            env = dict(os.environ, LD_PRELOAD=shim, SHIM_EMBREE=lib, SHIM_QUIET="1")
            for variant in a.mitsuba_variants.split(","):
                out = run([sys.executable, "-c", MITSUBA_CHILD, a.mitsuba, str(a.spp), str(a.width),
                           variant], env)
                samples = int(re.search(r"samples=(\d+)", out).group(1))
                rows.append((f"Mitsuba 3 `path` ({variant})", samples, parse(out, "mitsuba")))
        if a.cycles:
            env = blender_env(LD_PRELOAD=shim, SHIM_QUIET="1")
            out = run(cycles_command(a.cycles, a.scene, a.width, a.spp,
                                     os.path.join(tmp, "cycles.exr")), env)
            samples = int(re.search(r"samples=(\d+)", out).group(1))
            rows.append(("Cycles (Blender 3.4, CPU)", samples, parse(out, "cycles")))
    print(f"{a.scene}, {a.width}², {a.spp} spp, {os.cpu_count()} threads\n")
    print("| renderer | rays per sample | Mrays/s | CPU share inside Embree "
          "| ns of CPU per ray: inside Embree / outside |")
    print("|---|---|---|---|---|")
    for name, samples, d in rows:
        rays = d["closest_rays"] + d["anyhit_rays"]
        inside = d["closest_s"] + d["anyhit_s"]
        print(f"| {name} | {rays / samples:.2f} | {d['mrays_per_s']:.2f} | {d['share']:.2f} "
              f"| {inside / rays * 1e9:.0f} / {(d['cpu_s'] - inside) / rays * 1e9:.0f} |")


if __name__ == "__main__":
    main()
