#!/bin/sh
# The timing runs of BENCHMARKS.md (the paper's Table 1, error against time), in order.
# Needs an Embree build (cargo build --release --features embree) for --raw-embree;
# takes about 25 minutes on 2 cores. Results go under $OUT (default bench-runs/).
set -eu
H=${H:-./target/release/halfway}
OUT=${OUT:-bench-runs}
for s in room-direct room-indirect; do
    scene=scenes/$s/$s.gltf
    ref=scenes/$s/reference-400.exr
    common="--reference $ref --width 400 --height 400 -q"
    # Table 1: the paper's path tracer (nee) and ours (power) at 60 spp, against
    # bidirectional with the paper's weights and with the power heuristic at 20 spp.
    $H bench "$scene" $common --spp 60 --integrators pt --weights nee,power --repeats 2 \
        --out "$OUT/$s/table1-pt"
    $H bench "$scene" $common --spp 20 --integrators bdpt --weights paper,power --repeats 2 \
        --out "$OUT/$s/table1-bdpt"
    # Error against time, and each configuration's share of raw Embree's ray rate.
    $H bench "$scene" $common --time 5,20 --integrators pt,bdpt --weights power,paper \
        --repeats 2 --raw-embree --out "$OUT/$s/equal-time"
done
# Thread scaling: every configuration on 1 and on 2 threads.
$H bench scenes/room-indirect/room-indirect.gltf --reference scenes/room-indirect/reference-400.exr \
    --width 400 --height 400 -q --time 10 --integrators pt,bdpt --threads 1,2 \
    --out "$OUT/threads"
# A scene pays nothing for features it does not use: the direct room, and the same
# room with an unused textured material and an unused alpha-blended one, alternately.
python3 benches/scene_variants.py unused "$OUT/room-direct-unused.gltf"
for r in 1 2 3; do
    for v in scenes/room-direct/room-direct.gltf "$OUT/room-direct-unused.gltf"; do
        name=$(basename "$v" .gltf)
        $H bench "$v" --reference auto --reference-spp 16 --width 256 -q --spp 32 \
            --integrators pt,bdpt --seed "$r" --out "$OUT/unused/$name-$r"
    done
done
# Peak memory: every shipped scene, and the room with a million-triangle sphere.
python3 benches/scene_variants.py million "$OUT/room-million.gltf"
for v in scenes/*/*.gltf "$OUT/room-million.gltf"; do
    for i in pt bdpt; do
        echo "$v $i"
        $H render "$v" -o "$OUT/memory.exr" --width 400 --spp 4 --integrator $i 2>&1 | grep memory
    done
done
