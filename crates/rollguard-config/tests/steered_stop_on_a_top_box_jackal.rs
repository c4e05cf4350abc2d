//! Regression (field-300 trial 1973, 2026-12-18): a top-box Jackal all
//! but standing on 13° (told grip 0.5), its program asking (0.69 m/s,
//! −4 rad/s). The state flapped between critical and unsafe, and on every
//! unsafe tick the steered stop kept the command's whole turn: (0, −4).
//! Its sweep judges headings by the static index and v·ω, which is nothing
//! at v ≈ 0, and leaves the yaw-energy margin out; the turn's own tube
//! peaked at the index's ceiling (80). The chassis spun up to 5 rad/s and
//! lifted its wheels for 0.48 s, 16° off the slope. (Unmonitored the same
//! trial rolls at 7.1 s, so the monitor was still the better of the two;
//! the spin was its own doing all the same.) Now a steered stop keeps
//! no turn whose sweep (held 1 s, then braked at the guaranteed yaw
//! deceleration) passes a quarter turn: that is a spin, not a steer off
//! the fall line, and its eight sampled headings lie too far apart to
//! bound the index between them (4 rad/s swept 306°).
//!
//! On the calibrated field platform, as the campaign's monitor believes it.

mod common;

use common::{monitor, on, shipped};
use rollguard_core::{Action, Class, Mode, Reason, Twist, TURN_LOOKAHEAD_S, TURN_SWEEP_MAX_RAD};

/// Built in (platforms/field-jackal-top-box-calibrated.toml).
const TOP_BOX: &str = "field-jackal-top-box-calibrated";

/// The field campaign's told grip.
const TOLD_GRIP: f64 = 0.5;

#[test]
fn an_unsafe_stop_never_keeps_a_spin() {
    // The trial's slope, its command, the odometry and gyro of its
    // flapping ticks (all but standing, turning at 0.28-2 rad/s, the gyro
    // a little faster than the wheels); every heading.
    let cmd = Twist::new(0.69, -4.0);
    let platform = shipped(TOP_BOX);
    let alpha = platform.limits.yaw_brake_decel_radps2;
    let (mut unsafe_ticks, mut steered) = (0, 0);
    for mode in [Mode::Brake, Mode::Limit] {
        for (reading, gyro_yaw) in [
            (Twist::new(0.0, -0.28), -0.46),
            (Twist::new(-0.02, -1.05), -1.21),
            (Twist::new(-0.02, -1.53), -1.59),
            (Twist::new(0.03, -1.97), -1.46),
        ] {
            for k in 0..72 {
                let heading_deg = -180.0 + 5.0 * k as f64;
                let s = on(13.08, heading_deg, reading, 0.0);
                let mut m = monitor(platform, mode, TOLD_GRIP);
                m.observe_yaw_rate(0.0, gyro_yaw)
                    .expect("a plausible yaw rate");
                let d = m.step(0.0, &s, cmd);
                if d.class != Class::Unsafe {
                    continue;
                }
                unsafe_ticks += 1;
                assert_eq!(d.action, Action::Brake, "{mode:?} {heading_deg}: {d:?}");
                if d.reason != Reason::SteeredStop {
                    assert_eq!(d.output.w_radps, 0.0, "{mode:?} {heading_deg}: {d:?}");
                    continue;
                }
                steered += 1;
                let w = d.output.w_radps.abs();
                let sweep_rad = w * TURN_LOOKAHEAD_S + w * w / (2.0 * alpha);
                assert!(
                    sweep_rad <= TURN_SWEEP_MAX_RAD,
                    "{mode:?} {reading:?} {heading_deg}°: kept {:?}, a sweep of {:.0}°",
                    d.output,
                    sweep_rad.to_degrees()
                );
            }
        }
    }
    // The case is the trial's: the top box's worst-case CG leaves no stop
    // passing on this gentle slope at some headings.
    assert!(
        unsafe_ticks > 0,
        "no unsafe state: the case no longer tests anything"
    );
    eprintln!("{unsafe_ticks} unsafe states, {steered} steered stops kept");
}
