//! Campaign outputs: the JSON summary, a CSV row per run, and SVG plots
//! (rollovers per turn rate and speed by mode, as the paper's Figure 4; an
//! overhead trajectory, as Figure 5; the index and tilt over time with the
//! monitor's interventions marked).

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use serde_json::{json, Value};

use crate::breakdown::GroupFigures;
use crate::campaign::{lower_bound_95, progress_kept, upper_bound_95, CampaignResult, ModeSummary};
use crate::scenario::Scenario;
use crate::trial::{MonitorChoice, TrialResult};
use crate::vehicle::RollDirection;
use rollguard_plot::{
    okabe_ito, Axis, Colour, Figure, LineStyle, Mark, Panel, PlotError, GREY, INTERVENTION,
    INTERVENTION_OPACITY,
};

fn opt(x: Option<f64>) -> Value {
    x.map_or(Value::Null, num)
}

/// A tally by reason as `{code: ticks}`, the reasons that occurred only.
pub(crate) fn by_reason(tally: &[u64; rollguard_core::REASON_KINDS]) -> Value {
    let m: serde_json::Map<String, Value> = rollguard_core::Reason::CODES
        .iter()
        .zip(tally)
        .filter(|(_, &n)| n > 0)
        .map(|(c, &n)| (c.to_string(), json!(n)))
        .collect();
    Value::Object(m)
}

fn num(x: f64) -> Value {
    if x.is_finite() {
        json!(x)
    } else {
        Value::Null
    }
}

/// Rollovers per key (e.g. commanded turn rate), per mode.
pub fn rollovers_by(
    scenario: &Scenario,
    result: &CampaignResult,
    key: impl Fn(usize) -> Option<String>,
) -> BTreeMap<String, BTreeMap<&'static str, usize>> {
    let _ = scenario;
    crate::breakdown::figures_by(result, key)
        .into_iter()
        .map(|(k, per_mode)| {
            let rolled = per_mode
                .into_iter()
                .map(|(m, g)| (m, g.rollovers))
                .collect();
            (k, rolled)
        })
        .collect()
}

fn by_w(s: &Scenario) -> impl Fn(usize) -> Option<String> + '_ {
    |t| {
        s.trial_by_index(t)?
            .command
            .map(|c| format!("{:.2}", c.w_radps))
    }
}
fn by_v(s: &Scenario) -> impl Fn(usize) -> Option<String> + '_ {
    |t| {
        s.trial_by_index(t)?
            .command
            .map(|c| format!("{:.2}", c.v_mps))
    }
}
/// Names a trial by its 10° slope band (`20-30`).
pub fn by_slope(s: &Scenario) -> impl Fn(usize) -> Option<String> + '_ {
    |t| {
        let d = s.trial_by_index(t)?.physics.slope_rad.to_degrees();
        let lo = (d / 10.0).floor() * 10.0;
        Some(format!("{lo:02.0}-{:02.0}", lo + 10.0))
    }
}
/// Names a trial by its platform (the `[[platform]]` label).
pub fn by_platform(s: &Scenario) -> impl Fn(usize) -> Option<String> + '_ {
    |t| Some(s.trial_by_index(t)?.platform_name.clone())
}

/// Groups of trials as `summary.json`'s `by_platform`, `by_slope_deg` and
/// `by_told_grip` hold them: per group, per mode, the group's figures.
pub fn groups_json(by: BTreeMap<String, BTreeMap<&'static str, GroupFigures>>) -> Value {
    let g: serde_json::Map<String, Value> = by
        .into_iter()
        .map(|(k, per_mode)| {
            let per_mode: serde_json::Map<String, Value> = per_mode
                .into_iter()
                .map(|(m, g)| {
                    (
                        m.to_string(),
                        json!({
                            "runs": g.runs,
                            "rollovers": g.rollovers,
                            "rollover_rate_upper_95": num(g.rollover_rate_upper_95),
                            "intervention_fraction": num(g.intervention_fraction),
                            "distance_kept": opt(g.distance_kept),
                            "waypoints_kept": opt(g.waypoints_kept),
                            "intervening_ticks_by_reason": by_reason(&g.intervening_by_reason),
                        }),
                    )
                })
                .collect();
            (k, Value::Object(per_mode))
        })
        .collect();
    Value::Object(g)
}

/// The JSON summary.
pub fn summary_json(
    scenario: &Scenario,
    result: &CampaignResult,
    summaries: &[ModeSummary],
) -> Value {
    let constant = scenario.trials.iter().all(|t| t.command.is_some());
    let modes: serde_json::Map<String, Value> = summaries
        .iter()
        .map(|m| {
            (
                m.mode.as_str().to_string(),
                json!({
                    "runs": m.runs,
                    "rollovers": m.rollovers,
                    "rollovers_toward_right": m.rollovers_right,
                    "pitch_overs": m.pitch_overs,
                    "side_rollovers": m.rollovers - m.pitch_overs,
                    "rollover_rate_upper_95": num(m.rollover_rate_upper_95),
                    "max_tilt_deg": num(m.max_tilt_deg),
                    "mean_distance_m": num(m.mean_distance_m),
                    "intervention_fraction": num(m.intervention_fraction),
                    "wheel_liftoff_s": num(m.liftoff_s),
                    "sim_time_s": num(m.sim_time_s),
                    "cpu_s": num(m.cpu_s),
                    "real_time_factor_per_core": num(m.sim_time_s / m.cpu_s.max(1e-9)),
                    "waypoints_reached": m.waypoints.0,
                    "waypoints_total": m.waypoints.1,
                    "progress_vs_off": m.relative_progress.map(num).unwrap_or(Value::Null),
                    "waypoints_vs_off": m.relative_waypoints.map(num).unwrap_or(Value::Null),
                    "intervening_ticks": m.intervening_ticks,
                    "intervening_ticks_by_reason": by_reason(&m.intervening_by_reason),
                    "intervention_onsets": m.intervention_onsets,
                    "onsets_stopped": m.onsets_stopped,
                    "mean_time_to_stop_s": m.mean_time_to_stop_s.map(num).unwrap_or(Value::Null),
                    "max_time_to_stop_s": m.max_time_to_stop_s.map(num).unwrap_or(Value::Null),
                    "onsets_scored": m.scores.map(|c| json!(c.scored)).unwrap_or(Value::Null),
                    "onsets_needed": m.scores.map(|c| json!(c.needed)).unwrap_or(Value::Null),
                    "onsets_close": m.scores.map(|c| json!(c.close)).unwrap_or(Value::Null),
                    "needed_fraction": opt(m.scores.and_then(|c| c.needed_fraction())),
                    "needed_fraction_lower_95": opt(m.scores.map(|c| lower_bound_95(c.needed, c.scored))),
                    "needed_fraction_upper_95": opt(m.scores.map(|c| upper_bound_95(c.needed, c.scored))),
                    "close_fraction": opt(m.scores.and_then(|c| c.close_fraction())),
                    "close_fraction_lower_95": opt(m.scores.map(|c| lower_bound_95(c.close, c.scored))),
                    "close_fraction_upper_95": opt(m.scores.map(|c| upper_bound_95(c.close, c.scored))),
                    "needless_onsets_per_min": opt(m.scores.map(|c| c.needless_per_min)),
                    "counterfactual_sim_time_s": opt(m.scores.map(|c| c.branch_sim_time_s)),
                }),
            )
        })
        .collect();
    let table = |f: &dyn Fn(usize) -> Option<String>| json!(rollovers_by(scenario, result, f));
    let groups =
        |f: &dyn Fn(usize) -> Option<String>| groups_json(crate::breakdown::figures_by(result, f));
    let sim_s: f64 = summaries.iter().map(|m| m.sim_time_s).sum();
    let cpu_s: f64 = summaries.iter().map(|m| m.cpu_s).sum();
    json!({
        "scenario": scenario.name,
        "seed": scenario.seed,
        "trials": scenario.trials.len(),
        "modes": modes,
        "rollovers_by_turn_rate": if constant { table(&by_w(scenario)) } else { Value::Null },
        "rollovers_by_speed": if constant { table(&by_v(scenario)) } else { Value::Null },
        "rollovers_by_slope_deg": table(&by_slope(scenario)),
        "rollovers_by_platform": table(&by_platform(scenario)),
        "by_platform": groups(&by_platform(scenario)),
        "by_slope_deg": groups(&by_slope(scenario)),
        "by_told_grip": groups(&crate::breakdown::by_told_grip(scenario)),
        "timing": {
            "wall_s": num(result.wall_s),
            "jobs": result.jobs,
            "sim_time_s": num(sim_s),
            "cpu_s": num(cpu_s),
            "real_time_factor_per_core": num(sim_s / cpu_s.max(1e-9)),
            "real_time_factor_wall": num(sim_s / result.wall_s.max(1e-9)),
        },
        "settings": {
            "dt_s": scenario.trials.first().map(|t| t.physics.dt_s),
            "solver_iterations": scenario.trials.first().map(|t| t.physics.solver_iterations),
            "pgs_iterations": scenario.trials.first().map(|t| t.physics.pgs_iterations),
            "set_down": scenario.set_down.as_str(),
            "monitor_period_s": scenario.monitor.period_s,
            "rho_max": scenario.monitor.rho_max,
            "tick_s": scenario.tick_s,
            "rollover_tilt_deg": scenario.rollover_tilt_rad.to_degrees(),
            "counterfactual": scenario.score_interventions,
            "counterfactual_horizon_s": scenario.counterfactual.horizon_s,
            "close_tip_fraction": scenario.counterfactual.close_tip_fraction,
        },
    })
}

/// One CSV row per run.
pub fn runs_csv(scenario: &Scenario, result: &CampaignResult) -> String {
    let mut s = String::from("mode,trial,platform,program,cmd_v_mps,cmd_w_radps,slope_deg,friction,start_heading_deg,rolled,roll_time_s,roll_direction,max_tilt_deg,liftoff_s,distance_m,sim_time_s,safeable_s,critical_s,unsafe_s,unknown_s,intervention_fraction,waypoints_reached,waypoints_total,wall_s,intervening_ticks,onsets,onsets_needed,onsets_close,distance_kept,waypoints_kept,waypoint_time_s,waypoint_time_off_s,edge_distance_m,edge_bearing_deg,edge_fold_deg,past_edge_s,outage_start_s,outage_duration_s,outage_inputs\n");
    let off = result.off_results();
    let opt = |x: Option<f64>, digits: usize| x.map_or(String::new(), |v| format!("{v:.digits$}"));
    for r in &result.runs {
        let Some(t) = scenario.trial_by_index(r.trial) else {
            continue;
        };
        let x = &r.result;
        let (cv, cw) = t.command.map_or((String::new(), String::new()), |c| {
            (c.v_mps.to_string(), c.w_radps.to_string())
        });
        let _ = writeln!(
            s,
            "{},{},{},{},{cv},{cw},{:.3},{:.3},{:.1},{},{},{},{:.2},{:.2},{:.3},{:.2},{:.2},{:.2},{:.2},{:.2},{:.4},{},{},{:.3}",
            r.mode.as_str(),
            r.trial,
            t.platform_name,
            t.program.kind(),
            t.physics.slope_rad.to_degrees(),
            t.physics.friction,
            t.start_yaw_rad.to_degrees(),
            x.rolled,
            x.roll_time_s.map_or(String::new(), |v| format!("{v:.2}")),
            x.roll_direction.map_or("", RollDirection::as_str),
            x.max_tilt_deg,
            x.liftoff_s,
            x.distance_m,
            x.sim_time_s,
            x.class_time_s[0],
            x.class_time_s[1],
            x.class_time_s[2],
            x.class_time_s[3],
            x.intervention_fraction,
            x.waypoints.0,
            x.waypoints.1,
            x.wall_s
        );
        // Scores are empty unless the onsets were scored; progress kept is
        // empty for `off` itself and where the campaign did not run `off`.
        let scored = scenario.score_interventions && r.mode != MonitorChoice::Off;
        let count = |f: fn(&crate::trial::Counterfactual) -> bool| {
            if scored {
                x.onsets
                    .iter()
                    .filter(|o| o.counterfactual.as_ref().is_some_and(f))
                    .count()
                    .to_string()
            } else {
                String::new()
            }
        };
        let kept = off
            .get(&r.trial)
            .filter(|_| r.mode != MonitorChoice::Off)
            .map(|o| progress_kept(x, o));
        let _ = s.pop();
        let _ = writeln!(
            s,
            ",{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            x.intervening_ticks,
            x.onsets.len(),
            count(|c| c.rolled),
            count(|c| c.close),
            opt(kept.and_then(|k| k.distance), 4),
            opt(kept.and_then(|k| k.waypoints), 4),
            opt(kept.and_then(|k| k.waypoint_time_s).map(|t| t.0), 2),
            opt(kept.and_then(|k| k.waypoint_time_s).map(|t| t.1), 2),
            opt(t.physics.edge.map(|e| e.distance_m), 3),
            opt(t.physics.edge.map(|e| e.bearing_rad.to_degrees()), 1),
            opt(t.physics.edge.map(|e| e.fold_rad.to_degrees()), 2),
            opt(t.physics.edge.map(|_| x.past_edge_s), 2),
            opt(t.outage.map(|o| o.start_s), 3),
            opt(t.outage.map(|o| o.duration_s), 3),
            t.outage.map_or("", |o| o.inputs.as_str()),
        );
    }
    s
}

/// The colour of a monitor mode in every campaign figure.
pub fn mode_colour(m: MonitorChoice) -> Colour {
    match m {
        MonitorChoice::Off => okabe_ito::BLACK,
        MonitorChoice::Paper => okabe_ito::ORANGE,
        MonitorChoice::Brake => okabe_ito::BLUE,
        MonitorChoice::Limit => okabe_ito::BLUISH_GREEN,
        MonitorChoice::LateralAccel => okabe_ito::VERMILION,
        MonitorChoice::TiltStop => okabe_ito::REDDISH_PURPLE,
        MonitorChoice::Fasm => okabe_ito::SKY_BLUE,
    }
}

/// How a mode's line is drawn: the paper's check, which seldom intervenes,
/// dashed so that the unmonitored line under it still shows.
fn mode_line(m: MonitorChoice) -> LineStyle {
    match m {
        MonitorChoice::Paper => LineStyle::dashed(mode_colour(m)),
        _ => LineStyle::solid(mode_colour(m)),
    }
}

fn bar_chart(
    title: &str,
    xlabel: &str,
    data: &BTreeMap<String, BTreeMap<&'static str, usize>>,
    modes: &[MonitorChoice],
    legend: bool,
) -> Panel {
    let max = data
        .values()
        .flat_map(|m| m.values())
        .copied()
        .max()
        .unwrap_or(0)
        .max(1) as f64;
    let groups = data.len().max(1) as f64;
    let ticks = data
        .keys()
        .enumerate()
        .map(|(i, k)| (i as f64 + 0.5, k.clone()))
        .collect();
    let mut p = Panel::new(
        title,
        Axis::new(xlabel, 0.0, groups).custom(ticks).no_grid(),
        Axis::new("rollovers", 0.0, max * 1.1).integers(),
    );
    let bw = 0.8 / modes.len().max(1) as f64;
    for (mi, m) in modes.iter().enumerate() {
        let bars: Vec<(f64, f64, f64)> = data
            .values()
            .enumerate()
            .map(|(gi, counts)| {
                let n = counts.get(m.as_str()).copied().unwrap_or(0) as f64;
                let x = gi as f64 + 0.1 + mi as f64 * bw;
                (x, x + bw * 0.9, n)
            })
            .collect();
        p.bars(if legend { m.as_str() } else { "" }, mode_colour(*m), &bars);
    }
    p
}

/// Figure 4: rollovers per commanded turn rate and per speed (or, for
/// random programs, per slope band and per platform), by mode.
pub fn rollovers_svg(
    scenario: &Scenario,
    result: &CampaignResult,
    modes: &[MonitorChoice],
) -> Result<String, PlotError> {
    let mut fig = Figure::new(2, (430, 330));
    let constant = scenario.trials.iter().all(|t| t.command.is_some());
    if constant {
        fig.push(bar_chart(
            "rollovers per commanded turn rate",
            "commanded turn rate, rad/s",
            &rollovers_by(scenario, result, by_w(scenario)),
            modes,
            true,
        ));
        fig.push(bar_chart(
            "rollovers per commanded speed",
            "commanded speed, m/s",
            &rollovers_by(scenario, result, by_v(scenario)),
            modes,
            false,
        ));
    } else {
        fig.push(bar_chart(
            "rollovers per slope band",
            "slope, deg",
            &rollovers_by(scenario, result, by_slope(scenario)),
            modes,
            true,
        ));
        fig.push(bar_chart(
            "rollovers per platform",
            "platform",
            &rollovers_by(scenario, result, by_platform(scenario)),
            modes,
            false,
        ));
    }
    fig.to_svg()
}

/// Figure 5: overhead trajectories of one trial in each mode (x downhill,
/// drawn down the page); each rollover marked once, where it happened.
pub fn trajectory_svg(
    title: &str,
    traces: &[(MonitorChoice, TrialResult)],
) -> Result<String, PlotError> {
    let pts = traces
        .iter()
        .flat_map(|(_, r)| r.trace.iter().map(|p| (p.y_m, p.x_m)))
        .filter(|(a, b)| a.is_finite() && b.is_finite());
    let (mut lo, mut hi) = (
        (f64::INFINITY, f64::INFINITY),
        (f64::NEG_INFINITY, f64::NEG_INFINITY),
    );
    for (a, b) in pts {
        lo = (lo.0.min(a), lo.1.min(b));
        hi = (hi.0.max(a), hi.1.max(b));
    }
    if !lo.0.is_finite() {
        lo = (-1.0, -1.0);
        hi = (1.0, 1.0);
    }
    let span = (hi.0 - lo.0).max(hi.1 - lo.1).max(1.0) * 1.1;
    let (cx, cy) = ((lo.0 + hi.0) / 2.0, (lo.1 + hi.1) / 2.0);
    // Plot x = −y (across the slope, left to right), plot up = −x (uphill):
    // equal spans on a near-square plot area.
    let mut p = Panel::new(
        &format!("{title}: paths from above (downhill is down)"),
        Axis::new(
            "across the slope, m (−y)",
            -(cx + span / 2.0),
            -(cx - span / 2.0),
        ),
        Axis::new(
            "up the slope, m (−x)",
            -(cy + span / 2.0),
            -(cy - span / 2.0),
        ),
    );
    let mut rolled = Vec::new();
    for (m, r) in traces {
        let line: Vec<(f64, f64)> = r.trace.iter().map(|q| (-q.y_m, -q.x_m)).collect();
        p.line(m.as_str(), mode_line(*m), &line);
        if r.rolled {
            rolled.extend(line.last().copied());
        }
    }
    if let Some(start) = traces.iter().find_map(|(_, r)| r.trace.first()) {
        p.points(
            "start",
            okabe_ito::BLACK,
            Mark::Circle,
            &[(-start.y_m, -start.x_m)],
        );
    }
    if !rolled.is_empty() {
        p.points("rolled over", okabe_ito::VERMILION, Mark::Cross, &rolled);
    }
    let mut fig = Figure::new(1, (540, 600));
    fig.push(p);
    fig.to_svg()
}

/// The limits a timeline draws: the monitor's index threshold and the
/// simulator's rollover criterion.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TimelineLimits {
    /// The monitored mode's ρ_max (the index its check holds the
    /// prediction to: `Settings::rho_max`, 1 in paper mode).
    pub rho_max: f64,
    /// Tilt from the slope normal at which a trial counts as rolled, deg.
    pub rollover_tilt_deg: f64,
}

/// The index (monitor's view) and the true tilt over time for one trial,
/// with the monitor's interventions shaded and both limits drawn.
pub fn timeline_svg(
    title: &str,
    monitored: &(MonitorChoice, TrialResult),
    unmonitored: Option<&TrialResult>,
    limits: TimelineLimits,
) -> Result<String, PlotError> {
    let (mode, r) = (monitored.0, &monitored.1);
    let t_end = r
        .trace
        .last()
        .map_or(1.0, |p| p.t_s)
        .max(
            unmonitored
                .and_then(|u| u.trace.last())
                .map_or(0.0, |p| p.t_s),
        )
        .max(0.1);
    let mut shaded = Vec::new();
    for w in r.trace.windows(2) {
        if w[0].action != rollguard_core::Action::Pass {
            match shaded.last_mut() {
                Some((_, b, _)) if *b == w[0].t_s => *b = w[1].t_s,
                _ => shaded.push((w[0].t_s, w[1].t_s, String::new())),
            }
        }
    }
    let index_top = 1.2f64.max(limits.rho_max * 1.2);
    let mut top = Panel::new(
        &format!("{title}: rollover index ({} mode)", mode.as_str()),
        Axis::new("time, s", 0.0, t_end),
        Axis::new("rollover index", 0.0, index_top),
    );
    let now: Vec<(f64, f64)> = r.trace.iter().map(|p| (p.t_s, p.index_now)).collect();
    let peak: Vec<(f64, f64)> = r.trace.iter().map(|p| (p.t_s, p.peak_index)).collect();
    top.bands("intervening", INTERVENTION, INTERVENTION_OPACITY, &shaded)
        .line(
            "peak predicted (proposed command)",
            LineStyle::solid(okabe_ito::ORANGE).width(1),
            &peak,
        )
        .line("index now", LineStyle::solid(okabe_ito::BLUE), &now)
        .hline(
            &format!("ρ_max {} (the monitor's limit)", short(limits.rho_max)),
            LineStyle::dashed(okabe_ito::BLACK).width(1),
            limits.rho_max,
        );
    let mut bottom = Panel::new(
        "true tilt from the slope normal",
        Axis::new("time, s", 0.0, t_end),
        Axis::new("tilt, deg", 0.0, 90.0),
    );
    bottom.bands("", INTERVENTION, INTERVENTION_OPACITY, &shaded);
    if let Some(u) = unmonitored {
        let tilt: Vec<(f64, f64)> = u.trace.iter().map(|p| (p.t_s, p.tilt_deg)).collect();
        bottom.line(
            "unmonitored (off)",
            mode_line(MonitorChoice::Off).width(1),
            &tilt,
        );
    }
    let tilt: Vec<(f64, f64)> = r.trace.iter().map(|p| (p.t_s, p.tilt_deg)).collect();
    bottom
        .line(
            &format!("monitored ({})", mode.as_str()),
            mode_line(mode),
            &tilt,
        )
        .hline(
            &format!("rolled over at {}°", short(limits.rollover_tilt_deg)),
            LineStyle::dashed(GREY).width(1),
            limits.rollover_tilt_deg,
        );
    let mut fig = Figure::new(1, (860, 300));
    fig.push(top).push(bottom);
    fig.to_svg()
}

/// A number written short: at most three decimals, no trailing zeros.
fn short(x: f64) -> String {
    let s = format!("{x:.3}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    s.to_string()
}

/// Writes every output into `dir`.
pub fn write_all(dir: &Path, files: &[(&str, String)]) -> std::io::Result<()> {
    std::fs::create_dir_all(dir)?;
    for (name, text) in files {
        std::fs::write(dir.join(name), text)?;
    }
    Ok(())
}

/// One point of a sweep's trade-off plot: one monitored mode at one swept
/// value.
#[derive(Clone, Debug, PartialEq)]
pub struct SweepPoint {
    /// The mode.
    pub mode: MonitorChoice,
    /// The swept value as written on the plot (`0.7`).
    pub label: String,
    /// Distance kept against `off` (mean per trial where `off` survived),
    /// a fraction; `None` when no such trial exists.
    pub progress: Option<f64>,
    /// Rollovers per run, a fraction.
    pub rollover_rate: f64,
    /// Its one-sided 95 % upper bound (Clopper–Pearson), a fraction.
    pub rollover_rate_upper_95: f64,
}

/// `sweep.svg`: per monitored mode, the rollover rate (marker, with a bar
/// up to its 95 % upper bound) against the progress kept, one point per
/// swept value labelled with the value. Points without a progress (no
/// trial where `off` survived) are left out.
pub fn sweep_svg(key: &str, points: &[SweepPoint]) -> Result<String, PlotError> {
    let shown: Vec<&SweepPoint> = points.iter().filter(|p| p.progress.is_some()).collect();
    let xs = shown.iter().filter_map(|p| p.progress).map(|x| 100.0 * x);
    let (x_lo, x_hi) = xs.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
        (a.min(x), b.max(x))
    });
    // Room on the right for the labels.
    let (x_lo, x_hi) = if x_lo.is_finite() {
        ((x_lo - 5.0).max(0.0), x_hi + 5.0)
    } else {
        (0.0, 100.0)
    };
    let y_hi = shown
        .iter()
        .map(|p| 100.0 * p.rollover_rate_upper_95)
        .fold(1.0_f64, f64::max)
        * 1.15;
    let mut p = Panel::new(
        &format!("rollover rate against progress kept, sweeping {key}"),
        Axis::new("distance kept against off, %", x_lo, x_hi),
        Axis::new("rollovers per run, % (bar: 95 % upper bound)", 0.0, y_hi),
    );
    let mut modes: Vec<MonitorChoice> = Vec::new();
    for s in &shown {
        if !modes.contains(&s.mode) {
            modes.push(s.mode);
        }
    }
    let at = |s: &SweepPoint| {
        (
            100.0 * s.progress.unwrap_or(f64::NAN),
            100.0 * s.rollover_rate,
        )
    };
    // About one label's width and height in data units (the plot area is
    // about 560 × 330 px of the 640 × 440 figure).
    let (label_dx, label_dy) = ((x_hi - x_lo) * 30.0 / 560.0, y_hi * 14.0 / 330.0);
    let mut placed: Vec<(f64, f64)> = Vec::new();
    for m in modes {
        let colour = mode_colour(m);
        let of_mode: Vec<&SweepPoint> = shown.iter().copied().filter(|s| s.mode == m).collect();
        let bounds: Vec<Vec<(f64, f64)>> = of_mode
            .iter()
            .map(|s| {
                let (x, y) = at(s);
                vec![(x, y), (x, 100.0 * s.rollover_rate_upper_95)]
            })
            .collect();
        p.line_segments("", LineStyle::solid(colour).width(1), bounds);
        let pts: Vec<(f64, f64)> = of_mode.iter().map(|s| at(s)).collect();
        p.line("", LineStyle::dashed(colour).width(1), &pts);
        p.points(m.as_str(), colour, Mark::Circle, &pts);
        let mut labels: Vec<(f64, f64, String)> = Vec::new();
        for s in &of_mode {
            let (x, y) = at(s);
            // Points that (nearly) coincide, in this mode or one drawn
            // before, stack their labels upward instead of overwriting.
            let near = placed
                .iter()
                .filter(|(px, py)| (px - x).abs() < label_dx && (py - y).abs() < label_dy)
                .count();
            placed.push((x, y));
            labels.push((x, y + near as f64 * label_dy, s.label.clone()));
        }
        p.labels(colour, &labels);
    }
    let mut fig = Figure::new(1, (640, 440));
    fig.push(p);
    fig.to_svg()
}
