//! Monitor-settings options shared by every subcommand that runs a monitor:
//! `--config FILE`, `--mode`, `--period-s`.

use std::path::PathBuf;

use anyhow::Result;
use rollguard_core::{Mode, Settings};

use crate::args::{self, Opt};
use crate::UsageError;

/// The monitor mode a `--mode` value names, if it names one.
pub fn monitor_mode(v: &str) -> Option<Mode> {
    match v {
        "brake" => Some(Mode::Brake),
        "limit" => Some(Mode::Limit),
        "paper" => Some(Mode::Paper),
        _ => None,
    }
}

/// The options as given.
#[derive(Debug, Default)]
pub struct SettingsArgs {
    pub config: Option<PathBuf>,
    pub mode: Option<Mode>,
    pub period_s: Option<f64>,
}

impl SettingsArgs {
    /// Consumes the option if it is one of ours.
    pub fn parse(&mut self, opt: &Opt, parser: &mut lexopt::Parser) -> Result<bool> {
        let Opt::Long(name) = opt else {
            return Ok(false);
        };
        match name.as_str() {
            "config" => self.config = Some(parser.value()?.into()),
            "mode" => {
                let v = args::string(parser, "mode")?;
                self.mode = Some(monitor_mode(&v).ok_or_else(|| {
                    UsageError(format!(
                        "--mode: expected brake, limit or paper, found `{v}`"
                    ))
                })?);
            }
            "period-s" => self.period_s = Some(args::number(parser, "period-s")?),
            _ => return Ok(false),
        }
        Ok(true)
    }

    /// File (or defaults), then the flags on top, validated.
    pub fn resolve(&self) -> Result<Settings> {
        let mut s = match &self.config {
            Some(path) => rollguard_config::load_settings(path)?,
            None => Settings::default(),
        };
        match self.mode {
            Some(Mode::Paper) if s.mode != Mode::Paper => {
                let p = Settings::paper();
                s = Settings {
                    mode: p.mode,
                    period_s: p.period_s,
                    rho_max: p.rho_max,
                    index_form: p.index_form,
                    ..s
                };
            }
            Some(m) => s.mode = m,
            None => {}
        }
        if let Some(p) = self.period_s {
            s.period_s = p;
        }
        s.validate().map_err(|e| {
            let source = match (e.field, self.period_s) {
                ("monitor.period_s", Some(_)) => "--period-s".to_string(),
                _ => match &self.config {
                    Some(p) => format!("`{}`: `{}`", p.display(), e.field),
                    None => format!("`{}`", e.field),
                },
            };
            UsageError(format!(
                "{source} must be {}, found {}",
                e.expected,
                rollguard_config::Num(e.found)
            ))
        })?;
        Ok(s)
    }
}
