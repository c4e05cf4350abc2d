//! `rollguard_core::Monitor::step` (and `observe_specific_force`,
//! `observe_angular_velocity`) driven through a short sequence of ticks with
//! arbitrary floats: every float is either a value in the range the robot
//! could see or an arbitrary one (NaN, infinities, 1e300, subnormals, any
//! bit pattern). Per tick it asserts:
//!
//! - the output is finite and within the platform's |v| ≤ v_max, |ω| ≤ ω_max
//!   (|v| may exceed v_max only while ramping down from a faster measured
//!   speed or previous output: see below);
//! - its speed lies between 0, the (saturated) command and the previous
//!   output (first tick: the measured speed), and a speed against the
//!   command's direction is only a ramp down of that base; its turn rate
//!   between 0 and the command's (a refused command is a stop request);
//! - a non-finite state input (measured twist, attitude, stamp, clock), or a
//!   rejected specific-force or gyro sample before the tick, is a
//!   fail-safe: class Unknown, action Brake, ω = 0.
#![no_main]
use arbitrary::{Arbitrary, Unstructured};
use libfuzzer_sys::fuzz_target;
use rollguard_core::monitor::COMMAND_REFUSE_FACTOR;
use rollguard_core::{
    presets, Action, Attitude, Class, MeasuredState, Mode, ModelKind, Monitor, Settings, Twist,
};

/// A float: mostly within ±1.5 × `scale` (the region the check reasons
/// about), else a special value or an arbitrary bit pattern.
fn float(u: &mut Unstructured, scale: f64) -> arbitrary::Result<f64> {
    Ok(match u.int_in_range(0u8..=9)? {
        0 => f64::from_bits(u64::arbitrary(u)?),
        1 => *u.choose(&[
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            0.0,
            -0.0,
            f64::MAX,
            f64::MIN,
            f64::MIN_POSITIVE,
            1e300,
            -1e300,
            5e-324,
            scale,
            -scale,
            3.0 * scale,
            10.0 * scale,
        ])?,
        _ => f64::from(i16::arbitrary(u)?) / f64::from(i16::MAX) * 1.5 * scale,
    })
}

#[derive(Debug)]
struct Tick {
    dt_s: f64,
    age_s: f64,
    measured: Twist,
    attitude: Attitude,
    command: Twist,
    /// A specific-force sample fed before the step: (age, body force).
    force: Option<(f64, [f64; 3])>,
    /// A gyro sample fed before the step: (age, [roll, pitch, yaw] rad/s).
    gyro: Option<(f64, [f64; 3])>,
    /// Measured speed follows the previous output plus this noise, m/s
    /// (when not arbitrary).
    follow: bool,
}

#[derive(Debug)]
struct Case {
    jackal: bool,
    mode: Mode,
    model: ModelKind,
    ticks: Vec<Tick>,
}

fn case(u: &mut Unstructured) -> arbitrary::Result<Case> {
    let jackal = bool::arbitrary(u)?;
    let p = if jackal {
        presets::jackal()
    } else {
        presets::husky()
    };
    let (v_max, w_max) = (p.limits.v_max_mps, p.limits.w_max_radps);
    let mode = *u.choose(&[Mode::Brake, Mode::Limit, Mode::Paper])?;
    let model = *u.choose(&[ModelKind::LinearGraph, ModelKind::RateLimited])?;
    let n = u.int_in_range(1usize..=12)?;
    let mut ticks = Vec::with_capacity(n);
    for _ in 0..n {
        let dt_s = float(u, 0.03)?;
        let age_s = float(u, 0.1)?.abs();
        let measured = Twist::new(float(u, v_max)?, float(u, w_max)?);
        let slope = float(u, 0.8)?.abs();
        let attitude = Attitude::new(slope, float(u, std::f64::consts::PI)?);
        let command = Twist::new(float(u, v_max)?, float(u, w_max)?);
        let force = if bool::arbitrary(u)? {
            Some((
                float(u, 0.05)?.abs(),
                [float(u, 20.0)?, float(u, 20.0)?, float(u, 20.0)?],
            ))
        } else {
            None
        };
        let gyro = if bool::arbitrary(u)? {
            Some((
                float(u, 0.05)?.abs(),
                [float(u, 2.0)?, float(u, 2.0)?, float(u, 2.0 * w_max)?],
            ))
        } else {
            None
        };
        let follow = bool::arbitrary(u)?;
        ticks.push(Tick {
            dt_s,
            age_s,
            measured,
            attitude,
            command,
            force,
            gyro,
            follow,
        });
    }
    Ok(Case {
        jackal,
        mode,
        model,
        ticks,
    })
}

/// The command the check works on: saturated to the limits, or a stop
/// request when it is no usable command (non-finite or beyond
/// `COMMAND_REFUSE_FACTOR` × the limit).
fn saturated(c: Twist, v_max: f64, w_max: f64) -> Twist {
    let refused = !c.v_mps.is_finite()
        || !c.w_radps.is_finite()
        || c.v_mps.abs() > COMMAND_REFUSE_FACTOR * v_max
        || c.w_radps.abs() > COMMAND_REFUSE_FACTOR * w_max;
    if refused {
        Twist::ZERO
    } else {
        Twist::new(c.v_mps.clamp(-v_max, v_max), c.w_radps.clamp(-w_max, w_max))
    }
}

fuzz_target!(|data: &[u8]| {
    let mut u = Unstructured::new(data);
    let Ok(c) = case(&mut u) else {
        return;
    };
    let p = if c.jackal {
        presets::jackal()
    } else {
        presets::husky()
    };
    let l = p.limits;
    let settings = Settings {
        mode: c.mode,
        model: c.model,
        ..Settings::default()
    };
    let Ok(mut m) = Monitor::new(p, settings) else {
        panic!("the shipped platform and default settings must build a monitor");
    };
    let mut now = 0.0f64;
    let mut prev_out: Option<Twist> = None;
    for (k, t) in c.ticks.iter().enumerate() {
        // The driver's clock stays finite; a tick may still be given a
        // non-finite time.
        let tick_now = now + t.dt_s;
        if tick_now.is_finite() {
            now = tick_now;
        }
        let now = tick_now;
        let measured = match (t.follow, prev_out) {
            (true, Some(o)) if t.measured.v_mps.is_finite() => Twist::new(
                o.v_mps + 0.1 * t.measured.v_mps,
                o.w_radps + 0.1 * t.measured.w_radps,
            ),
            _ => t.measured,
        };
        let force_rejected = match t.force {
            Some((age, f)) => m.observe_specific_force(now - age, f).is_err(),
            None => false,
        };
        let gyro_rejected = match t.gyro {
            Some((age, w)) => m.observe_angular_velocity(now - age, w).is_err(),
            None => false,
        };
        let state = MeasuredState {
            twist: measured,
            attitude: t.attitude,
            stamp_s: now - t.age_s,
        };
        let d = m.step(now, &state, t.command);
        let o = d.output;
        let ctx = || {
            format!("tick {k} at {now} s: {state:?}, command {:?}, previous output {prev_out:?} ({} {:?} {:?})", t.command, if c.jackal { "jackal" } else { "husky" }, c.mode, c.model)
        };
        assert!(o.is_finite(), "non-finite output {o:?} ({d:?}); {}", ctx());
        let sat = saturated(t.command, l.v_max_mps, l.w_max_radps);
        let base = match prev_out {
            Some(p) => p.v_mps,
            None if measured.v_mps.is_finite() => measured.v_mps,
            None => 0.0,
        };
        // Within the limits, except while ramping down from a faster base:
        // odometry may read up to 3x v_max, and the controlled stop ramps
        // from it (commanding v_max at once would brake at the platform's
        // own limit, 20 m/s^2 on the Jackal; found by this target: Jackal,
        // measured -2.75 m/s, command 0 -> output -2.61 m/s).
        // The core passes a command within 1e-9 (relative) of a limit as
        // it is (`sanitize_command`'s tolerance; found by this target:
        // Jackal, paper mode, command 2.000000000017887 m/s passed).
        let (v_tol, w_tol) = (1e-9 * l.v_max_mps, 1e-9 * l.w_max_radps);
        assert!(
            (o.v_mps.abs() <= l.v_max_mps + v_tol || o.v_mps.abs() <= base.abs())
                && o.w_radps.abs() <= l.w_max_radps + w_tol,
            "output {o:?} beyond the limits ({d:?}); {}",
            ctx()
        );
        assert!(
            o.w_radps * sat.w_radps >= 0.0 && o.w_radps.abs() <= sat.w_radps.abs() + w_tol,
            "turn {o:?} vs command {sat:?} ({d:?}); {}",
            ctx()
        );
        let lo = 0f64.min(sat.v_mps).min(base);
        let hi = 0f64.max(sat.v_mps).max(base);
        assert!(
            o.v_mps >= lo - v_tol && o.v_mps <= hi + v_tol,
            "speed {} outside [{lo}, {hi}] ({d:?}); {}",
            o.v_mps,
            ctx()
        );
        if o.v_mps * sat.v_mps < 0.0 {
            assert!(o.v_mps.abs() <= base.abs() + 1e-12, "{d:?}; {}", ctx());
        }
        let bad_state = !now.is_finite()
            || !state.stamp_s.is_finite()
            || !measured.v_mps.is_finite()
            || !measured.w_radps.is_finite()
            || !t.attitude.slope_rad.is_finite()
            || !t.attitude.heading_from_fall_line_rad.is_finite();
        if bad_state || gyro_rejected || (force_rejected && settings.load_observer_tau_s > 0.0) {
            assert_eq!(d.class, Class::Unknown, "{d:?}; {}", ctx());
            assert_eq!(d.action, Action::Brake, "{d:?}; {}", ctx());
            assert_eq!(o.w_radps, 0.0, "{d:?}; {}", ctx());
        }
        prev_out = Some(o);
    }
});
