//! How far a sharded campaign has got, read from its shards' folders while
//! they run: what `rollguard campaign status` reports. A shard under way
//! has only its journal (`runs.journal.jsonl`, its manifest on the first
//! line and one finished run per line), a finished one its partial; both
//! are read as the shard itself and `merge` read them, so a count here is
//! the count the merged summary will start from.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::breakdown::{by_told_grip, figures_by, GroupFigures};
use crate::campaign::{upper_bound_95, CampaignResult, Run};
use crate::report::{by_platform, by_slope};
use crate::scenario::Scenario;
use crate::shard::{self, Manifest, Part, PartError};
use crate::trial::MonitorChoice;

/// One shard folder's state.
#[derive(Clone, Debug)]
pub enum ShardProgress {
    /// Neither a manifest nor a journal: not started (or started and
    /// stopped before its first run finished).
    NotStarted,
    /// Started, not finished: the manifest its journal opens with and the
    /// runs finished so far, by work item.
    Partial {
        /// The journal's manifest (its runs' hash unset).
        manifest: Box<Manifest>,
        /// The finished runs, by work item, ascending.
        runs: Vec<(usize, Run)>,
    },
    /// Finished: the partial `merge` reads.
    Finished(Box<Part>),
}

impl ShardProgress {
    /// The manifest, where the folder has one.
    pub fn manifest(&self) -> Option<&Manifest> {
        match self {
            Self::NotStarted => None,
            Self::Partial { manifest, .. } => Some(manifest),
            Self::Finished(p) => Some(&p.manifest),
        }
    }

    /// The finished runs with their work items.
    pub fn runs(&self) -> Vec<(usize, &Run)> {
        match self {
            Self::NotStarted => Vec::new(),
            Self::Partial { runs, .. } => runs.iter().map(|(i, r)| (*i, r)).collect(),
            Self::Finished(p) => p.manifest.items.iter().copied().zip(&p.runs).collect(),
        }
    }
}

/// Every finished run of `shards`, in work-item order: the order a
/// one-process campaign and `merge` hold them in, so sums over them agree
/// with the merged summary's to the last bit.
fn in_item_order(shards: &[(PathBuf, ShardProgress)]) -> Vec<&Run> {
    let mut runs: Vec<(usize, &Run)> = shards.iter().flat_map(|(_, s)| s.runs()).collect();
    runs.sort_by_key(|(i, _)| *i);
    runs.into_iter().map(|(_, r)| r).collect()
}

/// Reads the state of the shard folder `dir`. A finished partial is read
/// and checked as `merge` reads it; otherwise its journal, if any, up to
/// its first torn line. A folder that does not exist is not started. A
/// file that is not a shard's is an error naming it.
pub fn shard_progress(dir: &Path) -> Result<ShardProgress, PartError> {
    if dir.join(shard::MANIFEST).exists() {
        match shard::read_part(dir) {
            Ok(part) => return Ok(ShardProgress::Finished(Box::new(part))),
            // A manifest without consistent runs: a shard stopped while
            // writing its partial; its journal says what it finished.
            Err(PartError::Incomplete { .. }) => {}
            Err(e) => return Err(e),
        }
    }
    let path = dir.join(shard::JOURNAL);
    if !path.exists() {
        return Ok(ShardProgress::NotStarted);
    }
    let text = shard::read_text(&path)?;
    let header = text.lines().next().unwrap_or_default();
    let manifest = serde_json::from_str(header)
        .map_err(|e| format!("its first line is not a shard's manifest: {e}"))
        .and_then(|v| Manifest::from_json(&path, &v).map_err(|e| e.to_string()))
        .map_err(|message| PartError::Format {
            path: path.clone(),
            message,
        })?;
    let runs = shard::read_journal(&path, &text, &manifest);
    Ok(ShardProgress::Partial {
        manifest: Box::new(manifest),
        runs,
    })
}

/// Per monitor mode, what the finished runs show so far.
#[derive(Clone, Debug, PartialEq)]
pub struct ModeProgress {
    /// The mode.
    pub mode: MonitorChoice,
    /// Runs finished.
    pub runs: usize,
    /// Runs of this mode in the whole campaign.
    pub planned: usize,
    /// The trials that rolled over, ascending.
    pub rolled: Vec<usize>,
    /// One-sided 95 % upper bound on the rollover rate, from the finished
    /// runs alone (interim: the unfinished runs are not a random sample
    /// unless whole shards are missing).
    pub rollover_rate_upper_95: f64,
    /// The largest tilt from the slope normal, degrees, and its trial.
    pub max_tilt: Option<(f64, usize)>,
    /// Mean over the finished runs of the fraction of ticks that
    /// intervened (as `summary.json`'s `intervention_fraction`).
    pub intervention_fraction: f64,
}

/// A campaign's progress over the shard folders given.
#[derive(Clone, Debug)]
pub struct CampaignProgress {
    /// The manifest of the first folder that has one (the campaign's
    /// identity); `None` where no folder has started.
    pub manifest: Option<Manifest>,
    /// Each folder with its state, in the order given.
    pub shards: Vec<(PathBuf, ShardProgress)>,
    /// Shards (K of N) seen neither finished nor under way.
    pub not_seen: Vec<usize>,
    /// Work items finished, of all the campaign's.
    pub items_done: usize,
    /// Per mode, in the campaign's mode order.
    pub modes: Vec<ModeProgress>,
}

/// Reads every folder of `dirs` and totals them. Folders of different
/// campaigns (any identity field merge checks, the build included), or
/// one shard given twice, are refused as `merge` refuses them.
pub fn campaign_progress(dirs: &[PathBuf]) -> Result<CampaignProgress, PartError> {
    let mut shards = Vec::new();
    for d in dirs {
        shards.push((d.clone(), shard_progress(d)?));
    }
    let ids: Vec<(&Path, &Manifest)> = shards
        .iter()
        .filter_map(|(d, s)| Some((d.as_path(), s.manifest()?)))
        .collect();
    let by_k = shard::one_campaign(&ids)?;
    let manifest = ids.first().map(|(_, m)| (*m).clone());
    let not_seen = manifest.as_ref().map_or_else(Vec::new, |m| {
        (1..=m.shard.n).filter(|k| !by_k.contains_key(k)).collect()
    });
    let runs = in_item_order(&shards);
    let modes = manifest.as_ref().map_or_else(Vec::new, |m| {
        let per_mode = m.total_items / m.modes.len().max(1);
        m.modes
            .iter()
            .map(|&mode| mode_progress(mode, per_mode, &runs))
            .collect()
    });
    Ok(CampaignProgress {
        manifest,
        items_done: runs.len(),
        shards,
        not_seen,
        modes,
    })
}

fn mode_progress(mode: MonitorChoice, planned: usize, runs: &[&Run]) -> ModeProgress {
    let of_mode: Vec<&&Run> = runs.iter().filter(|r| r.mode == mode).collect();
    let mut rolled: Vec<usize> = of_mode
        .iter()
        .filter(|r| r.result.rolled)
        .map(|r| r.trial)
        .collect();
    rolled.sort_unstable();
    let max_tilt = of_mode
        .iter()
        .map(|r| (r.result.max_tilt_deg, r.trial))
        .filter(|(t, _)| t.is_finite())
        .max_by(|a, b| a.0.total_cmp(&b.0));
    let fractions: f64 = of_mode.iter().map(|r| r.result.intervention_fraction).sum();
    ModeProgress {
        mode,
        runs: of_mode.len(),
        planned,
        rollover_rate_upper_95: upper_bound_95(rolled.len(), of_mode.len()),
        rolled,
        max_tilt,
        intervention_fraction: fractions / of_mode.len().max(1) as f64,
    }
}

/// Per group of trials, per mode (named as in `summary.json`), the figures
/// of the finished runs.
pub type Groups = BTreeMap<String, BTreeMap<&'static str, GroupFigures>>;

impl CampaignProgress {
    /// The finished runs' figures per platform, per 10° slope band and by
    /// whether the told grip can stop the vehicle on the trial's slope, as
    /// `summary.json`'s `by_platform`, `by_slope_deg` and `by_told_grip`
    /// group them, under those names, and whether this binary expands the
    /// scenario to the plan the shards ran ([`shard::scenario_of`]: where
    /// it does not, the groups are this binary's reading of the trials);
    /// `None` where no shard has started.
    #[allow(clippy::type_complexity)]
    pub fn groups(&self) -> Result<Option<(Vec<(&'static str, Groups)>, bool)>, PartError> {
        let Some(manifest) = &self.manifest else {
            return Ok(None);
        };
        let dir = self
            .shards
            .iter()
            .find(|(_, s)| s.manifest().is_some())
            .map(|(d, _)| d.clone())
            .unwrap_or_default();
        let scenario: Scenario = shard::scenario_of(manifest, &dir)?;
        let same_plan = shard::plan_hash(&scenario) == manifest.plan_hash;
        let result = CampaignResult {
            runs: in_item_order(&self.shards).into_iter().cloned().collect(),
            wall_s: 0.0,
            jobs: 0,
        };
        Ok(Some((
            vec![
                ("by_platform", figures_by(&result, by_platform(&scenario))),
                ("by_slope_deg", figures_by(&result, by_slope(&scenario))),
                ("by_told_grip", figures_by(&result, by_told_grip(&scenario))),
            ],
            same_plan,
        )))
    }
}
