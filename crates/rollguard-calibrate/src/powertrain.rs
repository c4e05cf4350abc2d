//! The wheel-speed step response of a log's constant-command steps: what
//! the logs can say about the powertrain without terminal voltage.
//!
//! Each step is split into the two modes the platform's velocity controller
//! shapes separately (`VelocityController` rate-limits v and ω apart), both
//! in m/s at the wheel rim, r = wheel radius:
//! - **speed**: r·(Ω_L + Ω_R)/2 against the commanded v;
//! - **difference**: r·(Ω_R − Ω_L) against the commanded ω·T, T the track
//!   the logging controller turned ω into wheel speeds with.
//!
//! Per step and mode: the dead time from the command change to the first
//! encoder change, the 10–90 % rise time and the rise's slope (m/s², a
//! line through the samples inside 10–90 %), and the steady-state gain measured/commanded; per side the
//! commanded and final wheel speed. Over the steps: whether the rise is a
//! rate limit (constant slope whatever the step size) or a first-order lag
//! (slope ∝ step size, a constant time constant τ = rise/ln 9).
//!
//! Encoders that report at a few hertz into a faster log are held between
//! updates, so the sample times are the rows where a wheel value changes
//! (a wheel that holds its speed exactly reports nothing new either: the
//! update before the first change is placed one encoder period earlier).
//! The time resolution is the log's row period for a change and the
//! encoder period for a rise; a rise with fewer than two samples inside
//! 10–90 % is not resolved and gives no slope.

use crate::log::Row;

/// What the fit needs to know about the logging robot.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PowertrainOptions {
    /// Wheel radius, m (wheel speeds in the log are rad/s of the wheel).
    pub wheel_radius_m: f64,
    /// The track the logging controller turned ω into wheel speeds with,
    /// u_{L,R} = v ∓ ω·T/2, m.
    pub controller_track_m: f64,
    /// The final value of a step is the median over its last `settle_s`, s.
    pub settle_s: f64,
    /// Steps shorter than this are skipped, s.
    pub min_step_duration_s: f64,
    /// Mode changes smaller than this are not timed, m/s (the DRIVE
    /// encoders resolve 0.06 rad/s ≈ 0.01 m/s).
    pub min_change_mps: f64,
    /// Gains only for commands at least this large, m/s.
    pub min_command_mps: f64,
    /// A step is saturated when its steady wheel-speed difference falls
    /// short of this fraction of its command while it is within this
    /// fraction of the largest steady difference the log reaches (it sits
    /// at the ceiling, not at the command); its gains are not used.
    pub saturation_fraction: f64,
}

impl Default for PowertrainOptions {
    /// The Norlab DRIVE Husky: wheel radius 0.15875 m and its controller's
    /// bare 0.53846 m baseline (SOURCES.md of the data); 6 s steps, the last
    /// 2.5 s of which are steady.
    fn default() -> Self {
        Self {
            wheel_radius_m: 0.15875,
            controller_track_m: 0.53846,
            settle_s: 2.5,
            min_step_duration_s: 3.0,
            min_change_mps: 0.1,
            min_command_mps: 0.1,
            saturation_fraction: 0.9,
        }
    }
}

/// One mode of one step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ModeStep {
    /// Commanded value, m/s.
    pub commanded_mps: f64,
    /// The value before the command changed, m/s.
    pub start_mps: f64,
    /// The steady value at the end of the step, m/s.
    pub final_mps: f64,
    /// Command change to the first encoder change, s (None: the change was
    /// below `min_change_mps`, or nothing changed).
    pub dead_time_s: Option<f64>,
    /// 10–90 % rise time, s.
    pub rise_s: Option<f64>,
    /// Slope of the rise, m/s²: the least-squares line through the samples
    /// inside 10–90 % of the change (None: fewer than two there).
    pub slope_mps2: Option<f64>,
    /// final/commanded (None: command too small, or the step saturated).
    pub gain: Option<f64>,
}

impl ModeStep {
    /// The step moved the mode toward zero (a braking step).
    pub fn slows(&self) -> bool {
        self.final_mps.abs() < self.start_mps.abs()
    }
}

/// One side of one step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SideStep {
    /// Commanded wheel speed at the rim, m/s.
    pub commanded_mps: f64,
    /// Steady measured wheel speed at the rim, m/s.
    pub final_mps: f64,
    /// final/commanded (None: command too small, or the step saturated).
    pub gain: Option<f64>,
}

/// One constant-command step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepResponse {
    /// The log's step number.
    pub step: i64,
    /// Time of the command change, s.
    pub t_s: f64,
    /// The command (v m/s, ω rad/s).
    pub cmd: (f64, f64),
    /// Its wheel-speed difference stopped at the log's ceiling, short of
    /// the command.
    pub saturated: bool,
    /// The common mode.
    pub speed: ModeStep,
    /// The differential mode.
    pub difference: ModeStep,
    /// Left wheel.
    pub left: SideStep,
    /// Right wheel.
    pub right: SideStep,
}

/// The rise's shape over the steps.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Shape {
    /// Constant slope whatever the step size: a rate limit.
    RateLimit,
    /// Slope proportional to the step size: a first-order lag.
    FirstOrder,
    /// Fewer than three resolved rises.
    Unresolved,
}

impl Shape {
    /// Lower-case name for JSON and text.
    pub fn name(self) -> &'static str {
        match self {
            Self::RateLimit => "rate_limit",
            Self::FirstOrder => "first_order",
            Self::Unresolved => "unresolved",
        }
    }
}

/// One mode over all steps.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ModeFit {
    /// Steps whose change was timed.
    pub timed_steps: usize,
    /// Of those, the rises resolved in time.
    pub resolved_steps: usize,
    /// Median rise slope over the resolved rises, m/s².
    pub accel_median_mps2: f64,
    /// 90th percentile of the resolved rise slopes, m/s² (a percentile, as
    /// a two-sample line can be thrown by one late row).
    pub accel_p90_mps2: f64,
    /// 10th percentile of the resolved slopes of steps of at least
    /// [`BRAKE_CHANGE_MPS`] toward zero (braking steps), m/s².
    pub brake_p10_mps2: f64,
    /// Median first-order time constant rise/ln 9 over the resolved rises
    /// (a lag τ crosses 10–90 % in τ·ln 9), s.
    pub tau_median_s: f64,
    /// RMS of ln(slope / median slope): the spread a rate limit leaves.
    pub spread_rate_limit: f64,
    /// RMS of ln((slope/|Δ|) / median): the spread a first-order lag leaves.
    pub spread_first_order: f64,
    /// Which of the two leaves less spread.
    pub shape: Shape,
    /// Median steady-state gain over the unsaturated steps.
    pub gain_median: f64,
    /// Steps the gain is taken over.
    pub gain_steps: usize,
}

/// The step response of one log.
#[derive(Clone, Debug, PartialEq)]
pub struct PowertrainFit {
    /// Per step.
    pub steps: Vec<StepResponse>,
    /// Median row spacing, s: the resolution of a dead time.
    pub row_period_s: f64,
    /// Median spacing of encoder changes during motion (below 1 s), s: the
    /// resolution of a rise.
    pub encoder_period_s: f64,
    /// Dead time (min, median, max) over the timed steps (either mode), s.
    pub dead_time_s: Option<(f64, f64, f64)>,
    /// The largest steady |difference| the log reaches, m/s.
    pub difference_limit_mps: f64,
    /// Steps kept out of the gains because their difference saturated.
    pub saturated_steps: usize,
    /// The common mode.
    pub speed: ModeFit,
    /// The differential mode.
    pub difference: ModeFit,
    /// Median left and right wheel gains over the unsaturated steps.
    pub side_gain: (f64, f64),
}

/// The smallest change toward zero a braking figure is taken from, m/s.
pub const BRAKE_CHANGE_MPS: f64 = 0.3;

/// The `q` quantile (linear between order statistics) of the finite values.
fn quantile(mut x: Vec<f64>, q: f64) -> f64 {
    x.retain(|v| v.is_finite());
    if x.is_empty() {
        return f64::NAN;
    }
    x.sort_by(f64::total_cmp);
    let pos = q.clamp(0.0, 1.0) * (x.len() - 1) as f64;
    let (i, frac) = (pos.floor() as usize, pos.fract());
    let next = x.get(i + 1).copied().unwrap_or(x[i]);
    x[i] + frac * (next - x[i])
}

fn median(mut x: Vec<f64>) -> f64 {
    x.retain(|v| v.is_finite());
    if x.is_empty() {
        return f64::NAN;
    }
    x.sort_by(f64::total_cmp);
    let n = x.len();
    if n % 2 == 1 {
        x[n / 2]
    } else {
        0.5 * (x[n / 2 - 1] + x[n / 2])
    }
}

/// The rows of each step (consecutive rows with one step number), as
/// index ranges.
fn step_ranges(rows: &[Row]) -> Vec<(i64, usize, usize)> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < rows.len() {
        let Some(id) = rows[i].step else {
            i += 1;
            continue;
        };
        let start = i;
        while i < rows.len() && rows[i].step == Some(id) && rows[i].cmd == rows[start].cmd {
            i += 1;
        }
        out.push((id, start, i));
    }
    out
}

/// A mode's value in m/s from the wheel speeds (rad/s).
type ModeOf = fn((f64, f64), f64) -> f64;

fn speed_of(w: (f64, f64), r: f64) -> f64 {
    0.5 * r * (w.0 + w.1)
}

fn difference_of(w: (f64, f64), r: f64) -> f64 {
    r * (w.1 - w.0)
}

/// Times one mode of the step `rows[s..e]`, the row before it (if any)
/// giving the start value.
fn mode_step(
    rows: &[Row],
    (s, e): (usize, usize),
    of: ModeOf,
    commanded_mps: f64,
    encoder_period_s: f64,
    opt: &PowertrainOptions,
) -> ModeStep {
    let r = opt.wheel_radius_m;
    let y = |k: usize| of(rows[k].wheels_radps, r);
    let start = if s > 0 { y(s - 1) } else { y(s) };
    let t0 = rows[s].t_s;
    let t_end = rows[e - 1].t_s;
    let final_mps = median(
        (s..e)
            .filter(|&k| rows[k].t_s >= t_end - opt.settle_s)
            .map(y)
            .collect(),
    );
    let change = final_mps - start;
    let mut m = ModeStep {
        commanded_mps,
        start_mps: start,
        final_mps,
        dead_time_s: None,
        rise_s: None,
        slope_mps2: None,
        gain: None,
    };
    // (A NaN change, a step without rows to settle on, is not timed.)
    if !change.is_finite() || change.abs() < opt.min_change_mps {
        return m;
    }
    // Fresh samples: the rows where this mode's value changed.
    let mut prev = start;
    let mut pts: Vec<(f64, f64)> = Vec::new();
    for row in &rows[s..e] {
        let v = of(row.wheels_radps, r);
        if v != prev {
            pts.push((row.t_s, v));
            prev = v;
        }
    }
    let Some(&(t_first, _)) = pts.first() else {
        return m;
    };
    m.dead_time_s = Some(t_first - t0);
    // The update before the first change read the start value.
    pts.insert(0, (t_first - encoder_period_s, start));
    let crossing = |f: f64| -> Option<f64> {
        let frac = |v: f64| (v - start) / change;
        pts.windows(2).find_map(|w| {
            let (a, b) = (frac(w[0].1), frac(w[1].1));
            (b >= f && a < f).then(|| w[0].0 + (f - a) / (b - a) * (w[1].0 - w[0].0))
        })
    };
    let (Some(t10), Some(t90)) = (crossing(0.1), crossing(0.9)) else {
        return m;
    };
    if t90 <= t10 {
        return m;
    }
    m.rise_s = Some(t90 - t10);
    // The slope: a least-squares line through the samples strictly inside
    // the rise (10-90 %, between its first crossings: a wheel that later
    // wanders back inside the band, as a skidding simulated wheel does,
    // is not part of the rise), which a ramp's clipped corners and the
    // encoder's spacing do not bias; at least two are needed.
    let inside: Vec<(f64, f64)> = pts
        .iter()
        .copied()
        .filter(|&(t, v)| {
            let f = (v - start) / change;
            (t10..=t90).contains(&t) && (0.1..=0.9).contains(&f)
        })
        .collect();
    if inside.len() >= 2 {
        let n = inside.len() as f64;
        let (mt, my) = (
            inside.iter().map(|p| p.0).sum::<f64>() / n,
            inside.iter().map(|p| p.1).sum::<f64>() / n,
        );
        let sxx: f64 = inside.iter().map(|p| (p.0 - mt).powi(2)).sum();
        let sxy: f64 = inside.iter().map(|p| (p.0 - mt) * (p.1 - my)).sum();
        if sxx > 0.0 {
            let slope = sxy / sxx * change.signum();
            if slope > 0.0 {
                m.slope_mps2 = Some(slope);
            }
        }
    }
    m
}

fn mode_fit(steps: &[StepResponse], pick: fn(&StepResponse) -> &ModeStep) -> ModeFit {
    let timed: Vec<&ModeStep> = steps
        .iter()
        .map(pick)
        .filter(|m| m.dead_time_s.is_some())
        .collect();
    let resolved: Vec<(&ModeStep, f64, f64)> = timed
        .iter()
        .filter_map(|m| Some((*m, m.slope_mps2?, m.rise_s.unwrap_or(f64::NAN))))
        .collect();
    let slopes: Vec<f64> = resolved.iter().map(|r| r.1).collect();
    let per_size: Vec<f64> = resolved
        .iter()
        .map(|(m, sl, _)| sl / (m.final_mps - m.start_mps).abs())
        .collect();
    let (c, k) = (median(slopes.clone()), median(per_size.clone()));
    let spread = |x: &[f64], mid: f64| {
        (x.iter().map(|v| (v / mid).ln().powi(2)).sum::<f64>() / x.len().max(1) as f64).sqrt()
    };
    let (s_rate, s_first) = (spread(&slopes, c), spread(&per_size, k));
    let shape = if resolved.len() < 3 {
        Shape::Unresolved
    } else if s_rate <= s_first {
        Shape::RateLimit
    } else {
        Shape::FirstOrder
    };
    let gains: Vec<f64> = steps.iter().filter_map(|s| pick(s).gain).collect();
    ModeFit {
        timed_steps: timed.len(),
        resolved_steps: resolved.len(),
        accel_median_mps2: c,
        accel_p90_mps2: quantile(slopes.clone(), 0.9),
        brake_p10_mps2: quantile(
            resolved
                .iter()
                .filter(|r| {
                    r.0.slows() && (r.0.final_mps - r.0.start_mps).abs() >= BRAKE_CHANGE_MPS
                })
                .map(|r| r.1)
                .collect(),
            0.1,
        ),
        tau_median_s: median(resolved.iter().map(|r| r.2 / 9f64.ln()).collect()),
        spread_rate_limit: s_rate,
        spread_first_order: s_first,
        shape,
        gain_median: median(gains.clone()),
        gain_steps: gains.len(),
    }
}

/// Fits the wheel step response of a log's steps.
pub fn fit(rows: &[Row], opt: &PowertrainOptions) -> PowertrainFit {
    let r = opt.wheel_radius_m;
    let row_period_s = median(rows.windows(2).map(|w| w[1].t_s - w[0].t_s).collect());
    let mut fresh_t = Vec::new();
    for w in rows.windows(2) {
        if w[1].wheels_radps != w[0].wheels_radps {
            fresh_t.push(w[1].t_s);
        }
    }
    let encoder_period_s = median(
        fresh_t
            .windows(2)
            .map(|w| w[1] - w[0])
            .filter(|d| *d > 0.0 && *d < 1.0)
            .collect(),
    );
    let enc = if encoder_period_s.is_finite() {
        encoder_period_s
    } else {
        row_period_s
    };
    let ranges: Vec<(i64, usize, usize)> = step_ranges(rows)
        .into_iter()
        .filter(|&(_, s, e)| rows[e - 1].t_s - rows[s].t_s >= opt.min_step_duration_s)
        .collect();
    let mut steps: Vec<StepResponse> = ranges
        .iter()
        .map(|&(id, s, e)| {
            let (v, w) = rows[s].cmd;
            let half = 0.5 * w * opt.controller_track_m;
            let speed = mode_step(rows, (s, e), speed_of, v, enc, opt);
            let difference = mode_step(rows, (s, e), difference_of, 2.0 * half, enc, opt);
            let t_end = rows[e - 1].t_s;
            let side = |cmd: f64, wheel: fn((f64, f64)) -> f64| SideStep {
                commanded_mps: cmd,
                final_mps: median(
                    rows[s..e]
                        .iter()
                        .filter(|row| row.t_s >= t_end - opt.settle_s)
                        .map(|row| r * wheel(row.wheels_radps))
                        .collect(),
                ),
                gain: None,
            };
            StepResponse {
                step: id,
                t_s: rows[s].t_s,
                cmd: (v, w),
                saturated: false,
                left: side(v - half, |w| w.0),
                right: side(v + half, |w| w.1),
                speed,
                difference,
            }
        })
        .collect();
    let difference_limit_mps = steps
        .iter()
        .map(|s| s.difference.final_mps.abs())
        .fold(0.0, f64::max);
    let level = opt.saturation_fraction * difference_limit_mps;
    let gain = |cmd: f64, f: f64| (cmd.abs() >= opt.min_command_mps).then(|| f / cmd);
    let mut saturated_steps = 0;
    for s in &mut steps {
        let (cmd, got) = (
            s.difference.commanded_mps.abs(),
            s.difference.final_mps.abs(),
        );
        s.saturated = got >= level && got < opt.saturation_fraction * cmd;
        if s.saturated {
            saturated_steps += 1;
            continue;
        }
        s.speed.gain = gain(s.speed.commanded_mps, s.speed.final_mps);
        s.difference.gain = gain(s.difference.commanded_mps, s.difference.final_mps);
        s.left.gain = gain(s.left.commanded_mps, s.left.final_mps);
        s.right.gain = gain(s.right.commanded_mps, s.right.final_mps);
    }
    let dead: Vec<f64> = steps
        .iter()
        .filter_map(|s| match (s.speed.dead_time_s, s.difference.dead_time_s) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        })
        .collect();
    let dead_time_s = (!dead.is_empty()).then(|| {
        (
            dead.iter().copied().fold(f64::INFINITY, f64::min),
            median(dead.clone()),
            dead.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        )
    });
    PowertrainFit {
        speed: mode_fit(&steps, |s| &s.speed),
        difference: mode_fit(&steps, |s| &s.difference),
        side_gain: (
            median(steps.iter().filter_map(|s| s.left.gain).collect()),
            median(steps.iter().filter_map(|s| s.right.gain).collect()),
        ),
        steps,
        row_period_s,
        encoder_period_s: enc,
        dead_time_s,
        difference_limit_mps,
        saturated_steps,
    }
}

/// One comparison of a measured figure with what a platform file or the
/// monitor assumes.
#[derive(Clone, Debug, PartialEq)]
pub struct Finding {
    /// The parameter compared (a platform key, or `monitor.latency_s`).
    pub parameter: &'static str,
    /// Its value in the file (or the monitor's default).
    pub assumed: f64,
    /// The measured figure it is compared with.
    pub measured: f64,
    /// Unit of both.
    pub unit: &'static str,
    /// The assumption holds on this log.
    pub sound: bool,
    /// One line: what was measured and what it means.
    pub text: String,
}

/// Compares the fit with `platform`'s controller limits and guaranteed
/// decelerations and with the monitor's `latency_s`. The rows' commands are
/// in `platform`'s command space (its controller track T_c turns ω into the
/// wheel-speed difference ω·T_c); `beta_m` turns a wheel-speed difference
/// into a realised turn rate. Figures the log does not resolve give no
/// finding.
pub fn findings(
    fit: &PowertrainFit,
    platform: &rollguard_core::Platform,
    beta_m: f64,
    latency_s: f64,
) -> Vec<Finding> {
    let l = &platform.limits;
    let track_c = platform.geometry.track_m * platform.kinematics.controller_track_multiplier;
    let mut out = Vec::new();
    let mut push = |parameter, assumed: f64, measured: f64, unit, sound: bool, text: String| {
        if measured.is_finite() {
            out.push(Finding {
                parameter,
                assumed,
                measured,
                unit,
                sound,
                text,
            });
        }
    };
    let (s, d) = (&fit.speed, &fit.difference);
    push(
        "accel_max_mps2",
        l.accel_max_mps2,
        s.accel_p90_mps2,
        "m/s^2",
        s.accel_p90_mps2 <= LIMIT_RESOLUTION * l.accel_max_mps2,
        format!(
            "the wheels' common speed rose at {:.2} m/s^2 (90th percentile; median {:.2} over {} resolved steps); the controller limit the tube assumes is {:.2} (held within 5 %: the slope's resolution)",
            s.accel_p90_mps2, s.accel_median_mps2, s.resolved_steps, l.accel_max_mps2
        ),
    );
    push(
        "brake_decel_mps2",
        l.brake_decel_mps2,
        s.brake_p10_mps2,
        "m/s^2",
        s.brake_p10_mps2 >= l.brake_decel_mps2,
        format!(
            "braking steps slowed the common speed at {:.2} m/s^2 (10th percentile); the file guarantees {:.2}",
            s.brake_p10_mps2, l.brake_decel_mps2
        ),
    );
    let yaw_max = d.accel_p90_mps2 / track_c;
    push(
        "yaw_accel_max_radps2",
        l.yaw_accel_max_radps2,
        yaw_max,
        "rad/s^2",
        yaw_max <= LIMIT_RESOLUTION * l.yaw_accel_max_radps2,
        format!(
            "the wheel-speed difference rose at {:.2} m/s^2 (90th percentile; median {:.2}), {:.2} rad/s^2 of command through T_c = {:.4} m; the controller limit is {:.2} (held within 5 %)",
            d.accel_p90_mps2, d.accel_median_mps2, yaw_max, track_c, l.yaw_accel_max_radps2
        ),
    );
    let yaw_brake = d.brake_p10_mps2 / beta_m;
    push(
        "yaw_brake_decel_radps2",
        l.yaw_brake_decel_radps2,
        yaw_brake,
        "rad/s^2",
        yaw_brake >= l.yaw_brake_decel_radps2,
        format!(
            "braking steps slowed the wheel-speed difference at {:.2} m/s^2 (10th percentile), a turn-rate deceleration of {:.2} rad/s^2 through beta = {:.4} m; the file guarantees {:.2}",
            d.brake_p10_mps2, yaw_brake, beta_m, l.yaw_brake_decel_radps2
        ),
    );
    if let Some((lo, mid, hi)) = fit.dead_time_s {
        // Both the command change and the encoder change are seen only at
        // row times, and an encoder reports motion only at its next update,
        // up to one encoder period after the wheels began to move: the true
        // delay is at least min - one row - one encoder period (what a log
        // proves), and typically about median - half an encoder period.
        let bound = (lo - fit.row_period_s - fit.encoder_period_s).max(0.0);
        let typical = (mid - 0.5 * fit.encoder_period_s).max(0.0);
        push(
            "monitor.latency_s",
            latency_s,
            bound,
            "s",
            bound <= latency_s,
            format!(
                "command to first wheel change {lo:.3}-{hi:.3} s (median {mid:.3}; resolution {:.3} s rows, {:.3} s encoder): at least {bound:.3} s, typically about {typical:.3} s (median - half an encoder period); the tube assumes the output acts within latency_s = {latency_s:.3} s{}",
                fit.row_period_s,
                fit.encoder_period_s,
                if typical > latency_s && bound <= latency_s {
                    "; the log cannot prove the default too short, but suggests it: measure your robot's latency (a faster encoder or the controller's own state topic) before trusting 0.05 s"
                } else {
                    ""
                }
            ),
        );
    }
    out
}

/// A measured rise up to this factor above a controller's acceleration limit
/// still holds it: the simulated Husky's 3.0 m/s² ramps measure 2.96 (median)
/// to 3.07 (90th percentile) through its 50 Hz wheel samples. A guaranteed
/// braking rate gets no such allowance.
pub const LIMIT_RESOLUTION: f64 = 1.05;

/// The least favourable finding per parameter over several logs' findings
/// (the largest acceleration or dead time, the smallest braking), unsound
/// if any log's is.
pub fn worst(per_log: &[Vec<Finding>]) -> Vec<Finding> {
    let mut out: Vec<Finding> = Vec::new();
    for f in per_log.iter().flatten() {
        match out.iter_mut().find(|o| o.parameter == f.parameter) {
            None => out.push(f.clone()),
            Some(o) => {
                let braking = f.parameter.contains("brake");
                let worse = if braking {
                    f.measured < o.measured
                } else {
                    f.measured > o.measured
                };
                if worse {
                    *o = f.clone();
                }
            }
        }
    }
    out
}

/// Why a linear-graph drive constant stays PLACEHOLDER after a fit from
/// wheel speeds alone (one line each).
pub fn placeholder_reason(key: &str) -> Option<&'static str> {
    Some(match key {
        "motor_constant_nm_per_a" | "armature_resistance_ohm" | "armature_inductance_h" => {
            "needs the motor terminal voltage and signed current; the logs give the supply voltage and unsigned currents, and their wheel response is the robot's closed velocity loop, not the motor's"
        }
        "wheel_damping_nms_per_rad" => {
            "friction torque is K*N times the no-load current, and K*N is not determined without terminal voltage"
        }
        "traction_stiffness_ns_per_m" | "translational_damping_ns_per_m" | "yaw_damping_nms_per_rad" => {
            "the ground logs' wheel response is set by the robot's velocity loop and rate limits (as in the air), which hide the traction load"
        }
        "supply_voltage_v" => {
            "the voltage the feed-forward saturates at is the motor driver's, which the logs do not give"
        }
        _ => return None,
    })
}

/// `text` (a platform file) with the powertrain fit written in: a header
/// with the figures, a `# [LOGS]` line before each limit the fit measured
/// (and, with `write_limits`, the value replaced where the data show the
/// file's assumption unsound: a limit raised to the measured maximum, a
/// guarantee lowered to the measured minimum), and before each drive
/// constant still marked PLACEHOLDER, the reason the logs cannot give it.
/// Pass `write_limits` only when the logs were recorded through the
/// platform's own controller: otherwise the rates measured are the logging
/// controller's. `found` is one finding per parameter (see [`worst`]).
pub fn annotate_platform_text(
    text: &str,
    fits: &[(String, PowertrainFit)],
    found: &[Finding],
    write_limits: bool,
) -> String {
    let mut out = String::new();
    for (name, fit) in fits {
        out.push_str(&format!(
            "# Powertrain step response of {name}: {} steps; wheel common speed {} (median {:.2} m/s^2, tau {:.3} s), gain {:.3}; wheel-speed difference {} (median {:.2} m/s^2), gain {:.3} ({} saturated steps kept out of the gains); dead time {}.\n",
            fit.steps.len(),
            fit.speed.shape.name(),
            fit.speed.accel_median_mps2,
            fit.speed.tau_median_s,
            fit.speed.gain_median,
            fit.difference.shape.name(),
            fit.difference.accel_median_mps2,
            fit.difference.gain_median,
            fit.saturated_steps,
            fit.dead_time_s.map_or("not timed".to_string(), |(lo, mid, hi)| format!(
                "{lo:.3}-{hi:.3} s, median {mid:.3} (monitor.latency_s is a monitor setting, not written here)"
            )),
        ));
    }
    let mut in_drive = false;
    for line in text.lines() {
        let trimmed = line.trim_start();
        if trimmed.starts_with('[') {
            in_drive = trimmed.starts_with("[drive]");
        }
        let key = line.split('=').next().unwrap_or("").trim();
        let mut replaced = None;
        if let Some(f) = found.iter().find(|f| f.parameter == key) {
            let verdict = if f.sound { "holds" } else { "DOES NOT HOLD" };
            out.push_str(&format!("# [LOGS] {key}: {}; {verdict}\n", f.text));
            if write_limits && !f.sound {
                let comment = line.split_once('#').map_or("", |(_, c)| c).trim();
                replaced = Some(format!(
                    "{key} = {:.4}  # [LOGS] measured (the base file had {}); {comment}",
                    f.measured, f.assumed
                ));
            }
        }
        if in_drive && line.contains("PLACEHOLDER") {
            if let Some(why) = placeholder_reason(key) {
                out.push_str(&format!("# [LOGS] {key} stays PLACEHOLDER: {why}\n"));
            }
        }
        out.push_str(&replaced.unwrap_or_else(|| line.to_string()));
        out.push('\n');
    }
    out
}

/// The report's powertrain section for the logs, in Markdown.
pub fn markdown(fits: &[(String, PowertrainFit, Vec<Finding>)]) -> String {
    let mut s = String::from(
        "\n## Powertrain step response\n\nPer log, the wheels' common speed r(Ω_L + Ω_R)/2 against the commanded v and their difference r(Ω_R − Ω_L) against ω·T (m/s at the rim): the dead time from the command change to the first encoder change, the 10–90 % rise's mean slope, which shape fits the rises (a rate limit leaves a constant slope, a first-order lag a slope proportional to the step), and the steady gain (saturated steps kept out). Times are resolved to the log's row period (a dead time) and the encoder period (a rise).\n\n| log | steps | dead time min / median / max, s | rows / encoder, s | speed: shape, slope median / p90, m/s², τ s, gain | difference: shape, slope median / p90, m/s², gain | saturated |\n|---|---|---|---|---|---|---|\n",
    );
    for (name, f, _) in fits {
        let dead = f.dead_time_s.map_or("—".to_string(), |(a, b, c)| {
            format!("{a:.3} / {b:.3} / {c:.3}")
        });
        s.push_str(&format!(
            "| {name} | {} | {dead} | {:.3} / {:.3} | {} ({:.2} vs {:.2}), {:.2} / {:.2}, {:.3}, {:.3} | {} ({:.2} vs {:.2}), {:.2} / {:.2}, {:.3} | {} |\n",
            f.steps.len(),
            f.row_period_s,
            f.encoder_period_s,
            f.speed.shape.name(),
            f.speed.spread_rate_limit,
            f.speed.spread_first_order,
            f.speed.accel_median_mps2,
            f.speed.accel_p90_mps2,
            f.speed.tau_median_s,
            f.speed.gain_median,
            f.difference.shape.name(),
            f.difference.spread_rate_limit,
            f.difference.spread_first_order,
            f.difference.accel_median_mps2,
            f.difference.accel_p90_mps2,
            f.difference.gain_median,
            f.saturated_steps,
        ));
    }
    s.push_str("\n(The two figures after a shape are the log-spreads a rate limit and a first-order lag leave; the smaller wins.)\n\n");
    for (name, _, found) in fits {
        for f in found.iter().filter(|f| !f.sound) {
            s.push_str(&format!(
                "- **{name}: `{}` does not hold**: {}.\n",
                f.parameter, f.text
            ));
        }
    }
    s.push_str("\nThe linear-graph drive constants (Kt, R, L, friction, traction) stay PLACEHOLDER: the logs have no terminal voltage and unsigned currents, and the wheel response they show is the robot's own closed velocity loop and rate limits.\n");
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(t_s: f64, cmd: (f64, f64), wheels_radps: (f64, f64), step: Option<i64>) -> Row {
        Row {
            t_s,
            cmd,
            wheels_radps,
            yaw_rad: 0.0,
            position_m: (0.0, 0.0),
            pose_index: None,
            step,
        }
    }

    /// Rows at 20 Hz of 1 s at rest, then v = 1 m/s for 6 s, both wheels
    /// reading `enc`'s (time after the command, m/s) values held between
    /// them; and the options for wheel radius `r`.
    fn held_speed_step(r: f64, enc: &[(f64, f64)]) -> (Vec<Row>, PowertrainOptions) {
        let mut rows = Vec::new();
        for k in 0..140 {
            let t = 0.05 * k as f64;
            let rel = t - 1.0;
            let (cmd, step) = if rel < -1e-9 {
                ((0.0, 0.0), None)
            } else {
                ((1.0, 0.0), Some(1))
            };
            let y = enc
                .iter()
                .rev()
                .find(|(te, _)| rel >= te - 1e-9)
                .map_or(0.0, |(_, y)| *y);
            rows.push(row(t, cmd, (y / r, y / r), step));
        }
        let opt = PowertrainOptions {
            wheel_radius_m: r,
            ..PowertrainOptions::default()
        };
        (rows, opt)
    }

    #[test]
    fn a_held_ramp_gives_its_slope_rise_and_dead_time_by_hand() {
        // r = 0.5 m (exact in binary). 1 s at rest, then v = 1 m/s for 6 s.
        // The encoder reads every 0.15 s from 0.05 s after the command:
        // 0, 0, 0.3, 0.6, 0.9, 1.0 m/s at 0.05, 0.2, ..., 0.8 s (a 2 m/s²
        // ramp from 0.2 s). First change at 0.35 s; the update before it
        // (0.20 s) read 0. 10 %: 0.20 + (0.1/0.3)·0.15 = 0.25 s; 90 %:
        // reached at 0.65 s. Rise 0.40 s, slope 0.8·1/0.4 = 2.0 m/s².
        let r = 0.5;
        let enc = [(0.35, 0.3), (0.5, 0.6), (0.65, 0.9), (0.8, 1.0)];
        let (rows, opt) = held_speed_step(r, &enc);
        let f = fit(&rows, &opt);
        assert_eq!(f.steps.len(), 1);
        let s = &f.steps[0].speed;
        assert!(
            (f.encoder_period_s - 0.15).abs() < 1e-9,
            "{}",
            f.encoder_period_s
        );
        assert!((s.dead_time_s.unwrap() - 0.35).abs() < 1e-9, "{s:?}");
        assert!((s.rise_s.unwrap() - 0.40).abs() < 1e-9, "{s:?}");
        assert!((s.slope_mps2.unwrap() - 2.0).abs() < 1e-9, "{s:?}");
        assert_eq!((s.start_mps, s.final_mps, s.gain), (0.0, 1.0, Some(1.0)));
        // No turn commanded or seen: the difference is not timed.
        assert_eq!(f.steps[0].difference.dead_time_s, None);
        assert_eq!(f.steps[0].left.gain, Some(1.0));
        assert_eq!(f.steps[0].right.gain, Some(1.0));
    }

    #[test]
    fn a_wheel_that_wanders_back_into_the_band_later_does_not_slow_the_rise() {
        // The held ramp above, then 3 s later the wheel dips to 0.5 m/s for
        // two samples (a skidding simulated wheel does): those samples are
        // inside 10-90 % but not part of the rise, whose slope stays 2.0.
        let r = 0.5;
        let enc = [
            (0.35, 0.3),
            (0.5, 0.6),
            (0.65, 0.9),
            (0.8, 1.0),
            (3.8, 0.5),
            (3.95, 0.5),
            (4.1, 1.0),
        ];
        let (rows, opt) = held_speed_step(r, &enc);
        let f = fit(&rows, &opt);
        let s = &f.steps[0].speed;
        assert!((s.slope_mps2.unwrap() - 2.0).abs() < 1e-9, "{s:?}");
    }

    #[derive(Clone, Copy)]
    enum Rise {
        Ramp(f64),
        Lag(f64),
    }

    /// The true mode value `dt` s after a step from `y0` to `y1` began to
    /// move.
    fn rise(kind: Rise, y0: f64, y1: f64, dt: f64) -> f64 {
        let dt = dt.max(0.0);
        match kind {
            Rise::Ramp(a) => y0 + (y1 - y0).signum() * (a * dt).min((y1 - y0).abs()),
            Rise::Lag(tau) => y1 + (y0 - y1) * (-dt / tau).exp(),
        }
    }

    /// A DRIVE-like log: 20 Hz rows, 6 s steps, the wheels read by a 7 Hz
    /// encoder (held between reads, quantised to 0.06 rad/s), the common
    /// speed rising as `speed`, the difference as `diff`, clamped at
    /// ±`limit`, both `dead_s` after the command.
    fn drive_log(
        speed: Rise,
        diff: Rise,
        dead_s: f64,
        limit: f64,
        opt: &PowertrainOptions,
    ) -> Vec<Row> {
        let cmds: Vec<(f64, f64)> = (0..24)
            .map(|k| {
                let a = ((k * 37 % 23) as f64 / 11.0) - 1.0; // in [-1, 1]
                let b = ((k * 53 % 19) as f64 / 9.0) - 1.0;
                (0.9 * a, 1.6 * b)
            })
            .collect();
        let (r, track) = (opt.wheel_radius_m, opt.controller_track_m);
        let target = |c: (f64, f64)| (c.0, (c.1 * track).clamp(-limit, limit));
        let truth = |t: f64| -> (f64, f64) {
            let k = (t / 6.0).floor() as i64 - 1; // step k runs [6(k+1), 6(k+2))
            if k < 0 {
                return (0.0, 0.0);
            }
            let k = k.min(cmds.len() as i64 - 1) as usize;
            let prev = if k == 0 {
                (0.0, 0.0)
            } else {
                target(cmds[k - 1])
            };
            let now = target(cmds[k]);
            let dt = t - 6.0 * (k + 1) as f64 - dead_s;
            let c = rise(speed, prev.0, now.0, dt);
            let d = rise(diff, prev.1, now.1, dt);
            (c - 0.5 * d, c + 0.5 * d)
        };
        let q = 0.06;
        let read = |u: f64| (u / r / q).round() * q;
        // About 7 Hz, not a divisor of the 6 s steps, so the read phase varies.
        let enc_period = 0.1437;
        let mut rows = Vec::new();
        let n = ((cmds.len() + 1) * 120) as i64;
        for k in 0..n {
            let t = 0.05 * k as f64;
            let te = ((t - 0.013) / enc_period).floor() * enc_period + 0.013;
            let (ul, ur) = truth(te.max(0.0));
            let step = (k / 120) - 1;
            let (cmd, id) = if step < 0 {
                ((0.0, 0.0), None)
            } else {
                (cmds[step as usize], Some(step + 1))
            };
            rows.push(row(t, cmd, (read(ul), read(ur)), id));
        }
        rows
    }

    #[test]
    fn a_rate_limited_speed_and_a_lagging_difference_are_told_apart_through_7_hz_held_samples() {
        let opt = PowertrainOptions::default();
        let rows = drive_log(Rise::Ramp(2.0), Rise::Lag(0.25), 0.2, 10.0, &opt);
        let f = fit(&rows, &opt);
        assert_eq!(f.steps.len(), 24);
        assert!(
            (f.encoder_period_s - 0.15).abs() < 0.011,
            "{}",
            f.encoder_period_s
        );
        assert_eq!(f.speed.shape, Shape::RateLimit, "{:?}", f.speed);
        assert_eq!(f.difference.shape, Shape::FirstOrder, "{:?}", f.difference);
        // The held samples bias a slope by under a sample's share of the rise.
        assert!(
            (f.speed.accel_median_mps2 - 2.0).abs() < 0.2,
            "{:?}",
            f.speed
        );
        assert!(
            (f.difference.tau_median_s - 0.25).abs() < 0.05,
            "{:?}",
            f.difference
        );
        // Dead time: the true 0.2 s plus up to one encoder period and a row.
        let (lo, _, hi) = f.dead_time_s.unwrap();
        // (a change shows at the first row after the read that saw it).
        assert!((0.2 - 1e-9..=0.2 + 0.05 + 0.015).contains(&lo), "{lo}");
        assert!(hi <= 0.2 + 0.1437 + 0.05 + 1e-9, "{hi}");
        assert!(
            (f.speed.gain_median - 1.0).abs() < 0.02
                && (f.difference.gain_median - 1.0).abs() < 0.02
        );
        assert_eq!(f.saturated_steps, 0);
    }

    #[test]
    fn steps_whose_wheel_difference_saturates_are_kept_out_of_the_gains() {
        let opt = PowertrainOptions::default();
        let rows = drive_log(Rise::Lag(0.1), Rise::Ramp(1.0), 0.15, 0.5, &opt);
        let f = fit(&rows, &opt);
        assert!(
            (f.difference_limit_mps - 0.5).abs() < 0.01,
            "{}",
            f.difference_limit_mps
        );
        let saturated = f.steps.iter().filter(|s| s.saturated).count();
        assert_eq!(saturated, f.saturated_steps);
        assert!(saturated >= 5, "{saturated}");
        for s in &f.steps {
            let over = s.difference.commanded_mps.abs() > 0.5 / 0.9 + 0.01;
            let under = s.difference.commanded_mps.abs() < 0.5 - 0.01;
            assert!(s.saturated || !over, "{s:?}");
            assert!(!s.saturated || !under, "{s:?}");
            if s.saturated {
                assert!(
                    s.difference.gain.is_none() && s.speed.gain.is_none() && s.left.gain.is_none()
                );
            } else {
                assert!(s.difference.gain.is_some() || s.difference.commanded_mps.abs() < 0.1);
            }
        }
        // Unsaturated, the gains are 1 to the encoder's 0.06 rad/s.
        assert!(
            (f.difference.gain_median - 1.0).abs() < 0.03,
            "{:?}",
            f.difference
        );
        assert!((f.side_gain.0 - 1.0).abs() < 0.03 && (f.side_gain.1 - 1.0).abs() < 0.03);
        assert_eq!(f.difference.shape, Shape::RateLimit);
        assert!(
            (f.difference.accel_median_mps2 - 1.0).abs() < 0.1,
            "{:?}",
            f.difference
        );
    }

    #[test]
    fn a_slow_turn_brake_and_a_long_dead_time_are_findings_and_written_only_when_asked() {
        let opt = PowertrainOptions::default();
        // A 0.4 s dead time: more than a row and an encoder period past 0.05 s.
        let rows = drive_log(Rise::Ramp(2.0), Rise::Ramp(1.0), 0.4, 10.0, &opt);
        let f = fit(&rows, &opt);
        let p = rollguard_core::presets::husky();
        let found = findings(&f, &p, 1.0, 0.05);
        let get = |k: &str| found.iter().find(|x| x.parameter == k).unwrap();
        // 2 m/s² < the Husky's 3; brakes at 2 > the guaranteed 1.5.
        assert!(get("accel_max_mps2").sound && get("brake_decel_mps2").sound);
        // The difference brakes at ~1 m/s², 1 rad/s² through beta 1 m: below the guaranteed 3.
        let yb = get("yaw_brake_decel_radps2");
        assert!(!yb.sound && (yb.measured - 1.0).abs() < 0.15, "{yb:?}");
        let lat = get("monitor.latency_s");
        assert!(!lat.sound && lat.measured > 0.15, "{lat:?}");
        let base = "[limits]\nyaw_brake_decel_radps2 = 3.0 # guaranteed\n[drive]\narmature_resistance_ohm = 0.5 # PLACEHOLDER\n";
        let kept = annotate_platform_text(base, &[("test".into(), f.clone())], &found, false);
        assert!(
            kept.contains("yaw_brake_decel_radps2 = 3.0 # guaranteed"),
            "{kept}"
        );
        assert!(kept.contains("DOES NOT HOLD"), "{kept}");
        assert!(kept.contains("# [LOGS] armature_resistance_ohm stays PLACEHOLDER: needs the motor terminal voltage"), "{kept}");
        let written = annotate_platform_text(base, &[("test".into(), f.clone())], &found, true);
        let line = written
            .lines()
            .find(|l| l.starts_with("yaw_brake_decel_radps2"))
            .unwrap();
        assert!(
            line.starts_with(&format!("yaw_brake_decel_radps2 = {:.4}", yb.measured)),
            "{line}"
        );
        assert!(line.contains("guaranteed"), "{line}");
    }
}
