//! # rollguard-bag
//!
//! ROS 2 messages in CDR and MCAP bags (the `ros2` profile rosbag2 writes),
//! without a ROS install: the simulator records with it, calibration and
//! replay read with it.
//!
//! ```
//! use rollguard_bag::msgs::{decode_twist_stamped, encode_twist_stamped};
//! let bytes = encode_twist_stamped(1.5, "base_link", 0.4, -0.2);
//! assert_eq!(decode_twist_stamped(&bytes).unwrap().2, 0.4);
//! ```
#![warn(missing_docs)]
#![deny(clippy::unwrap_used, clippy::expect_used)]
#![cfg_attr(test, allow(clippy::unwrap_used))]

pub mod bag;
pub mod cdr;
mod compression;
pub mod msgs;

pub use bag::{
    is_mcap, is_mcap_file, read_bag, read_bag_bytes, read_bag_contents, read_bag_contents_bytes,
    read_bag_with_topics, BagContents, BagError, BagMessage, BagMetadata, BagTopic, BagWriter,
    MAX_METADATA_RECORDS, MAX_RECORD_BYTES,
};
