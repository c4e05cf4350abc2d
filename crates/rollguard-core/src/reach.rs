//! The reachability check: a tube of (speed, turn rate, heading) intervals
//! over phase 1 (executing a command for Δt + τ) and phase 2 (braking at the
//! guaranteed rates until stopped), with the worst rollover index over it.
//!
//! Soundness argument, segment by segment: within a segment the speed and
//! turn rate lie in the hull of the two end boxes (phase 1: each component is
//! a monotone ramp between samples under the rate-limited controller, and the
//! error bounds widen every sample; phase 2: each component shrinks
//! monotonically toward zero). The heading advances by at least ω_lo·dt and
//! at most ω_hi·dt. The load toward each side is then bounded by the extreme
//! corner of v·ω plus g·sin α times the extreme of sin δ over the heading
//! interval. After the stop the static condition is checked over the final
//! heading interval.
//!
//! The end (pitch-over) indices need the longitudinal acceleration: each
//! segment carries an interval of a_x. In phase 1 it is the mean
//! acceleration the model needs to reach its end-of-phase speed (the
//! quasi-static index reads loads sustained over a period, not the
//! millisecond ramps of the platform's controller at its acceleration
//! limit); in phase 2 it is the braking rate itself, which the monitor
//! commands as a ramp (the controlled stop), so it is known.

use crate::math::{Interval, G_MPS2};
use crate::ramp::Ramps;
use crate::rollover::{Loads, RolloverIndex, Side};

/// Segments of the braking phase.
const BRAKE_SEGMENTS: usize = 12;

/// Where the check runs: slope, heading, limits, braking capability.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Scene {
    pub index: RolloverIndex,
    pub cos_slope: f64,
    /// g·sin α, m/s² (≥ 0).
    pub lateral_gravity_mps2: f64,
    /// Heading relative to the fall line now, rad.
    pub heading_rad: f64,
    /// Slowest deceleration of the stop on this slope, m/s² (≤ 0: no stop
    /// guaranteed): the guaranteed rate, lowered where the monitor ramps
    /// the stop more gently for the end index.
    pub brake_decel_mps2: f64,
    /// Fastest deceleration of the stop from a forward speed, m/s²: the
    /// platform's acceleration limit for a (0, 0) command, the ramp's rate
    /// for a controlled stop. Only the end indices read it.
    pub brake_decel_max_mps2: f64,
    /// The same from a reversing speed (the stop then loads the rear).
    pub brake_decel_max_reversing_mps2: f64,
    /// Guaranteed yaw deceleration, rad/s².
    pub yaw_brake_decel_radps2: f64,
    /// Limit on the index.
    pub rho_max: f64,
    /// Measured lateral load the model misses, toward the right and toward
    /// the left (each ≥ 0), m/s²: added to every lateral load.
    pub load_bias_mps2: (f64, f64),
    /// The end-safe speed ramps here (the controlled stop, shaped steps).
    pub ramps: Ramps,
    /// The yaw-energy margin (`energy`; `YawEnergy::OFF` turns it off).
    pub yaw_energy: crate::energy::YawEnergy,
    /// `yaw_energy.floor_j` on this slope, J (`Scene::energy_floor`), once
    /// per scene instead of once per tube.
    pub energy_floor_j: f64,
    /// The first evaluation every tube from one start box makes (t = 0, the
    /// scene's heading, no acceleration), made once (`Scene::with_first`):
    /// the start (v, ω) and what it found.
    pub first: Option<((f64, f64, f64, f64), TubeResult)>,
    /// The fastest the platform can be doing where that is faster, the same
    /// way, than the measured speed, m/s (`RampStart::with_reading_age`):
    /// every tube from the measured speed then starts from the whole span
    /// between the two, so braking from a speed the reading lags is
    /// checked. `None` where the reading is the fastest.
    pub faster_v_mps: Option<f64>,
    /// The gyro's yaw rate where it is fresh and differs from the
    /// odometry's, rad/s: every tube then starts from the whole span between
    /// the two (`Monitor::observe_yaw_rate`).
    pub gyro_w_radps: Option<f64>,
    /// The gyro's roll and pitch rates as loads toward each tip line
    /// (`tilt_rate`), m/s² (each ≥ 0): added to every load toward that
    /// line.
    pub tilt_load_mps2: Loads,
    /// The kinetic energy the gyro's roll and pitch rates carry toward each
    /// tip line ([`crate::energy::SIDES`] order), J
    /// ([`crate::tilt_rate::TiltRate::kinetic_j`]): added to the spin's in
    /// the yaw-energy margin. Zero without a fresh gyro sample.
    pub tilt_kinetic_j: [f64; 4],
}

/// The yaw rates between the odometry's `w_radps` and the gyro's, where
/// that is known (else the odometry's alone), rad/s.
pub(crate) fn yaw_span(w_radps: f64, gyro_w_radps: Option<f64>) -> Interval {
    match gyro_w_radps {
        Some(g) => Interval {
            lo: w_radps.min(g),
            hi: w_radps.max(g),
        },
        None => Interval::point(w_radps),
    }
}

/// The largest yaw-energy ratio a tube reports (½·I·ω² / E_l): 100 times
/// the barrier, far past any limit (ρ_max ≤ 1), where a turn meets a zero
/// barrier (the tilt already at the worst tip angle), so that diagnostics
/// show a finite index instead of 1.8e308.
pub(crate) const ENERGY_RATIO_CAP: f64 = 100.0;

impl Scene {
    /// The yaw-energy barrier's floor for `yaw_energy` on the slope of
    /// `lateral_gravity_mps2` and `cos_slope` (`YawEnergy::floor_j`), J.
    pub fn energy_floor(
        yaw_energy: &crate::energy::YawEnergy,
        lateral_gravity_mps2: f64,
        cos_slope: f64,
    ) -> f64 {
        yaw_energy.floor_j(lateral_gravity_mps2 / G_MPS2, cos_slope)
    }

    /// This scene with the tubes' first evaluation from (v, ω) made once,
    /// for every tube that starts there.
    pub fn with_first(mut self, v_mps: Interval, w_radps: Interval) -> Self {
        self.first = None;
        let r = Tube::start(&self, v_mps, w_radps).result;
        self.first = Some(((v_mps.lo, v_mps.hi, w_radps.lo, w_radps.hi), r));
        self
    }

    /// The speeds a tube from the measured speed `v_mps` starts from: it,
    /// widened to [`Scene::faster_v_mps`] where that is known.
    pub fn start_v(&self, v_mps: f64) -> Interval {
        match self.faster_v_mps {
            Some(f) => Interval::point(v_mps).hull(Interval::point(f)),
            None => Interval::point(v_mps),
        }
    }

    /// The measured yaw rates a tube starts from: the odometry's `w_radps`,
    /// widened to the gyro's where that is known.
    pub fn start_w(&self, w_radps: f64) -> Interval {
        yaw_span(w_radps, self.gyro_w_radps)
    }

    /// The index of one exact state (t = 0).
    pub fn index_now(&self, v_mps: f64, w_radps: f64) -> (f64, Side) {
        let g = self.lateral_gravity_mps2;
        let lat = g * crate::math::sin(self.heading_rad);
        let lon = g * crate::math::cos(self.heading_rad);
        let a_r = v_mps * w_radps + lat;
        let (br, bl) = self.load_bias_mps2;
        let tl = &self.tilt_load_mps2;
        self.index
            .of_loads(
                Loads {
                    right: a_r + br + tl.right,
                    left: -a_r + bl + tl.left,
                    front: lon + tl.front,
                    rear: -lon + tl.rear,
                },
                self.cos_slope,
            )
            .peak()
    }
}

/// What one tube evaluation found.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct TubeResult {
    /// Worst index over the tube.
    pub peak: f64,
    /// Its side.
    pub side: Side,
    /// Time of the first segment whose bound reaches the limit, s.
    pub first_exceed_s: Option<f64>,
    /// False when the slope's friction cannot guarantee a stop.
    pub stoppable: bool,
    /// The index of the tube's last evaluation: the static condition after
    /// the stop, or, where no stop is guaranteed, the last segment's.
    pub last: f64,
}

impl TubeResult {
    pub fn ok(&self, rho_max: f64) -> bool {
        self.stoppable && self.peak <= rho_max
    }
}

/// Walks a tube segment by segment.
pub(crate) struct Tube<'a> {
    scene: &'a Scene,
    t_s: f64,
    heading: Interval,
    v: Interval,
    w: Interval,
    result: TubeResult,
    /// The yaw-energy barrier's floor on this slope, J
    /// (`YawEnergy::floor_j`): a segment whose ½·I·ω² over it cannot beat
    /// the segment's quasi-static peak skips the exact energy term.
    energy_floor_j: f64,
    /// The largest of `scene.tilt_kinetic_j`, J: with the floor it bounds
    /// every line's energy ratio, once per tube instead of per segment.
    most_tilt_j: f64,
    /// Only pass or fail is wanted (`Tube::start_verdict`): stop at the
    /// first segment over the limit.
    verdict_only: bool,
}

impl<'a> Tube<'a> {
    /// Starts at the box (v, ω) at t = 0 with the scene's heading.
    pub fn start(scene: &'a Scene, v: Interval, w: Interval) -> Self {
        Self::start_with(scene, v, w, false)
    }

    /// As [`Tube::start`] for a caller that reads only
    /// `TubeResult::ok(scene.rho_max)`: the walk stops at the first segment
    /// whose index exceeds the limit (the peak can only grow from there), and
    /// a slope that cannot guarantee a stop fails at once. Its peak, side,
    /// time and last index are then those of a partial walk; `ok` is exact.
    pub fn start_verdict(scene: &'a Scene, v: Interval, w: Interval) -> Self {
        Self::start_with(scene, v, w, true)
    }

    fn start_with(scene: &'a Scene, v: Interval, w: Interval, verdict_only: bool) -> Self {
        let heading = Interval::point(scene.heading_rad);
        let mut tube = Self {
            scene,
            t_s: 0.0,
            heading,
            v,
            w,
            result: TubeResult {
                peak: f64::NEG_INFINITY,
                side: Side::Right,
                first_exceed_s: None,
                stoppable: true,
                last: f64::NEG_INFINITY,
            },
            energy_floor_j: scene.energy_floor_j,
            most_tilt_j: scene.tilt_kinetic_j.iter().fold(0.0f64, |a, &b| a.max(b)),
            verdict_only,
        };
        if verdict_only && !stoppable(scene.brake_decel_mps2) {
            tube.result.stoppable = false;
            return tube;
        }
        let same = |i: Interval, lo: f64, hi: f64| {
            i.lo.to_bits() == lo.to_bits() && i.hi.to_bits() == hi.to_bits()
        };
        match scene.first {
            Some(((v_lo, v_hi, w_lo, w_hi), r)) if same(v, v_lo, v_hi) && same(w, w_lo, w_hi) => {
                tube.result = r
            }
            _ => tube.evaluate(v, w, Interval::point(0.0), heading, 0.0),
        }
        tube
    }

    /// True once the verdict is known to be a failure (verdict-only tubes).
    pub fn failed(&self) -> bool {
        self.verdict_only && !self.result.ok(self.scene.rho_max)
    }

    fn evaluate(&mut self, v: Interval, w: Interval, accel: Interval, heading: Interval, t_s: f64) {
        let vw = v.product(w);
        let (s, c) = heading.sin_cos_range();
        let g = self.scene.lateral_gravity_mps2;
        let tl = &self.scene.tilt_load_mps2;
        let idx = self.scene.index.of_loads(
            Loads {
                right: vw.hi + g * s.hi + self.scene.load_bias_mps2.0 + tl.right,
                left: -vw.lo - g * s.lo + self.scene.load_bias_mps2.1 + tl.left,
                front: -accel.lo + g * c.hi + tl.front,
                rear: accel.hi - g * c.lo + tl.rear,
            },
            self.scene.cos_slope,
        );
        let (mut peak, mut side) = idx.peak();
        // The yaw-energy margin over the same segment: the terrain's tilt
        // toward each line at the segment's worst heading.
        let sin_alpha = g / G_MPS2;
        // It fails where the energy reaches the barrier: ρ_max·E_yaw/E_l
        // against ρ_max (`energy` module docs: why the barrier itself),
        // capped at ENERGY_RATIO_CAP·ρ_max so that a turn against a zero
        // barrier reads as a finite, failing index in diagnostics.
        let ye = &self.scene.yaw_energy;
        let kinetic_j = ye.kinetic_j(w.lo, w.hi);
        let bound = if kinetic_j == 0.0 {
            0.0
        } else if self.energy_floor_j > 0.0 {
            // The floor is the smallest barrier at any heading, so the spin's
            // energy plus the largest tilt energy over it bounds every line.
            self.scene.rho_max
                * ((kinetic_j + self.most_tilt_j) / self.energy_floor_j).min(ENERGY_RATIO_CAP)
        } else {
            self.scene.rho_max * ENERGY_RATIO_CAP
        };
        // Exact only where it could matter (the floor bounds it: the
        // outcome is the same, most segments skip the four barriers).
        if bound > peak || bound.is_nan() {
            let (ratio, energy_side) = ye.index_on_slope(
                w.lo,
                w.hi,
                self.scene.tilt_kinetic_j,
                sin_alpha,
                self.scene.cos_slope,
                (s.lo, s.hi),
                (c.lo, c.hi),
            );
            let energy = self.scene.rho_max * ratio.min(ENERGY_RATIO_CAP);
            if energy > peak {
                (peak, side) = (energy, energy_side);
            }
        }
        self.result.last = peak;
        if peak > self.result.peak {
            self.result.peak = peak;
            self.result.side = side;
        }
        if peak > self.scene.rho_max && self.result.first_exceed_s.is_none() {
            self.result.first_exceed_s = Some(t_s);
        }
    }

    /// Advances `dt_s` to the box (v, ω) with the longitudinal
    /// acceleration in `accel` (m/s²) over the segment.
    pub fn advance(&mut self, v: Interval, w: Interval, accel: Interval, dt_s: f64) {
        let v_seg = self.v.hull(v);
        let w_seg = self.w.hull(w);
        let next_heading = self.heading.integrate(w_seg, dt_s);
        let seg_heading = self.heading.hull(next_heading);
        let t0 = self.t_s;
        self.evaluate(v_seg, w_seg, accel, seg_heading, t0);
        self.t_s += dt_s;
        self.heading = next_heading;
        self.v = v;
        self.w = w;
    }

    /// Phase 2 and the static check after the stop.
    pub fn brake_and_finish(mut self) -> TubeResult {
        let a = self.scene.brake_decel_mps2;
        let alpha = self.scene.yaw_brake_decel_radps2;
        if !stoppable(a) {
            // Cannot guarantee a stop: still report the worst static index.
            self.result.stoppable = false;
            return self.result;
        }
        if self.failed() {
            return self.result;
        }
        let t_stop = (self.v.max_abs() / a).max(self.w.max_abs() / alpha);
        if t_stop > 0.0 {
            let dt = t_stop / BRAKE_SEGMENTS as f64;
            let (v0, w0) = (self.v, self.w);
            for k in 1..=BRAKE_SEGMENTS {
                if self.failed() {
                    return self.result;
                }
                let t = dt * k as f64;
                let accel = braking_accel(
                    self.v,
                    self.scene.brake_decel_max_mps2.max(a),
                    self.scene.brake_decel_max_reversing_mps2.max(a),
                );
                self.advance(shrink(v0, a * t), shrink(w0, alpha * t), accel, dt);
            }
        }
        if self.failed() {
            return self.result;
        }
        let zero = Interval::point(0.0);
        let (h, t) = (self.heading, self.t_s);
        self.evaluate(zero, zero, zero, h, t);
        self.result
    }
}

/// True when a stop at `brake_decel_mps2` is guaranteed (not NaN, above
/// 1e-6 m/s²).
fn stoppable(brake_decel_mps2: f64) -> bool {
    !(brake_decel_mps2.is_nan() || brake_decel_mps2 <= 1e-6)
}

/// The longitudinal acceleration while braking from speeds in `v`, at up
/// to `forward` m/s² from forward speeds and `reversing` from reversing
/// ones: opposing the motion, zero once stopped.
fn braking_accel(v: Interval, forward: f64, reversing: f64) -> Interval {
    Interval {
        lo: if v.hi > 0.0 { -forward } else { 0.0 },
        hi: if v.lo < 0.0 { reversing } else { 0.0 },
    }
}

/// Every member moved toward zero by `by` (not past it).
fn shrink(i: Interval, by: f64) -> Interval {
    let f = |x: f64| {
        if x > 0.0 {
            (x - by).max(0.0)
        } else {
            (x + by).min(0.0)
        }
    };
    Interval {
        lo: f(i.lo),
        hi: f(i.hi),
    }
}

/// Guaranteed braking deceleration on a slope: the platform's own figure,
/// capped by what friction allows facing straight downhill.
pub(crate) fn brake_decel_on_slope(
    platform_decel_mps2: f64,
    friction: f64,
    sin_a: f64,
    cos_a: f64,
) -> f64 {
    platform_decel_mps2.min(G_MPS2 * (friction * cos_a - sin_a))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::presets::husky;
    use crate::rollover::IndexForm;

    fn scene(slope_deg: f64, heading_deg: f64) -> Scene {
        let p = husky();
        let a = slope_deg.to_radians();
        let index = RolloverIndex::new(&p, IndexForm::PerSide);
        let pull = G_MPS2 * libm::sin(a) * libm::cos(heading_deg.to_radians());
        Scene {
            ramps: Ramps::new(
                &index,
                &p,
                Interval::point(pull),
                (0.0, 0.0),
                libm::cos(a),
                0.8,
                crate::ramp::RampStart::new(0.0, None, 0.02),
            ),
            index,
            cos_slope: libm::cos(a),
            lateral_gravity_mps2: G_MPS2 * libm::sin(a),
            heading_rad: heading_deg.to_radians(),
            brake_decel_mps2: brake_decel_on_slope(1.5, 1.0, libm::sin(a), libm::cos(a)),
            brake_decel_max_mps2: 1.5,
            brake_decel_max_reversing_mps2: 1.5,
            yaw_brake_decel_radps2: 3.0,
            rho_max: 0.8,
            load_bias_mps2: (0.0, 0.0),
            yaw_energy: crate::energy::YawEnergy::OFF,
            energy_floor_j: Scene::energy_floor(
                &crate::energy::YawEnergy::OFF,
                G_MPS2 * libm::sin(a),
                libm::cos(a),
            ),
            first: None,
            faster_v_mps: None,
            gyro_w_radps: None,
            tilt_load_mps2: Loads::ZERO,
            tilt_kinetic_j: [0.0; 4],
        }
    }

    #[test]
    fn standing_still_on_flat_ground_is_zero() {
        let s = scene(0.0, 0.0);
        let r = Tube::start(&s, Interval::point(0.0), Interval::point(0.0)).brake_and_finish();
        assert_eq!(r.peak, 0.0);
        assert!(r.ok(0.8));
    }

    #[test]
    fn braking_sweeps_the_heading_through_the_worst_side() {
        // Facing downhill on 40°, turning left at 2 rad/s from 0.1 m/s: the
        // yaw decays at 3 rad/s² so the heading sweeps 2²/(2·3) = 0.667 rad
        // = 38°; not yet across the fall line's normal. The static index at
        // δ = 38° on the right side: tan40·sin38/(0.27355/0.1888)·... > 0.
        let s = scene(40.0, 0.0);
        let r = Tube::start(&s, Interval::point(0.1), Interval::point(2.0)).brake_and_finish();
        assert!(r.stoppable);
        // Static bound at the swept heading: 0.1888·g·sin40·sin(0.667)/(0.27355·g·cos40).
        let stat = 0.1888 * libm::tan(40f64.to_radians()) * libm::sin(0.6667) / 0.27355;
        assert!(r.peak >= stat - 1e-9, "{} < {stat}", r.peak);
    }

    #[test]
    fn too_steep_for_friction_cannot_stop() {
        let s = scene(46.0, 0.0); // tan 46° > μ = 1
        let r = Tube::start(&s, Interval::point(0.0), Interval::point(0.0)).brake_and_finish();
        assert!(!r.stoppable && !r.ok(0.8));
    }

    #[test]
    fn braking_downhill_loads_the_front_and_reversing_the_rear() {
        // Husky facing straight downhill on 30°, 1 m/s, braking at the
        // scene's 1.5 m/s² (μ = 1 caps nothing: 9.80665·(0.866 − 0.5) > 1.5).
        // Front load 1.5 + 9.80665·0.5 = 6.40333; ρ_front = 0.1888·6.40333
        // / (0.256·9.80665·0.866025) = 0.55605.
        let s = scene(30.0, 0.0);
        let r = Tube::start(&s, Interval::point(1.0), Interval::point(0.0)).brake_and_finish();
        assert_eq!(r.side, Side::Front);
        assert!((r.peak - 0.55605).abs() < 1e-4, "{}", r.peak);
        // Backing uphill (v < 0, still facing downhill): braking pushes the
        // load rearward against the pull; the worst is then the static front
        // load after the stop, 0.1888·4.90333/(0.256·8.49279) = 0.42580.
        let r = Tube::start(&s, Interval::point(-1.0), Interval::point(0.0)).brake_and_finish();
        assert_eq!(r.side, Side::Front);
        assert!((r.peak - 0.42580).abs() < 1e-4, "{}", r.peak);
    }

    #[test]
    fn a_speed_that_may_change_sign_is_braked_at_each_directions_rate() {
        // Regression: the stop's fastest rate was taken from the measured
        // speed's direction only, so a command reversing within the horizon
        // was checked against the wrong end's braking load.
        let a = braking_accel(Interval { lo: -0.2, hi: 0.5 }, 1.0, 3.0);
        assert_eq!((a.lo, a.hi), (-1.0, 3.0));
        let a = braking_accel(Interval { lo: 0.1, hi: 0.5 }, 1.0, 3.0);
        assert_eq!((a.lo, a.hi), (-1.0, 0.0));
    }

    #[test]
    fn shrink_stops_at_zero() {
        let i = shrink(Interval { lo: -0.5, hi: 1.0 }, 0.7);
        assert_eq!((i.lo, i.hi), (0.0, 0.30000000000000004));
    }
}
