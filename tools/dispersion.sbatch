#!/usr/bin/env bash
# A Monte Carlo dispersion spread over a Slurm job array: each array task runs
# one shard of the samples (traverse check --shard I/K), a dependent job merges
# them (traverse merge-dispersion) into the report one run would have written,
# bit for bit (samples are seeded by their index, docs/check.md).
#
#   sbatch --array=1-8 tools/dispersion.sbatch SCENARIO SAMPLES [CHECK OPTIONS...]
#   # then, when all tasks have finished (or chain it: see below):
#   traverse merge-dispersion dispersion/shard-*-of-8.json --json dispersion/report.json
#
# Chained in one go:
#   jid=$(sbatch --parsable --array=1-8 tools/dispersion.sbatch site/scenario.json 4000 --rules rules.json)
#   sbatch --dependency=afterok:$jid --wrap \
#     "build/app/traverse merge-dispersion dispersion/shard-*-of-8.json --json dispersion/report.json"
#
# Environment: TRAVERSE (default build/app/traverse), OUT (default dispersion/).
# Every task must see the same input files (a shared file system): the shards
# carry a fingerprint of the inputs and merge-dispersion refuses a mismatch.
#SBATCH --job-name=traverse-dispersion
#SBATCH --cpus-per-task=4
#SBATCH --time=01:00:00
#SBATCH --output=dispersion/slurm-%A_%a.out
set -euo pipefail
if [ $# -lt 2 ]; then
  echo "usage: sbatch --array=1-K tools/dispersion.sbatch SCENARIO SAMPLES [check options...]" >&2
  exit 2
fi
scenario=$1 samples=$2
shift 2
: "${SLURM_ARRAY_TASK_ID:?run this with sbatch --array=1-K (shard I of K, counting from 1)}"
count=${SLURM_ARRAY_TASK_COUNT:-$SLURM_ARRAY_TASK_MAX}
traverse=${TRAVERSE:-build/app/traverse}
out=${OUT:-dispersion}
mkdir -p "$out"
# Exit 1 (a rule failed in the nominal drive) still leaves a valid shard.
set +e
"$traverse" check "$scenario" --dispersion "$samples" --shard "$SLURM_ARRAY_TASK_ID/$count" \
  --threads "${SLURM_CPUS_PER_TASK:-0}" --quiet "$@" \
  --json "$out/shard-$SLURM_ARRAY_TASK_ID-of-$count.json"
rc=$?
set -e
[ $rc -le 1 ] || exit $rc
