#!/bin/sh
# Runs a command inside a private network namespace, so that no discovery
# traffic leaves the machine. rustdds never uses loopback (DESIGN:
# crates/rollguard-node/src/interfaces.rs), so besides `lo` the namespace
# gets a veth pair of its own; RG_INTERFACES names the pair, for the node's
# `[node] interfaces`.
# Usage: tests/in_netns.sh COMMAND [ARGS...]
set -eu
if [ "${RG_IN_NETNS:-}" != 1 ]; then
    exec env RG_IN_NETNS=1 unshare -n sh "$0" "$@"
fi
ip link set lo up
ip link set lo multicast on
ip link add rgv0 type veth peer name rgv1
ip addr add 10.77.0.1/24 dev rgv0
ip addr add 10.77.0.2/24 dev rgv1
ip link set rgv0 multicast on up
ip link set rgv1 multicast on up
export RG_INTERFACES=rgv0,rgv1
exec "$@"
