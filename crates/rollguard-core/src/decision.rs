//! What the monitor decided on one tick, and why.

use crate::kinematics::Twist;
use crate::paper::PaperValues;
use crate::rollover::Side;

/// The safety class of the current state (DESIGN.md §3, the paper's
/// safeable / critical / unsafe sets).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Class {
    /// Every command the platform could be executing next period leads to a
    /// state from which braking keeps the index under the limit.
    Safeable,
    /// Some available manoeuvre (the proposed command, or braking now)
    /// still leaves a safe stop, but not every command does.
    Critical,
    /// Neither the proposed command nor braking now is guaranteed to keep
    /// the index under the limit.
    Unsafe,
    /// No assessment was possible (invalid or stale input).
    Unknown,
}

impl Class {
    /// Lower-case name, as printed and in JSON.
    pub fn as_str(self) -> &'static str {
        match self {
            Class::Safeable => "safeable",
            Class::Critical => "critical",
            Class::Unsafe => "unsafe",
            Class::Unknown => "unknown",
        }
    }
}

/// What the monitor did with the proposed command.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Action {
    /// Passed unchanged.
    Pass,
    /// Scaled down by `limit_scale` in (0, 1).
    Limit,
    /// Replaced by the stop: in the sound modes the controlled stop (the
    /// measured speed ramped toward zero at a rate the end index allows, no
    /// turn; `Monitor::controlled_stop`), in paper mode and on a fail-safe
    /// (0, 0).
    Brake,
}

impl Action {
    /// Lower-case name, as printed and in JSON.
    pub fn as_str(self) -> &'static str {
        match self {
            Action::Pass => "pass",
            Action::Limit => "limit",
            Action::Brake => "brake",
        }
    }
}

/// Which input was rejected.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Field {
    /// The time passed to `step`.
    Now,
    /// The measurement time stamp.
    StateStamp,
    /// Measured forward speed.
    MeasuredSpeed,
    /// Measured turn rate.
    MeasuredTurnRate,
    /// Slope inclination.
    Slope,
    /// Heading relative to the fall line.
    Heading,
    /// Proposed forward speed.
    CommandSpeed,
    /// Proposed turn rate.
    CommandTurnRate,
    /// The IMU's specific force (measured-load observer).
    SpecificForce,
    /// The gyro's yaw rate (`Monitor::observe_yaw_rate`).
    YawRate,
    /// The gyro's roll rate (`Monitor::observe_angular_velocity`).
    RollRate,
    /// The gyro's pitch rate (`Monitor::observe_angular_velocity`).
    PitchRate,
}

impl Field {
    /// snake_case name of the input.
    pub fn as_str(self) -> &'static str {
        match self {
            Field::Now => "now_s",
            Field::StateStamp => "state.stamp_s",
            Field::MeasuredSpeed => "state.twist.v_mps",
            Field::MeasuredTurnRate => "state.twist.w_radps",
            Field::Slope => "state.attitude.slope_rad",
            Field::Heading => "state.attitude.heading_from_fall_line_rad",
            Field::CommandSpeed => "command.v_mps",
            Field::CommandTurnRate => "command.w_radps",
            Field::SpecificForce => "imu.specific_force_mps2",
            Field::YawRate => "imu.yaw_rate_radps",
            Field::RollRate => "imu.roll_rate_radps",
            Field::PitchRate => "imu.pitch_rate_radps",
        }
    }
}

/// Why a decision came out as it did. No allocation: the numbers ride along.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Reason {
    /// Every reachable command is recoverable; passed.
    Safeable,
    /// Critical state, but the proposed command keeps braking safe; passed.
    CommandRecoverable,
    /// Critical state and the proposed command would not; braked.
    CommandUnrecoverable,
    /// Critical state; the command was scaled to the largest verified safe
    /// fraction.
    CommandLimited,
    /// Braking is not guaranteed to stay under the limit; braking anyway.
    Unrecoverable,
    /// The slope is too steep for the terrain friction to guarantee a stop.
    CannotStopOnSlope,
    /// Braking, however gently, would pitch the vehicle further over its
    /// leading axle (even holding speed loads that end past ρ_max at some
    /// heading the vehicle may turn to before the next decision: the chassis
    /// is pitching over it, or the slope is that steep), and the command
    /// asks for more speed the same way: the speed rises toward the
    /// command at the end-safe acceleration, with no turn, to bring the
    /// wheels back under the centre of gravity.
    DriveUnderCg,
    /// Unsafe state (no stop is guaranteed to stay under the limit), but
    /// the proposed command provably lowers the risk: its worst case is no
    /// worse than stopping now, and it ends at an index at least
    /// `RISK_LOWERING_MIN_DROP` lower than the stop's (turning away from
    /// the side the slope loads, say); passed.
    RiskLowering,
    /// Unsafe state (no stop is guaranteed to stay under the limit, though
    /// friction could stop it), and turning as the command asks lowers the
    /// worst static index within `TURN_LOOKAHEAD_S` (a chassis facing down
    /// a slope steeper than its front holds, turning across it): the stop
    /// (the controlled stop's speed, or the drive-under-CG speed-up's)
    /// keeps the command's turn. Braking a straight line there kept the
    /// nose downhill until a crest pitched it over, where the unmonitored
    /// turn stayed upright (the fold campaign, field trials 277, 328, 376
    /// and 411 with `trials = 130`). Also in a critical state (the command
    /// fails, the straight stop passes) where the turning stop's own tube
    /// passes: braking straight there dropped the turn the unsafe ticks
    /// before had kept, and the nose lingered near the fall line (trial 586).
    SteeredStop,
    /// A recent intervention is held so that it does not flap.
    ReleaseHold,
    /// The command passes, with its speed change limited to the
    /// acceleration that keeps the pitch-over (end) index under the limit.
    AccelerationLimited,
    /// An input was NaN or infinite.
    NonFinite(Field),
    /// An input was outside its physical or platform range.
    OutOfRange {
        /// Which input.
        field: Field,
        /// The value found.
        value: f64,
        /// The largest magnitude accepted.
        limit: f64,
    },
    /// The measured state is older than the configured maximum age.
    StaleState {
        /// How old it was, s.
        age_s: f64,
    },
    /// `now_s` went backwards relative to the previous call.
    ClockWentBackwards,
    /// The proposed command exceeded the platform's limits and was
    /// saturated to them (as its own controller would); the check then
    /// passed the saturated command.
    CommandSaturated {
        /// Which part of the command.
        field: Field,
        /// The value asked for.
        value: f64,
        /// The platform's limit (magnitude).
        limit: f64,
    },
    /// The proposed command was no usable command (not finite, or beyond
    /// `COMMAND_REFUSE_FACTOR` times the limit): treated as a stop request,
    /// the controlled stop.
    CommandRefused {
        /// Which part of the command.
        field: Field,
        /// The value found.
        value: f64,
    },
    /// Paper mode: both the predicted and the critical LTR are below 1.
    PaperSafeable,
    /// Paper mode: the critical LTR of Eq. 8 reaches 1.
    PaperCritical,
    /// Paper mode: the predicted LTR reaches 1.
    PaperUnsafe,
    /// Paper mode: between decision instants the last decision holds.
    PaperHold,
    /// A baseline policy (crate::baselines) passed the command.
    BaselinePass,
    /// A baseline policy scaled or capped the command.
    BaselineLimited,
    /// A baseline policy stopped the vehicle.
    BaselineStopped,
}

/// How many kinds of [`Reason`] there are (distinct [`Reason::code`]s).
pub const REASON_KINDS: usize = 24;

impl Reason {
    /// Every kind's code, in the order of [`Reason::kind_index`]: a tally
    /// of decisions by reason is an array of [`REASON_KINDS`] counts.
    pub const CODES: [&'static str; REASON_KINDS] = [
        "safeable",
        "command_recoverable",
        "command_unrecoverable",
        "command_limited",
        "unrecoverable",
        "cannot_stop_on_slope",
        "drive_under_cg",
        "risk_lowering",
        "release_hold",
        "acceleration_limited",
        "non_finite_input",
        "out_of_range_input",
        "stale_state",
        "clock_went_backwards",
        "command_saturated",
        "command_refused",
        "paper_safeable",
        "paper_critical",
        "paper_unsafe",
        "paper_hold",
        "baseline_pass",
        "baseline_limited",
        "baseline_stopped",
        "steered_stop",
    ];

    /// This reason's kind, `0..REASON_KINDS` (the numbers riding along
    /// are not part of it).
    pub fn kind_index(&self) -> usize {
        match self {
            Reason::Safeable => 0,
            Reason::CommandRecoverable => 1,
            Reason::CommandUnrecoverable => 2,
            Reason::CommandLimited => 3,
            Reason::Unrecoverable => 4,
            Reason::CannotStopOnSlope => 5,
            Reason::DriveUnderCg => 6,
            Reason::RiskLowering => 7,
            Reason::ReleaseHold => 8,
            Reason::AccelerationLimited => 9,
            Reason::NonFinite(_) => 10,
            Reason::OutOfRange { .. } => 11,
            Reason::StaleState { .. } => 12,
            Reason::ClockWentBackwards => 13,
            Reason::CommandSaturated { .. } => 14,
            Reason::CommandRefused { .. } => 15,
            Reason::PaperSafeable => 16,
            Reason::PaperCritical => 17,
            Reason::PaperUnsafe => 18,
            Reason::PaperHold => 19,
            Reason::BaselinePass => 20,
            Reason::BaselineLimited => 21,
            Reason::BaselineStopped => 22,
            Reason::SteeredStop => 23,
        }
    }

    /// A stable machine-readable code.
    pub fn code(&self) -> &'static str {
        Self::CODES
            .get(self.kind_index())
            .copied()
            .unwrap_or("unknown")
    }
}

impl Reason {
    /// True for the reasons under which the (shaped) command was passed.
    pub fn passes(&self) -> bool {
        matches!(
            self,
            Reason::Safeable | Reason::CommandRecoverable | Reason::AccelerationLimited
        )
    }
}

/// A number as people read it: up to 6 significant digits, scientific
/// notation outside [1e-4, 1e6) so that 1e308 does not print 309 digits.
struct Num(f64);

impl core::fmt::Display for Num {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let x = self.0;
        let a = x.abs();
        if !x.is_finite() || a == 0.0 || (1e-4..1e6).contains(&a) {
            // Shortest representation that round-trips, trimmed to 6 digits.
            let digits = if a >= 1.0 {
                6usize.saturating_sub(libm::floor(libm::log10(a)) as usize + 1)
            } else {
                6
            };
            let mut buf = NumBuf::new();
            let _ = core::fmt::write(&mut buf, format_args!("{x:.digits$}"));
            f.write_str(buf.trimmed())
        } else {
            write!(f, "{x:.5e}")
        }
    }
}

/// A small stack buffer for `Num` (no allocation in the core).
struct NumBuf {
    bytes: [u8; 48],
    len: usize,
}

impl NumBuf {
    fn new() -> Self {
        Self {
            bytes: [0; 48],
            len: 0,
        }
    }

    /// The text without trailing zeros after a decimal point.
    fn trimmed(&self) -> &str {
        let s = core::str::from_utf8(&self.bytes[..self.len]).unwrap_or("?");
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.')
        } else {
            s
        }
    }
}

impl core::fmt::Write for NumBuf {
    fn write_str(&mut self, s: &str) -> core::fmt::Result {
        let b = s.as_bytes();
        let end = self.len + b.len();
        if end > self.bytes.len() {
            return Err(core::fmt::Error);
        }
        self.bytes[self.len..end].copy_from_slice(b);
        self.len = end;
        Ok(())
    }
}

impl core::fmt::Display for Reason {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Reason::Safeable => f.write_str("every command reachable next period can still brake safely"),
            Reason::CommandRecoverable => f.write_str("critical: the proposed command still leaves a safe stop"),
            Reason::CommandUnrecoverable => f.write_str("critical: the proposed command would leave no safe stop; braking"),
            Reason::CommandLimited => f.write_str("critical: the proposed command is scaled to the largest fraction that leaves a safe stop"),
            Reason::Unrecoverable => f.write_str("unsafe: no stop is guaranteed to stay under the limit; braking"),
            Reason::CannotStopOnSlope => f.write_str("unsafe: terrain friction cannot guarantee a stop on this slope; braking"),
            Reason::RiskLowering => f.write_str("unsafe, but the command's worst case is no worse than stopping now and it ends at a lower index; passed"),
            Reason::SteeredStop => f.write_str("braking, but turning as commanded (or a part of it), which lowers the worst static index: the command fails, and braking straight would hold the side the slope loads most"),
            Reason::DriveUnderCg => f.write_str("unsafe: braking would pitch the vehicle over its leading axle; speeding up toward the command, no turn, to bring the wheels under the centre of gravity"),
            Reason::ReleaseHold => f.write_str("holding a recent intervention (release hold)"),
            Reason::AccelerationLimited => f.write_str("passed with its speed change limited so the vehicle cannot pitch over"),
            Reason::NonFinite(field) => write!(f, "input `{}` is not finite; fail-safe brake", field.as_str()),
            Reason::OutOfRange { field, value, limit } => write!(
                f,
                "input `{}` = {} is outside [-{}, {}]; fail-safe brake",
                field.as_str(),
                Num(*value),
                Num(*limit),
                Num(*limit)
            ),
            Reason::StaleState { age_s } => write!(f, "measured state is {} s old; fail-safe brake", Num(*age_s)),
            Reason::ClockWentBackwards => f.write_str("time went backwards; fail-safe brake"),
            Reason::CommandSaturated { field, value, limit } => write!(
                f,
                "proposed `{}` = {} exceeds the platform's limit {}; saturated to it",
                field.as_str(),
                Num(*value),
                Num(*limit)
            ),
            Reason::CommandRefused { field, value } => write!(
                f,
                "proposed `{}` = {} is no usable command; treated as a stop request (controlled stop)",
                field.as_str(),
                Num(*value)
            ),
            Reason::PaperSafeable => f.write_str("paper: |LTR| and |LTR_crit| below 1"),
            Reason::PaperCritical => f.write_str("paper: |LTR_crit| (Eq. 8) reaches 1; braking"),
            Reason::PaperUnsafe => f.write_str("paper: predicted |LTR| (Eq. 7) reaches 1; braking"),
            Reason::PaperHold => f.write_str("paper: holding the last decision until the next decision instant"),
            Reason::BaselinePass => f.write_str("baseline policy: passed"),
            Reason::BaselineLimited => f.write_str("baseline policy: scaled or capped the command"),
            Reason::BaselineStopped => f.write_str("baseline policy: stopped"),
        }
    }
}

/// One tick's verdict.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Decision {
    /// The state's safety class.
    pub class: Class,
    /// What was done with the proposed command.
    pub action: Action,
    /// The command to send to the platform.
    pub output: Twist,
    /// Fraction of the proposed command that was kept (1 pass, 0 brake).
    pub limit_scale: f64,
    /// Peak predicted index over the horizon of the *proposed* command
    /// (NaN when class is `Unknown`).
    pub peak_index: f64,
    /// Side that peak belongs to.
    pub peak_side: Side,
    /// Peak predicted index over the horizon of the *output* command.
    pub output_peak_index: f64,
    /// Index of the measured state now.
    pub index_now: f64,
    /// Side of the index now.
    pub index_now_side: Side,
    /// Limit minus `peak_index` (negative: the proposed command exceeds it).
    pub margin: f64,
    /// Predicted time until the proposed command's index first reaches the
    /// limit, s; `None` if it never does within the horizon.
    pub time_to_limit_s: Option<f64>,
    /// Why.
    pub reason: Reason,
    /// Paper mode only: every intermediate value of Eq. 7–11.
    pub paper: Option<PaperValues>,
}

impl Decision {
    /// The fail-safe decision with a (0, 0) output: brake, no assessment.
    /// The monitor itself fails safe with [`Decision::fail_safe_with`] and
    /// its controlled stop; this is for callers with no monitor state.
    pub fn fail_safe(reason: Reason) -> Self {
        Self::fail_safe_with(reason, Twist::ZERO)
    }

    /// The fail-safe decision: brake to `output` (a controlled stop), no
    /// assessment.
    pub fn fail_safe_with(reason: Reason, output: Twist) -> Self {
        Self {
            class: Class::Unknown,
            action: Action::Brake,
            output,
            limit_scale: 0.0,
            peak_index: f64::NAN,
            peak_side: Side::Right,
            output_peak_index: f64::NAN,
            index_now: f64::NAN,
            index_now_side: Side::Right,
            margin: f64::NAN,
            time_to_limit_s: None,
            reason,
            paper: None,
        }
    }

    /// True when the proposed command was changed.
    pub fn intervened(&self) -> bool {
        self.action != Action::Pass
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_reason_kind_has_its_own_code() {
        for (i, a) in Reason::CODES.iter().enumerate() {
            for b in Reason::CODES.iter().skip(i + 1) {
                assert_ne!(a, b);
            }
        }
        // The codes are a wire format (rollguard/state, summary.json): these
        // are the ones published before the tally existed.
        let cases = [
            (Reason::Safeable, "safeable"),
            (Reason::AccelerationLimited, "acceleration_limited"),
            (Reason::NonFinite(Field::MeasuredSpeed), "non_finite_input"),
            (Reason::StaleState { age_s: 1.0 }, "stale_state"),
            (
                Reason::CommandRefused {
                    field: Field::CommandSpeed,
                    value: 9.0,
                },
                "command_refused",
            ),
            (Reason::BaselineStopped, "baseline_stopped"),
        ];
        for (r, code) in cases {
            assert_eq!(r.code(), code);
            assert_eq!(Reason::CODES[r.kind_index()], code);
        }
    }
}
