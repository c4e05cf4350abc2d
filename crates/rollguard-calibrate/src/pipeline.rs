//! The whole calibration: logs in, fitted numbers and a platform file out.

use rollguard_core::model::VelocityController;
use rollguard_core::{Platform, Twist};

use crate::fit::{coverage, fit_beta, fit_envelope, step_error, steps, Envelope, Step};
use crate::log::Row;
use crate::savgol::SavGolError;

/// Calibration options.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Options {
    /// Wheel radius of the logged robot, m (DRIVE's config: 0.15875).
    pub wheel_radius_m: f64,
    /// Savitzky–Golay window on the ground-truth yaw, samples (odd).
    pub window: usize,
    /// Savitzky–Golay window on the ground-truth position, samples (odd).
    /// Longer than the yaw's: lidar-ICP positions jitter by centimetres per
    /// pose, which a 7-sample derivative at 10 Hz turns into ±0.5 m/s; 21
    /// samples (2 s at 10 Hz) bring the in-step spread to 0.05–0.1 m/s on
    /// the wet-grass log.
    pub speed_window: usize,
    /// Transient dropped at the start of each step, s.
    pub skip_s: f64,
    /// Also drop each step's start until its wheels settle, within this
    /// plus 10 % of the settled wheel-speed difference, m/s
    /// ([`crate::fit::Transient`]); None: `skip_s` only.
    pub settle_tolerance_mps: Option<f64>,
    /// Per-step error statistic: 1 = the paper's maximum, else a quantile.
    pub quantile: f64,
    /// Multiplier on the fitted envelope.
    pub safety_factor: f64,
    /// Fit the controller track multiplier from the realised/commanded
    /// turn rate. Off when the logs' commands were mapped onto the base
    /// platform's own controller (the logging robot's controller differed
    /// from the one the platform file describes): then the base file's
    /// multiplier is the controller, and the realised gain only checks it.
    pub fit_multiplier: bool,
}

impl Default for Options {
    fn default() -> Self {
        Self {
            wheel_radius_m: 0.15875,
            window: 7,
            speed_window: 21,
            skip_s: 1.0,
            settle_tolerance_mps: Some(0.05),
            quantile: 1.0,
            safety_factor: 1.0,
            fit_multiplier: true,
        }
    }
}

/// How well one predictor of the turn rate does.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PredictorScore {
    /// RMS of ω_meas − ω_pred over all kept points, rad/s.
    pub rms_radps: f64,
    /// Largest |ω_meas − ω_pred|, rad/s.
    pub max_radps: f64,
}

/// How well one predictor of the forward speed does.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpeedScore {
    /// RMS of v_meas − v_pred over all kept points, m/s.
    pub rms_mps: f64,
    /// Largest |v_meas − v_pred|, m/s.
    pub max_mps: f64,
}

/// Per-step table rows (the paper's Tables 2 and 3).
#[derive(Clone, Debug, PartialEq)]
pub struct StepReport {
    /// Step id.
    pub id: i64,
    /// Step name in tables: the id, with a letter for later parts of an
    /// interrupted step (`10b`).
    pub label: String,
    /// Commanded (v, w).
    pub cmd: (f64, f64),
    /// Mean measured turn rate, rad/s.
    pub mean_measured: f64,
    /// Mean model-predicted turn rate, rad/s.
    pub mean_model: f64,
    /// Mean kinematic (Eq. 1 on measured wheels) turn rate, rad/s.
    pub mean_kinematic: f64,
    /// MSE of the model, (rad/s)².
    pub mse_model: f64,
    /// Max point-wise |error| of the model, rad/s.
    pub max_model: f64,
    /// Mean measured forward speed, m/s.
    pub mean_v_measured: f64,
    /// The model's forward speed, m/s.
    pub v_model: f64,
    /// Max point-wise |speed error| of the model, m/s.
    pub max_v_model: f64,
}

/// Everything calibration found.
#[derive(Clone, Debug, PartialEq)]
pub struct Calibration {
    /// β from in-place steps: (β, RMS residual rad/s, R²).
    pub beta_in_place: Option<(f64, f64, f64)>,
    /// β from all turning steps.
    pub beta_all: Option<(f64, f64, f64)>,
    /// β used for the predictions and the fitted file.
    pub beta_m: f64,
    /// False when neither fit was plausible and β is the base platform's.
    pub beta_fitted: bool,
    /// Fitted controller track multiplier (k·β/track), when plausible.
    pub controller_track_multiplier: Option<f64>,
    /// The envelope on all steps.
    pub envelope: Envelope,
    /// Held-out coverage: fit on even steps, test on odd, and back; mean.
    pub heldout_coverage: f64,
    /// The forward-speed envelope in |v_c| (Eq. 11's second quadratic):
    /// over the moving steps where [`Calibration::speed_envelope_w`]
    /// exists, else over every step.
    pub speed_envelope: Envelope,
    /// The forward-speed envelope in |ω_c| over the in-place steps
    /// (|v_c| < [`IN_PLACE_MPS`]): a spin's drift is not a speed error of
    /// a robot at rest, so it is bounded by the turn it comes with
    /// (`speed_vs_w`) instead of raising the bound at every speed. The file's
    /// speed bound is the sum of the two, which contains every step (each
    /// envelope contains its own steps and neither is negative). None
    /// where fewer than two in-place steps have a speed.
    pub speed_envelope_w: Option<Envelope>,
    /// Whether the speed envelope is plausible enough to write into the
    /// fitted file (its bound at v_max is below v_max).
    pub speed_envelope_used: bool,
    /// Its held-out coverage, as for the turn rate.
    pub speed_heldout_coverage: f64,
    /// The command as a predictor of the forward speed.
    pub speed_command: SpeedScore,
    /// The monitor's model as a predictor of the forward speed.
    pub speed_model: SpeedScore,
    /// Scores of the three predictors.
    pub command: PredictorScore,
    /// Eq. 1 on the measured wheel speeds.
    pub kinematic: PredictorScore,
    /// The monitor's model from the command (its steady state: the
    /// platform controller's saturated target).
    pub model: PredictorScore,
    /// Per-step rows.
    pub steps: Vec<StepReport>,
    /// The steps' time series (for the report's plots).
    pub series: Vec<Step>,
    /// The model's turn rate per step (constant: its steady state), rad/s.
    pub model_w: Vec<f64>,
    /// Steps found.
    pub step_count: usize,
    /// Realised / commanded turn rate, least squares over steps with
    /// |ω_c| ≤ 0.8 rad/s (where the logged Husky does not saturate).
    pub turn_rate_gain: Option<f64>,
    /// 99th percentile of |u_R − u_L| over all points, m/s: where the wheel
    /// difference saturates.
    pub wheel_difference_p99_mps: f64,
}

/// Why calibration failed.
#[derive(Debug, thiserror::Error)]
pub enum CalibrationError {
    /// The filter rejected its settings or a step.
    #[error("smoothing: {0}")]
    SavGol(#[from] SavGolError),
    /// Not enough steps to fit.
    #[error("found {0} usable steps; need at least 4 with turning")]
    TooFewSteps(usize),
}

/// A step whose |commanded speed| is below this, m/s, is an in-place step
/// for the speed bound ([`Calibration::speed_envelope_w`]).
pub const IN_PLACE_MPS: f64 = 0.05;

/// RMS and largest |measured − predicted| over the pairs, rad/s.
pub(crate) fn score(pairs: impl Iterator<Item = (f64, f64)>) -> PredictorScore {
    let (mut ss, mut mx, mut n) = (0.0, 0.0f64, 0usize);
    for (m, p) in pairs {
        ss += (m - p).powi(2);
        mx = mx.max((m - p).abs());
        n += 1;
    }
    PredictorScore {
        rms_radps: (ss / n.max(1) as f64).sqrt(),
        max_radps: mx,
    }
}

/// What one channel (turn rate or speed) of a step offers the envelope
/// fit: |commanded value|, the measured series, the model's prediction.
type ChannelOf<'a> = dyn Fn(&'a Step) -> Option<(f64, &'a Vec<f64>, f64)> + 'a;

/// The Eq. 11 envelope of one channel over `steps`, and its held-out
/// coverage (fit on one half, test on the other, both ways, mean).
fn fit_channel<'a>(
    steps: &[&'a Step],
    halves: &[(&Vec<&'a Step>, &Vec<&'a Step>); 2],
    opt: &Options,
    x_max: f64,
    channel: &ChannelOf<'a>,
) -> Option<(Envelope, f64)> {
    let points = |ss: &[&'a Step]| -> Vec<(f64, f64)> {
        ss.iter()
            .filter_map(|s| channel(s))
            .map(|(x, m, p)| (x, step_error(m, &vec![p; m.len()], opt.quantile)))
            .collect()
    };
    let errors = |ss: &[&'a Step]| -> Vec<(f64, Vec<f64>)> {
        ss.iter()
            .filter_map(|s| channel(s))
            .map(|(x, m, p)| (x, m.iter().map(|y| (y - p).abs()).collect()))
            .collect()
    };
    let envelope = fit_envelope(points(steps), opt.safety_factor, x_max)?;
    let cov: Vec<f64> = halves
        .iter()
        .filter_map(|(fit_on, test_on)| {
            fit_envelope(points(fit_on), opt.safety_factor, x_max)
                .map(|e| coverage(e.coefficients, &errors(test_on)))
        })
        .collect();
    let heldout = if cov.is_empty() {
        f64::NAN
    } else {
        cov.iter().sum::<f64>() / cov.len() as f64
    };
    Some((envelope, heldout))
}

/// The steps of one log with `opt`'s filter settings and wheel radius.
pub fn log_steps(rows: &[Row], opt: &Options) -> Result<Vec<Step>, SavGolError> {
    steps(
        rows,
        opt.wheel_radius_m,
        opt.window,
        opt.speed_window,
        crate::fit::Transient {
            skip_s: opt.skip_s,
            settle_tolerance_mps: opt.settle_tolerance_mps,
        },
    )
}

/// Whether a β fit says the ground truth saw the robot turn: β within the
/// platform-file range [0.5, 4] × `track_m` and R² ≥ 0.5. A log with the
/// wheels off the ground has wheels that turn and a pose that does not.
pub fn plausible_beta(fit: &(f64, f64, f64), track_m: f64) -> bool {
    fit.0 >= 0.5 * track_m && fit.0 <= 4.0 * track_m && fit.2 >= 0.5
}

/// What one log's ground truth says about the turning.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TruthSight {
    /// Steps with |ω_c| ≥ 0.1 rad/s.
    pub turning_steps: usize,
    /// β fitted over those steps: (β m, RMS rad/s, R²), if any.
    pub beta_all: Option<(f64, f64, f64)>,
    /// Whether that fit (or the in-place one) is plausible.
    pub sees_turn: bool,
}

/// Whether the ground truth of `steps` (one log) sees the robot turn.
pub fn truth_sight(steps: &[Step], track_m: f64) -> TruthSight {
    let turning: Vec<&Step> = steps.iter().filter(|s| s.cmd.1.abs() >= 0.1).collect();
    let in_place = fit_beta(turning.iter().copied().filter(|s| s.cmd.0.abs() <= 0.1));
    let beta_all = fit_beta(turning.iter().copied());
    TruthSight {
        turning_steps: turning.len(),
        beta_all,
        sees_turn: in_place.is_some_and(|b| plausible_beta(&b, track_m))
            || beta_all.is_some_and(|b| plausible_beta(&b, track_m)),
    }
}

/// One log of a fit over several: its name and its steps (from
/// [`log_steps`], with that log's own wheel radius and command mapping).
#[derive(Clone, Debug, PartialEq)]
pub struct LogSteps {
    /// The log's name (its path), for messages.
    pub name: String,
    /// Its steps.
    pub steps: Vec<Step>,
}

/// A fit over several logs, with which logs fed it.
#[derive(Clone, Debug, PartialEq)]
pub struct LogsCalibration {
    /// The fit over the logs whose truth sees the turning (over all logs if
    /// none does, when it is the base platform's β and says so).
    pub calibration: Calibration,
    /// Per log, in order: its name and what its truth says.
    pub sight: Vec<(String, TruthSight)>,
}

impl LogsCalibration {
    /// Names of the logs kept out of the β and envelope fit because their
    /// truth does not see the robot turn (empty when every log is blind:
    /// then all of them were fitted, and nothing plausible came out).
    pub fn excluded(&self) -> Vec<&str> {
        if self.sight.iter().all(|(_, s)| !s.sees_turn) {
            return Vec::new();
        }
        self.sight
            .iter()
            .filter(|(_, s)| !s.sees_turn)
            .map(|(n, _)| n.as_str())
            .collect()
    }
}

/// Runs the calibration of `base` over several logs. A log whose ground
/// truth does not see the robot turn (the wheels spun in the air) would
/// drag β's R² below zero and the envelope up to the commanded turn rate:
/// it is kept out of the β, multiplier and envelope fits and reported in
/// [`LogsCalibration::sight`]. There is no powertrain fit yet that such a
/// log could feed.
pub fn calibrate_logs(
    logs: &[LogSteps],
    base: &Platform,
    opt: &Options,
) -> Result<LogsCalibration, CalibrationError> {
    let track = base.geometry.track_m;
    let sight: Vec<(String, TruthSight)> = logs
        .iter()
        .map(|l| (l.name.clone(), truth_sight(&l.steps, track)))
        .collect();
    let any_sees = sight.iter().any(|(_, s)| s.sees_turn);
    let all: Vec<Step> = logs
        .iter()
        .zip(&sight)
        .filter(|(_, (_, s))| s.sees_turn || !any_sees)
        .flat_map(|(l, _)| l.steps.iter().cloned())
        .collect();
    Ok(LogsCalibration {
        calibration: calibrate_steps(all, base, opt)?,
        sight,
    })
}

/// Runs the calibration of `base` on `rows`.
pub fn calibrate(
    rows: &[Row],
    base: &Platform,
    opt: &Options,
) -> Result<Calibration, CalibrationError> {
    calibrate_steps(log_steps(rows, opt)?, base, opt)
}

/// Runs the calibration of `base` on steps already cut from logs.
pub fn calibrate_steps(
    all: Vec<Step>,
    base: &Platform,
    opt: &Options,
) -> Result<Calibration, CalibrationError> {
    let turning: Vec<&Step> = all.iter().filter(|s| s.cmd.1.abs() >= 0.1).collect();
    if turning.len() < 4 {
        return Err(CalibrationError::TooFewSteps(turning.len()));
    }
    let in_place: Vec<&Step> = turning
        .iter()
        .copied()
        .filter(|s| s.cmd.0.abs() <= 0.1)
        .collect();
    let beta_in_place = fit_beta(in_place.iter().copied());
    let beta_all = fit_beta(turning.iter().copied());
    // A fit is used only where the ground truth actually saw the turning
    // (positive β within the platform-file range, R² ≥ 0.5); a log with the
    // wheels off the ground has none, and β stays the base platform's.
    let track = base.geometry.track_m;
    let plausible = |b: &(f64, f64, f64)| plausible_beta(b, track);
    let chosen = beta_in_place
        .filter(plausible)
        .or(beta_all.filter(plausible));
    let beta_fitted = chosen.is_some();
    let beta_m = chosen.map_or(base.kinematics.beta_m, |b| b.0);
    // Realised / commanded turn rate where nothing saturates: the
    // controller's turn gain k = T_c/β, hence its track multiplier.
    let (mut swc, mut scc) = (0.0, 0.0);
    for st in all.iter().filter(|st| st.cmd.1.abs() <= 0.8) {
        for w in &st.w_measured {
            swc += w * st.cmd.1;
            scc += st.cmd.1 * st.cmd.1;
        }
    }
    let turn_rate_gain = (scc > 0.0).then(|| swc / scc);
    let mut platform = *base;
    platform.kinematics.beta_m = beta_m;
    let controller_track_multiplier = turn_rate_gain
        .filter(|_| beta_fitted && opt.fit_multiplier)
        .map(|k| k * beta_m / base.geometry.track_m)
        .filter(|m| (0.5..=4.0).contains(m));
    if let Some(m) = controller_track_multiplier {
        platform.kinematics.controller_track_multiplier = m;
    }
    let controller = VelocityController::new(&platform, 0.01);
    let model = |cmd: (f64, f64)| controller.realised(controller.target(Twist::new(cmd.0, cmd.1)));
    let model_w = |cmd: (f64, f64)| model(cmd).w_radps;
    let model_v = |cmd: (f64, f64)| model(cmd).v_mps;

    let step_reports: Vec<StepReport> = all
        .iter()
        .map(|s| {
            let pm = model_w(s.cmd);
            let n = s.w_measured.len().max(1) as f64;
            let mse = s.w_measured.iter().map(|w| (w - pm).powi(2)).sum::<f64>() / n;
            StepReport {
                id: s.id,
                label: s.label(),
                cmd: s.cmd,
                mean_measured: s.w_measured.iter().sum::<f64>() / n,
                mean_model: pm,
                mean_kinematic: s.du_mps.iter().map(|d| d / beta_m).sum::<f64>() / n,
                mse_model: mse,
                max_model: s
                    .w_measured
                    .iter()
                    .map(|w| (w - pm).abs())
                    .fold(0.0, f64::max),
                mean_v_measured: if s.v_measured.is_empty() {
                    f64::NAN
                } else {
                    s.v_measured.iter().sum::<f64>() / s.v_measured.len() as f64
                },
                v_model: model_v(s.cmd),
                max_v_model: s
                    .v_measured
                    .iter()
                    .map(|v| (v - model_v(s.cmd)).abs())
                    .fold(0.0, f64::max),
            }
        })
        .collect();
    // Held-out halves: even and odd steps.
    let (even, odd): (Vec<&Step>, Vec<&Step>) = {
        let mut e = Vec::new();
        let mut o = Vec::new();
        for (i, s) in all.iter().enumerate() {
            if i % 2 == 0 {
                e.push(s);
            } else {
                o.push(s);
            }
        }
        (e, o)
    };
    let everything: Vec<&Step> = all.iter().collect();
    let halves = [(&even, &odd), (&odd, &even)];
    let turn = fit_channel(&everything, &halves, opt, base.limits.w_max_radps, &|s| {
        Some((s.cmd.1.abs(), &s.w_measured, model_w(s.cmd)))
    })
    .ok_or(CalibrationError::TooFewSteps(all.len()))?;
    let (envelope, heldout_coverage) = turn;
    // The speed envelope, the same way in |v_c|; steps too short for the
    // position window have no speed.
    let v_max = base.limits.v_max_mps;
    // A truth without positions (the IMU's gyro) has no speed at all: the
    // base file's speed bound is kept, with no held-out figure.
    let has_speed = all.iter().any(|s| !s.v_measured.is_empty());
    let in_place = |s: &Step| s.cmd.0.abs() < IN_PLACE_MPS;
    let speed_of = |s: &Step| !s.v_measured.is_empty();
    let split = all.iter().filter(|s| speed_of(s) && in_place(s)).count() >= 2
        && all.iter().filter(|s| speed_of(s) && !in_place(s)).count() >= 2;
    let speed_envelope_w = if has_speed && split {
        fit_channel(&everything, &halves, opt, base.limits.w_max_radps, &|s| {
            (speed_of(s) && in_place(s)).then(|| (s.cmd.1.abs(), &s.v_measured, model_v(s.cmd)))
        })
    } else {
        None
    };
    let (speed_envelope, speed_heldout_coverage) = if has_speed {
        let moving_only = speed_envelope_w.is_some();
        let (v_env, v_cov) = fit_channel(&everything, &halves, opt, v_max, &|s| {
            (speed_of(s) && !(moving_only && in_place(s)))
                .then(|| (s.cmd.0.abs(), &s.v_measured, model_v(s.cmd)))
        })
        .ok_or(CalibrationError::TooFewSteps(all.len()))?;
        // Held out, the two channels' coverages weighted by their points.
        let cov = match &speed_envelope_w {
            Some((w_env, w_cov)) => {
                let (nv, nw) = (v_env.points.len() as f64, w_env.points.len() as f64);
                (v_cov * nv + w_cov * nw) / (nv + nw)
            }
            None => v_cov,
        };
        (v_env, cov)
    } else {
        let q = base.error_bounds.speed_vs_v;
        (
            Envelope {
                coefficients: [q.c2, q.c1, q.c0],
                points: Vec::new(),
            },
            f64::NAN,
        )
    };
    let v_score = |f: &dyn Fn(&Step) -> f64| {
        let s = score(
            all.iter()
                .flat_map(|st| st.v_measured.iter().map(move |v| (*v, f(st)))),
        );
        SpeedScore {
            rms_mps: s.rms_radps,
            max_mps: s.max_radps,
        }
    };
    // An error bound as large as the top speed says the ground truth cannot
    // resolve speed (ICP glitches, a slipping robot): keep the base file's.
    let speed_envelope_w = speed_envelope_w.map(|(e, _)| e);
    let speed_envelope_used = has_speed && {
        let at = |c: [f64; 3], x: f64| c[0] * x * x + c[1] * x + c[2];
        let w_max = base.limits.w_max_radps;
        let (w0, w1) = speed_envelope_w.as_ref().map_or((0.0, 0.0), |e| {
            (at(e.coefficients, 0.0), at(e.coefficients, w_max))
        });
        at(speed_envelope.coefficients, v_max) + w0 < v_max && w1 < v_max
    };
    let speed_command = v_score(&|st| st.cmd.0);
    let speed_model = v_score(&|st| model_v(st.cmd));
    let flat = |f: &dyn Fn(&Step, usize) -> f64| -> Vec<(f64, f64)> {
        all.iter()
            .flat_map(|s| (0..s.w_measured.len()).map(move |k| (s.w_measured[k], f(s, k))))
            .collect()
    };
    let mut du: Vec<f64> = all
        .iter()
        .flat_map(|st| st.du_mps.iter().map(|d| d.abs()))
        .collect();
    du.sort_by(|a, b| a.total_cmp(b));
    let wheel_difference_p99_mps = du
        .get(((du.len() as f64 - 1.0) * 0.99).round() as usize)
        .copied()
        .unwrap_or(f64::NAN);
    Ok(Calibration {
        turn_rate_gain,
        wheel_difference_p99_mps,
        beta_in_place,
        beta_all,
        beta_m,
        beta_fitted,
        controller_track_multiplier,
        envelope,
        heldout_coverage,
        speed_envelope,
        speed_envelope_w,
        speed_envelope_used,
        speed_heldout_coverage,
        speed_command,
        speed_model,
        command: score(flat(&|s, _| s.cmd.1).into_iter()),
        kinematic: score(flat(&|s, k| s.du_mps[k] / beta_m).into_iter()),
        model: score(flat(&|s, _| model_w(s.cmd)).into_iter()),
        model_w: all.iter().map(|st| model_w(st.cmd)).collect(),
        series: all.clone(),
        steps: step_reports,
        step_count: all.len(),
    })
}

/// The base platform file's text with the fitted values written in (the
/// comments and every other value kept) and a provenance header.
pub fn fitted_platform_text(base_text: &str, c: &Calibration, provenance: &str) -> String {
    let e = c.envelope.coefficients;
    let sv = c.speed_envelope.coefficients;
    let mut out = format!(
        "# Fitted by `rollguard calibrate` from {provenance}.\n# {} (model RMS {:.4} rad/s, held-out coverage {:.3});\n# turn_rate_vs_v is zeroed because the fitted envelope already covers the data in |w_c|.\n{}",
        if c.controller_track_multiplier.is_some() {
            "beta_m, controller_track_multiplier and turn_rate_vs_w are fitted"
        } else {
            "beta_m and turn_rate_vs_w are fitted, controller_track_multiplier is the base file's"
        },
        c.model.rms_radps,
        c.heldout_coverage,
        if c.speed_envelope.points.is_empty() {
            "# speed_vs_v and speed_vs_w are the base file's: the ground truth has no positions (the IMU gyro), so it has no speed.\n".to_string()
        } else if c.speed_envelope_used && c.speed_envelope_w.is_some() {
            format!("# speed_vs_v (moving steps) and speed_vs_w (in-place steps' drift) are fitted (model RMS {:.4} m/s, held-out coverage {:.3}).\n", c.speed_model.rms_mps, c.speed_heldout_coverage)
        } else if c.speed_envelope_used {
            format!("# speed_vs_v is fitted (model RMS {:.4} m/s, held-out coverage {:.3}); speed_vs_w is zeroed likewise.\n", c.speed_model.rms_mps, c.speed_heldout_coverage)
        } else {
            format!("# speed_vs_v and speed_vs_w are the base file's: the fitted speed envelope ({:.3} v² + {:.3} |v| + {:.3} m/s) reaches the top speed, so the ground truth does not resolve speed.\n", sv[0], sv[1], sv[2])
        }
    );
    for line in base_text.lines() {
        let key = line.split('=').next().unwrap_or("").trim();
        let replaced = match key {
            "beta_m" => Some(format!("beta_m = {:?}  # fitted from the log, m", c.beta_m)),
            "controller_track_multiplier" => c.controller_track_multiplier.map(|m| {
                format!("controller_track_multiplier = {m:?}  # fitted: realised/commanded turn rate x beta / track")
            }),
            "turn_rate_vs_w" => Some(format!(
                "turn_rate_vs_w = [{:?}, {:?}, {:?}]  # fitted envelope, rad/s (written exactly: a bound the fit touches must not round below a step)",
                e[0], e[1], e[2]
            )),
            "turn_rate_vs_v" => Some(
                "turn_rate_vs_v = [0.0, 0.0, 0.0]  # folded into turn_rate_vs_w by the fit"
                    .to_string(),
            ),
            "speed_vs_v" if c.speed_envelope_used => Some(format!(
                "speed_vs_v = [{:?}, {:?}, {:?}]  # fitted envelope, m/s (written exactly)",
                sv[0], sv[1], sv[2]
            )),
            "speed_vs_w" if c.speed_envelope_used => Some(match &c.speed_envelope_w {
                Some(w) => format!(
                    "speed_vs_w = [{:?}, {:?}, {:?}]  # fitted envelope of the in-place steps' drift, m/s (written exactly)",
                    w.coefficients[0], w.coefficients[1], w.coefficients[2]
                ),
                None => "speed_vs_w = [0.0, 0.0, 0.0]  # folded into speed_vs_v by the fit".to_string(),
            }),
            _ => None,
        };
        out.push_str(&replaced.unwrap_or_else(|| line.to_string()));
        out.push('\n');
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Steps of a robot turning at (u_R − u_L)/`beta` (or, in the air, not
    /// at all while its wheels spin), eight commands, 20 points each.
    fn log(name: &str, beta: Option<f64>) -> LogSteps {
        let cmds = [
            (0.0, 0.5),
            (0.0, -1.0),
            (0.5, 0.3),
            (0.5, -0.6),
            (0.3, 0.0),
            (0.8, 0.8),
            (0.0, 0.2),
            (0.2, -0.4),
        ];
        let steps = cmds
            .iter()
            .enumerate()
            .map(|(i, &(v, w))| {
                let du: Vec<f64> = (0..20)
                    .map(|k| 1.05 * w + 0.01 * ((k * 7 + i) % 5) as f64)
                    .collect();
                Step {
                    id: i as i64,
                    part: 0,
                    cmd: (v, w),
                    t_s: (0..20).map(|k| 1.0 + 0.1 * k as f64).collect(),
                    w_measured: du
                        .iter()
                        .enumerate()
                        .map(|(k, d)| beta.map_or(0.002 * (k % 3) as f64, |b| d / b))
                        .collect(),
                    du_mps: du,
                    v_measured: vec![v; 20],
                }
            })
            .collect();
        LogSteps {
            name: name.into(),
            steps,
        }
    }

    /// The field campaign's top-box Jackal spins in place with its body
    /// drifting at up to 0.48 m/s; folded into one bound in |v_c| that
    /// drift sat at v_c = 0 and told the monitor a robot at rest might be
    /// moving at 0.48 m/s: every state "unsafe", 100 % of its ticks
    /// intervening. The in-place steps' drift is now bounded in |ω_c|
    /// (speed_vs_w) and the moving steps' error in |v_c|; the sum contains
    /// every step, and at rest it is nil.
    #[test]
    fn a_spins_drift_is_bounded_by_its_turn_not_at_every_speed() {
        let mut drifting = log("drift", Some(1.05));
        for s in &mut drifting.steps {
            let drift = if s.cmd.0 == 0.0 {
                0.3 * s.cmd.1.abs()
            } else {
                0.02
            };
            s.v_measured = s.v_measured.iter().map(|v| v + drift).collect();
        }
        let base = rollguard_core::presets::husky();
        let fit = calibrate_logs(&[drifting.clone()], &base, &Options::default()).unwrap();
        let c = &fit.calibration;
        let w = c.speed_envelope_w.as_ref().unwrap();
        let at = |q: [f64; 3], x: f64| q[0] * x * x + q[1] * x + q[2];
        // Every step inside the summed bound.
        for s in &drifting.steps {
            let bound = at(c.speed_envelope.coefficients, s.cmd.0.abs())
                + at(w.coefficients, s.cmd.1.abs());
            for v in &s.v_measured {
                assert!(
                    (v - s.cmd.0).abs() <= bound + 1e-9,
                    "{:?}: {v} > {bound}",
                    s.cmd
                );
            }
        }
        // At rest the bound is the two floors: far under the 0.3 m/s drift
        // of a 1 rad/s spin (the one-variable fit's floor).
        let rest = at(c.speed_envelope.coefficients, 0.0) + at(w.coefficients, 0.0);
        assert!(rest < 0.05, "{rest}");
        assert!(at(w.coefficients, 1.0) >= 0.3 - 1e-9);
        let text = fitted_platform_text(include_str!("../../../platforms/husky.toml"), c, "test");
        assert!(
            text.lines()
                .any(|l| l.starts_with("speed_vs_w = [") && !l.contains("[0.0, 0.0, 0.0]")),
            "{text}"
        );
    }

    #[test]
    fn a_log_whose_truth_cannot_see_the_turn_is_kept_out_in_either_order() {
        let base = rollguard_core::presets::husky();
        let opt = Options::default();
        let (ground, air) = (log("ground", Some(1.05)), log("air", None));
        let alone = calibrate_logs(std::slice::from_ref(&ground), &base, &opt).unwrap();
        assert!(alone.calibration.beta_fitted && alone.excluded().is_empty());
        for logs in [[ground.clone(), air.clone()], [air.clone(), ground.clone()]] {
            let fit = calibrate_logs(&logs, &base, &opt).unwrap();
            assert_eq!(fit.excluded(), vec!["air"]);
            let c = &fit.calibration;
            assert!(
                c.beta_fitted && (c.beta_m - 1.05).abs() < 1e-9,
                "{}",
                c.beta_m
            );
            assert_eq!(c.envelope, alone.calibration.envelope);
            assert_eq!(c.step_count, 8);
        }
        // Only blind logs: fitted over all, nothing plausible, nothing excluded.
        let fit = calibrate_logs(&[air], &base, &opt).unwrap();
        assert!(!fit.calibration.beta_fitted && fit.excluded().is_empty());
        assert!(!fit.sight[0].1.sees_turn);
    }
}
