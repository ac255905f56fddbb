#!/usr/bin/env bash
# Builds the fuzzer's seed corpus (every shipped scene and corpus file) and the folder
# its relative URIs resolve in (their buffers and images, flattened), then says how to
# run it. Needs a nightly toolchain and `cargo install cargo-fuzz`.
set -euo pipefail
cd "$(dirname "$0")"
rm -rf corpus/load_gltf scene-dir
mkdir -p corpus/load_gltf scene-dir
find ../scenes ../tests/corpus ../tests/data -type f \( -name '*.gltf' -o -name '*.glb' \) -print0 |
  while IFS= read -r -d '' f; do
    cp "$f" "corpus/load_gltf/$(echo "$f" | tr '/' '_' | sed 's/^\.*_*//')"
  done
# The same scenes packed as .glb (buffers and images embedded), up to 256 KiB each.
find ../scenes ../tests/corpus -type f -name '*.gltf' -print0 |
  while IFS= read -r -d '' f; do
    python3 pack_glb.py "$f" "corpus/load_gltf/$(echo "$f" | tr '/' '_' | sed 's/^\.*_*//').glb" 262144
  done
find ../scenes ../tests/corpus ../tests/data -type f \( -name '*.bin' -o -name '*.png' -o -name '*.jpg' -o -name '*.webp' -o -name '*.ktx2' \) -print0 |
  while IFS= read -r -d '' f; do
    cp -n "$f" scene-dir/ || true
  done
echo "seeds: $(ls corpus/load_gltf | wc -l), scene-dir files: $(ls scene-dir | wc -l)"
echo "run:   cargo +nightly fuzz run load_gltf -- -max_total_time=600 -rss_limit_mb=2048"

# The environment reader's seeds: the shipped sky (run-length encoded RGBE) and a small
# OpenEXR render, each behind the byte that picks its name (even: .hdr, odd: .exr), and
# each under the other name too (the mislabelled cases).
rm -rf corpus/read_environment
mkdir -p corpus/read_environment
exr=$(mktemp -d)/small.exr
(cd .. && cargo run --release --quiet -- render scenes/cornell-box/cornell-box.gltf \
    -o "$exr" --width 16 --spp 1 --quiet)
for pick in 0 1; do
  { printf "\\$(printf '%03o' $pick)"; cat ../scenes/sky/sky.hdr; } > corpus/read_environment/sky-$pick
  { printf "\\$(printf '%03o' $pick)"; cat "$exr"; } > corpus/read_environment/exr-$pick
done
echo "seeds: $(ls corpus/read_environment | wc -l)"
echo "run:   cargo +nightly fuzz run read_environment -- -max_total_time=600 -rss_limit_mb=2048"
