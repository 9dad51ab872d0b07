#!/usr/bin/env bash
# netns.sh CMD… — runs CMD in a private network namespace with multicast on loopback only, so
# the bus tests' LCM traffic never leaves this machine.
set -euo pipefail
if [ "${TANDEM_IN_NETNS:-0}" != 1 ]; then
  if [ "$(id -u)" -eq 0 ]; then exec unshare -n env TANDEM_IN_NETNS=1 "$0" "$@"; fi
  exec unshare -rn env TANDEM_IN_NETNS=1 "$0" "$@"
fi
ip link set lo up multicast on
ip route add 224.0.0.0/4 dev lo
exec "$@"
