#!/bin/sh
# Runs tests/python/ray_campaign_check.py (scripts/ray_campaign.py on a local
# Ray cluster) inside a private network namespace with only loopback up:
# Ray's servers listen on every interface even when told 127.0.0.1, and
# inside the namespace every interface is loopback.
# Usage: tests/ray_campaign.sh VENV path/to/rollguard SCRATCH_DIR
#   VENV: a virtual environment with tests/python/ray-requirements.txt
#   installed (.ci/run makes it under target/).
set -eu
if [ $# -ne 3 ]; then
    echo "usage: $0 VENV path/to/rollguard SCRATCH_DIR" >&2
    exit 2
fi
if [ "${RG_IN_NETNS:-}" != 1 ]; then
    exec env RG_IN_NETNS=1 unshare -n sh "$0" "$@"
fi
ip link set lo up
here=$(dirname "$0")
exec "$1/bin/python3" "$here/python/ray_campaign_check.py" "$2" "$3"
