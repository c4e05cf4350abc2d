#!/bin/sh
# Runs the Cyclone DDS interoperability test of `rollguard node` inside a
# private network namespace (tests/in_netns.sh), so that no discovery
# traffic leaves the machine; the node is restricted to the namespace's two
# interfaces with `[node] interfaces`.
# Usage: tests/node_interop.sh path/to/rollguard
set -eu
here=$(dirname "$0")
exec "$here/in_netns.sh" python3 "$here/python/node_interop.py" "$@"
