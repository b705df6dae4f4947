#!/usr/bin/env bash
# One Slurm array task per shard of the images: task K of an array of N renders
# `asmc-render --shard K/N` into the one dataset folder OUT. The shards write
# disjoint images, labels and done records, each its own report
# (OUT/render_report-K-of-N.json); a task that fails or is requeued renders
# again only its images not done (render/README.md, "Resuming").
#
#   sbatch --array=0-63 --export=ALL,JOBS=build/render/jobs.jsonl,OUT=build/dataset \
#       tools/render/slurm.sbatch [more asmc-render options, e.g. --size 640x360]
#
# The array is a contiguous range (0-63, or 1-64: shards count from its first
# id); its size is the number of shards. Every node needs the renderer's venv
# and JOBS, the build's meshes and OUT at the same paths. Settings:
#   JOBS, OUT    the jobs file and the dataset folder (required)
#   RENDER       the renderer command (default: asmc-render on the PATH)
#   ASMC         the asmc binary for the pre-screen (default: asmc on the PATH)
# Blender gets the task's --cpus-per-task threads.
#SBATCH --job-name=asmc-render
#SBATCH --array=0-63
#SBATCH --cpus-per-task=4
#SBATCH --mem=8G
#SBATCH --time=04:00:00
#SBATCH --requeue
#SBATCH --output=asmc-render-%A_%a.log
set -euo pipefail

: "${JOBS:?set JOBS to the jobs file (sbatch --export=ALL,JOBS=...,OUT=...)}"
: "${OUT:?set OUT to the dataset folder (sbatch --export=ALL,JOBS=...,OUT=...)}"
: "${SLURM_ARRAY_TASK_ID:?run this as an array job: sbatch --array=0-N ...}"
shard="$((SLURM_ARRAY_TASK_ID - SLURM_ARRAY_TASK_MIN))/$SLURM_ARRAY_TASK_COUNT"
read -r -a render <<<"${RENDER:-asmc-render}"
exec "${render[@]}" --jobs "$JOBS" --out "$OUT" --shard "$shard" --threads "${SLURM_CPUS_PER_TASK:-0}" "$@"
