//! C-REPS: contextual relative entropy policy search (Peters, Mülling &
//! Altün 2010; Kupcsik et al. 2013, contextual form; Deisenroth, Neumann &
//! Peters 2013, "A Survey on Policy Search for Robotics", §2.4.3), fitting
//! the deterministic affine upper-level policy θ = W φ(s), φ(s) = (1, s_1, …,
//! s_ds), from samples (s_i, θ_i, R_i), i = 1..N (Metzen 2015, §IV;
//! docs/algorithm.md §7).
//!
//! 1. The dual, with ε the KL bound, φ̄ = (1/N) Σ φ(s_i) and
//!    a_i = (R_i − νᵀ φ(s_i)) / η:
//!
//!    g(η, ν) = η ε + νᵀ φ̄ + η log((1/N) Σ_i exp(a_i)),
//!
//!    ∂g/∂η = ε + log((1/N) Σ exp(a_i)) − Σ p_i a_i,
//!    ∂g/∂ν = φ̄ − Σ p_i φ(s_i),  p_i = exp(a_i) / Σ_j exp(a_j),
//!
//!    is minimised over η ≥ min_eta, ν free, from all ones, with the bounded
//!    L-BFGS of [`crate::optimise::lbfgs`]. The log-sum-exp is shifted by
//!    max a_i, so no exponential overflows.
//! 2. Sample weights d_i ∝ exp(a_i − max a) at the optimum.
//! 3. Weighted least squares W = ((Φᵀ D Φ)⁺ Φᵀ D Θ)ᵀ. The normal matrix
//!    Φᵀ D Φ is (1 + ds)² and symmetric positive semi-definite; its
//!    pseudo-inverse comes from a Jacobi eigendecomposition, eigenvalues at
//!    most (1 + ds) ε_mach λ_max counted as zero (LAPACK's default rank
//!    tolerance). This gives the minimum-norm W when contexts are degenerate
//!    (all equal, or fewer distinct contexts than 1 + ds).
//!
//! The constant feature makes g invariant under ν_0 (its gradient is zero):
//! the baseline's offset is absorbed by the log-sum-exp.

use crate::Error;
use crate::bounds::clamp;
use crate::linalg::symmetric_eigen;
use crate::optimise::expect_lengths;
use crate::optimise::lbfgs::{self, LbfgsConfig, LbfgsReport};
use crate::plan::{Plan, regions};
use crate::slices::{copy, row, rows, rows_mut, strided};

/// Settings of [`fit`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CrepsConfig {
    /// KL bound ε between the reweighted and the sample distribution.
    pub epsilon: f64,
    /// Lower bound of the temperature η.
    pub min_eta: f64,
    /// The dual's minimiser.
    pub lbfgs: LbfgsConfig,
}

impl Default for CrepsConfig {
    /// The reference code's values (docs/algorithm.md §7.1): ε = 1,
    /// η ≥ 1e-6; the L-BFGS defaults with a larger iteration limit, as the
    /// dual's curvature in η varies over orders of magnitude with the
    /// reward scale.
    fn default() -> Self {
        Self {
            epsilon: 1.0,
            min_eta: 1e-6,
            lbfgs: LbfgsConfig {
                max_iterations: 1000,
                ..LbfgsConfig::default()
            },
        }
    }
}

impl CrepsConfig {
    /// Length of the f64 workspace [`fit`] needs for `n` samples: the
    /// L-BFGS workspace over the 2 + ds dual variables, the dual variables
    /// and their bounds, n sample weights, two (1 + ds)² matrices and two
    /// (1 + ds) × dp matrices.
    pub fn required_len(&self, n: usize, context_dim: usize, param_dim: usize) -> usize {
        self.layout(n, context_dim, param_dim).required_len()
    }

    fn layout(&self, n: usize, context_dim: usize, param_dim: usize) -> Layout {
        Layout {
            n,
            p: context_dim.saturating_add(1),
            dp: param_dim,
            lbfgs: self.lbfgs,
        }
    }
}

/// The workspace plan for n samples, p = 1 + ds features and dp
/// parameters: the L-BFGS workspace over the p + 1 dual variables, then
/// 3 (p + 1) + n + 2 p² + 2 p dp entries.
struct Layout {
    n: usize,
    p: usize,
    dp: usize,
    lbfgs: LbfgsConfig,
}

regions! {
    /// The fit's workspace, carved by its [`Layout`].
    struct Workspace<R> = Layout |plan, a|
        let (p, dp) = (plan.p, plan.dp);
        let dual = p.saturating_add(1);
    {
        lbfgs: R = a.take(plan.lbfgs.required_len(dual))?,
        /// The dual variables (η, ν), then their bounds.
        x: R = a.take(dual)?,
        lower: R = a.take(dual)?,
        upper: R = a.take(dual)?,
        /// The normalised sample weights p_i.
        sample_weights: R = a.take(plan.n)?,
        /// Φᵀ D Φ (p × p), left as its eigenvalues on the diagonal.
        normal: R = a.take_matrix(p, p)?,
        /// Its eigenvectors (p × p).
        vectors: R = a.take_matrix(p, p)?,
        /// Φᵀ D Θ (p × dp), then W (dp × p).
        cross: R = a.take_matrix(p, dp)?,
        /// Λ⁺ Vᵀ Φᵀ D Θ (p × dp).
        solution: R = a.take_matrix(p, dp)?,
    }
}

/// Outcome of [`fit`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CrepsReport {
    /// The temperature η at the dual's minimum.
    pub eta: f64,
    /// The dual g(η, ν) there.
    pub dual: f64,
    /// KL(p ‖ uniform) = Σ p_i log(N p_i) of the sample weights; equals ε
    /// when the minimum has η > min_eta.
    pub kl_divergence: f64,
    /// Effective number of samples 1 / Σ p_i².
    pub effective_samples: f64,
    /// The dual minimiser's report.
    pub optimiser: LbfgsReport,
}

/// Column `j` of a matrix of rows of `n` ≥ 1.
fn column(a: &[f64], j: usize, n: usize) -> impl Iterator<Item = &f64> {
    strided(a, j, n)
}

/// νᵀ φ(s) for one context.
fn baseline(nu: &[f64], s: &[f64]) -> f64 {
    nu.first().copied().unwrap_or(0.0) + nu.iter().skip(1).zip(s).map(|(n, s)| n * s).sum::<f64>()
}

/// max_i a_i for (η, ν) = x.
fn max_exponent(x: &[f64], contexts: &[f64], rewards: &[f64], ds: usize) -> f64 {
    let Some((&eta, nu)) = x.split_first() else {
        return f64::NAN;
    };
    let mut a_max = f64::NEG_INFINITY;
    for (i, r) in rewards.iter().enumerate() {
        let a = (r - baseline(nu, row(contexts, i, ds, ds))) / eta;
        a_max = a_max.max(a);
    }
    a_max
}

/// The dual g(η, ν) of the module doc at x = (η, ν), its gradient written to
/// `grad` (length 2 + ds). The caller guarantees consistent lengths (NaN
/// for an x or a gradient shorter than 2).
fn dual(
    x: &[f64],
    contexts: &[f64],
    rewards: &[f64],
    ds: usize,
    epsilon: f64,
    grad: &mut [f64],
) -> f64 {
    let n = rewards.len() as f64;
    let Some((&eta, nu)) = x.split_first() else {
        return f64::NAN;
    };
    let a_max = max_exponent(x, contexts, rewards, ds);
    // Σ w_i, Σ w_i a_i, Σ w_i φ_i with w_i = exp(a_i − a_max); then φ̄.
    let mut sum = 0.0;
    let mut sum_a = 0.0;
    grad.fill(0.0);
    // ∂g/∂η, ∂g/∂ν_0 and ∂g/∂ν_1.. .
    let Some((grad_eta, grad)) = grad.split_first_mut() else {
        return f64::NAN;
    };
    let Some((grad_one, grad_s)) = grad.split_first_mut() else {
        return f64::NAN;
    };
    let mut phi_bar_nu = 0.0;
    for (i, r) in rewards.iter().enumerate() {
        let s = row(contexts, i, ds, ds);
        let a = (r - baseline(nu, s)) / eta;
        let w = libm::exp(a - a_max);
        sum += w;
        sum_a += w * a;
        *grad_one -= w;
        for (g, sk) in grad_s.iter_mut().zip(s.iter()) {
            *g -= w * sk;
        }
        phi_bar_nu += baseline(nu, s);
    }
    *grad_one /= sum;
    for g in grad_s.iter_mut() {
        *g /= sum;
    }
    // + φ̄.
    *grad_one += 1.0;
    for (i, _) in rewards.iter().enumerate() {
        let s = row(contexts, i, ds, ds);
        for (g, sk) in grad_s.iter_mut().zip(s.iter()) {
            *g += sk / n;
        }
    }
    let log_mean = a_max + libm::log(sum / n);
    *grad_eta = epsilon + log_mean - sum_a / sum;
    eta * epsilon + phi_bar_nu / n + eta * log_mean
}

/// Err(NonFinite) if any entry of `slices` is not finite.
fn expect_finite(slices: &[&[f64]]) -> Result<(), Error> {
    if slices.iter().copied().flatten().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(Error::NonFinite)
    }
}

/// The samples a policy is fitted to: n = `rewards.len()` trials with
/// `contexts` n × `context_dim` and `params` n × `param_dim`, row-major.
#[derive(Clone, Copy, Debug)]
pub struct Samples<'a> {
    /// The trials' contexts, row-major.
    pub contexts: &'a [f64],
    /// The trials' parameters, row-major.
    pub params: &'a [f64],
    /// The trials' rewards.
    pub rewards: &'a [f64],
    /// Entries of a context, ds.
    pub context_dim: usize,
    /// Entries of a parameter vector, dp.
    pub param_dim: usize,
}

impl<'a> Samples<'a> {
    /// The trials (contexts, params, rewards), contexts of `context_dim` and
    /// parameters of `param_dim` entries.
    pub fn new(
        contexts: &'a [f64],
        params: &'a [f64],
        rewards: &'a [f64],
        context_dim: usize,
        param_dim: usize,
    ) -> Self {
        Self {
            contexts,
            params,
            rewards,
            context_dim,
            param_dim,
        }
    }
}

/// Fits the affine policy W (`param_dim` × (1 + `context_dim`), row-major,
/// written to `weights`) to `samples` (module doc for the method).
///
/// Errors, with `weights` untouched: no samples (`NoObservations`); zero
/// `param_dim`; slice lengths that do not match n, ds and dp; non-finite
/// samples; ε or min_eta not positive and finite; an invalid L-BFGS
/// configuration; `work` shorter than [`CrepsConfig::required_len`]; a
/// non-finite weighted least-squares solution (`NumericalFailure`).
pub fn fit(
    samples: &Samples<'_>,
    config: &CrepsConfig,
    work: &mut [f64],
    weights: &mut [f64],
) -> Result<CrepsReport, Error> {
    check(samples, config, weights)?;
    let Samples {
        rewards,
        context_dim: ds,
        param_dim: dp,
        ..
    } = *samples;
    let ws = config.layout(rewards.len(), ds, dp).carve(work)?;
    let optimiser = solve_dual(samples, config, ws.lbfgs, ws.x, ws.lower, ws.upper)?;
    let spread = normalised_weights(samples, ws.x, ws.sample_weights);
    let p = ds.saturating_add(1);
    normal_equations(samples, ws.sample_weights, ws.normal, ws.cross);
    pseudo_inverse_solve(p, dp, ws.normal, ws.vectors, ws.cross, ws.solution);
    let fitted = &*ws.cross;
    if fitted.iter().any(|v| !v.is_finite()) {
        return Err(Error::NumericalFailure);
    }
    copy(weights, fitted);
    Ok(CrepsReport {
        eta: ws.x.first().copied().unwrap_or(f64::NAN),
        dual: optimiser.value,
        kl_divergence: spread.kl,
        effective_samples: 1.0 / spread.square_sum,
        optimiser,
    })
}

/// [`fit`]'s checks of everything but the workspace, in the order its
/// errors are documented.
fn check(samples: &Samples<'_>, config: &CrepsConfig, weights: &[f64]) -> Result<(), Error> {
    let Samples {
        contexts,
        params,
        rewards,
        context_dim: ds,
        param_dim: dp,
    } = *samples;
    let n = rewards.len();
    if n == 0 {
        return Err(Error::NoObservations);
    }
    if dp == 0 {
        return Err(Error::InvalidConfig("param_dim"));
    }
    let p = ds
        .checked_add(1)
        .ok_or(Error::InvalidConfig("context_dim"))?;
    expect_lengths([
        (contexts.len(), n.saturating_mul(ds)),
        (params.len(), n.saturating_mul(dp)),
        (weights.len(), dp.saturating_mul(p)),
    ])?;
    expect_finite(&[contexts, params, rewards])?;
    if !(config.epsilon.is_finite() && config.epsilon > 0.0) {
        return Err(Error::InvalidConfig("epsilon"));
    }
    if !(config.min_eta.is_finite() && config.min_eta > 0.0) {
        return Err(Error::InvalidConfig("min_eta"));
    }
    Ok(())
}

/// Step 1 of the module doc: minimises the dual g(η, ν) over η ≥ min_eta,
/// ν free, from all ones; the minimiser is left in `x`.
fn solve_dual(
    samples: &Samples<'_>,
    config: &CrepsConfig,
    lbfgs_work: &mut [f64],
    x: &mut [f64],
    lower: &mut [f64],
    upper: &mut [f64],
) -> Result<LbfgsReport, Error> {
    let Samples {
        contexts,
        rewards,
        context_dim: ds,
        ..
    } = *samples;
    x.fill(1.0);
    lower.fill(f64::NEG_INFINITY);
    upper.fill(f64::INFINITY);
    if let Some(eta_lower) = lower.first_mut() {
        *eta_lower = config.min_eta;
    }
    let epsilon = config.epsilon;
    lbfgs::minimise(
        &mut lbfgs::Joint(|x: &[f64], g: &mut [f64]| dual(x, contexts, rewards, ds, epsilon, g)),
        x,
        lower,
        upper,
        &config.lbfgs,
        lbfgs_work,
    )
}

/// How far the sample weights are from uniform.
struct Spread {
    /// KL(p ‖ uniform) = Σ p_i log(N p_i).
    kl: f64,
    /// Σ p_i².
    square_sum: f64,
}

/// Step 2 of the module doc: p_i = exp(a_i − max a) / Σ_j exp(a_j − max a)
/// at (η, ν) = x, written to `sample_weights`.
fn normalised_weights(samples: &Samples<'_>, x: &[f64], sample_weights: &mut [f64]) -> Spread {
    let Samples {
        contexts,
        rewards,
        context_dim: ds,
        ..
    } = *samples;
    let Some((&eta, nu)) = x.split_first() else {
        return Spread {
            kl: f64::NAN,
            square_sum: f64::NAN,
        };
    };
    let a_max = max_exponent(x, contexts, rewards, ds);
    let mut sum = 0.0;
    for (i, (w, r)) in sample_weights.iter_mut().zip(rewards).enumerate() {
        let a = (r - baseline(nu, row(contexts, i, ds, ds))) / eta;
        *w = libm::exp(a - a_max);
        sum += *w;
    }
    let n = rewards.len() as f64;
    let mut kl = 0.0;
    let mut square_sum = 0.0;
    for w in sample_weights.iter_mut() {
        *w /= sum;
        if *w > 0.0 {
            kl += *w * libm::log(n * *w);
        }
        square_sum += *w * *w;
    }
    Spread { kl, square_sum }
}

/// Step 3's normal equations: M = Σ p_i φ_i φ_iᵀ (p × p) in `normal` and
/// B = Σ p_i φ_i θ_iᵀ (p × dp) in `cross`, with φ_i = (1, s_i).
fn normal_equations(
    samples: &Samples<'_>,
    sample_weights: &[f64],
    normal: &mut [f64],
    cross: &mut [f64],
) {
    let Samples {
        contexts,
        params,
        context_dim: ds,
        param_dim: dp,
        ..
    } = *samples;
    let p = ds.saturating_add(1);
    normal.fill(0.0);
    cross.fill(0.0);
    for (i, &w) in sample_weights.iter().enumerate() {
        let s = row(contexts, i, ds, ds);
        let theta = row(params, i, dp, dp);
        let phi = || core::iter::once(&1.0).chain(s);
        let rows = rows_mut(normal, p).zip(rows_mut(cross, dp));
        for ((normal_k, cross_k), phi_k) in rows.zip(phi()) {
            let wk = w * phi_k;
            for (m, phi_l) in normal_k.iter_mut().zip(phi()) {
                *m += wk * phi_l;
            }
            for (c, t) in cross_k.iter_mut().zip(theta) {
                *c += wk * t;
            }
        }
    }
}

/// Step 3's solve: W = (M⁺ B)ᵀ with M = V Λ Vᵀ by Jacobi (M is overwritten
/// by Λ, V goes to `vectors`) and eigenvalues at most p ε_mach λ_max
/// counted as zero; W (dp × p) overwrites `cross`, `solution` holds
/// Λ⁺ Vᵀ B. p ≥ 1, dp ≥ 1.
fn pseudo_inverse_solve(
    p: usize,
    dp: usize,
    normal: &mut [f64],
    vectors: &mut [f64],
    cross: &mut [f64],
    solution: &mut [f64],
) {
    symmetric_eigen(normal, vectors, p);
    let diagonal = || strided(normal, 0, p.saturating_add(1));
    let largest = diagonal().fold(0.0f64, |m, &v| m.max(v));
    let cutoff = p as f64 * f64::EPSILON * largest;
    // solution = Λ⁺ Vᵀ B (p × dp), then W_jk = Σ_l V_kl solution_lj.
    for (l, (&lambda, solution_l)) in diagonal().zip(rows_mut(solution, dp)).enumerate() {
        let inverse = if lambda > cutoff { 1.0 / lambda } else { 0.0 };
        for (j, out) in solution_l.iter_mut().enumerate() {
            let proj: f64 = column(vectors, l, p)
                .zip(column(cross, j, dp))
                .map(|(v, b)| v * b)
                .sum();
            *out = inverse * proj;
        }
    }
    for (j, w_j) in rows_mut(cross, p).enumerate() {
        for (out, v_k) in w_j.iter_mut().zip(rows(vectors, p)) {
            *out = v_k
                .iter()
                .zip(column(solution, j, dp))
                .map(|(v, s)| v * s)
                .sum();
        }
    }
}

/// The policy's parameters θ = clip(W φ(s), lower, upper) for context `s`
/// (length ds), W as written by [`fit`] (dp × (1 + ds), dp = `params.len()`).
///
/// Errors, with `params` untouched: lengths that do not match, non-finite
/// W, context or bounds, lower > upper (`InvalidConfig("bounds")`), or a
/// NaN product (`NumericalFailure`, from W φ(s) = ∞ − ∞).
pub fn evaluate(
    weights: &[f64],
    context: &[f64],
    lower: &[f64],
    upper: &[f64],
    params: &mut [f64],
) -> Result<(), Error> {
    let dp = params.len();
    let p = context.len() + 1;
    expect_lengths([
        (weights.len(), dp.saturating_mul(p)),
        (lower.len(), dp),
        (upper.len(), dp),
    ])?;
    expect_finite(&[weights, context, lower, upper])?;
    if lower.iter().zip(upper).any(|(l, u)| l > u) {
        return Err(Error::InvalidConfig("bounds"));
    }
    let theta = |j: usize| baseline(row(weights, j, p, p), context);
    if (0..dp).any(|j| theta(j).is_nan()) {
        return Err(Error::NumericalFailure);
    }
    for (j, (out, (&lo, &hi))) in params.iter_mut().zip(lower.iter().zip(upper)).enumerate() {
        *out = clamp(theta(j), lo, hi);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::random::Rng;
    use std::vec;
    use std::vec::Vec;

    /// The true affine optimum θ*(s) = W* φ(s) of the synthetic reward.
    const W_STAR: [f64; 6] = [0.3, 0.5, -0.2, -0.4, 0.1, 0.6];
    const DS: usize = 2;
    const DP: usize = 2;

    fn optimum(s: &[f64]) -> [f64; DP] {
        [baseline(&W_STAR[..3], s), baseline(&W_STAR[3..], s)]
    }

    /// R = −‖θ − θ*(s)‖², s uniform in [−1, 1]², θ uniform in [−3, 3]².
    fn quadratic_samples(n: usize, seed: u64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let mut rng = Rng::new(seed, 0);
        let (mut s, mut t, mut r) = (Vec::new(), Vec::new(), Vec::new());
        for _ in 0..n {
            let c = [rng.uniform_in(-1.0, 1.0), rng.uniform_in(-1.0, 1.0)];
            let th = [rng.uniform_in(-3.0, 3.0), rng.uniform_in(-3.0, 3.0)];
            let o = optimum(&c);
            r.push(-(th[0] - o[0]).powi(2) - (th[1] - o[1]).powi(2));
            s.extend(c);
            t.extend(th);
        }
        (s, t, r)
    }

    fn fit_vec(
        s: &[f64],
        t: &[f64],
        r: &[f64],
        config: &CrepsConfig,
    ) -> (Vec<f64>, CrepsReport, Vec<f64>) {
        let mut work = vec![0.0; config.required_len(r.len(), DS, DP)];
        let mut w = vec![0.0; DP * (DS + 1)];
        let report = fit(&trials(s, t, r), config, &mut work, &mut w).unwrap();
        (w, report, work)
    }

    /// The dual straight from its definition, without the max shift.
    fn naive_dual(x: &[f64], s: &[f64], r: &[f64], epsilon: f64) -> f64 {
        let n = r.len() as f64;
        let mut phi_bar_nu = 0.0;
        let mut mean_exp = 0.0;
        for (i, ri) in r.iter().enumerate() {
            let v = x[1] + x[2] * s[2 * i] + x[3] * s[2 * i + 1];
            phi_bar_nu += v / n;
            mean_exp += libm::exp((ri - v) / x[0]) / n;
        }
        x[0] * epsilon + phi_bar_nu + x[0] * libm::log(mean_exp)
    }

    #[test]
    fn dual_matches_its_definition_to_1e_12_relative() {
        let (s, _, r) = quadratic_samples(50, 1);
        let mut g = [0.0; 4];
        for x in [
            [1.0, 1.0, 1.0, 1.0],
            [0.3, -2.0, 0.5, 0.1],
            [7.0, 0.2, -1.5, 3.0],
        ] {
            let got = dual(&x, &s, &r, DS, 1.0, &mut g);
            let want = naive_dual(&x, &s, &r, 1.0);
            assert!(
                (got - want).abs() <= 1e-12 * want.abs().max(1.0),
                "{got} vs {want}"
            );
        }
    }

    #[test]
    fn dual_gradient_matches_central_differences() {
        let (s, _, r) = quadratic_samples(40, 2);
        let mut rng = Rng::new(3, 0);
        for eta in [0.05, 0.4, 1.0, 6.0] {
            let x = [
                eta,
                rng.uniform_in(-2.0, 2.0),
                rng.uniform_in(-2.0, 2.0),
                rng.uniform_in(-2.0, 2.0),
            ];
            let mut g = [0.0; 4];
            dual(&x, &s, &r, DS, 0.7, &mut g);
            for k in 0..4 {
                // Step 1e-6 relative: truncation O(h²) and rounding O(ε/h) both near 1e-9.
                let h = 1e-6 * x[k].abs().max(1.0);
                let (mut xp, mut xm) = (x, x);
                xp[k] += h;
                xm[k] -= h;
                let mut scratch = [0.0; 4];
                let fd = (dual(&xp, &s, &r, DS, 0.7, &mut scratch)
                    - dual(&xm, &s, &r, DS, 0.7, &mut scratch))
                    / (2.0 * h);
                assert!(
                    (fd - g[k]).abs() <= 1e-6 * (1.0 + g[k].abs()),
                    "η={eta} k={k}: {fd} vs {}",
                    g[k]
                );
            }
            // The constant feature is a flat direction of the dual.
            assert!(g[1].abs() < 1e-14);
        }
    }

    #[test]
    fn dual_stays_finite_where_the_naive_exponentials_overflow_or_underflow() {
        let (s, _, r) = quadratic_samples(30, 4);
        // A baseline ν away from 0, so that the shift of the exponents
        // depends on it as well as on the rewards.
        let x = [1e-3, 0.5, 2.0, -1.5];
        for scale in [1e4, -1e4] {
            let r: Vec<f64> = r.iter().map(|v| v * scale).collect();
            assert!(!naive_dual(&x, &s, &r, 1.0).is_finite());
            let mut g = [0.0; 4];
            let v = dual(&x, &s, &r, DS, 1.0, &mut g);
            assert!(
                v.is_finite() && g.iter().all(|g| g.is_finite()),
                "{v} {g:?}"
            );
        }
    }

    #[test]
    fn fit_meets_the_kl_bound_and_matches_the_feature_means() {
        // At an interior minimum ∂g/∂η = ε − KL and ∂g/∂ν = φ̄ − Σ p φ, so
        // both conditions hold to the L-BFGS gradient tolerance 1e-6.
        let (s, t, r) = quadratic_samples(300, 5);
        for epsilon in [0.5, 1.0, 2.0] {
            let config = CrepsConfig {
                epsilon,
                ..CrepsConfig::default()
            };
            let (_, report, work) = fit_vec(&s, &t, &r, &config);
            assert!(report.optimiser.converged && report.eta > config.min_eta);
            assert!((report.kl_divergence - epsilon).abs() < 1e-5, "{report:?}");
            let weights = sample_weights(&work, &config, r.len());
            for k in 0..DS {
                let weighted: f64 = weights
                    .iter()
                    .enumerate()
                    .map(|(i, p)| p * s[i * DS + k])
                    .sum();
                let mean: f64 = (0..r.len()).map(|i| s[i * DS + k]).sum::<f64>() / r.len() as f64;
                assert!((weighted - mean).abs() < 1e-5);
            }
            let ess = 1.0 / weights.iter().map(|p| p * p).sum::<f64>();
            assert!((ess - report.effective_samples).abs() < 1e-9 * ess);
        }
    }

    #[test]
    fn a_sample_whose_weight_underflows_to_zero_adds_nothing_to_the_kl() {
        // exp((R − νᵀφ) / η) of a reward 10⁶ below the rest is exactly 0:
        // its term of the KL is 0 · log 0 = 0, not NaN.
        let (s, t, mut r) = quadratic_samples(300, 5);
        r[0] -= 1e6;
        let config = CrepsConfig::default();
        let (_, report, _) = fit_vec(&s, &t, &r, &config);
        assert!(
            (report.kl_divergence - config.epsilon).abs() < 1e-5,
            "{report:?}"
        );
    }

    /// The normalised sample weights of the last fit, from (η, ν) in the
    /// workspace, by the definition d_i ∝ exp((R_i − νᵀ φ_i) / η).
    fn sample_weights(work: &[f64], config: &CrepsConfig, n: usize) -> Vec<f64> {
        let (s, _, r) = quadratic_samples(n, 5);
        let off = config.lbfgs.required_len(DS + 2);
        let x = &work[off..off + DS + 2];
        let raw: Vec<f64> = (0..n)
            .map(|i| libm::exp((r[i] - x[1] - x[2] * s[2 * i] - x[3] * s[2 * i + 1]) / x[0]))
            .collect();
        let sum: f64 = raw.iter().sum();
        raw.iter().map(|v| v / sum).collect()
    }

    /// Solves A X = B (A n × n, B n × m) by Gaussian elimination with partial pivoting.
    fn solve(mut a: Vec<f64>, mut b: Vec<f64>, n: usize, m: usize) -> Vec<f64> {
        for c in 0..n {
            let piv = (c..n)
                .max_by(|&i, &j| a[i * n + c].abs().total_cmp(&a[j * n + c].abs()))
                .unwrap();
            for k in 0..n {
                a.swap(c * n + k, piv * n + k);
            }
            for k in 0..m {
                b.swap(c * m + k, piv * m + k);
            }
            for i in c + 1..n {
                let f = a[i * n + c] / a[c * n + c];
                for k in 0..n {
                    a[i * n + k] -= f * a[c * n + k];
                }
                for k in 0..m {
                    b[i * m + k] -= f * b[c * m + k];
                }
            }
        }
        for c in (0..n).rev() {
            for k in 0..m {
                let mut v = b[c * m + k];
                for j in c + 1..n {
                    v -= a[c * n + j] * b[j * m + k];
                }
                b[c * m + k] = v / a[c * n + c];
            }
        }
        b
    }

    #[test]
    fn weights_equal_a_direct_solve_of_the_weighted_normal_equations() {
        let (s, t, r) = quadratic_samples(300, 5);
        let config = CrepsConfig::default();
        let (w, _, work) = fit_vec(&s, &t, &r, &config);
        let p = sample_weights(&work, &config, r.len());
        let phi = |i: usize| [1.0, s[2 * i], s[2 * i + 1]];
        let (mut m, mut b) = (vec![0.0; 9], vec![0.0; 6]);
        for i in 0..r.len() {
            for k in 0..3 {
                for l in 0..3 {
                    m[k * 3 + l] += p[i] * phi(i)[k] * phi(i)[l];
                }
                for j in 0..2 {
                    b[k * 2 + j] += p[i] * phi(i)[k] * t[2 * i + j];
                }
            }
        }
        let x = solve(m, b, 3, 2);
        for j in 0..2 {
            for k in 0..3 {
                assert!((w[j * 3 + k] - x[k * 2 + j]).abs() < 1e-9, "{w:?} vs {x:?}");
            }
        }
    }

    #[test]
    fn recovers_the_affine_optimum_exactly_from_mirrored_samples() {
        // θ*(s) ± δ pairs have equal rewards, so any weighting has weighted
        // mean θ*(s) per context and least squares returns W* to rounding.
        let mut rng = Rng::new(6, 0);
        let (mut s, mut t, mut r) = (Vec::new(), Vec::new(), Vec::new());
        for _ in 0..40 {
            let c = [rng.uniform_in(-1.0, 1.0), rng.uniform_in(-1.0, 1.0)];
            let o = optimum(&c);
            let delta = [rng.uniform_in(-1.0, 1.0), rng.uniform_in(-1.0, 1.0)];
            for sign in [1.0, -1.0] {
                s.extend(c);
                t.extend([o[0] + sign * delta[0], o[1] + sign * delta[1]]);
                r.push(-(delta[0] * delta[0] + delta[1] * delta[1]));
            }
        }
        let (w, _, _) = fit_vec(&s, &t, &r, &CrepsConfig::default());
        for (a, b) in w.iter().zip(W_STAR) {
            assert!((a - b).abs() < 1e-9, "{w:?}");
        }
    }

    #[test]
    fn recovers_the_affine_optimum_from_uniform_samples_within_0_06() {
        // 20000 samples leave about 5000 effective ones: Monte Carlo error
        // about 0.015 per entry, and the θ box cutting the weighting's tails
        // shrinks W by about 0.015 (seen at 200000 samples); 0.06 covers both.
        for seed in 0..5 {
            let (s, t, r) = quadratic_samples(20_000, seed);
            let (w, report, _) = fit_vec(&s, &t, &r, &CrepsConfig::default());
            for (a, b) in w.iter().zip(W_STAR) {
                assert!((a - b).abs() < 0.06, "seed {seed}: {w:?} {report:?}");
            }
        }
    }

    #[test]
    fn affine_reward_offsets_in_the_context_do_not_change_the_policy() {
        // ν absorbs c₀ + cᵀ s, so the weights and W stay the same.
        let (s, t, r) = quadratic_samples(300, 8);
        let shifted: Vec<f64> = r
            .iter()
            .enumerate()
            .map(|(i, v)| v + 2.0 - 3.0 * s[2 * i] + 1.5 * s[2 * i + 1])
            .collect();
        // A large constant as well: the exponents (R − νᵀφ) / η are then
        // far from 0, and only their shift by the largest keeps the weights
        // finite.
        let far: Vec<f64> = r.iter().map(|v| v + 1e4).collect();
        let config = CrepsConfig::default();
        let (a, _, _) = fit_vec(&s, &t, &r, &config);
        for rewards in [&shifted, &far] {
            let (b, _, _) = fit_vec(&s, &t, rewards, &config);
            for (x, y) in a.iter().zip(&b) {
                assert!((x - y).abs() < 1e-4, "{a:?} vs {b:?}");
            }
        }
    }

    /// Σ d_i θ_i / Σ d_i with d_i = exp((R_i − baseline) / η), for a
    /// baseline that is the same for every sample (one context or none).
    fn weighted_mean_params(r: &[f64], baseline: f64, eta: f64, t: &[f64]) -> [f64; DP] {
        let raw: Vec<f64> = r.iter().map(|v| libm::exp((v - baseline) / eta)).collect();
        let sum: f64 = raw.iter().sum();
        let mean = |j: usize| {
            raw.iter()
                .enumerate()
                .map(|(i, d)| d * t[2 * i + j])
                .sum::<f64>()
                / sum
        };
        [mean(0), mean(1)]
    }

    #[test]
    fn equal_contexts_give_the_minimum_norm_weighted_mean_policy() {
        // Φᵀ D Φ has rank 1; the pseudo-inverse returns W_j = m_j φ(s₀)ᵀ / ‖φ(s₀)‖²,
        // m_j the weighted mean of θ_j.
        let (_, t, r) = quadratic_samples(100, 9);
        let s0 = [0.4, -0.7];
        let s: Vec<f64> = (0..r.len()).flat_map(|_| s0).collect();
        let config = CrepsConfig::default();
        let mut work = vec![0.0; config.required_len(r.len(), DS, DP)];
        let mut w = vec![0.0; 6];
        fit(&trials(&s, &t, &r), &config, &mut work, &mut w).unwrap();
        let off = config.lbfgs.required_len(DS + 2);
        let eta = work[off];
        let nu0 = work[off + 1] + work[off + 2] * s0[0] + work[off + 3] * s0[1];
        let phi = [1.0, s0[0], s0[1]];
        let norm2: f64 = phi.iter().map(|v| v * v).sum();
        for (j, mean) in weighted_mean_params(&r, nu0, eta, &t)
            .into_iter()
            .enumerate()
        {
            for k in 0..3 {
                assert!((w[j * 3 + k] - mean * phi[k] / norm2).abs() < 1e-9, "{w:?}");
            }
        }
    }

    #[test]
    fn required_len_is_the_dual_minimiser_then_the_weights_and_matrices() {
        let c = CrepsConfig::default();
        for (n, ds, dp) in [(1, 0, 1), (10, 2, 2), (500, 4, 8)] {
            let (p, dual) = (ds + 1, ds + 2);
            let want = c.lbfgs.required_len(dual) + 3 * dual + n + 2 * p * p + 2 * p * dp;
            assert_eq!(c.required_len(n, ds, dp), want);
        }
    }

    #[test]
    fn the_pseudo_inverse_solve_drops_a_null_direction() {
        // M = diag(2, 0) in the basis (1, 1)/√2, (1, −1)/√2 and B = M: the
        // minimum-norm solution of M X = B is the projector onto (1, 1).
        let (mut normal, mut vectors) = ([1.0, 1.0, 1.0, 1.0], [0.0; 4]);
        let (mut cross, mut solution) = ([1.0, 1.0, 1.0, 1.0], [0.0; 4]);
        pseudo_inverse_solve(2, 2, &mut normal, &mut vectors, &mut cross, &mut solution);
        for (w, want) in cross.iter().zip([0.5; 4]) {
            assert!((w - want).abs() < 1e-15, "{cross:?}");
        }
        // The cutoff is relative to the largest eigenvalue: at a scale of
        // 1e-20 the eigenvalue 2e-20 is kept and the projector the same.
        let (mut normal, mut cross) = ([1e-20; 4], [1e-20; 4]);
        pseudo_inverse_solve(2, 2, &mut normal, &mut vectors, &mut cross, &mut solution);
        for (w, want) in cross.iter().zip([0.5; 4]) {
            assert!((w - want).abs() < 1e-15, "{cross:?}");
        }
        // Every eigenvalue at the cutoff (here all 0) counts as zero.
        let (mut normal, mut cross) = ([0.0; 4], [0.0; 4]);
        pseudo_inverse_solve(2, 2, &mut normal, &mut vectors, &mut cross, &mut solution);
        assert_eq!(cross, [0.0; 4]);
    }

    #[test]
    fn without_context_the_policy_is_the_weighted_mean() {
        // ds = 0 is plain REPS: φ = (1), W = Σ p_i θ_i.
        let (_, t, r) = quadratic_samples(50, 11);
        let config = CrepsConfig::default();
        let mut work = vec![0.0; config.required_len(r.len(), 0, DP)];
        let mut w = vec![0.0; DP];
        let report = fit(
            &Samples::new(&[], &t, &r, 0, DP),
            &config,
            &mut work,
            &mut w,
        )
        .unwrap();
        let off = config.lbfgs.required_len(2);
        let (eta, nu) = (work[off], work[off + 1]);
        for (j, mean) in weighted_mean_params(&r, nu, eta, &t)
            .into_iter()
            .enumerate()
        {
            assert!((w[j] - mean).abs() < 1e-12, "{w:?}");
        }
        assert!((report.kl_divergence - 1.0).abs() < 1e-5);
    }

    /// The trials (s, t, r) of DS-entry contexts and DP-entry parameters.
    fn trials<'a>(s: &'a [f64], t: &'a [f64], r: &'a [f64]) -> Samples<'a> {
        Samples::new(s, t, r, DS, DP)
    }

    #[test]
    fn fit_rejects_bad_input_leaving_weights_and_work_untouched() {
        let (s, t, r) = quadratic_samples(10, 10);
        let c = CrepsConfig::default();
        let len = c.required_len(10, DS, DP);
        let mut nan_r = r.clone();
        nan_r[3] = f64::NAN;
        let mut inf_s = s.clone();
        inf_s[0] = f64::INFINITY;
        let ok = trials(&s, &t, &r);
        let mismatch = |expected, found| Error::DimensionMismatch { expected, found };
        let bad = |name| Error::InvalidConfig(name);
        let small = Error::BufferTooSmall {
            required: len,
            provided: len - 1,
        };
        let (eps_0, eps_inf, eta_neg, eta_0) = (
            CrepsConfig { epsilon: 0.0, ..c },
            CrepsConfig {
                epsilon: f64::INFINITY,
                ..c
            },
            CrepsConfig { min_eta: -1.0, ..c },
            CrepsConfig { min_eta: 0.0, ..c },
        );
        // (samples, config, work length, W length, error)
        let cases = [
            (trials(&[], &[], &[]), c, len, 6, Error::NoObservations),
            (Samples { param_dim: 0, ..ok }, c, len, 0, bad("param_dim")),
            (trials(&s[1..], &t, &r), c, len, 6, mismatch(20, 19)),
            (trials(&s, &t[1..], &r), c, len, 6, mismatch(20, 19)),
            (ok, c, len, 5, mismatch(6, 5)),
            (trials(&s, &t, &nan_r), c, len, 6, Error::NonFinite),
            (trials(&inf_s, &t, &r), c, len, 6, Error::NonFinite),
            (ok, eps_0, len, 6, bad("epsilon")),
            (ok, eps_inf, len, 6, bad("epsilon")),
            (ok, eta_neg, len, 6, bad("min_eta")),
            (ok, eta_0, len, 6, bad("min_eta")),
            (ok, c, len - 1, 6, small),
        ];
        for (i, (samples, config, work_len, w_len, want)) in cases.into_iter().enumerate() {
            let mut work = vec![7.0; work_len];
            let mut w = vec![3.0; w_len];
            let got = fit(&samples, &config, &mut work, &mut w);
            assert_eq!(got, Err(want), "case {i}");
            assert!(work.iter().all(|&v| v == 7.0), "case {i}: work written");
            assert!(w.iter().all(|&v| v == 3.0), "case {i}: W written");
        }
    }

    #[test]
    fn an_invalid_lbfgs_setting_is_refused_by_the_minimiser_leaving_weights_untouched() {
        let (s, t, r) = quadratic_samples(10, 10);
        let c = CrepsConfig::default();
        let bad = CrepsConfig {
            lbfgs: LbfgsConfig {
                gradient_tolerance: f64::NAN,
                ..c.lbfgs
            },
            ..c
        };
        let mut work = vec![7.0; c.required_len(10, DS, DP)];
        let mut w = vec![3.0; 6];
        let got = fit(&trials(&s, &t, &r), &bad, &mut work, &mut w);
        assert_eq!(got, Err(Error::InvalidConfig("gradient_tolerance")));
        assert!(w.iter().all(|&v| v == 3.0));
    }

    #[test]
    fn evaluate_applies_the_affine_map_and_clips_to_the_box() {
        let (lower, upper) = ([-0.5, -1.0], [0.5, 1.0]);
        let mut out = [0.0; 2];
        for s in [[0.0, 0.0], [0.9, -0.3], [-1.0, 1.0], [1.0, 1.0]] {
            evaluate(&W_STAR, &s, &lower, &upper, &mut out).unwrap();
            let o = optimum(&s);
            for j in 0..2 {
                assert_eq!(out[j], o[j].clamp(lower[j], upper[j]));
            }
        }
        // s = (1, 1): θ₀* = 0.6 lies above 0.5 and is clipped.
        assert_eq!(out[0], 0.5);
        // A box of zero width in one parameter is a box: θ₀ is its bound.
        evaluate(&W_STAR, &[0.0, 0.0], &[0.2, -1.0], &[0.2, 1.0], &mut out).unwrap();
        assert_eq!(out[0], 0.2);
    }

    #[test]
    fn evaluate_rejects_bad_input_leaving_params_untouched() {
        let ok = ([0.1, 0.2], [-1.0, -1.0], [1.0, 1.0]);
        let mut big = W_STAR;
        big[1] = f64::MAX;
        big[2] = f64::MAX;
        // (W, context, lower, upper, error)
        type Case<'a> = (&'a [f64], &'a [f64], &'a [f64], &'a [f64], Error);
        let cases: Vec<Case> = vec![
            (
                &W_STAR[..5],
                &ok.0,
                &ok.1,
                &ok.2,
                Error::DimensionMismatch {
                    expected: 6,
                    found: 5,
                },
            ),
            (
                &W_STAR,
                &ok.0[..1],
                &ok.1,
                &ok.2,
                Error::DimensionMismatch {
                    expected: 4,
                    found: 6,
                },
            ),
            (
                &W_STAR,
                &ok.0,
                &ok.1[..1],
                &ok.2,
                Error::DimensionMismatch {
                    expected: 2,
                    found: 1,
                },
            ),
            (&W_STAR, &[f64::NAN, 0.0], &ok.1, &ok.2, Error::NonFinite),
            (
                &W_STAR,
                &ok.0,
                &ok.1,
                &[1.0, f64::INFINITY],
                Error::NonFinite,
            ),
            (
                &W_STAR,
                &ok.0,
                &[2.0, -1.0],
                &ok.2,
                Error::InvalidConfig("bounds"),
            ),
            (&big, &[2.0, -2.0], &ok.1, &ok.2, Error::NumericalFailure),
        ];
        for (i, (w, s, lo, hi, want)) in cases.into_iter().enumerate() {
            let mut out = [9.0; 2];
            assert_eq!(evaluate(w, s, lo, hi, &mut out), Err(want), "case {i}");
            assert_eq!(out, [9.0; 2], "case {i}");
        }
    }
}
