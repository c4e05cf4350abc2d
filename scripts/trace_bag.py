"""Print a bag `rollguard sim --log` wrote, one line per monitor decision, to
trace why a run rolled. Reads it with rosbags (pip install rosbags==0.11.9).

usage: python3 scripts/trace_bag.py BAG.mcap T0_S T1_S [EVERY]

Per /rollguard/state message between T0_S and T1_S (s since the bag's first
message; every EVERY-th, default 1): the command in and out (v m/s, w rad/s),
the latest /odom twist, the latest /imu body rates (roll, pitch, yaw rate,
rad/s) and specific force along body z (m/s^2), the tilt of base_link from the
slope normal (deg; /tf is slope -> base_link), the safety class, the action,
the index now and the predicted peak with its side, and the reason code."""

import math
import sys
from pathlib import Path

from rosbags.highlevel import AnyReader


def main() -> int:
    if len(sys.argv) not in (4, 5):
        print(__doc__, file=sys.stderr)
        return 2
    bag, t0, t1 = Path(sys.argv[1]), float(sys.argv[2]), float(sys.argv[3])
    every = int(sys.argv[4]) if len(sys.argv) == 5 else 1
    if every < 1:
        print("EVERY must be a whole number >= 1", file=sys.stderr)
        return 2
    last = {"odom": (0.0, 0.0), "imu": (0.0, 0.0, 0.0, 0.0), "tilt": 0.0}
    shown = 0
    with AnyReader([bag]) as reader:
        start = None
        for conn, t, raw in reader.messages():
            start = t if start is None else start
            ts = (t - start) * 1e-9
            if conn.topic not in ("/odom", "/imu", "/tf", "/rollguard/state"):
                continue
            m = reader.deserialize(raw, conn.msgtype)
            if conn.topic == "/odom":
                last["odom"] = (m.twist.twist.linear.x, m.twist.twist.angular.z)
            elif conn.topic == "/imu":
                w, f = m.angular_velocity, m.linear_acceleration
                last["imu"] = (w.x, w.y, w.z, f.z)
            elif conn.topic == "/tf":
                q = m.transforms[0].transform.rotation
                zz = 1.0 - 2.0 * (q.x * q.x + q.y * q.y)
                last["tilt"] = math.degrees(math.acos(max(-1.0, min(1.0, zz))))
            elif t0 <= ts <= t1:
                shown += 1
                if (shown - 1) % every:
                    continue
                (v, w), (gx, gy, gz, fz) = last["odom"], last["imu"]
                cin, cout = m.command_in, m.command_out
                print(
                    f"{ts:7.2f} in ({cin.linear.x:+.2f},{cin.angular.z:+.2f})"
                    f" out ({cout.linear.x:+.2f},{cout.angular.z:+.2f})"
                    f" odom ({v:+.2f},{w:+.2f}) gyro ({gx:+.2f},{gy:+.2f},{gz:+.2f})"
                    f" f_z {fz:5.1f} tilt {last['tilt']:5.1f} {m.safety_class:9s}"
                    f" {m.action:5s} now {m.index_now:.2f} peak {m.peak_index:.2f}"
                    f" {m.peak_side:5s} outpk {m.output_peak_index:.2f} {m.reason_code}"
                )
    if shown == 0:
        print(f"no /rollguard/state message between {t0} and {t1} s", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
