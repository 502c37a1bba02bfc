#!/usr/bin/env bash
# A towfleet sweep over a Slurm job array: task K of N runs shard K/N of the spec into its own
# folder; a last job, started when every task has ended well, merges the shards.
#
#   sbatch --array=1-16 docs/scripts/sweep-slurm.sh configs/sweeps/case3-current.toml sweeps/case3-current
#   # when the array is done (or chained: see the bottom of this file):
#   towfleet sweep merge sweeps/case3-current/shard-* --out sweeps/case3-current/all
#
# A task that failed or was preempted is simply submitted again (`sbatch --array=7 ...`): it
# skips the chunks its folder already holds. The shards must be of the same spec and base
# scenario and of the same towfleet version (merge refuses them otherwise, naming the folders).
#
#SBATCH --job-name=towfleet-sweep
#SBATCH --cpus-per-task=8
#SBATCH --time=02:00:00
#SBATCH --output=towfleet-sweep-%A_%a.out
set -euo pipefail

spec=${1:?usage: sbatch --array=1-N sweep-slurm.sh SPEC OUT}
out=${2:?usage: sbatch --array=1-N sweep-slurm.sh SPEC OUT}
k=${SLURM_ARRAY_TASK_ID:?run this with sbatch --array=1-N}
n=${SLURM_ARRAY_TASK_COUNT:-$SLURM_ARRAY_TASK_MAX}

# Figures are drawn by the merge; each shard writes its chunks and results.csv only.
towfleet sweep "$spec" --shard "$k/$n" --jobs "${SLURM_CPUS_PER_TASK:-0}" \
    --out "$out/shard-$k" --no-plots

# To merge as soon as the array is done, submit the merge with a dependency:
#   job=$(sbatch --parsable --array=1-16 docs/scripts/sweep-slurm.sh SPEC OUT)
#   sbatch --dependency=afterok:$job --wrap "towfleet sweep merge OUT/shard-* --out OUT/all"
