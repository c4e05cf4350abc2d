//! `rollguard calibrate --check` and fits over several logs, through the
//! binary. The real Husky logs are read from `../shared/data/husky-drive/`
//! beside the repository (or `$ROLLGUARD_SHARED_DATA/husky-drive/`, for a
//! worktree elsewhere), never copied here; the tests that need them skip,
//! saying so, where they are absent.

mod common;
use common::{husky_log, json, rollguard};

fn close(j: &serde_json::Value, want: f64, tol: f64) {
    let x = j.as_f64().unwrap_or(f64::NAN);
    assert!((x - want).abs() <= tol, "{x} vs {want}");
}

#[test]
fn check_pins_the_ros2_husky_preset_on_the_real_ground_logs() {
    let (Some(wet), Some(tile)) = (husky_log("wetgrass.csv"), husky_log("deflated-tile.csv"))
    else {
        return;
    };
    // The preset's own provenance command ([FIT] in husky-a200-ros2.toml).
    let logs = [
        "--wheel-radius-m",
        "0.15875",
        "--log-track-m",
        "0.53846",
        &wet,
        "--wheel-radius-m",
        "0.161827",
        "--log-track-m",
        "0.480865",
        &tile,
    ];
    let mut args = vec!["calibrate", "--check", "husky-a200-ros2", "--json"];
    args.extend(logs);
    let (code, out, err) = rollguard(&args);
    assert_eq!(code, 0, "{err}");
    let j = json(&out);
    let o = &j["overall"];
    assert_eq!(
        (o["steps"].as_u64(), o["points"].as_u64()),
        (Some(245), Some(10_920))
    );
    // Shipped bounds: every step of both logs inside, by 1/1.5.
    assert_eq!(o["point_coverage"], 1.0);
    assert_eq!(o["step_coverage"], 1.0);
    close(&o["worst_step_ratio"], 0.667, 0.001);
    close(&o["bound_scale_for_full_coverage"], 0.667, 0.001);
    close(&o["mean_bound_radps"], 0.344, 0.001);
    close(&o["rms_radps"]["model"], 0.032, 0.001);
    close(&o["rms_radps"]["command"], 0.036, 0.001);
    close(&o["rms_radps"]["eq1_wheels"], 0.034, 0.001);
    let wet_j = &j["logs"][0];
    assert_eq!(wet_j["steps"].as_u64(), Some(45));
    close(
        &wet_j["turn_command_scale"],
        0.53846 / (0.5708 * 1.875),
        1e-9,
    );
    // Its controller capped the wheel difference at 1 rad/s x its 0.53846 m
    // track: found in the wheels, applied, and the model then fits it.
    let sat = &wet_j["turn_saturation"];
    close(&sat["wheel_difference_max_mps"], 0.5385, 0.0005);
    assert_eq!(
        (sat["saturated_steps"].as_u64(), sat["applied"].as_bool()),
        (Some(15), Some(true))
    );
    assert!(j["logs"][1]["turn_saturation"].is_null(), "{j}");
    close(&wet_j["rms_radps"]["model"], 0.048, 0.001);
    // The paper's Jackal bounds (husky.toml keeps them; same model and
    // controller, β 1.03) on the same logs: a quarter of the points outside.
    let mut args = vec!["calibrate", "--check", "husky", "--json"];
    args.extend(logs);
    let (code, out, err) = rollguard(&args);
    assert_eq!(code, 0, "{err}");
    let o = json(&out)["overall"].clone();
    close(&o["point_coverage"], 0.796, 0.001);
    close(&o["step_coverage"], 0.455, 0.001);
    assert!(o["worst_step_ratio"].as_f64().unwrap() > 12.0, "{o}");
    close(&o["mean_bound_radps"], 0.029, 0.001);
    // The table and the report.
    let dir = std::env::temp_dir().join(format!("rollguard-check-{}", std::process::id()));
    let report = dir.join("report");
    let mut args = vec![
        "calibrate",
        "--check",
        "husky-a200-ros2",
        "--report",
        report.to_str().unwrap(),
    ];
    args.extend(logs);
    let (code, out, err) = rollguard(&args);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("overall") && out.contains("deflated-tile.csv"),
        "{out}"
    );
    let md = std::fs::read_to_string(report.join("report.md")).unwrap();
    assert!(
        md.contains("| **overall** | 245 | 10920 | 1.0000 | 1.0000 |"),
        "{md}"
    );
    assert!(std::fs::read_to_string(report.join("check.svg"))
        .unwrap()
        .starts_with("<svg"));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_wheels_off_ground_log_is_kept_out_of_the_fit_in_either_order() {
    let (Some(wet), Some(air)) = (
        husky_log("wetgrass.csv"),
        husky_log("wheels-off-ground.csv"),
    ) else {
        return;
    };
    let (code, out, err) = rollguard(&["calibrate", &wet, "--json"]);
    assert_eq!(code, 0, "{err}");
    let alone = json(&out);
    let dir = std::env::temp_dir().join(format!("rollguard-mixed-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (k, pair) in [[&wet, &air], [&air, &wet]].iter().enumerate() {
        let fitted = dir.join(format!("fitted{k}.toml"));
        let (code, out, err) = rollguard(&[
            "calibrate",
            pair[0],
            pair[1],
            "--json",
            "--out",
            fitted.to_str().unwrap(),
        ]);
        assert_eq!(code, 0, "order {k}: {err}");
        let j = json(&out);
        assert_eq!(j["beta_fitted"], true, "order {k}: {j}");
        for key in [
            "beta_m",
            "turn_rate_error_vs_w",
            "heldout_coverage",
            "steps",
        ] {
            assert_eq!(j[key], alone[key], "order {k}, {key}");
        }
        assert_eq!(j["logs_fitted"], serde_json::json!([wet]));
        assert_eq!(j["logs_excluded"][0]["log"], *air);
        let why = j["logs_excluded"][0]["reason"].as_str().unwrap();
        // Kept out of the turn fit, it now feeds the powertrain fit.
        assert!(
            why.contains("does not see the robot turn")
                && why.contains("feeds only the powertrain fit")
        );
        let text = std::fs::read_to_string(&fitted).unwrap();
        assert!(text.contains("not fitted: ") && text.contains("wheels-off-ground.csv"));
        assert!(
            text.contains("# Powertrain step response of") && text.contains("stays PLACEHOLDER")
        );
        let (_, out, _) = rollguard(&["calibrate", pair[0], pair[1]]);
        assert!(
            out.contains("NOTE: ") && out.contains("kept out of the beta"),
            "{out}"
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_joint_fit_headlines_its_leave_one_log_out_coverage() {
    // Issue 11, item 2: the within-log held-out coverage (1.000 here)
    // overstates what the next day's terrain sees; each log scored by the
    // fit on the other is the honest figure (2026-12-17, settled points,
    // wet grass saturated, least-area envelope: wet grass 0.997 / 0.955,
    // deflated tile 1.000 / 0.995 of points / steps, worst wet-grass step
    // 1.50x its bound, which is why husky-a200-ros2 ships the fit x 1.5).
    let (Some(wet), Some(tile)) = (husky_log("wetgrass.csv"), husky_log("deflated-tile.csv"))
    else {
        return;
    };
    let (code, out, err) = rollguard(&[
        "calibrate",
        "--platform",
        "husky-a200-ros2",
        "--json",
        "--wheel-radius-m",
        "0.15875",
        "--log-track-m",
        "0.53846",
        &wet,
        "--wheel-radius-m",
        "0.161827",
        "--log-track-m",
        "0.480865",
        &tile,
    ]);
    assert_eq!(code, 0, "{err}");
    let j = json(&out);
    let l = &j["leave_one_log_out"];
    close(&l["point_coverage"], 0.9993, 0.0005);
    close(&l["step_coverage"], 0.9876, 0.0005);
    assert_eq!(l["steps"], j["steps"]);
    assert_eq!(l["per_log"][0]["log"], *wet);
    close(&l["per_log"][0]["worst_step_ratio"], 1.50, 0.01);
    close(&l["per_log"][1]["step_coverage"], 0.995, 0.0005);
    // Issue 11 item 4's goals: >= 99 % of points and >= 95 % of steps.
    assert!(l["point_coverage"].as_f64().unwrap() >= 0.99);
    assert!(l["step_coverage"].as_f64().unwrap() >= 0.95);
    // It is below the within-log figure a single-log fit reports.
    assert!(l["step_coverage"].as_f64().unwrap() < j["heldout_coverage"].as_f64().unwrap());
    // One log: nothing to leave out.
    let (_, out, _) = rollguard(&["calibrate", &wet, "--json"]);
    assert!(json(&out)["leave_one_log_out"].is_null());
}

#[test]
fn check_rejects_bad_input_with_exit_2_and_says_why() {
    let dir = std::env::temp_dir().join(format!("rollguard-checkbad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let empty = dir.join("no-steps.csv");
    std::fs::write(
        &empty,
        "t_ns,calib_state,calib_step,icp_index,cmd_vel_x,cmd_vel_omega,meas_left_vel,meas_right_vel,icp_pos_x,icp_pos_y,icp_quat_x,icp_quat_y,icp_quat_z,icp_quat_w\n0,idle,0,0,0,0,0,0,0,0,0,0,0,1\n",
    )
    .unwrap();
    let e = empty.to_str().unwrap();
    let missing = dir.join("missing.csv");
    let cases: [(&[&str], &str); 5] = [
        (
            &["calibrate", "--check", "husky", e],
            "no constant-command step",
        ),
        (
            &["calibrate", "--check", "husky", missing.to_str().unwrap()],
            "missing.csv",
        ),
        (
            &["calibrate", "--check", "no-such-platform", e],
            "no-such-platform",
        ),
        (
            &["calibrate", "--check", "husky", e, "--out", "x.toml"],
            "--out: not with --check",
        ),
        (
            &["calibrate", "--check", "husky", e, "--log-track-m", "-1"],
            "--log-track-m",
        ),
    ];
    for (args, says) in cases {
        let (code, _, err) = rollguard(args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(err.contains(says), "{args:?}: {err}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_logging_controllers_turn_cap_is_found_in_the_wheels_and_can_be_turned_off() {
    // Issue 11 item 4: the wet-grass Husky's wheels top out at a 0.538 m/s
    // difference whatever the command; modelled, the model's RMS on that log
    // falls from 0.178 to 0.048 rad/s; --no-log-saturation gives the old fit.
    let (Some(wet), Some(air)) = (
        husky_log("wetgrass.csv"),
        husky_log("wheels-off-ground.csv"),
    ) else {
        return;
    };
    let run = |extra: &[&str]| {
        let mut a = vec![
            "calibrate",
            "--check",
            "husky-a200-ros2",
            "--json",
            "--wheel-radius-m",
            "0.15875",
            "--log-track-m",
            "0.53846",
            &wet,
            &air,
        ];
        a.extend(extra);
        let (code, out, err) = rollguard(&a);
        assert_eq!(code, 0, "{err}");
        json(&out)
    };
    let on = run(&[]);
    let off = run(&["--no-log-saturation"]);
    close(&on["logs"][0]["rms_radps"]["model"], 0.048, 0.001);
    close(&off["logs"][0]["rms_radps"]["model"], 0.178, 0.001);
    assert_eq!(off["logs"][0]["turn_saturation"]["applied"], false);
    // With the wheels in the air the cap is the same software limit (it
    // does not rise with the load gone), found though that log's pose is blind.
    let air_sat = &on["logs"][1]["turn_saturation"];
    close(&air_sat["wheel_difference_max_mps"], 0.558, 0.002);
    // A log of the platform's own controller (no --log-track-m; a Husky
    // file whose controller track is the logging robot's 0.53846 m):
    // reported, not applied, since the file must say what its own
    // controller does.
    let dir = std::env::temp_dir().join(format!("rollguard-sat-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let own_file = dir.join("own.toml");
    let text = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../platforms/husky.toml"),
    )
    .unwrap()
    .replace(
        "controller_track_multiplier = 1.875",
        "controller_track_multiplier = 0.943343",
    );
    std::fs::write(&own_file, text).unwrap();
    let (code, out, err) = rollguard(&[
        "calibrate",
        "--check",
        own_file.to_str().unwrap(),
        "--json",
        &wet,
    ]);
    assert_eq!(code, 0, "{err}");
    let own = json(&out);
    let sat = &own["logs"][0]["turn_saturation"];
    assert_eq!(sat["applied"], false, "{own}");
    close(&sat["wheel_difference_max_mps"], 0.5385, 0.0005);
    close(&own["logs"][0]["rms_radps"]["model"], 0.182, 0.002);
    std::fs::remove_dir_all(&dir).ok();
}
