#!/usr/bin/env bash
# The merge job of render-array.sbatch: adds every part's exact sums in $PARTS into
# $OUT (.exr, .png, .csv, .json, .accum). Submitted with --dependency=afterok:<array job>, so
# it runs once every task has succeeded; a missing or foreign part makes it fail, naming it.
#   BDPM   the bdpm binary            (default: bdpm on PATH)
#   PARTS  the parts' directory       (default: $SLURM_SUBMIT_DIR/parts)
#   OUT    the merged image           (default: $SLURM_SUBMIT_DIR/merged.exr)
#   MERGE_ARGS further merge flags (--reference REF.exr, --allow-gaps)
#
#SBATCH --job-name=bdpm-merge
#SBATCH --cpus-per-task=1
#SBATCH --time=00:20:00
#SBATCH --output=bdpm-merge-%j.out
set -euo pipefail
BDPM=${BDPM:-bdpm}
PARTS=${PARTS:-${SLURM_SUBMIT_DIR:-.}/parts}
OUT=${OUT:-${SLURM_SUBMIT_DIR:-.}/merged.exr}
shopt -s nullglob
parts=("$PARTS"/part-*.accum)
if (( ${#parts[@]} == 0 )); then
    echo "merge: no part-*.accum in $PARTS" >&2
    exit 1
fi
# shellcheck disable=SC2086
exec "$BDPM" merge "${parts[@]}" --out "$OUT" ${MERGE_ARGS:-}
