#!/usr/bin/env bash
# The node-suite benchmarks, printed (not tests). DDS runs only inside a private network
# namespace with nothing but loopback, as the tests do.
#   scripts/bench.sh            pipeline (real-time factor, latency p50/p99) and frames
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -q -p corti_nodes --bin corti
B=target/release/corti
"$B" bench frames
NETNS='ip link set lo up; ip link set lo multicast on; ip route add 224.0.0.0/4 dev lo'
if unshare -n true 2>/dev/null; then
  unshare -n sh -c "$NETNS; ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-42} $B bench pipeline $*"
elif unshare -rn true 2>/dev/null; then
  unshare -rn sh -c "$NETNS; ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-42} $B bench pipeline $*"
else
  echo "bench.sh: cannot create a private network namespace (unshare -n); not starting DDS here" >&2
  exit 1
fi
