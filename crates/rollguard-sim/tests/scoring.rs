//! Counterfactual scoring of intervention onsets (issue 12, part 1): at
//! each onset the simulated state is copied and the autonomy's own commands
//! run unmonitored from there.

use rollguard_sim::campaign::{run_campaign, spec_for, summarize};
use rollguard_sim::report::{runs_csv, summary_json};
use rollguard_sim::scenario::Scenario;
use rollguard_sim::trial::{run_trial, CounterfactualSettings, MonitorChoice, TrialResult};

const PAPER: &str = include_str!("../../../scenarios/paper-40deg.toml");

fn paper() -> Scenario {
    let mut s = Scenario::parse("paper", PAPER).unwrap();
    s.score_interventions = true;
    s
}

fn run(s: &Scenario, trial: usize, mode: MonitorChoice) -> TrialResult {
    run_trial(&spec_for(s, s.trial_by_index(trial).unwrap(), mode, false)).unwrap()
}

/// Until its first onset a monitored run passes every command unchanged, so
/// it is the unmonitored run tick for tick; the first onset's branch is
/// therefore the unmonitored run from there on, and must roll exactly where
/// and when that one did. Trial 71 of the paper campaign, (1 m/s, 2 rad/s),
/// rolls unmonitored.
#[test]
fn the_first_onset_of_a_trial_that_rolls_unmonitored_is_scored_needed_at_its_rollover() {
    let mut s = paper();
    // Long enough to reach the unmonitored rollover from any onset (the
    // branch is clipped to the trial's 9.4 s).
    s.counterfactual = CounterfactualSettings {
        horizon_s: 10.0,
        ..CounterfactualSettings::DEFAULT
    };
    let off = run(&s, 71, MonitorChoice::Off);
    assert!(
        off.rolled,
        "trial 71 no longer rolls unmonitored: pick another"
    );
    assert!(off.onsets.is_empty());
    let roll_s = off.roll_time_s.unwrap();
    let mode = MonitorChoice::Brake;
    let r = run(&s, 71, mode);
    assert!(!r.rolled, "{mode:?} rolled");
    let first = r.onsets.first().expect("the monitor intervened");
    let cf = first.counterfactual.expect("scored");
    println!(
        "{}: {} onsets, first at {:.2} s: {cf:?}; off rolled at {roll_s:.2} s, max tilt {:.2}",
        mode.as_str(),
        r.onsets.len(),
        first.t_s,
        off.max_tilt_deg
    );
    assert!(cf.rolled, "{mode:?}: the first onset was needed");
    assert!(!cf.close, "a needed onset is not also close");
    let after = cf.roll_after_s.unwrap();
    assert!(
        (first.t_s + after - roll_s).abs() < 1e-9,
        "{mode:?}: branch rolled at {} s, the unmonitored run at {roll_s} s",
        first.t_s + after
    );
    assert!((cf.max_tilt_deg - off.max_tilt_deg).abs() < 1e-9);
    // Every onset was scored, and the scoring left the run itself
    // unchanged (it only reads a copy).
    assert!(r.onsets.iter().all(|o| o.counterfactual.is_some()));
    let mut unscored = s.clone();
    unscored.score_interventions = false;
    let plain = run(&unscored, 71, mode);
    assert_eq!(plain.distance_m.to_bits(), r.distance_m.to_bits());
    assert_eq!(plain.intervening_ticks, r.intervening_ticks);
    assert_eq!(plain.onsets.len(), r.onsets.len());
    assert!(plain.onsets.iter().all(|o| o.counterfactual.is_none()));
}

/// Trial 10 of the paper campaign, (0.5 m/s, 1 rad/s): unmonitored it never
/// tilts past 2.4°, yet brake intervenes.
/// None of those onsets can be needed, and none close.
#[test]
fn onsets_where_nothing_could_roll_are_scored_needless() {
    let s = paper();
    let off = run(&s, 10, MonitorChoice::Off);
    assert!(
        !off.rolled && off.max_tilt_deg < 5.0,
        "{}",
        off.max_tilt_deg
    );
    let r = run(&s, 10, MonitorChoice::Brake);
    assert!(r.onsets.len() >= 3, "{} onsets", r.onsets.len());
    for o in &r.onsets {
        let cf = o.counterfactual.unwrap();
        assert!(!cf.rolled && !cf.close, "onset at {} s: {cf:?}", o.t_s);
        assert!(cf.max_tilt_deg < 10.0, "{cf:?}");
        assert!(
            cf.simulated_s > 0.0 && cf.simulated_s <= 3.0 + 0.021,
            "{cf:?}"
        );
    }
    // Time from onset to stop: positive and within its stretch.
    for o in r.onsets.iter().filter_map(|o| o.stop_s) {
        assert!(o > 0.0 && o < r.sim_time_s);
    }
}

/// A small scored campaign: the first paper trial at (1 m/s, 1.5 rad/s),
/// which does not roll unmonitored, and the first at (1, 2), which does;
/// 1-s branches to keep CI short.
fn small_scored() -> Scenario {
    let mut s = paper();
    s.trials.retain(|t| [60, 71].contains(&t.index));
    s.counterfactual.horizon_s = 1.0;
    s
}

#[test]
fn counterfactual_scores_are_the_same_for_any_number_of_jobs() {
    let s = small_scored();
    let modes = [MonitorChoice::Off, MonitorChoice::Brake];
    let one = run_campaign(&s, &modes, 1, &|_, _| {}).unwrap();
    let two = run_campaign(&s, &modes, 2, &|_, _| {}).unwrap();
    assert_eq!(one.runs.len(), two.runs.len());
    let mut scored = 0;
    for (a, b) in one.runs.iter().zip(&two.runs) {
        assert_eq!((a.trial, a.mode), (b.trial, b.mode));
        assert_eq!(a.result.onsets, b.result.onsets, "trial {}", a.trial);
        assert_eq!(a.result.distance_m.to_bits(), b.result.distance_m.to_bits());
        scored += a.result.onsets.len();
    }
    assert!(scored > 0);
    // runs.csv differs only by wall time: compare without that column.
    let strip = |csv: String| -> Vec<String> {
        csv.lines()
            .map(|l| {
                let mut f: Vec<&str> = l.split(',').collect();
                f.remove(23); // wall_s
                f.join(",")
            })
            .collect()
    };
    assert_eq!(strip(runs_csv(&s, &one)), strip(runs_csv(&s, &two)));
}

#[test]
fn summary_json_carries_the_scores_with_sane_values() {
    let s = small_scored();
    let modes = [MonitorChoice::Off, MonitorChoice::Brake];
    let r = run_campaign(&s, &modes, 2, &|_, _| {}).unwrap();
    let sum = summarize(&r, &modes);
    let j = summary_json(&s, &r, &sum);
    assert_eq!(j["settings"]["counterfactual"], true);
    assert_eq!(j["settings"]["counterfactual_horizon_s"], 1.0);
    let off = &j["modes"]["off"];
    assert_eq!(off["intervention_onsets"], 0);
    assert!(off["needed_fraction"].is_null());
    let mode = "brake";
    let m = &j["modes"][mode];
    println!("{mode}: {m:#}");
    let onsets = m["intervention_onsets"].as_u64().unwrap();
    assert!(onsets > 0);
    assert_eq!(m["onsets_scored"].as_u64(), Some(onsets));
    let ticks = m["intervening_ticks"].as_u64().unwrap();
    assert!(ticks >= onsets, "every onset is an intervening tick");
    // Every intervening tick is tallied under its decision's reason, and
    // only intervening reasons appear (a pass is no intervention).
    let by_reason = m["intervening_ticks_by_reason"].as_object().unwrap();
    assert!(!by_reason.is_empty());
    assert_eq!(
        by_reason.values().map(|n| n.as_u64().unwrap()).sum::<u64>(),
        ticks
    );
    for code in by_reason.keys() {
        assert!(
            rollguard_core::Reason::CODES.contains(&code.as_str()),
            "{code}"
        );
        assert_ne!(code, "safeable", "a passed command is not an intervention");
    }
    assert!(off["intervening_ticks_by_reason"]
        .as_object()
        .unwrap()
        .is_empty());
    let f = |k: &str| {
        m[k].as_f64()
            .unwrap_or_else(|| panic!("{mode}: {k} = {}", m[k]))
    };
    let needed = f("needed_fraction");
    // (Trial 71 rolls unmonitored at 4.56 s, beyond a 1-s branch from an
    // early onset: 0 needed is possible here.)
    assert!((0.0..=1.0).contains(&needed), "{needed}");
    assert!(f("needed_fraction_upper_95") > 0.0);
    assert!(f("needed_fraction_lower_95") <= needed && needed <= f("needed_fraction_upper_95"));
    let close = f("close_fraction");
    assert!((0.0..=1.0).contains(&close) && needed + close <= 1.0);
    assert!(f("close_fraction_lower_95") <= close && close <= f("close_fraction_upper_95"));
    let needed_n = m["onsets_needed"].as_u64().unwrap();
    let minutes = f("sim_time_s") / 60.0;
    let per_min = f("needless_onsets_per_min");
    assert!(((onsets - needed_n) as f64 / minutes - per_min).abs() < 1e-9);
    let (mean, max) = (f("mean_time_to_stop_s"), f("max_time_to_stop_s"));
    assert!(mean > 0.0 && mean <= max && max < 10.0, "{mean} {max}");
    assert!(m["progress_vs_off"].as_f64().is_some());
    // Each 1-s branch runs at most 1 s (50 ticks of 20 ms).
    let branches = f("counterfactual_sim_time_s");
    assert!(
        branches > 0.0 && branches <= onsets as f64 * 1.0 + 1e-6,
        "{branches}"
    );

    // runs.csv: the per-run columns, filled for the monitored runs.
    let csv = runs_csv(&s, &r);
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    for line in lines {
        let f: Vec<&str> = line.split(',').collect();
        let monitored = f[0] != "off";
        for name in ["onsets_needed", "onsets_close", "distance_kept"] {
            assert_eq!(!f[col(name)].is_empty(), monitored, "{name} in {line}");
        }
        assert!(f[col("onsets")].parse::<usize>().is_ok());
    }
}
