//! The ROS 2 messages rollguard writes, their `ros2msg` schema text (as
//! rosbag2 stores it in MCAP: the type, then each dependency after a line of
//! 80 `=` and `MSG: pkg/Type`), and their CDR encoders.

use crate::cdr::{CdrError, CdrReader, CdrWriter};

const SEP: &str =
    "================================================================================\n";

const TIME: &str = "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n";
const HEADER: &str = "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n";
const VECTOR3: &str = "MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n";
const POINT: &str = "MSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z\n";
const QUATERNION: &str =
    "MSG: geometry_msgs/Quaternion\nfloat64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n";
const TWIST: &str =
    "MSG: geometry_msgs/Twist\ngeometry_msgs/Vector3 linear\ngeometry_msgs/Vector3 angular\n";
const POSE: &str =
    "MSG: geometry_msgs/Pose\ngeometry_msgs/Point position\ngeometry_msgs/Quaternion orientation\n";
const POSE_COV: &str =
    "MSG: geometry_msgs/PoseWithCovariance\ngeometry_msgs/Pose pose\nfloat64[36] covariance\n";
const TWIST_COV: &str =
    "MSG: geometry_msgs/TwistWithCovariance\ngeometry_msgs/Twist twist\nfloat64[36] covariance\n";
const TRANSFORM: &str = "MSG: geometry_msgs/Transform\ngeometry_msgs/Vector3 translation\ngeometry_msgs/Quaternion rotation\n";
const TRANSFORM_STAMPED: &str =
    "MSG: geometry_msgs/TransformStamped\nstd_msgs/Header header\nstring child_frame_id\ngeometry_msgs/Transform transform\n";

fn schema(main: &str, deps: &[&str]) -> String {
    let mut s = main.to_string();
    for d in deps {
        s.push_str(SEP);
        s.push_str(d);
    }
    s
}

/// A message type: its ROS 2 name and its schema text.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MessageType {
    /// e.g. `geometry_msgs/msg/TwistStamped`.
    pub name: &'static str,
    /// The `ros2msg` definition with dependencies.
    pub definition: String,
}

/// `geometry_msgs/msg/TwistStamped`.
pub fn twist_stamped_type() -> MessageType {
    MessageType {
        name: "geometry_msgs/msg/TwistStamped",
        definition: schema(
            "std_msgs/Header header\ngeometry_msgs/Twist twist\n",
            &[HEADER, TIME, TWIST, VECTOR3],
        ),
    }
}

/// `geometry_msgs/msg/Twist`.
pub fn twist_type() -> MessageType {
    MessageType {
        name: "geometry_msgs/msg/Twist",
        definition: schema(
            "geometry_msgs/Vector3 linear\ngeometry_msgs/Vector3 angular\n",
            &[VECTOR3],
        ),
    }
}

/// `nav_msgs/msg/Odometry`.
pub fn odometry_type() -> MessageType {
    MessageType {
        name: "nav_msgs/msg/Odometry",
        definition: schema(
            "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/PoseWithCovariance pose\ngeometry_msgs/TwistWithCovariance twist\n",
            &[HEADER, TIME, POSE_COV, POSE, POINT, QUATERNION, TWIST_COV, TWIST, VECTOR3],
        ),
    }
}

/// `sensor_msgs/msg/Imu`.
pub fn imu_type() -> MessageType {
    MessageType {
        name: "sensor_msgs/msg/Imu",
        definition: schema(
            "std_msgs/Header header\ngeometry_msgs/Quaternion orientation\nfloat64[9] orientation_covariance\ngeometry_msgs/Vector3 angular_velocity\nfloat64[9] angular_velocity_covariance\ngeometry_msgs/Vector3 linear_acceleration\nfloat64[9] linear_acceleration_covariance\n",
            &[HEADER, TIME, QUATERNION, VECTOR3],
        ),
    }
}

/// `tf2_msgs/msg/TFMessage`.
pub fn tf_type() -> MessageType {
    MessageType {
        name: "tf2_msgs/msg/TFMessage",
        definition: schema(
            "geometry_msgs/TransformStamped[] transforms\n",
            &[
                TRANSFORM_STAMPED,
                HEADER,
                TIME,
                TRANSFORM,
                VECTOR3,
                QUATERNION,
            ],
        ),
    }
}

/// `sensor_msgs/msg/JointState`.
pub fn joint_state_type() -> MessageType {
    MessageType {
        name: "sensor_msgs/msg/JointState",
        definition: schema("std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort\n", &[HEADER, TIME]),
    }
}

/// A JointState with velocities only (positions and efforts empty, as
/// allowed by sensor_msgs/JointState).
pub fn encode_joint_state(t_s: f64, names: &[&str], velocity: &[f64]) -> Vec<u8> {
    let mut w = CdrWriter::new();
    header(&mut w, t_s, "");
    w.u32(names.len() as u32);
    for n in names {
        w.string(n);
    }
    w.u32(0);
    w.u32(velocity.len() as u32);
    for v in velocity {
        w.f64(*v);
    }
    w.u32(0);
    w.finish()
}

/// Decodes a JointState's (names, velocities).
pub fn decode_joint_state(buf: &[u8]) -> Result<(Vec<String>, Vec<f64>), CdrError> {
    let mut r = CdrReader::new(buf)?;
    r.i32()?;
    r.u32()?;
    r.string()?;
    let n = r.u32()? as usize;
    let names = (0..n.min(1 << 16))
        .map(|_| r.string())
        .collect::<Result<Vec<_>, _>>()?;
    let np = r.u32()? as usize;
    for _ in 0..np.min(1 << 16) {
        r.f64()?;
    }
    let nv = r.u32()? as usize;
    let vel = (0..nv.min(1 << 16))
        .map(|_| r.f64())
        .collect::<Result<Vec<_>, _>>()?;
    Ok((names, vel))
}

/// Decodes the first transform of a TFMessage: (stamp s, parent, child,
/// translation, rotation xyzw). None for an empty message.
#[allow(clippy::type_complexity)]
pub fn decode_tf(
    buf: &[u8],
) -> Result<Option<(f64, String, String, [f64; 3], [f64; 4])>, CdrError> {
    let mut r = CdrReader::new(buf)?;
    if r.u32()? == 0 {
        return Ok(None);
    }
    let sec = r.i32()?;
    let nanosec = r.u32()?;
    let parent = r.string()?;
    let child = r.string()?;
    let t = [r.f64()?, r.f64()?, r.f64()?];
    let q = [r.f64()?, r.f64()?, r.f64()?, r.f64()?];
    Ok(Some((
        f64::from(sec) + f64::from(nanosec) * 1e-9,
        parent,
        child,
        t,
        q,
    )))
}

/// The text of `rollguard_msgs/msg/MonitorState`, as the ament package in
/// `ros/rollguard_msgs` defines it (the one source of truth: the node's
/// serde struct, [`encode_monitor_state`] and the bag schema all follow it,
/// and tests hold them to it).
pub const MONITOR_STATE_MSG: &str =
    include_str!("../../../ros/rollguard_msgs/msg/MonitorState.msg");

/// `rollguard_msgs/msg/MonitorState`: one monitor decision. The schema is
/// [`MONITOR_STATE_MSG`] verbatim, comments included (as rosbag2 embeds a
/// `.msg` file), then its dependencies.
pub fn monitor_state_type() -> MessageType {
    MessageType {
        name: "rollguard_msgs/msg/MonitorState",
        definition: schema(MONITOR_STATE_MSG, &[HEADER, TIME, TWIST, VECTOR3]),
    }
}

/// A ROS time stamp from seconds.
pub fn stamp(t_s: f64) -> (i32, u32) {
    let sec = t_s.floor();
    let nanosec = ((t_s - sec) * 1e9).round().min(999_999_999.0);
    (sec as i32, nanosec as u32)
}

fn header(w: &mut CdrWriter, t_s: f64, frame_id: &str) {
    let (sec, nanosec) = stamp(t_s);
    w.i32(sec).u32(nanosec).string(frame_id);
}

fn vector3(w: &mut CdrWriter, v: [f64; 3]) {
    w.f64(v[0]).f64(v[1]).f64(v[2]);
}

fn quaternion(w: &mut CdrWriter, q: [f64; 4]) {
    w.f64(q[0]).f64(q[1]).f64(q[2]).f64(q[3]);
}

fn twist(w: &mut CdrWriter, v_mps: f64, w_radps: f64) {
    vector3(w, [v_mps, 0.0, 0.0]);
    vector3(w, [0.0, 0.0, w_radps]);
}

fn zeros(w: &mut CdrWriter, n: usize) {
    for _ in 0..n {
        w.f64(0.0);
    }
}

/// A planar TwistStamped (linear.x, angular.z).
pub fn encode_twist_stamped(t_s: f64, frame_id: &str, v_mps: f64, w_radps: f64) -> Vec<u8> {
    let mut w = CdrWriter::new();
    header(&mut w, t_s, frame_id);
    twist(&mut w, v_mps, w_radps);
    w.finish()
}

/// A planar Twist.
pub fn encode_twist(v_mps: f64, w_radps: f64) -> Vec<u8> {
    let mut w = CdrWriter::new();
    twist(&mut w, v_mps, w_radps);
    w.finish()
}

/// Odometry: pose (position, orientation) and planar twist in the child frame.
pub fn encode_odometry(
    t_s: f64,
    frame_id: &str,
    child: &str,
    position: [f64; 3],
    orientation: [f64; 4],
    v_mps: f64,
    w_radps: f64,
) -> Vec<u8> {
    let mut w = CdrWriter::new();
    header(&mut w, t_s, frame_id);
    w.string(child);
    vector3(&mut w, position);
    quaternion(&mut w, orientation);
    zeros(&mut w, 36);
    twist(&mut w, v_mps, w_radps);
    zeros(&mut w, 36);
    w.finish()
}

/// An IMU reading (covariances zero = unknown, per sensor_msgs/Imu).
pub fn encode_imu(
    t_s: f64,
    frame_id: &str,
    orientation: [f64; 4],
    angular_velocity: [f64; 3],
    linear_acceleration: [f64; 3],
) -> Vec<u8> {
    let mut w = CdrWriter::new();
    header(&mut w, t_s, frame_id);
    quaternion(&mut w, orientation);
    zeros(&mut w, 9);
    vector3(&mut w, angular_velocity);
    zeros(&mut w, 9);
    vector3(&mut w, linear_acceleration);
    zeros(&mut w, 9);
    w.finish()
}

/// A TFMessage with one transform.
pub fn encode_tf(
    t_s: f64,
    frame_id: &str,
    child: &str,
    translation: [f64; 3],
    rotation: [f64; 4],
) -> Vec<u8> {
    let mut w = CdrWriter::new();
    w.u32(1);
    header(&mut w, t_s, frame_id);
    w.string(child);
    vector3(&mut w, translation);
    quaternion(&mut w, rotation);
    w.finish()
}

/// The fields of a MonitorState.
#[derive(Debug, Clone, PartialEq)]
pub struct MonitorState<'a> {
    /// Safety class name.
    pub safety_class: &'a str,
    /// Action name.
    pub action: &'a str,
    /// Kept fraction.
    pub limit_scale: f64,
    /// Peak predicted index of the proposed command.
    pub peak_index: f64,
    /// Its side.
    pub peak_side: &'a str,
    /// Peak of the output command.
    pub output_peak_index: f64,
    /// Index now.
    pub index_now: f64,
    /// Limit minus peak.
    pub margin: f64,
    /// Time to the limit, s (NaN: never within the horizon).
    pub time_to_limit_s: f64,
    /// Machine-readable reason.
    pub reason_code: &'a str,
    /// Reason in words.
    pub reason: &'a str,
    /// Proposed command (v, w).
    pub command_in: (f64, f64),
    /// Output command (v, w).
    pub command_out: (f64, f64),
}

/// Encodes a MonitorState.
pub fn encode_monitor_state(t_s: f64, s: &MonitorState<'_>) -> Vec<u8> {
    let mut w = CdrWriter::new();
    header(&mut w, t_s, "base_link");
    w.string(s.safety_class)
        .string(s.action)
        .f64(s.limit_scale)
        .f64(s.peak_index)
        .string(s.peak_side);
    w.f64(s.output_peak_index)
        .f64(s.index_now)
        .f64(s.margin)
        .f64(s.time_to_limit_s);
    w.string(s.reason_code).string(s.reason);
    twist(&mut w, s.command_in.0, s.command_in.1);
    twist(&mut w, s.command_out.0, s.command_out.1);
    w.finish()
}

/// Decodes a TwistStamped's (stamp s, frame, v, w).
pub fn decode_twist_stamped(buf: &[u8]) -> Result<(f64, String, f64, f64), CdrError> {
    let mut r = CdrReader::new(buf)?;
    let (stamp_s, frame) = read_header(&mut r)?;
    let [v, _, _, _, _, w] = read_f64s::<6>(&mut r)?;
    Ok((stamp_s, frame, v, w))
}

/// Decodes a Twist's planar (v, w): linear.x and angular.z.
pub fn decode_twist(buf: &[u8]) -> Result<(f64, f64), CdrError> {
    let mut r = CdrReader::new(buf)?;
    let [v, _, _, _, _, w] = read_f64s::<6>(&mut r)?;
    Ok((v, w))
}

/// A message's header stamp, s, and frame.
fn read_header(r: &mut CdrReader<'_>) -> Result<(f64, String), CdrError> {
    let sec = r.i32()?;
    let nanosec = r.u32()?;
    let frame = r.string()?;
    Ok((f64::from(sec) + f64::from(nanosec) * 1e-9, frame))
}

fn read_f64s<const N: usize>(r: &mut CdrReader<'_>) -> Result<[f64; N], CdrError> {
    let mut out = [0.0; N];
    for x in &mut out {
        *x = r.f64()?;
    }
    Ok(out)
}

/// The parts of a `nav_msgs/msg/Odometry` calibration and replay read.
#[derive(Clone, Debug, PartialEq)]
pub struct OdometryParts {
    /// Header stamp, s.
    pub stamp_s: f64,
    /// Pose position (x, y, z), m, in the header's frame.
    pub position_m: [f64; 3],
    /// Pose orientation quaternion (x, y, z, w).
    pub orientation: [f64; 4],
    /// Twist linear.x, m/s, and angular.z, rad/s, in the child frame.
    pub v_mps: f64,
    /// Twist angular.z, rad/s.
    pub w_radps: f64,
}

/// Decodes an Odometry's stamp, pose and planar twist.
pub fn decode_odometry(buf: &[u8]) -> Result<OdometryParts, CdrError> {
    let mut r = CdrReader::new(buf)?;
    let (stamp_s, _) = read_header(&mut r)?;
    r.string()?;
    let position_m = read_f64s::<3>(&mut r)?;
    let orientation = read_f64s::<4>(&mut r)?;
    read_f64s::<36>(&mut r)?;
    let lin = read_f64s::<3>(&mut r)?;
    let ang = read_f64s::<3>(&mut r)?;
    Ok(OdometryParts {
        stamp_s,
        position_m,
        orientation,
        v_mps: lin[0],
        w_radps: ang[2],
    })
}

/// The parts of a `sensor_msgs/msg/Imu` calibration reads.
#[derive(Clone, Debug, PartialEq)]
pub struct ImuParts {
    /// Header stamp, s.
    pub stamp_s: f64,
    /// Header frame.
    pub frame_id: String,
    /// Orientation quaternion (x, y, z, w); all zero when the IMU gives none.
    pub orientation: [f64; 4],
    /// Angular velocity (x, y, z), rad/s, in the IMU frame.
    pub angular_velocity_radps: [f64; 3],
}

/// Decodes an Imu's stamp, frame, orientation and angular velocity.
pub fn decode_imu(buf: &[u8]) -> Result<ImuParts, CdrError> {
    let mut r = CdrReader::new(buf)?;
    let (stamp_s, frame_id) = read_header(&mut r)?;
    let orientation = read_f64s::<4>(&mut r)?;
    read_f64s::<9>(&mut r)?;
    let angular_velocity_radps = read_f64s::<3>(&mut r)?;
    Ok(ImuParts {
        stamp_s,
        frame_id,
        orientation,
        angular_velocity_radps,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn twist_stamped_round_trips() {
        let b = encode_twist_stamped(12.25, "base_link", 0.5, -1.25);
        let (t, f, v, w) = decode_twist_stamped(&b).unwrap();
        assert_eq!((t, f.as_str(), v, w), (12.25, "base_link", 0.5, -1.25));
    }

    #[test]
    fn schemas_name_every_dependency_once() {
        let d = odometry_type().definition;
        for dep in [
            "MSG: std_msgs/Header",
            "MSG: builtin_interfaces/Time",
            "MSG: geometry_msgs/Quaternion",
            "MSG: geometry_msgs/Vector3",
        ] {
            assert_eq!(d.matches(dep).count(), 1, "{dep}");
        }
    }

    #[test]
    fn joint_state_and_tf_round_trip() {
        let b = encode_joint_state(1.0, &["left_wheel", "right_wheel"], &[2.5, -1.0]);
        let (n, v) = decode_joint_state(&b).unwrap();
        assert_eq!(n, ["left_wheel", "right_wheel"]);
        assert_eq!(v, [2.5, -1.0]);
        let b = encode_tf(
            2.5,
            "slope",
            "base_link",
            [1.0, 2.0, 0.1],
            [0.0, 0.0, 0.6, 0.8],
        );
        let (t, p, c, tr, q) = decode_tf(&b).unwrap().unwrap();
        assert_eq!(
            (t, p.as_str(), c.as_str(), tr, q),
            (
                2.5,
                "slope",
                "base_link",
                [1.0, 2.0, 0.1],
                [0.0, 0.0, 0.6, 0.8]
            )
        );
    }

    #[test]
    fn twist_odometry_and_imu_decode_what_was_encoded() {
        assert_eq!(
            decode_twist(&encode_twist(0.5, -0.25)).unwrap(),
            (0.5, -0.25)
        );
        let o = decode_odometry(&encode_odometry(
            3.25,
            "odom",
            "base_link",
            [1.0, -2.0, 0.5],
            [0.0, 0.0, 0.6, 0.8],
            0.75,
            0.125,
        ))
        .unwrap();
        assert_eq!(
            o,
            OdometryParts {
                stamp_s: 3.25,
                position_m: [1.0, -2.0, 0.5],
                orientation: [0.0, 0.0, 0.6, 0.8],
                v_mps: 0.75,
                w_radps: 0.125,
            }
        );
        let i = decode_imu(&encode_imu(
            4.5,
            "imu_0_link",
            [0.0, 0.0, 0.0, 1.0],
            [0.01, -0.02, 0.375],
            [0.0, 0.0, 9.8],
        ))
        .unwrap();
        assert_eq!(
            (i.stamp_s, i.frame_id.as_str(), i.angular_velocity_radps),
            (4.5, "imu_0_link", [0.01, -0.02, 0.375])
        );
        // Truncated payloads are errors, not panics.
        assert!(decode_odometry(&[0, 1, 0, 0, 1, 2]).is_err());
        assert!(decode_imu(&[]).is_err());
    }

    #[test]
    fn stamps_split_seconds_and_nanoseconds() {
        assert_eq!(stamp(3.5), (3, 500_000_000));
        assert_eq!(stamp(0.0), (0, 0));
    }
}
