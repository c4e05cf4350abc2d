//! Terrain attitude from the IMU: slope inclination α and the vehicle's
//! heading relative to the fall line δ, assuming the chassis sits on the
//! local plane (no suspension roll, DESIGN.md §2 and the paper's ϕ ≈ 0).
//!
//! Conventions: δ = 0 faces straight downhill; δ = +90° puts the downhill
//! side on the vehicle's right (the vehicle has turned 90° counter-clockwise
//! from facing downhill). The lateral gravity component toward the vehicle's
//! right is then g·sin α·sin δ.

use crate::math::{acos, atan2, cos, sin, sqrt};

/// Where "up" is, seen from the vehicle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Attitude {
    /// Inclination of the local plane, rad, in [0, π/2].
    pub slope_rad: f64,
    /// Heading relative to the fall line, rad (0 = facing downhill,
    /// +π/2 = downhill on the right).
    pub heading_from_fall_line_rad: f64,
}

/// Why an attitude could not be formed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AttitudeError {
    /// A component was NaN or infinite.
    NonFinite,
    /// The vector or quaternion had (near) zero length.
    Degenerate,
    /// The vehicle is upside down or on its side (up more than 90° away).
    BeyondVertical,
}

impl core::fmt::Display for AttitudeError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            Self::NonFinite => "attitude input is not finite",
            Self::Degenerate => "attitude input has zero length",
            Self::BeyondVertical => "vehicle is tilted more than 90 degrees",
        })
    }
}

#[cfg(feature = "std")]
impl std::error::Error for AttitudeError {}

impl Attitude {
    /// Level ground.
    pub const LEVEL: Self = Self {
        slope_rad: 0.0,
        heading_from_fall_line_rad: 0.0,
    };

    /// From the slope angle and the heading relative to the fall line.
    pub const fn new(slope_rad: f64, heading_from_fall_line_rad: f64) -> Self {
        Self {
            slope_rad,
            heading_from_fall_line_rad,
        }
    }

    /// From the world "up" direction expressed in the body frame (REP-103
    /// body axes). Its length does not matter.
    pub fn from_up_in_body(up: [f64; 3]) -> Result<Self, AttitudeError> {
        if !up.iter().all(|x| x.is_finite()) {
            return Err(AttitudeError::NonFinite);
        }
        let n = sqrt(up[0] * up[0] + up[1] * up[1] + up[2] * up[2]);
        if n.is_nan() || n <= 1e-9 {
            return Err(AttitudeError::Degenerate);
        }
        let (ux, uy, uz) = (up[0] / n, up[1] / n, up[2] / n);
        if uz < 0.0 {
            return Err(AttitudeError::BeyondVertical);
        }
        let slope_rad = acos(uz.min(1.0));
        // Downhill in the body plane is (−ux, −uy); the heading from it to
        // the body x axis, counter-clockwise, is atan2(uy, −ux). Exactly
        // level ground has no fall line: report 0.
        let heading = if ux == 0.0 && uy == 0.0 {
            0.0
        } else {
            atan2(uy, -ux)
        };
        Ok(Self {
            slope_rad,
            heading_from_fall_line_rad: heading,
        })
    }

    /// From an accelerometer's specific force at rest or in steady motion
    /// (it points "up", away from gravity), in the body frame, m/s².
    pub fn from_specific_force(f_body_mps2: [f64; 3]) -> Result<Self, AttitudeError> {
        Self::from_up_in_body(f_body_mps2)
    }

    /// From an orientation quaternion (x, y, z, w) rotating body vectors into
    /// a world frame whose z axis points up (ROS `sensor_msgs/Imu`
    /// orientation, REP-103/105).
    pub fn from_quaternion(x: f64, y: f64, z: f64, w: f64) -> Result<Self, AttitudeError> {
        if !(x.is_finite() && y.is_finite() && z.is_finite() && w.is_finite()) {
            return Err(AttitudeError::NonFinite);
        }
        let n2 = x * x + y * y + z * z + w * w;
        if n2.is_nan() || n2 <= 1e-12 {
            return Err(AttitudeError::Degenerate);
        }
        let s = 2.0 / n2;
        // World up in body = third row of R(q).
        let up = [
            s * (x * z - w * y),
            s * (y * z + w * x),
            1.0 - s * (x * x + y * y),
        ];
        Self::from_up_in_body(up)
    }

    /// World up in the body frame for this attitude (the inverse of
    /// [`Attitude::from_up_in_body`]).
    pub fn up_in_body(&self) -> [f64; 3] {
        let (sa, ca) = (sin(self.slope_rad), cos(self.slope_rad));
        let (sd, cd) = (
            sin(self.heading_from_fall_line_rad),
            cos(self.heading_from_fall_line_rad),
        );
        [-sa * cd, sa * sd, ca]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::f64::consts::FRAC_PI_2;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-12
    }

    #[test]
    fn level_quaternion_is_level() {
        let a = Attitude::from_quaternion(0.0, 0.0, 0.0, 1.0).unwrap();
        assert_eq!(a, Attitude::LEVEL);
    }

    #[test]
    fn roll_right_side_down_puts_downhill_on_the_right() {
        // Roll +30° about x (REP-103: right-hand rule, left side rises, so the
        // right side is downhill): δ = +90°.
        let half = 15f64.to_radians();
        let a = Attitude::from_quaternion(libm::sin(half), 0.0, 0.0, libm::cos(half)).unwrap();
        assert!(close(a.slope_rad, 30f64.to_radians()));
        assert!(close(a.heading_from_fall_line_rad, FRAC_PI_2));
    }

    #[test]
    fn pitch_nose_down_faces_downhill() {
        // Pitch +20° about y tips the nose down (x toward −z): facing downhill.
        let half = 10f64.to_radians();
        let a = Attitude::from_quaternion(0.0, libm::sin(half), 0.0, libm::cos(half)).unwrap();
        assert!(close(a.slope_rad, 20f64.to_radians()));
        assert!(close(a.heading_from_fall_line_rad, 0.0));
    }

    #[test]
    fn yaw_does_not_change_attitude() {
        let half = 0.7f64;
        let a = Attitude::from_quaternion(0.0, 0.0, libm::sin(half), libm::cos(half)).unwrap();
        assert!(close(a.slope_rad, 0.0));
    }

    #[test]
    fn up_vector_round_trips() {
        let a = Attitude::new(0.6, -2.0);
        let b = Attitude::from_up_in_body(a.up_in_body()).unwrap();
        assert!(close(a.slope_rad, b.slope_rad));
        assert!(close(
            a.heading_from_fall_line_rad,
            b.heading_from_fall_line_rad
        ));
    }

    #[test]
    fn bad_inputs_are_errors_not_panics() {
        assert_eq!(
            Attitude::from_quaternion(f64::NAN, 0.0, 0.0, 1.0),
            Err(AttitudeError::NonFinite)
        );
        assert_eq!(
            Attitude::from_quaternion(0.0, 0.0, 0.0, 0.0),
            Err(AttitudeError::Degenerate)
        );
        assert_eq!(
            Attitude::from_up_in_body([0.0, 0.0, -1.0]),
            Err(AttitudeError::BeyondVertical)
        );
        assert_eq!(
            Attitude::from_specific_force([0.0, 0.0, 0.0]),
            Err(AttitudeError::Degenerate)
        );
    }
}
