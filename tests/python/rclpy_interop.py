"""Interoperability test of `rollguard node` against real ROS 2 Jazzy: rclpy
on Fast DDS (rmw_fastrtps_cpp), from the ros-jazzy-* wheels pinned in
tests/python/rclpy-requirements.txt (no ROS installation).

Run it through tests/rclpy_interop.sh, which puts it in a private network
namespace and sets the ROS environment. Usage:
    python3 rclpy_interop.py ROLLGUARD_BINARY

Three rclpy nodes, each in a Context of its own (so each is its own DDS
participant, as separate processes on a robot would be):
  - autonomy: publishes the command (geometry_msgs/TwistStamped on
    /cmd_vel_in, geometry_msgs/Twist on /plain/cmd_vel_in), default QoS;
  - platform: publishes nav_msgs/Odometry (default QoS) and sensor_msgs/Imu
    (sensor-data QoS, as IMU drivers do) and subscribes the node's output
    twice: reliable, depth 100, for the assertions, and with the
    system-default QoS, as ros2_control's diff_drive_controller subscribes
    its cmd_vel (on Fast DDS best effort, keeping the latest);
  - operator: subscribes /diagnostics (diagnostic_msgs/DiagnosticArray) and
    reads the ROS graph. rollguard_msgs/MonitorState has no type support
    here (it is not an installed ROS package), so rclpy cannot decode
    /rollguard/state: the operator checks that it is advertised with that
    type, and takes the node's decisions from /diagnostics and the output.

The nodes under test, both on the built-in Husky, brake mode, 50 Hz,
timeouts 0.5 s (command), 0.25 s (odometry, IMU), config files written by
this script into a temporary folder: `rollguard` in `/` (TwistStamped) and
`rollguard_plain` in `/plain` (`command_type = "twist"`). They start first,
the rclpy graph after them (the other order fails; README, "ROS 2 node").
Scenarios, in order, each asserted with numbers:
  e. both nodes appear in rclpy's node graph under their names and
     namespaces, with their endpoints' types and QoS; the parameter service
     answers rclpy's client;
  a. flat ground, the Husky at steady state: every output is a command
     exactly as sent, TwistStamped in and out (header frame_id kept) and
     Twist in and out, in the order sent; at most 5 % superseded by the next
     (never two in a row); input-to-output latency p50/p99;
  d. /diagnostics during (a): DiagnosticArray at 1 Hz, one status named for
     the node, level OK, action pass, and its command counter rising at the
     rate commands were sent;
  b. a 43 deg side slope (IMU rolled, specific force to match) with a hard
     left turn at full speed: every output's |v| and |w| at most the
     command's and never of the other sign, the turn rate reduced below the
     command for the whole last half second, and /diagnostics reporting
     brake or limit at WARN or above;
  c. staleness: odometry stops (then the IMU stops): the node fails safe
     within the timeout plus one tick, /diagnostics says STALE and names
     the input, the output falls monotonically to zero with no turn within
     the stop the platform guarantees, zeros keep coming at the timer's
     rate, and the node passes the command again when the stream returns.
Prints one JSON line of figures at the end; exits non-zero on any failure.
"""

import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
import tomllib
from importlib import metadata
from pathlib import Path

import rclpy
from builtin_interfaces.msg import Time as TimeMsg
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetAvailableTransitions, GetState
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import GetParameters, ListParameters, SetParameters
from std_srvs.srv import SetBool
from rclpy.context import Context
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data, qos_profile_system_default
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import get_rmw_implementation_identifier
from sensor_msgs.msg import Imu

DOMAIN = int(os.environ.get("RG_DOMAIN", "42"))
REPO = Path(__file__).resolve().parents[2]

# The nodes' settings (written into their config files below); every bound
# the test asserts is derived from these.
RATE_HZ = 50.0
PERIOD_S = 1.0 / RATE_HZ
TIMEOUT_S = {"cmd": 0.5, "odom": 0.25, "imu": 0.25}
# Slack on "timeout plus one tick": the node's poll wakes on a 1 ms grid and
# may wait for a core on this shared 2-core machine (5 ms, as in
# node_interop.py), and this script stamps a message before rclpy
# serialises and sends it, with up to one GIL switch interval (5 ms,
# sys.getswitchinterval()) between the two.
SLACK_S = 0.005 + sys.getswitchinterval()
# How long to wait for a condition that needs discovery (Fast DDS takes
# more than 2 s here between processes).
DISCOVERY_S = float(os.environ.get("RG_DISCOVERY_S", "30"))
# Measuring windows, s.
FLAT_S = 3.0
SLOPE_S = 1.5
SLOPE_SETTLED_S = 0.5  # the last part of the slope window, where every output must be limited
G_MPS2 = 9.81
# The slope: the built-in Husky's static tip angle to its right is 55.4 deg
# (`rollguard assess --platform husky ... --json`, static_tip_deg.right);
# at 43 deg of roll a 1 m/s, 2 rad/s left turn (downhill side outside the
# turn) has a peak index of 0.84 against rho_max 0.8 (`rollguard assess
# --platform husky --slope-deg 43 --heading-deg 90 --v 1 --w 2`), so the
# monitor must intervene; at 35 deg the same turn peaks at 0.66 and passes.
SLOPE_ROLL_DEG = 43.0
SLOPE_CMD = (1.0, 2.0)  # m/s, rad/s: the Husky's v_max and w_max
LEVEL = {"OK": 0, "WARN": 1, "ERROR": 2, "STALE": 3}
DIAG_NAME = "{name}: rollover monitor"


def husky_brake_decel_mps2() -> float:
    """The built-in Husky's guaranteed stop deceleration, m/s², from the
    platform file the binary embeds ([limits] brake_decel_mps2)."""
    path = REPO / "platforms" / "husky.toml"
    try:
        with open(path, "rb") as f:
            value = tomllib.load(f)["limits"]["brake_decel_mps2"]
    except (OSError, KeyError, tomllib.TOMLDecodeError) as e:
        fail(f"{path}: cannot read [limits] brake_decel_mps2 ({e!r})")
    if not (isinstance(value, (int, float)) and value > 0):
        fail(f"{path}: [limits] brake_decel_mps2 must be a number > 0, found {value!r}")
    return float(value)


# The figures measured so far (printed on failure too).
FIGURES = {}


def fail(msg: str) -> None:
    if FIGURES:
        print(f"figures so far: {json.dumps(FIGURES)}", file=sys.stderr)
    print(f"FAIL: {msg}", file=sys.stderr)
    sys.exit(1)


def percentile(xs, q):
    xs = sorted(xs)
    k = min(len(xs) - 1, max(0, int(round(q * (len(xs) - 1)))))
    return xs[k]


def wait_until(pred, within_s, what):
    """Polls `pred` every 10 ms until it returns a true value, which it
    returns; fails with `what()` after `within_s`."""
    deadline = time.monotonic() + within_s
    while True:
        got = pred()
        if got:
            return got
        if time.monotonic() > deadline:
            fail(f"after {within_s} s: {what()}")
        time.sleep(0.01)


def stamp_msg(ns: int) -> TimeMsg:
    return TimeMsg(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def stamp_ns(t: TimeMsg) -> int:
    return t.sec * 1_000_000_000 + t.nanosec


# --- the rclpy side --------------------------------------------------------


class Role:
    """One rclpy node in a Context of its own (its own DDS participant),
    spun by its own executor thread."""

    def __init__(self, name: str):
        self.ctx = Context()
        rclpy.init(context=self.ctx, domain_id=DOMAIN, signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node(name, context=self.ctx)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.thread = threading.Thread(target=self._spin, name=f"spin-{name}", daemon=True)
        self.thread.start()

    def _spin(self):
        try:
            self.ex.spin()
        except ExternalShutdownException:
            pass

    def close(self):
        self.ex.shutdown(timeout_sec=2.0)
        self.node.destroy_node()
        rclpy.shutdown(context=self.ctx)
        self.thread.join(timeout=2.0)


class Stack:
    """The topics of one node under test: the autonomy's command writer, the
    platform's odometry and IMU writers and output reader."""

    def __init__(self, ns: str, stamped: bool, autonomy: Role, platform: Role):
        self.ns, self.stamped = ns, stamped
        cmd_type = TwistStamped if stamped else Twist
        p = "" if ns == "/" else ns
        self.cmd_type = cmd_type
        self.writers = {
            "cmd": autonomy.node.create_publisher(cmd_type, f"{p}/cmd_vel_in", 10),
            "odom": platform.node.create_publisher(Odometry, f"{p}/odom", 10),
            "imu": platform.node.create_publisher(Imu, f"{p}/imu", qos_profile_sensor_data),
        }
        self.lock = threading.Lock()
        self.outs = []  # (rx monotonic, stamp ns or None, frame_id or None, v, w)
        # Every output, for the assertions: reliable, deep enough for this
        # script's executor to fall behind.
        qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
        self.reader = platform.node.create_subscription(cmd_type, f"{p}/cmd_vel_out", self._on_out, qos)
        # And as ros2_control's diff_drive_controller subscribes: the
        # system-default QoS (on Fast DDS a best-effort reader keeping the
        # latest sample); it only counts what it gets.
        self.controller_count = 0
        self.controller = platform.node.create_subscription(cmd_type, f"{p}/cmd_vel_out", self._on_controller, qos_profile_system_default)

    def _on_out(self, m):
        now = time.monotonic()
        if self.stamped:
            rec = (now, stamp_ns(m.header.stamp), m.header.frame_id, m.twist.linear.x, m.twist.angular.z)
        else:
            rec = (now, None, None, m.linear.x, m.angular.z)
        with self.lock:
            self.outs.append(rec)

    def _on_controller(self, m):
        with self.lock:
            self.controller_count += 1

    def outs_since(self, t_mono: float):
        with self.lock:
            return [o for o in self.outs if o[0] >= t_mono]

    def outs_between(self, t0: float, t1: float):
        with self.lock:
            return [o for o in self.outs if t0 <= o[0] <= t1]

    def matched(self) -> str:
        return (
            f"{self.ns}: cmd_vel_in readers {self.writers['cmd'].get_subscription_count()}, odom readers "
            f"{self.writers['odom'].get_subscription_count()}, imu readers {self.writers['imu'].get_subscription_count()}, "
            f"cmd_vel_out writers {self.reader.get_publisher_count()}"
        )


def twist(v: float, w: float) -> Twist:
    t = Twist()
    t.linear.x, t.angular.z = float(v), float(w)
    return t


def imu_msg(ns: int, roll_deg: float) -> Imu:
    """At rest, rolled about x: orientation and the specific force that goes
    with it (g·(0, sin φ, cos φ) in the body frame, REP-103)."""
    m = Imu()
    m.header.stamp = stamp_msg(ns)
    m.header.frame_id = "base_link"
    r = math.radians(roll_deg)
    m.orientation.x, m.orientation.w = math.sin(r / 2), math.cos(r / 2)
    m.linear_acceleration.y, m.linear_acceleration.z = G_MPS2 * math.sin(r), G_MPS2 * math.cos(r)
    return m


def odom_msg(ns: int, v: float, w: float) -> Odometry:
    m = Odometry()
    m.header.stamp = stamp_msg(ns)
    m.header.frame_id = "odom"
    m.child_frame_id = "base_link"
    m.pose.pose.orientation.w = 1.0
    m.twist.twist = twist(v, w)
    return m


class Feeder(threading.Thread):
    """Publishes every stack's odometry, IMU and command at RATE_HZ from one
    thread, paced on the monotonic clock. A stream is off while its value is
    None; a command value may be a function of the message count k (unique
    values, to tell the commands apart at the output). Records what it sent
    and when."""

    def __init__(self, stacks):
        super().__init__(daemon=True, name="feeder")
        self.stacks = stacks
        self.lock = threading.Lock()
        self.value = {(s, k): None for s in stacks for k in ("cmd", "odom", "imu")}
        self.k = 0
        self.last_sent_ns = {key: None for key in self.value}  # stamp of the last message sent
        self.sent_cmds = {s: {} for s in stacks}  # value (v, w) -> first send time, monotonic
        self.stopped = False

    def set(self, stack, name, value):
        with self.lock:
            self.value[(stack, name)] = value

    def platform(self, stack, v, w, roll=0.0, cmd=None):
        self.set(stack, "odom", (v, w))
        self.set(stack, "imu", roll)
        self.set(stack, "cmd", cmd if cmd is not None else (v, w))

    def run(self):
        next_due = time.monotonic()
        while not self.stopped:
            with self.lock:
                items = list(self.value.items())
                self.k += 1
                k = self.k
            for (stack, name), value in items:
                if value is None:
                    continue
                s = self.stacks[stack]
                ns = time.time_ns()
                if name == "odom":
                    s.writers["odom"].publish(odom_msg(ns, *value))
                elif name == "imu":
                    s.writers["imu"].publish(imu_msg(ns, value))
                else:
                    v, w = value(k) if callable(value) else value
                    if s.stamped:
                        m = TwistStamped()
                        m.header.stamp = stamp_msg(ns)
                        m.header.frame_id = "base_link"
                        m.twist = twist(v, w)
                    else:
                        m = twist(v, w)
                    t_send = time.monotonic()
                    s.writers["cmd"].publish(m)
                    with self.lock:
                        self.sent_cmds[stack].setdefault((v, w), t_send)
                with self.lock:
                    self.last_sent_ns[(stack, name)] = ns
            next_due += PERIOD_S
            now = time.monotonic()
            if next_due < now - 0.1:
                next_due = now  # a stall: no burst to catch up
            time.sleep(max(0.0, next_due - now))


class Operator:
    """Records /diagnostics: (rx monotonic, header stamp ns, level, name,
    message, {key: value})."""

    def __init__(self, role: Role):
        self.role = role
        self.lock = threading.Lock()
        self.log = []
        qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
        self.sub = role.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, qos)

    def _on_diag(self, m):
        now = time.monotonic()
        with self.lock:
            for s in m.status:
                level = s.level[0] if isinstance(s.level, (bytes, bytearray)) else int(s.level)
                self.log.append((now, stamp_ns(m.header.stamp), level, s.name, s.message, {kv.key: kv.value for kv in s.values}, len(m.status)))

    def since(self, t_mono: float, name: str = DIAG_NAME.format(name="rollguard")):
        """The statuses of node `name` received since `t_mono`."""
        with self.lock:
            return [d for d in self.log if d[0] >= t_mono and d[3] == name]


# --- the node under test ---------------------------------------------------


class NodeProc:
    """`rollguard node` with its stderr read by a thread (its start-up
    table, its exit line)."""

    def __init__(self, binary: str, folder: str, file: str, text: str):
        path = os.path.join(folder, file)
        with open(path, "w") as f:
            f.write(text)
        self.p = subprocess.Popen([binary, "node", "--platform", "husky", "--config", path], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        self.lines = []
        self.thread = threading.Thread(target=self._read, daemon=True)
        self.thread.start()

    def _read(self):
        for line in self.p.stderr:
            self.lines.append(line)

    def ready(self) -> bool:
        """The node printed its topic table: every entity of its own exists."""
        return any("rollguard_msgs/msg/MonitorState" in line for line in self.lines)

    def tail(self) -> str:
        return "".join(self.lines[-20:])


def node_config(name: str, namespace: str, command_type: str) -> str:
    interfaces = json.dumps([i for i in os.environ.get("RG_INTERFACES", "").split(",") if i])
    return (
        '[monitor]\nmode = "brake"\n\n'
        f'[node]\nname = "{name}"\nnamespace = "{namespace}"\ndomain_id = {DOMAIN}\nrate_hz = {RATE_HZ}\n'
        f'command_type = "{command_type}"\non_failure = "publish-zero"\ninterfaces = {interfaces}\n\n'
        '[node.topics]\ncmd_in = "cmd_vel_in"\ncmd_out = "cmd_vel_out"\nodom = "odom"\nimu = "imu"\n'
        'diagnostics = "/diagnostics"\nstate = "rollguard/state"\n\n'
        f'[node.timeouts]\ncmd_s = {TIMEOUT_S["cmd"]}\nodom_s = {TIMEOUT_S["odom"]}\nimu_s = {TIMEOUT_S["imu"]}\n'
    )


def stop_node(node: NodeProc) -> int:
    if node.p.poll() is None:
        node.p.send_signal(signal.SIGINT)
    try:
        node.p.wait(timeout=10)
    except subprocess.TimeoutExpired:
        node.p.kill()
        node.p.wait()
    node.thread.join(timeout=2.0)
    sys.stderr.write(node.tail())
    return node.p.returncode


# --- scenarios --------------------------------------------------------------


def check_graph(operator: Role, figures, t_start):
    """e. The nodes in rclpy's graph, their endpoints and a service."""
    n = operator.node
    want = {("rollguard", "/"), ("rollguard_plain", "/plain")}
    wait_until(lambda: want <= set(n.get_node_names_and_namespaces()), DISCOVERY_S, lambda: f"nodes {want} not in rclpy's graph: {n.get_node_names_and_namespaces()}")
    figures["graph_nodes_seen_s"] = round(time.monotonic() - t_start, 2)
    expect = [
        # topic, publisher?, node, namespace, type, reliability
        ("/cmd_vel_out", True, "rollguard", "/", "geometry_msgs/msg/TwistStamped", ReliabilityPolicy.RELIABLE),
        ("/cmd_vel_in", False, "rollguard", "/", "geometry_msgs/msg/TwistStamped", ReliabilityPolicy.RELIABLE),
        ("/odom", False, "rollguard", "/", "nav_msgs/msg/Odometry", ReliabilityPolicy.RELIABLE),
        ("/imu", False, "rollguard", "/", "sensor_msgs/msg/Imu", ReliabilityPolicy.BEST_EFFORT),
        ("/diagnostics", True, "rollguard", "/", "diagnostic_msgs/msg/DiagnosticArray", ReliabilityPolicy.RELIABLE),
        ("/rollguard/state", True, "rollguard", "/", "rollguard_msgs/msg/MonitorState", ReliabilityPolicy.RELIABLE),
        ("/plain/cmd_vel_out", True, "rollguard_plain", "/plain", "geometry_msgs/msg/Twist", ReliabilityPolicy.RELIABLE),
        ("/plain/cmd_vel_in", False, "rollguard_plain", "/plain", "geometry_msgs/msg/Twist", ReliabilityPolicy.RELIABLE),
        ("/plain/rollguard/state", True, "rollguard_plain", "/plain", "rollguard_msgs/msg/MonitorState", ReliabilityPolicy.RELIABLE),
    ]

    def endpoint(topic, is_pub, node, ns):
        infos = n.get_publishers_info_by_topic(topic) if is_pub else n.get_subscriptions_info_by_topic(topic)
        return next((e for e in infos if (e.node_name, e.node_namespace) == (node, ns)), None)

    for topic, is_pub, node, ns, ty, rel in expect:
        kind = "publisher" if is_pub else "subscription"
        e = wait_until(lambda: endpoint(topic, is_pub, node, ns), DISCOVERY_S, lambda: f"no {kind} of {ns}{'' if ns == '/' else '/'}{node} on {topic} in rclpy's graph")
        if e.topic_type != ty:
            fail(f"{topic}: {node}'s {kind} has type {e.topic_type}, expected {ty}")
        q = e.qos_profile
        if q.reliability != rel or q.durability != DurabilityPolicy.VOLATILE:
            fail(f"{topic}: {node}'s {kind} QoS is {q.reliability.name}/{q.durability.name}, expected {rel.name}/VOLATILE")
    figures["graph_endpoints_checked"] = len(expect)
    # The parameter service, through rclpy's own client (request and reply
    # over Fast DDS's sample identities).
    services = dict(n.get_service_names_and_types_by_node("rollguard", "/"))
    figures["graph_services"] = len(services)
    client = n.create_client(ListParameters, "/rollguard/list_parameters")
    t0 = time.monotonic()
    if not client.wait_for_service(timeout_sec=DISCOVERY_S):
        fail(f"/rollguard/list_parameters not available; the node's services in the graph: {sorted(services)}")
    future = client.call_async(ListParameters.Request())
    wait_until(future.done, 5.0, lambda: "/rollguard/list_parameters: no reply in 5 s")
    names = list(future.result().result.names)
    figures["list_parameters_reply_s"] = round(time.monotonic() - t0, 3)
    if "use_sim_time" not in names:
        fail(f"/rollguard/list_parameters answered {names}, without use_sim_time")
    n.destroy_client(client)


def check_pass_through(name, stack, feeder, stack_key, figures, window_s=FLAT_S):
    """a. Every command comes out exactly as sent, none lost. Measures from
    the first output equal to a command (the node has all three inputs)."""
    t_go = time.monotonic()

    def first_match():
        with feeder.lock:
            sent = dict(feeder.sent_cmds[stack_key])
        return next((o for o in stack.outs_since(t_go) if (o[3], o[4]) in sent), None)

    first = wait_until(first_match, DISCOVERY_S, lambda: f"{name}: no output equal to a command ({stack.matched()}); last outputs {[(round(o[3], 4), round(o[4], 4)) for o in stack.outs_since(t_go)[-5:]]}")
    figures[f"{name}_first_pass_s"] = round(first[0] - t_go, 2)
    t0 = first[0]
    time.sleep(window_s)
    t1 = time.monotonic()
    outs = stack.outs_between(t0, t1)
    with feeder.lock:
        sent = dict(feeder.sent_cmds[stack_key])
    wrong = [(o[3], o[4]) for o in outs if (o[3], o[4]) not in sent]
    if wrong:
        fail(f"{name}: {len(wrong)} of {len(outs)} outputs on flat ground are no command sent, e.g. {wrong[:3]}")
    if stack.stamped:
        frames = {o[2] for o in outs}
        if frames != {"base_link"}:
            fail(f"{name}: output frame_id {frames}, the commands' is 'base_link'")
    # Commands sent in the window (but the last 0.1 s, in flight). The node
    # decides on the latest command it holds (at most every 2 ms,
    # dds::COMMAND_DECISION_INTERVAL), so a command may be superseded by the
    # next one when both reach it together (this script's feeder or the
    # node's thread delayed on this shared machine); two in a row never, and
    # an older command never follows a newer one at the output.
    order = {vw: i for i, vw in enumerate(sorted(sent, key=sent.get))}
    firsts = {}
    for o in outs:
        firsts.setdefault((o[3], o[4]), o[0])
    window = sorted((vw for vw, t in sent.items() if t0 <= t <= t1 - 0.1), key=sent.get)
    superseded = [vw for vw in window if vw not in firsts]
    for a, b in zip(window, window[1:]):
        if a in superseded and b in superseded:
            fail(f"{name}: two commands in a row never came out: {a}, {b}")
    seq = [order[(o[3], o[4])] for o in outs]
    back = [(a, b) for a, b in zip(seq, seq[1:]) if b < a]
    if back:
        fail(f"{name}: an older command came out after a newer one (send order {back[:3]})")
    figures[f"{name}_superseded"] = len(superseded)
    window = {vw: sent[vw] for vw in window if vw in firsts}
    lat = [firsts[vw] - t for vw, t in window.items()]
    rate = len(outs) / (t1 - t0)
    with stack.lock:
        controller = stack.controller_count
    figures[f"{name}_system_default_reader_got"] = controller
    if controller < RATE_HZ * window_s:
        fail(f"{name}: the system-default (controller) reader got only {controller} outputs")
    figures[f"{name}_commands"] = len(window)
    figures[f"{name}_outputs_hz"] = round(rate, 1)
    figures[f"{name}_latency_p50_ms"] = round(1e3 * percentile(lat, 0.5), 2)
    figures[f"{name}_latency_p99_ms"] = round(1e3 * percentile(lat, 0.99), 2)
    # The timer alone publishes RATE_HZ, every command adds one.
    if rate < RATE_HZ * 0.95:
        fail(f"{name}: {rate:.1f} outputs/s, the node's timer alone publishes {RATE_HZ}")
    if len(window) + len(superseded) < RATE_HZ * (window_s - 0.1) * 0.9:
        fail(f"{name}: only {len(window) + len(superseded)} commands sent in {window_s} s at {RATE_HZ} Hz (this script stalled)")
    if len(superseded) > 0.05 * (len(window) + len(superseded)):
        fail(f"{name}: {len(superseded)} of {len(window) + len(superseded)} commands superseded (more than 5 %)")
    return t0, t1


def check_diagnostics_pass(operator, t0, t1, figures):
    """d. /diagnostics while passing on flat ground."""
    name = DIAG_NAME.format(name="rollguard")
    diags = [d for d in operator.since(t0) if d[0] <= t1]
    span = t1 - t0
    figures["diag_messages"] = len(diags)
    # 1 Hz, no level change in the window: floor(span) to ceil(span) + 1.
    if not (math.floor(span) <= len(diags) <= math.ceil(span) + 1):
        fail(f"/diagnostics: {len(diags)} messages in {span:.2f} s, expected 1 Hz")
    for d in diags:
        _, _, level, _, message, kv, n_status = d
        if n_status != 1 or level != LEVEL["OK"] or kv.get("action") != "pass" or kv.get("class") != "safeable":
            fail(f"/diagnostics on flat ground: level {level}, {n_status} status, action {kv.get('action')}, class {kv.get('class')}: {message}")
        for key in ("command_accepted", "odometry_accepted", "imu_accepted", "ticks", "timer_ticks", "missed_ticks", "publish_us", "longest_pass_us"):
            if not kv.get(key, "").isdigit():
                fail(f"/diagnostics: {key} = {kv.get(key)!r}, expected a count")
    if len(diags) >= 2:
        (a, b) = diags[0], diags[-1]
        dt = (b[1] - a[1]) * 1e-9
        acc = (int(b[5]["command_accepted"]) - int(a[5]["command_accepted"])) / dt
        timer = (int(b[5]["timer_ticks"]) - int(a[5]["timer_ticks"])) / dt
        figures["diag_commands_accepted_hz"] = round(acc, 1)
        figures["diag_timer_hz"] = round(timer, 2)
        # Both stacks' feeders send at RATE_HZ; the main node takes them all.
        if abs(acc - RATE_HZ) > 0.1 * RATE_HZ:
            fail(f"/diagnostics: command_accepted rose at {acc:.1f}/s, commands were sent at {RATE_HZ} Hz")
        if abs(timer - RATE_HZ) > 0.02 * RATE_HZ:
            fail(f"/diagnostics: the timer ticked at {timer:.2f} Hz, configured {RATE_HZ} Hz")


def check_slope(stack, feeder, operator, figures):
    """b. A steep side slope with a hard turn: limited or braked."""
    v_cmd, w_cmd = SLOPE_CMD
    t0 = time.monotonic()
    feeder.platform("main", v_cmd, w_cmd, roll=SLOPE_ROLL_DEG)
    time.sleep(SLOPE_S)
    t1 = time.monotonic()
    outs = stack.outs_between(t0, t1)
    if len(outs) < RATE_HZ * SLOPE_S * 0.9:
        fail(f"slope: {len(outs)} outputs in {SLOPE_S} s")
    # Never larger than the command, never of the other sign (the flat
    # ground's (0.5, 0.2) before the slope arrives is within that too).
    bad = [(v, w) for (_, _, _, v, w) in outs if not (0.0 <= v <= v_cmd and 0.0 <= w <= w_cmd)]
    if bad:
        fail(f"slope: outputs outside [0, command]: {bad[:5]}")
    settled = [o for o in outs if o[0] >= t1 - SLOPE_SETTLED_S]
    w_max = max(o[4] for o in settled)
    v_max = max(o[3] for o in settled)
    figures["slope_settled_w_max_radps"] = round(w_max, 4)
    figures["slope_settled_v_max_mps"] = round(v_max, 4)
    if w_max >= w_cmd:
        fail(f"slope {SLOPE_ROLL_DEG} deg: the turn was not limited in the last {SLOPE_SETTLED_S} s (|w| up to {w_max} of {w_cmd} rad/s)")
    diags = [d for d in operator.since(t0) if d[0] <= t1 + 0.1]
    acting = [d for d in diags if d[5].get("action") in ("brake", "limit") and d[2] >= LEVEL["WARN"]]
    if not acting:
        fail(f"slope: /diagnostics never reported brake or limit at WARN or above: {[(d[2], d[5].get('action')) for d in diags]}")
    figures["slope_diag"] = sorted({f"{d[5]['action']}/{d[5]['reason_code']}/level{d[2]}" for d in acting})
    figures["slope_peak_index"] = max(float(d[5]["peak_index"]) for d in acting)
    faults = [d[5]["reason_code"] for d in diags if d[2] == LEVEL["STALE"]]
    if faults:
        fail(f"slope: input faults {faults}")


def check_stale(stream, code, label, stack, feeder, operator, brake_mps2, figures):
    """c. One stream stops: fail-safe on time, named, a monotone stop."""
    v, w = 1.0, 0.3
    feeder.platform("main", v, w)
    t_back = time.monotonic()
    wait_until(lambda: any((o[3], o[4]) == (v, w) for o in stack.outs_since(t_back)), 3.0, lambda: f"before {stream} stops: no output ({v}, {w})")
    time.sleep(0.3)
    t_watch = time.monotonic()
    feeder.set("main", stream, None)
    time.sleep(0.03)  # the feeder has seen it
    with feeder.lock:
        t_last_ns = feeder.last_sent_ns[("main", stream)]
    wait_until(
        lambda: any(o[3] == 0.0 for o in stack.outs_since(t_watch)) and any(d[5].get("reason_code") == code for d in operator.since(t_watch)),
        TIMEOUT_S[stream] + 2.0,
        lambda: f"{stream} stopped: no zero output and {code} in /diagnostics; outputs {[(o[3], o[4]) for o in stack.outs_since(t_watch)][-5:]}",
    )
    time.sleep(0.5)  # zeros keep coming
    t_end = time.monotonic()
    diags = operator.since(t_watch)
    first = next(d for d in diags if d[5].get("reason_code") == code)
    early = [d for d in diags[: diags.index(first)] if d[2] != LEVEL["OK"]]
    if early:
        fail(f"{stream} stopped: other diagnostics before {code}: {[(d[2], d[5].get('reason_code')) for d in early]}")
    onset_ns = first[1]
    onset_s = (onset_ns - t_last_ns) * 1e-9
    figures[f"stale_{stream}_failsafe_s"] = round(onset_s, 4)
    if not (TIMEOUT_S[stream] - 0.001 <= onset_s <= TIMEOUT_S[stream] + PERIOD_S + SLACK_S):
        fail(f"{stream} stopped: fail-safe {onset_s:.4f} s after its last message, timeout {TIMEOUT_S[stream]} s (+ one tick {PERIOD_S} s + slack {SLACK_S} s)")
    _, _, level, _, message, kv, _ = first
    if level != LEVEL["STALE"] or label not in message or "fail-safe" not in message:
        fail(f"{stream} stopped: /diagnostics level {level}, message {message!r}: expected STALE naming {label!r}")
    age = float(message.split(" is ", 1)[1].split(" s old", 1)[0]) if " s old" in message else None
    if age is None or age < TIMEOUT_S[stream]:
        fail(f"{stream} stopped: /diagnostics gives the age as {age} (message {message!r}), timeout {TIMEOUT_S[stream]} s")
    figures[f"stale_{stream}_diag"] = message
    # The output by the node's own stamps: the command until the onset, then
    # a monotone stop with no turn.
    outs = sorted(stack.outs_between(t_watch, t_end), key=lambda o: o[1])
    before = [(o[3], o[4]) for o in outs if o[1] < onset_ns]
    after = [o for o in outs if o[1] >= onset_ns]
    if any(vw != (v, w) for vw in before):
        fail(f"{stream} stopped: outputs changed before the fail-safe: {[vw for vw in before if vw != (v, w)][:5]}")
    vs = [o[3] for o in after]
    if any(o[4] != 0.0 for o in after):
        fail(f"{stream} stopped: the fail-safe output turns: {[o[4] for o in after if o[4] != 0.0][:5]}")
    if any(b > a for a, b in zip(vs, vs[1:])) or any(x < 0.0 or x > v for x in vs):
        fail(f"{stream} stopped: the fail-safe output is not a monotone stop from {v}: {vs[:30]}")
    if 0.0 not in vs:
        fail(f"{stream} stopped: the output never reached zero: {vs[-5:]}")
    stop_s = (after[vs.index(0.0)][1] - onset_ns) * 1e-9
    figures[f"stale_{stream}_stop_s"] = round(stop_s, 4)
    # The platform's guaranteed deceleration stops it from v within v/a.
    if stop_s > v / brake_mps2 + PERIOD_S:
        fail(f"{stream} stopped: standstill {stop_s:.3f} s after the fail-safe, the guaranteed {brake_mps2} m/s² stops {v} m/s in {v / brake_mps2:.3f} s")
    zeros = [o for o in after if o[3] == 0.0]
    span = (zeros[-1][1] - zeros[0][1]) * 1e-9
    if span < 0.4 or len(zeros) - 1 < RATE_HZ * span * 0.9:
        fail(f"{stream} stopped: {len(zeros)} zero outputs over {span:.2f} s, the timer publishes {RATE_HZ} Hz")
    figures[f"stale_{stream}_zeros_hz"] = round((len(zeros) - 1) / span, 1)
    # Back: the command passes again.
    t_resume = time.monotonic()
    feeder.platform("main", v, w)
    got = wait_until(
        lambda: next((o for o in stack.outs_since(t_resume) if (o[3], o[4]) == (v, w)), None),
        2.0,
        lambda: f"{stream} back: no output ({v}, {w}); last {[(o[3], o[4]) for o in stack.outs_since(t_resume)][-5:]}",
    )
    figures[f"stale_{stream}_recovered_s"] = round(got[0] - t_resume, 3)


def call(role: Role, srv_type, name: str, request, what: str):
    """One service call through rclpy's own client; its reply."""
    client = role.node.create_client(srv_type, name)
    try:
        if not client.wait_for_service(timeout_sec=DISCOVERY_S):
            fail(f"{what}: service {name} not found")
        future = client.call_async(request)
        wait_until(future.done, 10.0, lambda: f"{what}: no reply from {name}")
        return future.result()
    finally:
        role.node.destroy_client(client)


def check_services(role: Role, stack, feeder, figures):
    """f. Parameters through rclpy's parameter client: read, set within the
    config's range, refused outside it with the reason; `~/enable`
    (std_srvs/SetBool) switches the monitor off (a command it would brake
    passes unchanged, diagnostics say monitor_disabled) and on again."""
    node = "/rollguard"

    def get(names):
        r = call(role, GetParameters, f"{node}/get_parameters", GetParameters.Request(names=names), "get_parameters")
        return r.values

    vals = get(["rho_max", "mode", "enabled"])
    got = (vals[0].double_value, vals[1].string_value, vals[2].bool_value)
    if got != (0.8, "brake", True):
        fail(f"parameters: rho_max, mode, enabled read {got}, expected (0.8, 'brake', True)")

    def set_param(name, value):
        req = SetParameters.Request(parameters=[Parameter(name=name, value=value)])
        r = call(role, SetParameters, f"{node}/set_parameters", req, f"set {name}")
        return r.results[0]

    ok = set_param("rho_max", ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=0.7))
    bad = set_param("rho_max", ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=1.5))
    wrong = set_param("mode", ParameterValue(type=ParameterType.PARAMETER_STRING, string_value="gentle"))
    if not ok.successful or bad.successful or "1.5" not in bad.reason or wrong.successful or "gentle" not in wrong.reason:
        fail(f"parameters: set rho_max 0.7 {ok}, 1.5 {bad}, mode gentle {wrong}")
    if get(["rho_max"])[0].double_value != 0.7:
        fail("parameters: rho_max did not read back 0.7")
    figures["params_refusal"] = bad.reason
    # Disabled: a hard turn on a 43 deg side slope (braked or limited in check_slope)
    # passes unchanged.
    r = call(role, SetBool, f"{node}/enable", SetBool.Request(data=False), "enable false")
    if not r.success or "pass unchanged" not in r.message:
        fail(f"~/enable false: {r.success} {r.message!r}")
    feeder.platform("main", 1.0, 2.0, roll=43.0, cmd=lambda k: (1.0, 2.0))
    t0 = time.monotonic()
    wait_until(lambda: any((o[3], o[4]) == (1.0, 2.0) for o in stack.outs_since(t0 + 0.1)), 5.0,
               lambda: f"disabled: the hard turn never passed; outputs {[(o[3], o[4]) for o in stack.outs_since(t0)][-5:]}")
    r = call(role, SetBool, f"{node}/enable", SetBool.Request(data=True), "enable true")
    t1 = time.monotonic()
    # Monitored again, the hard turn is braked or limited: where turning
    # unloads the side, the stop keeps part of it (steered_stop; check_slope
    # settles at half of it, 1.0 rad/s).
    wait_until(lambda: any(o[4] <= 1.0 for o in stack.outs_since(t1 + 0.05)), 5.0,
               lambda: f"enabled again: the hard turn still passed; outputs {[(o[3], o[4]) for o in stack.outs_since(t1)][-5:]}")
    figures["enable_service_round_trip_s"] = round(time.monotonic() - t0, 2)
    feeder.platform("main", 0.5, 0.2, cmd=lambda k: (0.5, 0.2))


def check_idle_beside_a_second_publisher(role: Role, stack, feeder, figures):
    """g. The command source falls silent while a second publisher (a
    joystick, at 20 Hz) writes the same output topic: rollguard stops the
    robot, says zero for idle_zero_s, then nothing, so the joystick is the
    only voice on the topic."""
    joy = role.node.create_publisher(TwistStamped, "/cmd_vel_out", 10)
    feeder.platform("main", 0.0, 0.0, cmd=lambda k: (0.5, 0.0))
    time.sleep(0.5)
    feeder.set("main", "cmd", None)
    time.sleep(0.03)
    t_idle = time.monotonic()
    t_end = t_idle + 2.5
    while time.monotonic() < t_end:
        m = TwistStamped()
        m.header.stamp = stamp_msg(time.time_ns())
        m.header.frame_id = "joy"
        m.twist.linear.x = 0.123
        joy.publish(m)
        time.sleep(0.05)
    outs = stack.outs_between(t_idle, t_end)
    ours = [o for o in outs if o[2] != "joy"]
    late = [o for o in ours if o[0] > t_idle + TIMEOUT_S["cmd"] + 0.1 + 0.3]
    if late:
        fail(f"idle: rollguard still published {len(late)} outputs after its source fell silent, e.g. {[(o[3], o[4]) for o in late[:3]]}")
    if not any(o[3] == 0.0 for o in ours):
        fail("idle: rollguard never published its stop")
    figures["idle_last_output_after_s"] = round(max(o[0] for o in ours) - t_idle, 3)
    figures["idle_joystick_outputs"] = len(outs) - len(ours)
    role.node.destroy_publisher(joy)


def managed_config() -> str:
    return node_config("rg_managed", "/lc", "twist-stamped").replace(
        'on_failure = "publish-zero"', 'on_failure = "publish-zero"\nmanaged = true'
    )


def check_lifecycle(role: Role, node: "NodeProc", figures):
    """h. A managed node (`managed = true`, started with the others: see
    main): unconfigured, refuses activate before configure, then configure
    and activate through rclpy's lifecycle_msgs clients."""
    try:
        base = "/lc/rg_managed"
        r = call(role, GetState, f"{base}/get_state", GetState.Request(), "get_state")
        if r.current_state.label != "unconfigured":
            fail(f"lifecycle: starts {r.current_state.label}, expected unconfigured")
        r = call(role, GetAvailableTransitions, f"{base}/get_available_transitions", GetAvailableTransitions.Request(), "transitions")
        labels = sorted(t.transition.label for t in r.available_transitions)
        if labels != ["configure", "shutdown"]:
            fail(f"lifecycle: available from unconfigured {labels}")
        r = call(role, ChangeState, f"{base}/change_state", ChangeState.Request(transition=Transition(id=3)), "activate early")
        if r.success:
            fail("lifecycle: activate accepted before configure")
        for tid in (1, 3):
            r = call(role, ChangeState, f"{base}/change_state", ChangeState.Request(transition=Transition(id=tid)), f"transition {tid}")
            if not r.success:
                fail(f"lifecycle: transition {tid} refused")
        r = call(role, GetState, f"{base}/get_state", GetState.Request(), "get_state")
        if r.current_state.label != "active":
            fail(f"lifecycle: after configure and activate it is {r.current_state.label}")
        figures["lifecycle"] = "unconfigured -> inactive -> active"
    finally:
        if stop_node(node) != 0:
            fail("the managed node did not exit 0 on SIGINT")


def main() -> int:
    binary = sys.argv[1]
    t_wall = time.monotonic()
    figures = FIGURES
    rmw = get_rmw_implementation_identifier()
    if rmw != "rmw_fastrtps_cpp":
        fail(f"rclpy runs on {rmw}, this test is for rmw_fastrtps_cpp")
    figures["rmw"] = rmw
    figures["versions"] = {p: metadata.version(p) for p in ("ros-rclpy", "ros-rmw-fastrtps-cpp", "ros-fastrtps")}
    brake_mps2 = husky_brake_decel_mps2()
    folder = tempfile.mkdtemp(prefix="rollguard-rclpy-")
    roles = []
    nodes = {}
    feeder = None
    try:
        # The nodes start first and the rclpy graph after them. The other
        # order, a node started into a running Fast DDS graph, is what a
        # robot does, and fails with rustdds 0.11.8 and Fast DDS 2.14.5: see
        # README, "ROS 2 node", Fast DDS. Once the node has printed its topic
        # table, its own entities exist; ros2-client's spinner creates its
        # parameter services within milliseconds after (0.5 s margin; no
        # participant can observe it before this test's exist).
        t_start = time.monotonic()
        nodes = {
            "main": NodeProc(binary, folder, "main.toml", node_config("rollguard", "/", "twist-stamped")),
            "plain": NodeProc(binary, folder, "plain.toml", node_config("rollguard_plain", "/plain", "twist")),
            "managed": NodeProc(binary, folder, "managed.toml", managed_config()),
        }
        wait_until(lambda: all(n.ready() for n in nodes.values()), DISCOVERY_S, lambda: f"the nodes did not start: {[n.tail() for n in nodes.values()]}")
        figures["nodes_ready_s"] = round(time.monotonic() - t_start, 2)
        time.sleep(0.5)
        roles = [Role("autonomy"), Role("platform"), Role("operator")]
        autonomy, platform, operator_role = roles
        stacks = {"main": Stack("/", True, autonomy, platform), "plain": Stack("/plain", False, autonomy, platform)}
        operator = Operator(operator_role)
        feeder = Feeder(stacks)
        # Flat ground, the Husky at steady state at the command; unique
        # command speeds identify each command at the output.
        feeder.platform("main", 0.5, 0.2, cmd=lambda k: (0.5 + 1e-7 * (k % 100_000), 0.2))
        feeder.platform("plain", 0.3, -0.1, cmd=lambda k: (0.3 + 1e-7 * (k % 100_000), -0.1))
        feeder.start()
        t_start = time.monotonic()
        check_graph(operator_role, figures, t_start)
        for key, node in nodes.items():
            if node.p.poll() is not None:
                fail(f"node {key} exited early ({node.p.returncode}): {node.tail()}")
        t0, t1 = check_pass_through("twist_stamped", stacks["main"], feeder, "main", figures)
        figures["discovery_s"] = round(t0 - t_start, 2)  # from the rclpy graph's start
        check_diagnostics_pass(operator, t0, t1, figures)
        check_pass_through("twist", stacks["plain"], feeder, "plain", figures, window_s=1.0)
        feeder.set("plain", "cmd", None)
        feeder.set("plain", "odom", None)
        feeder.set("plain", "imu", None)
        if stop_node(nodes.pop("plain")) != 0:
            fail("the Twist node did not exit 0 on SIGINT")
        check_slope(stacks["main"], feeder, operator, figures)
        check_stale("odom", "stale_odometry", "odometry", stacks["main"], feeder, operator, brake_mps2, figures)
        check_stale("imu", "stale_imu", "imu", stacks["main"], feeder, operator, brake_mps2, figures)
        check_services(operator_role, stacks["main"], feeder, figures)
        check_idle_beside_a_second_publisher(operator_role, stacks["main"], feeder, figures)
        check_lifecycle(operator_role, nodes.pop("managed"), figures)
    finally:
        if feeder is not None:
            feeder.stopped = True
            feeder.join(timeout=2.0)
        codes = {key: stop_node(node) for key, node in nodes.items()}
        for r in roles:
            r.close()
    if any(codes.values()):
        fail(f"node exit codes on SIGINT: {codes}")
    figures["wall_s"] = round(time.monotonic() - t_wall, 1)
    print(json.dumps(figures))
    return 0


if __name__ == "__main__":
    sys.exit(main())
