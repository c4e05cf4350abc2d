//! Campaign shards: a deterministic subset of a campaign's (mode, trial)
//! work items, stored as a partial result that [`merge`] combines into the
//! runs a single process would have produced.
//!
//! A partial is a folder of three files:
//! - `runs.jsonl`: one JSON object per run, in work-item order, holding
//!   everything `runs.csv` and the summary are computed from, losslessly
//!   (finite numbers as the shortest text that reads back to the same
//!   `f64`; NaN and infinities as the strings `NaN`, `inf`, `-inf`);
//! - `timing.json`: the shard's wall time, threads and each run's wall
//!   time (the only fields that differ between two runs of one shard);
//! - `manifest.json`, written last: what campaign the shard belongs to (see
//!   [`Manifest`]), which items it holds and the FNV-1a hash of its
//!   `runs.jsonl`. Its presence, consistent with the other two, is what
//!   makes the shard finished.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use rollguard_core::{Reason, REASON_KINDS};
use serde_json::{json, Value};

use crate::campaign::{work_items, CampaignResult, Run};
use crate::scenario::{PlannedTrial, Scenario, ScenarioError, TrialLimit};
use crate::trial::{Counterfactual, MonitorChoice, Onset, TrialResult};
use crate::vehicle::RollDirection;

/// The format tag of a partial's manifest.
pub const FORMAT: &str = "rollguard-campaign-part/1";
/// The manifest's file name.
pub const MANIFEST: &str = "manifest.json";
/// The runs' file name.
pub const RUNS: &str = "runs.jsonl";
/// The timing's file name.
pub const TIMING: &str = "timing.json";
/// The journal a running shard appends each finished run to (removed once
/// the shard is finished): a rerun after a crash resumes from it.
pub const JOURNAL: &str = "runs.journal.jsonl";
/// The file a running shard holds an exclusive lock on (`flock`, released
/// when the process ends, however it ends), with its process id inside: a
/// second run of the shard into the same folder (a job launched twice, a
/// requeue while the first still runs) waits for the first, then finds the
/// shard finished and skips it, or resumes from its journal if it died.
pub const LOCK: &str = "shard.lock";
/// The largest manifest, runs or timing file read, bytes (1 GiB: 10,000
/// trials × 7 modes of runs with onsets stay far below).
pub const MAX_PART_FILE_BYTES: u64 = 1 << 30;

/// Shard K of N (1 ≤ K ≤ N): the work items whose index in the full
/// ordered list ([`work_items`]) is ≡ K − 1 (mod N), so every shard holds
/// a share of every mode.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ShardSpec {
    /// K, 1-based.
    pub k: usize,
    /// N.
    pub n: usize,
}

impl ShardSpec {
    /// Parses `K/N`.
    pub fn parse(s: &str) -> Result<Self, PartError> {
        let bad = || PartError::BadShard {
            found: rollguard_config::files::printable(s),
        };
        let (k, n) = s.split_once('/').ok_or_else(bad)?;
        let k: usize = k.trim().parse().map_err(|_| bad())?;
        let n: usize = n.trim().parse().map_err(|_| bad())?;
        if k == 0 || n == 0 || k > n {
            return Err(bad());
        }
        Ok(Self { k, n })
    }

    /// Whether the work item at `index` of the full list is this shard's.
    pub fn holds(&self, index: usize) -> bool {
        index % self.n == self.k - 1
    }

    /// This shard's indices into the full list of `total` items.
    pub fn items(&self, total: usize) -> Vec<usize> {
        (self.k - 1..total).step_by(self.n).collect()
    }
}

/// Why a partial could not be written, read or merged.
#[derive(Debug, thiserror::Error)]
pub enum PartError {
    /// A `--shard` value that is not K/N with 1 ≤ K ≤ N.
    #[error("--shard: expected K/N with whole numbers 1 ≤ K ≤ N (e.g. 3/8), found `{found}`")]
    BadShard {
        /// What was given.
        found: String,
    },
    /// A file of a partial could not be read.
    #[error("`{}`: {error}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The error.
        error: std::io::Error,
    },
    /// A file of a partial is not what a shard writes.
    #[error("`{}`: {message}", path.display())]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong, naming the field.
        message: String,
    },
    /// A shard that is not finished (crashed, or still running).
    #[error("`{}`: shard not finished: {why}; rerun it with the same options", dir.display())]
    Incomplete {
        /// The partial's folder.
        dir: PathBuf,
        /// What is missing or inconsistent.
        why: String,
    },
    /// Partials from different campaigns.
    #[error("`{}`: {field} is {here}, but {first} in `{}`: the partials are not of one campaign", here_dir.display(), first_dir.display())]
    Mismatch {
        /// The manifest field.
        field: &'static str,
        /// The folder that differs.
        here_dir: PathBuf,
        /// Its value.
        here: String,
        /// The first partial's folder.
        first_dir: PathBuf,
        /// Its value.
        first: String,
    },
    /// A folder a shard was to be written into holds another finished
    /// shard (of another campaign, or another K).
    #[error("`{}` holds a finished shard of another campaign or another shard: {field} is {found} there, {expected} here", dir.display())]
    Occupied {
        /// The folder.
        dir: PathBuf,
        /// The manifest field.
        field: &'static str,
        /// Its value in the folder.
        found: String,
        /// Its value for this shard.
        expected: String,
    },
    /// One shard given twice.
    #[error("shard {k}/{n} is given twice: `{}` and `{}`", first.display(), second.display())]
    Duplicate {
        /// K.
        k: usize,
        /// N.
        n: usize,
        /// One folder.
        first: PathBuf,
        /// The other.
        second: PathBuf,
    },
    /// Shards absent from the merge.
    #[error("missing shard{} {} of {n}: merge needs every shard 1..{n} exactly once", if missing.len() == 1 { "" } else { "s" }, list(missing))]
    Missing {
        /// N.
        n: usize,
        /// The absent K, ascending.
        missing: Vec<usize>,
    },
    /// The scenario stored in the manifest no longer parses (e.g. a
    /// platform file it names moved).
    #[error("the scenario stored in `{}`: {source}", dir.display())]
    Scenario {
        /// The partial's folder.
        dir: PathBuf,
        /// The error (boxed: it is large and rare).
        source: Box<ScenarioError>,
    },
    /// The stored scenario parses to another plan than the shard ran (a
    /// platform file it names changed since).
    #[error("`{}`: the scenario now expands to plan {now}, the shards ran plan {then} (a platform file it names has changed?)", dir.display())]
    PlanChanged {
        /// The partial's folder.
        dir: PathBuf,
        /// The plan hash now.
        now: String,
        /// The manifest's.
        then: String,
    },
}

fn list(ks: &[usize]) -> String {
    let v: Vec<String> = ks.iter().map(usize::to_string).collect();
    v.join(", ")
}

/// 64-bit FNV-1a (offset basis 0xcbf29ce484222325, prime 0x100000001b3),
/// streamed through `fmt::Write` so a `Debug` dump can be hashed without
/// holding it.
#[derive(Clone, Copy, Debug)]
pub struct Fnv1a64(u64);

impl Default for Fnv1a64 {
    fn default() -> Self {
        Self(0xcbf2_9ce4_8422_2325)
    }
}

impl Fnv1a64 {
    /// Adds bytes.
    pub fn update(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 ^= u64::from(b);
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }

    /// The hash as 16 hex digits.
    pub fn hex(&self) -> String {
        format!("{:016x}", self.0)
    }

    /// The hash of `bytes` as 16 hex digits.
    pub fn of(bytes: &[u8]) -> String {
        let mut h = Self::default();
        h.update(bytes);
        h.hex()
    }
}

impl std::fmt::Write for Fnv1a64 {
    fn write_str(&mut self, s: &str) -> std::fmt::Result {
        self.update(s.as_bytes());
        Ok(())
    }
}

/// The hash of what a scenario expands to after `--trials` and the
/// counterfactual options: every trial's platforms, physics, program and
/// seeds, in order, then the rest of the scenario (each in its `Debug`
/// form, whose floats print exactly).
pub fn plan_hash(scenario: &Scenario) -> String {
    let mut h = PlanHasher::default();
    for t in &scenario.trials {
        h.add(t);
    }
    h.finish(scenario)
}

/// [`plan_hash`] taken as the trials are drawn, without holding them: add
/// each trial of the plan in order, then finish with the scenario's other
/// fields ([`Scenario::without_trials`]).
#[derive(Clone, Copy, Debug, Default)]
pub struct PlanHasher(Fnv1a64);

impl PlanHasher {
    /// Adds the plan's next trial.
    pub fn add(&mut self, trial: &PlannedTrial) {
        let _ = write!(self.0, "{trial:?}");
    }

    /// The hash, given the scenario (its trials are not read).
    pub fn finish(mut self, rest: &Scenario) -> String {
        let _ = write!(self.0, "{:?}", rest.without_trials());
        self.0.hex()
    }
}

/// A shard's share of a campaign's plan, drawn without holding the rest of
/// it: the scenario text is expanded twice, once to count and hash the
/// plan as run (after `--trials`) and once keeping only the trials this
/// shard's work items run. Its memory so grows with the shard, not with
/// the campaign (a 100,000-trial plan is about 150 MB whole).
#[derive(Clone, Debug)]
pub struct ShardPlan {
    /// The scenario holding only the shard's trials (each with its index
    /// in the full scenario), with the counterfactual options set.
    pub scenario: Scenario,
    /// Trials in the whole plan as run (after `--trials`).
    pub trials: usize,
    /// The position in the whole plan of each of `scenario.trials`.
    pub positions: Vec<usize>,
    /// [`plan_hash`] of the whole plan as run.
    pub plan_hash: String,
    /// The modes, in order.
    pub modes: Vec<MonitorChoice>,
    /// The shard.
    pub shard: ShardSpec,
}

/// How a campaign is run, beside its scenario text: what `rollguard
/// campaign` takes from its options.
#[derive(Clone, Debug, PartialEq)]
pub struct RunOptions {
    /// The modes, in order.
    pub modes: Vec<MonitorChoice>,
    /// `--trials`.
    pub trials_limit: Option<usize>,
    /// `--counterfactual`.
    pub counterfactual: bool,
    /// `--counterfactual-horizon-s`, if given.
    pub horizon_s: Option<f64>,
}

impl RunOptions {
    /// The whole plan of the scenario `text` (`path` names it in errors) as
    /// run with these options: parsed, limited to `--trials`, with the
    /// counterfactual options set.
    pub fn whole_plan(&self, path: &str, text: &str) -> Result<Scenario, ScenarioError> {
        let mut scenario = Scenario::parse(path, text)?;
        if let Some(n) = self.trials_limit {
            scenario.limit_trials(n);
        }
        self.apply(&mut scenario);
        Ok(scenario)
    }

    /// Sets the counterfactual options on `scenario`.
    pub fn apply(&self, scenario: &mut Scenario) {
        scenario.score_interventions = self.counterfactual;
        if let Some(h) = self.horizon_s {
            scenario.counterfactual.horizon_s = h;
        }
    }
}

impl ShardPlan {
    /// Draws shard `shard`'s share of the campaign of the scenario `text`
    /// (`path` names it in errors) run with `options`.
    pub fn expand(
        path: &str,
        text: &str,
        options: &RunOptions,
        shard: ShardSpec,
    ) -> Result<Self, ScenarioError> {
        let limit = || options.trials_limit.map(TrialLimit::new);
        // First pass: count and hash the plan as run, holding nothing.
        let (mut trials, mut hasher, mut lim) = (0_usize, PlanHasher::default(), limit());
        let mut rest = Scenario::parse_keeping(path, text, &mut |t| {
            if lim.as_mut().is_none_or(|l| l.admits(t)) {
                hasher.add(t);
                trials += 1;
            }
            false
        })?;
        options.apply(&mut rest);
        let plan_hash = hasher.finish(&rest);
        // Second pass: keep the trials some mode's work item of this shard
        // runs (item = mode × trials + position).
        let modes = options.modes.len();
        let (mut position, mut positions, mut lim) = (0_usize, Vec::new(), limit());
        let mut scenario = Scenario::parse_keeping(path, text, &mut |t| {
            if !lim.as_mut().is_none_or(|l| l.admits(t)) {
                return false;
            }
            let p = position;
            position += 1;
            let held = (0..modes).any(|m| shard.holds(m * trials + p));
            if held {
                positions.push(p);
            }
            held
        })?;
        options.apply(&mut scenario);
        Ok(Self {
            scenario,
            trials,
            positions,
            plan_hash,
            modes: options.modes.clone(),
            shard,
        })
    }

    /// Work items in the whole campaign.
    pub fn total_items(&self) -> usize {
        self.trials * self.modes.len()
    }

    /// The work item `item` of the whole campaign's list ([`work_items`])
    /// as (mode, position in `self.scenario.trials`), or None if this
    /// shard does not hold its trial.
    pub fn work(&self, item: usize) -> Option<(MonitorChoice, usize)> {
        let trials = self.trials.max(1);
        let mode = *self.modes.get(item / trials)?;
        let k = self.positions.binary_search(&(item % trials)).ok()?;
        Some((mode, k))
    }
}

/// What campaign a partial belongs to, and what it holds.
#[derive(Clone, Debug, PartialEq)]
pub struct Manifest {
    /// The scenario's name.
    pub scenario_name: String,
    /// The path it was read from (as given; `None` for the built-in one):
    /// relative platform files are found from it when merging.
    pub scenario_path: Option<String>,
    /// Its text.
    pub scenario_text: String,
    /// FNV-1a of the text.
    pub scenario_hash: String,
    /// [`plan_hash`] of the scenario as run.
    pub plan_hash: String,
    /// The scenario's seed.
    pub seed: u64,
    /// The modes, in order.
    pub modes: Vec<MonitorChoice>,
    /// `--trials`.
    pub trials_limit: Option<usize>,
    /// `--counterfactual`.
    pub counterfactual: bool,
    /// The branches' horizon, s.
    pub counterfactual_horizon_s: f64,
    /// The close tilt as a fraction of the static tip angle.
    pub close_tip_fraction: f64,
    /// The shard.
    pub shard: ShardSpec,
    /// Work items in the whole campaign.
    pub total_items: usize,
    /// The rollguard version that ran it.
    pub version: String,
    /// The binary's build identity (version and git commit).
    pub build: String,
    /// FNV-1a of `runs.jsonl` (set when written).
    pub runs_hash: String,
    /// Indices of the work items held, ascending.
    pub items: Vec<usize>,
}

impl Manifest {
    /// The manifest of `plan.shard`'s share `plan` of a campaign of the
    /// scenario read from `path` (`None`: built in) whose text is `text`,
    /// run with `options`.
    pub fn new(
        plan: &ShardPlan,
        path: Option<&str>,
        text: &str,
        options: &RunOptions,
        version: &str,
        build: &str,
    ) -> Self {
        let (scenario, shard) = (&plan.scenario, plan.shard);
        let total = plan.total_items();
        Self {
            scenario_name: scenario.name.clone(),
            scenario_path: path.map(str::to_string),
            scenario_text: text.to_string(),
            scenario_hash: Fnv1a64::of(text.as_bytes()),
            plan_hash: plan.plan_hash.clone(),
            seed: scenario.seed,
            modes: options.modes.clone(),
            trials_limit: options.trials_limit,
            counterfactual: scenario.score_interventions,
            counterfactual_horizon_s: scenario.counterfactual.horizon_s,
            close_tip_fraction: scenario.counterfactual.close_tip_fraction,
            shard,
            total_items: total,
            version: version.to_string(),
            build: build.to_string(),
            runs_hash: String::new(),
            items: shard.items(total),
        }
    }

    /// The fields that must agree between the shards of one campaign, as
    /// (name, value) for messages. The shard's K, the path, the items and
    /// the runs' hash are not among them.
    pub fn identity(&self) -> Vec<(&'static str, String)> {
        let modes: Vec<&str> = self.modes.iter().map(|m| m.as_str()).collect();
        vec![
            ("the scenario's text hash", self.scenario_hash.clone()),
            ("the scenario name", format!("`{}`", self.scenario_name)),
            ("the scenario's plan hash", self.plan_hash.clone()),
            ("the seed", self.seed.to_string()),
            ("--monitor", modes.join(",")),
            (
                "--trials",
                self.trials_limit
                    .map_or("unset (all)".into(), |n| n.to_string()),
            ),
            ("--counterfactual", self.counterfactual.to_string()),
            (
                "the counterfactual horizon",
                format!("{} s", self.counterfactual_horizon_s),
            ),
            ("close_tip_fraction", self.close_tip_fraction.to_string()),
            ("the shard count N", self.shard.n.to_string()),
            ("the number of work items", self.total_items.to_string()),
            ("the rollguard version", self.version.clone()),
            ("the build", format!("`{}`", self.build)),
        ]
    }

    /// The first identity field in which `self` differs from `other`.
    pub fn differs(&self, other: &Self) -> Option<(&'static str, String, String)> {
        self.identity()
            .into_iter()
            .zip(other.identity())
            .find(|(a, b)| a.1 != b.1)
            .map(|(a, b)| (a.0, a.1, b.1))
    }

    /// As JSON.
    pub fn to_json(&self) -> Value {
        json!({
            "format": FORMAT,
            "scenario": {
                "name": self.scenario_name,
                "path": self.scenario_path,
                "text_fnv1a64": self.scenario_hash,
                "plan_fnv1a64": self.plan_hash,
                "seed": self.seed,
                "text": self.scenario_text,
            },
            "modes": self.modes.iter().map(|m| m.as_str()).collect::<Vec<_>>(),
            "trials_limit": self.trials_limit,
            "counterfactual": {
                "scored": self.counterfactual,
                "horizon_s": f(self.counterfactual_horizon_s),
                "close_tip_fraction": f(self.close_tip_fraction),
            },
            "shard": { "k": self.shard.k, "n": self.shard.n },
            "total_items": self.total_items,
            "rollguard_version": self.version,
            "build": self.build,
            "runs_fnv1a64": self.runs_hash,
            "items": self.items,
        })
    }

    /// From JSON read from `path`.
    pub fn from_json(path: &Path, v: &Value) -> Result<Self, PartError> {
        let r = Reader { path };
        if v["format"].as_str() != Some(FORMAT) {
            return Err(r.err(format!(
                "`format`: expected `{FORMAT}`, found {}",
                v["format"]
            )));
        }
        let sc = &v["scenario"];
        let modes = v["modes"]
            .as_array()
            .ok_or_else(|| r.err("`modes`: expected a list of mode names".into()))?
            .iter()
            .map(|m| {
                m.as_str()
                    .and_then(MonitorChoice::parse)
                    .ok_or_else(|| r.err(format!("`modes`: `{m}` is not a mode")))
            })
            .collect::<Result<Vec<_>, _>>()?;
        let shard = ShardSpec {
            k: r.usize(&v["shard"]["k"], "shard.k")?,
            n: r.usize(&v["shard"]["n"], "shard.n")?,
        };
        if shard.k == 0 || shard.k > shard.n {
            return Err(r.err(format!("`shard`: {}/{} is not 1 ≤ K ≤ N", shard.k, shard.n)));
        }
        let items = v["items"]
            .as_array()
            .ok_or_else(|| r.err("`items`: expected a list of indices".into()))?
            .iter()
            .map(|i| r.usize(i, "items"))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Self {
            scenario_name: r.string(&sc["name"], "scenario.name")?,
            scenario_path: match &sc["path"] {
                Value::Null => None,
                p => Some(r.string(p, "scenario.path")?),
            },
            scenario_text: r.string(&sc["text"], "scenario.text")?,
            scenario_hash: r.string(&sc["text_fnv1a64"], "scenario.text_fnv1a64")?,
            plan_hash: r.string(&sc["plan_fnv1a64"], "scenario.plan_fnv1a64")?,
            seed: sc["seed"]
                .as_u64()
                .ok_or_else(|| r.err("`scenario.seed`: expected a whole number".into()))?,
            modes,
            trials_limit: match &v["trials_limit"] {
                Value::Null => None,
                n => Some(r.usize(n, "trials_limit")?),
            },
            counterfactual: v["counterfactual"]["scored"]
                .as_bool()
                .ok_or_else(|| r.err("`counterfactual.scored`: expected true or false".into()))?,
            counterfactual_horizon_s: r.f64(
                &v["counterfactual"]["horizon_s"],
                "counterfactual.horizon_s",
            )?,
            close_tip_fraction: r.f64(
                &v["counterfactual"]["close_tip_fraction"],
                "counterfactual.close_tip_fraction",
            )?,
            shard,
            total_items: r.usize(&v["total_items"], "total_items")?,
            version: r.string(&v["rollguard_version"], "rollguard_version")?,
            build: r.string(&v["build"], "build")?,
            runs_hash: r.string(&v["runs_fnv1a64"], "runs_fnv1a64")?,
            items,
        })
    }
}

/// A number, exactly: finite as a JSON number (serde_json prints the
/// shortest text that reads back to the same f64), else a string.
fn f(x: f64) -> Value {
    if x.is_finite() {
        json!(x)
    } else if x.is_nan() {
        json!("NaN")
    } else if x > 0.0 {
        json!("inf")
    } else {
        json!("-inf")
    }
}

fn of(x: Option<f64>) -> Value {
    x.map_or(Value::Null, f)
}

struct Reader<'a> {
    path: &'a Path,
}

impl Reader<'_> {
    fn err(&self, message: String) -> PartError {
        PartError::Format {
            path: self.path.to_path_buf(),
            message,
        }
    }

    fn f64(&self, v: &Value, field: &str) -> Result<f64, PartError> {
        match v {
            Value::Number(n) => n.as_f64(),
            Value::String(s) if s == "NaN" => Some(f64::NAN),
            Value::String(s) if s == "inf" => Some(f64::INFINITY),
            Value::String(s) if s == "-inf" => Some(f64::NEG_INFINITY),
            _ => None,
        }
        .ok_or_else(|| {
            self.err(format!(
                "`{field}`: expected a number (or \"NaN\", \"inf\", \"-inf\"), found {v}"
            ))
        })
    }

    fn opt_f64(&self, v: &Value, field: &str) -> Result<Option<f64>, PartError> {
        match v {
            Value::Null => Ok(None),
            v => self.f64(v, field).map(Some),
        }
    }

    fn u64(&self, v: &Value, field: &str) -> Result<u64, PartError> {
        v.as_u64()
            .ok_or_else(|| self.err(format!("`{field}`: expected a whole number, found {v}")))
    }

    fn usize(&self, v: &Value, field: &str) -> Result<usize, PartError> {
        usize::try_from(self.u64(v, field)?)
            .map_err(|_| self.err(format!("`{field}`: {v} is too large")))
    }

    fn bool(&self, v: &Value, field: &str) -> Result<bool, PartError> {
        v.as_bool()
            .ok_or_else(|| self.err(format!("`{field}`: expected true or false, found {v}")))
    }

    fn string(&self, v: &Value, field: &str) -> Result<String, PartError> {
        v.as_str()
            .map(str::to_string)
            .ok_or_else(|| self.err(format!("`{field}`: expected a string, found {v}")))
    }

    /// A tally by reason written by `report::by_reason`: `{code: count}`.
    fn tally(&self, v: &Value, field: &str) -> Result<[u64; REASON_KINDS], PartError> {
        let m = v
            .as_object()
            .ok_or_else(|| self.err(format!("`{field}`: expected {{reason: ticks}}, found {v}")))?;
        let mut tally = [0; REASON_KINDS];
        for (code, n) in m {
            let slot = Reason::CODES
                .iter()
                .position(|c| c == code)
                .and_then(|i| tally.get_mut(i))
                .ok_or_else(|| {
                    self.err(format!(
                        "`{field}`: `{code}` is not a reason code (expected one of {})",
                        Reason::CODES.join(", ")
                    ))
                })?;
            *slot = self.u64(n, &format!("{field}.{code}"))?;
        }
        Ok(tally)
    }

    fn list<'v>(&self, v: &'v Value, field: &str) -> Result<&'v Vec<Value>, PartError> {
        v.as_array()
            .ok_or_else(|| self.err(format!("`{field}`: expected a list, found {v}")))
    }
}

/// One run as a line of `runs.jsonl`: everything but its wall time (in
/// `timing.json`) and its trace (campaign runs keep none).
pub fn run_to_json(run: &Run) -> Value {
    let x = &run.result;
    json!({
        "mode": run.mode.as_str(),
        "trial": run.trial,
        "rolled": x.rolled,
        "roll_time_s": of(x.roll_time_s),
        "roll_direction": x.roll_direction.map(RollDirection::as_str),
        "max_tilt_deg": f(x.max_tilt_deg),
        "liftoff_s": f(x.liftoff_s),
        "past_edge_s": f(x.past_edge_s),
        "distance_m": f(x.distance_m),
        "sim_time_s": f(x.sim_time_s),
        "class_time_s": x.class_time_s.iter().map(|&t| f(t)).collect::<Vec<_>>(),
        "intervention_fraction": f(x.intervention_fraction),
        "ticks": x.ticks,
        "intervening_ticks": x.intervening_ticks,
        "intervening_ticks_by_reason": crate::report::by_reason(&x.intervening_by_reason),
        "onsets": x.onsets.iter().map(|o| json!({
            "t_s": f(o.t_s),
            "stop_s": of(o.stop_s),
            "counterfactual": o.counterfactual.map(|c| json!({
                "simulated_s": f(c.simulated_s),
                "rolled": c.rolled,
                "roll_after_s": of(c.roll_after_s),
                "max_tilt_deg": f(c.max_tilt_deg),
                "close": c.close,
            })),
        })).collect::<Vec<_>>(),
        "waypoints": [x.waypoints.0, x.waypoints.1],
        "waypoint_times_s": x.waypoint_times_s.iter().map(|&t| f(t)).collect::<Vec<_>>(),
        "physics_steps": x.physics_steps,
    })
}

const DIRECTIONS: [RollDirection; 4] = [
    RollDirection::Left,
    RollDirection::Right,
    RollDirection::Forward,
    RollDirection::Backward,
];

/// A line of `runs.jsonl` (line `line`, 1-based, of `path`) back as a run,
/// its wall time 0 until the timing is read.
pub fn run_from_json(path: &Path, line: usize, v: &Value) -> Result<Run, PartError> {
    let at = |field: &str| format!("line {line}: {field}");
    let r = Reader { path };
    let mode = v["mode"]
        .as_str()
        .and_then(MonitorChoice::parse)
        .ok_or_else(|| r.err(format!("{}: not a mode: {}", at("`mode`"), v["mode"])))?;
    let roll_direction = match &v["roll_direction"] {
        Value::Null => None,
        d => Some(
            DIRECTIONS
                .into_iter()
                .find(|x| d.as_str() == Some(x.as_str()))
                .ok_or_else(|| {
                    r.err(format!(
                        "{}: expected left, right, forward or backward, found {d}",
                        at("`roll_direction`")
                    ))
                })?,
        ),
    };
    let class = r.list(&v["class_time_s"], &at("class_time_s"))?;
    let mut class_time_s = [0.0; 4];
    if class.len() != 4 {
        return Err(r.err(format!(
            "{}: expected 4 numbers, found {}",
            at("`class_time_s`"),
            class.len()
        )));
    }
    for (slot, c) in class_time_s.iter_mut().zip(class) {
        *slot = r.f64(c, &at("class_time_s"))?;
    }
    let onsets = r
        .list(&v["onsets"], &at("onsets"))?
        .iter()
        .map(|o| {
            let counterfactual = match &o["counterfactual"] {
                Value::Null => None,
                c => Some(Counterfactual {
                    simulated_s: r
                        .f64(&c["simulated_s"], &at("onsets.counterfactual.simulated_s"))?,
                    rolled: r.bool(&c["rolled"], &at("onsets.counterfactual.rolled"))?,
                    roll_after_s: r.opt_f64(
                        &c["roll_after_s"],
                        &at("onsets.counterfactual.roll_after_s"),
                    )?,
                    max_tilt_deg: r.f64(
                        &c["max_tilt_deg"],
                        &at("onsets.counterfactual.max_tilt_deg"),
                    )?,
                    close: r.bool(&c["close"], &at("onsets.counterfactual.close"))?,
                }),
            };
            Ok(Onset {
                t_s: r.f64(&o["t_s"], &at("onsets.t_s"))?,
                stop_s: r.opt_f64(&o["stop_s"], &at("onsets.stop_s"))?,
                counterfactual,
            })
        })
        .collect::<Result<Vec<_>, PartError>>()?;
    let wp = r.list(&v["waypoints"], &at("waypoints"))?;
    let waypoints = match wp.as_slice() {
        [a, b] => (r.usize(a, &at("waypoints"))?, r.usize(b, &at("waypoints"))?),
        _ => return Err(r.err(format!("{}: expected [reached, total]", at("`waypoints`")))),
    };
    let waypoint_times_s = r
        .list(&v["waypoint_times_s"], &at("waypoint_times_s"))?
        .iter()
        .map(|t| r.f64(t, &at("waypoint_times_s")))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Run {
        trial: r.usize(&v["trial"], &at("trial"))?,
        mode,
        result: TrialResult {
            rolled: r.bool(&v["rolled"], &at("rolled"))?,
            roll_time_s: r.opt_f64(&v["roll_time_s"], &at("roll_time_s"))?,
            roll_direction,
            max_tilt_deg: r.f64(&v["max_tilt_deg"], &at("max_tilt_deg"))?,
            liftoff_s: r.f64(&v["liftoff_s"], &at("liftoff_s"))?,
            past_edge_s: r.f64(&v["past_edge_s"], &at("past_edge_s"))?,
            distance_m: r.f64(&v["distance_m"], &at("distance_m"))?,
            sim_time_s: r.f64(&v["sim_time_s"], &at("sim_time_s"))?,
            class_time_s,
            intervention_fraction: r
                .f64(&v["intervention_fraction"], &at("intervention_fraction"))?,
            ticks: r.u64(&v["ticks"], &at("ticks"))?,
            intervening_ticks: r.u64(&v["intervening_ticks"], &at("intervening_ticks"))?,
            intervening_by_reason: r.tally(
                &v["intervening_ticks_by_reason"],
                &at("intervening_ticks_by_reason"),
            )?,
            onsets,
            waypoints,
            waypoint_times_s,
            physics_steps: r.u64(&v["physics_steps"], &at("physics_steps"))?,
            wall_s: 0.0,
            trace: Vec::new(),
        },
    })
}

/// The files of a finished shard, in the order they must be put in place
/// (the manifest last), and the manifest with its runs' hash set.
pub fn part_files(manifest: &Manifest, result: &CampaignResult) -> Vec<(&'static str, String)> {
    let mut runs = String::new();
    for r in &result.runs {
        let _ = writeln!(runs, "{}", run_to_json(r));
    }
    let timing = json!({
        "wall_s": f(result.wall_s),
        "jobs": result.jobs,
        "run_wall_s": result.runs.iter().map(|r| f(r.result.wall_s)).collect::<Vec<_>>(),
    });
    let manifest = Manifest {
        runs_hash: Fnv1a64::of(runs.as_bytes()),
        ..manifest.clone()
    };
    vec![
        (RUNS, runs),
        (TIMING, format!("{timing}\n")),
        (MANIFEST, format!("{:#}\n", manifest.to_json())),
    ]
}

/// The journal's first line: the manifest it belongs to (runs' hash unset).
pub fn journal_header(manifest: &Manifest) -> String {
    let m = Manifest {
        runs_hash: String::new(),
        ..manifest.clone()
    };
    format!("{}\n", m.to_json())
}

/// A journal line: work item `item` (index in the full list) and its run,
/// wall time included.
pub fn journal_line(item: usize, run: &Run) -> String {
    format!(
        "{}\n",
        json!({"item": item, "wall_s": f(run.result.wall_s), "run": run_to_json(run)})
    )
}

/// The runs a crashed attempt at `manifest`'s shard journalled in `text`,
/// by item: none if the journal is another shard's or campaign's; read up
/// to the first line that does not parse (a crash tears the last one).
pub fn read_journal(path: &Path, text: &str, manifest: &Manifest) -> Vec<(usize, Run)> {
    let mut lines = text.split_inclusive('\n');
    let header = lines
        .next()
        .and_then(|l| serde_json::from_str::<Value>(l).ok())
        .and_then(|v| Manifest::from_json(path, &v).ok());
    let unset = Manifest {
        runs_hash: String::new(),
        ..manifest.clone()
    };
    if header.as_ref() != Some(&unset) {
        return Vec::new();
    }
    let r = Reader { path };
    let mut runs = std::collections::BTreeMap::new();
    for (n, line) in lines.enumerate() {
        let Some(line) = line.strip_suffix('\n') else {
            break;
        };
        let Ok(v) = serde_json::from_str::<Value>(line) else {
            break;
        };
        let (Ok(item), Ok(wall_s), Ok(mut run)) = (
            r.usize(&v["item"], "item"),
            r.f64(&v["wall_s"], "wall_s"),
            run_from_json(path, n + 2, &v["run"]),
        ) else {
            break;
        };
        if manifest.items.binary_search(&item).is_ok() {
            run.result.wall_s = wall_s;
            runs.entry(item).or_insert(run);
        }
    }
    runs.into_iter().collect()
}

/// A finished shard read back.
#[derive(Clone, Debug)]
pub struct Part {
    /// Its folder.
    pub dir: PathBuf,
    /// Its manifest.
    pub manifest: Manifest,
    /// Its runs, in item order, with their wall times.
    pub runs: Vec<Run>,
    /// Its wall time, s.
    pub wall_s: f64,
    /// Its threads.
    pub jobs: usize,
}

/// The text of a partial's file, refused past [`MAX_PART_FILE_BYTES`].
pub fn read_text(path: &Path) -> Result<String, PartError> {
    let io = |error| PartError::Io {
        path: path.to_path_buf(),
        error,
    };
    let len = std::fs::metadata(path).map_err(io)?.len();
    if len > MAX_PART_FILE_BYTES {
        return Err(PartError::Format {
            path: path.to_path_buf(),
            message: format!("{len} bytes, over the {MAX_PART_FILE_BYTES}-byte limit"),
        });
    }
    std::fs::read_to_string(path).map_err(io)
}

fn parse_json(path: &Path, text: &str) -> Result<Value, PartError> {
    serde_json::from_str(text).map_err(|e| PartError::Format {
        path: path.to_path_buf(),
        message: format!("not JSON: {e}"),
    })
}

/// Reads the manifest in `dir` (`Ok(None)` if there is none).
pub fn read_manifest(dir: &Path) -> Result<Option<Manifest>, PartError> {
    let path = dir.join(MANIFEST);
    if !path.exists() {
        return Ok(None);
    }
    let text = read_text(&path)?;
    Manifest::from_json(&path, &parse_json(&path, &text)?).map(Some)
}

/// Reads the finished shard in `dir`: its manifest, and runs and timing
/// consistent with it; anything missing or inconsistent is
/// [`PartError::Incomplete`] (or [`PartError::Format`] for a file that is
/// not a shard's).
pub fn read_part(dir: &Path) -> Result<Part, PartError> {
    let incomplete = |why: String| PartError::Incomplete {
        dir: dir.to_path_buf(),
        why,
    };
    let manifest = read_manifest(dir)?
        .ok_or_else(|| incomplete(format!("no {MANIFEST} (a shard writes it last)")))?;
    let runs_path = dir.join(RUNS);
    if !runs_path.exists() {
        return Err(incomplete(format!("no {RUNS}")));
    }
    let text = read_text(&runs_path)?;
    let hash = Fnv1a64::of(text.as_bytes());
    if hash != manifest.runs_hash {
        return Err(incomplete(format!(
            "{RUNS} hashes to {hash}, the manifest says {}",
            manifest.runs_hash
        )));
    }
    let mut runs = text
        .lines()
        .enumerate()
        .map(|(i, l)| run_from_json(&runs_path, i + 1, &parse_json(&runs_path, l)?))
        .collect::<Result<Vec<_>, _>>()?;
    if runs.len() != manifest.items.len() {
        return Err(incomplete(format!(
            "{} runs for {} items",
            runs.len(),
            manifest.items.len()
        )));
    }
    let timing_path = dir.join(TIMING);
    if !timing_path.exists() {
        return Err(incomplete(format!("no {TIMING}")));
    }
    let timing = parse_json(&timing_path, &read_text(&timing_path)?)?;
    let r = Reader { path: &timing_path };
    let walls = r.list(&timing["run_wall_s"], "run_wall_s")?;
    if walls.len() != runs.len() {
        return Err(incomplete(format!(
            "{TIMING} has {} run times for {} runs",
            walls.len(),
            runs.len()
        )));
    }
    for (run, w) in runs.iter_mut().zip(walls) {
        run.result.wall_s = r.f64(w, "run_wall_s")?;
    }
    Ok(Part {
        dir: dir.to_path_buf(),
        wall_s: r.f64(&timing["wall_s"], "wall_s")?,
        jobs: r.usize(&timing["jobs"], "jobs")?,
        manifest,
        runs,
    })
}

/// Whether `dir` holds this very shard, finished: a consistent partial
/// whose manifest equals `expected` (runs' hash aside). `Err` for a
/// finished shard of another campaign, which must not be overwritten.
pub fn finished(dir: &Path, expected: &Manifest) -> Result<bool, PartError> {
    let Ok(part) = read_part(dir) else {
        return Ok(false);
    };
    let m = &part.manifest;
    let occupied = |field, found, expected| PartError::Occupied {
        dir: dir.to_path_buf(),
        field,
        found,
        expected,
    };
    if let Some((field, found, wanted)) = m.differs(expected) {
        return Err(occupied(field, found, wanted));
    }
    if m.shard != expected.shard {
        return Err(occupied(
            "the shard",
            format!("{}/{}", m.shard.k, m.shard.n),
            format!("{}/{}", expected.shard.k, expected.shard.n),
        ));
    }
    Ok(m.items == expected.items && m.scenario_text == expected.scenario_text)
}

/// A merge's inputs checked: the scenario as run, its modes and every run
/// in the one-process order.
#[derive(Clone, Debug)]
pub struct Merged {
    /// The scenario, limited and with the shards' counterfactual settings.
    pub scenario: Scenario,
    /// The modes.
    pub modes: Vec<MonitorChoice>,
    /// The manifest of the first partial given.
    pub manifest: Manifest,
    /// The runs, ordered by (mode, trial) as a one-process campaign orders
    /// them. `wall_s` is the longest shard's, `jobs` the shards' sum.
    pub result: CampaignResult,
}

/// The scenario a partial of `dir` with `manifest` ran: its text parsed
/// (relative paths from the current folder), limited to `--trials` and with
/// its counterfactual settings, and refused if it no longer expands to the
/// plan the shard ran (a platform file it names has changed).
pub fn scenario_as_run(manifest: &Manifest, dir: &Path) -> Result<Scenario, PartError> {
    let scenario = scenario_of(manifest, dir)?;
    let now = plan_hash(&scenario);
    if now != manifest.plan_hash {
        return Err(PartError::PlanChanged {
            dir: dir.to_path_buf(),
            now,
            then: manifest.plan_hash.clone(),
        });
    }
    Ok(scenario)
}

/// The scenario text of `manifest` (a partial of `dir`) parsed as this
/// binary parses it, limited to `--trials` and with its counterfactual
/// settings, unchecked against the plan the shard ran. A binary
/// whose defaults differ from the shards' build (a monitor setting's
/// default, a changed platform file) expands it to another plan: the
/// trials' platforms and slopes are the same where only monitor defaults
/// changed, since those draws do not read them.
pub fn scenario_of(manifest: &Manifest, dir: &Path) -> Result<Scenario, PartError> {
    RunOptions {
        modes: manifest.modes.clone(),
        trials_limit: manifest.trials_limit,
        counterfactual: manifest.counterfactual,
        horizon_s: Some(manifest.counterfactual_horizon_s),
    }
    .whole_plan(
        manifest.scenario_path.as_deref().unwrap_or("(built in)"),
        &manifest.scenario_text,
    )
    .map_err(|source| PartError::Scenario {
        dir: dir.to_path_buf(),
        source: Box::new(source),
    })
}

/// Checks that the partials `shards` (folder, manifest) are of one
/// campaign, every identity field as the first's ([`Manifest::differs`]),
/// and hold each shard K at most once; returns the folder of each K held.
pub fn one_campaign<'a>(
    shards: &[(&'a Path, &'a Manifest)],
) -> Result<BTreeMap<usize, &'a Path>, PartError> {
    if let Some(&(first_dir, first)) = shards.first() {
        for &(dir, m) in &shards[1..] {
            if let Some((field, here, there)) = m.differs(first) {
                return Err(PartError::Mismatch {
                    field,
                    here_dir: dir.to_path_buf(),
                    here,
                    first_dir: first_dir.to_path_buf(),
                    first: there,
                });
            }
        }
    }
    let mut by_k = BTreeMap::new();
    for &(dir, m) in shards {
        if let Some(earlier) = by_k.insert(m.shard.k, dir) {
            return Err(PartError::Duplicate {
                k: m.shard.k,
                n: m.shard.n,
                first: earlier.to_path_buf(),
                second: dir.to_path_buf(),
            });
        }
    }
    Ok(by_k)
}

/// Checks that `parts` are every shard of one campaign exactly once, and
/// combines their runs.
pub fn merge(mut parts: Vec<Part>) -> Result<Merged, PartError> {
    let Some(first) = parts.first() else {
        return Err(PartError::Missing {
            n: 1,
            missing: vec![1],
        });
    };
    let (first_dir, first) = (first.dir.clone(), first.manifest.clone());
    let n = first.shard.n;
    let missing: Vec<usize> = {
        let ids: Vec<(&Path, &Manifest)> = parts
            .iter()
            .map(|p| (p.dir.as_path(), &p.manifest))
            .collect();
        let seen = one_campaign(&ids)?;
        (1..=n).filter(|k| !seen.contains_key(k)).collect()
    };
    if !missing.is_empty() {
        return Err(PartError::Missing { n, missing });
    }
    let scenario = scenario_as_run(&first, &first_dir)?;
    let work = work_items(&scenario, &first.modes);
    let mut slots: Vec<Option<Run>> = vec![None; work.len()];
    let (mut wall_s, mut jobs) = (0.0f64, 0);
    for p in &mut parts {
        let bad = |why: String| PartError::Incomplete {
            dir: p.dir.clone(),
            why,
        };
        if p.manifest.items != p.manifest.shard.items(work.len()) {
            return Err(bad(format!(
                "its items are not those of shard {}/{n}",
                p.manifest.shard.k
            )));
        }
        wall_s = wall_s.max(p.wall_s);
        jobs += p.jobs;
        for (run, &i) in std::mem::take(&mut p.runs)
            .into_iter()
            .zip(&p.manifest.items)
        {
            let expected = work
                .get(i)
                .and_then(|&(m, t)| Some((m, scenario.trials.get(t)?.index)));
            if expected != Some((run.mode, run.trial)) {
                return Err(bad(format!(
                    "item {i} holds {} trial {}, expected {expected:?}",
                    run.mode.as_str(),
                    run.trial
                )));
            }
            slots[i] = Some(run);
        }
    }
    let runs: Vec<Run> = slots.into_iter().flatten().collect();
    if runs.len() != work.len() {
        return Err(PartError::Incomplete {
            dir: first_dir,
            why: format!("the shards hold {} of {} runs", runs.len(), work.len()),
        });
    }
    Ok(Merged {
        scenario,
        modes: first.modes.clone(),
        manifest: first,
        result: CampaignResult { runs, wall_s, jobs },
    })
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn shard_values_outside_one_to_n_are_refused() {
        for bad in ["0/3", "4/3", "1/0", "3", "a/b", "1/2/3", "-1/3", ""] {
            assert!(ShardSpec::parse(bad).is_err(), "{bad}");
        }
        assert_eq!(ShardSpec::parse("3/8").unwrap(), ShardSpec { k: 3, n: 8 });
    }

    #[test]
    fn shards_partition_the_items_and_balance_them() {
        let n = 4;
        let mut seen = vec![0; 10];
        for k in 1..=n {
            let items = ShardSpec { k, n }.items(10);
            assert!(items.len() == 2 || items.len() == 3, "{items:?}");
            for i in items {
                seen[i] += 1;
            }
        }
        assert!(seen.iter().all(|&c| c == 1), "{seen:?}");
    }

    #[test]
    fn fnv1a64_matches_the_published_test_vectors() {
        // From the FNV reference test suite: "" and "a".
        assert_eq!(Fnv1a64::of(b""), "cbf29ce484222325");
        assert_eq!(Fnv1a64::of(b"a"), "af63dc4c8601ec8c");
    }

    #[test]
    fn a_run_survives_its_json_line_bit_for_bit() {
        let x = TrialResult {
            rolled: true,
            roll_time_s: Some(0.1 + 0.2),
            roll_direction: Some(RollDirection::Backward),
            max_tilt_deg: f64::NAN,
            liftoff_s: 1e-300,
            past_edge_s: 2.5,
            distance_m: std::f64::consts::PI,
            sim_time_s: f64::INFINITY,
            class_time_s: [1.0 / 3.0, 2.0 / 3.0, f64::NEG_INFINITY, 5e-324],
            intervention_fraction: 0.123_456_789_012_345_67,
            ticks: u64::MAX,
            intervening_ticks: 7,
            intervening_by_reason: {
                let mut t = [0; REASON_KINDS];
                t[Reason::ReleaseHold.kind_index()] = 5;
                t[Reason::CommandLimited.kind_index()] = 2;
                t[REASON_KINDS - 1] = u64::MAX;
                t
            },
            onsets: vec![Onset {
                t_s: 2.5,
                stop_s: None,
                counterfactual: Some(Counterfactual {
                    simulated_s: 3.0,
                    rolled: false,
                    roll_after_s: None,
                    max_tilt_deg: 12.345_678_901_234_567,
                    close: true,
                }),
            }],
            waypoints: (2, 5),
            waypoint_times_s: vec![1.1, 2.2],
            physics_steps: 12,
            wall_s: 0.0,
            trace: Vec::new(),
        };
        let run = Run {
            trial: 9,
            mode: MonitorChoice::Limit,
            result: x,
        };
        let line = run_to_json(&run).to_string();
        let back = run_from_json(Path::new("t"), 1, &serde_json::from_str(&line).unwrap()).unwrap();
        // Debug prints every float exactly (NaN as NaN): equal text, equal bits.
        assert_eq!(format!("{back:?}"), format!("{run:?}"));
        assert_eq!(run_to_json(&back).to_string(), line);
    }

    #[test]
    fn a_part_with_an_unknown_reason_code_is_refused_naming_it() {
        let run = Run {
            trial: 1,
            mode: MonitorChoice::Limit,
            result: TrialResult::default(),
        };
        let mut v = run_to_json(&run);
        v["intervening_ticks_by_reason"] = json!({"release_hold": 3, "hesitation": 1});
        let err = run_from_json(Path::new("p/runs.jsonl"), 4, &v)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("line 4") && err.contains("`hesitation` is not a reason code"),
            "{err}"
        );
        assert!(
            err.contains("release_hold"),
            "lists the codes it knows: {err}"
        );
    }
}
