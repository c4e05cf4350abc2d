//! Records a trial as a ROS 2 MCAP bag: `/cmd_vel_in` and `/cmd_vel_out`
//! (TwistStamped), `/odom` (Odometry), `/imu` (Imu), `/joint_states` (the
//! wheel spin rates, `left_wheel`/`right_wheel`), `/tf` (the true pose,
//! `slope` → `base_link`) and `/rollguard/state` (every decision). Foxglove
//! and rosbags open it; `rollguard calibrate` will read it.

use std::collections::BTreeMap;
use std::path::Path;

use rollguard_bag::msgs::{self, MonitorState};
use rollguard_bag::{BagError, BagWriter};

use crate::trial::{TrialResult, TrialSpec};

/// Topic names, as the ROS node uses them.
pub const TOPICS: [&str; 6] = [
    "/cmd_vel_in",
    "/cmd_vel_out",
    "/odom",
    "/imu",
    "/tf",
    "/rollguard/state",
];

/// The name of the metadata record that says how a bag was made.
pub const METADATA_NAME: &str = "rollguard";

/// How a trial's bag was made, for its `rollguard` metadata record:
/// `monitor` (off, paper, brake, limit), `platform_name`, and, for a
/// monitored trial, `platform_toml` and `monitor_toml`, the monitor's
/// platform and settings as file text that reads back to the same values
/// (`rollguard replay` uses them unless told otherwise), with `scenario`,
/// `trial` and the `rollguard_version`.
pub fn metadata(
    spec: &TrialSpec,
    platform_name: &str,
    scenario: &str,
    trial: usize,
) -> BTreeMap<String, String> {
    let mut m = BTreeMap::new();
    m.insert("monitor".into(), spec.monitor.as_str().into());
    m.insert("platform_name".into(), platform_name.into());
    m.insert("scenario".into(), scenario.into());
    m.insert("trial".into(), trial.to_string());
    m.insert(
        "rollguard_version".into(),
        env!("CARGO_PKG_VERSION").to_string(),
    );
    if let Some(settings) = spec.effective_settings() {
        m.insert(
            "platform_toml".into(),
            rollguard_config::platform_text(
                platform_name,
                "the monitor's platform of a rollguard sim recording",
                &spec.monitor_platform,
            ),
        );
        m.insert(
            "monitor_toml".into(),
            rollguard_config::settings_text(&settings),
        );
    }
    m
}

/// Writes `result.trace` (the trial must have been run with a trace) and
/// the `metadata` record ([`metadata`]).
pub fn write_bag(
    path: &Path,
    result: &TrialResult,
    metadata: &BTreeMap<String, String>,
) -> Result<usize, BagError> {
    let mut bag = BagWriter::create(path)?;
    bag.write_metadata(METADATA_NAME, metadata)?;
    bag.add_topic("/cmd_vel_in", &msgs::twist_stamped_type())?;
    bag.add_topic("/cmd_vel_out", &msgs::twist_stamped_type())?;
    bag.add_topic("/odom", &msgs::odometry_type())?;
    bag.add_topic("/imu", &msgs::imu_type())?;
    bag.add_topic("/joint_states", &msgs::joint_state_type())?;
    bag.add_topic("/tf", &msgs::tf_type())?;
    bag.add_topic("/rollguard/state", &msgs::monitor_state_type())?;
    let mut n = 0;
    for p in &result.trace {
        let t = p.t_s.max(0.0);
        bag.write(
            "/cmd_vel_in",
            t,
            &msgs::encode_twist_stamped(t, "base_link", p.command.v_mps, p.command.w_radps),
        )?;
        bag.write(
            "/cmd_vel_out",
            t,
            &msgs::encode_twist_stamped(t, "base_link", p.output.v_mps, p.output.w_radps),
        )?;
        bag.write(
            "/tf",
            t,
            &msgs::encode_tf(
                t,
                "slope",
                "base_link",
                [p.x_m, p.y_m, p.z_m],
                p.orientation,
            ),
        )?;
        n += 3;
        if let Some(s) = p.sample {
            let ts = s.stamp_s.max(0.0);
            bag.write(
                "/odom",
                t,
                &msgs::encode_odometry(
                    ts,
                    "odom",
                    "base_link",
                    [p.x_m, p.y_m, p.z_m],
                    p.orientation,
                    s.odom.v_mps,
                    s.odom.w_radps,
                ),
            )?;
            bag.write(
                "/imu",
                t,
                &msgs::encode_imu(
                    ts,
                    "base_link",
                    s.orientation,
                    s.angular_rate_radps,
                    s.specific_force_mps2,
                ),
            )?;
            let (l, r) = s.wheel_spin_radps;
            bag.write(
                "/joint_states",
                t,
                &msgs::encode_joint_state(ts, &["left_wheel", "right_wheel"], &[l, r]),
            )?;
            n += 3;
        }
        if let Some(d) = p.decision {
            let reason = d.reason.to_string();
            let state = MonitorState {
                safety_class: d.class.as_str(),
                action: d.action.as_str(),
                limit_scale: d.limit_scale,
                peak_index: d.peak_index,
                peak_side: d.peak_side.as_str(),
                output_peak_index: d.output_peak_index,
                index_now: d.index_now,
                margin: d.margin,
                time_to_limit_s: d.time_to_limit_s.unwrap_or(f64::NAN),
                reason_code: d.reason.code(),
                reason: &reason,
                command_in: (p.command.v_mps, p.command.w_radps),
                command_out: (d.output.v_mps, d.output.w_radps),
            };
            bag.write(
                "/rollguard/state",
                t,
                &msgs::encode_monitor_state(t, &state),
            )?;
            n += 1;
        }
    }
    bag.finish()?;
    Ok(n)
}
