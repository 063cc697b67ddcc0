#!/usr/bin/env bash
# One shard of `pipesnake ensemble` per task of a Slurm job array:
#   sbatch --array=0-3 scripts/slurm/ensemble-array.sbatch SPEC OUT [ensemble flags...]
# writes OUT/shard-I for I = 0..3; then, after the array (e.g. a job with
# --dependency=afterok:JOBID, or `sbatch --wait`):
#   pipesnake ensemble merge OUT/shard-* --out OUT/all
# PIPESNAKE names the binary (default: pipesnake on PATH).
#SBATCH --job-name=pipesnake-ensemble
#SBATCH --cpus-per-task=1
#SBATCH --output=pipesnake-ensemble-%A_%a.out
set -euo pipefail
spec=$1
out=$2
shift 2
i=${SLURM_ARRAY_TASK_ID:?run it as a job array: sbatch --array=0-N ...}
n=${SLURM_ARRAY_TASK_COUNT:?run it as a job array: sbatch --array=0-N ...}
exec "${PIPESNAKE:-pipesnake}" ensemble "$spec" --shard "$i/$n" --jobs "${SLURM_CPUS_PER_TASK:-1}" \
    --out "$out/shard-$i" "$@"
