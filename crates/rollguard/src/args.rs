//! Owned command-line tokens on top of `lexopt`, so that option groups
//! (like the monitor-settings options) can take values from the parser.

use std::ffi::OsString;

use anyhow::Result;

use crate::UsageError;

/// One token.
#[derive(Debug, Clone, PartialEq)]
pub enum Opt {
    /// `--name`
    Long(String),
    /// `-c`
    Short(char),
    /// A positional value.
    Value(OsString),
}

impl Opt {
    /// The error for a token no one accepts.
    pub fn unexpected(&self) -> anyhow::Error {
        UsageError(match self {
            Opt::Long(s) => format!("unexpected option --{s}"),
            Opt::Short(c) => format!("unexpected option -{c}"),
            Opt::Value(v) => format!("unexpected argument {v:?}"),
        })
        .into()
    }
}

/// The option's long name (`-h` counts as `help`); anything else is an
/// unexpected argument.
pub fn long_name(opt: &Opt) -> Result<String> {
    match opt {
        Opt::Long(s) => Ok(s.clone()),
        Opt::Short('h') => Ok("help".into()),
        _ => Err(opt.unexpected()),
    }
}

/// The next token, owned.
pub fn next(p: &mut lexopt::Parser) -> Result<Option<Opt>> {
    Ok(p.next()?.map(|a| match a {
        lexopt::Arg::Long(s) => Opt::Long(s.to_string()),
        lexopt::Arg::Short(c) => Opt::Short(c),
        lexopt::Arg::Value(v) => Opt::Value(v),
    }))
}

/// The value of the current option as a string.
pub fn string(p: &mut lexopt::Parser, option: &str) -> Result<String> {
    let v = p.value()?;
    v.into_string()
        .map_err(|v| UsageError(format!("--{option}: not valid UTF-8: {v:?}")).into())
}

/// The value of the current option as a whole number > 0.
pub fn positive_int(p: &mut lexopt::Parser, option: &str) -> Result<usize> {
    let s = string(p, option)?;
    match s.parse::<usize>() {
        Ok(n) if n > 0 => Ok(n),
        _ => Err(UsageError(format!(
            "--{option}: expected a whole number > 0, found `{s}`"
        ))
        .into()),
    }
}

/// The value of the current option as a number. `nan` and `inf` parse (the
/// monitor is expected to handle them); words do not.
pub fn number(p: &mut lexopt::Parser, option: &str) -> Result<f64> {
    let s = string(p, option)?;
    s.trim()
        .parse::<f64>()
        .map_err(|_| UsageError(format!("--{option}: expected a number, found `{s}`")).into())
}
