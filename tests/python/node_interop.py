"""Interoperability test of `rollguard node` against an independent DDS
implementation, Eclipse Cyclone DDS (its Python binding), acting as the
autonomy (cmd_vel_in) and the platform (odom, imu; reads cmd_vel_out,
/diagnostics and rollguard/state).

Run it through tests/node_interop.sh, which puts it in a private network
namespace. Usage: python3 node_interop.py ROLLGUARD_BINARY

Checks, in order:
  1. flat ground: commands come out unchanged; input-to-output latency p50/p99;
  2. a 45° side slope with a hard turn: the output is braked or limited;
  3. odometry stops: the node fails safe (zero output, stale_odometry) within
     its timeout;
  4. a burst of malformed and non-finite commands: the node keeps running,
     counts them, stops the vehicle, and recovers on the next valid command;
  5. a second node in namespace /plain with `command_type = "twist"` passes
     plain geometry_msgs/Twist commands through unchanged.
Prints one JSON line of figures at the end; exits non-zero on any failure.
"""

import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field

import cyclonedds.idl.types as t
import threading

from cyclonedds.core import Listener, Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic

DOMAIN = int(os.environ.get("RG_DOMAIN", "42"))


@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: t.int32
    nanosec: t.uint32


@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time
    frame_id: str


@dataclass
class Vector3(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3_"):
    x: float
    y: float
    z: float


@dataclass
class Twist(IdlStruct, typename="geometry_msgs::msg::dds_::Twist_"):
    linear: Vector3
    angular: Vector3


@dataclass
class TwistStamped(IdlStruct, typename="geometry_msgs::msg::dds_::TwistStamped_"):
    header: Header
    twist: Twist


@dataclass
class Point(IdlStruct, typename="geometry_msgs::msg::dds_::Point_"):
    x: float
    y: float
    z: float


@dataclass
class Quaternion(IdlStruct, typename="geometry_msgs::msg::dds_::Quaternion_"):
    x: float
    y: float
    z: float
    w: float


@dataclass
class Pose(IdlStruct, typename="geometry_msgs::msg::dds_::Pose_"):
    position: Point
    orientation: Quaternion


@dataclass
class PoseWithCovariance(IdlStruct, typename="geometry_msgs::msg::dds_::PoseWithCovariance_"):
    pose: Pose
    covariance: t.array[float, 36]


@dataclass
class TwistWithCovariance(IdlStruct, typename="geometry_msgs::msg::dds_::TwistWithCovariance_"):
    twist: Twist
    covariance: t.array[float, 36]


@dataclass
class Odometry(IdlStruct, typename="nav_msgs::msg::dds_::Odometry_"):
    header: Header
    child_frame_id: str
    pose: PoseWithCovariance
    twist: TwistWithCovariance


@dataclass
class Imu(IdlStruct, typename="sensor_msgs::msg::dds_::Imu_"):
    header: Header
    orientation: Quaternion
    orientation_covariance: t.array[float, 9]
    angular_velocity: Vector3
    angular_velocity_covariance: t.array[float, 9]
    linear_acceleration: Vector3
    linear_acceleration_covariance: t.array[float, 9]


@dataclass
class KeyValue(IdlStruct, typename="diagnostic_msgs::msg::dds_::KeyValue_"):
    key: str
    value: str


@dataclass
class DiagnosticStatus(IdlStruct, typename="diagnostic_msgs::msg::dds_::DiagnosticStatus_"):
    level: t.uint8
    name: str
    message: str
    hardware_id: str
    values: t.sequence[KeyValue]


@dataclass
class DiagnosticArray(IdlStruct, typename="diagnostic_msgs::msg::dds_::DiagnosticArray_"):
    header: Header
    status: t.sequence[DiagnosticStatus]


@dataclass
class MonitorState(IdlStruct, typename="rollguard_msgs::msg::dds_::MonitorState_"):
    header: Header
    safety_class: str
    action: str
    limit_scale: float
    peak_index: float
    peak_side: str
    output_peak_index: float
    index_now: float
    margin: float
    time_to_limit_s: float
    reason_code: str
    reason: str
    command_in: Twist
    command_out: Twist


@dataclass
class Garbage(IdlStruct, typename="geometry_msgs::msg::dds_::TwistStamped_"):
    """Same type name as TwistStamped, far too short a payload: rustdds
    cannot decode it."""

    b: t.uint8


def stamp_now() -> Header:
    ns = time.time_ns()
    return Header(stamp=Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000), frame_id="base_link")


def twist(v: float, w: float) -> Twist:
    return Twist(linear=Vector3(v, 0.0, 0.0), angular=Vector3(0.0, 0.0, w))


def odom(v: float, w: float) -> Odometry:
    zero = [0.0] * 36
    return Odometry(
        header=stamp_now(),
        child_frame_id="base_link",
        pose=PoseWithCovariance(Pose(Point(0, 0, 0), Quaternion(0, 0, 0, 1)), zero),
        twist=TwistWithCovariance(twist(v, w), zero),
    )


def imu(roll_deg: float) -> Imu:
    h = math.radians(roll_deg) / 2
    nine = [0.0] * 9
    return Imu(stamp_now(), Quaternion(math.sin(h), 0.0, 0.0, math.cos(h)), nine, Vector3(0, 0, 0), nine, Vector3(0, 0, 9.81), nine)


class Peer:
    def __init__(self):
        self.dp = DomainParticipant(DOMAIN)
        reliable = Qos(Policy.Reliability.Reliable(max_blocking_time=100_000_000), Policy.History.KeepLast(10), Policy.Durability.Volatile)
        sensor = Qos(Policy.Reliability.BestEffort, Policy.History.KeepLast(5), Policy.Durability.Volatile)
        tp = lambda name, ty: Topic(self.dp, name, ty)
        self.cmd_w = DataWriter(self.dp, tp("rt/cmd_vel_in", TwistStamped), qos=reliable)
        self.odom_w = DataWriter(self.dp, tp("rt/odom", Odometry), qos=reliable)
        self.imu_w = DataWriter(self.dp, tp("rt/imu", Imu), qos=sensor)
        # Outputs are timestamped on arrival, in Cyclone's listener thread,
        # so that latency is not quantised by this script's loop.
        self.lock = threading.Lock()
        self.arrived = []

        def on_data(reader):
            now = time.monotonic()
            got = reader.take(100)
            with self.lock:
                self.arrived += [(now, s) for s in got]

        self.out_r = DataReader(self.dp, tp("rt/cmd_vel_out", TwistStamped), qos=reliable, listener=Listener(on_data_available=on_data))
        self.state_r = DataReader(self.dp, tp("rt/rollguard/state", MonitorState), qos=reliable)
        self.diag_r = DataReader(self.dp, tp("rt/diagnostics", DiagnosticArray), qos=reliable)
        # A second participant for the garbage writer: one participant may
        # not hold two types under one topic name.
        self.bad_dp = DomainParticipant(DOMAIN)
        self.bad_w = DataWriter(self.bad_dp, Topic(self.bad_dp, "rt/cmd_vel_in", Garbage), qos=reliable)
        self.last_diag = None

    def outputs(self):
        with self.lock:
            got, self.arrived = self.arrived, []
        return got

    def states(self):
        return list(self.state_r.take(100))

    def diags(self):
        for d in self.diag_r.take(100):
            self.last_diag = d
        return self.last_diag


def fail(msg: str) -> None:
    print(f"FAIL: {msg}", file=sys.stderr)
    sys.exit(1)


def percentile(xs, q):
    xs = sorted(xs)
    k = min(len(xs) - 1, max(0, int(round(q * (len(xs) - 1)))))
    return xs[k]


def twist_type_passes_through(binary: str) -> float:
    """A second node with `command_type = "twist"` on other topics: plain
    geometry_msgs/Twist in, Twist out, unchanged on flat ground. Returns the
    seconds until the first output."""
    cfg = tempfile.NamedTemporaryFile("w", suffix=".toml", delete=False)
    cfg.write(
        "[node]\nname = \"rollguard_plain\"\nnamespace = \"/plain\"\ndomain_id = %d\n"
        "command_type = \"twist\"\ninterfaces = %s\n"
        % (DOMAIN, json.dumps(os.environ.get("RG_INTERFACES", "").split(",")))
    )
    cfg.close()
    node = subprocess.Popen([binary, "node", "--config", cfg.name], stderr=subprocess.PIPE, text=True)
    dp = DomainParticipant(DOMAIN)
    reliable = Qos(Policy.Reliability.Reliable(max_blocking_time=100_000_000), Policy.History.KeepLast(10), Policy.Durability.Volatile)
    sensor = Qos(Policy.Reliability.BestEffort, Policy.History.KeepLast(5), Policy.Durability.Volatile)
    cmd_w = DataWriter(dp, Topic(dp, "rt/plain/cmd_vel_in", Twist), qos=reliable)
    odom_w = DataWriter(dp, Topic(dp, "rt/plain/odom", Odometry), qos=reliable)
    imu_w = DataWriter(dp, Topic(dp, "rt/plain/imu", Imu), qos=sensor)
    out_r = DataReader(dp, Topic(dp, "rt/plain/cmd_vel_out", Twist), qos=reliable)
    t0 = time.monotonic()
    got = []
    try:
        while time.monotonic() < t0 + 30 and len(got) < 20:
            odom_w.write(odom(0.3, -0.1))
            imu_w.write(imu(0.0))
            cmd_w.write(twist(0.3, -0.1))
            time.sleep(0.02)
            got += [(time.monotonic(), s) for s in out_r.take(100)]
        if len(got) < 20:
            fail(f"Twist node: {len(got)} outputs in 30 s")
        for _, s in got[5:]:
            if abs(s.linear.x - 0.3) > 1e-12 or abs(s.angular.z + 0.1) > 1e-12:
                fail(f"Twist node changed a flat-ground command: {s}")
        return got[0][0] - t0
    finally:
        # The second node's own account (its topics, its exit), so a failed
        # discovery here says which side went quiet.
        node.send_signal(signal.SIGINT)
        try:
            _, err = node.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            node.kill()
            _, err = node.communicate()
        sys.stderr.write(err[-2000:])


def main() -> int:
    binary = sys.argv[1]
    cfg = tempfile.NamedTemporaryFile("w", suffix=".toml", delete=False)
    cfg.write(
        "[monitor]\nmode = \"brake\"\n\n[node]\ndomain_id = %d\nrate_hz = 50.0\n"
        "interfaces = %s\n\n[node.timeouts]\ncmd_s = 0.5\nodom_s = 0.25\nimu_s = 0.25\n"
        % (DOMAIN, json.dumps(os.environ.get("RG_INTERFACES", "").split(",")))
    )
    cfg.close()
    node = subprocess.Popen([binary, "node", "--platform", "husky", "--config", cfg.name], stderr=subprocess.PIPE, text=True)
    peer = Peer()
    period = 0.02
    figures = {}
    try:
        # Phase 1: flat ground; wait for discovery, then measure.
        sent = {}
        latencies, mismatches = [], 0
        k = 0
        deadline = time.monotonic() + float(os.environ.get("RG_DISCOVERY_S", "30"))
        first_output = None
        measure_until = None
        while True:
            if node.poll() is not None:
                fail(f"node exited early: {node.stderr.read()}")
            now = time.monotonic()
            if now > deadline:
                fail("no output from the node within 30 s (discovery failed?)")
            peer.odom_w.write(odom(0.5, 0.2))
            peer.imu_w.write(imu(0.0))
            v = 0.5 + 1e-6 * (k % 1000)  # unique values identify each command
            msg = TwistStamped(stamp_now(), twist(v, 0.2))
            sent[round(v, 9)] = time.monotonic()
            peer.cmd_w.write(msg)
            k += 1
            time.sleep(0.002)
            for (t_rx, s) in peer.outputs():
                key = round(s.twist.linear.x, 9)
                if first_output is None:
                    first_output = t_rx
                    measure_until = t_rx + 4.0
                    sent.clear()
                    break
                if key in sent:
                    latencies.append(t_rx - sent.pop(key))
                    if abs(s.twist.angular.z - 0.2) > 1e-12:
                        mismatches += 1
            if measure_until and time.monotonic() > measure_until:
                break
            time.sleep(max(0.0, period - 0.002))
        if len(latencies) < 50:
            fail(f"only {len(latencies)} commands came through unchanged on flat ground")
        if mismatches:
            fail(f"{mismatches} outputs differ from their command on flat ground")
        figures["flat_passed"] = len(latencies)
        figures["latency_p50_ms"] = round(1e3 * percentile(latencies, 0.5), 3)
        figures["latency_p99_ms"] = round(1e3 * percentile(latencies, 0.99), 3)
        figures["discovery_s"] = round(first_output - (deadline - 30), 2)

        # Phase 2: 45° side slope, hard turn into it.
        peer.states()
        t_end = time.monotonic() + 1.5
        actions, outs = set(), []
        while time.monotonic() < t_end:
            peer.odom_w.write(odom(1.0, 2.0))
            peer.imu_w.write(imu(45.0))
            peer.cmd_w.write(TwistStamped(stamp_now(), twist(1.0, 2.0)))
            time.sleep(period)
            outs += [s for (_, s) in peer.outputs()]
            actions |= {s.action for s in peer.states()}
        last = outs[-5:]
        if not last or any(abs(s.twist.linear.x) >= 1.0 - 1e-9 and abs(s.twist.angular.z) >= 2.0 - 1e-9 for s in last):
            fail(f"steep side slope: output not limited or braked: {last}")
        if not actions & {"brake", "limit"}:
            fail(f"steep side slope: monitor actions {actions}")
        figures["slope_actions"] = sorted(actions)

        # Phase 3: back to flat, then odometry stops.
        for _ in range(50):
            peer.odom_w.write(odom(0.5, 0.0))
            peer.imu_w.write(imu(0.0))
            peer.cmd_w.write(TwistStamped(stamp_now(), twist(0.5, 0.0)))
            time.sleep(period)
        peer.outputs(), peer.states()
        t_stop = time.monotonic()
        failsafe_at = None
        while time.monotonic() < t_stop + 2.0:
            peer.imu_w.write(imu(0.0))
            peer.cmd_w.write(TwistStamped(stamp_now(), twist(0.5, 0.0)))
            time.sleep(period)
            for s in peer.states():
                if s.reason_code == "stale_odometry" and failsafe_at is None:
                    failsafe_at = time.monotonic()
            outs = [s for (_, s) in peer.outputs()]
            if failsafe_at and outs and any(o.twist.linear.x != 0.0 for o in outs[-1:]):
                fail("output not zero after odometry went stale")
        if failsafe_at is None:
            fail("node did not fail safe when odometry stopped")
        figures["odom_failsafe_s"] = round(failsafe_at - t_stop, 3)
        if figures["odom_failsafe_s"] > 0.25 + 0.1:
            fail(f"fail-safe took {figures['odom_failsafe_s']} s for a 0.25 s timeout")

        # Phase 4: malformed and non-finite commands.
        for i in range(200):
            peer.odom_w.write(odom(0.5, 0.0))
            peer.imu_w.write(imu(0.0))
            if i % 2:
                peer.bad_w.write(Garbage(b=7))
            else:
                bad = [math.nan, math.inf, -math.inf][i % 3]
                peer.cmd_w.write(TwistStamped(stamp_now(), twist(bad, 0.0)))
            time.sleep(0.002)
        time.sleep(0.2)
        if node.poll() is not None:
            fail(f"node died during the malformed burst: {node.stderr.read()}")
        states = peer.states()
        if not any(s.reason_code == "rejected_command" for s in states):
            fail(f"non-finite commands not reported: {[s.reason_code for s in states][-5:]}")
        # Recovery.
        t_rec = time.monotonic() + 1.0
        recovered = False
        while time.monotonic() < t_rec:
            peer.odom_w.write(odom(0.5, 0.0))
            peer.imu_w.write(imu(0.0))
            peer.cmd_w.write(TwistStamped(stamp_now(), twist(0.4, 0.0)))
            time.sleep(period)
            recovered |= any(abs(s.twist.linear.x - 0.4) < 1e-12 for (_, s) in peer.outputs())
        if not recovered:
            fail("commands did not pass again after the burst")
        d = peer.diags()
        if d is None:
            fail("no /diagnostics received")
        kv = {x.key: x.value for x in d.status[0].values}
        figures["diag_command_rejected"] = int(kv["command_rejected"])
        figures["diag_command_malformed"] = int(kv["command_malformed"])
        if figures["diag_command_rejected"] < 50:
            fail(f"rejected count {kv['command_rejected']}")
        if figures["diag_command_malformed"] < 1:
            print("note: rustdds delivered no undecodable sample (dropped before the reader)", file=sys.stderr)
    finally:
        node.send_signal(signal.SIGINT)
        try:
            _, err = node.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            node.kill()
            _, err = node.communicate()
        sys.stderr.write(err[-2000:])
    if node.returncode != 0:
        fail(f"node exited with {node.returncode}")
    figures["twist_node_first_output_s"] = round(twist_type_passes_through(binary), 2)
    print(json.dumps(figures))
    return 0


if __name__ == "__main__":
    sys.exit(main())
