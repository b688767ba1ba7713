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

use super::linalg::{cholesky_with_jitter, dot, forward_solve, too_small};
use crate::MAX_DIM;
use crate::linalg::dots;
use crate::posterior::whiten_rows;
use crate::random::Rng;
use crate::slices::strided_mut;
use crate::slices::{head, head_mut, row, rows, rows_mut, split_head};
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
/// lanes past the last sample hold zeros. Err(BufferTooSmall) if `base`
/// is shorter than `base_len()`.
pub(crate) fn fill_base(sizes: &EsSizes, rng: &mut Rng, base: &mut [f64]) -> Result<(), Error> {
    let (s, n) = (sizes.n_samples, sizes.n_representers);
    let provided = base.len();
    let short = || too_small(sizes.base_len(), provided);
    let (z, rest) = base.split_at_mut_checked(sizes.z_len()).ok_or_else(short)?;
    let (xi, rest) = rest.split_at_mut_checked(s).ok_or_else(short)?;
    let (clnc, q) = rest
        .split_at_mut_checked(s.saturating_add(1))
        .ok_or_else(short)?;
    let q = q.get_mut(..sizes.n_outcomes).ok_or_else(short)?;
    for v in z.iter_mut() {
        *v = 0.0;
    }
    // Sample by sample (block `sample / LANES`, lane `sample % LANES`), its
    // N normals at entries k·LANES + lane of the block.
    let mut sample = 0;
    for block in z.chunks_exact_mut(LANES.saturating_mul(n).max(1)) {
        for lane in 0..LANES {
            if sample >= s {
                break;
            }
            for v in strided_mut(block, lane, LANES) {
                *v = rng.normal();
            }
            sample += 1;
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
    for (j, v) in q.iter_mut().enumerate() {
        *v = inverse_normal_cdf((2.0 * j as f64 + 1.0) / (2.0 * ny));
    }
    Ok(())
}

struct Base<'b> {
    z: &'b [f64],
    xi: &'b [f64],
    clnc: &'b [f64],
    q: &'b [f64],
}

impl<'b> Base<'b> {
    /// The samples in blocks of LANES: each block's base normals (N ×
    /// LANES, for N representers) with its ξ, the last block's ξ shorter
    /// when LANES does not divide the sample count.
    fn blocks(&self, n: usize) -> impl Iterator<Item = (&'b [f64], &'b [f64])> + use<'b> {
        let mut xi = self.xi;
        rows(self.z, LANES * n).map_while(move |zb| {
            let (xb, rest) = split_head(xi, LANES);
            xi = rest;
            (!xb.is_empty()).then_some((zb, xb))
        })
    }
}

fn split_base<'b>(sizes: &EsSizes, base: &'b [f64]) -> Result<Base<'b>, Error> {
    let s = sizes.n_samples;
    let short = || too_small(sizes.base_len(), base.len());
    let (z, rest) = base.split_at_checked(sizes.z_len()).ok_or_else(short)?;
    let (xi, rest) = rest.split_at_checked(s).ok_or_else(short)?;
    let (clnc, q) = rest
        .split_at_checked(s.saturating_add(1))
        .ok_or_else(short)?;
    Ok(Base {
        z,
        xi,
        clnc,
        q: q.get(..sizes.n_outcomes).ok_or_else(short)?,
    })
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

/// Err(BufferTooSmall) if `core` is shorter than `core_len()`.
pub(crate) fn split_core<'s>(sizes: &EsSizes, core: &'s mut [f64]) -> Result<Core<'s>, Error> {
    let n = sizes.n_representers;
    let provided = core.len();
    let short = || too_small(sizes.core_len(), provided);
    let (reps, rest) = core
        .split_at_mut_checked(n.saturating_mul(sizes.input_dim))
        .ok_or_else(short)?;
    let (mean, rest) = rest.split_at_mut_checked(n).ok_or_else(short)?;
    let (chol, rest) = rest
        .split_at_mut_checked(n.saturating_mul(n))
        .ok_or_else(short)?;
    Ok(Core {
        reps,
        mean,
        chol,
        h0: rest.first_mut().ok_or_else(short)?,
    })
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
    let core = split_core(sizes, core)?;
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
    let nobs = posterior.len();
    let (d, n, cap, _) = check_sizes(sizes, nobs, wr)?;
    let core = split_core(sizes, core)?;
    let nn = n * n;
    let provided = work.len();
    let sigma = work.get_mut(..nn).ok_or(too_small(nn, provided))?;
    for (i, ri) in core.reps.chunks_exact(d.max(1)).enumerate() {
        for (j, rj) in core.reps.chunks_exact(d.max(1)).take(i + 1).enumerate() {
            let c = posterior.prior_covariance(ri, rj)
                - dot(row(wr, i, cap, nobs), row(wr, j, cap, nobs));
            if let Some(v) = sigma.get_mut(i * n + j) {
                *v = c;
            }
            if let Some(v) = sigma.get_mut(j * n + i) {
                *v = c;
            }
        }
    }
    if sigma.iter().any(|v| !v.is_finite()) {
        return Err(Error::NumericalFailure);
    }
    cholesky_with_jitter(sigma, core.chol, n)?;
    let b = split_base(sizes, base)?;
    let mut counts = [0.0; MAX_REPRESENTERS];
    let mut fb = [[0.0; LANES]; MAX_REPRESENTERS];
    let mut az = [0.0; LANES];
    let zero = [0.0; MAX_REPRESENTERS];
    let mut kept = rows_mut(keep, LANES * n);
    for (zb, xb) in b.blocks(n) {
        sample_block(core.mean, core.chol, head(&zero, n), zb, &mut fb, &mut az);
        if let Some(out) = kept.next() {
            for (o, fi) in rows_mut(out, LANES).zip(head(&fb, n)) {
                for (ol, fl) in o.iter_mut().zip(fi) {
                    *ol = *fl;
                }
            }
        }
        for lane in 0..xb.len().min(LANES) {
            let mut best = 0;
            let mut top = f64::NEG_INFINITY;
            for (i, fi) in head(&fb, n).iter().enumerate() {
                if fi[lane] > top {
                    top = fi[lane];
                    best = i;
                }
            }
            counts[best & (MAX_REPRESENTERS - 1)] += 1.0;
        }
    }
    *core.h0 = entropy(head(&counts, n), b.clnc, sizes.n_samples);
    Ok(())
}

/// The sizes that [`prepare_core`] and [`value`] index by: 1 ≤ N ≤
/// [`MAX_REPRESENTERS`], 1 ≤ d ≤ [`MAX_DIM`], at least one outcome, at most
/// `capacity` observations and the whitened representers `wr` of N rows
/// of stride `capacity`. Returns (d, N, capacity, N_y).
#[inline]
fn check_sizes(
    sizes: &EsSizes,
    nobs: usize,
    wr: &[f64],
) -> Result<(usize, usize, usize, usize), Error> {
    let EsSizes {
        input_dim: d,
        capacity: cap,
        n_representers: n,
        n_outcomes: ny,
        ..
    } = *sizes;
    if n == 0 || n > MAX_REPRESENTERS {
        return Err(Error::InvalidConfig("n_representers"));
    }
    if d == 0 || d > MAX_DIM {
        return Err(Error::InvalidConfig("input_dim"));
    }
    if ny == 0 {
        return Err(Error::InvalidConfig("n_outcomes"));
    }
    if nobs > cap {
        return Err(Error::CapacityExhausted);
    }
    if wr.len() < sizes.whitened_len() {
        return Err(too_small(sizes.whitened_len(), wr.len()));
    }
    Ok((d, n, cap, ny))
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
    let lrows = f.iter_mut().zip(mean).zip(rows(l, n));
    for (i, ((fi, &mi), li)) in lrows.enumerate() {
        let mut acc = [mi; LANES];
        // The hottest loop (S·N²/2 multiply-adds per evaluation), over
        // blocks of a fixed size: no length division, no panic path.
        for (lik, zk) in head(li, i + 1).iter().zip(zb.as_chunks::<LANES>().0) {
            for (al, zl) in acc.iter_mut().zip(zk) {
                *al += lik * zl;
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
    // As in sample_block.
    for (ak, zk) in a.iter().zip(zb.as_chunks::<LANES>().0) {
        for (al, zl) in acc.iter_mut().zip(zk) {
            *al += ak * zl;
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

/// What a context's preparation leaves for its [`value`]s: the core
/// (representers, their mean, factor and entropy), the whitened
/// representers, and the kept samples (empty: none kept).
#[derive(Clone, Copy)]
pub(crate) struct PreparedContext<'a> {
    pub(crate) core: &'a [f64],
    pub(crate) wr: &'a [f64],
    pub(crate) kept: &'a [f64],
}

/// ES(x_q) = H0 − mean_j H_j for a prepared context (formulas in
/// the module documentation). `work` holds
/// `eval_work_len() − capacity` elements. Its `kept` holds the samples
/// that [`prepare_core`] kept, or is empty: then they are regenerated
/// (S·N²/2 multiply-adds), with the same bits.
///
/// Errors: sizes out of range or buffers shorter than the sizes say.
pub(crate) fn value<P: Posterior>(
    posterior: &P,
    sizes: &EsSizes,
    base: &[f64],
    context: &PreparedContext<'_>,
    query: &Query<'_>,
    work: &mut [f64],
) -> Result<f64, Error> {
    let PreparedContext { core, wr, kept } = *context;
    let nobs = posterior.len();
    let (d, n, cap, ny) = check_sizes(sizes, nobs, wr)?;
    let short = || too_small(sizes.core_len(), core.len());
    let (reps, rest) = core.split_at_checked(n * d).ok_or_else(short)?;
    let (mean, rest) = rest.split_at_checked(n).ok_or_else(short)?;
    let (chol, rest) = rest.split_at_checked(n * n).ok_or_else(short)?;
    let h0 = *rest.first().ok_or_else(short)?;
    let b = split_base(sizes, base)?;

    let provided = work.len();
    let short = || too_small(n.saturating_mul(ny.saturating_add(2)), provided);
    let (a, rest) = work.split_at_mut_checked(n).ok_or_else(short)?;
    let (beta, rest) = rest.split_at_mut_checked(n).ok_or_else(short)?;
    let counts = rest.get_mut(..ny.saturating_mul(n)).ok_or_else(short)?;
    if query.w.len() < nobs {
        return Err(too_small(nobs, query.w.len()));
    }
    let v = query.var + posterior.noise_variance();
    // k = cov(f_R, f(x_q)) = k(r_i, x_q) − w(r_i)·w(x_q), four at a time
    // from normalised inputs (the same bits as one by one).
    let uq = posterior.normalise(query.x);
    let uq = head(&uq, d);
    let wq = head(query.w, nobs);
    let w = |i: usize| row(wr, i, cap, nobs);
    let mut reps4 = rows(reps, 4 * d);
    let mut a4 = rows_mut(a, 4);
    let mut beta4 = rows_mut(beta, 4);
    for (q, ((r4, a4), beta4)) in (&mut reps4).zip(&mut a4).zip(&mut beta4).enumerate() {
        let mut rows = rows(r4, d);
        let ur: [[f64; MAX_DIM]; 4] = core::array::from_fn(|_| {
            rows.next()
                .map_or([0.0; MAX_DIM], |r| posterior.normalise(r))
        });
        let kk = posterior.prior_covariance_normalised4(
            uq,
            [
                head(&ur[0], d),
                head(&ur[1], d),
                head(&ur[2], d),
                head(&ur[3], d),
            ],
        );
        let ww = dots(wq, [w(4 * q), w(4 * q + 1), w(4 * q + 2), w(4 * q + 3)]);
        for ((ak, bk), (kk, ww)) in a4.iter_mut().zip(beta4.iter_mut()).zip(kk.iter().zip(&ww)) {
            *ak = kk - ww;
            *bk = kk - ww;
        }
    }
    let rest = rows(reps4.remainder(), d);
    let tail = a4.into_remainder().iter_mut().zip(beta4.into_remainder());
    for (r, (i, (ai, bi))) in rest.zip(tail.enumerate().map(|(k, t)| (4 * (n / 4) + k, t))) {
        let k = posterior.prior_covariance_normalised(uq, head(&posterior.normalise(r), d))
            - dot(wq, w(i));
        *ai = k;
        *bi = k;
    }
    forward_solve(chol, n, a)?;
    let sv = libm::sqrt(v);
    let c = libm::sqrt((v - dot(a, a)).max(0.0));
    for bi in beta.iter_mut() {
        *bi /= sv;
    }
    let (Some(&q_lo), Some(&q_hi)) = (b.q.first(), b.q.last()) else {
        return Err(Error::InvalidConfig("n_outcomes"));
    };
    for cnt in counts.iter_mut() {
        *cnt = 0.0;
    }
    // The slopes in an array of MAX_REPRESENTERS (a power of two): every
    // index below is masked by M, which changes none (all are below N) and
    // lets the compiler drop the bounds checks.
    const M: usize = MAX_REPRESENTERS - 1;
    let mut slope = [0.0; MAX_REPRESENTERS];
    for (s, &bi) in slope.iter_mut().zip(beta.iter()) {
        *s = bi;
    }
    // Lines by ascending slope (ties by index), for the envelopes below.
    let mut order = [0usize; MAX_REPRESENTERS];
    for (i, o) in head_mut(&mut order, n).iter_mut().enumerate() {
        *o = i;
    }
    for i in 1..n.min(MAX_REPRESENTERS) {
        let mut j = i;
        // Bound: j ≤ i < N ≤ MAX_REPRESENTERS and falls by one per step.
        while j > 0 && slope[order[j - 1] & M] > slope[order[j] & M] {
            (order[j - 1], order[j]) = (order[j], order[j - 1]);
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
    let mut kept = rows(kept, LANES * n);
    for (zb, xb) in b.blocks(n) {
        if let Some(fk) = kept.next() {
            for (fi, k) in head_mut(&mut fb, n).iter_mut().zip(rows(fk, LANES)) {
                for (fl, kl) in fi.iter_mut().zip(k) {
                    *fl = *kl;
                }
            }
            az = project(a, zb);
        } else {
            sample_block(mean, chol, a, zb, &mut fb, &mut az);
        }
        // Standardised deviation of each sample's observation from μ_q.
        let mut e = [0.0; LANES];
        for ((el, &xi), &azl) in e.iter_mut().zip(xb).zip(&az) {
            *el = (azl + c * xi) * inv_sv;
        }
        // Lines on top at both ends of the outcome range, all lanes at once
        // (branch-free, so the loop vectorises); indices kept as f64.
        let mut top = [[f64::NEG_INFINITY; LANES]; 2];
        let mut arg = [[0.0; LANES]; 2];
        for (i, (fi, &bi)) in head(&fb, n).iter().zip(beta.iter()).enumerate() {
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
        for lane in 0..xb.len().min(LANES) {
            let (i_lo, i_hi) = (arg[0][lane] as usize, arg[1][lane] as usize);
            if i_lo == i_hi {
                // The upper envelope's slope never decreases, so one line
                // on top at both ends is on top throughout.
                whole[i_lo & M] += 1.0;
                continue;
            }
            let (t_lo, t_hi) = (q_lo - e[lane], q_hi - e[lane]);
            let mut bound = f64::NEG_INFINITY;
            let lines = head(&fb, n)
                .iter()
                .zip(&slope)
                .zip(lo.iter_mut().zip(hi.iter_mut()));
            for ((fi, &si), (lo_i, hi_i)) in lines {
                let fi = fi[lane];
                let (l, h) = (fi + si * t_lo, fi + si * t_hi);
                *lo_i = l;
                *hi_i = h;
                let low = if l < h { l } else { h };
                bound = if low > bound { low } else { bound };
            }
            // Upper envelope of the candidate lines, in slope order (the
            // monotone-chain convex hull of (β_i, f_i)): a line leaves when
            // the next one overtakes its predecessor no later than it does.
            let mut hull = [0usize; MAX_REPRESENTERS];
            let mut h = 0;
            for &i in head(&order, n) {
                let i = i & M;
                let high = if lo[i] > hi[i] { lo[i] } else { hi[i] };
                if high < bound {
                    continue;
                }
                let (fi, bi) = (fb[i][lane], slope[i]);
                if h > 0 {
                    let last = hull[(h - 1) & M] & M;
                    if slope[last] == bi {
                        // Equal slopes: the higher line (the earlier on a tie) wins.
                        if fi > fb[last][lane] {
                            h -= 1;
                        } else {
                            continue;
                        }
                    }
                }
                // Bound: each step pops a line, and at most N were pushed.
                while h >= 2 {
                    let (a, b) = (hull[(h - 2) & M] & M, hull[(h - 1) & M] & M);
                    let (fa, ba, fb_, bb) = (fb[a][lane], slope[a], fb[b][lane], slope[b]);
                    // i overtakes a at or before b does (slopes ascend).
                    if (fa - fi) * (bb - ba) <= (fa - fb_) * (bi - ba) {
                        h -= 1;
                    } else {
                        break;
                    }
                }
                hull[h & M] = i;
                h += 1;
            }
            // Walk the outcomes, which ascend in t, along the envelope.
            let mut at = 0;
            for (&qj, counts_j) in b.q.iter().zip(rows_mut(counts, n)) {
                let t = qj - e[lane];
                // Bound: `at` only rises, below h ≤ N over all outcomes.
                while at + 1 < h {
                    let (cur, next) = (hull[at & M] & M, hull[(at + 1) & M] & M);
                    if fb[next][lane] + slope[next] * t >= fb[cur][lane] + slope[cur] * t {
                        at += 1;
                    } else {
                        break;
                    }
                }
                if let Some(cnt) = counts_j.get_mut(hull[at & M]) {
                    *cnt += 1.0;
                }
            }
        }
    }
    for counts_j in counts.chunks_exact_mut(n.max(1)) {
        for (cnt, w) in counts_j.iter_mut().zip(head(&whole, n)) {
            *cnt += w;
        }
    }
    let mut h = 0.0;
    for counts_j in counts.chunks_exact(n.max(1)) {
        h += entropy(counts_j, b.clnc, sizes.n_samples);
    }
    Ok(h0 - h / ny as f64)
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
        fill_base(sz, &mut Rng::new(seed, 0), &mut base).unwrap();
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
        let context = PreparedContext {
            core: &p.core,
            wr: &p.wr,
            kept: &[],
        };
        value(gp, sz, &p.base, &context, &q, &mut work).unwrap()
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
            let context = PreparedContext {
                core: &core,
                wr: &p.wr,
                kept: &kept,
            };
            let with = value(&gp, &sz, &p.base, &context, &q, &mut work).unwrap();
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
        let bs = split_base(&sz, &p.base).unwrap();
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
        fill_base(&sz, &mut Rng::new(0, 0), &mut base).unwrap();
        let b = split_base(&sz, &base).unwrap();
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
