//! `rollguard campaign` and `rollguard sim`: the simulator with the monitor
//! in the loop.

use crate::build_info::build_identity;
use std::ffi::OsString;
use std::io::{IsTerminal, Write};
use std::path::PathBuf;

use anyhow::{Context, Result};
use rollguard_sim::campaign::{
    run_campaign, run_items_with, spec_for, summarize, CampaignResult, ModeSummary,
};
use rollguard_sim::report;
use rollguard_sim::scenario::{Scenario, MAX_COUNTERFACTUAL_HORIZON_S};
use rollguard_sim::shard::{self, Manifest, RunOptions, ShardPlan, ShardSpec};
use rollguard_sim::trial::{run_trial, MonitorChoice};
use serde_json::json;

use crate::args;
use crate::outputs::{self, Inputs, Outputs};
use crate::UsageError;

/// The default scenario, compiled in so `rollguard campaign` works anywhere.
const DEFAULT_SCENARIO: (&str, &str) = (
    "scenarios/paper-40deg.toml",
    include_str!("../../../scenarios/paper-40deg.toml"),
);

const HELP: &str = "\
rollguard campaign — run a scenario's trials in every monitor mode

USAGE:
    rollguard campaign [--scenario FILE] [--monitor off,paper,brake,limit] [--trials N]
                       [--jobs N] [--out DIR] [--json]
                       [--counterfactual] [--counterfactual-horizon-s S] [--shard K/N]
                       [--sweep KEY=V1,V2,...]
    rollguard campaign merge PART_DIR... [--out DIR] [--json]
    rollguard campaign status PART_DIR... [--json]

OPTIONS:
    --scenario FILE   scenario file [default: scenarios/paper-40deg.toml, built in]
    --monitor LIST    modes to run, comma-separated [default: off,paper,brake,limit]; also the
                      baselines lateral-accel (ArduPilot's 0.6 g turn cap), tilt-stop (stop
                      above 10 deg of roll or pitch) and fasm (hector_stability_assistance)
    --trials N        keep the first N trials per command (per platform for random programs)
    --jobs N          worker threads [default: available cores]
    --out DIR         output folder [default: out/<scenario name>/]
    --json            print the JSON summary on stdout instead of the tables
    --counterfactual  score every intervention onset: copy the simulated state there and run
                      the autonomy's own commands unmonitored; needed if that rolls over,
                      close if it tilts past [scoring] close_tip_fraction (default 0.5) of
                      the platform's static tip angle [default: off; costs extra runs]
    --counterfactual-horizon-s S
                      how long each unmonitored branch runs, s, in (0, 60] [default: the
                      scenario's [scoring] counterfactual_horizon_s, else 3]; implies
                      --counterfactual
    --shard K/N       run only shard K of N (1 <= K <= N): the work items (mode, trial), in
                      runs.csv order, whose index is K-1 modulo N; writes a partial
                      (manifest.json, runs.jsonl, timing.json) into --out [default:
                      out/<scenario name>/part-K-of-N/]; a finished shard in --out is
                      skipped, an unfinished one resumed (each finished run is
                      appended to runs.journal.jsonl as it ends)
    --sweep KEY=V1,V2,...
                      run the campaign at each value of one numeric [monitor] setting
                      (rho_max, release_hold_s, load_observer_tau_s, ... by its name in
                      the file, checked as the scenario's [monitor] table is); off runs
                      once, the reference for every value; writes summary.json (a
                      `sweep` table: per value and mode the rollover rate and its 95 %
                      bound, progress and waypoints kept against off, the intervening
                      fraction, with --counterfactual the needless onsets per minute)
                      and sweep.svg into --out, and each value's summary.json and
                      runs.csv into --out/KEY=VALUE/; --monitor must include off; not
                      with --shard
    -h, --help        print this help

`campaign merge` checks that the partials are every shard 1..N of one campaign
(same scenario text, plan, modes, --trials, counterfactual settings, version
and build as this binary) and writes what one process would have written into
--out [default: out/<scenario name>/]; timing fields differ (README).
`campaign status` says, while shards run, which are finished, under way or
not started and what their finished runs show so far (`campaign status --help`).

Writes summary.json, runs.csv, rollovers.svg (Figure 4), trajectory.svg
(Figure 5) and timeline.svg (index and tilt over time) into --out, all
together once every run is done; --out is checked before the first run.
Progress goes to stderr: on a terminal a bar (runs done, rate, time left),
else a line every 10 s or 5 % of the runs (done/total, rate, time left).
";

/// Files `campaign` writes into `--out`.
const OUTPUTS: [&str; 5] = [
    "summary.json",
    "runs.csv",
    "rollovers.svg",
    "trajectory.svg",
    "timeline.svg",
];

/// Seconds between progress lines when stderr is not a terminal.
const PROGRESS_LINE_EVERY_S: f64 = 10.0;
/// Fraction of the runs between progress lines when stderr is not a terminal.
const PROGRESS_LINE_FRACTION: f64 = 0.05;

/// A duration for a progress line: `42 s`, `3 min 05 s`, `2 h 10 min`.
fn duration_text(s: f64) -> String {
    if !s.is_finite() {
        return "?".into();
    }
    let s = s.max(0.0).round() as u64;
    match s {
        0..=99 => format!("{s} s"),
        100..=3599 => format!("{} min {:02} s", s / 60, s % 60),
        _ => format!("{} h {:02} min", s / 3600, (s % 3600) / 60),
    }
}

/// Progress for a campaign: on a terminal an indicatif bar (runs done of
/// the total, rate, time left); on anything else (a pipe, a file, CI) a line
/// at most every [`PROGRESS_LINE_EVERY_S`] and at every
/// [`PROGRESS_LINE_FRACTION`] of the runs, and at the end.
pub(crate) struct Progress {
    /// The terminal's bar; `None` off a terminal.
    bar: Option<indicatif::ProgressBar>,
    started: std::time::Instant,
    /// Time of the last line, s since `started`, and the runs done then.
    last: std::sync::Mutex<(f64, usize)>,
}

/// The bar's layout: elapsed time, bar, runs, rate and time left.
const BAR_TEMPLATE: &str = "{elapsed_precise} [{bar:40}] {pos}/{len} runs, {rate}, {eta} left";

impl Progress {
    /// Progress for `total` runs; a bar if `tty`.
    pub(crate) fn new(tty: bool, total: usize) -> Self {
        let bar = tty.then(|| {
            let bar = indicatif::ProgressBar::new(total as u64);
            // The template is a constant: it parses, or the bar falls back
            // to indicatif's default layout rather than failing a campaign.
            if let Ok(style) = indicatif::ProgressStyle::with_template(BAR_TEMPLATE) {
                bar.set_style(style.progress_chars("#>-").with_key(
                    "rate",
                    |s: &indicatif::ProgressState, w: &mut dyn std::fmt::Write| {
                        let _ = write!(w, "{:.2} runs/s", s.per_sec());
                    },
                ));
            }
            // Elapsed time and the estimate move between runs too.
            bar.enable_steady_tick(std::time::Duration::from_secs(1));
            bar
        });
        Self {
            bar,
            started: std::time::Instant::now(),
            last: std::sync::Mutex::new((0.0, 0)),
        }
    }

    pub(crate) fn update(&self, done: usize, total: usize) {
        if let Some(bar) = &self.bar {
            bar.set_length(total as u64);
            // Worker threads report out of order: never step back.
            if done as u64 > bar.position() {
                bar.set_position(done as u64);
            }
            if done >= total {
                bar.finish();
            }
            return;
        }
        self.line(done, total);
    }

    /// Ends the bar (if any) before anything else is printed: its ticker
    /// would otherwise redraw over the tables.
    pub(crate) fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish();
        }
    }

    /// A progress line off a terminal, if one is due.
    fn line(&self, done: usize, total: usize) {
        let Ok(mut last) = self.last.lock() else {
            return;
        };
        let now_s = self.started.elapsed().as_secs_f64();
        let step = ((total as f64 * PROGRESS_LINE_FRACTION).ceil() as usize).max(1);
        let due =
            done == total || now_s - last.0 >= PROGRESS_LINE_EVERY_S || done / step > last.1 / step;
        if !due || done <= last.1 {
            return;
        }
        *last = (now_s, done);
        let rate = done as f64 / now_s.max(1e-9);
        let left = if done == total {
            format!("done in {}", duration_text(now_s))
        } else {
            format!("about {} left", duration_text((total - done) as f64 / rate))
        };
        let mut err = std::io::stderr().lock();
        let _ = writeln!(
            err,
            "rollguard campaign: {done}/{total} runs ({:.0} %), {rate:.2} runs/s, {left}",
            100.0 * done as f64 / total.max(1) as f64
        );
    }
}

const SIM_HELP: &str = "\
rollguard sim — run one trial of a scenario and print what happened

USAGE:
    rollguard sim [--scenario FILE] --trial K [--monitor MODE] [--log run.mcap] [--json]

OPTIONS:
    --scenario FILE   scenario file [default: scenarios/paper-40deg.toml, built in]
    --trial K         which trial (0-based, as in runs.csv)
    --monitor MODE    off | paper | brake | limit [default: limit, the monitor's default]
    --log FILE        record the trial as a ROS 2 MCAP bag (/cmd_vel_in, /cmd_vel_out,
                      /odom, /imu, /tf, /rollguard/state)
    --json            one-line JSON instead of pretty JSON
";

/// The scenario's source name (its path as given, or the built-in one's) and
/// its text, read as [`Scenario::load`] reads it.
fn scenario_text(path: &Option<PathBuf>) -> Result<(String, String)> {
    Ok(match path {
        Some(p) => (
            p.display().to_string(),
            rollguard_config::read_text(p, rollguard_config::MAX_TOML_BYTES, "TOML file")?,
        ),
        None => (DEFAULT_SCENARIO.0.into(), DEFAULT_SCENARIO.1.into()),
    })
}

fn load_scenario(path: &Option<PathBuf>) -> Result<Scenario> {
    Ok(match path {
        Some(p) => Scenario::load(p).map_err(|e| UsageError(e.to_string()))?,
        None => Scenario::parse(DEFAULT_SCENARIO.0, DEFAULT_SCENARIO.1)
            .map_err(|e| UsageError(e.to_string()))?,
    })
}

fn parse_modes(s: &str) -> Result<Vec<MonitorChoice>> {
    let mut modes = Vec::new();
    for part in s.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        let m = MonitorChoice::parse(part).ok_or_else(|| {
            UsageError(format!(
                "--monitor: expected off, paper, brake, limit, lateral-accel, tilt-stop or fasm, found `{part}`"
            ))
        })?;
        if !modes.contains(&m) {
            modes.push(m);
        }
    }
    if modes.is_empty() {
        return Err(UsageError("--monitor: no mode given".into()).into());
    }
    Ok(modes)
}

/// Runs `rollguard campaign` (and `campaign merge`, `campaign status`).
pub fn run(argv: Vec<OsString>) -> Result<()> {
    match argv.first().and_then(|a| a.to_str()) {
        Some("merge") => return run_merge(argv.into_iter().skip(1).collect()),
        Some("status") => return crate::campaign_status::run(argv.into_iter().skip(1).collect()),
        _ => {}
    }
    let mut p = lexopt::Parser::from_args(argv);
    let (mut scenario_path, mut modes, mut trials, mut jobs, mut out, mut as_json) = (
        None,
        MonitorChoice::DEFAULT.to_vec(),
        None,
        None,
        None,
        false,
    );
    let (mut counterfactual, mut horizon_s, mut shard_spec) = (false, None, None);
    let mut sweep = None;
    while let Some(opt) = args::next(&mut p)? {
        let name = args::long_name(&opt)?;
        match name.as_str() {
            "scenario" => scenario_path = Some(PathBuf::from(p.value()?)),
            "shard" => {
                let s = args::string(&mut p, "shard")?;
                shard_spec = Some(ShardSpec::parse(&s).map_err(|e| UsageError(e.to_string()))?);
            }
            "counterfactual" => counterfactual = true,
            "sweep" => sweep = Some(crate::sweep::Sweep::parse(&args::string(&mut p, "sweep")?)?),
            "counterfactual-horizon-s" => {
                let h = args::number(&mut p, "counterfactual-horizon-s")?;
                if !(h > 0.0 && h <= MAX_COUNTERFACTUAL_HORIZON_S) {
                    return Err(UsageError(format!(
                        "--counterfactual-horizon-s: expected a number of seconds in (0, 60], found {h}"
                    ))
                    .into());
                }
                horizon_s = Some(h);
                counterfactual = true;
            }
            "monitor" => modes = parse_modes(&args::string(&mut p, "monitor")?)?,
            "trials" => trials = Some(args::positive_int(&mut p, "trials")?),
            "jobs" => jobs = Some(args::positive_int(&mut p, "jobs")?),
            "out" => out = Some(PathBuf::from(p.value()?)),
            "json" => as_json = true,
            "help" => {
                print!("{HELP}");
                return Ok(());
            }
            _ => return Err(opt.unexpected()),
        }
    }
    let (source, text) = scenario_text(&scenario_path)?;
    let options = RunOptions {
        modes: modes.clone(),
        trials_limit: trials,
        counterfactual,
        horizon_s,
    };
    let jobs = jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let mut inputs = Inputs::default();
    if let Some(p) = &scenario_path {
        inputs.add(p);
    }
    if let (Some(spec), None) = (shard_spec, &sweep) {
        // A shard draws the plan without holding the trials of other
        // shards: its memory grows with the shard, not the campaign.
        let plan = ShardPlan::expand(&source, &text, &options, spec)
            .map_err(|e| UsageError(e.to_string()))?;
        let out = out.unwrap_or_else(|| {
            PathBuf::from("out")
                .join(&plan.scenario.name)
                .join(format!("part-{}-of-{}", spec.k, spec.n))
        });
        let manifest = Manifest::new(
            &plan,
            Some(&source),
            &text,
            &options,
            env!("CARGO_PKG_VERSION"),
            &build_identity(),
        );
        return run_shard(&plan, manifest, jobs, &inputs, &out, as_json);
    }
    let scenario = options
        .whole_plan(&source, &text)
        .map_err(|e| UsageError(e.to_string()))?;
    if let Some(sweep) = &sweep {
        if shard_spec.is_some() {
            return Err(UsageError(
                "--sweep cannot be combined with --shard: run each value as its own sharded \
                 campaign (a copy of the scenario with the value in its [monitor] table)"
                    .into(),
            )
            .into());
        }
        let out =
            out.unwrap_or_else(|| PathBuf::from("out").join(format!("{}-sweep", scenario.name)));
        let plan = crate::sweep::Plan {
            base: &scenario,
            source: &source,
            text: &text,
            trials,
            modes: &modes,
            jobs,
        };
        return crate::sweep::run(&plan, sweep, &inputs, &out, as_json);
    }
    let out = out.unwrap_or_else(|| PathBuf::from("out").join(&scenario.name));
    outputs::prepare_dir(&inputs, "--out", &out, &OUTPUTS)?;
    let tty = std::io::stderr().is_terminal();
    if !tty {
        eprintln!(
            "rollguard campaign: {} — {} runs ({} trials × {} modes) on {jobs} jobs",
            scenario.name,
            scenario.trials.len() * modes.len(),
            scenario.trials.len(),
            modes.len()
        );
    }
    let bar = Progress::new(tty, scenario.trials.len() * modes.len());
    let progress = |done: usize, total: usize| bar.update(done, total);
    let result = run_campaign(&scenario, &modes, jobs, &progress)?;
    bar.finish();
    write_outputs(&scenario, &modes, &result, &inputs, &out, as_json)
}

/// Runs one shard into `out`, or skips it if `out` holds it finished.
fn run_shard(
    plan: &ShardPlan,
    manifest: Manifest,
    jobs: usize,
    inputs: &Inputs,
    out: &std::path::Path,
    as_json: bool,
) -> Result<()> {
    outputs::prepare_dir(
        inputs,
        "--out",
        out,
        &[
            shard::MANIFEST,
            shard::RUNS,
            shard::TIMING,
            shard::JOURNAL,
            shard::LOCK,
        ],
    )?;
    let scenario = &plan.scenario;
    let spec = manifest.shard;
    // Held to the end of this function: one process runs a shard's folder.
    let _lock = lock_shard(out, &format!("{}/{}", spec.k, spec.n))?;
    let report = |skipped: bool, runs: usize, wall_s: f64| {
        if as_json {
            println!(
                "{}",
                json!({"scenario": scenario.name, "shard": format!("{}/{}", spec.k, spec.n),
                       "runs": runs, "skipped": skipped, "wall_s": wall_s,
                       "out": out.display().to_string()})
            );
        } else if skipped {
            println!(
                "rollguard campaign: {} shard {}/{} is already finished in {}; skipped",
                scenario.name,
                spec.k,
                spec.n,
                out.display()
            );
        } else {
            println!(
                "rollguard campaign: {} shard {}/{} — {runs} of {} runs, {wall_s:.1} s wall; partial in {}",
                scenario.name,
                spec.k,
                spec.n,
                manifest.total_items,
                out.display()
            );
        }
    };
    if shard::finished(out, &manifest)
        .map_err(|e| UsageError(format!("--out: {e}; choose another folder for this shard")))?
    {
        report(true, manifest.items.len(), 0.0);
        return Ok(());
    }
    // Unfinished (or absent): run it, resuming from the journal of a crashed
    // attempt. The old manifest goes first, so that a crash from here on
    // leaves a folder that reads as unfinished.
    let old = out.join(shard::MANIFEST);
    if old.exists() {
        std::fs::remove_file(&old).with_context(|| format!("removing {}", old.display()))?;
    }
    let expected = |item: usize| {
        plan.work(item)
            .and_then(|(m, t)| Some((m, scenario.trials.get(t)?.index)))
    };
    let journal_path = out.join(shard::JOURNAL);
    let mut resumed = match std::fs::read_to_string(&journal_path) {
        Ok(text) => shard::read_journal(&journal_path, &text, &manifest),
        Err(_) => Vec::new(),
    };
    if resumed
        .iter()
        .any(|(i, r)| expected(*i) != Some((r.mode, r.trial)))
    {
        resumed.clear();
    }
    // The journal restarts with what it held that is still good.
    let mut journal_text = shard::journal_header(&manifest);
    for (i, r) in &resumed {
        journal_text.push_str(&shard::journal_line(*i, r));
    }
    std::fs::write(&journal_path, &journal_text)
        .with_context(|| format!("writing {}", journal_path.display()))?;
    let journal = std::sync::Mutex::new(
        std::fs::OpenOptions::new()
            .append(true)
            .open(&journal_path)
            .with_context(|| format!("opening {}", journal_path.display()))?,
    );
    let todo: Vec<usize> = manifest
        .items
        .iter()
        .copied()
        .filter(|i| resumed.binary_search_by_key(i, |(j, _)| *j).is_err())
        .collect();
    let work = todo
        .iter()
        .map(|&i| plan.work(i))
        .collect::<Option<Vec<_>>>()
        .ok_or_else(|| {
            anyhow::anyhow!(
                "shard {}/{}: its plan does not hold every item it lists",
                spec.k,
                spec.n
            )
        })?;
    let tty = std::io::stderr().is_terminal();
    if !tty {
        eprintln!(
            "rollguard campaign: {} shard {}/{} — {} of {} runs on {jobs} jobs{}",
            scenario.name,
            spec.k,
            spec.n,
            manifest.items.len(),
            manifest.total_items,
            if resumed.is_empty() {
                String::new()
            } else {
                format!(", {} of them done before (journal)", resumed.len())
            }
        );
    }
    let bar = Progress::new(tty, work.len());
    let progress = |done: usize, total: usize| bar.update(done, total);
    let failed = std::sync::atomic::AtomicBool::new(false);
    let stream = |i: usize, run: &rollguard_sim::campaign::Run| {
        let Some(&item) = todo.get(i) else { return };
        let line = shard::journal_line(item, run);
        let ok = journal
            .lock()
            .is_ok_and(|mut f| f.write_all(line.as_bytes()).is_ok());
        if !ok {
            failed.store(true, std::sync::atomic::Ordering::Relaxed);
        }
    };
    let fresh = run_items_with(scenario, &work, jobs, &progress, &stream)?;
    bar.finish();
    if failed.load(std::sync::atomic::Ordering::Relaxed) {
        // The journal only saves work from a crash; the runs are in memory.
        eprintln!(
            "rollguard campaign: warning: appending to {} failed (disk full?); writing the shard whole",
            journal_path.display()
        );
    }
    if fresh.runs.len() != todo.len() {
        anyhow::bail!(
            "shard {}/{}: {} runs came back for {} items",
            spec.k,
            spec.n,
            fresh.runs.len(),
            todo.len()
        );
    }
    let mut runs: Vec<(usize, rollguard_sim::campaign::Run)> = resumed;
    runs.extend(todo.iter().copied().zip(fresh.runs));
    runs.sort_by_key(|(i, _)| *i);
    let result = CampaignResult {
        runs: runs.into_iter().map(|(_, r)| r).collect(),
        wall_s: fresh.wall_s,
        jobs: fresh.jobs,
    };
    let mut written = Outputs::new(inputs, "--out");
    for (name, text) in shard::part_files(&manifest, &result) {
        written.write(&out.join(name), text)?;
    }
    written.commit()?;
    std::fs::remove_file(&journal_path)
        .with_context(|| format!("removing {}", journal_path.display()))?;
    report(false, result.runs.len(), result.wall_s);
    Ok(())
}

/// Takes the exclusive lock on `out`'s [`shard::LOCK`], waiting while
/// another process holds it, and writes this process's id into it. Where
/// the folder's file system cannot lock (some network mounts), says so and
/// runs unprotected rather than not at all.
fn lock_shard(out: &std::path::Path, shard_name: &str) -> Result<Option<std::fs::File>> {
    let path = out.join(shard::LOCK);
    let mut file = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .read(true)
        .write(true)
        .open(&path)
        .with_context(|| format!("opening {}", path.display()))?;
    match file.try_lock() {
        Ok(()) => {}
        Err(std::fs::TryLockError::WouldBlock) => {
            let holder = std::fs::read_to_string(&path).unwrap_or_default();
            let holder = holder.trim();
            eprintln!(
                "rollguard campaign: shard {shard_name} in {} is being run by another process{}; \
                 waiting for it to end",
                out.display(),
                if holder.is_empty() {
                    String::new()
                } else {
                    format!(" (pid {holder})")
                }
            );
            file.lock()
                .with_context(|| format!("waiting for the lock on {}", path.display()))?;
        }
        Err(std::fs::TryLockError::Error(e)) => {
            eprintln!(
                "rollguard campaign: warning: cannot lock {} ({e}); a second run of this shard \
                 into the same folder would not be noticed",
                path.display()
            );
            return Ok(None);
        }
    }
    file.set_len(0)
        .and_then(|()| file.write_all(format!("{}\n", std::process::id()).as_bytes()))
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(Some(file))
}

/// Runs `rollguard campaign merge`.
fn run_merge(argv: Vec<OsString>) -> Result<()> {
    let mut p = lexopt::Parser::from_args(argv);
    let (mut dirs, mut out, mut as_json) = (Vec::<PathBuf>::new(), None, false);
    while let Some(opt) = args::next(&mut p)? {
        match opt {
            args::Opt::Value(v) => dirs.push(PathBuf::from(v)),
            _ => match args::long_name(&opt)?.as_str() {
                "out" => out = Some(PathBuf::from(p.value()?)),
                "json" => as_json = true,
                "help" => {
                    print!("{HELP}");
                    return Ok(());
                }
                _ => return Err(opt.unexpected()),
            },
        }
    }
    if dirs.is_empty() {
        return Err(UsageError(format!(
            "campaign merge: no partial folders given\n\n{HELP}"
        ))
        .into());
    }
    let bad = |e: shard::PartError| UsageError(format!("campaign merge: {e}"));
    let mut parts = Vec::new();
    let mut inputs = Inputs::default();
    for d in &dirs {
        if !d.is_dir() {
            return Err(UsageError(format!(
                "campaign merge: `{}` is not a folder (expected a shard's --out)",
                d.display()
            ))
            .into());
        }
        for name in [shard::MANIFEST, shard::RUNS, shard::TIMING] {
            inputs.add(&d.join(name));
        }
        parts.push(shard::read_part(d).map_err(bad)?);
    }
    let merged = shard::merge(parts).map_err(bad)?;
    let here = build_identity();
    if merged.manifest.build != here {
        return Err(UsageError(format!(
            "campaign merge: the shards were run by `{}`, this is `{here}`: merge with the binary \
             that ran them (it reruns one trial per mode for the plots)",
            merged.manifest.build
        ))
        .into());
    }
    let out = out.unwrap_or_else(|| PathBuf::from("out").join(&merged.scenario.name));
    outputs::prepare_dir(&inputs, "--out", &out, &OUTPUTS)?;
    write_outputs(
        &merged.scenario,
        &merged.modes,
        &merged.result,
        &inputs,
        &out,
        as_json,
    )
}

/// Writes a campaign's outputs into `out` and prints its tables (or the
/// JSON summary): the same for one process and for merged shards.
fn write_outputs(
    scenario: &Scenario,
    modes: &[MonitorChoice],
    result: &CampaignResult,
    inputs: &Inputs,
    out: &std::path::Path,
    as_json: bool,
) -> Result<()> {
    let summaries = summarize(result, modes);
    let summary = report::summary_json(scenario, result, &summaries);

    // Plots of one trial: the first whose unmonitored run rolled (else the first).
    let pick = result
        .runs
        .iter()
        .find(|r| r.mode == MonitorChoice::Off && r.result.rolled)
        .map_or(0, |r| r.trial);
    let mut traces = Vec::new();
    let mut rho_max = Vec::new();
    if let Some(t) = scenario.trial_by_index(pick) {
        for &m in modes {
            let spec = spec_for(scenario, t, m, true);
            rho_max.push((m, spec.effective_settings().map(|s| s.rho_max)));
            traces.push((m, run_trial(&spec)?));
        }
    }
    let title = format!("trial {pick}");
    let monitored = traces
        .iter()
        .find(|(m, _)| *m == MonitorChoice::Limit)
        .or_else(|| traces.iter().find(|(m, _)| *m == MonitorChoice::Brake))
        .or_else(|| traces.iter().find(|(m, _)| *m != MonitorChoice::Off))
        .or(traces.first());
    let unmonitored = traces
        .iter()
        .find(|(m, _)| *m == MonitorChoice::Off)
        .map(|(_, r)| r);
    let mut files = vec![
        (
            "summary.json",
            serde_json::to_string_pretty(&summary)? + "\n",
        ),
        ("runs.csv", report::runs_csv(scenario, result)),
        (
            "rollovers.svg",
            report::rollovers_svg(scenario, result, modes)?,
        ),
        ("trajectory.svg", report::trajectory_svg(&title, &traces)?),
    ];
    if let Some(m) = monitored {
        let limits = report::TimelineLimits {
            // The monitored mode's own limit; an unmonitored pick (only `off`
            // run) shows the scenario's.
            rho_max: rho_max
                .iter()
                .find(|(mode, _)| *mode == m.0)
                .and_then(|(_, r)| *r)
                .unwrap_or(scenario.monitor.rho_max),
            rollover_tilt_deg: scenario.rollover_tilt_rad.to_degrees(),
        };
        files.push((
            "timeline.svg",
            report::timeline_svg(&title, m, unmonitored, limits)?,
        ));
    }
    let mut written = Outputs::new(inputs, "--out");
    for (name, text) in &files {
        written.write(&out.join(name), text)?;
    }
    written.commit()?;

    if as_json {
        println!("{summary}");
        return Ok(());
    }
    println!(
        "rollguard campaign: {} — {} trials × {} modes, {} jobs, {:.1} s wall",
        scenario.name,
        scenario.trials.len(),
        modes.len(),
        result.jobs,
        result.wall_s
    );
    let by = |title: &str, key: &str| {
        if let Some(obj) = summary[key].as_object() {
            println!("\nrollovers per {title}");
            // Columns as wide as the longest key and mode name.
            let kw = obj
                .keys()
                .map(|k| k.len())
                .chain([title.len()])
                .max()
                .unwrap_or(10);
            print!("  {title:>kw$}");
            for m in modes {
                print!(" {:>w$}", m.as_str(), w = m.as_str().len().max(7));
            }
            println!();
            for (k, v) in obj {
                print!("  {k:>kw$}");
                for m in modes {
                    let w = m.as_str().len().max(7);
                    print!(" {:>w$}", v[m.as_str()].as_u64().unwrap_or(0));
                }
                println!();
            }
        }
    };
    by("turn rate", "rollovers_by_turn_rate");
    by("speed", "rollovers_by_speed");
    if summary["rollovers_by_turn_rate"].is_null() {
        by("slope band", "rollovers_by_slope_deg");
        by("platform", "rollovers_by_platform");
    }
    println!("\n  mode            runs  rolled (pitch)  95% bound  max tilt  mean dist  intervening  progress vs off");
    for m in &summaries {
        println!(
            "  {:<14} {:>5} {:>7} {:>7} {:>9.2}% {:>8.1}° {:>8.1} m {:>11.1}% {:>16}",
            m.mode.as_str(),
            m.runs,
            m.rollovers,
            format!("({})", m.pitch_overs),
            100.0 * m.rollover_rate_upper_95,
            m.max_tilt_deg,
            m.mean_distance_m,
            100.0 * m.intervention_fraction,
            m.relative_progress
                .map_or("—".to_string(), |p| format!("{:.0}%", 100.0 * p))
        );
    }
    if scenario.score_interventions {
        println!(
            "\n  intervention onsets, each scored by {} s of the autonomy's own commands unmonitored",
            scenario.counterfactual.horizon_s
        );
        println!("  mode            onsets  needed (95% bounds)      close  needless/min  to stop: mean   max");
        let pct = |x: Option<f64>| x.map_or("—".to_string(), |p| format!("{:.1}%", 100.0 * p));
        let secs = |x: Option<f64>| x.map_or("—".to_string(), |p| format!("{p:.2} s"));
        for m in summaries.iter().filter(|m| m.mode != MonitorChoice::Off) {
            let c = m.scores;
            println!(
                "  {:<14} {:>7} {:>7} {:>16} {:>7} {:>13} {:>14} {:>7}",
                m.mode.as_str(),
                m.intervention_onsets,
                pct(c.and_then(|c| c.needed_fraction())),
                c.map_or("—".to_string(), |c| format!(
                    "({:.1}–{:.1}%)",
                    100.0 * rollguard_sim::campaign::lower_bound_95(c.needed, c.scored),
                    100.0 * rollguard_sim::campaign::upper_bound_95(c.needed, c.scored)
                )),
                pct(c.and_then(|c| c.close_fraction())),
                c.map_or("—".to_string(), |c| format!("{:.2}", c.needless_per_min)),
                secs(m.mean_time_to_stop_s),
                secs(m.max_time_to_stop_s),
            );
        }
    }
    // Where the price is paid: per platform, and by whether the told grip
    // guarantees a stop on the trial's slope (the sound modes brake where it
    // does not, by design).
    let monitored: Vec<&str> = modes
        .iter()
        .filter(|m| **m != MonitorChoice::Off)
        .map(|m| m.as_str())
        .collect();
    let has_off = modes.contains(&MonitorChoice::Off);
    for (title, key) in [("platform", "by_platform"), ("told grip", "by_told_grip")] {
        let Some(obj) = summary[key].as_object().filter(|o| has_off && o.len() > 1) else {
            continue;
        };
        println!("\n  distance kept where off survived, rolled / runs, per {title}");
        let kw = obj
            .keys()
            .map(|k| k.len())
            .max()
            .unwrap_or(10)
            .max(title.len());
        print!("  {title:>kw$}");
        for m in &monitored {
            print!(" {m:>18}");
        }
        println!();
        for (k, v) in obj {
            print!("  {k:>kw$}");
            for m in &monitored {
                let g = &v[*m];
                let kept = g["distance_kept"]
                    .as_f64()
                    .map_or("—".to_string(), |x| format!("{:.0}%", 100.0 * x));
                let cell = format!(
                    "{kept} ({}/{})",
                    g["rollovers"].as_u64().unwrap_or(0),
                    g["runs"].as_u64().unwrap_or(0)
                );
                print!(" {cell:>18}");
            }
            println!();
        }
    }
    print_reasons(&summaries);
    let t = &summary["timing"];
    println!(
        "\n  real-time factor {:.1}× per core, {:.1}× wall; outputs in {}",
        t["real_time_factor_per_core"].as_f64().unwrap_or(0.0),
        t["real_time_factor_wall"].as_f64().unwrap_or(0.0),
        out.display()
    );
    Ok(())
}

/// Why each monitored mode intervened: its intervening ticks by the
/// decisions' reason, as shares, the reasons most ticks had first.
fn print_reasons(summaries: &[ModeSummary]) {
    let monitored: Vec<&ModeSummary> = summaries
        .iter()
        .filter(|m| m.mode != MonitorChoice::Off && m.intervening_ticks > 0)
        .collect();
    if monitored.is_empty() {
        return;
    }
    let share = |m: &ModeSummary, k: usize| {
        m.intervening_by_reason.get(k).copied().unwrap_or(0) as f64 / m.intervening_ticks as f64
    };
    // Ordered by the shares summed over the modes, so that a baseline
    // that stops on most ticks does not put its one reason first.
    let weight = |k: usize| monitored.iter().map(|m| share(m, k)).sum::<f64>();
    let mut kinds: Vec<usize> = (0..rollguard_core::REASON_KINDS)
        .filter(|&k| weight(k) > 0.0)
        .collect();
    kinds.sort_by(|&a, &b| weight(b).total_cmp(&weight(a)));
    println!("\n  intervening ticks by reason (share of each mode's)");
    print!("  {:<24}", "reason");
    for m in &monitored {
        print!(" {:>14}", m.mode.as_str());
    }
    println!();
    for k in kinds {
        let code = rollguard_core::Reason::CODES.get(k).copied().unwrap_or("?");
        print!("  {code:<24}");
        for m in &monitored {
            let cell = format!("{:.1}%", 100.0 * share(m, k));
            print!(" {cell:>14}");
        }
        println!();
    }
}

/// Runs `rollguard sim`.
pub fn run_sim(argv: Vec<OsString>) -> Result<()> {
    let mut p = lexopt::Parser::from_args(argv);
    let (mut scenario_path, mut trial, mut mode, mut as_json) =
        (None, None, MonitorChoice::Limit, false);
    let mut log: Option<PathBuf> = None;
    while let Some(opt) = args::next(&mut p)? {
        let name = args::long_name(&opt)?;
        match name.as_str() {
            "scenario" => scenario_path = Some(PathBuf::from(p.value()?)),
            "trial" => {
                let s = args::string(&mut p, "trial")?;
                trial = Some(s.parse::<usize>().map_err(|_| {
                    UsageError(format!("--trial: expected a whole number, found `{s}`"))
                })?);
            }
            "monitor" => {
                let s = args::string(&mut p, "monitor")?;
                mode = MonitorChoice::parse(&s).ok_or_else(|| {
                    UsageError(format!(
                        "--monitor: expected off, paper, brake, limit, lateral-accel, tilt-stop or fasm, found `{s}`"
                    ))
                })?;
            }
            "json" => as_json = true,
            "log" => log = Some(PathBuf::from(p.value()?)),
            "help" => {
                print!("{SIM_HELP}");
                return Ok(());
            }
            _ => return Err(opt.unexpected()),
        }
    }
    let scenario = load_scenario(&scenario_path)?;
    let mut inputs = Inputs::default();
    if let Some(p) = &scenario_path {
        inputs.add(p);
    }
    if let Some(path) = &log {
        outputs::prepare_file(&inputs, "--log", path)?;
    }
    let k = trial
        .ok_or_else(|| UsageError(format!("missing required option --trial\n\n{SIM_HELP}")))?;
    let t = scenario.trial_by_index(k).ok_or_else(|| {
        UsageError(format!(
            "--trial: {k} is out of range, the scenario has {} trials",
            scenario.trials.len()
        ))
    })?;
    let spec = spec_for(&scenario, t, mode, log.is_some());
    let r = run_trial(&spec)?;
    let logged = match &log {
        Some(path) => {
            let mut written = Outputs::new(&inputs, "--log");
            let made = rollguard_sim::record::metadata(&spec, &t.platform_name, &scenario.name, k);
            let n = rollguard_sim::record::write_bag(&written.stage(path)?, &r, &made)
                .with_context(|| format!("writing {}", path.display()))?;
            written.commit()?;
            Some(n)
        }
        None => None,
    };
    let obj = json!({
        "log": log.as_ref().map(|p| p.display().to_string()), "log_messages": logged,
        "scenario": scenario.name, "trial": k, "monitor": mode.as_str(), "platform": t.platform_name,
        "slope_deg": t.physics.slope_rad.to_degrees(), "friction": t.physics.friction,
        "start_heading_deg": t.start_yaw_rad.to_degrees(), "program": t.program.kind(),
        "rolled": r.rolled, "roll_time_s": r.roll_time_s, "max_tilt_deg": r.max_tilt_deg,
        "distance_m": r.distance_m, "sim_time_s": r.sim_time_s, "intervention_fraction": r.intervention_fraction,
        "wheel_liftoff_s": r.liftoff_s, "wall_s": r.wall_s, "real_time_factor": r.sim_time_s / r.wall_s.max(1e-9),
    });
    if as_json {
        println!("{obj}");
    } else {
        println!("{}", serde_json::to_string_pretty(&obj)?);
    }
    Ok(())
}
