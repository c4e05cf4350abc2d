//! The published check, literally (Dietrich et al., GVSETS 2023, §3.2),
//! for reproduction only. It is **unsound** (DESIGN.md §2.5): Eq. 8 looks at
//! the state after one second of braking (optimistic), is not clamped at
//! zero, hides a·Δt and α·Δt as the constants 1 and 2, and Eq. 9–10 reduce to
//! a point that is singular at w_p = 0 or v_p = 0.
//!
//! Where the paper is ambiguous, the most literal reading, as implemented:
//! - v_p, w_p: the model's prediction at the end of the decision period for
//!   the proposed command, plus the Eq. 11 bounds evaluated at the *signed*
//!   commanded values (the paper writes ω + e, not |ω| + e).
//! - ξ, the "lateral road inclination": sin ξ = sin α·sin δ.
//! - Unsafe when the predicted |LTR| (Eq. 7 at v_p, w_p) reaches 1.
//! - Critical when |LTR_crit| (Eq. 8, constants 1 m/s and 2 rad/s) reaches 1.
//! - Eq. 9–10's "critical command" (v_c, w_c) is computed and reported in
//!   every paper decision, but does not change the verdict: it reduces to
//!   v_c = (v_p − 1)(w_p − 2)/w_p whatever the slope, and every way of using
//!   that point as a threshold brakes straight driving at 1 m/s on flat
//!   ground (v_p − 1 ≈ 0 puts v_c at ≈ 0), which the paper's results rule
//!   out. Where Eq. 9 or 10 divides by zero it is reported as undefined.
//!
//! A finding worth knowing: with Eq. 7's ÷g, the check as written would not
//! have braked the paper's own experiment (Husky, 40°, (1 m/s, 2 rad/s):
//! |LTR| ≈ 0.58, |LTR_crit| ≈ 0.43), so the published implementation must
//! differ from its text; the campaigns show what the text does.
//! - Critical or unsafe: the output is (0, 0), non-locking; the decision is
//!   made once per period (1 s in the paper) and held in between.

use crate::error_bounds::ErrorBounds;
use crate::kinematics::Twist;
use crate::math::G_MPS2;
use crate::platform::Platform;

/// The constants the paper subtracts in Eq. 8: "1.0 m/s² and 2.0 rad/s²"
/// times one second (these are really the Husky's velocity limits).
pub const PAPER_DV_MPS: f64 = 1.0;
/// See [`PAPER_DV_MPS`].
pub const PAPER_DW_RADPS: f64 = 2.0;

/// Eq. 7–11 for one platform.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PaperCheck {
    /// 2·h_cg / T.
    gain: f64,
    bounds: ErrorBounds,
}

/// Every intermediate value of one paper decision.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PaperValues {
    /// Worst-case predicted speed, m/s.
    pub v_p_mps: f64,
    /// Worst-case predicted turn rate, rad/s.
    pub w_p_radps: f64,
    /// Eq. 7 at (v_p, w_p).
    pub ltr_predicted: f64,
    /// Eq. 8.
    pub ltr_critical: f64,
    /// Eq. 9 (None where w_p = 0).
    pub v_critical_mps: Option<f64>,
    /// Eq. 10 (None where v_p = 0).
    pub w_critical_radps: Option<f64>,
}

impl PaperCheck {
    /// The check for `platform` with its own error bounds.
    pub fn new(platform: &Platform) -> Self {
        Self {
            gain: 2.0 * platform.mass.cg_height_m / platform.geometry.track_m,
            bounds: platform.error_bounds,
        }
    }

    /// Eq. 7: LTR = (2h/T)(v·ω + g·sin ξ)/g.
    pub fn ltr(&self, v_mps: f64, w_radps: f64, sin_xi: f64) -> f64 {
        self.gain * (v_mps * w_radps + G_MPS2 * sin_xi) / G_MPS2
    }

    /// One decision's values for a model prediction and the proposed command.
    pub fn evaluate(&self, predicted: Twist, cmd: Twist, sin_xi: f64) -> PaperValues {
        let b = &self.bounds;
        let v_p = predicted.v_mps + b.speed_vs_v.raw(cmd.v_mps) + b.speed_vs_w.raw(cmd.w_radps);
        let w_p =
            predicted.w_radps + b.turn_rate_vs_w.raw(cmd.w_radps) + b.turn_rate_vs_v.raw(cmd.v_mps);
        let ltr_predicted = self.ltr(v_p, w_p, sin_xi);
        let ltr_critical = self.ltr(v_p - PAPER_DV_MPS, w_p - PAPER_DW_RADPS, sin_xi);
        // (LTR_crit·T·g)/(2h) − g·sin ξ, shared by Eq. 9 and 10.
        let numerator = ltr_critical * G_MPS2 / self.gain - G_MPS2 * sin_xi;
        let v_c = (w_p != 0.0)
            .then(|| numerator / w_p)
            .filter(|x| x.is_finite());
        let w_c = (v_p != 0.0)
            .then(|| numerator / v_p)
            .filter(|x| x.is_finite());
        PaperValues {
            v_p_mps: v_p,
            w_p_radps: w_p,
            ltr_predicted,
            ltr_critical,
            v_critical_mps: v_c,
            w_critical_radps: w_c,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::presets::husky;

    #[test]
    fn eq9_reduces_to_the_point_design_describes() {
        // DESIGN.md §2.5: v_c = (v_p − 1)(w_p − 2)/w_p, whatever the slope.
        let mut p = husky();
        p.error_bounds = ErrorBounds::NONE;
        let c = PaperCheck::new(&p);
        for sin_xi in [0.0, 0.3, 0.64] {
            let v = c.evaluate(Twist::new(0.5, 1.5), Twist::new(0.5, 1.5), sin_xi);
            let expect = (0.5 - 1.0) * (1.5 - 2.0) / 1.5;
            assert!((v.v_critical_mps.unwrap() - expect).abs() < 1e-12);
        }
    }

    #[test]
    fn the_text_would_not_brake_the_papers_own_experiment() {
        // Husky on 40°, side-on, at the paper's most aggressive (1, 2), with
        // Eq. 11: w_p = 2 + 0.3012 + 0.0274 = 2.3286 rad/s; LTR = 0.66153 ·
        // (2.3286 + 6.3036)/9.80665 = 0.5823; LTR_crit = 0.66153 · 6.3036 /
        // 9.80665 = 0.4252 (v_p − 1 = 0).
        let mut p = husky();
        p.error_bounds = ErrorBounds::PAPER; // no speed bound, as in the paper
        let c = PaperCheck::new(&p);
        let sin_xi = libm::sin(40f64.to_radians());
        let v = c.evaluate(Twist::new(1.0, 2.0), Twist::new(1.0, 2.0), sin_xi);
        assert!((v.w_p_radps - 2.3286).abs() < 1e-4, "{}", v.w_p_radps);
        assert!(
            (v.ltr_predicted - 0.5823).abs() < 1e-4,
            "{}",
            v.ltr_predicted
        );
        assert!((v.ltr_critical - 0.4252).abs() < 1e-4, "{}", v.ltr_critical);
    }

    #[test]
    fn stopped_robot_scores_like_the_limits() {
        // The unclamped product: (0 − 1)(0 − 2) = 2 = the same as (1, 2) would
        // give uncorrected; LTR_crit of a stopped robot on flat ground is
        // (2h/T)·2/g = 0.66153·0.20394 = 0.13491.
        let mut p = husky();
        p.error_bounds = ErrorBounds::NONE;
        let v = PaperCheck::new(&p).evaluate(Twist::ZERO, Twist::ZERO, 0.0);
        assert!(
            (v.ltr_critical - 0.134_91).abs() < 1e-5,
            "{}",
            v.ltr_critical
        );
        assert_eq!(v.v_critical_mps, None); // w_p = 0: Eq. 9 is singular
    }
}
