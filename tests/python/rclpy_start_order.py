"""Start-order test of `rollguard node` against real ROS 2 Jazzy (rclpy on
Fast DDS): the order a robot comes up in, the rclpy graph running first and
the node started into it, and then the node alone restarted into the
running graph, RESTARTS times.

Run it through tests/rclpy_interop.sh (a private network namespace, the ROS
environment); it reuses rclpy_interop.py's roles, topics and feeder. Usage:
    python3 rclpy_start_order.py ROLLGUARD_BINARY [RESTARTS]

One node, as on a robot. For every start of the node, asserted within
START_S of the process start: the rclpy writers of /cmd_vel_in, /odom and
/imu each match a reader, the rclpy reader of /cmd_vel_out matches a writer
(after a restart the stopped node's endpoints may still be counted until
Fast DDS drops them, so these counts prove little there), and an output
equal to a command sent comes out: the node has all three inputs and its
output reaches rclpy, which only the node started last can do. Prints one
JSON line: per start, the time to that first output and to the four
counts, s.
"""

import json
import sys
import time

import rclpy_interop as ri

# The bound on a start: the node's own start-up (about 0.5 s: its writer
# pauses, dds.rs) plus discovery; README, "Fast DDS, start order", has the
# distribution this bound is set from.
START_S = 15.0
# The rclpy graph runs this long before the node starts: every rclpy
# participant has discovered the others (Fast DDS takes more than 2 s here
# between processes, rclpy_interop.DISCOVERY_S), so the node meets a graph
# that is up, as on a robot.
GRAPH_UP_S = 3.0


def one_start(binary, folder, stack, feeder, label):
    """Starts the node, waits for its readers and writer to be matched and
    for a command to pass; returns (node, time to the first passed command
    in s, time to all four matched in s)."""
    t0 = time.monotonic()
    node = ri.NodeProc(binary, folder, "main.toml", ri.node_config("rollguard", "/", "twist-stamped"))
    matched_s = None
    first_s = None
    deadline = t0 + START_S
    while time.monotonic() < deadline and (matched_s is None or first_s is None):
        if node.p.poll() is not None:
            ri.fail(f"{label}: the node exited ({node.p.returncode}): {node.tail()}")
        w = stack.writers
        if matched_s is None and (
            w["cmd"].get_subscription_count() >= 1
            and w["odom"].get_subscription_count() >= 1
            and w["imu"].get_subscription_count() >= 1
            and stack.reader.get_publisher_count() >= 1
        ):
            matched_s = time.monotonic() - t0
        if first_s is None:
            with feeder.lock:
                sent = dict(feeder.sent_cmds["main"])
            if any((o[3], o[4]) in sent for o in stack.outs_since(t0)):
                first_s = time.monotonic() - t0
        time.sleep(0.01)
    if matched_s is None or first_s is None:
        ri.stop_node(node)
        ri.fail(f"{label}: within {START_S} s of the node's start: matched {matched_s}, first passed command {first_s} ({stack.matched()})")
    return node, round(first_s, 2), round(matched_s, 2)


def main() -> int:
    binary = sys.argv[1]
    restarts = int(sys.argv[2]) if len(sys.argv) > 2 else 1
    folder = ri.tempfile.mkdtemp(prefix="rollguard-start-order-")
    figures = ri.FIGURES
    roles = []
    feeder = None
    node = None
    try:
        roles = [ri.Role("autonomy"), ri.Role("platform")]
        autonomy, platform = roles
        stack = ri.Stack("/", True, autonomy, platform)
        feeder = ri.Feeder({"main": stack})
        feeder.platform("main", 0.5, 0.2, cmd=lambda k: (0.5 + 1e-7 * (k % 100_000), 0.2))
        feeder.start()
        time.sleep(GRAPH_UP_S)
        node, first, matched = one_start(binary, folder, stack, feeder, "start into the running graph")
        figures["start_first_pass_s"] = first
        figures["start_matched_s"] = matched
        figures["restart_first_pass_s"] = []
        figures["restart_matched_s"] = []
        for i in range(restarts):
            if ri.stop_node(node) != 0:
                ri.fail(f"restart {i + 1}: the node did not exit 0 on SIGINT")
            node = None
            node, first, matched = one_start(binary, folder, stack, feeder, f"restart {i + 1} into the running graph")
            figures["restart_first_pass_s"].append(first)
            figures["restart_matched_s"].append(matched)
    finally:
        if feeder is not None:
            feeder.stopped = True
            feeder.join(timeout=2.0)
        code = ri.stop_node(node) if node is not None else 0
        for r in roles:
            r.close()
    if code != 0:
        ri.fail(f"the node exited {code} on SIGINT")
    print(json.dumps(figures))
    return 0


if __name__ == "__main__":
    sys.exit(main())
