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
use crate::ramp::{blend, Ramps};
use crate::reach::{brake_decel_on_slope, Scene, Tube, TubeResult};
use crate::rollover::{IndexForm, RolloverIndex, Side};
use crate::settings::{Mode, Settings, MAX_PREDICTION_SAMPLES};
use crate::terrain::Attitude;

/// A measured speed or turn rate beyond this multiple of the platform's own
/// limit is treated as a sensor fault, not a state to reason about.
pub const MEASURED_RANGE_FACTOR: f64 = 3.0;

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
    last_intervention_s: Option<f64>,
    /// Limit mode: the last tick that output the full stop (λ = 0).
    last_stop_s: Option<f64>,
    last_scale: f64,
    paper_last: Option<(f64, Decision)>,
    /// The observer's low-passed lateral specific force: (time of the last
    /// sample, s; value, m/s², + toward the left).
    lateral_force: Option<(f64, f64)>,
    /// The last specific-force sample was not finite.
    force_fault: bool,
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
    /// A non-finite sample makes the next `step`s fail safe until a finite
    /// one arrives; a sample older than the filtered value is skipped.
    pub fn observe_specific_force(&mut self, stamp_s: f64, f_body_mps2: [f64; 3]) {
        let tau = self.settings.load_observer_tau_s;
        if tau <= 0.0 {
            return;
        }
        let f_y = f_body_mps2[1];
        if !stamp_s.is_finite() || f_body_mps2.iter().any(|x| !x.is_finite()) {
            self.memory.force_fault = true;
            self.memory.lateral_force = None;
            return;
        }
        self.memory.force_fault = false;
        self.memory.lateral_force = match self.memory.lateral_force {
            Some((t, y)) if stamp_s > t => {
                let k = (stamp_s - t) / (tau + (stamp_s - t));
                Some((stamp_s, y + k * (f_y - y)))
            }
            Some(old) => Some(old),
            None => Some((stamp_s, f_y)),
        };
    }

    /// One decision tick at time `now_s` (any monotonic clock, s).
    pub fn step(&mut self, now_s: f64, state: &MeasuredState, proposed: Twist) -> Decision {
        if let Err(reason) = self.check_inputs(now_s, state, proposed) {
            return self.fail_safe(now_s, reason);
        }
        if self.memory.force_fault {
            return self.fail_safe(now_s, Reason::NonFinite(Field::SpecificForce));
        }
        let prev_now_s = self.memory.last_now_s.replace(now_s);
        if let Some(prev) = prev_now_s {
            if now_s < prev {
                return self.fail_safe(now_s, Reason::ClockWentBackwards);
            }
        }
        let scene = self.scene(state);
        match self.settings.mode {
            Mode::Paper => self.step_paper(now_s, &scene, state, proposed),
            Mode::Brake | Mode::Limit => {
                self.step_sound(now_s, prev_now_s, &scene, state, proposed)
            }
        }
    }

    /// Checks `command` from `state` without changing the monitor.
    pub fn assess_command(&self, state: &MeasuredState, command: Twist) -> Assessment {
        let scene = self.scene(state);
        let r = self.command_tube(&scene, state.twist, command);
        Assessment {
            ok: r.ok(self.settings.rho_max),
            ..r.into()
        }
    }

    /// True when the controlled stop from `state` keeps the index under the
    /// limit.
    pub fn is_recoverable(&self, state: &MeasuredState) -> bool {
        let scene = self.scene(state);
        let stop = scene.ramps.stop(state.twist);
        self.command_tube(&scene, state.twist, stop)
            .ok(self.settings.rho_max)
    }

    /// The controlled stop's command from `state`: the measured speed moved
    /// toward zero by one period at the stop's deceleration, no turn. What
    /// the brake outputs (the platform's own deceleration of a (0, 0)
    /// command is its acceleration limit, 20 m/s² on the Jackal, which
    /// pitches it over braking downhill).
    pub fn controlled_stop(&self, state: &MeasuredState) -> Twist {
        self.scene(state).ramps.stop(state.twist)
    }

    fn fail_safe(&mut self, now_s: f64, reason: Reason) -> Decision {
        if now_s.is_finite() {
            self.memory.last_now_s = Some(now_s);
            self.memory.last_intervention_s = Some(now_s);
        }
        self.memory.last_scale = 0.0;
        self.memory.paper_last = None;
        Decision::fail_safe(reason)
    }

    fn check_inputs(&self, now_s: f64, state: &MeasuredState, cmd: Twist) -> Result<(), Reason> {
        let l = &self.platform.limits;
        let finite = [
            (Field::Now, now_s),
            (Field::StateStamp, state.stamp_s),
            (Field::MeasuredSpeed, state.twist.v_mps),
            (Field::MeasuredTurnRate, state.twist.w_radps),
            (Field::Slope, state.attitude.slope_rad),
            (Field::Heading, state.attitude.heading_from_fall_line_rad),
            (Field::CommandSpeed, cmd.v_mps),
            (Field::CommandTurnRate, cmd.w_radps),
        ];
        for (field, x) in finite {
            if !x.is_finite() {
                return Err(Reason::NonFinite(field));
            }
        }
        let tol = 1.0 + 1e-9;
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
            (Field::CommandSpeed, cmd.v_mps, l.v_max_mps * tol),
            (Field::CommandTurnRate, cmd.w_radps, l.w_max_radps * tol),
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

    fn scene(&self, state: &MeasuredState) -> Scene {
        let attitude: &Attitude = &state.attitude;
        let (sa, ca) = (sin(attitude.slope_rad), cos(attitude.slope_rad));
        let l = &self.platform.limits;
        let heading = attitude.heading_from_fall_line_rad;
        let ramps = Ramps::new(
            &self.index,
            l,
            G_MPS2 * sa * cos(heading),
            ca,
            self.settings.rho_max,
            self.settings.period_s,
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
        };
        // The measured-load observer: what the IMU says pushes toward a side
        // beyond the model's v·ω + g·sin α·sin δ at the measured state. A
        // filtered value older than the state's age limit is not used.
        if let Some((t, f_y)) = self.memory.lateral_force {
            let fresh = self.settings.max_state_age_s <= 0.0
                || (state.stamp_s - t).abs() <= self.settings.max_state_age_s;
            if fresh && self.settings.load_observer_tau_s > 0.0 {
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
        scene
    }

    /// Phase 1 executing `cmd` through the model (widened by the error
    /// bounds), then phase 2.
    fn command_tube(&self, scene: &Scene, start: Twist, cmd: Twist) -> TubeResult {
        let mut buf = [Twist::ZERO; MAX_PREDICTION_SAMPLES];
        let n = self.phase1_samples;
        let samples = &mut buf[..n];
        self.model.predict(start, cmd, samples);
        let eb = &self.platform.error_bounds;
        let (va, wa) = (cmd.v_mps.abs(), cmd.w_radps.abs());
        let (e_v, e_w) = (eb.speed_mps(va, wa), eb.turn_rate_radps(va, wa));
        let dt = self.model.sample_period_s();
        // The mean longitudinal acceleration phase 1 needs (module docs of
        // `reach`): the speed error bound is a tracking offset, not a rate.
        let v_end = samples.last().map_or(start.v_mps, |s| s.v_mps);
        let phase1_s = dt * n as f64;
        let accel = Interval::point(if phase1_s > 0.0 {
            (v_end - start.v_mps) / phase1_s
        } else {
            0.0
        });
        let mut tube = Tube::start(
            scene,
            Interval::point(start.v_mps),
            Interval::point(start.w_radps),
        );
        for s in samples.iter() {
            tube.advance(
                Interval::around(s.v_mps, e_v),
                Interval::around(s.w_radps, e_w),
                accel,
                dt,
            );
        }
        tube.brake_and_finish()
    }

    /// Phase 1 over every twist the platform can reach within its
    /// acceleration and velocity limits, widened by the error bound of the
    /// largest command, then phase 2.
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
        let mut tube = Tube::start(
            scene,
            Interval::point(start.v_mps),
            Interval::point(start.w_radps),
        );
        for k in 1..=self.phase1_samples {
            let t = dt * k as f64;
            let v = reachable(start.v_mps, l.accel_max_mps2 * t, l.v_max_mps);
            // Realised turn rates: the controller's turn gain (controller
            // track / β, > 1 for the stock Husky) scales the commanded limits.
            let w = reachable(
                start.w_radps,
                self.turn_gain * l.yaw_accel_max_radps2 * t,
                self.turn_gain * l.w_max_radps,
            );
            tube.advance(
                Interval {
                    lo: v.lo - e_v,
                    hi: v.hi + e_v,
                },
                Interval {
                    lo: w.lo - e_w,
                    hi: w.hi + e_w,
                },
                accel,
                dt,
            );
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
        let (index_now, index_now_side) = scene.index_now(state.twist.v_mps, state.twist.w_radps);
        // The command the platform would get if the check passes it: its
        // speed change limited to the end-safe acceleration.
        let cmd = scene.ramps.shape(state.twist, proposed);
        let shaped = cmd != proposed;
        let stop = scene.ramps.stop(state.twist);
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
            Some(self.command_tube(scene, state.twist, stop))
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
            (Class::Critical, Some(b)) if self.settings.mode == Mode::Limit => {
                let (s, t) = self.largest_safe_scale(scene, state.twist, stop, cmd, b);
                (
                    s,
                    if s > 0.0 {
                        Reason::CommandLimited
                    } else {
                        Reason::CommandUnrecoverable
                    },
                    t,
                )
            }
            (Class::Critical, Some(b)) => (0.0, Reason::CommandUnrecoverable, b),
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
                if scale == 1.0 && held {
                    scale = 0.0;
                    reason = Reason::ReleaseHold;
                    out_tube = brake.unwrap_or_else(|| self.command_tube(scene, state.twist, stop));
                }
            }
            Mode::Limit => {
                // After a full stop, hold it for the release time before λ
                // may rise again (as brake mode does), so a stop forced by
                // an unsafe state is not resumed into the same manoeuvre.
                if scale <= 0.0 {
                    self.memory.last_stop_s = Some(now_s);
                } else if self
                    .memory
                    .last_stop_s
                    .is_some_and(|t| now_s - t < self.settings.release_hold_s)
                {
                    scale = 0.0;
                    reason = Reason::ReleaseHold;
                    out_tube = brake.unwrap_or_else(|| self.command_tube(scene, state.twist, stop));
                }
                if let Some(prev) = prev_now_s {
                    let cap =
                        self.memory.last_scale + self.settings.limit_release_per_s * (now_s - prev);
                    if scale > cap {
                        let t = self.command_tube(scene, state.twist, blend(stop, cmd, cap));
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
        if scale >= 1.0 && shaped && reason != Reason::ReleaseHold {
            reason = Reason::AccelerationLimited;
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
            let t = self.command_tube(scene, start, blend(stop, cmd, mid));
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
        let mut buf = [Twist::ZERO; MAX_PREDICTION_SAMPLES];
        let samples = &mut buf[..self.phase1_samples];
        self.model.predict(state.twist, cmd, samples);
        let predicted = samples.last().copied().unwrap_or(state.twist);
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

/// Values reachable from `x0` within `±d`, clamped to `±max` (an over-limit
/// start can only come back toward the limit).
fn reachable(x0: f64, d: f64, max: f64) -> Interval {
    Interval {
        lo: (x0 - d).max(x0.min(-max)),
        hi: (x0 + d).min(x0.max(max)),
    }
}
