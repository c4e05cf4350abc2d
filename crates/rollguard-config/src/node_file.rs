//! The `[node]` table of `monitor.toml`: what the ROS 2 node needs beyond
//! the monitor's own settings (names, topics, rates, input timeouts, what to
//! do when an input fails). Raw mirror first, then [`RawNode::into_settings`],
//! the one validating conversion into [`NodeSettings`]. See
//! `config/monitor.example.toml` for every key with unit, range and default.

use serde::Deserialize;

use rollguard_core::InvalidParam;

use crate::ConfigError;

/// `[node]`, key for key.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct RawNode {
    pub name: Option<String>,
    pub namespace: Option<String>,
    pub domain_id: Option<u16>,
    pub rate_hz: Option<f64>,
    pub command_type: Option<RawCommandType>,
    pub cmd_in_type: Option<RawCommandType>,
    pub cmd_out_type: Option<RawCommandType>,
    pub on_failure: Option<RawFailurePolicy>,
    pub on_idle: Option<RawIdlePolicy>,
    pub idle_zero_s: Option<f64>,
    pub use_sim_time: Option<bool>,
    pub managed: Option<bool>,
    pub interfaces: Option<Vec<String>>,
    #[serde(default)]
    pub topics: RawTopics,
    #[serde(default)]
    pub timeouts: RawTimeouts,
    #[serde(default)]
    pub imu: RawImu,
}

/// `[node.imu]`.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct RawImu {
    pub frame_id: Option<String>,
    pub mount_rpy_deg: Option<[f64; 3]>,
}

/// `[node.topics]`.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct RawTopics {
    pub cmd_in: Option<String>,
    pub cmd_out: Option<String>,
    pub odom: Option<String>,
    pub imu: Option<String>,
    pub diagnostics: Option<String>,
    pub state: Option<String>,
    pub tf_static: Option<String>,
}

/// `[node.timeouts]`.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct RawTimeouts {
    pub cmd_s: Option<f64>,
    pub odom_s: Option<f64>,
    pub imu_s: Option<f64>,
}

/// `command_type = "twist-stamped" | "twist"`.
#[derive(Clone, Copy, Debug, Deserialize)]
#[serde(rename_all = "kebab-case")]
#[allow(missing_docs)]
pub enum RawCommandType {
    TwistStamped,
    Twist,
}

/// `on_failure = "publish-zero" | "stop-publishing"`.
#[derive(Clone, Copy, Debug, Deserialize)]
#[serde(rename_all = "kebab-case")]
#[allow(missing_docs)]
pub enum RawFailurePolicy {
    PublishZero,
    StopPublishing,
}

/// `on_idle = "silent" | "publish-zero"`.
#[derive(Clone, Copy, Debug, Deserialize)]
#[serde(rename_all = "kebab-case")]
#[allow(missing_docs)]
pub enum RawIdlePolicy {
    Silent,
    PublishZero,
}

/// What the node publishes while the command source is idle (no command
/// yet, or the last one older than `timeouts.cmd_s`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum IdlePolicy {
    /// Finish the controlled stop, publish zero for `idle_zero_s`, then
    /// nothing until a fresh command arrives — as a command source that
    /// stops does, so a twist_mux downstream falls through to its other
    /// inputs after its own timeout and no second publisher is fought.
    Silent,
    /// A command every tick, zero once stopped (a heartbeat for pipelines
    /// that want one; it masks every lower-priority twist_mux input).
    PublishZero,
}

/// The message type of `cmd_vel_in` or `cmd_vel_out`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CommandType {
    /// `geometry_msgs/msg/TwistStamped` (the default; ROS 2 Jazzy's nav2
    /// publishes stamped commands).
    TwistStamped,
    /// `geometry_msgs/msg/Twist`.
    Twist,
}

/// What the node publishes while an input is stale, missing or rejected.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FailurePolicy {
    /// Publish a zero command every tick (the platform stops).
    PublishZero,
    /// Publish nothing, so that a downstream mux (twist_mux) falls through to
    /// a lower-priority source and the platform's own command timeout stops
    /// it otherwise.
    StopPublishing,
}

/// Topic names, as ROS names: relative (`cmd_vel_in`, resolved in the
/// node's namespace) or absolute (`/diagnostics`).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Topics {
    /// Proposed commands from the autonomy.
    pub cmd_in: String,
    /// Commands for the platform.
    pub cmd_out: String,
    /// `nav_msgs/msg/Odometry`: measured speed and turn rate.
    pub odom: String,
    /// `sensor_msgs/msg/Imu`: orientation (the attitude).
    pub imu: String,
    /// `diagnostic_msgs/msg/DiagnosticArray`.
    pub diagnostics: String,
    /// `rollguard_msgs/msg/MonitorState`: every tick's decision.
    pub state: String,
    /// `tf2_msgs/msg/TFMessage`: the static transforms the IMU mount comes
    /// from when the config gives none.
    pub tf_static: String,
}

/// How the IMU sits on the body.
#[derive(Clone, Debug, PartialEq)]
pub struct ImuMount {
    /// The `header.frame_id` the IMU's messages are expected to carry
    /// (`base_link`, or the frame whose mounting `rpy_rad` gives);
    /// a message in another frame is used but reported in diagnostics.
    /// Empty: no check.
    pub frame_id: String,
    /// The IMU frame's orientation in the body frame (`base_link`), roll,
    /// pitch, yaw (rad, fixed axes x-y-z as in a URDF joint's `rpy`): the
    /// rotation of the `base_link` → IMU-frame transform. `None` (the key
    /// absent): aligned when `frame_id` is empty or `base_link`, else read
    /// from `/tf_static` (the IMU is refused until it is known).
    pub rpy_rad: Option<[f64; 3]>,
}

/// Input age limits, s; `None` disables a check (the file's 0).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Timeouts {
    /// A command older than this becomes a stop.
    pub cmd_s: Option<f64>,
    /// Odometry older than this makes the monitor fail safe.
    pub odom_s: Option<f64>,
    /// IMU older than this makes the monitor fail safe.
    pub imu_s: Option<f64>,
}

/// Validated node settings.
#[derive(Clone, Debug, PartialEq)]
pub struct NodeSettings {
    /// ROS node name.
    pub name: String,
    /// ROS namespace, absolute (`/` for none).
    pub namespace: String,
    /// DDS domain; `None` means `ROS_DOMAIN_ID` from the environment, or 0.
    pub domain_id: Option<u16>,
    /// Timer rate, Hz.
    pub rate_hz: f64,
    /// Message type of `cmd_vel_in`.
    pub cmd_in_type: CommandType,
    /// Message type of `cmd_vel_out`.
    pub cmd_out_type: CommandType,
    /// What to publish when an input fails.
    pub on_failure: FailurePolicy,
    /// What to publish while the command source is idle.
    pub on_idle: IdlePolicy,
    /// How long, s, zero goes on being published once the stop is done and
    /// the source idle (under [`IdlePolicy::Silent`]), in [0, 10].
    pub idle_zero_s: f64,
    /// ROS time from `/clock` (rosgraph_msgs/Clock) instead of the system
    /// clock, for every age and tick, as `use_sim_time` does in rclcpp.
    pub use_sim_time: bool,
    /// The IMU's frame and mounting.
    pub imu: ImuMount,
    /// Start in the lifecycle state `unconfigured` and forward commands only
    /// once `configure` and `activate` have come (nav2_lifecycle_manager);
    /// false starts `active`. The lifecycle services are served either way.
    pub managed: bool,
    /// Network interfaces DDS may use; empty means all.
    pub interfaces: Vec<String>,
    /// Topic names.
    pub topics: Topics,
    /// Input timeouts.
    pub timeouts: Timeouts,
}

impl Default for NodeSettings {
    fn default() -> Self {
        Self {
            name: "rollguard".into(),
            namespace: "/".into(),
            domain_id: None,
            rate_hz: 50.0,
            cmd_in_type: CommandType::TwistStamped,
            cmd_out_type: CommandType::TwistStamped,
            on_failure: FailurePolicy::PublishZero,
            on_idle: IdlePolicy::Silent,
            idle_zero_s: 0.1,
            use_sim_time: false,
            managed: false,
            imu: ImuMount {
                frame_id: String::new(),
                rpy_rad: None,
            },
            interfaces: Vec::new(),
            topics: Topics {
                cmd_in: "cmd_vel_in".into(),
                cmd_out: "cmd_vel_out".into(),
                odom: "odom".into(),
                imu: "imu".into(),
                diagnostics: "diagnostics".into(),
                state: "rollguard/state".into(),
                tf_static: "tf_static".into(),
            },
            timeouts: Timeouts {
                cmd_s: Some(0.5),
                odom_s: Some(0.25),
                imu_s: Some(0.25),
            },
        }
    }
}

/// ROS 2 name rules (design article "Topic and Service name mapping"):
/// tokens of `[A-Za-z0-9_]` separated by single `/`, not starting with a
/// digit, no trailing `/`, no `__`.
fn valid_ros_name(name: &str, allow_root: bool) -> bool {
    if allow_root && name == "/" {
        return true;
    }
    let body = name.strip_prefix('/').unwrap_or(name);
    !body.is_empty()
        && !name.contains("__")
        && body.split('/').all(|tok| {
            !tok.is_empty()
                && tok.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
                && !tok.starts_with(|c: char| c.is_ascii_digit())
        })
}

fn text_error(
    source_name: &str,
    field: &'static str,
    expected: &'static str,
    found: &str,
) -> ConfigError {
    ConfigError::InvalidText {
        source_name: source_name.to_string(),
        field,
        expected,
        found: crate::files::printable(found),
    }
}

fn number_error(
    source_name: &str,
    field: &'static str,
    expected: &'static str,
    found: f64,
) -> ConfigError {
    ConfigError::Invalid {
        source_name: source_name.to_string(),
        error: InvalidParam {
            field,
            expected,
            found,
        },
    }
}

impl RawNode {
    /// The one validating conversion.
    pub fn into_settings(self, source_name: &str) -> Result<NodeSettings, ConfigError> {
        let d = NodeSettings::default();
        let name = self.name.unwrap_or(d.name);
        if !valid_ros_name(&name, false) || name.contains('/') {
            return Err(text_error(
                source_name,
                "node.name",
                "a ROS node name: letters, digits and `_`, not starting with a digit",
                &name,
            ));
        }
        let mut namespace = self.namespace.unwrap_or(d.namespace);
        if namespace.is_empty() {
            namespace = "/".into();
        }
        if !namespace.starts_with('/') {
            namespace.insert(0, '/');
        }
        if !valid_ros_name(&namespace, true) {
            return Err(text_error(
                source_name,
                "node.namespace",
                "a ROS namespace such as `/` or `/husky` (tokens of letters, digits, `_`)",
                &namespace,
            ));
        }
        if let Some(id) = self.domain_id {
            if id > 232 {
                return Err(number_error(
                    source_name,
                    "node.domain_id",
                    "a DDS domain in [0, 232]",
                    f64::from(id),
                ));
            }
        }
        let rate_hz = self.rate_hz.unwrap_or(d.rate_hz);
        if !(rate_hz.is_finite() && (1.0..=1000.0).contains(&rate_hz)) {
            return Err(number_error(
                source_name,
                "node.rate_hz",
                "a rate in [1, 1000] Hz",
                rate_hz,
            ));
        }
        let interfaces = self.interfaces.unwrap_or_default();
        if let Some(bad) = interfaces
            .iter()
            .find(|i| i.is_empty() || i.len() > 15 || i.contains(['/', ' ']))
        {
            return Err(text_error(
                source_name,
                "node.interfaces",
                "network interface names such as `lo` or `eth0`",
                bad,
            ));
        }
        let t = self.topics;
        let topic = |v: Option<String>, default: String, field: &'static str| {
            let v = v.unwrap_or(default);
            if valid_ros_name(&v, false) {
                Ok(v)
            } else {
                Err(text_error(
                    source_name,
                    field,
                    "a ROS topic name such as `cmd_vel_in` or `/diagnostics`",
                    &v,
                ))
            }
        };
        let topics = Topics {
            cmd_in: topic(t.cmd_in, d.topics.cmd_in, "node.topics.cmd_in")?,
            cmd_out: topic(t.cmd_out, d.topics.cmd_out, "node.topics.cmd_out")?,
            odom: topic(t.odom, d.topics.odom, "node.topics.odom")?,
            imu: topic(t.imu, d.topics.imu, "node.topics.imu")?,
            diagnostics: topic(
                t.diagnostics,
                d.topics.diagnostics,
                "node.topics.diagnostics",
            )?,
            state: topic(t.state, d.topics.state, "node.topics.state")?,
            tf_static: topic(t.tf_static, d.topics.tf_static, "node.topics.tf_static")?,
        };
        if topics.cmd_in == topics.cmd_out {
            return Err(text_error(
                source_name,
                "node.topics.cmd_out",
                "a topic different from `node.topics.cmd_in` (the node would feed itself)",
                &topics.cmd_out,
            ));
        }
        let timeout = |v: Option<f64>, default: Option<f64>, field: &'static str| match v {
            None => Ok(default),
            Some(0.0) => Ok(None),
            Some(s) if s.is_finite() && (0.001..=60.0).contains(&s) => Ok(Some(s)),
            Some(s) => Err(number_error(
                source_name,
                field,
                "0 (disabled) or a timeout in [0.001, 60] s",
                s,
            )),
        };
        let timeouts = Timeouts {
            cmd_s: timeout(self.timeouts.cmd_s, d.timeouts.cmd_s, "node.timeouts.cmd_s")?,
            odom_s: timeout(
                self.timeouts.odom_s,
                d.timeouts.odom_s,
                "node.timeouts.odom_s",
            )?,
            imu_s: timeout(self.timeouts.imu_s, d.timeouts.imu_s, "node.timeouts.imu_s")?,
        };
        let idle_zero_s = self.idle_zero_s.unwrap_or(d.idle_zero_s);
        if !(idle_zero_s.is_finite() && (0.0..=10.0).contains(&idle_zero_s)) {
            return Err(number_error(
                source_name,
                "node.idle_zero_s",
                "a duration in [0, 10] s",
                idle_zero_s,
            ));
        }
        let frame_id = self.imu.frame_id.unwrap_or(d.imu.frame_id);
        if !frame_id.is_empty() && !valid_ros_name(&frame_id, false) {
            return Err(text_error(
                source_name,
                "node.imu.frame_id",
                "a frame name such as `base_link` or `imu_0_link` (or empty: no check)",
                &frame_id,
            ));
        }
        let mut rpy = [0.0; 3];
        for (i, deg) in self
            .imu
            .mount_rpy_deg
            .unwrap_or([0.0; 3])
            .into_iter()
            .enumerate()
        {
            if !(deg.is_finite() && (-360.0..=360.0).contains(&deg)) {
                return Err(number_error(
                    source_name,
                    [
                        "node.imu.mount_rpy_deg[0] (roll)",
                        "node.imu.mount_rpy_deg[1] (pitch)",
                        "node.imu.mount_rpy_deg[2] (yaw)",
                    ][i],
                    "an angle in [-360, 360] deg",
                    deg,
                ));
            }
            rpy[i] = deg.to_radians();
        }
        let rpy_rad = self.imu.mount_rpy_deg.map(|_| rpy);
        let kind = |t: RawCommandType| match t {
            RawCommandType::TwistStamped => CommandType::TwistStamped,
            RawCommandType::Twist => CommandType::Twist,
        };
        let both = self.command_type.map_or(CommandType::TwistStamped, kind);
        Ok(NodeSettings {
            name,
            namespace,
            domain_id: self.domain_id,
            rate_hz,
            cmd_in_type: self.cmd_in_type.map_or(both, kind),
            cmd_out_type: self.cmd_out_type.map_or(both, kind),
            on_failure: match self.on_failure {
                None | Some(RawFailurePolicy::PublishZero) => FailurePolicy::PublishZero,
                Some(RawFailurePolicy::StopPublishing) => FailurePolicy::StopPublishing,
            },
            on_idle: match self.on_idle {
                None | Some(RawIdlePolicy::Silent) => IdlePolicy::Silent,
                Some(RawIdlePolicy::PublishZero) => IdlePolicy::PublishZero,
            },
            idle_zero_s,
            use_sim_time: self.use_sim_time.unwrap_or(d.use_sim_time),
            managed: self.managed.unwrap_or(d.managed),
            imu: ImuMount { frame_id, rpy_rad },
            interfaces,
            topics,
            timeouts,
        })
    }
}

/// The absolute ROS name of `topic` in `namespace`: an absolute `topic`
/// as it is, a relative one under the namespace (`/` for none), as rcl
/// resolves them (`cmd_vel` in `/a200_0000` is `/a200_0000/cmd_vel`).
pub fn resolve_topic(namespace: &str, topic: &str) -> String {
    if topic.starts_with('/') {
        return topic.to_string();
    }
    let ns = namespace.trim_end_matches('/');
    if ns.is_empty() {
        format!("/{topic}")
    } else if ns.starts_with('/') {
        format!("{ns}/{topic}")
    } else {
        format!("/{ns}/{topic}")
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn ros_names_follow_the_ros2_rules() {
        assert!(valid_ros_name("cmd_vel_in", false));
        assert!(valid_ros_name("/diagnostics", false));
        assert!(valid_ros_name("rollguard/state", false));
        assert!(valid_ros_name("/", true));
        assert!(!valid_ros_name("/", false));
        assert!(!valid_ros_name("cmd vel", false));
        assert!(!valid_ros_name("1cmd", false));
        assert!(!valid_ros_name("cmd//vel", false));
        assert!(!valid_ros_name("cmd_vel/", false));
        assert!(!valid_ros_name("a__b", false));
    }

    #[test]
    fn defaults_are_the_documented_ones() {
        let s = RawNode::default().into_settings("t").unwrap();
        assert_eq!(s, NodeSettings::default());
        assert_eq!(s.timeouts.odom_s, Some(0.25));
    }

    #[test]
    fn zero_timeout_disables_and_negative_is_an_error() {
        let raw = RawNode {
            timeouts: RawTimeouts {
                cmd_s: Some(0.0),
                odom_s: Some(-1.0),
                imu_s: None,
            },
            ..RawNode::default()
        };
        let e = raw.into_settings("t").unwrap_err().to_string();
        assert!(
            e.contains("node.timeouts.odom_s") && e.contains("-1"),
            "{e}"
        );
    }

    #[test]
    fn command_type_sets_both_ends_and_each_end_can_differ() {
        let raw = RawNode {
            command_type: Some(RawCommandType::Twist),
            cmd_out_type: Some(RawCommandType::TwistStamped),
            ..RawNode::default()
        };
        let s = raw.into_settings("t").unwrap();
        assert_eq!(s.cmd_in_type, CommandType::Twist);
        assert_eq!(s.cmd_out_type, CommandType::TwistStamped);
    }

    #[test]
    fn imu_mount_is_read_in_degrees_and_bad_angles_name_their_axis() {
        let raw = RawNode {
            imu: RawImu {
                frame_id: Some("imu_0_link".into()),
                mount_rpy_deg: Some([180.0, 0.0, 90.0]),
            },
            ..RawNode::default()
        };
        let s = raw.into_settings("t").unwrap();
        assert_eq!(s.imu.frame_id, "imu_0_link");
        let rpy = s.imu.rpy_rad.unwrap();
        assert!((rpy[0] - std::f64::consts::PI).abs() < 1e-12);
        assert!((rpy[2] - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        let raw = RawNode {
            imu: RawImu {
                frame_id: None,
                mount_rpy_deg: Some([0.0, f64::NAN, 0.0]),
            },
            ..RawNode::default()
        };
        let e = raw.into_settings("t").unwrap_err().to_string();
        assert!(e.contains("node.imu.mount_rpy_deg[1] (pitch)"), "{e}");
        let raw = RawNode {
            idle_zero_s: Some(-0.1),
            ..RawNode::default()
        };
        let e = raw.into_settings("t").unwrap_err().to_string();
        assert!(e.contains("node.idle_zero_s") && e.contains("-0.1"), "{e}");
    }

    #[test]
    fn bad_topic_names_name_the_field_and_the_value() {
        let raw = RawNode {
            topics: RawTopics {
                odom: Some("odom topic".into()),
                ..RawTopics::default()
            },
            ..RawNode::default()
        };
        let e = raw.into_settings("t").unwrap_err().to_string();
        assert!(
            e.contains("node.topics.odom") && e.contains("odom topic"),
            "{e}"
        );
    }
}
