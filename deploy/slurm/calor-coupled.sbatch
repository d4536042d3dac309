#!/bin/bash
# A coupled run in one job: the Calor daemon as one job step, the flow code
# as another, which reaches the daemon at $CALOR_ADDRESS (this node's
# hostname and $CALOR_PORT). When the flow code ends, the daemon gets
# SIGTERM, drains, saves its domains to STATE and exits; the job's exit
# status is the flow code's, or the daemon's if it did not stop cleanly.
#
#   CFD_COMMAND="mpirun ./mySolver -case ..." \
#     sbatch --ntasks=2 deploy/slurm/calor-coupled.sbatch STATE
#
# On a cluster with GPU nodes, ask for one (--gres=gpu:1) and the daemon
# uses it. For a daemon on another node, run it as a heterogeneous job
# component (sbatch --het-job) and pass that node's name to the flow code.
# The token in $CALOR_TOKEN_FILE, if set, guards the daemon; the flow code
# reads the same file.
#SBATCH --job-name=calor-coupled
#SBATCH --ntasks=2
#SBATCH --cpus-per-task=1
#SBATCH --output=calor-coupled-%j.out
set -euo pipefail
state=${1:?usage: CFD_COMMAND=... sbatch calor-coupled.sbatch STATE}
cfd=${CFD_COMMAND:?calor-coupled: set CFD_COMMAND to the command line of the flow code}
calor=${CALOR:-$(command -v calor || true)}
if [ -z "$calor" ] || [ ! -x "$calor" ]; then
  echo "calor-coupled: no calor binary: set CALOR=/path/to/calor or put calor on PATH" >&2
  exit 2
fi
port=${CALOR_PORT:-50051}
host=$(hostname)
export CALOR_ADDRESS="$host:$port"
mkdir -p "$state"
token=()
[ -n "${CALOR_TOKEN_FILE:-}" ] && token=(--token-file "$CALOR_TOKEN_FILE")

RAYON_NUM_THREADS=${SLURM_CPUS_PER_TASK:-1} srun --ntasks=1 --exact --job-name=calor-daemon \
  "$calor" serve --listen "0.0.0.0:$port" --state-dir "$state/domains" --batch-dir "$state/batch" \
  --drain 1 "${token[@]}" &
daemon=$!
# SIGTERM to the daemon's task itself (killing srun would make Slurm cancel
# the step, which ends in SIGKILL before the state is saved).
stop_daemon() {
  local step
  step=$(squeue -h -s -j "$SLURM_JOB_ID" -o '%i %j' | awk '$2 == "calor-daemon" {print $1; exit}')
  if [ -n "$step" ]; then
    scancel --signal=TERM "$step"
  else
    kill -TERM "$daemon" 2>/dev/null || true
  fi
  wait "$daemon"
}
if ! "$calor" health --address "$CALOR_ADDRESS" --wait 120; then
  echo "calor-coupled: the daemon did not become SERVING at $CALOR_ADDRESS" >&2
  stop_daemon || true
  exit 3
fi
echo "calor-coupled: daemon SERVING at $CALOR_ADDRESS; starting the flow code"
set +e
srun --ntasks=1 --exact bash -c "$cfd"
rc=$?
stop_daemon
drc=$?
set -e
echo "calor-coupled: flow code exit $rc, daemon exit $drc, state in $state/domains"
[ "$rc" -ne 0 ] && exit "$rc"
exit "$drc"
