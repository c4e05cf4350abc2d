//! # rollguard-core
//!
//! The `no_std` heart of rollguard: a runtime monitor that protects
//! skid-steer ground robots from untripped rollovers. Each tick it takes the
//! autonomy's proposed velocity command, the measured speed, turn rate and
//! terrain attitude, predicts with a motion model and a rollover index
//! whether executing the command could tip the robot — sideways (a
//! rollover) or over an axle (a pitch-over) — and passes, limits or brakes.
//!
//! No clock, files, threads, allocation or panics: time and state are
//! passed to [`Monitor::step`], so a simulator, a ROS node and bag replay all
//! drive the same function.
//!
//! ```
//! use rollguard_core::{presets, Action, Attitude, Class, MeasuredState, Mode, Monitor, Settings, Twist};
//!
//! // A Jackal on a 40° slope with the downhill side on its right, driving at
//! // 1 m/s and turning left (loading the downhill side) at 2.5 rad/s, is asked
//! // to tighten the turn to 3.6 rad/s:
//! let state = MeasuredState {
//!     twist: Twist::new(1.0, 2.5),
//!     attitude: Attitude::new(40f64.to_radians(), 90f64.to_radians()),
//!     stamp_s: 10.0,
//! };
//! let command = Twist::new(1.0, 3.6);
//!
//! // Brake mode: a controlled stop, no turn, the speed ramped down at a rate
//! // its pitch-over index can take (the Jackal's controller would brake a
//! // (0, 0) command at 20 m/s²).
//! let brake = Settings { mode: Mode::Brake, ..Settings::default() };
//! let mut monitor = Monitor::new(presets::jackal(), brake).unwrap();
//! let stop = monitor.controlled_stop(10.0, &state);
//! let d = monitor.step(10.0, &state, command);
//! assert_eq!((d.class, d.action), (Class::Critical, Action::Brake));
//! assert_eq!(d.output, stop);
//! assert!(d.output.w_radps == 0.0 && d.output.v_mps < 1.0);
//!
//! // Limit mode, the default: the largest fraction of the way from that stop
//! // to the command whose whole prediction stays within the limit.
//! let mut monitor = Monitor::new(presets::jackal(), Settings::default()).unwrap();
//! let d = monitor.step(10.0, &state, command);
//! assert_eq!((d.class, d.action), (Class::Critical, Action::Limit));
//! assert!(d.output.v_mps > stop.v_mps && d.output.w_radps > 0.0 && d.output.w_radps < 3.6);
//! println!("peak {:.2} > limit: {}", d.peak_index, d.reason);
//! ```
//!
//! Sign conventions are REP-103 throughout (x forward, y left, ω
//! counter-clockwise positive); see [`kinematics`] and [`terrain`].

#![cfg_attr(not(feature = "std"), no_std)]
#![warn(missing_docs)]
#![deny(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
#![cfg_attr(test, allow(clippy::unwrap_used, clippy::expect_used, clippy::panic))]

pub mod baselines;
pub mod decision;
pub mod energy;
pub mod error_bounds;
pub mod kinematics;
pub mod math;
pub mod matrix;
pub mod model;
pub mod monitor;
pub mod paper;
pub mod payload;
pub mod platform;
pub mod presets;
pub mod ramp;
mod reach;
pub mod rollover;
pub mod settings;
pub mod terrain;
pub mod tilt_rate;

pub use decision::{Action, Class, Decision, Field, Reason, REASON_KINDS};
pub use error_bounds::{ErrorBounds, Quadratic};
pub use kinematics::{Twist, WheelSpeeds};
pub use model::{AnyModel, LinearGraphModel, ModelKind, MotionModel, RateLimitedModel};
pub use monitor::{
    Assessment, MeasuredState, Monitor, SetupError, RISK_LOWERING_MIN_DROP, TURN_LOOKAHEAD_S,
    TURN_SWEEP_MAX_RAD,
};
pub use payload::Payload;
pub use platform::{
    DriveTrain, Geometry, InvalidParam, Kinematics, Limits, MassProperties, Platform,
};
pub use rollover::{IndexForm, Loads, RolloverIndex, Side, SideIndices};
pub use settings::{Mode, Settings};
pub use terrain::{Attitude, AttitudeError};
