#!/usr/bin/env bash
# Runs every test of the workspace, as CI does (optimised test profile: see Cargo.toml).
#
# Tests that start DDS processes (ROS 2 nodes, Cyclone DDS peers) must never multicast on a real
# network: this script runs the whole suite inside a private network namespace that has only
# loopback, when it can create one (root, or unprivileged user namespaces). Set
# CORTI_NO_NETNS=1 to run in the current namespace (only on a machine without DDS tests).
set -euo pipefail
cd "$(dirname "$0")/.."

run() { cargo test --workspace --locked "$@"; }

in_private_netns() {
  unshare -n sh -c 'ip link set lo up && ip link set lo multicast on && ip route add 224.0.0.0/4 dev lo' \
    >/dev/null 2>&1
}

if [ "${CORTI_NO_NETNS:-0}" != 1 ] && command -v unshare >/dev/null && command -v ip >/dev/null && in_private_netns; then
  # Build outside (the registry is online), test inside the namespace.
  run --no-run "$@"
  exec unshare -n sh -c 'ip link set lo up; ip link set lo multicast on; ip route add 224.0.0.0/4 dev lo; exec "$0" "$@"' \
    cargo test --workspace --locked --offline "$@"
fi
if [ "${CORTI_NO_NETNS:-0}" != 1 ]; then
  echo "scripts/test.sh: cannot create a private network namespace (need root or user namespaces, unshare and ip)." >&2
  echo "  No test speaks DDS yet, so the suite runs here; set CORTI_NO_NETNS=1 to silence this." >&2
fi
run "$@"
