#!/bin/bash
# Two hosts on one machine: the daemon in network namespace calor-srv, the
# client in calor-cli, joined by a veth pair on 10.231.7.0/24; the client
# reaches the daemon by the name `calor-daemon` from its namespace's hosts
# file. The daemon is stopped with SIGTERM mid-run and started again from
# its --state-dir; the client takes its domain up again by id and finishes,
# bit for bit equal to an uninterrupted run.
#   deploy/test/netns.sh CALOR_BINARY PYTHON      (root; iproute2)
set -euo pipefail
calor=$(realpath "${1:?usage: netns.sh CALOR_BINARY PYTHON}")
py=${2:?usage: netns.sh CALOR_BINARY PYTHON}
here=$(cd "$(dirname "$0")" && pwd)
work=$(mktemp -d)
srv=calor-srv cli=calor-cli
cleanup() {
  [ -n "${pid:-}" ] && kill "$pid" 2>/dev/null || true
  ip netns del "$srv" 2>/dev/null || true
  ip netns del "$cli" 2>/dev/null || true
  rm -rf "/etc/netns/$cli"
}
trap cleanup EXIT
cleanup
ip netns add "$srv"
ip netns add "$cli"
ip link add calor-v0 type veth peer name calor-v1
ip link set calor-v0 netns "$srv"
ip link set calor-v1 netns "$cli"
ip -n "$srv" addr add 10.231.7.1/24 dev calor-v0
ip -n "$cli" addr add 10.231.7.2/24 dev calor-v1
for ns in "$srv" "$cli"; do ip -n "$ns" link set lo up; done
ip -n "$srv" link set calor-v0 up
ip -n "$cli" link set calor-v1 up
mkdir -p "/etc/netns/$cli"
printf '127.0.0.1 localhost\n10.231.7.1 calor-daemon\n' >"/etc/netns/$cli/hosts"

start_daemon() {
  ip netns exec "$srv" "$calor" serve --listen 10.231.7.1:50051 --state-dir "$work/state" \
    --batch-dir "$work/batch" --drain 0.5 >>"$work/daemon.log" 2>&1 &
  pid=$!
  ip netns exec "$cli" "$calor" health --address calor-daemon:50051 --wait 30 >/dev/null
}
client() {
  ip netns exec "$cli" env GRPC_DNS_RESOLVER=native "$py" "$here/restart_client.py" \
    --address calor-daemon:50051 "$@" "$work/id"
}

start_daemon
client start
kill -TERM "$pid"
wait "$pid"
grep -q "saved=1" "$work/daemon.log" || { cat "$work/daemon.log" >&2; echo "netns: the daemon did not save its domain" >&2; exit 1; }
start_daemon
client finish
kill -TERM "$pid"
wait "$pid"
pid=
echo "netns: daemon in $srv, client in $cli by name, restart continued bit for bit"
