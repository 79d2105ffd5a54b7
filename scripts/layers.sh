#!/usr/bin/env bash
# The crate layers of ARCHITECTURE.md, checked on the dependency graph (`cargo tree`, normal
# dependencies): the model crate has no ROS, async, I/O formats or plotting; the wire and io
# crates no transport; nothing but the `corti` command links plotters. Fails naming the crate
# and what it must not depend on.
set -euo pipefail
cd "$(dirname "$0")/.."

status=0
forbid() {
  local crate=$1
  shift
  local deps
  deps=$(cargo tree --locked --offline -p "$crate" -e normal --prefix none 2>/dev/null | awk '{print $1}' | sort -u)
  for bad in "$@"; do
    if grep -qx "$bad" <<<"$deps"; then
      echo "scripts/layers.sh: $crate depends on $bad, which ARCHITECTURE.md forbids it" >&2
      status=1
    fi
  done
}

forbid corti_model ros2-client rustdds tokio futures iceoryx2 plotters rusqlite mcap hound serde_json corti_wire corti_io
forbid corti_wire rustdds tokio iceoryx2 plotters rusqlite mcap hound
forbid corti_io ros2-client rustdds tokio iceoryx2 plotters
forbid corti_ros plotters
forbid corti_bench plotters
# The test kit is a dev-dependency only.
for crate in corti_model corti_wire corti_io corti_ros corti_bench corti; do
  forbid "$crate" corti_testkit
done
if [ "$status" -eq 0 ]; then
  echo "scripts/layers.sh: the crate layers hold"
fi
exit "$status"
