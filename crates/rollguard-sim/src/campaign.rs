//! Runs every trial of a scenario in each monitor mode, in parallel, and
//! sums the results. Deterministic for a given scenario: results are stored
//! by trial index, whatever the thread that ran them.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

use crate::scenario::{PlannedTrial, Scenario};
use crate::trial::{run_trial, MonitorChoice, TrialError, TrialResult, TrialSpec};
use crate::vehicle::RollDirection;

/// One trial in one mode, with its result.
#[derive(Clone, Debug)]
pub struct Run {
    /// The planned trial's index.
    pub trial: usize,
    /// The mode.
    pub mode: MonitorChoice,
    /// The result.
    pub result: TrialResult,
}

/// Everything a campaign produced.
#[derive(Clone, Debug)]
pub struct CampaignResult {
    /// The runs, ordered by (mode, trial).
    pub runs: Vec<Run>,
    /// Wall time of the whole campaign, s.
    pub wall_s: f64,
    /// Worker threads used.
    pub jobs: usize,
}

impl CampaignResult {
    /// The unmonitored run of each trial that has one, by trial index: what
    /// progress kept is measured against.
    pub fn off_results(&self) -> std::collections::HashMap<usize, &TrialResult> {
        self.runs
            .iter()
            .filter(|r| r.mode == MonitorChoice::Off)
            .map(|r| (r.trial, &r.result))
            .collect()
    }
}

/// The spec of `trial` in `mode` under `scenario`.
pub fn spec_for(
    scenario: &Scenario,
    trial: &PlannedTrial,
    mode: MonitorChoice,
    record_trace: bool,
) -> TrialSpec {
    TrialSpec {
        truth_platform: trial.truth,
        monitor_platform: trial.nominal,
        monitor_settings: scenario.monitor,
        monitor: mode,
        physics: trial.physics,
        sensors: scenario.sensors,
        actuation_latency_s: scenario.actuation_latency_s,
        start_yaw_rad: trial.start_yaw_rad,
        program: trial.program.clone(),
        settle_s: scenario.settle_s,
        set_down: scenario.set_down,
        duration_s: trial.duration_s,
        rollover_tilt_rad: scenario.rollover_tilt_rad,
        tick_s: scenario.tick_s,
        noise_seed: trial.noise_seed,
        record_trace,
        counterfactual: scenario
            .score_interventions
            .then_some(scenario.counterfactual),
        outage: trial.outage,
    }
}

/// The campaign's work items in their one order, (mode, position of the
/// trial in `scenario.trials`), mode by mode: the order of `runs.csv` and
/// the numbering shards are cut by ([`crate::shard`]).
pub fn work_items(scenario: &Scenario, modes: &[MonitorChoice]) -> Vec<(MonitorChoice, usize)> {
    modes
        .iter()
        .flat_map(|&m| (0..scenario.trials.len()).map(move |t| (m, t)))
        .collect()
}

/// Runs the campaign on `jobs` threads; `progress(done, total)` is called
/// after every run.
pub fn run_campaign(
    scenario: &Scenario,
    modes: &[MonitorChoice],
    jobs: usize,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<CampaignResult, TrialError> {
    run_items(scenario, &work_items(scenario, modes), jobs, progress)
}

/// Runs the work items `work` (from [`work_items`], or a shard's subset of
/// them) on `jobs` threads; the runs come back in the order of `work`.
pub fn run_items(
    scenario: &Scenario,
    work: &[(MonitorChoice, usize)],
    jobs: usize,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<CampaignResult, TrialError> {
    run_items_with(scenario, work, jobs, progress, &|_, _| {})
}

/// [`run_items`], calling `finished(i, run)` from the worker thread as each
/// run `i` of `work` finishes (to stream it to disk).
pub fn run_items_with(
    scenario: &Scenario,
    work: &[(MonitorChoice, usize)],
    jobs: usize,
    progress: &(dyn Fn(usize, usize) + Sync),
    finished: &(dyn Fn(usize, &Run) + Sync),
) -> Result<CampaignResult, TrialError> {
    let wall = Instant::now();
    let total = work.len();
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let slots: Mutex<Vec<Option<Result<Run, TrialError>>>> =
        Mutex::new((0..total).map(|_| None).collect());
    let jobs = jobs.max(1).min(total.max(1));
    std::thread::scope(|s| {
        for _ in 0..jobs {
            s.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                let Some(&(mode, t)) = work.get(i) else { break };
                let Some(planned) = scenario.trials.get(t) else {
                    continue;
                };
                let r = run_trial(&spec_for(scenario, planned, mode, false)).map(|result| Run {
                    trial: planned.index,
                    mode,
                    result,
                });
                if let Ok(run) = &r {
                    finished(i, run);
                }
                if let Ok(mut slots) = slots.lock() {
                    slots[i] = Some(r);
                }
                progress(done.fetch_add(1, Ordering::Relaxed) + 1, total);
            });
        }
    });
    let slots = slots.into_inner().unwrap_or_default();
    let mut runs = Vec::with_capacity(total);
    for r in slots.into_iter().flatten() {
        runs.push(r?);
    }
    Ok(CampaignResult {
        runs,
        wall_s: wall.elapsed().as_secs_f64(),
        jobs,
    })
}

/// Per-mode totals.
#[derive(Clone, Debug, PartialEq)]
pub struct ModeSummary {
    /// The mode.
    pub mode: MonitorChoice,
    /// Runs.
    pub runs: usize,
    /// Rollovers.
    pub rollovers: usize,
    /// Rollovers toward the right.
    pub rollovers_right: usize,
    /// Of those, over the front or rear axle (a pitch-over).
    pub pitch_overs: usize,
    /// One-sided 95 % upper confidence bound of the rollover rate its
    /// number of runs allows (Clopper–Pearson; 0 of n gives 1 − 0.05^(1/n),
    /// about 3/n).
    pub rollover_rate_upper_95: f64,
    /// Largest tilt over all runs, deg.
    pub max_tilt_deg: f64,
    /// Mean path length, m.
    pub mean_distance_m: f64,
    /// Mean fraction of ticks with an intervention.
    pub intervention_fraction: f64,
    /// Time with a wheel off the ground, summed, s.
    pub liftoff_s: f64,
    /// Simulated time, summed, s.
    pub sim_time_s: f64,
    /// Wall time of its runs, summed over threads, s.
    pub cpu_s: f64,
    /// Waypoints reached / total, summed.
    pub waypoints: (usize, usize),
    /// Progress relative to `off` on the trials where `off` did not roll:
    /// mean of distance / distance(off). None for `off` itself.
    pub relative_progress: Option<f64>,
    /// Waypoints reached relative to `off` on the trials where `off` did
    /// not roll and reached one: their sum over the sum of `off`'s. None for
    /// `off` itself or without such trials.
    pub relative_waypoints: Option<f64>,
    /// Ticks whose command was changed, summed.
    pub intervening_ticks: u64,
    /// Those ticks by the decision's reason (indexed by
    /// [`rollguard_core::Reason::kind_index`]), summed.
    pub intervening_by_reason: [u64; rollguard_core::REASON_KINDS],
    /// Intervention onsets (first ticks of intervening stretches), summed.
    pub intervention_onsets: usize,
    /// How the counterfactuals scored them (None unless scored).
    pub scores: Option<OnsetScores>,
    /// Onsets whose stretch brought the chassis to a stop.
    pub onsets_stopped: usize,
    /// Mean time from onset to stop over those, s.
    pub mean_time_to_stop_s: Option<f64>,
    /// Largest time from onset to stop, s.
    pub max_time_to_stop_s: Option<f64>,
}

/// The counterfactual scores of one mode's onsets.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OnsetScores {
    /// Onsets scored.
    pub scored: usize,
    /// Of those, needed: the unmonitored branch rolled.
    pub needed: usize,
    /// Close: it did not roll but reached the close tilt.
    pub close: usize,
    /// Needless onsets (scored − needed) per minute of the mode's simulated
    /// driving (program time, all its runs).
    pub needless_per_min: f64,
    /// Simulated time of the branches, summed, s (their cost: `cpu_s`
    /// includes them, `sim_time_s` does not).
    pub branch_sim_time_s: f64,
}

impl OnsetScores {
    /// needed / scored (None for no onsets).
    pub fn needed_fraction(&self) -> Option<f64> {
        (self.scored > 0).then(|| self.needed as f64 / self.scored as f64)
    }

    /// close / scored (None for no onsets).
    pub fn close_fraction(&self) -> Option<f64> {
        (self.scored > 0).then(|| self.close as f64 / self.scored as f64)
    }
}

/// What a monitored run kept of the unmonitored run of the same trial.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ProgressKept {
    /// distance / distance(off) (None when off moved under 0.1 m).
    pub distance: Option<f64>,
    /// waypoints reached / reached(off) (None when off reached none).
    pub waypoints: Option<f64>,
    /// Time to reach the first k waypoints, k = the fewer either run
    /// reached, this run and off, s (None for k = 0).
    pub waypoint_time_s: Option<(f64, f64)>,
}

/// `run` against `off`, the unmonitored run of the same trial.
pub fn progress_kept(run: &TrialResult, off: &TrialResult) -> ProgressKept {
    let k = run.waypoint_times_s.len().min(off.waypoint_times_s.len());
    ProgressKept {
        distance: (off.distance_m > 0.1).then(|| run.distance_m / off.distance_m),
        waypoints: (off.waypoints.0 > 0).then(|| run.waypoints.0 as f64 / off.waypoints.0 as f64),
        waypoint_time_s: k
            .checked_sub(1)
            .and_then(|i| Some((*run.waypoint_times_s.get(i)?, *off.waypoint_times_s.get(i)?))),
    }
}

/// Adds a per-reason tally into another, element by element.
pub fn add_tally(
    into: &mut [u64; rollguard_core::REASON_KINDS],
    tally: &[u64; rollguard_core::REASON_KINDS],
) {
    for (s, n) in into.iter_mut().zip(tally) {
        *s += n;
    }
}

/// Sums per-reason tallies element by element.
pub fn sum_tallies<'a>(
    tallies: impl Iterator<Item = &'a [u64; rollguard_core::REASON_KINDS]>,
) -> [u64; rollguard_core::REASON_KINDS] {
    let mut sum = [0; rollguard_core::REASON_KINDS];
    for t in tallies {
        add_tally(&mut sum, t);
    }
    sum
}

/// Sums a campaign per mode.
pub fn summarize(result: &CampaignResult, modes: &[MonitorChoice]) -> Vec<ModeSummary> {
    let off = result.off_results();
    modes
        .iter()
        .map(|&mode| {
            let rs: Vec<&Run> = result.runs.iter().filter(|r| r.mode == mode).collect();
            let n = rs.len().max(1) as f64;
            let rel: Vec<f64> = rs
                .iter()
                .filter_map(|r| {
                    let o = off.get(&r.trial)?;
                    (!o.rolled && o.distance_m > 0.1).then(|| r.result.distance_m / o.distance_m)
                })
                .collect();
            let onsets: Vec<&crate::trial::Onset> =
                rs.iter().flat_map(|r| r.result.onsets.iter()).collect();
            let scored: Vec<&crate::trial::Counterfactual> = onsets
                .iter()
                .filter_map(|o| o.counterfactual.as_ref())
                .collect();
            let sim_time_s: f64 = rs.iter().map(|r| r.result.sim_time_s).sum();
            let scores = (!scored.is_empty()).then(|| {
                let needed = scored.iter().filter(|c| c.rolled).count();
                OnsetScores {
                    scored: scored.len(),
                    needed,
                    close: scored.iter().filter(|c| c.close).count(),
                    needless_per_min: (scored.len() - needed) as f64
                        / (sim_time_s / 60.0).max(1e-9),
                    branch_sim_time_s: scored.iter().map(|c| c.simulated_s).sum(),
                }
            });
            let stops: Vec<f64> = onsets.iter().filter_map(|o| o.stop_s).collect();
            let (wp, wp_off) = rs
                .iter()
                .filter_map(|r| {
                    let o = off.get(&r.trial)?;
                    (!o.rolled && o.waypoints.0 > 0)
                        .then_some((r.result.waypoints.0, o.waypoints.0))
                })
                .fold((0, 0), |a, b| (a.0 + b.0, a.1 + b.1));
            ModeSummary {
                relative_waypoints: (mode != MonitorChoice::Off && wp_off > 0)
                    .then(|| wp as f64 / wp_off as f64),
                intervening_ticks: rs.iter().map(|r| r.result.intervening_ticks).sum(),
                intervening_by_reason: sum_tallies(
                    rs.iter().map(|r| &r.result.intervening_by_reason),
                ),
                intervention_onsets: onsets.len(),
                scores,
                onsets_stopped: stops.len(),
                mean_time_to_stop_s: (!stops.is_empty())
                    .then(|| stops.iter().sum::<f64>() / stops.len() as f64),
                max_time_to_stop_s: stops.iter().copied().reduce(f64::max),
                mode,
                runs: rs.len(),
                rollovers: rs.iter().filter(|r| r.result.rolled).count(),
                rollovers_right: rs
                    .iter()
                    .filter(|r| r.result.roll_direction == Some(RollDirection::Right))
                    .count(),
                pitch_overs: rs
                    .iter()
                    .filter(|r| r.result.roll_direction.is_some_and(RollDirection::is_pitch))
                    .count(),
                rollover_rate_upper_95: upper_bound_95(
                    rs.iter().filter(|r| r.result.rolled).count(),
                    rs.len(),
                ),
                max_tilt_deg: rs.iter().map(|r| r.result.max_tilt_deg).fold(0.0, f64::max),
                mean_distance_m: rs.iter().map(|r| r.result.distance_m).sum::<f64>() / n,
                intervention_fraction: rs
                    .iter()
                    .map(|r| r.result.intervention_fraction)
                    .sum::<f64>()
                    / n,
                liftoff_s: rs.iter().map(|r| r.result.liftoff_s).sum(),
                sim_time_s,
                cpu_s: rs.iter().map(|r| r.result.wall_s).sum(),
                waypoints: rs.iter().fold((0, 0), |a, r| {
                    (a.0 + r.result.waypoints.0, a.1 + r.result.waypoints.1)
                }),
                relative_progress: (mode != MonitorChoice::Off && !rel.is_empty())
                    .then(|| rel.iter().sum::<f64>() / rel.len() as f64),
            }
        })
        .collect()
}

/// The one-sided 95 % Clopper–Pearson upper bound of a rate with `k`
/// events in `n` trials: the p at which seeing `k` or fewer has probability
/// 0.05 (1 for n = 0). 0 of 10,000 gives 2.995e-4.
pub fn upper_bound_95(k: usize, n: usize) -> f64 {
    if n == 0 || k >= n {
        return 1.0;
    }
    if k == 0 {
        return 1.0 - 0.05f64.powf(1.0 / n as f64);
    }
    // P(X <= k; n, p) falls monotonically in p: bisect for 0.05.
    let cdf = |p: f64| {
        // Terms by recurrence in logs, from ln P(X = 0) = n ln(1 − p).
        let (lp, lq) = (p.ln(), (1.0 - p).ln());
        let mut ln_term = n as f64 * lq;
        let mut sum = ln_term.exp();
        for i in 0..k {
            ln_term += ((n - i) as f64).ln() - ((i + 1) as f64).ln() + lp - lq;
            sum += ln_term.exp();
        }
        sum
    };
    let (mut lo, mut hi) = (k as f64 / n as f64, 1.0);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if cdf(mid) > 0.05 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    hi
}

/// The one-sided 95 % Clopper–Pearson lower bound of a rate with `k`
/// events in `n` trials: 1 − [`upper_bound_95`] of the `n − k` non-events
/// (0 for k = 0 or n = 0).
pub fn lower_bound_95(k: usize, n: usize) -> f64 {
    if n == 0 || k == 0 {
        return 0.0;
    }
    1.0 - upper_bound_95(n - k.min(n), n)
}

#[cfg(test)]
mod tests {
    use super::{lower_bound_95, upper_bound_95};

    #[test]
    fn lower_bounds_mirror_the_upper_ones() {
        // 75 of 80: 1 − beta.ppf(0.95, 6, 75) = 0.873074.
        assert!((lower_bound_95(75, 80) - 0.873_074).abs() < 1e-5);
        // 80 of 80: 0.05^(1/80) = 0.963238.
        assert!((lower_bound_95(80, 80) - 0.963_238).abs() < 1e-5);
        assert_eq!(lower_bound_95(0, 80), 0.0);
        assert_eq!(lower_bound_95(3, 0), 0.0);
    }

    #[test]
    fn upper_bounds_match_the_exact_binomial_values() {
        // 0 of n: 1 − 0.05^(1/n); 0 of 10,000 ≈ 0.03 % (the "rule of three").
        assert!((upper_bound_95(0, 10_000) - 2.9953e-4).abs() < 1e-7);
        assert!((upper_bound_95(0, 80) - 0.036_76).abs() < 1e-4);
        // 5 of 80: scipy.stats.beta.ppf(0.95, 6, 75) = 0.126926.
        assert!(
            (upper_bound_95(5, 80) - 0.126_926).abs() < 1e-5,
            "{}",
            upper_bound_95(5, 80)
        );
        // 28 of 200: beta.ppf(0.95, 29, 172) = 0.186875.
        assert!(
            (upper_bound_95(28, 200) - 0.186_875).abs() < 1e-5,
            "{}",
            upper_bound_95(28, 200)
        );
        assert_eq!(upper_bound_95(3, 0), 1.0);
    }
}
