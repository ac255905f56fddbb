#!/usr/bin/env bash
# The loading figures of BENCHMARKS.md ("Instancing and compressed files"): for each
# file, the load time `halfway info` reports and the process's peak memory, the
# median of REPEATS runs (default 5), and the acceleration build.
#   benches/load_figures.sh HALFWAY FILE...
# HALFWAY_ARGS adds options to every `info` (for example `--instancing copy`).
set -euo pipefail
halfway=$1
shift
repeats=${REPEATS:-5}
printf '| file | size (MiB) | world triangles | load (s) | BVH build (s) | BVH (MiB) | peak memory (MiB) |\n|---|---|---|---|---|---|---|\n'
for f in "$@"; do
    loads=() peaks=()
    for _ in $(seq "$repeats"); do
        # shellcheck disable=SC2086
        out=$( { /usr/bin/time -f 'peak %M' "$halfway" info "$f" ${HALFWAY_ARGS:-}; } 2>&1 )
        loads+=("$(awk '/^loading/ {print $2}' <<<"$out")")
        peaks+=("$(awk '/^peak/ {printf "%.0f", $2 / 1024}' <<<"$out")")
        build=$(awk '/^backend/ {print $5}' <<<"$out")
        mib=$(awk '/^backend/ {print $7}' <<<"$out")
        tris=$(awk '/^geometry/ {print $2}' <<<"$out")
    done
    median() { printf '%s\n' "$@" | sort -g | awk '{a[NR]=$1} END {print a[int((NR+1)/2)]}'; }
    size=$(awk -v b="$(stat -c %s "$f")" 'BEGIN { printf "%.1f", b / 1048576 }')
    printf '| %s | %s | %s | %s | %s | %s | %s |\n' "$(basename "$f")" "$size" "$tris" \
        "$(median "${loads[@]}")" "$build" "$mib" "$(median "${peaks[@]}")"
done
