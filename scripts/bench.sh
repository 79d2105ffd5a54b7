#!/usr/bin/env bash
# The node-suite benchmarks, printed (not tests). DDS runs only inside a private network
# namespace with nothing but loopback, as the tests do.
#   scripts/bench.sh            pipeline (real-time factor, latency p50/p99) and frames
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -q -p corti --bin corti
B=target/release/corti
# Shared memory only: in this namespace, before the script enters a private one for DDS.
[ "${CORTI_PRIVATE_NETNS:-}" = 1 ] || "$B" bench frames
. scripts/private_netns.sh
ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-42} "$B" bench pipeline "$@"
