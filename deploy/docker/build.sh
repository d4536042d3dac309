#!/bin/bash
# Builds the image of deploy/docker/Dockerfile from the host's release
# binary: deploy/docker/build.sh [--gpu] [TAG] (TAG defaults to calor, or
# calor:gpu with --gpu). Set CALOR to use another binary, BASE for another
# base image (default debian:bookworm-slim).
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
gpu=0
if [ "${1:-}" = "--gpu" ]; then gpu=1; shift; fi
tag=${1:-$([ "$gpu" = 1 ] && echo calor:gpu || echo calor)}
bin=${CALOR:-$root/target/release/calor}
[ -x "$bin" ] || { echo "build.sh: no binary at $bin: run cargo build --release first, or set CALOR" >&2; exit 2; }
ctx=$(mktemp -d)
trap 'rm -rf "$ctx"' EXIT
cp "$bin" "$ctx/calor"
strip "$ctx/calor" 2>/dev/null || true
cp -r "$root/scenes" "$ctx/scenes"
cp "$root/deploy/docker/Dockerfile" "$ctx/Dockerfile"
cp "$root/deploy/docker/entrypoint.sh" "$ctx/entrypoint.sh"
docker build --build-arg GPU="$gpu" --build-arg BASE="${BASE:-debian:bookworm-slim}" -t "$tag" "$ctx"
