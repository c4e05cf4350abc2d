//! `rollguard replay`: the monitor over a recorded bag, as if it had been
//! in the loop.

use std::ffi::OsString;
use std::path::PathBuf;

use anyhow::{Context, Result};
use serde_json::json;

use crate::{args, UsageError};

const HELP: &str = "\
rollguard replay — run the monitor over a recorded ROS 2 bag (MCAP, CDR)

USAGE:
    rollguard replay BAG.mcap [--platform NAME|FILE] [--config monitor.toml]
                     [--out DIR] [--json]

Feeds the bag's commands (cmd_vel_in: TwistStamped or Twist), odometry (odom)
and IMU (imu) through the same supervisor and Monitor::step the node runs,
in log-time order, ticking on every command and at the node's rate. Topic
names, rate, timeouts and monitor settings come from --config ([node] and
[monitor]) as for `rollguard node`.

Prints every stretch in which it would have intervened, with why. Writes to
--out (default out/replay/<bag name>/): summary.json, index.svg (index and
speed over time, interventions shaded) and replay.mcap (the original
messages plus /rollguard/replay/cmd_vel_out and /rollguard/replay/state).

Exit 0 whatever it finds; 1 if the bag cannot be read or written; 2 on bad
arguments, a bad platform or configuration file, or a bag without the topics.
";

/// Runs the subcommand.
pub fn run(argv: Vec<OsString>) -> Result<()> {
    let mut p = lexopt::Parser::from_args(argv);
    let (mut bag, mut platform, mut config, mut out, mut as_json) =
        (None, "husky".to_string(), None, None, false);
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
            "platform" => platform = args::string(&mut p, &n)?,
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
    let loaded = rollguard_config::load_platform(&platform)?;
    let file = rollguard_config::load_monitor_file_or_default(
        config.as_deref().map(std::path::Path::new),
    )?;
    let started = std::time::Instant::now();
    let (messages, topics) = rollguard_bag::read_bag_with_topics(&bag)
        .with_context(|| format!("reading {}", bag.display()))?;
    let r = rollguard_node::replay::replay(&messages, loaded.platform, file.monitor, &file.node)
        .map_err(|e| UsageError(format!("{}: {e}", bag.display())))?;
    let replay_s = started.elapsed().as_secs_f64();
    let episodes = r.episodes(2.0 / file.node.rate_hz);
    let duration_s = r
        .ticks
        .last()
        .map_or(0.0, |(ns, _)| (ns - r.start_ns) as f64 * 1e-9);
    let c = r.counters;
    let counts = |x: rollguard_node::supervisor::Counts| json!({"accepted": x.accepted, "rejected": x.rejected, "malformed": x.malformed});
    let num = |x: f64| if x.is_finite() { json!(x) } else { json!(null) };
    let summary = json!({
        "bag": bag.display().to_string(),
        "platform": loaded.name,
        "mode": file.monitor.mode.as_str(),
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
        "replay_wall_s": replay_s,
    });
    let out = out.unwrap_or_else(|| {
        let stem = bag
            .file_stem()
            .map_or("bag".into(), |s| s.to_string_lossy().into_owned());
        PathBuf::from("out/replay").join(stem)
    });
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let title = bag
        .file_name()
        .map_or("bag".into(), |s| s.to_string_lossy().into_owned());
    std::fs::write(
        out.join("index.svg"),
        rollguard_node::replay_report::index_svg(&title, &r),
    )?;
    let n =
        rollguard_node::replay_report::write_bag(&out.join("replay.mcap"), &messages, &topics, &r)
            .with_context(|| format!("writing {}", out.join("replay.mcap").display()))?;
    std::fs::write(
        out.join("summary.json"),
        serde_json::to_string_pretty(&summary)?,
    )?;
    if as_json {
        println!("{summary}");
        return Ok(());
    }
    println!(
        "rollguard replay: {} ({:.1} s, {} ticks), {} ({}), mode {}",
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
