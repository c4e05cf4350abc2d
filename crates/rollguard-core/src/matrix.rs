//! Small fixed-size dense matrices: just what the linear-graph model needs to
//! discretise itself (matrix exponential, linear solve). No allocation.

/// A dense `R`×`C` matrix, row-major.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Matrix<const R: usize, const C: usize>(pub [[f64; C]; R]);

impl<const R: usize, const C: usize> Matrix<R, C> {
    /// All zeros.
    pub const fn zeros() -> Self {
        Self([[0.0; C]; R])
    }

    /// `self * k`.
    pub fn scaled(mut self, k: f64) -> Self {
        for row in self.0.iter_mut() {
            for x in row.iter_mut() {
                *x *= k;
            }
        }
        self
    }

    /// `self + other`.
    pub fn plus(mut self, other: &Self) -> Self {
        for (row, orow) in self.0.iter_mut().zip(other.0.iter()) {
            for (x, y) in row.iter_mut().zip(orow.iter()) {
                *x += *y;
            }
        }
        self
    }

    /// Matrix product.
    pub fn mul<const K: usize>(&self, other: &Matrix<C, K>) -> Matrix<R, K> {
        let mut out = Matrix::<R, K>::zeros();
        for (orow, srow) in out.0.iter_mut().zip(self.0.iter()) {
            for (s, brow) in srow.iter().zip(other.0.iter()) {
                for (o, b) in orow.iter_mut().zip(brow.iter()) {
                    *o += s * b;
                }
            }
        }
        out
    }

    /// Matrix-vector product.
    pub fn apply(&self, x: &[f64; C]) -> [f64; R] {
        let mut out = [0.0; R];
        for (o, row) in out.iter_mut().zip(self.0.iter()) {
            *o = row.iter().zip(x.iter()).map(|(a, b)| a * b).sum();
        }
        out
    }

    /// Infinity norm (largest absolute row sum).
    pub fn norm_inf(&self) -> f64 {
        self.0
            .iter()
            .map(|row| row.iter().map(|x| x.abs()).sum::<f64>())
            .fold(0.0, f64::max)
    }

    /// True when every entry is finite.
    pub fn is_finite(&self) -> bool {
        self.0.iter().all(|row| row.iter().all(|x| x.is_finite()))
    }
}

impl<const N: usize> Matrix<N, N> {
    /// The identity.
    pub fn identity() -> Self {
        let mut m = Self::zeros();
        for (i, row) in m.0.iter_mut().enumerate() {
            row[i] = 1.0;
        }
        m
    }

    /// Matrix exponential by scaling and squaring with a degree-18 Taylor
    /// polynomial on `self / 2^s`, `s` chosen so the scaled norm is at most
    /// 1/2 (truncation error below 0.5^19/19! ≈ 2e-23 relative, far under
    /// double precision). Returns `None` for non-finite input or a result
    /// that overflowed.
    pub fn exp(&self) -> Option<Self> {
        if !self.is_finite() {
            return None;
        }
        let norm = self.norm_inf();
        let mut squarings = 0u32;
        let mut scale = 1.0;
        while norm * scale > 0.5 {
            scale *= 0.5;
            squarings += 1;
            if squarings > 1000 {
                return None;
            }
        }
        let a = self.scaled(scale);
        // Horner: I + a(I + a/2(I + a/3(...))).
        let mut acc = Self::identity();
        for k in (1..=18).rev() {
            acc = Self::identity().plus(&a.mul(&acc).scaled(1.0 / k as f64));
        }
        for _ in 0..squarings {
            acc = acc.mul(&acc);
        }
        acc.is_finite().then_some(acc)
    }

    /// Solves `self * X = rhs` by Gaussian elimination with partial pivoting.
    /// `None` when the matrix is singular to working precision.
    // Index loops read like the textbook algorithm they implement.
    #[allow(clippy::needless_range_loop)]
    pub fn solve<const K: usize>(&self, rhs: &Matrix<N, K>) -> Option<Matrix<N, K>> {
        let mut a = self.0;
        let mut b = rhs.0;
        let scale = self.norm_inf().max(f64::MIN_POSITIVE);
        for col in 0..N {
            let mut pivot = col;
            for row in col + 1..N {
                if a[row][col].abs() > a[pivot][col].abs() {
                    pivot = row;
                }
            }
            let p = a[pivot][col].abs();
            if p.is_nan() || p <= scale * 1e-14 {
                return None;
            }
            a.swap(col, pivot);
            b.swap(col, pivot);
            for row in col + 1..N {
                let f = a[row][col] / a[col][col];
                for k in col..N {
                    a[row][k] -= f * a[col][k];
                }
                for k in 0..K {
                    b[row][k] -= f * b[col][k];
                }
            }
        }
        let mut x = [[0.0; K]; N];
        for row in (0..N).rev() {
            for k in 0..K {
                let mut s = b[row][k];
                for j in row + 1..N {
                    s -= a[row][j] * x[j][k];
                }
                x[row][k] = s / a[row][row];
            }
        }
        let x = Matrix(x);
        x.is_finite().then_some(x)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exp_of_diagonal_is_elementwise_exp() {
        let m = Matrix([[1.0, 0.0], [0.0, -30.0]]);
        let e = m.exp().unwrap();
        // Squaring six times costs a few ulps per squaring: 1e-13 relative.
        assert!((e.0[0][0] / libm::exp(1.0) - 1.0).abs() < 1e-13);
        assert!((e.0[1][1] / libm::exp(-30.0) - 1.0).abs() < 1e-12);
        assert_eq!(e.0[0][1], 0.0);
    }

    #[test]
    fn exp_of_rotation_generator_is_rotation() {
        // exp([[0, -t], [t, 0]]) = [[cos t, -sin t], [sin t, cos t]].
        let t = 2.5;
        let e = Matrix([[0.0, -t], [t, 0.0]]).exp().unwrap();
        assert!((e.0[0][0] - libm::cos(t)).abs() < 1e-13);
        assert!((e.0[1][0] - libm::sin(t)).abs() < 1e-13);
        assert!((e.0[0][1] + libm::sin(t)).abs() < 1e-13);
    }

    #[test]
    fn exp_of_nilpotent_is_finite_series() {
        // [[0, 1], [0, 0]] squared is zero, so exp = I + N.
        let e = Matrix([[0.0, 4.0], [0.0, 0.0]]).exp().unwrap();
        assert_eq!(e.0, [[1.0, 4.0], [0.0, 1.0]]);
    }

    #[test]
    fn exp_rejects_non_finite() {
        assert!(Matrix([[f64::NAN]]).exp().is_none());
    }

    #[test]
    fn solve_recovers_known_solution() {
        let a = Matrix([[0.0, 2.0, 1.0], [1.0, 1.0, 0.0], [3.0, 0.0, 1.0]]);
        let x = Matrix([[1.0], [-2.0], [3.0]]);
        let b = a.mul(&x);
        let got = a.solve(&b).unwrap();
        for i in 0..3 {
            assert!((got.0[i][0] - x.0[i][0]).abs() < 1e-14);
        }
        assert!(Matrix([[1.0, 2.0], [2.0, 4.0]])
            .solve(&Matrix([[1.0], [1.0]]))
            .is_none());
    }
}
