//! # rollguard-calibrate
//!
//! Turns logs of a real (or simulated) robot into the numbers a platform
//! file needs: Savitzky–Golay smoothing that matches scipy, the effective
//! track β, and the error envelope of Eq. 11; and scores a platform file on
//! logs it was not fitted on.
#![warn(missing_docs)]
#![deny(clippy::unwrap_used, clippy::expect_used)]
#![cfg_attr(test, allow(clippy::unwrap_used))]

pub mod check;
pub mod fit;
pub mod log;
pub mod pipeline;
pub mod powertrain;
pub mod report;
pub mod saturation;
pub mod savgol;
