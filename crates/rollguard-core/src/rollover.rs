//! The rollover index: how close the load transfer is to lifting one side's
//! wheels.
//!
//! Two forms (DESIGN.md §2.2–2.3):
//! - [`IndexForm::PerSide`] (default): ρ_side = h·a_side / (d_side·g·cos α),
//!   with d_R = T_tip/2 + e and d_L = T_tip/2 − e the lateral distances from
//!   the CG to the tip lines at the outer tyre edges (e = CG offset, positive
//!   left). The wheels opposite `side` lift exactly at ρ_side = 1. With e = 0
//!   and T_tip = T it equals |LTR| with the normal load g·cos α.
//! - [`IndexForm::PaperEq7`]: the paper's LTR = (2h/T)(v·ω + g·sin ξ)/g,
//!   symmetric CG, track at the wheel centres, divided by g rather than
//!   g·cos α. Kept to reproduce the paper; it under-reads on slopes (with it
//!   the Husky could never tip statically, since T/2h > 1).
//!
//! Sign: `a_right` is the lateral load (per unit mass) pushing the vehicle
//! toward its right: a_R = v·ω + g·sin α·sin δ. Turning left (ω > 0) while
//! driving forward loads the right wheels.

use crate::math::G_MPS2;
use crate::platform::Platform;

/// Which side a rollover would go toward (the side whose wheels stay down;
/// the other side's wheels lift).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Side {
    /// Tipping toward the vehicle's left (right wheels lift).
    Left,
    /// Tipping toward the vehicle's right (left wheels lift).
    Right,
}

impl Side {
    /// `"left"` or `"right"`.
    pub fn as_str(self) -> &'static str {
        match self {
            Side::Left => "left",
            Side::Right => "right",
        }
    }
}

/// How the index is normalised.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum IndexForm {
    /// Per-side index with the normal load g·cos α, the CG offset and the
    /// outer-edge tip lines (DESIGN.md §2.3). Physically sound; default.
    #[default]
    PerSide,
    /// The paper's Eq. 7 exactly (÷g, symmetric CG, track at wheel centres).
    PaperEq7,
}

/// The index toward each side.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SideIndices {
    /// Index toward the right (left wheels lift at 1).
    pub right: f64,
    /// Index toward the left (right wheels lift at 1).
    pub left: f64,
}

impl SideIndices {
    /// The larger of the two, with its side.
    pub fn peak(&self) -> (f64, Side) {
        if self.right >= self.left {
            (self.right, Side::Right)
        } else {
            (self.left, Side::Left)
        }
    }
}

/// Precomputed constants of the index for one platform and form.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RolloverIndex {
    form: IndexForm,
    /// h / d_R (per-side) or 2h/T (paper).
    gain_right: f64,
    /// h / d_L (per-side) or 2h/T (paper).
    gain_left: f64,
}

impl RolloverIndex {
    /// The index of `platform` in the given form.
    pub fn new(platform: &Platform, form: IndexForm) -> Self {
        let h = platform.mass.cg_height_m;
        match form {
            IndexForm::PerSide => Self {
                form,
                gain_right: h / platform.cg_to_right_tip_m(),
                gain_left: h / platform.cg_to_left_tip_m(),
            },
            IndexForm::PaperEq7 => {
                let k = 2.0 * h / platform.geometry.track_m;
                Self {
                    form,
                    gain_right: k,
                    gain_left: k,
                }
            }
        }
    }

    /// Which form this is.
    pub fn form(&self) -> IndexForm {
        self.form
    }

    /// The normaliser g·cos α (per-side) or g (paper), m/s².
    pub fn normal_accel_mps2(&self, cos_slope: f64) -> f64 {
        match self.form {
            IndexForm::PerSide => G_MPS2 * cos_slope,
            IndexForm::PaperEq7 => G_MPS2,
        }
    }

    /// Indices for the largest loads toward each side, m/s²:
    /// `a_right_max` = max a_R, `a_left_max` = max(−a_R).
    pub fn from_loads(&self, a_right_max: f64, a_left_max: f64, cos_slope: f64) -> SideIndices {
        let n = self.normal_accel_mps2(cos_slope);
        SideIndices {
            right: self.gain_right * a_right_max / n,
            left: self.gain_left * a_left_max / n,
        }
    }

    /// Indices for one exact state: speed v, turn rate ω, lateral gravity
    /// component toward the right g·sin α·sin δ.
    pub fn at(
        &self,
        v_mps: f64,
        w_radps: f64,
        lateral_gravity_right_mps2: f64,
        cos_slope: f64,
    ) -> SideIndices {
        let a_r = v_mps * w_radps + lateral_gravity_right_mps2;
        self.from_loads(a_r, -a_r, cos_slope)
    }
}

/// Static side-slope angle at which the vehicle tips toward `side`, rad
/// (per-side form: atan(d_side / h)).
pub fn static_tip_angle_rad(platform: &Platform, side: Side) -> f64 {
    let d = match side {
        Side::Right => platform.cg_to_right_tip_m(),
        Side::Left => platform.cg_to_left_tip_m(),
    };
    libm::atan2(d, platform.mass.cg_height_m)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::presets::husky;

    #[test]
    fn husky_static_tip_angles_match_design() {
        // DESIGN.md §5: 55.4° toward its CG side (right, e = −0.069 m),
        // 65.4° the other way. By hand: T_tip/2 = (0.5708 + 0.1143)/2 =
        // 0.34255; atan(0.27355/0.1888) = 55.39°, atan(0.41155/0.1888) = 65.36°.
        let p = husky();
        let right = static_tip_angle_rad(&p, Side::Right).to_degrees();
        let left = static_tip_angle_rad(&p, Side::Left).to_degrees();
        assert!((right - 55.39).abs() < 0.01, "{right}");
        assert!((left - 65.36).abs() < 0.01, "{left}");
        // With the offset removed: atan(0.34255/0.1888) = 61.14°.
        let mut sym = p;
        sym.mass.cg_lateral_offset_m = 0.0;
        assert!((static_tip_angle_rad(&sym, Side::Right).to_degrees() - 61.14).abs() < 0.01);
    }

    #[test]
    fn index_is_one_at_the_static_tip_angle() {
        let p = husky();
        let idx = RolloverIndex::new(&p, IndexForm::PerSide);
        let a = static_tip_angle_rad(&p, Side::Right);
        let s = idx.at(0.0, 0.0, G_MPS2 * libm::sin(a), libm::cos(a));
        assert!((s.right - 1.0).abs() < 1e-12);
    }

    #[test]
    fn husky_40deg_side_slope_fast_turn_both_forms() {
        // v = 1 m/s, ω = 2 rad/s, 40° slope, downhill on the right (δ = +90°).
        // a_R = 1·2 + 9.80665·sin 40° = 2 + 6.303593 = 8.303593 m/s².
        let p = husky();
        let (s40, c40) = (libm::sin(40f64.to_radians()), libm::cos(40f64.to_radians()));
        let a_r = 2.0 + G_MPS2 * s40;
        assert!((a_r - 8.303593).abs() < 1e-6);
        // Per-side: 0.1888·8.3036 / (0.27355·9.80665·0.766044) = 0.76288.
        let per_side = RolloverIndex::new(&p, IndexForm::PerSide).at(1.0, 2.0, G_MPS2 * s40, c40);
        assert!(
            (per_side.right - 0.76288).abs() < 1e-4,
            "{}",
            per_side.right
        );
        // Paper Eq. 7: (2·0.1888/0.5708)·8.3036/9.80665 = 0.66153·0.84673 = 0.56013.
        let paper = RolloverIndex::new(&p, IndexForm::PaperEq7).at(1.0, 2.0, G_MPS2 * s40, c40);
        assert!((paper.right - 0.56013).abs() < 1e-4, "{}", paper.right);
        assert!((paper.left + 0.56013).abs() < 1e-4);
        // Mirror: downhill on the left, turning right — the left-side index
        // uses d_L = 0.41155: 0.1888·8.3036/(0.41155·9.80665·0.766044) = 0.50707.
        let mirrored = RolloverIndex::new(&p, IndexForm::PerSide).at(1.0, -2.0, -G_MPS2 * s40, c40);
        assert!((mirrored.left - 0.50707).abs() < 1e-4, "{}", mirrored.left);
    }
}
