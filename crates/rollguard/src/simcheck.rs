//! `rollguard simcheck`: the simulator held to the real robot (issue 9).
//! Three checks, each printed as a table and written to `--json`:
//!
//! - **statics**: the slope at which each shipped platform tips over each
//!   side and end in the simulator, against the analytic atan(d/h);
//! - **ride**: 20-ms IMU statistics of the simulated Husky in straight runs
//!   and skid turns on flat ground at each grip, against the real Husky's
//!   table (`ride-statistics.csv`, BorealTC, five terrains);
//! - **kinematics**: the simulated Husky driven with a real log's command
//!   sequence, per step against the log's lidar-ICP turn rate: β, realised
//!   per commanded turn rate, turn-rate RMS, the wheel-speed saturation.
//!
//! The real data are read from `../shared/data/` by default (or `--ride`,
//! `--log`); a check whose data are absent is skipped with a message.

use std::ffi::OsString;
use std::path::PathBuf;

use anyhow::Result;
use rollguard_calibrate::log::{fresh_poses, read_csv, step_runs, ColumnMap, Row};
use rollguard_core::rollover::static_tip_angle_rad;
use rollguard_core::{Side, Twist};
use rollguard_sim::ride::{read_reference, ride_statistics, ClassRide, RideClass};
use rollguard_sim::scenario::{DEFAULT_PGS_ITERATIONS, MAX_ITERATIONS};
use rollguard_sim::simcheck::{drive_flat, static_tip_angle_deg};
use rollguard_sim::vehicle::PhysicsSettings;
use serde_json::{json, Value};

use crate::args;
use crate::output::num;
use crate::UsageError;

const HELP: &str = "\
rollguard simcheck — hold the simulator to the real robot

USAGE:
    rollguard simcheck [--checks statics,ride,kinematics] [--friction 0.5,0.8,1.2]
                       [--ride FILE] [--log FILE [--track-m B] [--wheel-radius-m R]]...
                       [--steps N] [--json]

OPTIONS:
    --checks LIST       which checks [default: all three]
    --friction LIST     grips to simulate (ride and kinematics) [default: 0.5,0.8,1.2,3]
    --ride FILE         the real ride table [default: ../shared/data/borealtc-asphalt/ride-statistics.csv]
    --log FILE          a Norlab DRIVE CSV log to replay (repeatable) [default: the two of
                        ../shared/data/husky-drive/ with their robots' controller settings]
    --track-m B         the logging robot's controller track (wheel baseline), m, for the
                        last --log [default 0.53846, the wet-grass run's]
    --wheel-radius-m R  its controller's wheel radius, m [default 0.15875]
    --steps N           replay only the first N command steps of each log
    --torque-nm T       wheel motor torque limit of the simulated Husky, N m, for the ride
                        and the kinematics (the ride also runs 200 N m at mu >= 2) [default 60]
    --solver-iterations N  solver iterations (substeps) per 1 ms step, as a
                        scenario's physics.solver_iterations [default 8]
    --pgs-iterations N  contact solver sweeps per iteration, as a scenario's
                        physics.pgs_iterations [default: the scenarios' default]
    --json              print one JSON object instead of tables
    -h, --help          print this help

Exit 0 whatever the verdict; 2 on bad arguments or unreadable data.
";

/// The logs of shared/data/husky-drive with their robots' controller
/// settings (that folder's SOURCES.md: the wet-grass run's config file,
/// and the deflated-tile run's).
const DEFAULT_LOGS: &[(&str, f64, f64)] = &[
    ("../shared/data/husky-drive/wetgrass.csv", 0.53846, 0.15875),
    (
        "../shared/data/husky-drive/deflated-tile.csv",
        0.480865,
        0.161827,
    ),
];
const DEFAULT_RIDE: &str = "../shared/data/borealtc-asphalt/ride-statistics.csv";

#[derive(Debug, Clone)]
struct LogArg {
    path: PathBuf,
    track_m: f64,
    wheel_radius_m: f64,
}

#[derive(Debug)]
struct Args {
    checks: Vec<String>,
    friction: Vec<f64>,
    ride: Option<PathBuf>,
    logs: Vec<LogArg>,
    steps: Option<usize>,
    torque_nm: f64,
    solver_iterations: usize,
    pgs_iterations: usize,
    json: bool,
}

fn parse(argv: Vec<OsString>) -> Result<Option<Args>> {
    let mut p = lexopt::Parser::from_args(argv);
    let mut a = Args {
        checks: vec!["statics".into(), "ride".into(), "kinematics".into()],
        friction: vec![0.5, 0.8, 1.2, 3.0],
        ride: None,
        logs: Vec::new(),
        steps: None,
        torque_nm: 60.0,
        solver_iterations: 8,
        pgs_iterations: DEFAULT_PGS_ITERATIONS,
        json: false,
    };
    while let Some(opt) = args::next(&mut p)? {
        let name = args::long_name(&opt)?;
        match name.as_str() {
            "checks" => {
                a.checks = args::string(&mut p, "checks")?
                    .split(',')
                    .map(|s| s.trim().to_string())
                    .collect();
                for c in &a.checks {
                    if !["statics", "ride", "kinematics"].contains(&c.as_str()) {
                        return Err(UsageError(format!(
                            "--checks: unknown check `{c}` (statics, ride, kinematics)"
                        ))
                        .into());
                    }
                }
            }
            "friction" => {
                let text = args::string(&mut p, "friction")?;
                a.friction = text
                    .split(',')
                    .map(|s| {
                        s.trim()
                            .parse::<f64>()
                            .ok()
                            .filter(|x| x.is_finite() && (0.05..=10.0).contains(x))
                            .ok_or_else(|| {
                                UsageError(format!("--friction: `{s}` is not a grip in [0.05, 10]"))
                            })
                    })
                    .collect::<Result<_, _>>()?;
            }
            "ride" => a.ride = Some(PathBuf::from(p.value()?)),
            "log" => a.logs.push(LogArg {
                path: PathBuf::from(p.value()?),
                track_m: 0.53846,
                wheel_radius_m: 0.15875,
            }),
            "track-m" | "wheel-radius-m" => {
                let x = args::number(&mut p, &name)?;
                if !(x.is_finite() && x > 0.05 && x < 5.0) {
                    return Err(UsageError(format!(
                        "--{name}: expected a length in (0.05, 5) m, found {x}"
                    ))
                    .into());
                }
                let Some(last) = a.logs.last_mut() else {
                    return Err(UsageError(format!(
                        "--{name} applies to the --log before it; give --log first"
                    ))
                    .into());
                };
                if name == "track-m" {
                    last.track_m = x;
                } else {
                    last.wheel_radius_m = x;
                }
            }
            "steps" => a.steps = Some(args::positive_int(&mut p, "steps")?),
            "torque-nm" => {
                let t = args::number(&mut p, "torque-nm")?;
                if !(t.is_finite() && t > 0.0 && t <= 1000.0) {
                    return Err(UsageError(format!(
                        "--torque-nm: expected (0, 1000] N m, found {t}"
                    ))
                    .into());
                }
                a.torque_nm = t;
            }
            "solver-iterations" => a.solver_iterations = iterations(&mut p, "solver-iterations")?,
            "pgs-iterations" => a.pgs_iterations = iterations(&mut p, "pgs-iterations")?,
            "json" => a.json = true,
            "help" => {
                print!("{HELP}");
                return Ok(None);
            }
            _ => return Err(opt.unexpected()),
        }
    }
    Ok(Some(a))
}

/// A number of solver iterations within what scenarios take.
fn iterations(p: &mut lexopt::Parser, name: &str) -> Result<usize> {
    let n = args::positive_int(p, name)?;
    if n > MAX_ITERATIONS {
        return Err(UsageError(format!(
            "--{name}: expected at most {MAX_ITERATIONS}, found {n}"
        ))
        .into());
    }
    Ok(n)
}

/// The physics every check runs: the scenarios' 1 ms step, `a`'s solver.
fn physics(friction: f64, torque_nm: f64, a: &Args) -> PhysicsSettings {
    PhysicsSettings {
        dt_s: 0.001,
        solver_iterations: a.solver_iterations,
        pgs_iterations: a.pgs_iterations,
        friction,
        slope_rad: 0.0,
        wheel_torque_max_nm: torque_nm,
        motor_gain_nms_per_rad: 500.0,
        edge: None,
    }
}

/// Runs the subcommand.
pub fn run(argv: Vec<OsString>) -> Result<()> {
    let Some(a) = parse(argv)? else { return Ok(()) };
    let mut out = serde_json::Map::new();
    if a.checks.iter().any(|c| c == "statics") {
        out.insert("statics".into(), statics(&a)?);
    }
    if a.checks.iter().any(|c| c == "ride") {
        out.insert("ride".into(), ride(&a)?);
    }
    if a.checks.iter().any(|c| c == "kinematics") {
        out.insert("kinematics".into(), kinematics(&a)?);
    }
    if a.json {
        println!("{}", Value::Object(out));
    }
    Ok(())
}

fn statics(a: &Args) -> Result<Value> {
    let quiet = a.json;
    let mut rows = Vec::new();
    if !quiet {
        println!("statics: slope at which the platform at rest tips, simulator vs atan(d/h), deg");
        println!(
            "  {:<22} {:>6} {:>8} {:>8} {:>7}",
            "platform", "side", "sim", "analytic", "error"
        );
    }
    for name in [
        "husky",
        "jackal",
        "husky-mast",
        "husky-ur5e-stowed",
        "jackal-top-box",
    ] {
        let p = rollguard_config::load_platform(name)?.platform;
        // Facing the side or end downhill: yaw 0 puts the front downhill,
        // +90° the right side (REP-103 heading from the fall line).
        for (side, yaw_deg) in [
            (Side::Right, 90.0),
            (Side::Left, -90.0),
            (Side::Front, 0.0),
            (Side::Rear, 180.0),
        ] {
            let want = static_tip_angle_rad(&p, side).to_degrees();
            let got = static_tip_angle_deg(
                &p,
                physics(3.0, 60.0, a),
                f64::to_radians(yaw_deg),
                (want - 6.0).max(0.0),
            );
            if !quiet {
                println!(
                    "  {:<22} {:>6} {:>8.2} {:>8.2} {:>+7.2}",
                    name,
                    side.as_str(),
                    got,
                    want,
                    got - want
                );
            }
            rows.push(json!({"platform": name, "side": side.as_str(), "sim_deg": num(got), "analytic_deg": num(want)}));
        }
    }
    Ok(Value::Array(rows))
}

/// The ride cases: command, duration, the class they produce.
const RIDE_CASES: &[(&str, f64, f64, RideClass)] = &[
    ("straight 0.8 m/s", 0.8, 0.0, RideClass::Straight),
    ("turn in place 0.5 rad/s", 0.0, 0.5, RideClass::TurnInPlace),
    (
        "turn moving 0.35 m/s, 0.35 rad/s",
        0.35,
        0.35,
        RideClass::TurnMoving,
    ),
    (
        "hard turn 1 m/s, 2 rad/s (paper)",
        1.0,
        2.0,
        RideClass::TurnMoving,
    ),
];

/// Real-ride bounds the issue sets at field grips: f_z p5–p95 band and f_y
/// standard deviation, m/s².
const RIDE_BAND_MAX: f64 = 5.0;
const RIDE_FY_SD_MAX: f64 = 3.5;

fn ride(a: &Args) -> Result<Value> {
    let path = a
        .ride
        .clone()
        .unwrap_or_else(|| PathBuf::from(DEFAULT_RIDE));
    let reference = if path.exists() {
        Some(read_reference(&path).map_err(|e| UsageError(e.to_string()))?)
    } else {
        if !a.json {
            println!(
                "ride: {} not found; simulated figures only (pass --ride FILE)",
                path.display()
            );
        }
        None
    };
    // The real envelope: the largest band and sd over every terrain and class
    // with at least 5 s of data.
    let real = reference.as_ref().map(|r| {
        let long: Vec<&ClassRide> = r
            .iter()
            .map(|x| &x.ride)
            .filter(|c| c.seconds >= 5.0)
            .collect();
        (
            long.iter().map(|c| c.fz.band()).fold(0.0, f64::max),
            long.iter().map(|c| c.fy.sd).fold(0.0, f64::max),
        )
    });
    let husky = rollguard_config::load_platform("husky-gazebo")?.platform;
    let mut rows = Vec::new();
    if !a.json {
        println!("\nride: 20-ms IMU statistics on flat ground, simulated Husky (wheels to 2.2 m/s), m/s^2");
        if let Some((b, sd)) = real {
            println!("  real Husky, five terrains (classes >= 5 s): f_z band up to {b:.2}, f_y sd up to {sd:.2}; bound: band <= {RIDE_BAND_MAX}, sd <= {RIDE_FY_SD_MAX}");
        }
        println!(
            "  {:>4} {:>6} {:<34} {:>6} {:>6} {:>6} {:>6} {:>6} {:>6}  verdict",
            "mu", "N m", "case", "wz", "fz p5", "med", "p95", "band", "fy sd"
        );
    }
    let jobs: Vec<(f64, f64, usize)> = a
        .friction
        .iter()
        .flat_map(|&mu| {
            // --torque-nm's motors at every grip; at mu >= 2 also the paper's
            // 200 N m (the judder regime that rejects its ride).
            let mut torques = vec![a.torque_nm];
            if mu >= 2.0 && a.torque_nm != 200.0 {
                torques.push(200.0);
            }
            torques
                .into_iter()
                .flat_map(move |t| (0..RIDE_CASES.len()).map(move |k| (mu, t, k)))
        })
        .collect();
    let results = parallel(&jobs, |&(mu, torque, k)| {
        let (_, v, w, class) = RIDE_CASES[k];
        let s: Vec<_> = drive_flat(
            &husky,
            physics(mu, torque, a),
            &[(0.0, Twist::new(v, w))],
            12.0,
        )
        .into_iter()
        .filter(|x| x.t_s > 2.0)
        .collect();
        ride_statistics(&s).into_iter().find(|c| c.class == class)
    });
    for (&(mu, torque, k), r) in jobs.iter().zip(results) {
        let (case, ..) = RIDE_CASES[k];
        let verdict = match &r {
            Some(c) if c.fz.band() <= RIDE_BAND_MAX && c.fy.sd <= RIDE_FY_SD_MAX => {
                "inside the real range"
            }
            Some(_) => "OUTSIDE the real range",
            None => "no blocks of that class (the skid turn stalls)",
        };
        if !a.json {
            match &r {
                Some(c) => println!(
                    "  {mu:>4} {torque:>6} {case:<34} {:>6.2} {:>6.2} {:>6.2} {:>6.2} {:>6.2} {:>6.2}  {verdict}",
                    c.wz_median_radps, c.fz.p5, c.fz.median, c.fz.p95, c.fz.band(), c.fy.sd
                ),
                None => println!("  {mu:>4} {torque:>6} {case:<34} {:>48}  {verdict}", "—"),
            }
        }
        rows.push(json!({
            "friction": mu, "wheel_torque_max_nm": torque, "case": case,
            "seconds": r.as_ref().map(|c| num(c.seconds)),
            "wz_median_radps": r.as_ref().map(|c| num(c.wz_median_radps)),
            "fz_p5": r.as_ref().map(|c| num(c.fz.p5)), "fz_median": r.as_ref().map(|c| num(c.fz.median)),
            "fz_p95": r.as_ref().map(|c| num(c.fz.p95)), "fz_band": r.as_ref().map(|c| num(c.fz.band())),
            "fy_sd": r.as_ref().map(|c| num(c.fy.sd)), "verdict": verdict,
        }));
    }
    Ok(json!({
        "real_fz_band_max": real.map(|r| num(r.0)),
        "real_fy_sd_max": real.map(|r| num(r.1)),
        "bound_fz_band": RIDE_BAND_MAX, "bound_fy_sd": RIDE_FY_SD_MAX,
        "cases": rows,
    }))
}

/// Runs `f` over `items` on up to two threads (this machine's cores),
/// keeping the order.
fn parallel<T: Sync, R: Send>(items: &[T], f: impl Fn(&T) -> R + Sync) -> Vec<R> {
    let jobs = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .max(1);
    let mut out: Vec<Option<R>> = (0..items.len()).map(|_| None).collect();
    let next = std::sync::atomic::AtomicUsize::new(0);
    let slots = std::sync::Mutex::new(&mut out);
    std::thread::scope(|s| {
        for _ in 0..jobs {
            s.spawn(|| loop {
                let k = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                let Some(item) = items.get(k) else { break };
                let r = f(item);
                if let Ok(mut g) = slots.lock() {
                    g[k] = Some(r);
                }
            });
        }
    });
    out.into_iter().flatten().collect()
}

/// One constant-command step of a log: its window (after the transient)
/// and what the real robot did in it.
#[derive(Clone, Debug)]
struct LogStep {
    cmd: (f64, f64),
    t0_s: f64,
    t1_s: f64,
    /// Mean lidar-ICP turn rate over the window, rad/s.
    w_real: f64,
    /// Mean wheel surface-speed difference u_R − u_L, m/s.
    du_real: f64,
}

/// Seconds dropped at the start of each step (the response transient).
const STEP_SKIP_S: f64 = 2.0;

fn log_steps(rows: &[Row], radius_m: f64) -> Vec<LogStep> {
    let t_start = rows.first().map_or(0.0, |r| r.t_s);
    let mut out = Vec::new();
    for (_, seg) in step_runs(rows) {
        let t0 = seg[0].t_s + STEP_SKIP_S;
        let t1 = seg[seg.len() - 1].t_s;
        if t1 - t0 < 1.0 {
            continue;
        }
        let win: Vec<&Row> = seg.iter().filter(|r| r.t_s >= t0).collect();
        let fresh = fresh_poses(win.iter().copied());
        let (Some(a), Some(b)) = (fresh.first(), fresh.last()) else {
            continue;
        };
        if b.t_s - a.t_s < 1.0 {
            continue;
        }
        let mut dyaw = 0.0;
        for k in 1..fresh.len() {
            dyaw += rollguard_sim::autonomy::wrap(fresh[k].yaw_rad - fresh[k - 1].yaw_rad);
        }
        let du = win
            .iter()
            .map(|r| radius_m * (r.wheels_radps.1 - r.wheels_radps.0))
            .sum::<f64>()
            / win.len() as f64;
        out.push(LogStep {
            cmd: seg[seg.len() / 2].cmd,
            t0_s: t0 - t_start,
            t1_s: t1 - t_start,
            w_real: dyaw / (b.t_s - a.t_s),
            du_real: du,
        });
    }
    out
}

/// Least-squares slope through the origin of y on x.
fn slope(pts: impl Iterator<Item = (f64, f64)>) -> Option<f64> {
    let (mut sxy, mut sxx) = (0.0, 0.0);
    for (x, y) in pts {
        sxy += x * y;
        sxx += x * x;
    }
    (sxx > 1e-9).then(|| sxy / sxx)
}

fn kinematics(a: &Args) -> Result<Value> {
    let logs: Vec<LogArg> = if a.logs.is_empty() {
        DEFAULT_LOGS
            .iter()
            .map(|(p, b, r)| LogArg {
                path: PathBuf::from(p),
                track_m: *b,
                wheel_radius_m: *r,
            })
            .filter(|l| l.path.exists())
            .collect()
    } else {
        a.logs.clone()
    };
    if logs.is_empty() {
        if !a.json {
            println!(
                "\nkinematics: ../shared/data/husky-drive/ not found and no --log given: skipped"
            );
        }
        return Ok(json!({"skipped": "no logs"}));
    }
    let mut per_log = Vec::new();
    for log in &logs {
        per_log.push(kinematics_of(a, log)?);
    }
    Ok(Value::Array(per_log))
}

fn kinematics_of(a: &Args, log: &LogArg) -> Result<Value> {
    let text = std::fs::read_to_string(&log.path)
        .map_err(|e| UsageError(format!("cannot read `{}`: {e}", log.path.display())))?;
    let rows = read_csv(&log.path.display().to_string(), &text, &ColumnMap::DRIVE)
        .map_err(|e| UsageError(e.to_string()))?;
    let mut husky = rollguard_config::load_platform("husky")?.platform;
    // The logging robot's controller: its own baseline and wheel radius
    // (the effective rolling radius of its tyres).
    husky.geometry.wheel_radius_m = log.wheel_radius_m;
    husky.kinematics.controller_track_multiplier = log.track_m / husky.geometry.track_m;
    let mut steps = log_steps(&rows, log.wheel_radius_m);
    if let Some(n) = a.steps {
        steps.truncate(n);
    }
    let Some(end_s) = steps.last().map(|s| s.t1_s) else {
        return Err(UsageError(format!(
            "`{}`: no command steps with lidar-ICP truth",
            log.path.display()
        ))
        .into());
    };
    let t_start = rows.first().map_or(0.0, |r| r.t_s);
    let commands: Vec<(f64, Twist)> = rows
        .iter()
        .map(|r| (r.t_s - t_start, Twist::new(r.cmd.0, r.cmd.1)))
        .take_while(|(t, _)| *t <= end_s)
        .collect();
    let beta_real = slope(
        steps
            .iter()
            .filter(|s| s.cmd.0.abs() < 0.05 && s.w_real.abs() > 0.1)
            .map(|s| (s.w_real, s.du_real)),
    );
    let gain_real = slope(steps.iter().map(|s| (s.cmd.1, s.w_real)));
    let du_real_p99 = percentile_abs(steps.iter().map(|s| s.du_real), 99.0);
    let rms_cmd = rms(steps.iter().map(|s| s.cmd.1 - s.w_real));
    let name = log.path.file_name().map_or_else(
        || log.path.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    );
    if !a.json {
        println!(
            "\nkinematics: {name} ({} steps, {:.0} s, controller track {} m, wheel radius {} m), simulated Husky at {} N m",
            steps.len(),
            end_s,
            log.track_m,
            log.wheel_radius_m,
            a.torque_nm
        );
        println!(
            "  real robot: beta {} m (in place), realised/commanded turn rate {}, |u_R - u_L| p99 {:.3} m/s, command-as-prediction RMS {:.3} rad/s",
            opt(beta_real),
            opt(gain_real),
            du_real_p99,
            rms_cmd
        );
        println!(
            "  {:>5} {:>8} {:>10} {:>12} {:>10}",
            "mu", "beta m", "realised", "|du| p99", "RMS rad/s"
        );
    }
    let frictions: Vec<f64> = a.friction.iter().copied().filter(|m| *m <= 2.0).collect();
    let sims = parallel(&frictions, |&mu| {
        let samples = drive_flat(&husky, physics(mu, a.torque_nm, a), &commands, end_s + 0.5);
        steps
            .iter()
            .map(|s| {
                let w: Vec<&rollguard_sim::ride::ImuSample> = samples
                    .iter()
                    .filter(|x| x.t_s >= s.t0_s && x.t_s <= s.t1_s)
                    .collect();
                let n = w.len().max(1) as f64;
                (
                    w.iter().map(|x| x.gyro_z_radps).sum::<f64>() / n,
                    w.iter().map(|x| x.wheel_mps.1 - x.wheel_mps.0).sum::<f64>() / n,
                )
            })
            .collect::<Vec<(f64, f64)>>()
    });
    let mut fits = Vec::new();
    for (mu, sim) in frictions.iter().zip(&sims) {
        let beta_sim = slope(
            steps
                .iter()
                .zip(sim)
                .filter(|(s, (w, _))| s.cmd.0.abs() < 0.05 && w.abs() > 0.1)
                .map(|(_, (w, du))| (*w, *du)),
        );
        let gain_sim = slope(steps.iter().zip(sim).map(|(s, (w, _))| (s.cmd.1, *w)));
        let du_p99 = percentile_abs(sim.iter().map(|(_, du)| *du), 99.0);
        let err = rms(steps.iter().zip(sim).map(|(s, (w, _))| w - s.w_real));
        if !a.json {
            println!(
                "  {mu:>5} {:>8} {:>10} {:>12.3} {:>10.3}",
                opt(beta_sim),
                opt(gain_sim),
                du_p99,
                err
            );
        }
        fits.push(json!({
            "friction": mu, "beta_m": beta_sim.map(num), "realised_per_commanded": gain_sim.map(num),
            "du_p99_mps": num(du_p99), "turn_rate_rms_radps": num(err),
        }));
    }
    Ok(json!({
        "log": log.path.display().to_string(), "steps": steps.len(), "duration_s": num(end_s),
        "controller_track_m": log.track_m, "wheel_radius_m": log.wheel_radius_m,
        "wheel_torque_max_nm": a.torque_nm,
        "real": {
            "beta_m": beta_real.map(num), "realised_per_commanded": gain_real.map(num),
            "du_p99_mps": num(du_real_p99), "command_rms_radps": num(rms_cmd),
        },
        "simulated": fits,
    }))
}

fn opt(x: Option<f64>) -> String {
    x.map_or("—".to_string(), |x| format!("{x:.3}"))
}

fn rms(x: impl Iterator<Item = f64>) -> f64 {
    let (mut s, mut n) = (0.0, 0usize);
    for v in x {
        s += v * v;
        n += 1;
    }
    if n == 0 {
        f64::NAN
    } else {
        (s / n as f64).sqrt()
    }
}

fn percentile_abs(x: impl Iterator<Item = f64>, q: f64) -> f64 {
    let mut v: Vec<f64> = x.map(f64::abs).collect();
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let pos = q / 100.0 * (v.len() - 1) as f64;
    let i = pos.floor() as usize;
    let j = (i + 1).min(v.len() - 1);
    v[i] + (pos - i as f64) * (v[j] - v[i])
}
