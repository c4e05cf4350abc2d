//! Bounds on the motion model's prediction error, as quadratics in the
//! commanded speed and turn rate (the paper's Eq. 11 form).
//!
//! Eq. 11 gives two quadratics, one in the commanded turn rate and one in the
//! commanded speed, each a bound on the turn-rate error. rollguard evaluates
//! them on *magnitudes* (|ω_c|, |v_c|, so reversing and turning clockwise are
//! bounded like their mirror images) and *adds* them (the conservative
//! reading, DESIGN.md §2.8). The speed error has the same two-term form; the
//! paper gives none, so its preset leaves it at zero.

use crate::platform::InvalidParam;

/// `c2·x² + c1·x + c0`, evaluated on a magnitude `x ≥ 0`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Quadratic {
    /// Coefficient of x².
    pub c2: f64,
    /// Coefficient of x.
    pub c1: f64,
    /// Constant term.
    pub c0: f64,
}

impl Quadratic {
    /// The quadratic `c2·x² + c1·x + c0`.
    pub const fn new(c2: f64, c1: f64, c0: f64) -> Self {
        Self { c2, c1, c0 }
    }

    /// The zero polynomial.
    pub const ZERO: Self = Self::new(0.0, 0.0, 0.0);

    /// The value at `|x|`, never below zero.
    pub fn eval(&self, x: f64) -> f64 {
        let x = x.abs();
        (self.c2 * x * x + self.c1 * x + self.c0).max(0.0)
    }

    /// The value at signed `x`, unclamped (the paper's literal use of Eq. 11).
    pub fn raw(&self, x: f64) -> f64 {
        self.c2 * x * x + self.c1 * x + self.c0
    }

    /// Smallest raw value (before clamping) over `[0, x_max]`.
    fn min_over(&self, x_max: f64) -> f64 {
        let raw = |x: f64| self.raw(x);
        let mut m = raw(0.0).min(raw(x_max));
        if self.c2 > 0.0 {
            let vertex = -self.c1 / (2.0 * self.c2);
            if vertex > 0.0 && vertex < x_max {
                m = m.min(raw(vertex));
            }
        }
        m
    }

    fn check(&self, field: &'static str, x_max: f64) -> Result<(), InvalidParam> {
        for c in [self.c2, self.c1, self.c0] {
            if !c.is_finite() {
                return Err(InvalidParam {
                    field,
                    expected: "finite coefficients",
                    found: c,
                });
            }
        }
        let m = self.min_over(x_max);
        if m < -1e-12 {
            return Err(InvalidParam {
                field,
                expected: "a bound that is >= 0 from zero to the platform's limit",
                found: m,
            });
        }
        Ok(())
    }
}

/// Prediction error bounds of one platform.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ErrorBounds {
    /// Turn-rate error as a function of |ω_c|, rad/s (Eq. 11 first term).
    pub turn_rate_vs_w: Quadratic,
    /// Turn-rate error as a function of |v_c|, rad/s (Eq. 11 second term).
    pub turn_rate_vs_v: Quadratic,
    /// Speed error as a function of |v_c|, m/s.
    pub speed_vs_v: Quadratic,
    /// Speed error as a function of |ω_c|, m/s.
    pub speed_vs_w: Quadratic,
}

impl ErrorBounds {
    /// The paper's Eq. 11 coefficients (fitted on a Jackal, Runs 3–5, flat
    /// concrete, ≤ 0.7 rad/s; Dietrich et al., GVSETS 2023, §4.3). No speed
    /// bound: the paper gives none.
    pub const PAPER: Self = Self {
        turn_rate_vs_w: Quadratic::new(0.1017, -0.06394, 0.02231),
        turn_rate_vs_v: Quadratic::new(0.007942, 0.01016, 0.009284),
        speed_vs_v: Quadratic::ZERO,
        speed_vs_w: Quadratic::ZERO,
    };

    /// Bounds that add nothing (an exact model).
    pub const NONE: Self = Self {
        turn_rate_vs_w: Quadratic::ZERO,
        turn_rate_vs_v: Quadratic::ZERO,
        speed_vs_v: Quadratic::ZERO,
        speed_vs_w: Quadratic::ZERO,
    };

    /// Turn-rate error bound, rad/s, for a command of the given magnitudes.
    pub fn turn_rate_radps(&self, v_abs_mps: f64, w_abs_radps: f64) -> f64 {
        self.turn_rate_vs_w.eval(w_abs_radps) + self.turn_rate_vs_v.eval(v_abs_mps)
    }

    /// Speed error bound, m/s, for a command of the given magnitudes.
    pub fn speed_mps(&self, v_abs_mps: f64, w_abs_radps: f64) -> f64 {
        self.speed_vs_v.eval(v_abs_mps) + self.speed_vs_w.eval(w_abs_radps)
    }

    /// Every quadratic is finite and non-negative up to the platform limits.
    pub fn validate(&self, v_max_mps: f64, w_max_radps: f64) -> Result<(), InvalidParam> {
        self.turn_rate_vs_w
            .check("error_bounds.turn_rate_vs_w", w_max_radps)?;
        self.turn_rate_vs_v
            .check("error_bounds.turn_rate_vs_v", v_max_mps)?;
        self.speed_vs_v
            .check("error_bounds.speed_vs_v", v_max_mps)?;
        self.speed_vs_w
            .check("error_bounds.speed_vs_w", w_max_radps)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Table 3 of the paper: max point-wise turn-rate difference of Run 4
    /// (0.5 m/s, 0.5 rad/s) is 0.0158 rad/s and of Run 5 (1.0 m/s, 0.7 rad/s)
    /// 0.0274 rad/s. Eq. 11's turn-rate term reproduces both to 1e-4:
    /// 0.1017·0.25 − 0.06394·0.5 + 0.02231 = 0.015765;
    /// 0.1017·0.49 − 0.06394·0.7 + 0.02231 = 0.027385.
    #[test]
    fn eq11_reproduces_table3_maxima_of_runs_4_and_5() {
        let p = ErrorBounds::PAPER.turn_rate_vs_w;
        assert!((p.eval(0.5) - 0.015765).abs() < 1e-12);
        assert!((p.eval(0.5) - 0.0158).abs() < 1e-4);
        assert!((p.eval(0.7) - 0.027385).abs() < 1e-12);
        assert!((p.eval(0.7) - 0.0274).abs() < 1e-4);
    }

    #[test]
    fn bounds_are_even_in_the_command() {
        let b = ErrorBounds::PAPER;
        assert_eq!(b.turn_rate_radps(-0.7, -1.2), b.turn_rate_radps(0.7, 1.2));
        // The summed reading: 0.015765 + (0.007942·0.25 + 0.01016·0.5 + 0.009284).
        assert!((b.turn_rate_radps(0.5, 0.5) - (0.015765 + 0.0163495)).abs() < 1e-12);
    }

    #[test]
    fn negative_bound_inside_range_is_rejected() {
        let b = ErrorBounds {
            turn_rate_vs_w: Quadratic::new(1.0, -2.0, 0.5), // min −0.5 at x = 1
            ..ErrorBounds::NONE
        };
        let e = b.validate(1.0, 2.0).unwrap_err();
        assert_eq!(e.field, "error_bounds.turn_rate_vs_w");
        assert!(b.validate(1.0, 0.2).is_ok()); // only [0, 0.2] matters there
    }
}
