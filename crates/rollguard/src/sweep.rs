//! `rollguard campaign --sweep KEY=V1,V2,...`: the campaign at each value of
//! one numeric `[monitor]` setting, `off` run once as the reference for all.

use std::io::IsTerminal;
use std::path::Path;

use anyhow::Result;
use rollguard_core::{IndexForm, ModelKind, Settings};
use rollguard_sim::campaign::{run_items, summarize, upper_bound_95, work_items, CampaignResult};
use rollguard_sim::report::{self, SweepPoint};
use rollguard_sim::scenario::Scenario;
use rollguard_sim::trial::MonitorChoice;
use serde_json::{json, Value};

use crate::outputs::{self, Inputs, Outputs};
use crate::UsageError;

/// Files a sweep writes into `--out`.
pub const OUTPUTS: [&str; 2] = ["summary.json", "sweep.svg"];
/// Files a sweep writes into each value's subfolder.
pub const VALUE_OUTPUTS: [&str; 2] = ["summary.json", "runs.csv"];

/// A parsed `--sweep KEY=V1,V2,...`.
#[derive(Clone, Debug, PartialEq)]
pub struct Sweep {
    /// The `[monitor]` key, as in the file.
    pub key: String,
    /// The values, in the order given, each with its label (the number
    /// written the shortest way that reads back exactly: `0.7`, `12`).
    pub values: Vec<(String, f64)>,
}

impl Sweep {
    /// Parses the option's text; the key is checked later, against the
    /// `[monitor]` table ([`Scenario::parse_with_monitor_number`]).
    pub fn parse(s: &str) -> Result<Self> {
        let bad = |m: String| -> anyhow::Error { UsageError(format!("--sweep: {m}")).into() };
        let Some((key, list)) = s.split_once('=') else {
            return Err(bad(format!(
                "expected KEY=V1,V2,... (a [monitor] key and numbers, e.g. rho_max=0.7,0.8), found `{s}`"
            )));
        };
        let key = key.trim();
        if key.is_empty() {
            return Err(bad(format!(
                "expected a [monitor] key before `=`, found `{s}`"
            )));
        }
        let mut values: Vec<(String, f64)> = Vec::new();
        for part in list.split(',').map(str::trim) {
            let v = part
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| bad(format!("{key}: expected a finite number, found `{part}`")))?;
            // -0 reads as 0: one value, one folder.
            let v = if v == 0.0 { 0.0 } else { v };
            let label = format!("{v}");
            if values.iter().any(|(_, w)| *w == v) {
                return Err(bad(format!("{key}: the value {label} is given twice")));
            }
            values.push((label, v));
        }
        Ok(Self {
            key: key.to_string(),
            values,
        })
    }

    /// The subfolder of `--out` for value `label`: `rho_max=0.7`.
    pub fn folder(&self, label: &str) -> String {
        format!("{}={label}", self.key)
    }
}

/// The monitor settings as JSON, every key as in a `[monitor]` table.
fn settings_json(s: &Settings) -> Value {
    json!({
        "mode": s.mode.as_str(),
        "period_s": s.period_s,
        "latency_s": s.latency_s,
        "rho_max": s.rho_max,
        "index_form": match s.index_form {
            IndexForm::PerSide => "per-side",
            IndexForm::PaperEq7 => "paper-eq7",
        },
        "model": match s.model {
            ModelKind::LinearGraph => "linear-graph",
            ModelKind::RateLimited => "rate-limited",
        },
        "prediction_step_s": s.prediction_step_s,
        "terrain_friction": s.terrain_friction,
        "release_hold_s": s.release_hold_s,
        "limit_stop_hold_s": s.limit_stop_hold_s,
        "limit_release_per_s": s.limit_release_per_s,
        "max_state_age_s": s.max_state_age_s,
        "load_observer_tau_s": s.load_observer_tau_s,
        "limit_search_steps": s.limit_search_steps,
    })
}

/// What the caller already checked and built: the base scenario (with
/// `--trials`, `--counterfactual` applied) and how to apply them again.
pub struct Plan<'a> {
    /// The scenario as given (and cut by `--trials`).
    pub base: &'a Scenario,
    /// Its source name and text.
    pub source: &'a str,
    /// Its text.
    pub text: &'a str,
    /// `--trials`.
    pub trials: Option<usize>,
    /// The modes, in the order given; `off` among them.
    pub modes: &'a [MonitorChoice],
    /// Worker threads.
    pub jobs: usize,
}

/// Runs the sweep and writes its outputs into `out`.
pub fn run(
    plan: &Plan<'_>,
    sweep: &Sweep,
    inputs: &Inputs,
    out: &Path,
    as_json: bool,
) -> Result<()> {
    let base = plan.base;
    if !plan.modes.contains(&MonitorChoice::Off) {
        return Err(UsageError(
            "--sweep: --monitor must include off, the reference every value's progress is kept against"
                .into(),
        )
        .into());
    }
    let monitored: Vec<MonitorChoice> = plan
        .modes
        .iter()
        .copied()
        .filter(|m| *m != MonitorChoice::Off)
        .collect();
    if monitored.is_empty() {
        return Err(UsageError(
            "--sweep: --monitor must include a monitored mode besides off".into(),
        )
        .into());
    }
    // Every value is converted, and every folder checked, before anything runs.
    let mut scenarios = Vec::new();
    for (label, v) in &sweep.values {
        let mut s = Scenario::parse_with_monitor_number(plan.source, plan.text, &sweep.key, *v)
            .map_err(|e| UsageError(e.to_string()))?;
        if let Some(n) = plan.trials {
            s.limit_trials(n);
        }
        s.score_interventions = base.score_interventions;
        s.counterfactual = base.counterfactual;
        scenarios.push((label.clone(), *v, s));
    }
    outputs::prepare_dir(inputs, "--out", out, &OUTPUTS)?;
    for (label, _, _) in &scenarios {
        outputs::prepare_dir(
            inputs,
            "--out",
            &out.join(sweep.folder(label)),
            &VALUE_OUTPUTS,
        )?;
    }

    let per_value = base.trials.len() * monitored.len();
    let total = base.trials.len() + per_value * scenarios.len();
    let tty = std::io::stderr().is_terminal();
    if !tty {
        eprintln!(
            "rollguard campaign: {} — sweeping {} over {} values: {total} runs ({} trials, off once, {} monitored modes per value) on {} jobs",
            base.name,
            sweep.key,
            scenarios.len(),
            base.trials.len(),
            monitored.len(),
            plan.jobs
        );
    }
    let bar = crate::campaign::Progress::new(tty, total);
    let done_before = std::sync::atomic::AtomicUsize::new(0);
    let progress = |done: usize, _: usize| {
        bar.update(
            done_before.load(std::sync::atomic::Ordering::Relaxed) + done,
            total,
        )
    };
    let started = std::time::Instant::now();
    // `off` does not read the monitor's settings, and every value's plan is
    // the same trials: one run of it is every value's reference.
    let off = run_items(
        base,
        &work_items(base, &[MonitorChoice::Off]),
        plan.jobs,
        &progress,
    )?;
    done_before.store(off.runs.len(), std::sync::atomic::Ordering::Relaxed);
    let mut results = Vec::new();
    for (label, v, s) in &scenarios {
        let r = run_items(s, &work_items(s, &monitored), plan.jobs, &progress)?;
        done_before.fetch_add(r.runs.len(), std::sync::atomic::Ordering::Relaxed);
        // Mode by mode in the order given, as a plain campaign lists them.
        let mut runs = Vec::new();
        for m in plan.modes {
            let from = if *m == MonitorChoice::Off { &off } else { &r };
            runs.extend(from.runs.iter().filter(|run| run.mode == *m).cloned());
        }
        let result = CampaignResult {
            runs,
            wall_s: off.wall_s + r.wall_s,
            jobs: r.jobs,
        };
        results.push((label.clone(), *v, s, result));
    }
    bar.finish();
    let wall_s = started.elapsed().as_secs_f64();

    let mut written = Outputs::new(inputs, "--out");
    let mut entries = Vec::new();
    let mut points = Vec::new();
    let mut reference = Value::Null;
    let mut rows = Vec::new();
    for (label, v, s, result) in &results {
        let summaries = summarize(result, plan.modes);
        let summary = report::summary_json(s, result, &summaries);
        let folder = sweep.folder(label);
        let dir = out.join(&folder);
        written.write(
            &dir.join("summary.json"),
            serde_json::to_string_pretty(&summary)? + "\n",
        )?;
        written.write(&dir.join("runs.csv"), report::runs_csv(s, result))?;
        if reference.is_null() {
            reference = summary["modes"]["off"].clone();
        }
        let mut modes = serde_json::Map::new();
        for m in summaries.iter().filter(|m| m.mode != MonitorChoice::Off) {
            let mut figures = summary["modes"][m.mode.as_str()].clone();
            let rate = m.rollovers as f64 / m.runs.max(1) as f64;
            if let Some(obj) = figures.as_object_mut() {
                obj.insert("rollover_rate".into(), json!(rate));
            }
            modes.insert(m.mode.as_str().into(), figures);
            points.push(SweepPoint {
                mode: m.mode,
                label: label.clone(),
                progress: m.relative_progress,
                rollover_rate: rate,
                rollover_rate_upper_95: upper_bound_95(m.rollovers, m.runs),
            });
            rows.push((label.clone(), m.clone()));
        }
        entries.push(json!({
            "key": sweep.key,
            "value": v,
            "label": label,
            "folder": folder,
            "settings": settings_json(&s.monitor),
            "modes": modes,
        }));
    }
    let top = json!({
        "scenario": base.name,
        "sweep_key": sweep.key,
        "trials": base.trials.len(),
        "counterfactual": base.score_interventions,
        "counterfactual_horizon_s": base.score_interventions.then_some(base.counterfactual.horizon_s),
        "off": reference,
        "sweep": entries,
        "timing": { "wall_s": wall_s, "jobs": plan.jobs },
    });
    written.write(
        &out.join("summary.json"),
        serde_json::to_string_pretty(&top)? + "\n",
    )?;
    written.write(
        &out.join("sweep.svg"),
        report::sweep_svg(&sweep.key, &points)?,
    )?;
    written.commit()?;

    if as_json {
        println!("{top}");
        return Ok(());
    }
    println!(
        "rollguard campaign: {} — sweeping {} over {} values, {} trials, off once; {wall_s:.1} s wall",
        base.name,
        sweep.key,
        scenarios.len(),
        base.trials.len()
    );
    let o = &top["off"];
    println!(
        "  off (the reference): {} of {} runs rolled, 95% bound {:.2}%",
        o["rollovers"].as_u64().unwrap_or(0),
        o["runs"].as_u64().unwrap_or(0),
        100.0 * o["rollover_rate_upper_95"].as_f64().unwrap_or(0.0)
    );
    let kw = sweep.key.len().max(5);
    println!(
        "\n  {:>kw$}  mode            runs  rolled  95% bound  progress vs off  waypoints vs off  intervening  needless/min",
        sweep.key
    );
    let pct = |x: Option<f64>| x.map_or("—".to_string(), |p| format!("{:.1}%", 100.0 * p));
    for (label, m) in &rows {
        let needless = if base.score_interventions {
            format!("{:.2}", m.scores.map_or(0.0, |c| c.needless_per_min))
        } else {
            "—".to_string()
        };
        println!(
            "  {label:>kw$}  {:<14} {:>5} {:>7} {:>9.2}% {:>16} {:>17} {:>11.1}% {:>13}",
            m.mode.as_str(),
            m.runs,
            m.rollovers,
            100.0 * upper_bound_95(m.rollovers, m.runs),
            pct(m.relative_progress),
            pct(m.relative_waypoints),
            100.0 * m.intervention_fraction,
            needless
        );
    }
    println!(
        "\n  outputs in {} (each value's runs in its subfolder)",
        out.display()
    );
    Ok(())
}
