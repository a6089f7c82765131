#!/usr/bin/env bash
# One render split over a Slurm job array: task K renders part K of N of the iterations
# (`bdpm render --part auto` reads SLURM_ARRAY_TASK_ID / _MIN / _COUNT) and writes its exact
# sums to $PARTS/part-K.accum. Submit it with submit-render.sh (or the two sbatch lines in
# README.md), which adds the merge job that waits for every task (afterok).
#
# Everything is set through the environment (sbatch --export), so one file serves every scene:
#   BDPM       the bdpm binary                       (default: bdpm on PATH)
#   SCENE      built-in scene name or scene file     (default: svcm-point)
#   ITERATIONS the whole render's iterations         (default: 64)
#   PARTS      shared directory for the parts        (default: $SLURM_SUBMIT_DIR/parts)
#   RENDER_ARGS further render flags, the same for every task (seed, photons, strategy, …)
#
#SBATCH --job-name=bdpm-part
#SBATCH --array=1-4
#SBATCH --cpus-per-task=1
#SBATCH --time=01:00:00
#SBATCH --output=bdpm-part-%A_%a.out
#SBATCH --signal=B:TERM@120
set -euo pipefail
BDPM=${BDPM:-bdpm}
SCENE=${SCENE:-svcm-point}
ITERATIONS=${ITERATIONS:-64}
PARTS=${PARTS:-${SLURM_SUBMIT_DIR:-.}/parts}
mkdir -p "$PARTS"
part="$PARTS/part-${SLURM_ARRAY_TASK_ID}"
# A task killed at its time limit gets SIGTERM 120 s before (--signal above): bdpm finishes
# the iteration in flight, writes the sums marked interrupted and exits with 130. Requeued
# or re-run, the task continues from its next iteration instead of starting again.
if [[ -f "$part.accum" ]]; then
    # shellcheck disable=SC2086
    exec "$BDPM" render --resume "$part.accum" --threads "${SLURM_CPUS_PER_TASK:-1}" --quiet
fi
# shellcheck disable=SC2086
exec "$BDPM" render --scene "$SCENE" --iterations "$ITERATIONS" --part auto \
    --threads "${SLURM_CPUS_PER_TASK:-1}" --out "$part.exr" --quiet ${RENDER_ARGS:-}
