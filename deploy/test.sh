#!/bin/bash
# Tests every deployment in deploy/ for real on this machine (root), each
# part timed:
#   systemd   the unit verifies silently; its exposure score is printed
#   k8s       kustomize builds both variants; kubernetes-validate --strict
#             accepts them for Kubernetes 1.29 and 1.33
#   slurm     a single-node cluster runs calor-run.sbatch (the seed cube),
#             the sweep array and the coupled job (daemon step stopped by
#             SIGTERM, its state saved)
#   docker    the image builds, runs the seed cube, serves until healthy,
#             stops with `docker stop` (exit 0, state saved) and starts again
#             from its volume with the domain restored
#   podman    `podman kube play` of the Deployment variant: SERVING, and the
#             pod restarted with its domain restored from the claim
#   netns     daemon and client in two network namespaces, the daemon
#             restarted mid-run, the run continued bit for bit
#
#   deploy/test.sh [PART...]        (default: all parts)
# CALOR: the binary (default target/release/calor); PYTHON: an interpreter
# with calor_client installed (default python3); BASE_ROOTFS: a minbase
# bookworm tree (debootstrap) for the container's base image, where Docker
# has no debian:bookworm-slim (default: debootstrapped here).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
export CALOR=${CALOR:-$root/target/release/calor}
py=${PYTHON:-python3}
[ -x "$CALOR" ] || { echo "deploy/test.sh: no binary at $CALOR (cargo build --release)" >&2; exit 2; }
"$py" -c "import calor_client" || { echo "deploy/test.sh: $py has no calor_client" >&2; exit 2; }
parts=("$@")
[ ${#parts[@]} -gt 0 ] || parts=(systemd k8s slurm docker podman netns)
work=$(mktemp -d)

part_systemd() {
  sed "s|/usr/local/bin/calor|$CALOR|" "$root/deploy/systemd/calor.service" >"$work/calor.service"
  # systemd-analyze verify exits 0 on some parse errors: any output fails.
  out=$(cd "$work" && systemd-analyze verify ./calor.service 2>&1) || { echo "$out" >&2; return 1; }
  [ -z "$out" ] || { echo "systemd: verify printed:" >&2; echo "$out" >&2; return 1; }
  (cd "$work" && systemd-analyze security --offline=true ./calor.service 2>&1 | tail -1)
}

part_k8s() {
  local v variant
  for variant in base gpu; do
    kubectl kustomize "$root/deploy/k8s/$variant" >"$work/k8s-$variant.yaml"
    for v in 1.29.0 1.33.0; do
      kubernetes-validate --strict --quiet -k "$v" "$work/k8s-$variant.yaml"
    done
    echo "k8s: $variant valid (--strict) for 1.29 and 1.33: $(grep -c '^kind:' "$work/k8s-$variant.yaml") objects"
  done
  for v in 1.29.0 1.33.0; do
    kubernetes-validate --strict --quiet -k "$v" "$root/deploy/k8s/podman/calor.yaml"
  done
}

part_slurm() {
  local s="$work/slurm" rc=0
  "$root/deploy/test/slurm-cluster.sh" start "$s/cluster"
  mkdir -p "$s/jobs" && cd "$s/jobs"
  sbatch --wait --export=ALL "$root/deploy/slurm/calor-run.sbatch" "$root/scenes/seed-cube.toml" "$s/seed" >/dev/null || rc=1
  test -s "$s/seed/result.h5" || { cat calor-run-*.out >&2; rc=1; }
  # The sweep: the seed cube at two spacings, one array task each.
  for dx in 0.1 0.05; do
    sed "s/^spacing = .*/spacing = $dx/" "$root/scenes/seed-cube.toml" >"$s/cube-$dx.toml"
    echo "$s/cube-$dx.toml" >>"$s/list"
  done
  sbatch --wait --export=ALL --array=0-1 "$root/deploy/slurm/calor-sweep.sbatch" "$s/list" "$s/sweep" >/dev/null || rc=1
  for dx in 0.1 0.05; do test -s "$s/sweep/cube-$dx/result.h5" || { cat calor-sweep-*.out >&2; rc=1; }; done
  CFD_COMMAND="$py $root/deploy/test/flow_standin.py" \
    sbatch --wait --export=ALL "$root/deploy/slurm/calor-coupled.sbatch" "$s/coupled" >/dev/null || rc=1
  grep -q "daemon exit 0" calor-coupled-*.out && ls "$s/coupled/domains/"*.h5 >/dev/null || { cat calor-coupled-*.out >&2; rc=1; }
  cd "$root"
  "$root/deploy/test/slurm-cluster.sh" stop "$s/cluster"
  [ "$rc" = 0 ] && echo "slurm: calor-run, the sweep array and the coupled job passed"
  return "$rc"
}

# Fails unless http://ADDR/metrics serves the series of domain ID's steps.
scraped() {
  "$py" - "$1" "$2" <<'PY' || { echo "$3: no step series of domain $2 at http://$1/metrics" >&2; return 1; }
import sys, urllib.request
text = urllib.request.urlopen(f"http://{sys.argv[1]}/metrics", timeout=10).read().decode()
sys.exit(0 if f'calor_steps_total{{domain="{sys.argv[2]}"}}' in text else 1)
PY
}

part_docker() {
  local name=calor-deploy-test vol=calor-deploy-test-state port=50251 s i
  if ! docker info >/dev/null 2>&1; then
    (dockerd >"$work/dockerd.log" 2>&1 &)
    for i in $(seq 50); do docker info >/dev/null 2>&1 && break; sleep 0.2; done
  fi
  if ! docker image inspect debian:bookworm-slim >/dev/null 2>&1; then
    # No registry: the base image from debootstrap (or from BASE_ROOTFS, a
    # minbase bookworm tree debootstrapped beforehand).
    local tree=${BASE_ROOTFS:-}
    if [ -z "$tree" ]; then
      tree="$work/rootfs"
      debootstrap --variant=minbase bookworm "$tree" >"$work/debootstrap.log" 2>&1
    fi
    [ -x "$tree/bin/sh" ] || { echo "docker: no base tree at $tree" >&2; return 1; }
    tar -C "$tree" -c . | docker import - debian:bookworm-slim >/dev/null
  fi
  "$root/deploy/docker/build.sh" calor:test >"$work/build.log" 2>&1 || { cat "$work/build.log" >&2; return 1; }
  # docs/deploy.md's run as written: out/ made by Docker (root's), then made
  # beforehand by a user, whose the results must be.
  (cd "$work" && docker run --rm -v "$PWD/out:/out" calor:test run /usr/share/calor/scenes/seed-cube.toml --out /out/seed-cube) >"$work/seed.log" 2>&1 || { cat "$work/seed.log" >&2; return 1; }
  test -s "$work/out/seed-cube/result.h5" || { cat "$work/seed.log" >&2; echo "docker: no result" >&2; return 1; }
  mkdir -p "$work/user/out" && chown 1234:1234 "$work/user/out"
  (cd "$work/user" && docker run --rm -v "$PWD/out:/out" calor:test run /usr/share/calor/scenes/seed-cube.toml --out /out/seed-cube --quiet) >"$work/seed.log" 2>&1 || { cat "$work/seed.log" >&2; return 1; }
  [ "$(stat -c %u:%g "$work/user/out/seed-cube/result.h5")" = 1234:1234 ] || { ls -ln "$work/user/out/seed-cube" >&2; echo "docker: the result is not out/'s owner's" >&2; return 1; }
  if grep -qi error "$work/seed.log"; then cat "$work/seed.log" >&2; echo "docker: error lines on a working run" >&2; return 1; fi
  docker rm -f "$name" >/dev/null 2>&1 || true
  docker volume rm "$vol" >/dev/null 2>&1 || true
  docker run -d --name "$name" -p "127.0.0.1:$port:50051" -p "127.0.0.1:$((port + 1)):9464" -v "$vol:/var/lib/calor" calor:test >/dev/null
  for i in $(seq 120); do
    s=$(docker inspect -f '{{.State.Health.Status}}' "$name")
    [ "$s" = healthy ] && break
    sleep 0.5
  done
  [ "$s" = healthy ] || { docker logs "$name" >&2; echo "docker: not healthy: $s" >&2; return 1; }
  "$CALOR" health --address "127.0.0.1:$port" >/dev/null
  id=$(CALOR_ADDRESS="127.0.0.1:$port" "$py" "$root/deploy/test/flow_standin.py" | tail -1)
  scraped "127.0.0.1:$((port + 1))" "$id" docker
  docker stop -t 60 "$name" >/dev/null
  [ "$(docker inspect -f '{{.State.ExitCode}}' "$name")" = 0 ] || { docker logs "$name" >&2; return 1; }
  docker logs "$name" 2>&1 | grep -q "saved=1" || { docker logs "$name" >&2; return 1; }
  docker rm "$name" >/dev/null
  # A new container on the same volume holds the domain again, by its id.
  docker run -d --name "$name" -p "127.0.0.1:$port:50051" -v "$vol:/var/lib/calor" calor:test >/dev/null
  "$CALOR" health --address "127.0.0.1:$port" --wait 30 >/dev/null
  CALOR_ADDRESS="127.0.0.1:$port" "$py" -c "
import os, sys
from calor_client import Client
with Client(os.environ['CALOR_ADDRESS']) as c:
    ids = [d.domain_id for d in c.domains()]
sys.exit(0 if '$id' in ids else 'restarted container lacks domain $id: %s' % ids)"
  docker stop -t 60 "$name" >/dev/null
  docker rm "$name" >/dev/null
  docker volume rm "$vol" >/dev/null
  echo "docker: image $(docker image inspect -f '{{.Size}}' calor:test | awk '{printf "%.0f MB", $1 / 1e6}'), seed cube run as documented (out/ Docker's and a user's), healthy, stopped with its state saved, metrics scraped, restarted with domain $id"
}

part_podman() {
  # A real smoke test of the Kubernetes recipe: `podman kube play` of the
  # Deployment variant (podman 4.3 plays no StatefulSets), on the image of
  # the docker part. The rlimits go through containers.conf, as podman 4.3's
  # kube play takes no --ulimit and this machine refuses more than 20000 files.
  local yaml="$root/deploy/k8s/podman/calor.yaml" port=50351 id ids
  export CONTAINERS_CONF="$work/containers.conf"
  printf '[containers]\ndefault_ulimits = ["nofile=20000:20000", "nproc=32768:32768"]\n' >"$CONTAINERS_CONF"
  docker image inspect calor:test >/dev/null 2>&1 || part_docker
  docker save calor:test | podman load -q >/dev/null
  podman kube down "$yaml" >/dev/null 2>&1 || true
  podman volume rm -f calor-state >/dev/null 2>&1 || true
  podman kube play "$yaml" >/dev/null
  "$CALOR" health --address "127.0.0.1:$port" --wait 60 >/dev/null
  id=$(CALOR_ADDRESS="127.0.0.1:$port" "$py" "$root/deploy/test/flow_standin.py" | tail -1)
  scraped 127.0.0.1:50352 "$id" podman
  # The pod stopped (SIGTERM: state saved) and started again on its claim.
  podman pod stop -t 60 calor-pod-0 >/dev/null 2>&1
  podman logs calor-pod-0-calor 2>&1 | grep -q "saved=1" || { podman logs calor-pod-0-calor >&2; return 1; }
  podman pod start calor-pod-0 >/dev/null 2>&1
  "$CALOR" health --address "127.0.0.1:$port" --wait 60 >/dev/null
  ids=$(CALOR_ADDRESS="127.0.0.1:$port" "$py" -c "
import os
from calor_client import Client
with Client(os.environ['CALOR_ADDRESS']) as c:
    print(' '.join(d.domain_id for d in c.domains()))")
  podman kube down "$yaml" >/dev/null 2>&1
  podman volume rm -f calor-state >/dev/null
  unset CONTAINERS_CONF
  [[ " $ids " == *" $id "* ]] || { echo "podman: the restarted pod lacks domain $id ($ids)" >&2; return 1; }
  echo "podman: kube play of the Deployment, SERVING, metrics scraped, pod restarted with domain $id restored from its claim"
}

part_netns() {
  "$root/deploy/test/netns.sh" "$CALOR" "$py"
}

for p in "${parts[@]}"; do
  t0=$(date +%s.%N)
  "part_$p"
  awk -v p="$p" -v a="$t0" -v b="$(date +%s.%N)" 'BEGIN { printf "deploy/test.sh: %s passed in %.1f s\n", p, b - a }'
done
