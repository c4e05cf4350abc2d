//! Scenario tests of `Monitor::step`: fail-safe inputs, holds, paper mode.

use rollguard_core::{
    presets, Action, Attitude, Class, Field, MeasuredState, Mode, Monitor, Reason, Settings, Twist,
};

fn state(slope_deg: f64, heading_deg: f64, v: f64, w: f64, stamp_s: f64) -> MeasuredState {
    MeasuredState {
        twist: Twist::new(v, w),
        attitude: Attitude::new(slope_deg.to_radians(), heading_deg.to_radians()),
        stamp_s,
    }
}

fn jackal(mode: Mode) -> Monitor {
    Monitor::new(
        presets::jackal(),
        Settings {
            mode,
            ..Settings::default()
        },
    )
    .unwrap()
}

/// A brake-mode Jackal whose terrain guarantees friction `mu`.
fn jackal_on_grip(mu: f64) -> Monitor {
    Monitor::new(
        presets::jackal(),
        Settings {
            mode: Mode::Brake,
            terrain_friction: mu,
            ..Settings::default()
        },
    )
    .unwrap()
}

/// The aggressive Jackal case of the crate docs: critical, the command fails.
fn risky(t: f64) -> (MeasuredState, Twist) {
    (state(40.0, 90.0, 1.0, 2.5, t), Twist::new(1.0, 3.6))
}

/// A Jackal facing straight down a 30° slope at 1.9 m/s: braking there at
/// its controller's 20 m/s² pitches it over its front axle, so every stop
/// must be the controlled one. Its end-safe deceleration (aiming at
/// 0.9·ρ_max = 0.72): 0.72·g·cos 30°·(0.131/0.1271) − g·sin 30° = 6.30246 −
/// 4.90333 = 1.39913 m/s², so one 20-ms ramp step is 0.027983 m/s.
fn downhill_jackal(t: f64) -> MeasuredState {
    state(30.0, 0.0, 1.9, 0.0, t)
}
const DOWNHILL_STEP_MPS: f64 = 1.39913 * 0.02;

#[test]
fn a_non_finite_command_is_refused_as_a_stop_request_never_a_hard_stop() {
    for mode in [Mode::Brake, Mode::Limit] {
        let mut m = jackal(mode);
        let d = m.step(0.0, &downhill_jackal(0.0), Twist::new(f64::NAN, 0.0));
        assert_eq!(d.action, Action::Brake);
        assert!(matches!(
            d.reason,
            Reason::CommandRefused {
                field: Field::CommandSpeed,
                value
            } if value.is_nan()
        ));
        assert!(d.reason.to_string().contains("command.v_mps"));
        assert!(
            (d.output.v_mps - (1.9 - DOWNHILL_STEP_MPS)).abs() < 1e-5,
            "{mode:?}: {:?}",
            d.output
        );
        assert_eq!(d.output.w_radps, 0.0);
    }
}

#[test]
fn a_command_a_hair_over_the_limit_is_saturated_not_braked() {
    // Issue 10: `assess --platform jackal --slope-deg 30 --heading-deg 0
    // --v 1.9 --w 0 --cmd-v 2.001` gave the hard (0, 0) stop, which rolls a
    // Jackal there more often than no monitor does.
    for mode in [Mode::Brake, Mode::Limit] {
        let at_limit = jackal(mode).step(0.0, &downhill_jackal(0.0), Twist::new(2.0, 0.0));
        let d = jackal(mode).step(0.0, &downhill_jackal(0.0), Twist::new(2.001, 0.0));
        assert_eq!(d.output, at_limit.output, "{mode:?}");
        assert_eq!((d.class, d.action), (at_limit.class, Action::Limit));
        assert_eq!(
            d.reason,
            Reason::CommandSaturated {
                field: Field::CommandSpeed,
                value: 2.001,
                limit: 2.0
            }
        );
        assert!(d.output.v_mps > 1.8, "{:?}", d.output);
    }
    // A turn rate beyond the limit on flat ground: saturated to 4 rad/s.
    let d = jackal(Mode::Limit).step(0.0, &state(0.0, 0.0, 0.0, 0.0, 0.0), Twist::new(0.0, -4.5));
    assert_eq!(d.output, Twist::new(0.0, -4.0));
    assert_eq!(d.reason.code(), "command_saturated");
    // Beyond ten times the limit it is no command at all: a stop request.
    let d = jackal(Mode::Limit).step(0.0, &state(0.0, 0.0, 0.0, 0.0, 0.0), Twist::new(0.0, 41.0));
    assert_eq!((d.action, d.output), (Action::Brake, Twist::ZERO));
    assert_eq!(d.reason.code(), "command_refused");
}

#[test]
fn the_fail_safe_is_the_controlled_stop_from_the_best_speed_estimate() {
    let mut m = jackal(Mode::Brake);
    let d = m.step(0.0, &downhill_jackal(0.0), Twist::new(1.9, 0.0));
    assert_eq!((d.action, d.output), (Action::Pass, Twist::new(1.9, 0.0)));
    // Odometry five times the limit is a sensor fault: the stop ramps from
    // the previous output at the last scene's rate.
    let bad = state(30.0, 0.0, 10.0, 0.0, 0.02);
    let d = m.step(0.02, &bad, Twist::new(1.9, 0.0));
    assert_eq!(
        (d.class, d.action, d.reason.code()),
        (Class::Unknown, Action::Brake, "out_of_range_input")
    );
    assert!(
        (d.output.v_mps - (1.9 - DOWNHILL_STEP_MPS)).abs() < 1e-5,
        "{:?}",
        d.output
    );
    // A lost attitude: the same, from the usable measured speed.
    let lost = MeasuredState {
        attitude: Attitude::new(f64::NAN, 0.0),
        ..state(30.0, 0.0, 1.85, 0.0, 0.04)
    };
    let d = m.step(0.04, &lost, Twist::new(1.9, 0.0));
    assert_eq!(d.reason, Reason::NonFinite(Field::Slope));
    assert!(
        (d.output.v_mps - (1.85 - DOWNHILL_STEP_MPS)).abs() < 1e-5,
        "{:?}",
        d.output
    );
    // Stale state, several ticks: a monotone ramp, never a step to zero.
    let mut last = d.output.v_mps;
    for k in 3..10 {
        let t = 0.02 * k as f64;
        let d = m.step(t, &downhill_jackal(-1.0), Twist::new(1.9, 0.0));
        assert_eq!(d.reason.code(), "stale_state");
        assert!(d.output.v_mps < last && last - d.output.v_mps < DOWNHILL_STEP_MPS + 1e-6);
        last = d.output.v_mps;
    }
    // Before any scene was seen the flat-ground rate applies (the Jackal's
    // 0.72·g·0.131/0.1271 = 7.27753 m/s² rear... front alike on the level).
    let mut fresh = jackal(Mode::Brake);
    let d = fresh.step(
        0.0,
        &MeasuredState {
            stamp_s: f64::NAN,
            ..downhill_jackal(0.0)
        },
        Twist::ZERO,
    );
    assert!(
        (d.output.v_mps - (1.9 - 7.27753 * 0.02)).abs() < 1e-4,
        "{:?}",
        d.output
    );
}

#[test]
fn odometry_noise_never_makes_the_output_outrun_or_reverse_the_command() {
    // Issue 16: a stop ramped from a noisy measurement output −0.197 m/s to
    // a robot commanded +1.0, and 0.70 against a command of 0.50.
    let mut m = jackal(Mode::Brake);
    let d = m.step(0.0, &state(30.0, 0.0, 0.5, 0.0, 0.0), Twist::new(0.5, 0.0));
    assert_eq!(d.output, Twist::new(0.5, 0.0));
    for (k, noisy_v) in [0.9, -0.3, 0.7, 1.2, -0.5].into_iter().enumerate() {
        let t = 0.02 * (k + 1) as f64;
        let prev = m.step(t, &state(30.0, 0.0, noisy_v, 0.0, t), Twist::new(0.5, 0.0));
        assert!(
            prev.output.v_mps >= 0.0 && prev.output.v_mps <= 0.5 + 1e-12,
            "measured {noisy_v}: {:?}",
            prev
        );
    }
}

#[test]
fn an_implausible_specific_force_is_rejected_and_does_not_poison_the_observer() {
    // Issue 10: one a_y = 1e270 sample was accepted and braked the robot
    // for the rest of a 35.7-s bag through the observer's filter.
    let mut m = husky_observer(0.3);
    let s = state(0.0, 0.0, 0.5, 0.0, 0.0);
    assert_eq!(m.observe_specific_force(0.0, [0.0, 0.0, 9.8]), Ok(()));
    assert_eq!(m.step(0.0, &s, Twist::new(0.5, 0.0)).action, Action::Pass);
    let r = m.observe_specific_force(0.01, [0.0, 1e270, 9.8]);
    assert!(
        matches!(
            r,
            Err(Reason::OutOfRange {
                field: Field::SpecificForce,
                ..
            })
        ),
        "{r:?}"
    );
    let d = m.step(
        0.02,
        &MeasuredState { stamp_s: 0.02, ..s },
        Twist::new(0.5, 0.0),
    );
    assert_eq!(
        (d.class, d.reason.code()),
        (Class::Unknown, "out_of_range_input")
    );
    // The next plausible sample recovers, and the filter never saw 1e270.
    assert_eq!(m.observe_specific_force(0.03, [0.0, 0.0, 9.8]), Ok(()));
    let d = m.step(
        0.5,
        &MeasuredState { stamp_s: 0.5, ..s },
        Twist::new(0.5, 0.0),
    );
    assert!(d.index_now < 0.01, "{d:?}");
    assert_ne!(d.class, Class::Unknown);
}

#[test]
fn stale_state_fails_safe_and_zero_disables_the_check() {
    let mut m = jackal(Mode::Brake);
    let d = m.step(1.0, &state(0.0, 0.0, 0.5, 0.0, 0.5), Twist::new(0.5, 0.0));
    assert!(matches!(d.reason, Reason::StaleState { age_s } if (age_s - 0.5).abs() < 1e-12));
    assert_eq!(d.action, Action::Brake);
    let mut m = Monitor::new(
        presets::jackal(),
        Settings {
            max_state_age_s: 0.0,
            ..Settings::default()
        },
    )
    .unwrap();
    let d = m.step(1.0, &state(0.0, 0.0, 0.5, 0.0, 0.5), Twist::new(0.5, 0.0));
    assert_eq!(d.action, Action::Pass);
}

#[test]
fn clock_going_backwards_fails_safe_once() {
    let mut m = jackal(Mode::Brake);
    let s = state(0.0, 0.0, 0.0, 0.0, 5.0);
    assert_eq!(m.step(5.0, &s, Twist::ZERO).action, Action::Pass);
    let back = MeasuredState { stamp_s: 4.0, ..s };
    assert_eq!(
        m.step(4.0, &back, Twist::ZERO).reason,
        Reason::ClockWentBackwards
    );
}

#[test]
fn measured_tilt_beyond_vertical_is_out_of_range() {
    let mut m = jackal(Mode::Brake);
    let d = m.step(0.0, &state(95.0, 0.0, 0.0, 0.0, 0.0), Twist::ZERO);
    assert!(matches!(
        d.reason,
        Reason::OutOfRange {
            field: Field::Slope,
            ..
        }
    ));
}

#[test]
fn slope_steeper_than_friction_allows_is_unsafe() {
    // tan 46° > μ = 1: braking cannot be guaranteed to stop. (Across the
    // slope: facing downhill 46° is also past the Jackal's 45.9° pitch-over
    // angle.)
    let mut m = jackal(Mode::Brake);
    let d = m.step(0.0, &state(46.0, 90.0, 0.3, 0.0, 0.0), Twist::new(0.3, 0.0));
    assert_eq!(
        (d.class, d.action, d.reason),
        (Class::Unsafe, Action::Brake, Reason::CannotStopOnSlope)
    );
    // With a grippier terrain guarantee it is fine.
    let mut m = jackal_on_grip(1.5);
    let d = m.step(0.0, &state(46.0, 90.0, 0.3, 0.0, 0.0), Twist::new(0.3, 0.0));
    assert_eq!(d.action, Action::Pass, "{d:?}");
}

#[test]
fn facing_downhill_past_the_pitch_over_angle_is_unsafe_on_any_grip() {
    // The Jackal pitches over its front axle at atan(0.131/0.1271) = 45.9°.
    let mut m = jackal_on_grip(1.5);
    let d = m.step(0.0, &state(46.0, 0.0, 0.0, 0.0, 0.0), Twist::ZERO);
    assert_eq!(
        (d.class, d.peak_side),
        (Class::Unsafe, rollguard_core::Side::Front)
    );
}

#[test]
fn speed_steps_are_limited_to_the_end_safe_acceleration() {
    // Jackal on flat ground, at rest, asked for 2 m/s at once. Its own
    // controller would accelerate at 20 m/s²: ρ_rear = 0.1271·20/(0.131
    // ·9.80665) = 1.98, a wheelie. The ramp aims at 0.9·ρ_max = 0.72:
    // 0.72·9.80665·0.131/0.1271 = 7.2774 m/s², 0.145548 m/s per 20-ms period.
    let mut m = jackal(Mode::Brake);
    let d = m.step(0.0, &state(0.0, 0.0, 0.0, 0.0, 0.0), Twist::new(2.0, 0.0));
    assert_eq!(
        (d.action, d.reason),
        (Action::Limit, Reason::AccelerationLimited)
    );
    assert!((d.output.v_mps - 0.145548).abs() < 1e-5, "{:?}", d.output);
    // Facing downhill on 30° and braking from 1 m/s the stop ramps at
    // 0.72·9.80665·0.866025·0.131/0.1271 − 9.80665·0.5 = 1.39912 m/s², not
    // the platform's 20 (nor its 3.0 guaranteed brake): 1 − 0.0279824 m/s
    // after one period.
    let mut m = jackal_on_grip(1.5);
    let s = state(30.0, 0.0, 1.0, 0.0, 0.0);
    let stop = m.controlled_stop(0.0, &s);
    assert!((stop.v_mps - (1.0 - 0.0279824)).abs() < 1e-6, "{stop:?}");
    assert_eq!(stop.w_radps, 0.0);
    let d = m.step(0.0, &s, Twist::ZERO);
    assert_eq!(d.output.v_mps, stop.v_mps);
}

#[test]
fn brake_release_is_held_so_interventions_do_not_flap() {
    let mut m = jackal(Mode::Brake);
    let (s, cmd) = risky(0.0);
    let d = m.step(0.0, &s, cmd);
    assert_eq!(
        (d.action, d.reason),
        (Action::Brake, Reason::CommandUnrecoverable)
    );
    // A harmless command right after: still braking (hold 0.3 s) ...
    let calm = state(0.0, 0.0, 0.0, 0.0, 0.1);
    let d = m.step(0.1, &calm, Twist::new(0.2, 0.0));
    assert_eq!((d.action, d.reason), (Action::Brake, Reason::ReleaseHold));
    // ... and released once it has passed for the hold time (0.1 m/s is
    // within one period's end-safe speed step).
    let later = MeasuredState {
        stamp_s: 0.31,
        ..calm
    };
    assert_eq!(
        m.step(0.31, &later, Twist::new(0.1, 0.0)).action,
        Action::Pass
    );
}

#[test]
fn limit_blends_the_stop_and_the_command_and_releases_at_the_configured_rate() {
    let mut m = jackal(Mode::Limit);
    let (s, cmd) = risky(0.0);
    let stop = m.controlled_stop(0.0, &s);
    let d = m.step(0.0, &s, cmd);
    assert_eq!(d.action, Action::Limit);
    assert!(
        d.limit_scale > 0.5 && d.limit_scale < 1.0,
        "{}",
        d.limit_scale
    );
    // λ of the way from the controlled stop (no turn, the speed ramped
    // down) to the command.
    assert!((d.output.w_radps - d.limit_scale * 3.6).abs() < 1e-12);
    let v = stop.v_mps + d.limit_scale * (1.0 - stop.v_mps);
    assert!((d.output.v_mps - v).abs() < 1e-12, "{:?} vs {v}", d.output);
    // On flat ground the full command is safe, but λ may only rise 2/s.
    let lam0 = d.limit_scale;
    let flat = state(0.0, 0.0, 0.0, 0.0, 0.0);
    let flat = MeasuredState {
        stamp_s: 0.02,
        ..flat
    };
    let d = m.step(0.02, &flat, Twist::new(1.0, 1.0));
    assert_eq!(d.reason, Reason::ReleaseHold);
    assert!(
        (d.limit_scale - (lam0 + 0.04)).abs() < 1e-12,
        "{} vs {lam0}",
        d.limit_scale
    );
}

#[test]
fn paper_mode_decides_once_per_period_and_holds() {
    // Eq. 7's ÷g hardly ever reaches 1 on the stock platforms, so this uses a
    // Husky with a tall (0.4 m) CG: 2h/T = 1.40, g/(2h/T) = 7.0 m/s² of load;
    // a 42° side slope gives 6.56 m/s² and the turn the rest.
    let mut tall = presets::husky();
    tall.mass.cg_height_m = 0.4;
    let mut m = Monitor::new(tall, Settings::paper()).unwrap();
    let s = state(42.0, 90.0, 0.5, 0.97, 0.0);
    let d = m.step(0.0, &s, Twist::new(0.5, 0.97));
    assert_eq!(d.action, Action::Brake, "{d:?}");
    assert!(matches!(
        d.reason,
        Reason::PaperUnsafe | Reason::PaperCritical
    ));
    let p = d.paper.unwrap();
    assert!(p.ltr_predicted >= 1.0 || p.ltr_critical >= 1.0);
    // Within the 1 s period the brake holds even for a harmless command.
    let calm = state(0.0, 0.0, 0.0, 0.0, 0.5);
    let d = m.step(0.5, &calm, Twist::new(0.1, 0.0));
    assert_eq!((d.action, d.reason), (Action::Brake, Reason::PaperHold));
    // At the next decision instant the harmless command passes.
    let calm = MeasuredState {
        stamp_s: 1.0,
        ..calm
    };
    let d = m.step(1.0, &calm, Twist::new(0.1, 0.0));
    assert_eq!((d.action, d.reason), (Action::Pass, Reason::PaperSafeable));
}

#[test]
fn paper_mode_misses_what_the_sound_check_catches() {
    // The Jackal case that brake mode stops is passed by the published check.
    let (s, cmd) = risky(0.0);
    let mut paper = Monitor::new(presets::jackal(), Settings::paper()).unwrap();
    let p = paper.step(0.0, &s, cmd);
    let b = jackal(Mode::Brake).step(0.0, &s, cmd);
    assert_eq!(b.action, Action::Brake);
    assert_eq!(p.action, Action::Pass, "{:?}", p);
}

fn husky_observer(tau_s: f64) -> Monitor {
    Monitor::new(
        presets::husky(),
        Settings {
            mode: Mode::Brake,
            load_observer_tau_s: tau_s,
            ..Settings::default()
        },
    )
    .unwrap()
}

#[test]
fn measured_load_beyond_the_model_raises_the_index_and_less_load_does_not_lower_it() {
    // Husky across a 30° slope (downhill on the right), 1 m/s, 1 rad/s:
    // modelled a_R = 1 + 9.80665·0.5 = 5.90333 m/s²; index now
    // 0.1888·5.90333/(0.27355·9.80665·0.866025) = 0.47975.
    let s = state(30.0, 90.0, 1.0, 1.0, 0.0);
    let cmd = Twist::new(1.0, 1.0);
    let plain = husky_observer(0.0).step(0.0, &s, cmd);
    assert!(
        (plain.index_now - 0.47975).abs() < 1e-4,
        "{}",
        plain.index_now
    );
    // The IMU reads 3 m/s² more toward the right (f_y, + left = load to
    // the right): 8.90333 m/s², index 0.1888·8.90333/2.32320 = 0.72355.
    let mut m = husky_observer(0.1);
    for k in 0..50 {
        m.observe_specific_force(-1.0 + 0.02 * k as f64, [0.0, 5.90333 + 3.0, 8.5])
            .unwrap();
    }
    let d = m.step(0.0, &s, cmd);
    assert!((d.index_now - 0.72355).abs() < 1e-4, "{}", d.index_now);
    assert!(d.peak_index > plain.peak_index + 0.2);
    // Less load than modelled changes nothing (the bias only adds).
    let mut m = husky_observer(0.1);
    for k in 0..50 {
        m.observe_specific_force(-1.0 + 0.02 * k as f64, [0.0, 5.90333 - 3.0, 8.5])
            .unwrap();
    }
    let d = m.step(0.0, &s, cmd);
    assert_eq!(
        (d.index_now, d.peak_index),
        (plain.index_now, plain.peak_index)
    );
    // Off (τ = 0), samples are ignored.
    let mut m = husky_observer(0.0);
    m.observe_specific_force(-0.5, [0.0, 20.0, 8.5]).unwrap();
    assert_eq!(m.step(0.0, &s, cmd).index_now, plain.index_now);
}

#[test]
fn a_non_finite_specific_force_fails_safe_until_a_finite_one_arrives() {
    let mut m = husky_observer(0.2);
    let s = state(0.0, 0.0, 0.5, 0.0, 0.0);
    assert!(m.observe_specific_force(0.0, [0.0, f64::NAN, 9.8]).is_err());
    let d = m.step(0.0, &s, Twist::new(0.5, 0.0));
    assert_eq!((d.class, d.action), (Class::Unknown, Action::Brake));
    assert_eq!(d.reason, Reason::NonFinite(Field::SpecificForce));
    assert!(d.reason.to_string().contains("imu.specific_force_mps2"));
    m.observe_specific_force(0.01, [0.0, 0.0, 9.8]).unwrap();
    let later = MeasuredState { stamp_s: 0.5, ..s };
    assert_eq!(
        m.step(0.5, &later, Twist::new(0.5, 0.0)).action,
        Action::Pass
    );
}

#[test]
fn limit_mode_holds_a_full_stop_for_the_configured_time_before_releasing() {
    // Regression (random-slopes trial 186, before the tilt-rate load and
    // the yaw-energy margin): a full stop forced by an unsafe state was
    // resumed at once, λ rising 2/s, into the same spin that had bounced a
    // Jackal to the edge; it pitched over. A hold (`limit_stop_hold_s`)
    // fixed it then; with the check as it is now that trial peaks at 2.3°
    // without one, and no campaign rolls (README, "Trade-off curves"), so
    // the default is 0. Set, it still holds the stop that long.
    let mut m = Monitor::new(
        presets::jackal(),
        Settings {
            mode: Mode::Limit,
            limit_stop_hold_s: 0.3,
            ..Settings::default()
        },
    )
    .unwrap();
    let unsafe_state = state(46.0, 0.0, 0.0, 0.0, 0.0);
    let d = m.step(0.0, &unsafe_state, Twist::new(0.1, 0.0));
    assert_eq!((d.class, d.action), (Class::Unsafe, Action::Brake));
    let calm = state(0.0, 0.0, 0.0, 0.0, 0.1);
    let d = m.step(0.1, &calm, Twist::new(0.1, 0.0));
    assert_eq!((d.action, d.reason), (Action::Brake, Reason::ReleaseHold));
    // 0.31 s: the hold is over; λ may rise 2/s from 0 since the last tick.
    let later = MeasuredState {
        stamp_s: 0.31,
        ..calm
    };
    let d = m.step(0.31, &later, Twist::new(0.1, 0.0));
    assert_eq!((d.action, d.reason), (Action::Limit, Reason::ReleaseHold));
    assert!((d.limit_scale - 0.42).abs() < 1e-9, "{}", d.limit_scale);
}

#[test]
fn limit_mode_releases_a_full_stop_at_the_rate_limit_by_default() {
    // The default hold is 0: from the forced stop λ rises at
    // limit_release_per_s (2/s) at once, so 0.1 s later it is 0.2.
    let mut m = jackal(Mode::Limit);
    assert_eq!(m.settings().limit_stop_hold_s, 0.0);
    let d = m.step(0.0, &state(46.0, 0.0, 0.0, 0.0, 0.0), Twist::new(0.1, 0.0));
    assert_eq!((d.class, d.action), (Class::Unsafe, Action::Brake));
    let d = m.step(0.1, &state(0.0, 0.0, 0.0, 0.0, 0.1), Twist::new(0.1, 0.0));
    assert_eq!((d.action, d.reason), (Action::Limit, Reason::ReleaseHold));
    assert!((d.limit_scale - 0.2).abs() < 1e-9, "{}", d.limit_scale);
}

/// The shipped jackal-top-box (platforms/jackal-top-box.toml): the stock
/// Jackal with a 20 kg box, CG 0.1 m above the lid, ±15 % and (5, 3, 8) cm.
fn top_box(mode: Mode) -> Monitor {
    let p = presets::jackal()
        .with_payloads(&[rollguard_core::Payload {
            mass_kg: 20.0,
            cg_m: [0.0, 0.0, 0.3475],
            inertia_kgm2: [0.2, 0.25, 0.3],
            mass_uncertainty_rel: 0.15,
            cg_uncertainty_m: [0.05, 0.03, 0.08],
        }])
        .unwrap();
    Monitor::new(
        p,
        Settings {
            mode,
            ..Settings::default()
        },
    )
    .unwrap()
}

#[test]
fn a_top_box_jackal_may_not_spin_in_place_past_its_yaw_energy_margin() {
    // Issue 9, field trial 73 (12 per platform): on flat ground the teleop
    // holds -3.8 rad/s. 1/2 I w^2 there exceeds the energy that lifts the
    // worst-case CG over an axle (`energy` tests: index > 1). Ticking with
    // the platform tracking each output exactly, limit mode scales the turn
    // and brake mode brakes before it gets there, and never passes a turn
    // whose yaw energy reaches the barrier: 1/2 I w^2 < 5.43 J with I =
    // 0.984 kg m^2 about the centre, |w| < 3.32 rad/s (the tube's w, which
    // the turn-rate error bound widens, so the realised w stays lower). The platform
    // here turns at its turn gain (1.00965) times each output, reached at
    // its 25 rad/s^2 limit (0.5 rad/s per 20-ms tick).
    let gain = 1.5 * 0.37559 / 0.558;
    for mode in [Mode::Limit, Mode::Brake] {
        let mut m = top_box(mode);
        let (mut w, mut intervened) = (0.0f64, false);
        for k in 0..100 {
            let t = 0.02 * f64::from(k);
            let d = m.step(t, &state(0.0, 0.0, 0.0, w, t), Twist::new(0.0, -3.8));
            intervened |= d.action != Action::Pass;
            let target = gain * d.output.w_radps;
            w = target.clamp(w - 0.5, w + 0.5);
            assert!(w <= 0.0 && w > -3.32, "{mode:?} tick {k}: {w} {d:?}");
        }
        assert!(intervened, "{mode:?}");
    }
    // A slow spin passes.
    let mut m = top_box(Mode::Brake);
    let d = m.step(0.0, &state(0.0, 0.0, 0.0, -1.0, 0.0), Twist::new(0.0, -1.0));
    assert_eq!(d.action, Action::Pass, "{d:?}");
}

/// A Husky monitor in `mode` whose terrain guarantees friction `mu`.
fn husky_on_grip(mode: Mode, mu: f64) -> Monitor {
    Monitor::new(
        presets::husky(),
        Settings {
            mode,
            terrain_friction: mu,
            ..Settings::default()
        },
    )
    .unwrap()
}

/// Regression (paper-40deg at four rotations, trial 75, brake mode; the
/// unmonitored run survived): the brake cut a 2 rad/s turn on 40°, the nose
/// swung downhill and a jolt pitched the chassis over its front axle. The
/// IMU then read the chassis pitching on over, where even holding speed
/// loads the front past the limit, and the stop crawled at 0.1·1.5 m/s²
/// while the chassis went on over (77° at 9.56 s). Braking cannot help
/// there; speeding up toward the command can (the wheels run back under
/// the CG): the monitor now outputs that, with its own reason, in brake and
/// limit mode.
#[test]
fn a_husky_pitching_over_its_front_axle_is_driven_under_its_cg_not_braked() {
    for mode in [Mode::Brake, Mode::Limit] {
        // 45° facing downhill holds the front at 0.7375 standing, under
        // ρ_max = 0.8; a 0.8 rad/s pitch rate nose-down takes it past.
        let pitching = |m: &mut Monitor| {
            m.observe_angular_velocity(0.0, [0.0, 0.8, 0.0]).unwrap();
        };
        let mut m = husky_on_grip(mode, 1.5);
        pitching(&mut m);
        let s = state(45.0, 0.0, 0.6, 0.0, 0.0);
        let d = m.step(0.0, &s, Twist::new(1.0, 2.0));
        // One 20-ms step at the 3 m/s² limit (the rear allows more):
        // 0.6 + 0.06, no turn (ramp.rs works the numbers).
        assert_eq!(d.reason, Reason::DriveUnderCg, "{mode:?}: {d:?}");
        assert_eq!(d.action, Action::Brake);
        assert!((d.output.v_mps - 0.66).abs() < 1e-9, "{:?}", d.output);
        assert_eq!(d.output.w_radps, 0.0);
        // Asked to stop, it stops (at the crawl: nothing better is allowed).
        let mut m = husky_on_grip(mode, 1.5);
        pitching(&mut m);
        let d = m.step(0.0, &s, Twist::ZERO);
        assert_ne!(d.reason, Reason::DriveUnderCg);
        assert!(
            d.output.v_mps < 0.6 && d.output.v_mps > 0.0,
            "{:?}",
            d.output
        );
        // Not pitching, the same state needs no recovery: the slope alone
        // is within the limit (the check passes the speed-up as it is, or
        // ramps a stop).
        let mut m = husky_on_grip(mode, 1.5);
        let d = m.step(0.0, &s, Twist::new(1.0, 2.0));
        assert_ne!(d.reason, Reason::DriveUnderCg, "{mode:?}: {d:?}");
    }
}

/// Regression (field-300 trial 2081, limit mode: the monitor rolled a
/// vehicle the unmonitored run also rolled, but by its own doing). A
/// top-box Jackal standing on 22.9°, 20.8° off the fall line: its
/// worst-case CG reads a front index past ρ_max at rest, and odometry read
/// +0.02 m/s of noise. The monitor sped it up toward the autonomy's
/// 1.16 m/s (0.13, then 0.24 m/s), then braked that off at the platform's
/// 20 m/s² and pitched it over its front. Where the slope alone loads an
/// end past the limit no speed keeps it under: standing, the vehicle is
/// held, in both modes.
#[test]
fn a_vehicle_standing_past_its_limit_on_the_slope_alone_is_never_sped_up() {
    for mode in [Mode::Brake, Mode::Limit] {
        let mut m = top_box(mode);
        let at = |v: f64, t: f64| state(22.920702, -20.828953, v, -0.05, t);
        let cmd = Twist::new(1.16, 0.0);
        let mut prev = 0.02;
        for (k, v) in [0.02, 0.03, -0.01, 0.02].into_iter().enumerate() {
            let t = 0.02 * k as f64;
            let d = m.step(t, &at(v, t), cmd);
            assert!(
                d.index_now > 0.8,
                "the premise: past the limit standing {d:?}"
            );
            assert_ne!(d.reason, Reason::DriveUnderCg, "{mode:?} tick {k}: {d:?}");
            assert!(
                d.output.v_mps <= prev && d.output.v_mps >= 0.0,
                "{mode:?} tick {k}: {d:?}"
            );
            prev = d.output.v_mps;
        }
    }
}

/// Regression (field-300 trial 2081 at 088a3bc, the second half): the
/// outputs had risen (0.13, 0.24 m/s from rest) and the next reading,
/// 40 ms old, lagged them at −0.01 m/s. The stop ramped from the reading,
/// clamped into [0, previous output]: (0, 0), which the Jackal's controller
/// brakes at 20 m/s² from the 0.28 m/s it was doing, and it pitched over.
/// The stop now ramps from the fastest the platform can be doing: the
/// reading plus its acceleration limit times the reading's age, clamped as
/// before.
#[test]
fn a_stop_ramps_from_what_the_platform_can_be_doing_not_from_a_lagging_reading() {
    let at = |v: f64, stamp_s: f64| state(30.0, 0.0, v, 0.0, stamp_s);
    let mut m = jackal(Mode::Brake);
    // Doing 1.0 m/s facing down 30°, asked for 1.9: the speed-up is shaped
    // (the rear's end-safe acceleration).
    let first = m.step(0.0, &at(1.0, 0.0), Twist::new(1.9, 0.0)).output;
    assert!(first.v_mps > 1.15, "{first:?}");
    // 20 ms on, the autonomy asks for (0, 0) and the reading is still the
    // one taken at 0.0: the Jackal can be doing up to 1.0 + 20 m/s² ·
    // 0.02 s, more than it was asked, so the (0, 0) is ramped down from the
    // previous output at the end-safe 1.399 m/s² (from the reading it was
    // 0.972 m/s: 0.25 m/s braked at the Jackal's 20 m/s²).
    let mut lagging = m.clone();
    let d = lagging.step(0.02, &at(1.0, 0.0), Twist::ZERO);
    assert_ne!(d.action, Action::Pass, "{d:?}");
    assert!(
        (d.output.v_mps - (first.v_mps - DOWNHILL_STEP_MPS)).abs() < 1e-6,
        "{d:?}"
    );
    // A reading 5 ms old: up to 1.1 m/s, ramped down from there.
    let mut younger = m.clone();
    let d = younger.step(0.02, &at(1.0, 0.015), Twist::ZERO);
    assert!(
        (d.output.v_mps - (1.1 - DOWNHILL_STEP_MPS)).abs() < 1e-6,
        "{d:?}"
    );
    // A fresh reading is believed: the platform did not follow.
    let d = m.step(0.02, &at(1.0, 0.02), Twist::ZERO);
    assert!(
        (d.output.v_mps - (1.0 - DOWNHILL_STEP_MPS)).abs() < 1e-6,
        "{d:?}"
    );
}

/// Regression (property `every_output_from_a_recoverable_state_keeps_it_recoverable`,
/// CI at stop 22): a Jackal moving at 0.604 m/s, 61° off the fall line of a
/// 44.3° slope, where its end-safe deceleration is zero. Its controlled stop
/// (hold the speed, no turn) passes the check, so the state is recoverable;
/// the drive-under-CG recovery toward a 1.36 m/s command (0.775 m/s) peaks
/// at 0.804 on the front, over ρ_max = 0.8, and was output anyway. Speeding
/// up now replaces the stop only where the check vouches for it or the
/// plain stop fails too.
#[test]
fn a_speed_up_recovery_the_check_rejects_never_replaces_a_stop_it_accepts() {
    for mode in [Mode::Brake, Mode::Limit] {
        let p = presets::jackal();
        let l = p.limits;
        let s = |t| {
            state(
                44.25539876770042,
                61.070381402827245,
                0.3020680325817215 * l.v_max_mps,
                -0.5039586405714955 * l.w_max_radps,
                t,
            )
        };
        let mut m = jackal(mode);
        m.step(0.0, &s(0.0), Twist::ZERO);
        let fast = Twist::new(0.6808972226199492 * l.v_max_mps, 0.0);
        assert!(m.is_recoverable(0.02, &s(0.02)));
        let speed_up = m.assess_command(0.02, &s(0.02), Twist::new(0.7745936830694672, 0.0));
        assert!(
            !speed_up.ok,
            "the recovery this test guards against now passes: {speed_up:?}"
        );
        let d = m.step(0.02, &s(0.02), fast);
        assert_ne!(d.reason, Reason::DriveUnderCg, "{mode:?}: {d:?}");
        assert!(
            m.assess_command(0.02, &s(0.02), d.output).ok,
            "{mode:?}: {d:?}"
        );
        if mode == Mode::Brake {
            // The plain stop: it holds the speed, never raises it.
            assert!(d.output.v_mps <= 0.3020680325817215 * l.v_max_mps, "{d:?}");
        }
    }
}

/// Issue 16 item 3: past the limit the monitor braked every command, even
/// one that would have lowered the risk. A Husky standing 10° off the fall
/// line of 48° (grip guaranteed 1.5, so a stop is possible) is past ρ_max on
/// its front (0.824 at rest): no stop keeps it under the limit. Turning in
/// place away from the fall line (ω > 0 here: the heading grows) ends at a
/// lower index with a worst case no worse than stopping, so it passes as
/// `risk_lowering`, in both modes and through a release hold; turning
/// toward the fall line is braked.
#[test]
fn in_an_unsafe_state_a_turn_that_lowers_the_risk_passes_and_one_that_raises_it_is_braked() {
    for mode in [Mode::Brake, Mode::Limit] {
        let mk = || husky_on_grip(mode, 1.5);
        let s = |t| state(48.0, 10.0, 0.0, 0.0, t);
        let mut m = mk();
        let away = m.step(0.0, &s(0.0), Twist::new(0.0, 0.5));
        assert_eq!(away.class, Class::Unsafe, "{mode:?}: {away:?}");
        assert_eq!(away.reason, Reason::RiskLowering, "{mode:?}: {away:?}");
        assert_eq!(away.output, Twist::new(0.0, 0.5));
        assert!(away.output_peak_index > 0.8);
        let mut m = mk();
        let toward = m.step(0.0, &s(0.0), Twist::new(0.0, -0.5));
        assert_eq!(toward.action, Action::Brake, "{mode:?}: {toward:?}");
        assert_eq!(toward.output, Twist::ZERO);
        // Right after that brake (inside the 0.3-s release hold) the
        // risk-lowering turn still passes: the hold would only brake it.
        let again = m.step(0.02, &s(0.02), Twist::new(0.0, 0.5));
        assert_eq!(again.reason, Reason::RiskLowering, "{mode:?}: {again:?}");
        // Standing still is not "lower" than stopping.
        let mut m = mk();
        let still = m.step(0.0, &s(0.0), Twist::ZERO);
        assert_eq!(still.action, Action::Brake, "{mode:?}: {still:?}");
    }
}

/// Regression (the fold campaign, field trials 277, 328, 376 and 411 with
/// `trials = 130`): where no stop stays under the limit but friction can
/// stop the vehicle, the stop braked in a straight line and held a nose
/// that the slope overloads facing downhill; the unmonitored runs turned
/// across the slope and stayed upright. The stop now keeps the command's
/// turn where the headings it sweeps load the chassis less
/// (`Reason::SteeredStop`), and still brakes straight where the turn would
/// swing the nose onto the fall line.
#[test]
fn where_no_stop_passes_the_stop_keeps_a_turn_off_the_fall_line_not_one_onto_it() {
    for mode in [Mode::Brake, Mode::Limit] {
        // Facing straight down 48° (front 0.819 at rest, past ρ_max = 0.8):
        // either turn leaves the fall line.
        for w in [0.5, -0.5] {
            let mut m = husky_on_grip(mode, 1.5);
            let d = m.step(0.0, &state(48.0, 0.0, 0.0, 0.0, 0.0), Twist::new(0.0, w));
            assert_eq!(d.class, Class::Unsafe, "{mode:?} {w}: {d:?}");
            assert_eq!(d.reason, Reason::SteeredStop, "{mode:?} {w}: {d:?}");
            assert_eq!(d.output, Twist::new(0.0, w), "{mode:?} {w}: {d:?}");
        }
        // 10° off it and moving: a turn back onto it is braked straight.
        let mut m = husky_on_grip(mode, 1.5);
        let d = m.step(
            0.0,
            &state(48.0, 10.0, 0.3, 0.0, 0.0),
            Twist::new(0.3, -0.5),
        );
        assert_eq!(d.reason, Reason::Unrecoverable, "{mode:?}: {d:?}");
        assert_eq!(d.output.w_radps, 0.0, "{mode:?}: {d:?}");
        assert!(d.output.v_mps < 0.3, "{mode:?}: {d:?}");
    }
}

/// Regression (paper-40deg at four rotations, trial 79, brake mode, while
/// `risk_lowering` compared tubes that friction could not stop): with no
/// stop guaranteed neither tube reaches a standstill, both end after
/// phase 1, and the comparison passed the full (1 m/s, 2 rad/s) at
/// 0.35 m/s on a chassis pitched to read 46–47°: the Husky reached 48.8° of
/// tilt (9.7° before). Past the friction limit nothing is risk-lowering.
#[test]
fn past_the_friction_limit_no_command_passes_as_risk_lowering() {
    for mode in [Mode::Brake, Mode::Limit] {
        let mut m = husky_on_grip(mode, Settings::default().terrain_friction);
        let d = m.step(
            0.0,
            &state(46.0, 30.0, 0.35, 0.0, 0.0),
            Twist::new(1.0, 2.0),
        );
        assert_eq!(d.class, Class::Unsafe, "{mode:?}: {d:?}");
        assert_eq!(d.reason, Reason::CannotStopOnSlope, "{mode:?}: {d:?}");
        assert_eq!(d.output.w_radps, 0.0);
    }
}

/// Paper-40deg at four rotations, trial 77, limit mode (8 contact sweeps):
/// braked out of a 2 rad/s turn on 40°, the Husky's chassis went on slewing
/// at 2.5-3.5 rad/s while its wheels stopped (odometry 0.15 rad/s), and the
/// check, seeing only the wheels, released the command into the spin; a hop
/// then pitched it over backward. With the gyro's yaw rate the tubes start
/// from the whole span between the two readings: the same state and
/// command are no longer passed.
#[test]
fn a_chassis_slewing_while_its_wheels_stop_is_checked_at_the_gyros_yaw_rate() {
    for mode in [Mode::Brake, Mode::Limit] {
        let s = state(40.0, 130.0, 0.06, 0.15, 0.0);
        let cmd = Twist::new(0.08, 0.16);
        let mut wheels_only = husky_on_grip(mode, 1.0);
        let blind = wheels_only.step(0.0, &s, cmd);
        assert_eq!(blind.action, Action::Pass, "{mode:?}: {blind:?}");
        let mut with_gyro = husky_on_grip(mode, 1.0);
        with_gyro.observe_yaw_rate(0.0, 3.5).unwrap();
        let seen = with_gyro.step(0.0, &s, cmd);
        assert_ne!(seen.action, Action::Pass, "{mode:?}: {seen:?}");
        assert!(seen.peak_index > blind.peak_index, "{seen:?} vs {blind:?}");
        // The check stays consistent with itself: from a recoverable state
        // the output passes the same (gyro-widened) check.
        if with_gyro.is_recoverable(0.0, &s) {
            assert!(
                with_gyro.assess_command(0.0, &s, seen.output).ok,
                "{seen:?}"
            );
        }
        // A gyro that agrees with the wheels changes nothing.
        let mut agrees = husky_on_grip(mode, 1.0);
        agrees.observe_yaw_rate(0.0, 0.15).unwrap();
        assert_eq!(agrees.step(0.0, &s, cmd), blind);
    }
}

#[test]
fn a_bad_gyro_sample_fails_safe_until_a_plausible_one_and_a_stale_one_is_ignored() {
    let s = |t| state(10.0, 90.0, 0.5, 0.2, t);
    let cmd = Twist::new(0.5, 0.2);
    let mut m = husky_on_grip(Mode::Brake, 1.0);
    assert_eq!(
        m.observe_yaw_rate(0.0, f64::NAN),
        Err(Reason::NonFinite(Field::YawRate))
    );
    let d = m.step(0.0, &s(0.0), cmd);
    assert_eq!(
        (d.class, d.reason),
        (Class::Unknown, Reason::NonFinite(Field::YawRate))
    );
    assert!(matches!(
        m.observe_yaw_rate(0.01, 100.0),
        Err(Reason::OutOfRange {
            field: Field::YawRate,
            ..
        })
    ));
    m.observe_yaw_rate(0.02, 0.2).unwrap();
    // (the fail-safe's release hold aside, the check runs again)
    assert_ne!(m.step(0.02, &s(0.02), cmd).class, Class::Unknown);
    // A spin measured long before the state (beyond max_state_age_s) is not
    // used: the decision is the wheels-only one.
    let mut old = husky_on_grip(Mode::Brake, 1.0);
    old.observe_yaw_rate(-5.0, 3.5).unwrap();
    let mut none = husky_on_grip(Mode::Brake, 1.0);
    assert_eq!(old.step(0.0, &s(0.0), cmd), none.step(0.0, &s(0.0), cmd));
}

/// Paper-40deg with the real Husky's 0.15 s actuation delay, trial 37,
/// limit mode: a stop out of a 2 rad/s turn pitched the Husky onto its
/// front wheels at 1.0-1.25 rad/s while its tilt from the slope was 3-6 deg
/// and the index, which reads attitude, said 0.5-0.7; it went over. With the
/// gyro's pitch rate the front load carries the rotation's energy
/// (`tilt_rate`): the same state reads higher toward the front by the
/// hand-computed amount, a command that passed is no longer passed, a rate
/// toward the rear does not load the front, and a stale sample is ignored.
#[test]
fn a_chassis_pitching_onto_its_front_wheels_is_checked_at_its_pitch_energy() {
    // 30 deg facing straight downhill at 0.3 m/s, command: hold it.
    let s = |t| state(30.0, 0.0, 0.3, 0.0, t);
    let cmd = Twist::new(0.3, 0.0);
    for mode in [Mode::Brake, Mode::Limit] {
        let mut blind = husky_on_grip(mode, 1.0);
        let without = blind.step(0.0, &s(0.0), cmd);
        assert_eq!(without.action, Action::Pass, "{mode:?}: {without:?}");
        let mut m = husky_on_grip(mode, 1.0);
        m.observe_angular_velocity(0.0, [0.0, 1.0, 0.0]).unwrap();
        let with = m.step(0.0, &s(0.0), cmd);
        // Static front index 0.7375 x tan 30 = 0.42580; the 1 rad/s pitch
        // adds 0.7375 x (tan b - tan(b - phi)) (the load over g cos 30,
        // times the gain h/d) with phi = acos(1 - 4.08042 / (176.502 x
        // cos 30)) = 0.231579 rad: tan(0.703726) = 0.848744, so 0.7375 x
        // (1.355932 - 0.848744) = 0.37405: 0.79985 in all.
        assert!(
            (with.index_now - 0.79985).abs() < 1e-4,
            "{mode:?}: {with:?}"
        );
        assert!((without.index_now - 0.42580).abs() < 1e-4, "{without:?}");
        assert_ne!(with.action, Action::Pass, "{mode:?}: {with:?}");
        // Pitching backward (nose up) while facing downhill loads the rear,
        // which the slope unloads: the decision is the blind one.
        let mut back = husky_on_grip(mode, 1.0);
        back.observe_angular_velocity(0.0, [0.0, -1.0, 0.0])
            .unwrap();
        assert_eq!(back.step(0.0, &s(0.0), cmd).action, Action::Pass);
        // A sample far older than the state is not used.
        let mut old = husky_on_grip(mode, 1.0);
        old.observe_angular_velocity(-5.0, [0.0, 1.0, 0.0]).unwrap();
        let mut none = husky_on_grip(mode, 1.0);
        assert_eq!(old.step(0.0, &s(0.0), cmd), none.step(0.0, &s(0.0), cmd));
    }
}

#[test]
fn a_bad_roll_or_pitch_rate_fails_safe_and_names_its_axis() {
    let s = |t| state(10.0, 90.0, 0.5, 0.2, t);
    let cmd = Twist::new(0.5, 0.2);
    let mut m = husky_on_grip(Mode::Brake, 1.0);
    assert_eq!(
        m.observe_angular_velocity(0.0, [f64::NAN, 0.0, 0.0]),
        Err(Reason::NonFinite(Field::RollRate))
    );
    let d = m.step(0.0, &s(0.0), cmd);
    assert_eq!(
        (d.class, d.reason),
        (Class::Unknown, Reason::NonFinite(Field::RollRate))
    );
    assert!(d.output.w_radps == 0.0 && d.action == Action::Brake);
    assert!(matches!(
        m.observe_angular_velocity(0.01, [0.0, -100.0, 0.0]),
        Err(Reason::OutOfRange {
            field: Field::PitchRate,
            ..
        })
    ));
    assert_eq!(m.step(0.01, &s(0.01), cmd).class, Class::Unknown);
    m.observe_angular_velocity(0.02, [0.0, 0.0, 0.2]).unwrap();
    assert_ne!(m.step(0.02, &s(0.02), cmd).class, Class::Unknown);
}

/// The yaw-energy margin and the tilt-rate load each checked one rotation:
/// a top-box Jackal spinning in place at 2 rad/s (its spin's energy below
/// the barrier over an axle) while pitching at 1 rad/s toward its front
/// line (that energy alone read as a load keeps the index at 0.76) passed,
/// though the two energies can go into the same line together. The margin
/// now adds the rock's energy toward each line to the spin's.
#[test]
fn a_spin_and_a_pitch_toward_one_axle_are_checked_together() {
    let (spin, pitch) = (-2.0, 1.0);
    let decide = |rates: [f64; 3]| {
        let mut m = top_box(Mode::Brake);
        m.observe_angular_velocity(0.0, rates).unwrap();
        let w = rates[2];
        m.step(0.0, &state(0.0, 0.0, 0.0, w, 0.0), Twist::new(0.0, w))
    };
    let spin_alone = decide([0.0, 0.0, spin]);
    assert_eq!(spin_alone.action, Action::Pass, "{spin_alone:?}");
    let pitch_alone = decide([0.0, pitch, 0.0]);
    assert_eq!(pitch_alone.action, Action::Pass, "{pitch_alone:?}");
    let both = decide([0.0, pitch, spin]);
    assert_ne!(both.action, Action::Pass, "{both:?}");
    assert!(both.peak_index > 0.8, "{both:?}");
    // Pitching away from the front (nose up) toward the rear line, whose
    // barrier is the same for this centred CG: also checked together.
    let back = decide([0.0, -pitch, spin]);
    assert_ne!(back.action, Action::Pass, "{back:?}");
    // A roll toward a side line, whose barrier is far higher than an
    // axle's, adds too little to matter: the spin's own decision.
    let roll = decide([pitch, 0.0, spin]);
    assert_eq!(roll.action, Action::Pass, "{roll:?}");
}

/// Regression (the safety-invariant property, a case it found): a stock
/// Jackal on 44.6° at 51° from the fall line, almost still, asked to stop,
/// then for 1.5 m/s with a hard turn, then 1.6 m/s straight. Braking loads
/// its front past the limit, so the stop is the drive-under-CG speed-up
/// toward the command (0.03 -> 0.22 m/s, checked). On the third tick the
/// shaped command passed, so the stop's tube was never computed, and the
/// brake mode's release hold output the next speed-up step (0.41 m/s)
/// unchecked: its tube peaks at 0.806 over the 0.8 limit while the plain
/// stop passes. A hold now outputs only a stop the check vouches for.
#[test]
fn a_release_hold_never_outputs_a_speed_up_the_check_fails() {
    let p = presets::jackal();
    let (v_max, w_max) = (p.limits.v_max_mps, p.limits.w_max_radps);
    // Found in brake mode (the default then); limit mode, the default
    // since, is held to the same.
    for mode in [Mode::Brake, Mode::Limit] {
        let mut m = Monitor::new(
            p,
            Settings {
                mode,
                ..Settings::default()
            },
        )
        .unwrap();
        let s = |t: f64| MeasuredState {
            twist: Twist::new(0.016082081409805236 * v_max, -0.43661678952701916 * w_max),
            attitude: Attitude::new(
                44.62238812235589f64.to_radians(),
                51.195790157349784f64.to_radians(),
            ),
            stamp_s: t,
        };
        let cmds = [
            (0.0, 0.0),
            (0.7570807077513764, -0.9258825666929011),
            (0.7948622028522987, 0.0),
        ];
        for (k, (cv, cw)) in cmds.into_iter().enumerate() {
            let t = 0.02 * k as f64;
            let recoverable = m.is_recoverable(t, &s(t));
            let d = m.step(t, &s(t), Twist::new(cv * v_max, cw * w_max));
            let a = m.assess_command(t, &s(t), d.output);
            assert!(recoverable, "{mode:?} tick {k}");
            assert!(
                a.ok,
                "{mode:?} tick {k}: output {:?} ({:?}) peaks at {}",
                d.output, d.reason, a.peak_index
            );
        }
    }
}

/// Regression (random-slopes trial 179, once the simulated sensors gave the
/// first tick a reading): a stock Jackal at rest on 41.9°, nose 28.8° off
/// the fall line (front index 0.76 standing), the odometry reading 1 mm/s
/// forward, asked for (1.68 m/s, −3.37 rad/s), on ground told to grip 0.8
/// (tan 41.9° = 0.90: no stop is guaranteed). Braking would load its front
/// past the ramp's target, so the "stop" was the drive-under-CG speed-up:
/// 0.22 m/s downhill in one tick, then 0.45, then (the measured speed
/// lagging) the plain stop, which the Jackal's 20 m/s² brake turned into a
/// pitch-over; standing still it had stayed upright for 30 s. Where
/// friction cannot guarantee a stop the output is the plain stop.
#[test]
fn no_speed_up_where_friction_cannot_guarantee_a_stop() {
    for mode in [Mode::Brake, Mode::Limit] {
        let mut m = Monitor::new(
            presets::jackal(),
            Settings {
                mode,
                terrain_friction: 0.8,
                ..Settings::default()
            },
        )
        .unwrap();
        let s = state(41.914, -28.8, 0.001, 0.02, 0.0);
        let d = m.step(0.0, &s, Twist::new(1.68, -3.37));
        assert_eq!(d.class, Class::Unsafe, "{mode:?}: {d:?}");
        assert_eq!(d.reason, Reason::CannotStopOnSlope, "{mode:?}: {d:?}");
        assert!(
            d.output.v_mps <= 0.001 && d.output.w_radps == 0.0,
            "{mode:?}: {d:?}"
        );
    }
}

/// Where the told grip can stop it (1.0 > tan 41.9° = 0.90), the same
/// creeping Jackal was sped downhill too (`drive_under_cg`: both tubes
/// fail, the heading may swing to the fall line, front index 0.87 there),
/// though holding still keeps its front at 0.76 < 0.8: the speed-up's
/// premise, that even holding speed loads the leading end past the limit,
/// was tested at the ramps' 0.72 aim. It is now tested at ρ_max (over the
/// same headings the ramp may sweep, here within a few degrees of its own,
/// since it barely turns): the output is the stop. (It keeps the
/// command's turn away from the fall line, `Reason::SteeredStop`, in
/// place: random-slopes trial 179 stays upright either way, 0.1° of tilt.)
#[test]
fn a_creeping_vehicle_within_its_limit_is_stopped_not_sped_up() {
    for mode in [Mode::Brake, Mode::Limit] {
        let mut m = jackal(mode);
        let d = m.step(
            0.0,
            &state(41.914, -28.8, 0.001, 0.02, 0.0),
            Twist::new(1.68, -3.37),
        );
        assert_ne!(d.reason, Reason::DriveUnderCg, "{mode:?}: {d:?}");
        assert!(d.output.v_mps <= 0.001, "{mode:?}: {d:?}");
        assert!(
            d.output.w_radps == 0.0
                || (d.reason == Reason::SteeredStop
                    && d.output.w_radps < 0.0
                    && d.output.w_radps >= -3.37),
            "{mode:?}: {d:?}"
        );
    }
}
