//! The yaw-energy margin: a spinning chassis carries kinetic energy that the
//! quasi-static index does not see (in place, v·ω = 0), and that a skid can
//! turn into lifting the CG over a tip line.
//!
//! Evidence (issue 9, the field campaign's last monitored rollovers): a
//! Jackal with a 20 kg top box spinning in place at 3.2–3.8 rad/s at
//! μ 0.88–1.14 rocked 13–22° on its tyres, and when its turn was stopped the
//! chassis yawed on over held wheels, rolled, landed on a tip line and went
//! over. Its worst-case CG (the payload's declared uncertainty) lifts over
//! an axle with 5.4 J (below); ½·I·ω² at 3.8 rad/s is 7.1 J (I = 0.98
//! kg·m² about the centre, heaviest; 6.2 J with the nominal 0.86 about the
//! CG). A stock Jackal's barrier is 10.0 J; its ½·I·ω² at 4 rad/s 4.4 J.
//!
//! The bound: with the motors braking (a velocity motor holding or ramping
//! a wheel down does no positive work, up to the ramp's own small share)
//! and friction dissipating, the mechanical energy on level ground can only
//! fall, so the CG rises at most by the kinetic energy over m·g. The
//! vehicle cannot go over tip line `l` while its rotational kinetic energy
//! stays below the barrier
//!
//! ```text
//! E_l = m·g·R_l·(1 − cos(β_l − α)),   R_l = √(d_l² + h²),   β_l = atan(d_l / h)
//! ```
//!
//! (the CG, R_l from the tip line, rises to R_l above it when it passes over
//! the line; tilted by α_l toward the line it starts at R_l·cos(β_l − α_l)).
//! d_l is the shortest lever and h the highest CG that the platform's
//! declared CG uncertainty allows (the index's worst corner: E_l falls as h
//! grows and as d_l shrinks), m the lightest mass its mass uncertainty
//! allows. α_l is the terrain's tilt toward the line at the worst heading
//! the tube's segment can take: tan α_l = tan α·max cos(δ − δ_l) over the
//! heading interval (a spin sweeps every heading, and so does its stop).
//!
//! The energy counted is the yaw's, ½·I·ω² with I the heaviest yaw inertia
//! about the turn's centre (the CG's, scaled to the heaviest mass, plus
//! m·r² for the CG's farthest horizontal offset r from the centre between
//! the wheels, about which a skid-steer spins in place). The translational
//! energy is left to the index: the controlled stop brakes it at end-safe
//! rates and its lateral load is v·ω. ω is the tube's: the model's
//! prediction widened by the platform's turn-rate error bound (Eq. 11; at
//! the Jackal's 4 rad/s that reaches 5.4 rad/s).
//!
//! The margin fails where ½·I·ω² reaches min_l E_l (the tube carries it as
//! ρ_max·½·I·ω²/E_l against ρ_max). No further 20 % is taken: ρ_max pads
//! the quasi-static plane model (bumps, roll compliance), and this bound
//! is not quasi-static — energy conservation is exact, and every input is
//! already at its worst (CG corner, mass, inertia, realised turn rate).

use crate::math::{atan2, cos, sqrt, G_MPS2};
use crate::platform::Platform;
use crate::rollover::Side;

/// The four tip lines, in the order of [`YawEnergy`]'s tables.
pub const SIDES: [Side; 4] = [Side::Left, Side::Right, Side::Front, Side::Rear];

/// The energy that lifts the CG over the tip line on `side` from a tilt of
/// `tilt_rad` toward it, J (0 where the tilt is at or past the worst tip
/// angle): m·g·R·(1 − cos(β − α)) at the worst CG corner and lightest mass.
pub fn tip_barrier_j(platform: &Platform, side: Side, tilt_rad: f64) -> f64 {
    YawEnergy::new(platform).barrier_j(side_slot(side), tilt_rad)
}

fn side_slot(side: Side) -> usize {
    match side {
        Side::Left => 0,
        Side::Right => 1,
        Side::Front => 2,
        Side::Rear => 3,
    }
}

/// The heaviest yaw inertia about the centre between the wheels, kg·m²:
/// the CG's yaw inertia scaled by the heaviest over the nominal mass, plus
/// the heaviest mass times the square of the CG's farthest horizontal
/// offset from the centre (nominal offsets plus their uncertainty).
pub fn yaw_inertia_about_centre_kgm2(platform: &Platform) -> f64 {
    let mp = &platform.mass;
    let m = mp.total_mass_kg();
    let heavy = m + mp.mass_uncertainty_kg;
    let x = mp.cg_longitudinal_offset_m.abs() + mp.cg_uncertainty_m[0];
    let y = mp.cg_lateral_offset_m.abs() + mp.cg_uncertainty_m[1];
    mp.yaw_inertia_kgm2 * heavy / m + heavy * (x * x + y * y)
}

/// A platform's yaw-energy margin, precomputed per tip line.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct YawEnergy {
    /// ½·I about the turn's centre, kg·m² (0: the margin is off).
    half_inertia_kgm2: f64,
    /// Per tip line ([`SIDES`] order): m·g·R_l, J, and the worst tip angle
    /// β_l, rad (m·g·R_l = 0 where the CG may lie on or past the line).
    lines: [(f64, f64); 4],
    /// (sin β_l, cos β_l) per line, for [`YawEnergy::index_on_slope`].
    sin_cos_beta: [(f64, f64); 4],
}

impl YawEnergy {
    /// No margin (every index 0).
    pub const OFF: Self = Self {
        half_inertia_kgm2: 0.0,
        lines: [(0.0, 0.0); 4],
        sin_cos_beta: [(0.0, 1.0); 4],
    };

    /// The margin of `platform` (module docs).
    pub fn new(platform: &Platform) -> Self {
        let h = platform.worst_cg_height_m();
        let m = platform.mass.total_mass_kg() - platform.mass.mass_uncertainty_kg;
        let mut lines = [(0.0, 0.0); 4];
        for (slot, side) in SIDES.iter().enumerate() {
            let d = platform.worst_cg_to_tip_m(*side);
            if d > 0.0 && h > 0.0 && m > 0.0 {
                lines[slot] = (m * G_MPS2 * sqrt(d * d + h * h), atan2(d, h));
            }
        }
        let mut sin_cos_beta = [(0.0, 1.0); 4];
        for (sc, &(_, beta)) in sin_cos_beta.iter_mut().zip(&lines) {
            *sc = (crate::math::sin(beta), cos(beta));
        }
        Self {
            half_inertia_kgm2: 0.5 * yaw_inertia_about_centre_kgm2(platform),
            lines,
            sin_cos_beta,
        }
    }

    /// The barrier of the line in `slot` ([`SIDES`] order) from a tilt of
    /// `tilt_rad` toward it, J (≥ 0).
    pub fn barrier_j(&self, slot: usize, tilt_rad: f64) -> f64 {
        let Some(&(mgr, beta)) = self.lines.get(slot) else {
            return 0.0;
        };
        let margin = beta - tilt_rad;
        if margin > 0.0 && mgr > 0.0 {
            mgr * (1.0 - cos(margin))
        } else {
            0.0
        }
    }

    /// The ratio of the yaw energy of realised turn rates within
    /// `[w_lo, w_hi]` (rad/s) to the smallest barrier with the terrain
    /// tilted by `tilts_rad` toward each line ([`SIDES`] order):
    /// ½·I·max ω² / min_l E_l (≥ 1: the spin may tip the vehicle), and that
    /// line. A zero turn is 0; a turn against a zero barrier `f64::MAX`.
    pub fn index(&self, w_lo: f64, w_hi: f64, tilts_rad: [f64; 4]) -> (f64, Side) {
        self.ratio(w_lo, w_hi, [0.0; 4], |slot| {
            self.barrier_j(slot, tilts_rad[slot])
        })
    }

    /// [`YawEnergy::index`] with the tilts of [`tilts_toward_lines_rad`]
    /// (the same arguments), computed without atan2 or cos: with
    /// (x, y) = (cos α, sin α·c) the tilt α_l toward a line has
    /// cos α_l = x/r, sin α_l = y/r (r = √(x² + y²)), the barrier exists
    /// while sin(β − α_l) > 0, and cos(β − α_l) = cos β·cos α_l +
    /// sin β·sin α_l. The tube calls it on every segment (it was most of a
    /// step's cost with atan2 and cos). `tilt_j` ([`SIDES`] order, J, each
    /// ≥ 0) is kinetic energy the chassis already carries about each tip
    /// line (the gyro's roll and pitch rates:
    /// [`crate::tilt_rate::TiltRate::kinetic_j`]); it adds to the yaw's
    /// toward that line, since a spin and a rock can put their energy into
    /// one line together.
    #[allow(clippy::too_many_arguments)]
    pub fn index_on_slope(
        &self,
        w_lo: f64,
        w_hi: f64,
        tilt_j: [f64; 4],
        sin_alpha: f64,
        cos_alpha: f64,
        sin_range: (f64, f64),
        cos_range: (f64, f64),
    ) -> (f64, Side) {
        let c = [-sin_range.0, sin_range.1, cos_range.1, -cos_range.0];
        self.ratio(w_lo, w_hi, tilt_j, |slot| {
            c.get(slot).map_or(0.0, |&cl| {
                self.barrier_toward(slot, sin_alpha, cos_alpha, cl)
            })
        })
    }

    /// ½·I·max ω² over turn rates within `[w_lo, w_hi]`, J.
    pub fn kinetic_j(&self, w_lo: f64, w_hi: f64) -> f64 {
        self.half_inertia_kgm2 * (w_lo * w_lo).max(w_hi * w_hi)
    }

    /// The smallest barrier at any heading on a slope (sin α, cos α), J:
    /// every line tilted by the whole slope toward it, the worst case of
    /// [`YawEnergy::index_on_slope`]'s tilts (α_l ≤ α, and a barrier falls
    /// as its tilt grows), so ½·I·ω² over it bounds that index from above.
    pub fn floor_j(&self, sin_alpha: f64, cos_alpha: f64) -> f64 {
        (0..SIDES.len())
            .map(|slot| self.barrier_toward(slot, sin_alpha, cos_alpha, 1.0))
            .fold(f64::INFINITY, f64::min)
    }

    /// The barrier of line `slot` tilted by atan2(sin α·c, cos α) toward it.
    fn barrier_toward(&self, slot: usize, sin_alpha: f64, cos_alpha: f64, c: f64) -> f64 {
        let (Some(&(mgr, _)), Some(&(sb, cb))) =
            (self.lines.get(slot), self.sin_cos_beta.get(slot))
        else {
            return 0.0;
        };
        let (x, y) = (cos_alpha, sin_alpha * c);
        let r = sqrt(x * x + y * y);
        let (ca, sa) = if r > 0.0 { (x / r, y / r) } else { (1.0, 0.0) };
        if mgr > 0.0 && sb * ca - cb * sa > 0.0 {
            mgr * (1.0 - (cb * ca + sb * sa))
        } else {
            0.0
        }
    }

    /// The largest (½·I·max ω² + `tilt_j[l]`) / `barrier(l)` over the lines,
    /// and that line; the barriers are only evaluated for a turning vehicle
    /// (a rock alone is the tilt-rate load's, in the index). With no tilt
    /// energy it is ½·I·max ω² over the smallest barrier.
    fn ratio(
        &self,
        w_lo: f64,
        w_hi: f64,
        tilt_j: [f64; 4],
        barrier: impl Fn(usize) -> f64,
    ) -> (f64, Side) {
        let w2 = (w_lo * w_lo).max(w_hi * w_hi);
        let k = self.half_inertia_kgm2 * w2;
        if k == 0.0 {
            return (0.0, Side::Front);
        }
        let mut worst = (f64::NEG_INFINITY, Side::Front);
        for ((slot, side), extra_j) in SIDES.iter().enumerate().zip(tilt_j) {
            let e = barrier(slot);
            let energy_j = k + extra_j.max(0.0);
            let r = if e > 0.0 && !energy_j.is_nan() {
                (energy_j / e).min(f64::MAX)
            } else {
                f64::MAX
            };
            if r > worst.0 {
                worst = (r, *side);
            }
        }
        worst
    }
}

/// The terrain's tilt toward each tip line ([`SIDES`] order), rad, at the
/// worst heading within a range: `sin_alpha`, `cos_alpha` of the slope and
/// the ranges of sin δ and cos δ over the headings (δ from the fall line,
/// δ = +90° puts the downhill side on the right, as the index reads them).
pub fn tilts_toward_lines_rad(
    sin_alpha: f64,
    cos_alpha: f64,
    sin_range: (f64, f64),
    cos_range: (f64, f64),
) -> [f64; 4] {
    let toward = |c: f64| atan2(sin_alpha * c, cos_alpha);
    [
        toward(-sin_range.0),
        toward(sin_range.1),
        toward(cos_range.1),
        toward(-cos_range.0),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::payload::Payload;
    use crate::presets;

    /// The shipped jackal-top-box: the stock Jackal plus a 20 kg box
    /// (platforms/jackal-top-box.toml).
    fn top_box() -> Platform {
        let box_payload = Payload {
            mass_kg: 20.0,
            cg_m: [0.0, 0.0, 0.3475],
            inertia_kgm2: [0.2, 0.25, 0.3],
            mass_uncertainty_rel: 0.15,
            cg_uncertainty_m: [0.05, 0.03, 0.08],
        };
        presets::jackal().with_payloads(&[box_payload]).unwrap()
    }

    const FLAT: [f64; 4] = [0.0; 4];

    #[test]
    fn the_floor_bounds_the_index_at_every_heading() {
        let y = YawEnergy::new(&top_box());
        for slope_deg in [0.0f64, 10.0, 30.0, 45.0] {
            let a = slope_deg.to_radians();
            let (s, c) = (a.sin(), a.cos());
            let floor = y.floor_j(s, c);
            for h in 0..36 {
                let d = f64::from(h) * 10f64.to_radians();
                let (sd, cd) = d.sin_cos();
                let (r, _) = y.index_on_slope(-2.0, 2.0, [0.0; 4], s, c, (sd, sd), (cd, cd));
                let bound = y.kinetic_j(-2.0, 2.0) / floor;
                assert!(
                    r <= bound * (1.0 + 1e-12),
                    "{slope_deg}° {h}: {r} > {bound}"
                );
            }
        }
        // Flat: the floor is the smallest level barrier, 5.43 J (the top
        // box's worst corner over an axle; see the first test).
        assert!(
            (y.floor_j(0.0, 1.0)
                - y.barrier_j(2, 0.0)
                    .min(y.barrier_j(3, 0.0))
                    .min(y.barrier_j(0, 0.0))
                    .min(y.barrier_j(1, 0.0)))
            .abs()
                < 1e-9
        );
    }

    #[test]
    fn the_slope_form_of_the_index_equals_the_tilt_form() {
        // index_on_slope is index(tilts_toward_lines_rad(...)) without
        // atan2 and cos: equal to rounding over slopes, headings and turns.
        for y in [
            YawEnergy::new(&top_box()),
            YawEnergy::new(&presets::husky()),
        ] {
            for slope_deg in [0.0f64, 5.0, 12.0, 25.0, 40.0, 46.0, 60.0, 89.0, 90.0] {
                let a = slope_deg.to_radians();
                let (s, c) = (a.sin(), a.cos());
                for (sr, cr) in [
                    ((0.0, 0.0), (1.0, 1.0)),
                    ((-1.0, 1.0), (-1.0, 1.0)),
                    ((0.2, 0.7), (-0.3, 0.1)),
                    ((-0.9, -0.5), (0.4, 0.8)),
                    ((1.0, 1.0), (0.0, 0.0)),
                ] {
                    for w in [0.0, 0.5, 2.0, 3.8] {
                        let tilt = y.index(-w, w, tilts_toward_lines_rad(s, c, sr, cr));
                        let fast = y.index_on_slope(-w, w, [0.0; 4], s, c, sr, cr);
                        let close =
                            |p: f64, q: f64| p == q || (p - q).abs() <= 1e-9 * p.abs().max(q.abs());
                        assert!(
                            close(tilt.0, fast.0) && (w == 0.0 || tilt.1 == fast.1),
                            "{slope_deg}° {sr:?} {cr:?} w {w}: {tilt:?} vs {fast:?}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn the_barrier_is_the_rise_of_the_cg_over_the_tip_line() {
        // Stock Jackal, CG known exactly: front lever 0.131 m (wheelbase
        // 0.262 / 2, CG x = 0), h = 0.1271 m, m = 16.523 + 4 x 0.477 =
        // 18.431 kg. R = hypot(0.131, 0.1271) = 0.182525 m; on flat ground
        // the rise is R - h = 0.055425 m, so E = 18.431 x 9.80665 x 0.055425
        // = 10.0179 J.
        let p = presets::jackal();
        let e = tip_barrier_j(&p, Side::Front, 0.0);
        assert!((e - 10.0179).abs() < 1e-3, "{e}");
        // Tilted 20 deg toward the line: beta = atan(0.131 / 0.1271) =
        // 45.866 deg, so 1 - cos(25.866 deg) = 0.100181 and E = 18.431 x
        // 9.80665 x 0.182525 x 0.100181 = 3.3050 J.
        let e20 = tip_barrier_j(&p, Side::Front, 20f64.to_radians());
        assert!((e20 - 3.3050).abs() < 1e-3, "{e20}");
        // At or past the tip angle there is no barrier.
        assert_eq!(tip_barrier_j(&p, Side::Front, 46f64.to_radians()), 0.0);
    }

    #[test]
    fn a_top_box_jackal_spinning_at_3_8_rad_s_carries_more_than_its_worst_barrier() {
        // Worst corner: `assess` prints +-0.032 / 0.020 / 0.061 m and a worst
        // front tip of 18.0 deg for the shipped file. The barrier there is a
        // few joules; 1/2 I w^2 at 3.8 rad/s (I about 1 kg m^2 about the
        // centre) exceeds it: the index is above 1.
        let p = top_box();
        let y = YawEnergy::new(&p);
        let (at_3_8, side) = y.index(-3.8, -3.8, FLAT);
        assert!(matches!(side, Side::Front | Side::Rear));
        let e = tip_barrier_j(&p, side, 0.0);
        // By hand from the platform's own worst corner.
        let d = p.worst_cg_to_tip_m(side);
        let h = p.worst_cg_height_m();
        let m = p.mass.total_mass_kg() - p.mass.mass_uncertainty_kg;
        let by_hand = m * 9.80665 * ((d * d + h * h).sqrt() - h);
        assert!(
            (e - by_hand).abs() < 1e-9 && e > 4.0 && e < 7.0,
            "{e} {by_hand}"
        );
        let i = yaw_inertia_about_centre_kgm2(&p);
        assert!((at_3_8 - 0.5 * i * 3.8 * 3.8 / e).abs() < 1e-12);
        assert!(at_3_8 > 1.0, "{at_3_8}");
        // The stock Jackal at its 4 rad/s limit stays well inside: I = 0.556
        // kg m^2 (CG 2 mm left of the centre, known: + 18.431 x 0.002^2 =
        // 0.00007), 1/2 x 0.55607 x 16 = 4.4486 J against its worst barrier
        // 10.0179 J (front and rear alike): 0.4441.
        let (stock, _) = YawEnergy::new(&presets::jackal()).index(0.0, 4.0, FLAT);
        assert!((stock - 0.4441).abs() < 1e-3, "{stock}");
    }

    #[test]
    fn the_tilt_toward_each_line_follows_the_heading() {
        // 20 deg slope facing downhill (delta = 0): 20 deg toward the front,
        // -20 toward the rear, 0 toward the sides.
        let (s, c) = (20f64.to_radians().sin(), 20f64.to_radians().cos());
        let t = tilts_toward_lines_rad(s, c, (0.0, 0.0), (1.0, 1.0));
        assert!((t[2].to_degrees() - 20.0).abs() < 1e-9 && (t[3].to_degrees() + 20.0).abs() < 1e-9);
        assert!(t[0].abs() < 1e-12 && t[1].abs() < 1e-12);
        // Across the slope, downhill on the right (delta = +90 deg).
        let t = tilts_toward_lines_rad(s, c, (1.0, 1.0), (0.0, 0.0));
        assert!((t[1].to_degrees() - 20.0).abs() < 1e-9 && (t[0].to_degrees() + 20.0).abs() < 1e-9);
        // At 45 deg between: tan(a_l) = tan 20 x cos 45 = 0.25736, 14.43 deg.
        let h = core::f64::consts::FRAC_1_SQRT_2;
        let t = tilts_toward_lines_rad(s, c, (h, h), (h, h));
        assert!(
            (t[2].to_degrees() - 14.433).abs() < 1e-3,
            "{}",
            t[2].to_degrees()
        );
    }

    #[test]
    fn a_zero_turn_has_no_energy_even_past_the_tip_angle() {
        let y = YawEnergy::new(&presets::jackal());
        let past = [1.2; 4];
        assert_eq!(y.index(0.0, 0.0, past).0, 0.0);
        assert_eq!(y.index(-0.1, 0.0, past).0, f64::MAX);
        assert_eq!(YawEnergy::OFF.index(-4.0, 4.0, FLAT).0, 0.0);
    }
}
