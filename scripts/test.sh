#!/usr/bin/env bash
# Runs every test of the workspace, as CI does (optimised test profile: see Cargo.toml; every
# test binary even when one fails), and
# ends with one line that sums up all test binaries: "tests: N passed, M failed".
#
# Tests that start DDS processes (ROS 2 nodes, Cyclone DDS peers) must never multicast on a real
# network: this script runs the whole suite inside a private network namespace that has only
# loopback, when it can create one (root, or unprivileged user namespaces). Set
# CORTI_NO_NETNS=1 to run in the current namespace: the DDS tests then wrap each of their
# processes in `unshare -n` themselves, and fail if they cannot.
set -euo pipefail
cd "$(dirname "$0")/.."

# apt and pip packages the tests need (fonts, espeak-ng, rosidl, rosbags, Cyclone DDS).
./scripts/deps.sh

log=$(mktemp)
trap 'rm -f "$log"' EXIT

in_private_netns() {
  unshare -n sh -c 'ip link set lo up && ip link set lo multicast on && ip route add 224.0.0.0/4 dev lo' \
    >/dev/null 2>&1
}

# The DDS end-to-end tests (ros/tests/ros.rs) run the `corti` binary of the CLI package as well
# as the node binaries: build it into the test profile's folder even when "$@" picks one test.
cargo build --locked --profile test -p corti --bin corti

# The whole workspace, unless the arguments pick packages (-p NAME, --package NAME).
scope=(--workspace)
for a in "$@"; do
  case "$a" in
    -p | --package | -p* | --package=*) scope=() ;;
  esac
done

status=0
if [ "${CORTI_NO_NETNS:-0}" != 1 ] && command -v unshare >/dev/null && command -v ip >/dev/null && in_private_netns; then
  # Build outside (the registry is online), test inside the namespace.
  cargo test "${scope[@]}" --locked --no-run "$@"
  unshare -n sh -c 'ip link set lo up; ip link set lo multicast on; ip route add 224.0.0.0/4 dev lo; exec "$0" "$@"' \
    env CORTI_PRIVATE_NETNS=1 cargo test "${scope[@]}" --locked --offline --no-fail-fast "$@" 2>&1 | tee "$log" || status=$?
else
  if [ "${CORTI_NO_NETNS:-0}" != 1 ]; then
    echo "scripts/test.sh: cannot create a private network namespace (need root or user namespaces, unshare and ip)." >&2
    echo "  The DDS tests (ros/tests/ros.rs) will try unshare themselves and fail rather than use this network." >&2
  fi
  cargo test "${scope[@]}" --locked --no-fail-fast "$@" 2>&1 | tee "$log" || status=$?
fi

passed=$(sed -n 's/^test result: [a-zA-Z]*\. \([0-9]*\) passed; \([0-9]*\) failed.*/\1/p' "$log" | awk '{s+=$1} END {print s+0}')
failed=$(sed -n 's/^test result: [a-zA-Z]*\. \([0-9]*\) passed; \([0-9]*\) failed.*/\2/p' "$log" | awk '{s+=$1} END {print s+0}')
echo "tests: ${passed} passed, ${failed} failed"
if [ "$status" -eq 0 ] && [ "$passed" -eq 0 ]; then
  echo "scripts/test.sh: no test ran" >&2
  exit 1
fi
exit "$status"
