//! Checks of the simulator against the real robot (issue 9): what the
//! simulated chassis feels in straight runs and skid turns on flat ground
//! (the ride, against `ride-statistics.csv` of a real Husky A200), and how
//! it turns for the command sequence of a real Husky log (the kinematics,
//! against the log's lidar-ICP turn rate).
//!
//! Everything here drives the same [`World`] and [`DiffDrive`] a campaign
//! uses, with no monitor: the platform executes the commands as given.

use rollguard_core::{Platform, Twist};

use crate::controller::DiffDrive;
use crate::ride::ImuSample;
use crate::sensors::{SensorSettings, Sensors};
use crate::vehicle::{PhysicsSettings, World};

/// IMU sampling period of the ride check, s (the real logs' 100 Hz).
pub const IMU_PERIOD_S: f64 = 0.01;

/// Drives `platform` on flat ground from rest through `commands` (in time
/// order, each held from its start time, s, until the next; the last until
/// `duration_s`), sampling the IMU and the wheel speeds every
/// [`IMU_PERIOD_S`]. The physics' slope is ignored (flat ground).
pub fn drive_flat(
    platform: &Platform,
    physics: PhysicsSettings,
    commands: &[(f64, Twist)],
    duration_s: f64,
) -> Vec<ImuSample> {
    let physics = PhysicsSettings {
        slope_rad: 0.0,
        ..physics
    };
    let dt = physics.dt_s;
    let mut world = World::new(platform, physics, 0.0);
    let mut drive = DiffDrive::new(platform, dt);
    let mut sensors = Sensors::new(SensorSettings::IDEAL, 0);
    let r = platform.geometry.wheel_radius_m;
    // Settle with the wheels held.
    for _ in 0..((0.5 / dt).round() as usize) {
        drive.step(Twist::ZERO);
        world.set_wheel_targets(0.0, 0.0);
        world.step();
    }
    let t0 = world.time_s();
    let steps_per_sample = ((IMU_PERIOD_S / dt).round() as usize).max(1);
    let n = (duration_s / IMU_PERIOD_S).ceil() as usize;
    let mut out = Vec::with_capacity(n);
    sensors.sample(&world, &drive);
    // The commands are in time order: a cursor, not a search per sample.
    let mut next = 0;
    let mut cmd = Twist::ZERO;
    for _ in 0..n {
        let t = world.time_s() - t0;
        while next < commands.len() && commands[next].0 <= t + 1e-9 {
            cmd = commands[next].1;
            next += 1;
        }
        for _ in 0..steps_per_sample {
            let (l, rr) = drive.step(cmd);
            world.set_wheel_targets(l, rr);
            world.step();
        }
        sensors.sample(&world, &drive);
        if let Some(s) = sensors.read(world.time_s()) {
            let (wl, wr) = s.wheel_spin_radps;
            out.push(ImuSample {
                t_s: s.stamp_s - t0,
                f_mps2: s.specific_force_mps2,
                gyro_z_radps: s.angular_rate_radps[2],
                wheel_mps: (wl * r, wr * r),
            });
        }
    }
    out
}

/// How long [`static_tip_angle_deg`] holds the vehicle on its start slope
/// before ramping, s.
pub const STATIC_SETTLE_S: f64 = 1.0;

/// How fast [`static_tip_angle_deg`] tilts the plane from flat to its start
/// slope, deg/s.
pub const STATIC_TILT_TO_START_DEG_PER_S: f64 = 10.0;

/// The slope at which `platform`, at rest with its wheels held and facing
/// `yaw_rad` from the fall line, tips (one side's or end's wheels leave the
/// ground: chassis tilt past 3° from the slope), found by ramping the slope
/// up by 1°/s from `start_deg`, deg; NaN if it never tips below 75°.
///
/// The vehicle is set down on flat ground and the plane tilted to
/// `start_deg` at [`STATIC_TILT_TO_START_DEG_PER_S`], not set down on the
/// slope: set down 2 mm above a 34.8° side slope (6° below its tip angle),
/// the top-box Jackal with 8 contact sweeps can rock over and roll off
/// (the drop of its 37 kg is 0.7 J), and whether it does flips with the
/// start slope's last digits.
pub fn static_tip_angle_deg(
    platform: &Platform,
    physics: PhysicsSettings,
    yaw_rad: f64,
    start_deg: f64,
) -> f64 {
    let physics = PhysicsSettings {
        slope_rad: 0.0,
        ..physics
    };
    let mut w = World::new(platform, physics, yaw_rad);
    for _ in 0..((0.5 / physics.dt_s).round() as usize) {
        w.step();
    }
    let mut slope = 0.0;
    while slope < start_deg {
        slope = (slope + STATIC_TILT_TO_START_DEG_PER_S * physics.dt_s).min(start_deg);
        w.set_slope(slope.to_radians());
        w.step();
    }
    for _ in 0..((STATIC_SETTLE_S / physics.dt_s).round() as usize) {
        w.step();
    }
    let step_deg = physics.dt_s; // 1°/s
    slope = start_deg;
    while slope < 75.0 {
        w.set_slope(slope.to_radians());
        w.step();
        if w.truth().tilt_rad > 3f64.to_radians() {
            return slope;
        }
        slope += step_deg;
    }
    f64::NAN
}
