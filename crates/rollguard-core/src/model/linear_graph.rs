//! The six-state linear-graph model of a skid-steer platform (McCormick et
//! al., Electronics 2022, 11(15):2453, as used by the paper's Eq. 2–4),
//! rebuilt from physical constants because the published A and B are not
//! public (DESIGN.md §4).
//!
//! State x = [Ω_L, Ω_R, v, ω, i_L, i_R] (wheel speeds rad/s, vehicle speed
//! m/s, yaw rate rad/s, motor currents A); input u = [V_L, V_R] (V). Per side
//! j ∈ {L, R} with s_L = −1, s_R = +1:
//!
//! ```text
//! L_a·di_j/dt  = V_j − R_a·i_j − K·N·Ω_j                 (motor electrics)
//! J_w·dΩ_j/dt  = K·N·i_j − b_w·Ω_j − r·F_j                (gearbox + wheels)
//! F_j          = B_s·(r·Ω_j − v − s_j·(β/2)·ω)            (linearised traction)
//! m·dv/dt      = F_L + F_R − b_v·v                       (translation)
//! I_z·dω/dt    = (β/2)·(F_R − F_L) − b_ω·ω               (yaw)
//! ```
//!
//! Discretised exactly with a zero-order hold on u (matrix exponential of
//! the augmented 8×8 system). In front of it sits the platform's velocity
//! controller (rate limits, wheel saturation) and the paper's feed-forward
//! voltage map (Eq. 3–4 in REP-103 signs): V_{L,R} = V_c ∓ V_d with
//! V_c = v_sp / g_v and V_d = ω_sp / g_ω, saturated at ± the supply. The
//! paper's `24·c` is 1/g_v here; its `0.541·c` differential gain is the
//! β/2 of the differential mode. g_v and g_ω are the model's own DC gains,
//! so a held command is reached exactly in steady state whatever the
//! constants (until calibration fits them, that is what makes the Husky
//! defaults usable: steady state = command, transients limited by the
//! controller's acceleration limits).

use super::{MotionModel, VelocityController};
use crate::kinematics::Twist;
use crate::matrix::Matrix;
use crate::platform::Platform;

/// Why a model could not be built.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ModelError {
    /// The sample period was not a finite positive number.
    BadSamplePeriod,
    /// The constants give a singular system (no steady state).
    Singular,
    /// The discretisation overflowed or produced non-finite numbers.
    NonFinite,
}

impl core::fmt::Display for ModelError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            Self::BadSamplePeriod => "prediction sample period must be finite and > 0",
            Self::Singular => "drive-train constants give a singular model (no steady state)",
            Self::NonFinite => "drive-train constants give a non-finite discretisation",
        })
    }
}

#[cfg(feature = "std")]
impl std::error::Error for ModelError {}

const N: usize = 6;
const IV: usize = 2; // index of v
const IW: usize = 3; // index of ω

/// The discretised model.
#[derive(Clone, Debug, PartialEq)]
pub struct LinearGraphModel {
    a_d: Matrix<N, N>,
    b_d: Matrix<N, 2>,
    /// Steady state per volt of common-mode input (V_L = V_R = 1).
    x_per_common_v: [f64; N],
    /// Steady state per volt of differential input (V_R = −V_L = 1).
    x_per_diff_v: [f64; N],
    /// DC gain common volts → v, (m/s)/V.
    gain_v: f64,
    /// DC gain differential volts → ω, (rad/s)/V.
    gain_w: f64,
    supply_v: f64,
    controller: VelocityController,
    dt_s: f64,
}

impl LinearGraphModel {
    /// Continuous-time A (6×6) and B (6×2) of `platform`.
    pub fn continuous(platform: &Platform) -> (Matrix<N, N>, Matrix<N, 2>) {
        let d = &platform.drive;
        let m = platform.mass.total_mass_kg();
        let iz = platform.mass.yaw_inertia_kgm2;
        let j = platform.mass.wheel_spin_inertia_kgm2 * f64::from(platform.mass.wheels_per_side);
        let r = platform.geometry.wheel_radius_m;
        let bh = 0.5 * platform.kinematics.beta_m;
        let bs = d.traction_stiffness_ns_per_m;
        let kn = d.motor_constant_nm_per_a * d.gear_ratio;
        let (ra, la) = (d.armature_resistance_ohm, d.armature_inductance_h);
        let bw = d.wheel_damping_nms_per_rad;

        let mut a = Matrix::<N, N>::zeros();
        // Wheels: J·dΩ_j = K·N·i_j − b_w·Ω_j − r·B_s·(r·Ω_j − v − s_j·bh·ω).
        for (row, s, cur) in [(0usize, -1.0, 4usize), (1, 1.0, 5)] {
            a.0[row][row] = (-bw - r * r * bs) / j;
            a.0[row][IV] = r * bs / j;
            a.0[row][IW] = s * r * bs * bh / j;
            a.0[row][cur] = kn / j;
        }
        // Translation: m·dv = B_s·(r·Ω_L + r·Ω_R − 2v) − b_v·v.
        a.0[IV][0] = r * bs / m;
        a.0[IV][1] = r * bs / m;
        a.0[IV][IV] = (-2.0 * bs - d.translational_damping_ns_per_m) / m;
        // Yaw: I_z·dω = bh·B_s·(r·Ω_R − r·Ω_L − 2·bh·ω) − b_ω·ω.
        a.0[IW][0] = -bh * bs * r / iz;
        a.0[IW][1] = bh * bs * r / iz;
        a.0[IW][IW] = (-2.0 * bh * bh * bs - d.yaw_damping_nms_per_rad) / iz;
        // Electrics: L·di_j = V_j − R·i_j − K·N·Ω_j.
        for (row, wheel) in [(4usize, 0usize), (5, 1)] {
            a.0[row][row] = -ra / la;
            a.0[row][wheel] = -kn / la;
        }
        let mut b = Matrix::<N, 2>::zeros();
        b.0[4][0] = 1.0 / la;
        b.0[5][1] = 1.0 / la;
        (a, b)
    }

    /// The model of `platform` sampled every `dt_s` seconds.
    pub fn new(platform: &Platform, dt_s: f64) -> Result<Self, ModelError> {
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return Err(ModelError::BadSamplePeriod);
        }
        let (a, b) = Self::continuous(platform);
        // Zero-order hold: exp([[A, B], [0, 0]]·dt) = [[A_d, B_d], [0, I]].
        let mut aug = Matrix::<8, 8>::zeros();
        for i in 0..N {
            aug.0[i][..N].copy_from_slice(&a.0[i]);
            aug.0[i][N..].copy_from_slice(&b.0[i]);
        }
        let e = aug.scaled(dt_s).exp().ok_or(ModelError::NonFinite)?;
        let mut a_d = Matrix::<N, N>::zeros();
        let mut b_d = Matrix::<N, 2>::zeros();
        for i in 0..N {
            a_d.0[i].copy_from_slice(&e.0[i][..N]);
            b_d.0[i].copy_from_slice(&e.0[i][N..]);
        }
        // Steady states: A·x = −B·u for the two input modes.
        // Rows V_L, V_R; columns the common (1, 1) and differential (−1, 1) modes.
        let modes = Matrix([[1.0, -1.0], [1.0, 1.0]]);
        let ss = a
            .solve(&b.mul(&modes).scaled(-1.0))
            .ok_or(ModelError::Singular)?;
        let mut x_c = [0.0; N];
        let mut x_d = [0.0; N];
        for i in 0..N {
            x_c[i] = ss.0[i][0];
            x_d[i] = ss.0[i][1];
        }
        let (gain_v, gain_w) = (x_c[IV], x_d[IW]);
        if !(gain_v.is_finite() && gain_v > 0.0 && gain_w.is_finite() && gain_w > 0.0) {
            return Err(ModelError::Singular);
        }
        Ok(Self {
            a_d,
            b_d,
            x_per_common_v: x_c,
            x_per_diff_v: x_d,
            gain_v,
            gain_w,
            supply_v: platform.drive.supply_voltage_v,
            controller: VelocityController::new(platform, dt_s),
            dt_s,
        })
    }

    /// Feed-forward voltages (common, differential) for a setpoint, before
    /// saturation.
    fn feed_forward(&self, sp: Twist) -> (f64, f64) {
        (sp.v_mps / self.gain_v, sp.w_radps / self.gain_w)
    }

    /// The steady state that holds `twist` (used to start a prediction from
    /// a measured twist: the unmeasured currents and wheel speeds are taken
    /// at equilibrium).
    pub fn steady_state(&self, twist: Twist) -> [f64; N] {
        let (vc, vd) = self.feed_forward(twist);
        let mut x = [0.0; N];
        for (i, xi) in x.iter_mut().enumerate() {
            *xi = self.x_per_common_v[i] * vc + self.x_per_diff_v[i] * vd;
        }
        x
    }

    /// Supply voltage that one volt of paper-style `24·c` corresponds to:
    /// the paper's constant c = 1 / (24·g_v), 1/(m/s).
    pub fn paper_c_per_mps(&self) -> f64 {
        1.0 / (24.0 * self.gain_v)
    }
}

impl MotionModel for LinearGraphModel {
    fn sample_period_s(&self) -> f64 {
        self.dt_s
    }

    fn predict(&self, start: Twist, command: Twist, out: &mut [Twist]) {
        let target = self.controller.target(command);
        let mut x = self.steady_state(start);
        let mut sp = self.controller.commanded(start);
        for o in out.iter_mut() {
            sp = self.controller.step(sp, target);
            let (vc, vd) = self.feed_forward(self.controller.realised(sp));
            let u = [
                (vc - vd).clamp(-self.supply_v, self.supply_v),
                (vc + vd).clamp(-self.supply_v, self.supply_v),
            ];
            let ax = self.a_d.apply(&x);
            let bu = self.b_d.apply(&u);
            for i in 0..N {
                x[i] = ax[i] + bu[i];
            }
            *o = Twist::new(x[IV], x[IW]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::presets::husky;

    fn run(m: &LinearGraphModel, start: Twist, cmd: Twist, n: usize) -> [Twist; 300] {
        let mut out = [Twist::ZERO; 300];
        m.predict(start, cmd, &mut out[..n]);
        out
    }

    #[test]
    fn reaches_the_realised_steady_state_of_the_command() {
        // The stock Husky's controller track 1.07025 m over β = 1.03 m makes
        // a 0.5 rad/s command turn at 0.5 × 1.03908 = 0.51954 rad/s.
        let m = LinearGraphModel::new(&husky(), 0.01).unwrap();
        let out = run(&m, Twist::ZERO, Twist::new(0.6, 0.5), 300);
        assert!((out[299].v_mps - 0.6).abs() < 1e-6, "{:?}", out[299]);
        assert!(
            (out[299].w_radps - 0.5 * 1.070_25 / 1.03).abs() < 1e-6,
            "{:?}",
            out[299]
        );
    }

    #[test]
    fn holds_a_measured_steady_state() {
        let m = LinearGraphModel::new(&husky(), 0.01).unwrap();
        let cmd = Twist::new(-0.4, 1.1);
        let s = VelocityController::new(&husky(), 0.01).realised(cmd);
        let out = run(&m, s, cmd, 50);
        for o in &out[..50] {
            assert!((o.v_mps - s.v_mps).abs() < 1e-9 && (o.w_radps - s.w_radps).abs() < 1e-9);
        }
    }

    #[test]
    fn acceleration_stays_near_the_platform_limit() {
        // The controller ramps the setpoint at 3 m/s²; the drive lags it but
        // must not exceed it by more than the lag's settling overshoot.
        let m = LinearGraphModel::new(&husky(), 0.01).unwrap();
        let out = run(&m, Twist::ZERO, Twist::new(1.0, 0.0), 100);
        let mut prev = 0.0;
        for o in &out[..100] {
            let a = (o.v_mps - prev) / 0.01;
            assert!(a <= 3.0 * 1.05, "{a}");
            prev = o.v_mps;
        }
        assert!((out[99].v_mps - 1.0).abs() < 1e-3);
    }

    #[test]
    fn discretisation_matches_a_fine_euler_integration() {
        // Independent check of the matrix exponential: integrate the same
        // continuous system with 1 µs forward Euler steps for 10 ms.
        let p = husky();
        let (a, b) = LinearGraphModel::continuous(&p);
        let m = LinearGraphModel::new(&p, 0.01).unwrap();
        let mut x = [1.0, 2.0, 0.3, -0.2, 5.0, -3.0];
        let u = [6.0, 12.0];
        let exact = {
            let ax = m.a_d.apply(&x);
            let bu = m.b_d.apply(&u);
            let mut y = [0.0; 6];
            for i in 0..6 {
                y[i] = ax[i] + bu[i];
            }
            y
        };
        let h = 1e-6;
        for _ in 0..10_000 {
            let ax = a.apply(&x);
            let bu = b.apply(&u);
            for i in 0..6 {
                x[i] += h * (ax[i] + bu[i]);
            }
        }
        for i in 0..6 {
            assert!(
                (x[i] - exact[i]).abs() < 1e-3 * (1.0 + exact[i].abs()),
                "{i}: {} vs {}",
                x[i],
                exact[i]
            );
        }
    }
}
