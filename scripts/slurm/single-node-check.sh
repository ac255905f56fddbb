#!/usr/bin/env bash
# A real one-node Slurm cluster on this machine, to check the split-render path end
# to end: installs Debian's slurm-wlm and munge if they are missing (needs root),
# writes a slurm.conf for this host in a temporary folder, starts munged, slurmctld
# and slurmd, renders the shipped Cornell box as a 4-part job array with
# scripts/slurm/render-array.sh, checks the merged image against a single render of
# the same samples (to the merge's rounding bound), prints the wall times, and stops
# everything it started.
#
#   scripts/slurm/single-node-check.sh [HALFWAY]   (default: target/release/halfway)
#
# SPP, SIZE and PARTS change the render (defaults 64, 128 and 4).
set -euo pipefail

root=$(cd "$(dirname "$0")/../.." && pwd)
halfway=${1:-$root/target/release/halfway}
spp=${SPP:-64} size=${SIZE:-128} parts=${PARTS:-4}
[ -x "$halfway" ] || { echo "$0: $halfway: build it first (cargo build --release)" >&2; exit 1; }
if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq slurm-wlm munge >/dev/null
fi

work=$(mktemp -d /tmp/halfway-slurm.XXXXXX)
chmod 700 "$work"
pids=()
cleanup() {
    status=$?
    for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done
    for p in "${pids[@]}"; do wait "$p" 2>/dev/null || true; done
    if [ $status -ne 0 ]; then
        echo "--- logs ($work/log) ---" >&2
        tail -n 20 "$work"/log/* "$work"/out/*.log 2>/dev/null >&2 || true
    fi
    rm -rf "$work"
    exit $status
}
trap cleanup EXIT
mkdir -p "$work"/{state,spool,log,munge,run,out}

# munge: a fresh key and a socket of our own, not the system's.
dd if=/dev/urandom bs=1024 count=1 of="$work/munge/munge.key" 2>/dev/null
chmod 400 "$work/munge/munge.key"
socket=$work/munge/munge.socket
munged --foreground --force --key-file="$work/munge/munge.key" --socket="$socket" \
    --pid-file="$work/munge/munged.pid" --seed-file="$work/munge/seed" \
    --log-file="$work/log/munged.log" >>"$work/log/munged.out" 2>&1 &
pids+=($!)

host=$(hostname -s)
cpus=$(nproc)
mem=$(( $(awk '/MemTotal/ {print $2}' /proc/meminfo) / 1024 * 9 / 10 ))
export SLURM_CONF=$work/slurm.conf
cat > "$SLURM_CONF" <<CONF
ClusterName=halfway-check
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=16817
SlurmdPort=16818
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$socket
SlurmUser=root
SlurmdUser=root
StateSaveLocation=$work/state
SlurmdSpoolDir=$work/spool
SlurmctldPidFile=$work/run/slurmctld.pid
SlurmdPidFile=$work/run/slurmd.pid
SlurmctldLogFile=$work/log/slurmctld.log
SlurmdLogFile=$work/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SwitchType=switch/none
MpiDefault=none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
ReturnToService=2
NodeName=$host NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=check Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
for i in $(seq 50); do [ -S "$socket" ] && break; sleep 0.1; done
slurmctld -D -i >>"$work/log/slurmctld.out" 2>&1 &
pids+=($!)
slurmd -D >>"$work/log/slurmd.out" 2>&1 &
pids+=($!)
for i in $(seq 120); do
    state=$(sinfo -h -N -o %T 2>/dev/null || true)
    [ "$state" = idle ] && break
    sleep 0.5
done
[ "$state" = idle ] || { echo "$0: the node did not come up (state '$state')" >&2; exit 1; }
echo "slurm: one node ($host, $cpus CPUs) up"

scene=$root/scenes/cornell-box/cornell-box.gltf
opts=(--width "$size" --height "$size" --integrator bdpt)
start=$(date +%s%N)
HALFWAY=$halfway TASK_CPUS=1 "$root/scripts/slurm/render-array.sh" "$scene" "$work/out/merged.exr" \
    --spp "$spp" --parts "$parts" "${opts[@]}"
# The merge job runs last: wait until the queue is empty.
for i in $(seq 1200); do
    [ -z "$(squeue -h -o %i)" ] && break
    sleep 0.25
done
array_s=$(awk -v a="$start" -v b="$(date +%s%N)" 'BEGIN { printf "%.2f", (b - a) / 1e9 }')
[ -f "$work/out/merged.exr" ] || { echo "$0: the merge wrote nothing" >&2; exit 1; }
merge_line=$(grep 'merged' "$work/out/merged.parts/merge.log")

start=$(date +%s%N)
"$halfway" render "$scene" --spp "$spp" "${opts[@]}" -q -o "$work/out/single.exr"
single_s=$(awk -v a="$start" -v b="$(date +%s%N)" 'BEGIN { printf "%.2f", (b - a) / 1e9 }')
diff=$("$halfway" compare "$work/out/merged.exr" "$work/out/single.exr" | awk '/largest relative difference/ {print $4}')
echo "array of $parts parts ($spp spp, ${size}², bdpt, one core each): ${array_s} s from submission to the merged image"
echo "single render of the same samples ($cpus threads): ${single_s} s"
echo "merge: $merge_line"
echo "largest relative difference, merged against single: $diff (bound 1.8e-7)"
awk -v d="$diff" 'BEGIN { exit !(d <= 1.8e-7) }' || { echo "$0: the merge differs from the single render" >&2; exit 1; }

# An animation, one frame per task: each frame as a direct render at its time gives it.
anim=$root/tests/corpus/blender-roundtrip/03_skinned_cylinder/03_skinned_cylinder.gltf
HALFWAY=$halfway "$root/scripts/slurm/render-array.sh" "$anim" "$work/out/frame-%03d.exr" \
    --frames 1..3 --fps 4 --spp 4 --width 24 --height 24
for i in $(seq 1200); do
    [ -z "$(squeue -h -o %i)" ] && break
    sleep 0.25
done
for f in 1 2 3; do
    t=$(awk -v f=$f 'BEGIN { printf "%.9g", f / 4 }')
    "$halfway" render "$anim" --frame-time "$t" --spp 4 --width 24 --height 24 -q -o "$work/out/direct-$f.exr"
    d=$("$halfway" compare "$work/out/frame-00$f.exr" "$work/out/direct-$f.exr" | awk '/largest relative difference/ {print $4}')
    awk -v d="$d" 'BEGIN { exit !(d == 0) }' || { echo "$0: frame $f differs from its direct render ($d)" >&2; exit 1; }
done
d=$("$halfway" compare "$work/out/frame-001.exr" "$work/out/frame-003.exr" | awk '/largest relative difference/ {print $4}')
awk -v d="$d" 'BEGIN { exit !(d > 0.01) }' || { echo "$0: frames 1 and 3 are the same image ($d)" >&2; exit 1; }
echo "frames 1 to 3 (one task each) equal their direct renders at 0.25, 0.5 and 0.75 s"
echo "single-node check passed"
