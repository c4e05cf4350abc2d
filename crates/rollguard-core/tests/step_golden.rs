//! Every decision of `Monitor::step` on a fixed, seeded corpus, held to the
//! decisions recorded in `tests/data/step_golden.txt` bit for bit.
//!
//! The golden was written by the code before the speed work of issue 12
//! part 5 (commit 690d5ce plus this test): an optimisation of the check must
//! change no decision. Each line is one episode (a fresh monitor stepped a
//! few ticks, so holds, the release cap, the ramps' memory and the
//! measured-load observer are exercised) and the FNV-1a hash of the
//! `Debug` text of every `Decision` it returned: class, action, output,
//! scale, reason and every diagnostic index, each `f64` printed exactly
//! (Rust's shortest round-trip form).
//!
//! The corpus: the Husky, the Jackal and three payload presets (the numbers
//! of platforms/husky-mast.toml, jackal-top-box.toml and
//! husky-ur5e-reaching.toml), brake, limit and paper mode, both motion
//! models, slopes 0–50°, every heading, speeds and turn rates up to beyond
//! the limits, terrain friction 0.6–1.3, with and without release holds,
//! and the benchmark's own cases.
//!
//! A change that is meant to change decisions regenerates the file with
//! `ROLLGUARD_WRITE_STEP_GOLDEN=1 cargo test -p rollguard-core --test
//! step_golden` and says why in its commit.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use rollguard_core::{
    presets, Attitude, Decision, MeasuredState, Mode, ModelKind, Monitor, Payload, Platform,
    Settings, Twist,
};

const GOLDEN_PATH: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/step_golden.txt");

/// Random episodes in the corpus.
const EPISODES: usize = 2000;
/// Ticks per random episode.
const TICKS: usize = 8;

/// splitmix64: a fixed, dependency-free stream.
struct Rng(u64);

impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }
    fn pick(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }
    fn chance(&mut self, p: f64) -> bool {
        self.unit() < p
    }
}

fn payload(mass_kg: f64, cg_m: [f64; 3], inertia_kgm2: [f64; 3]) -> Payload {
    Payload {
        mass_kg,
        cg_m,
        inertia_kgm2,
        mass_uncertainty_rel: 0.15,
        cg_uncertainty_m: [0.05, 0.03, 0.08],
    }
}

/// The platforms: the presets and three payload presets (numbers from
/// their platforms/*.toml files).
fn platforms() -> Vec<(&'static str, Platform)> {
    let husky = presets::husky();
    let jackal = presets::jackal();
    let with = |p: &Platform, pl: Payload| p.with_payload(&pl).expect("payload preset is valid");
    vec![
        ("husky", husky),
        ("jackal", jackal),
        (
            "husky-mast",
            with(
                &husky,
                payload(11.53, [0.0, 0.0, 1.442], [0.35, 0.35, 0.03]),
            ),
        ),
        (
            "jackal-top-box",
            with(&jackal, payload(20.0, [0.0, 0.0, 0.3475], [0.2, 0.25, 0.3])),
        ),
        (
            "husky-ur5e-reaching",
            with(&husky, payload(21.7, [0.669, 0.067, 0.484], [0.0; 3])),
        ),
    ]
}

fn fnv1a(hash: &mut u64, bytes: &[u8]) {
    for &b in bytes {
        *hash ^= u64::from(b);
        *hash = hash.wrapping_mul(0x0100_0000_01b3);
    }
}

/// A speed or turn-rate value: mostly within the limit, sometimes at it,
/// beyond it or zero.
fn value(rng: &mut Rng, limit: f64) -> f64 {
    match rng.pick(10) {
        0 => 0.0,
        1 => limit * if rng.chance(0.5) { 1.0 } else { -1.0 },
        2 => rng.range(-1.5, 1.5) * limit,
        _ => rng.range(-1.0, 1.0) * limit,
    }
}

struct Corpus {
    lines: Vec<String>,
    reasons: BTreeMap<&'static str, usize>,
    steps: usize,
}

impl Corpus {
    fn episode(&mut self, label: String, decisions: &[Decision]) {
        let mut hash = 0xcbf2_9ce4_8422_2325;
        let mut text = String::new();
        for d in decisions {
            text.clear();
            write!(text, "{d:?}").expect("writing to a String");
            fnv1a(&mut hash, text.as_bytes());
            *self.reasons.entry(d.reason.code()).or_default() += 1;
        }
        self.steps += decisions.len();
        self.lines.push(format!("{label} {hash:016x}"));
    }
}

fn state(slope_deg: f64, heading_deg: f64, v: f64, w: f64, t: f64) -> MeasuredState {
    MeasuredState {
        twist: Twist::new(v, w),
        attitude: Attitude::new(slope_deg.to_radians(), heading_deg.to_radians()),
        stamp_s: t,
    }
}

/// The benchmark's cases (benches/step.rs), ten ticks each, as it runs them.
fn bench_episodes(corpus: &mut Corpus) {
    let husky = presets::husky();
    let jackal = presets::jackal();
    let cases = [
        ("flat", husky, 1.0, (0.0, 0.0, 0.8, 0.5), (0.8, 0.5)),
        (
            "critical-pass",
            husky,
            1.0,
            (42.0, 90.0, 1.0, 1.2),
            (1.0, 1.2),
        ),
        ("unsafe", husky, 1.0, (46.0, 90.0, 0.5, 0.5), (0.5, 0.5)),
        (
            "husky-reject",
            husky,
            1.3,
            (48.0, 90.0, 0.3, 0.5),
            (0.5, 0.97),
        ),
        (
            "jackal-reject",
            jackal,
            1.0,
            (40.0, 90.0, 1.0, 2.5),
            (1.0, 3.6),
        ),
    ];
    for (mode, model) in [
        (Mode::Brake, ModelKind::LinearGraph),
        (Mode::Limit, ModelKind::LinearGraph),
        (Mode::Brake, ModelKind::RateLimited),
        (Mode::Limit, ModelKind::RateLimited),
    ] {
        for (name, platform, friction, (a, h, v, w), (cv, cw)) in cases {
            let settings = Settings {
                mode,
                model,
                release_hold_s: 0.0,
                terrain_friction: friction,
                ..Settings::default()
            };
            let mut m = Monitor::new(platform, settings).expect("bench settings are valid");
            let mut t = 0.0;
            let decisions: Vec<Decision> = (0..10)
                .map(|_| {
                    t += 0.02;
                    m.step(t, &state(a, h, v, w, t), Twist::new(cv, cw))
                })
                .collect();
            corpus.episode(
                format!("bench/{}/{model:?}/{name}", mode.as_str()),
                &decisions,
            );
        }
    }
}

fn random_episodes(corpus: &mut Corpus) {
    let platforms = platforms();
    let mut rng = Rng(0x5EED_0012_0005);
    for e in 0..EPISODES {
        let (pname, platform) = platforms[rng.pick(platforms.len())];
        let mode = match rng.pick(10) {
            0 => Mode::Paper,
            1..=4 => Mode::Brake,
            _ => Mode::Limit,
        };
        let model = if rng.chance(0.5) {
            ModelKind::LinearGraph
        } else {
            ModelKind::RateLimited
        };
        let terrain_friction = rng.range(0.6, 1.3);
        let hold_s = if rng.chance(0.5) { 0.0 } else { 0.3 };
        let settings = Settings {
            mode,
            model,
            terrain_friction,
            release_hold_s: hold_s,
            // Limit mode's hold was release_hold_s until it had a key of
            // its own: the same value keeps the corpus's decisions.
            limit_stop_hold_s: hold_s,
            ..Settings::default()
        };
        let mut m = Monitor::new(platform, settings).expect("corpus settings are valid");
        let l = platform.limits;
        // A steep slope half of the time: the interesting decisions live there.
        let mut slope = if rng.chance(0.5) {
            rng.range(25.0, 50.0)
        } else {
            rng.range(0.0, 50.0)
        };
        let mut heading = rng.range(-180.0, 180.0);
        let mut v = value(&mut rng, l.v_max_mps);
        let mut w = value(&mut rng, l.w_max_radps);
        let mut cmd = Twist::new(value(&mut rng, l.v_max_mps), value(&mut rng, l.w_max_radps));
        let mut t = rng.range(0.0, 100.0);
        // The gyro's roll and pitch rates draw from a stream of their own,
        // so the rest of each episode is what it was before they were fed.
        let mut gyro_rng = Rng(0x6E70_0000_0000 ^ e as u64);
        let mut decisions = Vec::with_capacity(TICKS);
        for _ in 0..TICKS {
            // Either hold still (holds and the release cap act) or move on.
            match rng.pick(4) {
                0 => {}
                1 => cmd = Twist::new(value(&mut rng, l.v_max_mps), value(&mut rng, l.w_max_radps)),
                2 => {
                    // The platform follows the last output.
                    if let Some(d) = decisions.last() {
                        let d: &Decision = d;
                        v = d.output.v_mps;
                        w = d.output.w_radps;
                    }
                }
                _ => {
                    slope = (slope + rng.range(-2.0, 2.0)).clamp(0.0, 50.0);
                    heading += rng.range(-10.0, 10.0);
                    v = value(&mut rng, l.v_max_mps);
                    w = value(&mut rng, l.w_max_radps);
                }
            }
            if rng.chance(0.3) {
                // The IMU's lateral specific force: the model's own load
                // plus up to 2 m/s² it misses.
                let lateral = v * w
                    + 9.80665 * slope.to_radians().sin() * heading.to_radians().sin()
                    + rng.range(-2.0, 2.0);
                m.observe_specific_force(t, [0.0, lateral, 9.0])
                    .expect("a plausible specific force");
            }
            if gyro_rng.chance(0.3) {
                // The chassis rocking: roll and pitch rates up to 1 rad/s
                // (a braked Husky pitching onto its front wheels reads about
                // 1), the yaw rate the odometry's (so only the tilt loads
                // are new).
                let (p, q) = (gyro_rng.range(-1.0, 1.0), gyro_rng.range(-1.0, 1.0));
                m.observe_angular_velocity(t, [p, q, w])
                    .expect("a plausible angular velocity");
            }
            t += if rng.chance(0.9) {
                0.02
            } else {
                rng.range(0.0, 0.1)
            };
            // The reading up to 60 ms old a third of the time (its own
            // stream too): the stop ramps from what the platform can have
            // gained since.
            let age_s = if gyro_rng.chance(0.3) {
                gyro_rng.range(0.0, 0.06)
            } else {
                0.0
            };
            decisions.push(m.step(t, &state(slope, heading, v, w, t - age_s), cmd));
        }
        corpus.episode(
            format!("{e} {pname} {} {model:?}", mode.as_str()),
            &decisions,
        );
    }
}

#[test]
fn step_decisions_match_the_golden_bit_for_bit() {
    let mut corpus = Corpus {
        lines: Vec::new(),
        reasons: BTreeMap::new(),
        steps: 0,
    };
    bench_episodes(&mut corpus);
    random_episodes(&mut corpus);
    println!("{} steps; reasons: {:?}", corpus.steps, corpus.reasons);
    // The corpus reaches every decision of the sound modes.
    for code in [
        "safeable",
        "command_recoverable",
        "command_limited",
        "command_unrecoverable",
        "unrecoverable",
        "cannot_stop_on_slope",
        "drive_under_cg",
        "risk_lowering",
        "steered_stop",
        "release_hold",
        "acceleration_limited",
        "command_saturated",
    ] {
        assert!(
            corpus.reasons.get(code).is_some_and(|&n| n > 0),
            "the corpus never reaches {code}: {:?}",
            corpus.reasons
        );
    }
    let got = corpus.lines.join("\n") + "\n";
    if std::env::var_os("ROLLGUARD_WRITE_STEP_GOLDEN").is_some() {
        std::fs::create_dir_all(
            std::path::Path::new(GOLDEN_PATH)
                .parent()
                .expect("the golden has a folder"),
        )
        .expect("creating tests/data");
        std::fs::write(GOLDEN_PATH, &got).expect("writing the golden");
        return;
    }
    let want = std::fs::read_to_string(GOLDEN_PATH)
        .unwrap_or_else(|e| panic!("{GOLDEN_PATH}: {e} (ROLLGUARD_WRITE_STEP_GOLDEN=1 writes it)"));
    let differ: Vec<(&str, &str)> = got
        .lines()
        .zip(want.lines())
        .filter(|(g, w)| g != w)
        .take(10)
        .collect();
    assert_eq!(
        got.lines().count(),
        want.lines().count(),
        "episode count differs from the golden"
    );
    assert!(
        differ.is_empty(),
        "decisions differ from the golden (got, want), first 10: {differ:#?}"
    );
}
