//! CMA-ES: the covariance matrix adaptation evolution strategy (Hansen &
//! Ostermeier 2001), in the (μ/μ_w, λ) form of Hansen's tutorial ("The CMA
//! Evolution Strategy: A Tutorial", arXiv:1604.00772, 2016, Table 1 and
//! eqs. 9–47 with positive weights only), maximising a closure over a box.
//!
//! The search runs in the unit cube of the box (docs/algorithm.md §6.1): the
//! start point and every candidate are mapped by u = (x − lower) / (upper −
//! lower). Per generation g, with B D² Bᵀ = C:
//!
//! - sample z_k ~ N(0, I), u_k = clip(m + σ B D z_k, 0, 1) (k = 1..λ);
//! - rank by f, y_k = (u_k − m) / σ, m ← Σ_{i≤μ} w_i u_{i:λ},
//!   y_w = Σ w_i y_{i:λ} (tutorial eqs. 39–41; the clipped point is used,
//!   "repair" boundary handling, so the mean stays in the cube);
//! - p_σ ← (1 − c_σ) p_σ + √(c_σ (2 − c_σ) μ_eff) C^{−1/2} y_w (eq. 43);
//! - p_c ← (1 − c_c) p_c + h_σ √(c_c (2 − c_c) μ_eff) y_w (eq. 45);
//! - C ← (1 − c_1 − c_μ) C + c_1 (p_c p_cᵀ + δ(h_σ) C) + c_μ Σ w_i y_{i:λ} y_{i:λ}ᵀ (eq. 47);
//! - σ ← σ exp((c_σ / d_σ) (‖p_σ‖ / E‖N(0, I)‖ − 1)) (eq. 44).
//!
//! B and D come from a cyclic Jacobi eigendecomposition of C every
//! generation (d is small here; the tutorial's lazy update is not needed).

use super::expect_lengths;
use crate::Error;
use crate::bounds::{Bounds, clamp};
use crate::linalg::symmetric_eigen;
use crate::plan::{Plan, regions};
use crate::random::Rng;
use crate::slices::{copy, rows, rows_mut, strided, strided_mut};

/// Settings of [`maximise`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CmaesConfig {
    /// Total number of evaluations of f, the start point included.
    pub max_evaluations: usize,
    /// Initial step size σ₀ in unit-cube units.
    pub initial_step: f64,
    /// Population λ; 0 selects the default 4 + ⌊3 ln d⌋.
    pub population: usize,
}

impl Default for CmaesConfig {
    /// The reference code's defaults (docs/algorithm.md §6.1): 100
    /// evaluations, step 0.1.
    fn default() -> Self {
        Self {
            max_evaluations: 100,
            initial_step: 0.1,
            population: 0,
        }
    }
}

impl CmaesConfig {
    /// The population λ used for dimension `dim`.
    pub fn population_for(&self, dim: usize) -> usize {
        if self.population != 0 {
            return self.population;
        }
        // floor(3 ln d) is 0 for d ≤ 1; the cast saturates at 0.
        4 + libm::floor(3.0 * libm::log(dim.max(1) as f64)) as usize
    }

    /// Length of the f64 workspace [`maximise`] needs for dimension `dim`:
    /// 3 d² + (λ + 8) d + 2 λ.
    pub fn required_len(&self, dim: usize) -> usize {
        self.layout(dim).required_len()
    }

    fn layout(&self, dim: usize) -> Layout {
        Layout {
            d: dim,
            lambda: self.population_for(dim),
        }
    }
}

/// Maps a unit-cube point to user units, clamped so rounding cannot leave
/// the box.
pub(crate) fn to_user(u: &[f64], lower: &[f64], upper: &[f64], x: &mut [f64]) {
    for (((x, u), l), h) in x.iter_mut().zip(u).zip(lower).zip(upper) {
        *x = clamp(l + u * (h - l), *l, *h);
    }
}

/// A non-finite value counts as the worst possible.
fn sanitise(v: f64) -> f64 {
    if v.is_finite() { v } else { f64::NEG_INFINITY }
}

/// Below this spread (σ √λ_max in unit-cube units) the population is
/// indistinguishable from its mean in f64; the strategy restarts.
const COLLAPSE: f64 = 1e-12;

/// Maximises `f` over [lower, upper] with CMA-ES (module doc), starting the
/// mean at `start` (user units) with step `config.initial_step` and identity
/// covariance in the unit cube.
///
/// The start point is the first of exactly `config.max_evaluations`
/// evaluations; the last generation may be partial. Candidates are clipped to
/// the box before evaluation; a non-finite value counts as −∞. The best
/// evaluated point is written to `best` and its value returned (−∞ if every
/// value was non-finite; `best` is then the start). When the distribution
/// collapses (spread below 1e-12) or turns non-finite, the strategy restarts
/// from the best point with the initial step, so the budget is spent
/// searching. Randomness comes only from `rng` (d normal draws a candidate).
///
/// Errors, before any call of f and with `best` and `work` untouched:
/// `start` or `best` of another length than the box or `start` not finite;
/// `start` outside the box (`OutOfBounds`);
/// zero budget, a step that is not positive and finite, population 1;
/// `work` shorter than [`CmaesConfig::required_len`].
pub fn maximise<F: FnMut(&[f64]) -> f64>(
    mut f: F,
    bounds: Bounds<'_>,
    start: &[f64],
    config: &CmaesConfig,
    rng: &mut Rng,
    work: &mut [f64],
    best: &mut [f64],
) -> Result<f64, Error> {
    let (lower, upper) = (bounds.lower(), bounds.upper());
    let d = bounds.dim();
    expect_lengths([(start.len(), d), (best.len(), d)])?;
    if start.iter().any(|v| !v.is_finite()) {
        return Err(Error::NonFinite);
    }
    if start
        .iter()
        .zip(lower.iter().zip(upper))
        .any(|(s, (l, u))| s < l || s > u)
    {
        return Err(Error::OutOfBounds);
    }
    if config.max_evaluations == 0 {
        return Err(Error::InvalidConfig("max_evaluations"));
    }
    if !(config.initial_step.is_finite() && config.initial_step > 0.0) {
        return Err(Error::InvalidConfig("initial_step"));
    }
    if config.population == 1 {
        return Err(Error::InvalidConfig("population"));
    }
    let state = config.layout(d).carve(work)?;
    state.run(&mut f, bounds, start, config, rng, best)
}

/// Strategy parameters of the tutorial's Table 1 for dimension d and
/// population λ (positive recombination weights w_i ∝ ln(μ + ½) − ln i).
struct Parameters {
    mu: usize,
    weight_sum: f64,
    mu_eff: f64,
    c_sigma: f64,
    d_sigma: f64,
    c_c: f64,
    c_1: f64,
    c_mu: f64,
    chi_n: f64,
}

impl Parameters {
    fn new(d: usize, lambda: usize) -> Self {
        let n = d as f64;
        let mu = lambda / 2;
        let raw = |i: usize| libm::log(mu as f64 + 0.5) - libm::log(i as f64);
        let weight_sum: f64 = (1..=mu).map(raw).sum();
        let square_sum: f64 = (1..=mu).map(|i| raw(i) * raw(i)).sum();
        let mu_eff = weight_sum * weight_sum / square_sum;
        let c_sigma = (mu_eff + 2.0) / (n + mu_eff + 5.0);
        let d_sigma = 1.0 + 2.0 * (libm::sqrt((mu_eff - 1.0) / (n + 1.0)) - 1.0).max(0.0) + c_sigma;
        let c_c = (4.0 + mu_eff / n) / (n + 4.0 + 2.0 * mu_eff / n);
        let c_1 = 2.0 / ((n + 1.3) * (n + 1.3) + mu_eff);
        let c_mu =
            (1.0 - c_1).min(2.0 * (mu_eff - 2.0 + 1.0 / mu_eff) / ((n + 2.0) * (n + 2.0) + mu_eff));
        let chi_n = libm::sqrt(n) * (1.0 - 1.0 / (4.0 * n) + 1.0 / (21.0 * n * n));
        Self {
            mu,
            weight_sum,
            mu_eff,
            c_sigma,
            d_sigma,
            c_c,
            c_1,
            c_mu,
            chi_n,
        }
    }

    /// Normalised weight of rank `i` (0-based); 0 beyond μ.
    fn weight(&self, rank: usize) -> f64 {
        if rank >= self.mu {
            return 0.0;
        }
        (libm::log(self.mu as f64 + 0.5) - libm::log((rank + 1) as f64)) / self.weight_sum
    }
}

regions! {
    /// The workspace plan of dimension d and population λ:
    /// 3 d² + (λ + 8) d + 2 λ entries.
    struct Layout { d: usize, lambda: usize }
    /// The strategy's state, carved from the workspace by its [`Layout`].
    struct State<R> |plan, a|
        let (d, lambda) = (plan.d, plan.lambda);
    {
        d: usize = d,
        lambda: usize = lambda,
        mean: R = a.take(d)?,
        old_mean: R = a.take(d)?,
        p_sigma: R = a.take(d)?,
        p_c: R = a.take(d)?,
        /// C, row-major d × d.
        cov: R = a.take_matrix(d, d)?,
        /// Eigenvectors of C as columns, row-major d × d.
        basis: R = a.take_matrix(d, d)?,
        /// Jacobi scratch, d × d.
        scratch: R = a.take_matrix(d, d)?,
        /// Square roots of C's eigenvalues.
        scales: R = a.take(d)?,
        /// Candidates in the unit cube, λ × d.
        candidates: R = a.take_matrix(lambda, d)?,
        fitness: R = a.take(lambda)?,
        /// Recombination weight of each candidate (by its rank).
        cand_weight: R = a.take(lambda)?,
        tmp: R = a.take(d)?,
        tmp2: R = a.take(d)?,
        /// The candidate in user units.
        point: R = a.take(d)?,
    }
}

impl<R> State<R> {
    /// The dimension d ≥ 1 (a box has one), with the bound visible where
    /// it is a row stride, so that no row split has a panic path.
    #[inline]
    fn dim(&self) -> usize {
        self.d.max(1)
    }
}

impl State<&mut [f64]> {
    /// Identity covariance, zero paths.
    fn reset_distribution(&mut self) {
        let d = self.dim();
        let rows = rows_mut(self.cov, d).zip(rows_mut(self.basis, d));
        for (i, (cov, basis)) in rows.enumerate() {
            for (j, (c, b)) in cov.iter_mut().zip(basis.iter_mut()).enumerate() {
                let e = if i == j { 1.0 } else { 0.0 };
                *c = e;
                *b = e;
            }
        }
        self.scales.fill(1.0);
        self.p_sigma.fill(0.0);
        self.p_c.fill(0.0);
    }

    fn run<F: FnMut(&[f64]) -> f64>(
        mut self,
        f: &mut F,
        bounds: Bounds<'_>,
        start: &[f64],
        config: &CmaesConfig,
        rng: &mut Rng,
        best: &mut [f64],
    ) -> Result<f64, Error> {
        let (lower, upper) = (bounds.lower(), bounds.upper());
        let d = self.dim();
        let params = Parameters::new(d, self.lambda);
        for (((m, s), l), h) in self.mean.iter_mut().zip(start).zip(lower).zip(upper) {
            *m = (s - l) / (h - l);
        }
        self.reset_distribution();
        let mut sigma = config.initial_step;

        copy(best, start);
        let mut best_value = sanitise(f(start));
        let mut evaluations = 1;
        let mut generation = 0u32;
        // Bound: every pass evaluates count ≥ 1 candidates (or stops), so at
        // most max_evaluations − 1 passes.
        while evaluations < config.max_evaluations {
            let count = self.lambda.min(config.max_evaluations - evaluations);
            for k in 0..count {
                self.sample(k, sigma, rng);
                let u = self.candidates.get(k * d..(k + 1) * d).unwrap_or_default();
                to_user(u, lower, upper, self.point);
                let value = sanitise(f(self.point));
                evaluations += 1;
                if let Some(fk) = self.fitness.get_mut(k) {
                    *fk = value;
                }
                if value > best_value {
                    best_value = value;
                    copy(best, self.point);
                }
            }
            if count < self.lambda {
                break;
            }
            generation = generation.saturating_add(1);
            sigma = self.update(&params, sigma, generation);
            let spread = sigma * self.scales.iter().fold(0.0f64, |a, &b| a.max(b));
            if !(spread.is_finite() && spread > COLLAPSE) {
                for (((m, b), l), h) in self.mean.iter_mut().zip(&*best).zip(lower).zip(upper) {
                    *m = (b - l) / (h - l);
                }
                self.reset_distribution();
                sigma = config.initial_step;
                generation = 0;
            }
        }
        Ok(best_value)
    }

    /// Candidate k: u = clip(m + σ B D z, 0, 1).
    fn sample(&mut self, k: usize, sigma: f64, rng: &mut Rng) {
        let d = self.dim();
        for (t, s) in self.tmp.iter_mut().zip(self.scales.iter()) {
            *t = s * rng.normal();
        }
        let Some(u) = self.candidates.chunks_exact_mut(d).nth(k) else {
            return;
        };
        let rows = rows(self.basis, d).zip(self.mean.iter());
        for (u, (row, m)) in u.iter_mut().zip(rows) {
            let y: f64 = row.iter().zip(self.tmp.iter()).map(|(b, t)| b * t).sum();
            *u = (m + sigma * y).clamp(0.0, 1.0);
        }
    }

    /// One generation's update of m, p_σ, p_c, C, σ and the eigensystem
    /// (module doc); returns the new σ. Leaves the candidates of positive
    /// weight as their steps y = (u − m_old) / σ (the next generation
    /// samples them anew).
    fn update(&mut self, p: &Parameters, sigma: f64, generation: u32) -> f64 {
        self.rank_weights(p);
        self.recombine(sigma);
        self.whiten();
        let paths = self.update_paths(p, generation);
        self.rank_mu(sigma);
        self.adapt_covariance(p, paths.h_sigma);
        let new_sigma =
            sigma * libm::exp((p.c_sigma / p.d_sigma) * (paths.ps_norm / p.chi_n - 1.0));
        self.refresh_eigensystem();
        new_sigma
    }

    /// The recombination weight w_{rank} of each candidate (tutorial eq. 39
    /// ordering): rank k = number of candidates strictly better, ties by
    /// index, so the order is total and deterministic.
    #[inline]
    fn rank_weights(&mut self, p: &Parameters) {
        let fitness = &*self.fitness;
        for (k, (cw, &fk)) in self.cand_weight.iter_mut().zip(fitness).enumerate() {
            let rank = fitness
                .iter()
                .enumerate()
                .filter(|&(j, &fj)| fj > fk || (fj == fk && j < k))
                .count();
            *cw = p.weight(rank);
        }
    }

    /// m ← Σ w_i u_{i:λ} (eq. 41), the old mean kept, and
    /// y_w = (m − m_old) / σ in `tmp`.
    #[inline]
    fn recombine(&mut self, sigma: f64) {
        let d = self.dim();
        copy(self.old_mean, self.mean);
        self.mean.fill(0.0);
        let weighted = self.cand_weight.iter().zip(rows(self.candidates, d));
        for (w, u) in weighted {
            for (m, u) in self.mean.iter_mut().zip(u) {
                *m += w * u;
            }
        }
        for ((y, m), o) in self
            .tmp
            .iter_mut()
            .zip(self.mean.iter())
            .zip(self.old_mean.iter())
        {
            *y = (m - o) / sigma;
        }
    }

    /// C^{−1/2} y_w = B D⁻¹ Bᵀ y_w (eq. 43's factor) from `tmp` into `tmp2`.
    #[inline]
    fn whiten(&mut self) {
        let d = self.dim();
        self.tmp2.fill(0.0);
        // Column j of B: every d-th entry from j.
        for (j, s) in self.scales.iter().enumerate() {
            let mut proj = 0.0;
            for (b, t) in strided(self.basis, j, d).zip(self.tmp.iter()) {
                proj += b * t;
            }
            let scaled = proj / s;
            for (t2, b) in self.tmp2.iter_mut().zip(strided(self.basis, j, d)) {
                *t2 += b * scaled;
            }
        }
    }

    /// The evolution paths: p_σ (eq. 43) from C^{−1/2} y_w in `tmp2`, the
    /// stall indicator h_σ = [‖p_σ‖ / √(1 − (1 − c_σ)^{2g}) < (1.4 + 2 /
    /// (d + 1)) E‖N(0, I)‖] and p_c (eq. 45) from y_w in `tmp`.
    #[inline]
    fn update_paths(&mut self, p: &Parameters, generation: u32) -> Paths {
        let ps_gain = libm::sqrt(p.c_sigma * (2.0 - p.c_sigma) * p.mu_eff);
        for (ps, w) in self.p_sigma.iter_mut().zip(self.tmp2.iter()) {
            *ps = (1.0 - p.c_sigma) * *ps + ps_gain * w;
        }
        let ps_norm = libm::sqrt(self.p_sigma.iter().map(|v| v * v).sum::<f64>());
        let decay = 1.0 - libm::pow(1.0 - p.c_sigma, 2.0 * generation as f64);
        let h_sigma = ps_norm / libm::sqrt(decay) < (1.4 + 2.0 / (self.d as f64 + 1.0)) * p.chi_n;
        let pc_gain = if h_sigma {
            libm::sqrt(p.c_c * (2.0 - p.c_c) * p.mu_eff)
        } else {
            0.0
        };
        for (pc, y) in self.p_c.iter_mut().zip(self.tmp.iter()) {
            *pc = (1.0 - p.c_c) * *pc + pc_gain * y;
        }
        Paths { ps_norm, h_sigma }
    }

    /// The rank-μ sum Σ w_k y_k y_kᵀ of eq. 47 (lower triangle) in
    /// `scratch`, summed over k in order; the steps y_k = (u_k − m_old) / σ
    /// overwrite the candidates of positive weight.
    #[inline]
    fn rank_mu(&mut self, sigma: f64) {
        let d = self.dim();
        self.scratch.fill(0.0);
        let weighted = self.cand_weight.iter().zip(rows_mut(self.candidates, d));
        for (&w, y) in weighted {
            if w == 0.0 {
                continue;
            }
            for (y, o) in y.iter_mut().zip(self.old_mean.iter()) {
                *y = (*y - o) / sigma;
            }
            let y = &*y;
            for (i, (row, yi)) in rows_mut(self.scratch, d).zip(y).enumerate() {
                for (r, yj) in row.iter_mut().zip(y).take(i + 1) {
                    *r += w * yi * yj;
                }
            }
        }
    }

    /// C ← (1 − c_1 − c_μ) C + c_1 (p_c p_cᵀ + δ(h_σ) C) + c_μ Σ w y yᵀ
    /// (eq. 47, δ(h_σ) = (1 − h_σ) c_c (2 − c_c)) on the lower triangle,
    /// then mirrored.
    #[inline]
    fn adapt_covariance(&mut self, p: &Parameters, h_sigma: bool) {
        let d = self.dim();
        let delta = if h_sigma { 0.0 } else { p.c_c * (2.0 - p.c_c) };
        let keep = 1.0 - p.c_1 - p.c_mu + p.c_1 * delta;
        let rows = rows_mut(self.cov, d).zip(rows(self.scratch, d));
        for (i, ((row, rank_mu), pci)) in rows.zip(self.p_c.iter()).enumerate() {
            let lower = row.iter_mut().zip(rank_mu).zip(self.p_c.iter()).take(i + 1);
            for ((c, rank_mu), pcj) in lower {
                *c = keep * *c + p.c_1 * pci * pcj + p.c_mu * rank_mu;
            }
        }
        for i in 1..self.d {
            // Column i above the diagonal, from row i left of it.
            let Some((above, row)) = self.cov.split_at_mut_checked(i * d) else {
                break;
            };
            for (t, c) in strided_mut(above, i, d).zip(row.iter()) {
                *t = *c;
            }
        }
    }

    /// B and D of C = B D² Bᵀ by Jacobi; rounding-level negative
    /// eigenvalues are clamped to 1e-20 λ_max so D stays real and
    /// invertible (C is positive definite in exact arithmetic).
    #[inline]
    fn refresh_eigensystem(&mut self) {
        let d = self.dim();
        copy(self.scratch, self.cov);
        symmetric_eigen(self.scratch, self.basis, self.d);
        let diagonal = || strided(self.scratch, 0, d.saturating_add(1));
        let largest = diagonal().fold(0.0f64, |a, &v| a.max(v));
        let floor = largest * 1e-20;
        for (s, v) in self.scales.iter_mut().zip(diagonal()) {
            *s = libm::sqrt(v.max(floor));
        }
    }
}

/// What σ's update and C's need of the paths' update.
struct Paths {
    /// ‖p_σ‖.
    ps_norm: f64,
    /// Whether p_c took the step (the path is not stalled).
    h_sigma: bool,
}

#[cfg(test)]
mod tests {
    use super::super::testing::*;
    use super::*;
    use std::vec;
    use std::vec::Vec;

    fn run(
        f: impl FnMut(&[f64]) -> f64,
        (lower, upper): TestBox<'_>,
        budget: usize,
        seed: u64,
    ) -> (f64, Vec<f64>) {
        let config = CmaesConfig {
            max_evaluations: budget,
            ..CmaesConfig::default()
        };
        let start: Vec<f64> = lower
            .iter()
            .zip(upper)
            .map(|(l, u)| 0.5 * (l + u))
            .collect();
        let mut rng = Rng::new(seed, 0);
        let len = config.required_len(lower.len());
        run_in_box((lower, upper), len, |bounds, work, best| {
            maximise(f, bounds, &start, &config, &mut rng, work, best)
        })
    }

    #[test]
    fn finds_the_branin_minimum_within_1e_4_in_300_evaluations_for_20_seeds() {
        for seed in 0..20 {
            let (v, x) = run(|x| -branin(x), BRANIN_BOX, 300, seed);
            assert!(-v - BRANIN_MIN < 1e-4, "seed {seed}: {v} at {x:?}");
            assert_eq!(-branin(&x), v);
        }
    }

    #[test]
    fn finds_the_rosenbrock_minimum_within_1e_6_in_1000_evaluations_for_20_seeds() {
        for seed in 0..20 {
            let (v, x) = run(|x| -rosenbrock(x), ROSENBROCK_BOX, 1000, seed);
            assert_rosenbrock_solved(v, &x);
        }
    }

    #[test]
    fn finds_the_4d_sphere_minimum_within_1e_6_in_600_evaluations_for_20_seeds() {
        for seed in 0..20 {
            let (v, x) = run(|x| -sphere4(x), SPHERE4_BOX, 600, seed);
            assert_sphere4_solved(v, &x);
        }
    }

    #[test]
    fn whitening_after_an_eigensystem_refresh_applies_c_to_the_minus_half() {
        // ‖C^{−1/2} y‖² = yᵀ C⁻¹ y for C = [[4, 1], [1, 2]], det 7.
        let config = CmaesConfig::default();
        let mut work = vec![0.0; config.required_len(2)];
        let mut state = config.layout(2).carve(&mut work).unwrap();
        copy(state.cov, &[4.0, 1.0, 1.0, 2.0]);
        state.refresh_eigensystem();
        copy(state.tmp, &[1.0, -3.0]);
        state.whiten();
        let norm2: f64 = state.tmp2.iter().map(|v| v * v).sum();
        let want = (2.0 * 1.0 - 2.0 * 1.0 * -3.0 + 4.0 * 9.0) / 7.0;
        assert!((norm2 - want).abs() < 1e-12, "{norm2} vs {want}");
    }

    #[test]
    fn default_population_is_four_plus_floor_three_log_d() {
        let c = CmaesConfig::default();
        let want = [(1, 4), (2, 6), (3, 7), (4, 8), (10, 10), (100, 17)];
        for (d, lambda) in want {
            assert_eq!(c.population_for(d), lambda, "d = {d}");
        }
        let fixed = CmaesConfig {
            population: 12,
            ..c
        };
        assert_eq!(fixed.population_for(4), 12);
        assert_eq!(fixed.required_len(4), 3 * 16 + (12 + 8) * 4 + 24);
    }

    #[test]
    fn same_seed_gives_bit_identical_results_and_other_seeds_differ() {
        let f = |x: &[f64]| -branin(x);
        let (a, xa) = run(f, BRANIN_BOX, 57, 3);
        let (b, xb) = run(f, BRANIN_BOX, 57, 3);
        let (c, _) = run(f, BRANIN_BOX, 57, 4);
        assert_eq!(a.to_bits(), b.to_bits());
        assert_eq!(
            xa.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
            xb.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
        );
        assert_ne!(a.to_bits(), c.to_bits());
    }

    #[test]
    fn spends_exactly_the_budget_starting_at_start_with_candidates_in_the_box() {
        let (lower, upper) = ([-5.0, 0.0], [10.0, 15.0]);
        for budget in [1, 2, 7, 100, 101] {
            let mut calls = Vec::new();
            let f = in_box_recorded(|x| -branin(x), (&lower, &upper), &mut calls);
            let (v, best) = run(f, (&lower, &upper), budget, 1);
            assert_eq!(calls.len(), budget);
            assert_eq!(calls[0], vec![2.5, 7.5]);
            assert_best_of(&calls, |x| -branin(x), v, &best);
        }
    }

    #[test]
    fn non_finite_values_count_as_minus_infinity() {
        let (v, x) = run(nan_left_inf_strip, SQUARE, 400, 2);
        assert!(v.is_finite() && v > -1e-6, "{v} at {x:?}");
        // All values non-finite: −∞ and the start point.
        let (v, x) = run(|_| f64::NAN, SQUARE, 30, 2);
        assert_eq!(v, f64::NEG_INFINITY);
        assert_eq!(x, vec![0.0, 0.0]);
    }

    #[test]
    fn long_runs_restart_after_collapse_and_stay_finite() {
        // 20000 evaluations of a 2-D sphere collapse σ many times over.
        let f = |x: &[f64]| -(x[0] - 0.1) * (x[0] - 0.1) - (x[1] + 0.3) * (x[1] + 0.3);
        let (v, x) = run(f, SQUARE, 20_000, 5);
        assert!(v.is_finite() && -v < 1e-20, "{v}");
        assert!((x[0] - 0.1).abs() < 1e-9 && (x[1] + 0.3).abs() < 1e-9);
    }

    #[test]
    fn a_box_that_bounds_refuses_never_reaches_f() {
        let config = CmaesConfig::default();
        let sizes = (config.required_len(2), 2);
        assert_bad_boxes_refused(sizes, |b, f, work, best| {
            let mut rng = Rng::new(0, 0);
            maximise(f, b, &[0.5, 0.5], &config, &mut rng, work, best)
        });
    }

    #[test]
    fn invalid_input_is_rejected_without_calling_f_or_touching_buffers() {
        let ok = CmaesConfig::default();
        let ok_len = ok.required_len(2);
        let short = |found| Error::DimensionMismatch { expected: 2, found };
        let bad = |name| Error::InvalidConfig(name);
        let small = Error::BufferTooSmall {
            required: ok_len,
            provided: ok_len - 1,
        };
        let (none, step_0, step_nan, single) = (
            CmaesConfig {
                max_evaluations: 0,
                ..ok
            },
            CmaesConfig {
                initial_step: 0.0,
                ..ok
            },
            CmaesConfig {
                initial_step: f64::NAN,
                ..ok
            },
            CmaesConfig {
                population: 1,
                ..ok
            },
        );
        let centre: &[f64] = &[0.5, 0.5];
        // (start, config, work length, best length, error)
        let cases = [
            (&[0.5][..], ok, ok_len, 2, short(1)),
            (centre, ok, ok_len, 3, short(3)),
            (&[0.5, f64::NAN], ok, ok_len, 2, Error::NonFinite),
            (&[0.5, 1.5], ok, ok_len, 2, Error::OutOfBounds),
            (centre, none, ok_len, 2, bad("max_evaluations")),
            (centre, step_0, ok_len, 2, bad("initial_step")),
            (centre, step_nan, ok_len, 2, bad("initial_step")),
            (centre, single, ok_len, 2, bad("population")),
            (centre, ok, ok_len - 1, 2, small),
        ];
        let bounds = Bounds::new(&[0.0, 0.0], &[1.0, 1.0]).unwrap();
        for (i, (start, config, work_len, best_len, want)) in cases.into_iter().enumerate() {
            let mut rng = Rng::new(0, 0);
            let before = rng.clone().next_u64();
            assert_refused(i, (work_len, best_len), want, |f, work, best| {
                maximise(f, bounds, start, &config, &mut rng, work, best)
            });
            assert_eq!(rng.next_u64(), before, "case {i}: rng drawn");
        }
    }
}
