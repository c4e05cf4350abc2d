//! `rollguard node`: the ROS 2 node between autonomy and platform.

use std::ffi::OsString;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::Result;
use rollguard_config::CommandType;

use crate::{args, UsageError};

const HELP: &str = "\
rollguard node — the monitor as a ROS 2 node (DDS, no ROS install needed)

USAGE:
    rollguard node [--platform NAME|FILE] [--config monitor.toml] [--domain-id N]
                   [--name NAME] [--namespace NS] [--use-sim-time]

OPTIONS:
    --platform P     built-in name (husky-a200-ros2, husky, jackal, ...) or a platform file
                     [default: husky-a200-ros2: a Husky on Clearpath's ROS 2 stack, the
                     one this node talks to, with its controller's limits and turn-rate
                     bounds fitted on real Husky logs; `husky` is the ROS 1 Gazebo model,
                     whose 3 rad/s^2 turn braking the ROS 2 controller's 1.0 cannot give]
    --config FILE    monitor and node settings (config/monitor.example.toml documents every key)
    --domain-id N    DDS domain [default: [node] domain_id, else ROS_DOMAIN_ID, else 0]
    --name NAME      node name [default: [node] name, `rollguard`]
    --namespace NS   node namespace [default: [node] namespace, `/`]
    --use-sim-time   ROS time from /clock (rosgraph_msgs/Clock), as use_sim_time in
                     rclcpp: every age and stamp in simulated time; nothing is decided
                     before the first /clock [default: [node] use_sim_time, false]

Subscribes to cmd_vel_in (TwistStamped, or Twist), odom (Odometry), imu (Imu);
publishes cmd_vel_out (TwistStamped or Twist) while a command source is live
and until its stop is done, rollguard/state every tick, diagnostics at 1 Hz
and on every level change. On a Clearpath Husky: config/husky-a200-humble.toml
or config/husky-a200-jazzy.toml. Runs until SIGINT or SIGTERM.

Exit 0 on a signal; 1 if DDS fails; 2 on bad arguments or a bad platform,
configuration file or ROS_DOMAIN_ID, before anything is published.
";

/// The platform a node believes without --platform: the Husky on the ROS 2
/// stack the node talks to (see HELP); `rollguard replay` takes it too for a
/// bag that does not say.
pub(crate) const DEFAULT_PLATFORM: &str = "husky-a200-ros2";

static STOP: AtomicBool = AtomicBool::new(false);

#[cfg(unix)]
extern "C" fn on_signal(_: libc::c_int) {
    STOP.store(true, Ordering::Relaxed);
}

/// Runs the subcommand.
pub fn run(argv: Vec<OsString>) -> Result<()> {
    let mut p = lexopt::Parser::from_args(argv);
    let mut platform = DEFAULT_PLATFORM.to_string();
    let mut config = None;
    let (mut domain, mut name, mut namespace) = (None, None, None);
    let mut use_sim_time = false;
    while let Some(opt) = args::next(&mut p)? {
        let n = args::long_name(&opt)?;
        match n.as_str() {
            "platform" => platform = args::string(&mut p, &n)?,
            "config" => config = Some(args::string(&mut p, &n)?),
            "domain-id" => {
                let d = args::number(&mut p, &n)?;
                if !(0.0..=232.0).contains(&d) || d.fract() != 0.0 {
                    return Err(UsageError(format!(
                        "--domain-id must be an integer in [0, 232], found {}",
                        rollguard_config::Num(d)
                    ))
                    .into());
                }
                domain = Some(d as u16);
            }
            "name" => name = Some(args::string(&mut p, &n)?),
            "namespace" => namespace = Some(args::string(&mut p, &n)?),
            "use-sim-time" => use_sim_time = true,
            "help" => {
                print!("{HELP}");
                return Ok(());
            }
            _ => return Err(opt.unexpected()),
        }
    }
    let loaded = rollguard_config::load_platform(&platform)?;
    let file = rollguard_config::load_monitor_file_or_default(
        config.as_deref().map(std::path::Path::new),
    )?;
    let mut node = file.node;
    // Command-line names go through the same validation as the file's.
    if name.is_some() || namespace.is_some() {
        let raw = rollguard_config::RawNode {
            name: Some(name.unwrap_or(node.name.clone())),
            namespace: Some(namespace.unwrap_or(node.namespace.clone())),
            ..Default::default()
        };
        let checked = raw.into_settings("command line")?;
        node.name = checked.name;
        node.namespace = checked.namespace;
    }
    node.use_sim_time |= use_sim_time;
    let env = std::env::var("ROS_DOMAIN_ID").ok();
    let domain = rollguard_node::dds::domain_id(domain.or(node.domain_id), env.as_deref())
        .map_err(UsageError)?;
    #[cfg(unix)]
    unsafe {
        // SAFETY: the handler only stores to an atomic.
        libc::signal(
            libc::SIGINT,
            on_signal as extern "C" fn(libc::c_int) as *const () as libc::sighandler_t,
        );
        libc::signal(
            libc::SIGTERM,
            on_signal as extern "C" fn(libc::c_int) as *const () as libc::sighandler_t,
        );
    }
    let settings = file.monitor;
    let ns = node.namespace.trim_end_matches('/').to_string();
    let resolve = |t: &str| {
        if t.starts_with('/') {
            t.to_string()
        } else {
            format!("{ns}/{t}")
        }
    };
    let type_name = |t: CommandType| match t {
        CommandType::TwistStamped => "geometry_msgs/msg/TwistStamped",
        CommandType::Twist => "geometry_msgs/msg/Twist",
    };
    let published = rollguard_node::dds::run(
        loaded.platform,
        settings,
        &node,
        domain,
        &STOP,
        |ifaces| {
            eprintln!(
                "rollguard node {} on domain {domain}, {} ({}), mode {}, {} Hz, DDS on [{}]",
                resolve(&node.name),
                loaded.name,
                loaded.source,
                settings.mode.as_str(),
                node.rate_hz,
                ifaces.join(", ")
            );
            eprintln!("  ROS 2 graph: {}", rollguard_node::ROS_GRAPH_DISTROS);
            let t = &node.topics;
            for (dir, topic, ty) in [
                ("in ", &t.cmd_in, type_name(node.cmd_in_type)),
                ("in ", &t.odom, "nav_msgs/msg/Odometry"),
                ("in ", &t.imu, "sensor_msgs/msg/Imu (sensor-data QoS)"),
                ("out", &t.cmd_out, type_name(node.cmd_out_type)),
                ("out", &t.diagnostics, "diagnostic_msgs/msg/DiagnosticArray"),
                ("out", &t.state, "rollguard_msgs/msg/MonitorState"),
            ] {
                eprintln!("  {dir} {:<24} {ty}", resolve(topic));
            }
            if node.use_sim_time {
                eprintln!(
                    "  in  {:<24} rosgraph_msgs/msg/Clock (use_sim_time: nothing is decided before it)",
                    "/clock"
                );
            }
            let mount = match (node.imu.rpy_rad, node.imu.frame_id.as_str()) {
                (Some(r), _) => format!(
                    "at roll/pitch/yaw {:.1}/{:.1}/{:.1} deg in base_link (config)",
                    r[0].to_degrees(),
                    r[1].to_degrees(),
                    r[2].to_degrees()
                ),
                (None, "" | "base_link") => "aligned with base_link".into(),
                (None, f) => format!(
                    "mounted as tf_static's base_link -> {f} says (refused until it is known)"
                ),
            };
            eprintln!(
                "  idle command source: {}; IMU frame {} {mount}",
                match node.on_idle {
                    rollguard_config::IdlePolicy::Silent => format!(
                        "finish the stop, publish zero {} s, then nothing (twist_mux falls through)",
                        node.idle_zero_s
                    ),
                    rollguard_config::IdlePolicy::PublishZero => "publish zero every tick".into(),
                },
                if node.imu.frame_id.is_empty() { "(any)" } else { &node.imu.frame_id },
            );
        },
    )?;
    eprintln!(
        "rollguard node: stopped after {} ticks ({} timer periods missed), {} commands published, {} publish failures, {:.3} s in publish calls",
        published.ticks,
        published.missed_ticks,
        published.commands,
        published.failed,
        published.publish_us as f64 * 1e-6
    );
    Ok(())
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    /// The node's default was `husky`, the ROS 1 Gazebo model: a Husky
    /// run through Clearpath's ROS 2 controller (max_acceleration 1.0 on
    /// both axes) cannot brake its turn at that file's 3 rad/s^2 nor its
    /// speed at 1.5 m/s^2, so every stop the monitor planned was shorter
    /// than the robot's.
    #[test]
    fn the_nodes_default_platform_brakes_no_faster_than_the_ros2_controller_allows() {
        let p = rollguard_config::load_platform(DEFAULT_PLATFORM)
            .unwrap()
            .platform;
        assert!(p.limits.yaw_brake_decel_radps2 <= 1.0, "{:?}", p.limits);
        assert!(p.limits.brake_decel_mps2 <= 1.0, "{:?}", p.limits);
    }
}
