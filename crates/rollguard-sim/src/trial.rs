//! One trial: a vehicle on a slope, an autonomy program, the monitor (or
//! none) in between, run until the time is up or the vehicle rolls over.
//!
//! Loop per monitor tick (default 20 ms): read the (delayed, noisy) sensors,
//! ask the autonomy for a command, call [`Monitor::step`] exactly as the ROS
//! node does, queue the output behind the actuation latency; then run the
//! physics steps of the tick, the platform's controller stepping with each.

use std::collections::VecDeque;
use std::time::Instant;

use rollguard_core::baselines::Baseline;
use rollguard_core::{Action, Class, MeasuredState, Mode, Monitor, Platform, Settings, Twist};

use crate::autonomy::{Autonomy, Program};
use crate::controller::DiffDrive;
use crate::sensors::{SensorSettings, Sensors};
use crate::vehicle::{PhysicsSettings, RollDirection, World};

/// Which monitor runs in the loop.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum MonitorChoice {
    /// None: commands go straight to the platform.
    Off,
    /// The published check.
    Paper,
    /// The sound check, braking.
    Brake,
    /// The sound check, limiting.
    Limit,
    /// Baseline: ArduPilot's lateral-acceleration cap
    /// (`rollguard_core::baselines`).
    LateralAccel,
    /// Baseline: stop while tilted (Stretch firmware's 10 deg).
    TiltStop,
    /// Baseline: hector_stability_assistance's force-angle speed scaling.
    Fasm,
}

impl MonitorChoice {
    /// Every mode, in report order.
    pub const ALL: [Self; 7] = [
        Self::Off,
        Self::LateralAccel,
        Self::TiltStop,
        Self::Fasm,
        Self::Paper,
        Self::Brake,
        Self::Limit,
    ];

    /// What a campaign runs unless told otherwise.
    pub const DEFAULT: [Self; 4] = [Self::Off, Self::Paper, Self::Brake, Self::Limit];

    /// Lower-case name.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Off => "off",
            Self::Paper => "paper",
            Self::Brake => "brake",
            Self::Limit => "limit",
            Self::LateralAccel => "lateral-accel",
            Self::TiltStop => "tilt-stop",
            Self::Fasm => "fasm",
        }
    }

    /// Parses a name.
    pub fn parse(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|m| m.as_str() == s)
    }

    fn mode(self) -> Option<Mode> {
        match self {
            Self::Off => None,
            Self::Paper => Some(Mode::Paper),
            Self::Brake => Some(Mode::Brake),
            Self::Limit => Some(Mode::Limit),
            Self::LateralAccel | Self::TiltStop | Self::Fasm => None,
        }
    }
}

/// Everything one trial needs.
#[derive(Clone, Debug)]
pub struct TrialSpec {
    /// The simulated vehicle (possibly perturbed from the nominal).
    pub truth_platform: Platform,
    /// What the monitor believes (the nominal platform file).
    pub monitor_platform: Platform,
    /// Monitor settings for the sound modes; paper mode uses the paper's.
    pub monitor_settings: Settings,
    /// Which monitor.
    pub monitor: MonitorChoice,
    /// Physics.
    pub physics: PhysicsSettings,
    /// Sensors.
    pub sensors: SensorSettings,
    /// Actuation latency from monitor output to the platform controller, s.
    pub actuation_latency_s: f64,
    /// Start yaw = heading from the fall line, rad.
    pub start_yaw_rad: f64,
    /// The autonomy program.
    pub program: Program,
    /// Time with zero command before the program starts, s.
    pub settle_s: f64,
    /// Program duration, s.
    pub duration_s: f64,
    /// Rollover when the chassis up axis is this far from the slope normal, rad.
    pub rollover_tilt_rad: f64,
    /// Monitor tick, s.
    pub tick_s: f64,
    /// Seed of the sensor noise.
    pub noise_seed: u64,
    /// Keep a per-tick trace (for plots and logs).
    pub record_trace: bool,
}

/// One tick of a trace.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TracePoint {
    /// Time since the program started, s.
    pub t_s: f64,
    /// Position in the slope plane (x downhill), m.
    pub x_m: f64,
    /// Position across the slope, m.
    pub y_m: f64,
    /// Height above the slope plane, m.
    pub z_m: f64,
    /// Chassis orientation (x, y, z, w) in the slope frame.
    pub orientation: [f64; 4],
    /// Heading from the fall line, rad.
    pub yaw_rad: f64,
    /// True tilt from the slope normal, deg.
    pub tilt_deg: f64,
    /// Monitor's index now (NaN when off or unknown).
    pub index_now: f64,
    /// Monitor's peak predicted index of the proposed command.
    pub peak_index: f64,
    /// Class (None when off).
    pub class: Option<Class>,
    /// Action (Pass when off).
    pub action: Action,
    /// The autonomy's command.
    pub command: Twist,
    /// What was sent to the platform.
    pub output: Twist,
    /// What the sensors gave the monitor.
    pub sample: Option<crate::sensors::SensorSample>,
    /// The full decision (None when off).
    pub decision: Option<rollguard_core::Decision>,
}

/// What a trial came to.
#[derive(Clone, Debug, PartialEq)]
pub struct TrialResult {
    /// The vehicle rolled over.
    pub rolled: bool,
    /// When (since the program started), s.
    pub roll_time_s: Option<f64>,
    /// Over which tip line it went.
    pub roll_direction: Option<RollDirection>,
    /// Largest tilt from the slope normal, deg.
    pub max_tilt_deg: f64,
    /// Time with at least one wheel off the ground, s.
    pub liftoff_s: f64,
    /// Path length of the chassis, m.
    pub distance_m: f64,
    /// Simulated program time, s.
    pub sim_time_s: f64,
    /// Time in each class (safeable, critical, unsafe, unknown), s.
    pub class_time_s: [f64; 4],
    /// Fraction of ticks whose command was changed.
    pub intervention_fraction: f64,
    /// Waypoints reached / total (waypoint programs).
    pub waypoints: (usize, usize),
    /// Physics steps run.
    pub physics_steps: u64,
    /// Wall time, s.
    pub wall_s: f64,
    /// The trace, if asked for.
    pub trace: Vec<TracePoint>,
}

fn class_index(c: Class) -> usize {
    match c {
        Class::Safeable => 0,
        Class::Critical => 1,
        Class::Unsafe => 2,
        Class::Unknown => 3,
    }
}

/// Why a trial could not start.
#[derive(Debug, thiserror::Error)]
pub enum TrialError {
    /// The monitor rejected its platform or settings.
    #[error("monitor setup: {0}")]
    Monitor(#[from] rollguard_core::SetupError),
}

impl TrialSpec {
    /// The settings the trial's monitor runs with (`None` unmonitored):
    /// paper mode uses the paper's, with this trial's latency.
    pub fn effective_settings(&self) -> Option<Settings> {
        match self.monitor.mode()? {
            Mode::Paper => Some(Settings {
                latency_s: self.monitor_settings.latency_s,
                ..Settings::paper()
            }),
            mode => Some(Settings {
                mode,
                ..self.monitor_settings
            }),
        }
    }
}

/// What sits between the autonomy and the platform. One per trial, on the
/// stack: the size difference between the variants costs nothing.
#[allow(clippy::large_enum_variant)]
enum Guard {
    Rollguard(Monitor),
    Baseline(Baseline),
}

/// Runs one trial.
pub fn run_trial(spec: &TrialSpec) -> Result<TrialResult, TrialError> {
    let wall = Instant::now();
    let mut monitor = match (spec.monitor, spec.effective_settings()) {
        (MonitorChoice::LateralAccel, _) => Some(Guard::Baseline(Baseline::lateral_accel())),
        (MonitorChoice::TiltStop, _) => Some(Guard::Baseline(Baseline::tilt_stop())),
        (MonitorChoice::Fasm, _) => Some(Guard::Baseline(Baseline::fasm(&spec.monitor_platform))),
        (_, None) => None,
        (_, Some(s)) => Some(Guard::Rollguard(Monitor::new(spec.monitor_platform, s)?)),
    };
    let dt = spec.physics.dt_s;
    let mut world = World::new(&spec.truth_platform, spec.physics, spec.start_yaw_rad);
    let mut drive = DiffDrive::new(&spec.truth_platform, dt);
    let mut sensors = Sensors::new(spec.sensors, spec.noise_seed);
    let mut autonomy = Autonomy::new(spec.program.clone());
    let steps_per_tick = ((spec.tick_s / dt).round() as u64).max(1);
    let tick = steps_per_tick as f64 * dt;
    let mut pending: VecDeque<(f64, Twist)> = VecDeque::new();
    let mut applied = Twist::ZERO;
    let mut physics_steps = 0u64;

    // Settle on the slope with the wheels held.
    let settle_steps = (spec.settle_s / dt).round() as u64;
    for _ in 0..settle_steps {
        drive.step(Twist::ZERO);
        world.set_wheel_targets(0.0, 0.0);
        world.step();
        physics_steps += 1;
    }
    let t0 = world.time_s();
    let mut result = TrialResult {
        rolled: false,
        roll_time_s: None,
        roll_direction: None,
        max_tilt_deg: 0.0,
        liftoff_s: 0.0,
        distance_m: 0.0,
        sim_time_s: 0.0,
        class_time_s: [0.0; 4],
        intervention_fraction: 0.0,
        waypoints: (0, autonomy.waypoint_count()),
        physics_steps: 0,
        wall_s: 0.0,
        trace: Vec::new(),
    };
    let n_ticks = (spec.duration_s / tick).ceil() as u64;
    let mut interventions = 0u64;
    let mut ticks = 0u64;
    let mut last_xy = {
        let p = world.truth().position_m;
        [p[0], p[1]]
    };
    for _ in 0..n_ticks {
        let now = world.time_s();
        let t = now - t0;
        sensors.sample(&world, &drive);
        let truth = world.truth();
        let command = autonomy.command(t, &truth);
        let sample = sensors.read(now);
        let decision = monitor.as_mut().map(|guard| {
            if let (Guard::Rollguard(m), Some(s)) = (&mut *guard, sample) {
                // A rejected sample makes the monitor fail safe by itself.
                let _ = m.observe_specific_force(s.stamp_s, s.specific_force_mps2);
            }
            let state = match sample {
                Some(s) => MeasuredState {
                    twist: s.odom,
                    attitude: s
                        .attitude()
                        .unwrap_or(rollguard_core::Attitude::new(f64::NAN, f64::NAN)),
                    stamp_s: s.stamp_s,
                },
                // No reading yet: an infinitely old one (fails safe).
                None => MeasuredState {
                    twist: Twist::ZERO,
                    attitude: rollguard_core::Attitude::LEVEL,
                    stamp_s: f64::NEG_INFINITY,
                },
            };
            match guard {
                Guard::Rollguard(m) => m.step(now, &state, command),
                Guard::Baseline(b) => b.step(&state, command),
            }
        });
        let output = decision.map_or(command, |d| d.output);
        if decision.is_some_and(|d| d.intervened()) {
            interventions += 1;
        }
        if let Some(d) = decision {
            result.class_time_s[class_index(d.class)] += tick;
        }
        pending.push_back((now + spec.actuation_latency_s, output));
        if spec.record_trace {
            result.trace.push(TracePoint {
                t_s: t,
                x_m: truth.position_m[0],
                y_m: truth.position_m[1],
                z_m: truth.position_m[2],
                orientation: truth.orientation,
                yaw_rad: truth.yaw_rad,
                tilt_deg: truth.tilt_rad.to_degrees(),
                index_now: decision.map_or(f64::NAN, |d| d.index_now),
                peak_index: decision.map_or(f64::NAN, |d| d.peak_index),
                class: decision.map(|d| d.class),
                action: decision.map_or(Action::Pass, |d| d.action),
                command,
                output,
                sample,
                decision,
            });
        }
        ticks += 1;
        for _ in 0..steps_per_tick {
            while pending
                .front()
                .is_some_and(|(at, _)| *at <= world.time_s() + 1e-9)
            {
                if let Some((_, c)) = pending.pop_front() {
                    applied = c;
                }
            }
            let (l, r) = drive.step(applied);
            world.set_wheel_targets(l, r);
            world.step();
            physics_steps += 1;
        }
        let after = world.truth();
        let xy = [after.position_m[0], after.position_m[1]];
        result.distance_m += (xy[0] - last_xy[0]).hypot(xy[1] - last_xy[1]);
        last_xy = xy;
        result.max_tilt_deg = result.max_tilt_deg.max(after.tilt_rad.to_degrees());
        if after.wheels_in_contact < world.wheel_count() {
            result.liftoff_s += tick;
        }
        if after.tilt_rad > spec.rollover_tilt_rad {
            result.rolled = true;
            result.roll_time_s = Some(world.time_s() - t0);
            result.roll_direction = Some(after.lean);
            break;
        }
    }
    result.sim_time_s = world.time_s() - t0;
    result.intervention_fraction = if ticks > 0 {
        interventions as f64 / ticks as f64
    } else {
        0.0
    };
    result.waypoints = (autonomy.waypoints_reached(), autonomy.waypoint_count());
    result.physics_steps = physics_steps;
    result.wall_s = wall.elapsed().as_secs_f64();
    Ok(result)
}
