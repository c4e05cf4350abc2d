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

#[test]
fn non_finite_command_brakes_with_the_field_named() {
    let mut m = jackal(Mode::Brake);
    let d = m.step(
        0.0,
        &state(0.0, 0.0, 0.0, 0.0, 0.0),
        Twist::new(f64::NAN, 0.0),
    );
    assert_eq!(
        (d.class, d.action, d.output),
        (Class::Unknown, Action::Brake, Twist::ZERO)
    );
    assert_eq!(d.reason, Reason::NonFinite(Field::CommandSpeed));
    assert!(d.reason.to_string().contains("command.v_mps"));
}

#[test]
fn command_beyond_the_platform_limit_brakes() {
    let mut m = jackal(Mode::Limit);
    let d = m.step(0.0, &state(0.0, 0.0, 0.0, 0.0, 0.0), Twist::new(0.0, -4.5));
    assert_eq!(d.action, Action::Brake);
    assert!(matches!(
        d.reason,
        Reason::OutOfRange {
            field: Field::CommandTurnRate,
            ..
        }
    ));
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
    let stop = m.controlled_stop(&s);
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
    let d = m.step(0.0, &s, cmd);
    assert_eq!(d.action, Action::Limit);
    assert!(
        d.limit_scale > 0.5 && d.limit_scale < 1.0,
        "{}",
        d.limit_scale
    );
    // λ of the way from the controlled stop (no turn, the speed ramped
    // down) to the command.
    let stop = m.controlled_stop(&s);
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
        m.observe_specific_force(-1.0 + 0.02 * k as f64, [0.0, 5.90333 + 3.0, 8.5]);
    }
    let d = m.step(0.0, &s, cmd);
    assert!((d.index_now - 0.72355).abs() < 1e-4, "{}", d.index_now);
    assert!(d.peak_index > plain.peak_index + 0.2);
    // Less load than modelled changes nothing (the bias only adds).
    let mut m = husky_observer(0.1);
    for k in 0..50 {
        m.observe_specific_force(-1.0 + 0.02 * k as f64, [0.0, 5.90333 - 3.0, 8.5]);
    }
    let d = m.step(0.0, &s, cmd);
    assert_eq!(
        (d.index_now, d.peak_index),
        (plain.index_now, plain.peak_index)
    );
    // Off (τ = 0), samples are ignored.
    let mut m = husky_observer(0.0);
    m.observe_specific_force(-0.5, [0.0, 20.0, 8.5]);
    assert_eq!(m.step(0.0, &s, cmd).index_now, plain.index_now);
}

#[test]
fn a_non_finite_specific_force_fails_safe_until_a_finite_one_arrives() {
    let mut m = husky_observer(0.2);
    let s = state(0.0, 0.0, 0.5, 0.0, 0.0);
    m.observe_specific_force(0.0, [0.0, f64::NAN, 9.8]);
    let d = m.step(0.0, &s, Twist::new(0.5, 0.0));
    assert_eq!((d.class, d.action), (Class::Unknown, Action::Brake));
    assert_eq!(d.reason, Reason::NonFinite(Field::SpecificForce));
    assert!(d.reason.to_string().contains("imu.specific_force_mps2"));
    m.observe_specific_force(0.01, [0.0, 0.0, 9.8]);
    let later = MeasuredState { stamp_s: 0.5, ..s };
    assert_eq!(
        m.step(0.5, &later, Twist::new(0.5, 0.0)).action,
        Action::Pass
    );
}

#[test]
fn limit_mode_holds_a_full_stop_for_the_release_time_before_releasing() {
    // Regression (random-slopes trial 186): a full stop forced by an unsafe
    // state was resumed at once, λ rising 2/s, into the same spin that had
    // bounced a Jackal to the edge; it pitched over. Now the stop is held
    // 0.3 s, as in brake mode, then released at the limit rate.
    let mut m = jackal(Mode::Limit);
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
