//! The platform's own velocity controller in front of the motors: velocity
//! limits, the wheel-speed envelope and acceleration rate limits (like ROS
//! `diff_drive_controller`'s limiter and Clearpath's firmware), all in
//! *command* space; and what the vehicle then does.
//!
//! The controller turns ω into wheel speeds through its own effective track
//! T_c = track × `controller_track_multiplier` (Clearpath's
//! `wheel_separation_multiplier`): u_{L,R} = v ∓ ω·T_c/2. The vehicle turns
//! at (u_R − u_L)/β, so it realises k·ω with k = T_c/β (1.039 for the stock
//! Husky, 1.010 for the Jackal; ≈ 0.5 for the Husky of the DRIVE logs, whose
//! controller used the bare 0.538 m baseline). Models predict *realised*
//! twists; [`VelocityController::realised`] maps one to the other.

use crate::kinematics::Twist;
use crate::math::approach;
use crate::platform::Platform;

/// Rate limiter plus wheel-speed envelope, stepped at a fixed period.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VelocityController {
    dv_max_mps: f64,
    dw_max_radps: f64,
    v_max_mps: f64,
    w_max_radps: f64,
    half_track_m: f64,
    turn_gain: f64,
    wheel_speed_max_mps: f64,
}

impl VelocityController {
    /// The controller of `platform`, stepped every `dt_s` seconds.
    pub fn new(platform: &Platform, dt_s: f64) -> Self {
        let l = &platform.limits;
        let track_c = platform.geometry.track_m * platform.kinematics.controller_track_multiplier;
        Self {
            dv_max_mps: l.accel_max_mps2 * dt_s,
            dw_max_radps: l.yaw_accel_max_radps2 * dt_s,
            v_max_mps: l.v_max_mps,
            w_max_radps: l.w_max_radps,
            half_track_m: 0.5 * track_c,
            turn_gain: track_c / platform.kinematics.beta_m,
            wheel_speed_max_mps: l.wheel_speed_max_mps,
        }
    }

    /// k = T_c/β: realised turn rate per commanded turn rate.
    pub fn turn_gain(&self) -> f64 {
        self.turn_gain
    }

    /// The command the platform will actually try to reach: clamped to its
    /// velocity limits, then scaled (curvature kept) until no wheel exceeds
    /// its top speed, |v| + (T_c/2)|ω| ≤ u_max.
    pub fn target(&self, command: Twist) -> Twist {
        let c = Twist::new(
            command.v_mps.clamp(-self.v_max_mps, self.v_max_mps),
            command.w_radps.clamp(-self.w_max_radps, self.w_max_radps),
        );
        let need = c.v_mps.abs() + self.half_track_m * c.w_radps.abs();
        if need > self.wheel_speed_max_mps && need > 0.0 {
            c.scaled(self.wheel_speed_max_mps / need)
        } else {
            c
        }
    }

    /// One period: the setpoint moves toward `target` within the rate limits.
    pub fn step(&self, setpoint: Twist, target: Twist) -> Twist {
        Twist::new(
            approach(setpoint.v_mps, target.v_mps, self.dv_max_mps),
            approach(setpoint.w_radps, target.w_radps, self.dw_max_radps),
        )
    }

    /// What the vehicle does for a command-space setpoint.
    pub fn realised(&self, setpoint: Twist) -> Twist {
        Twist::new(setpoint.v_mps, self.turn_gain * setpoint.w_radps)
    }

    /// The command-space setpoint that realises `twist` (inverse of
    /// [`VelocityController::realised`]).
    pub fn commanded(&self, twist: Twist) -> Twist {
        Twist::new(twist.v_mps, twist.w_radps / self.turn_gain)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::presets::husky;

    #[test]
    fn the_stock_husky_turns_a_little_faster_than_commanded() {
        // T_c = 0.5708 × 1.875 = 1.07025 m; k = 1.07025 / 1.03 = 1.03908.
        let c = VelocityController::new(&husky(), 0.01);
        assert!((c.turn_gain() - 1.070_25 / 1.03).abs() < 1e-12);
        let r = c.realised(Twist::new(0.2, 1.0));
        assert!((r.w_radps - 1.039_08).abs() < 1e-5);
        assert_eq!(c.commanded(r), Twist::new(0.2, 1.0));
    }

    #[test]
    fn wheel_envelope_uses_the_controller_track() {
        // (1, 2): 1 + 0.535125 × 2 = 2.07025 > 1 → scaled by 1/2.07025.
        let c = VelocityController::new(&husky(), 0.01);
        let t = c.target(Twist::new(1.0, 2.0));
        assert!((t.v_mps - 1.0 / 2.070_25).abs() < 1e-9, "{t:?}");
    }
}
