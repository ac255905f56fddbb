"""Times Mitsuba 3 on the shipped Cornell box, for side-by-side comparison with halfway.
Usage: DRJIT_LIBLLVM_PATH=/usr/lib/x86_64-linux-gnu/libLLVM-19.so python3 benches/mitsuba_cornell.py llvm_ad_rgb 64 OUT.exr
(pip install mitsuba; apt-get install libllvm19). Not a dependency of the renderer.
--scene times another Mitsuba scene (benches/mitsuba_export.py writes one from a glTF),
--res sets its resolution, --seed the sample streams' seed (default 1)."""
import argparse, os, time
import mitsuba as mi

ap = argparse.ArgumentParser()
ap.add_argument("variant")
ap.add_argument("spp", type=int)
ap.add_argument("out", nargs="?")
here = os.path.dirname(os.path.abspath(__file__))
ap.add_argument("--scene", default=os.path.join(here, "..", "scenes", "cornell-box", "mitsuba", "mitsuba.xml"))
ap.add_argument("--res", type=int)
ap.add_argument("--seed", type=int, default=1)
a = ap.parse_args()
mi.set_variant(a.variant)
params = {"res": a.res} if a.res else {}
scene = mi.load_file(a.scene, spp=a.spp, **params)
# warm-up (JIT compilation for llvm variants), then the timed render
img = mi.render(scene, spp=4); mi.Bitmap(img)
t = time.time()
img = mi.render(scene, spp=a.spp, seed=a.seed)
bmp = mi.Bitmap(img); import drjit as dr; dr.eval(img)
dt = time.time() - t
out = a.out or f"mitsuba_{a.variant}_{a.spp}.exr"
bmp.write(out)
print(f"{a.variant} {a.spp} spp: {dt:.2f} s -> {out}")
