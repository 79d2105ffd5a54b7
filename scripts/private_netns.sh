# Sourced by the scripts that start DDS processes, after their build step: runs the calling
# script again, with its arguments, inside a private network namespace that has nothing but
# loopback (as root, or in an unprivileged user namespace), and exits if it cannot make one.
# Inside, CORTI_PRIVATE_NETNS=1. The callers live in scripts/ and have cd'd to the root.
if [ "${CORTI_PRIVATE_NETNS:-}" != 1 ]; then
  for flags in -n -rn; do
    if unshare $flags true 2>/dev/null; then
      exec unshare $flags sh -c 'ip link set lo up; ip link set lo multicast on; ip route add 224.0.0.0/4 dev lo;
        CORTI_PRIVATE_NETNS=1 exec bash "$0" "$@"' "$(pwd)/scripts/$(basename "$0")" "$@"
    fi
  done
  echo "$(basename "$0"): cannot create a private network namespace (unshare -n); not starting DDS here" >&2
  exit 1
fi
