"""Times Mitsuba 3 on the shipped Cornell box, for side-by-side comparison with halfway.
Usage: DRJIT_LIBLLVM_PATH=/usr/lib/x86_64-linux-gnu/libLLVM-19.so python3 benches/mitsuba_cornell.py llvm_ad_rgb 64 OUT.exr
(pip install mitsuba; apt-get install libllvm19). Not a dependency of the renderer."""
import os, sys, time
import mitsuba as mi
variant = sys.argv[1]; spp = int(sys.argv[2])
mi.set_variant(variant)
here = os.path.dirname(os.path.abspath(__file__))
scene = mi.load_file(os.path.join(here, "..", "scenes", "cornell-box", "mitsuba", "mitsuba.xml"), spp=spp)
# warm-up (JIT compilation for llvm variants), then the timed render
img = mi.render(scene, spp=4); mi.Bitmap(img)
t = time.time()
img = mi.render(scene, spp=spp, seed=1)
bmp = mi.Bitmap(img); import drjit as dr; dr.eval(img)
dt = time.time() - t
out = sys.argv[3] if len(sys.argv) > 3 else f"mitsuba_{variant}_{spp}.exr"
bmp.write(out)
print(f"{variant} {spp} spp: {dt:.2f} s -> {out}")
