//! Stationary ARD covariance functions
//! k(a, b) = σ² κ(r²), r² = Σ_i (a_i − b_i)² / ℓ_i²
//! (Rasmussen & Williams 2006, §4.2 and §5.1), with gradients in the
//! log-parameters: ∂k/∂log ℓ_i = σ² κ'(r²) · (−2 (a_i − b_i)² / ℓ_i²) and
//! ∂k/∂log σ² = k.

mod matern;
mod squared_exponential;

pub use matern::{matern32, matern52};
pub use squared_exponential::squared_exponential;

use crate::gp::MAX_DIM;
use crate::slices::head;
use crate::special::exp4;

/// The radial profile κ of the covariance.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum KernelKind {
    /// Matérn ν = 5/2, the paper's choice.
    #[default]
    Matern52,
    /// Matérn ν = 3/2.
    Matern32,
    /// Squared exponential (ν → ∞).
    SquaredExponential,
}

impl KernelKind {
    /// κ(r²) and dκ/dr² at unit signal variance.
    #[inline]
    pub fn profile(self, r2: f64) -> (f64, f64) {
        match self {
            KernelKind::Matern52 => matern52(r2),
            KernelKind::Matern32 => matern32(r2),
            KernelKind::SquaredExponential => squared_exponential(r2),
        }
    }

    /// dκ/dr² recovered from κ = κ(r²) without another exponential:
    /// Matérn 5/2 −(5/6)(1 + a) κ / (1 + a + a²/3), a = √5 r; Matérn 3/2
    /// −(3/2) κ / (1 + a), a = √3 r; squared exponential −κ/2.
    #[inline]
    pub fn slope_from_value(self, r2: f64, kappa: f64) -> f64 {
        match self {
            KernelKind::Matern52 => {
                let a = libm::sqrt(5.0 * r2);
                -(5.0 / 6.0) * (1.0 + a) * kappa / (1.0 + a + a * a / 3.0)
            }
            KernelKind::Matern32 => -1.5 * kappa / (1.0 + libm::sqrt(3.0 * r2)),
            KernelKind::SquaredExponential => -0.5 * kappa,
        }
    }
}

/// An ARD kernel over `dim` inputs: profile, inverse squared length scales
/// and signal variance.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Kernel {
    /// The radial profile.
    pub kind: KernelKind,
    /// Inputs used (the leading `dim` entries of each point).
    pub dim: usize,
    /// 1 / ℓ_i² for i < dim (0 beyond).
    pub inverse_squared_length_scales: [f64; MAX_DIM],
    /// σ², the prior variance k(x, x).
    pub signal_variance: f64,
}

impl Kernel {
    /// From log-parameters θ = (log ℓ_0, …, log ℓ_{dim−1}, log σ²); `dim` is
    /// `theta.len() − 1`, clamped to `MAX_DIM`.
    pub fn from_log_parameters(kind: KernelKind, theta: &[f64]) -> Self {
        let dim = theta.len().saturating_sub(1).min(MAX_DIM);
        let mut inv = [0.0; MAX_DIM];
        for (v, t) in inv.iter_mut().zip(head(theta, dim)) {
            *v = libm::exp(-2.0 * t);
        }
        Self {
            kind,
            dim,
            inverse_squared_length_scales: inv,
            signal_variance: theta.get(dim).map_or(1.0, |t| libm::exp(*t)),
        }
    }

    /// r² between `a` and `b` (first `dim` entries); NaN for a `dim` beyond
    /// `MAX_DIM`, which no constructor gives.
    #[inline]
    pub fn scaled_squared_distance(&self, a: &[f64], b: &[f64]) -> f64 {
        let Some(scales) = self.inverse_squared_length_scales.get(..self.dim) else {
            return f64::NAN;
        };
        let mut r2 = 0.0;
        for ((x, y), w) in a.iter().zip(b).zip(scales) {
            let d = x - y;
            r2 += d * d * w;
        }
        r2
    }

    /// k(a, b).
    #[inline]
    pub fn value(&self, a: &[f64], b: &[f64]) -> f64 {
        self.signal_variance * self.kind.profile(self.scaled_squared_distance(a, b)).0
    }

    /// [k(a, b_0), …, k(a, b_3)], bit for bit as four [`Kernel::value`]s:
    /// the four exponentials side by side ([`exp4`]).
    #[inline]
    pub fn value4(&self, a: &[f64], b: [&[f64]; 4]) -> [f64; 4] {
        let r2 = b.map(|bk| self.scaled_squared_distance(a, bk));
        let kappa = match self.kind {
            KernelKind::Matern52 => {
                let t = r2.map(|r2| libm::sqrt(5.0 * r2));
                let e = exp4(t.map(|t| -t));
                core::array::from_fn(|l| (1.0 + t[l] + t[l] * t[l] / 3.0) * e[l])
            }
            KernelKind::Matern32 => {
                let t = r2.map(|r2| libm::sqrt(3.0 * r2));
                let e = exp4(t.map(|t| -t));
                core::array::from_fn(|l| (1.0 + t[l]) * e[l])
            }
            KernelKind::SquaredExponential => exp4(r2.map(|r2| -0.5 * r2)),
        };
        kappa.map(|k| self.signal_variance * k)
    }

    /// k(a, b), and its gradient in θ = (log ℓ, log σ²) written to
    /// `gradient[..dim + 1]` (as far as `gradient` reaches).
    pub fn value_and_gradient(&self, a: &[f64], b: &[f64], gradient: &mut [f64]) -> f64 {
        let (kappa, slope) = self.kind.profile(self.scaled_squared_distance(a, b));
        let s = self.signal_variance;
        let at = self.dim.min(gradient.len());
        let (gl, gs) = gradient.split_at_mut_checked(at).unwrap_or_default();
        for (((g, x), y), w) in gl
            .iter_mut()
            .zip(a)
            .zip(b)
            .zip(&self.inverse_squared_length_scales)
        {
            let d = x - y;
            *g = -2.0 * s * slope * d * d * w;
        }
        if let Some(g) = gs.first_mut() {
            *g = s * kappa;
        }
        s * kappa
    }

    /// k(a, b), and its gradient in the first argument written to
    /// `gradient[..dim]` (as far as `gradient` reaches):
    /// ∂k/∂a_i = 2 σ² κ'(r²) (a_i − b_i) / ℓ_i² (finite at r = 0 for every
    /// profile here, so the gradient is 0 there). NaN, `gradient` untouched,
    /// for a `dim` beyond `MAX_DIM`.
    pub fn value_and_input_gradient(&self, a: &[f64], b: &[f64], gradient: &mut [f64]) -> f64 {
        let (kappa, slope) = self.kind.profile(self.scaled_squared_distance(a, b));
        let s = self.signal_variance;
        let Some(scales) = self.inverse_squared_length_scales.get(..self.dim) else {
            return f64::NAN;
        };
        for (((g, x), y), w) in gradient.iter_mut().zip(a).zip(b).zip(scales) {
            *g = 2.0 * s * slope * (x - y) * w;
        }
        s * kappa
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::random::Rng;
    use std::vec::Vec;

    /// Textbook formulas in r (not r²), written independently of the profiles;
    /// also the GP tests' dense reference kernel.
    pub(crate) fn reference(kind: KernelKind, ls: &[f64], s2: f64, a: &[f64], b: &[f64]) -> f64 {
        let r = a
            .iter()
            .zip(b)
            .zip(ls)
            .map(|((x, y), l)| ((x - y) / l).powi(2))
            .sum::<f64>()
            .sqrt();
        s2 * match kind {
            KernelKind::Matern52 => {
                let t = 5f64.sqrt() * r;
                (1.0 + t + 5.0 * r * r / 3.0) * (-t).exp()
            }
            KernelKind::Matern32 => (1.0 + 3f64.sqrt() * r) * (-(3f64.sqrt()) * r).exp(),
            KernelKind::SquaredExponential => (-0.5 * r * r).exp(),
        }
    }

    fn random_case(seed: u64, dim: usize) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let mut rng = Rng::new(seed, 1);
        let theta: Vec<f64> = (0..=dim).map(|_| rng.uniform_in(-1.5, 0.5)).collect();
        let a: Vec<f64> = (0..dim).map(|_| rng.uniform()).collect();
        let b: Vec<f64> = (0..dim).map(|_| rng.uniform()).collect();
        (theta, a, b)
    }

    macro_rules! kernel_tests {
        ($($name:ident: $kind:expr,)*) => {$(
            mod $name {
                use super::*;

                #[test]
                fn value_matches_the_textbook_formula() {
                    for seed in 0..20 {
                        let (theta, a, b) = random_case(seed, 4);
                        let k = Kernel::from_log_parameters($kind, &theta);
                        let ls: Vec<f64> = theta[..4].iter().map(|t| t.exp()).collect();
                        let r = reference($kind, &ls, theta[4].exp(), &a, &b);
                        assert!((k.value(&a, &b) - r).abs() <= 1e-14 * r.abs().max(1e-300));
                    }
                    let (theta, a, _) = random_case(99, 3);
                    let k = Kernel::from_log_parameters($kind, &theta);
                    assert!((k.value(&a, &a) - theta[3].exp()).abs() < 1e-15 * theta[3].exp());
                }

                #[test]
                fn four_values_at_once_are_four_values_bit_for_bit() {
                    for seed in 0..200 {
                        let (theta, a, _) = random_case(seed, 4);
                        let k = Kernel::from_log_parameters($kind, &theta);
                        let mut rng = Rng::new(seed, 2);
                        let b: Vec<Vec<f64>> = (0..4)
                            .map(|j| match j {
                                0 => a.clone(),
                                _ => (0..4).map(|_| rng.uniform_in(-3.0, 3.0)).collect(),
                            })
                            .collect();
                        let four = k.value4(&a, [&b[0], &b[1], &b[2], &b[3]]);
                        for (v, bj) in four.iter().zip(&b) {
                            assert_eq!(v.to_bits(), k.value(&a, bj).to_bits());
                        }
                    }
                }

                #[test]
                fn slope_from_value_equals_the_direct_slope() {
                    for i in 0..50 {
                        let r2 = 0.01 * (i * i) as f64;
                        let (k, slope) = $kind.profile(r2);
                        let s = $kind.slope_from_value(r2, k);
                        assert!((s - slope).abs() <= 1e-15 * slope.abs().max(1e-300) * 4.0);
                    }
                }

                #[test]
                fn gradient_matches_central_differences() {
                    for seed in 0..20 {
                        let (theta, a, b) = random_case(seed + 100, 4);
                        let k = Kernel::from_log_parameters($kind, &theta);
                        let mut g = [0.0; 5];
                        let v = k.value_and_gradient(&a, &b, &mut g);
                        assert_eq!(v.to_bits(), k.value(&a, &b).to_bits());
                        let h = 1e-5;
                        for p in 0..5 {
                            let mut tp = theta.clone();
                            let mut tm = theta.clone();
                            tp[p] += h;
                            tm[p] -= h;
                            let fd = (Kernel::from_log_parameters($kind, &tp).value(&a, &b)
                                - Kernel::from_log_parameters($kind, &tm).value(&a, &b))
                                / (2.0 * h);
                            // Central differences: O(h²) truncation, O(ε/h) rounding.
                            assert!(
                                (g[p] - fd).abs() <= 1e-7 * (1.0 + fd.abs()),
                                "seed {seed} param {p}: {} vs {fd}", g[p]
                            );
                        }
                    }
                }
            }
        )*};
    }

    #[test]
    fn input_gradient_matches_central_differences_of_the_textbook_formula() {
        for kind in [
            KernelKind::Matern52,
            KernelKind::Matern32,
            KernelKind::SquaredExponential,
        ] {
            for seed in 0..20 {
                let (theta, a, b) = random_case(seed + 200, 3);
                let k = Kernel::from_log_parameters(kind, &theta);
                let ls: Vec<f64> = theta[..3].iter().map(|t| t.exp()).collect();
                let s2 = theta[3].exp();
                let mut g = [0.0; 3];
                let v = k.value_and_input_gradient(&a, &b, &mut g);
                assert_eq!(v.to_bits(), k.value(&a, &b).to_bits());
                let h = 1e-6;
                for i in 0..3 {
                    let (mut ap, mut am) = (a.clone(), a.clone());
                    ap[i] += h;
                    am[i] -= h;
                    let fd = (reference(kind, &ls, s2, &ap, &b)
                        - reference(kind, &ls, s2, &am, &b))
                        / (2.0 * h);
                    // O(h²) truncation, O(ε/h) rounding.
                    assert!(
                        (g[i] - fd).abs() <= 1e-7 * (1.0 + fd.abs()),
                        "{kind:?} seed {seed} input {i}: {} vs {fd}",
                        g[i]
                    );
                }
            }
            // At a = b the gradient vanishes (κ' is finite at r = 0).
            let k = Kernel::from_log_parameters(kind, &[0.0, 0.0, 0.0]);
            let mut g = [1.0; 2];
            k.value_and_input_gradient(&[0.3, 0.4], &[0.3, 0.4], &mut g);
            assert_eq!(g, [0.0, 0.0], "{kind:?}");
        }
    }

    kernel_tests! {
        matern52_kernel: KernelKind::Matern52,
        matern32_kernel: KernelKind::Matern32,
        squared_exponential_kernel: KernelKind::SquaredExponential,
    }
}
