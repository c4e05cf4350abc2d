//! The benchmark's `Monitor::step` cases (benches/step.rs) in a plain loop,
//! for instruction counting: criterion runs a varying number of iterations,
//! this runs a fixed number, through one never-inlined `run_one` that
//! callgrind can toggle on.
//!
//! ```text
//! cargo build --release -p rollguard-core --example step_profile
//! valgrind --tool=callgrind --toggle-collect='*run_one*' \
//!     target/release/examples/step_profile brake/lg/flat 1000
//! ```
//!
//! Arguments: a case (`MODE/MODEL/CASE`, e.g. `limit/rl/jackal-reject`, or
//! `list`) and the number of calls (default 1000). Without arguments every
//! case runs once and prints its decision.

use std::hint::black_box;

use rollguard_core::{
    presets, Attitude, Decision, MeasuredState, Mode, ModelKind, Monitor, Platform, Settings, Twist,
};

fn state(slope_deg: f64, heading_deg: f64, v: f64, w: f64) -> MeasuredState {
    MeasuredState {
        twist: Twist::new(v, w),
        attitude: Attitude::new(slope_deg.to_radians(), heading_deg.to_radians()),
        stamp_s: 0.0,
    }
}

/// The benchmark's cases: (name, platform, terrain friction, state,
/// command, the reading's age in s).
fn cases() -> Vec<(&'static str, Platform, f64, MeasuredState, Twist, f64)> {
    vec![
        (
            "flat",
            presets::husky(),
            1.0,
            state(0.0, 0.0, 0.8, 0.5),
            Twist::new(0.8, 0.5),
            0.0,
        ),
        (
            "critical-pass",
            presets::husky(),
            1.0,
            state(42.0, 90.0, 1.0, 1.2),
            Twist::new(1.0, 1.2),
            0.0,
        ),
        (
            "unsafe",
            presets::husky(),
            1.0,
            state(46.0, 90.0, 0.5, 0.5),
            Twist::new(0.5, 0.5),
            0.0,
        ),
        (
            "husky-reject",
            presets::husky(),
            1.3,
            state(48.0, 90.0, 0.3, 0.5),
            Twist::new(0.5, 0.97),
            0.0,
        ),
        (
            "jackal-reject",
            presets::jackal(),
            1.0,
            state(40.0, 90.0, 1.0, 2.5),
            Twist::new(1.0, 3.6),
            0.0,
        ),
        (
            // Speeding up across 20°, the reading 20 ms old and slower than
            // the previous output: every tube starts from the span the
            // platform can be in (two predictions, hulled).
            "jackal-accel-aged",
            presets::jackal(),
            1.0,
            state(20.0, 90.0, 0.5, 0.5),
            Twist::new(1.5, 0.5),
            0.02,
        ),
    ]
}

const MODES: [(Mode, ModelKind, &str); 4] = [
    (Mode::Brake, ModelKind::LinearGraph, "brake/lg"),
    (Mode::Limit, ModelKind::LinearGraph, "limit/lg"),
    (Mode::Brake, ModelKind::RateLimited, "brake/rl"),
    (Mode::Limit, ModelKind::RateLimited, "limit/rl"),
];

#[inline(never)]
fn run_one(m: &mut Monitor, t: f64, s: &MeasuredState, cmd: Twist) -> Decision {
    m.step(black_box(t), black_box(s), black_box(cmd))
}

fn main() -> Result<(), String> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let wanted = args.first().map(String::as_str);
    let calls: usize = match args.get(1) {
        Some(n) => n.parse().map_err(|e| format!("calls {n:?}: {e}"))?,
        None => 1,
    };
    let mut found = false;
    for (mode, model, mode_name) in MODES {
        for (case, platform, friction, s, cmd, age_s) in cases() {
            let name = format!("{mode_name}/{case}");
            if wanted == Some("list") {
                println!("{name}");
                continue;
            }
            if wanted.is_some_and(|w| w != name) {
                continue;
            }
            found = true;
            let settings = Settings {
                mode,
                model,
                release_hold_s: 0.0,
                terrain_friction: friction,
                ..Settings::default()
            };
            let mut m = Monitor::new(platform, settings).map_err(|e| e.to_string())?;
            // As the benchmark: one monitor, the clock 20 ms on per call.
            let mut t = 0.0;
            let mut last = None;
            for _ in 0..calls {
                t += 0.02;
                let st = MeasuredState {
                    stamp_s: t - age_s,
                    ..s
                };
                last = Some(black_box(run_one(&mut m, t, &st, cmd)));
            }
            if let Some(d) = last {
                println!(
                    "{name:28} {:?} {:?} {} ({}, {})",
                    d.class, d.action, d.reason, d.output.v_mps, d.output.w_radps
                );
            }
        }
    }
    if !found && wanted != Some("list") {
        return Err(format!("no case {wanted:?}; `list` lists them"));
    }
    Ok(())
}
