//! The monitor: one `step` per decision tick.
//!
//! Time and state are passed in; the monitor owns no clock, thread or I/O,
//! so the simulator, the ROS node and bag replay all drive this same
//! function.

use crate::decision::{Action, Class, Decision, Field, Reason};
use crate::kinematics::Twist;
use crate::math::{cos, sin, Interval, G_MPS2};
use crate::model::{AnyModel, ModelError, MotionModel};
use crate::platform::{InvalidParam, Platform};
use crate::ramp::{blend, clamp_toward_zero, fastest_since_reading_mps, RampStart, Ramps};
use crate::reach::{brake_decel_on_slope, yaw_span, Scene, Tube, TubeResult};
use crate::rollover::{IndexForm, Loads, RolloverIndex, Side};
use crate::settings::{Mode, Settings, MAX_PREDICTION_SAMPLES};
use crate::terrain::Attitude;

/// A measured speed or turn rate beyond this multiple of the platform's own
/// limit is treated as a sensor fault, not a state to reason about.
pub const MEASURED_RANGE_FACTOR: f64 = 3.0;

/// A proposed speed or turn rate beyond the platform's limit is saturated to
/// it (as the platform's own controller would); beyond this multiple of the
/// limit, or not finite, it is no usable command and is refused as a stop
/// request (the controlled stop, never a hard (0, 0)).
pub const COMMAND_REFUSE_FACTOR: f64 = 10.0;

/// Largest plausible magnitude of one axis of the IMU's specific force,
/// m/s²: 16 g, the widest full-scale range of common MEMS IMUs (a real
/// Husky's worst wheel-hop jolts are about 3 g). A larger sample is a
/// sensor fault.
pub const SPECIFIC_FORCE_MAX_MPS2: f64 = 16.0 * G_MPS2;

/// Largest plausible magnitude of the gyro's yaw rate, rad/s: ±2000 °/s
/// (34.9 rad/s), the widest full-scale range of common MEMS gyros. A larger
/// sample is a sensor fault.
pub const YAW_RATE_MAX_RADPS: f64 = 35.0;

/// How much lower than the controlled stop's a command's final index must
/// be, in an unsafe state, for the command to count as lowering the risk
/// (`Reason::RiskLowering`): a thousandth of the index, far above the
/// arithmetic's noise (about 1e-15), so that a command no different from
/// stopping is not passed as better, and small enough that a turn in place
/// over one period (a few degrees of heading) can show its gain.
pub const RISK_LOWERING_MIN_DROP: f64 = 0.001;

/// How many times the steered stop (`Reason::SteeredStop`) halves the
/// command's turn looking for one whose sweep lowers the worst static
/// index (a turn of 2 rad/s is tried down to 0.25 rad/s).
pub const STEERED_STOP_HALVINGS: usize = 3;

/// Headings sampled along a steered stop's sweep (every 11° of a 90°
/// sweep; the index is a sum of sines and cosines of the heading, so it
/// cannot peak far above its samples that close together).
pub const TURN_SWEEP_SAMPLES: usize = 8;

/// The longest heading sweep a steered stop may keep, rad (a quarter
/// turn: from the fall line to across the slope). A longer one is a spin,
/// and its [`TURN_SWEEP_SAMPLES`] lie too far apart to bound the index
/// between them. Without it a top-box Jackal all but standing on 13° kept
/// the command's 4 rad/s (a 306° sweep, its samples 38° apart) on every
/// unsafe tick; that turn's own tube peaked at the index's ceiling against
/// braking straight's 2.3, and the chassis spun up to 5 rad/s and stood
/// 16° off the slope with its wheels in the air for 0.48 s (field-300
/// trial 1973; `an_unsafe_stop_never_keeps_a_spin`). The fold
/// campaign's steered stops (up to about 1 rad/s of a mast Husky, 67°)
/// are within it.
pub const TURN_SWEEP_MAX_RAD: f64 = core::f64::consts::FRAC_PI_2;

/// How long the command's turn is held in the sweep a steered stop is
/// judged over (`Reason::SteeredStop`), s: a turn of 0.1 rad/s moves the
/// heading by 6°, enough to show its change of load against
/// [`RISK_LOWERING_MIN_DROP`]. Half a second let a mast Husky facing uphill
/// on 22.7° keep a 1.9 rad/s turn that its program then carried on down to
/// the fall line, where it pitched over (field trial 104; off rolls too);
/// with a second the turn is halved and the run stays upright (1.6°).
pub const TURN_LOOKAHEAD_S: f64 = 1.0;

/// How fast a straight stop's heading drifts while it brakes, rad/s
/// (2.25°/s), as [`Monitor`]'s steered stop reckons it: a turn whose sweep
/// loads the chassis no more than the worst heading the straight stop may
/// drift to over its own duration is no worse on the way than braking
/// straight. Measured in the fold campaign's trial 586 (from the /tf yaw
/// of `rollguard sim --trial 586 --monitor limit --log`): a mast Husky
/// braking straight, its nose 8° off the fall line of 22.5°, drifted 1.8°
/// in 0.8 s. Its stop from 0.73 m/s at the 0.15 m/s² its front allows takes
/// 4.9 s, 11° at that rate. Without the drift, a turn that crossed the fall
/// line on its way across (0.007 higher there) was refused, and the nose
/// was held by the line until a crest pitched it over; unmonitored the
/// turn carried it across. A vehicle at rest does not drift: there a turn
/// through the line is still refused.
pub const STOP_HEADING_DRIFT_RATE_RADPS: f64 = 2.25 * core::f64::consts::PI / 180.0;

/// The most a straight stop's heading is reckoned to drift, rad (10°): the
/// sweep of a turn may cross the fall line only where it lies this close.
pub const STOP_HEADING_DRIFT_MAX_RAD: f64 = 10.0 * core::f64::consts::PI / 180.0;

/// What the platform's sensors say now.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MeasuredState {
    /// Measured speed and turn rate (odometry), REP-103.
    pub twist: Twist,
    /// Terrain attitude (IMU).
    pub attitude: Attitude,
    /// When the measurement was taken, s, on the same clock as `now_s`.
    pub stamp_s: f64,
}

/// Why a monitor could not be built.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SetupError {
    /// A platform parameter is out of range.
    Platform(InvalidParam),
    /// A monitor setting is out of range.
    Settings(InvalidParam),
    /// The motion model could not be built.
    Model(ModelError),
}

impl core::fmt::Display for SetupError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Platform(e) => write!(f, "platform: {e}"),
            Self::Settings(e) => write!(f, "monitor settings: {e}"),
            Self::Model(e) => write!(f, "motion model: {e}"),
        }
    }
}

#[cfg(feature = "std")]
impl std::error::Error for SetupError {}

/// A check of one command without stepping the monitor.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Assessment {
    /// True when executing the command for one period and then braking keeps
    /// the index at or below the limit.
    pub ok: bool,
    /// Worst index over that horizon.
    pub peak_index: f64,
    /// Its side.
    pub side: Side,
    /// First time the bound reaches the limit, s.
    pub time_to_limit_s: Option<f64>,
}

impl From<TubeResult> for Assessment {
    fn from(r: TubeResult) -> Self {
        Self {
            ok: false,
            peak_index: r.peak,
            side: r.side,
            time_to_limit_s: r.first_exceed_s,
        }
    }
}

#[derive(Clone, Copy, Debug, Default)]
struct Memory {
    last_now_s: Option<f64>,
    /// The last output and when it was given (the time of the last finite
    /// `now_s`): what the platform's controller is tracking, where every
    /// speed ramp starts from (`RampStart`).
    last_output: Option<(f64, Twist)>,
    /// The end-safe ramps of the last state that could be assessed: a
    /// fail-safe stop ramps at these rates.
    last_ramps: Option<Ramps>,
    last_intervention_s: Option<f64>,
    /// Limit mode: the last tick that output the full stop (λ = 0).
    last_stop_s: Option<f64>,
    last_scale: f64,
    paper_last: Option<(f64, Decision)>,
    /// The observer's low-passed lateral specific force: (time of the last
    /// sample, s; value, m/s², + toward the left).
    lateral_force: Option<(f64, f64)>,
    /// Why the last specific-force sample was rejected, if it was.
    force_fault: Option<Reason>,
    /// The gyro's latest yaw rate: (its time stamp, s; rad/s).
    gyro_yaw: Option<(f64, f64)>,
    /// The gyro's latest roll and pitch rates: (its time stamp, s; [about
    /// x, about y], rad/s).
    gyro_tilt: Option<(f64, [f64; 2])>,
    /// Why the last gyro sample was rejected, if it was.
    gyro_fault: Option<Reason>,
}

/// The rollover monitor.
#[derive(Clone, Debug)]
pub struct Monitor<M: MotionModel = AnyModel> {
    model: M,
    platform: Platform,
    settings: Settings,
    index: RolloverIndex,
    phase1_samples: usize,
    /// Realised per commanded turn rate (controller track / β).
    turn_gain: f64,
    /// The yaw-energy margin (`energy`), precomputed for the platform.
    yaw_energy: crate::energy::YawEnergy,
    /// The tilt-rate load (`tilt_rate`), precomputed for the platform (off
    /// in the paper's index form, which has no end terms).
    tilt_rate: crate::tilt_rate::TiltRate,
    memory: Memory,
}

impl Monitor<AnyModel> {
    /// A monitor with the built-in model the settings name.
    pub fn new(platform: Platform, settings: Settings) -> Result<Self, SetupError> {
        platform.validate().map_err(SetupError::Platform)?;
        settings.validate().map_err(SetupError::Settings)?;
        let model = AnyModel::new(settings.model, &platform, settings.prediction_step_s)
            .map_err(SetupError::Model)?;
        Self::with_model(model, platform, settings)
    }
}

impl<M: MotionModel> Monitor<M> {
    /// A monitor around any motion model. Its sample period replaces
    /// `settings.prediction_step_s`.
    pub fn with_model(
        model: M,
        platform: Platform,
        mut settings: Settings,
    ) -> Result<Self, SetupError> {
        platform.validate().map_err(SetupError::Platform)?;
        settings.prediction_step_s = model.sample_period_s();
        settings.validate().map_err(SetupError::Settings)?;
        let form = if settings.mode == Mode::Paper {
            IndexForm::PaperEq7
        } else {
            settings.index_form
        };
        let phase1_samples = settings.phase1_samples().min(MAX_PREDICTION_SAMPLES);
        Ok(Self {
            model,
            platform,
            settings,
            index: RolloverIndex::new(&platform, form),
            phase1_samples,
            turn_gain: crate::model::VelocityController::new(&platform, 1.0).turn_gain(),
            yaw_energy: crate::energy::YawEnergy::new(&platform),
            tilt_rate: if form == IndexForm::PerSide {
                crate::tilt_rate::TiltRate::new(&platform)
            } else {
                crate::tilt_rate::TiltRate::OFF
            },
            memory: Memory {
                last_scale: 1.0,
                ..Memory::default()
            },
        })
    }

    /// The platform this monitor protects.
    pub fn platform(&self) -> &Platform {
        &self.platform
    }

    /// The settings in force.
    pub fn settings(&self) -> &Settings {
        &self.settings
    }

    /// Forgets interventions and the clock (e.g. after a restart).
    pub fn reset(&mut self) {
        self.memory = Memory {
            last_scale: 1.0,
            ..Memory::default()
        };
    }

    /// Feeds the measured-load observer one IMU sample taken at `stamp_s`
    /// (the clock of `step`): the specific force in the body frame (REP-103:
    /// x forward, y left, z up; what `sensor_msgs/Imu.linear_acceleration`
    /// carries), m/s². Ignored while `Settings::load_observer_tau_s` is 0.
    /// A non-finite sample, or one with an axis beyond
    /// [`SPECIFIC_FORCE_MAX_MPS2`], is rejected (the returned reason says
    /// why, for the caller to count) and makes the next `step`s fail safe
    /// until a plausible one arrives; it never reaches the filter. A sample
    /// older than the filtered value is skipped.
    pub fn observe_specific_force(
        &mut self,
        stamp_s: f64,
        f_body_mps2: [f64; 3],
    ) -> Result<(), Reason> {
        let tau = self.settings.load_observer_tau_s;
        if tau <= 0.0 {
            return Ok(());
        }
        let f_y = f_body_mps2[1];
        if let Err(reason) = check_specific_force(stamp_s, f_body_mps2) {
            self.memory.force_fault = Some(reason);
            self.memory.lateral_force = None;
            return Err(reason);
        }
        self.memory.force_fault = None;
        self.memory.lateral_force = match self.memory.lateral_force {
            Some((t, y)) if stamp_s > t => {
                let k = (stamp_s - t) / (tau + (stamp_s - t));
                Some((stamp_s, y + k * (f_y - y)))
            }
            Some(old) => Some(old),
            None => Some((stamp_s, f_y)),
        };
        Ok(())
    }

    /// Tells the monitor the gyro's yaw rate (rad/s, about the body's z
    /// axis, + counter-clockwise seen from above, as `w_radps`) measured at
    /// `stamp_s` (the clock of the state's stamps).
    ///
    /// The measured state's turn rate comes from wheel odometry, which sees
    /// only the wheels: a chassis that slews while its wheels stop (a braked
    /// skid turn on a slope, a hop) reads near zero there. Where the latest
    /// gyro sample is within the state's age limit of the state's stamp,
    /// every tube starts from the whole span between the odometry's and the
    /// gyro's yaw rate, so the check covers both (in a skid turn odometry
    /// reads more than the chassis turns, in a slide less). Without samples
    /// the check is as before. A non-finite sample, or one beyond
    /// [`YAW_RATE_MAX_RADPS`], is rejected (the reason is returned for the
    /// caller to count) and makes the next `step`s fail safe until a
    /// plausible one arrives. An older sample than the latest is skipped.
    pub fn observe_yaw_rate(&mut self, stamp_s: f64, yaw_rate_radps: f64) -> Result<(), Reason> {
        let rate = if stamp_s.is_finite() {
            yaw_rate_radps
        } else {
            f64::NAN
        };
        self.check_gyro_axis(Field::YawRate, rate)?;
        self.memory.gyro_fault = None;
        if self.memory.gyro_yaw.is_none_or(|(t, _)| stamp_s > t) {
            self.memory.gyro_yaw = Some((stamp_s, yaw_rate_radps));
        }
        Ok(())
    }

    /// Tells the monitor the gyro's whole body rate (rad/s about the body's
    /// x, y and z axes, REP-103: + roll drops the right side, + pitch dips
    /// the nose, + yaw turns left) measured at `stamp_s`: the yaw rate as
    /// [`Self::observe_yaw_rate`], and the roll and pitch rates for the
    /// tilt-rate load (`tilt_rate` module): a chassis already rotating
    /// toward a tip line carries energy the attitude does not show yet, so
    /// every load toward that line is raised by what the rotation could
    /// lift (a braked Husky pitching onto its front wheels at 1 rad/s reads
    /// about 0.35 more index toward the front). A fresh sample is one within
    /// the state's age limit of the state's stamp; a stale one is ignored.
    /// A non-finite axis, or one beyond [`YAW_RATE_MAX_RADPS`], is rejected
    /// (that axis is named) and makes the next `step`s fail safe until a
    /// plausible sample arrives.
    pub fn observe_angular_velocity(
        &mut self,
        stamp_s: f64,
        rates_radps: [f64; 3],
    ) -> Result<(), Reason> {
        let [roll, pitch, yaw] = rates_radps;
        // The yaw first: its fault is named before the others' (a rotated
        // NaN spreads to every axis).
        self.observe_yaw_rate(stamp_s, yaw)?;
        self.check_gyro_axis(Field::RollRate, roll)?;
        self.check_gyro_axis(Field::PitchRate, pitch)?;
        if self.memory.gyro_tilt.is_none_or(|(t, _)| stamp_s > t) {
            self.memory.gyro_tilt = Some((stamp_s, [roll, pitch]));
        }
        Ok(())
    }

    /// One gyro axis's reading `x`, rad/s: a non-finite one, or one beyond
    /// [`YAW_RATE_MAX_RADPS`], is a fault that forgets every gyro sample
    /// and makes the next `step`s fail safe (the reason names `field`).
    fn check_gyro_axis(&mut self, field: Field, x: f64) -> Result<(), Reason> {
        let reason = if !x.is_finite() {
            Reason::NonFinite(field)
        } else if x.abs() > YAW_RATE_MAX_RADPS {
            Reason::OutOfRange {
                field,
                value: x,
                limit: YAW_RATE_MAX_RADPS,
            }
        } else {
            return Ok(());
        };
        self.memory.gyro_fault = Some(reason);
        self.memory.gyro_yaw = None;
        self.memory.gyro_tilt = None;
        Err(reason)
    }

    /// One decision tick at time `now_s` (any monotonic clock, s).
    ///
    /// A proposed command beyond the platform's limits is saturated to them
    /// (reason `command_saturated`); one that is not finite or beyond
    /// [`COMMAND_REFUSE_FACTOR`] times the limits is refused as a stop
    /// request (reason `command_refused`, the controlled stop). Invalid,
    /// out-of-range or stale *state* fails safe: the controlled stop from
    /// the best speed estimate at the last assessable scene's rates, class
    /// `Unknown`. No output outruns or reverses what was asked: its speed
    /// lies between zero, the command and the previous output, and its turn
    /// rate between zero and the command's.
    pub fn step(&mut self, now_s: f64, state: &MeasuredState, proposed: Twist) -> Decision {
        let d = self.decide(now_s, state, proposed);
        self.record(now_s, d.output);
        d
    }

    fn decide(&mut self, now_s: f64, state: &MeasuredState, proposed: Twist) -> Decision {
        if !now_s.is_finite() {
            return self.fail_safe(now_s, Reason::NonFinite(Field::Now), state);
        }
        if let Err(reason) = self.check_state(now_s, state) {
            return self.fail_safe(now_s, reason, state);
        }
        if let Some(reason) = self.memory.force_fault.or(self.memory.gyro_fault) {
            return self.fail_safe(now_s, reason, state);
        }
        if let Some(prev) = self.memory.last_now_s {
            if now_s < prev {
                return self.fail_safe(now_s, Reason::ClockWentBackwards, state);
            }
        }
        let prev_now_s = self.memory.last_now_s.replace(now_s);
        let (command, problem) = self.sanitize_command(proposed);
        let scene = self.scene(now_s, state);
        self.memory.last_ramps = Some(scene.ramps);
        let mut d = match self.settings.mode {
            Mode::Paper => self.step_paper(now_s, &scene, state, command),
            Mode::Brake | Mode::Limit => self.step_sound(now_s, prev_now_s, &scene, state, command),
        };
        match problem {
            Some(refused @ Reason::CommandRefused { .. }) => {
                d.reason = refused;
                d.action = Action::Brake;
                d.limit_scale = 0.0;
            }
            Some(saturated) if d.reason.passes() => {
                d.reason = saturated;
                d.action = Action::Limit;
            }
            _ => {}
        }
        d
    }

    /// The command the check works on: within the platform's limits
    /// (saturated), or a stop request when it is no usable command, with
    /// the reason when it was changed.
    fn sanitize_command(&self, cmd: Twist) -> (Twist, Option<Reason>) {
        let l = &self.platform.limits;
        let parts = [
            (Field::CommandSpeed, cmd.v_mps, l.v_max_mps),
            (Field::CommandTurnRate, cmd.w_radps, l.w_max_radps),
        ];
        for (field, value, limit) in parts {
            if !value.is_finite() || value.abs() > COMMAND_REFUSE_FACTOR * limit {
                return (Twist::ZERO, Some(Reason::CommandRefused { field, value }));
            }
        }
        let mut problem = None;
        let tol = 1.0 + 1e-9;
        for (field, value, limit) in parts {
            if value.abs() > limit * tol && problem.is_none() {
                problem = Some(Reason::CommandSaturated {
                    field,
                    value,
                    limit,
                });
            }
        }
        let saturated = Twist::new(
            cmd.v_mps.clamp(-l.v_max_mps, l.v_max_mps),
            cmd.w_radps.clamp(-l.w_max_radps, l.w_max_radps),
        );
        (if problem.is_some() { saturated } else { cmd }, problem)
    }

    /// A fail-safe tick at `now_s` for a caller that knows its inputs have
    /// failed (a stale or missing odometry or IMU stream): the controlled
    /// stop from the best speed estimate — `measured_v_mps` if one is still
    /// usable, clamped between zero and the previous output; else the
    /// previous output — at the last assessable scene's end-safe rates,
    /// class `Unknown`, with `reason`. Recorded like any output, so the
    /// next tick ramps on from it.
    pub fn step_fail_safe(
        &mut self,
        now_s: f64,
        reason: Reason,
        measured_v_mps: Option<f64>,
    ) -> Decision {
        let state = MeasuredState {
            twist: Twist::new(measured_v_mps.unwrap_or(f64::NAN), 0.0),
            attitude: Attitude::LEVEL,
            stamp_s: now_s,
        };
        let d = self.fail_safe(now_s, reason, &state);
        self.record(now_s, d.output);
        d
    }

    fn record(&mut self, now_s: f64, output: Twist) {
        let at = if now_s.is_finite() {
            now_s
        } else {
            // Keep the last finite time: the next ramp step is one period.
            self.memory
                .last_output
                .map_or(f64::NEG_INFINITY, |(t, _)| t)
        };
        self.memory.last_output = Some((at, output));
    }

    /// Checks `command` from `state` at `now_s` without changing the
    /// monitor (the tubes start from every speed the platform can be doing
    /// since the reading: `Scene::faster_v_mps`).
    pub fn assess_command(&self, now_s: f64, state: &MeasuredState, command: Twist) -> Assessment {
        let scene = self.scene(now_s, state);
        let r = self.command_tube(&scene, state.twist, command);
        Assessment {
            ok: r.ok(self.settings.rho_max),
            ..r.into()
        }
    }

    /// What the platform would receive of `command` at `now_s` if the check
    /// passes it: its speed change limited to one ramp step at the end-safe
    /// rates (`acceleration_limited`). The monitor never outputs a command
    /// unshaped, so "safeable" is a promise about shaped commands.
    pub fn shape_command(&self, now_s: f64, state: &MeasuredState, command: Twist) -> Twist {
        self.scene(now_s, state).ramps.shape(command)
    }

    /// True when the controlled stop from `state` at `now_s` keeps the
    /// index under the limit.
    pub fn is_recoverable(&self, now_s: f64, state: &MeasuredState) -> bool {
        let scene = self.scene(now_s, state);
        let stop = scene.ramps.stop();
        self.command_verdict(&scene, state.twist, stop)
            .ok(self.settings.rho_max)
    }

    /// The controlled stop's command from `state` at `now_s`: the speed the
    /// platform is executing (the measured speed, clamped between zero and
    /// the previous output) moved toward zero by one ramp step at the
    /// stop's deceleration, no turn. What the brake outputs (the platform's
    /// own deceleration of a (0, 0) command is its acceleration limit,
    /// 20 m/s² on the Jackal, which pitches it over braking downhill),
    /// except where braking would pitch the vehicle over its leading axle
    /// and the command asks for more speed that way: there the brake
    /// speeds up toward the command instead (`Reason::DriveUnderCg`).
    pub fn controlled_stop(&self, now_s: f64, state: &MeasuredState) -> Twist {
        self.scene(now_s, state).ramps.stop()
    }

    /// The fail-safe decision: the controlled stop from the best speed
    /// estimate (the measured speed if it is usable, clamped between zero
    /// and the previous output; else the previous output), at the end-safe
    /// rates of the last scene that could be assessed (flat ground before
    /// the first).
    fn fail_safe(&mut self, now_s: f64, reason: Reason, state: &MeasuredState) -> Decision {
        let period = self.settings.period_s;
        let l = &self.platform.limits;
        let v_meas = state.twist.v_mps;
        let usable = v_meas.is_finite()
            && v_meas.abs() <= MEASURED_RANGE_FACTOR * l.v_max_mps.max(l.wheel_speed_max_mps);
        let start = match self.memory.last_output {
            Some((t, out)) => {
                let elapsed = now_s - t;
                RampStart {
                    measured_v_mps: f64::NAN,
                    period_s: period,
                    v_mps: if usable {
                        clamp_toward_zero(v_meas, out.v_mps)
                    } else {
                        out.v_mps
                    },
                    stop_from_mps: if usable {
                        fastest_since_reading_mps(
                            v_meas,
                            now_s - state.stamp_s,
                            l.accel_max_mps2,
                            out.v_mps,
                        )
                    } else {
                        out.v_mps
                    },
                    // Non-finite or backwards time still steps one period.
                    dt_s: if elapsed.is_finite() && elapsed >= 0.0 {
                        elapsed.min(period)
                    } else {
                        period
                    },
                    previous_v_mps: Some(out.v_mps),
                }
            }
            None => RampStart {
                v_mps: if usable { v_meas } else { 0.0 },
                stop_from_mps: if usable { v_meas } else { 0.0 },
                dt_s: period,
                measured_v_mps: f64::NAN,
                period_s: period,
                previous_v_mps: None,
            },
        };
        let ramps = self
            .memory
            .last_ramps
            .unwrap_or_else(|| {
                Ramps::new(
                    &self.index,
                    &self.platform,
                    Interval::point(0.0),
                    (0.0, 0.0),
                    1.0,
                    self.settings.rho_max,
                    RampStart::new(0.0, None, period),
                )
            })
            .with_start(start);
        if now_s.is_finite() {
            self.memory.last_now_s = Some(now_s);
            self.memory.last_intervention_s = Some(now_s);
        }
        self.memory.last_scale = 0.0;
        self.memory.paper_last = None;
        Decision::fail_safe_with(reason, ramps.stop())
    }

    fn check_state(&self, now_s: f64, state: &MeasuredState) -> Result<(), Reason> {
        let l = &self.platform.limits;
        let finite = [
            (Field::StateStamp, state.stamp_s),
            (Field::MeasuredSpeed, state.twist.v_mps),
            (Field::MeasuredTurnRate, state.twist.w_radps),
            (Field::Slope, state.attitude.slope_rad),
            (Field::Heading, state.attitude.heading_from_fall_line_rad),
        ];
        for (field, x) in finite {
            if !x.is_finite() {
                return Err(Reason::NonFinite(field));
            }
        }
        let ranges = [
            (
                Field::MeasuredSpeed,
                state.twist.v_mps,
                MEASURED_RANGE_FACTOR * l.v_max_mps.max(l.wheel_speed_max_mps),
            ),
            (
                Field::MeasuredTurnRate,
                state.twist.w_radps,
                MEASURED_RANGE_FACTOR * l.w_max_radps,
            ),
        ];
        for (field, value, limit) in ranges {
            if value.abs() > limit {
                return Err(Reason::OutOfRange {
                    field,
                    value,
                    limit,
                });
            }
        }
        let slope = state.attitude.slope_rad;
        if !(0.0..=core::f64::consts::FRAC_PI_2).contains(&slope) {
            return Err(Reason::OutOfRange {
                field: Field::Slope,
                value: slope,
                limit: core::f64::consts::FRAC_PI_2,
            });
        }
        let max_age = self.settings.max_state_age_s;
        let age_s = now_s - state.stamp_s;
        if max_age > 0.0 && age_s.abs() > max_age {
            return Err(Reason::StaleState { age_s });
        }
        Ok(())
    }

    /// Whether a sensor sample stamped `t_s` is within the state's age
    /// limit of `state`'s stamp (always, with the limit off).
    fn fresh_at(&self, state: &MeasuredState, t_s: f64) -> bool {
        let max_age = self.settings.max_state_age_s;
        max_age <= 0.0 || (state.stamp_s - t_s).abs() <= max_age
    }

    fn scene(&self, now_s: f64, state: &MeasuredState) -> Scene {
        let attitude: &Attitude = &state.attitude;
        let (sa, ca) = (sin(attitude.slope_rad), cos(attitude.slope_rad));
        let l = &self.platform.limits;
        let heading = attitude.heading_from_fall_line_rad;
        let start = RampStart::new(
            state.twist.v_mps,
            self.memory
                .last_output
                .map(|(t, out)| (now_s - t, out.v_mps)),
            self.settings.period_s,
        )
        .with_reading_age(now_s - state.stamp_s, l.accel_max_mps2);
        // The gyro's yaw rate, where it is fresh and differs.
        let gyro_w_radps = self
            .memory
            .gyro_yaw
            .and_then(|(t, w)| (self.fresh_at(state, t) && w != state.twist.w_radps).then_some(w));
        // The gyro's roll and pitch rates as loads toward each tip line
        // (`tilt_rate`), where they are fresh.
        let fresh_tilt = self
            .memory
            .gyro_tilt
            .filter(|(t, _)| self.fresh_at(state, *t));
        let tilt_load = fresh_tilt.map_or(Loads::ZERO, |(_, [p, q])| {
            self.tilt_rate.loads_mps2(p, q, ca)
        });
        // The same rates' kinetic energy toward each line, which the
        // yaw-energy margin adds to a spin's.
        let tilt_kinetic_j =
            fresh_tilt.map_or([0.0; 4], |(_, [p, q])| self.tilt_rate.kinetic_j(p, q));
        // The ramps see the pitch rate's loads as more pull toward the end
        // they load: braking toward a front that is already going over is
        // ramped more gently (or, where nothing is left, the stop drives
        // under the CG).
        let pull = self.stop_pull_range(
            state,
            yaw_span(state.twist.w_radps, gyro_w_radps),
            G_MPS2 * sa,
        );
        let ramps = Ramps::new(
            &self.index,
            &self.platform,
            pull,
            (tilt_load.front, tilt_load.rear),
            ca,
            self.settings.rho_max,
            start,
        );
        let mut scene = Scene {
            ramps,
            index: self.index,
            cos_slope: ca,
            lateral_gravity_mps2: G_MPS2 * sa,
            heading_rad: heading,
            brake_decel_mps2: brake_decel_on_slope(
                l.brake_decel_mps2,
                self.settings.terrain_friction,
                sa,
                ca,
            ),
            yaw_brake_decel_radps2: l.yaw_brake_decel_radps2,
            rho_max: self.settings.rho_max,
            load_bias_mps2: (0.0, 0.0),
            brake_decel_max_mps2: l.accel_max_mps2,
            brake_decel_max_reversing_mps2: l.accel_max_mps2,
            yaw_energy: self.yaw_energy,
            energy_floor_j: Scene::energy_floor(&self.yaw_energy, G_MPS2 * sa, ca),
            first: None,
            faster_v_mps: None,
            gyro_w_radps,
            tilt_load_mps2: tilt_load,
            tilt_kinetic_j,
        };
        // The measured-load observer: what the IMU says pushes toward a side
        // beyond the model's v·ω + g·sin α·sin δ at the measured state. A
        // filtered value older than the state's age limit is not used.
        if let Some((t, f_y)) = self.memory.lateral_force {
            if self.fresh_at(state, t) && self.settings.load_observer_tau_s > 0.0 {
                let modelled = state.twist.v_mps * state.twist.w_radps
                    + scene.lateral_gravity_mps2 * sin(scene.heading_rad);
                let missed = f_y - modelled;
                scene.load_bias_mps2 = (missed.max(0.0), (-missed).max(0.0));
            }
        }
        // The stop's rates (`Ramps::stop_rate_mps2`) by direction, since the
        // speed may change sign within the horizon; the slowest stop (for
        // the stopping time) is the gentler ramp.
        let fwd = ramps.stop_rate_mps2(1.0);
        let rev = ramps.stop_rate_mps2(-1.0);
        scene.brake_decel_max_mps2 = fwd.unwrap_or(l.accel_max_mps2);
        scene.brake_decel_max_reversing_mps2 = rev.unwrap_or(l.accel_max_mps2);
        for rate in [fwd, rev].into_iter().flatten() {
            scene.brake_decel_mps2 = scene.brake_decel_mps2.min(rate);
        }
        // Every tube of a sound-mode step starts at the measured twist,
        // widened to the fastest the platform can be doing since the
        // reading (the paper's check starts at the reading).
        if self.settings.mode == Mode::Paper {
            scene
        } else {
            scene.faster_v_mps = ramps.start().faster_than_reading_mps();
            let w0 = scene.start_w(state.twist.w_radps);
            let v0 = scene.start_v(state.twist.v_mps);
            scene.with_first(v0, w0)
        }
    }

    /// The downhill pull along the body, g·sin α·cos δ, over every heading
    /// the vehicle can sweep while it stops from `state`: its turn (widened
    /// by the turn-rate bound) runs on through phase 1 and then decays at
    /// the guaranteed yaw deceleration. A stop whose rate is set at today's
    /// heading alone can be end-safe there and pitch the vehicle over once
    /// the turn has swung its nose downhill (a 40° Husky spinning at
    /// 2 rad/s sweeps 24–38° while it stops).
    fn stop_pull_range(
        &self,
        state: &MeasuredState,
        w_span: Interval,
        lateral_gravity_mps2: f64,
    ) -> Interval {
        let w = state.twist.w_radps;
        let e_w = self
            .platform
            .error_bounds
            .turn_rate_radps(state.twist.v_mps.abs(), w.abs());
        let t1 = self.settings.period_s + self.settings.latency_s;
        let alpha = self.platform.limits.yaw_brake_decel_radps2;
        // Heading change of a turn rate r held for t1, then braked: monotone
        // in r, so the rate bounds give the heading bounds.
        let swept = |r: f64| r * t1 + r * r.abs() / (2.0 * alpha);
        let h = state.attitude.heading_from_fall_line_rad;
        // Every heading from now to the end of the sweep.
        let c = Interval {
            lo: h + swept(w_span.lo - e_w).min(0.0),
            hi: h + swept(w_span.hi + e_w).max(0.0),
        }
        .cos_range();
        Interval {
            lo: lateral_gravity_mps2 * c.lo,
            hi: lateral_gravity_mps2 * c.hi,
        }
    }

    /// The model's phase-1 samples executing `cmd` from `start`, handed to
    /// `f`. The usual horizon (7 samples by default) fits a small buffer:
    /// zeroing the full `MAX_PREDICTION_SAMPLES` one (4 KiB) cost more than
    /// a tube segment, once per tube.
    fn with_prediction<R>(&self, start: Twist, cmd: Twist, f: impl FnOnce(&[Twist]) -> R) -> R {
        const SMALL: usize = 16;
        let n = self.phase1_samples;
        if n <= SMALL {
            let mut buf = [Twist::ZERO; SMALL];
            let samples = &mut buf[..n];
            self.model.predict(start, cmd, samples);
            f(samples)
        } else {
            let mut buf = [Twist::ZERO; MAX_PREDICTION_SAMPLES];
            let samples = &mut buf[..n.min(MAX_PREDICTION_SAMPLES)];
            self.model.predict(start, cmd, samples);
            f(samples)
        }
    }

    /// The stop to output and its tube, with the drive-under-CG speed-up
    /// `recovery` where it applies: the speed-up is the answer only where
    /// the check vouches for it, or where the plain stop fails too but
    /// friction could stop it (there it is the manoeuvre that kept
    /// paper-40deg trial 75 upright; where friction could not, nothing
    /// would take the added speed off again). Where it
    /// fails and the plain stop passes, the plain stop is returned (and no
    /// recovery): the state is recoverable and every output from a
    /// recoverable state must pass. Every path that outputs a stop takes it
    /// from here (a release hold output the speed-up unchecked:
    /// `a_release_hold_never_outputs_a_speed_up_the_check_fails`).
    fn vouched_stop(
        &self,
        scene: &Scene,
        start: Twist,
        recovery: Option<Twist>,
    ) -> (Twist, TubeResult, Option<Twist>) {
        let rho_max = self.settings.rho_max;
        let plain = scene.ramps.stop();
        let Some(up) = recovery else {
            return (plain, self.command_tube(scene, start, plain), None);
        };
        let b = self.command_tube(scene, start, up);
        if b.ok(rho_max) {
            return (up, b, recovery);
        }
        let p = self.command_tube(scene, start, plain);
        // Where friction cannot guarantee the plain stop either (the slope
        // is steeper than the told grip holds), the speed-up would add
        // speed that nothing can take off again: the plain stop. (It sent
        // a stock Jackal at rest on 41.9° to 0.45 m/s downhill, then the
        // next tick's stop pitched it over: random-slopes trial 179.)
        if p.ok(rho_max) || !p.stoppable {
            (plain, p, None)
        } else {
            (up, b, recovery)
        }
    }

    /// The stop a release hold outputs and its tube: the stop already
    /// checked this step (`brake`), else [`Self::vouched_stop`]'s, whose
    /// choice updates `stop` and `recovery`.
    fn held_stop(
        &self,
        scene: &Scene,
        start: Twist,
        brake: Option<TubeResult>,
        stop: &mut Twist,
        recovery: &mut Option<Twist>,
    ) -> TubeResult {
        match brake {
            Some(b) => b,
            None => {
                let (s, b, r) = self.vouched_stop(scene, start, *recovery);
                (*stop, *recovery) = (s, r);
                b
            }
        }
    }

    /// Phase 1 executing `cmd` through the model (widened by the error
    /// bounds), then phase 2.
    fn command_tube(&self, scene: &Scene, start: Twist, cmd: Twist) -> TubeResult {
        self.command_tube_as(scene, start, cmd, false)
    }

    /// [`Self::command_tube`] for a caller that reads only whether it passes
    /// (`Tube::start_verdict`): a passing result is the full tube's, bit for
    /// bit; a failing one stops at the first segment over the limit.
    fn command_verdict(&self, scene: &Scene, start: Twist, cmd: Twist) -> TubeResult {
        self.command_tube_as(scene, start, cmd, true)
    }

    fn command_tube_as(
        &self,
        scene: &Scene,
        start: Twist,
        cmd: Twist,
        verdict_only: bool,
    ) -> TubeResult {
        // With a gyro yaw rate the tube covers every start between it and
        // the odometry's, and with a reading the platform may have outrun
        // (`Scene::faster_v_mps`) every speed between the two: both models'
        // predictions are monotone in the start's speed and turn rate (the
        // linear graph is affine in its state; the rate-limited ramp from a
        // larger start stays above), so the hull of the corners'
        // predictions, sample by sample, holds every start between.
        let v0 = scene.start_v(start.v_mps);
        let w0 = scene.start_w(start.w_radps);
        // Every corner of the start box, one per distinct end (the hull is
        // the same whatever their order).
        let ends = |i: Interval| if i.lo == i.hi { 1 } else { 2 };
        let mut starts = [Twist::ZERO; 4];
        let mut n_starts = 0;
        for v in [v0.lo, v0.hi].into_iter().take(ends(v0)) {
            for w in [w0.lo, w0.hi].into_iter().take(ends(w0)) {
                if let Some(slot) = starts.get_mut(n_starts) {
                    *slot = Twist::new(v, w);
                    n_starts += 1;
                }
            }
        }
        let starts = starts.get(..n_starts).unwrap_or(&[]);
        self.with_prediction_hull(starts, cmd, |boxes, accel| {
            let eb = &self.platform.error_bounds;
            let (va, wa) = (cmd.v_mps.abs(), cmd.w_radps.abs());
            let (e_v, e_w) = (eb.speed_mps(va, wa), eb.turn_rate_radps(va, wa));
            let dt = self.model.sample_period_s();
            let mut tube = if verdict_only {
                Tube::start_verdict(scene, v0, w0)
            } else {
                Tube::start(scene, v0, w0)
            };
            for (v, w) in boxes {
                if tube.failed() {
                    break;
                }
                tube.advance(v.widened(e_v), w.widened(e_w), accel, dt);
            }
            tube.brake_and_finish()
        })
    }

    /// The model's phase-1 predictions executing `cmd` from each of
    /// `starts`, as (speed, turn-rate) hulls sample by sample, with the
    /// hull of their mean longitudinal accelerations (module docs of
    /// `reach`: the speed error bound is a tracking offset, not a rate),
    /// handed to `f`. No start: no samples, no acceleration.
    fn with_prediction_hull<R>(
        &self,
        starts: &[Twist],
        cmd: Twist,
        f: impl FnOnce(&[(Interval, Interval)], Interval) -> R,
    ) -> R {
        const SMALL: usize = 16;
        let empty = (Interval::point(0.0), Interval::point(0.0));
        let n = self.phase1_samples.min(MAX_PREDICTION_SAMPLES);
        if n <= SMALL {
            let mut acc = [empty; SMALL];
            let boxes = acc.get_mut(..n).unwrap_or(&mut []);
            let accel = self.fold_predictions(starts, cmd, boxes);
            f(boxes, accel)
        } else {
            let mut acc = [empty; MAX_PREDICTION_SAMPLES];
            let boxes = acc.get_mut(..n).unwrap_or(&mut []);
            let accel = self.fold_predictions(starts, cmd, boxes);
            f(boxes, accel)
        }
    }

    fn fold_predictions(
        &self,
        starts: &[Twist],
        cmd: Twist,
        boxes: &mut [(Interval, Interval)],
    ) -> Interval {
        let phase1_s = self.model.sample_period_s() * boxes.len() as f64;
        let mut accel: Option<Interval> = None;
        for (i, s0) in starts.iter().enumerate() {
            self.with_prediction(*s0, cmd, |samples| {
                for (b, s) in boxes.iter_mut().zip(samples) {
                    let p = (Interval::point(s.v_mps), Interval::point(s.w_radps));
                    *b = if i == 0 {
                        p
                    } else {
                        (b.0.hull(p.0), b.1.hull(p.1))
                    };
                }
                let v_end = samples.last().map_or(s0.v_mps, |s| s.v_mps);
                let mean = if phase1_s > 0.0 {
                    (v_end - s0.v_mps) / phase1_s
                } else {
                    0.0
                };
                accel =
                    Some(accel.map_or(Interval::point(mean), |a| a.hull(Interval::point(mean))));
            });
        }
        accel.unwrap_or(Interval::point(0.0))
    }

    /// Phase 1 over every twist the platform can reach within its
    /// acceleration and velocity limits, widened by the error bound of the
    /// largest command, then phase 2. Only `ok` is exact (a verdict tube,
    /// `Tube::start_verdict`).
    fn envelope_tube(&self, scene: &Scene, start: Twist) -> TubeResult {
        let l = &self.platform.limits;
        let eb = &self.platform.error_bounds;
        let dt = self.model.sample_period_s();
        // The error bounds are functions of the *command* (Eq. 11), and any
        // command up to the limits may be next: use the largest. (Evaluating
        // them at the twist reached so far let a safeable state hide a
        // failing corner command: tests/properties.proptest-regressions.)
        let (e_v, e_w) = (
            eb.speed_mps(l.v_max_mps, l.w_max_radps),
            eb.turn_rate_radps(l.v_max_mps, l.w_max_radps),
        );
        // The platform only ever receives shaped commands (or the controlled
        // stop), so its mean acceleration stays within the end-safe limits.
        let (dec, acc) = scene.ramps.allowed_mps2();
        let accel = Interval { lo: -dec, hi: acc };
        // Only its verdict is read.
        let v0 = scene.start_v(start.v_mps);
        let mut tube = Tube::start_verdict(scene, v0, Interval::point(start.w_radps));
        for k in 1..=self.phase1_samples {
            if tube.failed() {
                break;
            }
            let t = dt * k as f64;
            let reach_v = |v: f64| reachable(v, l.accel_max_mps2 * t, l.v_max_mps);
            let v = reach_v(v0.lo).hull(reach_v(v0.hi));
            // Realised turn rates: the controller's turn gain (controller
            // track / β, > 1 for the stock Husky) scales the commanded limits.
            let reach_w = |w0: f64| {
                reachable(
                    w0,
                    self.turn_gain * l.yaw_accel_max_radps2 * t,
                    self.turn_gain * l.w_max_radps,
                )
            };
            let w0 = scene.start_w(start.w_radps);
            let w = reach_w(w0.lo).hull(reach_w(w0.hi));
            tube.advance(v.widened(e_v), w.widened(e_w), accel, dt);
        }
        tube.brake_and_finish()
    }

    fn step_sound(
        &mut self,
        now_s: f64,
        prev_now_s: Option<f64>,
        scene: &Scene,
        state: &MeasuredState,
        proposed: Twist,
    ) -> Decision {
        let rho_max = self.settings.rho_max;
        let (index_now, index_now_side) = {
            let w0 = scene.start_w(state.twist.w_radps);
            let (a, b) = (
                scene.index_now(state.twist.v_mps, w0.lo),
                scene.index_now(state.twist.v_mps, w0.hi),
            );
            if b.0 > a.0 {
                b
            } else {
                a
            }
        };
        // The command the platform would get if the check passes it: its
        // speed change limited to the end-safe acceleration.
        let cmd = scene.ramps.shape(proposed);
        let shaped = cmd != proposed;
        // Where braking would pitch the vehicle over its leading axle and the
        // command asks for more speed that way, the "stop" speeds up toward
        // it instead (`Ramps::drive_under_cg`): every path below that
        // brakes outputs this.
        let mut recovery = scene.ramps.drive_under_cg(proposed.v_mps);
        let mut stop = recovery.unwrap_or_else(|| scene.ramps.stop());
        let cand = self.command_tube(scene, state.twist, cmd);
        let cand_ok = cand.ok(rho_max);
        // Safeable needs the envelope; the candidate check guards against a
        // model that leaves the envelope (then the state is treated as
        // critical). A state is recoverable when some available manoeuvre
        // leaves a safe stop: the proposed command itself, or the controlled
        // stop now; the stop's tube is only needed when the command fails.
        let env_ok = cand_ok && self.envelope_tube(scene, state.twist).ok(rho_max);
        let brake = if cand_ok {
            None
        } else {
            let (s, b, r) = self.vouched_stop(scene, state.twist, recovery);
            (stop, recovery) = (s, r);
            Some(b)
        };
        let class = match brake {
            None if env_ok => Class::Safeable,
            None => Class::Critical,
            Some(b) if b.ok(rho_max) => Class::Critical,
            Some(_) => Class::Unsafe,
        };
        let (mut scale, mut reason, mut out_tube) = match (class, brake) {
            (Class::Safeable, _) => (1.0, Reason::Safeable, cand),
            (Class::Critical, _) if cand_ok => (1.0, Reason::CommandRecoverable, cand),
            // The command fails but the stop passes. Where a turn (the
            // command's, or a part of it) lowers the worst static index and
            // its own tube passes, the stop keeps it: braking straight there
            // dropped the turn the unsafe ticks before had kept, and the
            // release after a stop scaled it with the speed, so the nose
            // lingered near the fall line (the fold campaign, trial 586).
            (Class::Critical, Some(b)) => {
                let (base, base_tube, steered) =
                    match self.passing_steered_stop(scene, state.twist, stop, cmd) {
                        Some((s, t)) => (s, t, true),
                        None => (stop, b, false),
                    };
                stop = base;
                let (s, t) = if self.settings.mode == Mode::Limit {
                    self.largest_safe_scale(scene, state.twist, stop, cmd, base_tube)
                } else {
                    (0.0, base_tube)
                };
                let reason = if s > 0.0 {
                    Reason::CommandLimited
                } else if steered {
                    Reason::SteeredStop
                } else {
                    Reason::CommandUnrecoverable
                };
                (s, reason, t)
            }
            // No stop is safe: a command whose worst case is no worse than
            // stopping now and that ends lower (the same tube maths) is the
            // better of the two, so it passes. Only where friction can stop
            // the vehicle: otherwise neither tube reaches a standstill (both
            // end after phase 1) and comparing them shows nothing (it passed
            // (1 m/s, 2 rad/s) at 0.35 m/s on a pitching 40° Husky).
            (Class::Unsafe, Some(b))
                if cand.stoppable
                    && b.stoppable
                    && cand.peak <= b.peak
                    && cand.last <= b.last - RISK_LOWERING_MIN_DROP =>
            {
                (1.0, Reason::RiskLowering, cand)
            }
            // No stop passes but friction could stop it, and the command
            // turns the chassis where the slope loads it less (a nose
            // facing down a slope its front cannot hold, turning across):
            // the stop keeps that turn. Braking straight held the nose
            // downhill until a crest pitched it over where the unmonitored
            // turn stayed upright (`Reason::SteeredStop`). Not where
            // friction cannot stop it: there neither tube says anything
            // (`past_the_friction_limit_no_command_passes_as_risk_lowering`).
            (Class::Unsafe, Some(b)) if b.stoppable => match self.steered_stop(scene, stop, cmd) {
                Some(steered) => {
                    stop = steered;
                    (
                        0.0,
                        Reason::SteeredStop,
                        self.command_tube(scene, state.twist, stop),
                    )
                }
                None => (0.0, Reason::Unrecoverable, b),
            },
            (_, Some(b)) => (
                0.0,
                if b.stoppable {
                    Reason::Unrecoverable
                } else {
                    Reason::CannotStopOnSlope
                },
                b,
            ),
            // Unreachable (Unsafe always has a brake tube); stopping is the safe answer.
            (_, None) => (0.0, Reason::Unrecoverable, cand),
        };
        if scale < 1.0 {
            self.memory.last_intervention_s = Some(now_s);
        }
        match self.settings.mode {
            Mode::Brake => {
                let held = self
                    .memory
                    .last_intervention_s
                    .is_some_and(|t| now_s - t < self.settings.release_hold_s);
                // A risk-lowering command is better than the stop the hold
                // would give (the check shows it): it is not held.
                if scale == 1.0 && held && reason != Reason::RiskLowering {
                    scale = 0.0;
                    reason = Reason::ReleaseHold;
                    out_tube = self.held_stop(scene, state.twist, brake, &mut stop, &mut recovery);
                }
            }
            Mode::Limit => {
                // After a full stop, hold it for `limit_stop_hold_s` (0 by
                // default) before λ may rise again; the rise itself is
                // capped at `limit_release_per_s` below, each step checked.
                if scale <= 0.0 {
                    self.memory.last_stop_s = Some(now_s);
                } else if reason == Reason::RiskLowering {
                    // Better than the stop (or any blend toward it) by the
                    // check: neither held nor capped.
                } else if self
                    .memory
                    .last_stop_s
                    .is_some_and(|t| now_s - t < self.settings.limit_stop_hold_s)
                {
                    scale = 0.0;
                    reason = Reason::ReleaseHold;
                    out_tube = self.held_stop(scene, state.twist, brake, &mut stop, &mut recovery);
                }
                if let Some(prev) = prev_now_s.filter(|_| reason != Reason::RiskLowering) {
                    let cap =
                        self.memory.last_scale + self.settings.limit_release_per_s * (now_s - prev);
                    if scale > cap {
                        // Only kept if it passes, when it is the full tube.
                        let t = self.command_verdict(scene, state.twist, blend(stop, cmd, cap));
                        if t.ok(rho_max) {
                            scale = cap;
                            reason = Reason::ReleaseHold;
                            out_tube = t;
                        }
                    }
                }
            }
            Mode::Paper => {}
        }
        self.memory.last_scale = scale;
        if scale >= 1.0 && shaped && !matches!(reason, Reason::ReleaseHold | Reason::RiskLowering) {
            reason = Reason::AccelerationLimited;
        }
        if scale <= 0.0 && recovery.is_some() && reason != Reason::SteeredStop {
            reason = Reason::DriveUnderCg;
        }
        let action = if scale >= 1.0 {
            if shaped {
                Action::Limit
            } else {
                Action::Pass
            }
        } else if scale <= 0.0 {
            Action::Brake
        } else {
            Action::Limit
        };
        Decision {
            class,
            action,
            output: if scale <= 0.0 {
                stop
            } else {
                blend(stop, cmd, scale)
            },
            limit_scale: scale,
            peak_index: cand.peak,
            peak_side: cand.side,
            output_peak_index: out_tube.peak,
            index_now,
            index_now_side,
            margin: rho_max - cand.peak,
            time_to_limit_s: cand.first_exceed_s,
            reason,
            paper: None,
        }
    }

    /// Bisection for the largest λ whose blend of the controlled stop and
    /// the command passes; only verified values are returned (λ = 0 is the
    /// stop, known to pass in a critical state).
    /// Whether `steered` (the stop's speed with a turn) lowers the worst
    /// static index where no stop passes: at every heading of its sweep (the
    /// turn held for [`TURN_LOOKAHEAD_S`], then braked at the guaranteed yaw
    /// deceleration; [`TURN_SWEEP_SAMPLES`] of them) the index with its own
    /// lateral load v·ω is no higher than the straight stop's here, and at
    /// the sweep's end at least [`RISK_LOWERING_MIN_DROP`] lower. Both carry
    /// the same tilt-rate and observer loads. The yaw-energy margin is left
    /// out: it is the same whichever way the chassis turns, and past the
    /// limit already it refuses every turn, which leaves the nose where the
    /// slope loads it most. The sweep is what keeps a fast turn out: judged
    /// at one heading, a 2 rad/s turn of a mast Husky on 24.7° looked
    /// lower half a second on, then carried it across the slope and over
    /// its side (the fold campaign, trial 592).
    fn turn_unloads(&self, scene: &Scene, stop: Twist, steered: Twist) -> bool {
        let w = steered.w_radps;
        let alpha = self.platform.limits.yaw_brake_decel_radps2;
        if w == 0.0 || !w.is_finite() || alpha.is_nan() || alpha <= 0.0 {
            return false;
        }
        let (here, _) = scene.index_now(stop.v_mps, 0.0);
        if !here.is_finite() {
            return false;
        }
        // The heading the turn sweeps: held for the lookahead, then braked
        // to a stop at the guaranteed yaw deceleration. At most a quarter
        // turn ([`TURN_SWEEP_MAX_RAD`]): past it the turn is a spin, not a
        // steer off the fall line.
        let sweep_rad = w * TURN_LOOKAHEAD_S + w * w.abs() / (2.0 * alpha);
        if sweep_rad.is_nan() || sweep_rad.abs() > TURN_SWEEP_MAX_RAD {
            return false;
        }
        let index_at = |k: usize| {
            let mut ahead = *scene;
            ahead.heading_rad =
                scene.heading_rad + sweep_rad * k as f64 / TURN_SWEEP_SAMPLES as f64;
            ahead.index_now(steered.v_mps, w).0
        };
        // At the end lower than it is now (checked first: the cheapest
        // refusal).
        let end = index_at(TURN_SWEEP_SAMPLES);
        if end.is_nan() || end > here - RISK_LOWERING_MIN_DROP {
            return false;
        }
        // On the way no higher than the straight stop may drift to: it
        // holds its heading only as well as a braking skid does, so what it
        // may load is the worst within that drift (at least `here`; found
        // only where a sample exceeds `here`).
        let mut held: Option<f64> = None;
        for k in 1..TURN_SWEEP_SAMPLES {
            let there = index_at(k);
            if there.is_nan() {
                return false;
            }
            if there <= here {
                continue;
            }
            let bound = *held.get_or_insert_with(|| {
                let drift_rad = (STOP_HEADING_DRIFT_RATE_RADPS
                    * scene.ramps.stop_duration_s(stop.v_mps))
                .min(STOP_HEADING_DRIFT_MAX_RAD);
                worst_within_drift(scene, stop.v_mps, drift_rad).max(here)
            });
            if there > bound {
                return false;
            }
        }
        true
    }

    /// The stop keeping the command's turn, `(stop.v, cmd.w)`, or that turn
    /// halved up to [`STEERED_STOP_HALVINGS`] times, the largest whose sweep
    /// lowers the worst static index ([`Self::turn_unloads`]); `None` where
    /// none does.
    fn steered_stop(&self, scene: &Scene, stop: Twist, cmd: Twist) -> Option<Twist> {
        self.first_steered(scene, stop, cmd, Some)
    }

    /// [`Self::steered_stop`] where the straight stop passes too: the
    /// largest of its turns whose own tube passes, with that tube (only
    /// what the check vouches for is output from a recoverable state).
    fn passing_steered_stop(
        &self,
        scene: &Scene,
        start: Twist,
        stop: Twist,
        cmd: Twist,
    ) -> Option<(Twist, TubeResult)> {
        self.first_steered(scene, stop, cmd, |steered| {
            let t = self.command_verdict(scene, start, steered);
            t.ok(self.settings.rho_max).then_some((steered, t))
        })
    }

    /// The first of the stop's turns (the command's, then halved up to
    /// [`STEERED_STOP_HALVINGS`] times) whose sweep lowers the worst static
    /// index and that `accept` takes.
    fn first_steered<R>(
        &self,
        scene: &Scene,
        stop: Twist,
        cmd: Twist,
        mut accept: impl FnMut(Twist) -> Option<R>,
    ) -> Option<R> {
        let mut w = cmd.w_radps;
        for _ in 0..=STEERED_STOP_HALVINGS {
            let steered = Twist::new(stop.v_mps, w);
            if self.turn_unloads(scene, stop, steered) {
                if let Some(r) = accept(steered) {
                    return Some(r);
                }
            }
            w *= 0.5;
        }
        None
    }

    fn largest_safe_scale(
        &self,
        scene: &Scene,
        start: Twist,
        stop: Twist,
        cmd: Twist,
        brake: TubeResult,
    ) -> (f64, TubeResult) {
        let (mut lo, mut hi, mut best) = (0.0, 1.0, brake);
        for _ in 0..self.settings.limit_search_steps {
            let mid = 0.5 * (lo + hi);
            // Only kept if it passes, when it is the full tube.
            let t = self.command_verdict(scene, start, blend(stop, cmd, mid));
            if t.ok(self.settings.rho_max) {
                lo = mid;
                best = t;
            } else {
                hi = mid;
            }
        }
        (lo, best)
    }

    fn step_paper(
        &mut self,
        now_s: f64,
        scene: &Scene,
        state: &MeasuredState,
        cmd: Twist,
    ) -> Decision {
        if let Some((at, last)) = self.memory.paper_last {
            if now_s - at < self.settings.period_s - 1e-9 {
                let mut d = last;
                d.reason = Reason::PaperHold;
                if d.action == Action::Pass {
                    d.output = cmd;
                }
                return d;
            }
        }
        let predicted = self.with_prediction(state.twist, cmd, |samples| {
            samples.last().copied().unwrap_or(state.twist)
        });
        let sin_xi = sin(state.attitude.slope_rad) * sin(state.attitude.heading_from_fall_line_rad);
        let p = crate::paper::PaperCheck::new(&self.platform).evaluate(predicted, cmd, sin_xi);
        let (index_now, index_now_side) = scene.index_now(state.twist.v_mps, state.twist.w_radps);
        let (class, reason) = if p.ltr_predicted.abs() >= 1.0 {
            (Class::Unsafe, Reason::PaperUnsafe)
        } else if p.ltr_critical.abs() >= 1.0 {
            (Class::Critical, Reason::PaperCritical)
        } else {
            (Class::Safeable, Reason::PaperSafeable)
        };
        let pass = class == Class::Safeable;
        let side = if p.ltr_predicted >= 0.0 {
            Side::Right
        } else {
            Side::Left
        };
        let d = Decision {
            class,
            action: if pass { Action::Pass } else { Action::Brake },
            output: if pass { cmd } else { Twist::ZERO },
            limit_scale: if pass { 1.0 } else { 0.0 },
            peak_index: p.ltr_predicted.abs(),
            peak_side: side,
            output_peak_index: if pass {
                p.ltr_predicted.abs()
            } else {
                index_now
            },
            index_now,
            index_now_side,
            margin: 1.0 - p.ltr_predicted.abs(),
            time_to_limit_s: None,
            reason,
            paper: Some(p),
        };
        self.memory.paper_last = Some((now_s, d));
        d
    }
}

/// A plausible IMU specific-force sample: finite, each axis within
/// [`SPECIFIC_FORCE_MAX_MPS2`].
/// The worst static index (no turn, at speed `v_mps`) over the headings
/// within `drift_rad` of the scene's: nine evenly spaced, and each of the
/// four headings where one tip line's slope load peaks (facing down, up and
/// across) that lies within the drift.
fn worst_within_drift(scene: &Scene, v_mps: f64, drift_rad: f64) -> f64 {
    let mut at = *scene;
    let mut worst = f64::NEG_INFINITY;
    let mut try_heading = |h: f64| {
        at.heading_rad = h;
        let (i, _) = at.index_now(v_mps, 0.0);
        if i.is_nan() || i > worst {
            worst = i;
        }
    };
    for k in -4i32..=4 {
        try_heading(scene.heading_rad + drift_rad * f64::from(k) / 4.0);
    }
    let half_pi = core::f64::consts::FRAC_PI_2;
    for quarter in -2i32..=2 {
        let peak = half_pi * f64::from(quarter);
        // The same heading seen from the scene's, wrapped to [−π, π].
        let d = crate::math::atan2(sin(peak - scene.heading_rad), cos(peak - scene.heading_rad));
        if d.abs() <= drift_rad {
            try_heading(scene.heading_rad + d);
        }
    }
    worst
}

fn check_specific_force(stamp_s: f64, f_body_mps2: [f64; 3]) -> Result<(), Reason> {
    if !stamp_s.is_finite() || f_body_mps2.iter().any(|x| !x.is_finite()) {
        return Err(Reason::NonFinite(Field::SpecificForce));
    }
    match f_body_mps2
        .iter()
        .find(|x| x.abs() > SPECIFIC_FORCE_MAX_MPS2)
    {
        Some(&value) => Err(Reason::OutOfRange {
            field: Field::SpecificForce,
            value,
            limit: SPECIFIC_FORCE_MAX_MPS2,
        }),
        None => Ok(()),
    }
}

/// Values reachable from `x0` within `±d`, clamped to `±max` (an over-limit
/// start can only come back toward the limit).
fn reachable(x0: f64, d: f64, max: f64) -> Interval {
    Interval {
        lo: (x0 - d).max(x0.min(-max)),
        hi: (x0 + d).min(x0.max(max)),
    }
}
