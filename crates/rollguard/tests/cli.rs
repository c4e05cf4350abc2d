//! The `rollguard` binary as a user runs it.

mod common;
use common::rollguard;

use std::process::Command;

fn assess_json(args: &[&str]) -> serde_json::Value {
    let mut all = vec!["assess", "--json"];
    all.extend_from_slice(args);
    let (code, out, err) = rollguard(&all);
    assert_eq!(code, 0, "{err}");
    serde_json::from_str(&out).unwrap()
}

const RISKY_JACKAL: &[&str] = &[
    "--platform",
    "jackal",
    "--slope-deg",
    "40",
    "--heading-deg",
    "90",
    "--v",
    "1",
    "--w",
    "2.5",
    "--cmd-w",
    "3.6",
];

#[test]
fn json_has_the_documented_keys() {
    let j = assess_json(&[
        "--slope-deg",
        "0",
        "--heading-deg",
        "0",
        "--v",
        "0.5",
        "--w",
        "0.2",
    ]);
    for key in [
        "class",
        "action",
        "peak_index",
        "index_now",
        "margin",
        "reason",
    ] {
        assert!(!j[key].is_null(), "missing {key}: {j}");
    }
    assert_eq!(j["class"], "safeable");
    assert_eq!(j["action"], "pass");
    assert_eq!(j["output"]["v"], 0.5);
    assert_eq!(j["output"]["w"], 0.2);
}

#[test]
fn risky_turn_is_braked_limited_or_passed_by_mode() {
    let mut args = RISKY_JACKAL.to_vec();
    args.extend_from_slice(&["--mode", "brake"]);
    let b = assess_json(&args);
    assert_eq!(
        (b["class"].as_str(), b["action"].as_str()),
        (Some("critical"), Some("brake"))
    );
    // The controlled stop: no turn, the speed ramped down one 20-ms period
    // at 0.72·9.80665·cos 40°·0.131/0.1271 = 5.5748 m/s² (its pitch-over
    // index; the Jackal's own controller would brake at 20 m/s²).
    assert_eq!(b["output"]["w"], 0.0);
    let v = b["output"]["v"].as_f64().unwrap();
    assert!((v - (1.0 - 0.02 * 5.5748)).abs() < 1e-5, "{b}");
    // Limit mode, the default: the largest safe fraction of the way from
    // that stop to the command (the turn kept in part, the speed above the
    // stop's).
    let l = assess_json(RISKY_JACKAL);
    assert_eq!(l["mode"], "limit");
    assert_eq!(l["action"], "limit");
    let (v, w) = (
        l["output"]["v"].as_f64().unwrap(),
        l["output"]["w"].as_f64().unwrap(),
    );
    let stop_v = b["output"]["v"].as_f64().unwrap();
    assert!(v > stop_v && v < 1.0 && w > 0.0 && w < 3.6, "{l}");
    let mut args = RISKY_JACKAL.to_vec();
    args.extend_from_slice(&["--mode", "paper"]);
    let p = assess_json(&args);
    assert_eq!(p["action"], "pass");
    assert_eq!(p["period_s"], 1.0);
    assert!(p["paper"]["ltr_critical"].is_number());
}

#[test]
fn human_output_names_class_action_and_reason() {
    let mut args = vec!["assess"];
    args.extend_from_slice(RISKY_JACKAL);
    let (code, out, _) = rollguard(&args);
    assert_eq!(code, 0);
    assert!(
        out.contains("critical")
            && out.contains("mode limit")
            && out.contains("action    limit")
            && out.contains("reason"),
        "{out}"
    );
}

#[test]
fn non_finite_input_is_a_verdict_not_an_error() {
    let j = assess_json(&[
        "--slope-deg",
        "10",
        "--heading-deg",
        "0",
        "--v",
        "nan",
        "--w",
        "0",
    ]);
    assert_eq!(j["action"], "brake");
    assert_eq!(j["reason_code"], "non_finite_input");
}

/// `assess` with a harmless plane and the given extra options.
fn assess_with(extra: &[&str]) -> (i32, String, String) {
    let mut all = vec![
        "assess",
        "--slope-deg",
        "1",
        "--heading-deg",
        "0",
        "--v",
        "0",
        "--w",
        "0",
    ];
    all.extend_from_slice(extra);
    rollguard(&all)
}

#[test]
fn bad_arguments_and_bad_files_exit_2() {
    let (code, _, err) = assess_with(&["--slope-deg", "x"]);
    assert_eq!(code, 2);
    assert!(err.contains("--slope-deg"), "{err}");
    let (code, _, err) = rollguard(&["assess", "--slope-deg", "1"]);
    assert_eq!(code, 2);
    assert!(err.contains("--heading-deg"), "{err}");
    let (code, _, err) = assess_with(&["--platform", "nosuch"]);
    assert_eq!(code, 2);
    assert!(err.contains("nosuch"), "{err}");
    let (code, _, _) = assess_with(&["--mode", "gentle"]);
    assert_eq!(code, 2);
    let (code, _, _) = rollguard(&["frobnicate"]);
    assert_eq!(code, 2);
    let dir = std::env::temp_dir().join(format!("rollguard-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.toml");
    let husky = include_str!("../../../platforms/husky.toml")
        .replace("cg_height_m = 0.1888", "cg_height_m = -1");
    std::fs::write(&bad, husky).unwrap();
    let (code, _, err) = assess_with(&["--platform", bad.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(
        err.contains("mass.cg_height_m") && err.contains("-1"),
        "{err}"
    );
    let cfg = dir.join("monitor.toml");
    std::fs::write(&cfg, "[monitor]\nrho_max = 3\n").unwrap();
    let (code, _, err) = assess_with(&["--config", cfg.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(err.contains("monitor.rho_max"), "{err}");
    let (code, _, err) = rollguard(&["campaign", "--trials", "0"]);
    assert_eq!(code, 2);
    assert!(err.contains("--trials"), "{err}");
    let (code, _, err) = rollguard(&["campaign", "--monitor", "gentle"]);
    assert_eq!(code, 2);
    assert!(err.contains("gentle"), "{err}");
    for h in ["0", "61", "nan", "soon"] {
        let (code, _, err) = rollguard(&["campaign", "--counterfactual-horizon-s", h]);
        assert_eq!(code, 2, "{h}: {err}");
        assert!(
            err.contains("--counterfactual-horizon-s") && err.to_lowercase().contains(h),
            "{err}"
        );
    }
    let (code, _, err) = rollguard(&["sim", "--trial", "100000"]);
    assert_eq!(code, 2);
    assert!(err.contains("out of range"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn calibrate_writes_a_platform_file_assess_accepts() {
    let log = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../../shared/data/husky-drive/wetgrass.csv"
    );
    if !std::path::Path::new(log).exists() {
        eprintln!("SKIPPED: {log} not found (the shared Husky data is absent on this machine)");
        return;
    }
    let dir = std::env::temp_dir().join(format!("rollguard-cal-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("fitted.toml");
    let report = dir.join("report");
    let (code, stdout, err) = rollguard(&[
        "calibrate",
        log,
        "--out",
        out.to_str().unwrap(),
        "--report",
        report.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let j: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    for key in [
        "beta_m",
        "heldout_coverage",
        "turn_rate_error_vs_w",
        "turn_rate_error_vs_v",
    ] {
        assert!(!j[key].is_null(), "missing {key}: {j}");
    }
    assert_eq!(j["beta_fitted"], true);
    let md = std::fs::read_to_string(report.join("report.md")).unwrap();
    assert!(
        md.contains("Table 2") && md.contains("Table 3") && md.contains("envelope.svg"),
        "{md}"
    );
    assert!(std::fs::read_to_string(report.join("envelope.svg"))
        .unwrap()
        .starts_with("<svg"));
    let (code, _, err) = rollguard(&[
        "assess",
        "--platform",
        out.to_str().unwrap(),
        "--slope-deg",
        "20",
        "--heading-deg",
        "90",
        "--v",
        "0.5",
        "--w",
        "0.3",
    ]);
    assert_eq!(code, 0, "{err}");
    let off_ground = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../../shared/data/husky-drive/wheels-off-ground.csv"
    );
    let (code, _, err) = rollguard(&["calibrate", off_ground, "--out", out.to_str().unwrap()]);
    assert_eq!(code, 2, "nothing to fit with the wheels off the ground");
    assert!(err.contains("refusing"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

/// The loop the paper closed with its own experiments: record a simulated
/// calibration drive, calibrate from the bag, and run a campaign whose
/// monitor believes the fitted file.
#[test]
fn simulated_drive_calibrates_into_the_file_a_campaign_monitor_uses() {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");
    let dir = std::env::temp_dir().join(format!("rollguard-loop-{}", std::process::id()));
    let (fitted, j) = fit_husky_drive(&dir, "husky-gazebo", "husky-sim.toml");
    let beta = j["beta_m"].as_f64().unwrap();
    // At mu = 3 the simulated Husky skids against more resistance than the
    // uniform-friction 1.03 m: its effective track comes out wider.
    assert!((0.9..1.5).contains(&beta), "{beta}");
    assert!(j["heldout_coverage"].as_f64().unwrap() > 0.9, "{j}");
    // The shipped husky-gazebo-calibrated preset is this fit, written
    // exactly: regenerate it (its header says how) when the simulator or the
    // calibration changes.
    assert_is_shipped_fit(root, "husky-gazebo-calibrated", &j);
    let paper = std::fs::read_to_string(format!("{root}/scenarios/paper-40deg.toml")).unwrap();
    // The shipped scenario's monitor believes husky-gazebo-calibrated: point
    // it at the fresh fit instead.
    let scenario = paper.replace(
        "monitor_platform = \"husky-gazebo-calibrated\"\n",
        &format!("monitor_platform = \"{}\"\n", fitted.display()),
    );
    assert!(scenario.contains(&format!("monitor_platform = \"{}\"", fitted.display())));
    let sc = dir.join("paper-fitted.toml");
    std::fs::write(&sc, scenario).unwrap();
    let (code, out, err) = rollguard(&[
        "campaign",
        "--scenario",
        sc.to_str().unwrap(),
        "--trials",
        "1",
        "--monitor",
        "brake",
        "--json",
        "--out",
        dir.join("out").to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let s: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(s["modes"]["brake"]["runs"], 8);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn node_refuses_a_bad_config_or_domain_before_publishing_anything() {
    let dir = std::env::temp_dir().join(format!("rg-node-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "[node]\nrate_hz = 0.0\n").unwrap();
    let (code, _, err) = rollguard(&["node", "--config", bad.to_str().unwrap()]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("node.rate_hz") && err.contains("[1, 1000]"),
        "{err}"
    );
    std::fs::write(&bad, "[node.topics]\ncmd_out = \"cmd_vel_in\"\n").unwrap();
    let (code, _, err) = rollguard(&["node", "--config", bad.to_str().unwrap()]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("node.topics.cmd_out"), "{err}");
    let out = Command::new(env!("CARGO_BIN_EXE_rollguard"))
        .args(["node"])
        .env("ROS_DOMAIN_ID", "not-a-number")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("ROS_DOMAIN_ID") && err.contains("not-a-number"),
        "{err}"
    );
    let (code, _, err) = rollguard(&["node", "--name", "9lives"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("node.name"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

/// Replay of a simulator bag must decide as the simulator's own in-loop
/// monitor did: same supervisor inputs, same `Monitor::step`, and (issue
/// 16.4) the platform and settings the bag says it was made with, with no
/// flags: every tick's output equal.
#[test]
fn replay_of_a_simulated_trial_agrees_with_the_monitor_that_ran_in_it() {
    use rollguard_node::msgs::MonitorState;
    use rollguard_node::replay::decode_cdr;
    let dir = std::env::temp_dir().join(format!("rg-replay-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bag = dir.join("t35.mcap");
    let (code, _, err) = rollguard(&[
        "sim",
        "--trial",
        "35",
        "--monitor",
        "brake",
        "--log",
        bag.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let out = dir.join("out");
    let (code, stdout, err) = rollguard(&[
        "replay",
        bag.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let summary: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(summary["platform"], "husky-gazebo");
    assert_eq!(summary["platform_from"], "the bag's metadata");
    assert_eq!(summary["settings_from"], "the bag's metadata");
    assert!(!summary["interventions"].as_array().unwrap().is_empty());
    for key in [
        "ticks",
        "intervention_fraction",
        "max_peak_index",
        "messages",
    ] {
        assert!(summary.get(key).is_some(), "missing {key}");
    }
    let states = |path: &std::path::Path, topic: &str| -> Vec<(u64, (String, f64, f64))> {
        rollguard_bag::read_bag(path)
            .unwrap()
            .into_iter()
            .filter(|m| m.topic == topic)
            .map(|m| {
                let s: MonitorState = decode_cdr(&m.data).unwrap();
                let out = (s.action, s.command_out.linear.x, s.command_out.angular.z);
                (m.log_time_ns, out)
            })
            .collect()
    };
    let sim = states(&bag, "/rollguard/state");
    let replayed = states(&out.join("replay.mcap"), "/rollguard/replay/state");
    assert!(sim.len() > 100 && replayed.len() > 100);
    let same = |x: &(String, f64, f64), y: &(String, f64, f64)| {
        x.0 == y.0 && (x.1 - y.1).abs() < 1e-6 && (x.2 - y.2).abs() < 1e-6
    };
    let (mut agree, mut shifted, mut other) = (0, 0, Vec::new());
    for (k, (t, decision)) in sim.iter().enumerate() {
        let i = replayed.partition_point(|(r, _)| r <= t);
        let Some((_, r)) = i.checked_sub(1).and_then(|i| replayed.get(i)) else {
            continue;
        };
        if same(r, decision) {
            agree += 1;
        } else if [k.wrapping_sub(1), k + 1]
            .iter()
            .any(|&n| sim.get(n).is_some_and(|(_, d)| same(r, d)))
        {
            // The first or last tick of a 0.3 s release hold, timed on the
            // bag's nanosecond log clock in replay and on the simulator's
            // f64 clock in the loop: the same decision one tick off.
            shifted += 1;
        } else {
            other.push((t, decision, r));
        }
    }
    let frac = agree as f64 / sim.len() as f64;
    eprintln!(
        "replay agrees with the in-loop monitor on {agree} of {} ticks, {shifted} one tick off",
        sim.len()
    );
    // 466 of 472 (2026-12-16, the paper's bounds): the six others were hold
    // edges. With the calibrated bounds (2026-12-17) the monitor holds far
    // more often: 454, the 18 others each a hold edge one tick off. With
    // the wrong platform (replay's old default) it was 257 of 472.
    assert!(other.is_empty(), "replay decided otherwise: {other:?}");
    assert!(
        frac >= 0.95,
        "replay agrees with the in-loop monitor on {frac:.3} of ticks"
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// A fresh folder for one test.
fn scratch(tag: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("rg-cli-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A bag with every input at 50 Hz on flat ground, (0.5 m/s, 0.2 rad/s):
/// `before_s` seconds, a gap of `gap_s` with no message, `after_s` more.
fn write_gap_bag(path: &std::path::Path, before_s: f64, gap_s: f64, after_s: f64) {
    use rollguard_bag::msgs::*;
    let mut bag = rollguard_bag::BagWriter::create(path).unwrap();
    bag.add_topic("/cmd_vel_in", &twist_stamped_type()).unwrap();
    bag.add_topic("/odom", &odometry_type()).unwrap();
    bag.add_topic("/imu", &imu_type()).unwrap();
    let n = ((before_s + after_s) * 50.0).round() as usize;
    for k in 0..n {
        let mut t = 100.0 + k as f64 / 50.0;
        if k as f64 / 50.0 >= before_s {
            t += gap_s;
        }
        let odom = encode_odometry(
            t,
            "odom",
            "base_link",
            [0.0; 3],
            [0.0, 0.0, 0.0, 1.0],
            0.5,
            0.2,
        );
        let imu = encode_imu(
            t,
            "imu",
            [0.0, 0.0, 0.0, 1.0],
            [0.0, 0.0, 0.2],
            [0.0, 0.0, 9.81],
        );
        bag.write("/odom", t, &odom).unwrap();
        bag.write("/imu", t, &imu).unwrap();
        let cmd = encode_twist_stamped(t, "base_link", 0.5, 0.2);
        bag.write("/cmd_vel_in", t + 1e-6, &cmd).unwrap();
    }
    bag.finish().unwrap();
}

#[test]
fn replay_of_a_bag_with_a_one_hour_gap_reports_the_gap_and_stays_the_size_of_its_messages() {
    let dir = scratch("gap");
    let bag = dir.join("gap.mcap");
    write_gap_bag(&bag, 5.0, 3600.0, 5.0);
    let out = dir.join("out");
    let (code, stdout, err) = rollguard(&[
        "replay",
        bag.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let s: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    // A bag that does not say which robot replays as the node's default
    // (the Husky on the ROS 2 stack), not the ROS 1 Gazebo model.
    assert_eq!(s["platform"], "husky-a200-ros2", "{s}");
    assert_eq!(s["platform_from"], "the default", "{s}");
    let gaps = s["gaps"].as_array().unwrap();
    assert_eq!(gaps.len(), 1, "{s}");
    let length = gaps[0]["length_s"].as_f64().unwrap();
    assert!((length - 3600.02).abs() < 1e-3, "{length}");
    assert!((gaps[0]["start_s"].as_f64().unwrap() - 4.98).abs() < 1e-3);
    // 500 commands, about as many timer ticks, 26 ticks into the gap —
    // not the 180,000 of a tick every 20 ms across it.
    let ticks = s["ticks"].as_u64().unwrap();
    assert!(ticks < 1100, "{ticks} ticks");
    let size = |name: &str| std::fs::metadata(out.join(name)).unwrap().len();
    // The originals plus two messages a tick: a few times the input, not
    // the 80 MB of an hour of 20-ms ticks.
    let input = std::fs::metadata(&bag).unwrap().len();
    assert!(
        size("replay.mcap") < 3 * input,
        "{} bytes from {input}",
        size("replay.mcap")
    );
    assert!(size("index.svg") < 300_000, "{} bytes", size("index.svg"));
    // The stale inputs show before the gap: a stretch of fail-safe brakes.
    let stale = s["interventions"].as_array().unwrap().iter().any(|e| {
        e["reason_code"]
            .as_str()
            .is_some_and(|c| c.starts_with("stale"))
    });
    assert!(stale, "{s}");
    // And the printed output lists it.
    let (code, stdout, err) = rollguard(&[
        "replay",
        bag.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(
        stdout.contains("1 gap without messages") && stdout.contains("3600.020"),
        "{stdout}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn an_output_never_overwrites_an_input() {
    let dir = scratch("overwrite");
    // replay DIR/replay.mcap --out DIR
    let bag = dir.join("replay.mcap");
    write_gap_bag(&bag, 1.0, 0.0, 0.0);
    let before = std::fs::read(&bag).unwrap();
    let (code, _, err) = rollguard(&[
        "replay",
        bag.to_str().unwrap(),
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("would overwrite the input"), "{err}");
    assert_eq!(std::fs::read(&bag).unwrap(), before);
    // calibrate LOG.csv --out LOG.csv
    let log = dir.join("log.csv");
    std::fs::write(&log, "t_ns\n1\n").unwrap();
    for flag in ["--out", "--report"] {
        let target = if flag == "--out" {
            log.clone()
        } else {
            dir.clone()
        };
        let (code, _, err) = rollguard(&[
            "calibrate",
            log.to_str().unwrap(),
            flag,
            target.to_str().unwrap(),
        ]);
        if flag == "--out" {
            assert_eq!(code, 2, "{err}");
            assert!(err.contains("would overwrite the input"), "{err}");
        }
        assert_eq!(std::fs::read_to_string(&log).unwrap(), "t_ns\n1\n");
    }
    // sim --scenario FILE --log FILE
    let sc = dir.join("s.toml");
    std::fs::write(&sc, include_str!("../../../scenarios/paper-40deg.toml")).unwrap();
    let (code, _, err) = rollguard(&[
        "sim",
        "--scenario",
        sc.to_str().unwrap(),
        "--trial",
        "0",
        "--log",
        sc.to_str().unwrap(),
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("would overwrite the input"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_failure_midway_leaves_the_previous_outputs_whole() {
    let dir = scratch("atomic");
    let bag = dir.join("b.mcap");
    write_gap_bag(&bag, 2.0, 0.0, 0.0);
    let out = dir.join("out");
    let (code, _, err) = rollguard(&[
        "replay",
        bag.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let summary = std::fs::read(out.join("summary.json")).unwrap();
    let mcap = std::fs::read(out.join("replay.mcap")).unwrap();
    // index.svg cannot be replaced (a non-empty folder of that name), so the
    // second run fails after writing its other outputs' temporary files.
    std::fs::remove_file(out.join("index.svg")).unwrap();
    std::fs::create_dir_all(out.join("index.svg").join("x")).unwrap();
    write_gap_bag(&bag, 3.0, 0.0, 0.0);
    let (code, _, err) = rollguard(&[
        "replay",
        bag.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("index.svg"), "{err}");
    assert_eq!(std::fs::read(out.join("summary.json")).unwrap(), summary);
    assert_eq!(std::fs::read(out.join("replay.mcap")).unwrap(), mcap);
    let names: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(names.iter().all(|n| !n.ends_with(".tmp")), "{names:?}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn campaign_checks_out_before_running_any_trial() {
    let dir = scratch("campaign-out");
    let file = dir.join("plain");
    std::fs::write(&file, "x").unwrap();
    let started = std::time::Instant::now();
    for out in [file.clone(), file.join("sub")] {
        let (code, _, err) = rollguard(&["campaign", "--out", out.to_str().unwrap()]);
        assert_eq!(code, 2, "{err}");
        assert!(err.contains("--out"), "{err}");
    }
    // The full campaign takes minutes; refusing took no trial.
    assert!(started.elapsed().as_secs_f64() < 20.0);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_missing_or_unreadable_input_exits_2_whatever_its_kind_and_says_so_once() {
    let dir = scratch("missing");
    let gone = |name: &str| dir.join(name).to_str().unwrap().to_string();
    let cases: Vec<Vec<String>> = vec![
        vec!["calibrate".into(), gone("log.csv")],
        vec!["calibrate".into(), gone("log.mcap")],
        vec!["replay".into(), gone("bag.mcap")],
        vec!["campaign".into(), "--scenario".into(), gone("s.toml")],
        vec![
            "sim".into(),
            "--scenario".into(),
            gone("s.toml"),
            "--trial".into(),
            "0".into(),
        ],
        vec!["node".into(), "--config".into(), gone("m.toml")],
        vec![
            "assess".into(),
            "--slope-deg".into(),
            "1".into(),
            "--heading-deg".into(),
            "0".into(),
            "--v".into(),
            "0".into(),
            "--w".into(),
            "0".into(),
            "--config".into(),
            gone("m.toml"),
        ],
        vec!["replay".into(), dir.to_str().unwrap().into()],
        vec!["calibrate".into(), dir.to_str().unwrap().into()],
    ];
    for args in cases {
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let (code, _, err) = rollguard(&args);
        assert_eq!(code, 2, "{args:?}: {err}");
        let dir_s = dir.to_str().unwrap();
        let path = *args.iter().find(|a| a.starts_with(dir_s)).unwrap();
        assert_eq!(err.matches(path).count(), 1, "{args:?}: {err}");
        assert!(err.matches("os error").count() <= 1, "{args:?}: {err}");
        assert!(err.lines().count() == 1, "{args:?}: {err}");
    }
    // A bag is read whole: an endless stream is refused, not read.
    #[cfg(unix)]
    {
        let (code, _, err) = rollguard(&["replay", "/dev/zero"]);
        assert_eq!(code, 2, "{err}");
        assert!(
            err.contains("/dev/zero") && err.contains("not a regular file"),
            "{err}"
        );
    }
    // Not a bag at all.
    let not_bag = dir.join("x.mcap");
    std::fs::write(&not_bag, "hello").unwrap();
    let (code, _, err) = rollguard(&["replay", not_bag.to_str().unwrap()]);
    assert_eq!(code, 2, "{err}");
    assert_eq!(err.matches("x.mcap").count(), 1, "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn degree_flags_are_checked_in_degrees_at_parse_time() {
    for (slope, shown) in [("-10", "-10"), ("95", "95"), ("1e308", "1e308")] {
        let (code, _, err) = rollguard(&[
            "assess",
            "--slope-deg",
            slope,
            "--heading-deg",
            "0",
            "--v",
            "0",
            "--w",
            "0",
        ]);
        assert_eq!(code, 2, "{err}");
        assert!(
            err.contains(&format!(
                "--slope-deg must be in [0, 90] degrees, found {shown}\n"
            )),
            "{err}"
        );
    }
    for ok in ["0", "90", "45.5"] {
        let (code, _, err) = assess_with(&["--slope-deg", ok]);
        assert_eq!(code, 0, "{ok}: {err}");
    }
}

#[test]
fn numbers_in_messages_are_printed_short() {
    for args in [vec!["--period-s", "1e308"], vec!["--period-s", "-1e308"]] {
        let (code, _, err) = assess_with(&args);
        assert_eq!(code, 2, "{err}");
        assert!(
            err.contains("--period-s") && err.contains("e308") && err.len() < 120,
            "{err}"
        );
    }
    let (code, _, err) = rollguard(&["calibrate", "x.csv", "--quantile", "1e300"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("found 1e300") && err.len() < 120, "{err}");
}

#[test]
fn terminal_escapes_from_a_file_are_never_echoed_raw_in_an_error() {
    let dir = scratch("escapes");
    let csv = dir.join("evil.csv");
    std::fs::write(&csv, "t_ns,\u{1b}]0;owned\u{7}\u{1b}[2J\n1,2\n").unwrap();
    let (code, _, err) = rollguard(&["calibrate", csv.to_str().unwrap()]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("t_ns") && err.contains("\\u{1b}"), "{err}");
    assert!(!err.contains('\u{1b}') && !err.contains('\u{7}'), "{err:?}");
    let platform = dir.join("p.toml");
    std::fs::write(
        &platform,
        include_str!("../../../platforms/husky.toml").replacen(
            "name = \"husky\"",
            "name = \"\\u001b[31mhusky\"",
            1,
        ),
    )
    .unwrap();
    let (code, out, err) = assess_with(&["--platform", platform.to_str().unwrap()]);
    assert_eq!(code, 2, "{err}");
    assert!(
        !err.contains('\u{1b}') && !out.contains('\u{1b}'),
        "{err:?}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// A Norlab DRIVE-format CSV of turning steps, `step` in calib_step.
fn drive_csv(step: &dyn Fn(usize) -> String) -> String {
    let mut text = String::from("t_ns,calib_state,calib_step,icp_index,cmd_vel_x,cmd_vel_omega,meas_left_vel,meas_right_vel,icp_pos_x,icp_pos_y,icp_quat_x,icp_quat_y,icp_quat_z,icp_quat_w\n");
    for k in 0..1200 {
        let t = k as f64 * 0.05;
        let yaw = 0.5 * t;
        text.push_str(&format!(
            "{},calib,{},{},0.0,1.0,-1.6,1.6,0,0,0,0,{},{}\n",
            (t * 1e9) as u64,
            step(k),
            k / 2,
            (yaw / 2.0).sin(),
            (yaw / 2.0).cos()
        ));
    }
    text
}

#[test]
fn calibrate_writes_no_fitted_file_from_step_numbers_that_are_not_numbers() {
    let dir = scratch("nan-step");
    let log = dir.join("nan.csv");
    std::fs::write(&log, drive_csv(&|_| "NaN".into())).unwrap();
    let fitted = dir.join("fitted.toml");
    let (code, _, err) = rollguard(&[
        "calibrate",
        log.to_str().unwrap(),
        "--out",
        fitted.to_str().unwrap(),
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("calib_step") && err.contains("line 2") && err.contains("NaN"),
        "{err}"
    );
    assert!(!fitted.exists());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn calibrate_help_shows_every_option_in_its_usage() {
    let (code, out, _) = rollguard(&["calibrate", "--help"]);
    assert_eq!(code, 0);
    let usage: String = out.split("OPTIONS:").next().unwrap().to_string();
    let options = out.split("OPTIONS:").nth(1).unwrap();
    for flag in options
        .lines()
        .filter_map(|l| l.trim_start().strip_prefix("--"))
        .map(|l| l.split_whitespace().next().unwrap())
    {
        assert!(
            usage.contains(&format!("--{flag}")),
            "--{flag} missing from the usage:\n{usage}"
        );
    }
    assert!(usage.contains("--report"));
}

#[test]
fn a_scenario_name_cannot_write_outside_out() {
    let dir = scratch("name");
    let sc = dir.join("s.toml");
    std::fs::write(
        &sc,
        include_str!("../../../scenarios/paper-40deg.toml").replacen(
            "name = \"paper-40deg\"",
            "name = \"../../x\"",
            1,
        ),
    )
    .unwrap();
    let (code, _, err) = rollguard(&["campaign", "--scenario", sc.to_str().unwrap()]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("`name`") && err.contains("../../x"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

/// The progress tests' scenario: one command, 2 trials of a tenth of a
/// rotation (4 runs in off and brake).
fn progress_scenario(dir: &std::path::Path) -> std::path::PathBuf {
    let sc = dir.join("tiny.toml");
    let text = include_str!("../../../scenarios/paper-40deg.toml")
        .replace(
            "commands = [[0.5, 0.5], [0.5, 1.0], [0.5, 1.5], [0.5, 2.0], [1.0, 0.5], [1.0, 1.0], [1.0, 1.5], [1.0, 2.0]]",
            "commands = [[0.5, 2.0]]",
        )
        .replace("trials_per_command = 10", "trials_per_command = 2")
        .replace("rotations = 3.0", "rotations = 0.1")
        .replace("settle_s = 0.5", "settle_s = 0.0");
    assert!(text.contains("rotations = 0.1"));
    std::fs::write(&sc, text).unwrap();
    sc
}

#[test]
fn a_piped_campaign_prints_progress_lines() {
    let dir = scratch("progress");
    let sc = progress_scenario(&dir);
    let (code, out, err) = rollguard(&[
        "campaign",
        "--scenario",
        sc.to_str().unwrap(),
        "--monitor",
        "off,brake",
        "--jobs",
        "1",
        "--out",
        dir.join("out").to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    serde_json::from_str::<serde_json::Value>(&out).expect("stdout stays pure JSON");
    assert!(
        err.contains("4 runs (2 trials × 2 modes) on 1 jobs"),
        "{err}"
    );
    for done in 1..=4 {
        assert!(err.contains(&format!("{done}/4 runs (")), "{err}");
    }
    assert!(
        err.contains("runs/s") && err.contains("left") && err.contains("done in"),
        "{err}"
    );
    assert!(
        !err.contains('\r') && !err.contains('#'),
        "no bar off a terminal: {err}"
    );
}

/// Issue 13: on a terminal the campaign draws a bar with the rate and the
/// time left (indicatif), and no progress lines. The terminal is a pty from
/// util-linux's `script`.
#[test]
fn a_campaign_on_a_terminal_draws_a_bar_with_rate_and_time_left() {
    if Command::new("script").arg("--version").output().is_err() {
        eprintln!("skipped: no `script` (util-linux) to give the campaign a terminal");
        return;
    }
    let dir = scratch("bar");
    let sc = progress_scenario(&dir);
    let cmd = format!(
        "'{}' campaign --scenario '{}' --monitor off,brake --jobs 1 --out '{}'",
        env!("CARGO_BIN_EXE_rollguard"),
        sc.display(),
        dir.join("out").display()
    );
    let out = Command::new("script")
        .args(["-qec", &cmd, "/dev/null"])
        .env("COLUMNS", "120")
        .output()
        .unwrap();
    let tty = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{tty}");
    assert!(
        tty.contains("4/4 runs, ") && tty.contains(" runs/s, ") && tty.contains("s left"),
        "the bar: {tty}"
    );
    assert!(tty.contains('#'), "the bar's fill: {tty}");
    assert!(
        !tty.contains("rollguard campaign: 4/4 runs ("),
        "no progress lines on a terminal: {tty}"
    );
    assert!(dir.join("out/summary.json").exists());
    std::fs::remove_dir_all(&dir).ok();
}

/// Issue 10.7: a bag is recognised by its MCAP magic, not its extension —
/// an uppercase `.MCAP` (or no extension) was read as CSV ("no column
/// t_ns"). The bag here (zstd chunks, written by the Python `mcap` package)
/// has no calibration topics, so being read as a bag shows in the error.
#[test]
fn calibrate_reads_a_bag_by_its_magic_whatever_its_name() {
    let dir = std::env::temp_dir().join(format!("rollguard-magic-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let fixture = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../rollguard-bag/tests/data/zstd.mcap"
    );
    for name in ["RUN.MCAP", "run"] {
        let bag = dir.join(name);
        std::fs::copy(fixture, &bag).unwrap();
        let (code, _, err) = rollguard(&["calibrate", bag.to_str().unwrap()]);
        assert_eq!(code, 2, "{err}");
        assert!(
            err.contains("/cmd_vel_out") && !err.contains("no column"),
            "{name} was not read as a bag: {err}"
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// Issue 14: `assess --mode` takes the baseline policies for one-shot
/// comparisons with the monitor, each with its published defaults.
#[test]
fn assess_takes_the_baselines_as_modes_with_their_published_defaults() {
    let cross = [
        "--slope-deg",
        "40",
        "--heading-deg",
        "90",
        "--v",
        "1",
        "--w",
        "2",
    ];
    let run = |mode: &str, extra: &[&str]| {
        let mut a = vec!["--mode", mode];
        a.extend_from_slice(extra);
        assess_json(&a)
    };
    // The paper's 1 m/s, 2 rad/s turn across 40 deg: the monitor changes it ...
    let monitor = run("brake", &cross);
    assert_ne!(monitor["action"], "pass", "{monitor}");
    // ... the force-angle scaling (gravity alone tips the Husky at 55 deg)
    // and ArduPilot's cap (0.6 g / 1 m/s = 5.9 rad/s) pass it ...
    for mode in ["fasm", "lateral-accel"] {
        let j = run(mode, &cross);
        assert_eq!(j["action"], "pass", "{mode}: {j}");
        assert_eq!(j["mode"], mode);
    }
    // ... and the tilt stop stops: 40 deg is past its 10.
    let j = run("tilt-stop", &cross);
    assert_eq!(j["action"], "brake", "{j}");
    assert_eq!(j["output"]["v"], 0.0, "{j}");
    // ArduPilot's cap at 2 m/s: 0.6 x 9.80665 / 2 = 2.942 rad/s.
    let j = run(
        "lateral-accel",
        &[
            "--slope-deg",
            "0",
            "--heading-deg",
            "0",
            "--v",
            "2",
            "--w",
            "4",
        ],
    );
    let w = j["output"]["w"].as_f64().unwrap();
    assert!((w - 0.6 * 9.80665 / 2.0).abs() < 1e-3, "{j}");
    // Bad names and monitor-only flags are refused with exit 2.
    let (code, _, err) = rollguard(&[
        "assess",
        "--mode",
        "foo",
        "--slope-deg",
        "0",
        "--heading-deg",
        "0",
        "--v",
        "0",
        "--w",
        "0",
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("lateral-accel, tilt-stop or fasm"), "{err}");
    let (code, _, err) = rollguard(&[
        "assess",
        "--mode",
        "fasm",
        "--period-s",
        "0.1",
        "--slope-deg",
        "0",
        "--heading-deg",
        "0",
        "--v",
        "0",
        "--w",
        "0",
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("no --config or --period-s"), "{err}");
}

/// Records the Husky calibration drive into `dir` and fits it on `platform`
/// with `calibrate --out dir/out_name --json`: the written file's path and
/// the fit's JSON.
fn fit_husky_drive(
    dir: &std::path::Path,
    platform: &str,
    out_name: &str,
) -> (std::path::PathBuf, serde_json::Value) {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");
    std::fs::create_dir_all(dir).unwrap();
    let bag = dir.join("drive.mcap");
    let fitted = dir.join(out_name);
    record_drive(&format!("{root}/scenarios/calibration-drive.toml"), &bag);
    let (code, out, err) = rollguard(&[
        "calibrate",
        bag.to_str().unwrap(),
        "--platform",
        platform,
        "--out",
        fitted.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    (fitted, serde_json::from_str(&out).unwrap())
}

/// Records trial 0 of a calibration-drive scenario, unmonitored, into `bag`.
fn record_drive(scenario: &str, bag: &std::path::Path) {
    let (code, _, err) = rollguard(&[
        "sim",
        "--scenario",
        scenario,
        "--trial",
        "0",
        "--monitor",
        "off",
        "--log",
        bag.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
}

/// `platforms/{name}.toml` holds the turn bound and β of the fit `j`
/// (`calibrate --json`), written exactly.
fn assert_is_shipped_fit(root: &str, name: &str, j: &serde_json::Value) {
    assert_file_is_fit(&format!("{root}/platforms/{name}.toml"), j);
}

/// The platform file at `path` holds the turn bound and β of the fit `j`
/// (`calibrate --json`), written exactly.
fn assert_file_is_fit(path: &str, j: &serde_json::Value) {
    let name = path;
    let shipped = std::fs::read_to_string(path).unwrap();
    let value = |key: &str| -> String {
        shipped
            .lines()
            .find(|l| l.split('=').next().map(str::trim) == Some(key))
            .and_then(|l| l.split('=').nth(1))
            .map(|v| v.split('#').next().unwrap_or("").trim().to_string())
            .unwrap_or_default()
    };
    let w = &j["turn_rate_error_vs_w"];
    let f = |k: usize| w[k].as_f64().unwrap_or(f64::NAN);
    assert_eq!(
        value("turn_rate_vs_w"),
        format!("[{:?}, {:?}, {:?}]", f(0), f(1), f(2)),
        "{name} is not this fit: regenerate it (its header says how)"
    );
    assert_eq!(
        value("beta_m"),
        format!("{:?}", j["beta_m"].as_f64().unwrap_or(f64::NAN)),
        "{name}"
    );
}

/// Runs `scripts/sim-calibrate.py` on `scenario` with this build and holds
/// every file it writes to the one shipped in `platforms/`, byte for byte:
/// the campaigns' monitors believe these (issue 11 item 6), so when the
/// simulator or the calibration changes they must be regenerated (the
/// command is in each file's header).
fn assert_shipped_sim_calibrations(scenario: &str, expected: &[&str]) {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");
    let dir = std::env::temp_dir().join(format!(
        "rollguard-simcal-{scenario}-{}",
        std::process::id()
    ));
    let out = Command::new("python3")
        .arg(format!("{root}/scripts/sim-calibrate.py"))
        .arg(env!("CARGO_BIN_EXE_rollguard"))
        .arg(format!("{root}/scenarios/{scenario}.toml"))
        .arg(&dir)
        .output()
        .expect("python3 runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mut written: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    written.sort();
    let mut want: Vec<String> = expected.iter().map(|n| format!("{n}.toml")).collect();
    want.sort();
    assert_eq!(written, want);
    for name in expected {
        let fresh = std::fs::read_to_string(dir.join(format!("{name}.toml"))).unwrap();
        let shipped = std::fs::read_to_string(format!("{root}/platforms/{name}.toml")).unwrap();
        assert!(
            fresh == shipped,
            "platforms/{name}.toml is not the fit of its drives: regenerate it with \
             scripts/sim-calibrate.py (its header says how)"
        );
        // And it is the built-in name the scenario's monitor_platform takes.
        let (code, _, err) = rollguard(&[
            "assess",
            "--platform",
            name,
            "--slope-deg",
            "0",
            "--heading-deg",
            "0",
            "--v",
            "0",
            "--w",
            "0",
        ]);
        assert_eq!(code, 0, "{err}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// random-slopes' two platforms, each fitted at mu 0.8 and 3.
#[test]
fn the_shipped_sim_calibrations_are_the_fits_of_their_drives_random_slopes() {
    assert_shipped_sim_calibrations(
        "random-slopes",
        &[
            "random-slopes-husky-gazebo-calibrated",
            "random-slopes-jackal-calibrated",
        ],
    );
}

/// The field campaign's seven platforms, each fitted at mu 0.5 and 1.2.
#[test]
fn the_shipped_sim_calibrations_are_the_fits_of_their_drives_field() {
    assert_shipped_sim_calibrations(
        "field",
        &[
            "field-husky-calibrated",
            "field-husky-ur5e-stowed-calibrated",
            "field-husky-ur5e-reaching-calibrated",
            "field-husky-mast-calibrated",
            "field-husky-mast-200Nm-calibrated",
            "field-jackal-calibrated",
            "field-jackal-top-box-calibrated",
        ],
    );
}

/// A payload platform (a file that names a `base`) has no [kinematics] or
/// [error_bounds] of its own: `calibrate --out` wrote it back unchanged,
/// the fit lost without a word (every payload platform of the field
/// campaign's "calibrated" monitors carried the stock Husky's or Jackal's
/// paper bounds), and its leave-one-log-out figures scored the base's
/// bounds. The written file now carries the fit and loads.
#[test]
fn a_payload_platforms_fit_lands_in_the_file_calibrate_writes() {
    let dir = std::env::temp_dir().join(format!("rollguard-payload-cal-{}", std::process::id()));
    let (fitted, j) = fit_husky_drive(&dir, "husky-mast", "mast-fitted.toml");
    assert_file_is_fit(fitted.to_str().unwrap(), &j);
    let text = std::fs::read_to_string(&fitted).unwrap();
    assert!(!text.lines().any(|l| l.starts_with("base =")), "{text}");
    assert!(text.contains("[[payload]]") && text.contains("name = \"husky-mast\""));
    // It loads, payload included: the mast's static tip angle, not the stock one's.
    let (code, out, err) = rollguard(&[
        "assess",
        "--platform",
        fitted.to_str().unwrap(),
        "--slope-deg",
        "0",
        "--heading-deg",
        "0",
        "--v",
        "0",
        "--w",
        "0",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let a: serde_json::Value = serde_json::from_str(&out).unwrap();
    let h = a["cg_height_m"].as_f64().unwrap();
    assert!(
        (0.35..0.45).contains(&h),
        "the stock Husky's CG is 0.189 m: {a}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// The Jackal's calibration drive, fitted, is the shipped jackal-calibrated.
#[test]
fn the_shipped_jackal_calibration_is_the_fit_of_its_drive() {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");
    let dir = std::env::temp_dir().join(format!("rollguard-jackal-cal-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bag = dir.join("drive-jackal.mcap");
    record_drive(
        &format!("{root}/scenarios/calibration-drive-jackal.toml"),
        &bag,
    );
    let (code, out, err) = rollguard(&[
        "calibrate",
        bag.to_str().unwrap(),
        "--platform",
        "jackal",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let j: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_is_shipped_fit(root, "jackal-calibrated", &j);
    // And it loads as the built-in name a scenario's monitor_platform takes.
    let (code, _, err) = rollguard(&[
        "assess",
        "--platform",
        "jackal-calibrated",
        "--slope-deg",
        "0",
        "--heading-deg",
        "0",
        "--v",
        "0",
        "--w",
        "0",
    ]);
    assert_eq!(code, 0, "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

/// `simcheck --torque-nm` reaches the ride check too: it was taken for the
/// kinematics only, and the ride silently ran the stock 60 N m motors.
#[test]
fn simcheck_ride_runs_the_motors_torque_nm_asks_for() {
    let (code, out, err) = rollguard(&[
        "simcheck",
        "--checks",
        "ride",
        "--friction",
        "1.2,3",
        "--torque-nm",
        "150",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let j: serde_json::Value = serde_json::from_str(&out).unwrap();
    let cases = j["ride"]["cases"].as_array().cloned().unwrap_or_default();
    let torques = |mu: f64| -> Vec<f64> {
        let mut t: Vec<f64> = cases
            .iter()
            .filter(|c| c["friction"].as_f64() == Some(mu))
            .filter_map(|c| c["wheel_torque_max_nm"].as_f64())
            .collect();
        t.dedup();
        t
    };
    assert_eq!(torques(1.2), vec![150.0], "{j}");
    // At mu 3 the paper's 200 N m as well.
    assert_eq!(torques(3.0), vec![150.0, 200.0], "{j}");
}
