#!/bin/bash
# One scene as one Slurm job:
#   sbatch [--cpus-per-task=N] deploy/slurm/calor-run.sbatch SCENE OUT [calor run flags...]
# The binary is $CALOR, else `calor` on PATH. The solver's threads follow the
# allocation (RAYON_NUM_THREADS = the job's CPUs per task).
#SBATCH --job-name=calor-run
#SBATCH --ntasks=1
#SBATCH --cpus-per-task=2
#SBATCH --output=calor-run-%j.out
set -euo pipefail
scene=${1:?usage: sbatch calor-run.sbatch SCENE OUT [calor run flags...]}
out=${2:?usage: sbatch calor-run.sbatch SCENE OUT [calor run flags...]}
shift 2
calor=${CALOR:-$(command -v calor || true)}
if [ -z "$calor" ] || [ ! -x "$calor" ]; then
  echo "calor-run: no calor binary: set CALOR=/path/to/calor or put calor on PATH" >&2
  exit 2
fi
export RAYON_NUM_THREADS=${SLURM_CPUS_PER_TASK:-${SLURM_CPUS_ON_NODE:-1}}
echo "calor-run: $scene -> $out on $(hostname), $RAYON_NUM_THREADS threads"
exec "$calor" run "$scene" --out "$out" --quiet "$@"
