//! Steps, measured turn rates, β and the error envelope (the paper's §3.1,
//! §4.2–4.3 on the user's own log).

use crate::log::Row;
use crate::savgol::{savgol_filter, SavGolError};

/// One constant-command step with what was measured during it.
#[derive(Clone, Debug, PartialEq)]
pub struct Step {
    /// Step number in the log.
    pub id: i64,
    /// Segment of the step, from 0: a step interrupted by idle rows (the
    /// wet-grass log pauses inside steps 10, 28 and 36) is split in parts.
    pub part: u32,
    /// Commanded (v, w).
    pub cmd: (f64, f64),
    /// Times of the ground-truth samples used, s (from the step start).
    pub t_s: Vec<f64>,
    /// Ground-truth turn rate at those times (smoothed derivative of yaw), rad/s.
    pub w_measured: Vec<f64>,
    /// Wheel surface speed difference u_R − u_L at those times, m/s.
    pub du_mps: Vec<f64>,
    /// Ground-truth forward speed at those times (smoothed derivative of
    /// the position, along the heading), m/s; empty when the segment is
    /// shorter than the position window.
    pub v_measured: Vec<f64>,
}

impl Step {
    /// The step's name in tables and file names: `10`, then `10b`, `10c`
    /// for later parts of an interrupted step.
    pub fn label(&self) -> String {
        step_label(self.id, self.part)
    }
}

/// `id` for the first part of a step, `id` plus a letter for later parts.
pub fn step_label(id: i64, part: u32) -> String {
    match part {
        0 => id.to_string(),
        p => {
            let letter = char::from_digit((p + 10).min(35), 36).unwrap_or('z');
            format!("{id}{letter}")
        }
    }
}

/// Splits rows into steps and differentiates the ground-truth yaw.
/// Ground truth arriving slower than the rows (DRIVE: ICP at ~10 Hz held at
/// 20 Hz) is used at its own samples only (`pose_index` changes); the first
/// `skip_s` of every step (the transient) is dropped.
pub fn steps(
    rows: &[Row],
    wheel_radius_m: f64,
    window: usize,
    speed_window: usize,
    skip_s: f64,
) -> Result<Vec<Step>, SavGolError> {
    let mut out = Vec::new();
    for (id, seg) in crate::log::step_runs(rows) {
        let fresh = crate::log::fresh_poses(seg);
        if fresh.len() < window + 2 {
            continue;
        }
        let t0 = seg[0].t_s;
        let t: Vec<f64> = fresh.iter().map(|r| r.t_s - t0).collect();
        let mut yaw: Vec<f64> = fresh.iter().map(|r| r.yaw_rad).collect();
        for k in 1..yaw.len() {
            let d = yaw[k] - yaw[k - 1];
            yaw[k] -= (d / std::f64::consts::TAU).round() * std::f64::consts::TAU;
        }
        // Mean spacing; the filter assumes uniform samples.
        let dt = (t[t.len() - 1] - t[0]) / (t.len() - 1) as f64;
        let w = savgol_filter(&yaw, window, 2, 1, dt)?;
        let px: Vec<f64> = fresh.iter().map(|r| r.position_m.0).collect();
        let py: Vec<f64> = fresh.iter().map(|r| r.position_m.1).collect();
        // Too short a segment for the position window, or a truth without
        // positions (the IMU's gyro): no speed for it.
        let positions = px.iter().chain(&py).all(|x| x.is_finite());
        let (vx, vy) = if positions && fresh.len() >= speed_window + 2 {
            (
                savgol_filter(&px, speed_window, 2, 1, dt)?,
                savgol_filter(&py, speed_window, 2, 1, dt)?,
            )
        } else {
            (Vec::new(), Vec::new())
        };
        let keep: Vec<usize> = (0..t.len()).filter(|&k| t[k] >= skip_s).collect();
        let part = out.iter().filter(|s: &&Step| s.id == id).count() as u32;
        out.push(Step {
            id,
            part,
            cmd: seg[seg.len() / 2].cmd,
            t_s: keep.iter().map(|&k| t[k]).collect(),
            w_measured: keep.iter().map(|&k| w[k]).collect(),
            du_mps: keep
                .iter()
                .map(|&k| wheel_radius_m * (fresh[k].wheels_radps.1 - fresh[k].wheels_radps.0))
                .collect(),
            v_measured: if vx.is_empty() {
                Vec::new()
            } else {
                keep.iter()
                    .map(|&k| vx[k] * yaw[k].cos() + vy[k] * yaw[k].sin())
                    .collect()
            },
        });
    }
    Ok(out)
}

/// β minimising Σ (β·ω_meas − Δu)² over the given steps, with its RMS
/// turn-rate residual (rad/s) and R².
pub fn fit_beta<'a>(steps: impl IntoIterator<Item = &'a Step>) -> Option<(f64, f64, f64)> {
    let (mut sww, mut swu, mut n) = (0.0, 0.0, 0usize);
    let mut pts = Vec::new();
    for s in steps {
        for (w, du) in s.w_measured.iter().zip(&s.du_mps) {
            sww += w * w;
            swu += w * du;
            n += 1;
            pts.push((*w, *du));
        }
    }
    if n < 3 || sww <= 0.0 {
        return None;
    }
    let beta = swu / sww;
    let mean_w = pts.iter().map(|p| p.0).sum::<f64>() / n as f64;
    let ss_res: f64 = pts.iter().map(|(w, du)| (w - du / beta).powi(2)).sum();
    let ss_tot: f64 = pts.iter().map(|(w, _)| (w - mean_w).powi(2)).sum();
    Some((
        beta,
        (ss_res / n as f64).sqrt(),
        1.0 - ss_res / ss_tot.max(1e-300),
    ))
}

/// Least-squares quadratic c2·x² + c1·x + c0 through the points.
pub fn fit_quadratic(pts: &[(f64, f64)]) -> Option<[f64; 3]> {
    if pts.len() < 3 {
        return None;
    }
    // Normal equations on 3 unknowns (x is a command magnitude, O(1)).
    let mut a = [[0.0; 3]; 3];
    let mut b = [0.0; 3];
    for (x, y) in pts {
        let v = [x * x, *x, 1.0];
        for i in 0..3 {
            for j in 0..3 {
                a[i][j] += v[i] * v[j];
            }
            b[i] += v[i] * y;
        }
    }
    let m = rollguard_core::matrix::Matrix(a);
    let rhs = rollguard_core::matrix::Matrix([[b[0]], [b[1]], [b[2]]]);
    m.solve(&rhs).map(|x| [x.0[0][0], x.0[1][0], x.0[2][0]])
}

/// The Eq. 11 envelope: per step the maximum point-wise |ω_meas − ω_pred|
/// (or a quantile of it), a quadratic in |ω_c| through those, shifted up so
/// it covers every fitted step, times `safety_factor`.
#[derive(Clone, Debug, PartialEq)]
pub struct Envelope {
    /// [c2, c1, c0] of the bound in |ω_c|.
    pub coefficients: [f64; 3],
    /// Per-step (|ω_c|, error statistic) used.
    pub points: Vec<(f64, f64)>,
}

/// Per-step error statistic: the maximum (`quantile = 1`) or a quantile of
/// |ω_meas − ω_pred|.
pub fn step_error(measured: &[f64], predicted: &[f64], quantile: f64) -> f64 {
    let mut e: Vec<f64> = measured
        .iter()
        .zip(predicted)
        .map(|(m, p)| (m - p).abs())
        .collect();
    if e.is_empty() {
        return 0.0;
    }
    e.sort_by(|a, b| a.total_cmp(b));
    let k = ((quantile.clamp(0.0, 1.0) * (e.len() - 1) as f64).round() as usize).min(e.len() - 1);
    e[k]
}

/// Fits the envelope through per-step statistics; the bound stays ≥ 0 on
/// [0, x_max] (a platform file may not hold a negative bound).
pub fn fit_envelope(points: Vec<(f64, f64)>, safety_factor: f64, x_max: f64) -> Option<Envelope> {
    let q = fit_quadratic(&points)?;
    // Shift the constant term so no fitted point lies above the curve ...
    let mut shift = points
        .iter()
        .map(|(x, y)| y - (q[0] * x * x + q[1] * x + q[2]))
        .fold(0.0, f64::max);
    // ... and the curve nowhere below zero up to x_max.
    let f = |x: f64| q[0] * x * x + q[1] * x + q[2] + shift;
    let mut lowest = f(0.0).min(f(x_max));
    if q[0] > 0.0 {
        let v = -q[1] / (2.0 * q[0]);
        if v > 0.0 && v < x_max {
            lowest = lowest.min(f(v));
        }
    }
    if lowest < 0.0 {
        shift -= lowest;
    }
    let c = [
        q[0] * safety_factor,
        q[1] * safety_factor,
        (q[2] + shift) * safety_factor,
    ];
    Some(Envelope {
        coefficients: c,
        points,
    })
}

/// Fraction of points within the bound c(|ω_c|).
pub fn coverage(c: [f64; 3], cases: &[(f64, Vec<f64>)]) -> f64 {
    let (mut inside, mut n) = (0usize, 0usize);
    for (x, errs) in cases {
        let bound = (c[0] * x * x + c[1] * x + c[2]).max(0.0);
        for e in errs {
            n += 1;
            if *e <= bound {
                inside += 1;
            }
        }
    }
    if n == 0 {
        return f64::NAN;
    }
    inside as f64 / n as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quadratic_fit_recovers_exact_coefficients() {
        let pts: Vec<(f64, f64)> = (0..8)
            .map(|i| i as f64 * 0.25)
            .map(|x| (x, 0.1017 * x * x - 0.06394 * x + 0.02231))
            .collect();
        let c = fit_quadratic(&pts).unwrap();
        assert!(
            (c[0] - 0.1017).abs() < 1e-10
                && (c[1] + 0.06394).abs() < 1e-10
                && (c[2] - 0.02231).abs() < 1e-10
        );
    }

    #[test]
    fn forward_speed_is_the_position_derivative_along_the_heading() {
        // 0.5 m/s straight along a 30° heading, poses at 10 Hz for 6 s.
        let (v, yaw) = (0.5, 30f64.to_radians());
        let rows: Vec<crate::log::Row> = (0..60)
            .map(|k| {
                let t = k as f64 * 0.1;
                crate::log::Row {
                    t_s: t,
                    cmd: (v, 0.0),
                    wheels_radps: (0.0, 0.0),
                    yaw_rad: yaw,
                    position_m: (v * t * yaw.cos(), v * t * yaw.sin()),
                    pose_index: Some(k),
                    step: Some(1),
                }
            })
            .collect();
        let st = steps(&rows, 0.165, 7, 21, 1.0).unwrap();
        assert_eq!(st.len(), 1);
        assert!(!st[0].v_measured.is_empty());
        for x in &st[0].v_measured {
            assert!((x - v).abs() < 1e-9, "{x}");
        }
        // Too short for the position window: no speed, turn rate still.
        let st = steps(&rows[..15], 0.165, 7, 21, 0.0).unwrap();
        assert!(st[0].v_measured.is_empty() && !st[0].w_measured.is_empty());
    }

    #[test]
    fn interrupted_steps_get_lettered_labels() {
        assert_eq!(step_label(10, 0), "10");
        assert_eq!(step_label(10, 1), "10b");
        assert_eq!(step_label(10, 2), "10c");
    }

    #[test]
    fn beta_fit_recovers_a_known_track() {
        let s = Step {
            id: 0,
            part: 0,
            cmd: (0.0, 1.0),
            t_s: vec![0.0; 5],
            w_measured: vec![0.2, 0.4, -0.5, 1.0, 0.7],
            du_mps: vec![0.21, 0.42, -0.525, 1.05, 0.735],
            v_measured: vec![0.0; 5],
        };
        let (beta, rms, r2) = fit_beta([&s]).unwrap();
        assert!((beta - 1.05).abs() < 1e-12 && rms < 1e-12 && (r2 - 1.0).abs() < 1e-12);
    }

    #[test]
    fn envelope_covers_every_fitted_point_and_quantiles_order() {
        let pts = vec![(0.1, 0.05), (0.5, 0.02), (1.0, 0.2), (1.5, 0.1)];
        let e = fit_envelope(pts.clone(), 1.0, 2.0).unwrap();
        for (x, y) in pts {
            let b = e.coefficients[0] * x * x + e.coefficients[1] * x + e.coefficients[2];
            assert!(b >= y - 1e-12);
        }
        let m = [0.0, 0.1, 0.2, 0.3, 1.0];
        let p = [0.0; 5];
        assert_eq!(step_error(&m, &p, 1.0), 1.0);
        assert_eq!(step_error(&m, &p, 0.5), 0.2);
    }
}
