//! Property tests of the monitor's invariants (thousands of random cases).

use proptest::prelude::*;
use rollguard_core::ModelKind;
use rollguard_core::{
    presets, Action, Attitude, MeasuredState, Mode, Monitor, Platform, Reason, Settings, Side,
    Twist,
};

fn platform(jackal: bool) -> Platform {
    if jackal {
        presets::jackal()
    } else {
        presets::husky()
    }
}

fn monitor(p: Platform, mode: Mode) -> Monitor {
    Monitor::new(
        p,
        Settings {
            mode,
            ..Settings::default()
        },
    )
    .unwrap()
}

/// A state and a command within the platform's limits, on slopes up to 50°.
fn case() -> impl Strategy<Value = (bool, f64, f64, f64, f64, f64, f64)> {
    (
        any::<bool>(),
        0.0..50.0f64,     // slope, deg
        -180.0..180.0f64, // heading, deg
        -1.0..1.0f64,     // measured v, fraction of v_max
        -1.0..1.0f64,     // measured w, fraction of w_max
        -1.0..1.0f64,     // command v, fraction
        -1.0..1.0f64,     // command w, fraction
    )
}

fn build(
    jackal: bool,
    slope: f64,
    heading: f64,
    mv: f64,
    mw: f64,
    cv: f64,
    cw: f64,
) -> (Platform, MeasuredState, Twist) {
    let p = platform(jackal);
    let l = p.limits;
    let state = MeasuredState {
        twist: Twist::new(mv * l.v_max_mps, mw * l.w_max_radps),
        attitude: Attitude::new(slope.to_radians(), heading.to_radians()),
        stamp_s: 0.0,
    };
    (p, state, Twist::new(cv * l.v_max_mps, cw * l.w_max_radps))
}

/// Cases per property: 3000 (what CI runs), or `ROLLGUARD_PROPTEST_CASES`
/// for a run at depth (README: "Property tests at depth"). An unreadable
/// value is an error, not a silent 3000.
fn cases() -> u32 {
    match std::env::var("ROLLGUARD_PROPTEST_CASES") {
        Ok(v) => v.parse().unwrap_or_else(|_| {
            panic!("ROLLGUARD_PROPTEST_CASES must be a whole number, found `{v}`")
        }),
        Err(_) => 3000,
    }
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * (1.0 + a.abs().max(b.abs()))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(cases()))]

    /// The safety invariant (DESIGN.md §3): from a recoverable state, every
    /// output, in every mode that claims soundness, leaves a safe stop. The
    /// monitor is stepped through a short random sequence so that the
    /// release hold and the limit release rate are exercised too.
    #[test]
    fn every_output_from_a_recoverable_state_keeps_it_recoverable(
        (jackal, slope, heading, mv, mw, cv, cw) in case(),
        limit in any::<bool>(),
        rate_limited in any::<bool>(),
        later in proptest::collection::vec((-1.0..1.0f64, -1.0..1.0f64), 0..4),
        // How old each tick's reading is, s: the platform may have moved
        // toward the outputs since (`Scene::faster_v_mps`).
        ages in proptest::collection::vec(prop_oneof![Just(0.0), 0.0..0.08f64], 5),
    ) {
        let (p, state, cmd) = build(jackal, slope, heading, mv, mw, cv, cw);
        let model = if rate_limited { ModelKind::RateLimited } else { ModelKind::LinearGraph };
        let mode = if limit { Mode::Limit } else { Mode::Brake };
        let mut m = Monitor::new(p, Settings { mode, model, ..Settings::default() }).unwrap();
        let mut t = 0.0;
        let cmds = core::iter::once(cmd).chain(later.iter().map(|&(v, w)| Twist::new(v * p.limits.v_max_mps, w * p.limits.w_max_radps)));
        for (c, age) in cmds.zip(ages.iter().copied()) {
            let s = MeasuredState { stamp_s: t - age, ..state };
            let recoverable = m.is_recoverable(t, &s);
            // Judged as the step judged it: before it records its output
            // (the next tick's tubes also start from that output).
            let before = m.clone();
            let d = m.step(t, &s, c);
            if recoverable {
                let a = before.assess_command(t, &s, d.output);
                prop_assert!(a.ok, "output {:?} of {:?} fails: peak {} ({:?})", d.output, c, a.peak_index, d.reason);
            }
            t += 0.02;
        }
    }

    /// "Safeable" is a promise about every command, not just the proposed
    /// one: any other command within the limits, as the monitor would pass
    /// it (its speed step shaped to the end-safe rate, which every output
    /// is), must pass the check too. (This is what makes passing a safeable
    /// state's command sound.)
    #[test]
    fn safeable_means_every_command_passes(
        (jackal, _s, _h, mv, mw, cv, cw) in case(),
        // Concentrated where the boundary is: steep slopes, across the fall line.
        slope in 30.0..46.0f64,
        heading in prop_oneof![60.0..120.0f64, -120.0..-60.0f64],
        others in proptest::collection::vec((-1.0..1.0f64, -1.0..1.0f64), 1..4),
    ) {
        let (p, state, cmd) = build(jackal, slope, heading, mv, mw, cv, cw);
        let mut m = monitor(p, Mode::Brake);
        let before = m.clone();
        let d = m.step(0.0, &state, cmd);
        if d.class == rollguard_core::Class::Safeable {
            // The corners of the command box are the most aggressive commands.
            let corners = [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0), (0.5, 1.0), (0.5, -1.0)];
            for (v, w) in others.into_iter().chain(corners) {
                let raw = Twist::new(v * p.limits.v_max_mps, w * p.limits.w_max_radps);
                let c = before.shape_command(0.0, &state, raw);
                let a = before.assess_command(0.0, &state, c);
                prop_assert!(a.ok, "safeable, yet {:?} peaks at {}", c, a.peak_index);
            }
        }
    }

    /// Mirror symmetry: (ω, δ, CG offset) → (−ω, −δ, −offset) gives the same
    /// index with the sides swapped, and the same decision.
    #[test]
    fn mirror_image_gives_the_same_decision((jackal, slope, heading, mv, mw, cv, cw) in case(), limit in any::<bool>()) {
        let mode = if limit { Mode::Limit } else { Mode::Brake };
        let (p, state, cmd) = build(jackal, slope, heading, mv, mw, cv, cw);
        let mut q = p;
        q.mass.cg_lateral_offset_m = -p.mass.cg_lateral_offset_m;
        let mirrored = MeasuredState {
            twist: Twist::new(state.twist.v_mps, -state.twist.w_radps),
            attitude: Attitude::new(state.attitude.slope_rad, -state.attitude.heading_from_fall_line_rad),
            ..state
        };
        let a = monitor(p, mode).step(0.0, &state, cmd);
        let b = monitor(q, mode).step(0.0, &mirrored, Twist::new(cmd.v_mps, -cmd.w_radps));
        prop_assert!(close(a.peak_index, b.peak_index), "{} vs {}", a.peak_index, b.peak_index);
        prop_assert!(close(a.index_now, b.index_now));
        prop_assert_eq!((a.class, a.action), (b.class, b.action));
        if a.peak_index > 1e-6 {
            if matches!(a.peak_side, Side::Left | Side::Right) {
                prop_assert_ne!(a.peak_side, b.peak_side);
            } else {
                prop_assert_eq!(a.peak_side, b.peak_side, "an end is its own mirror image");
            }
        }
        prop_assert!(close(a.output.v_mps, b.output.v_mps) && close(a.output.w_radps, -b.output.w_radps));
    }

    /// Reversing with the same v·ω is treated like driving forward. On flat
    /// ground the whole decision must match; on a slope the index now must
    /// (the heading sweep legitimately runs the other way).
    #[test]
    fn reversing_with_the_same_v_times_w_is_treated_like_forward((jackal, slope, heading, mv, mw, cv, cw) in case(), flat in any::<bool>()) {
        let slope = if flat { 0.0 } else { slope };
        let (p, state, cmd) = build(jackal, slope, heading, mv, mw, cv, cw);
        let rev = MeasuredState { twist: state.twist.scaled(-1.0), ..state };
        let a = monitor(p, Mode::Brake).step(0.0, &state, cmd);
        let b = monitor(p, Mode::Brake).step(0.0, &rev, cmd.scaled(-1.0));
        prop_assert!(close(a.index_now, b.index_now));
        if flat {
            prop_assert!(close(a.peak_index, b.peak_index), "{} vs {}", a.peak_index, b.peak_index);
            prop_assert_eq!((a.class, a.action), (b.class, b.action));
        }
    }

    /// `limit` never asks for a speed outside the span from the controlled
    /// stop to the command, never raises |ω| or flips its sign, and never
    /// outputs a command that `brake` mode's check would reject.
    #[test]
    fn limit_stays_between_the_stop_and_the_command_and_only_outputs_what_brake_accepts((jackal, slope, heading, mv, mw, cv, cw) in case()) {
        let (p, state, cmd) = build(jackal, slope, heading, mv, mw, cv, cw);
        let mut lim = monitor(p, Mode::Limit);
        let stop = lim.controlled_stop(0.0, &state);
        let d = lim.step(0.0, &state, cmd);
        let shaped_lo = stop.v_mps.min(cmd.v_mps).min(state.twist.v_mps);
        let shaped_hi = stop.v_mps.max(cmd.v_mps).max(state.twist.v_mps);
        prop_assert!(d.output.v_mps >= shaped_lo - 1e-12 && d.output.v_mps <= shaped_hi + 1e-12,
            "{:?} outside [{shaped_lo}, {shaped_hi}]", d.output);
        prop_assert!(d.output.w_radps.abs() <= cmd.w_radps.abs() + 1e-12);
        prop_assert!(d.output.w_radps * cmd.w_radps >= 0.0);
        let brake = monitor(p, Mode::Brake);
        if brake.is_recoverable(0.0, &state) {
            prop_assert!(brake.assess_command(0.0, &state, d.output).ok);
        }
        if d.action == Action::Pass {
            // Anything limit passes unchanged, brake passes too (no hold yet).
            let b = monitor(p, Mode::Brake).step(0.0, &state, cmd);
            prop_assert_eq!(b.action, Action::Pass);
        }
    }

    /// Flat ground at the platform's own limits never brakes: the only
    /// change is the Jackal's speed step, held to 7.277 m/s² (0.9·ρ_max on
    /// the rear index; 0.1455 m/s per 20-ms period; its controller's 20 m/s²
    /// would lift the front wheels), and its turn rate where a hard turn at
    /// speed would make its controller's wheel envelope (|v| + 0.28169·|ω|
    /// ≤ 2 m/s, half of 0.37559 m × 1.5) scale the speed down faster than
    /// that: there the turn is cut to fit, never raised. The Husky's 3 m/s²
    /// is end-safe, so its commands pass unchanged.
    #[test]
    fn flat_ground_within_limits_only_limits_the_jackals_speed_steps((jackal, _s, heading, mv, mw, cv, cw) in case(), limit in any::<bool>()) {
        let (p, state, cmd) = build(jackal, 0.0, heading, mv, mw, cv, cw);
        let d = monitor(p, if limit { Mode::Limit } else { Mode::Brake }).step(0.0, &state, cmd);
        let step = 0.9 * 0.8 * 9.80665 * 0.131 / 0.1271 * 0.02;
        let v0 = state.twist.v_mps;
        let (v, w) = if jackal {
            let v = cmd.v_mps.clamp(v0 - step, v0 + step);
            let (h, top) = (0.5 * 0.37559 * 1.5, 2.0);
            let need = v.abs() + h * cmd.w_radps.abs();
            let scaled = v * top / need;
            let w = if need > top && (scaled < v0 - step || scaled > v0 + step) {
                ((top - v.abs()) / h).min(cmd.w_radps.abs()) * cmd.w_radps.signum()
            } else {
                cmd.w_radps
            };
            (v, w)
        } else {
            (cmd.v_mps, cmd.w_radps)
        };
        if close(v, cmd.v_mps) && close(w, cmd.w_radps) {
            prop_assert_eq!(d.action, Action::Pass, "{:?}", d);
        } else {
            prop_assert_eq!((d.action, d.reason), (Action::Limit, Reason::AccelerationLimited), "{:?}", d);
        }
        prop_assert!(close(d.output.v_mps, v) && close(d.output.w_radps, w), "{:?}, expected ({v}, {w})", d);
    }

    /// No input, however wild, panics; non-finite inputs brake.
    #[test]
    fn arbitrary_inputs_never_panic(
        now in prop::num::f64::ANY, stamp in prop::num::f64::ANY,
        v in prop::num::f64::ANY, w in prop::num::f64::ANY,
        slope in prop::num::f64::ANY, heading in prop::num::f64::ANY,
        cv in prop::num::f64::ANY, cw in prop::num::f64::ANY,
        mode in 0u8..3,
    ) {
        let mode = [Mode::Brake, Mode::Limit, Mode::Paper][mode as usize];
        let mut m = Monitor::new(presets::husky(), Settings { mode, ..Settings::default() }).unwrap();
        let s = MeasuredState { twist: Twist::new(v, w), attitude: Attitude::new(slope, heading), stamp_s: stamp };
        let d = m.step(now, &s, Twist::new(cv, cw));
        let all_finite = [now, stamp, v, w, slope, heading, cv, cw].iter().all(|x| x.is_finite());
        if !all_finite {
            // Never a hard stop from a speed it can estimate: the
            // controlled stop, no turn, toward zero from the measured speed
            // (paper mode brakes to (0, 0), as published).
            prop_assert_eq!(d.action, Action::Brake);
            prop_assert_eq!(d.output.w_radps, 0.0);
            if v.is_finite() {
                prop_assert!(d.output.v_mps * v >= 0.0 && d.output.v_mps.abs() <= v.abs(), "{:?} from {v}", d.output);
            } else {
                prop_assert_eq!(d.output, Twist::ZERO);
            }
        }
        prop_assert!(d.output.is_finite());
    }

    /// Issue 16: the output never outruns or reverses what was asked. Its
    /// turn rate lies between zero and the (saturated) command's; its speed
    /// between zero, the command's and the previous output's (the first
    /// tick: the measured speed's), so odometry noise can never drive the
    /// robot faster than asked, or the other way; a speed against the
    /// command's direction is only ever the ramp down of the previous
    /// output. Steps through noisy sequences in every mode.
    #[test]
    fn the_output_never_outruns_or_reverses_the_command(
        (jackal, slope, heading, mv, mw, cv, cw) in case(),
        mode in 0u8..2,
        later in proptest::collection::vec((-1.2..1.2f64, -1.2..1.2f64, -0.4..0.4f64, -1.0..1.0f64), 1..12),
    ) {
        let mode = [Mode::Brake, Mode::Limit][mode as usize];
        let (p, state, cmd) = build(jackal, slope, heading, mv, mw, cv, cw);
        let l = p.limits;
        let mut m = monitor(p, mode);
        let mut prev_out: Option<Twist> = None;
        let mut t = 0.0;
        let cmds = core::iter::once((cv, cw, 0.0, 0.0)).chain(later.iter().copied());
        for (k, (v, w, noise, jitter)) in cmds.enumerate() {
            let c = if k == 0 { cmd } else { Twist::new(v * l.v_max_mps, w * l.w_max_radps) };
            // The measured speed: the previous output plus odometry noise
            // (the first tick: the drawn state).
            let measured = match prev_out {
                Some(o) => Twist::new(o.v_mps + noise * l.v_max_mps, o.w_radps + noise),
                None => state.twist,
            };
            // The reading up to 40 ms old on half the ticks.
            let age = if k % 2 == 1 { 0.1 * noise.abs() } else { 0.0 };
            let s = MeasuredState { twist: measured, stamp_s: t - age, ..state };
            let d = m.step(t, &s, c);
            let sat = Twist::new(c.v_mps.clamp(-l.v_max_mps, l.v_max_mps), c.w_radps.clamp(-l.w_max_radps, l.w_max_radps));
            let o = d.output;
            prop_assert!(o.w_radps * sat.w_radps >= 0.0 && o.w_radps.abs() <= sat.w_radps.abs() + 1e-12,
                "turn {:?} vs command {:?}", o, sat);
            let base = prev_out.map_or(measured.v_mps, |p| p.v_mps);
            let lo = 0f64.min(sat.v_mps).min(base);
            let hi = 0f64.max(sat.v_mps).max(base);
            prop_assert!(o.v_mps >= lo - 1e-12 && o.v_mps <= hi + 1e-12,
                "speed {} outside [{lo}, {hi}] (command {}, previous {:?})", o.v_mps, sat.v_mps, prev_out);
            if o.v_mps * sat.v_mps < 0.0 {
                prop_assert!(o.v_mps.abs() <= base.abs() + 1e-12);
            }
            prev_out = Some(o);
            t += 0.02 + 0.01 * jitter;
        }
    }

    /// A fail-safe is the controlled stop at the last assessable scene's
    /// rates: from the measured speed (clamped between zero and the previous
    /// output) when that is still usable and fresh, else from the previous
    /// output —
    /// what `controlled_stop` gives at that scene, never (0, 0) from speed.
    #[test]
    fn a_fail_safe_ramps_like_the_controlled_stop_from_the_best_speed(
        (jackal, slope, heading, mv, mw, cv, cw) in case(),
        limit in any::<bool>(),
        which in 0u8..5,
    ) {
        let (p, state, cmd) = build(jackal, slope, heading, mv, mw, cv, cw);
        let mut m = monitor(p, if limit { Mode::Limit } else { Mode::Brake });
        let first = m.step(0.0, &state, cmd);
        let later = MeasuredState { stamp_s: 0.02, ..state };
        let from_measured = m.controlled_stop(0.02, &later);
        let from_output = m.controlled_stop(
            0.02,
            &MeasuredState { twist: Twist::new(first.output.v_mps, state.twist.w_radps), ..later },
        );
        let (bad, expected, exact) = match which {
            // Unusable speed: from the previous output.
            0 => (MeasuredState { twist: Twist::new(f64::NAN, 0.0), ..later }, from_output, false),
            1 => (MeasuredState { twist: Twist::new(100.0, 0.0), ..later }, from_output, false),
            2 => (MeasuredState { twist: Twist::new(f64::INFINITY, f64::NAN), stamp_s: -5.0, ..state }, from_output, false),
            // Usable speed, lost attitude: exactly the stop from it.
            3 => (MeasuredState { attitude: Attitude::new(f64::NAN, 0.0), ..later }, from_measured, true),
            // Stale by 5 s: the platform can have gained anything up to the
            // previous output since, so the stop ramps from that output.
            _ => (MeasuredState { stamp_s: -5.0, ..state }, from_output, false),
        };
        let d = m.step(0.02, &bad, cmd);
        prop_assert_eq!(d.class, rollguard_core::Class::Unknown);
        prop_assert_eq!(d.output.w_radps, 0.0);
        if exact {
            prop_assert!(close(d.output.v_mps, expected.v_mps),
                "fail-safe {:?}, controlled stop {:?} (first output {:?})", d.output, expected, first.output);
        } else {
            // The deceleration the platform is asked for: a ramp's, or its
            // own limit for (0, 0). The fail-safe reuses the first scene's
            // rates, which differ from `expected`'s only through the
            // turn-rate bound's dependence on speed: 5 % of the limit.
            let a_max = p.limits.accel_max_mps2;
            let rate = |out: Twist| {
                let dv = first.output.v_mps.abs() - out.v_mps.abs();
                if out.v_mps == 0.0 { a_max.min(dv / 0.02) } else { dv / 0.02 }
            };
            prop_assert!(rate(d.output) <= rate(expected) + 0.05 * a_max + 1e-9,
                "fail-safe {:?} brakes harder than the controlled stop {:?} (first output {:?})", d.output, expected, first.output);
        }
        prop_assert!(d.output.v_mps * first.output.v_mps >= 0.0 && d.output.v_mps.abs() <= first.output.v_mps.abs() + 1e-12);
    }
}
