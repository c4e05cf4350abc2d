//! Skid-steer kinematics in REP-103 signs (x forward, y left, ω
//! counter-clockwise positive).
//!
//! The paper's Eq. 1 reads ω = (u_L − u_R)/β, which makes clockwise positive;
//! rollguard uses ω = (u_R − u_L)/β everywhere (DESIGN.md §2.1).

/// A planar velocity: forward speed and yaw rate.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Twist {
    /// Forward speed, m/s (negative = reversing).
    pub v_mps: f64,
    /// Yaw rate, rad/s, counter-clockwise positive (REP-103).
    pub w_radps: f64,
}

impl Twist {
    /// Standing still.
    pub const ZERO: Self = Self {
        v_mps: 0.0,
        w_radps: 0.0,
    };

    /// A twist from its two components.
    pub const fn new(v_mps: f64, w_radps: f64) -> Self {
        Self { v_mps, w_radps }
    }

    /// Both components multiplied by `k` (keeps the path's curvature).
    pub fn scaled(self, k: f64) -> Self {
        Self {
            v_mps: self.v_mps * k,
            w_radps: self.w_radps * k,
        }
    }

    /// True when both components are finite.
    pub fn is_finite(&self) -> bool {
        self.v_mps.is_finite() && self.w_radps.is_finite()
    }
}

/// Surface speeds of the left and right wheels, m/s.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct WheelSpeeds {
    /// Left wheels' surface speed u_L = r·Ω_L, m/s.
    pub left_mps: f64,
    /// Right wheels' surface speed u_R = r·Ω_R, m/s.
    pub right_mps: f64,
}

/// Eq. 1 in REP-103 signs: the twist produced by the given wheel speeds.
pub fn twist_from_wheels(wheels: WheelSpeeds, beta_m: f64) -> Twist {
    Twist {
        v_mps: 0.5 * (wheels.left_mps + wheels.right_mps),
        w_radps: (wheels.right_mps - wheels.left_mps) / beta_m,
    }
}

/// Inverse of [`twist_from_wheels`]: u_{L,R} = v ∓ (β/2)·ω.
pub fn wheels_from_twist(twist: Twist, beta_m: f64) -> WheelSpeeds {
    let half = 0.5 * beta_m * twist.w_radps;
    WheelSpeeds {
        left_mps: twist.v_mps - half,
        right_mps: twist.v_mps + half,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counter_clockwise_is_positive() {
        // Right wheels faster: the robot turns left, ω > 0 (REP-103).
        let t = twist_from_wheels(
            WheelSpeeds {
                left_mps: -0.5,
                right_mps: 0.5,
            },
            1.0,
        );
        assert_eq!(t, Twist::new(0.0, 1.0));
    }

    #[test]
    fn wheels_round_trip() {
        let t = Twist::new(0.4, -1.3);
        let back = twist_from_wheels(wheels_from_twist(t, 1.03), 1.03);
        assert!((back.v_mps - t.v_mps).abs() < 1e-15 && (back.w_radps - t.w_radps).abs() < 1e-15);
    }
}
