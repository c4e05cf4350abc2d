"""`rollguard replay` against an independent bag implementation, rosbags.

    python3 replay_rosbags.py write DIR     # rosbags writes a rosbag2 MCAP bag in DIR, prints the .mcap
    python3 replay_rosbags.py check OUTDIR  # checks what `rollguard replay --out OUTDIR` wrote

The bag: 10 s at 50 Hz of /cmd_vel_in (TwistStamped), /odom and /imu.
0-4 s and 8-10 s on flat ground, command (0.5 m/s, 0.2 rad/s); 4-8 s on a
45° side slope turning hard into it, (1.0 m/s, 2.0 rad/s). Replay must
intervene in the steep part only, and rosbags must read the bag replay
writes (originals plus the replayed output and state).
"""

import json
import math
import sys
from pathlib import Path

from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

HZ = 50
STEEP = (4.0, 8.0)


def phase(t: float):
    if STEEP[0] <= t < STEEP[1]:
        return 45.0, (1.0, 2.0)
    return 0.0, (0.5, 0.2)


def write(outdir: Path) -> None:
    ts = get_typestore(Stores.ROS2_HUMBLE)
    T = ts.types
    Time = T["builtin_interfaces/msg/Time"]
    Header = T["std_msgs/msg/Header"]
    V3 = T["geometry_msgs/msg/Vector3"]
    Twist = T["geometry_msgs/msg/Twist"]
    Q = T["geometry_msgs/msg/Quaternion"]
    P = T["geometry_msgs/msg/Point"]
    import numpy as np

    t0_ns = 1_700_000_000_000_000_000
    bag = outdir / "synthetic"
    with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        c_cmd = w.add_connection("/cmd_vel_in", "geometry_msgs/msg/TwistStamped", typestore=ts)
        c_odom = w.add_connection("/odom", "nav_msgs/msg/Odometry", typestore=ts)
        c_imu = w.add_connection("/imu", "sensor_msgs/msg/Imu", typestore=ts)
        for k in range(10 * HZ):
            t = k / HZ
            ns = t0_ns + int(round(t * 1e9))
            hdr = Header(stamp=Time(sec=ns // 10**9, nanosec=ns % 10**9), frame_id="base_link")
            roll, (v, om) = phase(t)
            tw = Twist(linear=V3(x=v, y=0.0, z=0.0), angular=V3(x=0.0, y=0.0, z=om))
            odom = T["nav_msgs/msg/Odometry"](
                header=hdr,
                child_frame_id="base_link",
                pose=T["geometry_msgs/msg/PoseWithCovariance"](
                    pose=T["geometry_msgs/msg/Pose"](position=P(x=0.0, y=0.0, z=0.0), orientation=Q(x=0.0, y=0.0, z=0.0, w=1.0)),
                    covariance=np.zeros(36),
                ),
                twist=T["geometry_msgs/msg/TwistWithCovariance"](twist=tw, covariance=np.zeros(36)),
            )
            h = math.radians(roll) / 2
            imu = T["sensor_msgs/msg/Imu"](
                header=hdr,
                orientation=Q(x=math.sin(h), y=0.0, z=0.0, w=math.cos(h)),
                orientation_covariance=np.zeros(9),
                angular_velocity=V3(x=0.0, y=0.0, z=om),
                angular_velocity_covariance=np.zeros(9),
                linear_acceleration=V3(x=0.0, y=0.0, z=9.81),
                linear_acceleration_covariance=np.zeros(9),
            )
            cmd = T["geometry_msgs/msg/TwistStamped"](header=hdr, twist=tw)
            w.write(c_odom, ns, ts.serialize_cdr(odom, "nav_msgs/msg/Odometry"))
            w.write(c_imu, ns, ts.serialize_cdr(imu, "sensor_msgs/msg/Imu"))
            w.write(c_cmd, ns + 1000, ts.serialize_cdr(cmd, "geometry_msgs/msg/TwistStamped"))
    files = sorted(bag.glob("*.mcap"))
    assert len(files) == 1, files
    print(files[0])


def check(outdir: Path) -> None:
    s = json.loads((outdir / "summary.json").read_text())
    eps = s["interventions"]
    assert eps, "replay found no intervention on a 45° side slope"
    for e in eps:
        assert STEEP[0] - 0.05 <= e["start_s"] <= STEEP[1] + 0.5, f"intervention outside the steep part: {e}"
    assert any(e["action"] == "brake" for e in eps), eps
    assert s["messages"]["command"]["accepted"] == 10 * HZ, s["messages"]
    with AnyReader([outdir / "replay.mcap"]) as r:
        topics = {c.topic: c.msgtype for c in r.connections}
        want = {
            "/cmd_vel_in": "geometry_msgs/msg/TwistStamped",
            "/odom": "nav_msgs/msg/Odometry",
            "/imu": "sensor_msgs/msg/Imu",
            "/rollguard/replay/cmd_vel_out": "geometry_msgs/msg/TwistStamped",
            "/rollguard/replay/state": "rollguard_msgs/msg/MonitorState",
        }
        assert topics == want, topics
        n = {t: 0 for t in want}
        flat_ok = steep_braked = 0
        t0 = None
        for conn, t, raw in r.messages():
            m = r.deserialize(raw, conn.msgtype)
            n[conn.topic] += 1
            t0 = t if t0 is None else t0
            rel = (t - t0) * 1e-9
            if conn.topic == "/rollguard/replay/cmd_vel_out" and 1.0 < rel < 3.5:
                assert abs(m.twist.linear.x - 0.5) < 1e-12 and abs(m.twist.angular.z - 0.2) < 1e-12, (rel, m.twist)
                flat_ok += 1
            if conn.topic == "/rollguard/replay/state" and STEEP[0] + 0.1 < rel < STEEP[1]:
                steep_braked += m.action == "brake"
        assert all(v > 0 for v in n.values()), n
        assert n["/cmd_vel_in"] == 10 * HZ, n
        assert flat_ok > 100, flat_ok
        assert steep_braked > 50, steep_braked
    print(json.dumps({"interventions": len(eps), "first_start_s": eps[0]["start_s"], "messages": n}))


if __name__ == "__main__":
    cmd, path = sys.argv[1], Path(sys.argv[2])
    {"write": write, "check": check}[cmd](path)
