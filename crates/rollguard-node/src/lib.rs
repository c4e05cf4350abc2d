//! # rollguard-node
//!
//! rollguard between an autonomy stack and a platform, as a ROS 2 node
//! speaking DDS through the pure-Rust `ros2-client` and `rustdds` crates (no
//! ROS install needed), and the same logic offline over a recorded bag.
//!
//! - [`supervisor`]: input validation, age checks, failure policy and one
//!   [`rollguard_core::Monitor::step`] per tick, with no transport in it.
//! - [`msgs`]: the ROS 2 messages as serde structs (CDR field order).
//! - [`dds`]: the node itself; [`replay`]: the supervisor over a recorded bag.
//! - [`interfaces`]: the interface guard rustdds needs.
//!
//! ```
//! use rollguard_node::{msgs, supervisor::Supervisor};
//! let husky = rollguard_config::load_platform("husky").unwrap().platform;
//! let node = rollguard_config::NodeSettings::default();
//! let mut s = Supervisor::new(husky, Default::default(), &node, 0).unwrap();
//! s.on_command(0, None, &msgs::Twist::planar(0.5, 0.0)).unwrap();
//! s.on_odometry(0, None, &msgs::Twist::planar(0.5, 0.0)).unwrap();
//! s.on_imu(0, None, &msgs::Quaternion::default()).unwrap();
//! let tick = s.tick(rollguard_node::supervisor::Now::same(20_000_000));
//! assert_eq!(tick.publish.unwrap().v_mps, 0.5); // flat ground: unchanged
//! ```

#![warn(missing_docs)]
#![deny(clippy::unwrap_used, clippy::expect_used)]
#![cfg_attr(test, allow(clippy::unwrap_used, clippy::expect_used))]

pub mod dds;
pub mod interfaces;
pub mod lifecycle;
pub mod mount;
pub mod msgs;
pub mod params;
pub mod replay;
pub mod replay_report;
pub mod supervisor;

/// The ROS 2 distributions whose graph (node list, `ros2 param`, rqt) this
/// build can join: ros2-client's GID layout is fixed at compile time, 16
/// bytes for Iron and newer, 24 for Humble and older (feature `humble`).
/// Topics match either way.
pub const ROS_GRAPH_DISTROS: &str = if cfg!(feature = "humble") {
    "Foxy, Galactic, Humble (24-byte GIDs, built with --features humble)"
} else {
    "Iron, Jazzy and newer (16-byte GIDs; build with --features humble for Humble)"
};
