//! Monitor settings (platform-independent), with the defaults and the range
//! rules. The `rollguard-config` crate maps `monitor.toml` onto this.

use crate::model::ModelKind;
use crate::platform::InvalidParam;
use crate::rollover::IndexForm;

/// How the monitor intervenes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Mode {
    /// The controlled stop while the proposed command is not safe (the
    /// paper's intervention, non-locking, with the sound check; no turn,
    /// speed ramped at the end-safe rate).
    Brake,
    /// The largest λ ∈ [0, 1] for which stop + λ·(command − stop) passes
    /// (the paper's future work). λ = 0 is the controlled stop. Default:
    /// as safe as brake in every campaign (0 rollovers in both) and keeps
    /// more of the unmonitored distance in every one (README, "Modes,
    /// actions and reasons").
    #[default]
    Limit,
    /// The published check, literally (Eq. 7–11, 1 s period). Unsound
    /// (DESIGN.md §2.5): kept so campaigns can show what it does.
    Paper,
}

impl Mode {
    /// Lower-case name.
    pub fn as_str(self) -> &'static str {
        match self {
            Mode::Brake => "brake",
            Mode::Limit => "limit",
            Mode::Paper => "paper",
        }
    }
}

/// Everything about the monitor that is not the platform.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Settings {
    /// Intervention mode.
    pub mode: Mode,
    /// Decision period Δt, s: the time between calls of `step` (phase 1 of
    /// the check covers Δt + latency). Default 0.02 (50 Hz); paper 1.0.
    pub period_s: f64,
    /// Actuation latency τ, s: from the output leaving the monitor to the
    /// platform acting on it. Default 0.05.
    pub latency_s: f64,
    /// Largest allowed rollover index ρ_max (1 = wheels lift). Default 0.8:
    /// 20 % margin for bumps and roll compliance the plane model ignores.
    pub rho_max: f64,
    /// Which index normalisation. Default per-side (DESIGN.md §2.3).
    pub index_form: IndexForm,
    /// Which motion model. Default linear-graph.
    pub model: ModelKind,
    /// Spacing of the model's prediction samples, s. Default 0.01.
    pub prediction_step_s: f64,
    /// Friction coefficient the terrain is guaranteed to offer; caps the
    /// downhill braking deceleration at μ·g·cos α − g·sin α. Default 1.0.
    pub terrain_friction: f64,
    /// Brake mode: an intervention is held until the proposed command has
    /// passed for this long, s. Default 0.3 (so interventions do not flap
    /// between the stop and the command).
    pub release_hold_s: f64,
    /// Limit mode: a full stop (λ = 0) is held this long before λ may rise
    /// again (at `limit_release_per_s`), s. Default 0: the rate limit alone
    /// keeps the release gradual, and a 0.3 s hold cost 3–7 points of the
    /// unmonitored distance on paper-40deg and the field campaign with no
    /// rollover in either setting (README, "Trade-off curves").
    pub limit_stop_hold_s: f64,
    /// Limit mode: the kept fraction λ may rise by at most this per second,
    /// 1/s. Default 2.0 (full release in 0.5 s).
    pub limit_release_per_s: f64,
    /// Measured state older than this fails safe, s; 0 disables. Default 0.25
    /// (the Husky's own cmd_vel timeout).
    pub max_state_age_s: f64,
    /// Bisection steps of the limit search (λ resolution 2^-n). Default 6
    /// (1/64 of the command; 10 until 2026-12-18): the kept λ is always one
    /// whose tube passed, so fewer steps cost distance, never safety, and on
    /// the three shipped campaigns 6 kept the same distance as 10 within
    /// 0.2 points for 19–33 % fewer instructions on a rejected command
    /// (README "Performance").
    pub limit_search_steps: u8,
    /// Time constant of the measured-load observer, s; 0 turns it off. The
    /// IMU's lateral specific force (fed with
    /// `Monitor::observe_specific_force`), low-passed with this time
    /// constant, minus the model's lateral load at the measured state is
    /// the load the model misses; where positive it is added toward that
    /// side to every lateral load the check predicts. Only adds load, never
    /// removes it. Default 0.3 s (smooths the 20–50 Hz judder of skid
    /// turning; in the simulator it took limit mode's CI rollovers at
    /// (1 m/s, 2 rad/s) from 1 of 6 to 0 without a single extra
    /// intervention on flat ground). The IMU frame must be aligned with
    /// the body, as the attitude already assumes. Paper mode: 0.
    pub load_observer_tau_s: f64,
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            mode: Mode::Limit,
            period_s: 0.02,
            latency_s: 0.05,
            rho_max: 0.8,
            index_form: IndexForm::PerSide,
            model: ModelKind::LinearGraph,
            prediction_step_s: 0.01,
            terrain_friction: 1.0,
            release_hold_s: 0.3,
            limit_stop_hold_s: 0.0,
            limit_release_per_s: 2.0,
            max_state_age_s: 0.25,
            limit_search_steps: 6,
            load_observer_tau_s: 0.3,
        }
    }
}

/// Largest number of prediction samples one check may use.
pub const MAX_PREDICTION_SAMPLES: usize = 256;

fn range(
    field: &'static str,
    x: f64,
    lo: f64,
    hi: f64,
    expected: &'static str,
) -> Result<(), InvalidParam> {
    if x.is_finite() && x >= lo && x <= hi {
        Ok(())
    } else {
        Err(InvalidParam {
            field,
            expected,
            found: x,
        })
    }
}

impl Settings {
    /// The paper's setup: its check, 1 s decision period.
    pub fn paper() -> Self {
        Self {
            mode: Mode::Paper,
            period_s: 1.0,
            rho_max: 1.0,
            index_form: IndexForm::PaperEq7,
            load_observer_tau_s: 0.0,
            ..Self::default()
        }
    }

    /// Prediction samples phase 1 needs (or, in paper mode, one period).
    pub fn phase1_samples(&self) -> usize {
        let horizon = match self.mode {
            Mode::Paper => self.period_s,
            _ => self.period_s + self.latency_s,
        };
        libm::ceil(horizon / self.prediction_step_s - 1e-9).max(1.0) as usize
    }

    /// Checks every setting; the first violation is returned.
    pub fn validate(&self) -> Result<(), InvalidParam> {
        range(
            "monitor.period_s",
            self.period_s,
            1e-4,
            10.0,
            "in [0.0001, 10] s",
        )?;
        range("monitor.latency_s", self.latency_s, 0.0, 2.0, "in [0, 2] s")?;
        range("monitor.rho_max", self.rho_max, 0.05, 1.0, "in [0.05, 1]")?;
        range(
            "monitor.prediction_step_s",
            self.prediction_step_s,
            1e-4,
            0.1,
            "in [0.0001, 0.1] s",
        )?;
        range(
            "monitor.terrain_friction",
            self.terrain_friction,
            0.05,
            5.0,
            "in [0.05, 5]",
        )?;
        range(
            "monitor.release_hold_s",
            self.release_hold_s,
            0.0,
            10.0,
            "in [0, 10] s",
        )?;
        range(
            "monitor.limit_stop_hold_s",
            self.limit_stop_hold_s,
            0.0,
            10.0,
            "in [0, 10] s",
        )?;
        range(
            "monitor.limit_release_per_s",
            self.limit_release_per_s,
            0.01,
            1000.0,
            "in [0.01, 1000] 1/s",
        )?;
        range(
            "monitor.max_state_age_s",
            self.max_state_age_s,
            0.0,
            10.0,
            "in [0, 10] s (0 disables)",
        )?;
        range(
            "monitor.load_observer_tau_s",
            self.load_observer_tau_s,
            0.0,
            5.0,
            "in [0, 5] s (0 disables)",
        )?;
        if self.limit_search_steps == 0 || self.limit_search_steps > 30 {
            return Err(InvalidParam {
                field: "monitor.limit_search_steps",
                expected: "an integer in [1, 30]",
                found: f64::from(self.limit_search_steps),
            });
        }
        let n = (self.period_s + self.latency_s) / self.prediction_step_s;
        if n > MAX_PREDICTION_SAMPLES as f64 {
            return Err(InvalidParam {
                field: "monitor.prediction_step_s",
                expected: "large enough that (period_s + latency_s) / prediction_step_s <= 256",
                found: self.prediction_step_s,
            });
        }
        Ok(())
    }
}
