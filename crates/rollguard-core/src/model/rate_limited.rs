//! The simplest honest model: the platform follows its own rate-limited,
//! wheel-saturated setpoint exactly.

use super::{ModelError, MotionModel, VelocityController};
use crate::kinematics::Twist;
use crate::platform::Platform;

/// Perfect tracking of the platform controller's setpoint.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RateLimitedModel {
    controller: VelocityController,
    dt_s: f64,
}

impl RateLimitedModel {
    /// The model of `platform` sampled every `dt_s` seconds.
    pub fn new(platform: &Platform, dt_s: f64) -> Result<Self, ModelError> {
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return Err(ModelError::BadSamplePeriod);
        }
        Ok(Self {
            controller: VelocityController::new(platform, dt_s),
            dt_s,
        })
    }
}

impl MotionModel for RateLimitedModel {
    fn sample_period_s(&self) -> f64 {
        self.dt_s
    }

    fn predict(&self, start: Twist, command: Twist, out: &mut [Twist]) {
        let target = self.controller.target(command);
        let mut sp = self.controller.commanded(start);
        for o in out.iter_mut() {
            sp = self.controller.step(sp, target);
            *o = self.controller.realised(sp);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::presets::husky;

    #[test]
    fn ramps_at_the_acceleration_limit_then_holds() {
        // Husky: 3 m/s² → 0.03 m/s per 10 ms; 0.5 m/s from rest takes 17 steps.
        let m = RateLimitedModel::new(&husky(), 0.01).unwrap();
        let mut out = [Twist::ZERO; 40];
        m.predict(Twist::ZERO, Twist::new(0.5, 0.0), &mut out);
        assert!((out[0].v_mps - 0.03).abs() < 1e-12);
        assert!((out[39].v_mps - 0.5).abs() < 1e-12);
    }
}
