//! The tilt-rate load: a chassis already rotating toward a tip line carries
//! kinetic energy that the quasi-static index, which reads attitude, does
//! not see until the tilt has happened.
//!
//! Evidence (paper-40deg with the real Husky's 0.15 s actuation latency,
//! trial 37, limit mode; README "A platform slower than the monitor is
//! told"): a stop out of a 2 rad/s turn on 40° pitched the stock Husky
//! forward onto its front wheels at 1.0–1.25 rad/s while the tilt from the
//! slope had reached only 3–6° and the index read 0.5–0.7; it went over.
//!
//! The bound, per tip line `l` (the module [`crate::energy`] makes the same
//! argument for the yaw): seen from the chassis, the quasi-static load
//! toward `l` (gravity along the body plus the deceleration) is a field
//! that tilts the normal load by α_e, with tan α_e = ρ·tan β (ρ the index
//! toward `l`, β the worst tip angle, tan β = d/h). Rotating about the tip
//! line at ω toward it, the chassis cannot pass over the line while its
//! kinetic energy ½·I_l·ω² stays below the barrier of that field,
//! m·g_n·R·(1 − cos(β − α_e)) (g_n = g·cos α, the normal load, a lower bound
//! on the field's magnitude; R = √(d² + h²)). Writing the energy as the
//! barrier of an angle φ, cos φ = 1 − ½·I_l·ω² / (m·g_n·R), the chassis
//! stays down while α_e < β − φ, that is while the index stays below
//! tan(β − φ)/tan β. The check therefore adds to the load toward `l`
//!
//! ```text
//! Δa_l = g·cos α · (tan β − tan(β − φ))      (m/s², ≥ 0)
//! ```
//!
//! which raises the index by Δρ = 1 − tan(β − φ)/tan β: a tube that keeps
//! the raised index at or below ρ_max keeps the barrier above the energy.
//! For small rates φ ≈ ω·√(I_l / (m·g_n·R)): the stock Husky's pitch over
//! its front axle reads about 0.45 of index per rad/s on flat ground
//! (√(I_l / (m·g·R)) = 0.22 s: the tilt the rate carries on to).
//!
//! Inputs at their worst: d and h at the CG corner nearest the line and
//! highest (the index's), m the lightest mass, I_l the heaviest inertia about
//! the line: the chassis' own about its CG and the wheels as point masses,
//! scaled to the heaviest mass, plus the heaviest mass at the CG corner
//! farthest from the line. The rate toward each line is the gyro's body rate
//! about the line's axis, in the direction that tips toward it (REP-103: a
//! positive pitch rate about y dips the nose toward the front line, a
//! positive roll rate about x drops the right side). The measured rate is carried over the whole
//! tube (energy only falls while the brakes dissipate it), so the bound is
//! conservative after the first segments. Only the per-side index form has
//! tip lines to bound; the paper's form gets no load.

use crate::energy::SIDES;
use crate::math::{acos, atan2, sqrt, G_MPS2};
use crate::platform::Platform;
use crate::rollover::{Loads, Side};

/// The largest index a tilt rate can add, in index units: the same cap as
/// the yaw-energy margin's ratio (`reach::ENERGY_RATIO_CAP`), far past any
/// limit, so a rate against a vanishing barrier reads as a finite failing
/// index.
const INDEX_CAP: f64 = 100.0;

/// A platform's tilt-rate load, precomputed per tip line.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TiltRate {
    /// Per line ([`SIDES`] order): ½·I_l about the line, kg·m² (0: no load).
    half_inertia_kgm2: [f64; 4],
    /// Per line: m·R_l at the worst corner and lightest mass, kg·m.
    mass_radius_kgm: [f64; 4],
    /// Per line: the worst tip angle β_l, rad, and tan β_l.
    beta: [(f64, f64); 4],
}

impl TiltRate {
    /// No load (every rate ignored).
    pub const OFF: Self = Self {
        half_inertia_kgm2: [0.0; 4],
        mass_radius_kgm: [0.0; 4],
        beta: [(0.0, 0.0); 4],
    };

    /// The load of `platform` (module docs).
    pub fn new(platform: &Platform) -> Self {
        let mp = &platform.mass;
        let m = mp.total_mass_kg();
        let light = m - mp.mass_uncertainty_kg;
        let heavy = m + mp.mass_uncertainty_kg;
        let h = platform.worst_cg_height_m();
        let h_far = mp.cg_height_m + mp.cg_uncertainty_m[2];
        let u = mp.cg_uncertainty_m;
        let g = &platform.geometry;
        let wheels = 2.0 * f64::from(mp.wheels_per_side) * mp.wheel_mass_kg;
        let dz = mp.cg_height_m - g.wheel_radius_m;
        // About the CG: the chassis' own plus the wheels as point masses at
        // their hubs (the CG corner farthest from them).
        let roll_cg = mp.chassis_inertia_kgm2[0]
            + wheels
                * (sq(0.5 * g.track_m + mp.cg_lateral_offset_m.abs() + u[1]) + sq(dz.abs() + u[2]));
        let pitch_cg = mp.chassis_inertia_kgm2[1]
            + wheels
                * (sq(0.5 * g.wheelbase_m + mp.cg_longitudinal_offset_m.abs() + u[0])
                    + sq(dz.abs() + u[2]));
        let mut out = Self::OFF;
        for (slot, side) in SIDES.iter().enumerate() {
            let d = platform.worst_cg_to_tip_m(*side);
            let (i_cg, d_far) = match side {
                Side::Left => (roll_cg, platform.cg_to_left_tip_m() + u[1]),
                Side::Right => (roll_cg, platform.cg_to_right_tip_m() + u[1]),
                Side::Front => (pitch_cg, platform.cg_to_front_tip_m() + u[0]),
                Side::Rear => (pitch_cg, platform.cg_to_rear_tip_m() + u[0]),
            };
            if d > 0.0 && h > 0.0 && light > 0.0 && m > 0.0 {
                let i_line = i_cg * heavy / m + heavy * (sq(d_far) + sq(h_far));
                out.half_inertia_kgm2[slot] = 0.5 * i_line;
                out.mass_radius_kgm[slot] = light * sqrt(d * d + h * h);
                out.beta[slot] = (atan2(d, h), d / h);
            }
        }
        out
    }

    /// The load toward each tip line, m/s² (each ≥ 0), that stands for the
    /// body rates `roll_radps` (about x, + drops the right side) and
    /// `pitch_radps` (about y, + dips the nose) on a slope with `cos_slope`
    /// (module docs). Zero rates give zero loads; a non-finite rate gives
    /// the cap (the caller rejects those before they get here).
    pub fn loads_mps2(&self, roll_radps: f64, pitch_radps: f64, cos_slope: f64) -> Loads {
        // Toward each line ([`SIDES`] order: left, right, front, rear).
        let rates = [-roll_radps, roll_radps, pitch_radps, -pitch_radps];
        let mut out = [0.0; 4];
        for (slot, o) in out.iter_mut().enumerate() {
            *o = self.load_toward(slot, rates[slot], cos_slope);
        }
        let [left, right, front, rear] = out;
        Loads {
            right,
            left,
            front,
            rear,
        }
    }

    /// The kinetic energy ½·I_l·ω_l² the body rates carry toward each tip
    /// line ([`SIDES`] order: left, right, front, rear), J (0 for a line
    /// the chassis rotates away from; a non-finite rate gives infinity).
    /// The yaw-energy margin adds it to the spin's
    /// ([`crate::energy::YawEnergy::index_on_slope`]).
    pub fn kinetic_j(&self, roll_radps: f64, pitch_radps: f64) -> [f64; 4] {
        let rates = [-roll_radps, roll_radps, pitch_radps, -pitch_radps];
        let mut out = [0.0; 4];
        for ((o, rate), half_i) in out.iter_mut().zip(rates).zip(self.half_inertia_kgm2) {
            if rate.is_nan() || rate.is_infinite() {
                *o = f64::INFINITY;
            } else if rate > 0.0 {
                *o = half_i * rate * rate;
            }
        }
        out
    }

    fn load_toward(&self, slot: usize, rate_radps: f64, cos_slope: f64) -> f64 {
        let (Some(&half_i), Some(&mr), Some(&(beta, tan_beta))) = (
            self.half_inertia_kgm2.get(slot),
            self.mass_radius_kgm.get(slot),
            self.beta.get(slot),
        ) else {
            return 0.0;
        };
        let toward = rate_radps > 0.0 || rate_radps.is_nan();
        if half_i <= 0.0 || !toward {
            return 0.0;
        }
        let n = G_MPS2 * cos_slope.max(0.0);
        let cap = INDEX_CAP * n * tan_beta;
        let kinetic_j = half_i * rate_radps * rate_radps;
        let scale_j = mr * n;
        // cos φ = 1 − E/(m·g_n·R); past 2 the energy could carry the CG
        // over from any tilt.
        let u = if scale_j > 0.0 {
            kinetic_j / scale_j
        } else {
            f64::INFINITY
        };
        if u.is_nan() || u >= 2.0 {
            return cap;
        }
        let margin = beta - acos(1.0 - u);
        if margin <= -core::f64::consts::FRAC_PI_2 + 1e-6 {
            return cap;
        }
        (n * (tan_beta - libm::tan(margin))).min(cap)
    }
}

fn sq(x: f64) -> f64 {
    x * x
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::presets;
    use crate::rollover::{IndexForm, RolloverIndex};

    #[test]
    fn the_stock_huskys_pitch_rate_reads_as_the_hand_computed_load() {
        // Stock Husky (presets::husky, CG known exactly): front lever d =
        // 0.256 m, h = 0.1888 m, m = 46.034 + 4 x 2.637 = 56.582 kg.
        // Pitch inertia about the CG: 1.7386 + 10.548 x (0.256^2 +
        // (0.1888 - 0.1651)^2) = 1.7386 + 10.548 x 0.066098 = 2.43579;
        // about the front line: + 56.582 x (0.256^2 + 0.1888^2) = + 56.582
        // x 0.101181 = 5.72505, I = 8.16085 kg m^2.
        // At 1 rad/s on flat ground: E = 4.08042 J; m g R = 56.582 x
        // 9.80665 x 0.318090 = 176.502 J; u = 0.0231183, phi = acos(1 - u)
        // = 0.215443 rad; beta = atan(0.256 / 0.1888) = 0.935305 rad,
        // tan beta = 1.355932; tan(beta - phi) = tan(0.719862) = 0.876891;
        // load = 9.80665 x (1.355932 - 0.876891) = 4.69779 m/s^2.
        let t = TiltRate::new(&presets::husky());
        let l = t.loads_mps2(0.0, 1.0, 1.0);
        assert!((l.front - 4.69779).abs() < 1e-4, "{l:?}");
        assert_eq!((l.rear, l.left, l.right), (0.0, 0.0, 0.0));
        // The index it adds: gain h/d = 0.7375 over g: 0.35329.
        let idx = RolloverIndex::new(&presets::husky(), IndexForm::PerSide).of_loads(l, 1.0);
        assert!((idx.front - 0.35329).abs() < 1e-4, "{idx:?}");
        // The opposite rate loads the rear alike (the CG is centred in x).
        let back = t.loads_mps2(0.0, -1.0, 1.0);
        assert!((back.rear - l.front).abs() < 1e-9 && back.front == 0.0);
    }

    #[test]
    fn the_load_keeps_the_barrier_above_the_energy() {
        // The property the load exists for: at any quasi-static index rho
        // with rho + delta_rho <= 1 (delta_rho the load's index), the
        // barrier from the field's tilt exceeds the kinetic energy.
        let p = presets::husky();
        let t = TiltRate::new(&p);
        let index = RolloverIndex::new(&p, IndexForm::PerSide);
        let (d, h) = (p.worst_cg_to_tip_m(Side::Front), p.worst_cg_height_m());
        let (beta, r) = (d.atan2(h), d.hypot(h));
        let m = p.mass.total_mass_kg();
        for slope_deg in [0.0f64, 20.0, 40.0] {
            let ca = slope_deg.to_radians().cos();
            for q in [0.1, 0.3, 0.7, 1.2, 2.0] {
                let delta = index.of_loads(t.loads_mps2(0.0, q, ca), ca).front;
                let rho = 1.0 - delta;
                let alpha_e = (rho * beta.tan()).atan();
                let barrier = m * 9.80665 * ca * r * (1.0 - (beta - alpha_e).cos());
                let kinetic = t.half_inertia_kgm2[2] * q * q;
                assert!(
                    (barrier - kinetic).abs() <= 1e-9 * kinetic.max(1.0),
                    "{slope_deg} {q}: {barrier} vs {kinetic}"
                );
            }
        }
    }

    #[test]
    fn the_load_grows_with_the_rate_and_saturates_at_the_cap() {
        let t = TiltRate::new(&presets::jackal());
        let mut last = 0.0;
        for k in 0..200 {
            let q = 0.05 * f64::from(k);
            let f = t.loads_mps2(0.0, q, 0.8).front;
            assert!(f >= last && f.is_finite(), "{q}: {f} < {last}");
            last = f;
        }
        assert_eq!(t.loads_mps2(0.0, 1e6, 0.8).front, last);
        assert_eq!(t.loads_mps2(0.0, f64::NAN, 0.8).front, last);
        assert_eq!(TiltRate::OFF.loads_mps2(3.0, 3.0, 1.0).front, 0.0);
    }
}
