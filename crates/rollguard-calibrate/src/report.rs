//! The calibration report (markdown + SVG): the paper's evidence on the
//! user's data — Table 2 (measured vs estimated mean turn rate per step),
//! Table 3 (MSE and maximum point-wise difference per step), Figure 2
//! (estimated and measured turn rate over time), the fitted Eq. 11 curve over
//! the per-step maxima, and the held-out coverage; and the `--check` report
//! of a fixed platform file on logs.

use std::fmt::Write as _;

use rollguard_plot::{okabe_ito, Axis, Figure, LineStyle, Mark, Panel, PlotError};

use rollguard_core::Platform;

use crate::check::CheckScore;
use crate::pipeline::Calibration;

/// Figure 2: measured, model and Eq. 1 turn rate over time for step `k`.
pub fn turn_rate_svg(c: &Calibration, k: usize) -> Result<String, PlotError> {
    let Some(s) = c.series.get(k) else {
        return Err(PlotError::Empty {
            panels: 0,
            columns: 1,
        });
    };
    let model = c.model_w.get(k).copied().unwrap_or(0.0);
    let eq1: Vec<f64> = s.du_mps.iter().map(|d| d / c.beta_m).collect();
    let (lo, hi) = s
        .w_measured
        .iter()
        .chain(&eq1)
        .chain(std::iter::once(&model))
        .copied()
        .filter(|x| x.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(x), b.max(x))
        });
    let pad = 0.1 * (hi - lo).max(0.1);
    let t_end = s.t_s.last().copied().unwrap_or(1.0);
    let t0 = s.t_s.first().copied().unwrap_or(0.0);
    let mut p = Panel::new(
        &format!(
            "step {}: command ({:.2} m/s, {:.2} rad/s)",
            s.label(),
            s.cmd.0,
            s.cmd.1
        ),
        Axis::new("time in step, s", t0, t_end.max(t0 + 0.1)),
        Axis::new("turn rate, rad/s", lo - pad, hi + pad),
    );
    let line =
        |ys: &[f64]| -> Vec<(f64, f64)> { s.t_s.iter().copied().zip(ys.iter().copied()).collect() };
    p.line(
        "measured (ground truth)",
        LineStyle::solid(okabe_ito::BLACK),
        &line(&s.w_measured),
    )
    .line(
        "Eq. 1 on the measured wheel speeds",
        LineStyle::solid(okabe_ito::BLUE),
        &line(&eq1),
    )
    .line(
        "the monitor's model of the command",
        LineStyle::dashed(okabe_ito::VERMILION),
        &line(&vec![model; s.t_s.len()]),
    );
    let mut f = Figure::new(1, (660, 340));
    f.push(p);
    f.to_svg()
}

/// The turn-rate envelope (Eq. 11's first quadratic) over the per-step
/// error statistics.
pub fn envelope_svg(c: &Calibration, w_max: f64) -> Result<String, PlotError> {
    envelope_plot(
        &c.envelope,
        w_max,
        "turn-rate error bound (Eq. 11 form) over per-step errors",
        "|commanded turn rate|, rad/s",
        "|error|, rad/s",
    )
}

/// The forward-speed envelope (Eq. 11's second quadratic).
pub fn speed_envelope_svg(c: &Calibration, v_max: f64) -> Result<String, PlotError> {
    envelope_plot(
        &c.speed_envelope,
        v_max,
        "speed error bound (Eq. 11 form) over per-step errors",
        "|commanded speed|, m/s",
        "|error|, m/s",
    )
}

fn envelope_plot(
    env: &crate::fit::Envelope,
    x_max: f64,
    title: &str,
    xlabel: &str,
    ylabel: &str,
) -> Result<String, PlotError> {
    let e = env.coefficients;
    let f = |x: f64| (e[0] * x * x + e[1] * x + e[2]).max(0.0);
    let ymax = env
        .points
        .iter()
        .map(|p| p.1)
        .chain((0..=20).map(|i| f(x_max * i as f64 / 20.0)))
        .filter(|y| y.is_finite())
        .fold(0.0, f64::max)
        * 1.1;
    let mut p = Panel::new(
        title,
        Axis::new(xlabel, 0.0, x_max),
        Axis::new(ylabel, 0.0, ymax.max(1e-3)),
    );
    let curve: Vec<(f64, f64)> = (0..=50)
        .map(|i| x_max * i as f64 / 50.0)
        .map(|x| (x, f(x)))
        .collect();
    p.line(
        "fitted bound",
        LineStyle::solid(okabe_ito::VERMILION),
        &curve,
    )
    .points(
        "per-step error statistic",
        okabe_ito::BLACK,
        Mark::Square,
        &env.points,
    );
    let mut fig = Figure::new(1, (660, 340));
    fig.push(p);
    fig.to_svg()
}

/// The markdown report; `figures` names the SVG files written beside it.
pub fn markdown(c: &Calibration, source: &str, figures: &[(String, String)]) -> String {
    let mut m = String::new();
    let _ = writeln!(m, "# Calibration report\n\nLogs: {source}\n");
    let _ = writeln!(m, "## Fit\n");
    if let Some((b, rms, r2)) = c.beta_in_place {
        let _ = writeln!(
            m,
            "- β from in-place steps: {b:.4} m (RMS {rms:.4} rad/s, R² {r2:.3})"
        );
    }
    if let Some((b, rms, r2)) = c.beta_all {
        let _ = writeln!(
            m,
            "- β from all turning steps: {b:.4} m (RMS {rms:.4} rad/s, R² {r2:.3})"
        );
    }
    let _ = writeln!(
        m,
        "- β used: {:.4} m{}",
        c.beta_m,
        if c.beta_fitted {
            ""
        } else {
            " (base platform's: no plausible fit)"
        }
    );
    if let Some(k) = c.controller_track_multiplier {
        let _ = writeln!(m, "- controller track multiplier: {k:.4}");
    }
    let e = c.envelope.coefficients;
    let _ = writeln!(
        m,
        "- turn-rate error bound: {:.5}·ω² + {:.5}·|ω| + {:.5} rad/s",
        e[0], e[1], e[2]
    );
    let _ = writeln!(
        m,
        "- held-out coverage (fit on even steps, test on odd, and back): {:.4}\n",
        c.heldout_coverage
    );
    let _ = writeln!(
        m,
        "| predictor of the turn rate | RMS, rad/s | max, rad/s |\n|---|---|---|"
    );
    for (name, s) in [
        ("the command", c.command),
        ("Eq. 1 on measured wheel speeds", c.kinematic),
        ("the monitor's model from the command", c.model),
    ] {
        let _ = writeln!(m, "| {name} | {:.4} | {:.4} |", s.rms_radps, s.max_radps);
    }
    let sv = c.speed_envelope.coefficients;
    if c.speed_envelope.points.is_empty() {
        let _ = writeln!(
            m,
            "\n- speed error bound: not fitted — the ground truth has no positions (the IMU gyro gives the turn rate only); the fitted file keeps the base speed bounds\n"
        );
    } else {
        let _ = writeln!(
            m,
            "\n- speed error bound: {:.5}·v² + {:.5}·|v| + {:.5} m/s, held-out coverage {:.4}{}\n",
            sv[0],
            sv[1],
            sv[2],
            c.speed_heldout_coverage,
            if c.speed_envelope_used {
                ""
            } else {
                " — **not used**: it reaches the top speed, so the ground truth does not resolve speed (the fitted file keeps the base speed bounds)"
            }
        );
    }
    let _ = writeln!(
        m,
        "| predictor of the forward speed | RMS, m/s | max, m/s |\n|---|---|---|"
    );
    for (name, s) in [
        ("the command", c.speed_command),
        ("the monitor's model from the command", c.speed_model),
    ] {
        let _ = writeln!(m, "| {name} | {:.4} | {:.4} |", s.rms_mps, s.max_mps);
    }
    let _ = writeln!(m, "\n## Table 2 — mean turn rate per step\n\nA step the log interrupts with idle rows is shown as its parts (`10`, `10b`).\n\n| step | v_c, m/s | ω_c, rad/s | measured | model | Eq. 1 |\n|---|---|---|---|---|---|");
    for s in &c.steps {
        let _ = writeln!(
            m,
            "| {} | {:.3} | {:.3} | {:.4} | {:.4} | {:.4} |",
            s.label, s.cmd.0, s.cmd.1, s.mean_measured, s.mean_model, s.mean_kinematic
        );
    }
    let _ = writeln!(m, "\n## Table 3 — model error per step\n\n| step | MSE, (rad/s)² | max point-wise, rad/s | measured v, m/s | model v, m/s | max point-wise, m/s |\n|---|---|---|---|---|---|");
    for s in &c.steps {
        let _ = writeln!(
            m,
            "| {} | {:.5} | {:.4} | {:.3} | {:.3} | {:.4} |",
            s.label, s.mse_model, s.max_model, s.mean_v_measured, s.v_model, s.max_v_model
        );
    }
    let _ = writeln!(m, "\n## Figures\n");
    for (file, caption) in figures {
        let _ = writeln!(m, "![{caption}]({file})\n\n{caption}\n");
    }
    m
}

/// The `--check` plot: each step's largest error over |ω_c| (squares
/// inside its bound, crosses outside) and the file's turn-rate bound at
/// v = 0 and at the top speed (the bound also grows with |v_c|).
pub fn check_svg(score: &CheckScore, platform: &Platform, what: &str) -> Result<String, PlotError> {
    let eb = platform.error_bounds;
    let (v_max, w_max) = (platform.limits.v_max_mps, platform.limits.w_max_radps);
    let x_max = score
        .steps
        .iter()
        .map(|s| s.cmd.1.abs())
        .filter(|x| x.is_finite())
        .fold(w_max, f64::max);
    let ymax = score
        .steps
        .iter()
        .map(|s| s.max_error_radps.max(s.bound_radps))
        .chain([eb.turn_rate_radps(v_max, x_max)])
        .filter(|y| y.is_finite())
        .fold(0.0, f64::max)
        * 1.1;
    let mut p = Panel::new(
        &format!("the file's turn-rate bound against each step's largest error ({what})"),
        Axis::new("|commanded turn rate|, rad/s", 0.0, x_max),
        Axis::new("|error|, rad/s", 0.0, ymax.max(1e-3)),
    );
    for (v, label, style) in [
        (
            0.0,
            "bound at v = 0".to_string(),
            LineStyle::solid(okabe_ito::BLUE),
        ),
        (
            v_max,
            format!("bound at v_max = {} m/s", short(v_max)),
            LineStyle::dashed(okabe_ito::REDDISH_PURPLE),
        ),
    ] {
        let curve: Vec<(f64, f64)> = (0..=50)
            .map(|i| x_max * i as f64 / 50.0)
            .map(|x| (x, eb.turn_rate_radps(v, x)))
            .collect();
        p.line(&label, style, &curve);
    }
    let at = |s: &crate::check::StepCheck| (s.cmd.1.abs(), s.max_error_radps.min(ymax));
    let (outside, inside): (Vec<_>, Vec<_>) = score.steps.iter().partition(|s| s.inside < s.points);
    let inside: Vec<(f64, f64)> = inside.into_iter().map(at).collect();
    let outside: Vec<(f64, f64)> = outside.into_iter().map(at).collect();
    if !inside.is_empty() {
        p.points(
            "step inside its bound",
            okabe_ito::BLACK,
            Mark::Square,
            &inside,
        );
    }
    if !outside.is_empty() {
        p.points(
            "step with points outside",
            okabe_ito::VERMILION,
            Mark::Cross,
            &outside,
        );
    }
    let mut fig = Figure::new(1, (660, 360));
    fig.push(p);
    fig.to_svg()
}

/// A number written short: at most three decimals, no trailing zeros.
fn short(x: f64) -> String {
    let s = format!("{x:.3}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// The `--check` report: the file's model and bound, per-log and overall
/// scores, and the per-step verdicts. `logs` holds each log's name, score
/// and, for a log not scored, why.
pub fn check_markdown(
    platform_name: &str,
    platform: &Platform,
    logs: &[(&str, &CheckScore, Option<String>)],
    overall: &CheckScore,
    figure: &str,
) -> String {
    let mut m = String::new();
    let eb = platform.error_bounds;
    let (a, b) = (eb.turn_rate_vs_w, eb.turn_rate_vs_v);
    let _ = writeln!(
        m,
        "# Check of a platform file on logs\n\nPlatform: {platform_name}, scored as written (nothing refitted): β {:.4} m, controller track multiplier {:.4}, turn-rate bound {:.5}·ω² + {:.5}·|ω| + {:.5} + {:.5}·v² + {:.5}·|v| + {:.5} rad/s.\n",
        platform.kinematics.beta_m,
        platform.kinematics.controller_track_multiplier,
        a.c2, a.c1, a.c0, b.c2, b.c1, b.c0
    );
    let _ = writeln!(m, "## Scores\n\nPoint coverage: points with |ω_meas − ω_model| ≤ the bound at the step's command. Step coverage: steps with every point inside. Worst ratio: the largest error over its bound (the factor on the bound that contains every point). RMS against the truth, rad/s. Mean bound: the bound's mean half-width over the points, rad/s.\n\n| log | steps | points | point coverage | step coverage | worst ratio (step) | RMS command | RMS Eq. 1 | RMS model | mean bound |\n|---|---|---|---|---|---|---|---|---|---|");
    let line = |m: &mut String, name: &str, c: &CheckScore| {
        let _ = writeln!(
            m,
            "| {name} | {} | {} | {:.4} | {:.4} | {:.3} ({}) | {:.4} | {:.4} | {:.4} | {:.4} |",
            c.steps.len(),
            c.points,
            c.point_coverage,
            c.step_coverage,
            c.worst_step_ratio,
            c.worst_step.as_deref().unwrap_or("–"),
            c.command.rms_radps,
            c.kinematic.rms_radps,
            c.model.rms_radps,
            c.mean_bound_radps
        );
    };
    for (name, c, why) in logs {
        match why {
            None => line(&mut m, name, c),
            Some(w) => {
                let _ = writeln!(m, "| {name} | {w} | | | | | | | | |");
            }
        }
    }
    line(&mut m, "**overall**", overall);
    let _ = writeln!(
        m,
        "\n![the bound against each step's largest error]({figure})\n"
    );
    for (name, c, why) in logs {
        if why.is_some() {
            continue;
        }
        let _ = writeln!(m, "## Steps of {name}\n\n| step | v_c, m/s | ω_c, rad/s | bound, rad/s | max error, rad/s | ratio | points inside |\n|---|---|---|---|---|---|---|");
        for s in &c.steps {
            let _ = writeln!(
                m,
                "| {} | {:.3} | {:.3} | {:.4} | {:.4} | {:.3} | {}/{} |",
                s.label,
                s.cmd.0,
                s.cmd.1,
                s.bound_radps,
                s.max_error_radps,
                s.ratio(),
                s.inside,
                s.points
            );
        }
        let _ = writeln!(m);
    }
    m
}
