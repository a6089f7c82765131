#!/usr/bin/env bash
# Submits a split render: the array job (render-array.sbatch, N tasks) and the merge job
# that waits for all of them. Usage:
#   deploy/slurm/submit-render.sh N [sbatch options...]
# with SCENE, ITERATIONS, PARTS, OUT, BDPM, RENDER_ARGS in the environment (see the .sbatch
# files). Prints the two job ids.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
n=${1:?usage: submit-render.sh N [sbatch options...]}
shift
array=$(sbatch --parsable --array="1-$n" --export=ALL "$@" "$here/render-array.sbatch")
array=${array%%;*}
merge=$(sbatch --parsable --dependency="afterok:$array" --kill-on-invalid-dep=yes \
    --export=ALL "$@" "$here/merge.sbatch")
echo "array job $array ($n parts), merge job ${merge%%;*}"
