#!/usr/bin/env bash
# Installs what the tests need on a fresh machine (scripts/test.sh runs it first; so does CI).
# Set CORTI_NO_INSTALL=1 to skip it.
set -euo pipefail
cd "$(dirname "$0")/.."
[ "${CORTI_NO_INSTALL:-0}" = 1 ] && exit 0

# System packages: a TrueType font for figure text (the figure tests draw PNGs), espeak-ng for
# the spoken sentence of model/tests/model/speech.rs, iproute2 and
# util-linux for the private network namespace of scripts/test.sh, and Debian's rosidl, which
# validates the corti_msgs interface files as colcon would (msgs/tests/interfaces.rs); OpenSSL's
# headers and pkg-config for the build (RustDDS's DDS-Security plugins link the system OpenSSL).
need=()
for pkg in fonts-dejavu-core espeak-ng iproute2 util-linux python3-rosidl rosidl-tools python3-catkin-pkg python3-empy libssl-dev pkg-config; do
  dpkg -s "$pkg" >/dev/null 2>&1 || need+=("$pkg")
done
if [ "${#need[@]}" -gt 0 ]; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${need[@]}"
  else
    echo "scripts/deps.sh: please install ${need[*]} (as root: apt-get install ${need[*]})" >&2
  fi
fi

# Python packages: rosbags, the independent CDR implementation of msgs/tests/interfaces.rs;
# Cyclone DDS, the independent DDS peer of ros/tests/ros.rs (its wheel bundles the C library);
# numpy, which reads `corti simulate --save` archives, and matplotlib, which the example
# examples/python/plot_npz.py plots them with (cli/tests/cli.rs runs both).
if ! python3 -c "import rosbags, numpy, cyclonedds, matplotlib" >/dev/null 2>&1; then
  python3 -m pip install -q rosbags numpy cyclonedds matplotlib
fi

