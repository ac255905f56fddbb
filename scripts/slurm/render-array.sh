#!/usr/bin/env bash
# Renders one frame as a Slurm job array, one part of the samples per task, then
# merges the parts in a job that waits for the array (--dependency=afterok); or an
# animation, one frame per task.
#
#   scripts/slurm/render-array.sh SCENE OUT.exr|OUT.png --spp N --parts K [render options]
#   scripts/slurm/render-array.sh SCENE OUT-%04d.png --frames FIRST..LAST --fps F [render options]
#
# With --frames, task i renders frame i posed at --frame-time i/F to OUT with the
# frame number printed into it (printf's %d, %04d, ...); the scripts and logs go to
# OUT.frames/ (render-frame.sh, frame-i.log), and a failed frame is submitted again by
# `sbatch --array=i OUT.frames/render-frame.sh`. It prints the array's job id.
#
# The parts and their logs go to OUT.parts/ (part-1.exr ... part-K.exr, part-K.log),
# with the two job scripts, so that a task that failed can be submitted again by
# itself and the merge after it:
#
#   sbatch --array=3 OUT.parts/render-part.sh
#   sbatch OUT.parts/merge.sh        # names any part still missing
#
# Tasks ask to be requeued if their node fails (--requeue). Everything else about the
# jobs comes from Slurm's own environment (SBATCH_PARTITION, SBATCH_ACCOUNT,
# SBATCH_TIMELIMIT, ...). HALFWAY names the renderer (default: `halfway` on PATH; a
# relative path is made absolute); TASK_CPUS the cores each task asks for (default 1).
# Prints the two job ids.
set -euo pipefail

usage() {
    echo "usage: $0 SCENE OUT.exr|OUT.png --spp N --parts K [render options]" >&2
    echo "       $0 SCENE OUT-%04d.png --frames FIRST..LAST --fps F [render options]" >&2
    exit 2
}
[ $# -ge 2 ] || usage
scene=$1 out=$2
shift 2
spp= parts= frames= fps=
render_args=()
while [ $# -gt 0 ]; do
    case $1 in
        --spp) spp=${2:-}; shift 2 || usage ;;
        --parts) parts=${2:-}; shift 2 || usage ;;
        --frames) frames=${2:-}; shift 2 || usage ;;
        --fps) fps=${2:-}; shift 2 || usage ;;
        --part|--samples|-o|--output|--frame-time)
            echo "$0: $1 is chosen by the script" >&2; exit 2 ;;
        *) render_args+=("$1"); shift ;;
    esac
done

halfway=${HALFWAY:-halfway}
case $halfway in */*) halfway=$(cd "$(dirname "$halfway")" && pwd)/$(basename "$halfway") ;; esac
abs() { case $1 in /*) printf '%s' "$1" ;; *) printf '%s/%s' "$PWD" "$1" ;; esac; }

if [ -n "$frames" ]; then
    [[ $frames =~ ^([0-9]+)\.\.([0-9]+)$ ]] || { echo "$0: --frames FIRST..LAST (frame numbers, FIRST <= LAST)" >&2; exit 2; }
    first=${BASH_REMATCH[1]} last=${BASH_REMATCH[2]}
    [ "$first" -le "$last" ] || { echo "$0: --frames $frames: FIRST is after LAST" >&2; exit 2; }
    [[ $fps =~ ^[0-9]*\.?[0-9]+$ ]] && awk -v f="$fps" 'BEGIN { exit !(f > 0) }' \
        || { echo "$0: --frames needs --fps F (frames per second, positive)" >&2; exit 2; }
    [ -z "$parts" ] || { echo "$0: --frames renders each frame whole: --parts is for one frame" >&2; exit 2; }
    [[ $out == *%*d* ]] || { echo "$0: $out: the output of --frames needs the frame number in it (%04d)" >&2; exit 2; }
    [ -e "$scene" ] || { echo "$0: $scene: no such scene" >&2; exit 1; }
    command -v sbatch >/dev/null || { echo "$0: sbatch not found: is this a Slurm login node?" >&2; exit 1; }
    scene=$(abs "$scene")
    out=$(abs "$out")
    dir=${out%.*}.frames
    dir=${dir//%/}
    mkdir -p "$dir"
    {
        echo '#!/usr/bin/env bash'
        echo 'set -euo pipefail'
        echo 'frame=$SLURM_ARRAY_TASK_ID'
        printf 'time=$(awk -v f="$frame" -v r=%q '"'"'BEGIN { printf "%%.9g", f / r }'"'"')\n' "$fps"
        printf 'out=$(printf %q "$frame")\n' "$out"
        printf 'exec %q render %q --frame-time "$time" -q -o "$out"' "$halfway" "$scene"
        [ -z "$spp" ] || printf ' --spp %q' "$spp"
        for a in "${render_args[@]}"; do printf ' %q' "$a"; done
        [[ " ${render_args[*]} " == *" --threads "* ]] || echo -n ' --threads "${SLURM_CPUS_PER_TASK:-1}"'
        echo
    } > "$dir/render-frame.sh"
    chmod +x "$dir/render-frame.sh"
    array=$(sbatch --parsable --array="$first-$last" --requeue --job-name=halfway-frame \
        --cpus-per-task="${TASK_CPUS:-1}" --output="$dir/frame-%a.log" "$dir/render-frame.sh")
    array=${array%%;*}
    echo "render array $array (frames $first to $last at $fps per second) -> $out"
    exit 0
fi
[ -z "$fps" ] || { echo "$0: --fps is for --frames" >&2; exit 2; }
[[ $spp =~ ^[1-9][0-9]*$ ]] || { echo "$0: --spp N is needed (a positive count)" >&2; exit 2; }
[[ $parts =~ ^[1-9][0-9]*$ ]] || { echo "$0: --parts K is needed (a positive count)" >&2; exit 2; }
[ "$parts" -le "$spp" ] || { echo "$0: --parts $parts is more than --spp $spp: some parts would hold no sample" >&2; exit 2; }
[ -e "$scene" ] || { echo "$0: $scene: no such scene" >&2; exit 1; }
command -v sbatch >/dev/null || { echo "$0: sbatch not found: is this a Slurm login node?" >&2; exit 1; }
scene=$(abs "$scene")
out=$(abs "$out")
dir=${out%.*}.parts
mkdir -p "$dir"

# The job scripts, with every argument quoted as given.
{
    echo '#!/usr/bin/env bash'
    echo 'set -euo pipefail'
    printf 'exec %q render %q --spp %q --part "$SLURM_ARRAY_TASK_ID"/%q -q -o %q' \
        "$halfway" "$scene" "$spp" "$parts" "$dir/part-" 
    echo -n '"$SLURM_ARRAY_TASK_ID".exr'
    for a in "${render_args[@]}"; do printf ' %q' "$a"; done
    # As many threads as the task was given cores (unless the options say otherwise).
    [[ " ${render_args[*]} " == *" --threads "* ]] || echo -n ' --threads "${SLURM_CPUS_PER_TASK:-1}"'
    echo
} > "$dir/render-part.sh"
{
    echo '#!/usr/bin/env bash'
    echo 'set -euo pipefail'
    printf 'exec %q merge' "$halfway"
    for k in $(seq 1 "$parts"); do printf ' %q' "$dir/part-$k.exr"; done
    printf ' -o %q\n' "$out"
} > "$dir/merge.sh"
chmod +x "$dir/render-part.sh" "$dir/merge.sh"

array=$(sbatch --parsable --array="1-$parts" --requeue --job-name=halfway-part \
    --cpus-per-task="${TASK_CPUS:-1}" --output="$dir/part-%a.log" "$dir/render-part.sh")
array=${array%%;*}
merge=$(sbatch --parsable --dependency="afterok:$array" --kill-on-invalid-dep=yes \
    --job-name=halfway-merge --output="$dir/merge.log" "$dir/merge.sh")
merge=${merge%%;*}
echo "render array $array ($parts parts of $spp spp) -> $dir/part-*.exr"
echo "merge $merge (after the array) -> $out"
