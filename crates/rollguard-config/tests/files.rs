//! Platform and monitor files: the shipped ones load, bad ones fail with the
//! field, the expected range and the value found.

use rollguard_config::{load_platform, load_settings, parse_platform, parse_settings, ConfigError};
use rollguard_core::{presets, Mode, Settings};

const HUSKY: &str = include_str!("../../../platforms/husky.toml");

/// The Husky file with one line's value replaced.
fn husky_with(key: &str, value: &str) -> String {
    let mut done = false;
    let out: Vec<String> = HUSKY
        .lines()
        .map(|l| {
            if !done && l.trim_start().starts_with(&format!("{key} =")) {
                done = true;
                format!("{key} = {value}")
            } else {
                l.to_string()
            }
        })
        .collect();
    assert!(done, "no key {key} in husky.toml");
    out.join("\n")
}

fn invalid_message(text: &str) -> String {
    match parse_platform("test.toml", text) {
        Err(e @ ConfigError::Invalid { .. }) => e.to_string(),
        other => panic!("expected an Invalid error, got {other:?}"),
    }
}

#[test]
fn shipped_platforms_load_and_match_the_core_presets() {
    // presets.rs mirrors these files for no_std users and tests; if this
    // fails, update crates/rollguard-core/src/presets.rs with the file.
    assert_eq!(load_platform("husky").unwrap().platform, presets::husky());
    assert_eq!(load_platform("jackal").unwrap().platform, presets::jackal());
}

#[test]
fn the_gazebo_husky_differs_from_the_husky_only_in_its_wheel_envelope() {
    let mut g = load_platform("husky-gazebo").unwrap().platform;
    assert_eq!(g.limits.wheel_speed_max_mps, 2.2);
    g.limits.wheel_speed_max_mps = 1.0;
    assert_eq!(g, presets::husky());
}

#[test]
fn platform_loads_from_a_path_too() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../platforms/jackal.toml");
    let p = load_platform(path).unwrap();
    assert_eq!(p.name, "jackal");
    assert!(p.source.ends_with("jackal.toml"));
}

#[test]
fn negative_mass_names_field_range_and_value() {
    let msg = invalid_message(&husky_with("chassis_mass_kg", "-3.0"));
    assert!(msg.contains("mass.chassis_mass_kg"), "{msg}");
    assert!(msg.contains("> 0"), "{msg}");
    assert!(msg.contains("-3"), "{msg}");
    assert!(msg.contains("test.toml"), "{msg}");
}

#[test]
fn non_finite_value_is_rejected() {
    let msg = invalid_message(&husky_with("cg_height_m", "nan"));
    assert!(
        msg.contains("mass.cg_height_m") && msg.contains("NaN"),
        "{msg}"
    );
    let msg = invalid_message(&husky_with("track_m", "inf"));
    assert!(msg.contains("geometry.track_m"), "{msg}");
}

#[test]
fn unordered_limits_are_rejected() {
    let msg = invalid_message(&husky_with("brake_decel_mps2", "4.0"));
    assert!(
        msg.contains("limits.brake_decel_mps2") && msg.contains("accel_max"),
        "{msg}"
    );
}

#[test]
fn negative_error_bound_is_rejected() {
    let msg = invalid_message(&husky_with("speed_vs_v", "[0.0, -0.5, 0.1]"));
    assert!(msg.contains("error_bounds.speed_vs_v"), "{msg}");
}

#[test]
fn missing_unknown_and_mistyped_keys_are_parse_errors_naming_the_key() {
    let missing = HUSKY.replace("wheelbase_m = 0.512", "");
    let e = parse_platform("t.toml", &missing).unwrap_err().to_string();
    assert!(e.contains("wheelbase_m"), "{e}");
    let unknown = HUSKY.replace(
        "wheelbase_m = 0.512",
        "wheelbase_m = 0.512\nwheel_base = 0.5",
    );
    let e = parse_platform("t.toml", &unknown).unwrap_err().to_string();
    assert!(e.contains("wheel_base"), "{e}");
    let e = parse_platform("t.toml", &husky_with("v_max_mps", "\"fast\""))
        .unwrap_err()
        .to_string();
    assert!(e.contains("v_max_mps") || e.contains("line"), "{e}");
}

#[test]
fn unknown_platform_lists_the_builtins() {
    let e = load_platform("no-such-robot").unwrap_err().to_string();
    assert!(
        e.contains("husky") && e.contains("jackal") && e.contains("no-such-robot"),
        "{e}"
    );
}

#[test]
fn example_monitor_file_documents_exactly_the_defaults() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../config/monitor.example.toml"
    );
    assert_eq!(
        load_settings(std::path::Path::new(path)).unwrap(),
        Settings::default()
    );
    assert_eq!(
        rollguard_config::load_monitor_file(std::path::Path::new(path))
            .unwrap()
            .node,
        rollguard_config::NodeSettings::default()
    );
}

#[test]
fn paper_mode_file_takes_the_paper_defaults() {
    let s = parse_settings("m.toml", "[monitor]\nmode = \"paper\"\n").unwrap();
    assert_eq!(s, Settings::paper());
    assert_eq!(parse_settings("m.toml", "").unwrap(), Settings::default());
}

#[test]
fn bad_monitor_values_fail_before_anything_runs() {
    let e = parse_settings("m.toml", "[monitor]\nrho_max = 1.5\n")
        .unwrap_err()
        .to_string();
    assert!(e.contains("monitor.rho_max") && e.contains("1.5"), "{e}");
    let e = parse_settings("m.toml", "[monitor]\nmode = \"gentle\"\n")
        .unwrap_err()
        .to_string();
    assert!(e.contains("gentle"), "{e}");
    let e = parse_settings(
        "m.toml",
        "[monitor]\nperiod_s = 5.0\nprediction_step_s = 0.001\n",
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("prediction_step_s"), "{e}");
    let s = parse_settings("m.toml", "[monitor]\nmode = \"limit\"\n").unwrap();
    assert_eq!(s.mode, Mode::Limit);
}

#[test]
fn the_clearpath_configs_give_each_distro_its_command_types_and_a_namespaced_pipeline() {
    let load = |distro: &str| {
        let path = format!(
            "{}/../../config/husky-a200-{distro}.toml",
            env!("CARGO_MANIFEST_DIR")
        );
        rollguard_config::load_monitor_file(std::path::Path::new(&path)).unwrap()
    };
    use rollguard_config::{CommandType, IdlePolicy};
    for (distro, kind) in [
        ("humble", CommandType::Twist),
        ("jazzy", CommandType::TwistStamped),
    ] {
        let f = load(distro);
        let n = &f.node;
        assert_eq!(n.namespace, "/a200_0000", "{distro}");
        assert_eq!((n.cmd_in_type, n.cmd_out_type), (kind, kind), "{distro}");
        // twist_mux's `external` input, relative: /a200_0000/cmd_vel.
        assert_eq!(n.topics.cmd_out, "cmd_vel", "{distro}");
        // Clearpath's aggregator listens on the namespaced topic.
        assert_eq!(n.topics.diagnostics, "diagnostics", "{distro}");
        assert_eq!(n.on_idle, IdlePolicy::Silent, "{distro}");
        assert_eq!(n.imu.frame_id, "imu_0_link", "{distro}");
    }
}

#[test]
fn payload_presets_combine_with_their_base_as_documented() {
    // husky-ur5e-stowed.toml: 78.282 kg, CG 0.296 m up and 0.086 m forward
    // (the research note's forward kinematics; here from the combination).
    let p = load_platform("husky-ur5e-stowed").unwrap();
    assert_eq!(p.base, presets::husky());
    assert_eq!(p.payloads.len(), 1);
    assert_eq!(p.payloads[0].name, "ur5e");
    let m = p.platform.mass;
    assert!((m.total_mass_kg() - 78.282).abs() < 1e-9);
    // (56.582·0.1888 + 21.7·0.576)/78.282 = 0.296140 m.
    assert!(
        (m.cg_height_m - 0.296_140).abs() < 1e-5,
        "{}",
        m.cg_height_m
    );
    // 21.7·0.310/78.282 = 0.085933 m forward.
    assert!((m.cg_longitudinal_offset_m - 0.085_933).abs() < 1e-5);
    // Reaching forward: 21.7·0.669/78.282 = 0.185452 m forward of centre,
    // leaving 0.256 − 0.185452 = 0.070548 m of front lever.
    let r = load_platform("husky-ur5e-reaching").unwrap().platform;
    assert!((r.cg_to_front_tip_m() - 0.070_548).abs() < 1e-5);
    // The mast: (10.682682 + 16.62626)/68.112 = 0.400942 m.
    let mast = load_platform("husky-mast").unwrap().platform;
    assert!(
        (mast.mass.cg_height_m - 0.400_942).abs() < 1e-5,
        "{}",
        mast.mass.cg_height_m
    );
    // Jackal + 20 kg: (18.431·0.1271 + 20·0.3475)/38.431 = 0.241797 m.
    let j = load_platform("jackal-top-box").unwrap().platform;
    assert!((j.mass.cg_height_m - 0.241_797).abs() < 1e-5);
}

#[test]
fn a_payload_file_names_its_base_by_path_relative_to_itself() {
    let dir = std::env::temp_dir().join(format!("rollguard-payload-{}", std::process::id()));
    std::fs::create_dir_all(dir.join("sub")).unwrap();
    std::fs::write(dir.join("sub/base.toml"), HUSKY).unwrap();
    std::fs::write(
        dir.join("robot.toml"),
        "name = \"mine\"\nbase = \"sub/base.toml\"\n[[payload]]\nname = \"box\"\nmass_kg = 5.0\ncg_m = [0.0, 0.0, 0.5]\n",
    )
    .unwrap();
    let p = load_platform(dir.join("robot.toml").to_str().unwrap()).unwrap();
    assert!((p.platform.mass.total_mass_kg() - 61.582).abs() < 1e-9);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_payloads_and_bases_are_refused_with_the_table_and_field() {
    let e = parse_platform(
        "robot.toml",
        "name = \"x\"\nbase = \"husky\"\n[[payload]]\nname = \"arm\"\nmass_kg = -2.0\ncg_m = [0.0, 0.0, 0.5]\n",
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("payload 0 (`arm`)") && e.contains("payload.mass_kg") && e.contains("-2"),
        "{e}"
    );
    // A base and its own sections at once.
    let e = parse_platform(
        "robot.toml",
        &format!(
            "base = \"husky\"\n{}",
            HUSKY.replace("name = \"husky\"", "name = \"x\"")
        ),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("base") && e.contains("[geometry]"), "{e}");
    // No base and a missing section.
    let e = parse_platform("robot.toml", "name = \"x\"\n")
        .unwrap_err()
        .to_string();
    assert!(e.contains("missing table `[geometry]`"), "{e}");
    // A file whose base is itself stops after a few files.
    let dir = std::env::temp_dir().join(format!("rollguard-loop-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("a.toml"), "name = \"a\"\nbase = \"a.toml\"\n").unwrap();
    let e = load_platform(dir.join("a.toml").to_str().unwrap())
        .unwrap_err()
        .to_string();
    assert!(e.contains("chain deeper"), "{e}");
    std::fs::remove_dir_all(&dir).ok();
    // A payload that puts the CG past the tip line.
    let e = parse_platform(
        "robot.toml",
        "name = \"x\"\nbase = \"jackal\"\n[[payload]]\nname = \"boom\"\nmass_kg = 50.0\ncg_m = [0.0, 0.4, 0.3]\n",
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("cg_lateral_offset_m"), "{e}");
    // Declared uncertainty: a box reaching past a tip line, a negative
    // half-width, a mass fraction of 1 or more.
    for (bad, field) in [
        (
            "cg_uncertainty_m = [0.0, 0.9, 0.0]",
            "mass.cg_uncertainty_m[1]",
        ),
        (
            "cg_uncertainty_m = [-0.01, 0.0, 0.0]",
            "payload.cg_uncertainty_m[0]",
        ),
        ("mass_uncertainty_rel = 1.0", "payload.mass_uncertainty_rel"),
    ] {
        let e = parse_platform(
            "robot.toml",
            &format!("name = \"x\"\nbase = \"jackal\"\n[[payload]]\nname = \"box\"\nmass_kg = 10.0\ncg_m = [0.0, 0.0, 0.3]\n{bad}\n"),
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("payload 0 (`box`)") && e.contains(field),
            "{bad}: {e}"
        );
    }
    // A declared payload uncertainty reaches the monitor's platform.
    let p = load_platform("jackal-top-box").unwrap().platform;
    assert!(p.mass.cg_uncertainty_m.iter().all(|u| *u > 0.0));
    assert!((p.mass.mass_uncertainty_kg - 3.0).abs() < 1e-9);
}

#[test]
fn drive_train_constants_without_a_usable_model_name_the_file_and_the_drive_table() {
    // L = 1e-300 H: the electrical pole −R/L overflows the discretisation.
    let text = husky_with("armature_inductance_h", "1e-300");
    let e = parse_platform("tiny-l.toml", &text)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("tiny-l.toml") && e.contains("[drive] table") && e.contains("drive-train"),
        "{e}"
    );
}

#[test]
fn huge_values_in_messages_are_written_short() {
    let e = invalid_message(&husky_with("chassis_mass_kg", "-1e308"));
    assert!(e.contains("found -1e308"), "{e}");
    assert!(e.len() < 200, "{e}");
}

#[test]
fn control_characters_in_a_platform_file_are_refused_and_never_echoed_raw() {
    // TOML's own escape: the value holds a real ESC.
    let text = HUSKY.replacen("name = \"husky\"", "name = \"hu\\u001b[2Jsky\"", 1);
    assert!(text.contains("\\u001b"));
    let e = parse_platform("esc.toml", &text).unwrap_err().to_string();
    assert!(
        !e.contains('\u{1b}') && e.contains("\\u{1b}[2J") && e.contains("`name`"),
        "{e}"
    );
    // A raw ESC, which the parser refuses and quotes back with its line.
    let text = HUSKY.replacen("name = \"husky\"", "name = \"hu\u{1b}[2Jsky\"", 1);
    let e = parse_platform("esc.toml", &text).unwrap_err().to_string();
    assert!(!e.contains('\u{1b}') && e.contains("\\u{1b}"), "{e}");
    // And in a key.
    let text = format!("{HUSKY}\n[\"x\u{1b}]0;pwned\u{7}\"]\n");
    let e = parse_platform("esc.toml", &text).unwrap_err().to_string();
    assert!(!e.contains('\u{1b}') && !e.contains('\u{7}'), "{e}");
}

#[test]
fn config_files_are_read_with_a_size_limit() {
    let dir = std::env::temp_dir().join(format!("rg-config-big-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let big = dir.join("big.toml");
    let mut text = String::from("[monitor]\n");
    while text.len() as u64 <= rollguard_config::MAX_TOML_BYTES {
        text.push_str("# padding padding padding padding padding padding padding\n");
    }
    std::fs::write(&big, &text).unwrap();
    let e = load_settings(&big).unwrap_err().to_string();
    assert!(
        e.contains("big.toml")
            && e.contains("1 MiB limit")
            && e.contains(&format!("{} bytes", text.len())),
        "{e}"
    );
    let e = load_platform(big.to_str().unwrap())
        .unwrap_err()
        .to_string();
    assert!(e.contains("1 MiB limit"), "{e}");
    std::fs::remove_dir_all(&dir).ok();
    #[cfg(unix)]
    {
        let e = load_settings(std::path::Path::new("/dev/zero"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("/dev/zero") && e.contains("at least"), "{e}");
    }
}

#[test]
fn the_ros2_husky_preset_assumes_no_more_than_the_ros2_controller_gives() {
    // clearpath_common a200 control.yaml (Humble and Jazzy): 1.0 m/s,
    // 1.0 rad/s, 1.0 m/s^2, 1.0 rad/s^2; the same robot as `husky` otherwise.
    let ros2 = load_platform("husky-a200-ros2").unwrap().platform;
    let ros1 = load_platform("husky").unwrap().platform;
    let l = &ros2.limits;
    assert_eq!(
        (
            l.v_max_mps,
            l.w_max_radps,
            l.accel_max_mps2,
            l.yaw_accel_max_radps2
        ),
        (1.0, 1.0, 1.0, 1.0)
    );
    assert!(l.brake_decel_mps2 <= l.accel_max_mps2);
    assert!(l.yaw_brake_decel_radps2 <= l.yaw_accel_max_radps2);
    assert_eq!(ros2.geometry, ros1.geometry);
    assert_eq!(ros2.mass, ros1.mass);
    // The controller's multiplier is the same; β and the error bounds are
    // fitted on the real Husky logs (the file's [FIT]), not the paper's Jackal.
    assert_eq!(
        ros2.kinematics.controller_track_multiplier,
        ros1.kinematics.controller_track_multiplier
    );
    // At no command below the paper's bound, and ten times it at 0.5 rad/s
    // (0.49 against 0.025 rad/s), where the real Husky's settled error is.
    for k in 0..=20 {
        let w = k as f64 * 0.05;
        assert!(
            ros2.error_bounds.turn_rate_radps(0.0, w) >= ros1.error_bounds.turn_rate_radps(0.0, w),
            "w {w}: {:?}",
            ros2.error_bounds
        );
    }
    assert!(
        ros2.error_bounds.turn_rate_radps(0.0, 0.5)
            > 10.0 * ros1.error_bounds.turn_rate_radps(0.0, 0.5),
        "{:?}",
        ros2.error_bounds
    );
    // ROS 1 husky_control's 3 m/s^2 is not what the ROS 2 robot can brake.
    assert_eq!(ros1.limits.accel_max_mps2, 3.0);
}
