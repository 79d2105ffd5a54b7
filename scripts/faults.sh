#!/usr/bin/env bash
# Fault scenarios of the node suite, scripted (not tests): each prints what happened. DDS runs
# only inside a private network namespace with nothing but loopback.
#   scripts/faults.sh          readout restart, cochlea restart
set -uo pipefail
cd "$(dirname "$0")/.."
cargo build --release -q -p corti -p corti_ros --bins
. scripts/private_netns.sh
B=target/release
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-60}
LOG=$(mktemp -d)

echo "== 1. the readout killed and restarted mid-stream (4 s tone, realtime)"
$B/corti_cochlea --ros-args -r __ns:=/f1 2>"$LOG/c1" & C=$!
$B/corti_stimulus --ros-args -r __ns:=/f1 2>"$LOG/s1" & S=$!
$B/corti_readout --ros-args -r __ns:=/f1 2>"$LOG/r1" & R=$!
( sleep 2.5; kill -9 $R; echo "   readout killed at 2.5 s"; sleep 1; $B/corti_readout --ros-args -r __ns:=/f1 2>"$LOG/r1b" & echo "   readout restarted at 3.5 s" ) &
$B/corti launch --external --ears f1 --freqs 1000 --duration 4 --pace realtime --json | sed 's/^/   /'
echo "   cochlea log: $(grep -c . "$LOG/c1") lines; gaps logged: $(grep -c gap "$LOG/c1")"
kill -INT $C $S 2>/dev/null; pkill -INT -f "corti_readout --ros-args -r __ns:=/f1"; wait 2>/dev/null

echo "== 2. the cochlea killed and restarted mid-stream (4 s tone, realtime)"
$B/corti_cochlea --ros-args -r __ns:=/f2 2>"$LOG/c2" & C=$!
$B/corti_stimulus --ros-args -r __ns:=/f2 2>"$LOG/s2" & S=$!
$B/corti_readout --ros-args -r __ns:=/f2 2>"$LOG/r2" & R=$!
( sleep 2.5; kill -9 $C; echo "   cochlea killed at 2.5 s"; sleep 1; $B/corti_cochlea --ros-args -r __ns:=/f2 2>"$LOG/c2b" & echo "   cochlea restarted at 3.5 s" ) &
$B/corti launch --external --ears f2 --freqs 1000 --duration 4 --pace realtime --json | sed 's/^/   /'
echo "   restarted cochlea said: $(head -3 "$LOG/c2b" | tr '\n' ' ')"
echo "   stimulus said: $(head -3 "$LOG/s2" | tr '\n' ' ')"
kill -INT $S $R 2>/dev/null; pkill -INT -f "corti_cochlea --ros-args -r __ns:=/f2"; wait 2>/dev/null
rm -rf "$LOG"
