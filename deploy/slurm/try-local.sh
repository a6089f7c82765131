#!/usr/bin/env bash
# Runs deploy/slurm/render-array.sbatch for real on a single-node Slurm on this machine:
# slurmctld and slurmd on localhost (configured in a temporary directory through SLURM_CONF,
# nothing in /etc/slurm is touched), munge for authentication. It submits a 3-task array and
# the dependent merge job on a small scene, waits for them, checks that the merged image has
# the bits of one `bdpm render` of all the iterations, prints what the jobs printed, and
# stops the daemons it started.
#
# Needs root and Debian's packages: apt-get install -y slurm-wlm (brings munge).
# Usage: deploy/slurm/try-local.sh            (builds bdpm with cargo unless BDPM is set)
set -euo pipefail
repo=$(cd "$(dirname "$0")/../.." && pwd)
here="$repo/deploy/slurm"
for tool in slurmctld slurmd sbatch squeue munged; do
    command -v "$tool" >/dev/null || { echo "try-local: $tool not found (apt-get install -y slurm-wlm)" >&2; exit 2; }
done
if [[ -z "${BDPM:-}" ]]; then
    (cd "$repo" && cargo build --release -p bdpm-host --bin bdpm)
    BDPM="$repo/target/release/bdpm"
fi
export BDPM
work=$(mktemp -d /tmp/bdpm-slurm.XXXXXX)
chmod 755 "$work"
pids=()
cleanup() {
    for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done
    [[ -f "$work/slurmctld.pid" ]] && kill "$(cat "$work/slurmctld.pid")" 2>/dev/null || true
    [[ -f "$work/slurmd.pid" ]] && kill "$(cat "$work/slurmd.pid")" 2>/dev/null || true
    [[ -f "$work/munged.pid" ]] && kill "$(cat "$work/munged.pid")" 2>/dev/null || true
    sleep 1
}
trap cleanup EXIT

# munge: its own socket, key and pid file in $work.
mkdir -p "$work/munge"
if [[ ! -s /etc/munge/munge.key ]]; then
    mungekey --create --keyfile=/etc/munge/munge.key 2>/dev/null || \
        dd if=/dev/urandom of=/etc/munge/munge.key bs=1024 count=1 status=none
    chown munge:munge /etc/munge/munge.key 2>/dev/null || true
    chmod 400 /etc/munge/munge.key
fi
chown munge:munge "$work/munge" 2>/dev/null || true
socket="$work/munge/munge.socket"
runuser -u munge -- munged --socket="$socket" --pid-file="$work/munge/munged.pid" \
    --log-file="$work/munge/munged.log" --seed-file="$work/munge/munged.seed" --force
cp "$work/munge/munged.pid" "$work/munged.pid"

host=$(hostname -s)
cpus=$(nproc)
mkdir -p "$work/state" "$work/spool" "$work/log"
export SLURM_CONF="$work/slurm.conf"
cat > "$SLURM_CONF" <<CONF
ClusterName=bdpm-try
SlurmctldHost=$host(127.0.0.1)
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$socket
CredType=cred/munge
MpiDefault=none
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
SlurmctldPort=6917
SlurmdPort=6918
StateSaveLocation=$work/state
SlurmdSpoolDir=$work/spool
SlurmctldPidFile=$work/slurmctld.pid
SlurmdPidFile=$work/slurmd.pid
SlurmctldLogFile=$work/log/slurmctld.log
SlurmdLogFile=$work/log/slurmd.log
NodeName=$host NodeAddr=127.0.0.1 CPUs=$cpus State=UNKNOWN
PartitionName=try Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
slurmctld -i
slurmd
for _ in $(seq 60); do
    if sinfo -h -o '%t' 2>/dev/null | grep -qE '^(idle|mix|alloc)'; then break; fi
    sleep 1
done
echo "== $(sinfo -V), $cpus CPUs on $host"
sinfo

# The render: a 32x32 svcm-point, 9 iterations of 2000 light paths with optimal-box (and its
# defaults, the continuation roulette and the weight memo).
jobdir="$work/job"
mkdir -p "$jobdir"
"$BDPM" scenes --export svcm-point | sed 's/^width = 512/width = 32/; s/^height = 512/height = 32/' > "$jobdir/scene.toml"
export SCENE="$jobdir/scene.toml" ITERATIONS=9 PARTS="$jobdir/parts" OUT="$jobdir/merged.exr"
export RENDER_ARGS="--photons 2000 --strategy optimal-box"
echo "== submit"
(cd "$jobdir" && "$here/submit-render.sh" 3 --chdir="$jobdir")
for _ in $(seq 300); do
    [[ -z "$(squeue -h 2>/dev/null)" ]] && break
    sleep 1
done
echo "== squeue (empty when done)"
squeue
for f in "$jobdir"/bdpm-*.out; do
    echo "== $(basename "$f")"
    cat "$f"
done
[[ -f "$OUT" ]] || { echo "try-local: no merged image (see the logs in $work/log)" >&2; exit 1; }
echo "== the same render in one process ($cpus threads; each task ran on 1)"
# shellcheck disable=SC2086
"$BDPM" render --scene "$SCENE" --iterations 9 $RENDER_ARGS --threads "$cpus" --quiet \
    --out "$jobdir/single.exr" | tail -1
if cmp -s "$jobdir/single.exr" "$OUT"; then
    echo "try-local: OK: the merged image of 3 array tasks has the bits of the single render"
    echo "try-local: jobs' files and the daemons' logs are in $work"
else
    echo "try-local: FAIL: the merged image differs from the single render" >&2
    exit 1
fi
