#!/usr/bin/env bash
# Merges the shards of a marths campaign once the array is done (submit it with
# --dependency=afterok:JOBID, see campaign.sbatch): checks that every trial is there exactly once
# and writes summary.csv, trials.csv, the CDF figures and report.md into OUT.
#SBATCH --job-name=marths-merge
#SBATCH --cpus-per-task=1
#SBATCH --output=slurm-%j-merge.out
set -euo pipefail

if [ $# -lt 2 ]; then
  echo "usage: sbatch --dependency=afterok:JOBID $0 DIR... OUT" >&2
  exit 2
fi
out=${!#}
dirs=("${@:1:$#-1}")
exec "${MARTHS_BIN:-target/release/marths}" campaign merge "${dirs[@]}" --out "$out"
