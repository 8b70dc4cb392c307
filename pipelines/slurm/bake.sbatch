#!/bin/bash
# One Slurm array task per shard: `sbatch --array=0-9 bake.sbatch pipeline.toml summaries/`.
# Each task bakes its share of the manifest's jobs (`--shard auto` reads
# SLURM_ARRAY_TASK_ID and the array's size) and writes summaries/shard-<i>-of-<n>.json.
# Then merge once every task is done:
#   sbatch --dependency=afterany:<array job id> --wrap "iblbake batch pipeline.toml --merge summaries/"
#SBATCH --job-name=iblbake
#SBATCH --cpus-per-task=2
#SBATCH --output=iblbake-%A_%a.log
set -euo pipefail
manifest="${1:?the batch manifest}"
summaries="${2:?the directory for shard summaries}"
exec "${IBLBAKE:-iblbake}" batch "$manifest" --shard auto --summary-dir "$summaries"
