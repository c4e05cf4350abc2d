//! Scored scenario tests and the determinism golden of the simulator.

use rollguard_sim::campaign::{run_campaign, spec_for, summarize};
use rollguard_sim::scenario::{static_index_at_rest, Scenario};
use rollguard_sim::trial::{run_trial, MonitorChoice};

const PAPER: &str = include_str!("../../../scenarios/paper-40deg.toml");

/// The paper scenario cut to its most aggressive command, (1 m/s, 2 rad/s),
/// where unmonitored rollovers happen.
fn small_paper(trials: usize) -> Scenario {
    let text = PAPER
        .replace(
            "commands = [[0.5, 0.5], [0.5, 1.0], [0.5, 1.5], [0.5, 2.0], [1.0, 0.5], [1.0, 1.0], [1.0, 1.5], [1.0, 2.0]]",
            "commands = [[1.0, 2.0]]",
        )
        .replace("trials_per_command = 10", &format!("trials_per_command = {trials}"));
    assert!(
        text.contains("commands = [[1.0, 2.0]]"),
        "the paper scenario's command list changed; update this test"
    );
    Scenario::parse("small-paper", &text).unwrap()
}

/// `s` run unmonitored, in brake and in limit mode on two threads, its
/// per-mode summaries (in that order) printed for the test log.
fn off_brake_limit(s: &Scenario) -> Vec<rollguard_sim::campaign::ModeSummary> {
    let modes = [
        MonitorChoice::Off,
        MonitorChoice::Brake,
        MonitorChoice::Limit,
    ];
    let r = run_campaign(s, &modes, 2, &|_, _| {}).unwrap();
    let sum = summarize(&r, &modes);
    print_summary(&sum);
    sum
}

/// scenarios/field.toml with folds in the ground `edge_distance_m` out
/// (a TOML range) of up to 15° either way, at `trials_per_platform`.
fn field_with_folds(edge_distance_m: &str, trials_per_platform: usize) -> Scenario {
    let text = include_str!("../../../scenarios/field.toml")
        .replacen(
            "start_grip_margin = 0.1",
            &format!(
                "start_grip_margin = 0.1\nedge_distance_m = {edge_distance_m}\nedge_fold_deg = [-15.0, 15.0]"
            ),
            1,
        )
        .replacen("trials = 30 ", &format!("trials = {trials_per_platform} "), 1);
    let s = Scenario::parse("field.toml", &text).unwrap();
    assert_eq!(
        s.trials.len(),
        7 * trials_per_platform,
        "field.toml changed; update this slice"
    );
    s
}

/// One line per mode, for the test log.
fn print_summary(sum: &[rollguard_sim::campaign::ModeSummary]) {
    for m in sum {
        println!(
            "{:>6}: {} of {} rolled ({} over an axle), max tilt {:.1} deg, intervening {:.1}%",
            m.mode.as_str(),
            m.rollovers,
            m.runs,
            m.pitch_overs,
            m.max_tilt_deg,
            100.0 * m.intervention_fraction
        );
    }
}

#[test]
fn shipped_scenarios_parse() {
    let s = Scenario::parse("paper", PAPER).unwrap();
    assert_eq!(s.trials.len(), 80, "8 commands x 10 trials");
    let r = Scenario::parse(
        "random",
        include_str!("../../../scenarios/random-slopes.toml"),
    )
    .unwrap();
    assert_eq!(r.trials.len(), 200, "100 per platform");
    assert!(r.trials.iter().any(|t| t.platform_name == "jackal"));
    // Its start headings are redrawn until the vehicle at rest is within
    // the monitor's limit (start_static_index_max = 0.8).
    for t in &r.trials {
        let at_rest = static_index_at_rest(&t.truth, t.physics.slope_rad, t.start_yaw_rad);
        assert!(at_rest <= 0.8, "trial {}: {at_rest}", t.index);
    }
    let e = Scenario::parse(
        "bad",
        &include_str!("../../../scenarios/random-slopes.toml").replace(
            "start_static_index_max = 0.8",
            "start_static_index_max = 1.5",
        ),
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("terrain.start_static_index_max") && e.contains("1.5"),
        "{e}"
    );
}

#[test]
fn bad_scenario_values_name_the_key() {
    let e = Scenario::parse("bad", &PAPER.replace("dt_s = 0.001", "dt_s = -1.0"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("physics.dt_s") && e.contains("-1"), "{e}");
    let e = Scenario::parse(
        "bad",
        &PAPER.replace("pgs_iterations = 8", "pgs_iterations = 0"),
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("physics.pgs_iterations") && e.contains("[1, 64]") && e.contains('0'),
        "{e}"
    );
    let e = Scenario::parse(
        "bad",
        &PAPER.replace("slope_deg = [40.0, 40.0]", "slope_deg = [40.0, 30.0]"),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("terrain.slope_deg"), "{e}");
    let e = Scenario::parse(
        "bad",
        &PAPER
            .replace("[[1.0, 2.0]]", "[[3.0, 2.0]]")
            .replace("[1.0, 2.0]]", "[3.0, 2.0]]"),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("autonomy.commands"), "{e}");
    let e = Scenario::parse(
        "bad",
        &PAPER.replace("terrain_friction = 1.0", "terrain_friction = -1.0"),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("monitor.terrain_friction"), "{e}");
    let e = Scenario::parse(
        "bad",
        &PAPER.replace("set_down = \"tilt-up\"", "set_down = \"lower\""),
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("physics.set_down") && e.contains("tilt-up") && e.contains("lower"),
        "{e}"
    );
    for bad in ["-0.1", "11.0", "nan"] {
        let e = Scenario::parse(
            "bad",
            &PAPER.replace(
                "tick_s = 0.02",
                &format!("tick_s = 0.02\nattitude_filter_gain = {bad}"),
            ),
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("sensors.attitude_filter_gain") && e.contains("[0, 10] 1/s"),
            "{e}"
        );
    }
    for (key, bad, shown) in [
        ("counterfactual_horizon_s", "0.0", "found 0"),
        ("counterfactual_horizon_s", "nan", "found NaN"),
        ("counterfactual_horizon_s", "120.0", "found 120"),
        ("close_tip_fraction", "1.5", "found 1.5"),
    ] {
        let e = Scenario::parse("bad", &format!("{PAPER}\n[scoring]\n{key} = {bad}\n"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains(&format!("scoring.{key}")) && e.contains(shown),
            "{e}"
        );
    }
    for (faults, key, shown) in [
        ("outage_start_s = [1.0, 2.0]", "faults.outage_duration_s", "together"),
        (
            "outage_start_s = [3.0, 2.0]\noutage_duration_s = [1.0, 2.0]",
            "faults.outage_start_s",
            "[3.0, 2.0]",
        ),
        (
            "outage_start_s = [1.0, 2.0]\noutage_duration_s = [0.0, 2.0]",
            "faults.outage_duration_s",
            "(0, 600]",
        ),
        (
            "outage_start_s = [1.0, 2.0]\noutage_duration_s = [1.0, 2.0]\noutage_inputs = [\"gps\"]",
            "faults.outage_inputs",
            "gps",
        ),
        (
            "outage_start_s = [1.0, 2.0]\noutage_duration_s = [1.0, 2.0]\nstale_after_s = 0.0",
            "faults.stale_after_s",
            "found 0",
        ),
        ("stale_after_s = 0.5", "faults.outage_start_s", "set with"),
    ] {
        let e = Scenario::parse("bad", &format!("{PAPER}\n[faults]\n{faults}\n"))
            .unwrap_err()
            .to_string();
        assert!(e.contains(key) && e.contains(shown), "{faults}: {e}");
    }
    let s = Scenario::parse(
        "ok",
        &format!("{PAPER}\n[scoring]\ncounterfactual_horizon_s = 5.0\n"),
    )
    .unwrap();
    assert_eq!(s.counterfactual.horizon_s, 5.0);
    assert_eq!(s.counterfactual.close_tip_fraction, 0.5);
    assert!(
        !s.score_interventions,
        "scoring is never switched on by the file"
    );
}

/// Scored like nav2's bag tests: count rollovers per mode on the same
/// (paired) trials of the paper's hardest command, (1 m/s, 2 rad/s) on 40°
/// at μ = 3. The physics must produce unmonitored rollovers, or the campaign
/// measures nothing. Neither sound mode may roll sideways — the rollover the
/// paper is about and the one the index predicts — nor roll more often than
/// no monitor at all.
///
/// Why not zero of every kind here: at μ = 3 the rigid capsule tyres make
/// the chassis judder in skid spins (f_z 3–28 m/s² p5–p95 on flat ground,
/// where a real Husky's IMU never shows a band above 3.5 m/s² on five
/// terrains, `shared/data/borealtc-asphalt/ride-statistics.csv`). One
/// 3–5 g jolt can pitch a vehicle spinning in place over an axle within a
/// tick, which no quasi-static check can foresee; which trial it hits moves
/// with any change to the trajectory (issue 9). The zero for every kind of
/// rollover is asserted on the field campaign's slice at real grips.
#[test]
fn small_campaign_unmonitored_rolls_and_the_monitored_vehicle_never_rolls_sideways() {
    let s = small_paper(6);
    let sum = off_brake_limit(&s);
    let side = |m: &rollguard_sim::campaign::ModeSummary| m.rollovers - m.pitch_overs;
    assert!(
        side(&sum[0]) >= 1,
        "no unmonitored side rollover: the scenario no longer tests anything"
    );
    assert!(
        sum[1].intervention_fraction > 0.0,
        "the monitor never intervened"
    );
    for m in &sum[1..] {
        assert_eq!(
            side(m),
            0,
            "{} mode let the vehicle roll sideways",
            m.mode.as_str()
        );
        assert!(
            m.rollovers <= sum[0].rollovers,
            "{} mode rolled {} times, more than no monitor ({})",
            m.mode.as_str(),
            m.rollovers,
            sum[0].rollovers
        );
    }
}

/// Issue 9's CI slice of the field campaign (`scenarios/field.toml`, real
/// grips 0.5–1.2, payloads perturbed within their declared uncertainty,
/// sensor noise): the first two trials of each of its seven platforms.
/// Unmonitored, four of the fourteen roll (2026-12-16, and with 8 contact
/// sweeps since 2026-12-17); brake and limit let
/// none roll, of any kind. The full campaign (210 trials) is a documented
/// command (README "Field campaign").
#[test]
fn field_campaign_slice_unmonitored_rolls_and_the_monitor_never_does() {
    field_slice_unmonitored_rolls_and_the_monitor_never_does(None, 0.0);
}

/// The same slice with the attitude from an accelerometer-corrected
/// orientation filter at imu_filter_madgwick's default gain (0.1), which
/// leans into every sustained acceleration, where the shipped scenarios
/// feed the true attitude: monitored none roll (2026-12-17; the full
/// campaigns, brake 0 and limit 0 on field, random-slopes and paper-40deg,
/// are in README "An IMU orientation filter").
#[test]
fn field_slice_with_an_imu_orientation_filter_never_rolls() {
    field_slice_unmonitored_rolls_and_the_monitor_never_does(None, 0.1);
}

/// The same slice on a platform that answers 0.15 s after the monitor's
/// output (a real Husky's typical command-to-wheel delay on the DRIVE logs:
/// README "Calibration") while the monitor is told its default 0.05 s, a
/// case the shipped scenarios (0.02 s) never tried: unmonitored four of the
/// fourteen roll, monitored none (2026-12-17; the full campaign, brake 0 and
/// limit 0 of 210, is in README "Field campaign").
#[test]
fn field_slice_with_a_real_huskys_actuation_latency_the_monitor_was_not_told_never_rolls() {
    field_slice_unmonitored_rolls_and_the_monitor_never_does(Some(0.15), 0.0);
}

/// Paper-40deg (μ 3) with the real Husky's 0.15 s actuation latency, the
/// monitor told its default 0.05 s: the trials where brake or limit rolled
/// before the gyro's pitch rate reached the check and the drive-under-CG
/// speed-up started from the previous output (brake 74 and 79, limit 37;
/// told 0.15 s also brake 70 and 72; README "A platform slower than the
/// monitor is told"). Off rolls 70, 72 and 74.
#[test]
fn paper_slice_with_a_real_huskys_actuation_latency_catches_the_stops_pitch_energy() {
    let mut s = Scenario::parse("paper-40deg.toml", PAPER).unwrap();
    assert_eq!(
        s.trials.len(),
        80,
        "paper-40deg.toml changed; update this slice"
    );
    s.trials.retain(|t| [37, 70, 72, 74, 79].contains(&t.index));
    s.actuation_latency_s = 0.15;
    unmonitored_rolls_and_the_monitor_never_does(&s);
}

/// The field campaign with a fold in each trial's ground (crests and
/// sags of up to 15 deg, 1.5-6 m from the start: `terrain.edge_*`), a case
/// a single tilted plane never shows and the monitor cannot see coming:
/// the trials whose limit-mode run drives over the largest crests (29,
/// 141, 143, 152: 11-15 deg) and two where the unmonitored run rolls after
/// crossing its fold (121, 205). Off rolls; brake and limit never; and the
/// monitored runs do go over the folds (2026-12-18; the full 210-run
/// campaign is in README "Folds in the ground").
#[test]
fn field_slice_over_folds_in_the_ground_never_rolls_monitored() {
    let mut s = field_with_folds("[1.5, 6.0]", 30);
    s.trials
        .retain(|t| [29, 121, 141, 143, 152, 205].contains(&t.index));
    let modes = [
        MonitorChoice::Off,
        MonitorChoice::Brake,
        MonitorChoice::Limit,
    ];
    let r = run_campaign(&s, &modes, 2, &|_, _| {}).unwrap();
    let sum = summarize(&r, &modes);
    print_summary(&sum);
    for run in &r.runs {
        println!(
            "trial {} {}: past the fold {:.1} s, rolled {}, max tilt {:.1} deg",
            run.trial,
            run.mode.as_str(),
            run.result.past_edge_s,
            run.result.rolled,
            run.result.max_tilt_deg
        );
    }
    only_unmonitored_rolls(&sum);
    let crossed = r
        .runs
        .iter()
        .filter(|x| x.mode == MonitorChoice::Limit && x.result.past_edge_s > 1.0)
        .count();
    assert!(
        crossed >= 3,
        "limit mode went over only {crossed} folds: the slice no longer tests them"
    );
}

/// Regression (the fold campaign at 910 runs: `trials = 130` per platform,
/// folds 1.2-3 m out, 2026-12-18): limit mode braked tall-payload Huskies
/// in a straight line where no stop passed (a UR5e reaching forward, front
/// tip 14.6 deg, over a 13 deg crest; a mast on 22 deg), holding the nose
/// down the slope until it pitched over; the unmonitored runs of 376 and
/// 411 turned across and stayed upright. The stop now keeps the command's
/// turn where the headings it sweeps lower the worst static index
/// (`Reason::SteeredStop`). Judged at one heading half a second on, a
/// 2 rad/s turn of a mast Husky on 24.7 deg looked lower and carried it
/// over its side (592). 277, 328 and 592 roll unmonitored; brake and limit
/// must not roll any, and limit must have steered.
#[test]
fn near_folds_a_stop_that_keeps_the_commands_turn_off_the_fall_line_never_rolls() {
    let mut s = field_with_folds("[1.2, 3.0]", 130);
    s.trials
        .retain(|t| [277, 328, 376, 411, 592].contains(&t.index));
    let sum = off_brake_limit(&s);
    only_unmonitored_rolls(&sum);
    let steered = rollguard_core::Reason::SteeredStop.kind_index();
    let limit = sum.iter().find(|m| m.mode == MonitorChoice::Limit).unwrap();
    assert!(
        limit.intervening_by_reason[steered] > 0,
        "limit mode never kept the turn: the slice no longer tests the steered stop"
    );
}

/// `s` run off, brake and limit: off rolls at least once (else the slice
/// tests nothing), brake and limit never.
fn unmonitored_rolls_and_the_monitor_never_does(s: &Scenario) {
    only_unmonitored_rolls(&off_brake_limit(s));
}

/// Off (first) rolls at least once, every monitored mode never.
fn only_unmonitored_rolls(sum: &[rollguard_sim::campaign::ModeSummary]) {
    assert!(
        sum.first().is_some_and(|off| off.rollovers >= 1),
        "no unmonitored rollover: the slice no longer tests anything"
    );
    for m in sum.iter().skip(1) {
        assert_eq!(
            m.rollovers,
            0,
            "{} mode let the vehicle roll",
            m.mode.as_str()
        );
    }
}

/// Two trials per platform of the field campaign, optionally with the
/// actuation latency replaced (s), with the IMU orientation filter's gain
/// (1/s, 0 = the true attitude), run off, brake and limit.
fn field_slice_unmonitored_rolls_and_the_monitor_never_does(
    actuation_latency_s: Option<f64>,
    attitude_filter_gain: f64,
) {
    let mut s =
        Scenario::parse("field.toml", include_str!("../../../scenarios/field.toml")).unwrap();
    let per_platform = 30;
    assert_eq!(
        s.trials.len(),
        7 * per_platform,
        "field.toml changed; update this slice"
    );
    s.trials.retain(|t| t.index % per_platform < 2);
    if let Some(l) = actuation_latency_s {
        assert!(
            l > s.monitor.latency_s + 0.05,
            "the latency must exceed what the monitor is told"
        );
        s.actuation_latency_s = l;
    }
    s.sensors.attitude_filter_gain = attitude_filter_gain;
    unmonitored_rolls_and_the_monitor_never_does(&s);
}

#[test]
fn same_scenario_and_seed_give_bit_identical_results() {
    let s = small_paper(2);
    let modes = [MonitorChoice::Off, MonitorChoice::Brake];
    let a = run_campaign(&s, &modes, 1, &|_, _| {}).unwrap();
    let b = run_campaign(&s, &modes, 2, &|_, _| {}).unwrap();
    for (x, y) in a.runs.iter().zip(&b.runs) {
        assert_eq!((x.trial, x.mode), (y.trial, y.mode));
        let (mut rx, mut ry) = (x.result.clone(), y.result.clone());
        rx.wall_s = 0.0;
        ry.wall_s = 0.0;
        assert_eq!(
            rx, ry,
            "trial {} {:?} differs between runs",
            x.trial, x.mode
        );
    }
    // The trace of one trial, bit for bit.
    let t = &s.trials[0];
    let p = run_trial(&spec_for(&s, t, MonitorChoice::Brake, true)).unwrap();
    let q = run_trial(&spec_for(&s, t, MonitorChoice::Brake, true)).unwrap();
    assert_eq!(p.trace.len(), q.trace.len());
    for (u, v) in p.trace.iter().zip(&q.trace) {
        assert_eq!(
            (u.x_m.to_bits(), u.y_m.to_bits(), u.tilt_deg.to_bits()),
            (v.x_m.to_bits(), v.y_m.to_bits(), v.tilt_deg.to_bits())
        );
    }
}

/// Golden: the first trial's outcome, pinned. If a deliberate change to the
/// physics or the monitor moves it, rerun with ROLLGUARD_PRINT_GOLDEN=1,
/// check the new numbers make sense, and update them here.
#[test]
fn determinism_golden_of_the_first_paper_trial() {
    let s = small_paper(1);
    let r = run_trial(&spec_for(&s, &s.trials[0], MonitorChoice::Off, false)).unwrap();
    let got = (
        r.rolled,
        format!("{:.6}", r.distance_m),
        format!("{:.6}", r.max_tilt_deg),
        r.physics_steps,
    );
    if std::env::var_os("ROLLGUARD_PRINT_GOLDEN").is_some() {
        println!("golden: {got:?}");
    }
    let want = GOLDEN;
    assert_eq!((got.0, got.1.as_str(), got.2.as_str(), got.3), want);
}

const GOLDEN: (bool, &str, &str, u64) = (true, "4.987073", "76.557251", 8081);

#[test]
fn recorded_bag_reads_back_with_every_topic() {
    let s = small_paper(1);
    let spec = spec_for(&s, &s.trials[0], MonitorChoice::Brake, true);
    let r = run_trial(&spec).unwrap();
    let dir = std::env::temp_dir().join(format!("rollguard-bag-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("trial.mcap");
    let made = rollguard_sim::record::metadata(&spec, &s.trials[0].platform_name, &s.name, 0);
    let n = rollguard_sim::record::write_bag(&path, &r, &made).unwrap();
    // How it was made reads back: the monitor's platform and settings,
    // value for value (issue 16.4: replay uses them).
    let contents = rollguard_bag::read_bag_contents(&path).unwrap();
    let (name, m) = &contents.metadata[0];
    assert_eq!(name, rollguard_sim::record::METADATA_NAME);
    assert_eq!(m["monitor"], "brake");
    let platform = rollguard_config::parse_platform("bag", &m["platform_toml"]).unwrap();
    assert_eq!(platform.platform, spec.monitor_platform);
    let settings = rollguard_config::parse_settings("bag", &m["monitor_toml"]).unwrap();
    assert_eq!(Some(settings), spec.effective_settings());
    let bytes = std::fs::read(&path).unwrap();
    let mut counts = std::collections::BTreeMap::new();
    let mut first_cmd = None;
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        *counts.entry(m.channel.topic.clone()).or_insert(0usize) += 1;
        assert_eq!(m.channel.message_encoding, "cdr");
        if m.channel.topic == "/cmd_vel_in" && first_cmd.is_none() {
            first_cmd = Some(rollguard_bag::msgs::decode_twist_stamped(&m.data).unwrap());
        }
    }
    std::fs::remove_dir_all(&dir).ok();
    assert_eq!(counts.values().sum::<usize>(), n);
    for t in rollguard_sim::record::TOPICS {
        assert_eq!(counts.get(t).copied(), Some(r.trace.len()), "{t}");
    }
    let (_, frame, v, w) = first_cmd.unwrap();
    assert_eq!((frame.as_str(), v, w), ("base_link", 1.0, 2.0));
}

/// Issue 16.6: with `campaign --trials 2`, runs.csv's trial 14 was the full
/// scenario's trial 70, so `sim --trial 14` ran another trial. A kept trial
/// keeps its index, and a campaign's runs carry it.
#[test]
fn a_trial_keeps_its_identity_when_only_some_trials_run() {
    let full = Scenario::parse("paper", PAPER).unwrap();
    let mut some = full.clone();
    some.limit_trials(2);
    assert_eq!(some.trials.len(), 16);
    for t in &some.trials {
        let same = full.trial_by_index(t.index).unwrap();
        assert_eq!(
            (t.physics.slope_rad, t.start_yaw_rad, t.physics.friction),
            (
                same.physics.slope_rad,
                same.start_yaw_rad,
                same.physics.friction
            )
        );
    }
    // Trials 0, 1, 10, 11, …: the first two of each command's ten.
    assert_eq!(some.trials[2].index, 10);
    assert!(some.trial_by_index(2).is_none());
    some.trials.retain(|t| t.index == 70 || t.index == 71);
    let r = run_campaign(&some, &[MonitorChoice::Off], 2, &|_, _| {}).unwrap();
    let ids: Vec<usize> = r.runs.iter().map(|r| r.trial).collect();
    assert_eq!(ids, [70, 71]);
}

/// Issue 14: the baselines run in the loop as written. On the paper's 40 deg
/// slope at (1 m/s, 2 rad/s): ArduPilot's 0.6 g cap is 5.88 rad/s below
/// 1 m/s, so it acts only once the chassis tumbles (measured: 2 % of
/// ticks, all after the unmonitored run's chassis passed 30 deg); the 10 deg
/// tilt stop never lets the vehicle move. The gravity-only force-angle
/// measure (static tip 48.9 deg on the Husky's weak side) acts only when
/// the sensed attitude, the plane plus the chassis rocking up to 17 deg on
/// its tyres, passes the static tip: then its scale is 0, a hard stop, too
/// late to count on. Measured with 8 contact sweeps: set down with the
/// 2 mm drop (before 2026-12-17, late) the unmonitored run rolled at 9.1 s
/// and fasm's stops kept it upright, rocking to 16.5 deg; tilted up onto
/// the slope (the default since) the unmonitored run rolls at 3.6 s and
/// fasm's first stop, at 2.3 s with the chassis rocked 9.7 deg off the
/// plane, does not save it (rolled at 3.7 s). With one sweep neither rolled.
#[test]
fn the_baselines_run_in_the_loop_as_their_policies_say() {
    let s = small_paper(1);
    let run = |m| run_trial(&spec_for(&s, &s.trials[0], m, m == MonitorChoice::Fasm)).unwrap();
    let off = run(MonitorChoice::Off);
    let lat = run(MonitorChoice::LateralAccel);
    // Passive while the chassis is upright: its first change of the command
    // comes only as the unmonitored chassis goes over (within 0.5 s of its
    // rollover), too late to change the outcome.
    let rolled_s = off.roll_time_s.unwrap_or(f64::INFINITY);
    if let Some(first) = lat.onsets.first() {
        assert!(
            first.t_s >= rolled_s - 0.5,
            "lateral-accel acted at {} s, the unmonitored chassis rolled at {rolled_s} s (max tilt {})",
            first.t_s,
            off.max_tilt_deg
        );
    }
    assert_eq!(lat.rolled, off.rolled);
    let tilt = run(MonitorChoice::TiltStop);
    assert!(
        tilt.intervention_fraction > 0.99,
        "{}",
        tilt.intervention_fraction
    );
    assert!(
        !tilt.rolled && tilt.distance_m < 0.05,
        "{}",
        tilt.distance_m
    );
    let fasm = run(MonitorChoice::Fasm);
    assert!(
        fasm.intervention_fraction > 0.0 && fasm.intervention_fraction < tilt.intervention_fraction,
        "{}",
        fasm.intervention_fraction
    );
    // It acts only once the chassis has rocked off the 40 deg plane toward
    // its 48.9 deg static tip: never while it sits on its tyres.
    let first = fasm.onsets.first().map(|o| o.t_s).unwrap_or(f64::INFINITY);
    let rocked_deg = fasm
        .trace
        .iter()
        .filter(|p| p.t_s <= first)
        .map(|p| p.tilt_deg)
        .fold(0.0, f64::max);
    assert!(
        off.rolled && rocked_deg > 8.0 && fasm.max_tilt_deg > 10.0,
        "fasm: first stop at {first} s, rocked {rocked_deg:.1} deg by then, rolled {} max tilt {:.1}; off: rolled {} max tilt {:.1}",
        fasm.rolled,
        fasm.max_tilt_deg,
        off.rolled,
        off.max_tilt_deg
    );
}

/// Issue 9's last monitored rollovers of the field campaign, both a Jackal
/// with a 20 kg top box spinning in place: trial 209 of `field.toml`
/// (12°, μ 1.14, a sweep at 3.3 rad/s; limit mode rolled it) and trial 73
/// of the same file drawn 12 trials per platform (flat, μ 0.88, teleop at
/// −3.8 rad/s; brake mode rolled it where the unmonitored run survived).
/// The yaw-energy margin (`rollguard_core::energy`) holds the spin where its
/// energy cannot lift the worst-case CG over an axle. Four 30-s trials,
/// about 4 s each in release.
#[test]
fn the_monitor_does_not_let_a_spinning_top_box_jackal_roll() {
    const FIELD: &str = include_str!("../../../scenarios/field.toml");
    let full = Scenario::parse("field.toml", FIELD).unwrap();
    let per_12 = FIELD.replace("trials = 30 ", "trials = 12 ");
    assert_ne!(per_12, FIELD, "field.toml changed; update this test");
    let twelve = Scenario::parse("field.toml", &per_12).unwrap();
    for (s, index) in [(&full, 209), (&twelve, 73)] {
        let t = s.trial_by_index(index).unwrap();
        assert_eq!(
            t.platform_name, "jackal-top-box",
            "field.toml changed; update this test"
        );
        for mode in [MonitorChoice::Brake, MonitorChoice::Limit] {
            let r = run_trial(&spec_for(s, t, mode, false)).unwrap();
            println!(
                "trial {index} {}: rolled {}, max tilt {:.1} deg, {:.1} m",
                mode.as_str(),
                r.rolled,
                r.max_tilt_deg,
                r.distance_m
            );
            assert!(!r.rolled, "trial {index} rolled in {} mode", mode.as_str());
        }
    }
}

/// Regression: the paper scenario at four rotations (the paper says two to
/// four; `scenarios/paper-40deg.toml` runs three), trial 75 (1 m/s, 2 rad/s,
/// μ 3.1): the unmonitored Husky survives (max tilt 18.7°), but brake mode
/// cut the turn, the nose swung downhill, a jolt pitched the chassis over
/// its front axle and the crawling stop let it go over (77° at 9.56 s).
/// Driving the wheels under the CG (`Reason::DriveUnderCg`) held it. Two
/// 12.6-s trials, started as they were then (the 2 mm drop). Since the
/// monitors believe their calibrated bounds, brake mode holds this trial
/// still from the start (0.06 m, every tick intervening) and limit drives
/// it 8.5 m: the state this was written for is no longer reached, and what
/// the test still holds is that neither mode rolls it or lets it pitch.
#[test]
fn the_brake_does_not_pitch_a_husky_over_after_cutting_a_turn_on_40_degrees() {
    let four = PAPER.replace("rotations = 3.0 ", "rotations = 4.0 ");
    assert_ne!(four, PAPER, "paper-40deg.toml changed; update this test");
    let mut s = Scenario::parse("paper-40deg", &four).unwrap();
    s.set_down = rollguard_sim::trial::SetDown::Drop;
    let t = s.trial_by_index(75).unwrap();
    for mode in [MonitorChoice::Brake, MonitorChoice::Limit] {
        let r = run_trial(&spec_for(&s, t, mode, false)).unwrap();
        println!(
            "trial 75 {}: rolled {}, max tilt {:.1} deg, {:.2} m, {:.2} s, intervening {:.3}",
            mode.as_str(),
            r.rolled,
            r.max_tilt_deg,
            r.distance_m,
            r.sim_time_s,
            r.intervention_fraction
        );
        assert!(!r.rolled, "trial 75 rolled in {} mode", mode.as_str());
        assert!(
            r.max_tilt_deg < 30.0,
            "trial 75 {}: max tilt {:.1} deg",
            mode.as_str(),
            r.max_tilt_deg
        );
    }
}

/// The 2,100-run field campaign's scenario (`field.toml` with 300 trials
/// per platform, README "The largest campaign so far") cut to trial `index`.
fn field_300_trial(index: usize) -> Scenario {
    let text = include_str!("../../../scenarios/field.toml").replace(
        "trials = 30          # per platform",
        "trials = 300         # per platform",
    );
    let mut s = Scenario::parse("field-300.toml", &text).unwrap();
    assert_eq!(s.trials.len(), 2100, "field.toml changed; update this test");
    s.trials.retain(|t| t.index == index);
    s
}

/// The simulator's start, not the monitor (README "The largest campaign so
/// far"): in the 2,100-run field campaign (`field.toml` with 300 trials per
/// platform) trial 1901, a top-box Jackal at 0.79 of its static limit on
/// 36°, tipped over from the 2 mm drop onto the slope 0.70 s after the
/// settle in every mode, off included. Tilted onto the slope instead, it
/// stands: the unmonitored run is driven over later by its program, and the
/// monitor keeps it upright.
#[test]
fn a_vehicle_tilted_onto_the_slope_stands_where_the_drop_tips_it() {
    use rollguard_sim::trial::SetDown;
    let mut s = field_300_trial(1901);
    assert_eq!(s.trials[0].platform_name, "jackal-top-box");
    let run = |s: &Scenario, mode| run_trial(&spec_for(s, &s.trials[0], mode, false)).unwrap();
    assert_eq!(s.set_down, SetDown::TiltUp, "the default");
    s.set_down = SetDown::Drop;
    let dropped = run(&s, MonitorChoice::Off);
    assert!(
        dropped.rolled && dropped.roll_time_s.is_some_and(|t| t < 1.0),
        "{dropped:?}"
    );
    s.set_down = SetDown::TiltUp;
    let off = run(&s, MonitorChoice::Off);
    assert!(off.roll_time_s.is_some_and(|t| t > 1.5), "{off:?}");
    let limit = run(&s, MonitorChoice::Limit);
    assert!(!limit.rolled && limit.max_tilt_deg < 2.0, "{limit:?}");
}

/// Regression (README "The largest campaign so far", the tilted rerun at
/// 088a3bc): field-300 trial 2081, a top-box Jackal standing on 22.9°,
/// 20.8° off the fall line, asked for 1.16 m/s; the unmonitored run rolls
/// at 0.88 s. The limit monitor, whose worst-case CG reads the front past
/// ρ_max standing, sped the vehicle up on +0.02 m/s of odometry noise
/// (0.13, 0.24 m/s), then stopped it at the Jackal's 20 m/s² and pitched it
/// over its front at 1.56 s. A speed-up now needs the chassis' pitch rate
/// to be what loads the end past the limit, never the slope alone: the
/// vehicle is held, in both modes.
#[test]
fn a_vehicle_standing_past_its_believed_limit_is_held_not_sped_up_on_odometry_noise() {
    let s = field_300_trial(2081);
    assert_eq!(s.trials[0].platform_name, "jackal-top-box");
    let run = |mode| run_trial(&spec_for(&s, &s.trials[0], mode, false)).unwrap();
    let off = run(MonitorChoice::Off);
    assert!(off.roll_time_s.is_some_and(|t| t < 1.5), "{off:?}");
    for mode in [MonitorChoice::Brake, MonitorChoice::Limit] {
        let r = run(mode);
        assert!(!r.rolled && r.max_tilt_deg < 2.0, "{mode:?}: {r:?}");
    }
}

/// Issue 13: every shard expanded the whole plan (1.46 kB a trial: 25 MB
/// per shard of the 10,010-trial field campaign, 150 MB at the 100,000
/// trials a scenario may have), so a shard's memory grew with the
/// campaign. A shard now draws the plan keeping only its own trials: they
/// must be exactly the whole plan's, its work items must name the same
/// (mode, trial) as the whole list's, and the plan hash it records must be
/// the whole plan's, which merge recomputes.
#[test]
fn a_shard_holds_only_its_own_trials_and_the_whole_plans_identity() {
    use rollguard_sim::campaign::work_items;
    use rollguard_sim::shard::{plan_hash, RunOptions, ShardPlan, ShardSpec};
    let field = include_str!("../../../scenarios/field.toml");
    let modes = vec![
        MonitorChoice::Off,
        MonitorChoice::Brake,
        MonitorChoice::Limit,
    ];
    for (text, limit, n) in [(PAPER, Some(2), 5), (field, None, 7), (field, Some(3), 4)] {
        let options = RunOptions {
            modes: modes.clone(),
            trials_limit: limit,
            counterfactual: true,
            horizon_s: Some(2.0),
        };
        let mut whole = Scenario::parse("s.toml", text).unwrap();
        if let Some(k) = limit {
            whole.limit_trials(k);
        }
        options.apply(&mut whole);
        let all = work_items(&whole, &modes);
        let mut drawn = vec![0; whole.trials.len()];
        for k in 1..=n {
            let spec = ShardSpec { k, n };
            let plan = ShardPlan::expand("s.toml", text, &options, spec).unwrap();
            assert_eq!(plan.plan_hash, plan_hash(&whole), "shard {k}/{n}");
            assert_eq!(plan.total_items(), all.len());
            assert!(
                plan.scenario.trials.len() < whole.trials.len(),
                "shard {k}/{n} holds {} of {} trials",
                plan.scenario.trials.len(),
                whole.trials.len()
            );
            for item in spec.items(all.len()) {
                let (mode, t) = all[item];
                let (m, kept) = plan.work(item).unwrap();
                assert_eq!(m, mode, "item {item}");
                let ours = &plan.scenario.trials[kept];
                assert_eq!(format!("{ours:?}"), format!("{:?}", whole.trials[t]));
                drawn[t] += 1;
            }
            // Nothing it does not run.
            assert!(plan.scenario.trials.iter().all(|t| (0..all.len())
                .filter(|&i| spec.holds(i))
                .any(|i| whole.trials[all[i].1].index == t.index)));
            assert!(plan.scenario.score_interventions);
            assert_eq!(plan.scenario.counterfactual.horizon_s, 2.0);
        }
        assert!(drawn.iter().all(|&d| d == modes.len()), "{drawn:?}");
    }
}

/// `[faults]` draws from a random stream of its own: a scenario with
/// outages has exactly the trials it has without them, each with an outage
/// in the ranges given, so a comparison with and without is paired.
#[test]
fn sensor_outages_leave_every_other_draw_of_every_trial_as_it_was() {
    let field = include_str!("../../../scenarios/field.toml");
    let plain = Scenario::parse("field.toml", field).unwrap();
    let with = Scenario::parse(
        "field.toml",
        &format!(
            "{field}\n[faults]\noutage_start_s = [1.0, 25.0]\noutage_duration_s = [0.3, 5.0]\n\
             outage_inputs = [\"odometry\", \"imu\", \"both\"]\n"
        ),
    )
    .unwrap();
    assert_eq!(plain.trials.len(), with.trials.len());
    let mut seen = std::collections::BTreeSet::new();
    for (a, b) in plain.trials.iter().zip(&with.trials) {
        let o = b.outage.unwrap();
        assert!((1.0..=25.0).contains(&o.start_s) && (0.3..=5.0).contains(&o.duration_s));
        assert_eq!(o.stale_after_s, 0.25, "the node's timeout");
        seen.insert(o.inputs.as_str());
        let mut b = b.clone();
        b.outage = None;
        assert_eq!(format!("{a:?}"), format!("{b:?}"));
    }
    assert_eq!(seen.len(), 3, "every kind drawn: {seen:?}");
}

/// Hardening (2026-12-18): no campaign ever fed the monitor through a
/// sensor outage, so its fail-safe (the controlled stop the node takes once
/// the odometry or the IMU is older than its 0.25 s timeout) never ran on
/// a slope, mid-turn, under a tall payload. The field slice with one outage
/// per trial (odometry, IMU or both, 0.5–4 s, starting 1–20 s in): the
/// fail-safe must act in every monitored run the outage reached, and no
/// monitored run may roll (off, which no outage reaches, still rolls).
#[test]
fn field_slice_through_sensor_outages_fails_safe_and_never_rolls() {
    let text = format!(
        "{}\n[faults]\noutage_start_s = [1.0, 20.0]\noutage_duration_s = [0.5, 4.0]\n\
         outage_inputs = [\"odometry\", \"imu\", \"both\"]\n",
        include_str!("../../../scenarios/field.toml")
    );
    let mut s = Scenario::parse("field.toml", &text).unwrap();
    s.trials.retain(|t| t.index % 30 < 2);
    assert_eq!(s.trials.len(), 14, "field.toml changed; update this slice");
    let off = run_campaign(&s, &[MonitorChoice::Off], 2, &|_, _| {}).unwrap();
    assert!(
        off.runs.iter().any(|r| r.result.rolled),
        "no unmonitored rollover: the slice no longer tests anything"
    );
    let specs: Vec<_> = s
        .trials
        .iter()
        .flat_map(|t| {
            [MonitorChoice::Brake, MonitorChoice::Limit].map(|m| (t, m, spec_for(&s, t, m, true)))
        })
        .collect();
    let (a, b) = specs.split_at(specs.len() / 2);
    let runs: Vec<_> = std::thread::scope(|sc| {
        let h: Vec<_> = [a, b]
            .into_iter()
            .map(|part| {
                sc.spawn(move || {
                    part.iter()
                        .map(|(t, m, spec)| (*t, *m, run_trial(spec).unwrap()))
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        h.into_iter().flat_map(|h| h.join().unwrap()).collect()
    });
    let mut reached = 0;
    for (t, mode, r) in &runs {
        let o = t.outage.unwrap();
        let failed_safe = r.trace.iter().any(|p| {
            p.decision
                .is_some_and(|d| matches!(d.reason, rollguard_core::Reason::StaleState { .. }))
        });
        println!(
            "trial {} {} {}: outage of the {} at {:.1} s for {:.1} s, failed safe {failed_safe}, rolled {}, max tilt {:.1} deg",
            t.index,
            t.platform_name,
            mode.as_str(),
            o.inputs.as_str(),
            o.start_s,
            o.duration_s,
            r.rolled,
            r.max_tilt_deg
        );
        assert!(
            !r.rolled,
            "trial {} rolled in {} mode",
            t.index,
            mode.as_str()
        );
        // Reached: past the timeout before the outage or the run ended.
        if o.start_s + o.stale_after_s + 0.1 < r.sim_time_s.min(o.start_s + o.duration_s) {
            reached += 1;
            assert!(
                failed_safe,
                "trial {} {}: the outage never made it fail safe",
                t.index,
                mode.as_str()
            );
        }
    }
    assert!(reached >= 20, "only {reached} of 28 runs met their outage");
}
