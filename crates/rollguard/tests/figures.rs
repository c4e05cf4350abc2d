//! Every figure the binary writes, read back as a reader would: round tick
//! labels, the monitor's ρ_max drawn on every index plot, the turn rate in
//! the replay plot, each rollover marked once, legends that name no colour.
//! (Issue 16, item 7.)

mod common;
use common::{husky_log, read, rollguard, tiny};

use std::path::PathBuf;

use rollguard_plot::inspect::{axis_ticks, count_text, round_ticks, texts};

/// The paper scenario's own seed (scenarios/paper-40deg.toml).
const PAPER_SEED: u64 = 2023;

fn scratch(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("rg-figures-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Every numeric axis of `svg` has round ticks (steps of 1, 2 or 5 ×
/// 10^k), there is at least `axes` of them, and no text names a colour.
fn assert_readable(name: &str, svg: &str, axes: usize) {
    let ticks = axis_ticks(svg);
    assert!(ticks.len() >= axes, "{name}: axes {ticks:?}");
    for t in &ticks {
        assert!(round_ticks(t), "{name}: ticks {t:?} are not round");
    }
    for t in texts(svg) {
        let lower = t.content.to_lowercase();
        for word in lower.split(|c: char| !c.is_alphanumeric()) {
            assert!(
                ![
                    "red",
                    "blue",
                    "orange",
                    "black",
                    "grey",
                    "gray",
                    "green",
                    "pink",
                    "vermilion",
                    "purple"
                ]
                .contains(&word),
                "{name}: {:?} names a colour",
                t.content
            );
        }
    }
}

#[test]
fn campaign_figures_draw_rho_max_and_mark_each_rollover_once_on_round_ticks() {
    let d = scratch("campaign");
    let sc = d.join("tiny.toml");
    std::fs::write(&sc, tiny(PAPER_SEED)).unwrap();
    let out = d.join("out");
    let (code, _, err) = rollguard(&[
        "campaign",
        "--scenario",
        sc.to_str().unwrap(),
        "--monitor",
        "off,paper,brake",
        "--jobs",
        "1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let timeline = read(&out.join("timeline.svg"));
    // The plotted trial is the one whose unmonitored run rolled; the index
    // plot is brake mode's, against its ρ_max.
    assert_eq!(
        count_text(&timeline, "ρ_max 0.8 (the monitor's limit)"),
        1,
        "{:?}",
        texts(&timeline)
    );
    assert_eq!(count_text(&timeline, "rolled over at 75°"), 1);
    assert_readable("timeline.svg", &timeline, 4);
    let trajectory = read(&out.join("trajectory.svg"));
    // off and paper both roll in this trial, at the same place: one legend
    // entry, no per-line text.
    let rolled: Vec<String> = texts(&trajectory)
        .into_iter()
        .map(|t| t.content)
        .filter(|c| c.contains("rolled"))
        .collect();
    assert_eq!(rolled, ["rolled over"]);
    for mode in ["off", "paper", "brake"] {
        assert_eq!(count_text(&trajectory, mode), 1, "{mode}");
    }
    assert_readable("trajectory.svg", &trajectory, 2);
    let rollovers = read(&out.join("rollovers.svg"));
    assert_readable("rollovers.svg", &rollovers, 2);
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn the_replay_plot_shows_speed_and_turn_rate_proposed_output_and_measured() {
    let d = scratch("replay");
    let sc = d.join("tiny.toml");
    std::fs::write(&sc, tiny(PAPER_SEED)).unwrap();
    let bag = d.join("t1.mcap");
    let (code, _, err) = rollguard(&[
        "sim",
        "--scenario",
        sc.to_str().unwrap(),
        "--trial",
        "1",
        "--monitor",
        "limit",
        "--log",
        bag.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let out = d.join("replay");
    let (code, _, err) = rollguard(&[
        "replay",
        bag.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let svg = read(&out.join("index.svg"));
    for label in [
        "ρ_max 0.8 (the monitor's limit)",
        "v, m/s",
        "ω, rad/s",
        "forward speed: proposed, output and measured",
        "turn rate: proposed, output and measured",
    ] {
        assert_eq!(count_text(&svg, label), 1, "{label}: {:?}", texts(&svg));
    }
    // One legend entry each, in each of the v and ω panels.
    for label in ["proposed", "output", "measured (odometry)"] {
        assert_eq!(count_text(&svg, label), 2, "{label}");
    }
    assert_readable("index.svg", &svg, 6);
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn calibration_figures_have_round_ticks_and_legends_that_name_no_colour() {
    let Some(log) = husky_log("wetgrass.csv") else {
        return;
    };
    let d = scratch("calibrate");
    let report = d.join("report");
    let (code, _, err) = rollguard(&[
        "calibrate",
        &log,
        "--out",
        d.join("fitted.toml").to_str().unwrap(),
        "--report",
        report.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let check = d.join("check");
    let (code, _, err) = rollguard(&[
        "calibrate",
        "--check",
        "husky",
        &log,
        "--report",
        check.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let mut figures: Vec<PathBuf> = std::fs::read_dir(&report)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "svg"))
        .collect();
    figures.sort();
    assert!(figures.len() >= 4, "{figures:?}");
    figures.push(check.join("check.svg"));
    for f in &figures {
        assert_readable(&f.display().to_string(), &read(f), 2);
    }
    let turn = figures
        .iter()
        .find(|f| f.to_string_lossy().contains("turn-rate-step"))
        .unwrap();
    let svg = read(turn);
    for label in [
        "measured (ground truth)",
        "Eq. 1 on the measured wheel speeds",
        "the monitor's model of the command",
    ] {
        assert_eq!(count_text(&svg, label), 1, "{label}");
    }
    std::fs::remove_dir_all(&d).ok();
}
