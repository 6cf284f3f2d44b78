#!/usr/bin/env bash
# Merges the shards of a vhmmt study array job into OUT and writes the report
# (submit_study.sh submits it with --dependency=afterok on the array):
#   sbatch study_merge.sbatch OUT
#SBATCH --job-name=vhmmt-study-merge
#SBATCH --cpus-per-task=1
#SBATCH --output=slurm-%j.out
set -euo pipefail
OUT=$1
exec "${VHMMT:-vhmmt}" study merge --out "$OUT" "$OUT"/shards/*
