//! Scalar helpers and closed intervals used by the reachability check.
//!
//! All trigonometry goes through `libm`, so results are identical with and
//! without `std` and on every target (the simulator's determinism goldens rely
//! on that).

use core::f64::consts::{FRAC_PI_2, PI, TAU};

/// Standard gravity, m/s² (CGPM 1901, the value ROS and Gazebo use).
pub const G_MPS2: f64 = 9.80665;

pub(crate) fn sin(x: f64) -> f64 {
    libm::sin(x)
}
pub(crate) fn cos(x: f64) -> f64 {
    libm::cos(x)
}
pub(crate) fn sqrt(x: f64) -> f64 {
    libm::sqrt(x)
}
pub(crate) fn atan2(y: f64, x: f64) -> f64 {
    libm::atan2(y, x)
}
pub(crate) fn acos(x: f64) -> f64 {
    libm::acos(x)
}
pub(crate) fn ceil(x: f64) -> f64 {
    libm::ceil(x)
}

/// Moves `from` toward `to` by at most `max_step` (a rate limiter's one step).
pub(crate) fn approach(from: f64, to: f64, max_step: f64) -> f64 {
    let d = to - from;
    if d > max_step {
        from + max_step
    } else if d < -max_step {
        from - max_step
    } else {
        to
    }
}

/// `Interval::sin_cos_range` skips its exact extremum test where sin (or
/// cos) has one sign, beyond this magnitude, at both ends of an interval
/// narrower than `CLEAR_WIDTH_RAD` with ends within `CLEAR_MAGNITUDE_RAD`:
/// then the derivative has no zero inside (two of its zeros lie π apart, and
/// it cannot change sign between), so no extremum lies inside, and every
/// extremum lies more than asin(1e-9) ≈ 1e-9 rad from both ends. The exact
/// test (`holds_phase`, a ceiling of a quotient and a product) errs only
/// for an end within about 3e-13 rad of an extremum at these magnitudes
/// (rounding of at most a few ulp of 1e3 in each of its four operations,
/// and of π/2, π and 2π), so it too says false there: the same bits either
/// way (the tests compare both on a million intervals, most near extrema).
const CLEAR_OF_EXTREMUM: f64 = 1e-9;
/// See [`CLEAR_OF_EXTREMUM`], rad: below π by far more than any rounding.
const CLEAR_WIDTH_RAD: f64 = 3.0;
/// See [`CLEAR_OF_EXTREMUM`], rad: a tube's headings are within a few turns.
const CLEAR_MAGNITUDE_RAD: f64 = 1e3;

/// A closed interval `[lo, hi]` with `lo <= hi`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Interval {
    /// Lower end.
    pub lo: f64,
    /// Upper end.
    pub hi: f64,
}

impl Interval {
    /// The interval holding the single value `x`.
    pub const fn point(x: f64) -> Self {
        Self { lo: x, hi: x }
    }

    /// `[x - e, x + e]` for a non-negative `e`.
    pub fn around(x: f64, e: f64) -> Self {
        Self {
            lo: x - e,
            hi: x + e,
        }
    }

    /// `[lo - e, hi + e]` for a non-negative `e`.
    pub fn widened(self, e: f64) -> Self {
        Self {
            lo: self.lo - e,
            hi: self.hi + e,
        }
    }

    /// The smallest interval holding both.
    pub fn hull(self, other: Self) -> Self {
        Self {
            lo: self.lo.min(other.lo),
            hi: self.hi.max(other.hi),
        }
    }

    /// Largest magnitude of any member.
    pub fn max_abs(self) -> f64 {
        self.lo.abs().max(self.hi.abs())
    }

    /// Bounds of `{x * y : x in self, y in other}` (the extremes sit at corners).
    pub fn product(self, other: Self) -> Self {
        let a = self.lo * other.lo;
        let b = self.lo * other.hi;
        let c = self.hi * other.lo;
        let d = self.hi * other.hi;
        Self {
            lo: a.min(b).min(c).min(d),
            hi: a.max(b).max(c).max(d),
        }
    }

    /// Adds `rate_lo * dt` to the lower end and `rate_hi * dt` to the upper
    /// end: the set of integrals of any rate in `rate` over `dt` seconds.
    pub fn integrate(self, rate: Self, dt_s: f64) -> Self {
        Self {
            lo: self.lo + rate.lo * dt_s,
            hi: self.hi + rate.hi * dt_s,
        }
    }

    /// Bounds of `cos(x)` over the interval (exact, like [`Self::sin_range`]).
    pub fn cos_range(self) -> Self {
        self.sin_cos_range().1
    }

    /// Bounds of `sin(x)` and of `cos(x)` over the interval, from one
    /// `sincos` per end (the tube needs both for every segment).
    pub fn sin_cos_range(self) -> (Self, Self) {
        if self.hi - self.lo >= TAU {
            let all = Self { lo: -1.0, hi: 1.0 };
            return (all, all);
        }
        let (s_lo, c_lo) = libm::sincos(self.lo);
        let (s_hi, c_hi) = libm::sincos(self.hi);
        // Where the ends' own values already show that no extremum lies
        // inside, `holds_phase` (a division and a ceiling per extremum, four
        // per call) is skipped; it would say false (`CLEAR_OF_EXTREMUM`).
        let clear = self.lo.abs() < CLEAR_MAGNITUDE_RAD
            && self.hi.abs() < CLEAR_MAGNITUDE_RAD
            && self.hi - self.lo < CLEAR_WIDTH_RAD;
        let one_sign = |a: f64, b: f64| {
            (a > CLEAR_OF_EXTREMUM && b > CLEAR_OF_EXTREMUM)
                || (a < -CLEAR_OF_EXTREMUM && b < -CLEAR_OF_EXTREMUM)
        };
        // sin's extrema are cos's zeros, and cos's sin's.
        let no_sin_extremum = clear && one_sign(c_lo, c_hi);
        let no_cos_extremum = clear && one_sign(s_lo, s_hi);
        let range = |a: f64, b: f64, crest: f64, trough: f64, none: bool| Self {
            lo: if !none && self.holds_phase(trough) {
                -1.0
            } else {
                a.min(b)
            },
            hi: if !none && self.holds_phase(crest) {
                1.0
            } else {
                a.max(b)
            },
        };
        (
            range(s_lo, s_hi, FRAC_PI_2, -FRAC_PI_2, no_sin_extremum),
            range(c_lo, c_hi, 0.0, PI, no_cos_extremum),
        )
    }

    /// True when `phase + k·2π` lies inside for some integer k.
    fn holds_phase(self, phase: f64) -> bool {
        phase + TAU * ceil((self.lo - phase) / TAU) <= self.hi
    }

    /// Bounds of `sin(x)` over the interval (exact: `±1` where a crest or a
    /// trough lies inside, else the ends).
    pub fn sin_range(self) -> Self {
        if self.hi - self.lo >= TAU {
            return Self { lo: -1.0, hi: 1.0 };
        }
        let (s_lo, s_hi) = (sin(self.lo), sin(self.hi));
        let crest = FRAC_PI_2 + TAU * ceil((self.lo - FRAC_PI_2) / TAU);
        let trough = -FRAC_PI_2 + TAU * ceil((self.lo + FRAC_PI_2) / TAU);
        Self {
            lo: if trough <= self.hi {
                -1.0
            } else {
                s_lo.min(s_hi)
            },
            hi: if crest <= self.hi {
                1.0
            } else {
                s_lo.max(s_hi)
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::f64::consts::PI;

    #[test]
    fn sin_range_finds_crest_and_trough_inside() {
        let r = Interval { lo: 0.0, hi: PI }.sin_range();
        assert_eq!(r.hi, 1.0);
        assert!(r.lo.abs() < 1e-15);
        let r = Interval { lo: 3.0, hi: 5.0 }.sin_range();
        assert_eq!(r.lo, -1.0);
        assert!((r.hi - sin(3.0)).abs() < 1e-15);
        // A crest one full turn away is found too.
        let r = Interval {
            lo: 2.0 * TAU + 1.0,
            hi: 2.0 * TAU + 2.0,
        }
        .sin_range();
        assert_eq!(r.hi, 1.0);
        let r = Interval { lo: -0.3, hi: 0.2 }.sin_range();
        assert!((r.lo - sin(-0.3)).abs() < 1e-15 && (r.hi - sin(0.2)).abs() < 1e-15);
        let r = Interval {
            lo: -10.0,
            hi: 10.0,
        }
        .sin_range();
        assert_eq!((r.lo, r.hi), (-1.0, 1.0));
    }

    #[test]
    fn sin_cos_range_agrees_with_the_separate_ranges() {
        for (lo, hi) in [
            (-0.3, 0.2),
            (0.0, PI),
            (3.0, 5.0),
            (-10.0, 10.0),
            (1.0, 1.0),
            (7.0, 8.5),
        ] {
            let i = Interval { lo, hi };
            let (s, c) = i.sin_cos_range();
            assert_eq!(s, i.sin_range(), "{lo}..{hi}");
            // cos via the shifted sine, to rounding.
            let shifted = Interval {
                lo: lo + FRAC_PI_2,
                hi: hi + FRAC_PI_2,
            }
            .sin_range();
            assert!(
                (c.lo - shifted.lo).abs() < 1e-12 && (c.hi - shifted.hi).abs() < 1e-12,
                "{lo}..{hi}"
            );
        }
    }

    /// `sin_cos_range` as it was before it skipped the extremum test
    /// (CLEAR_OF_EXTREMUM): every extremum tested.
    fn sin_cos_range_tested(i: Interval) -> (Interval, Interval) {
        if i.hi - i.lo >= TAU {
            let all = Interval { lo: -1.0, hi: 1.0 };
            return (all, all);
        }
        let (s_lo, c_lo) = libm::sincos(i.lo);
        let (s_hi, c_hi) = libm::sincos(i.hi);
        let range = |a: f64, b: f64, crest: f64, trough: f64| Interval {
            lo: if i.holds_phase(trough) {
                -1.0
            } else {
                a.min(b)
            },
            hi: if i.holds_phase(crest) { 1.0 } else { a.max(b) },
        };
        (
            range(s_lo, s_hi, FRAC_PI_2, -FRAC_PI_2),
            range(c_lo, c_hi, 0.0, PI),
        )
    }

    #[test]
    fn skipping_the_extremum_test_changes_no_bit() {
        let mut x = 0x2545_f491_4f6c_dd1d_u64;
        let mut next = move || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 11) as f64 / (1u64 << 53) as f64
        };
        let extrema = [0.0, FRAC_PI_2, PI, -FRAC_PI_2];
        for n in 0..1_000_000 {
            // Ends anywhere, or within a few ulp to 1e-6 rad of an extremum
            // k·π/2 (k up to ±600, past the skip's magnitude limit).
            let near = |u: f64, v: f64, w: f64| {
                let k = (u * 1300.0) as i64 - 650;
                let base = extrema[(k.rem_euclid(4)) as usize] + TAU * (k.div_euclid(4) as f64);
                base + (v - 0.5) * libm::pow(10.0, -6.0 - 10.0 * w)
            };
            let lo = match n % 3 {
                0 => (next() - 0.5) * 40.0,
                _ => near(next(), next(), next()),
            };
            let hi = match n % 4 {
                0 => lo,
                1 => near(
                    (lo + 650.0 * FRAC_PI_2) / (1300.0 * FRAC_PI_2),
                    next(),
                    next(),
                ),
                _ => lo + next() * 3.5,
            };
            let i = Interval {
                lo: lo.min(hi),
                hi: lo.max(hi),
            };
            let (got, want) = (i.sin_cos_range(), sin_cos_range_tested(i));
            let bits = |r: (Interval, Interval)| [r.0.lo, r.0.hi, r.1.lo, r.1.hi].map(f64::to_bits);
            assert_eq!(bits(got), bits(want), "{i:?}");
        }
    }

    #[test]
    fn cos_range_is_one_at_zero_and_minus_one_at_pi() {
        let r = Interval { lo: -0.5, hi: 0.5 }.cos_range();
        assert_eq!(r.hi, 1.0);
        assert!((r.lo - cos(0.5)).abs() < 1e-15);
        let r = Interval { lo: 3.0, hi: 3.5 }.cos_range();
        assert_eq!(r.lo, -1.0);
    }

    #[test]
    fn product_takes_the_extreme_corners() {
        let p = Interval { lo: -1.0, hi: 2.0 }.product(Interval { lo: -3.0, hi: 0.5 });
        assert_eq!((p.lo, p.hi), (-6.0, 3.0));
    }

    #[test]
    fn approach_never_overshoots() {
        assert_eq!(approach(0.0, 1.0, 0.3), 0.3);
        assert_eq!(approach(0.0, -1.0, 0.3), -0.3);
        assert_eq!(approach(0.9, 1.0, 0.3), 1.0);
    }
}
