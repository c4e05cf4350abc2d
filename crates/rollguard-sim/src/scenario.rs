//! Scenario files (`scenarios/*.toml`): what a campaign simulates. Two
//! stages like every rollguard file: [`RawScenario`] mirrors the file (unknown
//! keys are errors), [`Scenario::from_raw`] validates it into typed settings
//! and expands it into a deterministic list of trials.

use std::path::Path;

use rollguard_config::{load_platform, Num, RawMonitor};
use rollguard_core::{IndexForm, Payload, Platform, RolloverIndex, Settings, Twist};
use serde::Deserialize;

use crate::autonomy::{random_program, teleop_program, Program};
use crate::outage::{OutageInputs, SensorOutage, NODE_SENSOR_TIMEOUT_S};
use crate::rng::Rng;
use crate::sensors::SensorSettings;
use crate::trial::{CounterfactualSettings, SetDown};
use crate::vehicle::{GroundEdge, PhysicsSettings};

/// Why a scenario could not be used.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// Unreadable file (missing, over [`rollguard_config::MAX_TOML_BYTES`],
    /// not UTF-8).
    #[error(transparent)]
    Read(#[from] rollguard_config::ReadError),
    /// Not TOML or not the schema.
    #[error("`{path}`: {message}")]
    Parse {
        /// The path.
        path: String,
        /// The parser's message (line, column, key).
        message: String,
    },
    /// A value out of range.
    #[error("`{path}`: `{field}` must be {expected}, found {found}")]
    Invalid {
        /// The path.
        path: String,
        /// The key.
        field: &'static str,
        /// The range.
        expected: &'static str,
        /// The value.
        found: String,
    },
    /// A platform or monitor file named by the scenario is bad.
    #[error("`{path}`: {source}")]
    Config {
        /// The scenario path.
        path: String,
        /// The error.
        source: rollguard_config::ConfigError,
    },
}

/// The file, key for key.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct RawScenario {
    pub name: String,
    #[serde(default)]
    pub description: String,
    pub seed: u64,
    pub platform: Vec<RawPlatformChoice>,
    pub physics: RawPhysics,
    pub terrain: RawTerrain,
    #[serde(default)]
    pub perturbation: RawPerturbation,
    #[serde(default)]
    pub sensors: RawSensors,
    pub autonomy: RawAutonomy,
    #[serde(default)]
    pub monitor: RawMonitor,
    #[serde(default)]
    pub scoring: RawScoring,
    #[serde(default)]
    pub faults: RawFaults,
}

/// `[faults]`: a sensor outage in every trial, the monitor fed as the ROS
/// node feeds it ([`crate::outage`]). Absent: no outage.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawFaults {
    /// When the outage starts, s after the program starts: drawn per trial
    /// from this [lo, hi] within [0, 3600]. Set with `outage_duration_s`,
    /// or neither.
    #[serde(default)]
    pub outage_start_s: Option<[f64; 2]>,
    /// How long it lasts, s: drawn per trial from this [lo, hi] within
    /// (0, 600].
    #[serde(default)]
    pub outage_duration_s: Option<[f64; 2]>,
    /// Which inputs it silences, one drawn per trial from this list of
    /// `"odometry"`, `"imu"`, `"both"`; default `["both"]`.
    #[serde(default)]
    pub outage_inputs: Option<Vec<String>>,
    /// Age past which an input counts as failed, s, in (0, 5]; default
    /// 0.25, the node's `[node.timeouts]` `odom_s` and `imu_s`.
    #[serde(default)]
    pub stale_after_s: Option<f64>,
}

/// `[scoring]`: how `rollguard campaign --counterfactual` scores each
/// intervention onset (read always, used only with that option).
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct RawScoring {
    /// s, in (0, 60]; default 3.
    pub counterfactual_horizon_s: Option<f64>,
    /// In (0, 1]; default 0.5.
    pub close_tip_fraction: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct RawPlatformChoice {
    pub name: String,
    /// How reports name this entry (default: `name`); two entries of one
    /// platform file with different motors need two labels.
    #[serde(default)]
    pub label: Option<String>,
    /// What the monitor believes, if not the simulated platform (e.g. a
    /// file fitted by `rollguard calibrate`); with `wheel_speed_max_mps`
    /// set, its wheel limit must be that one.
    pub monitor_platform: Option<String>,
    pub wheel_speed_max_mps: Option<f64>,
    pub wheel_torque_max_nm: f64,
    pub motor_gain_nms_per_rad: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct RawPhysics {
    pub dt_s: f64,
    pub solver_iterations: usize,
    /// Projected-Gauss-Seidel sweeps per solver iteration (default
    /// [`DEFAULT_PGS_ITERATIONS`]).
    #[serde(default)]
    pub pgs_iterations: Option<usize>,
    /// `"tilt-up"` (default) or `"drop"` ([`crate::trial::SetDown`]).
    #[serde(default)]
    pub set_down: Option<String>,
    pub rollover_tilt_deg: f64,
    pub settle_s: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct RawTerrain {
    pub slope_deg: [f64; 2],
    pub friction: [f64; 2],
    /// Redraw a start heading (up to `MAX_START_DRAWS` times) while the
    /// vehicle at rest there would have a static index above this.
    #[serde(default)]
    pub start_static_index_max: Option<f64>,
    /// Redraw the slope (up to `MAX_START_DRAWS` times) while its tangent
    /// exceeds the trial's friction less this margin: a vehicle that cannot
    /// hold its place at rest slides whatever is commanded.
    #[serde(default)]
    pub start_grip_margin: Option<f64>,
    /// A fold in the ground per trial (`vehicle::GroundEdge`): its
    /// distance from the start drawn from this range, m; its bearing
    /// uniform. Set with `edge_fold_deg`, or neither.
    #[serde(default)]
    pub edge_distance_m: Option<[f64; 2]>,
    /// The fold's turn drawn from this range, deg (> 0 a crest, < 0 a sag).
    #[serde(default)]
    pub edge_fold_deg: Option<[f64; 2]>,
}

/// The most `physics.solver_iterations` and `physics.pgs_iterations` a
/// scenario may ask for (each is at least 1).
pub const MAX_ITERATIONS: usize = 64;

/// `physics.pgs_iterations` when a scenario leaves it out. Rapier's own
/// default is 1; on the flat mu 1.2 calibration drive the simulated mast
/// Husky spends 208 of 3,600 ticks airborne with 1, 91 with 2, 44 with 4,
/// 11 with 8 and 1 with 16 (8 sweeps at half the step: 10), while the stock
/// Husky's ride and turn rates barely move (README "Simulator settings").
pub const DEFAULT_PGS_ITERATIONS: usize = 8;

/// The random stream of the folds in the ground (`terrain.edge_*`).
const EDGE_STREAM: u64 = 0x0ED6E;

/// The random stream of the sensor outages (`[faults]`).
const FAULT_STREAM: u64 = 0xFA17;

/// Draws of a start heading before `terrain.start_static_index_max` gives up
/// (and keeps the last draw).
pub const MAX_START_DRAWS: usize = 100;

/// The vehicle's static index at rest on a plane of `slope_rad` facing
/// `heading_rad` from the fall line: the worst of both sides and both ends.
pub fn static_index_at_rest(platform: &Platform, slope_rad: f64, heading_rad: f64) -> f64 {
    let g = rollguard_core::math::G_MPS2 * slope_rad.sin();
    RolloverIndex::new(platform, IndexForm::PerSide)
        .at(
            0.0,
            0.0,
            g * heading_rad.sin(),
            g * heading_rad.cos(),
            slope_rad.cos(),
        )
        .peak()
        .0
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct RawPerturbation {
    #[serde(default)]
    pub mass_rel: f64,
    #[serde(default)]
    pub cg_lateral_m: f64,
    #[serde(default)]
    pub friction_rel: f64,
    /// Each payload's mass × U(1 − r, 1 + r); the monitor is told the
    /// nominal payload, never the perturbed truth.
    #[serde(default)]
    pub payload_mass_rel: f64,
    /// Each payload's CG moved by U(−d, d) per axis (x, y, z), m.
    #[serde(default)]
    pub payload_cg_m: [f64; 3],
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct RawSensors {
    #[serde(default)]
    pub odom_v_noise_mps: f64,
    #[serde(default)]
    pub odom_w_noise_radps: f64,
    #[serde(default)]
    pub attitude_noise_deg: f64,
    #[serde(default)]
    pub latency_s: f64,
    #[serde(default)]
    pub imu_force_noise_mps2: [f64; 3],
    #[serde(default)]
    pub imu_rate_noise_radps: f64,
    /// The IMU orientation filter's gain (Madgwick β, 1/s; 0 = the true
    /// orientation).
    #[serde(default)]
    pub attitude_filter_gain: f64,
    pub actuation_latency_s: Option<f64>,
    pub tick_s: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, tag = "kind", rename_all = "kebab-case")]
#[allow(missing_docs)]
pub enum RawAutonomy {
    /// The paper's experiment: each command held for `rotations` turns.
    Constant {
        commands: Vec<[f64; 2]>,
        trials_per_command: usize,
        rotations: f64,
    },
    /// Random steps, sweeps and waypoint chases; `teleop_share` of the
    /// trials a teleoperation-like program instead.
    Random {
        trials: usize,
        duration_s: f64,
        #[serde(default)]
        teleop_share: f64,
    },
    /// The same list of [start_s, v, w] steps in every trial (a
    /// calibration drive).
    Steps {
        steps: Vec<[f64; 3]>,
        duration_s: f64,
        trials: usize,
    },
}

/// One `[[platform]]` table, loaded.
struct PlatformEntry {
    label: String,
    /// What is simulated, payloads included (nominal).
    simulated: Platform,
    /// The same without its file's payloads (what the perturbations act on).
    base: Platform,
    payloads: Vec<Payload>,
    /// What the monitor believes.
    believed: Platform,
    torque_nm: f64,
    gain_nms_per_rad: f64,
}

/// One trial of a campaign, independent of the monitor mode (every mode runs
/// the same trials, so the comparison is paired).
#[derive(Clone, Debug)]
pub struct PlannedTrial {
    /// Index in the campaign.
    pub index: usize,
    /// Platform name.
    pub platform_name: String,
    /// Nominal platform (what the monitor believes).
    pub nominal: Platform,
    /// Perturbed platform (what is simulated).
    pub truth: Platform,
    /// Physics, with this trial's slope and friction.
    pub physics: PhysicsSettings,
    /// Start heading from the fall line, rad.
    pub start_yaw_rad: f64,
    /// The command program.
    pub program: Program,
    /// The constant command, for per-command tables (constant programs).
    pub command: Option<Twist>,
    /// Program duration, s.
    pub duration_s: f64,
    /// Seed of the sensor noise.
    pub noise_seed: u64,
    /// Its sensor outage (`[faults]`), if any.
    pub outage: Option<SensorOutage>,
}

/// A validated scenario.
#[derive(Clone, Debug)]
pub struct Scenario {
    /// Name.
    pub name: String,
    /// Description.
    pub description: String,
    /// Seed.
    pub seed: u64,
    /// Monitor settings for the sound modes.
    pub monitor: Settings,
    /// Sensors.
    pub sensors: SensorSettings,
    /// Actuation latency, s.
    pub actuation_latency_s: f64,
    /// Monitor tick, s.
    pub tick_s: f64,
    /// Settle time, s.
    pub settle_s: f64,
    /// How each trial puts its vehicle on the slope.
    pub set_down: SetDown,
    /// Rollover tilt, rad.
    pub rollover_tilt_rad: f64,
    /// How intervention onsets are scored (`[scoring]`).
    pub counterfactual: CounterfactualSettings,
    /// Whether a campaign scores them (`rollguard campaign
    /// --counterfactual`; never from the file, off by default).
    pub score_interventions: bool,
    /// The trials.
    pub trials: Vec<PlannedTrial>,
}

fn check(
    path: &str,
    field: &'static str,
    ok: bool,
    expected: &'static str,
    found: impl Shown,
) -> Result<(), ScenarioError> {
    if ok {
        Ok(())
    } else {
        Err(ScenarioError::Invalid {
            path: path.into(),
            field,
            expected,
            found: found.shown(),
        })
    }
}

/// A value as an error message shows it: numbers short (`1e308`, not 309
/// digits, through [`Num`]).
trait Shown {
    fn shown(&self) -> String;
}

impl Shown for f64 {
    fn shown(&self) -> String {
        Num(*self).to_string()
    }
}

impl Shown for usize {
    fn shown(&self) -> String {
        self.to_string()
    }
}

impl Shown for String {
    fn shown(&self) -> String {
        self.clone()
    }
}

impl Shown for &str {
    fn shown(&self) -> String {
        (*self).to_string()
    }
}

impl Shown for std::fmt::Arguments<'_> {
    fn shown(&self) -> String {
        self.to_string()
    }
}

impl<T: Shown> Shown for &T {
    fn shown(&self) -> String {
        (*self).shown()
    }
}

/// Most trials a scenario may expand into, over every platform and command
/// (each planned trial holds two platforms, about 1 kB, and a campaign keeps
/// a result per trial and mode): 100,000.
pub const MAX_TRIALS: usize = 100_000;

/// Longest trial, s of simulated time: one hour (about 90 s of wall time at
/// the simulator's 40× real time per core).
pub const MAX_TRIAL_DURATION_S: f64 = 3600.0;

/// Longest counterfactual branch (`scoring.counterfactual_horizon_s`), s:
/// a minute, twenty times the default, so that a campaign scoring every
/// onset stays within a small multiple of its own cost.
pub const MAX_COUNTERFACTUAL_HORIZON_S: f64 = 60.0;

/// Most `[start_s, v, w]` entries of a steps program over all its trials
/// (each trial holds its own copy, 24 bytes an entry): 1,000,000.
pub const MAX_STEP_ENTRIES: usize = 1_000_000;

/// What a scenario `name` may be, in words: it names the output folder
/// `out/<name>/`, so it must be one plain path component.
pub const SAFE_NAME: &str =
    "1 to 64 characters of A-Z a-z 0-9 _ . -, starting with a letter or digit (it names the output folder out/<name>/)";

/// Whether `name` is a safe scenario name ([`SAFE_NAME`]): never empty, `.`,
/// `..`, absolute, or a path with separators.
pub fn is_safe_name(name: &str) -> bool {
    let mut chars = name.chars();
    name.len() <= 64
        && chars.next().is_some_and(|c| c.is_ascii_alphanumeric())
        && chars.all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '.' | '-'))
}

/// A platform named in a scenario: a built-in name as is, a relative path
/// joined to the scenario file's folder.
fn beside_scenario(scenario_path: &str, name: &str) -> String {
    let builtin = rollguard_config::BUILTIN_PLATFORMS
        .iter()
        .any(|(n, _)| *n == name);
    match Path::new(scenario_path).parent() {
        Some(dir) if !builtin && Path::new(name).is_relative() => {
            dir.join(name).display().to_string()
        }
        _ => name.to_string(),
    }
}

/// The product of `factors` (commands, trials, platforms) against [`MAX_TRIALS`].
fn check_trial_count(path: &str, factors: &[usize]) -> Result<(), ScenarioError> {
    let total = factors.iter().try_fold(1usize, |a, &b| a.checked_mul(b));
    let shown: Vec<String> = factors.iter().map(usize::to_string).collect();
    check(
        path,
        "autonomy",
        total.is_some_and(|t| t <= MAX_TRIALS),
        "at most 100000 trials in all (commands × trials per command × platforms, or trials × platforms)",
        format_args!(
            "{} ({})",
            total.map_or("more than 2^64".to_string(), |t| t.to_string()),
            shown.join(" × ")
        ),
    )
}

/// `[faults]`, validated: what each trial's outage is drawn from.
struct Faults {
    start_s: [f64; 2],
    duration_s: [f64; 2],
    inputs: Vec<OutageInputs>,
    stale_after_s: f64,
}

impl Faults {
    fn draw(&self, rng: &mut Rng) -> SensorOutage {
        let start_s = rng.uniform(self.start_s[0], self.start_s[1]);
        let duration_s = rng.uniform(self.duration_s[0], self.duration_s[1]);
        let k = (rng.next_u64() % self.inputs.len().max(1) as u64) as usize;
        SensorOutage {
            start_s,
            duration_s,
            inputs: self.inputs.get(k).copied().unwrap_or(OutageInputs::Both),
            stale_after_s: self.stale_after_s,
        }
    }
}

fn faults_of(path: &str, raw: &RawFaults) -> Result<Option<Faults>, ScenarioError> {
    let (start_s, duration_s) = match (raw.outage_start_s, raw.outage_duration_s) {
        (Some(s), Some(d)) => (s, d),
        (None, None) => {
            check(
                path,
                "faults.outage_start_s",
                raw.outage_inputs.is_none() && raw.stale_after_s.is_none(),
                "set with faults.outage_duration_s when outage_inputs or stale_after_s is",
                "neither",
            )?;
            return Ok(None);
        }
        (s, d) => {
            check(
                path,
                "faults.outage_duration_s",
                false,
                "faults.outage_start_s and faults.outage_duration_s together, or neither",
                format!("outage_start_s {s:?}, outage_duration_s {d:?}"),
            )?;
            return Ok(None);
        }
    };
    check(
        path,
        "faults.outage_start_s",
        range_ok(start_s, 0.0, MAX_TRIAL_DURATION_S),
        "an ordered [lo, hi] within [0, 3600] s",
        format!("{start_s:?}"),
    )?;
    check(
        path,
        "faults.outage_duration_s",
        range_ok(duration_s, 0.0, 600.0) && duration_s[0] > 0.0,
        "an ordered [lo, hi] within (0, 600] s",
        format!("{duration_s:?}"),
    )?;
    let names = raw
        .outage_inputs
        .clone()
        .unwrap_or_else(|| vec!["both".to_string()]);
    let inputs: Vec<OutageInputs> = names
        .iter()
        .filter_map(|n| OutageInputs::parse(n))
        .collect();
    check(
        path,
        "faults.outage_inputs",
        !names.is_empty() && inputs.len() == names.len(),
        "a non-empty list of \"odometry\", \"imu\", \"both\"",
        format!("{names:?}"),
    )?;
    let stale_after_s = raw.stale_after_s.unwrap_or(NODE_SENSOR_TIMEOUT_S);
    check(
        path,
        "faults.stale_after_s",
        stale_after_s.is_finite() && stale_after_s > 0.0 && stale_after_s <= 5.0,
        "in (0, 5] s",
        stale_after_s,
    )?;
    Ok(Some(Faults {
        start_s,
        duration_s,
        inputs,
        stale_after_s,
    }))
}

fn range_ok(r: [f64; 2], lo: f64, hi: f64) -> bool {
    r.iter().all(|x| x.is_finite()) && r[0] >= lo && r[1] <= hi && r[0] <= r[1]
}

/// `--trials N` as a filter over the trials in their order: the first N of
/// each command (constant programs) or of each platform (random programs
/// and steps). [`Scenario::limit_trials`] applies it to a whole plan; a
/// shard applies it as the plan is drawn ([`Scenario::parse_keeping`]).
#[derive(Clone, Debug)]
pub struct TrialLimit {
    n: usize,
    seen: std::collections::HashMap<(String, Option<(u64, u64)>), usize>,
}

impl TrialLimit {
    /// The first `n` of each.
    pub fn new(n: usize) -> Self {
        Self {
            n,
            seen: Default::default(),
        }
    }

    /// Whether `trial`, the next in the plan's order, is among them.
    pub fn admits(&mut self, trial: &PlannedTrial) -> bool {
        let key = (
            trial.platform_name.clone(),
            trial
                .command
                .map(|c| (c.v_mps.to_bits(), c.w_radps.to_bits())),
        );
        let k = self.seen.entry(key).or_insert(0);
        *k += 1;
        *k <= self.n
    }
}

impl Scenario {
    /// Reads and validates a scenario file.
    pub fn load(path: &Path) -> Result<Self, ScenarioError> {
        let text =
            rollguard_config::read_text(path, rollguard_config::MAX_TOML_BYTES, "TOML file")?;
        Self::parse(&path.display().to_string(), &text)
    }

    /// Parses and validates scenario text (`path` names it in errors).
    pub fn parse(path: &str, text: &str) -> Result<Self, ScenarioError> {
        Self::parse_keeping(path, text, &mut |_| true)
    }

    /// [`Scenario::parse`], holding only the trials `keep` accepts: every
    /// trial is still drawn, in order and with its index in the full
    /// scenario, and shown to `keep` as it is drawn, but only those it
    /// accepts stay in [`Scenario::trials`]. A shard of a large campaign
    /// so holds its own share of the plan, not the whole of it
    /// ([`crate::shard::ShardPlan`]).
    pub fn parse_keeping(
        path: &str,
        text: &str,
        keep: &mut dyn FnMut(&PlannedTrial) -> bool,
    ) -> Result<Self, ScenarioError> {
        let raw: RawScenario = toml::from_str(text).map_err(|e| ScenarioError::Parse {
            path: path.into(),
            // The parser quotes the offending line of the file.
            message: rollguard_config::files::printable(&e.to_string()),
        })?;
        Self::from_raw_keeping(path, raw, keep)
    }

    /// Scenario text with one `[monitor]` key set to a number, as `rollguard
    /// campaign --sweep KEY=V1,V2,...` runs each value: the text's own table
    /// with `key = value` put in (an integral value as a TOML integer, so
    /// integer keys such as `limit_search_steps` take it), converted alone
    /// first by the two stages every `[monitor]` table goes through
    /// ([`RawMonitor`], then [`RawMonitor::into_settings`]) so that an unknown
    /// key, a mistyped or an out-of-range value is refused naming `--sweep
    /// key=value`, then the whole scenario as [`Scenario::parse`] would read
    /// the text with that line in its `[monitor]` table.
    pub fn parse_with_monitor_number(
        path: &str,
        text: &str,
        key: &str,
        value: f64,
    ) -> Result<Self, ScenarioError> {
        let parse_err = |path: &str, e: &dyn std::fmt::Display| ScenarioError::Parse {
            path: path.into(),
            message: rollguard_config::files::printable(&e.to_string()),
        };
        let mut table: toml::Table = toml::from_str(text).map_err(|e| parse_err(path, &e))?;
        let monitor = table
            .entry("monitor")
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        let toml::Value::Table(monitor) = monitor else {
            return Err(ScenarioError::Parse {
                path: path.into(),
                message: format!("`monitor` must be a table, found a {}", monitor.type_str()),
            });
        };
        // 2^53: every integer up to it is exactly an f64.
        let integral = value.fract() == 0.0 && value.abs() <= 9_007_199_254_740_992.0;
        monitor.insert(
            key.to_string(),
            if integral {
                toml::Value::Integer(value as i64)
            } else {
                toml::Value::Float(value)
            },
        );
        let source_name = format!("--sweep {key}={value}");
        let config = |source| ScenarioError::Config {
            path: path.into(),
            source,
        };
        let raw_monitor: RawMonitor =
            toml::Value::Table(monitor.clone())
                .try_into()
                .map_err(|e: toml::de::Error| {
                    config(rollguard_config::ConfigError::Parse {
                        source_name: source_name.clone(),
                        message: format!(
                            "{} (--sweep takes a numeric [monitor] key and numbers)",
                            rollguard_config::files::printable(e.to_string().trim_end())
                        ),
                    })
                })?;
        raw_monitor.into_settings(&source_name).map_err(config)?;
        let raw: RawScenario = toml::Value::Table(table)
            .try_into()
            .map_err(|e: toml::de::Error| parse_err(path, &e))?;
        Self::from_raw(path, raw)
    }

    /// The one validating conversion, and the expansion into trials.
    /// Relative platform paths (`name`, `monitor_platform`) are taken
    /// relative to the folder of `path`, the scenario file.
    pub fn from_raw(path: &str, raw: RawScenario) -> Result<Self, ScenarioError> {
        Self::from_raw_keeping(path, raw, &mut |_| true)
    }

    /// [`Scenario::from_raw`], holding only the trials `keep` accepts (see
    /// [`Scenario::parse_keeping`]).
    pub fn from_raw_keeping(
        path: &str,
        raw: RawScenario,
        keep: &mut dyn FnMut(&PlannedTrial) -> bool,
    ) -> Result<Self, ScenarioError> {
        check(
            path,
            "name",
            is_safe_name(&raw.name),
            SAFE_NAME,
            format_args!("`{}`", rollguard_config::files::printable(&raw.name)),
        )?;
        let ph = &raw.physics;
        check(
            path,
            "physics.dt_s",
            ph.dt_s.is_finite() && ph.dt_s > 0.0 && ph.dt_s <= 0.01,
            "in (0, 0.01] s",
            ph.dt_s,
        )?;
        check(
            path,
            "physics.solver_iterations",
            (1..=MAX_ITERATIONS).contains(&ph.solver_iterations),
            "in [1, 64]",
            ph.solver_iterations,
        )?;
        let pgs_iterations = ph.pgs_iterations.unwrap_or(DEFAULT_PGS_ITERATIONS);
        check(
            path,
            "physics.pgs_iterations",
            (1..=MAX_ITERATIONS).contains(&pgs_iterations),
            "in [1, 64]",
            pgs_iterations,
        )?;
        let set_down_name = ph
            .set_down
            .as_deref()
            .unwrap_or(SetDown::default().as_str());
        let set_down = SetDown::parse(set_down_name);
        check(
            path,
            "physics.set_down",
            set_down.is_some(),
            "\"tilt-up\" or \"drop\"",
            format!("{set_down_name:?}"),
        )?;
        let set_down = set_down.unwrap_or_default();
        check(
            path,
            "physics.rollover_tilt_deg",
            (10.0..=180.0).contains(&ph.rollover_tilt_deg),
            "in [10, 180] deg",
            ph.rollover_tilt_deg,
        )?;
        check(
            path,
            "physics.settle_s",
            (0.0..=10.0).contains(&ph.settle_s),
            "in [0, 10] s",
            ph.settle_s,
        )?;
        check(
            path,
            "terrain.slope_deg",
            range_ok(raw.terrain.slope_deg, 0.0, 60.0),
            "an ordered [lo, hi] within [0, 60] deg",
            format!("{:?}", raw.terrain.slope_deg),
        )?;
        check(
            path,
            "terrain.friction",
            range_ok(raw.terrain.friction, 0.05, 10.0),
            "an ordered [lo, hi] within [0.05, 10]",
            format!("{:?}", raw.terrain.friction),
        )?;
        if let Some(x) = raw.terrain.start_static_index_max {
            check(
                path,
                "terrain.start_static_index_max",
                x > 0.0 && x <= 1.0,
                "in (0, 1]",
                x,
            )?;
        }
        if let Some(x) = raw.terrain.start_grip_margin {
            check(
                path,
                "terrain.start_grip_margin",
                (0.0..=1.0).contains(&x),
                "in [0, 1] (friction coefficient kept in reserve at rest)",
                x,
            )?;
        }
        match (raw.terrain.edge_distance_m, raw.terrain.edge_fold_deg) {
            (None, None) => {}
            (Some(d), Some(f)) => {
                check(
                    path,
                    "terrain.edge_distance_m",
                    range_ok(d, 1.0, 100.0),
                    "an ordered [lo, hi] within [1, 100] m (the vehicle starts clear of the fold)",
                    format!("{d:?}"),
                )?;
                check(
                    path,
                    "terrain.edge_fold_deg",
                    range_ok(f, -30.0, 30.0),
                    "an ordered [lo, hi] within [-30, 30] deg",
                    format!("{f:?}"),
                )?;
            }
            (d, f) => check(
                path,
                "terrain.edge_fold_deg",
                false,
                "terrain.edge_distance_m and terrain.edge_fold_deg together, or neither",
                format!("edge_distance_m {d:?}, edge_fold_deg {f:?}"),
            )?,
        }
        let faults = faults_of(path, &raw.faults)?;
        let pt = &raw.perturbation;
        check(
            path,
            "perturbation.mass_rel",
            (0.0..0.5).contains(&pt.mass_rel),
            "in [0, 0.5)",
            pt.mass_rel,
        )?;
        check(
            path,
            "perturbation.friction_rel",
            (0.0..0.9).contains(&pt.friction_rel),
            "in [0, 0.9)",
            pt.friction_rel,
        )?;
        check(
            path,
            "perturbation.cg_lateral_m",
            (0.0..0.1).contains(&pt.cg_lateral_m),
            "in [0, 0.1) m",
            pt.cg_lateral_m,
        )?;
        check(
            path,
            "perturbation.payload_mass_rel",
            (0.0..0.9).contains(&pt.payload_mass_rel),
            "in [0, 0.9)",
            pt.payload_mass_rel,
        )?;
        check(
            path,
            "perturbation.payload_cg_m",
            pt.payload_cg_m.iter().all(|d| (0.0..=0.5).contains(d)),
            "three values in [0, 0.5] m",
            format!("{:?}", pt.payload_cg_m),
        )?;
        let s = &raw.sensors;
        check(
            path,
            "sensors.imu_force_noise_mps2",
            s.imu_force_noise_mps2
                .iter()
                .all(|x| (0.0..=20.0).contains(x)),
            "three values in [0, 20] m/s^2",
            format!("{:?}", s.imu_force_noise_mps2),
        )?;
        check(
            path,
            "sensors.imu_rate_noise_radps",
            (0.0..=1.0).contains(&s.imu_rate_noise_radps),
            "in [0, 1] rad/s",
            s.imu_rate_noise_radps,
        )?;
        check(
            path,
            "sensors.attitude_filter_gain",
            (0.0..=10.0).contains(&s.attitude_filter_gain),
            "in [0, 10] 1/s",
            s.attitude_filter_gain,
        )?;
        for (field, x) in [
            ("sensors.odom_v_noise_mps", s.odom_v_noise_mps),
            ("sensors.odom_w_noise_radps", s.odom_w_noise_radps),
            ("sensors.attitude_noise_deg", s.attitude_noise_deg),
            ("sensors.latency_s", s.latency_s),
        ] {
            check(
                path,
                field,
                x.is_finite() && (0.0..=1.0).contains(&x),
                "in [0, 1]",
                x,
            )?;
        }
        let actuation_latency_s = s.actuation_latency_s.unwrap_or(0.02);
        check(
            path,
            "sensors.actuation_latency_s",
            (0.0..=1.0).contains(&actuation_latency_s),
            "in [0, 1] s",
            actuation_latency_s,
        )?;
        let sc = &raw.scoring;
        let horizon_s = sc
            .counterfactual_horizon_s
            .unwrap_or(CounterfactualSettings::DEFAULT.horizon_s);
        check(
            path,
            "scoring.counterfactual_horizon_s",
            horizon_s > 0.0 && horizon_s <= MAX_COUNTERFACTUAL_HORIZON_S,
            "in (0, 60] s",
            horizon_s,
        )?;
        let close_tip_fraction = sc
            .close_tip_fraction
            .unwrap_or(CounterfactualSettings::DEFAULT.close_tip_fraction);
        check(
            path,
            "scoring.close_tip_fraction",
            close_tip_fraction > 0.0 && close_tip_fraction <= 1.0,
            "in (0, 1]",
            close_tip_fraction,
        )?;
        let counterfactual = CounterfactualSettings {
            horizon_s,
            close_tip_fraction,
        };
        let tick_s = s.tick_s.unwrap_or(0.02);
        check(
            path,
            "sensors.tick_s",
            tick_s >= ph.dt_s && tick_s <= 1.0,
            "in [physics.dt_s, 1] s",
            tick_s,
        )?;
        check(
            path,
            "platform",
            !raw.platform.is_empty(),
            "at least one [[platform]] table",
            "none",
        )?;
        // Bound the expansion before a platform is loaded or a trial
        // allocated.
        let factors = match &raw.autonomy {
            RawAutonomy::Constant {
                commands,
                trials_per_command,
                ..
            } => vec![commands.len(), *trials_per_command, raw.platform.len()],
            RawAutonomy::Random { trials, .. } | RawAutonomy::Steps { trials, .. } => {
                vec![*trials, raw.platform.len()]
            }
        };
        check_trial_count(path, &factors)?;
        for pc in &raw.platform {
            if let Some(w) = pc.wheel_speed_max_mps {
                check(
                    path,
                    "platform.wheel_speed_max_mps",
                    w.is_finite() && w > 0.0,
                    "> 0 m/s",
                    w,
                )?;
            }
            check(
                path,
                "platform.wheel_torque_max_nm",
                pc.wheel_torque_max_nm.is_finite() && pc.wheel_torque_max_nm > 0.0,
                "> 0 N m",
                pc.wheel_torque_max_nm,
            )?;
            check(
                path,
                "platform.motor_gain_nms_per_rad",
                pc.motor_gain_nms_per_rad.is_finite() && pc.motor_gain_nms_per_rad > 0.0,
                "> 0 N m s/rad",
                pc.motor_gain_nms_per_rad,
            )?;
        }
        let monitor = raw
            .monitor
            .into_settings(path)
            .map_err(|source| ScenarioError::Config {
                path: path.into(),
                source,
            })?;
        let mut platforms = Vec::new();
        let beside = |name: &str| beside_scenario(path, name);
        for pc in &raw.platform {
            let loaded =
                load_platform(&beside(&pc.name)).map_err(|source| ScenarioError::Config {
                    path: path.into(),
                    source,
                })?;
            let mut p = loaded.platform;
            let mut base = loaded.base;
            if let Some(w) = pc.wheel_speed_max_mps {
                p.limits.wheel_speed_max_mps = w;
                base.limits.wheel_speed_max_mps = w;
            }
            let payloads: Vec<Payload> = loaded.payloads.iter().map(|n| n.payload).collect();
            let believed = match &pc.monitor_platform {
                Some(m) => {
                    load_platform(&beside(m))
                        .map_err(|source| ScenarioError::Config {
                            path: path.into(),
                            source,
                        })?
                        .platform
                }
                None => p,
            };
            // A table that lifts the simulated wheel limit must not leave its
            // monitor believing a slower robot (its model would saturate
            // where the wheels do not).
            if let Some(w) = pc.wheel_speed_max_mps {
                check(
                    path,
                    "platform.monitor_platform",
                    believed.limits.wheel_speed_max_mps == w,
                    "a file with the table's wheel_speed_max_mps (the monitor must know the \
                     simulated robot's wheel limit)",
                    believed.limits.wheel_speed_max_mps,
                )?;
            }
            platforms.push(PlatformEntry {
                label: pc.label.clone().unwrap_or_else(|| pc.name.clone()),
                simulated: p,
                base,
                payloads,
                believed,
                torque_nm: pc.wheel_torque_max_nm,
                gain_nms_per_rad: pc.motor_gain_nms_per_rad,
            });
        }
        let mut labels: Vec<&str> = platforms.iter().map(|e| e.label.as_str()).collect();
        labels.sort_unstable();
        for w in labels.windows(2) {
            check(
                path,
                "platform.label",
                w[0] != w[1],
                "unique per [[platform]] table (set `label` when one platform file appears twice)",
                w[0],
            )?;
        }

        let mut trials = Vec::new();
        let mut drawn = 0_usize;
        let mut rng = Rng::new(raw.seed);
        // The folds in the ground draw from a stream of their own: adding
        // them leaves every other draw of every trial as it was.
        let mut edge_rng = Rng::stream(raw.seed, EDGE_STREAM);
        // The outages too: a scenario with `[faults]` has the same trials.
        let mut fault_rng = Rng::stream(raw.seed, FAULT_STREAM);
        let sensors = SensorSettings {
            odom_v_noise_mps: s.odom_v_noise_mps,
            odom_w_noise_radps: s.odom_w_noise_radps,
            attitude_noise_rad: s.attitude_noise_deg.to_radians(),
            latency_s: s.latency_s,
            imu_force_noise_mps2: s.imu_force_noise_mps2,
            imu_rate_noise_radps: s.imu_rate_noise_radps,
            attitude_filter_gain: s.attitude_filter_gain,
        };
        let mut push = |rng: &mut Rng,
                        e: &PlatformEntry,
                        program: Program,
                        command: Option<Twist>,
                        duration_s: f64| {
            // Perturb the bare platform; its payloads are added after.
            let mut truth = e.base;
            truth.mass.chassis_mass_kg *= 1.0 + rng.uniform(-pt.mass_rel, pt.mass_rel);
            truth.mass.cg_lateral_offset_m += rng.uniform(-pt.cg_lateral_m, pt.cg_lateral_m);
            if e.payloads.is_empty() {
                // As before payloads existed: the simulated platform's
                // own limits (a wheel-speed override) with the draws.
                truth = Platform {
                    mass: truth.mass,
                    ..e.simulated
                };
            }
            // Payloads: perturbed right after the chassis (drawn only
            // when there are any, so platforms without them keep their
            // trials exactly), before the start filter sees the truth.
            if !e.payloads.is_empty() {
                let perturbed: Vec<Payload> = e
                    .payloads
                    .iter()
                    .map(|p| {
                        let mut q = *p;
                        q.mass_kg *= 1.0 + rng.uniform(-pt.payload_mass_rel, pt.payload_mass_rel);
                        for k in 0..3 {
                            let d = pt.payload_cg_m[k];
                            q.cg_m[k] += rng.uniform(-d, d);
                        }
                        q.cg_m[2] = q.cg_m[2].max(0.01);
                        // The truth is one exact payload.
                        q.mass_uncertainty_rel = 0.0;
                        q.cg_uncertainty_m = [0.0; 3];
                        q
                    })
                    .collect();
                // A draw that would put the CG outside the tip lines
                // keeps the nominal payload.
                truth = match truth.with_payloads(&perturbed) {
                    Ok(p) => p,
                    Err(_) => truth.with_payloads(&e.payloads).unwrap_or(e.simulated),
                };
                truth.limits = e.simulated.limits;
            }
            // The simulated vehicle is exactly what it is; only the
            // monitor's belief carries the declared uncertainty.
            truth.mass.cg_uncertainty_m = [0.0; 3];
            truth.mass.mass_uncertainty_kg = 0.0;
            let mut slope = rng.uniform(raw.terrain.slope_deg[0], raw.terrain.slope_deg[1]);
            let friction = rng.uniform(raw.terrain.friction[0], raw.terrain.friction[1])
                * (1.0 + rng.uniform(-pt.friction_rel, pt.friction_rel));
            let mut start_yaw_rad = rng.uniform(-std::f64::consts::PI, std::f64::consts::PI);
            // A slope the vehicle cannot hold at rest (tan α above the
            // grip less `start_grip_margin`) is redrawn: it slides before
            // any command, and no monitor can hold it.
            let holdable = |slope: f64| {
                raw.terrain
                    .start_grip_margin
                    .is_none_or(|margin| slope.to_radians().tan() <= friction - margin)
            };
            for _ in 0..MAX_START_DRAWS {
                if holdable(slope) {
                    break;
                }
                slope = rng.uniform(raw.terrain.slope_deg[0], raw.terrain.slope_deg[1]);
            }
            if let Some(max) = raw.terrain.start_static_index_max {
                // Redraw the heading; a slope on which no heading of a
                // hundred will do (a tall payload at rest past the
                // limit whichever way it faces) is redrawn too, to one the
                // vehicle can hold.
                'slopes: for _ in 0..MAX_START_DRAWS {
                    for _ in 1..MAX_START_DRAWS {
                        if static_index_at_rest(&truth, slope.to_radians(), start_yaw_rad) <= max {
                            break 'slopes;
                        }
                        start_yaw_rad = rng.uniform(-std::f64::consts::PI, std::f64::consts::PI);
                    }
                    if static_index_at_rest(&truth, slope.to_radians(), start_yaw_rad) <= max {
                        break;
                    }
                    for _ in 0..MAX_START_DRAWS {
                        slope = rng.uniform(raw.terrain.slope_deg[0], raw.terrain.slope_deg[1]);
                        if holdable(slope) {
                            break;
                        }
                    }
                }
            }
            let noise_seed = rng.next_u64();
            let edge = match (raw.terrain.edge_distance_m, raw.terrain.edge_fold_deg) {
                (Some(d), Some(f)) => Some(GroundEdge {
                    distance_m: edge_rng.uniform(d[0], d[1]),
                    bearing_rad: edge_rng.uniform(-std::f64::consts::PI, std::f64::consts::PI),
                    fold_rad: edge_rng.uniform(f[0], f[1]).to_radians(),
                }),
                _ => None,
            };
            let trial = PlannedTrial {
                index: drawn,
                platform_name: e.label.clone(),
                nominal: e.believed,
                truth,
                physics: PhysicsSettings {
                    dt_s: ph.dt_s,
                    solver_iterations: ph.solver_iterations,
                    pgs_iterations,
                    friction,
                    slope_rad: slope.to_radians(),
                    wheel_torque_max_nm: e.torque_nm,
                    motor_gain_nms_per_rad: e.gain_nms_per_rad,
                    edge,
                },
                start_yaw_rad,
                program,
                command,
                duration_s,
                noise_seed,
                outage: faults.as_ref().map(|f| f.draw(&mut fault_rng)),
            };
            drawn += 1;
            if keep(&trial) {
                trials.push(trial);
            }
        };
        match &raw.autonomy {
            RawAutonomy::Constant {
                commands,
                trials_per_command,
                rotations,
            } => {
                check(
                    path,
                    "autonomy.commands",
                    !commands.is_empty(),
                    "a non-empty list of [v_mps, w_radps]",
                    "[]",
                )?;
                check(
                    path,
                    "autonomy.rotations",
                    rotations.is_finite() && *rotations > 0.0 && *rotations <= 20.0,
                    "in (0, 20]",
                    rotations,
                )?;
                check(
                    path,
                    "autonomy.trials_per_command",
                    (1..=10_000).contains(trials_per_command),
                    "in [1, 10000]",
                    trials_per_command,
                )?;
                for plat in &platforms {
                    let p = &plat.simulated;
                    for c in commands {
                        check(
                            path,
                            "autonomy.commands",
                            c.iter().all(|x| x.is_finite()) && c[1] != 0.0,
                            "finite [v, w] with w != 0",
                            format!("{c:?}"),
                        )?;
                        check(
                            path,
                            "autonomy.commands",
                            c[0].abs() <= p.limits.v_max_mps && c[1].abs() <= p.limits.w_max_radps,
                            "within the platform's velocity limits",
                            format!("{c:?}"),
                        )?;
                        let cmd = Twist::new(c[0], c[1]);
                        let duration = rotations * std::f64::consts::TAU / c[1].abs();
                        check(
                            path,
                            "autonomy.commands",
                            duration <= MAX_TRIAL_DURATION_S,
                            "commands whose trial (rotations × 2π / |w|) lasts at most 3600 s",
                            format_args!(
                                "[{}, {}], a trial of {} s",
                                Num(c[0]),
                                Num(c[1]),
                                Num(duration)
                            ),
                        )?;
                        for _ in 0..*trials_per_command {
                            push(&mut rng, plat, Program::Constant(cmd), Some(cmd), duration);
                        }
                    }
                }
            }
            RawAutonomy::Random {
                trials: n,
                duration_s,
                teleop_share,
            } => {
                check(
                    path,
                    "autonomy.teleop_share",
                    (0.0..=1.0).contains(teleop_share),
                    "in [0, 1]",
                    teleop_share,
                )?;
                check(
                    path,
                    "autonomy.trials",
                    (1..=100_000).contains(n),
                    "in [1, 100000]",
                    n,
                )?;
                check(
                    path,
                    "autonomy.duration_s",
                    duration_s.is_finite() && *duration_s > 0.0 && *duration_s <= 600.0,
                    "in (0, 600] s",
                    duration_s,
                )?;
                for plat in &platforms {
                    let p = &plat.simulated;
                    for k in 0..*n {
                        // The first `teleop_share` of each platform's trials
                        // (no extra draw, so a share of 0 keeps old trials).
                        let teleop = (k as f64) < teleop_share * *n as f64;
                        let program = if teleop {
                            teleop_program(
                                &mut rng,
                                *duration_s,
                                p.limits.v_max_mps,
                                p.limits.w_max_radps,
                            )
                        } else {
                            random_program(
                                &mut rng,
                                *duration_s,
                                p.limits.v_max_mps,
                                p.limits.w_max_radps,
                            )
                        };
                        push(&mut rng, plat, program, None, *duration_s);
                    }
                }
            }
            RawAutonomy::Steps {
                steps: list,
                duration_s,
                trials: n,
            } => {
                check(
                    path,
                    "autonomy.steps",
                    !list.is_empty() && list.iter().all(|s| s.iter().all(|x| x.is_finite())),
                    "a non-empty list of finite [start_s, v, w]",
                    format!("{list:?}"),
                )?;
                check(
                    path,
                    "autonomy.duration_s",
                    duration_s.is_finite() && *duration_s > 0.0 && *duration_s <= 3600.0,
                    "in (0, 3600] s",
                    duration_s,
                )?;
                check(
                    path,
                    "autonomy.trials",
                    (1..=10_000).contains(n),
                    "in [1, 10000]",
                    n,
                )?;
                for plat in &platforms {
                    let l = &plat.simulated.limits;
                    for st in list {
                        check(
                            path,
                            "autonomy.steps",
                            st[1].abs() <= l.v_max_mps && st[2].abs() <= l.w_max_radps,
                            "[start_s, v, w] steps within every platform's velocity limits",
                            format!(
                                "{st:?} for {} (v_max {}, w_max {})",
                                plat.label, l.v_max_mps, l.w_max_radps
                            ),
                        )?;
                    }
                }
                let entries = list
                    .len()
                    .saturating_mul(*n)
                    .saturating_mul(platforms.len());
                check(
                    path,
                    "autonomy.steps",
                    entries <= MAX_STEP_ENTRIES,
                    "at most 1000000 steps over all trials (steps × trials × platforms)",
                    format_args!("{entries} ({} × {n} × {})", list.len(), platforms.len()),
                )?;
                let program = Program::Steps(
                    list.iter()
                        .map(|s| (s[0], Twist::new(s[1], s[2])))
                        .collect(),
                );
                for plat in &platforms {
                    for _ in 0..*n {
                        push(&mut rng, plat, program.clone(), None, *duration_s);
                    }
                }
            }
        }
        Ok(Self {
            name: raw.name,
            description: raw.description,
            seed: raw.seed,
            monitor,
            sensors,
            actuation_latency_s,
            tick_s,
            settle_s: ph.settle_s,
            set_down,
            rollover_tilt_rad: ph.rollover_tilt_deg.to_radians(),
            counterfactual,
            score_interventions: false,
            trials,
        })
    }

    /// Keeps the first `n` trials of each command (constant programs) or the
    /// first `n` per platform (random programs).
    pub fn limit_trials(&mut self, n: usize) {
        let mut limit = TrialLimit::new(n);
        self.trials.retain(|t| limit.admits(t));
        // Each kept trial keeps its index in the full scenario: one identity
        // for a trial everywhere (`sim --trial K` runs the same trial that
        // `runs.csv` lists as K, with or without `--trials`).
    }

    /// The scenario without its trials: everything else a plan is made of
    /// (what [`crate::shard::plan_hash`] hashes beside the trials).
    pub fn without_trials(&self) -> Scenario {
        // Every field named, so a field added later is not left out.
        let Scenario {
            name,
            description,
            seed,
            monitor,
            sensors,
            actuation_latency_s,
            tick_s,
            settle_s,
            set_down,
            rollover_tilt_rad,
            counterfactual,
            score_interventions,
            trials: _,
        } = self;
        Scenario {
            name: name.clone(),
            description: description.clone(),
            seed: *seed,
            monitor: *monitor,
            sensors: *sensors,
            actuation_latency_s: *actuation_latency_s,
            tick_s: *tick_s,
            settle_s: *settle_s,
            set_down: *set_down,
            rollover_tilt_rad: *rollover_tilt_rad,
            counterfactual: *counterfactual,
            score_interventions: *score_interventions,
            trials: Vec::new(),
        }
    }

    /// The trial whose index (its identity in the full scenario) is
    /// `index`, whether or not [`Scenario::limit_trials`] dropped others.
    pub fn trial_by_index(&self, index: usize) -> Option<&PlannedTrial> {
        self.trials
            .binary_search_by_key(&index, |t| t.index)
            .ok()
            .and_then(|k| self.trials.get(k))
    }
}
