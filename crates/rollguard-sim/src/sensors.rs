//! What a real robot's sensors give the monitor: an IMU (orientation in a
//! gravity-aligned frame, angular rate, specific force) and wheel odometry,
//! with optional seeded noise and latency. The monitor never reads the
//! physics engine's state directly.

use std::collections::VecDeque;

use rapier3d::prelude::{Rotation, Vector};
use rollguard_core::math::G_MPS2;
use rollguard_core::{Attitude, Twist};

use crate::controller::DiffDrive;
use crate::rng::Rng;
use crate::vehicle::World;

/// Noise and latency of the simulated sensors.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SensorSettings {
    /// Odometry speed noise (1σ), m/s.
    pub odom_v_noise_mps: f64,
    /// Odometry turn-rate noise (1σ), rad/s.
    pub odom_w_noise_radps: f64,
    /// IMU orientation noise (1σ per axis), rad.
    pub attitude_noise_rad: f64,
    /// Age of every sample when it reaches the monitor, s.
    pub latency_s: f64,
    /// IMU specific-force noise (1σ per reading, x, y, z), m/s²: the ride a
    /// real chassis feels on real ground and the rigid simulated one does
    /// not (terrain texture, vibration), so that the monitor's observer sees
    /// what it would on a robot.
    pub imu_force_noise_mps2: [f64; 3],
    /// IMU angular-rate noise (1σ per axis), rad/s.
    pub imu_rate_noise_radps: f64,
}

impl SensorSettings {
    /// Perfect, instantaneous sensors.
    pub const IDEAL: Self = Self {
        odom_v_noise_mps: 0.0,
        odom_w_noise_radps: 0.0,
        attitude_noise_rad: 0.0,
        latency_s: 0.0,
        imu_force_noise_mps2: [0.0; 3],
        imu_rate_noise_radps: 0.0,
    };
}

/// One reading of all sensors.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SensorSample {
    /// When it was measured, s.
    pub stamp_s: f64,
    /// Wheel odometry.
    pub odom: Twist,
    /// IMU orientation (x, y, z, w), body to a z-up gravity-aligned frame.
    pub orientation: [f64; 4],
    /// IMU angular rate, body frame, rad/s.
    pub angular_rate_radps: [f64; 3],
    /// IMU specific force, body frame, m/s².
    pub specific_force_mps2: [f64; 3],
    /// Wheel spin rates (left, right), rad/s.
    pub wheel_spin_radps: (f64, f64),
}

impl SensorSample {
    /// The terrain attitude the IMU orientation implies.
    pub fn attitude(&self) -> Result<Attitude, rollguard_core::AttitudeError> {
        let q = self.orientation;
        Attitude::from_quaternion(q[0], q[1], q[2], q[3])
    }
}

/// The sensor suite of one trial (`Clone` copies the noise stream too, so
/// a copy draws the same noise as the original would).
#[derive(Clone, Debug)]
pub struct Sensors {
    settings: SensorSettings,
    rng: Rng,
    queue: VecDeque<SensorSample>,
    prev_linvel: Option<([f64; 3], f64)>,
}

impl Sensors {
    /// Sensors with their own noise stream.
    pub fn new(settings: SensorSettings, seed: u64) -> Self {
        Self {
            settings,
            rng: Rng::new(seed),
            queue: VecDeque::new(),
            prev_linvel: None,
        }
    }

    /// Takes a reading now.
    pub fn sample(&mut self, world: &World, drive: &DiffDrive) {
        let t = world.truth();
        let now = world.time_s();
        let s = &self.settings;
        let (wl, wr) = world.wheel_spin_radps();
        let mut odom = drive.odometry(wl, wr);
        odom.v_mps += s.odom_v_noise_mps * self.rng.normal();
        odom.w_radps += s.odom_w_noise_radps * self.rng.normal();
        let body = Rotation::from_xyzw(
            t.orientation[0] as f32,
            t.orientation[1] as f32,
            t.orientation[2] as f32,
            t.orientation[3] as f32,
        );
        // The sim's world z is the slope normal; a rotation about y by the
        // slope turns it into a gravity-aligned frame (DESIGN: x downhill).
        let tilt = Rotation::from_rotation_y(world.settings().slope_rad as f32);
        let noise = if s.attitude_noise_rad > 0.0 {
            let n = s.attitude_noise_rad;
            Rotation::from_scaled_axis(Vector::new(
                (n * self.rng.normal()) as f32,
                (n * self.rng.normal()) as f32,
                (n * self.rng.normal()) as f32,
            ))
        } else {
            Rotation::IDENTITY
        };
        let q = (tilt * body * noise).normalize();
        let inv = body.inverse();
        let w = inv
            * Vector::new(
                t.angvel_radps[0] as f32,
                t.angvel_radps[1] as f32,
                t.angvel_radps[2] as f32,
            );
        let accel = match self.prev_linvel {
            Some((v0, t0)) if now > t0 => [
                (t.linvel_mps[0] - v0[0]) / (now - t0),
                (t.linvel_mps[1] - v0[1]) / (now - t0),
                (t.linvel_mps[2] - v0[2]) / (now - t0),
            ],
            _ => [0.0; 3],
        };
        self.prev_linvel = Some((t.linvel_mps, now));
        let sa = world.settings().slope_rad.sin();
        let ca = world.settings().slope_rad.cos();
        let gravity = [G_MPS2 * sa, 0.0, -G_MPS2 * ca];
        let f_world = Vector::new(
            (accel[0] - gravity[0]) as f32,
            (accel[1] - gravity[1]) as f32,
            (accel[2] - gravity[2]) as f32,
        );
        let mut f = inv * f_world;
        // Drawn only when set, so scenarios without them keep their noise
        // sequence (and their golden results).
        for (k, sd) in s.imu_force_noise_mps2.iter().enumerate() {
            if *sd > 0.0 {
                f[k] += (sd * self.rng.normal()) as f32;
            }
        }
        let mut w = w;
        if s.imu_rate_noise_radps > 0.0 {
            for k in 0..3 {
                w[k] += (s.imu_rate_noise_radps * self.rng.normal()) as f32;
            }
        }
        self.queue.push_back(SensorSample {
            stamp_s: now,
            odom,
            orientation: [q.x as f64, q.y as f64, q.z as f64, q.w as f64],
            angular_rate_radps: [w.x as f64, w.y as f64, w.z as f64],
            specific_force_mps2: [f.x as f64, f.y as f64, f.z as f64],
            wheel_spin_radps: (wl, wr),
        });
        // Keep only what the latency can still reach.
        while self.queue.len() > 2
            && self
                .queue
                .get(1)
                .is_some_and(|s| s.stamp_s <= now - self.settings.latency_s)
        {
            self.queue.pop_front();
        }
    }

    /// The newest reading at least `latency_s` old at `now_s`.
    pub fn read(&self, now_s: f64) -> Option<SensorSample> {
        self.queue
            .iter()
            .rev()
            .find(|s| s.stamp_s <= now_s - self.settings.latency_s + 1e-9)
            .copied()
    }
}
