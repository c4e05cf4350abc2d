//! Regression (the fold campaign, trial 586 with `trials = 130`,
//! 2026-12-18): a mast Husky with 200 N·m motors on 22.5° at μ 1.08 was
//! swept by its program from across the slope toward the fall line and on
//! across it. The monitor slowed that turn (the command's yaw energy
//! against the front's small barrier), and then held the nose 8° off the
//! fall line: the unsafe ticks' steered stop refused the turn because it
//! crossed the line (0.007 higher there), the critical ticks braked
//! straight, and limit mode's release after a stop scaled the turn with
//! the speed. Braking at the 0.15 m/s² its front allows, it drove 1.4 s
//! nearly straight down and met a crest nose-down; unmonitored the turn
//! carried it across and it stayed upright. Now:
//! - a stop keeps a turn that crosses the fall line on its way off it
//!   (the sweep may load the chassis as much as the worst heading within
//!   the drift a straight stop reckons over its own duration (`STOP_HEADING_DRIFT_RATE_RADPS`), which a straight stop
//!   drifts to anyway), and still brakes straight where the turn ends
//!   nearer the line;
//! - in a critical state (the command fails, the straight stop passes) the
//!   stop keeps that turn too where its own tube passes, and limit mode
//!   blends from it (its bisection and its release after a stop alike), so
//!   the turn is no longer scaled with the speed.
//!
//! On the calibrated field platform (its error bounds and worst-case CG
//! are what make the turn's tube fail).

mod common;

use rollguard_core::{Class, MeasuredState, Mode, Monitor, Reason, Twist};

/// Built in (platforms/field-husky-mast-200Nm-calibrated.toml).
const MAST: &str = "field-husky-mast-200Nm-calibrated";

/// Trial 586's drawn grip, told exactly.
const TOLD_GRIP: f64 = 1.08;

fn mast(mode: Mode) -> Monitor {
    common::monitor(common::shipped(MAST), mode, TOLD_GRIP)
}

/// 22° rolling at 0.73 m/s (trial 586's speed), `heading_deg` from the
/// fall line.
fn on_22_deg(heading_deg: f64, t_s: f64) -> MeasuredState {
    on(22.0, heading_deg, 0.73, t_s)
}

/// Rolling straight at `v_mps` on `slope_deg`.
fn on(slope_deg: f64, heading_deg: f64, v_mps: f64, t_s: f64) -> MeasuredState {
    common::on(slope_deg, heading_deg, Twist::new(v_mps, 0.0), t_s)
}

#[test]
fn where_the_command_fails_but_a_stop_passes_the_stop_keeps_a_turn_off_the_fall_line() {
    // 8° off the fall line turning away from it, and 8° off on the other
    // side turning across it: the same (mirror) case once through the line.
    let cmd = Twist::new(0.8, 1.0);
    for heading_deg in [8.0, -8.0] {
        let s = on_22_deg(heading_deg, 0.0);
        let mut brake = mast(Mode::Brake);
        let d = brake.step(0.0, &s, cmd);
        assert_eq!(d.class, Class::Critical, "{heading_deg}: {d:?}");
        assert_eq!(d.reason, Reason::SteeredStop, "{heading_deg}: {d:?}");
        assert_eq!(d.output.w_radps, 0.5, "half the turn: {d:?}");
        assert!(d.output.v_mps < 0.73, "braking: {d:?}");
        assert!(mast(Mode::Brake).assess_command(0.0, &s, d.output).ok);
        // Limit mode blends from that stop: the turn stays at least its.
        let mut limit = mast(Mode::Limit);
        let d = limit.step(0.0, &s, cmd);
        assert_eq!(d.reason, Reason::CommandLimited, "{heading_deg}: {d:?}");
        assert!(d.output.w_radps >= 0.5 && d.output.w_radps < 1.0, "{d:?}");
        assert!(mast(Mode::Limit).assess_command(0.0, &s, d.output).ok);
        let next = limit.step(0.02, &on_22_deg(heading_deg, 0.02), cmd);
        assert!(next.output.w_radps >= 0.5, "{next:?}");
    }
}

#[test]
fn a_turn_that_ends_nearer_the_fall_line_is_still_braked_straight() {
    // 25° off, turning 1 rad/s toward the line: its sweep passes the fall
    // line (front 0.04 higher than the worst within 10° of here).
    for mode in [Mode::Brake, Mode::Limit] {
        let mut m = mast(mode);
        let d = m.step(0.0, &on_22_deg(-25.0, 0.0), Twist::new(0.8, 1.0));
        assert_eq!(d.class, Class::Critical, "{mode:?}: {d:?}");
        assert_ne!(d.reason, Reason::SteeredStop, "{mode:?}: {d:?}");
        if mode == Mode::Brake {
            assert_eq!(d.output.w_radps, 0.0, "{d:?}");
        }
    }
}

#[test]
fn limit_modes_release_after_a_stop_keeps_the_steered_stops_turn() {
    // On 24° no stop passes: the steered stop (0.727, 0.5), λ = 0. A tick
    // later on 22° the state is critical; the release cap holds λ to 0.04,
    // which from the straight stop would turn at 0.04 rad/s.
    let cmd = Twist::new(0.8, 1.0);
    let mut m = mast(Mode::Limit);
    let first = m.step(0.0, &on(24.0, 8.0, 0.73, 0.0), cmd);
    assert_eq!(first.class, Class::Unsafe, "{first:?}");
    assert_eq!(first.reason, Reason::SteeredStop, "{first:?}");
    assert_eq!(first.output, Twist::new(0.727, 0.5), "{first:?}");
    let s = on(22.0, 8.0, 0.727, 0.02);
    let before = m.clone();
    let d = m.step(0.02, &s, cmd);
    assert_eq!(d.class, Class::Critical, "{d:?}");
    assert_eq!(d.reason, Reason::ReleaseHold, "{d:?}");
    assert!((d.limit_scale - 0.04).abs() < 1e-9, "{d:?}");
    assert!(d.output.w_radps >= 0.5, "{d:?}");
    assert!(before.assess_command(0.02, &s, d.output).ok, "{d:?}");
}
