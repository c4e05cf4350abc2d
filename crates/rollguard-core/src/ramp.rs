//! Speed ramps the pitch-over (end) index can take: the controlled stop the
//! brake outputs, the shaping of speed steps, and the blend limit mode
//! searches along.
//!
//! A platform brakes a (0, 0) command and chases a speed step at its own
//! acceleration limit — 20 m/s² on the Jackal, which tips it over its front
//! axle braking downhill and lifts its front wheels accelerating on flat
//! ground. Where that limit is more than the end index allows, the monitor
//! ramps the speed itself, one decision period at a time, aiming at
//! [`END_RAMP_FRACTION`]·ρ_max so that the motion model's transient over a
//! period and the heading's drift do not reach the limit the tube checks.

use crate::kinematics::Twist;
use crate::math::{approach, Interval};
use crate::platform::Platform;
use crate::rollover::RolloverIndex;

/// The fraction of ρ_max the ramps aim at.
pub const END_RAMP_FRACTION: f64 = 0.9;

/// Where this tick's speed ramps start, and how long one ramp step lasts.
///
/// The output must never outrun or reverse what the autonomy asked for
/// (issue 16): a ramp starts from the measured speed, but clamped into the
/// span from zero to the monitor's previous output, which is what the
/// platform's controller is tracking. Odometry noise then cannot push the
/// output past the command or across zero, and a stop is a monotone ramp
/// toward zero from what the platform was already asked. Each step lasts
/// the time since the previous output, capped at one decision period, so
/// a node that ticks on every command *and* on its timer does not brake
/// twice as hard.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RampStart {
    /// The speed the ramps move from, m/s.
    pub v_mps: f64,
    /// The length of this tick's ramp step, s (≥ 0).
    pub dt_s: f64,
    /// The measured speed, m/s, and one decision period, s: a command
    /// within one period's end-safe step of the measured speed is passed
    /// as it is (it is the autonomy's own; the platform reaches it within
    /// a period), so ticks between periods do not flag steady driving.
    pub measured_v_mps: f64,
    /// One decision period, s.
    pub period_s: f64,
    /// The monitor's previous output speed, m/s, if it has output anything:
    /// a speed-up that must not brake (`Ramps::drive_under_cg`) starts there.
    pub previous_v_mps: Option<f64>,
    /// The speed the controlled stop ramps from, m/s: the fastest the
    /// platform can be doing, clamped into the span from zero to the
    /// previous output (`RampStart::with_reading_age`); `v_mps` where
    /// nothing says more.
    pub stop_from_mps: f64,
}

impl RampStart {
    /// The start from the measured speed `measured_v_mps` and, if the
    /// monitor has output anything yet, `previous = (seconds since that
    /// output, its speed)`; `period_s` is one decision period.
    pub fn new(measured_v_mps: f64, previous: Option<(f64, f64)>, period_s: f64) -> Self {
        match previous {
            Some((elapsed_s, v_prev)) => {
                let v_mps = clamp_toward_zero(measured_v_mps, v_prev);
                Self {
                    measured_v_mps,
                    period_s,
                    previous_v_mps: Some(v_prev),
                    v_mps,
                    stop_from_mps: v_mps,
                    // A clock that went backwards or did not move gives a zero
                    // step; a long gap is one period (the platform was
                    // executing the previous output all along).
                    dt_s: if elapsed_s.is_finite() && elapsed_s > 0.0 {
                        elapsed_s.min(period_s)
                    } else {
                        0.0
                    },
                }
            }
            None => Self {
                v_mps: measured_v_mps,
                stop_from_mps: measured_v_mps,
                dt_s: period_s,
                measured_v_mps,
                period_s,
                previous_v_mps: None,
            },
        }
    }

    /// [`RampStart::stop_from_mps`] where it is faster the same way than
    /// the reading (the reading lags what the platform was asked), else
    /// `None`.
    pub fn faster_than_reading_mps(&self) -> Option<f64> {
        let (read, f) = (self.measured_v_mps, self.stop_from_mps);
        (f != 0.0 && (f - read) * f > 0.0).then_some(f)
    }

    /// The speeds the platform can be doing, (lowest, highest) as signed
    /// values (reversing, the faster is the lower): the reading and
    /// [`RampStart::faster_than_reading_mps`]; both the reading where
    /// nothing says more.
    pub fn span_mps(&self) -> (f64, f64) {
        let read = self.measured_v_mps;
        match self.faster_than_reading_mps() {
            Some(f) => (read.min(f), read.max(f)),
            None => (read, read),
        }
    }

    /// The same where the reading is `age_s` old and the platform can gain
    /// at most `accel_max_mps2` on it: the stop ramps from
    /// [`fastest_since_reading_mps`]. A reading lags the platform, and a
    /// stop ramped from it asks the platform to brake off the difference at
    /// its own acceleration limit (field-300 trial 2081: outputs of 0.13
    /// and 0.24 m/s from rest, the reading 40 ms on −0.01 m/s, the stop from
    /// it (0, 0), a 20 m/s² brake of a top-box Jackal doing 0.28 m/s, which
    /// pitched it over).
    pub fn with_reading_age(self, age_s: f64, accel_max_mps2: f64) -> Self {
        let Some(v_prev) = self.previous_v_mps else {
            return self;
        };
        Self {
            stop_from_mps: fastest_since_reading_mps(
                self.measured_v_mps,
                age_s,
                accel_max_mps2,
                v_prev,
            ),
            ..self
        }
    }
}

/// The fastest the platform can be doing, `age_s` after reading
/// `reading_mps`, gaining at most `accel_max_mps2` in the direction of the
/// previous output `v_prev_mps`, clamped into the span from zero to that
/// output (it was asked for no more). The bound holds whatever the platform
/// was asked, so one that really is slower (stalled against a rock) is
/// asked at most that much more, ramping down. A non-finite or negative age
/// adds nothing.
pub fn fastest_since_reading_mps(
    reading_mps: f64,
    age_s: f64,
    accel_max_mps2: f64,
    v_prev_mps: f64,
) -> f64 {
    let gain = if age_s.is_finite() && age_s > 0.0 && accel_max_mps2.is_finite() {
        accel_max_mps2.max(0.0) * age_s
    } else {
        0.0
    };
    let toward = if v_prev_mps > 0.0 {
        gain
    } else if v_prev_mps < 0.0 {
        -gain
    } else {
        0.0
    };
    clamp_toward_zero(reading_mps + toward, v_prev_mps)
}

/// Whether holding speed (a_x = 0) loads the front past `rho_max` at the
/// pull `longitudinal_gravity_mps2.hi`, and the rear at its `lo`.
fn hold_overloads(
    index: &RolloverIndex,
    rho_max: f64,
    longitudinal_gravity_mps2: Interval,
    cos_slope: f64,
) -> (bool, bool) {
    let (front_lo, _) =
        index.end_accel_limits_mps2(rho_max, longitudinal_gravity_mps2.hi, cos_slope);
    let (_, rear_hi) =
        index.end_accel_limits_mps2(rho_max, longitudinal_gravity_mps2.lo, cos_slope);
    (front_lo > 0.0, rear_hi < 0.0)
}

/// The premise of [`Ramps::drive_under_cg`] for (the front, the rear):
/// holding speed with the pitch rate's loads (`pull_with_pitch_mps2`)
/// loads that end past `rho_max`, but holding still on the slope alone
/// (`gravity_pull_mps2`, no pitch rate) does not. The overload is then the
/// chassis' own rotation toward that end, which driving the wheels under
/// the centre of gravity arrests. Where the slope alone overloads the end
/// (a payload's worst-case CG read past the limit standing still), no
/// speed keeps it under: every speed-up must later be braked off, and a
/// noisy odometry reading at rest would start one (field trial 2081, a
/// top-box Jackal on 22.9 deg, front 1.20 standing: sped up on +0.02 m/s of
/// noise, then braked at 20 m/s^2 and pitched over). There the gentle stop
/// is the answer.
fn pitch_overloads(
    index: &RolloverIndex,
    rho_max: f64,
    gravity_pull_mps2: Interval,
    pull_with_pitch_mps2: Interval,
    cos_slope: f64,
) -> (bool, bool) {
    let moving = hold_overloads(index, rho_max, pull_with_pitch_mps2, cos_slope);
    let standing = hold_overloads(index, rho_max, gravity_pull_mps2, cos_slope);
    (moving.0 && !standing.0, moving.1 && !standing.1)
}

/// `x` clamped into the span from 0 to `bound` (either sign).
pub fn clamp_toward_zero(x: f64, bound: f64) -> f64 {
    if bound >= 0.0 {
        x.max(0.0).min(bound)
    } else {
        x.min(0.0).max(bound)
    }
}

/// The end-safe accelerations at one scene, with what they are applied to.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Ramps {
    /// Largest deceleration (a_x < 0 magnitude), m/s², capped by the
    /// platform's acceleration limit; may be ≤ 0 when the slope alone
    /// exceeds the limit.
    decel_mps2: f64,
    /// Largest acceleration (a_x > 0), m/s², likewise.
    accel_mps2: f64,
    /// The platform's acceleration limit, m/s².
    accel_max_mps2: f64,
    /// Its guaranteed braking deceleration, m/s² (floors the stop's ramp).
    brake_decel_mps2: f64,
    /// Its speed limit, m/s.
    v_max_mps: f64,
    /// The wheels' top surface speed, m/s, and half the controller's
    /// effective track, m: its target keeps |v| + half_track·|ω| within
    /// the former by scaling both down.
    wheel_speed_max_mps: f64,
    controller_half_track_m: f64,
    /// Whether, at some heading the ramp may sweep, holding speed loads
    /// (the front, the rear) past ρ_max itself through the chassis' pitch
    /// rate, the slope alone not: the premise of [`Ramps::drive_under_cg`]
    /// (`pitch_overloads`).
    pitch_overloads: (bool, bool),
    /// Where this tick's ramps start.
    start: RampStart,
}

impl Ramps {
    /// The ramps for `platform` with `index` on a slope with
    /// `cos_slope`, the downhill pull along the body (g·sin α·cos δ) within
    /// `gravity_pull_mps2` over the headings the vehicle can sweep while
    /// the ramp runs, and the chassis' pitch rate read as more pull toward
    /// the end it loads, `pitch_load_mps2` = (toward the front, toward the
    /// rear), each ≥ 0; under the limit `rho_max`, starting at `start`.
    /// The deceleration is limited at the largest pull (the front loaded
    /// most), the acceleration at the smallest.
    pub fn new(
        index: &RolloverIndex,
        platform: &Platform,
        gravity_pull_mps2: Interval,
        pitch_load_mps2: (f64, f64),
        cos_slope: f64,
        rho_max: f64,
        start: RampStart,
    ) -> Self {
        let pull = Interval {
            lo: gravity_pull_mps2.lo - pitch_load_mps2.1,
            hi: gravity_pull_mps2.hi + pitch_load_mps2.0,
        };
        let rho = END_RAMP_FRACTION * rho_max;
        let (lo, _) = index.end_accel_limits_mps2(rho, pull.hi, cos_slope);
        let (_, hi) = index.end_accel_limits_mps2(rho, pull.lo, cos_slope);
        let limits = &platform.limits;
        let a = limits.accel_max_mps2;
        Self {
            pitch_overloads: pitch_overloads(index, rho_max, gravity_pull_mps2, pull, cos_slope),
            decel_mps2: (-lo).min(a),
            accel_mps2: hi.min(a),
            accel_max_mps2: a,
            brake_decel_mps2: limits.brake_decel_mps2,
            v_max_mps: limits.v_max_mps,
            wheel_speed_max_mps: limits.wheel_speed_max_mps,
            controller_half_track_m: 0.5
                * platform.geometry.track_m
                * platform.kinematics.controller_track_multiplier,
            start,
        }
    }

    /// Where this tick's ramps start.
    pub fn start(&self) -> &RampStart {
        &self.start
    }

    /// The same rates from another start (the fail-safe reuses the last
    /// scene it could assess).
    pub fn with_start(self, start: RampStart) -> Self {
        Self { start, ..self }
    }

    /// Largest (deceleration, acceleration) the ramps allow, each ≥ 0:
    /// the mean accelerations the platform can be asked for.
    pub fn allowed_mps2(&self) -> (f64, f64) {
        (self.decel_mps2.max(0.0), self.accel_mps2.max(0.0))
    }

    /// The stop's deceleration from speed `v_mps`, m/s², when the end index
    /// cannot take the platform's own braking of (0, 0); `None` when it can.
    /// Never below a tenth of the guaranteed rate: where even that is too
    /// much the tube reports the end index and the state is unsafe, and
    /// stopping slowly is still the best available.
    pub fn stop_rate_mps2(&self, v_mps: f64) -> Option<f64> {
        // Moving forward, braking loads the front; reversing, the rear.
        let end_safe = if v_mps > 0.0 {
            self.decel_mps2
        } else if v_mps < 0.0 {
            self.accel_mps2
        } else {
            self.decel_mps2.min(self.accel_mps2)
        };
        (end_safe < self.accel_max_mps2).then(|| end_safe.max(0.1 * self.brake_decel_mps2))
    }

    /// How long the controlled stop takes from `v_mps`, s: at its rate
    /// ([`Self::stop_rate_mps2`]), or at the platform's own acceleration
    /// limit where that braking is end-safe. 0 at rest or for a rate that is
    /// not positive.
    pub fn stop_duration_s(&self, v_mps: f64) -> f64 {
        let rate = self.stop_rate_mps2(v_mps).unwrap_or(self.accel_max_mps2);
        if rate > 0.0 && v_mps.is_finite() {
            v_mps.abs() / rate
        } else {
            0.0
        }
    }

    /// The controlled stop: (0, 0) where the platform's own braking is
    /// end-safe, else the start's `stop_from_mps` ramped one step toward
    /// zero at the stop's rate; no turn either way. Its speed lies between zero and the
    /// start's, so it never reverses or outruns the previous output.
    pub fn stop(&self) -> Twist {
        let v = self.start.stop_from_mps;
        let Some(rate) = self.stop_rate_mps2(v) else {
            return Twist::ZERO;
        };
        Twist {
            v_mps: approach(v, 0.0, rate * self.start.dt_s)
                .max(-self.v_max_mps)
                .min(self.v_max_mps),
            w_radps: 0.0,
        }
    }

    /// Where the end index needs the speed to rise — moving forward, the
    /// chassis pitching over its front axle (its pitch rate reads as a
    /// steeper slope) loads the front past ρ_max even holding speed, which
    /// the slope alone would not, and likewise reversing for the rear — and
    /// the command asks for more speed the same way: one step toward the command's speed at the end-safe acceleration
    /// (the acceleration loads the other end), no turn. This drives the
    /// wheels under the centre of gravity where braking, however slowly,
    /// would pitch the vehicle further over. `None` elsewhere (then the
    /// controlled stop is the answer). Its speed lies between the start's
    /// and the command's, so it never outruns or reverses the command.
    pub fn drive_under_cg(&self, cmd_v_mps: f64) -> Option<Twist> {
        let v = self.start.v_mps;
        // (the end-safe deceleration of the motion, the end-safe rate of
        // speeding up in its direction; both already capped at the
        // platform's acceleration limit by `Ramps::new`)
        let (brake_room, speed_up, overloaded) = if v > 0.0 {
            (self.decel_mps2, self.accel_mps2, self.pitch_overloads.0)
        } else if v < 0.0 {
            (self.accel_mps2, self.decel_mps2, self.pitch_overloads.1)
        } else {
            return None;
        };
        let faster_same_way = cmd_v_mps * v > 0.0 && cmd_v_mps.abs() > v.abs();
        // Only where holding speed itself loads the leading end past ρ_max
        // (at a heading the ramp may sweep) and the pitch rate is why
        // (`pitch_overloads`): where it is merely past the ramps' 0.9·ρ_max
        // aim, the speed-up would add speed toward that end that must later
        // be braked off at a rate the end cannot take (a Jackal creeping at
        // 1 mm/s on 41.9°, front 0.76 standing: driven downhill instead of
        // held); where the slope alone overloads it, no speed helps.
        if brake_room > 0.0 || speed_up <= 0.0 || !faster_same_way || !overloaded {
            return None;
        }
        // From the previous output where it is faster the same way: the
        // measured speed lags the output by the platform's latency, and a
        // step from it would ask for less than the platform was already
        // asked, a braking step while the front goes over (paper-40deg
        // with a 0.15 s actuation delay: the output fell 0.07 -> 0.06 m/s
        // and rose at 0.4 m/s^2 instead of 3 while the Husky pitched over).
        let from = match self.start.previous_v_mps {
            Some(p) if p * v > 0.0 && p.abs() > v.abs() => p,
            _ => v,
        };
        Some(Twist {
            v_mps: approach(from, cmd_v_mps, speed_up * self.start.dt_s),
            w_radps: 0.0,
        })
    }

    /// `cmd` with its speed change from the start limited to one step at
    /// the end-safe rates, in the directions where the platform's own rate
    /// limit is more than they allow (elsewhere the platform's limit is left
    /// to act). The speed lies between the start's and the command's. Where
    /// the platform's wheel envelope would scale the shaped speed back down
    /// (a hard turn at speed: |v| + half_track·|ω| above the wheels' top
    /// speed) — a deceleration at its own rate that the ramp exists to
    /// prevent — the turn rate is reduced instead, never raised.
    pub fn shape(&self, cmd: Twist) -> Twist {
        let (dec, acc) = self.allowed_mps2();
        let band = |v0: f64, dt: f64| {
            let lo = if self.decel_mps2 < self.accel_max_mps2 {
                v0 - dec * dt
            } else {
                f64::NEG_INFINITY
            };
            let hi = if self.accel_mps2 < self.accel_max_mps2 {
                v0 + acc * dt
            } else {
                f64::INFINITY
            };
            (lo, hi)
        };
        let s = &self.start;
        // Where the reading lags (`RampStart::span_mps`), a_x < 0 is limited
        // from the highest speed the platform can be doing and a_x > 0 from
        // the lowest (signed: the same rule forward and reversing).
        let (lowest, highest) = s.span_mps();
        let extra = highest - lowest;
        let (lo, hi) = {
            let (m_lo, m_hi) = band(lowest, s.period_s);
            let m_lo = m_lo + extra;
            if (m_lo..=m_hi).contains(&cmd.v_mps) {
                (m_lo, m_hi)
            } else {
                let (lo, hi) = band(s.v_mps, s.dt_s);
                // From the clamped start, moved the same way toward the
                // stop's start (which lies between it and the previous
                // output); where the two limits cross, the braking one
                // wins (it asks for nothing faster than the platform was
                // asked).
                let lo = lo + (s.stop_from_mps - s.v_mps).max(0.0);
                let hi = hi - (s.v_mps - s.stop_from_mps).max(0.0);
                if s.stop_from_mps >= s.v_mps {
                    (lo, hi.max(lo))
                } else {
                    (lo.min(hi), hi)
                }
            }
        };
        let v = cmd.v_mps.max(lo).min(hi);
        let h = self.controller_half_track_m;
        let need = v.abs() + h * cmd.w_radps.abs();
        let w = if need > self.wheel_speed_max_mps && h > 0.0 {
            // The platform's target would be k·(v, ω), k = top/need: check
            // the ramp on k·v; if it breaks it, keep v and cut ω to fit.
            let k = self.wheel_speed_max_mps / need;
            if k * v < lo || k * v > hi {
                let room = (self.wheel_speed_max_mps - v.abs()).max(0.0);
                (room / h).min(cmd.w_radps.abs()) * cmd.w_radps.signum()
            } else {
                cmd.w_radps
            }
        } else {
            cmd.w_radps
        };
        Twist {
            v_mps: v,
            w_radps: w,
        }
    }
}

/// `stop + λ·(cmd − stop)`: λ = 1 is the command, λ = 0 the stop (the
/// controlled stop, which turns at zero, so the turn rate is λ·ω exactly;
/// or a stop that keeps a part of the command's turn, from which the turn
/// rises to the command's as the speed does).
pub(crate) fn blend(stop: Twist, cmd: Twist, lambda: f64) -> Twist {
    if lambda >= 1.0 {
        return cmd;
    }
    Twist {
        v_mps: stop.v_mps + lambda * (cmd.v_mps - stop.v_mps),
        w_radps: stop.w_radps + lambda * (cmd.w_radps - stop.w_radps),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_ramp_starts_inside_the_span_of_zero_and_the_previous_output() {
        // Odometry noise around a 0.5 m/s output: above it the ramp starts
        // at the output, below it at the measurement; across zero at zero.
        let s = RampStart::new(0.7, Some((0.02, 0.5)), 0.02);
        assert_eq!((s.v_mps, s.dt_s, s.measured_v_mps), (0.5, 0.02, 0.7));
        assert_eq!(RampStart::new(0.3, Some((0.02, 0.5)), 0.02).v_mps, 0.3);
        assert_eq!(RampStart::new(-0.2, Some((0.02, 1.0)), 0.02).v_mps, 0.0);
        assert_eq!(RampStart::new(-0.7, Some((0.02, -0.4)), 0.02).v_mps, -0.4);
        // No output yet: the measurement, one full period.
        let s = RampStart::new(-0.2, None, 0.02);
        assert_eq!((s.v_mps, s.dt_s), (-0.2, 0.02));
        // Two ticks 5 ms apart step 5 ms; a long gap or a clock that went
        // backwards step one period and nothing.
        assert_eq!(RampStart::new(0.5, Some((0.005, 0.5)), 0.02).dt_s, 0.005);
        assert_eq!(RampStart::new(0.5, Some((3.0, 0.5)), 0.02).dt_s, 0.02);
        assert_eq!(RampStart::new(0.5, Some((-1.0, 0.5)), 0.02).dt_s, 0.0);
        assert_eq!(RampStart::new(0.5, Some((f64::NAN, 0.5)), 0.02).dt_s, 0.0);
    }

    /// The stock Husky's ramps on `slope_deg`, facing downhill
    /// (`downhill` true) or uphill, from `v_mps` with one 20-ms step, with
    /// the pitch rate's loads (toward the front, the rear), m/s².
    fn husky_ramps_pitching(
        slope_deg: f64,
        downhill: bool,
        v_mps: f64,
        pitch_load_mps2: (f64, f64),
    ) -> Ramps {
        let p = crate::presets::husky();
        let a = slope_deg.to_radians();
        let along = if downhill { 1.0 } else { -1.0 };
        Ramps::new(
            &crate::rollover::RolloverIndex::new(&p, crate::rollover::IndexForm::PerSide),
            &p,
            Interval::point(along * crate::math::G_MPS2 * libm::sin(a)),
            pitch_load_mps2,
            libm::cos(a),
            0.8,
            RampStart::new(v_mps, None, 0.02),
        )
    }

    #[test]
    fn where_pitching_over_loads_the_front_past_the_limit_the_speed_rises_toward_a_faster_command()
    {
        // Husky, front gain h/(wheelbase/2) = 0.1888/0.256 = 0.7375; the
        // ramps aim at 0.9·0.8 = 0.72. On 45° facing downhill the slope
        // pulls g·sin45 = 6.9344 m/s², and the chassis pitching over its
        // front reads as 1.0 m/s² more: 7.9344. The aim allows
        // 0.72·g·cos45/0.7375 = 6.7698, so the end-safe deceleration is
        // 6.7698 − 7.9344 = −1.1646 m/s²; the limit allows 7.5220, so holding
        // speed is past it (the slope alone is not). The rear allows
        // 6.7698 + 6.9344, capped at the 3 m/s² limit. One step toward a
        // 1.0 m/s command from 0.6: 0.6 + 3·0.02 = 0.66, no turn.
        let r = husky_ramps_pitching(45.0, true, 0.6, (1.0, 0.0));
        let crawl = r.stop_rate_mps2(0.6).unwrap();
        assert!(
            (crawl - 0.15).abs() < 1e-12,
            "the stop would crawl at 0.1·1.5, not {crawl}"
        );
        let up = r.drive_under_cg(1.0).unwrap();
        assert!(
            (up.v_mps - 0.66).abs() < 1e-12 && up.w_radps == 0.0,
            "{up:?}"
        );
        // Never past the command's speed.
        assert!((r.drive_under_cg(0.61).unwrap().v_mps - 0.61).abs() < 1e-12);
        // A command no faster the same way, or reversed, is a stop request.
        for cmd in [0.6, 0.3, 0.0, -0.5] {
            assert_eq!(r.drive_under_cg(cmd), None, "cmd {cmd}");
        }
        // Standing still it does not start driving.
        assert_eq!(
            husky_ramps_pitching(45.0, true, 0.0, (1.0, 0.0)).drive_under_cg(1.0),
            None
        );
        // On 40° braking is still end-safe: 0.72·g·cos40/0.7375 = 7.334 >
        // g·sin40 + 1.0 = 7.3035, a 0.03 m/s² stop.
        assert_eq!(
            husky_ramps_pitching(40.0, true, 0.6, (1.0, 0.0)).drive_under_cg(1.0),
            None
        );
    }

    /// Regression: the speed-up's premise is that holding speed loads the
    /// leading end past ρ_max itself, not merely past the ramps' 0.72 aim.
    #[test]
    fn a_speed_up_only_where_holding_speed_loads_the_leading_end_past_the_limit() {
        // Husky on 45° facing downhill: the pull g·sin45 = 6.9344 m/s² is
        // past the aim's 6.7698 (the end-safe deceleration is −0.165 m/s²)
        // but under the limit's 0.8·g·cos45/0.7375 = 7.5220: holding speed
        // keeps the front at 0.7375·6.9344/(g·cos45) = 0.7375. With a
        // pitch rate's 0.5 m/s² it is still under (7.4344); the stop, not
        // the speed-up.
        for load in [0.0, 0.5] {
            let r = husky_ramps_pitching(45.0, true, 0.6, (load, 0.0));
            assert!(r.decel_mps2 < 0.0, "{}", r.decel_mps2);
            assert_eq!(r.drive_under_cg(1.0), None, "load {load}");
        }
        // 0.6 m/s² takes it past (7.5344).
        assert!(husky_ramps_pitching(45.0, true, 0.6, (0.6, 0.0))
            .drive_under_cg(1.0)
            .is_some());
        // Reversing, the rear likewise: 45° facing uphill, backing down.
        assert_eq!(
            husky_ramps_pitching(45.0, false, -0.6, (0.0, 0.5)).drive_under_cg(-1.0),
            None
        );
        assert!(husky_ramps_pitching(45.0, false, -0.6, (0.0, 0.6))
            .drive_under_cg(-1.0)
            .is_some());
    }

    /// Regression (field trial 2081, limit mode: a top-box Jackal on 22.9°
    /// whose worst-case CG reads a front index of 1.20 standing): where the
    /// slope alone loads the leading end past ρ_max, no speed keeps it
    /// under, and a speed-up started on odometry noise at rest was braked
    /// off at the platform's 20 m/s² and pitched the vehicle over.
    #[test]
    fn no_speed_up_where_the_slope_alone_loads_the_leading_end_past_the_limit() {
        // Husky on 50° facing downhill: 0.7375·g·sin50/(g·cos50) = 0.879
        // standing, past 0.8. Neither creeping nor pitching gets a speed-up.
        for (v, load) in [(0.02, 0.0), (0.6, 0.0), (0.6, 1.0)] {
            let r = husky_ramps_pitching(50.0, true, v, (load, 0.0));
            assert!(r.decel_mps2 < 0.0);
            assert_eq!(r.drive_under_cg(1.0), None, "v {v} load {load}");
            // The stop crawls at 0.1·1.5 m/s² instead.
            let stop = r.stop();
            assert!(
                (stop.v_mps - (v - 0.15 * 0.02)).abs() < 1e-12,
                "{stop:?} from {v}"
            );
        }
        // The rear likewise, backing down 50°.
        let r = husky_ramps_pitching(50.0, false, -0.6, (0.0, 1.0));
        assert_eq!(r.drive_under_cg(-1.0), None);
    }

    /// Regression (paper-40deg with a 0.15 s actuation delay, trial 37,
    /// limit mode): the speed-up started from the measured speed, which
    /// lagged the previous output by the delay, so it asked for less than
    /// the platform was already asked (0.07 -> 0.06 m/s) and rose at
    /// 0.4 m/s² instead of the end-safe 3 while the Husky pitched over.
    #[test]
    fn a_speed_up_recovery_never_asks_for_less_than_the_previous_output() {
        let p = crate::presets::husky();
        let a = 45f64.to_radians();
        // Measured 0.01 m/s, previous output 0.07 m/s, 20 ms ago; the
        // chassis pitching over (1.0 m/s² toward the front, as above).
        let r = Ramps::new(
            &crate::rollover::RolloverIndex::new(&p, crate::rollover::IndexForm::PerSide),
            &p,
            Interval::point(crate::math::G_MPS2 * libm::sin(a)),
            (1.0, 0.0),
            libm::cos(a),
            0.8,
            RampStart::new(0.01, Some((0.02, 0.07)), 0.02),
        );
        // One 3 m/s² step from the previous output: 0.07 + 0.06.
        let up = r.drive_under_cg(0.5).unwrap();
        assert!((up.v_mps - 0.13).abs() < 1e-12, "{up:?}");
        // A previous output above the command: one step down toward the
        // command (0.3 - 0.06), between the command and the previous output.
        let r2 = r.with_start(RampStart::new(0.01, Some((0.02, 0.3)), 0.02));
        assert!((r2.drive_under_cg(0.2).unwrap().v_mps - 0.24).abs() < 1e-12);
        // Without a previous output it starts from the measured speed.
        let r3 = r.with_start(RampStart::new(0.01, None, 0.02));
        assert!((r3.drive_under_cg(0.5).unwrap().v_mps - 0.07).abs() < 1e-12);
    }

    #[test]
    fn reversing_downhill_the_rear_is_recovered_the_same_way() {
        // Facing uphill on 45°, backing down at 0.6 m/s with the chassis
        // pitching over its rear (1.0 m/s²): the rear's end-safe a_x is
        // 6.7698 − 7.9344 = −1.1646 m/s² at most (it needs the reverse
        // speed to grow), the mirror of the forward case.
        let r = husky_ramps_pitching(45.0, false, -0.6, (0.0, 1.0));
        let up = r.drive_under_cg(-1.0).unwrap();
        assert!(
            (up.v_mps + 0.66).abs() < 1e-12 && up.w_radps == 0.0,
            "{up:?}"
        );
        assert_eq!(r.drive_under_cg(-0.6), None);
        assert_eq!(r.drive_under_cg(0.5), None);
    }

    #[test]
    fn blend_runs_from_the_stop_to_the_command() {
        let stop = Twist::new(0.9, 0.0);
        let cmd = Twist::new(1.0, 2.0);
        assert_eq!(blend(stop, cmd, 0.0), stop);
        assert_eq!(blend(stop, cmd, 1.0), cmd);
        let half = blend(stop, cmd, 0.5);
        assert!((half.v_mps - 0.95).abs() < 1e-12 && (half.w_radps - 1.0).abs() < 1e-12);
        // From a stop that keeps half the turn, the turn runs from it.
        let steered = Twist::new(0.9, 1.0);
        assert_eq!(blend(steered, cmd, 0.0), steered);
        let quarter = blend(steered, cmd, 0.25);
        assert!((quarter.v_mps - 0.925).abs() < 1e-12 && (quarter.w_radps - 1.25).abs() < 1e-12);
    }
}
