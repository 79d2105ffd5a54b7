#!/usr/bin/env bash
# The soak: noise through the three node processes at real-time pace, a line a minute with
# each node's resident memory, the windows and neural frames that arrived, gaps and latency;
# at the end what was lost and how memory moved. DDS only inside a private network namespace.
#   scripts/soak.sh [MINUTES]     (default 10)
set -uo pipefail
cd "$(dirname "$0")/.."
MINUTES=${1:-10}
cargo build --release -q -p corti -p corti_ros --bins || exit 1
. scripts/private_netns.sh
B=target/release
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-62}
LOG=$(mktemp -d)
$B/corti_cochlea --ros-args -r __ns:=/soak 2>"$LOG/cochlea" & C=$!
$B/corti_stimulus --ros-args -r __ns:=/soak -p pace:=realtime 2>"$LOG/stimulus" & S=$!
$B/corti_readout --ros-args -r __ns:=/soak 2>"$LOG/readout" & R=$!
$B/corti bench soak --ns /soak --minutes "$MINUTES" --pids "cochlea=$C,stimulus=$S,readout=$R"; rc=$?
kill -INT $C $S $R; wait
for n in cochlea stimulus readout; do
  echo "$n log: $(grep -c . "$LOG/$n") lines$( [ -s "$LOG/$n" ] && echo ", first: $(head -1 "$LOG/$n")")"
done
rm -rf "$LOG"
exit $rc
