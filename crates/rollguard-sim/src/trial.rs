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
use rollguard_core::rollover::static_tip_angle_rad;
use rollguard_core::{
    Action, Class, MeasuredState, Mode, Monitor, Platform, Settings, Side, Twist,
};

use crate::autonomy::{Autonomy, Program};
use crate::controller::DiffDrive;
use crate::outage::{Feed, SensorFeed, SensorOutage};
use crate::sensors::{SensorSample, SensorSettings, Sensors};
use crate::vehicle::{PhysicsSettings, RollDirection, Truth, World};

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

/// How a trial puts its vehicle on the slope (`physics.set_down`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum SetDown {
    /// Dropped 2 mm onto the slope itself, wheels held (every reported
    /// count until 2026-12-17). A vehicle standing near its static limit
    /// can tip over from that drop alone: field-300 trial 1901, a top-box
    /// Jackal at 0.79 of its limit on 36°, rolls 0.70 s after the settle in
    /// every mode. Kept to reproduce those counts.
    Drop,
    /// Set down on flat ground, the plane then tilted to the slope at
    /// [`crate::simcheck::STATIC_TILT_TO_START_DEG_PER_S`] with the wheels
    /// held, as the statics check does and as a robot drives onto a slope:
    /// no drop. Costs the tilt's simulated time (3.6 s on 36°). The default
    /// since 2026-12-17 (late): a start is then what the statics say it is.
    #[default]
    TiltUp,
}

impl SetDown {
    /// The name a scenario file uses.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Drop => "drop",
            Self::TiltUp => "tilt-up",
        }
    }

    /// From a scenario file's name.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "drop" => Some(Self::Drop),
            "tilt-up" => Some(Self::TiltUp),
            _ => None,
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
    /// How the vehicle is put on the slope before it settles.
    pub set_down: SetDown,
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
    /// Score every intervention onset by its counterfactual (None: don't).
    pub counterfactual: Option<CounterfactualSettings>,
    /// A sensor outage the monitor is fed through (None: every reading
    /// reaches it).
    pub outage: Option<SensorOutage>,
}

/// How intervention onsets are scored (`rollguard campaign
/// --counterfactual`): at each onset the whole simulated state is copied
/// and the autonomy's own commands run unmonitored from there.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CounterfactualSettings {
    /// How long the unmonitored branch runs, s (clipped to the trial's end,
    /// as the unmonitored run of the trial is).
    pub horizon_s: f64,
    /// A branch that does not roll is *close* when its tilt from the slope
    /// normal reaches this fraction of the platform's smallest static tip
    /// angle on level ground ([`close_tilt_rad`]).
    pub close_tip_fraction: f64,
}

impl CounterfactualSettings {
    /// 3 s (issue 12; at the paper's commands a rollover develops within
    /// about 1–2 s of the turn that starts it) and half the tip angle.
    pub const DEFAULT: Self = Self {
        horizon_s: 3.0,
        close_tip_fraction: 0.5,
    };
}

/// What an onset's unmonitored branch came to.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Counterfactual {
    /// Simulated time of the branch, s (the horizon, less if it rolled or
    /// the trial ended first).
    pub simulated_s: f64,
    /// The branch rolled over by the trial's criterion: the onset was
    /// *needed*.
    pub rolled: bool,
    /// When, after the onset, s.
    pub roll_after_s: Option<f64>,
    /// Largest tilt from the slope normal in the branch, deg.
    pub max_tilt_deg: f64,
    /// It did not roll but reached the close tilt
    /// ([`CounterfactualSettings::close_tip_fraction`]).
    pub close: bool,
}

/// An intervention onset: the first tick of a stretch of ticks on which the
/// monitor changed the command ([`rollguard_core::Decision::intervened`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Onset {
    /// Program time of the onset tick, s.
    pub t_s: f64,
    /// Time from the onset until the chassis stopped ([`STOP_SPEED_MPS`],
    /// [`STOP_TURN_RADPS`]) within the same stretch, s; None if the stretch
    /// ended (or the trial did) before it stopped.
    pub stop_s: Option<f64>,
    /// The counterfactual branch, when scored.
    pub counterfactual: Option<Counterfactual>,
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
#[derive(Clone, Debug, Default, PartialEq)]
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
    /// Time with the chassis past the fold in the ground
    /// (`vehicle::GroundEdge`), s; 0 without one.
    pub past_edge_s: f64,
    /// Path length of the chassis, m.
    pub distance_m: f64,
    /// Simulated program time, s.
    pub sim_time_s: f64,
    /// Time in each class (safeable, critical, unsafe, unknown), s.
    pub class_time_s: [f64; 4],
    /// Fraction of ticks whose command was changed.
    pub intervention_fraction: f64,
    /// Monitor ticks run.
    pub ticks: u64,
    /// Of those, ticks whose command was changed.
    pub intervening_ticks: u64,
    /// The intervening ticks by the decision's reason, indexed by
    /// [`rollguard_core::Reason::kind_index`] (they sum to
    /// `intervening_ticks`).
    pub intervening_by_reason: [u64; rollguard_core::REASON_KINDS],
    /// Every intervention onset, in order.
    pub onsets: Vec<Onset>,
    /// Waypoints reached / total (waypoint programs).
    pub waypoints: (usize, usize),
    /// Program time at which each reached waypoint was reached, s.
    pub waypoint_times_s: Vec<f64>,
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

/// What the tick loop carries from one tick to the next besides the
/// monitor: the world, the platform's controller, the sensors (with their
/// noise stream), the autonomy program's state and the actuation-latency
/// queue. Cloned whole at an intervention onset to run the counterfactual.
#[derive(Clone)]
struct Plant {
    world: World,
    drive: DiffDrive,
    sensors: Sensors,
    autonomy: Autonomy,
    pending: VecDeque<(f64, Twist)>,
    applied: Twist,
    physics_steps: u64,
    steps_per_tick: u64,
    actuation_latency_s: f64,
    /// World time at which the program started, s.
    t0_s: f64,
}

/// The first half of a tick: what the autonomy asks and the sensors read.
struct Sensed {
    now_s: f64,
    truth: Truth,
    command: Twist,
    sample: Option<SensorSample>,
}

impl Plant {
    /// One physics step with the wheels held (the set-down and the settle).
    fn hold_step(&mut self) {
        self.drive.step(Twist::ZERO);
        self.world.set_wheel_targets(0.0, 0.0);
        self.world.step();
        self.physics_steps += 1;
    }

    fn sense(&mut self) -> Sensed {
        let now_s = self.world.time_s();
        self.sensors.sample(&self.world, &self.drive);
        let truth = self.world.truth();
        let command = self.autonomy.command(now_s - self.t0_s, &truth);
        let sample = self.sensors.read(now_s);
        Sensed {
            now_s,
            truth,
            command,
            sample,
        }
    }

    /// The second half: queue `output` behind the actuation latency and run
    /// the tick's physics steps, the controller stepping with each. Returns
    /// the truth after them.
    fn actuate(&mut self, now_s: f64, output: Twist) -> Truth {
        self.pending
            .push_back((now_s + self.actuation_latency_s, output));
        for _ in 0..self.steps_per_tick {
            while self
                .pending
                .front()
                .is_some_and(|(at, _)| *at <= self.world.time_s() + 1e-9)
            {
                if let Some((_, c)) = self.pending.pop_front() {
                    self.applied = c;
                }
            }
            let (l, r) = self.drive.step(self.applied);
            self.world.set_wheel_targets(l, r);
            self.world.step();
            self.physics_steps += 1;
        }
        self.world.truth()
    }
}

/// The counterfactual branch of an onset: from a copy of `plant` at the
/// onset tick (sensed, not yet actuated), the autonomy's own `command`
/// goes to the platform unmonitored, and so does every later command,
/// for at most `ticks` ticks or until the trial's rollover criterion.
fn counterfactual(
    plant: &Plant,
    now_s: f64,
    command: Twist,
    ticks: u64,
    rollover_tilt_rad: f64,
    close_tilt_rad: f64,
) -> Counterfactual {
    let mut p = plant.clone();
    let (mut at_s, mut cmd) = (now_s, command);
    let mut max_tilt_rad = 0.0f64;
    for k in 0..ticks {
        if k > 0 {
            let s = p.sense();
            at_s = s.now_s;
            cmd = s.command;
        }
        let after = p.actuate(at_s, cmd);
        max_tilt_rad = max_tilt_rad.max(after.tilt_rad);
        if after.tilt_rad > rollover_tilt_rad {
            return Counterfactual {
                simulated_s: p.world.time_s() - now_s,
                rolled: true,
                roll_after_s: Some(p.world.time_s() - now_s),
                max_tilt_deg: max_tilt_rad.to_degrees(),
                close: false,
            };
        }
    }
    Counterfactual {
        simulated_s: p.world.time_s() - now_s,
        rolled: false,
        roll_after_s: None,
        max_tilt_deg: max_tilt_rad.to_degrees(),
        close: max_tilt_rad >= close_tilt_rad,
    }
}

/// The tilt from the slope normal that makes a counterfactual branch that
/// does not roll *close*: `close_tip_fraction` of the platform's smallest
/// static tip angle on level ground (both sides and both ends), rad.
pub fn close_tilt_rad(platform: &Platform, close_tip_fraction: f64) -> f64 {
    let tip = [Side::Left, Side::Right, Side::Front, Side::Rear]
        .into_iter()
        .map(|side| static_tip_angle_rad(platform, side))
        .fold(f64::INFINITY, f64::min);
    close_tip_fraction * tip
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
    let steps_per_tick = ((spec.tick_s / dt).round() as u64).max(1);
    let tick = steps_per_tick as f64 * dt;
    let start_physics = match spec.set_down {
        SetDown::Drop => spec.physics,
        SetDown::TiltUp => PhysicsSettings {
            slope_rad: 0.0,
            ..spec.physics
        },
    };
    let mut plant = Plant {
        world: World::new(&spec.truth_platform, start_physics, spec.start_yaw_rad),
        drive: DiffDrive::new(&spec.truth_platform, dt),
        sensors: Sensors::new(spec.sensors, spec.noise_seed),
        autonomy: Autonomy::new(spec.program.clone()),
        pending: VecDeque::new(),
        applied: Twist::ZERO,
        physics_steps: 0,
        steps_per_tick,
        actuation_latency_s: spec.actuation_latency_s,
        t0_s: 0.0,
    };

    if spec.set_down == SetDown::TiltUp {
        // Tilted up from flat with the wheels held, the sensors running;
        // then the settle as for a drop.
        let target = spec.physics.slope_rad;
        let rate = crate::simcheck::STATIC_TILT_TO_START_DEG_PER_S.to_radians() * dt;
        let mut slope = 0.0f64;
        while slope < target {
            slope = (slope + rate).min(target);
            plant.world.set_slope(slope);
            plant.hold_step();
            // (the steps so far are all the tilt's)
            if plant.physics_steps % steps_per_tick == 0 {
                plant.sensors.sample(&plant.world, &plant.drive);
            }
        }
    }
    // Settle on the slope with the wheels held. The sensors run meanwhile,
    // at the tick rate, as a real robot's publish before its program
    // starts: the first tick has a reading as old as the sensor latency
    // (before, it had none, and every monitored trial began with a
    // fail-safe stop and its release: an onset no robot would show).
    let settle_steps = (spec.settle_s / dt).round() as u64;
    for i in 0..settle_steps {
        plant.hold_step();
        // Ticks before t0 only: the first tick samples t0 itself.
        let left = settle_steps - 1 - i;
        if left > 0 && left % steps_per_tick == 0 {
            plant.sensors.sample(&plant.world, &plant.drive);
        }
    }
    let t0 = plant.world.time_s();
    plant.t0_s = t0;
    let mut result = TrialResult {
        rolled: false,
        roll_time_s: None,
        roll_direction: None,
        max_tilt_deg: 0.0,
        liftoff_s: 0.0,
        past_edge_s: 0.0,
        distance_m: 0.0,
        sim_time_s: 0.0,
        class_time_s: [0.0; 4],
        intervention_fraction: 0.0,
        ticks: 0,
        intervening_ticks: 0,
        intervening_by_reason: [0; rollguard_core::REASON_KINDS],
        onsets: Vec::new(),
        waypoints: (0, plant.autonomy.waypoint_count()),
        waypoint_times_s: Vec::new(),
        physics_steps: 0,
        wall_s: 0.0,
        trace: Vec::new(),
    };
    let n_ticks = (spec.duration_s / tick).ceil() as u64;
    let scoring = spec.counterfactual.map(|c| {
        (
            (c.horizon_s / tick).ceil() as u64,
            close_tilt_rad(&spec.truth_platform, c.close_tip_fraction),
        )
    });
    let mut last_xy = {
        let p = plant.world.truth().position_m;
        [p[0], p[1]]
    };
    // Whether the previous tick intervened, and whether the stretch it
    // belongs to has come to a stop yet.
    let (mut was_intervening, mut stopped) = (false, false);
    let mut feed = SensorFeed::new(spec.outage);
    for tick_index in 0..n_ticks {
        let reached_before = plant.autonomy.waypoints_reached();
        let Sensed {
            now_s: now,
            truth,
            command,
            sample,
        } = plant.sense();
        let t = now - t0;
        if plant.autonomy.waypoints_reached() > reached_before {
            result.waypoint_times_s.push(t);
        }
        let fed = feed.feed(now, t, sample);
        let decision = monitor
            .as_mut()
            .map(|guard| step_guard(guard, now, fed, command));
        let output = decision.map_or(command, |d| d.output);
        let intervening = decision.is_some_and(|d| d.intervened());
        if let Some(d) = decision.filter(|_| intervening) {
            result.intervening_ticks += 1;
            if let Some(n) = result.intervening_by_reason.get_mut(d.reason.kind_index()) {
                *n += 1;
            }
            if !was_intervening {
                // An onset: score it before this tick's output is applied.
                let cf = scoring.map(|(horizon_ticks, close_rad)| {
                    counterfactual(
                        &plant,
                        now,
                        command,
                        horizon_ticks.min(n_ticks - tick_index),
                        spec.rollover_tilt_rad,
                        close_rad,
                    )
                });
                result.onsets.push(Onset {
                    t_s: t,
                    stop_s: None,
                    counterfactual: cf,
                });
                stopped = false;
            }
        }
        was_intervening = intervening;
        if let Some(d) = decision {
            result.class_time_s[class_index(d.class)] += tick;
        }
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
        result.ticks += 1;
        let after = plant.actuate(now, output);
        if intervening && !stopped && is_stopped(&after) {
            stopped = true;
            if let Some(o) = result.onsets.last_mut() {
                o.stop_s = Some(plant.world.time_s() - t0 - o.t_s);
            }
        }
        let xy = [after.position_m[0], after.position_m[1]];
        result.distance_m += (xy[0] - last_xy[0]).hypot(xy[1] - last_xy[1]);
        last_xy = xy;
        result.max_tilt_deg = result.max_tilt_deg.max(after.tilt_rad.to_degrees());
        if after.wheels_in_contact < plant.world.wheel_count() {
            result.liftoff_s += tick;
        }
        if spec.physics.edge.is_some_and(|e| e.is_beyond(xy)) {
            result.past_edge_s += tick;
        }
        if after.tilt_rad > spec.rollover_tilt_rad {
            result.rolled = true;
            result.roll_time_s = Some(plant.world.time_s() - t0);
            result.roll_direction = Some(after.lean);
            break;
        }
    }
    result.sim_time_s = plant.world.time_s() - t0;
    result.intervention_fraction = if result.ticks > 0 {
        result.intervening_ticks as f64 / result.ticks as f64
    } else {
        0.0
    };
    result.waypoints = (
        plant.autonomy.waypoints_reached(),
        plant.autonomy.waypoint_count(),
    );
    result.physics_steps = plant.physics_steps;
    result.wall_s = wall.elapsed().as_secs_f64();
    Ok(result)
}

/// One tick of `guard` on what the sensors fed it ([`SensorFeed`]): the
/// IMU observed where it delivered (a rejected sample makes the monitor
/// fail safe by itself; the gyro's yaw rate goes beside the wheels', its
/// roll and pitch rates as the energy of a chassis already tipping), the
/// state stepped, the fail-safe where an outage has aged an input past the
/// node's timeout, as the ROS node steps the monitor. A baseline is stepped
/// with the state (it has no fail-safe of its own), or an unread one.
fn step_guard(
    guard: &mut Guard,
    now_s: f64,
    fed: Option<Feed>,
    command: Twist,
) -> rollguard_core::Decision {
    // No reading yet: an infinitely old one (fails safe).
    let unread = MeasuredState {
        twist: Twist::ZERO,
        attitude: rollguard_core::Attitude::LEVEL,
        stamp_s: f64::NEG_INFINITY,
    };
    match (guard, fed) {
        (Guard::Rollguard(m), Some(Feed::State { state, imu })) => {
            if let Some(s) = imu {
                let _ = m.observe_specific_force(s.stamp_s, s.specific_force_mps2);
                let _ = m.observe_angular_velocity(s.stamp_s, s.angular_rate_radps);
            }
            m.step(now_s, &state, command)
        }
        (
            Guard::Rollguard(m),
            Some(Feed::FailSafe {
                age_s,
                measured_v_mps,
            }),
        ) => m.step_fail_safe(
            now_s,
            rollguard_core::Reason::StaleState { age_s },
            measured_v_mps,
        ),
        (Guard::Rollguard(m), None) => m.step(now_s, &unread, command),
        (Guard::Baseline(b), Some(Feed::State { state, .. })) => b.step(&state, command),
        (Guard::Baseline(b), _) => b.step(&unread, command),
    }
}

/// Below this planar speed (and [`STOP_TURN_RADPS`]) the chassis counts as
/// stopped for the time from an onset to a stop, m/s: 5 % of the Husky's
/// and the Jackal's 1.0 / 2.0 m/s top speeds, above the creep of a held
/// vehicle on the campaigns' slopes.
pub const STOP_SPEED_MPS: f64 = 0.05;
/// Below this yaw rate (and [`STOP_SPEED_MPS`]) the chassis counts as
/// stopped, rad/s (a spin in place is not a stop).
pub const STOP_TURN_RADPS: f64 = 0.1;

fn is_stopped(t: &Truth) -> bool {
    t.linvel_mps[0].hypot(t.linvel_mps[1]) < STOP_SPEED_MPS
        && t.angvel_radps[2].abs() < STOP_TURN_RADPS
}
