//! # rollguard-config
//!
//! Loads rollguard's two kinds of file in two stages, like ripgrep's low- and
//! high-level arguments: a raw serde struct that mirrors the file exactly
//! (unknown keys are errors), then one validating conversion into the typed
//! [`rollguard_core::Platform`] and [`rollguard_core::Settings`]. Nothing
//! reads configuration by string key after that.
//!
//! ```
//! let husky = rollguard_config::load_platform("husky").unwrap();
//! assert_eq!(husky.platform.geometry.track_m, 0.5708);
//! let bad = rollguard_config::parse_platform("inline", "[geometry]\ntrack_m = -1\n");
//! assert!(bad.is_err());
//! ```

#![warn(missing_docs)]
#![deny(clippy::unwrap_used, clippy::expect_used)]

pub mod files;
mod monitor_file;
mod node_file;
mod platform_file;
mod whole_text;
mod write;

pub use files::{
    check_file, read_text, Num, ReadError, MAX_BAG_BYTES, MAX_CSV_BYTES, MAX_TOML_BYTES,
};

pub use monitor_file::{
    parse_monitor_file, parse_settings, MonitorFile, RawMonitor, RawMonitorFile,
};
pub use node_file::{
    resolve_topic, CommandType, FailurePolicy, IdlePolicy, ImuMount, NodeSettings, RawCommandType,
    RawFailurePolicy, RawIdlePolicy, RawImu, RawNode, RawTimeouts, RawTopics, Timeouts, Topics,
};
pub use platform_file::{parse_platform, RawPlatformFile};
pub use whole_text::whole_platform_text;
pub use write::{platform_text, settings_text};

use std::path::Path;

use rollguard_core::{InvalidParam, Payload, Platform, Settings};

/// The platform files shipped in `platforms/`, compiled in so that
/// `--platform husky` works from any directory.
pub const BUILTIN_PLATFORMS: &[(&str, &str)] = &[
    ("husky", include_str!("../../../platforms/husky.toml")),
    (
        "husky-a200-ros2",
        include_str!("../../../platforms/husky-a200-ros2.toml"),
    ),
    (
        "husky-gazebo",
        include_str!("../../../platforms/husky-gazebo.toml"),
    ),
    (
        "husky-gazebo-calibrated",
        include_str!("../../../platforms/husky-gazebo-calibrated.toml"),
    ),
    ("jackal", include_str!("../../../platforms/jackal.toml")),
    (
        "jackal-calibrated",
        include_str!("../../../platforms/jackal-calibrated.toml"),
    ),
    (
        "husky-ur5e-stowed",
        include_str!("../../../platforms/husky-ur5e-stowed.toml"),
    ),
    (
        "husky-ur5e-reaching",
        include_str!("../../../platforms/husky-ur5e-reaching.toml"),
    ),
    (
        "husky-mast",
        include_str!("../../../platforms/husky-mast.toml"),
    ),
    (
        "jackal-top-box",
        include_str!("../../../platforms/jackal-top-box.toml"),
    ),
    // The campaigns' monitors: each scenario's platforms calibrated on
    // themselves (scripts/sim-calibrate.py).
    (
        "random-slopes-husky-gazebo-calibrated",
        include_str!("../../../platforms/random-slopes-husky-gazebo-calibrated.toml"),
    ),
    (
        "random-slopes-jackal-calibrated",
        include_str!("../../../platforms/random-slopes-jackal-calibrated.toml"),
    ),
    (
        "field-husky-calibrated",
        include_str!("../../../platforms/field-husky-calibrated.toml"),
    ),
    (
        "field-husky-ur5e-stowed-calibrated",
        include_str!("../../../platforms/field-husky-ur5e-stowed-calibrated.toml"),
    ),
    (
        "field-husky-ur5e-reaching-calibrated",
        include_str!("../../../platforms/field-husky-ur5e-reaching-calibrated.toml"),
    ),
    (
        "field-husky-mast-calibrated",
        include_str!("../../../platforms/field-husky-mast-calibrated.toml"),
    ),
    (
        "field-husky-mast-200Nm-calibrated",
        include_str!("../../../platforms/field-husky-mast-200Nm-calibrated.toml"),
    ),
    (
        "field-jackal-calibrated",
        include_str!("../../../platforms/field-jackal-calibrated.toml"),
    ),
    (
        "field-jackal-top-box-calibrated",
        include_str!("../../../platforms/field-jackal-top-box-calibrated.toml"),
    ),
];

/// A platform with where it came from.
#[derive(Clone, Debug, PartialEq)]
pub struct LoadedPlatform {
    /// The `name` key of the file.
    pub name: String,
    /// The built-in name or the file path it was read from.
    pub source: String,
    /// The validated parameters, payloads included.
    pub platform: Platform,
    /// The platform without the file's own payloads (its `base`, or the
    /// file's sections), so that a simulator can perturb the payloads.
    pub base: Platform,
    /// The file's `[[payload]]` tables, in order.
    pub payloads: Vec<NamedPayload>,
}

/// A payload with its name.
#[derive(Clone, Debug, PartialEq)]
pub struct NamedPayload {
    /// The `name` key.
    pub name: String,
    /// Its mass properties.
    pub payload: Payload,
}

/// Why a file could not be used. Every variant says which file; parse and
/// validation errors also say which field, what was expected and what was
/// found.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read (missing, unreadable, over
    /// [`MAX_TOML_BYTES`], not UTF-8).
    #[error(transparent)]
    Read(#[from] ReadError),
    /// The file is not valid TOML or does not match the schema (a missing,
    /// unknown or mistyped key).
    #[error("`{source_name}`: {message}")]
    Parse {
        /// File path or built-in name.
        source_name: String,
        /// The parser's message, with line, column and key.
        message: String,
    },
    /// A value is outside its allowed range.
    #[error(
        "`{source_name}`: `{field}` must be {expected}, found {found}",
        field = .error.field,
        expected = .error.expected,
        found = Num(.error.found)
    )]
    Invalid {
        /// File path or built-in name.
        source_name: String,
        /// Which field, what was expected, what was found.
        error: InvalidParam,
    },
    /// A text value (a name, a topic) is not acceptable.
    #[error("`{source_name}`: `{field}` must be {expected}, found `{found}`")]
    InvalidText {
        /// File path or built-in name.
        source_name: String,
        /// Dotted path of the key.
        field: &'static str,
        /// What was expected, in words.
        expected: &'static str,
        /// The value found.
        found: String,
    },
    /// A payload is invalid or puts the combined CG outside the tip lines.
    #[error("`{source_name}`: payload {index} (`{name}`): {error}")]
    InvalidPayload {
        /// File path or built-in name.
        source_name: String,
        /// 0-based index of the `[[payload]]` table.
        index: usize,
        /// Its `name`.
        name: String,
        /// Which field, what was expected, what was found.
        error: InvalidParam,
    },
    /// The drive-train constants do not give a usable motion model.
    #[error("`{source_name}`: the [drive] table: {error}")]
    Model {
        /// File path or built-in name.
        source_name: String,
        /// What the model found.
        error: rollguard_core::model::ModelError,
    },
    /// Neither a built-in platform name nor an existing file.
    #[error("unknown platform `{0}`: not a built-in ({builtins}) and no such file", builtins = builtin_names())]
    UnknownPlatform(String),
}

fn builtin_names() -> String {
    BUILTIN_PLATFORMS
        .iter()
        .map(|(n, _)| *n)
        .collect::<Vec<_>>()
        .join(", ")
}

/// Loads a platform by built-in name (`husky`, `jackal`, …) or by path.
pub fn load_platform(name_or_path: &str) -> Result<LoadedPlatform, ConfigError> {
    load_platform_at(name_or_path, None, 0)
}

/// [`load_platform`] with a relative path resolved against `dir` (a
/// scenario's or a platform file's directory), `depth` files into a `base`
/// chain.
pub(crate) fn load_platform_at(
    name_or_path: &str,
    dir: Option<&Path>,
    depth: usize,
) -> Result<LoadedPlatform, ConfigError> {
    let (text, source, file_dir) = platform_source(name_or_path, dir)?;
    parse_toml::<RawPlatformFile>(&source, &text)?.into_platform_at(
        &source,
        file_dir.as_deref(),
        depth,
    )
}

/// The text of a platform given by built-in name or path (relative to
/// `dir` when given), the name errors call it by, and the directory a
/// relative `base` in it resolves against (None for a built-in).
pub(crate) fn platform_source(
    name_or_path: &str,
    dir: Option<&Path>,
) -> Result<(String, String, Option<std::path::PathBuf>), ConfigError> {
    if let Some((name, text)) = BUILTIN_PLATFORMS.iter().find(|(n, _)| *n == name_or_path) {
        let source = format!("built-in {name} (platforms/{name}.toml)");
        return Ok((text.to_string(), source, None));
    }
    let given = Path::new(name_or_path);
    let path = match dir {
        Some(d) if given.is_relative() => d.join(given),
        _ => given.to_path_buf(),
    };
    if !path.exists() {
        return Err(ConfigError::UnknownPlatform(path.display().to_string()));
    }
    let text = read(&path)?;
    Ok((
        text,
        path.display().to_string(),
        path.parent().map(Path::to_path_buf),
    ))
}

/// [`load_platform`] with a relative path resolved against `dir`.
pub fn load_platform_relative_to(
    name_or_path: &str,
    dir: &Path,
) -> Result<LoadedPlatform, ConfigError> {
    load_platform_at(name_or_path, Some(dir), 0)
}

/// Loads monitor settings from a file (see `config/monitor.example.toml`).
pub fn load_settings(path: &Path) -> Result<Settings, ConfigError> {
    let text = read(path)?;
    parse_settings(&path.display().to_string(), &text)
}

/// Loads a whole monitor file: the `[monitor]` settings and the `[node]`
/// table (see `config/monitor.example.toml`).
pub fn load_monitor_file(path: &Path) -> Result<MonitorFile, ConfigError> {
    let text = read(path)?;
    parse_monitor_file(&path.display().to_string(), &text)
}

/// [`load_monitor_file`] when a path is given, the built-in defaults when
/// not.
pub fn load_monitor_file_or_default(path: Option<&Path>) -> Result<MonitorFile, ConfigError> {
    path.map_or_else(|| Ok(MonitorFile::default()), load_monitor_file)
}

fn read(path: &Path) -> Result<String, ConfigError> {
    Ok(read_text(path, MAX_TOML_BYTES, "TOML file")?)
}

pub(crate) fn parse_toml<T: serde::de::DeserializeOwned>(
    source_name: &str,
    text: &str,
) -> Result<T, ConfigError> {
    toml::from_str(text).map_err(|e| ConfigError::Parse {
        source_name: source_name.to_string(),
        // The parser quotes the offending line of the file.
        message: files::printable(&e.to_string()),
    })
}
