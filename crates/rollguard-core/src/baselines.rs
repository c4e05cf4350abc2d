//! The policies people use today instead of a rollover monitor, as campaign
//! modes beside rollguard's (issue 14). Each is written from its public
//! description, with its published defaults, and tuned against nothing: the
//! point is to show where a simple policy matches the sound check and where
//! it does not. Each policy's source and defaults are below.
//!
//! - [`Baseline::LateralAccel`]: ArduPilot Rover's `ATC_TURN_MAX_G` (default
//!   0.6 g, "to avoid rolling over or slipping the wheels in turns";
//!   libraries/APM_Control/AR_AttitudeControl.cpp): the turn rate is capped
//!   at `max_g · g / max(|v_measured|, 1 m/s)` (and never below 1 deg/s);
//!   speed is left alone, and there is no terrain term.
//! - [`Baseline::TiltStop`]: stop while the measured roll or pitch exceeds a
//!   threshold (Hello Robot Stretch's firmware tilt monitor: 10 deg,
//!   Pimu.cpp `update_tilt_monitor`; ArduPilot's `CRASH_ANGLE` does the same
//!   and latches). Resuming below `resume_deg` (8 deg) is this project's
//!   choice: no source gives a resume threshold.
//! - [`Baseline::Fasm`]: hector_stability_assistance's speed controller
//!   (speed_controller.cpp): the quasi-static force-angle stability measure
//!   (Papadopoulos & Rey 1996, as hector_stability_metrics computes it:
//!   β = θ·d·|f| per tip axis, f the gravity per unit mass, so m²/s²) of the
//!   states along the command's constant-velocity arc over a horizon
//!   (1.0 s, hector's launch files); where one falls below `critical` (0.0)
//!   after t_crit, v and ω are scaled by min((t_crit − 0.15 m/|v|)/horizon,
//!   1), clamped to [0, 1]. Gravity only: the load of turning (v·ω) never
//!   enters, and on one plane the measure depends on the heading alone.

use crate::decision::{Action, Decision, Reason};
use crate::kinematics::Twist;
use crate::math::G_MPS2;
use crate::monitor::MeasuredState;
use crate::platform::Platform;

/// ArduPilot's `AR_ATTCONTROL_STEER_SPEED_MIN`, m/s: the speed the turn-rate
/// cap is computed at whenever the vehicle is slower.
pub const TURN_CAP_SPEED_FLOOR_MPS: f64 = 1.0;
/// ArduPilot's least turn-rate cap, rad/s (1 deg/s).
pub const TURN_CAP_MIN_RADPS: f64 = 0.017_453_292_519_943_295;
/// hector's arc sampling: at most this heading change between states, rad.
pub const FASM_HEADING_STEP_RAD: f64 = 0.15;
/// hector's arc sampling: at most this time between states, s.
pub const FASM_TIME_STEP_S: f64 = 0.25;

/// A baseline policy with its parameters and state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Baseline {
    /// ArduPilot's lateral-acceleration cap.
    LateralAccel {
        /// `ATC_TURN_MAX_G`, in g (default 0.6; ArduPilot floors it at 0.1).
        max_g: f64,
    },
    /// Stop while tilted.
    TiltStop {
        /// Stop above this roll or pitch, deg (default 10).
        stop_deg: f64,
        /// Resume below this, deg (default 8).
        resume_deg: f64,
        /// Stopped now.
        stopped: bool,
    },
    /// hector_stability_assistance's speed scaling.
    Fasm {
        /// Prediction horizon, s (default 1.0).
        horizon_s: f64,
        /// Stop at this measure, m²/s² (default 0.0).
        critical: f64,
        /// hector's `safety_distance`, m (default 0.15).
        safety_distance_m: f64,
        /// The support polygon's half-width and half-length (the wheel
        /// contact points: track/2, wheelbase/2), m, and the CG (x forward,
        /// y left, height), m.
        half_track_m: f64,
        /// See `half_track_m`.
        half_wheelbase_m: f64,
        /// See `half_track_m`.
        cg_m: [f64; 3],
    },
}

impl Baseline {
    /// ArduPilot's default cap.
    pub fn lateral_accel() -> Self {
        Self::LateralAccel { max_g: 0.6 }
    }

    /// The Stretch firmware's 10 deg, resuming below 8 deg.
    pub fn tilt_stop() -> Self {
        Self::TiltStop {
            stop_deg: 10.0,
            resume_deg: 8.0,
            stopped: false,
        }
    }

    /// hector's launch-file defaults on `platform`'s nominal geometry.
    pub fn fasm(platform: &Platform) -> Self {
        let m = &platform.mass;
        Self::Fasm {
            horizon_s: 1.0,
            critical: 0.0,
            safety_distance_m: 0.15,
            half_track_m: platform.geometry.track_m / 2.0,
            half_wheelbase_m: platform.geometry.wheelbase_m / 2.0,
            cg_m: [
                m.cg_longitudinal_offset_m,
                m.cg_lateral_offset_m,
                m.cg_height_m,
            ],
        }
    }

    /// Lower-case name, as campaign modes take it.
    pub fn as_str(&self) -> &'static str {
        match self {
            Self::LateralAccel { .. } => "lateral-accel",
            Self::TiltStop { .. } => "tilt-stop",
            Self::Fasm { .. } => "fasm",
        }
    }

    /// One decision: what the policy sends for `proposed` given `state`.
    /// A non-finite input stops (no policy should pass one on).
    pub fn step(&mut self, state: &MeasuredState, proposed: Twist) -> Decision {
        use crate::decision::Field;
        let inputs = [
            (Field::MeasuredSpeed, state.twist.v_mps),
            (Field::MeasuredTurnRate, state.twist.w_radps),
            (Field::Slope, state.attitude.slope_rad),
            (Field::Heading, state.attitude.heading_from_fall_line_rad),
            (Field::CommandSpeed, proposed.v_mps),
            (Field::CommandTurnRate, proposed.w_radps),
        ];
        if let Some((field, _)) = inputs.iter().find(|(_, x)| !x.is_finite()) {
            return Decision::fail_safe(Reason::NonFinite(*field));
        }
        match self {
            Self::LateralAccel { max_g } => {
                let speed = libm::fabs(state.twist.v_mps).max(TURN_CAP_SPEED_FLOOR_MPS);
                let cap = (max_g.max(0.1) * G_MPS2 / speed).max(TURN_CAP_MIN_RADPS);
                if libm::fabs(proposed.w_radps) > cap {
                    let w = libm::copysign(cap, proposed.w_radps);
                    decision(
                        Action::Limit,
                        Twist::new(proposed.v_mps, w),
                        cap / libm::fabs(proposed.w_radps),
                        Reason::BaselineLimited,
                    )
                } else {
                    decision(Action::Pass, proposed, 1.0, Reason::BaselinePass)
                }
            }
            Self::TiltStop {
                stop_deg,
                resume_deg,
                stopped,
            } => {
                let (roll, pitch) = roll_pitch_rad(state);
                let tilt_deg = libm::fabs(roll).max(libm::fabs(pitch)).to_degrees();
                if tilt_deg > *stop_deg {
                    *stopped = true;
                } else if tilt_deg < *resume_deg {
                    *stopped = false;
                }
                if *stopped {
                    decision(Action::Brake, Twist::ZERO, 0.0, Reason::BaselineStopped)
                } else {
                    decision(Action::Pass, proposed, 1.0, Reason::BaselinePass)
                }
            }
            Self::Fasm {
                horizon_s,
                critical,
                safety_distance_m,
                half_track_m,
                half_wheelbase_m,
                cg_m,
            } => {
                let slope = state.attitude.slope_rad;
                let heading0 = state.attitude.heading_from_fall_line_rad;
                let w = proposed.w_radps;
                // States along the arc, as hector samples them.
                let dt = if libm::fabs(w) > 0.0 {
                    (FASM_HEADING_STEP_RAD / libm::fabs(w)).min(FASM_TIME_STEP_S)
                } else {
                    FASM_TIME_STEP_S
                };
                let steps = (libm::ceil(*horizon_s / dt) as usize).clamp(1, 1000);
                let mut t_crit = None;
                for k in 0..=steps {
                    let t = (k as f64 * dt).min(*horizon_s);
                    let beta = fasm_m2ps2(
                        slope,
                        heading0 + w * t,
                        *half_track_m,
                        *half_wheelbase_m,
                        *cg_m,
                    );
                    if beta < *critical {
                        t_crit = Some(t);
                        break;
                    }
                }
                let Some(t_crit) = t_crit else {
                    return decision(Action::Pass, proposed, 1.0, Reason::BaselinePass);
                };
                let v = libm::fabs(proposed.v_mps);
                let margin_s = if v > 0.0 { *safety_distance_m / v } else { 0.0 };
                let scale = ((t_crit - margin_s) / *horizon_s).clamp(0.0, 1.0);
                let out = Twist::new(proposed.v_mps * scale, proposed.w_radps * scale);
                let action = if scale <= 0.0 {
                    Action::Brake
                } else {
                    Action::Limit
                };
                decision(action, out, scale, Reason::BaselineLimited)
            }
        }
    }
}

fn decision(action: Action, output: Twist, limit_scale: f64, reason: Reason) -> Decision {
    // Not assessed (class Unknown, no index): a baseline has no safety
    // class, which is what the fail-safe decision carries.
    Decision {
        action,
        limit_scale,
        ..Decision::fail_safe_with(reason, output)
    }
}

/// The body's roll and pitch, rad, on a plane of slope α at heading ψ from
/// the fall line: roll = asin(sin α sin ψ), pitch = asin(sin α cos ψ)
/// (facing downhill, ψ = 0, is all pitch).
pub fn roll_pitch_rad(state: &MeasuredState) -> (f64, f64) {
    let s = libm::sin(state.attitude.slope_rad);
    let psi = state.attitude.heading_from_fall_line_rad;
    (
        libm::asin((s * libm::sin(psi)).clamp(-1.0, 1.0)),
        libm::asin((s * libm::cos(psi)).clamp(-1.0, 1.0)),
    )
}

/// The quasi-static force-angle stability measure, m²/s²: the least over
/// the four tip axes of the support rectangle (the wheel contact points)
/// of θ·d·|f|, with f gravity per unit mass projected normal to the axis,
/// θ the signed angle from f to the axis normal through the CG (positive:
/// f falls inside), d the distance from the axis to f's line through the
/// CG. Negative once gravity's line leaves the polygon.
pub fn fasm_m2ps2(
    slope_rad: f64,
    heading_from_fall_line_rad: f64,
    half_track_m: f64,
    half_wheelbase_m: f64,
    cg_m: [f64; 3],
) -> f64 {
    // Gravity per unit mass in the plane frame (x forward, y left, z up):
    // facing downhill it pulls forward, downhill on the right pulls right.
    let (sa, ca) = (libm::sin(slope_rad), libm::cos(slope_rad));
    let f = [
        G_MPS2 * sa * libm::cos(heading_from_fall_line_rad),
        -G_MPS2 * sa * libm::sin(heading_from_fall_line_rad),
        -G_MPS2 * ca,
    ];
    let [x, y, h] = cg_m;
    // Each axis: (horizontal distance from the CG to it, outward; gravity's
    // outward component).
    let axes = [
        (half_track_m - y, f[1]),      // left side
        (half_track_m + y, -f[1]),     // right side
        (half_wheelbase_m - x, f[0]),  // front axle
        (half_wheelbase_m + x, -f[0]), // rear axle
    ];
    axes.iter()
        .map(|&(d_out, f_out)| {
            // In the plane normal to the axis: l from the CG to the axis
            // (d_out, −h), f (f_out, f_z).
            let theta = libm::atan2(-h, d_out) - libm::atan2(f[2], f_out);
            let f_norm = libm::sqrt(f_out * f_out + f[2] * f[2]);
            // Distance from the axis to f's line through the CG: |l × f̂|.
            let d = libm::fabs(d_out * f[2] - (-h) * f_out) / f_norm.max(1e-12);
            theta * d * f_norm
        })
        .fold(f64::INFINITY, f64::min)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::terrain::Attitude;

    fn state(slope_deg: f64, heading_deg: f64, v: f64, w: f64) -> MeasuredState {
        MeasuredState {
            twist: Twist::new(v, w),
            attitude: Attitude::new(slope_deg.to_radians(), heading_deg.to_radians()),
            stamp_s: 0.0,
        }
    }

    #[test]
    fn the_lateral_cap_is_ardupilots_at_its_speed_floor_and_above() {
        let mut b = Baseline::lateral_accel();
        // Below 1 m/s the cap is 0.6·9.80665/1 = 5.884 rad/s: 2 rad/s passes.
        let d = b.step(&state(0.0, 0.0, 0.5, 2.0), Twist::new(0.5, 2.0));
        assert_eq!((d.action, d.output), (Action::Pass, Twist::new(0.5, 2.0)));
        // At 2 m/s measured: 2.942 rad/s; 4 rad/s is capped, speed kept.
        let d = b.step(&state(0.0, 0.0, 2.0, 0.0), Twist::new(2.0, -4.0));
        assert_eq!(d.action, Action::Limit);
        assert!((d.output.w_radps + 0.6 * G_MPS2 / 2.0).abs() < 1e-12);
        assert_eq!(d.output.v_mps, 2.0);
    }

    #[test]
    fn tilt_stop_stops_above_ten_degrees_and_resumes_below_eight() {
        let mut b = Baseline::tilt_stop();
        let cmd = Twist::new(0.5, 0.0);
        assert_eq!(b.step(&state(9.0, 0.0, 0.5, 0.0), cmd).action, Action::Pass);
        assert_eq!(
            b.step(&state(11.0, 90.0, 0.5, 0.0), cmd).output,
            Twist::ZERO
        );
        // Held between the two thresholds, released below 8 deg.
        assert_eq!(
            b.step(&state(9.0, 90.0, 0.0, 0.0), cmd).action,
            Action::Brake
        );
        assert_eq!(
            b.step(&state(7.0, 90.0, 0.0, 0.0), cmd).action,
            Action::Pass
        );
        // 11 deg of slope at 45 deg heading: roll = pitch = 7.77 deg, passes.
        assert_eq!(
            b.step(&state(11.0, 45.0, 0.5, 0.0), cmd).action,
            Action::Pass
        );
    }

    #[test]
    fn the_force_angle_measure_matches_hand_computed_values() {
        // Husky, level ground: weak (right) side, CG 0.069 m right of centre,
        // 0.1888 m up, half track 0.2854 m: d = 0.2164, θ = atan(0.2164/0.1888)
        // = 0.8535 rad, β = 0.8535·0.2164·9.80665 = 1.811 m²/s².
        let cg = [0.0, -0.069, 0.1888];
        let b = fasm_m2ps2(0.0, 0.0, 0.2854, 0.256, cg);
        let want = (0.2164f64 / 0.1888).atan() * 0.2164 * G_MPS2;
        assert!((b - want).abs() < 1e-9, "{b} {want}");
        // Statically tipping: beyond atan(0.2164/0.1888) = 48.9 deg toward the
        // weak side (downhill on the right), negative; just short, positive.
        assert!(fasm_m2ps2(49.5f64.to_radians(), 90f64.to_radians(), 0.2854, 0.256, cg) < 0.0);
        assert!(fasm_m2ps2(48.0f64.to_radians(), 90f64.to_radians(), 0.2854, 0.256, cg) > 0.0);
    }

    #[test]
    fn fasm_scales_down_ahead_of_a_predicted_static_tip_and_ignores_the_turning_load() {
        let husky = crate::presets::husky();
        let mut b = Baseline::fasm(&husky);
        // Flat ground: whatever the turn, gravity alone never tips it.
        let d = b.step(&state(0.0, 0.0, 1.0, 2.0), Twist::new(1.0, 2.0));
        assert_eq!(d.action, Action::Pass);
        // 45 deg facing downhill, turning toward the weak side at 1 rad/s:
        // the heading reaches the 48.9 deg static tip only beyond 45 deg of
        // slope, so it passes; at 52 deg cross-slope it is already tipping.
        let d = b.step(&state(52.0, 90.0, 0.5, 0.0), Twist::new(0.5, 0.0));
        assert_eq!(d.action, Action::Brake);
        assert_eq!(d.output, Twist::ZERO);
        // 52 deg facing downhill (pitch side has more room), turning toward
        // the weak side: it tips after some heading change; scaled, not zero.
        let d = b.step(&state(52.0, 0.0, 0.5, 2.0), Twist::new(0.5, 2.0));
        assert!(d.action == Action::Limit || d.action == Action::Brake);
        assert!(d.limit_scale < 1.0);
    }
}
