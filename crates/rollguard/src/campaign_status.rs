//! `rollguard campaign status PART_DIR...`: how far a sharded campaign has
//! got, and what its finished runs show so far, while its shards run.

use std::ffi::OsString;
use std::path::{Path, PathBuf};

use anyhow::Result;
use rollguard_sim::progress::{
    campaign_progress, CampaignProgress, Groups, ModeProgress, ShardProgress,
};
use rollguard_sim::{report, shard};
use serde_json::{json, Value};

use crate::args;
use crate::UsageError;

const HELP: &str = "\
rollguard campaign status — how far a sharded campaign has got

USAGE:
    rollguard campaign status PART_DIR... [--json]

Reads each shard folder (a finished partial, or the journal of a shard under
way) without changing it, and prints which shards are finished, under way
(running, or stopped: rerun it to resume) or not started, the runs done of
the campaign's, and per mode the rollovers so far with the 95 % upper bound
of the finished runs and the largest tilt, and the same per platform, per
10° slope band and by whether the told grip can stop the vehicle (as
summary.json's by_platform, by_slope_deg and by_told_grip). Folders of different campaigns
or builds, or one shard given twice, are refused as merge refuses them
(exit 2). The bound is interim: with shards missing it is a bound over the
shards that ran (each shard is a spread sample of every mode and platform);
runs that finished first within a shard are not a random sample of it.

OPTIONS:
    --json       print it as JSON
    -h, --help   print this help
";

/// Most rolled trials listed by number.
const ROLLED_LISTED: usize = 20;

/// Whether another process holds the shard's lock: `Some(pid text)` if it
/// is running, `None` if no process holds it (or it cannot be told).
fn running(dir: &Path) -> Option<String> {
    let path = dir.join(shard::LOCK);
    let file = std::fs::File::open(&path).ok()?;
    match file.try_lock_shared() {
        // Nobody holds it; dropping `file` releases ours at once.
        Ok(()) => None,
        Err(std::fs::TryLockError::WouldBlock) => Some(
            std::fs::read_to_string(&path)
                .map(|s| s.trim().to_string())
                .unwrap_or_default(),
        ),
        Err(std::fs::TryLockError::Error(_)) => None,
    }
}

/// `1-4, 7, 9-12`.
fn ranges(ks: &[usize]) -> String {
    let mut out: Vec<String> = Vec::new();
    let mut i = 0;
    while i < ks.len() {
        let mut j = i;
        while j + 1 < ks.len() && ks[j + 1] == ks[j] + 1 {
            j += 1;
        }
        out.push(if j > i {
            format!("{}-{}", ks[i], ks[j])
        } else {
            ks[i].to_string()
        });
        i = j + 1;
    }
    out.join(", ")
}

fn state_text(dir: &Path, s: &ShardProgress) -> String {
    match s {
        ShardProgress::NotStarted => "nothing yet".into(),
        ShardProgress::Finished(p) => format!(
            "shard {}/{} finished, {} runs",
            p.manifest.shard.k,
            p.manifest.shard.n,
            p.runs.len()
        ),
        ShardProgress::Partial { manifest, runs } => format!(
            "shard {}/{} under way, {} of {} runs, {}",
            manifest.shard.k,
            manifest.shard.n,
            runs.len(),
            manifest.items.len(),
            match running(dir) {
                Some(pid) if !pid.is_empty() => format!("running (pid {pid})"),
                Some(_) => "running".into(),
                None => "stopped (rerun it with the same options to resume)".into(),
            }
        ),
    }
}

fn mode_line(m: &ModeProgress) -> String {
    let rolled = if m.rolled.is_empty() {
        String::new()
    } else {
        let listed: Vec<String> = m
            .rolled
            .iter()
            .take(ROLLED_LISTED)
            .map(usize::to_string)
            .collect();
        format!(
            " (trials {}{})",
            listed.join(", "),
            if m.rolled.len() > ROLLED_LISTED {
                ", ..."
            } else {
                ""
            }
        )
    };
    let tilt = m.max_tilt.map_or(String::new(), |(deg, trial)| {
        format!(", largest tilt {deg:.1}° (trial {trial})")
    });
    format!(
        "{}: {} of {} runs, {} rolled{rolled} (95 % upper bound {:.3} %, interim){tilt}, \
         intervening {:.1} %",
        m.mode.as_str(),
        m.runs,
        m.planned,
        m.rolled.len(),
        100.0 * m.rollover_rate_upper_95,
        100.0 * m.intervention_fraction
    )
}

/// The groups' lines: per group and mode, rolled of runs, the bound,
/// the intervening fraction.
fn print_groups(groups: &[(&'static str, Groups)]) {
    for (name, by) in groups {
        println!("{}:", name.replace('_', " "));
        for (group, per_mode) in by {
            for (mode, g) in per_mode {
                println!(
                    "  {group:<28} {mode:<6} {:>5} of {:>6} rolled, 95 % bound {:>6.3} %, intervening {:>5.1} %",
                    g.rollovers,
                    g.runs,
                    100.0 * g.rollover_rate_upper_95,
                    100.0 * g.intervention_fraction
                );
            }
        }
    }
}

fn print_text(p: &CampaignProgress, groups: &[(&'static str, Groups)]) {
    let Some(m) = &p.manifest else {
        println!(
            "no shard has started in the {} folder(s) given",
            p.shards.len()
        );
        return;
    };
    let modes: Vec<&str> = m.modes.iter().map(|x| x.as_str()).collect();
    println!(
        "campaign `{}` (seed {}), --monitor {}, {} shards, build `{}`",
        m.scenario_name,
        m.seed,
        modes.join(","),
        m.shard.n,
        m.build
    );
    let count = |f: fn(&ShardProgress) -> bool| p.shards.iter().filter(|(_, s)| f(s)).count();
    println!(
        "shards: {} finished, {} under way, {} not started or not given",
        count(|s| matches!(s, ShardProgress::Finished(_))),
        count(|s| matches!(s, ShardProgress::Partial { .. })),
        p.not_seen.len()
    );
    for (dir, s) in &p.shards {
        if matches!(s, ShardProgress::Partial { .. }) {
            println!("  {}: {}", dir.display(), state_text(dir, s));
        }
    }
    let empty = count(|s| matches!(s, ShardProgress::NotStarted));
    if empty > 0 {
        println!("  {empty} of the folders given hold nothing yet");
    }
    if !p.not_seen.is_empty() {
        println!("  not started or not given: shards {}", ranges(&p.not_seen));
    }
    println!(
        "runs: {} of {} done ({:.1} %)",
        p.items_done,
        m.total_items,
        100.0 * p.items_done as f64 / m.total_items.max(1) as f64
    );
    for mode in &p.modes {
        println!("{}", mode_line(mode));
    }
    print_groups(groups);
}

fn to_json(p: &CampaignProgress, groups: &[(&'static str, Groups)]) -> Value {
    let shards: Vec<Value> = p
        .shards
        .iter()
        .map(|(dir, s)| {
            let (state, k, runs, of) = match s {
                ShardProgress::NotStarted => ("not_started", None, 0, None),
                ShardProgress::Finished(part) => (
                    "finished",
                    Some(part.manifest.shard.k),
                    part.runs.len(),
                    Some(part.manifest.items.len()),
                ),
                ShardProgress::Partial { manifest, runs } => (
                    if running(dir).is_some() {
                        "running"
                    } else {
                        "stopped"
                    },
                    Some(manifest.shard.k),
                    runs.len(),
                    Some(manifest.items.len()),
                ),
            };
            json!({"dir": dir.display().to_string(), "state": state, "k": k, "runs": runs, "items": of})
        })
        .collect();
    let modes: serde_json::Map<String, Value> = p
        .modes
        .iter()
        .map(|m| {
            (
                m.mode.as_str().to_string(),
                json!({
                    "runs": m.runs,
                    "planned": m.planned,
                    "rollovers": m.rolled.len(),
                    "rolled_trials": m.rolled,
                    "rollover_rate_upper_95": m.rollover_rate_upper_95,
                    "max_tilt_deg": m.max_tilt.map(|t| t.0),
                    "max_tilt_trial": m.max_tilt.map(|t| t.1),
                    "intervention_fraction": m.intervention_fraction,
                }),
            )
        })
        .collect();
    let mut v = json!({
        "scenario": p.manifest.as_ref().map(|m| m.scenario_name.clone()),
        "seed": p.manifest.as_ref().map(|m| m.seed),
        "build": p.manifest.as_ref().map(|m| m.build.clone()),
        "shards_total": p.manifest.as_ref().map(|m| m.shard.n),
        "shards": shards,
        "shards_not_seen": p.not_seen,
        "items_done": p.items_done,
        "items_total": p.manifest.as_ref().map(|m| m.total_items),
        "modes": modes,
    });
    if let Some(obj) = v.as_object_mut() {
        for (name, by) in groups {
            obj.insert(name.to_string(), report::groups_json(by.clone()));
        }
    }
    v
}

/// Runs `rollguard campaign status`.
pub fn run(argv: Vec<OsString>) -> Result<()> {
    let mut p = lexopt::Parser::from_args(argv);
    let (mut dirs, mut as_json) = (Vec::<PathBuf>::new(), false);
    while let Some(opt) = args::next(&mut p)? {
        match opt {
            args::Opt::Value(v) => dirs.push(PathBuf::from(v)),
            _ => match args::long_name(&opt)?.as_str() {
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
        return Err(
            UsageError(format!("campaign status: no shard folders given\n\n{HELP}")).into(),
        );
    }
    let progress =
        campaign_progress(&dirs).map_err(|e| UsageError(format!("campaign status: {e}")))?;
    // The breakdowns need the scenario the shards ran; where it no longer
    // parses here (a platform file moved), the totals are still worth
    // printing, and the reason is said.
    let groups = match progress.groups() {
        Ok(Some((g, same_plan))) => {
            if !same_plan {
                let here = crate::build_info::build_identity();
                let theirs = progress.manifest.as_ref().map_or("", |m| m.build.as_str());
                eprintln!(
                    "rollguard campaign status: warning: this binary (`{here}`) expands the \
                     scenario to another plan than the shards' build (`{theirs}`) ran: the \
                     breakdown is by this binary's reading of the trials' platforms and slopes \
                     (the same where only monitor defaults changed; not where a platform file did)"
                );
            }
            g
        }
        Ok(None) => Vec::new(),
        Err(e) => {
            eprintln!("rollguard campaign status: no breakdown by platform or slope: {e}");
            Vec::new()
        }
    };
    if as_json {
        println!("{:#}", to_json(&progress, &groups));
    } else {
        print_text(&progress, &groups);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::ranges;

    #[test]
    fn consecutive_shards_print_as_ranges() {
        assert_eq!(ranges(&[1, 2, 3, 4, 7, 9, 10, 11, 12]), "1-4, 7, 9-12");
        assert_eq!(ranges(&[5]), "5");
        assert_eq!(ranges(&[]), "");
    }
}
