#!/usr/bin/env bash
# One shard of a marths robustness study per task of a Slurm job array. From the repository root:
#
#   jid=$(sbatch --parsable --array=0-$((N-1)) scripts/slurm/campaign.sbatch STUDY.toml DIR)
#   sbatch --dependency=afterok:$jid scripts/slurm/merge.sbatch DIR DIR/merged
#
# Task i runs shard i of N (SLURM_ARRAY_TASK_ID / SLURM_ARRAY_TASK_COUNT) into DIR, one trial per
# thread on --cpus-per-task threads (default 2; `sbatch -c 8 ...` for more). A task that is
# requeued, or resubmitted by hand with the same array, skips the trials already in DIR.
# MARTHS_BIN (default target/release/marths) and MARTHS_DIST (default dist) locate the binary
# and the packaged FMUs; both must be on a file system the compute nodes share.
#SBATCH --job-name=marths-campaign
#SBATCH --cpus-per-task=2
#SBATCH --output=slurm-%A_%a.out
set -euo pipefail

if [ $# -ne 2 ]; then
  echo "usage: sbatch --array=0-\$((N-1)) $0 STUDY.toml DIR" >&2
  exit 2
fi
study=$1
dir=$2
if [ -z "${SLURM_ARRAY_TASK_ID:-}" ] || [ -z "${SLURM_ARRAY_TASK_COUNT:-}" ]; then
  echo "campaign.sbatch: not a task of a job array; submit with sbatch --array=0-\$((N-1))" >&2
  exit 2
fi
# Shard i of N needs the indices 0 .. N-1 (no gaps, no offset).
if [ "${SLURM_ARRAY_TASK_MIN:-0}" -ne 0 ] \
  || [ "${SLURM_ARRAY_TASK_MAX:--1}" -ne $((SLURM_ARRAY_TASK_COUNT - 1)) ]; then
  echo "campaign.sbatch: the array must be 0-$((SLURM_ARRAY_TASK_COUNT - 1)), not" \
    "${SLURM_ARRAY_TASK_MIN:-?}-${SLURM_ARRAY_TASK_MAX:-?} (--array=0-\$((N-1)))" >&2
  exit 2
fi
marths=${MARTHS_BIN:-target/release/marths}
threads=${SLURM_CPUS_PER_TASK:-1}
echo "marths campaign: $study shard $SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT into $dir," \
  "$threads threads on $(hostname -s)"
exec "$marths" campaign "$study" --out "$dir" \
  --shard "$SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT" \
  --threads "$threads" --dist "${MARTHS_DIST:-dist}"
