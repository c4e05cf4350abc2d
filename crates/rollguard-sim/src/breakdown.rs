//! A campaign's figures per group of trials (platform, slope band, whether
//! the grip the monitor is told can stop the vehicle on the trial's slope):
//! where the rollovers are, with the 95 % bound each group's runs allow, and
//! where the price is paid.

use std::collections::BTreeMap;

use crate::campaign::{upper_bound_95, CampaignResult};
use crate::scenario::Scenario;
use crate::trial::MonitorChoice;

/// One mode's figures over one group of trials.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct GroupFigures {
    /// Runs in the group.
    pub runs: usize,
    /// Of those, rolled over.
    pub rollovers: usize,
    /// One-sided 95 % upper bound of the rollover rate (Clopper–Pearson).
    pub rollover_rate_upper_95: f64,
    /// Mean fraction of ticks with an intervention.
    pub intervention_fraction: f64,
    /// Distance summed over the group's trials where `off` ran and did not
    /// roll, over `off`'s distance summed over the same trials. None for
    /// `off` itself, or where `off` covered under 0.1 m there.
    pub distance_kept: Option<f64>,
    /// Waypoints reached summed over the same trials, over `off`'s. None
    /// for `off` itself, or where `off` reached none there.
    pub waypoints_kept: Option<f64>,
    /// Intervening ticks by the decision's reason (indexed by
    /// [`rollguard_core::Reason::kind_index`]), summed over the group.
    pub intervening_by_reason: [u64; rollguard_core::REASON_KINDS],
}

/// Accumulates one group and mode.
#[derive(Default)]
struct Sums {
    runs: usize,
    rollovers: usize,
    intervention: f64,
    distance_m: f64,
    distance_off_m: f64,
    waypoints: usize,
    waypoints_off: usize,
    by_reason: [u64; rollguard_core::REASON_KINDS],
}

/// Per group (named by `key` from the trial index; trials it names None are
/// left out), per mode (named as in `summary.json`), the group's figures.
pub fn figures_by(
    result: &CampaignResult,
    key: impl Fn(usize) -> Option<String>,
) -> BTreeMap<String, BTreeMap<&'static str, GroupFigures>> {
    let off = result.off_results();
    let mut sums: BTreeMap<String, BTreeMap<&'static str, (MonitorChoice, Sums)>> = BTreeMap::new();
    for r in &result.runs {
        let Some(k) = key(r.trial) else { continue };
        let (_, s) = sums
            .entry(k)
            .or_default()
            .entry(r.mode.as_str())
            .or_insert_with(|| (r.mode, Sums::default()));
        s.runs += 1;
        s.rollovers += usize::from(r.result.rolled);
        s.intervention += r.result.intervention_fraction;
        crate::campaign::add_tally(&mut s.by_reason, &r.result.intervening_by_reason);
        if let Some(o) = off.get(&r.trial).filter(|o| !o.rolled) {
            s.distance_m += r.result.distance_m;
            s.distance_off_m += o.distance_m;
            s.waypoints += r.result.waypoints.0;
            s.waypoints_off += o.waypoints.0;
        }
    }
    sums.into_iter()
        .map(|(k, per_mode)| {
            let figures = per_mode
                .into_iter()
                .map(|(name, (mode, s))| {
                    let monitored = mode != MonitorChoice::Off;
                    (
                        name,
                        GroupFigures {
                            runs: s.runs,
                            rollovers: s.rollovers,
                            rollover_rate_upper_95: upper_bound_95(s.rollovers, s.runs),
                            intervention_fraction: s.intervention / s.runs.max(1) as f64,
                            distance_kept: (monitored && s.distance_off_m > 0.1)
                                .then(|| s.distance_m / s.distance_off_m),
                            waypoints_kept: (monitored && s.waypoints_off > 0)
                                .then(|| s.waypoints as f64 / s.waypoints_off as f64),
                            intervening_by_reason: s.by_reason,
                        },
                    )
                })
                .collect();
            (k, figures)
        })
        .collect()
}

/// The group name of trials on slopes the monitor's told grip can stop the
/// vehicle on (tan(slope) < `terrain_friction`).
pub const STOP_GUARANTEED: &str = "stop_guaranteed";
/// The group name of trials on slopes steeper than that: no stop is
/// guaranteed there, so the sound modes brake whatever is commanded
/// (reason `cannot_stop_on_slope`), by design.
pub const NO_STOP_GUARANTEED: &str = "no_stop_guaranteed";

/// Names a trial by whether the grip the monitor is told
/// (`[monitor] terrain_friction`) guarantees a stop on its slope.
pub fn by_told_grip(s: &Scenario) -> impl Fn(usize) -> Option<String> + '_ {
    |t| {
        let slope = s.trial_by_index(t)?.physics.slope_rad;
        Some(
            if slope.tan() < s.monitor.terrain_friction {
                STOP_GUARANTEED
            } else {
                NO_STOP_GUARANTEED
            }
            .to_string(),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::campaign::Run;
    use crate::trial::TrialResult;

    fn run(trial: usize, mode: MonitorChoice, rolled: bool, distance_m: f64) -> Run {
        let result = TrialResult {
            rolled,
            distance_m,
            waypoints: (usize::from(distance_m > 5.0), 1),
            intervention_fraction: if mode == MonitorChoice::Off { 0.0 } else { 0.5 },
            ..TrialResult::default()
        };
        Run {
            trial,
            mode,
            result,
        }
    }

    #[test]
    fn a_groups_distance_kept_sums_only_the_trials_off_survived() {
        // Trial 0: off 10 m, limit 8 m. Trial 1: off rolled (its 20 m left
        // out), limit 2 m. Trial 2 in another group.
        let result = CampaignResult {
            runs: vec![
                run(0, MonitorChoice::Off, false, 10.0),
                run(1, MonitorChoice::Off, true, 20.0),
                run(2, MonitorChoice::Off, false, 4.0),
                run(0, MonitorChoice::Limit, false, 8.0),
                run(1, MonitorChoice::Limit, false, 2.0),
                run(2, MonitorChoice::Limit, false, 1.0),
            ],
            wall_s: 0.0,
            jobs: 1,
        };
        let g = figures_by(&result, |t| Some(if t < 2 { "a" } else { "b" }.to_string()));
        let a = g["a"]["limit"];
        assert_eq!((a.runs, a.rollovers), (2, 0));
        assert_eq!(a.distance_kept, Some(0.8));
        assert_eq!(a.waypoints_kept, Some(1.0));
        assert_eq!(a.intervention_fraction, 0.5);
        // 0 of 2: 1 - 0.05^(1/2).
        assert!((a.rollover_rate_upper_95 - (1.0 - 0.05f64.sqrt())).abs() < 1e-12);
        let off = g["a"]["off"];
        assert_eq!((off.runs, off.rollovers), (2, 1));
        assert_eq!((off.distance_kept, off.waypoints_kept), (None, None));
        let b = g["b"]["limit"];
        assert_eq!(b.distance_kept, Some(0.25));
        assert_eq!(b.waypoints_kept, None, "off reached no waypoint there");
    }
}
