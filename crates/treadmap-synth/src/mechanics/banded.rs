//! A symmetric positive definite banded matrix and its Cholesky factorisation: the normal
//! equations of the shell couple each station only with its neighbours, so a band solve is
//! `O(n·b²)` where a dense one would be `O(n³)`.

/// Lower band of a symmetric matrix. Row `i` holds columns `i−b ..= i` in increasing order,
/// `A[i][j]` at `data[i·(b+1) + (j + b − i)]`, so the dot products of the factorisation run
/// forwards through memory in both rows and vectorise.
#[derive(Clone, Debug, PartialEq)]
pub struct BandedMatrix {
    n: usize,
    bandwidth: usize,
    data: Vec<f64>,
}

/// The matrix was not positive definite (at the given row).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NotPositiveDefinite {
    pub row: usize,
}

impl BandedMatrix {
    pub fn zeros(n: usize, bandwidth: usize) -> BandedMatrix {
        BandedMatrix {
            n,
            bandwidth,
            data: vec![0.0; n * (bandwidth + 1)],
        }
    }

    pub fn size(&self) -> usize {
        self.n
    }

    pub fn bandwidth(&self) -> usize {
        self.bandwidth
    }

    /// Adds `value` to `A[i][j]` (and so to `A[j][i]`).
    ///
    /// # Panics
    /// Outside the band (a programming error).
    pub fn add(&mut self, i: usize, j: usize, value: f64) {
        let (r, c) = if i >= j { (i, j) } else { (j, i) };
        let k = r - c;
        assert!(k <= self.bandwidth, "entry ({i}, {j}) outside the band");
        let at = self.at(r, c);
        self.data[at] += value;
    }

    fn at(&self, row: usize, column: usize) -> usize {
        row * (self.bandwidth + 1) + (column + self.bandwidth - row)
    }

    pub fn get(&self, i: usize, j: usize) -> f64 {
        let (r, c) = if i >= j { (i, j) } else { (j, i) };
        if r - c > self.bandwidth {
            0.0
        } else {
            self.data[self.at(r, c)]
        }
    }

    /// Adds `values` to row `i`, columns `first..first + values.len()` (all `≤ i`, in band).
    pub fn add_row_segment(&mut self, i: usize, first: usize, values: &[f64]) {
        let start = self.at(i, first);
        for (d, v) in self.data[start..start + values.len()]
            .iter_mut()
            .zip(values)
        {
            *d += v;
        }
    }

    /// Adds `dense` (row-major `m×m`, symmetric) at rows/columns `offset..offset+m`.
    pub fn add_block(&mut self, offset: usize, m: usize, dense: &[f64]) {
        for i in 0..m {
            for j in 0..=i {
                let v = dense[i * m + j];
                if v != 0.0 {
                    self.add(offset + i, offset + j, v);
                }
            }
        }
    }

    pub fn diagonal(&self, i: usize) -> f64 {
        self.data[self.at(i, i)]
    }

    pub fn add_diagonal(&mut self, i: usize, value: f64) {
        let k = self.at(i, i);
        self.data[k] += value;
    }

    /// `A·x`.
    pub fn multiply(&self, x: &[f64]) -> Vec<f64> {
        let mut y = vec![0.0; self.n];
        for i in 0..self.n {
            for j in i.saturating_sub(self.bandwidth)..=i {
                let a = self.data[self.at(i, j)];
                y[i] += a * x[j];
                if j != i {
                    y[j] += a * x[i];
                }
            }
        }
        y
    }

    /// Factors in place into `L` (lower band) with `A = L·Lᵀ`.
    pub fn cholesky(mut self) -> Result<BandCholesky, NotPositiveDefinite> {
        let w = self.bandwidth + 1;
        let b = self.bandwidth;
        for i in 0..self.n {
            let lo = i.saturating_sub(b);
            for j in lo..=i {
                let k0 = lo.max(j.saturating_sub(b));
                // Columns k0..j of rows i and j, both contiguous.
                let ri = i * w + (k0 + b - i);
                let rj = j * w + (k0 + b - j);
                let len = j - k0;
                let dot: f64 = self.data[ri..ri + len]
                    .iter()
                    .zip(&self.data[rj..rj + len])
                    .map(|(a, c)| a * c)
                    .sum();
                let idx = i * w + (j + b - i);
                let sum = self.data[idx] - dot;
                if i == j {
                    // NaN and non-positive pivots both fail.
                    if sum.is_nan() || sum <= 0.0 {
                        return Err(NotPositiveDefinite { row: i });
                    }
                    self.data[idx] = sum.sqrt();
                } else {
                    self.data[idx] = sum / self.data[j * w + b];
                }
            }
        }
        Ok(BandCholesky { factor: self })
    }
}

/// A factored banded matrix.
#[derive(Clone, Debug)]
pub struct BandCholesky {
    factor: BandedMatrix,
}

impl BandCholesky {
    pub fn solve(&self, rhs: &[f64]) -> Vec<f64> {
        let f = &self.factor;
        let mut x = rhs.to_vec();
        for i in 0..f.n {
            let lo = i.saturating_sub(f.bandwidth);
            let row = f.at(i, lo);
            let dot: f64 = f.data[row..row + (i - lo)]
                .iter()
                .zip(&x[lo..i])
                .map(|(a, b)| a * b)
                .sum();
            x[i] = (x[i] - dot) / f.data[f.at(i, i)];
        }
        for i in (0..f.n).rev() {
            let hi = (i + f.bandwidth).min(f.n - 1);
            let mut s = x[i];
            for (k, xk) in x.iter().enumerate().take(hi + 1).skip(i + 1) {
                s -= f.data[f.at(k, i)] * xk;
            }
            x[i] = s / f.data[f.at(i, i)];
        }
        x
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, DVector};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn matches_a_dense_solve() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for (n, b) in [(1, 0), (7, 2), (40, 5), (60, 59)] {
            // A = JᵀJ + I with a banded J.
            let mut dense = DMatrix::<f64>::identity(n, n);
            let mut band = BandedMatrix::zeros(n, b);
            for i in 0..n {
                band.add(i, i, 1.0);
            }
            for _ in 0..3 * n {
                let start = rng.random_range(0..n);
                let len = (b + 1).min(n - start);
                let row: Vec<f64> = (0..len).map(|_| rng.random_range(-1.0..1.0)).collect();
                for i in 0..len {
                    for j in 0..len {
                        dense[(start + i, start + j)] += row[i] * row[j];
                        if j <= i {
                            band.add(start + i, start + j, row[i] * row[j]);
                        }
                    }
                }
            }
            let rhs: Vec<f64> = (0..n).map(|_| rng.random_range(-5.0..5.0)).collect();
            let y = band.multiply(&rhs);
            let y_dense = &dense * DVector::from_vec(rhs.clone());
            for i in 0..n {
                assert!((y[i] - y_dense[i]).abs() < 1e-9);
            }
            let x = band.cholesky().unwrap().solve(&rhs);
            let x_dense = dense.cholesky().unwrap().solve(&DVector::from_vec(rhs));
            for i in 0..n {
                assert!((x[i] - x_dense[i]).abs() < 1e-9, "n {n} b {b}");
            }
        }
    }

    #[test]
    fn indefinite_is_reported() {
        let mut m = BandedMatrix::zeros(3, 1);
        m.add(0, 0, 1.0);
        m.add(1, 1, -1.0);
        m.add(2, 2, 1.0);
        assert_eq!(m.cholesky().unwrap_err(), NotPositiveDefinite { row: 1 });
    }
}
