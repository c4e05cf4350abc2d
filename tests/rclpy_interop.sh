#!/bin/sh
# Runs the ROS 2 Jazzy interoperability tests of `rollguard node` (rclpy on
# Fast DDS, tests/python/rclpy_start_order.py and rclpy_interop.py) inside a
# private network namespace (tests/in_netns.sh).
# Usage: tests/rclpy_interop.sh VENV path/to/rollguard
#   VENV: a virtual environment with tests/python/rclpy-requirements.txt
#   installed (.ci/run makes it under target/).
set -eu
if [ $# -ne 2 ]; then
    echo "usage: $0 VENV path/to/rollguard" >&2
    exit 2
fi
here=$(dirname "$0")
venv=$1
shift
# Fast DDS as every Jazzy install has it: its default transports (UDP and
# shared memory), multicast discovery on the subnet. LOCALHOST would confine
# Fast DDS to loopback, which rustdds never uses; a discovery server, static
# peers or an XML profile from the caller's environment would change what
# is tested.
unset ROS_LOCALHOST_ONLY ROS_STATIC_PEERS ROS_DISCOVERY_SERVER ROS_DOMAIN_ID \
    FASTRTPS_DEFAULT_PROFILES_FILE FASTDDS_DEFAULT_PROFILES_FILE RMW_FASTRTPS_USE_QOS_FROM_XML
export RMW_IMPLEMENTATION=rmw_fastrtps_cpp
export ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET
# First the order a robot starts in (the rclpy graph first, one node into
# it, then the node alone restarted three times), then the full test.
"$here/in_netns.sh" "$venv/bin/python3" "$here/python/rclpy_start_order.py" "$@" 3
exec "$here/in_netns.sh" "$venv/bin/python3" "$here/python/rclpy_interop.py" "$@"
