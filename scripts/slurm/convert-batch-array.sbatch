#!/bin/bash
# Many scans -> one archive each, spread over a Slurm job array: task I of N converts inputs
# I, I+N, I+2N, ... of the list. --resume skips archives that already exist and verify, so a
# resubmitted array (after a timeout or a failed node) only redoes what is missing or damaged.
#   ls /scratch/scans/*.h5 > scans.txt
#   sbatch --array=0-15 --export=ALL,LIST=scans.txt,OUTDIR=/scratch/archives scripts/slurm/convert-batch-array.sbatch
# With several tasks per array element (--ntasks > 1) the element's inputs are spread over its
# MPI ranks as well.
#SBATCH --job-name=sokudo-batch
#SBATCH --ntasks=1
#SBATCH --cpus-per-task=8
#SBATCH --time=04:00:00
#SBATCH --output=sokudo-batch-%A_%a.log
set -euo pipefail
: "${LIST:?set LIST to a file with one input path per line}" "${OUTDIR:?set OUTDIR}"
SOKUDO=${SOKUDO:-sokudo}
mkdir -p "$OUTDIR"
mapfile -t inputs < "$LIST"
part="${SLURM_ARRAY_TASK_ID:-0}/${SLURM_ARRAY_TASK_COUNT:-1}"
# Array ids must run 0..N-1 for --part I/N (sbatch --array=0-$((N-1))).
srun "$SOKUDO" volume "${inputs[@]}" --output-dir "$OUTDIR" --part "$part" --resume \
  --threads "${SLURM_CPUS_PER_TASK:-1}" ${OPTIONS:-}
