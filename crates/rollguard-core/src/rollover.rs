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
//! The per-side form also covers the two ends (a pitch-over): ρ_front =
//! h·a_front / (d_F·g·cos α) with d_F = wheelbase/2 − x (x = the CG's
//! forward offset, zero for the stock platforms) and the load toward the
//! front a_front = g·sin α·cos δ − a_x (the downhill pull along the body
//! plus the deceleration); ρ_rear likewise with d_R = wheelbase/2 + x and
//! a_rear = −a_front. A short-wheelbase robot (the Jackal: h/d = 0.97)
//! pitches over braking downhill or accelerating uphill long before it rolls
//! sideways. The paper's form has no end terms.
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
    /// Pitching over the front axle (rear wheels lift).
    Front,
    /// Pitching over the rear axle (front wheels lift).
    Rear,
}

impl Side {
    /// `"left"` or `"right"`.
    pub fn as_str(self) -> &'static str {
        match self {
            Side::Left => "left",
            Side::Right => "right",
            Side::Front => "front",
            Side::Rear => "rear",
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

/// Largest loads per unit mass toward each tip line, m/s².
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Loads {
    /// Toward the right: max a_R.
    pub right: f64,
    /// Toward the left: max(−a_R).
    pub left: f64,
    /// Toward the front: max(−a_x + g·sin α·cos δ).
    pub front: f64,
    /// Toward the rear: max(a_x − g·sin α·cos δ).
    pub rear: f64,
}

impl Loads {
    /// No load toward any line.
    pub const ZERO: Self = Self {
        right: 0.0,
        left: 0.0,
        front: 0.0,
        rear: 0.0,
    };
}

/// The index toward each side and each end.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SideIndices {
    /// Index toward the right (left wheels lift at 1).
    pub right: f64,
    /// Index toward the left (right wheels lift at 1).
    pub left: f64,
    /// Index over the front axle (rear wheels lift at 1); 0 in the paper's form.
    pub front: f64,
    /// Index over the rear axle (front wheels lift at 1); 0 in the paper's form.
    pub rear: f64,
}

impl SideIndices {
    /// The largest of the four, with its side (ties go to the sides, then
    /// right before left, front before rear).
    pub fn peak(&self) -> (f64, Side) {
        let mut best = if self.right >= self.left {
            (self.right, Side::Right)
        } else {
            (self.left, Side::Left)
        };
        for (x, side) in [(self.front, Side::Front), (self.rear, Side::Rear)] {
            if x > best.0 {
                best = (x, side);
            }
        }
        best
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
    /// h / d_front (per-side) or 0 (paper: no pitch term).
    gain_front: f64,
    /// h / d_rear (per-side) or 0.
    gain_rear: f64,
}

impl RolloverIndex {
    /// The index of `platform` in the given form. The per-side form takes
    /// the worst CG the platform's declared CG uncertainty allows toward
    /// each tip line (highest, nearest that line); the paper's form is as
    /// published, at the nominal CG.
    pub fn new(platform: &Platform, form: IndexForm) -> Self {
        match form {
            IndexForm::PerSide => {
                let h = platform.worst_cg_height_m();
                let gain = |side| h / platform.worst_cg_to_tip_m(side);
                Self {
                    form,
                    gain_right: gain(Side::Right),
                    gain_left: gain(Side::Left),
                    gain_front: gain(Side::Front),
                    gain_rear: gain(Side::Rear),
                }
            }
            IndexForm::PaperEq7 => {
                let k = 2.0 * platform.mass.cg_height_m / platform.geometry.track_m;
                Self {
                    form,
                    gain_right: k,
                    gain_left: k,
                    gain_front: 0.0,
                    gain_rear: 0.0,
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

    /// h over the distance to the front and rear tip lines (0 in the
    /// paper's form).
    pub fn end_gains(&self) -> (f64, f64) {
        (self.gain_front, self.gain_rear)
    }

    /// The largest longitudinal acceleration a_x, m/s², in each direction
    /// that keeps both end indices at or below `rho_max` with the downhill
    /// pull `g·sin α·cos δ` along the body: `(most negative, most
    /// positive)`. Braking (a_x < 0) loads the front, accelerating the rear.
    /// Either may have the wrong sign when the slope alone exceeds the
    /// limit. Unbounded in the paper's form.
    pub fn end_accel_limits_mps2(
        &self,
        rho_max: f64,
        longitudinal_gravity_mps2: f64,
        cos_slope: f64,
    ) -> (f64, f64) {
        if self.gain_front <= 0.0 || self.gain_rear <= 0.0 {
            return (f64::NEG_INFINITY, f64::INFINITY);
        }
        let n = rho_max * self.normal_accel_mps2(cos_slope);
        (
            -(n / self.gain_front - longitudinal_gravity_mps2),
            n / self.gain_rear + longitudinal_gravity_mps2,
        )
    }

    /// Indices for the largest loads toward each tip line, m/s².
    pub fn of_loads(&self, loads: Loads, cos_slope: f64) -> SideIndices {
        let n = self.normal_accel_mps2(cos_slope);
        SideIndices {
            right: self.gain_right * loads.right / n,
            left: self.gain_left * loads.left / n,
            front: self.gain_front * loads.front / n,
            rear: self.gain_rear * loads.rear / n,
        }
    }

    /// Indices for one exact state: speed v, turn rate ω, no longitudinal
    /// acceleration, lateral gravity component toward the right g·sin α·sin δ
    /// and longitudinal toward the front g·sin α·cos δ.
    pub fn at(
        &self,
        v_mps: f64,
        w_radps: f64,
        lateral_gravity_right_mps2: f64,
        longitudinal_gravity_front_mps2: f64,
        cos_slope: f64,
    ) -> SideIndices {
        let a_r = v_mps * w_radps + lateral_gravity_right_mps2;
        let a_f = longitudinal_gravity_front_mps2;
        self.of_loads(
            Loads {
                right: a_r,
                left: -a_r,
                front: a_f,
                rear: -a_f,
            },
            cos_slope,
        )
    }
}

/// The lowest static tip angle toward `side` of any CG the platform's
/// declared CG uncertainty allows, rad: what the monitor's index counts on
/// (equal to [`static_tip_angle_rad`] when the CG is known exactly).
pub fn worst_static_tip_angle_rad(platform: &Platform, side: Side) -> f64 {
    libm::atan2(
        platform.worst_cg_to_tip_m(side),
        platform.worst_cg_height_m(),
    )
}

/// Static slope angle at which the vehicle tips toward `side` (a side
/// facing downhill, or an end), rad (per-side form: atan(d_side / h)), at
/// the nominal CG.
pub fn static_tip_angle_rad(platform: &Platform, side: Side) -> f64 {
    let d = match side {
        Side::Right => platform.cg_to_right_tip_m(),
        Side::Left => platform.cg_to_left_tip_m(),
        Side::Front => platform.cg_to_front_tip_m(),
        Side::Rear => platform.cg_to_rear_tip_m(),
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
        let s = idx.at(0.0, 0.0, G_MPS2 * libm::sin(a), 0.0, libm::cos(a));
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
        let per_side =
            RolloverIndex::new(&p, IndexForm::PerSide).at(1.0, 2.0, G_MPS2 * s40, 0.0, c40);
        assert!(
            (per_side.right - 0.76288).abs() < 1e-4,
            "{}",
            per_side.right
        );
        // Paper Eq. 7: (2·0.1888/0.5708)·8.3036/9.80665 = 0.66153·0.84673 = 0.56013.
        let paper =
            RolloverIndex::new(&p, IndexForm::PaperEq7).at(1.0, 2.0, G_MPS2 * s40, 0.0, c40);
        assert!((paper.right - 0.56013).abs() < 1e-4, "{}", paper.right);
        assert!((paper.left + 0.56013).abs() < 1e-4);
        // Mirror: downhill on the left, turning right — the left-side index
        // uses d_L = 0.41155: 0.1888·8.3036/(0.41155·9.80665·0.766044) = 0.50707.
        let mirrored =
            RolloverIndex::new(&p, IndexForm::PerSide).at(1.0, -2.0, -G_MPS2 * s40, 0.0, c40);
        assert!((mirrored.left - 0.50707).abs() < 1e-4, "{}", mirrored.left);
    }

    #[test]
    fn jackal_pitches_over_before_it_rolls() {
        // Jackal: h = 0.1271 m, wheelbase/2 = 0.131 m: atan(0.131/0.1271)
        // = 45.87° over an end; sideways atan(0.205795/0.1271) = 58.30°
        // toward the left (d_L = T_tip/2 − e = 0.207795 − 0.002).
        let p = crate::presets::jackal();
        let end = static_tip_angle_rad(&p, Side::Front).to_degrees();
        assert!((end - 45.866).abs() < 0.001, "{end}");
        let side = static_tip_angle_rad(&p, Side::Left).to_degrees();
        assert!((side - 58.30).abs() < 0.01, "{side}");
        // Facing straight downhill on 30° and braking at 2 m/s²:
        // a_front = 2 + 9.80665·0.5 = 6.903325; ρ_front = 0.1271·6.903325
        // / (0.131·9.80665·0.866025) = 0.78864.
        let idx = RolloverIndex::new(&p, IndexForm::PerSide);
        let (s30, c30) = (0.5, libm::cos(30f64.to_radians()));
        let front = idx
            .of_loads(
                Loads {
                    right: 0.0,
                    left: 0.0,
                    front: 2.0 + G_MPS2 * s30,
                    rear: -(2.0 + G_MPS2 * s30),
                },
                c30,
            )
            .peak();
        assert_eq!(front.1, Side::Front);
        assert!((front.0 - 0.78864).abs() < 1e-4, "{}", front.0);
        // The braking that reaches ρ_max = 0.8 there: 0.8·9.80665·0.866025
        // ·0.131/0.1271 − 4.903325 = 2.09940 m/s²; accelerating, 7.00272
        // + 4.903325 (the pull helps hold the front down).
        let (dec, acc) = idx.end_accel_limits_mps2(0.8, G_MPS2 * s30, c30);
        assert!((dec + 2.09940).abs() < 1e-4, "{dec}");
        assert!((acc - (7.00272 + 4.903325)).abs() < 1e-4, "{acc}");
    }
}
