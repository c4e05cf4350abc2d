//! The safety invariant on every shipped platform file, not only the core's
//! two presets: tall payloads (the mast, the reaching arm, the top box),
//! the strong-motored Gazebo Husky, the ROS 2 Husky's wide calibrated error
//! bounds. From a recoverable state every output passes the check, and no
//! output outruns or reverses the command, through short random command
//! sequences in brake and limit mode with either prediction model, with and
//! without a gyro sample (a yaw rate that differs from the odometry's, and
//! roll and pitch rates that load the tip lines).
//!
//! Cases: 1,000 per property (CI), or `ROLLGUARD_PROPTEST_CASES`.

use proptest::prelude::*;
use rollguard_config::{load_platform, BUILTIN_PLATFORMS};
use rollguard_core::{Attitude, MeasuredState, Mode, ModelKind, Monitor, Settings, Twist};

fn cases() -> u32 {
    match std::env::var("ROLLGUARD_PROPTEST_CASES") {
        Ok(v) => v.parse().unwrap_or_else(|_| {
            panic!("ROLLGUARD_PROPTEST_CASES must be a whole number, found `{v}`")
        }),
        Err(_) => 1000,
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(cases()))]

    #[test]
    fn every_shipped_platform_keeps_a_recoverable_state_recoverable(
        which in 0..BUILTIN_PLATFORMS.len(),
        slope_deg in 0.0..50.0f64,
        heading_deg in -180.0..180.0f64,
        measured in (-1.0..1.0f64, -1.0..1.0f64),
        friction in prop_oneof![Just(0.5), Just(0.8), 0.3..1.5f64],
        limit in any::<bool>(),
        rate_limited in any::<bool>(),
        ticks in proptest::collection::vec((-1.0..1.0f64, -1.0..1.0f64), 1..6),
        gyro in proptest::option::of((-1.5..1.5f64, -1.5..1.5f64, -1.5..1.5f64)),
        // The readings' age, s (the platform may have moved since).
        age_s in prop_oneof![Just(0.0), 0.0..0.08f64],
    ) {
        let (name, _) = BUILTIN_PLATFORMS[which];
        let p = load_platform(name).map_err(|e| TestCaseError::fail(format!("{name}: {e}")))?.platform;
        let l = p.limits;
        let settings = Settings {
            mode: if limit { Mode::Limit } else { Mode::Brake },
            model: if rate_limited { ModelKind::RateLimited } else { ModelKind::LinearGraph },
            terrain_friction: friction,
            ..Settings::default()
        };
        let mut m = Monitor::new(p, settings).map_err(|e| TestCaseError::fail(format!("{name}: {e:?}")))?;
        let state = |t: f64| MeasuredState {
            twist: Twist::new(measured.0 * l.v_max_mps, measured.1 * l.w_max_radps),
            attitude: Attitude::new(slope_deg.to_radians(), heading_deg.to_radians()),
            stamp_s: t - age_s,
        };
        let mut previous: Option<Twist> = None;
        for (k, &(cv, cw)) in ticks.iter().enumerate() {
            let t = 0.02 * k as f64;
            let s = state(t);
            let cmd: Twist = Twist::new(cv * l.v_max_mps, cw * l.w_max_radps);
            if let Some((p, q, r)) = gyro {
                m.observe_angular_velocity(t, [p, q, r * l.w_max_radps])
                    .map_err(|e| TestCaseError::fail(format!("{name}: {e:?}")))?;
            }
            let recoverable = m.is_recoverable(t, &s);
            // Judged as the step judged it, before it records its output.
            let before = m.clone();
            let d = m.step(t, &s, cmd);
            let o = d.output;
            if recoverable {
                let a = before.assess_command(t, &s, o);
                prop_assert!(a.ok, "{name}: output {o:?} of {cmd:?} peaks at {} ({:?})", a.peak_index, d.reason);
            }
            // Never outruns or reverses: the turn between zero and the
            // command's, the speed between zero, the command's and the
            // previous output's (the first tick: the measured speed's).
            prop_assert!(o.w_radps * cmd.w_radps >= 0.0 && o.w_radps.abs() <= cmd.w_radps.abs() + 1e-12,
                "{name}: turn {o:?} vs {cmd:?}");
            let base = previous.map_or(s.twist.v_mps, |p| p.v_mps);
            let (lo, hi) = (0f64.min(cmd.v_mps).min(base), 0f64.max(cmd.v_mps).max(base));
            prop_assert!(o.v_mps >= lo - 1e-12 && o.v_mps <= hi + 1e-12,
                "{name}: speed {} outside [{lo}, {hi}] ({:?})", o.v_mps, d.reason);
            previous = Some(o);
        }
    }
}
