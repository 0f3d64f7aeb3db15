#!/usr/bin/env bash
# cow eval on a Slurm cluster: one MPI rank per task, each a batched evaluator with
# --cpus-per-task threads; rank 0 hands the episodes out and writes RUN (on a file system every
# node sees). Results are the same as one process's, whatever the nodes and tasks.
#
#   sbatch --nodes 4 --ntasks-per-node 8 --cpus-per-task 4 tools/slurm/eval.sbatch \
#       --episodes val/episodes.json.gz --localizer clip-lang --out runs/val-lang
#
# Every argument goes to cow eval. Resubmitting with --resume added completes a run that was
# cancelled, timed out or lost a node (only the episodes in flight are run again). The sizes
# below are defaults for sbatch's own options given on its command line, which win.
#SBATCH --job-name=cow-eval
#SBATCH --nodes=1
#SBATCH --ntasks-per-node=2
#SBATCH --cpus-per-task=4
#SBATCH --time=04:00:00
#SBATCH --output=cow-eval-%j.out
#SBATCH --signal=TERM@120
set -euo pipefail

COW="${COW:-$(command -v cow || echo build/tools/cow)}"
THREADS="${SLURM_CPUS_PER_TASK:-1}"
# A rank's threads stay on its own cores; the engine's threads are its worker pool.
export OMP_NUM_THREADS="$THREADS"
# srun starts the ranks through PMIx (Debian's OpenMPI is built with it); --kill-on-bad-exit
# ends the job when a rank fails, as rank 0 has reported why.
exec srun --mpi="${COW_SRUN_MPI:-pmix}" --kill-on-bad-exit=1 --cpu-bind=cores \
  "$COW" eval --threads "$THREADS" "$@"
