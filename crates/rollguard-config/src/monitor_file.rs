//! `monitor.toml`: the raw mirror of the `[monitor]` table and its
//! conversion. Every key is optional; absent keys take the defaults of
//! [`rollguard_core::Settings`] (or of [`Settings::paper`] when
//! `mode = "paper"`). See `config/monitor.example.toml` for units, ranges and
//! defaults.

use serde::Deserialize;

use rollguard_core::{IndexForm, Mode, ModelKind, Settings};

use crate::{parse_toml, ConfigError, NodeSettings, RawNode};

/// The whole file: the monitor's settings and, for `rollguard node`, the
/// `[node]` table.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawMonitorFile {
    /// The `[monitor]` table.
    #[serde(default)]
    pub monitor: RawMonitor,
    /// The `[node]` table.
    #[serde(default)]
    pub node: RawNode,
}

/// A validated monitor file; the default is what an empty file gives.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MonitorFile {
    /// The monitor's settings.
    pub monitor: Settings,
    /// The node's settings.
    pub node: NodeSettings,
}

/// `[monitor]`, key for key.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct RawMonitor {
    pub mode: Option<RawMode>,
    pub period_s: Option<f64>,
    pub latency_s: Option<f64>,
    pub rho_max: Option<f64>,
    pub index_form: Option<RawIndexForm>,
    pub model: Option<RawModel>,
    pub prediction_step_s: Option<f64>,
    pub terrain_friction: Option<f64>,
    pub release_hold_s: Option<f64>,
    pub limit_stop_hold_s: Option<f64>,
    pub limit_release_per_s: Option<f64>,
    pub max_state_age_s: Option<f64>,
    pub limit_search_steps: Option<u8>,
    pub load_observer_tau_s: Option<f64>,
}

/// `mode = "brake" | "limit" | "paper"`.
#[derive(Clone, Copy, Debug, Deserialize)]
#[serde(rename_all = "kebab-case")]
#[allow(missing_docs)]
pub enum RawMode {
    Brake,
    Limit,
    Paper,
}

/// `index_form = "per-side" | "paper-eq7"`.
#[derive(Clone, Copy, Debug, Deserialize)]
#[serde(rename_all = "kebab-case")]
#[allow(missing_docs)]
pub enum RawIndexForm {
    PerSide,
    PaperEq7,
}

/// `model = "linear-graph" | "rate-limited"`.
#[derive(Clone, Copy, Debug, Deserialize)]
#[serde(rename_all = "kebab-case")]
#[allow(missing_docs)]
pub enum RawModel {
    LinearGraph,
    RateLimited,
}

impl RawMonitor {
    /// The one validating conversion.
    pub fn into_settings(self, source_name: &str) -> Result<Settings, ConfigError> {
        let mode = match self.mode {
            Some(RawMode::Brake) => Mode::Brake,
            Some(RawMode::Limit) | None => Mode::Limit,
            Some(RawMode::Paper) => Mode::Paper,
        };
        let base = if mode == Mode::Paper {
            Settings::paper()
        } else {
            Settings {
                mode,
                ..Settings::default()
            }
        };
        let s = Settings {
            mode,
            period_s: self.period_s.unwrap_or(base.period_s),
            latency_s: self.latency_s.unwrap_or(base.latency_s),
            rho_max: self.rho_max.unwrap_or(base.rho_max),
            index_form: match self.index_form {
                None => base.index_form,
                Some(RawIndexForm::PerSide) => IndexForm::PerSide,
                Some(RawIndexForm::PaperEq7) => IndexForm::PaperEq7,
            },
            model: match self.model {
                None => base.model,
                Some(RawModel::LinearGraph) => ModelKind::LinearGraph,
                Some(RawModel::RateLimited) => ModelKind::RateLimited,
            },
            prediction_step_s: self.prediction_step_s.unwrap_or(base.prediction_step_s),
            terrain_friction: self.terrain_friction.unwrap_or(base.terrain_friction),
            release_hold_s: self.release_hold_s.unwrap_or(base.release_hold_s),
            limit_stop_hold_s: self.limit_stop_hold_s.unwrap_or(base.limit_stop_hold_s),
            limit_release_per_s: self.limit_release_per_s.unwrap_or(base.limit_release_per_s),
            max_state_age_s: self.max_state_age_s.unwrap_or(base.max_state_age_s),
            load_observer_tau_s: self.load_observer_tau_s.unwrap_or(base.load_observer_tau_s),
            limit_search_steps: self.limit_search_steps.unwrap_or(base.limit_search_steps),
        };
        s.validate().map_err(|error| ConfigError::Invalid {
            source_name: source_name.to_string(),
            error,
        })?;
        Ok(s)
    }
}

/// Parses and validates a whole monitor file; `source_name` names it in
/// errors.
pub fn parse_monitor_file(source_name: &str, text: &str) -> Result<MonitorFile, ConfigError> {
    let raw = parse_toml::<RawMonitorFile>(source_name, text)?;
    Ok(MonitorFile {
        monitor: raw.monitor.into_settings(source_name)?,
        node: raw.node.into_settings(source_name)?,
    })
}

/// Parses and validates monitor-file text; `source_name` names it in errors.
/// The `[node]` table is validated too, so a file that `rollguard node`
/// would refuse is refused everywhere.
pub fn parse_settings(source_name: &str, text: &str) -> Result<Settings, ConfigError> {
    parse_monitor_file(source_name, text).map(|f| f.monitor)
}
