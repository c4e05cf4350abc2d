//! `rollguard calibrate`: fit β and the turn-rate error envelope from logs.

use std::ffi::OsString;
use std::path::PathBuf;

use anyhow::{Context, Result};
use rollguard_calibrate::log::{read_bag_topics, read_csv, BagTopics, ColumnMap, Truth};
use rollguard_calibrate::pipeline::{
    calibrate_logs, fitted_platform_text, log_steps, LogSteps, Options,
};
use rollguard_calibrate::saturation::{
    apply as apply_saturation, fit_turn_saturation, TurnSaturation,
};
use serde_json::json;

use crate::args;
use crate::output::num;
use crate::outputs::{self, Inputs, Outputs};
use crate::UsageError;
use rollguard_config::Num;

mod check;
mod power;

const HELP: &str = "\
rollguard calibrate — fit a platform file's beta and error envelope from logs

USAGE:
    rollguard calibrate LOG.csv|BAG.mcap... [--platform BASE] [--preset drive] [--out fitted.toml]
                        [--report DIR] [--quantile Q] [--safety-factor K] [--wheel-radius-m R]
                        [--log-track-m B] [--no-log-saturation] [--json]
    rollguard calibrate --check PLATFORM LOG.csv|BAG.mcap... [--report DIR] [--wheel-radius-m R]
                        [--log-track-m B] [--no-log-saturation] [--json]
    bags also: [--config NODE.toml] [--cmd-topic T] [--wheels-topic T] [--truth-topic T]

OPTIONS:
    --platform BASE      platform to start from: husky, jackal or a file [default: husky]
    --preset NAME        CSV column mapping: drive (Norlab DRIVE logs) [default: drive]
    --out FILE           write the fitted platform file (loads unchanged in assess/campaign)
    --report DIR         write report.md and SVG figures (Tables 2-3, Figure 2, Eq. 11 curve)
    --quantile Q         per-step error statistic: 1 = maximum (the paper) [default: 1]
    --safety-factor K    multiply the fitted envelope [default: 1]
    --wheel-radius-m R   wheel radius of the logged robot [default: 0.15875, DRIVE's config,
                         for CSV; the base platform's for .mcap bags]
    --log-track-m B      the effective track the logging robot's controller turned w into
                         wheel speeds with (wheel separation x multiplier), m, when it differs
                         from the platform file's controller: each logged w becomes
                         w x B / T_c, the command that drives the same wheels through the
                         platform's own controller (T_c = track_m x controller_track_multiplier),
                         and the multiplier is the file's, not fitted [default: the log was
                         recorded through the platform's own controller]
    --no-log-saturation  do not saturate a --log-track-m log's commands at the wheel-speed
                         plateau its wheels show (see SATURATION)
    --check PLATFORM     fit nothing: score PLATFORM (a preset or a file) as written, its model,
                         beta, multiplier and error bounds, on the logs (see CHECK)
    --json               print the fit (or the check) as JSON

--wheel-radius-m and --log-track-m given once apply to every log; given
several times, each applies to the logs after it (the logs before the first
take the first).

SEVERAL LOGS: each log is cut into steps on its own. The headline of a joint
fit is its leave-one-log-out coverage: each fitted log scored (as --check
scores it) by the fit on the others, point and step coverage overall and
per log (`leave_one_log_out` in --json); the within-log held-out coverage
overstates what the next log sees. A log whose ground
truth does not see the robot turn (its beta fit is implausible: the wheels
turned in the air) is kept out of the beta, multiplier and envelope fits,
with a message; it feeds only the powertrain fit. If no log sees the turning, the fit runs on all of them and says nothing was fitted.

SATURATION: a controller that caps the wheel-speed difference turns every
command beyond the cap into the same turn rate. Where at least 3 steps of a
log settle on one level of |u_R - u_L| (within 10 %) below what they asked
for (by 15 % or more) and no step settles above it, that level is the log's
plateau: in a log recorded through another controller (--log-track-m) its
commands are saturated there before the model is fitted or checked (the
Norlab DRIVE Husky logs cap it near 0.56 m/s, even with the wheels in the
air); in a log of the platform's own controller it is only reported.

CHECK: per log and over all logs whose truth sees the turning: point
coverage (points with |w_meas - w_model| <= the file's turn-rate bound),
step coverage (steps with every point inside), the worst step's largest
error over its bound and the factor on the bound that contains every point,
the RMS of the command, Eq. 1 on the wheels and the model against the truth,
and the bound's mean half-width over the points. --report DIR writes
report.md and check.svg. Exit 0 whatever the verdict.

Logs ending in .mcap (any case) are ROS 2 bags. Three topics are read, each
with the type the bag records:
    --cmd-topic T        the executed command: TwistStamped or Twist [default: /cmd_vel_out]
    --wheels-topic T     JointState: the joints named *left*wheel* averaged into the left
                         side, *right*wheel* the right [default: /joint_states]
    --truth-topic T      turn-rate truth: a pose (TFMessage, its first transform; Odometry,
                         its pose) from motion capture, lidar or the simulator, or the IMU
                         (sensor_msgs/Imu): its gyro z, the bias taken as its mean while the
                         command is zero and the wheels still (>= 1 s at 50 Hz), gives the
                         turn rate only, no speed truth [default: /tf]
    --config NODE.toml   take them from a node config: its namespace, [node.topics] cmd_out
                         (command) and imu (truth), and platform/joint_states, as on a
                         Clearpath robot (config/husky-a200-jazzy.toml); flags override
The defaults are what `rollguard sim --log` records. Relative names resolve in
the config's namespace (or /). Anything else is read as CSV (at most 512 MiB).

--out and --report are checked before any log is read, must not overwrite a
log or the base platform, and are written together once the fit is done.

Exit 0 on success; 1 if the outputs cannot be written; 2 on bad arguments, a
missing, unreadable or bad log or platform file, nothing to fit, or an output
that would overwrite an input.

POWERTRAIN: every log's wheel step response (wheels-off-ground logs
included): per step the wheels' common speed against v and their difference
against w x T_c, m/s at the rim; the dead time from the command change to
the first encoder change, the rise's slope (a line through the samples
inside 10-90 %), whether a rate limit or a first-order lag fits the rises
better, and the steady gains (steps whose difference stops at the log's
ceiling kept out). Each is compared with the platform's accel_max_mps2,
yaw_accel_max_radps2, brake_decel_mps2 and yaw_brake_decel_radps2 and the
monitor's default latency_s, with a WARNING where the log contradicts one.
--out writes the figures as [LOGS] comments, replaces a contradicted limit
by the measured figure only when no --log-track-m was given (the log ran
through the platform's own controller), and says on each linear-graph
constant why it stays PLACEHOLDER (no terminal voltage, unsigned currents).
`powertrain` in --json; a section in the report.

Not done yet (issue 11): the linear-graph motor constants (R, L, Kt, friction, traction), which need
the motor terminal voltage and signed currents; --out keeps them PLACEHOLDER with the reason.
";

/// The report's files whose names do not depend on the logs.
const REPORT_FILES: [&str; 3] = ["report.md", "envelope.svg", "speed-envelope.svg"];

fn positive(p: &mut lexopt::Parser, name: &str, lo: f64, hi: f64) -> Result<f64> {
    let x = args::number(p, name)?;
    if x.is_finite() && x >= lo && x <= hi {
        Ok(x)
    } else {
        Err(UsageError(format!(
            "--{name}: expected a number in [{lo}, {hi}], found {}",
            Num(x)
        ))
        .into())
    }
}

/// A per-log option: the values given, each with the number of logs named
/// before it.
#[derive(Default)]
struct PerLog(Vec<(usize, f64)>);

impl PerLog {
    /// The value for log `k`: the last one given before it, else the first.
    fn get(&self, k: usize) -> Option<f64> {
        self.0
            .iter()
            .rev()
            .find(|(before, _)| *before <= k)
            .or(self.0.first())
            .map(|(_, x)| *x)
    }
}

/// One log as read: its rows in the platform's command space, and the
/// wheel radius its wheel speeds are converted with.
pub(crate) struct ReadLog {
    pub name: String,
    pub rows: Vec<rollguard_calibrate::log::Row>,
    pub wheel_radius_m: f64,
    /// logged w -> platform w, when `--log-track-m` applies.
    pub turn_command_scale: Option<f64>,
    /// A bag's turn-rate truth (None: a CSV log's pose columns).
    pub truth: Option<Truth>,
}

/// A bag truth as JSON: `pose`, or the gyro with its bias.
pub(crate) fn truth_json(t: Option<Truth>) -> serde_json::Value {
    match t {
        None | Some(Truth::Pose) => json!({"source": "pose"}),
        Some(Truth::Gyro {
            bias_radps,
            rest_samples,
        }) => json!({
            "source": "imu_gyro",
            "bias_radps": num(bias_radps),
            "rest_samples": rest_samples,
        }),
    }
}

/// One line on a bag's truth for the text output, if it is the gyro.
pub(crate) fn truth_note(name: &str, t: Option<Truth>) -> Option<String> {
    match t? {
        Truth::Pose => None,
        Truth::Gyro { rest_samples: 0, .. } => Some(format!(
            "  NOTE: {name}: turn-rate truth is the IMU gyro; no rest period (>= {} samples with the command zero and the wheels still), so no bias was removed; no speed truth",
            rollguard_calibrate::log::MIN_REST_SAMPLES
        )),
        Truth::Gyro {
            bias_radps,
            rest_samples,
        } => Some(format!(
            "  {name}: turn-rate truth is the IMU gyro, bias {bias_radps:+.5} rad/s removed (mean of {rest_samples} samples at rest); no speed truth"
        )),
    }
}

/// A log's turn saturation as JSON (null where none was found).
pub(crate) fn saturation_json(s: Option<&LogSaturation>) -> serde_json::Value {
    s.map_or(serde_json::Value::Null, |s| {
        json!({
            "wheel_difference_max_mps": num(s.found.wheel_difference_max_mps),
            "spread_mps": num(s.found.spread_mps),
            "saturated_steps": s.found.saturated_steps,
            "steps": s.found.steps,
            "platform_w_max_radps": num(s.platform_w_max_radps),
            "applied": s.applied,
        })
    })
}

/// One line on a log's turn saturation for the text output.
pub(crate) fn saturation_note(name: &str, s: &LogSaturation) -> String {
    let f = &s.found;
    let what = if s.applied {
        "its commands are saturated there, as its controller did (--no-log-saturation: do not)"
    } else {
        "reported only: if this is the platform's own controller, say so in its file (limits.w_max_radps)"
    };
    format!(
        "  {name}: the wheels saturate at |u_R - u_L| = {:.3} m/s ({} of {} steps, within {:.3} m/s), a platform command of {:.3} rad/s;\n        {what}",
        f.wheel_difference_max_mps,
        f.saturated_steps,
        f.steps,
        f.spread_mps,
        s.platform_w_max_radps
    )
}

/// Reads every log, maps its commands onto `platform`'s controller where
/// `--log-track-m` applies, and takes its wheel radius.
fn read_logs(
    logs: &[PathBuf],
    radius: &PerLog,
    log_track: &PerLog,
    topics: &BagTopics,
    platform: &rollguard_core::Platform,
) -> Result<Vec<ReadLog>> {
    let is_bag = |p: &PathBuf| rollguard_bag::is_mcap_file(p);
    let track_c = platform.geometry.track_m * platform.kinematics.controller_track_multiplier;
    let mut out = Vec::new();
    for (k, log) in logs.iter().enumerate() {
        let mut truth = None;
        let mut rows = if is_bag(log) {
            let b = read_bag_topics(log, topics).map_err(|e| UsageError(e.to_string()))?;
            truth = Some(b.truth);
            b.rows
        } else {
            let text =
                rollguard_config::read_text(log, rollguard_config::MAX_CSV_BYTES, "CSV log")?;
            read_csv(&log.display().to_string(), &text, &ColumnMap::DRIVE)
                .map_err(|e| UsageError(e.to_string()))?
        };
        // A bag of our own robot (e.g. the simulator's): its wheels are the platform's.
        let default_radius = if is_bag(log) {
            platform.geometry.wheel_radius_m
        } else {
            Options::default().wheel_radius_m
        };
        let scale = log_track.get(k).map(|b| b / track_c);
        if let Some(f) = scale {
            for r in &mut rows {
                r.cmd.1 *= f;
            }
        }
        out.push(ReadLog {
            name: log.display().to_string(),
            rows,
            wheel_radius_m: radius.get(k).unwrap_or(default_radius),
            turn_command_scale: scale,
            truth,
        });
    }
    Ok(out)
}

/// The bag topics: the simulator's by default; from a node config file
/// (`--config`: its namespace, `[node.topics]` cmd_out as the executed
/// command, imu as the truth, and `platform/joint_states` in the namespace,
/// where Clearpath's controllers publish them); each `--*-topic` flag
/// overrides. Relative names resolve in the config's namespace (or `/`).
fn bag_topics(config: Option<&std::path::Path>, flags: [Option<String>; 3]) -> Result<BagTopics> {
    let (ns, base) = match config {
        Some(path) => {
            let file = rollguard_config::load_monitor_file(path)?;
            let n = file.node;
            (
                n.namespace.clone(),
                BagTopics {
                    cmd: n.topics.cmd_out.clone(),
                    wheels: "platform/joint_states".into(),
                    truth: n.topics.imu.clone(),
                },
            )
        }
        None => ("/".to_string(), BagTopics::default()),
    };
    let [cmd, wheels, truth] = flags;
    let pick = |flag: Option<String>, dflt: String| {
        rollguard_config::resolve_topic(&ns, &flag.unwrap_or(dflt))
    };
    Ok(BagTopics {
        cmd: pick(cmd, base.cmd),
        wheels: pick(wheels, base.wheels),
        truth: pick(truth, base.truth),
    })
}

/// Checks the logs exist before any output is created (a missing log is a
/// bad argument) and records them as inputs no output may overwrite.
fn check_inputs(logs: &[PathBuf], inputs: &mut Inputs) -> Result<()> {
    for log in logs {
        if rollguard_bag::is_mcap_file(log) {
            rollguard_config::check_file(log, rollguard_config::MAX_BAG_BYTES, "bag")?;
        } else {
            outputs::require_input(log)?;
        }
        inputs.add(log);
    }
    Ok(())
}

/// The logs a fit came from, for the fitted file's and the report's header.
/// The written file must carry what was fitted (β, the multiplier when
/// fitted, the turn-rate envelope), read back exactly; a file that loads
/// with the base's values instead is a fit silently lost.
fn check_fit_landed(
    written: &rollguard_core::Platform,
    c: &rollguard_calibrate::pipeline::Calibration,
) -> Result<()> {
    let e = c.envelope.coefficients;
    let q = written.error_bounds.turn_rate_vs_w;
    let mut lost = Vec::new();
    if written.kinematics.beta_m != c.beta_m {
        lost.push(format!(
            "beta_m {} (fitted {})",
            written.kinematics.beta_m, c.beta_m
        ));
    }
    if let Some(m) = c.controller_track_multiplier {
        if written.kinematics.controller_track_multiplier != m {
            lost.push(format!(
                "controller_track_multiplier {} (fitted {m})",
                written.kinematics.controller_track_multiplier
            ));
        }
    }
    if [q.c2, q.c1, q.c0] != e {
        lost.push(format!(
            "turn_rate_vs_w {:?} (fitted {e:?})",
            [q.c2, q.c1, q.c0]
        ));
    }
    if lost.is_empty() {
        Ok(())
    } else {
        anyhow::bail!(
            "the fitted platform file would load without the fit: {}",
            lost.join(", ")
        )
    }
}

fn provenance(used: &[&str], excluded: &[&str], read: &[ReadLog]) -> String {
    let name = |n: &str| {
        let l = read.iter().find(|l| l.name == n);
        match l.and_then(|l| l.turn_command_scale.map(|f| (l.wheel_radius_m, f))) {
            Some((r, f)) => format!("{n} (wheel radius {r} m, logged w x {f:.6})"),
            None => n.to_string(),
        }
    };
    let mut s = used.iter().map(|n| name(n)).collect::<Vec<_>>().join(", ");
    if !excluded.is_empty() {
        s.push_str(&format!(
            "; not fitted: {} (ground truth does not see the turn)",
            excluded.join(", ")
        ));
    }
    s
}

/// Leave-one-log-out scores of a joint fit: each fitted log scored, as
/// `--check` scores it, by the platform fitted on the other fitted logs.
struct LeaveOneLogOut {
    per_log: Vec<(String, rollguard_calibrate::check::CheckScore)>,
    /// Logs that could not be scored, and why.
    skipped: Vec<String>,
    points: usize,
    steps: usize,
    point_coverage: f64,
    step_coverage: f64,
}

/// [`LeaveOneLogOut`] over the `used` logs; None with fewer than two.
fn leave_one_log_out(
    cut_logs: &[LogSteps],
    used: &[&str],
    base: &rollguard_core::Platform,
    base_text: &str,
    opt: &Options,
) -> Option<LeaveOneLogOut> {
    let fitted: Vec<&LogSteps> = cut_logs
        .iter()
        .filter(|l| used.contains(&l.name.as_str()))
        .collect();
    if fitted.len() < 2 {
        return None;
    }
    let mut out = LeaveOneLogOut {
        per_log: Vec::new(),
        skipped: Vec::new(),
        points: 0,
        steps: 0,
        point_coverage: f64::NAN,
        step_coverage: f64::NAN,
    };
    let (mut inside_points, mut inside_steps) = (0.0, 0.0);
    for held in &fitted {
        let others: Vec<LogSteps> = fitted
            .iter()
            .filter(|l| l.name != held.name)
            .map(|l| (*l).clone())
            .collect();
        let platform = calibrate_logs(&others, base, opt)
            .map_err(|e| e.to_string())
            .and_then(|f| {
                if !f.calibration.beta_fitted {
                    return Err("the other logs' truth does not see the turn".to_string());
                }
                let text = fitted_platform_text(base_text, &f.calibration, "leave-one-log-out");
                rollguard_config::parse_platform("leave-one-log-out", &text)
                    .map(|p| p.platform)
                    .map_err(|e| e.to_string())
            });
        match platform {
            Ok(p) => {
                let sc = rollguard_calibrate::check::check(&held.steps, &p);
                if sc.points > 0 {
                    inside_points += sc.point_coverage * sc.points as f64;
                    inside_steps += sc.step_coverage * sc.steps.len() as f64;
                    out.points += sc.points;
                    out.steps += sc.steps.len();
                }
                out.per_log.push((held.name.clone(), sc));
            }
            Err(why) => out.skipped.push(format!("{}: {why}", held.name)),
        }
    }
    if out.points > 0 {
        out.point_coverage = inside_points / out.points as f64;
        out.step_coverage = inside_steps / out.steps as f64;
    }
    Some(out)
}

/// A wheel-speed plateau found in a log, and whether its steps' commands
/// were saturated at it.
#[derive(Clone, Copy, Debug)]
pub(crate) struct LogSaturation {
    pub found: TurnSaturation,
    /// Its commands saturated at the plateau: the log was recorded through
    /// another controller (`--log-track-m`) and `--no-log-saturation` was
    /// not given. Else it is only reported: a log of the platform's own
    /// controller shows what that controller does, which the platform file
    /// must say.
    pub applied: bool,
    /// The plateau as a command of the platform's controller, rad/s.
    pub platform_w_max_radps: f64,
}

/// Cuts a read log into steps; a log without a single step is bad input.
/// Where the wheels show a turn saturation ([`fit_turn_saturation`]) in a
/// log recorded through another controller, its commands are saturated at
/// it (unless `saturate` is false) and it is returned.
fn cut(
    log: &ReadLog,
    opt: &Options,
    platform: &rollguard_core::Platform,
    saturate: bool,
) -> Result<(LogSteps, Option<LogSaturation>)> {
    let mut o = *opt;
    o.wheel_radius_m = log.wheel_radius_m;
    let mut steps =
        log_steps(&log.rows, &o).map_err(|e| UsageError(format!("{}: {e}", log.name)))?;
    if steps.is_empty() {
        return Err(UsageError(format!(
            "{}: no constant-command step with enough ground-truth poses (expected rows with a step number and at least {} fresh poses each; found {} rows)",
            log.name,
            opt.window + 2,
            log.rows.len()
        ))
        .into());
    }
    // The commands are in the platform controller's space: it turns w into
    // a wheel difference of w x T_c.
    let track_c = platform.geometry.track_m * platform.kinematics.controller_track_multiplier;
    let sat = fit_turn_saturation(&steps, track_c).map(|found| LogSaturation {
        found,
        applied: saturate && log.turn_command_scale.is_some(),
        platform_w_max_radps: found.turn_command_max_radps(track_c),
    });
    if let Some(s) = sat.filter(|s| s.applied) {
        apply_saturation(&mut steps, &s.found, track_c);
    }
    Ok((
        LogSteps {
            name: log.name.clone(),
            steps,
        },
        sat,
    ))
}

/// Runs the subcommand.
pub fn run(argv: Vec<OsString>) -> Result<()> {
    let mut p = lexopt::Parser::from_args(argv);
    let mut logs: Vec<PathBuf> = Vec::new();
    let (mut platform, mut out, mut as_json) = (None::<String>, None::<PathBuf>, false);
    let mut check: Option<String> = None;
    let mut opt = Options::default();
    let (mut radius, mut log_track) = (PerLog::default(), PerLog::default());
    let mut fit_only: Vec<&str> = Vec::new();
    let mut report: Option<PathBuf> = None;
    let mut topic_flags: [Option<String>; 3] = [None, None, None];
    let mut node_config: Option<PathBuf> = None;
    let mut saturate = true;
    while let Some(o) = args::next(&mut p)? {
        if let args::Opt::Value(v) = &o {
            logs.push(PathBuf::from(v));
            continue;
        }
        let name = args::long_name(&o)?;
        match name.as_str() {
            "platform" => platform = Some(args::string(&mut p, "platform")?),
            "check" => check = Some(args::string(&mut p, "check")?),
            "preset" => {
                let s = args::string(&mut p, "preset")?;
                if s != "drive" {
                    return Err(UsageError(format!("--preset: expected drive, found `{s}`")).into());
                }
            }
            "out" => {
                out = Some(PathBuf::from(p.value()?));
                fit_only.push("--out");
            }
            "report" => report = Some(PathBuf::from(p.value()?)),
            "quantile" => {
                opt.quantile = positive(&mut p, "quantile", 0.5, 1.0)?;
                fit_only.push("--quantile");
            }
            "safety-factor" => {
                opt.safety_factor = positive(&mut p, "safety-factor", 1.0, 10.0)?;
                fit_only.push("--safety-factor");
            }
            "wheel-radius-m" => radius
                .0
                .push((logs.len(), positive(&mut p, "wheel-radius-m", 0.01, 2.0)?)),
            "log-track-m" => log_track
                .0
                .push((logs.len(), positive(&mut p, "log-track-m", 0.05, 20.0)?)),
            "cmd-topic" => topic_flags[0] = Some(args::string(&mut p, "cmd-topic")?),
            "wheels-topic" => topic_flags[1] = Some(args::string(&mut p, "wheels-topic")?),
            "truth-topic" => topic_flags[2] = Some(args::string(&mut p, "truth-topic")?),
            "config" => node_config = Some(PathBuf::from(p.value()?)),
            "no-log-saturation" => saturate = false,
            "json" => as_json = true,
            "help" => {
                print!("{HELP}");
                return Ok(());
            }
            _ => return Err(o.unexpected()),
        }
    }
    if logs.is_empty() {
        return Err(UsageError(format!("no log given\n\n{HELP}")).into());
    }
    let topics = bag_topics(node_config.as_deref(), topic_flags)?;
    if let Some(file) = check {
        if platform.is_some() {
            fit_only.push("--platform");
        }
        if let Some(flag) = fit_only.first() {
            return Err(UsageError(format!(
                "{flag}: not with --check, which scores the platform file as written and fits nothing"
            ))
            .into());
        }
        return check::run(
            &file,
            &logs,
            &check::LogMapping {
                radius: &radius,
                log_track: &log_track,
                topics: &topics,
                saturate,
            },
            report,
            as_json,
        );
    }
    let platform = platform.unwrap_or_else(|| "husky".to_string());
    opt.fit_multiplier = log_track.0.is_empty();
    let base = rollguard_config::load_platform(&platform)?;
    let mut inputs = Inputs::default();
    check_inputs(&logs, &mut inputs)?;
    inputs.add(std::path::Path::new(&platform));
    if let Some(path) = &out {
        outputs::prepare_file(&inputs, "--out", path)?;
    }
    if let Some(dir) = &report {
        outputs::prepare_dir(&inputs, "--report", dir, &REPORT_FILES)?;
    }
    let started = std::time::Instant::now();
    let read = read_logs(&logs, &radius, &log_track, &topics, &base.platform)?;
    let row_count: usize = read.iter().map(|l| l.rows.len()).sum();
    let (cut_logs, saturation): (Vec<LogSteps>, Vec<Option<LogSaturation>>) = read
        .iter()
        .map(|l| cut(l, &opt, &base.platform, saturate))
        .collect::<Result<Vec<_>>>()?
        .into_iter()
        .unzip();
    let fit =
        calibrate_logs(&cut_logs, &base.platform, &opt).map_err(|e| UsageError(e.to_string()))?;
    let c = &fit.calibration;
    let power = power::fit_logs(&read, &base.platform, c.beta_m);
    let excluded = fit.excluded();
    let used: Vec<&str> = fit
        .sight
        .iter()
        .map(|(n, _)| n.as_str())
        .filter(|n| !excluded.contains(n))
        .collect();
    let blind_note = |name: &str| {
        let s = fit.sight.iter().find(|(n, _)| n == name).map(|(_, s)| s);
        match s.and_then(|s| s.beta_all) {
            Some((b, _, r2)) => format!("beta fit {b:.3} m with R² {r2:.3}"),
            None => "no beta fit".to_string(),
        }
    };
    // A payload file (`base = ...`) has no [kinematics] or [error_bounds] to
    // write the fit into: it is written out whole first (the fit was lost
    // without a word before: `fitted_platform_lands_in_a_payload_file`).
    let base_text = rollguard_config::whole_platform_text(&platform)?;
    let lolo = leave_one_log_out(&cut_logs, &used, &base.platform, &base_text, &opt);
    let elapsed_s = started.elapsed().as_secs_f64();
    let mut written = Outputs::new(&inputs, "--out");
    if let Some(path) = &out {
        if !c.beta_fitted {
            return Err(UsageError(format!(
                "refusing to write {}: the logs' ground truth does not see the robot turn, so nothing was fitted",
                path.display()
            ))
            .into());
        }
        let text = power::annotate(
            &fitted_platform_text(&base_text, c, &provenance(&used, &excluded, &read)),
            &power,
            read.iter().all(|l| l.turn_command_scale.is_none()),
        );
        let written_platform = rollguard_config::parse_platform(&path.display().to_string(), &text)
            .context("the fitted platform file does not validate")?;
        check_fit_landed(&written_platform.platform, c)?;
        written.write(path, text)?;
    }
    if let Some(dir) = &report {
        use rollguard_calibrate::report::{
            envelope_svg, markdown, speed_envelope_svg, turn_rate_svg,
        };
        // Figure 2 for the first in-place and the first moving turning step.
        let pick = |moving: bool| {
            c.series
                .iter()
                .position(|s| s.cmd.1.abs() >= 0.3 && (s.cmd.0.abs() > 0.1) == moving)
        };
        let mut figures = Vec::new();
        for (k, what) in [(pick(false), "in place"), (pick(true), "moving")] {
            if let Some(k) = k {
                let file = format!("turn-rate-step{}.svg", c.series[k].label());
                written.write(&dir.join(&file), turn_rate_svg(c, k)?)?;
                figures.push((
                    file,
                    format!("Figure 2 ({what}): measured and estimated turn rate over one step"),
                ));
            }
        }
        written.write(
            &dir.join("envelope.svg"),
            envelope_svg(c, base.platform.limits.w_max_radps)?,
        )?;
        figures.push((
            "envelope.svg".into(),
            "Eq. 11 form fitted over the per-step maximum errors".into(),
        ));
        written.write(
            &dir.join("speed-envelope.svg"),
            speed_envelope_svg(c, base.platform.limits.v_max_mps)?,
        )?;
        figures.push((
            "speed-envelope.svg".into(),
            "the speed bound, fitted the same way in |v_c|".into(),
        ));
        written.write(
            &dir.join("report.md"),
            markdown(c, &provenance(&used, &excluded, &read), &figures) + &power::markdown(&power),
        )?;
    }
    written.commit()?;
    let b = |x: Option<(f64, f64, f64)>| {
        x.map_or(
            serde_json::Value::Null,
            |(b, rms, r2)| json!({"beta_m": num(b), "rms_radps": num(rms), "r2": num(r2)}),
        )
    };
    let score = |s: rollguard_calibrate::pipeline::PredictorScore| json!({"rms_radps": num(s.rms_radps), "max_radps": num(s.max_radps)});
    let e = c.envelope.coefficients;
    let sv = c.speed_envelope.coefficients;
    let obj = json!({
        "logs": logs.iter().map(|l| l.display().to_string()).collect::<Vec<_>>(),
        "logs_fitted": used,
        "logs_excluded": excluded.iter().map(|n| json!({
            "log": n,
            "reason": format!("its ground truth does not see the robot turn ({}); it feeds only the powertrain fit", blind_note(n)),
        })).collect::<Vec<_>>(),
        "command_mapping": read.iter().zip(&saturation).map(|(l, s)| json!({
            "log": l.name,
            "wheel_radius_m": l.wheel_radius_m,
            "turn_command_scale": l.turn_command_scale.map(num),
            "truth": truth_json(l.truth),
            "turn_saturation": saturation_json(s.as_ref()),
        })).collect::<Vec<_>>(),
        "controller_track_multiplier_fitted": opt.fit_multiplier,
        "rows": row_count,
        "steps": c.step_count,
        "beta_m": num(c.beta_m),
        "beta_fitted": c.beta_fitted,
        "controller_track_multiplier": c.controller_track_multiplier.map(num),
        "beta_in_place": b(c.beta_in_place),
        "beta_all_steps": b(c.beta_all),
        "turn_rate_error_vs_w": [num(e[0]), num(e[1]), num(e[2])],
        "turn_rate_error_vs_v": [0.0, 0.0, 0.0],
        "heldout_coverage": num(c.heldout_coverage),
        "leave_one_log_out": lolo.as_ref().map_or(serde_json::Value::Null, |l| json!({
            "point_coverage": num(l.point_coverage),
            "step_coverage": num(l.step_coverage),
            "points": l.points,
            "steps": l.steps,
            "per_log": l.per_log.iter().map(|(n, sc)| json!({
                "log": n,
                "point_coverage": num(sc.point_coverage),
                "step_coverage": num(sc.step_coverage),
                "worst_step_ratio": num(sc.worst_step_ratio),
                "mean_bound_radps": num(sc.mean_bound_radps),
            })).collect::<Vec<_>>(),
            "skipped": l.skipped,
        })),
        "speed_error_vs_v": [num(sv[0]), num(sv[1]), num(sv[2])],
        "speed_error_vs_w": c.speed_envelope_w.as_ref().map_or(
            json!([0.0, 0.0, 0.0]),
            |w| json!([num(w.coefficients[0]), num(w.coefficients[1]), num(w.coefficients[2])]),
        ),
        "speed_heldout_coverage": num(c.speed_heldout_coverage),
        "speed_envelope_used": c.speed_envelope_used,
        "speed_predictors": {
            "command": {"rms_mps": num(c.speed_command.rms_mps), "max_mps": num(c.speed_command.max_mps)},
            "model": {"rms_mps": num(c.speed_model.rms_mps), "max_mps": num(c.speed_model.max_mps)},
        },
        "turn_rate_gain": c.turn_rate_gain.map(num),
        "wheel_difference_p99_mps": num(c.wheel_difference_p99_mps),
        "predictors": {"command": score(c.command), "kinematic_eq1": score(c.kinematic), "model": score(c.model)},
        "quantile": opt.quantile,
        "safety_factor": opt.safety_factor,
        "elapsed_s": elapsed_s,
        "model_constants": null,
        "powertrain": power::json(&power),
        "out": out.as_ref().map(|p| p.display().to_string()),
        "report": report.as_ref().map(|p| p.display().to_string()),
    });
    if as_json {
        println!("{obj}");
        return Ok(());
    }
    println!(
        "rollguard calibrate: {} rows, {} steps, {:.3} s",
        row_count, c.step_count, elapsed_s
    );
    if let Some(l) = &lolo {
        println!(
            "  LEAVE-ONE-LOG-OUT (each log scored by the fit on the others; what the next log will see):\n    point coverage {:.4}, step coverage {:.4} over {} points in {} steps",
            l.point_coverage, l.step_coverage, l.points, l.steps
        );
        for (n, sc) in &l.per_log {
            println!(
                "    {n}: point {:.4}, step {:.4}, worst step {:.2}x its bound, mean bound {:.3} rad/s",
                sc.point_coverage, sc.step_coverage, sc.worst_step_ratio, sc.mean_bound_radps
            );
        }
        for why in &l.skipped {
            println!("    not scored: {why}");
        }
    }
    for n in &excluded {
        println!(
            "  NOTE: {n}: its ground truth does not see the robot turn ({}; wheels off the ground?):\n        kept out of the beta, multiplier and envelope fits; it feeds only the powertrain fit (POWERTRAIN below)",
            blind_note(n)
        );
    }
    for l in &read {
        if let Some(note) = truth_note(&l.name, l.truth) {
            println!("{note}");
        }
    }
    for l in read.iter().filter(|l| l.turn_command_scale.is_some()) {
        println!(
            "  {}: logged w x {:.4} = the platform controller's command (--log-track-m); controller_track_multiplier kept at the base file's {:.4}",
            l.name,
            l.turn_command_scale.unwrap_or(1.0),
            base.platform.kinematics.controller_track_multiplier
        );
    }
    for (l, s) in read.iter().zip(&saturation) {
        if let Some(s) = s {
            println!("{}", saturation_note(&l.name, s));
        }
    }
    if !c.beta_fitted {
        println!(
            "  WARNING: no plausible beta fit — the ground truth barely sees the robot turn (wheels off the ground?);\n           beta kept at {:.4} m from the base platform, and the envelope below is not meaningful",
            c.beta_m
        );
    }
    if let Some((bb, rms, r2)) = c.beta_in_place {
        println!("  beta (in-place steps)   {bb:.4} m  (RMS {rms:.4} rad/s, R² {r2:.3})");
    }
    if let Some((bb, rms, r2)) = c.beta_all {
        println!("  beta (all turning)      {bb:.4} m  (RMS {rms:.4} rad/s, R² {r2:.3})");
    }
    println!("  turn-rate RMS / max: command {:.3}/{:.3}, Eq. 1 on wheels {:.3}/{:.3}, model {:.3}/{:.3} rad/s", c.command.rms_radps, c.command.max_radps, c.kinematic.rms_radps, c.kinematic.max_radps, c.model.rms_radps, c.model.max_radps);
    if let Some(g) = c.turn_rate_gain {
        println!(
            "  realised/commanded turn rate (|w_c| <= 0.8): {g:.3} (the model's T_c/beta: {:.3}); |u_R - u_L| p99 {:.3} m/s (saturation)",
            base.platform.geometry.track_m
                * c.controller_track_multiplier
                    .unwrap_or(base.platform.kinematics.controller_track_multiplier)
                / c.beta_m,
            c.wheel_difference_p99_mps
        );
    }
    println!(
        "  envelope |e_w| <= {:.4} w² + {:.4} |w| + {:.4}   held-out coverage {:.3}",
        e[0], e[1], e[2], c.heldout_coverage
    );
    let has_speed = !c.speed_envelope.points.is_empty();
    if has_speed {
        println!(
            "  speed RMS / max: command {:.3}/{:.3}, model {:.3}/{:.3} m/s",
            c.speed_command.rms_mps,
            c.speed_command.max_mps,
            c.speed_model.rms_mps,
            c.speed_model.max_mps
        );
        let moving = if c.speed_envelope_w.is_some() {
            " (moving steps)"
        } else {
            ""
        };
        if let Some(w) = &c.speed_envelope_w {
            let sw = w.coefficients;
            println!(
                "  envelope |e_v| <= {:.4} w² + {:.4} |w| + {:.4}   (in-place steps' drift, in |w_c|)",
                sw[0], sw[1], sw[2]
            );
        }
        println!(
            "  envelope |e_v| <= {:.4} v² + {:.4} |v| + {:.4}{moving}   held-out coverage {:.3}{}",
            sv[0],
            sv[1],
            sv[2],
            c.speed_heldout_coverage,
            if c.speed_envelope_used {
                ""
            } else {
                "\n  NOTE: the speed envelope reaches the top speed (ground-truth glitches?); the fitted file keeps the base speed bounds"
            }
        );
    } else {
        println!(
            "  speed: no speed truth (the IMU gyro gives the turn rate only): not fitted; the fitted file keeps the base speed bounds"
        );
    }
    // A number, or a dash where there is none (no speed truth).
    let cell = |x: f64, width: usize, prec: usize| {
        if x.is_finite() {
            format!("{x:>width$.prec$}")
        } else {
            format!("{:>width$}", "—")
        }
    };
    println!("\n  step   cmd v   cmd w   meas w  model w  Eq.1 w   MSE     max|err|  meas v  model v max|e_v|");
    for s in &c.steps {
        println!(
            "  {:>4} {:>7.3} {:>7.3} {:>8.3} {:>8.3} {:>7.3} {:>8.5} {:>8.4} {} {:>8.3} {}",
            s.label,
            s.cmd.0,
            s.cmd.1,
            s.mean_measured,
            s.mean_model,
            s.mean_kinematic,
            s.mse_model,
            s.max_model,
            cell(s.mean_v_measured, 7, 3),
            s.v_model,
            cell(if has_speed { s.max_v_model } else { f64::NAN }, 7, 4)
        );
    }
    println!();
    power::print(&power);
    if let Some(p) = &out {
        println!("\n  wrote {}", p.display());
    }
    Ok(())
}
