"""Blender's side of benches/embree_share.py --cycles and equal_time.py --cycles: imports
a glTF scene with Blender's own importer and renders it with Cycles on the CPU (Embree),
inside the shim's window.

Run by embree_share.py as
  LD_PRELOAD=embree_share.so SHIM_QUIET=1 blender -b -P benches/cycles_share.py -- SCENE RES SPP OUT.exr [SEED]
and by equal_time.py --cycles without the shim (then it only times the render call).
(Debian: apt-get install blender python3-numpy; Blender 3.4 links Debian's libembree3, whose
rtcIntersect1/rtcOccluded1 the shim interposes). Settings follow an unbiased render: no
adaptive sampling, denoising, clamping or glossy blur, a one-pixel box filter, 64 bounces
(as halfway's and Mitsuba's runs), two threads. Not a dependency of the renderer."""
import ctypes
import sys
import time

import bpy
import numpy

# Debian's numpy dropped the `numpy.bool` alias that Blender 3.4's glTF importer uses.
numpy.bool = bool

argv = sys.argv[sys.argv.index("--") + 1:]
gltf, res, spp, out = argv[0], int(argv[1]), int(argv[2]), argv[3]
seed = int(argv[4]) if len(argv) > 4 else 3
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_scene.gltf(filepath=gltf)
sc = bpy.context.scene
cameras = [o for o in sc.objects if o.type == "CAMERA"]
if not cameras:
    sys.exit(f"{gltf}: no camera")
sc.camera = cameras[0]
sc.render.engine = "CYCLES"
cy = sc.cycles
cy.device = "CPU"
cy.samples = spp
cy.use_adaptive_sampling = False
cy.use_denoising = False
cy.max_bounces = 64
cy.diffuse_bounces = cy.glossy_bounces = cy.transmission_bounces = 64
cy.transparent_max_bounces = 64
cy.sample_clamp_direct = 0.0
cy.sample_clamp_indirect = 0.0
cy.blur_glossy = 0.0
cy.pixel_filter_type = "BOX"
cy.filter_width = 1.0
cy.seed = seed
sc.render.threads_mode = "FIXED"
sc.render.threads = 2
sc.render.resolution_x = sc.render.resolution_y = res
sc.render.resolution_percentage = 100
sc.view_settings.view_transform = "Standard"
sc.render.image_settings.file_format = "OPEN_EXR"
sc.render.image_settings.color_depth = "32"
sc.render.filepath = out
if sc.world is None:
    sc.world = bpy.data.worlds.new("black")
sc.world.use_nodes = False
sc.world.color = (0, 0, 0)
# The window covers the render call: scene sync and BVH build (some 0.05 s on the
# shipped scenes) included, Blender's start-up and the import not.
# Without the shim preloaded (a plain timed render, or a reference) there is no window.
process = ctypes.CDLL(None)
shim = process if hasattr(process, "shim_reset") else None
if shim:
    shim.shim_reset()
t = time.time()
bpy.ops.render.render(write_still=True)
if shim:
    shim.shim_report(b"cycles")
print(f"samples={res * res * spp} seconds={time.time() - t:.4f}")
