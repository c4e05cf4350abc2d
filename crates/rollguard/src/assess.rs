//! `rollguard assess`: one monitor decision for a vehicle on a plane.

use std::ffi::OsString;

use anyhow::Result;
use rollguard_core::{Attitude, MeasuredState, Monitor, Twist};
use serde_json::json;

use crate::args;
use crate::output::{decision_json, num};
use crate::settings_args::SettingsArgs;
use crate::UsageError;
use rollguard_config::Num;

const HELP: &str = "\
rollguard assess — evaluate one monitor decision on a plane

USAGE:
    rollguard assess --slope-deg A --heading-deg D --v V --w W [OPTIONS]

REQUIRED:
    --slope-deg A      slope inclination, degrees, in [0, 90]
    --heading-deg D    heading relative to the fall line, degrees
                       (0 = facing downhill, +90 = downhill side on the right)
    --v V              measured forward speed, m/s (REP-103)
    --w W              measured turn rate, rad/s, counter-clockwise positive

OPTIONS:
    --cmd-v V2         proposed speed, m/s (default: --v)
    --cmd-w W2         proposed turn rate, rad/s (default: --w)
    --platform P       built-in name (husky, jackal) or a platform file path [default: husky]
    --mode M           brake | limit | paper [default: limit, or the --config file's];
                       or a baseline policy: lateral-accel | tilt-stop | fasm (one decision
                       with its published defaults, as the campaigns run them)
    --period-s P       decision period, s [default: 0.02; paper 1.0]
    --config FILE      monitor settings file (see config/monitor.example.toml)
    --json             print one JSON object instead of text
    -h, --help         print this help

Exit 0 whatever the verdict; 2 on bad arguments or a bad platform/config file.
";

#[derive(Debug)]
struct Args {
    platform: String,
    slope_deg: f64,
    heading_deg: f64,
    v: f64,
    w: f64,
    cmd_v: Option<f64>,
    cmd_w: Option<f64>,
    settings: SettingsArgs,
    /// `--mode lateral-accel | tilt-stop | fasm`: a baseline policy decides
    /// instead of the monitor.
    baseline: Option<String>,
    json: bool,
}

impl Args {
    /// The measured state and the proposed command the flags describe.
    fn state_and_command(&self) -> (MeasuredState, Twist) {
        let state = MeasuredState {
            twist: Twist::new(self.v, self.w),
            attitude: Attitude::new(self.slope_deg.to_radians(), self.heading_deg.to_radians()),
            stamp_s: 0.0,
        };
        let proposed = Twist::new(self.cmd_v.unwrap_or(self.v), self.cmd_w.unwrap_or(self.w));
        (state, proposed)
    }

    /// The inputs as `--json` echoes them.
    fn input_json(&self, proposed: Twist) -> serde_json::Value {
        json!({
            "slope_deg": num(self.slope_deg), "heading_deg": num(self.heading_deg),
            "v": num(self.v), "w": num(self.w), "cmd_v": num(proposed.v_mps), "cmd_w": num(proposed.w_radps),
        })
    }
}

fn parse(args: Vec<OsString>) -> Result<Option<Args>> {
    let mut p = lexopt::Parser::from_args(args);
    let (mut slope, mut heading, mut v, mut w) = (None, None, None, None);
    let mut out = Args {
        platform: "husky".into(),
        slope_deg: 0.0,
        heading_deg: 0.0,
        v: 0.0,
        w: 0.0,
        cmd_v: None,
        cmd_w: None,
        settings: SettingsArgs::default(),
        baseline: None,
        json: false,
    };
    while let Some(opt) = args::next(&mut p)? {
        if matches!(&opt, args::Opt::Long(n) if n == "mode") {
            let v = args::string(&mut p, "mode")?;
            match crate::settings_args::monitor_mode(&v) {
                Some(m) => out.settings.mode = Some(m),
                None if BASELINES.contains(&v.as_str()) => out.baseline = Some(v),
                None => {
                    return Err(UsageError(format!(
                        "--mode: expected brake, limit, paper, lateral-accel, tilt-stop or fasm, found `{v}`"
                    ))
                    .into())
                }
            }
            continue;
        }
        if out.settings.parse(&opt, &mut p)? {
            continue;
        }
        let name = args::long_name(&opt)?;
        let name = name.as_str();
        match name {
            "slope-deg" => slope = Some(args::number(&mut p, name)?),
            "heading-deg" => heading = Some(args::number(&mut p, name)?),
            "v" => v = Some(args::number(&mut p, name)?),
            "w" => w = Some(args::number(&mut p, name)?),
            "cmd-v" => out.cmd_v = Some(args::number(&mut p, name)?),
            "cmd-w" => out.cmd_w = Some(args::number(&mut p, name)?),
            "platform" => out.platform = args::string(&mut p, name)?,
            "json" => out.json = true,
            "help" => {
                print!("{HELP}");
                return Ok(None);
            }
            _ => return Err(opt.unexpected()),
        }
    }
    let need = |x: Option<f64>, name: &str| {
        x.ok_or_else(|| UsageError(format!("missing required option {name}\n\n{HELP}")))
    };
    out.slope_deg = need(slope, "--slope-deg")?;
    // A non-finite value is a verdict (the fail-safe brake); a finite one
    // outside the plane's range is a mistake, said in the flag's own unit.
    if out.slope_deg.is_finite() && !(0.0..=90.0).contains(&out.slope_deg) {
        return Err(UsageError(format!(
            "--slope-deg must be in [0, 90] degrees, found {}",
            Num(out.slope_deg)
        ))
        .into());
    }
    out.heading_deg = need(heading, "--heading-deg")?;
    out.v = need(v, "--v")?;
    out.w = need(w, "--w")?;
    Ok(Some(out))
}

/// The baseline policies `--mode` also takes (`rollguard_core::baselines`,
/// with their published defaults, as the campaigns run them).
const BASELINES: [&str; 3] = ["lateral-accel", "tilt-stop", "fasm"];

/// One decision of a baseline policy, printed.
fn run_baseline(a: &Args, name: &str) -> Result<()> {
    use rollguard_core::baselines::Baseline;
    let loaded = rollguard_config::load_platform(&a.platform)?;
    let mut policy = match name {
        "lateral-accel" => Baseline::lateral_accel(),
        "tilt-stop" => Baseline::tilt_stop(),
        _ => Baseline::fasm(&loaded.platform),
    };
    let (state, proposed) = a.state_and_command();
    let d = policy.step(&state, proposed);
    if a.json {
        let mut obj = decision_json(&d);
        obj["platform"] = json!(loaded.name);
        obj["mode"] = json!(name);
        obj["input"] = a.input_json(proposed);
        println!("{obj}");
        return Ok(());
    }
    println!(
        "rollguard assess: {} ({}), baseline {name} (its published defaults; no reachability check)",
        loaded.name, loaded.source
    );
    println!(
        "  state     slope {}°, heading {}° from the fall line, v {} m/s, w {} rad/s",
        a.slope_deg, a.heading_deg, a.v, a.w
    );
    println!(
        "  proposed  v {} m/s, w {} rad/s",
        proposed.v_mps, proposed.w_radps
    );
    println!(
        "  action    {} -> output v {:.3} m/s, w {:.3} rad/s",
        d.action.as_str(),
        d.output.v_mps,
        d.output.w_radps
    );
    println!("  reason    {}", d.reason);
    Ok(())
}

/// Runs the subcommand.
pub fn run(args: Vec<OsString>) -> Result<()> {
    let Some(a) = parse(args)? else { return Ok(()) };
    if let Some(name) = a.baseline.clone() {
        if a.settings.config.is_some() || a.settings.period_s.is_some() {
            return Err(UsageError(format!(
                "--mode {name}: a baseline takes no --config or --period-s (it runs with its published defaults)"
            ))
            .into());
        }
        return run_baseline(&a, &name);
    }
    let loaded = rollguard_config::load_platform(&a.platform)?;
    let settings = a.settings.resolve()?;
    let mut monitor = Monitor::new(loaded.platform, settings)
        .map_err(|e| UsageError(format!("platform {}: {e}", loaded.source)))?;
    let (state, proposed) = a.state_and_command();
    let d = monitor.step(0.0, &state, proposed);
    let s = monitor.settings();
    if a.json {
        let mut obj = decision_json(&d);
        obj["platform"] = json!(loaded.name);
        obj["mode"] = json!(s.mode.as_str());
        obj["period_s"] = num(s.period_s);
        obj["rho_max"] = num(s.rho_max);
        let m = &loaded.platform.mass;
        obj["cg_height_m"] = num(m.cg_height_m);
        obj["cg_lateral_offset_m"] = num(m.cg_lateral_offset_m);
        obj["cg_longitudinal_offset_m"] = num(m.cg_longitudinal_offset_m);
        obj["total_mass_kg"] = num(m.total_mass_kg());
        obj["payloads"] = json!(loaded
            .payloads
            .iter()
            .map(|p| json!({
                "name": p.name,
                "mass_kg": num(p.payload.mass_kg),
                "cg_m": p.payload.cg_m.map(num),
            }))
            .collect::<Vec<_>>());
        let tips = static_tips_deg(&loaded.platform);
        obj["static_tip_deg"] = json!({
            "left": num(tips[0]), "right": num(tips[1]), "front": num(tips[2]), "rear": num(tips[3]),
        });
        obj["cg_uncertainty_m"] = json!(m.cg_uncertainty_m.map(num));
        let worst = worst_static_tips_deg(&loaded.platform);
        obj["static_tip_worst_deg"] = json!({
            "left": num(worst[0]), "right": num(worst[1]), "front": num(worst[2]), "rear": num(worst[3]),
        });
        obj["input"] = a.input_json(proposed);
        println!("{obj}");
        return Ok(());
    }
    let limit = if s.mode == rollguard_core::Mode::Paper {
        1.0
    } else {
        s.rho_max
    };
    println!(
        "rollguard assess: {} ({}), mode {}, period {} s",
        loaded.name,
        loaded.source,
        s.mode.as_str(),
        s.period_s
    );
    let m = &loaded.platform.mass;
    let tips = static_tips_deg(&loaded.platform);
    println!(
        "  platform  {:.1} kg, CG {:.3} m up, {:+.3} m left, {:+.3} m forward; static tip left {:.1}°, right {:.1}°, front {:.1}°, rear {:.1}°",
        m.total_mass_kg(),
        m.cg_height_m,
        m.cg_lateral_offset_m,
        m.cg_longitudinal_offset_m,
        tips[0],
        tips[1],
        tips[2],
        tips[3]
    );
    if m.cg_uncertainty_m.iter().any(|u| *u > 0.0) {
        let w = worst_static_tips_deg(&loaded.platform);
        let u = m.cg_uncertainty_m;
        println!(
            "  CG known  to ±{:.3} / ±{:.3} / ±{:.3} m (x / y / z), mass ±{:.1} kg; the index counts on the worst: tip left {:.1}°, right {:.1}°, front {:.1}°, rear {:.1}°",
            u[0], u[1], u[2], m.mass_uncertainty_kg, w[0], w[1], w[2], w[3]
        );
    }
    for p in &loaded.payloads {
        println!(
            "  payload   {}: {} kg ± {} % at ({}, {}, {}) ± ({}, {}, {}) m",
            p.name,
            p.payload.mass_kg,
            100.0 * p.payload.mass_uncertainty_rel,
            p.payload.cg_m[0],
            p.payload.cg_m[1],
            p.payload.cg_m[2],
            p.payload.cg_uncertainty_m[0],
            p.payload.cg_uncertainty_m[1],
            p.payload.cg_uncertainty_m[2]
        );
    }
    println!(
        "  state     slope {}°, heading {}° from the fall line, v {} m/s, w {} rad/s",
        a.slope_deg, a.heading_deg, a.v, a.w
    );
    println!(
        "  proposed  v {} m/s, w {} rad/s",
        proposed.v_mps, proposed.w_radps
    );
    println!("  class     {}", d.class.as_str());
    println!(
        "  action    {} -> output v {:.3} m/s, w {:.3} rad/s (limit_scale {:.3}: 0 = the controlled stop, 1 = the command)",
        d.action.as_str(),
        d.output.v_mps,
        d.output.w_radps,
        d.limit_scale
    );
    println!(
        "  index     now {:.3} ({}), peak {:.3} ({}) over the horizon, limit {limit}, margin {:.3}",
        d.index_now,
        d.index_now_side.as_str(),
        d.peak_index,
        d.peak_side.as_str(),
        d.margin
    );
    if let Some(t) = d.time_to_limit_s {
        println!("  limit     reached {t:.3} s into the horizon");
    }
    if let Some(p) = d.paper {
        let opt = |x: Option<f64>| x.map_or("undefined".to_string(), |x| format!("{x:.3}"));
        println!(
            "  paper     v_p {:.3} m/s, w_p {:.3} rad/s, LTR {:.3}, LTR_crit {:.3}, critical command ({}, {})",
            p.v_p_mps,
            p.w_p_radps,
            p.ltr_predicted,
            p.ltr_critical,
            opt(p.v_critical_mps),
            opt(p.w_critical_radps)
        );
    }
    println!("  reason    {}", d.reason);
    Ok(())
}

/// The lowest static tip angles (left, right, front, rear) of any CG the
/// declared uncertainty allows, deg: what the monitor's index counts on.
fn worst_static_tips_deg(p: &rollguard_core::Platform) -> [f64; 4] {
    use rollguard_core::{rollover::worst_static_tip_angle_rad, Side};
    [Side::Left, Side::Right, Side::Front, Side::Rear]
        .map(|s| worst_static_tip_angle_rad(p, s).to_degrees())
}

/// Static tip angles (left, right, front, rear), deg: the slope at which
/// the platform at rest tips over each tip line facing it downhill.
fn static_tips_deg(p: &rollguard_core::Platform) -> [f64; 4] {
    use rollguard_core::{rollover::static_tip_angle_rad, Side};
    [Side::Left, Side::Right, Side::Front, Side::Rear]
        .map(|s| static_tip_angle_rad(p, s).to_degrees())
}
