//! The platform's own differential-drive controller, as the simulated
//! platform runs it between the monitor's output and the motors: velocity
//! and wheel-envelope limits and acceleration rate limits (the core's
//! [`VelocityController`], the same one the monitor's model assumes), then
//! wheel speeds through the controller's effective track (Clearpath's
//! `wheel_separation_multiplier` × track), clipped to the wheels' top speed.

use rollguard_core::model::VelocityController;
use rollguard_core::{Platform, Twist};

/// Stateful controller, stepped once per physics step.
#[derive(Clone, Debug)]
pub struct DiffDrive {
    limiter: VelocityController,
    setpoint: Twist,
    half_track_m: f64,
    wheel_radius_m: f64,
    wheel_speed_max_mps: f64,
}

impl DiffDrive {
    /// The controller of `platform`, stepped every `dt_s`.
    pub fn new(platform: &Platform, dt_s: f64) -> Self {
        Self {
            limiter: VelocityController::new(platform, dt_s),
            setpoint: Twist::ZERO,
            half_track_m: 0.5
                * platform.geometry.track_m
                * platform.kinematics.controller_track_multiplier,
            wheel_radius_m: platform.geometry.wheel_radius_m,
            wheel_speed_max_mps: platform.limits.wheel_speed_max_mps,
        }
    }

    /// The current rate-limited setpoint.
    pub fn setpoint(&self) -> Twist {
        self.setpoint
    }

    /// One step toward `command`: returns the wheel speed targets (left,
    /// right), rad/s of the wheel.
    pub fn step(&mut self, command: Twist) -> (f64, f64) {
        let target = self.limiter.target(command);
        self.setpoint = self.limiter.step(self.setpoint, target);
        let sp = self.setpoint;
        let (mut ul, mut ur) = (
            sp.v_mps - sp.w_radps * self.half_track_m,
            sp.v_mps + sp.w_radps * self.half_track_m,
        );
        let peak = ul.abs().max(ur.abs());
        if peak > self.wheel_speed_max_mps {
            let k = self.wheel_speed_max_mps / peak;
            ul *= k;
            ur *= k;
        }
        (ul / self.wheel_radius_m, ur / self.wheel_radius_m)
    }

    /// Odometry from measured wheel spin rates, as the platform computes it.
    pub fn odometry(&self, left_radps: f64, right_radps: f64) -> Twist {
        let (ul, ur) = (
            left_radps * self.wheel_radius_m,
            right_radps * self.wheel_radius_m,
        );
        Twist::new(0.5 * (ul + ur), (ur - ul) / (2.0 * self.half_track_m))
    }
}
