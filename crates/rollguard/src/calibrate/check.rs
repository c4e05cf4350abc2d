//! `rollguard calibrate --check PLATFORM LOG...`: scores a platform file as
//! written on logs, fitting nothing.

use std::path::PathBuf;

use anyhow::Result;
use rollguard_calibrate::check::{check, CheckScore};
use rollguard_calibrate::pipeline::{truth_sight, LogSteps, Options, TruthSight};
use serde_json::{json, Value};

use super::{
    check_inputs, cut, read_logs, saturation_json, saturation_note, truth_json, truth_note, PerLog,
};
use crate::output::num;
use crate::outputs::{self, Inputs, Outputs};
use rollguard_calibrate::log::BagTopics;

/// The report's files.
const REPORT_FILES: [&str; 2] = ["report.md", "check.svg"];

fn score_json(c: &CheckScore) -> Value {
    let p = |s: rollguard_calibrate::pipeline::PredictorScore| json!({"rms_radps": num(s.rms_radps), "max_radps": num(s.max_radps)});
    json!({
        "steps": c.steps.len(),
        "points": c.points,
        "point_coverage": num(c.point_coverage),
        "step_coverage": num(c.step_coverage),
        "worst_step_ratio": num(c.worst_step_ratio),
        "worst_step": c.worst_step,
        "bound_scale_for_full_coverage": num(c.bound_scale_for_full_coverage),
        "rms_radps": {
            "command": num(c.command.rms_radps),
            "eq1_wheels": num(c.kinematic.rms_radps),
            "model": num(c.model.rms_radps),
        },
        "command": p(c.command),
        "eq1_wheels": p(c.kinematic),
        "model": p(c.model),
        "mean_bound_radps": num(c.mean_bound_radps),
    })
}

fn row(name: &str, c: &CheckScore) -> String {
    format!(
        "  {:<28} {:>5} {:>6}  {:>7.4} {:>8.4} {:>7.3} {:>6} {:>7.3}  {:>6.3} {:>6.3} {:>6.3}  {:>6.3}",
        name,
        c.steps.len(),
        c.points,
        c.point_coverage,
        c.step_coverage,
        c.worst_step_ratio,
        c.worst_step.as_deref().unwrap_or("-"),
        c.bound_scale_for_full_coverage,
        c.command.rms_radps,
        c.kinematic.rms_radps,
        c.model.rms_radps,
        c.mean_bound_radps
    )
}

fn blind_reason(s: &TruthSight) -> String {
    match s.beta_all {
        Some((b, _, r2)) => format!(
            "its ground truth does not see the robot turn (beta fit {b:.3} m, R² {r2:.3}, over {} turning steps): not scored, not in the overall figures",
            s.turning_steps
        ),
        None => format!(
            "its ground truth does not see the robot turn (no beta fit over {} turning steps): not scored, not in the overall figures",
            s.turning_steps
        ),
    }
}

/// How the logs' commands map onto the platform's controller.
pub(super) struct LogMapping<'a> {
    pub radius: &'a PerLog,
    pub log_track: &'a PerLog,
    pub topics: &'a BagTopics,
    /// Saturate a mapped log's commands at its wheels' plateau.
    pub saturate: bool,
}

/// Runs `--check`.
pub(super) fn run(
    file: &str,
    logs: &[PathBuf],
    mapping: &LogMapping,
    report: Option<PathBuf>,
    as_json: bool,
) -> Result<()> {
    let loaded = rollguard_config::load_platform(file)?;
    let platform = &loaded.platform;
    let mut inputs = Inputs::default();
    check_inputs(logs, &mut inputs)?;
    inputs.add(std::path::Path::new(file));
    if let Some(dir) = &report {
        outputs::prepare_dir(&inputs, "--report", dir, &REPORT_FILES)?;
    }
    let opt = Options::default();
    let read = read_logs(
        logs,
        mapping.radius,
        mapping.log_track,
        mapping.topics,
        platform,
    )?;
    let (cut_logs, saturation): (Vec<LogSteps>, Vec<_>) = read
        .iter()
        .map(|l| cut(l, &opt, platform, mapping.saturate))
        .collect::<Result<Vec<_>>>()?
        .into_iter()
        .unzip();
    let track = platform.geometry.track_m;
    let per_log: Vec<(&LogSteps, TruthSight, CheckScore)> = cut_logs
        .iter()
        .map(|l| (l, truth_sight(&l.steps, track), check(&l.steps, platform)))
        .collect();
    let overall = check(
        per_log
            .iter()
            .filter(|(_, s, _)| s.sees_turn)
            .flat_map(|(l, _, _)| l.steps.iter()),
        platform,
    );
    let eb = platform.error_bounds;
    let q = |q: rollguard_core::Quadratic| [num(q.c2), num(q.c1), num(q.c0)];
    let obj = json!({
        "platform": loaded.name,
        "platform_source": loaded.source,
        "beta_m": num(platform.kinematics.beta_m),
        "controller_track_multiplier": num(platform.kinematics.controller_track_multiplier),
        "turn_rate_vs_w": q(eb.turn_rate_vs_w),
        "turn_rate_vs_v": q(eb.turn_rate_vs_v),
        "logs": per_log.iter().zip(&read).zip(&saturation).map(|(((l, s, c), r), sat)| {
            let mut j = score_json(c);
            j["turn_saturation"] = saturation_json(sat.as_ref());
            j["log"] = json!(l.name);
            j["wheel_radius_m"] = json!(r.wheel_radius_m);
            j["turn_command_scale"] = r.turn_command_scale.map_or(Value::Null, num);
            j["truth_sees_turn"] = json!(s.sees_turn);
            j["truth"] = truth_json(r.truth);
            if !s.sees_turn {
                j["note"] = json!(blind_reason(s));
            }
            j
        }).collect::<Vec<_>>(),
        "overall": score_json(&overall),
    });
    if let Some(dir) = &report {
        let mut written = Outputs::new(&inputs, "--report");
        let named: Vec<(&str, &CheckScore, Option<String>)> = per_log
            .iter()
            .map(|(l, s, c)| (l.name.as_str(), c, (!s.sees_turn).then(|| blind_reason(s))))
            .collect();
        written.write(
            &dir.join("check.svg"),
            rollguard_calibrate::report::check_svg(&overall, platform, "overall")?,
        )?;
        written.write(
            &dir.join("report.md"),
            rollguard_calibrate::report::check_markdown(
                &format!("{} ({})", loaded.name, loaded.source),
                platform,
                &named,
                &overall,
                "check.svg",
            ),
        )?;
        written.commit()?;
    }
    if as_json {
        println!("{obj}");
        return Ok(());
    }
    println!(
        "rollguard calibrate --check {} ({}): beta {:.4} m, multiplier {:.4}, nothing refitted",
        loaded.name,
        loaded.source,
        platform.kinematics.beta_m,
        platform.kinematics.controller_track_multiplier
    );
    println!(
        "  turn-rate bound: {:.5} w² + {:.5} |w| + {:.5}  +  {:.5} v² + {:.5} |v| + {:.5} rad/s",
        eb.turn_rate_vs_w.c2,
        eb.turn_rate_vs_w.c1,
        eb.turn_rate_vs_w.c0,
        eb.turn_rate_vs_v.c2,
        eb.turn_rate_vs_v.c1,
        eb.turn_rate_vs_v.c0
    );
    for r in &read {
        if let Some(note) = truth_note(&r.name, r.truth) {
            println!("{note}");
        }
    }
    for r in read.iter().filter(|r| r.turn_command_scale.is_some()) {
        println!(
            "  {}: logged w x {:.4} (--log-track-m)",
            r.name,
            r.turn_command_scale.unwrap_or(1.0)
        );
    }
    for (r, sat) in read.iter().zip(&saturation) {
        if let Some(sat) = sat {
            println!("{}", saturation_note(&r.name, sat));
        }
    }
    println!(
        "\n  {:<28} {:>5} {:>6}  {:>7} {:>8} {:>7} {:>6} {:>7}  {:>6} {:>6} {:>6}  {:>6}",
        "log",
        "steps",
        "points",
        "pt cov",
        "step cov",
        "worst",
        "(step)",
        "scale",
        "RMS: c",
        "Eq.1",
        "model",
        "bound"
    );
    for (l, s, c) in &per_log {
        let name = std::path::Path::new(&l.name)
            .file_name()
            .map_or(l.name.clone(), |n| n.to_string_lossy().into_owned());
        if s.sees_turn {
            println!("{}", row(&name, c));
        } else {
            println!("  {name:<28} {}", blind_reason(s));
        }
    }
    println!("{}", row("overall", &overall));
    println!(
        "\n  pt cov: points with |w_meas - w_model| <= bound; step cov: steps with every point inside;\n  worst: largest error over its bound (step); scale: the factor on the bound that contains every point;\n  RMS against the truth, rad/s, of the command, Eq. 1 on the wheels (file's beta) and the model; bound: mean, rad/s"
    );
    if let Some(dir) = &report {
        println!("\n  wrote {}", dir.join("report.md").display());
    }
    Ok(())
}
