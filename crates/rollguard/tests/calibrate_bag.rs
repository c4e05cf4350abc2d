//! `rollguard calibrate` on a robot's own bag (issues 11 and 16): topics
//! from a Clearpath node config, Twist or TwistStamped commands, a Husky's
//! four wheel joints, and the IMU's gyro as turn-rate truth when there is
//! no pose truth. The bag is synthesised here with a known β, gyro bias
//! and noise, beside a pose truth, so both fits can be held to the answer.

mod common;
use common::{json, rollguard};

use std::path::{Path, PathBuf};

use rollguard_bag::msgs::{
    encode_imu, encode_joint_state, encode_tf, encode_twist, encode_twist_stamped, imu_type,
    joint_state_type, tf_type, twist_stamped_type, twist_type,
};
use rollguard_bag::BagWriter;

fn repo(rel: &str) -> String {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(rel)
        .display()
        .to_string()
}

/// The truth the bag was made with.
const BETA_M: f64 = 1.0;
const WHEEL_RADIUS_M: f64 = 0.165;
/// The logging controller's effective track, m (wheel speeds from (v, w)).
const CONTROLLER_TRACK_M: f64 = 0.555;
const GYRO_BIAS_RADPS: f64 = 0.03;
const GYRO_NOISE_RADPS: f64 = 0.01;
const NS: &str = "/a200_0000";

/// A deterministic uniform in [-1, 1) (xorshift).
struct Noise(u64);
impl Noise {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
    /// About N(0, sd²): the sum of three uniforms (variance 1 each / 3).
    fn normal(&mut self, sd: f64) -> f64 {
        sd * (self.next() + self.next() + self.next())
    }
}

/// A Clearpath-layout bag at 50 Hz: `rest_s` at rest, then constant-command
/// steps of 4 s. The command on `{NS}/cmd_vel` (TwistStamped, Jazzy's
/// twist_mux input), or plain Twist when `plain`; the four wheel joints on
/// `{NS}/platform/joint_states` (a first-order lag of 0.1 s behind the
/// command); the IMU on `{NS}/sensors/imu_0/data` (gyro z = true turn rate
/// + bias + noise); the true pose on `/tf`.
fn write_bag(path: &Path, rest_s: f64, plain: bool) {
    let cmd_topic = format!("{NS}/cmd_vel");
    let joints_topic = format!("{NS}/platform/joint_states");
    let imu_topic = format!("{NS}/sensors/imu_0/data");
    let mut w = BagWriter::create(path).unwrap();
    w.add_topic(
        &cmd_topic,
        &if plain {
            twist_type()
        } else {
            twist_stamped_type()
        },
    )
    .unwrap();
    w.add_topic(&joints_topic, &joint_state_type()).unwrap();
    w.add_topic(&imu_topic, &imu_type()).unwrap();
    w.add_topic("/tf", &tf_type()).unwrap();
    let steps = [
        (0.0, 0.5),
        (0.0, 1.0),
        (0.5, 0.5),
        (0.0, -0.8),
        (0.4, -0.4),
        (0.0, 0.3),
        (0.8, 0.0),
        (0.3, 1.0),
        (0.0, -1.0),
        (0.6, -0.7),
    ];
    let dt = 0.02;
    let mut program: Vec<(f64, f64)> = vec![(0.0, 0.0); (rest_s / dt).round() as usize];
    for s in steps {
        program.extend(std::iter::repeat_n(s, 200));
    }
    let mut noise = Noise(0x9E37_79B9_7F4A_7C15);
    let (mut wl, mut wr) = (0.0f64, 0.0f64);
    let (mut yaw, mut x, mut y) = (0.0f64, 0.0f64, 0.0f64);
    for (k, (v, wc)) in program.into_iter().enumerate() {
        let t = 1.0 + k as f64 * dt;
        let half = 0.5 * CONTROLLER_TRACK_M * wc;
        let (tl, tr) = ((v - half) / WHEEL_RADIUS_M, (v + half) / WHEEL_RADIUS_M);
        let a = dt / 0.1;
        wl += a * (tl - wl);
        wr += a * (tr - wr);
        let w_true = WHEEL_RADIUS_M * (wr - wl) / BETA_M;
        let v_true = 0.5 * WHEEL_RADIUS_M * (wr + wl);
        yaw += w_true * dt;
        x += v_true * yaw.cos() * dt;
        y += v_true * yaw.sin() * dt;
        let cmd = if plain {
            encode_twist(v, wc)
        } else {
            encode_twist_stamped(t, "base_link", v, wc)
        };
        w.write(&cmd_topic, t, &cmd).unwrap();
        let jl = wl + 0.005 * noise.next();
        let jr = wr + 0.005 * noise.next();
        w.write(
            &joints_topic,
            t,
            &encode_joint_state(
                t,
                &[
                    "front_left_wheel_joint",
                    "front_right_wheel_joint",
                    "rear_left_wheel_joint",
                    "rear_right_wheel_joint",
                ],
                &[jl, jr, jl, jr],
            ),
        )
        .unwrap();
        let gz = w_true + GYRO_BIAS_RADPS + noise.normal(GYRO_NOISE_RADPS);
        w.write(
            &imu_topic,
            t,
            &encode_imu(
                t,
                "imu_0_link",
                [0.0, 0.0, 0.0, 1.0],
                [0.0, 0.0, gz],
                [0.0, 0.0, 9.81],
            ),
        )
        .unwrap();
        let (s, c) = (0.5 * yaw).sin_cos();
        w.write(
            "/tf",
            t,
            &encode_tf(t, "map", "base_link", [x, y, 0.0], [0.0, 0.0, s, c]),
        )
        .unwrap();
    }
    w.finish().unwrap();
}

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("rollguard-calibrate-bag-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn beta(j: &serde_json::Value) -> f64 {
    j["beta_all_steps"]["beta_m"].as_f64().unwrap_or(f64::NAN)
}

#[test]
fn a_clearpath_bag_calibrates_from_its_imu_gyro_as_well_as_from_a_pose() {
    let bag = temp("clearpath.mcap");
    write_bag(&bag, 3.0, false);
    let bag = bag.display().to_string();
    let config = repo("config/husky-a200-jazzy.toml");
    let r = WHEEL_RADIUS_M.to_string();
    let base = [
        "calibrate",
        &bag,
        "--config",
        &config,
        "--wheel-radius-m",
        &r,
    ];
    // The IMU's gyro (the config's imu topic) as truth.
    let mut args = base.to_vec();
    args.push("--json");
    let (code, out, err) = rollguard(&args);
    assert_eq!(code, 0, "{err}");
    let gyro = json(&out);
    let truth = &gyro["command_mapping"][0]["truth"];
    assert_eq!(truth["source"], "imu_gyro", "{truth}");
    let bias = truth["bias_radps"].as_f64().unwrap();
    assert!((bias - GYRO_BIAS_RADPS).abs() < 0.002, "bias {bias}");
    assert_eq!(truth["rest_samples"], 150);
    // The pose truth of the same bag.
    args.extend(["--truth-topic", "/tf"]);
    let (code, out, err) = rollguard(&args);
    assert_eq!(code, 0, "{err}");
    let pose = json(&out);
    assert_eq!(pose["command_mapping"][0]["truth"]["source"], "pose");
    let (bg, bp) = (beta(&gyro), beta(&pose));
    println!("beta: gyro {bg}, pose {bp}, true {BETA_M}; bias {bias}");
    assert!((bp - BETA_M).abs() < 0.01, "pose beta {bp}");
    assert!((bg - BETA_M).abs() < 0.01, "gyro beta {bg}");
    // The text output says which truth was used and what was removed.
    let (code, out, err) = rollguard(&base);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("turn-rate truth is the IMU gyro, bias +0.03"),
        "{out}"
    );
}

#[test]
fn a_gyro_without_a_rest_period_says_its_bias_was_not_removed() {
    let bag = temp("no-rest.mcap");
    write_bag(&bag, 0.0, true);
    let bag = bag.display().to_string();
    let r = WHEEL_RADIUS_M.to_string();
    let cmd = format!("{NS}/cmd_vel");
    let (code, out, err) = rollguard(&[
        "calibrate",
        &bag,
        "--cmd-topic",
        &cmd,
        "--wheels-topic",
        "a200_0000/platform/joint_states",
        "--truth-topic",
        "/a200_0000/sensors/imu_0/data",
        "--wheel-radius-m",
        &r,
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("no rest period"), "{out}");
    assert!(out.contains("no bias was removed"), "{out}");
}

#[test]
fn a_bag_without_the_named_topics_names_what_it_has_and_the_flag() {
    let bag = temp("named.mcap");
    write_bag(&bag, 1.0, false);
    let bag = bag.display().to_string();
    // The simulator's default topics are not in a Clearpath bag.
    let (code, _, err) = rollguard(&["calibrate", &bag]);
    assert_eq!(code, 2);
    assert!(err.contains("no executed command"), "{err}");
    assert!(err.contains("--cmd-topic"), "{err}");
    assert!(
        err.contains("/a200_0000/cmd_vel [geometry_msgs/msg/TwistStamped]"),
        "{err}"
    );
    // A topic of the wrong type.
    let (code, _, err) = rollguard(&[
        "calibrate",
        &bag,
        "--cmd-topic",
        "/tf",
        "--wheels-topic",
        "/a200_0000/platform/joint_states",
    ]);
    assert_eq!(code, 2);
    assert!(
        err.contains("topic `/tf` is tf2_msgs/msg/TFMessage, expected the executed command"),
        "{err}"
    );
}
