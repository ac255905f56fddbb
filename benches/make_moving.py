"""Adds an animation to a scene written by make_instanced.py with one instance (a
plain node): over one second its node turns a quarter about +Y and moves by one
radius along +X, seen by a camera that frames the whole motion. The motion-blur cost
figures of BENCHMARKS.md.

    python3 benches/make_instanced.py sphere.glb --instances 1 --triangles 200000
    python3 benches/make_moving.py sphere.glb moving.glb
"""
import math
import struct
import sys

import pygltflib

src, out = sys.argv[1], sys.argv[2]
g = pygltflib.GLTF2().load(src)
blob = bytearray(g.binary_blob())
node = next(i for i, n in enumerate(g.nodes) if n.mesh is not None)


def add(values, type_, count, minmax=None):
    while len(blob) % 4:
        blob.append(0)
    start = len(blob)
    blob.extend(struct.pack("<%df" % len(values), *values))
    g.bufferViews.append(pygltflib.BufferView(buffer=0, byteOffset=start, byteLength=len(blob) - start))
    acc = pygltflib.Accessor(bufferView=len(g.bufferViews) - 1, componentType=5126, count=count, type=type_)
    if minmax:
        acc.min, acc.max = minmax
    g.accessors.append(acc)
    return len(g.accessors) - 1


times = add([0.0, 0.5, 1.0], "SCALAR", 3, ([0.0], [1.0]))
moves = add([0, 0, 0, 0.5, 0, 0, 1.0, 0, 0], "VEC3", 3)
turns = []
for k in range(3):
    a = math.pi / 4 * k / 2
    turns += [0.0, math.sin(a / 2), 0.0, math.cos(a / 2)]
turn = add(turns, "VEC4", 3)
g.animations = [
    pygltflib.Animation(
        name="move",
        samplers=[
            pygltflib.AnimationSampler(input=times, output=moves),
            pygltflib.AnimationSampler(input=times, output=turn),
        ],
        channels=[
            pygltflib.AnimationChannel(sampler=0, target=pygltflib.AnimationChannelTarget(node=node, path="translation")),
            pygltflib.AnimationChannel(sampler=1, target=pygltflib.AnimationChannelTarget(node=node, path="rotation")),
        ],
    )
]
g.cameras = [pygltflib.Camera(type="perspective", perspective=pygltflib.Perspective(yfov=0.9, znear=0.01))]
g.nodes.append(pygltflib.Node(name="camera", camera=0, translation=[0.5, 0.3, 3.2]))
g.scenes[g.scene or 0].nodes.append(len(g.nodes) - 1)
g.buffers[0].byteLength = len(blob)
g.set_binary_blob(bytes(blob))
g.save(out)
print(f"{out}: node {node} animated over 1 s")
