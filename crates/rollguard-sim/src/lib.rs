//! # rollguard-sim
//!
//! A rapier3d simulator of skid-steer platforms on slopes with the rollguard
//! monitor in the loop.
#![warn(missing_docs)]

pub mod autonomy;
pub mod breakdown;
pub mod campaign;
pub mod controller;
pub mod outage;
pub mod progress;
pub mod record;
pub mod report;
pub mod ride;
pub mod rng;
pub mod scenario;
pub mod sensors;
pub mod shard;
pub mod simcheck;
pub mod trial;
pub mod vehicle;
