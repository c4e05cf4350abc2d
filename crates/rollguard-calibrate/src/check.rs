//! Scores a fixed platform file on logs, without refitting anything: does
//! the turn-rate error bound the monitor is told contain what the robot
//! did? The model, β, controller multiplier and error bounds are taken as
//! written; the steps are cut from the logs as calibration cuts them.
//!
//! Within a step the command, and so the bound, is constant, so a step is
//! inside when its largest point-wise error is; the worst step's ratio of
//! that error to its bound is the factor the whole bound would need to be
//! multiplied by to contain every point of every step.

use rollguard_core::model::VelocityController;
use rollguard_core::{Platform, Twist};

use crate::fit::Step;
use crate::pipeline::PredictorScore;

/// One step's verdict.
#[derive(Clone, Debug, PartialEq)]
pub struct StepCheck {
    /// The step's label (`10`, `10b`).
    pub label: String,
    /// Commanded (v m/s, ω rad/s), in the platform's command space.
    pub cmd: (f64, f64),
    /// The file's turn-rate bound at that command, rad/s.
    pub bound_radps: f64,
    /// Largest |ω_meas − ω_model| over the step, rad/s.
    pub max_error_radps: f64,
    /// Points in the step.
    pub points: usize,
    /// Points with |error| ≤ bound.
    pub inside: usize,
}

impl StepCheck {
    /// Largest error over the bound: > 1 when a point lies outside;
    /// infinite for a zero bound with a nonzero error.
    pub fn ratio(&self) -> f64 {
        if self.max_error_radps == 0.0 {
            0.0
        } else {
            self.max_error_radps / self.bound_radps
        }
    }
}

/// A platform file's score on a set of steps.
#[derive(Clone, Debug, PartialEq)]
pub struct CheckScore {
    /// Per step.
    pub steps: Vec<StepCheck>,
    /// Points scored.
    pub points: usize,
    /// Fraction of points with |error| ≤ bound (NaN without points).
    pub point_coverage: f64,
    /// Fraction of steps with every point inside (NaN without steps).
    pub step_coverage: f64,
    /// Largest error over its bound, over all points (0 without points).
    pub worst_step_ratio: f64,
    /// The step with that ratio.
    pub worst_step: Option<String>,
    /// The factor on the whole turn-rate bound that puts every point inside
    /// (= `worst_step_ratio`: the bound is constant within a step); below 1
    /// the bound could shrink by that much and still contain every point.
    pub bound_scale_for_full_coverage: f64,
    /// The command itself as the turn-rate prediction.
    pub command: PredictorScore,
    /// Eq. 1 on the measured wheel speeds with the file's β.
    pub kinematic: PredictorScore,
    /// The monitor's model (the file's controller steady state).
    pub model: PredictorScore,
    /// Mean of the bound over the points, rad/s (its mean half-width).
    pub mean_bound_radps: f64,
}

/// The pipeline's score, NaN rather than 0 over no points (a log with no
/// usable step).
fn score(pairs: impl Iterator<Item = (f64, f64)>) -> PredictorScore {
    let mut pairs = pairs.peekable();
    if pairs.peek().is_none() {
        return PredictorScore {
            rms_radps: f64::NAN,
            max_radps: 0.0,
        };
    }
    crate::pipeline::score(pairs)
}

/// Scores `platform` as written on `steps`.
pub fn check<'a>(steps: impl IntoIterator<Item = &'a Step>, platform: &Platform) -> CheckScore {
    let steps: Vec<&Step> = steps.into_iter().collect();
    let controller = VelocityController::new(platform, 0.01);
    let model_w = |cmd: (f64, f64)| {
        controller
            .realised(controller.target(Twist::new(cmd.0, cmd.1)))
            .w_radps
    };
    let beta = platform.kinematics.beta_m;
    let eb = &platform.error_bounds;
    let mut per_step = Vec::with_capacity(steps.len());
    let (mut points, mut inside, mut bound_sum) = (0usize, 0usize, 0.0);
    for s in &steps {
        let p = model_w(s.cmd);
        let bound = eb.turn_rate_radps(s.cmd.0.abs(), s.cmd.1.abs());
        let errors = s.w_measured.iter().map(|w| (w - p).abs());
        let step_inside = errors.clone().filter(|e| *e <= bound).count();
        let n = s.w_measured.len();
        points += n;
        inside += step_inside;
        bound_sum += bound * n as f64;
        per_step.push(StepCheck {
            label: s.label(),
            cmd: s.cmd,
            bound_radps: bound,
            max_error_radps: errors.fold(0.0, f64::max),
            points: n,
            inside: step_inside,
        });
    }
    let scored: Vec<&StepCheck> = per_step.iter().filter(|s| s.points > 0).collect();
    let worst = scored
        .iter()
        .copied()
        .max_by(|a, b| a.ratio().total_cmp(&b.ratio()));
    let worst_ratio = worst.map_or(0.0, |w| w.ratio());
    let ratio_nan = |num: usize, den: usize| {
        if den == 0 {
            f64::NAN
        } else {
            num as f64 / den as f64
        }
    };
    let flat = |f: &dyn Fn(&Step, usize) -> f64| {
        score(
            steps
                .iter()
                .flat_map(|s| (0..s.w_measured.len()).map(move |k| (s.w_measured[k], f(s, k)))),
        )
    };
    CheckScore {
        points,
        point_coverage: ratio_nan(inside, points),
        step_coverage: ratio_nan(
            scored.iter().filter(|s| s.inside == s.points).count(),
            scored.len(),
        ),
        worst_step_ratio: worst_ratio,
        worst_step: worst.map(|w| w.label.clone()),
        bound_scale_for_full_coverage: worst_ratio,
        command: flat(&|s, _| s.cmd.1),
        kinematic: flat(&|s, k| s.du_mps.get(k).map_or(f64::NAN, |d| d / beta)),
        model: flat(&|s, _| model_w(s.cmd)),
        mean_bound_radps: if points == 0 {
            f64::NAN
        } else {
            bound_sum / points as f64
        },
        steps: per_step,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rollguard_core::error_bounds::Quadratic;

    /// A platform whose model is exact algebra: no saturation in reach,
    /// turn gain T_c/β = 1, and a bound of 0.1 + 0.1·|ω_c| + 0.05·|v_c|.
    fn platform() -> Platform {
        let mut p = rollguard_core::presets::husky();
        p.kinematics.beta_m = 1.0;
        p.kinematics.controller_track_multiplier = 1.0 / p.geometry.track_m;
        p.limits.v_max_mps = 10.0;
        p.limits.w_max_radps = 10.0;
        p.limits.wheel_speed_max_mps = 100.0;
        p.error_bounds.turn_rate_vs_w = Quadratic::new(0.0, 0.1, 0.1);
        p.error_bounds.turn_rate_vs_v = Quadratic::new(0.0, 0.05, 0.0);
        p
    }

    fn step(id: i64, cmd: (f64, f64), w: &[f64], du: &[f64]) -> Step {
        Step {
            id,
            part: 0,
            cmd,
            t_s: (0..w.len()).map(|k| k as f64 * 0.1).collect(),
            w_measured: w.to_vec(),
            du_mps: du.to_vec(),
            v_measured: Vec::new(),
        }
    }

    #[test]
    fn scores_a_tiny_step_set_as_computed_by_hand() {
        // Model: ω = ω_c. Bounds: step 1 (0, 1): 0.1 + 0.1 = 0.2;
        // step 2 (0.5, 0): 0.1 + 0.025 = 0.125; step 3 (1, 0.5): 0.15 + 0.05 = 0.2.
        let s = [
            // errors 0.1, 0.3, 0.0: one point out, ratio 0.3/0.2 = 1.5.
            step(1, (0.0, 1.0), &[1.1, 0.7, 1.0], &[1.0, 1.0, 1.0]),
            // errors 0.1, 0.05: inside, ratio 0.1/0.125 = 0.8.
            step(2, (0.5, 0.0), &[0.1, -0.05], &[0.1, 0.0]),
            // errors 0.1, 0.25: one out, ratio 0.25/0.2 = 1.25.
            step(3, (1.0, 0.5), &[0.6, 0.25], &[0.5, 0.5]),
        ];
        let c = check(&s, &platform());
        let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
        assert_eq!(c.points, 7);
        assert!(close(c.point_coverage, 5.0 / 7.0), "{}", c.point_coverage);
        assert!(close(c.step_coverage, 1.0 / 3.0), "{}", c.step_coverage);
        assert!(close(c.worst_step_ratio, 1.5), "{}", c.worst_step_ratio);
        assert_eq!(c.worst_step.as_deref(), Some("1"));
        assert!(close(c.bound_scale_for_full_coverage, 1.5));
        // Mean bound over points: (3·0.2 + 2·0.125 + 2·0.2)/7 = 1.25/7.
        assert!(
            close(c.mean_bound_radps, 1.25 / 7.0),
            "{}",
            c.mean_bound_radps
        );
        // Model errors: 0.1, 0.3, 0, 0.1, 0.05, 0.1, 0.25: squares sum
        // 0.01 + 0.09 + 0 + 0.01 + 0.0025 + 0.01 + 0.0625 = 0.185.
        assert!(close(c.model.rms_radps, (0.185f64 / 7.0).sqrt()));
        assert!(close(c.model.max_radps, 0.3));
        // The command is the model here. Eq. 1 is du/β: step 2's first
        // point is exact (du 0.1), so the squares sum 0.185 − 0.01 = 0.175.
        assert!(close(c.command.rms_radps, c.model.rms_radps));
        assert!(close(c.kinematic.rms_radps, (0.175f64 / 7.0).sqrt()));
        assert_eq!(c.steps[1].inside, 2);
        assert!(close(c.steps[2].ratio(), 1.25));
    }

    #[test]
    fn scaling_the_bound_by_its_full_coverage_scale_covers_every_step() {
        let s = [
            step(1, (0.0, 1.0), &[1.1, 0.7, 1.0], &[1.0; 3]),
            step(3, (1.0, 0.5), &[0.6, 0.25], &[0.5; 2]),
        ];
        let mut p = platform();
        let k = check(&s, &p).bound_scale_for_full_coverage;
        let e = &mut p.error_bounds;
        for q in [&mut e.turn_rate_vs_w, &mut e.turn_rate_vs_v] {
            *q = Quadratic::new(q.c2 * k, q.c1 * k, q.c0 * k);
        }
        let c = check(&s, &p);
        assert_eq!((c.point_coverage, c.step_coverage), (1.0, 1.0));
        assert!((c.worst_step_ratio - 1.0).abs() < 1e-12);
    }

    #[test]
    fn a_zero_bound_with_an_error_needs_an_infinite_scale_and_no_steps_score_nan() {
        let mut p = platform();
        p.error_bounds = rollguard_core::ErrorBounds::NONE;
        let c = check(&[step(1, (0.0, 0.5), &[0.6], &[0.5])], &p);
        assert!(c.worst_step_ratio.is_infinite() && c.step_coverage == 0.0);
        let c = check(&[step(1, (0.0, 0.5), &[0.5], &[0.5])], &p);
        assert_eq!((c.worst_step_ratio, c.step_coverage), (0.0, 1.0));
        let c = check(&[], &p);
        assert!(
            c.point_coverage.is_nan() && c.step_coverage.is_nan() && c.model.rms_radps.is_nan()
        );
    }
}
