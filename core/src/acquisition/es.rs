//! Entropy search for one context slice (Hennig & Schuler 2012; Metzen 2015,
//! §II–III; docs/algorithm.md §4), by Monte Carlo over representer points.
//!
//! Prepared once per selection and context (a "core"): the representers
//! r_1..r_N, their joint posterior mean m and covariance Σ = L Lᵀ, and the
//! base entropy H0 of p_max(i) = P[argmax_i f_i = i] estimated from the
//! samples f^(s) = m + L z^(s). The standard normals z^(s) (and ξ^(s) below)
//! are drawn once per selection and shared by every context, outcome and
//! query: common random numbers make ES a deterministic function of x_q.
//!
//! Value at a query x_q (which may lie in another context): with
//! k = cov(f_R, f(x_q)), v = σ²(x_q) + σ_n², a = L⁻¹k, the joint draw of the
//! noisy observation is y^(s) = μ_q + a·z^(s) + √(v − |a|²) ξ^(s), and by
//! Matheron's rule the representers conditioned on y = y_j are exactly
//! f^(s) + (k / v)(y_j − y^(s)) in distribution (mean shift k(y_j − μ_q)/v,
//! covariance Σ − k kᵀ/v: docs/algorithm.md §4.3). No refit and no new
//! factorisation: per context and query O(n·N + N²) for k and a,
//! O(S·N²/2) to regenerate the samples f^(s) = m + L z^(s) from the shared
//! normals (with many contexts they are not stored: memory; a single
//! context keeps them, and then it is O(S·N) to read them and form a·z),
//! and O(S·(N + N_y)) for the argmaxes of all outcomes (below); nothing per
//! outcome beyond the argmax.
//! Outcomes on the midpoint quantile grid y_j = μ_q + √v Φ⁻¹((2j − 1)/(2N_y))
//! (docs/algorithm.md §4.4; N_y = 10, Metzen 2015, §III);
//! ES(x_q) = H0 − (1/N_y) Σ_j H_j (docs/algorithm.md §4.5), in nats.
//!
//! Exact shortcuts in the argmax: with t = (y_j − y^(s))/√v the updated
//! values are f_i + β_i t, β = k/√v, lines in t, and the outcomes lie in
//! [t_1, t_N]. The upper envelope of lines has a non-decreasing slope, so a
//! line on top at both ends is on top at every outcome (the common case
//! once the update is small against the samples' spread). Otherwise a line
//! whose larger end value is below the best smaller end value can never be
//! on top; the envelope of the others (monotone-chain hull in slope order)
//! is walked along the ascending outcomes, O(N + N_y) instead of O(N·N_y).
//! Ties go to the lowest index in the end test and to the steeper line on
//! the envelope; only exact ties of rounded values can differ from a full
//! scan.

use super::linalg::{cholesky_with_jitter, dot, forward_solve};
use crate::MAX_DIM;
use crate::linalg::dots;
use crate::posterior::whiten_rows;
use crate::random::Rng;
use crate::special::inverse_normal_cdf;
use crate::{Error, Posterior};

/// Largest number of representers per context (stack arrays in the hot loop).
pub const MAX_REPRESENTERS: usize = 64;

/// Sizes of the entropy-search storage.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct EsSizes {
    /// Input dimension d = context + parameter dimensions.
    pub input_dim: usize,
    /// Largest number of observations of the posterior.
    pub capacity: usize,
    /// Representers N per context.
    pub n_representers: usize,
    /// Monte Carlo samples S.
    pub n_samples: usize,
    /// Outcomes N_y.
    pub n_outcomes: usize,
}

// Sizes saturate instead of overflowing: a saturated size exceeds every
// buffer, so it fails as a configuration error, never as a wrapped index.
impl EsSizes {
    /// f64 elements of one context's prepared core: representers (N × d),
    /// their posterior mean (N), the factor L of Σ (N × N) and H0.
    pub fn core_len(&self) -> usize {
        let n = self.n_representers;
        n.saturating_mul(self.input_dim.saturating_add(1).saturating_add(n))
            .saturating_add(1)
    }
    /// f64 elements of one context's whitened representers (N × capacity).
    pub fn whitened_len(&self) -> usize {
        self.n_representers.saturating_mul(self.capacity)
    }
    /// f64 elements of the base draws shared by all contexts.
    pub fn base_len(&self) -> usize {
        let s = self.n_samples;
        self.z_len()
            .saturating_add(s.saturating_mul(2))
            .saturating_add(1)
            .saturating_add(self.n_outcomes)
    }
    /// f64 elements of one context's kept samples f = m + L z (the layout
    /// of z: whole blocks of LANES samples).
    pub fn samples_len(&self) -> usize {
        self.z_len()
    }
    /// f64 elements of the base normals z: whole blocks of LANES samples.
    fn z_len(&self) -> usize {
        self.n_samples
            .div_ceil(LANES)
            .saturating_mul(LANES)
            .saturating_mul(self.n_representers)
    }
    /// f64 elements of scratch for preparing a core.
    pub fn prepare_work_len(&self) -> usize {
        self.n_representers.saturating_mul(self.n_representers)
    }
    /// f64 elements of scratch for one evaluation.
    pub fn eval_work_len(&self) -> usize {
        self.capacity
            .max(1)
            .saturating_add(self.n_representers.saturating_mul(2))
            .saturating_add(self.n_outcomes.saturating_mul(self.n_representers))
    }
}

/// Draws the shared base normals (z: N per sample, ξ: one per sample), the
/// table c ↦ c ln c for c = 0..S and the standardised outcome quantiles.
/// z is stored by blocks of LANES samples, each block N × LANES (entry
/// [k][lane]), so that a block's samples are computed side by side; the
/// lanes past the last sample hold zeros.
pub(crate) fn fill_base(sizes: &EsSizes, rng: &mut Rng, base: &mut [f64]) {
    let (s, n) = (sizes.n_samples, sizes.n_representers);
    let (z, rest) = base.split_at_mut(sizes.z_len());
    let (xi, rest) = rest.split_at_mut(s);
    let (clnc, q) = rest.split_at_mut(s + 1);
    for v in z.iter_mut() {
        *v = 0.0;
    }
    for sample in 0..s {
        let block = &mut z[(sample / LANES) * n * LANES..];
        for k in 0..n {
            block[k * LANES + sample % LANES] = rng.normal();
        }
    }
    for v in xi.iter_mut() {
        *v = rng.normal();
    }
    for (c, v) in clnc.iter_mut().enumerate() {
        let c = c as f64;
        *v = if c > 0.0 { c * libm::log(c) } else { 0.0 };
    }
    let ny = sizes.n_outcomes as f64;
    for (j, v) in q[..sizes.n_outcomes].iter_mut().enumerate() {
        *v = inverse_normal_cdf((2.0 * j as f64 + 1.0) / (2.0 * ny));
    }
}

struct Base<'b> {
    z: &'b [f64],
    xi: &'b [f64],
    clnc: &'b [f64],
    q: &'b [f64],
}

fn split_base<'b>(sizes: &EsSizes, base: &'b [f64]) -> Base<'b> {
    let s = sizes.n_samples;
    let (z, rest) = base.split_at(sizes.z_len());
    let (xi, rest) = rest.split_at(s);
    let (clnc, q) = rest.split_at(s + 1);
    Base {
        z,
        xi,
        clnc,
        q: &q[..sizes.n_outcomes],
    }
}

/// Entropy (nats) of the frequencies counts/S: ln S − (1/S) Σ c ln c.
fn entropy(counts: &[f64], clnc: &[f64], s: usize) -> f64 {
    let sum: f64 = counts
        .iter()
        .map(|&c| clnc.get(c as usize).copied().unwrap_or(0.0))
        .sum();
    libm::log(s as f64) - sum / s as f64
}

/// The parts of a core: representers (N × d), mean (N), the factor L of Σ
/// (N × N row-major), H0.
pub(crate) struct Core<'s> {
    pub reps: &'s mut [f64],
    pub mean: &'s mut [f64],
    pub chol: &'s mut [f64],
    pub h0: &'s mut f64,
}

pub(crate) fn split_core<'s>(sizes: &EsSizes, core: &'s mut [f64]) -> Core<'s> {
    let n = sizes.n_representers;
    let (reps, rest) = core.split_at_mut(n * sizes.input_dim);
    let (mean, rest) = rest.split_at_mut(n);
    let (chol, rest) = rest.split_at_mut(n * n);
    Core {
        reps,
        mean,
        chol,
        h0: &mut rest[0],
    }
}

/// Writes the representers' whitened cross-covariances w(r_i) (rows of
/// `wr`, stride `capacity`) and posterior means. A pure function of the
/// representers and the posterior, so recomputing it reproduces the bits.
pub(crate) fn whiten_representers<P: Posterior>(
    posterior: &P,
    sizes: &EsSizes,
    core: &mut [f64],
    wr: &mut [f64],
) -> Result<(), Error> {
    let core = split_core(sizes, core);
    whiten_rows(
        posterior,
        core.reps,
        sizes.input_dim,
        wr,
        sizes.capacity,
        core.mean,
    )?;
    finite_means(core.mean)
}

fn finite_means(mean: &[f64]) -> Result<(), Error> {
    if mean.iter().any(|v| !v.is_finite()) {
        return Err(Error::NumericalFailure);
    }
    Ok(())
}

/// Completes a core whose representers are whitened: the joint posterior
/// covariance Σ = K_RR − W_Rᵀ W_R, its factor and the base entropy H0.
/// With `keep` of `samples_len()` elements the samples f = m + L z are
/// written there for [`value`] (an empty `keep` keeps nothing).
pub(crate) fn prepare_core<P: Posterior>(
    posterior: &P,
    sizes: &EsSizes,
    base: &[f64],
    core: &mut [f64],
    wr: &[f64],
    work: &mut [f64],
    keep: &mut [f64],
) -> Result<(), Error> {
    let (d, n, cap) = (sizes.input_dim, sizes.n_representers, sizes.capacity);
    let nobs = posterior.len();
    let core = split_core(sizes, core);
    let sigma = &mut work[..n * n];
    for i in 0..n {
        for j in 0..=i {
            let c = posterior.prior_covariance(
                &core.reps[i * d..(i + 1) * d],
                &core.reps[j * d..(j + 1) * d],
            ) - dot(&wr[i * cap..i * cap + nobs], &wr[j * cap..j * cap + nobs]);
            sigma[i * n + j] = c;
            sigma[j * n + i] = c;
        }
    }
    if sigma.iter().any(|v| !v.is_finite()) {
        return Err(Error::NumericalFailure);
    }
    cholesky_with_jitter(sigma, core.chol, n)?;
    let b = split_base(sizes, base);
    let mut counts = [0.0; MAX_REPRESENTERS];
    let mut fb = [[0.0; LANES]; MAX_REPRESENTERS];
    let mut az = [0.0; LANES];
    let zero = [0.0; MAX_REPRESENTERS];
    let mut kept = keep.chunks_exact_mut(LANES * n);
    for (zb, xb) in b.z.chunks_exact(LANES * n).zip(b.xi.chunks(LANES)) {
        sample_block(core.mean, core.chol, &zero[..n], zb, &mut fb, &mut az);
        if let Some(out) = kept.next() {
            for (o, fi) in out.chunks_exact_mut(LANES).zip(&fb[..n]) {
                o.copy_from_slice(fi);
            }
        }
        for lane in 0..xb.len() {
            let mut best = 0;
            let mut top = f64::NEG_INFINITY;
            for (i, fi) in fb[..n].iter().enumerate() {
                if fi[lane] > top {
                    top = fi[lane];
                    best = i;
                }
            }
            counts[best] += 1.0;
        }
    }
    *core.h0 = entropy(&counts[..n], b.clnc, sizes.n_samples);
    Ok(())
}

/// Samples processed together: lane b of `f[i]` belongs to sample b of a
/// block, so the inner loops run over lanes and vectorise.
const LANES: usize = 8;

/// For the LANES samples of one block of base normals (`zb`, N × LANES):
/// f = m + L z (L row-major) and a·z. Each f_i sums m_i, L_i0 z_0,
/// L_i1 z_1, … in that order whatever the caller, so the base entropy and
/// every outcome see the same sample values.
#[inline]
fn sample_block(
    mean: &[f64],
    l: &[f64],
    a: &[f64],
    zb: &[f64],
    f: &mut [[f64; LANES]; MAX_REPRESENTERS],
    az: &mut [f64; LANES],
) {
    let n = mean.len();
    for (i, fi) in f[..n].iter_mut().enumerate() {
        let mut acc = [mean[i]; LANES];
        for (lik, zk) in l[i * n..=i * n + i].iter().zip(zb.chunks_exact(LANES)) {
            for lane in 0..LANES {
                acc[lane] += lik * zk[lane];
            }
        }
        *fi = acc;
    }
    *az = project(a, zb);
}

/// a·z for the LANES samples of one block of base normals.
#[inline]
fn project(a: &[f64], zb: &[f64]) -> [f64; LANES] {
    let mut acc = [0.0; LANES];
    for (ak, zk) in a.iter().zip(zb.chunks_exact(LANES)) {
        for lane in 0..LANES {
            acc[lane] += ak * zk[lane];
        }
    }
    acc
}

/// The query's whitened cross-covariance and latent variance, computed once
/// and shared by the contexts (ES does not depend on the query's mean).
pub(crate) struct Query<'q> {
    pub x: &'q [f64],
    pub w: &'q [f64],
    pub var: f64,
}

/// ES(x_q) = H0 − mean_j H_j for a prepared core and its whitened
/// representers (formulas in the module documentation). `work` holds
/// `eval_work_len() − capacity` elements. `kept` holds the samples that
/// [`prepare_core`] kept, or is empty: then they are regenerated
/// (S·N²/2 multiply-adds), with the same bits.
#[allow(clippy::too_many_arguments)]
pub(crate) fn value<P: Posterior>(
    posterior: &P,
    sizes: &EsSizes,
    base: &[f64],
    core: &[f64],
    wr: &[f64],
    kept: &[f64],
    query: &Query<'_>,
    work: &mut [f64],
) -> f64 {
    let (d, n, cap, ny) = (
        sizes.input_dim,
        sizes.n_representers,
        sizes.capacity,
        sizes.n_outcomes,
    );
    let nobs = posterior.len();
    let (reps, rest) = core.split_at(n * d);
    let (mean, rest) = rest.split_at(n);
    let (chol, rest) = rest.split_at(n * n);
    let h0 = rest[0];
    let b = split_base(sizes, base);

    let (a, rest) = work.split_at_mut(n);
    let (beta, rest) = rest.split_at_mut(n);
    let counts = &mut rest[..ny * n];
    let v = query.var + posterior.noise_variance();
    // k = cov(f_R, f(x_q)) = k(r_i, x_q) − w(r_i)·w(x_q), four at a time
    // from normalised inputs (the same bits as one by one).
    let uq = posterior.normalise(query.x);
    let wq = &query.w[..nobs];
    let rep = |i: usize| posterior.normalise(&reps[i * d..(i + 1) * d]);
    let w = |i: usize| &wr[i * cap..i * cap + nobs];
    for q in 0..n / 4 {
        let ur: [[f64; MAX_DIM]; 4] = core::array::from_fn(|k| rep(4 * q + k));
        let kk = posterior.prior_covariance_normalised4(
            &uq[..d],
            [&ur[0][..d], &ur[1][..d], &ur[2][..d], &ur[3][..d]],
        );
        let ww = dots(wq, [w(4 * q), w(4 * q + 1), w(4 * q + 2), w(4 * q + 3)]);
        for k in 0..4 {
            a[4 * q + k] = kk[k] - ww[k];
            beta[4 * q + k] = kk[k] - ww[k];
        }
    }
    for i in 4 * (n / 4)..n {
        let k = posterior.prior_covariance_normalised(&uq[..d], &rep(i)[..d]) - dot(wq, w(i));
        a[i] = k;
        beta[i] = k;
    }
    forward_solve(chol, n, a);
    let sv = libm::sqrt(v);
    let c = libm::sqrt((v - dot(a, a)).max(0.0));
    for bi in beta.iter_mut() {
        *bi /= sv;
    }
    let (q_lo, q_hi) = (b.q[0], b.q[ny - 1]);
    for cnt in counts.iter_mut() {
        *cnt = 0.0;
    }
    // Lines by ascending slope (ties by index), for the envelopes below.
    let mut order = [0usize; MAX_REPRESENTERS];
    for (i, o) in order[..n].iter_mut().enumerate() {
        *o = i;
    }
    for i in 1..n {
        let mut j = i;
        // Bound: j ≤ i < N ≤ MAX_REPRESENTERS and falls by one per step.
        while j > 0 && beta[order[j - 1]] > beta[order[j]] {
            order.swap(j - 1, j);
            j -= 1;
        }
    }

    let inv_sv = 1.0 / sv;
    let mut fb = [[0.0; LANES]; MAX_REPRESENTERS];
    let mut az = [0.0; LANES];
    let mut lo = [0.0; MAX_REPRESENTERS];
    let mut hi = [0.0; MAX_REPRESENTERS];
    // Samples whose argmax is the same line for every outcome.
    let mut whole = [0.0; MAX_REPRESENTERS];
    let mut kept = kept.chunks_exact(LANES * n);
    for (zb, xb) in b.z.chunks_exact(LANES * n).zip(b.xi.chunks(LANES)) {
        if let Some(fk) = kept.next() {
            for (fi, k) in fb[..n].iter_mut().zip(fk.chunks_exact(LANES)) {
                fi.copy_from_slice(k);
            }
            az = project(a, zb);
        } else {
            sample_block(mean, chol, a, zb, &mut fb, &mut az);
        }
        // Standardised deviation of each sample's observation from μ_q.
        let mut e = [0.0; LANES];
        for (lane, &xi) in xb.iter().enumerate() {
            e[lane] = (az[lane] + c * xi) * inv_sv;
        }
        // Lines on top at both ends of the outcome range, all lanes at once
        // (branch-free, so the loop vectorises); indices kept as f64.
        let mut top = [[f64::NEG_INFINITY; LANES]; 2];
        let mut arg = [[0.0; LANES]; 2];
        for (i, (fi, &bi)) in fb[..n].iter().zip(beta.iter()).enumerate() {
            for end in 0..2 {
                let q = if end == 0 { q_lo } else { q_hi };
                for lane in 0..LANES {
                    let v = fi[lane] + bi * (q - e[lane]);
                    let up = v > top[end][lane];
                    top[end][lane] = if up { v } else { top[end][lane] };
                    arg[end][lane] = if up { i as f64 } else { arg[end][lane] };
                }
            }
        }
        for lane in 0..xb.len() {
            let (i_lo, i_hi) = (arg[0][lane] as usize, arg[1][lane] as usize);
            if i_lo == i_hi {
                // The upper envelope's slope never decreases, so one line
                // on top at both ends is on top throughout.
                whole[i_lo] += 1.0;
                continue;
            }
            let (t_lo, t_hi) = (q_lo - e[lane], q_hi - e[lane]);
            let mut bound = f64::NEG_INFINITY;
            for i in 0..n {
                let fi = fb[i][lane];
                let (l, h) = (fi + beta[i] * t_lo, fi + beta[i] * t_hi);
                lo[i] = l;
                hi[i] = h;
                let low = if l < h { l } else { h };
                bound = if low > bound { low } else { bound };
            }
            // Upper envelope of the candidate lines, in slope order (the
            // monotone-chain convex hull of (β_i, f_i)): a line leaves when
            // the next one overtakes its predecessor no later than it does.
            let mut hull = [0usize; MAX_REPRESENTERS];
            let mut h = 0;
            for &i in &order[..n] {
                let high = if lo[i] > hi[i] { lo[i] } else { hi[i] };
                if high < bound {
                    continue;
                }
                let (fi, bi) = (fb[i][lane], beta[i]);
                if h > 0 && beta[hull[h - 1]] == bi {
                    // Equal slopes: the higher line (the earlier on a tie) wins.
                    if fi > fb[hull[h - 1]][lane] {
                        h -= 1;
                    } else {
                        continue;
                    }
                }
                // Bound: each step pops a line, and at most N were pushed.
                while h >= 2 {
                    let (a, b) = (hull[h - 2], hull[h - 1]);
                    let (fa, ba, fb_, bb) = (fb[a][lane], beta[a], fb[b][lane], beta[b]);
                    // i overtakes a at or before b does (slopes ascend).
                    if (fa - fi) * (bb - ba) <= (fa - fb_) * (bi - ba) {
                        h -= 1;
                    } else {
                        break;
                    }
                }
                hull[h & (MAX_REPRESENTERS - 1)] = i;
                h += 1;
            }
            // Walk the outcomes, which ascend in t, along the envelope.
            let mut at = 0;
            for (j, &qj) in b.q.iter().enumerate() {
                let t = qj - e[lane];
                // Bound: `at` only rises, below h ≤ N over all outcomes.
                while at + 1 < h {
                    let (cur, next) = (hull[at], hull[at + 1]);
                    if fb[next][lane] + beta[next] * t >= fb[cur][lane] + beta[cur] * t {
                        at += 1;
                    } else {
                        break;
                    }
                }
                counts[j * n + hull[at]] += 1.0;
            }
        }
    }
    for j in 0..ny {
        for (cnt, w) in counts[j * n..(j + 1) * n].iter_mut().zip(&whole[..n]) {
            *cnt += w;
        }
    }
    let mut h = 0.0;
    for j in 0..ny {
        h += entropy(&counts[j * n..(j + 1) * n], b.clnc, sizes.n_samples);
    }
    h0 - h / ny as f64
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::acquisition::testgp::{DenseGp, argmax_entropy, dense_cholesky, lower_solve};
    use crate::acquisition::ucb::mean_variance;
    use std::vec::Vec;

    fn sizes(n: usize, s: usize, cap: usize) -> EsSizes {
        EsSizes {
            input_dim: 2,
            capacity: cap,
            n_representers: n,
            n_samples: s,
            n_outcomes: 10,
        }
    }

    /// Base draws from `seed` and a core with whitened representers `reps`.
    struct Prepared {
        base: Vec<f64>,
        core: Vec<f64>,
        wr: Vec<f64>,
    }

    fn prepared(gp: &DenseGp, sz: &EsSizes, reps: &[Vec<f64>], seed: u64) -> Prepared {
        let mut base = std::vec![0.0; sz.base_len()];
        fill_base(sz, &mut Rng::new(seed, 0), &mut base);
        let mut core = std::vec![0.0; sz.core_len()];
        for (i, r) in reps.iter().enumerate() {
            core[2 * i..2 * i + 2].copy_from_slice(r);
        }
        let mut wr = std::vec![0.0; sz.whitened_len()];
        let mut work = std::vec![0.0; sz.prepare_work_len()];
        whiten_representers(gp, sz, &mut core, &mut wr).unwrap();
        prepare_core(gp, sz, &base, &mut core, &wr, &mut work, &mut []).unwrap();
        Prepared { base, core, wr }
    }

    fn es_at(gp: &DenseGp, sz: &EsSizes, p: &Prepared, x: &[f64]) -> f64 {
        let mut w = std::vec![0.0; sz.capacity.max(1)];
        let (_, var) = mean_variance(gp, x, &mut w).unwrap();
        let mut work = std::vec![0.0; sz.eval_work_len()];
        let q = Query { x, w: &w, var };
        value(gp, sz, &p.base, &p.core, &p.wr, &[], &q, &mut work)
    }

    /// Entropy of p_max under the dense joint posterior of `gp` at `reps`,
    /// with `s` fresh samples.
    fn dense_entropy(gp: &DenseGp, reps: &[Vec<f64>], s: usize, rng: &mut Rng) -> f64 {
        let n = reps.len();
        let (mean, mut cov) = gp.joint(reps);
        for i in 0..n {
            cov[i * n + i] += 1e-10;
        }
        let l = dense_cholesky(&cov, n);
        let mut vals = std::vec![0.0; s * n];
        for row in vals.chunks_mut(n) {
            let z: Vec<f64> = (0..n).map(|_| rng.normal()).collect();
            for i in 0..n {
                row[i] = mean[i] + (0..=i).map(|k| l[i * n + k] * z[k]).sum::<f64>();
            }
        }
        argmax_entropy(&vals, n)
    }

    fn slice_reps(n: usize) -> Vec<Vec<f64>> {
        (0..n)
            .map(|i| std::vec![0.4, (i as f64 + 0.5) / n as f64])
            .collect()
    }

    #[test]
    fn es_matches_a_brute_force_refit_of_the_dense_gp() {
        let gp = DenseGp::toy(2, 6, 5);
        let reps = slice_reps(6);
        let sz = sizes(6, 40_000, 6);
        let p = prepared(&gp, &sz, &reps, 1);
        let mut rng = Rng::new(99, 0);
        let big = 100_000;
        for x in [[0.4, 0.45], [0.55, 0.8], [0.9, 0.1]] {
            let got = es_at(&gp, &sz, &p, &x);
            // Brute force: refit with each fantasised outcome, resample.
            let (mu, cov) = gp.joint(&[x.to_vec()]);
            let v = cov[0] + gp.noise;
            let h0 = dense_entropy(&gp, &reps, big, &mut rng);
            let mut h = 0.0;
            for j in 0..10 {
                let y = mu[0] + v.sqrt() * inverse_normal_cdf((2.0 * j as f64 + 1.0) / 20.0);
                h += dense_entropy(&gp.with_observation(&x, y), &reps, big, &mut rng) / 10.0;
            }
            let want = h0 - h;
            // Entropy estimates of 6 cells have standard deviation ≲ 1/√S:
            // 0.005 here and 0.003 for the reference, so 0.025 is > 4σ.
            assert!(
                (got - want).abs() < 0.025,
                "x={x:?}: {got} vs brute force {want}"
            );
        }
        // The test can fail: the values are clearly positive near the slice.
        assert!(es_at(&gp, &sz, &p, &[0.4, 0.45]) > 0.1);
    }

    #[test]
    fn kept_samples_give_the_bits_of_regenerated_ones() {
        let gp = DenseGp::toy(2, 9, 6);
        // 7 representers and 1001 samples: odd sizes, a partial last block.
        let reps = slice_reps(7);
        let sz = sizes(7, 1001, 9);
        let p = prepared(&gp, &sz, &reps, 4);
        let mut core = p.core.clone();
        let mut kept = std::vec![f64::NAN; sz.samples_len()];
        let mut work = std::vec![0.0; sz.prepare_work_len()];
        prepare_core(&gp, &sz, &p.base, &mut core, &p.wr, &mut work, &mut kept).unwrap();
        assert_eq!(core, p.core, "keeping samples changes nothing else");
        for x in [[0.4, 0.3], [0.1, 0.9], [0.45, 0.52]] {
            let mut w = std::vec![0.0; sz.capacity];
            let (_, var) = mean_variance(&gp, &x, &mut w).unwrap();
            let q = Query { x: &x, w: &w, var };
            let mut work = std::vec![0.0; sz.eval_work_len()];
            let with = value(&gp, &sz, &p.base, &core, &p.wr, &kept, &q, &mut work);
            let without = es_at(&gp, &sz, &p, &x);
            assert!(with > 0.0);
            assert_eq!(with.to_bits(), without.to_bits(), "x={x:?}");
        }
    }

    #[test]
    fn es_is_zero_where_a_query_is_uncorrelated_with_the_representers() {
        let gp = DenseGp::toy(2, 6, 5);
        let reps = slice_reps(5);
        let sz = sizes(5, 2000, 6);
        let p = prepared(&gp, &sz, &reps, 2);
        // exp(−r²/2) underflows to 0 hundreds of length scales away.
        assert_eq!(es_at(&gp, &sz, &p, &[300.0, 300.0]), 0.0);
    }

    #[test]
    fn shortcut_argmax_and_matheron_update_equal_a_full_scan_with_the_same_draws() {
        let gp = DenseGp::toy(2, 10, 7);
        let n = 8;
        let reps = slice_reps(n);
        let sz = sizes(n, 3000, 10);
        let p = prepared(&gp, &sz, &reps, 3);
        let (s, ny) = (sz.n_samples, sz.n_outcomes);
        let bs = split_base(&sz, &p.base);
        let xi = bs.xi;
        // Sample-major copy of the blocked base normals.
        let z: Vec<f64> = (0..s)
            .flat_map(|smp| (0..n).map(move |k| (smp, k)))
            .map(|(smp, k)| bs.z[(smp / LANES) * n * LANES + k * LANES + smp % LANES])
            .collect();
        // Dense joint posterior of (representers, query) from scratch.
        for x in [[0.4, 0.3], [0.1, 0.9], [0.45, 0.52]] {
            let mut pts = reps.clone();
            pts.push(x.to_vec());
            let (mean, cov) = gp.joint(&pts);
            let m1 = n + 1;
            let mut sigma = std::vec![0.0; n * n];
            for i in 0..n {
                for j in 0..n {
                    sigma[i * n + j] = cov[i * m1 + j];
                }
            }
            // Same jitter rule as the core: 1e-10 × mean diagonal.
            let jit = 1e-10 * (0..n).map(|i| sigma[i * n + i]).sum::<f64>() / n as f64;
            for i in 0..n {
                sigma[i * n + i] += jit;
            }
            let l = dense_cholesky(&sigma, n);
            let k: Vec<f64> = (0..n).map(|i| cov[i * m1 + n]).collect();
            let v = cov[n * m1 + n] + gp.noise;
            let a = lower_solve(&l, n, &k);
            let c = (v - a.iter().map(|t| t * t).sum::<f64>()).sqrt();
            let mut counts = std::vec![std::vec![0usize; n]; ny + 1];
            for smp in 0..s {
                let zs = &z[smp * n..(smp + 1) * n];
                let f: Vec<f64> = (0..n)
                    .map(|i| mean[i] + (0..=i).map(|t| l[i * n + t] * zs[t]).sum::<f64>())
                    .collect();
                let y_s = mean[n] + a.iter().zip(zs).map(|(p, q)| p * q).sum::<f64>() + c * xi[smp];
                let arg = |g: &[f64]| (0..n).fold(0, |b, i| if g[i] > g[b] { i } else { b });
                counts[ny][arg(&f)] += 1;
                for (j, cj) in counts.iter_mut().take(ny).enumerate() {
                    let y = mean[n] + v.sqrt() * inverse_normal_cdf((2.0 * j as f64 + 1.0) / 20.0);
                    let g: Vec<f64> = (0..n).map(|i| f[i] + k[i] / v * (y - y_s)).collect();
                    cj[arg(&g)] += 1;
                }
            }
            let ent = |cs: &[usize]| -> f64 {
                cs.iter()
                    .filter(|&&c| c > 0)
                    .map(|&c| {
                        let p = c as f64 / s as f64;
                        -p * p.ln()
                    })
                    .sum()
            };
            let want = ent(&counts[ny]) - (0..ny).map(|j| ent(&counts[j])).sum::<f64>() / ny as f64;
            let got = es_at(&gp, &sz, &p, &x);
            assert!((got - want).abs() < 1e-9, "x={x:?}: {got} vs {want}");
        }
    }

    #[test]
    fn midpoint_grid_and_entropy_table_are_filled() {
        let sz = sizes(3, 50, 1);
        let mut base = std::vec![0.0; sz.base_len()];
        fill_base(&sz, &mut Rng::new(0, 0), &mut base);
        let b = split_base(&sz, &base);
        assert!((b.q[0] + 1.6449).abs() < 1e-4 && (b.q[9] - 1.6449).abs() < 1e-4);
        assert_eq!(b.clnc[1], 0.0);
        assert!((b.clnc[50] - 50.0 * 50f64.ln()).abs() < 1e-12);
        // Counts (10, 20, 20) of 50: the entropy of (0.2, 0.4, 0.4).
        assert!(
            (entropy(&[10.0, 20.0, 20.0], b.clnc, 50) - {
                let p = [0.2, 0.4, 0.4];
                -p.iter().map(|x: &f64| x * x.ln()).sum::<f64>()
            })
            .abs()
                < 1e-12
        );
    }
}
