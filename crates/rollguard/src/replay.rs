//! `rollguard replay`: the monitor over a recorded bag, as if it had been
//! in the loop.

use std::ffi::OsString;
use std::path::PathBuf;

use anyhow::{Context, Result};
use serde_json::json;

use crate::outputs::{self, Inputs, Outputs};
use crate::{args, UsageError};

const HELP: &str = "\
rollguard replay — run the monitor over a recorded ROS 2 bag (MCAP, CDR)

USAGE:
    rollguard replay BAG.mcap [--platform NAME|FILE] [--config monitor.toml]
                     [--out DIR] [--json]

The platform and the monitor settings are the bag's own when it says how it
was made (`rollguard sim --log` records them in a `rollguard` metadata
record); --platform and --config override them; else the node's defaults
(husky-a200-ros2, the Husky on Clearpath's ROS 2 stack, and the default
monitor settings), so that a bag replays as `rollguard node` would have run.

Feeds the bag's commands (cmd_vel_in: TwistStamped or Twist), odometry (odom)
and IMU (imu) through the same supervisor and Monitor::step the node runs,
in log-time order, ticking on every command and at the node's rate. Topic
names, rate, timeouts and monitor settings come from --config ([node] and
[monitor]) as for `rollguard node`.

A gap in the log (no message on these topics) is replayed as a gap: ticks
go on at the node's rate until every input's timeout plus one tick has
passed (so the fail-safe shows), then resume at the next message; each gap
is listed. Messages logged at the same instant give one tick.

Prints every stretch in which it would have intervened, with why, and every
gap. Writes to --out (default out/replay/<bag name>/): summary.json,
index.svg (index against rho_max, speed and turn rate over time,
interventions shaded, gaps cut to a grey band) and replay.mcap (the original messages plus
/rollguard/replay/cmd_vel_out and /rollguard/replay/state). The outputs
appear together when all are written; --out may not hold the input bag.

Exit 0 whatever it finds; 1 if the outputs cannot be written; 2 on bad
arguments, a missing, unreadable or bad bag, platform or configuration file,
a bag without the topics, or an --out that would overwrite an input.
";

/// Files `replay` writes into `--out`.
const OUTPUTS: [&str; 3] = ["summary.json", "index.svg", "replay.mcap"];

/// Gaps listed in the printed output (summary.json has every one).
const GAPS_PRINTED: usize = 10;

/// A folder name from a bag's file stem: its characters outside
/// A-Z a-z 0-9 _ . - replaced by `_`, and `bag` for a name that is empty or
/// starts with a dot (`..mcap` must not make `out/replay/.`).
fn folder_name(bag: &std::path::Path) -> String {
    let stem = bag
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let safe: String = stem
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, '_' | '.' | '-') {
                c
            } else {
                '_'
            }
        })
        .collect();
    if safe.is_empty() || safe.starts_with('.') {
        "bag".into()
    } else {
        safe
    }
}

/// Runs the subcommand.
pub fn run(argv: Vec<OsString>) -> Result<()> {
    let mut p = lexopt::Parser::from_args(argv);
    let (mut bag, mut platform, mut config, mut out, mut as_json) =
        (None, None::<String>, None, None, false);
    while let Some(opt) = args::next(&mut p)? {
        if let args::Opt::Value(v) = &opt {
            if bag.is_some() {
                return Err(opt.unexpected());
            }
            bag = Some(PathBuf::from(v));
            continue;
        }
        let n = args::long_name(&opt)?;
        match n.as_str() {
            "platform" => platform = Some(args::string(&mut p, &n)?),
            "config" => config = Some(args::string(&mut p, &n)?),
            "out" => out = Some(PathBuf::from(args::string(&mut p, &n)?)),
            "json" => as_json = true,
            "help" => {
                print!("{HELP}");
                return Ok(());
            }
            _ => return Err(opt.unexpected()),
        }
    }
    let Some(bag) = bag else {
        return Err(UsageError(format!("missing BAG.mcap\n\n{HELP}")).into());
    };
    // What the command line names is checked before the bag is read.
    let given_platform = platform
        .as_deref()
        .map(rollguard_config::load_platform)
        .transpose()?;
    let mut file = rollguard_config::load_monitor_file_or_default(
        config.as_deref().map(std::path::Path::new),
    )?;
    let out = out.unwrap_or_else(|| PathBuf::from("out/replay").join(folder_name(&bag)));
    let mut inputs = Inputs::default();
    inputs.add(&bag);
    if let Some(p) = &platform {
        inputs.add(std::path::Path::new(p));
    }
    if let Some(c) = &config {
        inputs.add(std::path::Path::new(c));
    }
    // Before --out is created: a missing or oversized bag is a bad argument.
    rollguard_config::check_file(&bag, rollguard_config::MAX_BAG_BYTES, "bag")?;
    outputs::prepare_dir(&inputs, "--out", &out, &OUTPUTS)?;
    let started = std::time::Instant::now();
    // An unreadable or malformed bag is a bad input file (exit 2); its
    // message names the path.
    let contents = rollguard_bag::read_bag_contents(&bag).map_err(|e| UsageError(e.to_string()))?;
    // How the bag was made (`rollguard sim --log` records it): its monitor's
    // platform and settings, unless the command line says otherwise.
    let made = contents
        .metadata
        .iter()
        .find(|(name, _)| name == rollguard_sim::record::METADATA_NAME)
        .map(|(_, m)| m);
    let from_bag = |key: &str| made.and_then(|m| m.get(key));
    let (loaded, platform_from) = match (given_platform, from_bag("platform_toml")) {
        (Some(p), _) => (p, "--platform"),
        (None, Some(text)) => (
            rollguard_config::parse_platform(
                &format!("{} (metadata: platform_toml)", bag.display()),
                text,
            )?,
            "the bag's metadata",
        ),
        (None, None) => (
            rollguard_config::load_platform(crate::node::DEFAULT_PLATFORM)?,
            "the default",
        ),
    };
    let settings_from = match (&config, from_bag("monitor_toml")) {
        (Some(_), _) => "--config",
        (None, Some(text)) => {
            file.monitor = rollguard_config::parse_settings(
                &format!("{} (metadata: monitor_toml)", bag.display()),
                text,
            )?;
            "the bag's metadata"
        }
        (None, None) => "the defaults",
    };
    let (messages, topics) = (contents.messages, contents.topics);
    let r = rollguard_node::replay::replay(&messages, loaded.platform, file.monitor, &file.node)
        .map_err(|e| {
            UsageError(format!(
                "{} (platform {}): {e}",
                bag.display(),
                loaded.source
            ))
        })?;
    let replay_s = started.elapsed().as_secs_f64();
    let episodes = r.episodes(2.0 / file.node.rate_hz);
    let duration_s = r
        .ticks
        .last()
        .map_or(0.0, |(ns, _)| (ns - r.start_ns) as f64 * 1e-9);
    let c = r.counters;
    let counts = |x: rollguard_node::supervisor::Counts| json!({"accepted": x.accepted, "rejected": x.rejected, "malformed": x.malformed});
    let rel_s = |ns: i64| (ns - r.start_ns) as f64 * 1e-9;
    let num = |x: f64| if x.is_finite() { json!(x) } else { json!(null) };
    let summary = json!({
        "bag": bag.display().to_string(),
        "platform": loaded.name,
        "platform_from": platform_from,
        "mode": file.monitor.mode.as_str(),
        "settings_from": settings_from,
        "topics": {"command": r.topics[0], "odometry": r.topics[1], "imu": r.topics[2]},
        "duration_s": duration_s,
        "ticks": r.ticks.len(),
        "intervention_fraction": r.intervention_fraction(),
        "max_peak_index": num(r.ticks.iter().map(|(_, k)| k.decision.peak_index).filter(|x| x.is_finite()).fold(f64::NAN, f64::max)),
        "messages": {"command": counts(c.command), "odometry": counts(c.odometry), "imu": counts(c.imu)},
        "interventions": episodes.iter().map(|e| json!({
            "start_s": e.start_s, "end_s": e.end_s, "action": e.action.as_str(),
            "reason_code": e.reason_code, "reason": e.reason,
            "peak_index_max": e.peak_index_max, "ticks": e.ticks,
        })).collect::<Vec<_>>(),
        "gaps": r.gaps.iter().map(|g| json!({
            "start_s": rel_s(g.start_ns), "end_s": rel_s(g.end_ns),
            "length_s": g.length_s(), "skipped_ticks": g.skipped_ticks,
        })).collect::<Vec<_>>(),
        "stale_horizon_s": r.stale_horizon_ns as f64 * 1e-9,
        "unplayable_log_times": r.unplayable_log_times,
        "replay_wall_s": replay_s,
    });
    let title = bag
        .file_name()
        .map_or("bag".into(), |s| s.to_string_lossy().into_owned());
    let mut written = Outputs::new(&inputs, "--out");
    written.write(
        &out.join("index.svg"),
        rollguard_node::replay_report::index_svg(&title, &r, file.monitor.rho_max)?,
    )?;
    let bag_out = out.join("replay.mcap");
    let n =
        rollguard_node::replay_report::write_bag(&written.stage(&bag_out)?, &messages, &topics, &r)
            .with_context(|| format!("writing {}", bag_out.display()))?;
    written.write(
        &out.join("summary.json"),
        serde_json::to_string_pretty(&summary)? + "\n",
    )?;
    written.commit()?;
    if as_json {
        println!("{summary}");
        return Ok(());
    }
    println!(
        "rollguard replay: {} ({:.1} s, {} ticks), {} ({}, from {platform_from}), mode {} (settings from {settings_from})",
        bag.display(),
        duration_s,
        r.ticks.len(),
        loaded.name,
        loaded.source,
        file.monitor.mode.as_str()
    );
    println!(
        "  messages  command {}/{}/{}  odometry {}/{}/{}  imu {}/{}/{}  (accepted/rejected/malformed)",
        c.command.accepted, c.command.rejected, c.command.malformed,
        c.odometry.accepted, c.odometry.rejected, c.odometry.malformed,
        c.imu.accepted, c.imu.rejected, c.imu.malformed
    );
    println!(
        "  intervened in {:.1} % of ticks, {} stretches",
        100.0 * r.intervention_fraction(),
        episodes.len()
    );
    if !r.gaps.is_empty() {
        let skipped: u64 = r.gaps.iter().map(|g| g.skipped_ticks).sum();
        println!(
            "  {} gap{} without messages: ticks went on {:.3} s (every input stale), then resumed at the next message ({skipped} ticks not made)",
            r.gaps.len(),
            if r.gaps.len() == 1 { "" } else { "s" },
            r.stale_horizon_ns as f64 * 1e-9,
        );
        println!("\n    start s    end s   length s");
        for g in r.gaps.iter().take(GAPS_PRINTED) {
            println!(
                "  {:>9.3} {:>8.3} {:>10.3}",
                rel_s(g.start_ns),
                rel_s(g.end_ns),
                g.length_s()
            );
        }
        if r.gaps.len() > GAPS_PRINTED {
            println!("  … {} more in summary.json", r.gaps.len() - GAPS_PRINTED);
        }
    }
    if r.unplayable_log_times > 0 {
        println!(
            "  skipped {} messages logged past the year 2262 (log time beyond i64 ns)",
            r.unplayable_log_times
        );
    }
    if !episodes.is_empty() {
        println!("\n    start s    end s  action  peak index  reason");
        for e in &episodes {
            println!(
                "  {:>9.3} {:>8.3}  {:<6}  {:>10.3}  {} ({})",
                e.start_s,
                e.end_s,
                e.action.as_str(),
                e.peak_index_max,
                e.reason,
                e.reason_code
            );
        }
    }
    println!(
        "\n  wrote {}/summary.json, index.svg, replay.mcap ({n} messages); replay took {:.3} s",
        out.display(),
        replay_s
    );
    Ok(())
}
