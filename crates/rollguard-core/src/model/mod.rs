//! Motion models: what the platform does when it is sent a velocity command.
//!
//! The monitor only needs nominal predictions of the platform's twist at
//! fixed sample instants; the error bounds widen them. Anything that can
//! predict that implements [`MotionModel`]: the default six-state
//! [`LinearGraphModel`], the simpler [`RateLimitedModel`], and later other
//! steering types.

mod controller;
mod linear_graph;
mod rate_limited;

pub use controller::VelocityController;
pub use linear_graph::{LinearGraphModel, ModelError};
pub use rate_limited::RateLimitedModel;

use crate::kinematics::Twist;

/// A prediction of the platform's response to a velocity command.
pub trait MotionModel {
    /// Spacing of the prediction samples, s.
    fn sample_period_s(&self) -> f64;

    /// Fills `out[k]` with the nominal twist at t = (k + 1)·dt when the
    /// platform, moving at `start` at t = 0, is sent `command` from then on.
    /// Must not allocate or panic for finite inputs.
    fn predict(&self, start: Twist, command: Twist, out: &mut [Twist]);
}

/// Which built-in model to use (selected in the monitor configuration).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum ModelKind {
    /// The six-state DC-motor / traction model (DESIGN.md §4). Default.
    #[default]
    LinearGraph,
    /// The platform's rate limiter and wheel saturation, tracked perfectly.
    RateLimited,
}

/// One of the built-in models, chosen at run time.
// Without an allocator the large variant cannot be boxed; a monitor holds one.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Debug)]
pub enum AnyModel {
    /// See [`LinearGraphModel`].
    LinearGraph(LinearGraphModel),
    /// See [`RateLimitedModel`].
    RateLimited(RateLimitedModel),
}

impl AnyModel {
    /// Builds the chosen model for `platform` sampled every `dt_s` seconds.
    pub fn new(kind: ModelKind, platform: &crate::Platform, dt_s: f64) -> Result<Self, ModelError> {
        Ok(match kind {
            ModelKind::LinearGraph => Self::LinearGraph(LinearGraphModel::new(platform, dt_s)?),
            ModelKind::RateLimited => Self::RateLimited(RateLimitedModel::new(platform, dt_s)?),
        })
    }
}

impl MotionModel for AnyModel {
    fn sample_period_s(&self) -> f64 {
        match self {
            Self::LinearGraph(m) => m.sample_period_s(),
            Self::RateLimited(m) => m.sample_period_s(),
        }
    }

    fn predict(&self, start: Twist, command: Twist, out: &mut [Twist]) {
        match self {
            Self::LinearGraph(m) => m.predict(start, command, out),
            Self::RateLimited(m) => m.predict(start, command, out),
        }
    }
}
