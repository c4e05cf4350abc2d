//! The turn saturation of a logging robot's controller, found in its wheel
//! speeds.
//!
//! The Norlab DRIVE Husky logs turn ω into wheel speeds through their own
//! controller, which caps the wheel-speed difference: on wet grass and with
//! the wheels lifted off the ground alike it tops out near 0.56–0.59 m/s
//! whatever the command (so it is a software limit, not the motors' torque
//! against skid resistance, which would rise with the wheels unloaded),
//! while the deflated-tile log's controller follows commands up to 1 m/s.
//! A model that turns every command into its full turn rate over-predicts
//! those saturated steps by up to 0.5 rad/s, and that error alone set the
//! fitted bound's floor.
//!
//! [`fit_turn_saturation`] finds such a plateau from the steps' settled
//! wheel-speed differences: a step is *saturated* when its commanded
//! difference exceeds the settled one by more than [`SATURATED_RATIO`]; a
//! plateau is claimed only where at least [`MIN_SATURATED_STEPS`] steps
//! saturate at one level (within [`PLATEAU_SPREAD`] of their median) and no
//! step's settled difference lies above it. [`apply`] then saturates the
//! steps' (already mapped) turn commands at the plateau, so that the model
//! is scored on what the logging controller asked of the wheels.
//!
//! This belongs to the log's controller, not to the platform file: it is
//! applied where a log was recorded through another controller
//! (`--log-track-m`); a log of the robot's own controller that saturates is
//! reported, and the platform file is left to say what its controller does.

use crate::fit::Step;

/// A commanded wheel-speed difference this many times the settled one
/// (or more) marks a saturated step.
pub const SATURATED_RATIO: f64 = 1.15;

/// Fewest saturated steps that make a plateau.
pub const MIN_SATURATED_STEPS: usize = 3;

/// Largest spread of the saturated steps' settled differences about their
/// median, as a fraction of it, for them to be one plateau.
pub const PLATEAU_SPREAD: f64 = 0.1;

/// Settled differences below this are too small to call saturated, m/s.
pub const MIN_SETTLED_MPS: f64 = 0.1;

/// A wheel-speed-difference plateau found in a log.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TurnSaturation {
    /// The plateau: the median settled |u_R − u_L| of the saturated steps, m/s.
    pub wheel_difference_max_mps: f64,
    /// Largest |settled − plateau| over the saturated steps, m/s.
    pub spread_mps: f64,
    /// Steps that saturate.
    pub saturated_steps: usize,
    /// Steps with a settled difference (all others).
    pub steps: usize,
}

impl TurnSaturation {
    /// The plateau as a turn command of a controller that turns ω into a
    /// wheel difference of ω·`command_track_m`, rad/s.
    pub fn turn_command_max_radps(&self, command_track_m: f64) -> f64 {
        self.wheel_difference_max_mps / command_track_m
    }
}

/// A step's settled |u_R − u_L|: the median over its second half, m/s
/// (None for a step without wheel samples).
pub fn settled_difference_mps(step: &Step) -> Option<f64> {
    let n = step.du_mps.len();
    if n == 0 {
        return None;
    }
    let mut d: Vec<f64> = step.du_mps[n / 2..].iter().map(|x| x.abs()).collect();
    if d.iter().any(|x| !x.is_finite()) {
        return None;
    }
    d.sort_by(|a, b| a.total_cmp(b));
    Some(d[d.len() / 2])
}

/// Finds the plateau, if the steps show one. `command_track_m` turns a
/// step's turn command into the wheel difference its controller asked for
/// (for commands mapped onto a platform's controller: that controller's
/// track_m × multiplier).
pub fn fit_turn_saturation(steps: &[Step], command_track_m: f64) -> Option<TurnSaturation> {
    let settled: Vec<(f64, f64)> = steps
        .iter()
        .filter_map(|s| settled_difference_mps(s).map(|d| ((s.cmd.1 * command_track_m).abs(), d)))
        .filter(|(c, _)| c.is_finite())
        .collect();
    let mut sat: Vec<f64> = settled
        .iter()
        .filter(|(c, d)| *d >= MIN_SETTLED_MPS && *c >= SATURATED_RATIO * d)
        .map(|(_, d)| *d)
        .collect();
    if sat.len() < MIN_SATURATED_STEPS {
        return None;
    }
    sat.sort_by(|a, b| a.total_cmp(b));
    let plateau = sat[sat.len() / 2];
    let spread = sat.iter().map(|d| (d - plateau).abs()).fold(0.0, f64::max);
    // One level, and nothing settles above it: else the "saturation" is
    // slip or a torque limit that varies, which a plateau does not model.
    let above = settled
        .iter()
        .any(|(_, d)| *d > plateau * (1.0 + PLATEAU_SPREAD));
    if spread > PLATEAU_SPREAD * plateau || above {
        return None;
    }
    Some(TurnSaturation {
        wheel_difference_max_mps: plateau,
        spread_mps: spread,
        saturated_steps: sat.len(),
        steps: settled.len(),
    })
}

/// Saturates each step's turn command at the plateau (the wheel difference
/// `command_track_m` × ω the logging controller could not exceed).
pub fn apply(steps: &mut [Step], saturation: &TurnSaturation, command_track_m: f64) {
    let w_max = saturation.turn_command_max_radps(command_track_m);
    for s in steps {
        s.cmd.1 = s.cmd.1.clamp(-w_max, w_max);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn step(id: i64, w_c: f64, du: f64) -> Step {
        Step {
            id,
            part: 0,
            cmd: (0.0, w_c),
            t_s: vec![0.0, 0.1, 0.2, 0.3],
            w_measured: vec![0.0; 4],
            // The first half is the transient, ignored.
            du_mps: vec![0.0, 0.0, du, du],
            v_measured: Vec::new(),
        }
    }

    #[test]
    fn finds_the_plateau_of_three_saturated_steps_and_saturates_the_commands() {
        // Track 1 m: commanded difference = |w_c|. Steps at 0.2 and 0.4
        // follow; 0.8, 1.0 and 1.5 settle at 0.55, 0.56, 0.57.
        let mut s = vec![
            step(1, 0.2, 0.2),
            step(2, -0.4, -0.4),
            step(3, 0.8, 0.55),
            step(4, -1.0, -0.56),
            step(5, 1.5, 0.57),
        ];
        let sat = fit_turn_saturation(&s, 1.0).unwrap();
        assert_eq!(sat.saturated_steps, 3);
        assert_eq!(sat.steps, 5);
        assert!((sat.wheel_difference_max_mps - 0.56).abs() < 1e-12);
        assert!((sat.spread_mps - 0.01).abs() < 1e-12);
        // With a 2 m controller track the plateau is 0.28 rad/s of command.
        assert!((sat.turn_command_max_radps(2.0) - 0.28).abs() < 1e-12);
        apply(&mut s, &sat, 1.0);
        let w: Vec<f64> = s.iter().map(|s| s.cmd.1).collect();
        assert_eq!(w, vec![0.2, -0.4, 0.56, -0.56, 0.56]);
    }

    #[test]
    fn a_controller_that_follows_its_commands_has_no_plateau() {
        let s: Vec<Step> = (1..=8)
            .map(|k| step(k, 0.25 * k as f64, 0.25 * k as f64 * 0.97))
            .collect();
        assert_eq!(fit_turn_saturation(&s, 1.0), None);
    }

    #[test]
    fn two_saturated_steps_or_a_spread_out_level_are_no_plateau() {
        let two = [step(1, 1.0, 0.5), step(2, 1.2, 0.5), step(3, 0.3, 0.3)];
        assert_eq!(fit_turn_saturation(&two, 1.0), None);
        // Slip that varies: 0.4, 0.55, 0.7 are not one level.
        let varied = [step(1, 1.0, 0.4), step(2, 1.2, 0.55), step(3, 1.5, 0.7)];
        assert_eq!(fit_turn_saturation(&varied, 1.0), None);
    }

    #[test]
    fn a_step_settling_above_the_plateau_refutes_it() {
        let s = [
            step(1, 1.0, 0.5),
            step(2, 1.2, 0.5),
            step(3, 1.5, 0.5),
            // Follows its command to 0.9: the wheels can exceed 0.5.
            step(4, 0.9, 0.9),
        ];
        assert_eq!(fit_turn_saturation(&s, 1.0), None);
    }

    #[test]
    fn steps_without_wheel_samples_or_with_non_finite_ones_are_skipped() {
        let mut empty = step(9, 2.0, 0.0);
        empty.du_mps.clear();
        let mut nan = step(10, 2.0, 0.0);
        nan.du_mps = vec![f64::NAN; 4];
        assert_eq!(settled_difference_mps(&empty), None);
        assert_eq!(settled_difference_mps(&nan), None);
        let s = [
            step(1, 1.0, 0.5),
            step(2, 1.2, 0.5),
            step(3, 1.5, 0.5),
            empty,
            nan,
        ];
        let sat = fit_turn_saturation(&s, 1.0).unwrap();
        assert_eq!((sat.saturated_steps, sat.steps), (3, 3));
    }
}
