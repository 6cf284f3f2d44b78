#!/usr/bin/env bash
# One shard of a vhmmt study, as one task of a Slurm array job (submit_study.sh submits it):
#   sbatch --array=1-N study_shard.sbatch STUDY.yaml OUT N
# Task i runs `vhmmt study STUDY --shard i/N` into OUT/shards/i with one job per allocated CPU.
# Resubmitting resumes: finished cases are skipped. VHMMT = the vhmmt program (default: on PATH).
#SBATCH --job-name=vhmmt-study
#SBATCH --cpus-per-task=1
#SBATCH --output=slurm-%A_%a.out
set -euo pipefail
STUDY=$1 OUT=$2 N=$3
I=${SLURM_ARRAY_TASK_ID:?run as an array job: sbatch --array=1-N}
exec "${VHMMT:-vhmmt}" study "$STUDY" --out "$OUT/shards/$I" --shard "$I/$N" --jobs "${SLURM_CPUS_PER_TASK:-1}" --no-report
