//! Scenario files refused before anything is allocated or run: names that
//! would be paths, sizes that would never end or never fit, and platform
//! paths taken relative to the scenario file.

use rollguard_sim::scenario::{is_safe_name, Scenario, MAX_TRIALS};

const PAPER: &str = include_str!("../../../scenarios/paper-40deg.toml");

fn error(text: &str) -> String {
    match Scenario::parse("test.toml", text) {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(e) => e.to_string(),
    }
}

fn with_name(name: &str) -> String {
    let text = PAPER.replacen(
        "name = \"paper-40deg\"",
        &format!("name = {}", toml_string(name)),
        1,
    );
    assert!(text != PAPER || name == "paper-40deg");
    text
}

fn toml_string(s: &str) -> String {
    let mut out = String::from("\"");
    for c in s.chars() {
        match c {
            '"' | '\\' => {
                out.push('\\');
                out.push(c);
            }
            c if c.is_control() => out.push_str(&format!("\\u{:04x}", c as u32)),
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

#[test]
fn a_scenario_name_is_one_safe_folder_name_never_a_path() {
    for bad in [
        "",
        ".",
        "..",
        "../../x",
        "/tmp/x",
        "a/b",
        "a\\b",
        ".hidden",
        "-rf",
        "x\u{1b}[2J",
        "name with spaces",
        &"a".repeat(65),
    ] {
        assert!(!is_safe_name(bad), "{bad:?}");
        let e = error(&with_name(bad));
        assert!(
            e.contains("test.toml") && e.contains("`name`") && e.contains("out/<name>/"),
            "{bad:?}: {e}"
        );
        assert!(!e.contains('\u{1b}'), "{e}");
    }
    for good in ["paper-40deg", "a", "run_2.b", &"a".repeat(64)] {
        assert!(is_safe_name(good), "{good:?}");
        Scenario::parse("test.toml", &with_name(good)).unwrap();
    }
}

#[test]
fn a_trial_that_would_never_end_is_refused_before_running() {
    // 3 rotations at 1e-9 rad/s: 1.9e10 s.
    let text = PAPER.replace(
        "commands = [[0.5, 0.5], [0.5, 1.0], [0.5, 1.5], [0.5, 2.0], [1.0, 0.5], [1.0, 1.0], [1.0, 1.5], [1.0, 2.0]]",
        "commands = [[0.5, 1e-9]]",
    );
    assert!(text.contains("1e-9"));
    let e = error(&text);
    assert!(
        e.contains("autonomy.commands")
            && e.contains("3600 s")
            && e.contains("1.8849555921538757e10 s"),
        "{e}"
    );
    assert!(e.len() < 300, "{e}");
}

#[test]
fn a_scenario_that_expands_past_the_trial_limit_is_refused_before_allocating() {
    // 2,000 commands × 10,000 trials: 2e7 planned trials (tens of GB).
    let commands: Vec<String> = (0..2000)
        .map(|k| format!("[0.5, {}]", 0.5 + k as f64 * 1e-4))
        .collect();
    let text = PAPER
        .replace(
            "commands = [[0.5, 0.5], [0.5, 1.0], [0.5, 1.5], [0.5, 2.0], [1.0, 0.5], [1.0, 1.0], [1.0, 1.5], [1.0, 2.0]]",
            &format!("commands = [{}]", commands.join(", ")),
        )
        .replace("trials_per_command = 10", "trials_per_command = 10000");
    let started = std::time::Instant::now();
    let e = error(&text);
    assert!(
        e.contains("autonomy")
            && e.contains(&MAX_TRIALS.to_string())
            && e.contains("20000000 (2000 × 10000 × 1)"),
        "{e}"
    );
    assert!(started.elapsed().as_secs_f64() < 5.0);
    // Steps programs: each trial holds its own copy of the step list.
    let steps: Vec<String> = (0..2000).map(|k| format!("[{k}.0, 0.5, 0.0]")).collect();
    let text = include_str!("../../../scenarios/calibration-drive.toml");
    let start = text.find("steps = [").unwrap();
    let end = start + text[start..].find("\n]").unwrap() + 2;
    let text = format!(
        "{}steps = [{}]{}",
        &text[..start],
        steps.join(", "),
        &text[end..]
    );
    let text = regex_free_replace_trials(&text, 1000);
    let e = error(&text);
    assert!(
        e.contains("autonomy.steps") && e.contains("2000000 (2000 × 1000 × 1)"),
        "{e}"
    );
}

/// `trials = N` in the `[autonomy]` table set to `n`.
fn regex_free_replace_trials(text: &str, n: usize) -> String {
    let lines: Vec<String> = text
        .lines()
        .map(|l| {
            if l.trim_start().starts_with("trials =") {
                format!("trials = {n}")
            } else {
                l.to_string()
            }
        })
        .collect();
    assert!(lines.iter().any(|l| l == &format!("trials = {n}")));
    lines.join("\n")
}

#[test]
fn monitor_platform_paths_resolve_against_the_scenario_file_not_the_working_directory() {
    let dir = std::env::temp_dir().join(format!("rg-scenario-rel-{}", std::process::id()));
    let sub = dir.join("scenarios");
    std::fs::create_dir_all(&sub).unwrap();
    let jackal = include_str!("../../../platforms/jackal.toml");
    std::fs::write(sub.join("believed.toml"), jackal).unwrap();
    let text = PAPER.replacen(
        "monitor_platform = \"husky-gazebo-calibrated\"\n",
        "monitor_platform = \"believed.toml\"\n",
        1,
    );
    assert!(text.contains("monitor_platform = \"believed.toml\""));
    let path = sub.join("paper.toml");
    std::fs::write(&path, &text).unwrap();
    // The working directory (the crate's folder under cargo test) has no
    // believed.toml; the scenario's folder does.
    assert!(!std::path::Path::new("believed.toml").exists());
    let s = Scenario::load(&path).unwrap();
    let believed = rollguard_config::parse_platform("jackal", jackal)
        .unwrap()
        .platform;
    assert_eq!(s.trials[0].nominal, believed);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn scenario_files_are_read_with_a_size_limit() {
    let dir = std::env::temp_dir().join(format!("rg-scenario-big-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("big.toml");
    let mut text = PAPER.to_string();
    while text.len() as u64 <= rollguard_config::MAX_TOML_BYTES {
        text.push_str("# padding padding padding padding padding padding padding\n");
    }
    std::fs::write(&path, &text).unwrap();
    let e = Scenario::load(&path).unwrap_err().to_string();
    assert!(e.contains("big.toml") && e.contains("1 MiB limit"), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}

/// Issue 9 traces: field trials on slopes steeper than their grip slid from
/// t = 0 whatever was commanded, and counted against the monitor. Every
/// planned field trial can hold its place at rest (tan α ≤ μ − 0.1) and
/// starts below the static-index limit with its true (perturbed) platform.
#[test]
fn every_field_trial_starts_where_the_vehicle_can_hold_at_rest() {
    let s = Scenario::parse("field.toml", include_str!("../../../scenarios/field.toml")).unwrap();
    assert_eq!(s.trials.len(), 7 * 30);
    for t in &s.trials {
        let grip_left = t.physics.friction - t.physics.slope_rad.tan();
        assert!(
            grip_left >= 0.1 - 1e-12,
            "trial {}: slope {:.1}° at μ {:.2}",
            t.index,
            t.physics.slope_rad.to_degrees(),
            t.physics.friction
        );
        let rest = rollguard_sim::scenario::static_index_at_rest(
            &t.truth,
            t.physics.slope_rad,
            t.start_yaw_rad,
        );
        assert!(rest <= 0.8, "trial {}: index {rest} at rest", t.index);
        // The truth is exact; the monitor's belief carries the payload's
        // declared uncertainty.
        assert_eq!(t.truth.mass.cg_uncertainty_m, [0.0; 3]);
    }
    // A bad margin is refused with its field.
    let text = include_str!("../../../scenarios/field.toml")
        .replace("start_grip_margin = 0.1", "start_grip_margin = -0.5");
    let e = error(&text);
    assert!(
        e.contains("terrain.start_grip_margin") && e.contains("-0.5"),
        "{e}"
    );
}

/// A table that lifts the simulated wheel limit (the field campaign's
/// 200 N m mast Husky, 2.2 m/s) must not leave its monitor believing the
/// stock 1.0 m/s: its model would saturate where the wheels do not.
#[test]
fn a_monitor_platform_slower_than_the_tables_wheel_limit_is_refused() {
    let field = include_str!("../../../scenarios/field.toml");
    let text = field.replacen(
        "monitor_platform = \"field-husky-mast-200Nm-calibrated\"",
        "monitor_platform = \"field-husky-mast-calibrated\"",
        1,
    );
    assert_ne!(text, field);
    let e = Scenario::parse("field.toml", &text)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("platform.monitor_platform")
            && e.contains("wheel_speed_max_mps")
            && e.contains('1'),
        "{e}"
    );
    assert!(Scenario::parse("field.toml", field).is_ok());
}

/// `terrain.edge_distance_m` and `terrain.edge_fold_deg` put a fold in each
/// trial's ground, drawn within their ranges; the other trials' draws are
/// untouched where they are absent; one without the other, or a range out
/// of bounds, is refused naming the field.
#[test]
fn a_fold_in_the_ground_is_drawn_within_its_ranges_and_bad_ones_are_refused() {
    let field = include_str!("../../../scenarios/field.toml");
    let with = |extra: &str| {
        field.replacen(
            "start_grip_margin = 0.1",
            &format!("start_grip_margin = 0.1\n{extra}"),
            1,
        )
    };
    let text = with("edge_distance_m = [1.5, 6.0]\nedge_fold_deg = [-15.0, 15.0]");
    let s = Scenario::parse("field.toml", &text).unwrap();
    let plain = Scenario::parse("field.toml", field).unwrap();
    assert!(plain.trials.iter().all(|t| t.physics.edge.is_none()));
    let mut crests = 0;
    for (t, p) in s.trials.iter().zip(&plain.trials) {
        let e = t.physics.edge.expect("every trial has a fold");
        assert!((1.5..=6.0).contains(&e.distance_m), "{e:?}");
        assert!(e.fold_rad.abs() <= 15f64.to_radians() + 1e-12, "{e:?}");
        assert!(e.bearing_rad.abs() <= std::f64::consts::PI, "{e:?}");
        crests += usize::from(e.fold_rad > 0.0);
        // Drawn after everything else: the rest of the trial is the same.
        assert_eq!(t.physics.slope_rad, p.physics.slope_rad);
        assert_eq!(t.start_yaw_rad, p.start_yaw_rad);
    }
    assert!(
        crests > 0 && crests < s.trials.len(),
        "crests and sags: {crests}"
    );
    for (extra, field_name, shown) in [
        (
            "edge_distance_m = [1.5, 6.0]",
            "terrain.edge_fold_deg",
            "None",
        ),
        (
            "edge_fold_deg = [-5.0, 5.0]",
            "terrain.edge_fold_deg",
            "None",
        ),
        (
            "edge_distance_m = [0.2, 6.0]\nedge_fold_deg = [-5.0, 5.0]",
            "terrain.edge_distance_m",
            "0.2",
        ),
        (
            "edge_distance_m = [2.0, 6.0]\nedge_fold_deg = [5.0, -5.0]",
            "terrain.edge_fold_deg",
            "[5.0, -5.0]",
        ),
    ] {
        let e = Scenario::parse("field.toml", &with(extra))
            .unwrap_err()
            .to_string();
        assert!(e.contains(field_name) && e.contains(shown), "{extra}: {e}");
    }
}
