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

/// How much of each step's start is the transient, dropped before the
/// error envelope is fitted or checked.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Transient {
    /// Always dropped, s.
    pub skip_s: f64,
    /// Also drop the points until the wheels have settled: the first sample
    /// (after `skip_s`) whose wheel-speed difference lies within
    /// `settle_tolerance_mps` + [`SETTLE_TOLERANCE_FRACTION`] × |settled| of
    /// the settled one (the median over the step's second half), plus half
    /// the yaw filter's window (the smoothed truth there still averages
    /// earlier samples). None: `skip_s` only. The wheels' own response (how
    /// fast they reach the command) is the powertrain's and the controller's
    /// rate limits, not the turn-rate error bound: a reversal of the logged
    /// Husky's turn takes its wheels up to 2 s.
    pub settle_tolerance_mps: Option<f64>,
}

/// The part of the settled wheel-speed difference added to
/// [`Transient::settle_tolerance_mps`].
pub const SETTLE_TOLERANCE_FRACTION: f64 = 0.1;

impl Transient {
    /// `skip_s` alone (the paper's fixed cut).
    pub fn fixed(skip_s: f64) -> Self {
        Self {
            skip_s,
            settle_tolerance_mps: None,
        }
    }
}

/// Index of the first sample at or after `skip_s` where `du` has settled
/// (see [`Transient`]), or the first at or after `skip_s`.
fn settled_from(t: &[f64], du: &[f64], transient: &Transient, margin_s: f64) -> f64 {
    let Some(tol) = transient.settle_tolerance_mps else {
        return transient.skip_s;
    };
    let n = du.len();
    let mut tail: Vec<f64> = du[n / 2..]
        .iter()
        .copied()
        .filter(|x| x.is_finite())
        .collect();
    if tail.is_empty() {
        return transient.skip_s;
    }
    tail.sort_by(|a, b| a.total_cmp(b));
    let settled = tail[tail.len() / 2];
    let band = tol + SETTLE_TOLERANCE_FRACTION * settled.abs();
    (0..n)
        .find(|&k| t[k] >= transient.skip_s && (du[k] - settled).abs() <= band)
        .map_or(f64::INFINITY, |k| (t[k] + margin_s).max(transient.skip_s))
}

/// Splits rows into steps and differentiates the ground-truth yaw.
/// Ground truth arriving slower than the rows (DRIVE: ICP at ~10 Hz held at
/// 20 Hz) is used at its own samples only (`pose_index` changes); the start
/// of every step (the transient, see [`Transient`]) is dropped.
pub fn steps(
    rows: &[Row],
    wheel_radius_m: f64,
    window: usize,
    speed_window: usize,
    transient: Transient,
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
        let du: Vec<f64> = fresh
            .iter()
            .map(|r| wheel_radius_m * (r.wheels_radps.1 - r.wheels_radps.0))
            .collect();
        let from_s = settled_from(&t, &du, &transient, (window / 2) as f64 * dt);
        let keep: Vec<usize> = (0..t.len()).filter(|&k| t[k] >= from_s).collect();
        let part = out.iter().filter(|s: &&Step| s.id == id).count() as u32;
        out.push(Step {
            id,
            part,
            cmd: seg[seg.len() / 2].cmd,
            t_s: keep.iter().map(|&k| t[k]).collect(),
            w_measured: keep.iter().map(|&k| w[k]).collect(),
            du_mps: keep.iter().map(|&k| du[k]).collect(),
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

/// Fits the envelope through per-step statistics: the quadratic bound
/// c2·x² + c1·x + c0 with the least area over [0, `x_max`] that lies on or
/// above every point and does not fall anywhere on [0, `x_max`] (c0 ≥ 0,
/// f′(0) = c1 ≥ 0, f′(x_max) = c1 + 2·c2·x_max ≥ 0: so it is also ≥ 0,
/// which a platform file requires), times `safety_factor`.
///
/// The paper's Eq. 11 fit (least squares through the points, shifted up by
/// the largest residual) lets the single worst step lift the bound at every
/// turn rate: on the two Husky ground logs its floor was 0.53 rad/s where
/// most steps stay under 0.1. Not falling is what a bound beyond the data
/// must do: the largest turn rate a log commanded says nothing about a
/// faster one, and a fit that bends down past it would promise more
/// precision there than anywhere seen.
///
/// A linear programme in three unknowns: its optimum is a vertex, three of
/// the constraints active, found by trying every triple. Only the points
/// that exceed every point at a smaller x can be active (a non-falling
/// bound above those is above the rest), which keeps the triples few.
pub fn fit_envelope(points: Vec<(f64, f64)>, safety_factor: f64, x_max: f64) -> Option<Envelope> {
    if points.is_empty()
        || !(x_max.is_finite() && x_max > 0.0)
        || points
            .iter()
            .any(|(x, y)| !(x.is_finite() && y.is_finite() && *x >= 0.0))
    {
        return None;
    }
    let c = monotone_upper_quadratic(&points, x_max)?;
    Some(Envelope {
        coefficients: [
            c[0] * safety_factor,
            c[1] * safety_factor,
            c[2] * safety_factor,
        ],
        points,
    })
}

/// The points no point at a smaller (or equal) x reaches: the only ones a
/// non-falling bound can touch.
fn staircase(points: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let mut p: Vec<(f64, f64)> = points.to_vec();
    // By x; at equal x the highest first.
    p.sort_by(|a, b| a.0.total_cmp(&b.0).then(b.1.total_cmp(&a.1)));
    let mut out: Vec<(f64, f64)> = Vec::new();
    let mut best = 0.0;
    for (x, y) in p {
        if y > best {
            out.push((x, y));
            best = y;
        }
    }
    out
}

/// [c2, c1, c0] of the least-area non-falling quadratic on [0, x_max] above
/// `points` (see [`fit_envelope`]).
fn monotone_upper_quadratic(points: &[(f64, f64)], x_max: f64) -> Option<[f64; 3]> {
    // Constraints a·c >= b on c = [c2, c1, c0].
    let mut rows: Vec<([f64; 3], f64)> = vec![
        ([0.0, 0.0, 1.0], 0.0),
        ([0.0, 1.0, 0.0], 0.0),
        ([2.0 * x_max, 1.0, 0.0], 0.0),
    ];
    rows.extend(
        staircase(points)
            .into_iter()
            .map(|(x, y)| ([x * x, x, 1.0], y)),
    );
    // ∫0..x_max of the bound.
    let objective = [x_max.powi(3) / 3.0, x_max * x_max / 2.0, x_max];
    let dot = |a: &[f64; 3], c: &[f64; 3]| a[0] * c[0] + a[1] * c[1] + a[2] * c[2];
    let scale = rows.iter().map(|(_, b)| b.abs()).fold(1.0, f64::max);
    let tol = 1e-9 * scale;
    let mut best: Option<([f64; 3], f64)> = None;
    let n = rows.len();
    for i in 0..n {
        for j in i + 1..n {
            for k in j + 1..n {
                let Some(c) = solve3(
                    [rows[i].0, rows[j].0, rows[k].0],
                    [rows[i].1, rows[j].1, rows[k].1],
                ) else {
                    continue;
                };
                if rows.iter().all(|(a, b)| dot(a, &c) >= b - tol) {
                    let v = dot(&objective, &c);
                    if best.is_none_or(|(_, bv)| v < bv) {
                        best = Some((c, v));
                    }
                }
            }
        }
    }
    // Each active point is met to within `tol`; lift by it so every point
    // lies on or under the bound exactly.
    best.map(|(c, _)| [c[0], c[1], c[2].max(0.0) + tol])
}

/// Solves the 3×3 system m·c = b by Cramer's rule; None when singular.
fn solve3(m: [[f64; 3]; 3], b: [f64; 3]) -> Option<[f64; 3]> {
    let det = |m: &[[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det(&m);
    let size = m.iter().flatten().map(|x| x.abs()).fold(0.0, f64::max);
    let singular = d.abs() <= 1e-12 * size.powi(3).max(1e-300);
    if singular || !d.is_finite() {
        return None;
    }
    let mut c = [0.0; 3];
    for (col, out) in c.iter_mut().enumerate() {
        let mut mc = m;
        for r in 0..3 {
            mc[r][col] = b[r];
        }
        *out = det(&mc) / d;
    }
    Some(c)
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
        let st = steps(&rows, 0.165, 7, 21, Transient::fixed(1.0)).unwrap();
        assert_eq!(st.len(), 1);
        assert!(!st[0].v_measured.is_empty());
        for x in &st[0].v_measured {
            assert!((x - v).abs() < 1e-9, "{x}");
        }
        // Too short for the position window: no speed, turn rate still.
        let st = steps(&rows[..15], 0.165, 7, 21, Transient::fixed(0.0)).unwrap();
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
    fn the_envelope_is_the_least_area_non_falling_quadratic_computed_by_hand() {
        // One point (1, 0.5) on [0, 2]: the cheapest non-falling bound
        // through it. Vertices: the flat 0.5 (area 1.0); c0 = 0 with
        // f'(0) = 0, i.e. 0.5·x² (area 4/3); c0 = 0 with f'(2) = 0, i.e.
        // c2 = -c1/4 and c1 - c1/4 = 0.5, f = -x²/6 + 2x/3 (area
        // -8/18 + 4/3 = 0.889). The last is least.
        let e = fit_envelope(vec![(1.0, 0.5)], 1.0, 2.0).unwrap();
        let [c2, c1, c0] = e.coefficients;
        assert!((c2 + 1.0 / 6.0).abs() < 1e-9, "{c2}");
        assert!((c1 - 2.0 / 3.0).abs() < 1e-9, "{c1}");
        assert!(c0.abs() < 1e-8, "{c0}");
        // Points under the staircase change nothing; the safety factor scales.
        let e2 = fit_envelope(vec![(1.0, 0.5), (1.5, 0.4), (0.5, 0.1)], 2.0, 2.0).unwrap();
        for (a, b) in e2.coefficients.iter().zip(e.coefficients) {
            assert!((a - 2.0 * b).abs() < 1e-8);
        }
    }

    #[test]
    fn one_bad_step_does_not_lift_the_bound_at_every_turn_rate() {
        // Forty steps with errors of 0.05 at low turn rates and one of 0.4
        // at 0.9 rad/s: the paper's shifted least squares lifts the bound at
        // 0 by nearly that step's residual; this one stays near the 0.05.
        let mut pts: Vec<(f64, f64)> = (0..40).map(|k| (k as f64 * 0.02, 0.05)).collect();
        pts.push((0.9, 0.4));
        let e = fit_envelope(pts.clone(), 1.0, 2.0).unwrap();
        let f = |x: f64| e.coefficients[0] * x * x + e.coefficients[1] * x + e.coefficients[2];
        assert!(f(0.0) <= 0.0501, "{}", f(0.0));
        assert!(f(0.9) >= 0.4 - 1e-12 && f(2.0) >= f(0.9));
        for (x, y) in pts {
            assert!(f(x) >= y);
        }
    }

    #[test]
    fn bad_envelope_input_gives_none() {
        assert!(fit_envelope(Vec::new(), 1.0, 2.0).is_none());
        assert!(fit_envelope(vec![(f64::NAN, 0.1)], 1.0, 2.0).is_none());
        assert!(fit_envelope(vec![(0.1, 0.1)], 1.0, 0.0).is_none());
        assert!(fit_envelope(vec![(-0.1, 0.1)], 1.0, 2.0).is_none());
    }

    #[test]
    fn envelope_covers_every_fitted_point_and_quantiles_order() {
        let pts = vec![(0.1, 0.05), (0.5, 0.02), (1.0, 0.2), (1.5, 0.1)];
        let e = fit_envelope(pts.clone(), 1.0, 2.0).unwrap();
        for (x, y) in pts {
            let b = e.coefficients[0] * x * x + e.coefficients[1] * x + e.coefficients[2];
            assert!(b >= y - 1e-12);
        }
        // Never falling on [0, 2].
        let [c2, c1, _] = e.coefficients;
        assert!(c1 >= 0.0 && c1 + 4.0 * c2 >= 0.0);
        let m = [0.0, 0.1, 0.2, 0.3, 1.0];
        let p = [0.0; 5];
        assert_eq!(step_error(&m, &p, 1.0), 1.0);
        assert_eq!(step_error(&m, &p, 0.5), 0.2);
    }
}
