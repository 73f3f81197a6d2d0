#!/bin/bash
# One large scan converted by several MPI ranks into one archive (byte-identical to a 1-rank run).
# Each rank reads its own z-range of the input; the output directory must be on a file system
# every node sees (cluster scratch). Submit:
#   sbatch --export=ALL,INPUT=/scratch/scan.h5,OUTPUT=/scratch/scan.sok scripts/slurm/convert-mpi.sbatch
# Extra conversion options: OPTIONS="--store u8 --window auto --empty auto".
#SBATCH --job-name=sokudo-convert
#SBATCH --nodes=2
#SBATCH --ntasks-per-node=4
#SBATCH --cpus-per-task=8
#SBATCH --time=02:00:00
#SBATCH --output=sokudo-convert-%j.log
set -euo pipefail
: "${INPUT:?set INPUT to the input volume}" "${OUTPUT:?set OUTPUT to the archive to write}"
SOKUDO=${SOKUDO:-sokudo}
# One rank per task, each with its own cores for classification and compression threads.
srun --cpu-bind=cores "$SOKUDO" volume "$INPUT" -o "$OUTPUT" --threads "${SLURM_CPUS_PER_TASK:-1}" \
  ${OPTIONS:-} --summary-json "${OUTPUT%.sok}.summary.json"
"$SOKUDO" verify -q "$OUTPUT"
