//! `Monitor::step` on the Husky, both sound modes, three kinds of tick:
//! flat (safeable, the common case), a critical state whose command passes,
//! and a critical state whose command is rejected (brake: one extra check;
//! limit: the bisection), and a Jackal speeding up on a reading 20 ms old.
//! Run: `cargo bench -p rollguard-core --bench step`;
//! medians: `scripts/bench-medians.sh`.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use rollguard_core::{
    presets, Attitude, MeasuredState, Mode, ModelKind, Monitor, Platform, Settings, Twist,
};

fn state(slope_deg: f64, heading_deg: f64, v: f64, w: f64) -> MeasuredState {
    MeasuredState {
        twist: Twist::new(v, w),
        attitude: Attitude::new(slope_deg.to_radians(), heading_deg.to_radians()),
        stamp_s: 0.0,
    }
}

fn bench_platform(
    c: &mut Criterion,
    name: &str,
    platform: Platform,
    friction: f64,
    cases: &[(&str, MeasuredState, Twist, f64)],
) {
    for (mode, model) in [
        (Mode::Brake, ModelKind::LinearGraph),
        (Mode::Limit, ModelKind::LinearGraph),
        (Mode::Brake, ModelKind::RateLimited),
        (Mode::Limit, ModelKind::RateLimited),
    ] {
        let settings = Settings {
            mode,
            model,
            release_hold_s: 0.0,
            terrain_friction: friction,
            ..Settings::default()
        };
        let model_name = match model {
            ModelKind::LinearGraph => "lg",
            ModelKind::RateLimited => "rl",
        };
        for (case, s, cmd, age_s) in cases {
            let mut m = Monitor::new(platform, settings).unwrap();
            let mut t = 0.0;
            c.bench_function(
                &format!("step/{name}/{}/{model_name}/{case}", mode.as_str()),
                |b| {
                    b.iter(|| {
                        t += 0.02;
                        let s = MeasuredState {
                            stamp_s: t - age_s,
                            ..*s
                        };
                        black_box(m.step(black_box(t), black_box(&s), black_box(*cmd)))
                    })
                },
            );
        }
    }
}

fn benches(c: &mut Criterion) {
    let husky = [
        ("flat", state(0.0, 0.0, 0.8, 0.5), Twist::new(0.8, 0.5), 0.0),
        (
            "slope-critical-pass",
            state(42.0, 90.0, 1.0, 1.2),
            Twist::new(1.0, 1.2),
            0.0,
        ),
        (
            "slope-unsafe",
            state(46.0, 90.0, 0.5, 0.5),
            Twist::new(0.5, 0.5),
            0.0,
        ),
    ];
    bench_platform(c, "husky", presets::husky(), 1.0, &husky);
    // The Husky's wheel envelope keeps v·ω small: it only gets a command
    // rejected near its static limit, which needs terrain friction > 1.
    let husky_steep = [(
        "slope48-mu1.3-critical-reject",
        state(48.0, 90.0, 0.3, 0.5),
        Twist::new(0.5, 0.97),
        0.0,
    )];
    bench_platform(c, "husky", presets::husky(), 1.3, &husky_steep);
    let jackal = [
        (
            "slope-critical-reject",
            state(40.0, 90.0, 1.0, 2.5),
            Twist::new(1.0, 3.6),
            0.0,
        ),
        // Speeding up across 20°, the reading 20 ms old and slower than
        // the previous output: the tubes start from a span (two
        // predictions, hulled).
        (
            "slope20-accel-aged",
            state(20.0, 90.0, 0.5, 0.5),
            Twist::new(1.5, 0.5),
            0.02,
        ),
    ];
    bench_platform(c, "jackal", presets::jackal(), 1.0, &jackal);
}

criterion_group! {
    name = step;
    config = Criterion::default().measurement_time(std::time::Duration::from_secs(2)).warm_up_time(std::time::Duration::from_millis(500));
    targets = benches
}
criterion_main!(step);
