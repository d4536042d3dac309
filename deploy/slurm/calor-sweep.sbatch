#!/bin/bash
# A sweep as a job array, one scene per task:
#   n=$(grep -c . LIST)
#   sbatch --array=0-$((n - 1)) deploy/slurm/calor-sweep.sbatch LIST OUTDIR
# LIST holds one scene path per line; task i runs line i + 1 into
# OUTDIR/<scene name>. Binary and threads as in calor-run.sbatch.
#SBATCH --job-name=calor-sweep
#SBATCH --ntasks=1
#SBATCH --cpus-per-task=1
#SBATCH --output=calor-sweep-%A_%a.out
set -euo pipefail
list=${1:?usage: sbatch --array=0-N calor-sweep.sbatch LIST OUTDIR}
outdir=${2:?usage: sbatch --array=0-N calor-sweep.sbatch LIST OUTDIR}
i=${SLURM_ARRAY_TASK_ID:?calor-sweep: not an array task (submit with --array)}
scene=$(grep . "$list" | sed -n "$((i + 1))p")
if [ -z "$scene" ]; then
  echo "calor-sweep: $list has no line $((i + 1)) for array task $i" >&2
  exit 2
fi
calor=${CALOR:-$(command -v calor || true)}
if [ -z "$calor" ] || [ ! -x "$calor" ]; then
  echo "calor-sweep: no calor binary: set CALOR=/path/to/calor or put calor on PATH" >&2
  exit 2
fi
export RAYON_NUM_THREADS=${SLURM_CPUS_PER_TASK:-1}
name=$(basename "$scene" .toml)
echo "calor-sweep: task $i: $scene -> $outdir/$name"
exec "$calor" run "$scene" --out "$outdir/$name" --quiet
