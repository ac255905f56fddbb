#!/usr/bin/env bash
# Renders one frame as a Slurm job array, one part of the samples per task, then
# merges the parts in a job that waits for the array (--dependency=afterok).
#
#   scripts/slurm/render-array.sh SCENE OUT.exr|OUT.png --spp N --parts K [render options]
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
    exit 2
}
[ $# -ge 2 ] || usage
scene=$1 out=$2
shift 2
spp= parts=
render_args=()
while [ $# -gt 0 ]; do
    case $1 in
        --spp) spp=${2:-}; shift 2 || usage ;;
        --parts) parts=${2:-}; shift 2 || usage ;;
        --part|--samples|-o|--output)
            echo "$0: $1 is chosen by the script" >&2; exit 2 ;;
        *) render_args+=("$1"); shift ;;
    esac
done
[[ $spp =~ ^[1-9][0-9]*$ ]] || { echo "$0: --spp N is needed (a positive count)" >&2; exit 2; }
[[ $parts =~ ^[1-9][0-9]*$ ]] || { echo "$0: --parts K is needed (a positive count)" >&2; exit 2; }
[ "$parts" -le "$spp" ] || { echo "$0: --parts $parts is more than --spp $spp: some parts would hold no sample" >&2; exit 2; }
[ -e "$scene" ] || { echo "$0: $scene: no such scene" >&2; exit 1; }
command -v sbatch >/dev/null || { echo "$0: sbatch not found: is this a Slurm login node?" >&2; exit 1; }

halfway=${HALFWAY:-halfway}
case $halfway in */*) halfway=$(cd "$(dirname "$halfway")" && pwd)/$(basename "$halfway") ;; esac
abs() { case $1 in /*) printf '%s' "$1" ;; *) printf '%s/%s' "$PWD" "$1" ;; esac; }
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
