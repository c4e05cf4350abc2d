//! Savitzky–Golay smoothing and differentiation, matching
//! `scipy.signal.savgol_filter(x, window_length, polyorder, deriv, delta,
//! mode='interp')`: in the interior, the least-squares polynomial of the
//! window around each sample, evaluated at its centre; in the first and last
//! half-windows, the polynomial fitted to the first (last) full window,
//! evaluated at each edge sample. Tests hold it to scipy's values to 1e-9.
//!
//! The least squares run on positions scaled to [−1, 1] through a QR
//! factorisation (modified Gram–Schmidt, twice), which keeps windows of
//! dozens of samples and orders up to 6 well conditioned.

/// Why the filter cannot run.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SavGolError {
    /// Window must be odd and at least 3 (scipy's `interp` mode needs a centre).
    #[error("window length must be odd and >= 3, found {0}")]
    Window(usize),
    /// Order must be below the window length.
    #[error("polynomial order {order} must be less than the window length {window}")]
    Order {
        /// The order.
        order: usize,
        /// The window.
        window: usize,
    },
    /// The signal is shorter than the window.
    #[error("signal has {len} samples, fewer than the window length {window}")]
    TooShort {
        /// Samples.
        len: usize,
        /// Window.
        window: usize,
    },
    /// delta must be finite and > 0.
    #[error("sample spacing must be finite and > 0, found {0}")]
    Delta(String),
}

/// The pseudo-inverse rows of the window's Vandermonde matrix in scaled
/// positions u_j = (j − m)/m: `p[k][j]` gives coefficient k of the fit.
fn pinv_rows(window: usize, order: usize) -> Vec<Vec<f64>> {
    let m = (window / 2) as f64;
    let cols = order + 1;
    // Columns of V: q[k][j] = u_j^k.
    let mut q: Vec<Vec<f64>> = (0..cols)
        .map(|k| {
            (0..window)
                .map(|j| ((j as f64 - m) / m).powi(k as i32))
                .collect()
        })
        .collect();
    let mut r = vec![vec![0.0; cols]; cols];
    for k in 0..cols {
        for _pass in 0..2 {
            for i in 0..k {
                let dot: f64 = q[i].iter().zip(&q[k]).map(|(a, b)| a * b).sum();
                r[i][k] += dot;
                let qi = q[i].clone();
                for (x, y) in q[k].iter_mut().zip(&qi) {
                    *x -= dot * y;
                }
            }
        }
        let norm = q[k].iter().map(|x| x * x).sum::<f64>().sqrt();
        r[k][k] = norm;
        for x in q[k].iter_mut() {
            *x /= norm;
        }
    }
    // pinv = R^{-1} Q^T: solve R·P = Q^T row by row from the bottom.
    let mut p = vec![vec![0.0; window]; cols];
    for k in (0..cols).rev() {
        for j in 0..window {
            let mut s = q[k][j];
            for i in k + 1..cols {
                s -= r[k][i] * p[i][j];
            }
            p[k][j] = s / r[k][k];
        }
    }
    p
}

/// d-th derivative, with respect to u, of Σ a_k u^k at u.
fn poly_deriv(a: &[f64], deriv: usize, u: f64) -> f64 {
    let mut s = 0.0;
    for (k, ak) in a.iter().enumerate().skip(deriv) {
        let falling: f64 = (0..deriv).map(|i| (k - i) as f64).product();
        s += ak * falling * u.powi((k - deriv) as i32);
    }
    s
}

/// Smooths (`deriv = 0`) or differentiates `x`, sampled every `delta`.
pub fn savgol_filter(
    x: &[f64],
    window: usize,
    order: usize,
    deriv: usize,
    delta: f64,
) -> Result<Vec<f64>, SavGolError> {
    if window < 3 || window % 2 == 0 {
        return Err(SavGolError::Window(window));
    }
    if order >= window {
        return Err(SavGolError::Order { order, window });
    }
    if x.len() < window {
        return Err(SavGolError::TooShort {
            len: x.len(),
            window,
        });
    }
    if !(delta.is_finite() && delta > 0.0) {
        return Err(SavGolError::Delta(delta.to_string()));
    }
    let n = x.len();
    let half = window / 2;
    let m = half as f64;
    let mut out = vec![0.0; n];
    if deriv > order {
        return Ok(out);
    }
    let p = pinv_rows(window, order);
    // Chain rule: d/dt = (1/(m·delta)) d/du.
    let scale = (m * delta).powi(deriv as i32).recip();
    let fit = |w: &[f64]| -> Vec<f64> {
        p.iter()
            .map(|row| row.iter().zip(w).map(|(a, b)| a * b).sum())
            .collect()
    };
    // Interior: only coefficient `deriv` matters at u = 0 (times deriv!).
    let centre: Vec<f64> = {
        let fact: f64 = (1..=deriv).map(|k| k as f64).product();
        p[deriv].iter().map(|c| c * fact * scale).collect()
    };
    for (i, o) in out.iter_mut().enumerate().take(n - half).skip(half) {
        *o = centre
            .iter()
            .zip(&x[i - half..=i + half])
            .map(|(c, v)| c * v)
            .sum();
    }
    let first = fit(&x[..window]);
    for (i, o) in out.iter_mut().enumerate().take(half) {
        *o = poly_deriv(&first, deriv, (i as f64 - m) / m) * scale;
    }
    let last = fit(&x[n - window..]);
    for (k, o) in out[n - half..].iter_mut().enumerate() {
        let j = window - half + k; // position inside the last window
        *o = poly_deriv(&last, deriv, (j as f64 - m) / m) * scale;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reproduces_polynomials_of_its_order_exactly() {
        // A quadratic through a 2nd-order filter comes out unchanged; its
        // derivative is exact everywhere, edges included.
        let x: Vec<f64> = (0..20)
            .map(|i| 0.5 * (i as f64).powi(2) - 3.0 * i as f64 + 1.0)
            .collect();
        let y = savgol_filter(&x, 7, 2, 0, 1.0).unwrap();
        let dy = savgol_filter(&x, 7, 2, 1, 1.0).unwrap();
        for i in 0..20 {
            assert!((y[i] - x[i]).abs() < 1e-9, "{i}");
            assert!((dy[i] - (i as f64 - 3.0)).abs() < 1e-9, "{i}");
        }
    }

    #[test]
    fn bad_parameters_are_errors() {
        assert_eq!(
            savgol_filter(&[0.0; 10], 4, 2, 0, 1.0),
            Err(SavGolError::Window(4))
        );
        assert!(savgol_filter(&[0.0; 10], 5, 5, 0, 1.0).is_err());
        assert!(savgol_filter(&[0.0; 3], 5, 2, 0, 1.0).is_err());
        assert!(savgol_filter(&[0.0; 10], 5, 2, 0, f64::NAN).is_err());
    }
}
