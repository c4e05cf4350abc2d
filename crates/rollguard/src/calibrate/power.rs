//! `rollguard calibrate`'s powertrain section: the wheel step response of
//! every log (a wheels-off-ground log included: its wheels need no ground
//! truth), printed, in `--json`, in `--report` and in `--out`.

use rollguard_calibrate::powertrain::{self, Finding, PowertrainFit, PowertrainOptions};
use serde_json::{json, Value};

use super::ReadLog;
use crate::output::num;

/// One log's powertrain fit and what it says about the platform.
pub(crate) struct LogPower {
    pub name: String,
    pub fit: PowertrainFit,
    pub found: Vec<Finding>,
}

/// Fits every log. The rows' commands are in `platform`'s command space
/// (`--log-track-m` maps them there), so its controller track turns ω into
/// the commanded wheel-speed difference; `beta_m` turns a difference into a
/// turn rate for the yaw braking check; the monitor's default `latency_s`
/// is what the dead time is compared with.
pub(crate) fn fit_logs(
    read: &[ReadLog],
    platform: &rollguard_core::Platform,
    beta_m: f64,
) -> Vec<LogPower> {
    let track_c = platform.geometry.track_m * platform.kinematics.controller_track_multiplier;
    let latency_s = rollguard_core::Settings::default().latency_s;
    read.iter()
        .map(|l| {
            let opt = PowertrainOptions {
                wheel_radius_m: l.wheel_radius_m,
                controller_track_m: track_c,
                ..PowertrainOptions::default()
            };
            let fit = powertrain::fit(&l.rows, &opt);
            let found = powertrain::findings(&fit, platform, beta_m, latency_s);
            LogPower {
                name: l.name.clone(),
                fit,
                found,
            }
        })
        .collect()
}

fn mode_json(m: &powertrain::ModeFit) -> Value {
    json!({
        "shape": m.shape.name(),
        "spread_rate_limit": num(m.spread_rate_limit),
        "spread_first_order": num(m.spread_first_order),
        "timed_steps": m.timed_steps,
        "resolved_steps": m.resolved_steps,
        "accel_median_mps2": num(m.accel_median_mps2),
        "accel_p90_mps2": num(m.accel_p90_mps2),
        "brake_p10_mps2": num(m.brake_p10_mps2),
        "tau_median_s": num(m.tau_median_s),
        "gain_median": num(m.gain_median),
        "gain_steps": m.gain_steps,
    })
}

/// The `powertrain` array of `--json`.
pub(crate) fn json(logs: &[LogPower]) -> Value {
    let opt = |x: Option<f64>| x.map_or(Value::Null, num);
    Value::Array(
        logs.iter()
            .map(|l| {
                let f = &l.fit;
                json!({
                    "log": l.name,
                    "steps": f.steps.len(),
                    "row_period_s": num(f.row_period_s),
                    "encoder_period_s": num(f.encoder_period_s),
                    "dead_time_s": f.dead_time_s.map_or(Value::Null, |(a, b, c)| json!({"min": num(a), "median": num(b), "max": num(c)})),
                    "difference_limit_mps": num(f.difference_limit_mps),
                    "saturated_steps": f.saturated_steps,
                    "speed": mode_json(&f.speed),
                    "difference": mode_json(&f.difference),
                    "side_gain": {"left": num(f.side_gain.0), "right": num(f.side_gain.1)},
                    "findings": l.found.iter().map(|x| json!({
                        "parameter": x.parameter,
                        "assumed": num(x.assumed),
                        "measured": num(x.measured),
                        "unit": x.unit,
                        "holds": x.sound,
                        "text": x.text,
                    })).collect::<Vec<_>>(),
                    "per_step": f.steps.iter().map(|s| json!({
                        "step": s.step,
                        "t_s": num(s.t_s),
                        "cmd": [num(s.cmd.0), num(s.cmd.1)],
                        "saturated": s.saturated,
                        "speed": {"commanded_mps": num(s.speed.commanded_mps), "final_mps": num(s.speed.final_mps), "dead_time_s": opt(s.speed.dead_time_s), "rise_s": opt(s.speed.rise_s), "slope_mps2": opt(s.speed.slope_mps2), "gain": opt(s.speed.gain)},
                        "difference": {"commanded_mps": num(s.difference.commanded_mps), "final_mps": num(s.difference.final_mps), "dead_time_s": opt(s.difference.dead_time_s), "rise_s": opt(s.difference.rise_s), "slope_mps2": opt(s.difference.slope_mps2), "gain": opt(s.difference.gain)},
                        "left": {"commanded_mps": num(s.left.commanded_mps), "final_mps": num(s.left.final_mps), "gain": opt(s.left.gain)},
                        "right": {"commanded_mps": num(s.right.commanded_mps), "final_mps": num(s.right.final_mps), "gain": opt(s.right.gain)},
                    })).collect::<Vec<_>>(),
                })
            })
            .collect(),
    )
}

/// The text output's section.
pub(crate) fn print(logs: &[LogPower]) {
    println!("  POWERTRAIN (wheel step response, m/s at the rim; common speed vs v, wheel-speed difference vs w x T_c):");
    for l in logs {
        let f = &l.fit;
        let dead = f.dead_time_s.map_or("not timed".to_string(), |(a, b, c)| {
            format!("{a:.3} / {b:.3} / {c:.3} s")
        });
        println!(
            "    {}: {} steps; dead time min/median/max {dead} (rows {:.3} s, encoder {:.3} s)",
            l.name,
            f.steps.len(),
            f.row_period_s,
            f.encoder_period_s
        );
        for (what, m) in [("speed", &f.speed), ("difference", &f.difference)] {
            println!(
                "      {what:<10} {} (log-spread {:.2} as a rate limit, {:.2} as a lag), slope median {:.2} / p90 {:.2} m/s^2, braking p10 {:.2} over {} resolved rises, tau {:.3} s, gain {:.3} over {} steps",
                m.shape.name(),
                m.spread_rate_limit,
                m.spread_first_order,
                m.accel_median_mps2,
                m.accel_p90_mps2,
                m.brake_p10_mps2,
                m.resolved_steps,
                m.tau_median_s,
                m.gain_median,
                m.gain_steps
            );
        }
        println!(
            "      wheel gains left {:.3}, right {:.3}; {} steps saturated (difference at the log's {:.3} m/s ceiling) kept out of the gains",
            f.side_gain.0, f.side_gain.1, f.saturated_steps, f.difference_limit_mps
        );
        for x in l.found.iter().filter(|x| !x.sound) {
            println!(
                "      WARNING: `{}` does not hold on this log: {}",
                x.parameter, x.text
            );
        }
    }
    println!("    the linear-graph drive constants stay PLACEHOLDER (no terminal voltage, unsigned currents; the wheels show the robot's own velocity loop)");
}

/// `--out`'s text with the fit written in (see
/// [`powertrain::annotate_platform_text`]); limits are written only when no
/// log was mapped from another controller.
pub(crate) fn annotate(text: &str, logs: &[LogPower], own_controller: bool) -> String {
    let fits: Vec<(String, PowertrainFit)> = logs
        .iter()
        .map(|l| (l.name.clone(), l.fit.clone()))
        .collect();
    let per_log: Vec<Vec<Finding>> = logs.iter().map(|l| l.found.clone()).collect();
    powertrain::annotate_platform_text(text, &fits, &powertrain::worst(&per_log), own_controller)
}

/// The report's section.
pub(crate) fn markdown(logs: &[LogPower]) -> String {
    let fits: Vec<(String, PowertrainFit, Vec<Finding>)> = logs
        .iter()
        .map(|l| (l.name.clone(), l.fit.clone(), l.found.clone()))
        .collect();
    powertrain::markdown(&fits)
}
