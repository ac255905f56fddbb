#!/usr/bin/env bash
# Builds the fuzzer's seed corpus (every shipped scene and corpus file) and the folder
# its relative URIs resolve in (their buffers and images, flattened), then says how to
# run it. Needs a nightly toolchain and `cargo install cargo-fuzz`.
set -euo pipefail
cd "$(dirname "$0")"
rm -rf corpus/load_gltf scene-dir
mkdir -p corpus/load_gltf scene-dir
find ../scenes ../tests/corpus -type f \( -name '*.gltf' -o -name '*.glb' \) -print0 |
  while IFS= read -r -d '' f; do
    cp "$f" "corpus/load_gltf/$(echo "$f" | tr '/' '_' | sed 's/^\.*_*//')"
  done
# The same scenes packed as .glb (buffers and images embedded), up to 256 KiB each.
find ../scenes ../tests/corpus -type f -name '*.gltf' -print0 |
  while IFS= read -r -d '' f; do
    python3 pack_glb.py "$f" "corpus/load_gltf/$(echo "$f" | tr '/' '_' | sed 's/^\.*_*//').glb" 262144
  done
find ../scenes ../tests/corpus -type f \( -name '*.bin' -o -name '*.png' -o -name '*.jpg' \) -print0 |
  while IFS= read -r -d '' f; do
    cp -n "$f" scene-dir/ || true
  done
echo "seeds: $(ls corpus/load_gltf | wc -l), scene-dir files: $(ls scene-dir | wc -l)"
echo "run:   cargo +nightly fuzz run load_gltf -- -max_total_time=600 -rss_limit_mb=2048"
