"""Interoperability, load and fault test of `rollguard node` against an
independent DDS implementation, Eclipse Cyclone DDS (its Python binding),
acting as the autonomy (cmd_vel_in) and the platform (odom, imu; reads
cmd_vel_out, /diagnostics and rollguard/state).

Run it through tests/node_interop.sh, which puts it in a private network
namespace. Usage: python3 node_interop.py ROLLGUARD_BINARY

The node under test is a Jackal (its own controller brakes a (0, 0) command
at 20 m/s², so the monitor's controlled stop is a visible ramp), brake mode,
50 Hz, timeouts 0.5 s (command) and 0.25 s (odometry, IMU). Checks, in order:
  1. flat ground: commands come out unchanged; input-to-output latency p50/p99;
  2. a 45° side slope with a hard turn: the output is braked or limited;
  3. a burst of malformed and non-finite commands: the node keeps running,
     counts them, stops the vehicle, and recovers on the next valid command;
  4. the IMU at 1 kHz for 5 s: the timer's tick rate holds, no input fault;
  5. a command flood, 10 kHz for 10 s from another process: the tick rate
     holds, odometry and IMU stay fresh, the output follows the command, and
     the first command after the flood is taken at once (no backlog);
  6. stamps that go backwards, repeat or jump ahead, on commands and
     odometry: such bursts change nothing (a late message, older than the
     timeout, included); a stream stuck on one stamp (in the past or in the
     future) fails safe within its timeout plus one tick, and recovers;
  7. publishers that vanish and return (the odometry and the command writers
     deleted and recreated, the IMU stream stopped and resumed): each fails
     safe within its timeout plus one tick with the controlled stop (the
     output falls monotonically to zero, no turn) and recovers;
  8. memory: the node's VmRSS grows by less than RSS_GROWTH_MAX_KB from the
     end of phase 5 to the end of a second, identical flood after phase 7
     (whose tick rate is checked as in phase 5);
  9. a second node in namespace /plain with `command_type = "twist"` passes
     plain geometry_msgs/Twist commands through unchanged;
 10. a third, /sim, with `use_sim_time`: it decides nothing before the first
     /clock (rosgraph_msgs/Clock), then judges inputs stamped in simulated
     time (1000 s, far from the system clock) as fresh, every state it
     publishes is stamped in simulated time, and a stream that stops goes
     stale after its timeout in simulated time (the clock runs at half
     real time, so 0.25 s of it is 0.5 s of the wall's);
 11. a fourth, /tfm, whose IMU is mounted upside down in `imu_0_link` with
     no mount in its config: it refuses the IMU (every state a fault) until
     one transient-local /tfm/tf_static message gives base_link -> plate ->
     imu_0_link, then reads level ground as level and passes commands
     unchanged.
The node's CPU use (user + system time of all its threads, from /proc) is
reported per load phase, with the time it spent in publish calls and its
longest loop pass (both from /diagnostics). A separate probe process sleeps
1 ms at a time and records every wake more than STALL_GAP_S late: where the
timer's rate misses in phases 4, 5 or 8 and the probe lost at least half as
much time in the same window, the machine stalled (a shared CI host), not
the node, and the phase is measured once more, with a note; a second such
miss, or a miss the probe did not see, fails. Tick rates come from the node's own counters in
/diagnostics (`timer_ticks` over the header stamps' span).
Prints one JSON line of figures at the end; exits non-zero on any failure.

The load phases write and read CDR bytes directly (struct packing, checked
against the binding's own serializer at start): the binding's serializer
takes about 150 µs a message on this machine, too slow for 10 kHz.
"""

import json
import math
import os
import signal
import struct
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass

import cyclonedds.idl.types as t
from cyclonedds.core import InstanceState, Listener, Policy, Qos, SampleState, ViewState
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.pub import DataWriter, ddspy_write
from cyclonedds.sub import DataReader, ddspy_take
from cyclonedds.topic import Topic

DOMAIN = int(os.environ.get("RG_DOMAIN", "42"))

# The node's settings (written into its config below); every bound the test
# asserts is derived from these.
RATE_HZ = 50.0
PERIOD_S = 1.0 / RATE_HZ
TIMEOUT_S = {"cmd": 0.5, "odom": 0.25, "imu": 0.25}
# Tick-rate tolerance: the timer's ticks per second of the node's own clock
# (header stamps of /diagnostics) must lie within ±2 % of RATE_HZ.
TICK_RATE_TOLERANCE = 0.02
# Scheduling slack on "timeout plus one tick": the node's poll wakes on a
# 1 ms grid and its thread may wait for a core on this shared 2-core machine.
SCHED_SLACK_S = 0.005
# Memory: the node's VmRSS may grow by at most this much, kB, from the end of
# the warm-up (phases 1-5: every kind of traffic seen once; under a 10 kHz
# flood rustdds's buffers grow for about 10 s, to about 20 MB in all, and
# then stay) to the end of a second, identical flood after phases 6 and 7.
# Measured: 2.0 MB (3.7 MB with one malloc arena). Inside rustdds/ros2-client
# VmRSS creeps for the node's first ~15 s and keeps 60-85 kB per remote writer
# deleted and recreated (80 recreations: +6.7 MB), which phase 7 does twice;
# queues that grew with the input would hold 100,000 flood samples (about
# 10 MB) and fail this.
RSS_GROWTH_MAX_KB = 4096
FLOOD_HZ = 10_000
FLOOD_S = 10.0
IMU_FAST_HZ = 1000
# The stall probe's threshold: a 1 ms sleep that returns more than 10 ms
# late (half a tick) means this process got no core for that long.
STALL_GAP_S = 0.010
FAULT_CODES = {"no_command", "no_odometry", "no_imu", "stale_command", "stale_odometry", "stale_imu", "rejected_command"}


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
class Transform(IdlStruct, typename="geometry_msgs::msg::dds_::Transform_"):
    translation: Vector3
    rotation: Quaternion


@dataclass
class TransformStamped(IdlStruct, typename="geometry_msgs::msg::dds_::TransformStamped_"):
    header: Header
    child_frame_id: str
    transform: Transform


@dataclass
class TFMessage(IdlStruct, typename="tf2_msgs::msg::dds_::TFMessage_"):
    transforms: t.sequence[TransformStamped]


@dataclass
class Clock(IdlStruct, typename="rosgraph_msgs::msg::dds_::Clock_"):
    clock: Time


@dataclass
class Garbage(IdlStruct, typename="geometry_msgs::msg::dds_::TwistStamped_"):
    """Same type name as TwistStamped, far too short a payload: rustdds
    cannot decode it."""

    b: t.uint8


def stamp_of(ns: int) -> Header:
    return Header(stamp=Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000), frame_id="base_link")


def stamp_now() -> Header:
    return stamp_of(time.time_ns())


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


# --- CDR by hand (XCDR1, little endian), for the load phases -------------

ENCAP_LE = b"\x00\x01\x00\x00"
FRAME = b"base_link\x00"


def _header(stamp_ns: int) -> bytes:
    # sec, nanosec, frame_id (length with its NUL, bytes): 22 bytes of body.
    return struct.pack("<iII", stamp_ns // 1_000_000_000, stamp_ns % 1_000_000_000, len(FRAME)) + FRAME


_TWIST_STAMPED = struct.Struct("<2x6d")  # pad 22 -> 24, then 6 doubles


def enc_twist_stamped(stamp_ns: int, v: float, w: float) -> bytes:
    return ENCAP_LE + _header(stamp_ns) + _TWIST_STAMPED.pack(v, 0.0, 0.0, 0.0, 0.0, w)


# after the header (22): child_frame_id at 24 (4 + 10 bytes, to 38), pad to
# 40, pose 7 doubles, 36, twist 6, 36.
_ODOM = struct.Struct("<2xI10s2x7d36d6d36d")
_ZERO36 = (0.0,) * 36


def enc_odometry(stamp_ns: int, v: float, w: float) -> bytes:
    return ENCAP_LE + _header(stamp_ns) + _ODOM.pack(len(FRAME), FRAME, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, *_ZERO36, v, 0.0, 0.0, 0.0, 0.0, w, *_ZERO36)


_IMU = struct.Struct("<2x4d9d3d9d3d9d")
_ZERO9 = (0.0,) * 9


def imu_quaternion(roll_deg: float, pitch_deg: float):
    """Roll about x, then pitch about y (positive pitch: nose down)."""
    r, p = math.radians(roll_deg) / 2, math.radians(pitch_deg) / 2
    cr, sr, cp, sp = math.cos(r), math.sin(r), math.cos(p), math.sin(p)
    return (sr * cp, cr * sp, -sr * sp, cr * cp)


def enc_imu(stamp_ns: int, roll_deg: float, pitch_deg: float = 0.0) -> bytes:
    q = imu_quaternion(roll_deg, pitch_deg)
    return ENCAP_LE + _header(stamp_ns) + _IMU.pack(*q, *_ZERO9, 0.0, 0.0, 0.0, *_ZERO9, 0.0, 0.0, 9.81, *_ZERO9)


class CdrReader:
    """Just enough of an XCDR1 little-endian reader for the node's outputs."""

    def __init__(self, data: bytes):
        if data[:2] != b"\x00\x01":
            raise ValueError(f"not little-endian CDR: {data[:4].hex()}")
        self.b, self.o = data, 4

    def _align(self, n):
        self.o += (-(self.o - 4)) % n

    def u32(self):
        self._align(4)
        (x,) = struct.unpack_from("<I", self.b, self.o)
        self.o += 4
        return x

    def i32(self):
        self._align(4)
        (x,) = struct.unpack_from("<i", self.b, self.o)
        self.o += 4
        return x

    def f64s(self, n):
        self._align(8)
        xs = struct.unpack_from("<%dd" % n, self.b, self.o)
        self.o += 8 * n
        return xs

    def string(self):
        n = self.u32()
        s = self.b[self.o : self.o + n - 1].decode()
        self.o += n
        return s

    def stamp_ns(self):
        sec = self.i32()
        nsec = self.u32()
        self.string()  # frame_id
        return sec * 1_000_000_000 + nsec


def dec_twist_stamped(data: bytes):
    r = CdrReader(data)
    stamp = r.stamp_ns()
    x = r.f64s(6)
    return stamp, x[0], x[5]


@dataclass
class State:
    """The fields of rollguard_msgs/MonitorState this test looks at."""

    rx: float  # arrival, time.monotonic()
    stamp_ns: int  # the node's tick time (system clock)
    safety_class: str
    action: str
    reason_code: str
    in_v: float
    in_w: float
    out_v: float
    out_w: float


def dec_state(rx: float, data: bytes) -> State:
    r = CdrReader(data)
    stamp = r.stamp_ns()
    cls = r.string()
    action = r.string()
    r.f64s(2)  # limit_scale, peak_index
    r.string()  # peak_side
    r.f64s(4)  # output_peak_index, index_now, margin, time_to_limit_s
    code = r.string()
    r.string()  # reason
    cin = r.f64s(6)
    cout = r.f64s(6)
    return State(rx, stamp, cls, action, code, cin[0], cin[5], cout[0], cout[5])


def self_check_cdr() -> None:
    """The hand encoders and decoders agree with the binding's serializer."""
    ns = 1_765_000_000_123_456_789
    h = stamp_of(ns)
    ts = TwistStamped(h, twist(0.7, -0.3))
    if enc_twist_stamped(ns, 0.7, -0.3) != ts.serialize():
        fail("hand-encoded TwistStamped differs from the binding's")
    o = Odometry(h, "base_link", PoseWithCovariance(Pose(Point(0, 0, 0), Quaternion(0, 0, 0, 1)), [0.0] * 36), TwistWithCovariance(twist(0.7, -0.3), [0.0] * 36))
    if enc_odometry(ns, 0.7, -0.3) != o.serialize():
        fail("hand-encoded Odometry differs from the binding's")
    q = imu_quaternion(3.0, 20.0)
    i = Imu(h, Quaternion(*q), [0.0] * 9, Vector3(0, 0, 0), [0.0] * 9, Vector3(0, 0, 9.81), [0.0] * 9)
    if enc_imu(ns, 3.0, 20.0) != i.serialize():
        fail("hand-encoded Imu differs from the binding's")
    if dec_twist_stamped(ts.serialize()) != (ns, 0.7, -0.3):
        fail("hand decoder of TwistStamped disagrees")
    ms = MonitorState(h, "safeable", "pass", 1.0, 0.1, "left", 0.2, 0.05, 0.7, 1.5, "safeable", "why", twist(0.5, 0.25), twist(0.4, 0.125))
    s = dec_state(0.0, ms.serialize())
    if (s.stamp_ns, s.safety_class, s.action, s.reason_code, s.in_v, s.in_w, s.out_v, s.out_w) != (ns, "safeable", "pass", "safeable", 0.5, 0.25, 0.4, 0.125):
        fail(f"hand decoder of MonitorState disagrees: {s}")


def write_raw(writer: DataWriter, data: bytes) -> None:
    ret = ddspy_write(writer._ref, data)
    if ret < 0:
        fail(f"write failed ({ret}) on {writer}")


def delete_entity(e) -> None:
    """Deletes a Cyclone entity now (the binding deletes on garbage collection)."""
    e.__del__()


TAKE_ANY = SampleState.Any | ViewState.Any | InstanceState.Any


def reliable_qos():
    return Qos(Policy.Reliability.Reliable(max_blocking_time=100_000_000), Policy.History.KeepLast(10), Policy.Durability.Volatile)


def sensor_qos():
    return Qos(Policy.Reliability.BestEffort, Policy.History.KeepLast(5), Policy.Durability.Volatile)


class Peer:
    def __init__(self):
        self.dp = DomainParticipant(DOMAIN)
        self.topics = {
            "cmd": Topic(self.dp, "rt/cmd_vel_in", TwistStamped),
            "odom": Topic(self.dp, "rt/odom", Odometry),
            "imu": Topic(self.dp, "rt/imu", Imu),
        }
        self.qos = {"cmd": reliable_qos(), "odom": reliable_qos(), "imu": sensor_qos()}
        self.writers = {k: DataWriter(self.dp, self.topics[k], qos=self.qos[k]) for k in self.topics}
        # Every output and state is recorded with its arrival time, in
        # Cyclone's listener threads, so latency is not quantised by this
        # script's loops.
        self.lock = threading.Lock()
        self.outs = []  # (rx monotonic, stamp_ns, v, w)
        self.states_log = []  # State
        self.diag_log = []  # (rx, stamp_ns, {key: value})

        def on_out(reader):
            if reader is None:
                return  # being deleted
            now = time.monotonic()
            got = [dec_twist_stamped(d) for (d, info) in ddspy_take(reader._ref, TAKE_ANY, 256) if info.valid_data]
            with self.lock:
                self.outs += [(now, *g) for g in got]

        def on_state(reader):
            if reader is None:
                return  # being deleted
            now = time.monotonic()
            got = [dec_state(now, d) for (d, info) in ddspy_take(reader._ref, TAKE_ANY, 256) if info.valid_data]
            with self.lock:
                self.states_log += got

        def on_diag(reader):
            if reader is None:
                return  # being deleted
            now = time.monotonic()
            got = reader.take(100)
            with self.lock:
                for d in got:
                    if not isinstance(d, DiagnosticArray) or not d.status:
                        continue  # a writer's dispose or unregister
                    kv = {x.key: x.value for x in d.status[0].values}
                    self.diag_log.append((now, d.header.stamp.sec * 1_000_000_000 + d.header.stamp.nanosec, kv))

        self.out_r = DataReader(self.dp, Topic(self.dp, "rt/cmd_vel_out", TwistStamped), qos=reliable_qos(), listener=Listener(on_data_available=on_out))
        self.state_r = DataReader(self.dp, Topic(self.dp, "rt/rollguard/state", MonitorState), qos=reliable_qos(), listener=Listener(on_data_available=on_state))
        self.diag_r = DataReader(self.dp, Topic(self.dp, "rt/diagnostics", DiagnosticArray), qos=reliable_qos(), listener=Listener(on_data_available=on_diag))
        # A second participant for the garbage writer: one participant may
        # not hold two types under one topic name.
        self.bad_dp = DomainParticipant(DOMAIN)
        self.bad_w = DataWriter(self.bad_dp, Topic(self.bad_dp, "rt/cmd_vel_in", Garbage), qos=reliable_qos())
        self.out_mark = 0

    def outputs(self):
        """Outputs since the last call, as (rx, v, w)."""
        with self.lock:
            got = self.outs[self.out_mark :]
            self.out_mark = len(self.outs)
        return [(rx, v, w) for (rx, _, v, w) in got]

    def states_since(self, t_mono: float):
        with self.lock:
            return [s for s in self.states_log if s.rx >= t_mono]

    def diags_since(self, t_mono: float):
        with self.lock:
            return [d for d in self.diag_log if d[0] >= t_mono]

    def last_diag(self):
        with self.lock:
            return self.diag_log[-1][2] if self.diag_log else None

    def recreate(self, name: str) -> None:
        """Deletes a writer (its readers see the publisher vanish) and makes
        a new one on the same topic."""
        delete_entity(self.writers[name])
        self.writers[name] = None
        time.sleep(0.05)
        self.writers[name] = DataWriter(self.dp, self.topics[name], qos=self.qos[name])


class Feeder(threading.Thread):
    """Publishes odometry, IMU and commands at their rates from one thread,
    paced on the monotonic clock (catching up after a stall, never more than
    0.1 s of backlog). A stream is off while its value is None; `stamp`
    maps a stream's send time (ns, system clock) to the header stamp it
    carries."""

    def __init__(self, peer: Peer):
        super().__init__(daemon=True)
        self.peer = peer
        self.lock = threading.Lock()
        self.value = {"odom": None, "imu": None, "cmd": None}
        self.rate = {"odom": RATE_HZ, "imu": RATE_HZ, "cmd": RATE_HZ}
        self.stamp = {"odom": None, "imu": None, "cmd": None}
        self.repeat = {"odom": 1, "imu": 1, "cmd": 1}
        self.next_due = {k: 0.0 for k in self.value}
        self.sent = {k: 0 for k in self.value}
        self.last_sent_ns = {k: None for k in self.value}  # send time of the last message
        self.first_sent_ns = {k: None for k in self.value}  # send time of the first after (re)starting
        self.stopped = False

    def set(self, name, value, rate=None, stamp=None, repeat=1):
        with self.lock:
            was = self.value[name]
            self.value[name] = value
            self.rate[name] = rate or RATE_HZ
            self.stamp[name] = stamp
            self.repeat[name] = repeat
            if was is None and value is not None:
                self.next_due[name] = time.monotonic()
            self.first_sent_ns[name] = None

    def run(self):
        enc = {"odom": lambda s, x: enc_odometry(s, *x), "imu": lambda s, x: enc_imu(s, *x), "cmd": lambda s, x: enc_twist_stamped(s, *x)}
        while not self.stopped:
            now = time.monotonic()
            wake = now + 0.005
            with self.lock:
                for k, value in self.value.items():
                    w = self.peer.writers[k]
                    if value is None or w is None:
                        continue
                    if self.next_due[k] < now - 0.1:
                        self.next_due[k] = now
                    while self.next_due[k] <= now:
                        ns = time.time_ns()
                        stamp = self.stamp[k](ns) if self.stamp[k] else ns
                        data = enc[k](stamp, value)
                        for _ in range(self.repeat[k]):
                            write_raw(w, data)
                        self.sent[k] += 1
                        self.last_sent_ns[k] = ns
                        if self.first_sent_ns[k] is None:
                            self.first_sent_ns[k] = ns
                        self.next_due[k] += 1.0 / self.rate[k]
                    wake = min(wake, self.next_due[k])
            time.sleep(max(0.0, wake - time.monotonic()))

    def platform(self, v, w, roll=0.0, pitch=0.0, cmd=None):
        """Odometry (v, w), IMU level (or rolled/pitched), command (default
        (v, w)), all at the node's rate with true stamps."""
        self.set("odom", (v, w))
        self.set("imu", (roll, pitch))
        self.set("cmd", cmd if cmd is not None else (v, w))


class Sampler(threading.Thread):
    """The node's VmRSS (kB) and CPU time (s, user + system, all threads)
    every 0.1 s, from /proc."""

    def __init__(self, pid: int):
        super().__init__(daemon=True)
        self.pid = pid
        self.samples = []  # (mono, rss_kb, cpu_s)
        self.lock = threading.Lock()
        self.stopped = False
        self.tck = os.sysconf("SC_CLK_TCK")

    def sample(self):
        try:
            with open(f"/proc/{self.pid}/status") as f:
                rss = next(int(line.split()[1]) for line in f if line.startswith("VmRSS:"))
            with open(f"/proc/{self.pid}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
            cpu = (int(fields[11]) + int(fields[12])) / self.tck
        except (OSError, StopIteration, ValueError, IndexError):
            return None
        s = (time.monotonic(), rss, cpu)
        with self.lock:
            self.samples.append(s)
        return s

    def run(self):
        while not self.stopped:
            self.sample()
            time.sleep(0.1)

    def cpu_percent(self, t0, t1):
        with self.lock:
            xs = [s for s in self.samples if t0 <= s[0] <= t1]
        if len(xs) < 2:
            return None
        return round(100.0 * (xs[-1][2] - xs[0][2]) / (xs[-1][0] - xs[0][0]), 1)

    def rss_between(self, t0, t1):
        with self.lock:
            return [s[1] for s in self.samples if t0 <= s[0] <= t1]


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


def tick_rates(diags):
    """Timer and total tick rates, Hz, and missed ticks, between the first
    and the last /diagnostics message of a window (the node's own clock)."""
    if len(diags) < 2:
        fail(f"only {len(diags)} /diagnostics messages in a measuring window")
    (_, s0, a), (_, s1, b) = diags[0], diags[-1]
    dt = (s1 - s0) * 1e-9
    if dt < 1.0:
        fail(f"/diagnostics span only {dt:.2f} s of a measuring window")
    d = lambda k: int(b[k]) - int(a[k])
    return d("timer_ticks") / dt, d("ticks") / dt, d("missed_ticks"), dt


class MachineStalled(Exception):
    """A tick-rate miss that the stall probe saw too."""


def check_tick_rate(name, diags, figures, probe, t0, t1):
    """The timer's rate over a window [t0, t1] (monotonic) must hold.
    Raises MachineStalled where it misses and the probe process lost at
    least half as much time in the window; fails on any other miss."""
    timer_hz, all_hz, missed, span = tick_rates(diags)
    figures[f"{name}_timer_hz"] = round(timer_hz, 2)
    figures[f"{name}_ticks_hz"] = round(all_hz, 1)
    figures[f"{name}_missed_ticks"] = missed
    a, b = diags[0][2], diags[-1][2]
    publish_ms_per_s = (int(b["publish_us"]) - int(a["publish_us"])) * 1e-3 / span
    longest_pass_ms = max(int(d[2]["longest_pass_us"]) for d in diags[1:]) * 1e-3
    stalls = probe.stalls(t0, t1)
    figures[f"{name}_publish_ms_per_s"] = round(publish_ms_per_s, 2)
    figures[f"{name}_longest_pass_ms"] = round(longest_pass_ms, 1)
    figures[f"{name}_machine_stalled_s"] = round(stalls["stalled_s"], 3)
    if abs(timer_hz - RATE_HZ) <= TICK_RATE_TOLERANCE * RATE_HZ:
        return
    lost_s = max(0.0, RATE_HZ - timer_hz) * span / RATE_HZ
    msg = (
        f"{name}: the timer ticked at {timer_hz:.2f} Hz over {span:.1f} s, not {RATE_HZ} Hz ± {100 * TICK_RATE_TOLERANCE:.0f} % "
        f"({lost_s:.2f} s of ticks lost; the node spent {publish_ms_per_s:.1f} ms/s in publish calls, its longest loop pass "
        f"{longest_pass_ms:.1f} ms; the stall probe lost {stalls['stalled_s']:.2f} s in {stalls['count']} stalls, the longest "
        f"{1e3 * stalls['longest_s']:.0f} ms)"
    )
    if lost_s > 0.0 and stalls["stalled_s"] >= 0.5 * lost_s:
        raise MachineStalled(msg)
    fail(msg)


def measured_twice_if_the_machine_stalled(name, phase):
    """Runs `phase`; where its tick rate missed because the machine
    stalled (MachineStalled), notes it and runs it once more."""
    try:
        return phase()
    except MachineStalled as first:
        print(f"note: {first}: the machine stalled, not the node; measuring {name} once more", file=sys.stderr)
        FIGURES[f"{name}_remeasured"] = True
        try:
            return phase()
        except MachineStalled as second:
            fail(f"{second}, and the first time too")


class StallProbe:
    """A separate process (no GIL shared with this one) that sleeps 1 ms
    at a time and records every wake more than STALL_GAP_S late, on the
    system-wide monotonic clock."""

    def __init__(self):
        self.proc = subprocess.Popen([sys.executable, __file__, "--stall-probe"], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)

    def stalls(self, t0, t1):
        self.proc.stdin.write(f"{t0} {t1}\n")
        self.proc.stdin.flush()
        line = self.proc.stdout.readline()
        try:
            return json.loads(line)
        except ValueError:
            fail(f"stall probe: {line!r}")

    def close(self):
        if self.proc.poll() is None:
            self.proc.kill()


def stall_probe_main() -> int:
    """`--stall-probe`: for every line `t0 t1` on stdin, prints the time
    lost to stalls within [t0, t1] (s), their count and the longest (s)."""
    gaps = []
    lock = threading.Lock()

    def sleeper():
        prev = time.monotonic()
        while True:
            time.sleep(0.001)
            now = time.monotonic()
            if now - prev > 0.001 + STALL_GAP_S:
                with lock:
                    gaps.append((prev + 0.001, now))
            prev = now

    threading.Thread(target=sleeper, daemon=True).start()
    for line in sys.stdin:
        t0, t1 = (float(x) for x in line.split())
        with lock:
            inside = [(max(a, t0), min(b, t1)) for (a, b) in gaps if b > t0 and a < t1]
        lost = [b - a for (a, b) in inside]
        print(json.dumps({"stalled_s": sum(lost), "count": len(lost), "longest_s": max(lost, default=0.0)}), flush=True)
    return 0


def faults_in(states):
    return sorted({s.reason_code for s in states if s.reason_code in FAULT_CODES})


def wait_for_pass(peer, v, w, within_s, what):
    """Waits until the node outputs (v, w) with no input fault; returns the
    seconds it took."""
    t0 = time.monotonic()
    while time.monotonic() < t0 + within_s:
        time.sleep(0.02)
        for s in peer.states_since(t0):
            if s.reason_code not in FAULT_CODES and abs(s.out_v - v) < 1e-9 and abs(s.out_w - w) < 1e-9:
                return s.rx - t0
    states = peer.states_since(t0)
    fail(f"{what}: no output ({v}, {w}) within {within_s} s; last states {[(s.reason_code, round(s.out_v, 3), round(s.out_w, 3)) for s in states[-5:]]}")


def check_failsafe(peer, code, t_last_ns, timeout_s, t_watch, ramp=True):
    """The first state with `code` after the stream's last message (send time
    t_last_ns, system clock): within (timeout, timeout + one tick + slack];
    from there the output falls monotonically to zero with no turn. Returns
    (seconds to fail-safe, seconds from there to a standstill)."""
    states = peer.states_since(t_watch)
    idx = next((i for i, s in enumerate(states) if s.reason_code == code), None)
    if idx is None:
        fail(f"{code}: no such state after the stream stopped; saw {sorted({s.reason_code for s in states})}")
    first = states[idx]
    dt = (first.stamp_ns - t_last_ns) * 1e-9
    if not (timeout_s - 0.001 <= dt <= timeout_s + PERIOD_S + SCHED_SLACK_S):
        fail(f"{code}: fail-safe {dt:.4f} s after the last message, timeout {timeout_s} s (+ one tick {PERIOD_S} s + slack {SCHED_SLACK_S} s)")
    early = [s for s in states[:idx] if s.reason_code in FAULT_CODES]
    if early:
        fail(f"{code}: other faults before it: {faults_in(early)}")
    before = states[idx - 1].out_v if idx > 0 else None
    run = [s for s in states[idx:] if s.reason_code == code]
    vs = [s.out_v for s in run]
    if any(s.out_w != 0.0 for s in run):
        fail(f"{code}: the fail-safe output turns: w = {[s.out_w for s in run if s.out_w != 0.0][:5]}")
    if any(b > a + 1e-12 for a, b in zip(vs, vs[1:])):
        fail(f"{code}: the fail-safe output is not monotone: {[round(v, 4) for v in vs[:40]]}")
    if 0.0 not in vs:
        fail(f"{code}: the fail-safe output never reached zero: {[round(v, 4) for v in vs[-10:]]}")
    if ramp and before is not None and before > 0.5 and vs[0] == 0.0:
        fail(f"{code}: the fail-safe jumped from {before} m/s to 0 (expected the controlled stop's ramp)")
    stop_s = (run[vs.index(0.0)].stamp_ns - first.stamp_ns) * 1e-9
    return dt, stop_s, vs


def start_node(binary, platform, cfg_text, name):
    cfg = tempfile.NamedTemporaryFile("w", suffix=".toml", delete=False)
    cfg.write(cfg_text)
    cfg.close()
    return subprocess.Popen([binary, "node", "--platform", platform, "--config", cfg.name], stderr=subprocess.PIPE, text=True)


def stop_node(node):
    node.send_signal(signal.SIGINT)
    try:
        _, err = node.communicate(timeout=10)
    except subprocess.TimeoutExpired:
        node.kill()
        _, err = node.communicate()
    sys.stderr.write(err[-2000:])
    return node.returncode


def twist_type_passes_through(binary: str) -> float:
    """A second node with `command_type = "twist"` on other topics: plain
    geometry_msgs/Twist in, Twist out, unchanged on flat ground. Returns the
    seconds until the first unchanged output.

    Until the node has discovered all three of this participant's writers it
    outputs stops (no_command, no_odometry, no_imu), and the writers are
    discovered in no fixed order; the check starts at the first output equal
    to the command (it used to skip a fixed five outputs, which failed
    whenever the command writer was discovered more than five ticks after
    the output reader)."""
    node = start_node(
        binary,
        "husky",
        "[node]\nname = \"rollguard_plain\"\nnamespace = \"/plain\"\ndomain_id = %d\n"
        "command_type = \"twist\"\ninterfaces = %s\n" % (DOMAIN, json.dumps(os.environ.get("RG_INTERFACES", "").split(","))),
        "plain",
    )
    dp = DomainParticipant(DOMAIN)
    cmd_w = DataWriter(dp, Topic(dp, "rt/plain/cmd_vel_in", Twist), qos=reliable_qos())
    odom_w = DataWriter(dp, Topic(dp, "rt/plain/odom", Odometry), qos=reliable_qos())
    imu_w = DataWriter(dp, Topic(dp, "rt/plain/imu", Imu), qos=sensor_qos())
    out_r = DataReader(dp, Topic(dp, "rt/plain/cmd_vel_out", Twist), qos=reliable_qos())
    t0 = time.monotonic()
    got, first = [], None
    try:
        while time.monotonic() < t0 + 30 and len(got) < 20:
            odom_w.write(odom(0.3, -0.1))
            imu_w.write(imu(0.0))
            cmd_w.write(twist(0.3, -0.1))
            time.sleep(0.02)
            for s in out_r.take(100):
                same = abs(s.linear.x - 0.3) <= 1e-12 and abs(s.angular.z + 0.1) <= 1e-12
                if first is None and same:
                    first = time.monotonic()
                if first is not None:
                    if not same:
                        fail(f"Twist node changed a flat-ground command: {s}")
                    got.append(s)
        if len(got) < 20:
            fail(
                f"Twist node: {len(got)} unchanged outputs in 30 s (matched: cmd_vel_in readers {len(cmd_w.get_matched_subscriptions())}, "
                f"odom readers {len(odom_w.get_matched_subscriptions())}, imu readers {len(imu_w.get_matched_subscriptions())}, "
                f"cmd_vel_out writers {len(out_r.get_matched_publications())})"
            )
        return first - t0
    finally:
        # The second node's own account (its topics, its exit), so a failed
        # discovery here says which side went quiet.
        stop_node(node)


def sim_time_node(binary: str, figures) -> None:
    """10. use_sim_time: time is the simulator's, inputs age in it."""
    node = start_node(
        binary,
        "husky",
        "[node]\nname = \"rollguard_sim\"\nnamespace = \"/sim\"\ndomain_id = %d\n"
        "use_sim_time = true\ninterfaces = %s\n\n[node.timeouts]\nodom_s = 0.25\n"
        % (DOMAIN, json.dumps(os.environ.get("RG_INTERFACES", "").split(","))),
        "sim",
    )
    dp = DomainParticipant(DOMAIN)
    clock_w = DataWriter(dp, Topic(dp, "rt/clock", Clock), qos=reliable_qos())
    cmd_w = DataWriter(dp, Topic(dp, "rt/sim/cmd_vel_in", TwistStamped), qos=reliable_qos())
    odom_w = DataWriter(dp, Topic(dp, "rt/sim/odom", Odometry), qos=reliable_qos())
    imu_w = DataWriter(dp, Topic(dp, "rt/sim/imu", Imu), qos=sensor_qos())
    out_r = DataReader(dp, Topic(dp, "rt/sim/cmd_vel_out", TwistStamped), qos=reliable_qos())
    state_r = DataReader(dp, Topic(dp, "rt/sim/rollguard/state", MonitorState), qos=reliable_qos())
    sim = {"ns": 1000 * 1_000_000_000}
    states = []

    def send(clock=True, odom_on=True):
        if clock:
            sim["ns"] += 5_000_000  # 5 ms of simulated time per 10 ms: half real time
            clock_w.write(Clock(stamp_of(sim["ns"]).stamp))
        h = stamp_of(sim["ns"])
        cmd_w.write(TwistStamped(h, twist(0.3, -0.1)))
        if odom_on:
            o = odom(0.3, -0.1)
            o.header = h
            odom_w.write(o)
        m = imu(0.0)
        m.header = h
        imu_w.write(m)
        time.sleep(0.01)
        states.extend(state_r.take(100))

    try:
        # No /clock yet: inputs flow, nothing may be decided.
        t0 = time.monotonic()
        while time.monotonic() < t0 + 3.0:
            send(clock=False)
        if states or out_r.take(100):
            fail(f"sim time: the node decided before any /clock: {len(states)} states")
        got = []
        t0 = time.monotonic()
        while time.monotonic() < t0 + 30 and len(got) < 20:
            send()
            for o in out_r.take(100):
                if abs(o.twist.linear.x - 0.3) <= 1e-12 and abs(o.twist.angular.z + 0.1) <= 1e-12:
                    got.append(o)
        if len(got) < 20:
            fail(f"sim time: {len(got)} unchanged outputs in 30 s; last states {[s.reason_code for s in states[-5:]]}")
        figures["sim_time_first_pass_s"] = round(time.monotonic() - t0, 2)
        last_odom_ns = sim["ns"]
        mark = len(states)
        t0 = time.monotonic()
        while time.monotonic() < t0 + 1.5:
            send(odom_on=False)
        stale = next((s for s in states[mark:] if s.reason_code == "stale_odometry"), None)
        if stale is None:
            fail(f"sim time: odometry stopped, no stale_odometry; saw {sorted({s.reason_code for s in states[mark:]})}")
        dt = (stale.header.stamp.sec * 1_000_000_000 + stale.header.stamp.nanosec - last_odom_ns) * 1e-9
        figures["sim_time_stale_odometry_after_s"] = round(dt, 4)
        # Its timeout in simulated time, plus one tick (10 ms of simulated
        # time at half real time), the clock's 5 ms step and slack.
        if not (0.249 <= dt <= 0.25 + 0.010 + 0.005 + SCHED_SLACK_S):
            fail(f"sim time: stale_odometry {dt:.4f} s of simulated time after the last odometry (timeout 0.25 s)")
        wall = [s for s in states if not (1000 <= s.header.stamp.sec < 2000)]
        if wall:
            fail(f"sim time: {len(wall)} states stamped outside simulated time, e.g. {wall[0].header.stamp}")
    finally:
        code = stop_node(node)
    if code != 0:
        fail(f"sim-time node exited with {code}")


def imu_mount_from_tf_static(binary: str, figures) -> None:
    """11. The IMU mount from a latched tf_static."""
    dp = DomainParticipant(DOMAIN)
    latched = Qos(Policy.Reliability.Reliable(max_blocking_time=100_000_000), Policy.Durability.TransientLocal, Policy.History.KeepLast(1))
    tf_w = DataWriter(dp, Topic(dp, "rt/tfm/tf_static", TFMessage), qos=latched)
    # base_link -> plate: yaw 90 deg; plate -> imu_0_link: roll 180 deg, so
    # the IMU is upside down (and turned) on the body.
    h = math.sqrt(0.5)
    plate = TransformStamped(stamp_now(), "plate", Transform(Vector3(0, 0, 0.3), Quaternion(0, 0, h, h)))
    plate.header.frame_id = "base_link"
    sensor = TransformStamped(stamp_now(), "imu_0_link", Transform(Vector3(0, 0, 0.05), Quaternion(1, 0, 0, 0)))
    sensor.header.frame_id = "plate"
    cmd_w = DataWriter(dp, Topic(dp, "rt/tfm/cmd_vel_in", TwistStamped), qos=reliable_qos())
    odom_w = DataWriter(dp, Topic(dp, "rt/tfm/odom", Odometry), qos=reliable_qos())
    imu_w = DataWriter(dp, Topic(dp, "rt/tfm/imu", Imu), qos=sensor_qos())
    out_r = DataReader(dp, Topic(dp, "rt/tfm/cmd_vel_out", TwistStamped), qos=reliable_qos())
    state_r = DataReader(dp, Topic(dp, "rt/tfm/rollguard/state", MonitorState), qos=reliable_qos())

    def send():
        cmd_w.write(TwistStamped(stamp_now(), twist(0.3, 0.0)))
        odom_w.write(odom(0.3, 0.0))
        # Level ground, seen by the upside-down IMU: its orientation is the
        # mount's (yaw 90 then roll 180 = (x, y, z, w) (h, h, 0, 0)), and it
        # feels gravity's +g along its own -z.
        nine = [0.0] * 9
        imu_w.write(Imu(stamp_now(), Quaternion(h, h, 0.0, 0.0), nine, Vector3(0, 0, 0), nine, Vector3(0, 0, -9.81), nine))
        time.sleep(0.02)

    node = start_node(
        binary,
        "husky",
        "[node]\nname = \"rollguard_tfm\"\nnamespace = \"/tfm\"\ndomain_id = %d\ninterfaces = %s\n\n[node.imu]\nframe_id = \"imu_0_link\"\n"
        % (DOMAIN, json.dumps(os.environ.get("RG_INTERFACES", "").split(","))),
        "tfm",
    )
    try:
        # Refused while the mount is unknown: every state is a fault.
        states = []
        t0 = time.monotonic()
        while time.monotonic() < t0 + 4.0:
            send()
            states.extend(state_r.take(100))
        if not states:
            fail("tf_static: no states from the node")
        if any(s.reason_code not in FAULT_CODES for s in states):
            fail(f"tf_static: the node judged an IMU of unknown mount: {sorted({s.reason_code for s in states})}")
        tf_w.write(TFMessage([plate, sensor]))
        t0 = time.monotonic()
        got = 0
        while time.monotonic() < t0 + 20 and got < 20:
            send()
            for o in out_r.take(100):
                if abs(o.twist.linear.x - 0.3) <= 1e-12 and o.twist.angular.z == 0.0:
                    got += 1
            late = [s for s in state_r.take(100) if s.reason_code not in FAULT_CODES]
            if any(s.index_now > 0.3 for s in late):
                fail(f"tf_static: level ground read as tilted: index {max(s.index_now for s in late):.3f}")
        if got < 20:
            fail(f"tf_static: {got} unchanged outputs in 20 s after the mount was published")
        figures["tf_static_mount_pass_s"] = round(time.monotonic() - t0, 2)
    finally:
        code = stop_node(node)
    if code != 0:
        fail(f"tf_static node exited with {code}")


def flood_main(rate_hz: float, seconds: float) -> int:
    """`--flood`: another process (another autonomy) floods cmd_vel_in with
    TwistStamped (1.0, 0.2), stamped with the send time. Prints `ready` once
    the node's reader is matched; then for every `go` on stdin floods for
    `seconds` and prints one JSON line (messages sent, the rate achieved);
    anything else ends it."""
    dp = DomainParticipant(DOMAIN)
    w = DataWriter(dp, Topic(dp, "rt/cmd_vel_in", TwistStamped), qos=reliable_qos())
    deadline = time.monotonic() + 60
    while not w.get_matched_subscriptions():
        if time.monotonic() > deadline:
            print("no reader", flush=True)
            return 1
        time.sleep(0.05)
    print("ready", flush=True)
    ref = w._ref
    while sys.stdin.readline().strip() == "go":
        n, t0 = 0, time.monotonic()
        while True:
            el = time.monotonic() - t0
            if el >= seconds:
                break
            target = int(el * rate_hz)
            while n < target:
                ns = time.time_ns()
                if ddspy_write(ref, enc_twist_stamped(ns, 1.0, 0.2)) < 0:
                    print("write failed", flush=True)
                    return 1
                n += 1
            time.sleep(0.0002)
        el = time.monotonic() - t0
        print(json.dumps({"sent": n, "rate_hz": n / el}), flush=True)
    return 0


def phase_flat(node, peer, figures):
    """1. Flat ground; wait for discovery, then measure latency."""
    sent = {}
    latencies, mismatches = [], 0
    k = 0
    t_start = time.monotonic()
    deadline = t_start + float(os.environ.get("RG_DISCOVERY_S", "30"))
    first_output = None
    measure_until = None
    while True:
        if node.poll() is not None:
            fail(f"node exited early: {node.stderr.read()}")
        now = time.monotonic()
        if now > deadline:
            fail("no output from the node within 30 s (discovery failed?)")
        write_raw(peer.writers["odom"], enc_odometry(time.time_ns(), 0.5, 0.2))
        write_raw(peer.writers["imu"], enc_imu(time.time_ns(), 0.0))
        v = 0.5 + 1e-6 * (k % 1000)  # unique values identify each command
        sent[round(v, 9)] = time.monotonic()
        write_raw(peer.writers["cmd"], enc_twist_stamped(time.time_ns(), v, 0.2))
        k += 1
        time.sleep(0.002)
        for t_rx, v_out, w_out in peer.outputs():
            key = round(v_out, 9)
            if first_output is None:
                first_output = t_rx
                measure_until = t_rx + 4.0
                sent.clear()
                break
            if key in sent:
                latencies.append(t_rx - sent.pop(key))
                if abs(w_out - 0.2) > 1e-12:
                    mismatches += 1
        if measure_until and time.monotonic() > measure_until:
            break
        time.sleep(max(0.0, PERIOD_S - 0.002))
    if len(latencies) < 50:
        fail(f"only {len(latencies)} commands came through unchanged on flat ground")
    if mismatches:
        fail(f"{mismatches} outputs differ from their command on flat ground")
    figures["flat_passed"] = len(latencies)
    figures["latency_p50_ms"] = round(1e3 * percentile(latencies, 0.5), 3)
    figures["latency_p99_ms"] = round(1e3 * percentile(latencies, 0.99), 3)
    figures["discovery_s"] = round(first_output - t_start, 2)


def phase_slope(peer, feeder, figures):
    """2. A 45° side slope, a hard turn into it."""
    feeder.platform(1.0, 2.0, roll=45.0)
    t0 = time.monotonic()
    time.sleep(1.5)
    states = peer.states_since(t0)
    last = [s for s in states if s.in_v == 1.0][-5:]
    if not last or any(abs(s.out_v) >= 1.0 - 1e-9 and abs(s.out_w) >= 2.0 - 1e-9 for s in last):
        fail(f"steep side slope: output not limited or braked: {[(s.out_v, s.out_w) for s in last]}")
    actions = {s.action for s in states}
    if not actions & {"brake", "limit"}:
        fail(f"steep side slope: monitor actions {actions}")
    figures["slope_actions"] = sorted(actions)
    feeder.platform(0.5, 0.0)
    time.sleep(0.5)


def phase_malformed(node, peer, feeder, figures):
    """3. Malformed and non-finite commands, then recovery."""
    feeder.set("cmd", None)
    time.sleep(0.05)
    for i in range(200):
        if i % 2:
            peer.bad_w.write(Garbage(b=7))
        else:
            bad = [math.nan, math.inf, -math.inf][i % 3]
            write_raw(peer.writers["cmd"], enc_twist_stamped(time.time_ns(), bad, 0.0))
        time.sleep(0.002)
    t0 = time.monotonic()
    time.sleep(0.2)
    if node.poll() is not None:
        fail(f"node died during the malformed burst: {node.stderr.read()}")
    states = peer.states_since(t0 - 0.6)
    if not any(s.reason_code == "rejected_command" for s in states):
        fail(f"non-finite commands not reported: {[s.reason_code for s in states][-5:]}")
    feeder.set("cmd", (0.4, 0.0))
    wait_for_pass(peer, 0.4, 0.0, 1.0, "after the malformed burst")
    time.sleep(1.1)  # a /diagnostics message after the burst
    kv = peer.last_diag()
    if kv is None:
        fail("no /diagnostics received")
    figures["diag_command_rejected"] = int(kv["command_rejected"])
    figures["diag_command_malformed"] = int(kv["command_malformed"])
    if figures["diag_command_rejected"] < 50:
        fail(f"rejected count {kv['command_rejected']}")
    if figures["diag_command_malformed"] < 1:
        print("note: rustdds delivered no undecodable sample (dropped before the reader)", file=sys.stderr)


def phase_imu_fast(peer, feeder, sampler, probe, figures):
    """4. The IMU at 1 kHz for 5 s, odometry and commands at 50 Hz."""
    feeder.platform(0.6, 0.1)
    feeder.set("imu", (0.0, 0.0), rate=IMU_FAST_HZ)
    time.sleep(0.3)
    t0 = time.monotonic()
    sent0 = feeder.sent["imu"]
    time.sleep(5.0)
    t1 = time.monotonic()
    sent = feeder.sent["imu"] - sent0
    feeder.set("imu", (0.0, 0.0))
    diags = [d for d in peer.diags_since(t0) if d[0] <= t1]
    check_tick_rate("imu_1khz", diags, figures, probe, t0, t1)
    figures["imu_1khz_sent_hz"] = round(sent / (t1 - t0), 1)
    accepted = int(diags[-1][2]["imu_accepted"]) - int(diags[0][2]["imu_accepted"])
    figures["imu_1khz_accepted_hz"] = round(accepted / ((diags[-1][1] - diags[0][1]) * 1e-9), 1)
    figures["imu_1khz_cpu_percent"] = sampler.cpu_percent(t0, t1)
    states = [s for s in peer.states_since(t0) if s.rx <= t1]
    if faults_in(states):
        fail(f"IMU at 1 kHz: input faults {faults_in(states)}")
    if figures["imu_1khz_sent_hz"] < 0.9 * IMU_FAST_HZ:
        fail(f"this script sent the IMU at only {figures['imu_1khz_sent_hz']} Hz")


def phase_flood(node, peer, feeder, sampler, probe, flood, figures, name="flood"):
    """5. 10 kHz of cmd_vel_in for 10 s from another process. Returns the
    node's VmRSS at its end, kB."""
    feeder.platform(1.0, 0.2)
    time.sleep(0.3)
    feeder.set("cmd", None)  # the flood is the command source now
    t_go = time.monotonic()
    cpu_idle = sampler.cpu_percent(t_go - 1.0, t_go)
    flood.stdin.write("go\n")
    flood.stdin.flush()
    time.sleep(FLOOD_S)
    t_end = time.monotonic()
    line = flood.stdout.readline()
    try:
        report = json.loads(line)
    except ValueError:
        fail(f"flood process: {line!r}")
    if node.poll() is not None:
        fail(f"node died during the flood: {node.stderr.read()}")
    # Measure from 0.5 s into the flood (the rate is established) to its end.
    t0 = t_go + 0.5
    diags = [d for d in peer.diags_since(t0) if d[0] <= t_end]
    check_tick_rate(name, diags, figures, probe, t0, t_end)
    figures[f"{name}_sent_hz"] = round(report["rate_hz"], 1)
    figures[f"{name}_sent"] = report["sent"]
    accepted = int(diags[-1][2]["command_accepted"]) - int(diags[0][2]["command_accepted"])
    figures[f"{name}_accepted_hz"] = round(accepted / ((diags[-1][1] - diags[0][1]) * 1e-9), 1)
    figures[f"{name}_cpu_percent"] = sampler.cpu_percent(t0, t_end)
    figures.setdefault("idle_cpu_percent", cpu_idle)
    with peer.lock:
        outs = [o for o in peer.outs if t0 <= o[0] <= t_end]
    figures[f"{name}_outputs_received_hz"] = round(len(outs) / (t_end - t0), 1)
    states = [s for s in peer.states_since(t0) if s.rx <= t_end]
    if faults_in(states):
        fail(f"{name}: input faults {faults_in(states)} (odometry/IMU at 50 Hz starved?)")
    wrong = [(v, w) for (_, _, v, w) in outs if (v, w) != (1.0, 0.2)]
    if wrong:
        fail(f"{name}: {len(wrong)} outputs differ from the flooded command, e.g. {wrong[:3]}")
    if report["rate_hz"] < 0.95 * FLOOD_HZ:
        fail(f"the flood process reached only {report['rate_hz']:.0f} Hz")
    # No backlog: the first command after the flood is taken at once.
    t_cmd = time.monotonic()
    feeder.set("cmd", (0.8, 0.1))
    deadline = t_cmd + 1.0
    taken = None
    while taken is None and time.monotonic() < deadline:
        time.sleep(0.005)
        taken = next((s for s in peer.states_since(t_cmd) if s.in_v == 0.8), None)
    if taken is None:
        fail("after the flood, a new command was not taken within 1 s")
    figures[f"{name}_then_command_taken_ms"] = round(1e3 * (taken.rx - t_cmd), 1)
    if taken.rx - t_cmd > 0.1:
        fail(f"after the flood, a new command took {figures[f'{name}_then_command_taken_ms']} ms to be taken (backlog?)")
    return sampler.sample()[1]


class EveryNth:
    """A stamp map: every n-th message's stamp shifted by `shift_ns`, the
    others true."""

    def __init__(self, n: int, shift_ns: int):
        self.n, self.shift_ns, self.k = n, shift_ns, 0

    def __call__(self, ns: int) -> int:
        self.k += 1
        return ns + self.shift_ns if self.k % self.n == 0 else ns


def stamp_burst(peer, feeder, streams, stamp, repeat=1, seconds=1.0):
    """Runs the platform with the given streams' stamps mapped by `stamp`;
    returns the states of the burst."""
    for k in streams:
        feeder.set(k, feeder.value[k], stamp=stamp, repeat=repeat)
    t0 = time.monotonic()
    time.sleep(seconds)
    for k in streams:
        feeder.set(k, feeder.value[k])
    return peer.states_since(t0)


def phase_stamps(peer, feeder, figures):
    """6. Reordered, duplicated and jumping stamps on commands and odometry."""
    feeder.platform(1.0, 0.2)
    wait_for_pass(peer, 1.0, 0.2, 2.0, "before the stamp bursts")
    ms = 1_000_000
    # Orderly disorder: the node must not fail safe on any of these.
    harmless = {
        # every other message 60 ms older than the one before it
        "backwards": (EveryNth(2, -60 * ms), 1),
        # every message sent twice, same stamp
        "duplicated": (EveryNth(1, 0), 2),
        # every fifth message stamped 10 s ahead, the rest true
        "jump_ahead": (EveryNth(5, 10_000 * ms), 1),
        # every fifth message stamped 2 s behind (older than every timeout):
        # a late message must not displace the fresher one already held
        "late": (EveryNth(5, -2_000 * ms), 1),
    }
    for name, (stamp, repeat) in harmless.items():
        states = stamp_burst(peer, feeder, ["cmd", "odom"], stamp, repeat)
        bad = faults_in(states)
        if bad:
            fail(f"stamps {name}: the node failed safe ({bad}) on messages that are fresh")
        moved = [(s.out_v, s.out_w) for s in states if (s.out_v, s.out_w) != (1.0, 0.2)]
        if moved:
            fail(f"stamps {name}: outputs changed: {moved[:5]}")
    figures["stamp_bursts_harmless"] = sorted(harmless)
    # A stream stuck on one stamp is a stuck publisher: stale within its
    # timeout (counted from the stamp, or from its first arrival when the
    # stamp lies ahead) plus one tick.
    for stream, code in [("odom", "stale_odometry"), ("cmd", "stale_command")]:
        for where, offset_ns in [("past", 0), ("ahead", 5_000 * ms)]:
            wait_for_pass(peer, 1.0, 0.2, 2.0, f"before {stream} stuck {where}")
            t_watch = time.monotonic()
            frozen = time.time_ns()
            feeder.set(stream, feeder.value[stream], stamp=lambda ns, f=frozen + offset_ns: f)
            time.sleep(TIMEOUT_S[stream] + 0.45)
            # The age counts from the stamp, or from the first arrival of
            # the stuck stamp when it lies ahead.
            ref = frozen if offset_ns == 0 else feeder.first_sent_ns[stream]
            feeder.set(stream, feeder.value[stream])
            dt, stop_s, _ = check_failsafe(peer, code, ref, TIMEOUT_S[stream], t_watch)
            figures[f"stuck_{stream}_{where}_failsafe_s"] = round(dt, 4)
            figures[f"stuck_{stream}_{where}_stop_s"] = round(stop_s, 3)
            wait_for_pass(peer, 1.0, 0.2, 2.0, f"{stream} stuck {where}: recovery")


def phase_vanish(peer, feeder, figures):
    """7. The odometry and command writers deleted and recreated; the IMU
    stream stopped and resumed."""
    v, w = 1.5, 0.3
    feeder.platform(v, w)
    for stream, code, how in [("odom", "stale_odometry", "deleted"), ("imu", "stale_imu", "stopped"), ("cmd", "stale_command", "deleted")]:
        wait_for_pass(peer, v, w, 3.0, f"before the {stream} writer is {how}")
        time.sleep(0.2)
        t_watch = time.monotonic()
        value = feeder.value[stream]
        feeder.set(stream, None)
        time.sleep(0.03)  # the feeder has seen it
        t_last = feeder.last_sent_ns[stream]
        if how == "deleted":
            peer.recreate(stream)
        time.sleep(TIMEOUT_S[stream] + 0.6)
        dt, stop_s, vs = check_failsafe(peer, code, t_last, TIMEOUT_S[stream], t_watch)
        figures[f"{stream}_{how}_failsafe_s"] = round(dt, 4)
        figures[f"{stream}_{how}_stop_s"] = round(stop_s, 3)
        figures[f"{stream}_{how}_ramp_steps"] = vs.index(0.0) + 1
        t_back = time.monotonic()
        feeder.set(stream, value)
        took = wait_for_pass(peer, v, w, 10.0, f"{stream} {how}: recovery")
        figures[f"{stream}_{how}_recovered_s"] = round(took, 3)
        # The first decision without a fault after the stream came back.
        first_ok = next(s for s in peer.states_since(t_back) if s.reason_code not in FAULT_CODES)
        figures[f"{stream}_{how}_first_ok_s"] = round(first_ok.rx - t_back, 3)


def main() -> int:
    if len(sys.argv) == 4 and sys.argv[1] == "--flood":
        return flood_main(float(sys.argv[2]), float(sys.argv[3]))
    if len(sys.argv) == 2 and sys.argv[1] == "--stall-probe":
        return stall_probe_main()
    binary = sys.argv[1]
    t_wall = time.monotonic()
    self_check_cdr()
    node = start_node(
        binary,
        "jackal",
        "[monitor]\nmode = \"brake\"\n\n[node]\ndomain_id = %d\nrate_hz = %s\n"
        "interfaces = %s\n\n[node.timeouts]\ncmd_s = %s\nodom_s = %s\nimu_s = %s\n"
        % (DOMAIN, RATE_HZ, json.dumps(os.environ.get("RG_INTERFACES", "").split(",")), TIMEOUT_S["cmd"], TIMEOUT_S["odom"], TIMEOUT_S["imu"]),
        "main",
    )
    sampler = Sampler(node.pid)
    sampler.start()
    peer = Peer()
    # The flood's own process starts now, so its discovery overlaps phase 1.
    flood = subprocess.Popen([sys.executable, __file__, "--flood", str(FLOOD_HZ), str(FLOOD_S)], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    feeder = Feeder(peer)
    probe = StallProbe()
    figures = FIGURES
    try:
        phase_flat(node, peer, figures)
        feeder.start()
        phase_slope(peer, feeder, figures)
        phase_malformed(node, peer, feeder, figures)
        if flood.stdout.readline().strip() != "ready":
            fail("the flood process found no reader")
        rss = figures["rss_kb"] = {"after_phase_3": sampler.sample()[1]}
        measured_twice_if_the_machine_stalled("imu_1khz", lambda: phase_imu_fast(peer, feeder, sampler, probe, figures))
        rss["after_imu_1khz"] = sampler.sample()[1]
        rss["after_flood"] = measured_twice_if_the_machine_stalled("flood", lambda: phase_flood(node, peer, feeder, sampler, probe, flood, figures))
        phase_stamps(peer, feeder, figures)
        rss["after_stamps"] = sampler.sample()[1]
        phase_vanish(peer, feeder, figures)
        rss["after_vanish"] = sampler.sample()[1]
        rss["after_flood2"] = measured_twice_if_the_machine_stalled(
            "flood2", lambda: phase_flood(node, peer, feeder, sampler, probe, flood, figures, "flood2")
        )
        flood.stdin.write("done\n")
        flood.stdin.flush()
        flood.wait(timeout=10)
        growth = figures["rss_growth_after_warm_up_kb"] = rss["after_flood2"] - rss["after_flood"]
        if growth > RSS_GROWTH_MAX_KB:
            fail(f"the node's memory grew {growth} kB after warm-up (bound {RSS_GROWTH_MAX_KB} kB): {rss}")
    finally:
        feeder.stopped = True
        sampler.stopped = True
        probe.close()
        if flood.poll() is None:
            flood.kill()
        code = stop_node(node)
    if code != 0:
        fail(f"node exited with {code}")
    figures["twist_node_first_output_s"] = round(twist_type_passes_through(binary), 2)
    sim_time_node(binary, figures)
    imu_mount_from_tf_static(binary, figures)
    figures["wall_s"] = round(time.monotonic() - t_wall, 1)
    print(json.dumps(figures))
    return 0


if __name__ == "__main__":
    sys.exit(main())
