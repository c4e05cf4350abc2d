//! The platform's own velocity controller in front of the motors: wheel
//! saturation of the target, then acceleration rate limits (like ROS
//! `diff_drive_controller`'s limiter and Clearpath's firmware).

use crate::kinematics::{saturate_wheels, Twist};
use crate::math::approach;
use crate::platform::Platform;

/// Rate limiter plus wheel-speed envelope, stepped at a fixed period.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VelocityController {
    dv_max_mps: f64,
    dw_max_radps: f64,
    v_max_mps: f64,
    w_max_radps: f64,
    beta_m: f64,
    wheel_speed_max_mps: f64,
}

impl VelocityController {
    /// The controller of `platform`, stepped every `dt_s` seconds.
    pub fn new(platform: &Platform, dt_s: f64) -> Self {
        let l = &platform.limits;
        Self {
            dv_max_mps: l.accel_max_mps2 * dt_s,
            dw_max_radps: l.yaw_accel_max_radps2 * dt_s,
            v_max_mps: l.v_max_mps,
            w_max_radps: l.w_max_radps,
            beta_m: platform.kinematics.beta_m,
            wheel_speed_max_mps: l.wheel_speed_max_mps,
        }
    }

    /// The command the platform will actually try to reach: clamped to its
    /// velocity limits, then scaled into the wheel-speed envelope.
    pub fn target(&self, command: Twist) -> Twist {
        let clamped = Twist::new(
            command.v_mps.clamp(-self.v_max_mps, self.v_max_mps),
            command.w_radps.clamp(-self.w_max_radps, self.w_max_radps),
        );
        saturate_wheels(clamped, self.beta_m, self.wheel_speed_max_mps)
    }

    /// One period: the setpoint moves toward `target` within the rate limits.
    pub fn step(&self, setpoint: Twist, target: Twist) -> Twist {
        Twist::new(
            approach(setpoint.v_mps, target.v_mps, self.dv_max_mps),
            approach(setpoint.w_radps, target.w_radps, self.dw_max_radps),
        )
    }
}
