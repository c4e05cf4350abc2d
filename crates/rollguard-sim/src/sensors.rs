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
    /// Gain of the orientation filter that makes the IMU's orientation
    /// (imu_filter_madgwick's `gain`, β, 1/s; its default is 0.1): the
    /// estimate turns with the body (a perfect gyro) and its "up" is pulled
    /// toward the accelerometer's specific force at 2β rad/s, so it leans
    /// into sustained accelerations (a skid turn, a stop) as a real filter
    /// does. 0: the orientation is the true one (noise aside), as before.
    pub attitude_filter_gain: f64,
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
        attitude_filter_gain: 0.0,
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
    /// The orientation filter's estimate and the true orientation at the
    /// last sample (gravity-aligned frame), when `attitude_filter_gain` > 0.
    filter: Option<(Rotation, Rotation, f64)>,
}

impl Sensors {
    /// Sensors with their own noise stream.
    pub fn new(settings: SensorSettings, seed: u64) -> Self {
        Self {
            settings,
            rng: Rng::new(seed),
            queue: VecDeque::new(),
            prev_linvel: None,
            filter: None,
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
        let q = if s.attitude_filter_gain > 0.0 {
            let truth_q = (tilt * body).normalize();
            let est = match self.filter {
                Some((est, prev_truth, t0)) if now > t0 => filtered(
                    est,
                    prev_truth,
                    truth_q,
                    f,
                    2.0 * s.attitude_filter_gain * (now - t0),
                ),
                Some((est, _, _)) => est,
                None => truth_q,
            };
            self.filter = Some((est, truth_q, now));
            (est * noise).normalize()
        } else {
            // As before the filter existed, bit for bit.
            (tilt * body * noise).normalize()
        };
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

/// One step of the orientation filter: `est` (body to the gravity-aligned
/// frame) turns as the body turned from `prev_truth` to `truth` (a perfect
/// gyro), then its "up" seen from the body is turned toward the measured
/// specific force `f` (body frame) by at most `max_step_rad`, the rate a
/// Madgwick filter's normalised gradient step allows. The correction never
/// overshoots the specific force's direction.
pub fn filtered(
    est: Rotation,
    prev_truth: Rotation,
    truth: Rotation,
    f: Vector,
    max_step_rad: f64,
) -> Rotation {
    let turned = (est * (prev_truth.inverse() * truth)).normalize();
    let Some(measured) = f.try_normalize() else {
        return turned;
    };
    let up = turned.inverse() * Vector::Z;
    let axis = up.cross(measured);
    let angle = f64::from(up.dot(measured).clamp(-1.0, 1.0)).acos();
    let Some(axis) = axis.try_normalize() else {
        return turned;
    };
    let step = angle.min(max_step_rad.max(0.0));
    // Turning the body-frame "up" toward `measured` about `axis` is turning
    // the body the other way under the estimated frame.
    (turned * Rotation::from_axis_angle(axis, -(step as f32))).normalize()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The tilt of `q`'s up from the gravity frame's, rad.
    fn tilt_rad(q: Rotation) -> f64 {
        f64::from((q * Vector::Z).dot(Vector::Z).clamp(-1.0, 1.0)).acos()
    }

    #[test]
    fn the_filter_holds_the_true_orientation_where_the_specific_force_is_gravity() {
        // Standing on 30°: the body's z axis is 30° from up and the
        // accelerometer reads g along the gravity frame's up.
        let truth = Rotation::from_rotation_y(30f32.to_radians());
        let f = truth.inverse() * Vector::new(0.0, 0.0, G_MPS2 as f32);
        let mut est = truth;
        for _ in 0..500 {
            est = filtered(est, truth, truth, f, 2.0 * 0.1 * 0.02);
        }
        assert!((tilt_rad(est) - 30f64.to_radians()).abs() < 1e-5);
    }

    #[test]
    fn the_filter_leans_into_a_sustained_turn_at_two_beta_and_stops_at_the_specific_force() {
        // Level, turning left with 2 m/s² toward the centre (1 m/s at
        // 2 rad/s): the specific force leans atan(2 / 9.81) = 11.52° from
        // up toward the centre (the body's +y). At β = 0.1 the estimate
        // moves 0.2 rad/s: 5.73° after 0.5 s, all 11.52° by 1.5 s.
        let level = Rotation::IDENTITY;
        let f = Vector::new(0.0, 2.0, G_MPS2 as f32);
        let (mut est, dt) = (level, 0.02);
        for _ in 0..25 {
            est = filtered(est, level, level, f, 2.0 * 0.1 * dt);
        }
        assert!(
            (tilt_rad(est).to_degrees() - 5.730).abs() < 0.01,
            "{}",
            tilt_rad(est).to_degrees()
        );
        for _ in 0..50 {
            est = filtered(est, level, level, f, 2.0 * 0.1 * dt);
        }
        let want = (2.0f64 / G_MPS2).atan().to_degrees();
        assert!((tilt_rad(est).to_degrees() - want).abs() < 0.01);
        // The estimated up, seen from the body, is the specific force's
        // direction: the filter believes the body is rolled right side down
        // (the turn's outside), so its "gravity" pulls toward the outside.
        let up_in_body = est.inverse() * Vector::Z;
        assert!(up_in_body.y > 0.19 && up_in_body.y < 0.21, "{up_in_body:?}");
    }
}
