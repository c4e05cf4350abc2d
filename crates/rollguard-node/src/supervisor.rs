//! Everything the node does between a message arriving and a command going
//! out, with no DDS in it: input validation and counting, age checks against
//! stamp and arrival, the failure policy, and one call of the core's
//! [`Monitor::step`] per tick. The ROS node and `rollguard replay` both drive
//! this, so a bag replays exactly as the node would have decided.
//!
//! Two clocks, in nanoseconds ([`Now`]): a monotonic one for arrivals, the
//! tick times and the monitor's own clock (seconds since the supervisor was
//! made), and ROS time (system time) only to compare with header stamps. A
//! system-clock step (NTP, chrony at boot) then cannot freeze the monitor or
//! make old messages look fresh. Replay uses the bag's log time for both.

use rollguard_config::{FailurePolicy, IdlePolicy, NodeSettings, Timeouts};
use rollguard_core::monitor::{SPECIFIC_FORCE_MAX_MPS2, YAW_RATE_MAX_RADPS};
use rollguard_core::{
    Attitude, Decision, MeasuredState, Monitor, Platform, Reason, Settings, SetupError, Twist,
};

/// Commands beyond this multiple of the platform's limits are not plausible
/// and are rejected (a stop until a valid one arrives); between the limit and
/// this the monitor saturates them to the limit, as the platform's own
/// controller would, and says so (`command_saturated`).
pub const PLAUSIBLE_FACTOR: f64 = rollguard_core::monitor::COMMAND_REFUSE_FACTOR;

/// Odometry beyond this multiple of the platform's limits is a sensor fault:
/// the sample is rejected and counted, and the last valid one ages toward
/// its timeout.
pub const ODOMETRY_PLAUSIBLE_FACTOR: f64 = rollguard_core::monitor::MEASURED_RANGE_FACTOR;

/// The body frame (REP-105), which the IMU mount is relative to.
pub const BODY_FRAME: &str = "base_link";

/// A quaternion whose norm is further than this from 1 is rejected.
pub const QUATERNION_NORM_TOLERANCE: f64 = 0.1;

/// The three inputs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Input {
    /// `cmd_vel_in`.
    Command,
    /// `odom`.
    Odometry,
    /// `imu`.
    Imu,
}

impl Input {
    /// Short name used in reason codes and diagnostics keys.
    pub fn as_str(self) -> &'static str {
        match self {
            Input::Command => "command",
            Input::Odometry => "odometry",
            Input::Imu => "imu",
        }
    }
}

/// Why a message was not used.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum Rejection {
    /// A field is NaN or infinite.
    #[error("{input} field `{field}` is not finite ({value})", input = .input.as_str())]
    NonFinite {
        /// Which input.
        input: Input,
        /// Which field.
        field: &'static str,
        /// The value.
        value: f64,
    },
    /// A field is beyond any plausible value.
    #[error("{input} field `{field}` = {value} is beyond the plausible ±{limit}", input = .input.as_str())]
    Implausible {
        /// Which input.
        input: Input,
        /// Which field.
        field: &'static str,
        /// The value.
        value: f64,
        /// The bound.
        limit: f64,
    },
    /// The IMU orientation is not a unit quaternion.
    #[error("imu orientation has norm {norm:.3}, expected 1")]
    NotUnitQuaternion {
        /// Its norm.
        norm: f64,
    },
    /// The IMU's frame is not the body's and its mounting is not known yet:
    /// neither `[node.imu] mount_rpy_deg` nor a `base_link` → frame chain on
    /// `/tf_static`.
    #[error("imu frame `{frame}`: its mounting on base_link is unknown (no base_link -> {frame} on tf_static yet, and no [node.imu] mount_rpy_deg)")]
    MountUnknown {
        /// The IMU's frame.
        frame: String,
    },
    /// The IMU gives no orientation: `orientation_covariance[0]` is −1
    /// (REP-145) or the quaternion is all zeros, as raw IMU drivers publish.
    /// The monitor needs the attitude: run an orientation filter
    /// (imu_filter_madgwick, as Clearpath does for its other platforms) and
    /// point `[node.topics] imu` at its output.
    #[error("imu publishes no orientation ({why}); rollguard needs the attitude: run an orientation filter such as imu_filter_madgwick and subscribe to its output")]
    NoOrientation {
        /// What said so.
        why: &'static str,
    },
    /// The message repeats the stamp of the one held: a duplicate, or a
    /// publisher stuck on one stamp. Ignored (counted as `ignored`), so it
    /// cannot make the input look fresh.
    #[error("{input} message repeats the stamp of the one held; ignored", input = .input.as_str())]
    RepeatedStamp {
        /// Which input.
        input: Input,
    },
    /// The message is older than the one held and, by its own stamp, older
    /// than the input's timeout: it arrived late. Ignored (counted as
    /// `ignored`), so it cannot displace the fresher one.
    #[error("{input} message is {age_s:.3} s old (timeout {timeout_s} s) and older than the one held; ignored", input = .input.as_str())]
    Late {
        /// Which input.
        input: Input,
        /// Its age by its stamp, s.
        age_s: f64,
        /// The input's timeout, s.
        timeout_s: f64,
    },
}

/// Why the inputs do not allow a normal tick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum InputFault {
    /// No valid message yet.
    Missing(Input),
    /// The last valid message is older than its timeout.
    Stale {
        /// Which input.
        input: Input,
        /// Its age, s (the larger of stamp age and arrival age).
        age_s: f64,
    },
    /// The last command was rejected: stop until a valid one arrives.
    RejectedCommand,
    /// The node's lifecycle state is not `active`: commands are not
    /// forwarded; the stop goes out, then nothing (as an idle source).
    Inactive,
}

impl InputFault {
    /// Machine-readable code.
    pub fn code(&self) -> &'static str {
        match self {
            InputFault::Missing(Input::Command) => "no_command",
            InputFault::Missing(Input::Odometry) => "no_odometry",
            InputFault::Missing(Input::Imu) => "no_imu",
            InputFault::Stale {
                input: Input::Command,
                ..
            } => "stale_command",
            InputFault::Stale {
                input: Input::Odometry,
                ..
            } => "stale_odometry",
            InputFault::Stale {
                input: Input::Imu, ..
            } => "stale_imu",
            InputFault::RejectedCommand => "rejected_command",
            InputFault::Inactive => "inactive",
        }
    }
}

impl std::fmt::Display for InputFault {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            InputFault::Missing(Input::Command) => f.write_str("no command received yet; stop"),
            InputFault::Missing(Input::Imu) => f.write_str(
                "no valid imu message yet; fail-safe brake (a stock Husky A200 has no IMU: \
                 add one in robot.yaml, or check [node.topics] imu)",
            ),
            InputFault::Missing(i) => write!(f, "no {} received yet; fail-safe brake", i.as_str()),
            InputFault::Stale {
                input: Input::Command,
                age_s,
            } => write!(f, "command is {age_s:.3} s old; stop"),
            InputFault::Stale { input, age_s } => {
                write!(f, "{} is {age_s:.3} s old; fail-safe brake", input.as_str())
            }
            InputFault::RejectedCommand => f.write_str("last command was rejected; stop"),
            InputFault::Inactive => {
                f.write_str("lifecycle state is not active: stop, then no commands until activated")
            }
        }
    }
}

/// Per-input counts.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Counts {
    /// Messages accepted.
    pub accepted: u64,
    /// Messages rejected (non-finite, implausible).
    pub rejected: u64,
    /// Messages that could not be decoded at all.
    pub malformed: u64,
    /// Valid messages not used because of their stamp
    /// ([`Rejection::RepeatedStamp`], [`Rejection::Late`]).
    pub ignored: u64,
}

/// Counts for all inputs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Counters {
    /// `cmd_vel_in`.
    pub command: Counts,
    /// `odom`.
    pub odometry: Counts,
    /// `imu`.
    pub imu: Counts,
}

impl Counters {
    fn of(&mut self, input: Input) -> &mut Counts {
        match input {
            Input::Command => &mut self.command,
            Input::Odometry => &mut self.odometry,
            Input::Imu => &mut self.imu,
        }
    }
}

/// `diagnostic_msgs/DiagnosticStatus` levels.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Level {
    /// Passing, safeable.
    Ok = 0,
    /// Limiting, critical, or holding an intervention.
    Warn = 1,
    /// Braking.
    Error = 2,
    /// An input is missing or stale.
    Stale = 3,
}

/// One tick's outcome.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tick {
    /// The proposed command after validation (a stop when the command input
    /// failed), REP-103.
    pub proposed: Twist,
    /// The monitor's decision (a fail-safe decision when odometry or IMU
    /// failed).
    pub decision: Decision,
    /// Which input failed, if one did.
    pub fault: Option<InputFault>,
    /// What to publish on `cmd_vel_out`; `None` under `stop-publishing`
    /// while an input has failed, and under `on_idle = "silent"` once the
    /// command source is idle and the stop done.
    pub publish: Option<Twist>,
    /// Diagnostic level.
    pub level: Level,
    /// False while the `enabled` parameter is off: `publish` is then the
    /// command as proposed, and `decision` only what the monitor would do.
    pub enabled: bool,
}

impl Tick {
    /// The reason code: the input fault's if there is one, else the
    /// monitor's.
    pub fn reason_code(&self) -> &'static str {
        if !self.enabled {
            return "monitor_disabled";
        }
        match &self.fault {
            Some(f) => f.code(),
            None => self.decision.reason.code(),
        }
    }

    /// The reason in words.
    pub fn reason_text(&self) -> String {
        if !self.enabled {
            return "monitor disabled (parameter `enabled` = false): commands pass unchanged, \
                    non-finite or implausible ones excepted"
                .into();
        }
        match &self.fault {
            Some(f) => f.to_string(),
            None => self.decision.reason.to_string(),
        }
    }
}

/// One instant on the node's two clocks, ns.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Now {
    /// Monotonic clock: arrivals, ticks, the monitor's time.
    pub mono_ns: i64,
    /// ROS time (system clock): compared with header stamps only.
    pub ros_ns: i64,
}

impl Now {
    /// Both clocks at `ns` (replay, tests).
    pub fn same(ns: i64) -> Self {
        Self {
            mono_ns: ns,
            ros_ns: ns,
        }
    }
}

#[derive(Clone, Copy, Debug)]
struct Latest<T> {
    value: T,
    stamp_ns: Option<i64>,
    arrival_ns: i64,
}

impl<T> Latest<T> {
    /// Age, s: the larger of now − stamp (ROS time, when stamped) and
    /// now − arrival (monotonic).
    fn age_s(&self, now: Now) -> f64 {
        let arrival = (now.mono_ns - self.arrival_ns) as f64 * 1e-9;
        let stamp = self
            .stamp_ns
            .map_or(f64::NEG_INFINITY, |s| (now.ros_ns - s) as f64 * 1e-9);
        arrival.max(stamp).max(0.0)
    }
}

use crate::mount::{quat_from_rpy, quat_mul, rotate};

/// The node's logic without the transport.
pub struct Supervisor {
    monitor: Monitor,
    timeouts: Timeouts,
    on_failure: FailurePolicy,
    on_idle: IdlePolicy,
    idle_zero_ns: i64,
    /// Since when (monotonic ns) the output has been zero with the command
    /// source idle.
    idle_zero_since_ns: Option<i64>,
    /// `base_link` → IMU frame rotation, `[x, y, z, w]`; identity when the
    /// IMU is aligned with the body; `None` while it is to come from
    /// `/tf_static` and has not (the IMU is refused meanwhile).
    imu_mount: Option<[f64; 4]>,
    imu_frame: String,
    /// The last IMU frame seen that is not the expected one.
    imu_frame_seen: Option<String>,
    enabled: bool,
    /// Lifecycle state `active`.
    active: bool,
    /// Settings asked for (`mode`, `rho_max` parameters), applied once the
    /// command source is idle and the output zero.
    pending: Option<Settings>,
    epoch_ns: i64,
    command: Option<Latest<Twist>>,
    command_rejected: bool,
    odometry: Option<Latest<Twist>>,
    imu: Option<Latest<Attitude>>,
    counters: Counters,
    last_rejection: Option<Rejection>,
}

fn check_finite(input: Input, fields: &[(&'static str, f64)]) -> Result<(), Rejection> {
    match fields.iter().find(|(_, x)| !x.is_finite()) {
        Some(&(field, value)) => Err(Rejection::NonFinite {
            input,
            field,
            value,
        }),
        None => Ok(()),
    }
}

/// `value` if it is within `factor` × `limit`.
fn check_plausible(
    input: Input,
    field: &'static str,
    value: f64,
    limit: f64,
    factor: f64,
) -> Result<f64, Rejection> {
    let bound = factor * limit;
    if value.abs() > bound {
        return Err(Rejection::Implausible {
            input,
            field,
            value,
            limit: bound,
        });
    }
    Ok(value)
}
impl Supervisor {
    /// A supervisor whose monitor clock starts at `start_ns` (monotonic).
    pub fn new(
        platform: Platform,
        settings: Settings,
        node: &NodeSettings,
        start_ns: i64,
    ) -> Result<Self, SetupError> {
        Ok(Self {
            monitor: Monitor::new(platform, settings)?,
            timeouts: node.timeouts,
            on_failure: node.on_failure,
            on_idle: node.on_idle,
            idle_zero_ns: (node.idle_zero_s * 1e9) as i64,
            idle_zero_since_ns: None,
            imu_mount: match (node.imu.rpy_rad, node.imu.frame_id.as_str()) {
                (Some(rpy), _) => Some(quat_from_rpy(rpy)),
                (None, "" | BODY_FRAME) => Some([0.0, 0.0, 0.0, 1.0]),
                (None, _) => None,
            },
            imu_frame: node.imu.frame_id.clone(),
            imu_frame_seen: None,
            enabled: true,
            active: true,
            pending: None,
            epoch_ns: start_ns,
            command: None,
            command_rejected: false,
            odometry: None,
            imu: None,
            counters: Counters::default(),
            last_rejection: None,
        })
    }

    /// The monitor's clock at a monotonic time: seconds since the epoch.
    fn monitor_time_s(&self, mono_ns: i64) -> f64 {
        (mono_ns - self.epoch_ns) as f64 * 1e-9
    }

    /// The platform's speed and turn-rate limits, m/s and rad/s.
    fn limits(&self) -> (f64, f64) {
        let l = &self.monitor.platform().limits;
        (l.v_max_mps, l.w_max_radps)
    }

    /// Switches the monitor off (commands pass unchanged, non-finite or
    /// implausible ones still refused) or on again. Switched on, it starts
    /// afresh (`Monitor::reset`): what it decided while off was never
    /// published, and its ramps must start from the measured speed, not
    /// from those decisions.
    pub fn set_enabled(&mut self, on: bool) {
        if on && !self.enabled {
            self.monitor.reset();
        }
        self.enabled = on;
    }

    /// The lifecycle state is `active` (true), or not: then commands are
    /// not forwarded, and the tick that leaves `active` starts the
    /// controlled stop, as when the command source falls idle.
    pub fn set_active(&mut self, active: bool) {
        self.active = active;
    }

    /// Whether the monitor is on.
    pub fn enabled(&self) -> bool {
        self.enabled
    }

    /// The settings in force.
    pub fn settings(&self) -> &Settings {
        self.monitor.settings()
    }

    /// Asks for new settings (the `mode` and `rho_max` parameters): checked
    /// now, applied at the first tick with the command source idle and the
    /// output zero, so that the monitor (its holds, ramps and observer) is
    /// never rebuilt under a moving robot. Asking for the settings in force
    /// withdraws a pending request.
    pub fn request_settings(&mut self, settings: Settings) -> Result<(), SetupError> {
        settings.validate().map_err(SetupError::Settings)?;
        self.pending = (settings != *self.monitor.settings()).then_some(settings);
        Ok(())
    }

    /// Settings asked for and not yet applied.
    pub fn pending_settings(&self) -> Option<&Settings> {
        self.pending.as_ref()
    }

    /// The counts so far.
    pub fn counters(&self) -> Counters {
        self.counters
    }

    /// The most recent rejection, for diagnostics.
    pub fn last_rejection(&self) -> Option<&Rejection> {
        self.last_rejection.as_ref()
    }

    /// Whether the IMU mount still has to come from `/tf_static`.
    pub fn needs_imu_mount(&self) -> bool {
        self.imu_mount.is_none()
    }

    /// The `base_link` → IMU-frame rotation read from `/tf_static`: used for
    /// every IMU message from now on (the config's, if it gave one, wins:
    /// this is then ignored).
    pub fn set_imu_mount_from_tf(&mut self, q: [f64; 4]) {
        if self.imu_mount.is_none() {
            self.imu_mount = Some(q);
        }
    }

    /// The IMU frame the mount is for.
    pub fn imu_frame(&self) -> &str {
        &self.imu_frame
    }

    /// An IMU frame other than `[node.imu] frame_id`, if one was seen: the
    /// messages are used, rotated by the configured mount, and diagnostics
    /// say so.
    pub fn unexpected_imu_frame(&self) -> Option<(&str, &str)> {
        self.imu_frame_seen
            .as_deref()
            .map(|seen| (seen, self.imu_frame.as_str()))
    }

    /// A message on `input` could not be decoded.
    pub fn count_malformed(&mut self, input: Input) {
        self.counters.of(input).malformed += 1;
    }

    fn accept<T>(&mut self, input: Input, r: Result<T, Rejection>) -> Result<T, Rejection> {
        match r {
            Ok(v) => {
                self.counters.of(input).accepted += 1;
                Ok(v)
            }
            Err(e) => {
                self.counters.of(input).rejected += 1;
                self.last_rejection = Some(e.clone());
                Err(e)
            }
        }
    }

    /// Whether a valid message stamped `stamp_ns`, arriving at `arrival`,
    /// may replace `held`. Not when it repeats the held stamp (a duplicate,
    /// or a publisher stuck on one stamp, perhaps one ahead of this clock,
    /// where the stamp's age cannot grow: refreshing its arrival would keep
    /// a stuck stream fresh for ever), nor when it is older than the held
    /// message and, by its own stamp, already past the input's timeout (a
    /// late message must not displace fresher data and fail the input).
    /// Every other message replaces the held one, older stamps included: a
    /// system-clock step back moves every later stamp back too, and
    /// ignoring those would freeze the monitor.
    fn stamp_order<T>(
        held: &Option<Latest<T>>,
        input: Input,
        stamp_ns: Option<i64>,
        arrival: Now,
        timeout_s: Option<f64>,
    ) -> Result<(), Rejection> {
        let (Some(stamp), Some(held_stamp)) = (stamp_ns, held.as_ref().and_then(|l| l.stamp_ns))
        else {
            return Ok(());
        };
        if stamp == held_stamp {
            return Err(Rejection::RepeatedStamp { input });
        }
        let age_s = (arrival.ros_ns - stamp) as f64 * 1e-9;
        match timeout_s {
            Some(timeout_s) if stamp < held_stamp && age_s > timeout_s => Err(Rejection::Late {
                input,
                age_s,
                timeout_s,
            }),
            _ => Ok(()),
        }
    }

    /// Counts a valid message that its stamp makes unusable.
    fn ignore(&mut self, input: Input, why: Rejection) -> Result<(), Rejection> {
        self.counters.of(input).ignored += 1;
        Err(why)
    }

    /// [`Self::on_command_at`] for a message that arrived at `arrival_ns` on
    /// a single clock (replay's log time; tests).
    pub fn on_command(
        &mut self,
        arrival_ns: i64,
        stamp_ns: Option<i64>,
        twist: &crate::msgs::Twist,
    ) -> Result<(), Rejection> {
        self.on_command_at(Now::same(arrival_ns), stamp_ns, twist)
    }

    /// A proposed command that arrived at `arrival`: every field of the
    /// message must be finite (`fields`), forward speed and turn rate
    /// plausible. A rejected command stops the vehicle until a valid one
    /// arrives; one whose stamp repeats the held command's, or is late
    /// (see `stamp_order`), is ignored and changes nothing.
    pub fn on_command_at(
        &mut self,
        arrival: Now,
        stamp_ns: Option<i64>,
        twist: &crate::msgs::Twist,
    ) -> Result<(), Rejection> {
        let (v_max, w_max) = self.limits();
        let r = twist_fields(Input::Command, twist).and_then(|_| {
            // Passed on as asked: the monitor saturates what exceeds the
            // limits (and says so in its reason).
            Ok(Twist {
                v_mps: check_plausible(
                    Input::Command,
                    "linear.x",
                    twist.linear.x,
                    v_max,
                    PLAUSIBLE_FACTOR,
                )?,
                w_radps: check_plausible(
                    Input::Command,
                    "angular.z",
                    twist.angular.z,
                    w_max,
                    PLAUSIBLE_FACTOR,
                )?,
            })
        });
        if r.is_ok() {
            let order = Self::stamp_order(
                &self.command,
                Input::Command,
                stamp_ns,
                arrival,
                self.timeouts.cmd_s,
            );
            if let Err(why) = order {
                return self.ignore(Input::Command, why);
            }
        }
        match self.accept(Input::Command, r) {
            Ok(value) => {
                self.command = Some(Latest {
                    value,
                    stamp_ns,
                    arrival_ns: arrival.mono_ns,
                });
                self.command_rejected = false;
                Ok(())
            }
            Err(e) => {
                self.command_rejected = true;
                Err(e)
            }
        }
    }

    /// [`Self::on_odometry_at`] for a message that arrived at `arrival_ns`
    /// on a single clock (replay's log time; tests).
    pub fn on_odometry(
        &mut self,
        arrival_ns: i64,
        stamp_ns: Option<i64>,
        twist: &crate::msgs::Twist,
    ) -> Result<(), Rejection> {
        self.on_odometry_at(Now::same(arrival_ns), stamp_ns, twist)
    }

    /// Odometry that arrived at `arrival`: the body-frame twist gives the
    /// measured speed and turn rate. A repeated or late stamp
    /// (see `stamp_order`) is ignored.
    pub fn on_odometry_at(
        &mut self,
        arrival: Now,
        stamp_ns: Option<i64>,
        twist: &crate::msgs::Twist,
    ) -> Result<(), Rejection> {
        let (v_max, w_max) = self.limits();
        let r = twist_fields(Input::Odometry, twist).and_then(|_| {
            // Measured values are not saturated: only implausible ones go.
            let l = &self.monitor.platform().limits;
            Ok(Twist {
                v_mps: check_plausible(
                    Input::Odometry,
                    "twist.linear.x",
                    twist.linear.x,
                    v_max.max(l.wheel_speed_max_mps),
                    ODOMETRY_PLAUSIBLE_FACTOR,
                )?,
                w_radps: check_plausible(
                    Input::Odometry,
                    "twist.angular.z",
                    twist.angular.z,
                    w_max,
                    ODOMETRY_PLAUSIBLE_FACTOR,
                )?,
            })
        });
        if r.is_ok() {
            let order = Self::stamp_order(
                &self.odometry,
                Input::Odometry,
                stamp_ns,
                arrival,
                self.timeouts.odom_s,
            );
            if let Err(why) = order {
                return self.ignore(Input::Odometry, why);
            }
        }
        let value = self.accept(Input::Odometry, r)?;
        self.odometry = Some(Latest {
            value,
            stamp_ns,
            arrival_ns: arrival.mono_ns,
        });
        Ok(())
    }

    /// [`Self::on_imu_at`] for a message that arrived at `arrival_ns` on a
    /// single clock (replay's log time; tests).
    pub fn on_imu(
        &mut self,
        arrival_ns: i64,
        stamp_ns: Option<i64>,
        q: &crate::msgs::Quaternion,
    ) -> Result<(), Rejection> {
        self.on_imu_at(Now::same(arrival_ns), stamp_ns, q)
    }

    /// IMU orientation (body in the world frame, z up) that arrived at
    /// `arrival` gives the terrain attitude, the chassis taken to sit on
    /// the local plane. A repeated or late stamp (see `stamp_order`) is
    /// ignored (and its specific force should be too: the caller feeds
    /// [`Self::on_specific_force`] only when this returns `Ok`).
    pub fn on_imu_at(
        &mut self,
        arrival: Now,
        stamp_ns: Option<i64>,
        q: &crate::msgs::Quaternion,
    ) -> Result<(), Rejection> {
        let r = check_finite(
            Input::Imu,
            &[
                ("orientation.x", q.x),
                ("orientation.y", q.y),
                ("orientation.z", q.z),
                ("orientation.w", q.w),
            ],
        )
        .and_then(|_| {
            let Some(m) = self.imu_mount else {
                return Err(Rejection::MountUnknown {
                    frame: self.imu_frame.clone(),
                });
            };
            let norm = (q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w).sqrt();
            if norm < 0.5 {
                return Err(Rejection::NoOrientation {
                    why: "a zero quaternion",
                });
            }
            if (norm - 1.0).abs() > QUATERNION_NORM_TOLERANCE {
                return Err(Rejection::NotUnitQuaternion { norm });
            }
            // The IMU frame's orientation in the world, then the body's:
            // q_world_body = q_world_imu ⊗ q_body_imu*.
            let [x, y, z, w] = quat_mul(
                [q.x / norm, q.y / norm, q.z / norm, q.w / norm],
                [-m[0], -m[1], -m[2], m[3]],
            );
            Attitude::from_quaternion(x, y, z, w).map_err(|_| Rejection::NotUnitQuaternion { norm })
        });
        if r.is_ok() {
            let order = Self::stamp_order(
                &self.imu,
                Input::Imu,
                stamp_ns,
                arrival,
                self.timeouts.imu_s,
            );
            if let Err(why) = order {
                return self.ignore(Input::Imu, why);
            }
        }
        let value = self.accept(Input::Imu, r)?;
        self.imu = Some(Latest {
            value,
            stamp_ns,
            arrival_ns: arrival.mono_ns,
        });
        Ok(())
    }

    /// [`Self::on_imu_message_at`] on a single clock (replay's log time).
    pub fn on_imu_message(
        &mut self,
        arrival_ns: i64,
        stamp_ns: Option<i64>,
        imu: &crate::msgs::Imu,
    ) -> Result<(), Rejection> {
        self.on_imu_message_at(Now::same(arrival_ns), stamp_ns, imu)
    }

    /// A whole IMU message, as the node and replay receive it: its frame is
    /// checked against `[node.imu] frame_id` (another frame is used, rotated
    /// by the configured mount, and reported), an orientation the message
    /// says it lacks (`orientation_covariance[0]` = −1) is rejected, then
    /// the orientation ([`Self::on_imu_at`]) and, when that is used, the
    /// specific force ([`Self::on_specific_force`]) and the yaw rate
    /// ([`Self::on_angular_velocity`]).
    pub fn on_imu_message_at(
        &mut self,
        arrival: Now,
        stamp_ns: Option<i64>,
        imu: &crate::msgs::Imu,
    ) -> Result<(), Rejection> {
        let frame = &imu.header.frame_id;
        if !self.imu_frame.is_empty() && *frame != self.imu_frame {
            // Kept whole only when short: a name is for reading.
            let shown = if frame.len() <= 128 {
                frame.as_str()
            } else {
                "(a frame name over 128 bytes)"
            };
            if self.imu_frame_seen.as_deref() != Some(shown) {
                self.imu_frame_seen = Some(shown.to_string());
            }
        }
        if imu.orientation_covariance[0] == -1.0 {
            return self.accept(
                Input::Imu,
                Err(Rejection::NoOrientation {
                    why: "orientation_covariance[0] = -1",
                }),
            );
        }
        self.on_imu_at(arrival, stamp_ns, &imu.orientation)?;
        self.on_specific_force(arrival.mono_ns, imu)?;
        self.on_angular_velocity(arrival.mono_ns, imu)
    }

    /// An IMU message's `angular_velocity` in the body frame (the mount
    /// applied), for the check (`Monitor::observe_angular_velocity`): its
    /// yaw rate as a start turn rate beside the odometry's (a chassis
    /// slewing while its wheels stop), its roll and pitch rates as the
    /// energy of a chassis already tipping. Skipped when the message says it carries none
    /// (`covariance[0]` = −1). A non-finite or implausible value (beyond
    /// `rollguard_core::monitor::YAW_RATE_MAX_RADPS`) is rejected and
    /// counted with the IMU's rejections, and makes the monitor fail safe
    /// until a plausible one arrives.
    pub fn on_angular_velocity(
        &mut self,
        arrival_ns: i64,
        imu: &crate::msgs::Imu,
    ) -> Result<(), Rejection> {
        if imu.angular_velocity_covariance[0] == -1.0 {
            return Ok(());
        }
        let w = &imu.angular_velocity;
        let t_s = self.monitor_time_s(arrival_ns);
        let Some(mount) = self.imu_mount else {
            return Ok(());
        };
        let rate_body = rotate(mount, [w.x, w.y, w.z]);
        let result = self.monitor.observe_angular_velocity(t_s, rate_body);
        let fields = [
            ("angular_velocity.x", w.x),
            ("angular_velocity.y", w.y),
            ("angular_velocity.z", w.z),
        ];
        self.imu_rejection(result, fields, YAW_RATE_MAX_RADPS, "angular_velocity")
    }

    /// A monitor's rejection of an IMU field as the node's [`Rejection`],
    /// naming the first of `fields` that is non-finite or beyond `limit`
    /// (else `whole`), counted with the IMU's rejections.
    fn imu_rejection(
        &mut self,
        result: Result<(), Reason>,
        fields: [(&'static str, f64); 3],
        limit: f64,
        whole: &'static str,
    ) -> Result<(), Rejection> {
        let Err(reason) = result else {
            return Ok(());
        };
        let (field, value) = fields
            .into_iter()
            .find(|(_, x)| !x.is_finite() || x.abs() > limit)
            .unwrap_or((whole, f64::NAN));
        let e = match reason {
            Reason::OutOfRange { limit, .. } => Rejection::Implausible {
                input: Input::Imu,
                field,
                value,
                limit,
            },
            _ => Rejection::NonFinite {
                input: Input::Imu,
                field,
                value,
            },
        };
        self.counters.imu.rejected += 1;
        self.last_rejection = Some(e.clone());
        Err(e)
    }

    /// An IMU message's `linear_acceleration` (the specific force, gravity
    /// included, REP-145), for the monitor's measured-load observer. Skipped
    /// when the message says it carries none (`covariance[0]` = −1). A
    /// non-finite or implausible value (an axis beyond
    /// `rollguard_core::monitor::SPECIFIC_FORCE_MAX_MPS2`) is rejected and
    /// counted with the IMU's rejections, and makes the monitor fail safe
    /// until a plausible one arrives; it never reaches the observer.
    pub fn on_specific_force(
        &mut self,
        arrival_ns: i64,
        imu: &crate::msgs::Imu,
    ) -> Result<(), Rejection> {
        if imu.linear_acceleration_covariance[0] == -1.0 {
            return Ok(());
        }
        let a = &imu.linear_acceleration;
        let t_s = self.monitor_time_s(arrival_ns);
        // Measured in the IMU frame; the observer wants the body's.
        let Some(mount) = self.imu_mount else {
            return Ok(());
        };
        let f_body = rotate(mount, [a.x, a.y, a.z]);
        let result = self.monitor.observe_specific_force(t_s, f_body);
        let fields = [
            ("linear_acceleration.x", a.x),
            ("linear_acceleration.y", a.y),
            ("linear_acceleration.z", a.z),
        ];
        self.imu_rejection(
            result,
            fields,
            SPECIFIC_FORCE_MAX_MPS2,
            "linear_acceleration",
        )
    }

    fn freshness<T: Copy>(
        latest: &Option<Latest<T>>,
        input: Input,
        timeout_s: Option<f64>,
        now: Now,
    ) -> Result<(T, f64), InputFault> {
        let Some(l) = latest else {
            return Err(InputFault::Missing(input));
        };
        let age_s = l.age_s(now);
        match timeout_s {
            Some(t) if age_s > t => Err(InputFault::Stale { input, age_s }),
            _ => Ok((l.value, age_s)),
        }
    }

    /// Whether, under [`IdlePolicy::Silent`], the node has nothing more to
    /// publish: the command source is idle (no command yet, or the last one
    /// stale), the output is zero and has been for `idle_zero_s` (at once
    /// when no command ever came: the node never moved the robot). Until
    /// then the stop goes out, so a source that falls silent mid-drive
    /// still gets its controlled stop.
    fn idle_and_done(&mut self, command_idle: bool, out: Twist, mono_ns: i64) -> bool {
        let stopped = out.v_mps.abs() < 1e-9 && out.w_radps.abs() < 1e-9;
        if self.on_idle == IdlePolicy::PublishZero || !command_idle || !stopped {
            self.idle_zero_since_ns = None;
            return false;
        }
        if self.command.is_none() {
            return true;
        }
        let since = *self.idle_zero_since_ns.get_or_insert(mono_ns);
        mono_ns - since > self.idle_zero_ns
    }

    /// One decision at `now`.
    pub fn tick(&mut self, now: Now) -> Tick {
        let now_s = self.monitor_time_s(now.mono_ns);
        let mut fault = None;
        let mut command_idle = false;
        let proposed = if !self.active {
            fault = Some(InputFault::Inactive);
            command_idle = true;
            Twist::ZERO
        } else if self.command_rejected {
            fault = Some(InputFault::RejectedCommand);
            Twist::ZERO
        } else {
            match Self::freshness(&self.command, Input::Command, self.timeouts.cmd_s, now) {
                Ok((c, _)) => c,
                Err(f) => {
                    fault = Some(f);
                    command_idle = true;
                    Twist::ZERO
                }
            }
        };
        let odom = Self::freshness(&self.odometry, Input::Odometry, self.timeouts.odom_s, now);
        let imu = Self::freshness(&self.imu, Input::Imu, self.timeouts.imu_s, now);
        let decision = match (odom, imu) {
            (Ok((twist, odom_age_s)), Ok((attitude, imu_age_s))) => {
                let state = MeasuredState {
                    twist,
                    attitude,
                    stamp_s: now_s - odom_age_s.max(imu_age_s),
                };
                self.monitor.step(now_s, &state, proposed)
            }
            (odom @ Err(f), _) | (odom, Err(f)) => {
                // A measurement fault outranks a command fault: it is why the
                // monitor cannot judge at all. The monitor's fail-safe is the
                // controlled stop from the best speed it still has (fresh
                // odometry when only the IMU failed).
                fault = Some(f);
                let age_s = match f {
                    InputFault::Stale { age_s, .. } => age_s,
                    _ => f64::INFINITY,
                };
                let measured_v = odom.ok().map(|(t, _)| t.v_mps);
                self.monitor
                    .step_fail_safe(now_s, Reason::StaleState { age_s }, measured_v)
            }
        };
        let publish = if self.enabled {
            match (fault, self.on_failure) {
                (Some(_), FailurePolicy::StopPublishing) => None,
                _ => Some(decision.output),
            }
        } else if command_idle || matches!(fault, Some(InputFault::RejectedCommand)) {
            Some(Twist::ZERO)
        } else {
            Some(proposed)
        }
        .filter(|out| !self.idle_and_done(command_idle, *out, now.mono_ns));
        if command_idle && publish.is_none_or(|o| o == Twist::ZERO) {
            if let Some(settings) = self.pending.take() {
                let platform = *self.monitor.platform();
                match Monitor::new(platform, settings) {
                    Ok(m) => self.monitor = m,
                    // Checked when asked for; kept as it was otherwise.
                    Err(_) => self.pending = None,
                }
            }
        }
        let level = match (&fault, decision.action) {
            _ if !self.enabled => Level::Warn,
            (Some(InputFault::Missing(Input::Command)), _) => Level::Ok,
            (
                Some(InputFault::Stale {
                    input: Input::Command,
                    ..
                }),
                _,
            ) => Level::Warn,
            (Some(InputFault::RejectedCommand), _) => Level::Error,
            (Some(InputFault::Inactive), _) => Level::Warn,
            (Some(_), _) => Level::Stale,
            // A pass in an unsafe state (`risk_lowering`) is still an
            // unsafe state: ERROR, as a brake there would be.
            (None, rollguard_core::Action::Pass) => match decision.class {
                rollguard_core::Class::Safeable => Level::Ok,
                rollguard_core::Class::Unsafe => Level::Error,
                _ => Level::Warn,
            },
            (None, rollguard_core::Action::Limit) => Level::Warn,
            (None, rollguard_core::Action::Brake) => Level::Error,
        };
        Tick {
            proposed,
            decision,
            fault,
            publish,
            level,
            enabled: self.enabled,
        }
    }
}

fn twist_fields(input: Input, t: &crate::msgs::Twist) -> Result<(), Rejection> {
    check_finite(
        input,
        &[
            ("linear.x", t.linear.x),
            ("linear.y", t.linear.y),
            ("linear.z", t.linear.z),
            ("angular.x", t.angular.x),
            ("angular.y", t.angular.y),
            ("angular.z", t.angular.z),
        ],
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msgs;
    use rollguard_core::{Action, Class};

    const MS: i64 = 1_000_000;

    fn husky() -> Platform {
        rollguard_config::load_platform("husky").unwrap().platform
    }

    fn sup(policy: FailurePolicy) -> Supervisor {
        let node = NodeSettings {
            on_failure: policy,
            ..NodeSettings::default()
        };
        Supervisor::new(husky(), Settings::default(), &node, 0).unwrap()
    }

    fn level_quat() -> msgs::Quaternion {
        msgs::Quaternion::default()
    }

    /// Roll of `deg` about the body x axis: the left side up, a side slope.
    fn side_slope_quat(deg: f64) -> msgs::Quaternion {
        let h = deg.to_radians() / 2.0;
        msgs::Quaternion {
            x: h.sin(),
            y: 0.0,
            z: 0.0,
            w: h.cos(),
        }
    }

    fn feed(s: &mut Supervisor, t_ns: i64, cmd: (f64, f64), meas: (f64, f64), q: msgs::Quaternion) {
        s.on_command(t_ns, Some(t_ns), &msgs::Twist::planar(cmd.0, cmd.1))
            .unwrap();
        s.on_odometry(t_ns, Some(t_ns), &msgs::Twist::planar(meas.0, meas.1))
            .unwrap();
        s.on_imu(t_ns, Some(t_ns), &q).unwrap();
    }

    #[test]
    fn flat_ground_passes_the_command_through_unchanged() {
        let mut s = sup(FailurePolicy::PublishZero);
        feed(&mut s, 10 * MS, (0.5, 0.3), (0.5, 0.3), level_quat());
        let t = s.tick(Now::same(20 * MS));
        assert_eq!(t.fault, None);
        assert_eq!(t.decision.action, Action::Pass);
        assert_eq!(
            t.publish,
            Some(Twist {
                v_mps: 0.5,
                w_radps: 0.3
            })
        );
        assert_eq!(t.level, Level::Ok);
    }

    #[test]
    fn imu_specific_force_reaches_the_observer_unless_the_message_says_it_has_none() {
        let imu = |y: f64, cov0: f64| {
            let mut cov = [0.0; 9];
            cov[0] = cov0;
            msgs::Imu {
                linear_acceleration: msgs::Vector3 { x: 0.0, y, z: 9.8 },
                linear_acceleration_covariance: cov,
                ..Default::default()
            }
        };
        // "No data" (covariance[0] = -1): even a NaN is not looked at.
        let mut s = sup(FailurePolicy::PublishZero);
        feed(&mut s, 10 * MS, (0.5, 0.0), (0.5, 0.0), level_quat());
        assert!(s.on_specific_force(10 * MS, &imu(f64::NAN, -1.0)).is_ok());
        assert_eq!(s.tick(Now::same(20 * MS)).decision.action, Action::Pass);
        // With data, a NaN fails safe, naming the field.
        let mut s = sup(FailurePolicy::PublishZero);
        feed(&mut s, 10 * MS, (0.5, 0.0), (0.5, 0.0), level_quat());
        assert!(s.on_specific_force(10 * MS, &imu(f64::NAN, 0.0)).is_err());
        let t = s.tick(Now::same(20 * MS));
        assert_eq!(t.decision.action, Action::Brake);
        assert!(t
            .decision
            .reason
            .to_string()
            .contains("imu.specific_force_mps2"));
    }

    #[test]
    fn imu_yaw_rate_reaches_the_check_unless_the_message_says_it_has_none() {
        let imu = |z: f64, cov0: f64| {
            let mut cov = [0.0; 9];
            cov[0] = cov0;
            msgs::Imu {
                angular_velocity: msgs::Vector3 { x: 0.0, y: 0.0, z },
                angular_velocity_covariance: cov,
                ..Default::default()
            }
        };
        let mut s = sup(FailurePolicy::PublishZero);
        feed(&mut s, 10 * MS, (0.5, 0.0), (0.5, 0.0), level_quat());
        assert!(s.on_angular_velocity(10 * MS, &imu(f64::NAN, -1.0)).is_ok());
        assert_eq!(s.tick(Now::same(20 * MS)).decision.action, Action::Pass);
        let mut s = sup(FailurePolicy::PublishZero);
        feed(&mut s, 10 * MS, (0.5, 0.0), (0.5, 0.0), level_quat());
        let e = s
            .on_angular_velocity(10 * MS, &imu(f64::NAN, 0.0))
            .unwrap_err();
        assert!(matches!(
            e,
            Rejection::NonFinite {
                input: Input::Imu,
                field: "angular_velocity.z",
                ..
            }
        ));
        assert_eq!(s.counters().imu.rejected, 1);
        let t = s.tick(Now::same(20 * MS));
        assert_eq!(t.decision.action, Action::Brake);
        assert!(t.decision.reason.to_string().contains("imu.yaw_rate_radps"));
        // A plausible one: the check runs again, from the gyro's rate too
        // (flat ground, 0.5 m/s: a 1 rad/s gyro reading stays safe).
        // (Limit mode, the default, lets the kept fraction rise again at
        // limit_release_per_s after the fail-safe's hold: full by 1 s.)
        for t_ms in [500, 1000] {
            feed(&mut s, t_ms * MS, (0.5, 0.0), (0.5, 0.0), level_quat());
            assert!(s.on_angular_velocity(t_ms * MS, &imu(1.0, 0.0)).is_ok());
            let t = s.tick(Now::same((t_ms + 10) * MS));
            let want = if t_ms == 500 {
                Action::Limit
            } else {
                Action::Pass
            };
            assert_eq!(t.decision.action, want, "{}", t.reason_text());
            assert!(t.decision.index_now > 0.01, "{}", t.decision.index_now);
        }
    }

    #[test]
    fn an_implausible_specific_force_is_rejected_counted_and_recovers() {
        // Issue 10: one a_y = 1e270 sample used to be accepted and brake the
        // robot for the rest of a bag through the observer's filter.
        let imu = |y: f64| msgs::Imu {
            linear_acceleration: msgs::Vector3 { x: 0.0, y, z: 9.8 },
            ..Default::default()
        };
        let mut s = sup(FailurePolicy::PublishZero);
        feed(&mut s, 10 * MS, (0.5, 0.0), (0.5, 0.0), level_quat());
        assert!(s.on_specific_force(10 * MS, &imu(0.0)).is_ok());
        let e = s.on_specific_force(15 * MS, &imu(1e270)).unwrap_err();
        assert!(matches!(
            e,
            Rejection::Implausible {
                input: Input::Imu,
                field: "linear_acceleration.y",
                ..
            }
        ));
        assert_eq!(s.counters().imu.rejected, 1);
        assert_eq!(
            s.tick(Now::same(20 * MS)).decision.reason.code(),
            "out_of_range_input"
        );
        // The next plausible sample: back to normal, nothing left in the
        // filter (the hold of the fail-safe aside).
        // (Limit mode, the default, lets the kept fraction rise again at
        // limit_release_per_s after the fail-safe's hold: full by 1 s.)
        for t_ms in [500, 1000] {
            feed(&mut s, t_ms * MS, (0.5, 0.0), (0.5, 0.0), level_quat());
            assert!(s.on_specific_force(t_ms * MS, &imu(0.0)).is_ok());
            let t = s.tick(Now::same((t_ms + 10) * MS));
            let want = if t_ms == 500 {
                Action::Limit
            } else {
                Action::Pass
            };
            assert_eq!(t.decision.action, want, "{}", t.reason_text());
            assert!(t.decision.index_now < 0.01);
        }
    }

    #[test]
    fn a_failed_measurement_stream_ramps_the_output_down_never_a_hard_stop() {
        // Issue 10: a stale odometry or IMU stream gave (0, 0), which a
        // Jackal's controller brakes at 20 m/s². Now the monitor's
        // controlled stop ramps from the last output.
        let node = NodeSettings::default();
        let jackal = rollguard_config::load_platform("jackal").unwrap().platform;
        let mut s = Supervisor::new(jackal, Settings::default(), &node, 0).unwrap();
        // Facing down a 30° slope (pitch nose-down: rotation about +y).
        let h = 30f64.to_radians() / 2.0;
        let down = msgs::Quaternion {
            x: 0.0,
            y: h.sin(),
            z: 0.0,
            w: h.cos(),
        };
        feed(&mut s, 10 * MS, (1.9, 0.0), (1.9, 0.0), down);
        let t = s.tick(Now::same(20 * MS));
        assert_eq!(t.publish, Some(Twist::new(1.9, 0.0)), "{}", t.reason_text());
        // The IMU stops; the odometry goes on. Past the IMU timeout every
        // tick ramps 1.39913·0.02 m/s down from the last output.
        let mut last = 1.9;
        for k in 0..10 {
            let at = (300 + 20 * k) * MS;
            s.on_command(at, Some(at), &msgs::Twist::planar(1.9, 0.0))
                .unwrap();
            s.on_odometry(at, Some(at), &msgs::Twist::planar(last, 0.0))
                .unwrap();
            let t = s.tick(Now::same(at));
            assert_eq!(t.reason_code(), "stale_imu");
            let v = t.publish.unwrap().v_mps;
            assert!(
                v < last && last - v < 1.39913 * 0.02 + 1e-6,
                "{last} -> {v}"
            );
            last = v;
        }
    }

    #[test]
    fn steep_side_slope_with_a_hard_turn_is_braked() {
        let mut s = sup(FailurePolicy::PublishZero);
        feed(
            &mut s,
            10 * MS,
            (1.0, 2.0),
            (1.0, 2.0),
            side_slope_quat(45.0),
        );
        let t = s.tick(Now::same(20 * MS));
        assert_eq!(t.decision.action, Action::Brake);
        assert_ne!(t.decision.class, Class::Safeable);
        assert_eq!(t.publish, Some(Twist::ZERO));
        assert_eq!(t.level, Level::Error);
    }

    #[test]
    fn disabled_the_node_passes_what_it_would_brake_and_says_so_and_enabled_it_brakes_again() {
        let mut s = sup(FailurePolicy::PublishZero);
        s.set_enabled(false);
        feed(
            &mut s,
            10 * MS,
            (1.0, 2.0),
            (1.0, 2.0),
            side_slope_quat(45.0),
        );
        let t = s.tick(Now::same(20 * MS));
        assert_eq!(t.publish, Some(Twist::new(1.0, 2.0)));
        assert_eq!(t.decision.action, Action::Brake, "what it would do");
        assert_eq!(t.reason_code(), "monitor_disabled");
        assert_eq!(t.level, Level::Warn);
        // Non-finite commands are refused even so.
        let _ = s.on_command(30 * MS, Some(30 * MS), &msgs::Twist::planar(f64::NAN, 0.0));
        assert_eq!(s.tick(Now::same(30 * MS)).publish, Some(Twist::ZERO));
        s.set_enabled(true);
        feed(
            &mut s,
            40 * MS,
            (1.0, 2.0),
            (1.0, 2.0),
            side_slope_quat(45.0),
        );
        let t = s.tick(Now::same(40 * MS));
        assert!(t.enabled);
        assert_eq!(t.decision.action, Action::Brake);
        assert_eq!(t.publish, Some(t.decision.output));
        assert_ne!(t.publish, Some(Twist::new(1.0, 2.0)));
    }

    #[test]
    fn leaving_the_active_state_stops_the_robot_then_falls_silent() {
        let mut s = sup(FailurePolicy::PublishZero);
        feed(&mut s, 0, (0.5, 0.2), (0.5, 0.2), level_quat());
        assert_eq!(s.tick(Now::same(0)).publish, Some(Twist::new(0.5, 0.2)));
        s.set_active(false);
        let mut outs = Vec::new();
        for k in 1..=20 {
            let t = k * 20 * MS;
            feed(&mut s, t, (0.5, 0.2), (0.5, 0.2), level_quat());
            let tick = s.tick(Now::same(t));
            assert_eq!(tick.reason_code(), "inactive");
            outs.push(tick.publish);
        }
        assert_eq!(outs[0], Some(Twist::ZERO), "the stop goes out at once");
        assert_eq!(
            *outs.last().unwrap(),
            None,
            "then nothing, though commands keep coming"
        );
        s.set_active(true);
        feed(&mut s, 500 * MS, (0.5, 0.2), (0.5, 0.2), level_quat());
        assert!(s
            .tick(Now::same(500 * MS))
            .publish
            .is_some_and(|p| p.v_mps > 0.0));
    }

    #[test]
    fn new_settings_wait_until_the_source_is_idle_and_the_robot_stopped() {
        let mut s = sup(FailurePolicy::PublishZero);
        let mut brake = *s.settings();
        brake.mode = rollguard_core::Mode::Brake;
        brake.rho_max = 0.7;
        assert!(s.request_settings(brake).is_ok());
        let mut bad = brake;
        bad.rho_max = 1.5;
        assert!(s.request_settings(bad).is_err());
        assert_eq!(
            s.pending_settings(),
            Some(&brake),
            "a refused request changes nothing"
        );
        // Driving: not applied.
        for k in 0..10 {
            let t = k * 20 * MS;
            feed(&mut s, t, (0.5, 0.0), (0.5, 0.0), level_quat());
            s.tick(Now::same(t));
        }
        assert_eq!(s.settings().mode, rollguard_core::Mode::Limit);
        // The source falls silent; once the stop is out, applied.
        for k in 10..60 {
            let t = k * 20 * MS;
            s.on_odometry(t, Some(t), &msgs::Twist::planar(0.0, 0.0))
                .unwrap();
            s.on_imu(t, Some(t), &level_quat()).unwrap();
            s.tick(Now::same(t));
        }
        assert_eq!(*s.settings(), brake);
        assert_eq!(s.pending_settings(), None);
    }

    fn imu_msg(q: [f64; 4], f: [f64; 3], frame: &str) -> msgs::Imu {
        msgs::Imu {
            header: msgs::Header {
                stamp: msgs::Time::default(),
                frame_id: frame.into(),
            },
            orientation: msgs::Quaternion {
                x: q[0],
                y: q[1],
                z: q[2],
                w: q[3],
            },
            linear_acceleration: msgs::Vector3 {
                x: f[0],
                y: f[1],
                z: f[2],
            },
            ..msgs::Imu::default()
        }
    }

    fn sup_with(node: NodeSettings) -> Supervisor {
        Supervisor::new(husky(), Settings::default(), &node, 0).unwrap()
    }

    #[test]
    fn an_idle_command_source_gets_its_stop_then_silence_and_a_fresh_command_resumes() {
        // Issue 15: zeros published for ever drown a twist_mux input and
        // fight the joystick. Under on_idle = "silent" (the default) the
        // node stops the robot, says zero for idle_zero_s (0.1 s), then
        // nothing.
        let mut s = sup(FailurePolicy::PublishZero);
        feed(&mut s, 0, (0.5, 0.0), (0.5, 0.0), level_quat());
        assert!(s.tick(Now::same(0)).publish.is_some());
        let mut published = Vec::new();
        for k in 1..=50 {
            let t = k * 20 * MS;
            s.on_odometry(t, Some(t), &msgs::Twist::planar(0.0, 0.0))
                .unwrap();
            s.on_imu(t, Some(t), &level_quat()).unwrap();
            published.push((t, s.tick(Now::same(t)).publish));
        }
        // Fresh until 0.5 s, then the stale command's stop.
        let first_zero = published
            .iter()
            .find(|(t, p)| *t > 500 * MS && *p == Some(Twist::ZERO))
            .map(|(t, _)| *t)
            .unwrap();
        let last = published.iter().rev().find(|(_, p)| p.is_some()).unwrap().0;
        assert!(
            last >= first_zero + 100 * MS && last <= first_zero + 120 * MS,
            "{last}"
        );
        assert!(published.iter().all(|(t, p)| *t <= last || p.is_none()));
        // A fresh command: published again at once.
        let t = 1_100 * MS;
        feed(&mut s, t, (0.3, 0.0), (0.0, 0.0), level_quat());
        assert!(s.tick(Now::same(t)).publish.is_some_and(|p| p.v_mps > 0.0));
    }

    #[test]
    fn without_any_command_the_node_is_silent_unless_asked_for_zeros() {
        // 250 zeros in 5 s with no inputs at all, before: now none.
        let mut silent = sup(FailurePolicy::PublishZero);
        let mut zeros = sup_with(NodeSettings {
            on_idle: IdlePolicy::PublishZero,
            ..NodeSettings::default()
        });
        for k in 0..250 {
            let t = k * 20 * MS;
            assert_eq!(silent.tick(Now::same(t)).publish, None);
            assert_eq!(zeros.tick(Now::same(t)).publish, Some(Twist::ZERO));
        }
    }

    #[test]
    fn a_live_command_with_failed_measurements_still_gets_its_stop_published() {
        // Silence is for an idle source only: a source still commanding
        // while odometry has gone must see the stop on the wire.
        let mut s = sup(FailurePolicy::PublishZero);
        feed(&mut s, 0, (0.5, 0.0), (0.5, 0.0), level_quat());
        for k in 1..=40 {
            let t = k * 20 * MS;
            s.on_command(t, Some(t), &msgs::Twist::planar(0.5, 0.0))
                .unwrap();
            let tick = s.tick(Now::same(t));
            if t > 300 * MS {
                assert_eq!(tick.reason_code(), "stale_odometry");
                assert!(tick.publish.is_some(), "silent at {t}");
            }
        }
    }

    #[test]
    fn an_imu_mounted_on_its_side_reads_the_body_attitude_once_its_mount_is_configured() {
        // The body on a 30 deg side slope; the IMU on a vertical face:
        // base_link -> imu frame pitched 90 deg and yawed 30 deg.
        let body = [
            (15f64.to_radians()).sin(),
            0.0,
            0.0,
            (15f64.to_radians()).cos(),
        ];
        let rpy = [0.0, std::f64::consts::FRAC_PI_2, 30f64.to_radians()];
        let mount = quat_from_rpy(rpy);
        let imu_q = quat_mul(body, mount);
        // Gravity's specific force, +g up in the world: in the body, then in the IMU.
        let conj = |q: [f64; 4]| [-q[0], -q[1], -q[2], q[3]];
        let f_body = rotate(conj(body), [0.0, 0.0, 9.81]);
        let f_imu = rotate(conj(mount), f_body);
        let decide = |node: NodeSettings, q: [f64; 4], f: [f64; 3]| {
            let mut s = sup_with(node);
            let mut d = None;
            for k in 0..5 {
                let t = k * 20 * MS;
                s.on_command(t, Some(t), &msgs::Twist::planar(0.8, 1.5))
                    .unwrap();
                s.on_odometry(t, Some(t), &msgs::Twist::planar(0.8, 1.5))
                    .unwrap();
                s.on_imu_message(t, Some(t), &imu_msg(q, f, "imu_0_link"))
                    .unwrap();
                d = Some(s.tick(Now::same(t)).decision);
            }
            d.unwrap()
        };
        let aligned = decide(NodeSettings::default(), body, f_body);
        let mounted = NodeSettings {
            imu: rollguard_config::ImuMount {
                frame_id: "imu_0_link".into(),
                rpy_rad: Some(rpy),
            },
            ..NodeSettings::default()
        };
        let configured = decide(mounted, imu_q, f_imu);
        assert!((configured.peak_index - aligned.peak_index).abs() < 1e-9);
        assert_eq!(configured.output, aligned.output);
        // Unconfigured, the same messages mean a robot on its nose.
        let unconfigured = decide(NodeSettings::default(), imu_q, f_imu);
        assert!((unconfigured.peak_index - aligned.peak_index).abs() > 0.1);
    }

    #[test]
    fn an_imu_in_its_own_frame_is_refused_until_tf_static_gives_its_mount() {
        let mut s = sup_with(NodeSettings {
            imu: rollguard_config::ImuMount {
                frame_id: "imu_0_link".into(),
                rpy_rad: None,
            },
            ..NodeSettings::default()
        });
        assert!(s.needs_imu_mount());
        // Mounted upside down (roll 180 deg), on level ground.
        let flip = quat_from_rpy([std::f64::consts::PI, 0.0, 0.0]);
        let m = imu_msg(flip, [0.0, 0.0, -9.81], "imu_0_link");
        let e = s.on_imu_message(0, Some(0), &m).unwrap_err();
        assert!(matches!(e, Rejection::MountUnknown { .. }), "{e}");
        assert!(e.to_string().contains("tf_static"), "{e}");
        s.set_imu_mount_from_tf(flip);
        assert!(!s.needs_imu_mount());
        s.on_command(MS, Some(MS), &msgs::Twist::planar(0.5, 0.0))
            .unwrap();
        s.on_odometry(MS, Some(MS), &msgs::Twist::planar(0.5, 0.0))
            .unwrap();
        s.on_imu_message(MS, Some(MS), &m).unwrap();
        let t = s.tick(Now::same(2 * MS));
        assert_eq!(t.fault, None);
        assert_eq!(
            t.publish,
            Some(Twist::new(0.5, 0.0)),
            "level ground, read as level"
        );
    }

    #[test]
    fn an_imu_without_orientation_is_named_as_such_and_an_unexpected_frame_is_reported() {
        let mut s = sup_with(NodeSettings {
            imu: rollguard_config::ImuMount {
                frame_id: "imu_0_link".into(),
                rpy_rad: Some([0.0; 3]),
            },
            ..NodeSettings::default()
        });
        let mut m = imu_msg([0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 9.81], "imu_link");
        m.orientation_covariance[0] = -1.0;
        let e = s.on_imu_message(0, None, &m).unwrap_err();
        assert!(matches!(e, Rejection::NoOrientation { .. }));
        assert!(e.to_string().contains("imu_filter_madgwick"), "{e}");
        assert_eq!(s.counters().imu.rejected, 1);
        assert_eq!(s.unexpected_imu_frame(), Some(("imu_link", "imu_0_link")));
        s.on_odometry(0, None, &msgs::Twist::planar(0.0, 0.0))
            .unwrap();
        assert!(s
            .tick(Now::same(MS))
            .reason_text()
            .contains("no valid imu message yet"));
    }

    #[test]
    fn stale_command_becomes_a_stop() {
        let mut s = sup(FailurePolicy::PublishZero);
        feed(&mut s, 0, (0.5, 0.0), (0.5, 0.0), level_quat());
        // Fresh measurements, command 0.6 s old (timeout 0.5 s).
        s.on_odometry(600 * MS, Some(600 * MS), &msgs::Twist::planar(0.5, 0.0))
            .unwrap();
        s.on_imu(600 * MS, Some(600 * MS), &level_quat()).unwrap();
        let t = s.tick(Now::same(600 * MS));
        assert!(matches!(
            t.fault,
            Some(InputFault::Stale {
                input: Input::Command,
                ..
            })
        ));
        assert_eq!(t.proposed, Twist::ZERO);
        assert_eq!(t.publish, Some(Twist::ZERO));
        assert_eq!(t.reason_code(), "stale_command");
    }

    #[test]
    fn stale_odometry_fails_safe_and_stop_publishing_goes_silent() {
        let mut s = sup(FailurePolicy::StopPublishing);
        feed(&mut s, 0, (0.5, 0.0), (0.5, 0.0), level_quat());
        s.on_command(300 * MS, None, &msgs::Twist::planar(0.5, 0.0))
            .unwrap();
        s.on_imu(300 * MS, None, &level_quat()).unwrap();
        let t = s.tick(Now::same(300 * MS));
        assert_eq!(t.reason_code(), "stale_odometry");
        assert_eq!(t.decision.action, Action::Brake);
        assert_eq!(t.publish, None);
        assert_eq!(t.level, Level::Stale);
    }

    #[test]
    fn an_old_stamp_is_stale_even_when_the_message_just_arrived() {
        // The newest IMU message there is, stamped 0.9 s ago (a message
        // that old arriving after a fresher one is ignored instead: see
        // `a_late_message_does_not_displace_fresher_data`).
        let mut s = sup(FailurePolicy::PublishZero);
        let t = 1000 * MS;
        s.on_command(t, Some(t), &msgs::Twist::planar(0.5, 0.0))
            .unwrap();
        s.on_odometry(t, Some(t), &msgs::Twist::planar(0.5, 0.0))
            .unwrap();
        s.on_imu(t, Some(100 * MS), &level_quat()).unwrap();
        let tick = s.tick(Now::same(t));
        assert_eq!(tick.reason_code(), "stale_imu");
    }

    #[test]
    fn non_finite_command_is_rejected_counted_and_stops_the_vehicle() {
        let mut s = sup(FailurePolicy::PublishZero);
        feed(&mut s, 0, (0.5, 0.0), (0.5, 0.0), level_quat());
        let bad = msgs::Twist::planar(f64::NAN, 0.0);
        let e = s.on_command(MS, None, &bad).unwrap_err();
        assert!(e.to_string().contains("linear.x"), "{e}");
        let t = s.tick(Now::same(2 * MS));
        assert_eq!(t.reason_code(), "rejected_command");
        assert_eq!(t.publish, Some(Twist::ZERO));
        assert_eq!(s.counters().command.rejected, 1);
        // A valid command releases it.
        s.on_command(3 * MS, None, &msgs::Twist::planar(0.5, 0.0))
            .unwrap();
        assert_eq!(s.tick(Now::same(4 * MS)).fault, None);
    }

    #[test]
    fn commands_beyond_the_limits_are_saturated_and_implausible_ones_rejected() {
        let mut s = sup(FailurePolicy::PublishZero);
        feed(&mut s, 0, (0.0, 0.0), (0.0, 0.0), level_quat());
        s.on_command(MS, None, &msgs::Twist::planar(1.5, 0.0))
            .unwrap();
        let t = s.tick(Now::same(2 * MS));
        // The monitor saturates it (and says so); the platform's 3 m/s²
        // ramps it.
        assert_eq!(t.proposed.v_mps, 1.5);
        assert_eq!(t.decision.reason.code(), "command_saturated");
        assert!(t.decision.output.v_mps <= husky().limits.v_max_mps);
        assert!(s
            .on_command(MS, None, &msgs::Twist::planar(1e6, 0.0))
            .is_err());
    }

    #[test]
    fn zero_quaternion_means_no_orientation_and_is_rejected() {
        let mut s = sup(FailurePolicy::PublishZero);
        let zero = msgs::Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 0.0,
        };
        s.on_odometry(0, None, &msgs::Twist::planar(0.0, 0.0))
            .unwrap();
        assert!(matches!(
            s.on_imu(0, None, &zero),
            Err(Rejection::NoOrientation { .. })
        ));
        assert_eq!(s.tick(Now::same(MS)).reason_code(), "no_imu");
    }

    #[test]
    fn a_system_clock_step_back_neither_freezes_the_monitor_nor_freshens_inputs() {
        let mut s = sup(FailurePolicy::PublishZero);
        // Monotonic 0..; ROS time starts at 1000 s and steps back 10 s.
        let ros0 = 1_000_000 * MS;
        let at = |mono: i64, ros: i64| Now {
            mono_ns: mono,
            ros_ns: ros,
        };
        for k in 0..10 {
            let mono = k * 20 * MS;
            let now = at(mono, ros0 + mono);
            s.on_command_at(now, Some(ros0 + mono), &msgs::Twist::planar(0.5, 0.0))
                .unwrap();
            s.on_odometry_at(now, Some(ros0 + mono), &msgs::Twist::planar(0.5, 0.0))
                .unwrap();
            s.on_imu_at(now, Some(ros0 + mono), &level_quat()).unwrap();
            assert_eq!(s.tick(now).fault, None);
        }
        // The step: ROS time 10 s earlier, stamps follow it. They are older
        // than the messages held, but fresh by the stepped clock: used, not
        // ignored as late.
        let mono = 200 * MS;
        let ros = ros0 - 10_000 * MS;
        let now = at(mono, ros);
        s.on_command_at(now, Some(ros), &msgs::Twist::planar(0.5, 0.0))
            .unwrap();
        s.on_odometry_at(now, Some(ros), &msgs::Twist::planar(0.5, 0.0))
            .unwrap();
        s.on_imu_at(now, Some(ros), &level_quat()).unwrap();
        let t = s.tick(at(mono + 20 * MS, ros + 20 * MS));
        assert_eq!(t.fault, None, "{}", t.reason_text());
        assert_eq!(t.decision.action, rollguard_core::Action::Pass);
        // Inputs that stop arriving still go stale on the monotonic clock,
        // even if ROS time went back.
        let t = s.tick(at(mono + 400 * MS, ros - 5_000 * MS));
        assert_eq!(t.reason_code(), "stale_odometry");
    }

    #[test]
    fn a_stream_stuck_on_one_stamp_goes_stale_within_its_timeout_even_a_stamp_ahead() {
        // Issue 10: a publisher repeating one stamp ahead of this clock
        // (its clock jumped, then it stuck) kept the input fresh, since the
        // stamp's age stayed negative and every repeat refreshed the
        // arrival: 5 s ahead meant 5 s of stale data judged fresh.
        for (input, code, timeout_ms) in [
            (Input::Odometry, "stale_odometry", 250),
            (Input::Command, "stale_command", 500),
        ] {
            let mut s = sup(FailurePolicy::PublishZero);
            let ahead = 5_000 * MS;
            let mut first_fault_ms = None;
            for k in 0..60 {
                let t = 1_000 * MS + k * 20 * MS;
                let (cmd_stamp, odom_stamp) = match input {
                    Input::Odometry => (t, 1_000 * MS + ahead),
                    _ => (1_000 * MS + ahead, t),
                };
                let _ = s.on_command(t, Some(cmd_stamp), &msgs::Twist::planar(0.5, 0.0));
                let _ = s.on_odometry(t, Some(odom_stamp), &msgs::Twist::planar(0.5, 0.0));
                s.on_imu(t, Some(t), &level_quat()).unwrap();
                let tick = s.tick(Now::same(t));
                if tick.fault.is_some() && first_fault_ms.is_none() {
                    assert_eq!(tick.reason_code(), code);
                    first_fault_ms = Some(k * 20);
                }
            }
            // Stale once the first arrival of the stuck stamp is older
            // than the timeout: the first 20 ms tick past it.
            assert_eq!(first_fault_ms, Some((timeout_ms / 20 + 1) * 20), "{code}");
            let c = s.counters();
            let ignored = match input {
                Input::Odometry => c.odometry.ignored,
                _ => c.command.ignored,
            };
            assert_eq!(ignored, 59, "{code}: every repeat is ignored and counted");
        }
    }

    #[test]
    fn a_late_message_does_not_displace_fresher_data() {
        // Issue 10: a message stamped older than the timeout that arrived
        // after a fresh one replaced it, and the node failed safe for a
        // tick (a command tick at once) although it held fresh data.
        let mut s = sup(FailurePolicy::PublishZero);
        let t = 10_000 * MS;
        feed(&mut s, t, (0.5, 0.1), (0.5, 0.1), level_quat());
        let late = t - 2_000 * MS;
        let e = s
            .on_command(t + MS, Some(late), &msgs::Twist::planar(0.9, 0.0))
            .unwrap_err();
        assert!(
            matches!(
                e,
                Rejection::Late {
                    input: Input::Command,
                    ..
                }
            ),
            "{e}"
        );
        assert!(s
            .on_odometry(t + MS, Some(late), &msgs::Twist::planar(0.0, 0.0))
            .is_err());
        assert!(s
            .on_imu(t + MS, Some(late), &side_slope_quat(30.0))
            .is_err());
        let tick = s.tick(Now::same(t + 2 * MS));
        assert_eq!(tick.fault, None, "{}", tick.reason_text());
        assert_eq!(tick.publish, Some(Twist::new(0.5, 0.1)));
        let c = s.counters();
        assert_eq!(
            (c.command.ignored, c.odometry.ignored, c.imu.ignored),
            (1, 1, 1)
        );
        assert_eq!((c.command.rejected, c.odometry.rejected), (0, 0));
        // Older stamps within the timeout (reordering) are still used.
        s.on_odometry(
            t + 3 * MS,
            Some(t - 60 * MS),
            &msgs::Twist::planar(0.4, 0.1),
        )
        .unwrap();
        assert_eq!(s.tick(Now::same(t + 4 * MS)).fault, None);
    }

    #[test]
    fn zero_timeout_disables_the_age_check() {
        let node = NodeSettings {
            timeouts: Timeouts {
                cmd_s: None,
                odom_s: None,
                imu_s: None,
            },
            ..NodeSettings::default()
        };
        let settings = Settings {
            max_state_age_s: 0.0,
            ..Settings::default()
        };
        let mut s = Supervisor::new(husky(), settings, &node, 0).unwrap();
        feed(&mut s, 0, (0.5, 0.0), (0.5, 0.0), level_quat());
        let t = s.tick(Now::same(100_000 * MS));
        assert_eq!(t.fault, None);
        assert_eq!(
            t.publish,
            Some(Twist {
                v_mps: 0.5,
                w_radps: 0.0
            })
        );
    }
}
