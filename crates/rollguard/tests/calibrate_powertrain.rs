//! `rollguard calibrate`'s powertrain fit on the real wheels-off-ground
//! Husky log (read from `../shared/data/husky-drive/` or
//! `$ROLLGUARD_SHARED_DATA/husky-drive/`, never copied here; skipped, saying
//! so, where absent). Tolerances: a rise is timed by rows 0.05 s apart over
//! 0.3-0.6 s, so a slope moves by about 10 % with one row's shift; a gain by
//! one encoder quantum (0.06 rad/s) over the 0.2-1 m/s commands, 3 %; a dead
//! time by one row.

mod common;
use common::{husky_log, json, rollguard};

fn close(j: &serde_json::Value, want: f64, tol: f64) {
    let x = j.as_f64().unwrap_or(f64::NAN);
    assert!((x - want).abs() <= tol, "{x} vs {want} ± {tol}");
}

#[test]
fn the_wheels_off_ground_log_feeds_the_powertrain_fit_and_its_figures_hold() {
    let (Some(wet), Some(air)) = (
        husky_log("wetgrass.csv"),
        husky_log("wheels-off-ground.csv"),
    ) else {
        return;
    };
    let (code, out, err) = rollguard(&[
        "calibrate",
        "--wheel-radius-m",
        "0.15875",
        "--log-track-m",
        "0.53846",
        &wet,
        &air,
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let j = json(&out);
    // Kept out of the turn fit, but not unused.
    assert_eq!(j["logs_excluded"][0]["log"].as_str(), Some(air.as_str()));
    let p = &j["powertrain"][1];
    assert_eq!(p["log"].as_str(), Some(air.as_str()));
    assert_eq!(p["steps"].as_u64(), Some(40));
    close(&p["row_period_s"], 0.05, 0.001);
    close(&p["encoder_period_s"], 0.151, 0.01);
    close(&p["dead_time_s"]["min"], 0.148, 0.05);
    close(&p["dead_time_s"]["median"], 0.248, 0.05);
    // The common speed is rate-limited near 2.3 m/s² in the air, the
    // difference near 1.0 m/s²: constant slopes whatever the step size.
    let (s, d) = (&p["speed"], &p["difference"]);
    assert_eq!(s["shape"], "rate_limit");
    assert_eq!(d["shape"], "rate_limit");
    close(&s["accel_median_mps2"], 2.26, 0.25);
    close(&d["accel_median_mps2"], 1.03, 0.12);
    close(&s["gain_median"], 1.0, 0.03);
    close(&d["gain_median"], 1.03, 0.03);
    close(&p["difference_limit_mps"], 0.567, 0.02);
    let sat = p["saturated_steps"].as_u64().unwrap_or(0);
    assert!((9..=15).contains(&sat), "{sat}");
    let finding = |k: &str| {
        p["findings"]
            .as_array()
            .and_then(|a| a.iter().find(|f| f["parameter"] == k))
            .cloned()
            .unwrap_or_default()
    };
    // The stock Husky file's guaranteed 3 rad/s² turn braking does not hold
    // through this robot's controller; its 3 m/s² acceleration limit does.
    // The first wheel change (0.148 s) is within one encoder period (0.15 s)
    // of the command, so the log proves no latency beyond 0.05 s, but its
    // median says the delay is typically longer, and the message says so.
    assert_eq!(finding("yaw_brake_decel_radps2")["holds"], false);
    let lat = finding("monitor.latency_s");
    assert_eq!(lat["holds"], true, "{lat}");
    assert!(
        lat["text"].as_str().unwrap_or("").contains("suggests"),
        "{lat}"
    );
    assert_eq!(finding("accel_max_mps2")["holds"], true);
}
