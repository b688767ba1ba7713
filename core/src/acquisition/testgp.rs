//! A dense, obviously-correct GP for the acquisition tests: squared-
//! exponential kernel, its Cholesky factor and solves by nalgebra (the
//! tests' independent dense oracle), standardised targets given directly.

use crate::{Error, Posterior};
use nalgebra::{DMatrix, DVector};
use std::vec::Vec;

#[derive(Clone, Debug)]
pub(crate) struct DenseGp {
    pub dim: usize,
    pub length_scales: Vec<f64>,
    pub signal: f64,
    pub noise: f64,
    pub x: Vec<Vec<f64>>,
    pub y: Vec<f64>,
    chol: Vec<f64>,
    alpha_white: Vec<f64>,
}

impl DenseGp {
    pub fn new(length_scales: &[f64], signal: f64, noise: f64, x: &[Vec<f64>], y: &[f64]) -> Self {
        let mut gp = DenseGp {
            dim: length_scales.len(),
            length_scales: length_scales.to_vec(),
            signal,
            noise,
            x: x.to_vec(),
            y: y.to_vec(),
            chol: Vec::new(),
            alpha_white: Vec::new(),
        };
        gp.refactor();
        gp
    }

    /// A GP conditioned on `n` points drawn from a fixed smooth function.
    pub fn toy(dim: usize, n: usize, seed: u64) -> Self {
        let mut rng = crate::random::Rng::new(seed, 0);
        let x: Vec<Vec<f64>> = (0..n)
            .map(|_| (0..dim).map(|_| rng.uniform()).collect())
            .collect();
        let y: Vec<f64> = x
            .iter()
            .map(|p| {
                p.iter()
                    .enumerate()
                    .map(|(i, v)| libm::sin(3.0 * v + i as f64))
                    .sum()
            })
            .collect();
        let ls: Vec<f64> = (0..dim).map(|i| 0.3 + 0.05 * i as f64).collect();
        DenseGp::new(&ls, 1.0, 0.01, &x, &y)
    }

    /// The same model with one more observation, refactorised from scratch.
    pub fn with_observation(&self, x: &[f64], y: f64) -> Self {
        let mut xs = self.x.clone();
        xs.push(x.to_vec());
        let mut ys = self.y.clone();
        ys.push(y);
        DenseGp::new(&self.length_scales, self.signal, self.noise, &xs, &ys)
    }

    pub fn kernel(&self, a: &[f64], b: &[f64]) -> f64 {
        let r2: f64 = (0..self.dim)
            .map(|i| ((a[i] - b[i]) / self.length_scales[i]).powi(2))
            .sum();
        self.signal * (-0.5 * r2).exp()
    }

    fn refactor(&mut self) {
        let n = self.x.len();
        let mut k = std::vec![0.0; n * n];
        for i in 0..n {
            for j in 0..n {
                k[i * n + j] = self.kernel(&self.x[i], &self.x[j]);
            }
            k[i * n + i] += self.noise;
        }
        self.chol = dense_cholesky(&k, n);
        self.alpha_white = lower_solve(&self.chol, n, &self.y);
    }

    /// Joint posterior mean and covariance of the latent function at `pts`.
    pub fn joint(&self, pts: &[Vec<f64>]) -> (Vec<f64>, Vec<f64>) {
        let m = pts.len();
        let ws: Vec<Vec<f64>> = pts.iter().map(|p| self.white(p)).collect();
        let mean: Vec<f64> = ws
            .iter()
            .map(|w| w.iter().zip(&self.alpha_white).map(|(a, b)| a * b).sum())
            .collect();
        let mut cov = std::vec![0.0; m * m];
        for i in 0..m {
            for j in 0..m {
                let ww: f64 = ws[i].iter().zip(&ws[j]).map(|(a, b)| a * b).sum();
                cov[i * m + j] = self.kernel(&pts[i], &pts[j]) - ww;
            }
        }
        (mean, cov)
    }

    fn white(&self, p: &[f64]) -> Vec<f64> {
        let kx: Vec<f64> = self.x.iter().map(|xi| self.kernel(xi, p)).collect();
        lower_solve(&self.chol, self.x.len(), &kx)
    }
}

/// The lower Cholesky factor (row-major n × n) of the symmetric
/// positive-definite `a`, by nalgebra, the tests' independent dense oracle;
/// panics if `a` is not positive definite.
pub(crate) fn dense_cholesky(a: &[f64], n: usize) -> Vec<f64> {
    let m = DMatrix::from_row_slice(n, n, a);
    let l = m.cholesky().expect("not positive definite").l();
    l.transpose().as_slice().to_vec()
}

/// x = L⁻¹ b for the row-major lower-triangular `l`, by nalgebra.
pub(crate) fn lower_solve(l: &[f64], n: usize, b: &[f64]) -> Vec<f64> {
    let l = DMatrix::from_row_slice(n, n, l);
    let x = l
        .solve_lower_triangular(&DVector::from_column_slice(b))
        .expect("singular factor");
    x.as_slice().to_vec()
}

/// Entropy (nats) of the argmax frequencies of `samples` × `m` draws.
pub(crate) fn argmax_entropy(values: &[f64], m: usize) -> f64 {
    let s = values.len() / m;
    let mut counts = std::vec![0usize; m];
    for row in values.chunks(m) {
        let mut best = 0;
        for i in 1..m {
            if row[i] > row[best] {
                best = i;
            }
        }
        counts[best] += 1;
    }
    counts
        .iter()
        .filter(|&&c| c > 0)
        .map(|&c| {
            let p = c as f64 / s as f64;
            -p * p.ln()
        })
        .sum()
}

impl Posterior for DenseGp {
    fn input_dim(&self) -> usize {
        self.dim
    }
    fn len(&self) -> usize {
        self.x.len()
    }
    fn prior_covariance(&self, a: &[f64], b: &[f64]) -> f64 {
        self.kernel(a, b)
    }
    fn noise_variance(&self) -> f64 {
        self.noise
    }
    fn whiten(&self, x: &[f64], w: &mut [f64]) -> Result<f64, Error> {
        if x.len() != self.dim {
            return Err(Error::DimensionMismatch {
                expected: self.dim,
                found: x.len(),
            });
        }
        if x.iter().any(|v| !v.is_finite()) {
            return Err(Error::NonFinite);
        }
        let n = self.x.len();
        if w.len() < n {
            return Err(Error::BufferTooSmall {
                required: n,
                provided: w.len(),
            });
        }
        let white = self.white(x);
        w[..n].copy_from_slice(&white);
        Ok(white
            .iter()
            .zip(&self.alpha_white)
            .map(|(a, b)| a * b)
            .sum())
    }
    fn squared_distance_in_length_scales(&self, a: &[f64], b: &[f64]) -> f64 {
        a.iter()
            .zip(b)
            .zip(&self.length_scales)
            .map(|((x, y), l)| ((x - y) / l).powi(2))
            .sum()
    }
}
