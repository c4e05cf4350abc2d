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
use crate::math::approach;
use crate::platform::Limits;
use crate::rollover::RolloverIndex;

/// The fraction of ρ_max the ramps aim at.
pub const END_RAMP_FRACTION: f64 = 0.9;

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
    /// One decision period, s.
    period_s: f64,
}

impl Ramps {
    /// The ramps for a platform with `index` and `limits` on a slope with
    /// `cos_slope` and the downhill pull along the body
    /// `longitudinal_gravity_mps2` (g·sin α·cos δ), decided every
    /// `period_s`, under the limit `rho_max`.
    pub fn new(
        index: &RolloverIndex,
        limits: &Limits,
        longitudinal_gravity_mps2: f64,
        cos_slope: f64,
        rho_max: f64,
        period_s: f64,
    ) -> Self {
        let (lo, hi) = index.end_accel_limits_mps2(
            END_RAMP_FRACTION * rho_max,
            longitudinal_gravity_mps2,
            cos_slope,
        );
        let a = limits.accel_max_mps2;
        Self {
            decel_mps2: (-lo).min(a),
            accel_mps2: hi.min(a),
            accel_max_mps2: a,
            brake_decel_mps2: limits.brake_decel_mps2,
            v_max_mps: limits.v_max_mps,
            period_s,
        }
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

    /// The controlled stop from `start`: (0, 0) where the platform's own
    /// braking is end-safe, else the speed ramped one period toward zero at
    /// the stop's rate; no turn either way.
    pub fn stop(&self, start: Twist) -> Twist {
        let Some(rate) = self.stop_rate_mps2(start.v_mps) else {
            return Twist::ZERO;
        };
        Twist {
            v_mps: approach(start.v_mps, 0.0, rate * self.period_s)
                .max(-self.v_max_mps)
                .min(self.v_max_mps),
            w_radps: 0.0,
        }
    }

    /// `cmd` with its speed change from `start` limited to one period at the
    /// end-safe rates, in the directions where the platform's own rate limit
    /// is more than they allow (elsewhere the platform's limit is left to
    /// act).
    pub fn shape(&self, start: Twist, cmd: Twist) -> Twist {
        let (dec, acc) = self.allowed_mps2();
        let lo = if self.decel_mps2 < self.accel_max_mps2 {
            start.v_mps - dec * self.period_s
        } else {
            f64::NEG_INFINITY
        };
        let hi = if self.accel_mps2 < self.accel_max_mps2 {
            start.v_mps + acc * self.period_s
        } else {
            f64::INFINITY
        };
        Twist {
            v_mps: cmd.v_mps.max(lo).min(hi),
            ..cmd
        }
    }
}

/// `stop + λ·(cmd − stop)`: λ = 1 is the command, λ = 0 the controlled
/// stop. The stop turns at zero, so the turn rate is λ·ω exactly; the speed
/// moves from the stop's toward the command's (when the command asks for
/// less speed than the stop's ramp, the ramp's is kept: slower would brake
/// harder than the end index allows).
pub(crate) fn blend(stop: Twist, cmd: Twist, lambda: f64) -> Twist {
    if lambda >= 1.0 {
        return cmd;
    }
    Twist {
        v_mps: stop.v_mps + lambda * (cmd.v_mps - stop.v_mps),
        w_radps: lambda * cmd.w_radps,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blend_runs_from_the_stop_to_the_command() {
        let stop = Twist::new(0.9, 0.0);
        let cmd = Twist::new(1.0, 2.0);
        assert_eq!(blend(stop, cmd, 0.0), stop);
        assert_eq!(blend(stop, cmd, 1.0), cmd);
        let half = blend(stop, cmd, 0.5);
        assert!((half.v_mps - 0.95).abs() < 1e-12 && (half.w_radps - 1.0).abs() < 1e-12);
    }
}
