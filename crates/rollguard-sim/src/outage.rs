//! Sensor outages: the odometry, the IMU or both stop reaching the monitor
//! for a while (a driver that crashes, a loose cable, a CAN bus-off), as a
//! scenario's `[faults]` table draws them per trial.
//!
//! The monitor is then fed as the ROS node feeds it
//! (`rollguard_node::supervisor`): until the last reading of an input is
//! older than the node's timeout it is stepped with that reading, aged (its
//! own staleness check may already fail safe); past the timeout it takes
//! [`rollguard_core::Monitor::step_fail_safe`], the controlled stop from
//! the fresh odometry's speed where only the IMU is out, from its own last
//! output otherwise. The campaigns so drive the fail-safe itself, on
//! slopes, with tall payloads, mid-turn: the one stop no other trial
//! reaches.

use rollguard_core::{Attitude, MeasuredState};

use crate::sensors::SensorSample;

/// The node's default timeout of the odometry and the IMU
/// (`[node.timeouts]` `odom_s`, `imu_s` in `config/monitor.example.toml`),
/// s: a reading older than this makes it fail safe.
pub const NODE_SENSOR_TIMEOUT_S: f64 = 0.25;

/// Which inputs an outage silences.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OutageInputs {
    /// The wheel odometry (twist).
    Odometry,
    /// The IMU (attitude, gyro, accelerometer).
    Imu,
    /// Both.
    Both,
}

impl OutageInputs {
    /// Every value, in the order scenario files name them.
    pub const ALL: [Self; 3] = [Self::Odometry, Self::Imu, Self::Both];

    /// The name a scenario file uses.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Odometry => "odometry",
            Self::Imu => "imu",
            Self::Both => "both",
        }
    }

    /// The value a scenario file names `s`.
    pub fn parse(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|i| i.as_str() == s)
    }

    fn odometry(self) -> bool {
        self != Self::Imu
    }

    fn imu(self) -> bool {
        self != Self::Odometry
    }
}

/// One trial's outage.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SensorOutage {
    /// When it starts, s after the program starts.
    pub start_s: f64,
    /// How long it lasts, s.
    pub duration_s: f64,
    /// What it silences.
    pub inputs: OutageInputs,
    /// Age past which an input counts as failed, s (the node's timeout).
    pub stale_after_s: f64,
}

impl SensorOutage {
    /// Whether it is under way at `t_s` s after the program starts.
    pub fn active(&self, t_s: f64) -> bool {
        t_s >= self.start_s && t_s < self.start_s + self.duration_s
    }
}

/// What the monitor is given on one tick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Feed {
    /// A state to step with (fresh, or aged within the timeout), and the
    /// IMU sample to observe where the IMU delivered one.
    State {
        /// The state.
        state: MeasuredState,
        /// The IMU reading, where it is not silenced.
        imu: Option<SensorSample>,
    },
    /// An input is past its timeout: the fail-safe.
    FailSafe {
        /// Age of the oldest input, s.
        age_s: f64,
        /// The odometry's speed where the odometry is still fresh, m/s.
        measured_v_mps: Option<f64>,
    },
}

/// The last reading of each input that reached the monitor, and the outage
/// that withholds them (none: every reading passes straight through).
#[derive(Clone, Copy, Debug)]
pub struct SensorFeed {
    outage: Option<SensorOutage>,
    odometry: Option<SensorSample>,
    imu: Option<SensorSample>,
}

/// The state two readings give: the odometry's twist, the attitude the
/// IMU orientation implies (NaN where that is not a rotation: the monitor
/// fails safe), stamped with the older of the two.
fn state_of(odometry: &SensorSample, imu: &SensorSample) -> MeasuredState {
    MeasuredState {
        twist: odometry.odom,
        attitude: imu.attitude().unwrap_or(Attitude::new(f64::NAN, f64::NAN)),
        stamp_s: odometry.stamp_s.min(imu.stamp_s),
    }
}

impl SensorFeed {
    /// A feed that withholds what `outage` silences.
    pub fn new(outage: Option<SensorOutage>) -> Self {
        Self {
            outage,
            odometry: None,
            imu: None,
        }
    }

    /// What the monitor gets at world time `now_s`, `t_s` s into the
    /// program, when the sensors offer `sample` (the latest reading, None
    /// before the first).
    pub fn feed(&mut self, now_s: f64, t_s: f64, sample: Option<SensorSample>) -> Option<Feed> {
        let Some(outage) = self.outage else {
            return sample.map(|s| Feed::State {
                state: state_of(&s, &s),
                imu: Some(s),
            });
        };
        let out = outage.active(t_s);
        if !(out && outage.inputs.odometry()) {
            self.odometry = sample.or(self.odometry);
        }
        let imu_fresh = !(out && outage.inputs.imu());
        if imu_fresh {
            self.imu = sample.or(self.imu);
        }
        let (odometry, imu) = (self.odometry?, self.imu?);
        let odom_age_s = now_s - odometry.stamp_s;
        let imu_age_s = now_s - imu.stamp_s;
        let limit = outage.stale_after_s;
        if odom_age_s > limit || imu_age_s > limit {
            return Some(Feed::FailSafe {
                age_s: odom_age_s.max(imu_age_s),
                measured_v_mps: (odom_age_s <= limit).then_some(odometry.odom.v_mps),
            });
        }
        Some(Feed::State {
            state: state_of(&odometry, &imu),
            imu: imu_fresh.then_some(sample).flatten(),
        })
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use rollguard_core::Twist;

    fn sample(stamp_s: f64, v_mps: f64) -> SensorSample {
        SensorSample {
            stamp_s,
            odom: Twist::new(v_mps, 0.1),
            orientation: [0.0, 0.0, 0.0, 1.0],
            angular_rate_radps: [0.0; 3],
            specific_force_mps2: [0.0, 0.0, 9.81],
            wheel_spin_radps: (0.0, 0.0),
        }
    }

    fn outage(inputs: OutageInputs) -> SensorFeed {
        SensorFeed::new(Some(SensorOutage {
            start_s: 1.0,
            duration_s: 1.0,
            inputs,
            stale_after_s: 0.25,
        }))
    }

    #[test]
    fn both_silenced_ages_the_last_reading_then_fails_safe_without_a_speed() {
        let mut f = outage(OutageInputs::Both);
        // Before: fresh, and the IMU sample is observed.
        let Some(Feed::State { state, imu }) = f.feed(10.98, 0.98, Some(sample(10.96, 0.8))) else {
            panic!("fresh before the outage")
        };
        assert_eq!((state.stamp_s, imu.is_some()), (10.96, true));
        // 0.1 s in: the last reading, 0.14 s old, nothing observed.
        let Some(Feed::State { state, imu }) = f.feed(11.1, 1.1, Some(sample(11.08, 0.5))) else {
            panic!("within the timeout")
        };
        assert_eq!((state.stamp_s, state.twist.v_mps, imu), (10.96, 0.8, None));
        // 0.3 s in: 0.34 s old, past 0.25: the fail-safe, no speed.
        let fs = f.feed(11.3, 1.3, Some(sample(11.28, 0.5))).unwrap();
        let Feed::FailSafe {
            age_s,
            measured_v_mps,
        } = fs
        else {
            panic!("{fs:?}")
        };
        assert!((age_s - 0.34).abs() < 1e-9 && measured_v_mps.is_none());
        // Over: fresh again.
        assert!(matches!(
            f.feed(12.1, 2.1, Some(sample(12.08, 0.4))),
            Some(Feed::State { imu: Some(_), .. })
        ));
    }

    #[test]
    fn only_the_imu_silenced_fails_safe_from_the_fresh_odometrys_speed() {
        let mut f = outage(OutageInputs::Imu);
        f.feed(10.9, 0.9, Some(sample(10.88, 0.8)));
        let Some(Feed::FailSafe { measured_v_mps, .. }) =
            f.feed(11.3, 1.3, Some(sample(11.28, 0.6)))
        else {
            panic!("the IMU is 0.42 s old")
        };
        assert_eq!(measured_v_mps, Some(0.6));
    }

    #[test]
    fn only_the_odometry_silenced_keeps_observing_the_imu_until_the_timeout() {
        let mut f = outage(OutageInputs::Odometry);
        f.feed(10.9, 0.9, Some(sample(10.88, 0.8)));
        let Some(Feed::State { state, imu }) = f.feed(11.0, 1.0, Some(sample(10.98, 0.5))) else {
            panic!("within the timeout")
        };
        assert_eq!((state.twist.v_mps, state.stamp_s), (0.8, 10.88));
        assert_eq!(imu.map(|s| s.stamp_s), Some(10.98));
        assert!(matches!(
            f.feed(11.2, 1.2, Some(sample(11.18, 0.5))),
            Some(Feed::FailSafe {
                measured_v_mps: None,
                ..
            })
        ));
    }

    #[test]
    fn no_reading_yet_gives_nothing() {
        assert_eq!(outage(OutageInputs::Both).feed(0.0, 0.0, None), None);
        assert_eq!(SensorFeed::new(None).feed(0.0, 0.0, None), None);
    }

    #[test]
    fn without_an_outage_every_reading_passes_through_however_old() {
        let mut f = SensorFeed::new(None);
        let s = sample(1.0, 0.8);
        let Some(Feed::State { state, imu }) = f.feed(9.0, 8.0, Some(s)) else {
            panic!("a reading 8 s old is the monitor's own to judge")
        };
        assert_eq!((state.twist, state.stamp_s, imu), (s.odom, 1.0, Some(s)));
    }
}
