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
//! and O(S·N) for the argmaxes at the ends of the outcome range, a short
//! scan per inner outcome where they differ (below); nothing per
//! outcome beyond the argmax.
//! Outcomes on the midpoint quantile grid y_j = μ_q + √v Φ⁻¹((2j − 1)/(2N_y))
//! (docs/algorithm.md §4.4; N_y = 10, Metzen 2015, §III);
//! ES(x_q) = H0 − (1/N_y) Σ_j H_j (docs/algorithm.md §4.5), in nats.
//!
//! Exact shortcuts in the argmax: with t = (y_j − y^(s))/√v the updated
//! values are f_i + β_i t, β = k/√v, lines in t, and the outcomes lie in
//! [t_1, t_N]. The upper envelope of lines has a non-decreasing slope, so a
//! line on top at both ends is on top at every outcome (the common case
//! once the update is small against the samples' spread). Otherwise the
//! top at an inner outcome has a slope between those of the tops at the
//! previous and at the last outcome, so each inner outcome scans only that
//! run of the lines in slope order. Every scan takes the largest rounded
//! value, the lowest index on a tie; only values within rounding of each
//! other can differ from a full scan.

use crate::MAX_DIM;
use crate::linalg::{cholesky_dense_with_jitter, dot, dots, solve_lower_dense};
use crate::plan::{Arena, Plan, regions};
use crate::posterior::whiten_rows;
use crate::random::Rng;
use crate::slices::strided_mut;
use crate::slices::{copy, head, head_mut, row, rows, rows_mut, split_head};
use crate::special::inverse_normal_cdf;
use crate::{Error, Posterior};

/// Largest number of representers per context (stack arrays in the hot loop).
pub const MAX_REPRESENTERS: usize = 64;

/// The arithmetic of the Monte Carlo samples and their argmaxes
/// (docs/algorithm.md §4.7): the samples f = m + L z, the lines
/// f_i + β_i t and their envelopes. The posterior (m, L, k, a, v) and the
/// entropies stay in f64 either way.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SamplePrecision {
    /// Double precision (the reference code's).
    F64,
    /// Single precision: each operand rounded to f32 once, every operation
    /// in f32. The rounding (relative 6e-8) is far below the Monte Carlo
    /// error of the estimate (1/√S); an argmax can differ from F64's only
    /// where two lines lie within it. The hardware precision of FPUs such
    /// as the Cortex-M4F's, which computes f64 in software.
    F32,
}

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
    /// Arithmetic of the samples and argmaxes.
    pub precision: SamplePrecision,
}

// Sizes saturate instead of overflowing: a saturated size exceeds every
// buffer, so it fails as a configuration error, never as a wrapped index.
impl EsSizes {
    /// f64 elements of one context's prepared core: representers (N × d),
    /// their posterior mean (N), the factor L of Σ (N × N) and H0.
    pub fn core_len(&self) -> usize {
        self.core_plan().required_len()
    }
    /// f64 elements of one context's whitened representers (N × capacity).
    pub fn whitened_len(&self) -> usize {
        self.n_representers.saturating_mul(self.capacity)
    }
    /// f64 elements of the base draws shared by all contexts.
    pub fn base_len(&self) -> usize {
        self.base_plan().required_len()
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
        self.prepare_plan().required_len()
    }
    /// f64 elements of scratch for one evaluation: the query's whitened
    /// cross-covariance and what [`value`] works in.
    pub fn eval_work_len(&self) -> usize {
        self.capacity
            .max(1)
            .saturating_add(self.eval_plan().required_len())
    }
    /// f64 elements of the scratch [`value`] works in.
    pub(crate) fn value_work_len(&self) -> usize {
        self.eval_plan().required_len()
    }

    fn core_plan(&self) -> CorePlan {
        CorePlan {
            n: self.n_representers,
            d: self.input_dim,
        }
    }

    fn base_plan(&self) -> BasePlan {
        BasePlan {
            z: self.z_len(),
            s: self.n_samples,
            ny: self.n_outcomes,
        }
    }

    fn prepare_plan(&self) -> PreparePlan {
        PreparePlan {
            n: self.n_representers,
        }
    }

    fn eval_plan(&self) -> EvalPlan {
        EvalPlan {
            n: self.n_representers,
            ny: self.n_outcomes,
            stored_factor: match self.precision {
                SamplePrecision::F64 => 0,
                SamplePrecision::F32 => self.n_representers.saturating_mul(self.n_representers),
            },
        }
    }
}

regions! {
    /// The base draws: z (blocks of LANES samples), ξ (S), c ln c (S + 1)
    /// and the standardised outcome quantiles (N_y).
    struct BasePlan { z: usize, s: usize, ny: usize }
    /// The parts of the base draws.
    struct Base<R> |plan, a| {
        z: R = a.take(plan.z)?,
        xi: R = a.take(plan.s)?,
        clnc: R = a.take(plan.s.saturating_add(1))?,
        q: R = a.take(plan.ny)?,
    }
}

/// Draws the shared base normals (z: N per sample, ξ: one per sample), the
/// table c ↦ c ln c for c = 0..S and the standardised outcome quantiles q.
/// z is stored by blocks of LANES samples, each block N × LANES (entry
/// [k][lane]), so that a block's samples are computed side by side; the
/// lanes past the last sample hold zeros. z, ξ and q are computed in f64
/// and stored in the sample precision's storage form ([`Real::slot`]),
/// rounded once here rather than at every evaluation. Err(BufferTooSmall) if
/// `base` is shorter than `base_len()`.
pub(crate) fn fill_base(sizes: &EsSizes, rng: &mut Rng, base: &mut [f64]) -> Result<(), Error> {
    let (s, n) = (sizes.n_samples, sizes.n_representers);
    let store = match sizes.precision {
        SamplePrecision::F64 => <f64 as Real>::store,
        SamplePrecision::F32 => <f32 as Real>::store,
    };
    let Base { z, xi, clnc, q } = sizes.base_plan().carve(base)?;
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
                *v = store(rng.normal());
            }
            sample += 1;
        }
    }
    for v in xi.iter_mut() {
        *v = store(rng.normal());
    }
    for (c, v) in clnc.iter_mut().enumerate() {
        let c = c as f64;
        *v = if c > 0.0 { c * libm::log(c) } else { 0.0 };
    }
    let ny = sizes.n_outcomes as f64;
    for (j, v) in q.iter_mut().enumerate() {
        *v = store(inverse_normal_cdf((2.0 * j as f64 + 1.0) / (2.0 * ny)));
    }
    Ok(())
}

impl<'b> Base<&'b [f64]> {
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

/// Entropy (nats) of the frequencies counts/S: ln S − (1/S) Σ c ln c.
fn entropy(counts: &[f64], clnc: &[f64], s: usize) -> f64 {
    let sum: f64 = counts
        .iter()
        .map(|&c| clnc.get(c as usize).copied().unwrap_or(0.0))
        .sum();
    libm::log(s as f64) - sum / s as f64
}

regions! {
    /// One context's core of N representers in d dimensions.
    struct CorePlan { n: usize, d: usize }
    /// The parts of a core: representers (N × d), mean (N), the factor L
    /// of Σ (N × N row-major), H0 (one entry).
    pub(crate) struct Core<R> |plan, a| {
        pub reps: R = a.take_matrix(plan.n, plan.d)?,
        pub mean: R = a.take(plan.n)?,
        pub chol: R = a.take_matrix(plan.n, plan.n)?,
        pub h0: R = a.take(1)?,
    }
}

/// The scratch of a core's preparation: Σ (N × N) before its factorisation.
struct PreparePlan {
    n: usize,
}

impl Plan for PreparePlan {
    type Parts<R, I, F> = R;

    fn lay_out<A: Arena>(&self, a: &mut A) -> Result<A::Region, Error> {
        a.take_matrix(self.n, self.n)
    }
}

regions! {
    /// The scratch of one evaluation ([`value`]).
    struct EvalPlan { n: usize, ny: usize, stored_factor: usize }
    /// a = L⁻¹k (N), the slopes β = k/√v (N), the counts of the argmax
    /// per outcome (N_y × N) and L's storage form (N × N where it is not
    /// L itself, else empty).
    struct EvalWork<R> |plan, arena| {
        a: R = arena.take(plan.n)?,
        beta: R = arena.take(plan.n)?,
        counts: R = arena.take_matrix(plan.ny, plan.n)?,
        factor: R = arena.take(plan.stored_factor)?,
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
    let core = sizes.core_plan().carve(core)?;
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
    let core = sizes.core_plan().carve(core)?;
    let sigma = sizes.prepare_plan().carve(work)?;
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
    cholesky_dense_with_jitter(sigma, core.chol, n)?;
    let b = sizes.base_plan().view(base)?;
    let factor = Factor {
        mean: core.mean,
        chol: core.chol,
    };
    // Σ is factorised: its scratch holds the factor's storage form.
    let counts = match sizes.precision {
        SamplePrecision::F64 => base_counts::<f64>(&factor, &b, n, keep, sigma),
        SamplePrecision::F32 => base_counts::<f32>(&factor, &b, n, keep, sigma),
    };
    // The one entry of the region.
    core.h0
        .fill(entropy(head(&counts, n), b.clnc, sizes.n_samples));
    Ok(())
}

/// The representers' posterior: mean m and factor L (row-major N × N).
struct Factor<'f> {
    mean: &'f [f64],
    chol: &'f [f64],
}

/// How often each representer is the argmax of the samples f = m + L z,
/// computed in `F`; the samples are written to `keep` (in storage form)
/// unless it is empty. `scratch` (N × N) takes L's storage form.
fn base_counts<F: Real>(
    factor: &Factor<'_>,
    base: &Base<&[f64]>,
    n: usize,
    keep: &mut [f64],
    scratch: &mut [f64],
) -> [f64; MAX_REPRESENTERS] {
    let chol = F::stored(factor.chol, scratch);
    let mut counts = Tally::ZERO;
    let mean = rounded::<F>(factor.mean);
    let zero = [F::ZERO; MAX_REPRESENTERS];
    let mut fb = [[F::ZERO; LANES]; MAX_REPRESENTERS];
    let mut az = [F::ZERO; LANES];
    let mut buf = F::BLOCK;
    let mut kept = rows_mut(keep, LANES * n);
    for (zb, xb) in base.blocks(n) {
        let z = F::normals(zb, &mut buf);
        sample_block(head(&mean, n), chol, head(&zero, n), z, &mut fb, &mut az);
        if let Some(out) = kept.next() {
            for (o, fi) in rows_mut(out, LANES).zip(head(&fb, n)) {
                for (ol, fl) in o.iter_mut().zip(fi) {
                    *ol = fl.slot();
                }
            }
        }
        for lane in 0..xb.len().min(LANES) {
            let mut best = 0;
            let mut top = F::NEG_INFINITY;
            for (i, fi) in head(&fb, n).iter().enumerate() {
                if fi[lane] > top {
                    top = fi[lane];
                    best = i;
                }
            }
            counts.add(best);
        }
    }
    counts.counts()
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
        return Err(Error::BufferTooSmall {
            required: sizes.whitened_len(),
            provided: wr.len(),
        });
    }
    Ok((d, n, cap, ny))
}

/// Samples processed together: lane b of `f[i]` belongs to sample b of a
/// block, so the inner loops run over lanes and vectorise.
const LANES: usize = 8;

/// The arithmetic of the sample loops ([`SamplePrecision`]). Every
/// operand enters through [`Real::of`] (f64: unchanged, f32: rounded once)
/// and every operation is the type's own, so F64 is the same computation as
/// before there was a choice.
trait Real:
    Copy
    + PartialOrd
    + core::ops::Add<Output = Self>
    + core::ops::Sub<Output = Self>
    + core::ops::Mul<Output = Self>
    + core::ops::AddAssign
{
    const ZERO: Self;
    const NEG_INFINITY: Self;
    /// Room for one block of base normals in this precision (f64 needs
    /// none: it reads them in place).
    type Block;
    const BLOCK: Self::Block;
    /// `x` in this precision, rounded to nearest.
    fn of(x: f64) -> Self;
    /// The value in its storage form: what an `f64` slot of a buffer the
    /// sample loops read holds (f64: the value; f32: its bit pattern in the
    /// slot's low half, which a Cortex-M4F reads back without a
    /// software conversion).
    fn slot(self) -> f64;
    /// The value a slot holds in storage form.
    fn load(slot: f64) -> Self;
    /// `x` rounded to this precision, in storage form.
    #[inline]
    fn store(x: f64) -> f64 {
        Self::of(x).slot()
    }
    /// `x` in storage form: `x` itself where that is the f64 value,
    /// otherwise written into `scratch`'s first `x.len()` slots.
    fn stored<'a>(x: &'a [f64], scratch: &'a mut [f64]) -> &'a [f64];
    /// The index i < N ≤ [`MAX_REPRESENTERS`] as a value, exactly.
    fn of_index(i: usize) -> Self;
    /// The index that [`Real::of_index`] stored.
    fn index(self) -> usize;
    /// One block of base normals in storage form (N × LANES, entry
    /// [k][lane]): f64 reads `zb` in place, f32 unpacks it into `buf`.
    fn normals<'z>(zb: &'z [f64], buf: &'z mut Self::Block) -> &'z [[Self; LANES]];
}

/// [`Real::of_index`] and [`Real::index`] in the type itself, not through
/// f64: a Cortex-M4F converts between f32 and integers in hardware but to
/// and from f64 in software.
macro_rules! integer_conversions {
    ($t:ty) => {
        #[inline]
        fn of_index(i: usize) -> Self {
            i as $t
        }
        #[inline]
        fn index(self) -> usize {
            self as usize
        }
    };
}

impl Real for f64 {
    const ZERO: Self = 0.0;
    const NEG_INFINITY: Self = f64::NEG_INFINITY;
    type Block = ();
    const BLOCK: Self::Block = ();
    #[inline]
    fn of(x: f64) -> Self {
        x
    }
    #[inline]
    fn slot(self) -> f64 {
        self
    }
    #[inline]
    fn load(slot: f64) -> Self {
        slot
    }
    fn stored<'a>(x: &'a [f64], _scratch: &'a mut [f64]) -> &'a [f64] {
        x
    }
    integer_conversions!(f64);
    #[inline]
    fn normals<'z>(zb: &'z [f64], _buf: &'z mut ()) -> &'z [[Self; LANES]] {
        zb.as_chunks::<LANES>().0
    }
}

impl Real for f32 {
    const ZERO: Self = 0.0;
    const NEG_INFINITY: Self = f32::NEG_INFINITY;
    type Block = [[f32; LANES]; MAX_REPRESENTERS];
    const BLOCK: Self::Block = [[0.0; LANES]; MAX_REPRESENTERS];
    #[inline]
    fn of(x: f64) -> Self {
        x as f32
    }
    // The high half is zero: the slot is a non-negative subnormal or zero,
    // never a NaN, so moving it keeps its bits on every platform.
    #[inline]
    fn slot(self) -> f64 {
        f64::from_bits(u64::from(self.to_bits()))
    }
    #[inline]
    fn load(slot: f64) -> Self {
        f32::from_bits(slot.to_bits() as u32)
    }
    fn stored<'a>(x: &'a [f64], scratch: &'a mut [f64]) -> &'a [f64] {
        let out = head_mut(scratch, x.len());
        for (o, &v) in out.iter_mut().zip(x) {
            *o = Self::store(v);
        }
        out
    }
    integer_conversions!(f32);
    #[inline]
    fn normals<'z>(zb: &'z [f64], buf: &'z mut Self::Block) -> &'z [[Self; LANES]] {
        let blocks = zb.as_chunks::<LANES>().0;
        for (out, zk) in buf.iter_mut().zip(blocks) {
            for (o, &z) in out.iter_mut().zip(zk) {
                *o = Self::load(z);
            }
        }
        head(buf, blocks.len())
    }
}

/// The first N entries of `x` in precision `F` (N ≤ [`MAX_REPRESENTERS`]).
#[inline]
fn rounded<F: Real>(x: &[f64]) -> [F; MAX_REPRESENTERS] {
    let mut out = [F::ZERO; MAX_REPRESENTERS];
    for (o, &v) in out.iter_mut().zip(x) {
        *o = F::of(v);
    }
    out
}

/// For the LANES samples of one block of base normals (`z`, N rows of
/// LANES): f = m + L z (L row-major, rounded entry by entry) and a·z. Each
/// f_i sums m_i, L_i0 z_0, L_i1 z_1, … in that order whatever the caller,
/// so the base entropy and every outcome see the same sample values.
#[inline]
fn sample_block<F: Real>(
    mean: &[F],
    l: &[f64],
    a: &[F],
    z: &[[F; LANES]],
    f: &mut [[F; LANES]; MAX_REPRESENTERS],
    az: &mut [F; LANES],
) {
    let n = mean.len();
    let lrows = f.iter_mut().zip(mean).zip(rows(l, n));
    for (i, ((fi, &mi), li)) in lrows.enumerate() {
        let mut acc = [mi; LANES];
        // The hottest loop (S·N²/2 multiply-adds per evaluation), over
        // blocks of a fixed size: no length division, no panic path.
        for (&lik, zk) in head(li, i + 1).iter().zip(z) {
            let lik = F::load(lik);
            for (al, &zl) in acc.iter_mut().zip(zk) {
                *al += lik * zl;
            }
        }
        *fi = acc;
    }
    *az = project(a, z);
}

/// a·z for the LANES samples of one block of base normals.
#[inline]
fn project<F: Real>(a: &[F], z: &[[F; LANES]]) -> [F; LANES] {
    let mut acc = [F::ZERO; LANES];
    // As in sample_block.
    for (&ak, zk) in a.iter().zip(z) {
        for (al, &zl) in acc.iter_mut().zip(zk) {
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
    let core = sizes.core_plan().view(core)?;
    let b = sizes.base_plan().view(base)?;
    let EvalWork {
        a,
        beta,
        counts,
        factor,
    } = sizes.eval_plan().carve(work)?;
    if query.w.len() < nobs {
        return Err(Error::BufferTooSmall {
            required: nobs,
            provided: query.w.len(),
        });
    }
    let (Some(&h0), Some(&q_lo), Some(&q_hi)) = (core.h0.first(), b.q.first(), b.q.last()) else {
        return Err(Error::InvalidConfig("n_outcomes"));
    };
    let v = query.var + posterior.noise_variance();
    let whitened = Whitened { wr, cap, nobs };
    cross_covariances(posterior, core.reps, d, &whitened, query, a, beta);
    solve_lower_dense(core.chol, n, a)?;
    let sv = libm::sqrt(v);
    let c = libm::sqrt((v - dot(a, a)).max(0.0));
    for bi in beta.iter_mut() {
        *bi /= sv;
    }
    for cnt in counts.iter_mut() {
        *cnt = 0.0;
    }
    let update = Update {
        factor: Factor {
            mean: core.mean,
            chol: core.chol,
        },
        a,
        beta,
        c,
        inv_sv: 1.0 / sv,
        q: (b.q, q_lo, q_hi),
    };
    let whole = match sizes.precision {
        SamplePrecision::F64 => argmax_counts::<f64>(&update, &b, kept, counts, factor),
        SamplePrecision::F32 => argmax_counts::<f32>(&update, &b, kept, counts, factor),
    };
    let h = outcome_entropies(counts, head(&whole, n), b.clnc, sizes.n_samples);
    Ok(h0 - h / ny as f64)
}

/// What a query changes in a context's samples: a = L⁻¹k, the slopes
/// β = k/√v, c = √(v − |a|²), 1/√v, and the standardised outcomes with
/// their ends (module doc).
struct Update<'u> {
    factor: Factor<'u>,
    a: &'u [f64],
    beta: &'u [f64],
    c: f64,
    inv_sv: f64,
    q: (&'u [f64], f64, f64),
}

/// The argmax of every sample at every outcome, computed in `F`: adds
/// those of the samples whose top line changes along the outcomes to
/// `counts` (N_y rows of N, as differences along the outcomes: see
/// [`walk_envelope`]) and returns, per line, the number of samples it
/// tops at every outcome. `kept` holds the samples f = m + L z in storage
/// form, or is empty: then they are regenerated (S·N²/2 multiply-adds),
/// with the same bits, from L's storage form written to `scratch`.
fn argmax_counts<F: Real>(
    update: &Update<'_>,
    base: &Base<&[f64]>,
    kept: &[f64],
    counts: &mut [f64],
    scratch: &mut [f64],
) -> [f64; MAX_REPRESENTERS] {
    let n = update.beta.len();
    let chol = if kept.is_empty() {
        F::stored(update.factor.chol, scratch)
    } else {
        &[]
    };
    let (mean, a, beta) = (
        rounded::<F>(update.factor.mean),
        rounded::<F>(update.a),
        rounded::<F>(update.beta),
    );
    let lines = Lines::by_slope(head(&beta, n), n);
    let (q, lo, hi) = update.q;
    let outcomes = Outcomes {
        q,
        lo: F::load(lo),
        hi: F::load(hi),
    };
    let (c, inv_sv) = (F::of(update.c), F::of(update.inv_sv));
    let mut fb = [[F::ZERO; LANES]; MAX_REPRESENTERS];
    let mut az = [F::ZERO; LANES];
    let mut buf = F::BLOCK;
    // Samples whose argmax is the same line for every outcome.
    let mut whole = Tally::ZERO;
    let mut kept = rows(kept, LANES * n);
    for (zb, xb) in base.blocks(n) {
        let z = F::normals(zb, &mut buf);
        if let Some(fk) = kept.next() {
            for (fi, k) in head_mut(&mut fb, n).iter_mut().zip(rows(fk, LANES)) {
                for (fl, &kl) in fi.iter_mut().zip(k) {
                    *fl = F::load(kl);
                }
            }
            az = project(head(&a, n), z);
        } else {
            let m = head(&mean, n);
            sample_block(m, chol, head(&a, n), z, &mut fb, &mut az);
        }
        let e = standardised_deviations(&az, xb, c, inv_sv);
        let arg = top_at_both_ends(&fb, head(&beta, n), &outcomes, &e);
        for lane in 0..xb.len().min(LANES) {
            let (i_lo, i_hi) = (arg[0][lane].index(), arg[1][lane].index());
            if i_lo == i_hi {
                // The upper envelope's slope never decreases, so one line
                // on top at both ends is on top throughout.
                whole.add(i_lo);
                continue;
            }
            envelope_counts(&lines, &fb, lane, e[lane], (i_lo, i_hi), &outcomes, counts);
        }
    }
    whole.counts()
}

/// Argmax counts kept as integers while they are added up (in software
/// double precision on a Cortex-M4F every f64 increment is a library
/// call) and handed out as f64, exactly (S < 2⁵³).
struct Tally([u64; MAX_REPRESENTERS]);

impl Tally {
    const ZERO: Self = Tally([0; MAX_REPRESENTERS]);

    #[inline]
    fn add(&mut self, i: usize) {
        self.0[i & MASK] += 1;
    }

    fn counts(&self) -> [f64; MAX_REPRESENTERS] {
        self.0.map(|c| c as f64)
    }
}

/// Every index into an array of [`MAX_REPRESENTERS`] (a power of two) is
/// masked by this, which changes none (all are below N) and lets the
/// compiler drop the bounds checks.
const MASK: usize = MAX_REPRESENTERS - 1;

/// The representers' whitened cross-covariances: N rows of stride `cap`,
/// `nobs` entries used.
struct Whitened<'a> {
    wr: &'a [f64],
    cap: usize,
    nobs: usize,
}

/// k = cov(f_R, f(x_q)) = k(r_i, x_q) − w(r_i)·w(x_q) (docs/algorithm.md
/// §4.3) into both `a` and `beta`, four at a time from normalised inputs
/// (the same bits as one by one).
#[inline]
fn cross_covariances<P: Posterior>(
    posterior: &P,
    reps: &[f64],
    d: usize,
    whitened: &Whitened<'_>,
    query: &Query<'_>,
    a: &mut [f64],
    beta: &mut [f64],
) {
    let Whitened { wr, cap, nobs } = *whitened;
    let n = a.len();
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
}

/// The lines f_i + β_i t of an evaluation: their slopes β (in an array of
/// [`MAX_REPRESENTERS`], indexed under [`MASK`]), the lines in order of
/// ascending slope (ties by index), and for each line the first and last
/// position in that order of the lines with its slope.
struct Lines<F> {
    slope: [F; MAX_REPRESENTERS],
    order: [u8; MAX_REPRESENTERS],
    from: [u8; MAX_REPRESENTERS],
    to: [u8; MAX_REPRESENTERS],
    n: usize,
}

impl<F: Real> Lines<F> {
    /// The slopes `beta` sorted by insertion (N ≤ 64).
    #[inline]
    fn by_slope(beta: &[F], n: usize) -> Self {
        let n = n.min(MAX_REPRESENTERS);
        let mut slope = [F::ZERO; MAX_REPRESENTERS];
        for (s, &bi) in slope.iter_mut().zip(beta.iter()) {
            *s = bi;
        }
        let mut order = [0u8; MAX_REPRESENTERS];
        for (i, o) in head_mut(&mut order, n).iter_mut().enumerate() {
            *o = i as u8;
        }
        let at =
            |order: &[u8; MAX_REPRESENTERS], r: usize| slope[usize::from(order[r & MASK]) & MASK];
        for i in 1..n {
            let mut j = i;
            // Bound: j ≤ i < N and falls by one per step.
            while j > 0 && at(&order, j - 1) > at(&order, j) {
                order.swap(j - 1, j);
                j -= 1;
            }
        }
        let (mut from, mut to) = ([0u8; MAX_REPRESENTERS], [0u8; MAX_REPRESENTERS]);
        let mut first = 0;
        for r in 0..n {
            if r > 0 && at(&order, r) != at(&order, r - 1) {
                first = r;
            }
            from[usize::from(order[r]) & MASK] = first as u8;
        }
        let mut last = n.saturating_sub(1);
        for r in (0..n).rev() {
            if r + 1 < n && at(&order, r) != at(&order, r + 1) {
                last = r;
            }
            to[usize::from(order[r]) & MASK] = last as u8;
        }
        Lines {
            slope,
            order,
            from,
            to,
            n,
        }
    }
}

/// The standardised outcomes q_j = Φ⁻¹((2j − 1)/(2N_y)), ascending (in
/// storage form), and their ends.
struct Outcomes<'q, F> {
    q: &'q [f64],
    lo: F,
    hi: F,
}

/// e = (a·z + c ξ) / √v: each sample's observation y^(s) − μ_q in units of
/// √v, so that outcome j moves the lines to t = q_j − e (module doc).
#[inline]
fn standardised_deviations<F: Real>(az: &[F; LANES], xb: &[f64], c: F, inv_sv: F) -> [F; LANES] {
    let mut e = [F::ZERO; LANES];
    for ((el, &xi), &azl) in e.iter_mut().zip(xb).zip(az) {
        *el = (azl + c * F::load(xi)) * inv_sv;
    }
    e
}

/// The index of the line on top at each end of the outcome range, all
/// lanes at once: branch-free so that it vectorises, which is why the
/// indices are kept as floats here (the hottest loop of an evaluation;
/// exact, N ≤ 64).
#[inline]
fn top_at_both_ends<F: Real>(
    fb: &[[F; LANES]; MAX_REPRESENTERS],
    beta: &[F],
    outcomes: &Outcomes<'_, F>,
    e: &[F; LANES],
) -> [[F; LANES]; 2] {
    let mut top = [[F::NEG_INFINITY; LANES]; 2];
    let mut arg = [[F::ZERO; LANES]; 2];
    for (i, (fi, &bi)) in head(fb, beta.len()).iter().zip(beta.iter()).enumerate() {
        let index = F::of_index(i);
        for end in 0..2 {
            let q = if end == 0 { outcomes.lo } else { outcomes.hi };
            for lane in 0..LANES {
                let v = fi[lane] + bi * (q - e[lane]);
                let up = v > top[end][lane];
                top[end][lane] = if up { v } else { top[end][lane] };
                arg[end][lane] = if up { index } else { arg[end][lane] };
            }
        }
    }
    arg
}

/// Adds the sample in `lane`, whose top line differs at the two ends of
/// the outcome range (`tops`: line on top at the first and at the last
/// outcome), to the counts of the line on top at each outcome, as
/// differences along the outcomes: one up at the first outcome for the
/// line on top there, and where the top changes at outcome j, one down for
/// the line that leaves and one up for the line that takes over, in row j
/// (a sample costs O(changes) increments rather than N_y, each a library
/// call in software double precision).
///
/// The slope of the line on top never decreases along t (module doc), so
/// each inner outcome scans, in slope order, only the lines from the slope
/// of the top at the previous outcome to that of the top at the last one.
/// Each scan takes the largest rounded value, the lowest index on a tie,
/// as the end test does.
#[inline]
fn envelope_counts<F: Real>(
    lines: &Lines<F>,
    fb: &[[F; LANES]; MAX_REPRESENTERS],
    lane: usize,
    e: F,
    tops: (usize, usize),
    outcomes: &Outcomes<'_, F>,
    counts: &mut [f64],
) {
    let (first, last) = (tops.0 & MASK, tops.1 & MASK);
    let end = usize::from(lines.to[last]);
    let q = outcomes.q;
    let mut top = first;
    for (j, (&qj, counts_j)) in q.iter().zip(rows_mut(counts, lines.n)).enumerate() {
        let next = if j == 0 {
            first
        } else if j + 1 == q.len() {
            last
        } else {
            let t = F::load(qj) - e;
            let mut best = (F::NEG_INFINITY, top);
            let start = usize::from(lines.from[top]);
            for &i in lines.order.get(start..=end).unwrap_or(&[]) {
                let i = usize::from(i) & MASK;
                let v = fb[i][lane] + lines.slope[i] * t;
                if v > best.0 || (v == best.0 && i < best.1) {
                    best = (v, i);
                }
            }
            best.1
        };
        if j == 0 || next != top {
            if j > 0
                && let Some(cnt) = counts_j.get_mut(top)
            {
                *cnt -= 1.0;
            }
            if let Some(cnt) = counts_j.get_mut(next) {
                *cnt += 1.0;
            }
            top = next;
        }
    }
}

/// Σ_j H_j: the entropies of the argmax counts of every outcome. `counts`
/// (N_y rows of N) holds them as differences along the outcomes (see
/// [`walk_envelope`]); each row becomes the samples whose argmax is the
/// same for every outcome (`whole`) plus the running sum of the rows up to
/// it, all integers and so exact.
#[inline]
fn outcome_entropies(counts: &mut [f64], whole: &[f64], clnc: &[f64], s: usize) -> f64 {
    let n = whole.len();
    let mut running = [0.0; MAX_REPRESENTERS];
    copy(head_mut(&mut running, n), whole);
    let mut h = 0.0;
    for counts_j in counts.chunks_exact_mut(n.max(1)) {
        for (cnt, r) in counts_j.iter_mut().zip(running.iter_mut()) {
            *r += *cnt;
            *cnt = *r;
        }
        h += entropy(counts_j, clnc, s);
    }
    h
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
            precision: SamplePrecision::F64,
        }
    }

    /// The base draws of `sz` from `seed`, into a buffer that starts as
    /// NaN: every entry is written.
    fn base_of(sz: &EsSizes, seed: u64) -> Vec<f64> {
        let mut base = std::vec![f64::NAN; sz.base_len()];
        fill_base(sz, &mut Rng::new(seed, 0), &mut base).unwrap();
        base
    }

    /// Base draws from `seed` and a core with whitened representers `reps`.
    struct Prepared {
        base: Vec<f64>,
        core: Vec<f64>,
        wr: Vec<f64>,
    }

    fn prepared(gp: &DenseGp, sz: &EsSizes, reps: &[Vec<f64>], seed: u64) -> Prepared {
        let base = base_of(sz, seed);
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
        es_kept(gp, sz, p, &[], x)
    }

    /// ES at `x` reading the samples `kept` (empty: regenerated).
    fn es_kept(gp: &DenseGp, sz: &EsSizes, p: &Prepared, kept: &[f64], x: &[f64]) -> f64 {
        let mut w = std::vec![0.0; sz.capacity.max(1)];
        let (_, var) = mean_variance(gp, x, &mut w).unwrap();
        let mut work = std::vec![0.0; sz.eval_work_len()];
        let q = Query { x, w: &w, var };
        let context = PreparedContext {
            core: &p.core,
            wr: &p.wr,
            kept,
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

    /// The tests' usual setup on `gp` (of `capacity` observations): `n`
    /// representers on the slice ([`slice_reps`]), sizes with `s` samples,
    /// and those prepared from `seed`.
    fn on_slice(
        gp: &DenseGp,
        (n, s, capacity): (usize, usize, usize),
        seed: u64,
    ) -> (Vec<Vec<f64>>, EsSizes, Prepared) {
        let reps = slice_reps(n);
        let sz = sizes(n, s, capacity);
        let p = prepared(gp, &sz, &reps, seed);
        (reps, sz, p)
    }

    #[test]
    fn es_matches_a_brute_force_refit_of_the_dense_gp() {
        let gp = DenseGp::toy(2, 6, 5);
        let (reps, sz, p) = on_slice(&gp, (6, 40_000, 6), 1);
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

    /// `sz` in `precision`.
    fn in_precision(sz: &EsSizes, precision: SamplePrecision) -> EsSizes {
        EsSizes { precision, ..*sz }
    }

    #[test]
    fn kept_samples_give_the_bits_of_regenerated_ones() {
        let gp = DenseGp::toy(2, 9, 6);
        // 7 representers and 1001 samples: odd sizes, a partial last block.
        let reps = slice_reps(7);
        for precision in [SamplePrecision::F64, SamplePrecision::F32] {
            let sz = in_precision(&sizes(7, 1001, 9), precision);
            let p = prepared(&gp, &sz, &reps, 4);
            let mut core = p.core.clone();
            let mut kept = std::vec![f64::NAN; sz.samples_len()];
            let mut work = std::vec![0.0; sz.prepare_work_len()];
            prepare_core(&gp, &sz, &p.base, &mut core, &p.wr, &mut work, &mut kept).unwrap();
            assert_eq!(core, p.core, "keeping samples changes nothing else");
            if precision == SamplePrecision::F32 {
                // Storage form: an f32's bits in the low half.
                let single = |k: &f64| k.to_bits() >> 32 == 0 && f32::load(*k).is_finite();
                assert!(kept.iter().all(single), "kept samples are f32 bit patterns");
            }
            for x in [[0.4, 0.3], [0.1, 0.9], [0.45, 0.52]] {
                let with = es_kept(&gp, &sz, &p, &kept, &x);
                let without = es_at(&gp, &sz, &p, &x);
                assert!(with > 0.0);
                assert_eq!(with.to_bits(), without.to_bits(), "x={x:?} {precision:?}");
            }
        }
    }

    #[test]
    fn f32_samples_move_es_far_less_than_its_monte_carlo_error() {
        let gp = DenseGp::toy(2, 10, 7);
        let reps = slice_reps(10);
        let sz64 = sizes(10, 1000, 10);
        let sz32 = in_precision(&sz64, SamplePrecision::F32);
        let grid: Vec<[f64; 2]> = (0..144)
            .map(|g| [(g / 12) as f64 / 11.0, (g % 12) as f64 / 11.0])
            .collect();
        let (p64, p32) = (
            prepared(&gp, &sz64, &reps, 5),
            prepared(&gp, &sz32, &reps, 5),
        );
        let (mut worst, mut sum) = (0.0f64, 0.0);
        for x in &grid {
            let d = (es_at(&gp, &sz32, &p32, x) - es_at(&gp, &sz64, &p64, x)).abs();
            worst = worst.max(d);
            sum += d;
        }
        // The Monte Carlo error: the largest standard deviation of F64's
        // values over 20 seeds at 12 of the points.
        let mut spread = 0.0f64;
        for x in grid.iter().step_by(13) {
            let v: Vec<f64> = (10..30)
                .map(|seed| es_at(&gp, &sz64, &prepared(&gp, &sz64, &reps, seed), x))
                .collect();
            let m = v.iter().sum::<f64>() / v.len() as f64;
            let var = v.iter().map(|a| (a - m) * (a - m)).sum::<f64>() / (v.len() - 1) as f64;
            spread = spread.max(var.sqrt());
        }
        // Measured: worst 2.0e-4 (a few argmaxes flipped at near-ties),
        // mean 3.7e-6, against a standard error of 2.2e-2.
        let mean = sum / grid.len() as f64;
        assert!(worst < spread / 20.0, "worst {worst:e}, error {spread:e}");
        assert!(mean < spread / 1000.0, "mean {mean:e}, error {spread:e}");
    }

    #[test]
    fn es_is_zero_where_a_query_is_uncorrelated_with_the_representers() {
        let gp = DenseGp::toy(2, 6, 5);
        let (_, sz, p) = on_slice(&gp, (5, 2000, 6), 2);
        // exp(−r²/2) underflows to 0 hundreds of length scales away.
        assert_eq!(es_at(&gp, &sz, &p, &[300.0, 300.0]), 0.0);
    }

    #[test]
    fn shortcut_argmax_and_matheron_update_equal_a_full_scan_with_the_same_draws() {
        let gp = DenseGp::toy(2, 10, 7);
        let n = 8;
        let (reps, sz, p) = on_slice(&gp, (n, 3000, 10), 3);
        let sz32 = in_precision(&sz, SamplePrecision::F32);
        let p32 = prepared(&gp, &sz32, &reps, 3);
        let (s, ny) = (sz.n_samples, sz.n_outcomes);
        let bs = sz.base_plan().view(&p.base).unwrap();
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
            // In f32 no argmax of these 3000 draws flips (measured: the
            // same counts, values within 5e-16).
            let got32 = es_at(&gp, &sz32, &p32, &x);
            assert!(
                (got32 - want).abs() < 1e-9,
                "x={x:?}: {got32} vs {want} (F32)"
            );
        }
    }

    #[test]
    fn the_plans_count_what_the_sizes_counted_by_hand() {
        for (n, s, cap) in [(1, 1, 0), (6, 40_000, 6), (7, 1001, 9), (20, 1000, 100)] {
            let sz = sizes(n, s, cap);
            let (d, ny, z) = (2, 10, s.div_ceil(LANES) * LANES * n);
            assert_eq!(sz.core_len(), n * (d + 1 + n) + 1);
            assert_eq!(sz.base_len(), z + 2 * s + 1 + ny);
            assert_eq!(sz.samples_len(), z);
            assert_eq!(sz.prepare_work_len(), n * n);
            assert_eq!(sz.eval_work_len(), cap.max(1) + 2 * n + ny * n);
            assert_eq!(sz.value_work_len(), 2 * n + ny * n);
        }
    }

    #[test]
    fn base_normals_fill_the_samples_in_order_and_zero_the_lanes_past_the_last() {
        // 1001 samples: the last block has one sample and seven empty lanes.
        let (n, s) = (3, 1001);
        let sz = sizes(n, s, 1);
        let base = base_of(&sz, 5);
        let b = sz.base_plan().view(&base).unwrap();
        // The same stream, read by hand: N normals per sample, then ξ.
        let mut rng = Rng::new(5, 0);
        for smp in 0..s.div_ceil(LANES) * LANES {
            for k in 0..n {
                let at = (smp / LANES) * n * LANES + k * LANES + smp % LANES;
                let want = if smp < s { rng.normal() } else { 0.0 };
                assert_eq!(b.z[at].to_bits(), want.to_bits(), "sample {smp}, k {k}");
            }
        }
        for (smp, &xi) in b.xi.iter().enumerate() {
            assert_eq!(xi.to_bits(), rng.normal().to_bits(), "ξ of sample {smp}");
        }
    }

    #[test]
    fn sizes_are_accepted_up_to_their_limits_and_refused_past_them() {
        let ok = |sz: &EsSizes, nobs: usize| {
            let wr = std::vec![0.0; sz.whitened_len()];
            check_sizes(sz, nobs, &wr)
        };
        let base = sizes(3, 8, 4);
        let n_at = |n| EsSizes {
            n_representers: n,
            ..base
        };
        let d_at = |d| EsSizes {
            input_dim: d,
            ..base
        };
        let no_outcomes = EsSizes {
            n_outcomes: 0,
            ..base
        };
        let (n, d) = ("n_representers", "input_dim");
        for (sz, accepted, field) in [
            (n_at(0), false, n),
            (n_at(1), true, n),
            (n_at(MAX_REPRESENTERS), true, n),
            (n_at(MAX_REPRESENTERS + 1), false, n),
            (d_at(0), false, d),
            (d_at(1), true, d),
            (d_at(MAX_DIM), true, d),
            (d_at(MAX_DIM + 1), false, d),
            (no_outcomes, false, "n_outcomes"),
        ] {
            let refusal = (!accepted).then_some(Error::InvalidConfig(field));
            assert_eq!(ok(&sz, 4).err(), refusal, "{sz:?}");
        }
        // At most `capacity` observations; fewer are fine.
        assert!(ok(&base, 0).is_ok());
        assert_eq!(ok(&base, 5), Err(Error::CapacityExhausted));
        // The whitened representers: N rows of stride capacity, no fewer.
        let wr = std::vec![0.0; base.whitened_len() + 1];
        assert!(check_sizes(&base, 4, &wr).is_ok());
        assert_eq!(
            check_sizes(&base, 4, &wr[..base.whitened_len() - 1]),
            Err(Error::BufferTooSmall {
                required: 12,
                provided: 11
            })
        );
    }

    #[test]
    fn value_refuses_a_short_query_vector_or_scratch_and_takes_longer_ones() {
        let gp = DenseGp::toy(2, 6, 5);
        // Capacity 9 for 6 observations: buffers longer than needed.
        let (_, sz, p) = on_slice(&gp, (5, 64, 9), 2);
        let x = [0.4, 0.45];
        let mut w = std::vec![0.0; 9];
        let (_, var) = mean_variance(&gp, &x, &mut w).unwrap();
        let context = PreparedContext {
            core: &p.core,
            wr: &p.wr,
            kept: &[],
        };
        let mut work = std::vec![0.0; sz.value_work_len()];
        let at = |w: &[f64], work: &mut [f64]| {
            let q = Query { x: &x, w, var };
            value(&gp, &sz, &p.base, &context, &q, work)
        };
        let want = at(&w, &mut work).unwrap();
        assert_eq!(at(&w[..6], &mut work).unwrap().to_bits(), want.to_bits());
        assert_eq!(
            at(&w[..5], &mut work),
            Err(Error::BufferTooSmall {
                required: 6,
                provided: 5
            })
        );
        let short = sz.value_work_len() - 1;
        assert!(matches!(
            at(&w, &mut work[..short]),
            Err(Error::BufferTooSmall { .. })
        ));
    }

    #[test]
    fn non_finite_representer_means_are_refused() {
        assert_eq!(finite_means(&[0.0, -1e308, 1e308]), Ok(()));
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            assert_eq!(finite_means(&[0.0, bad]), Err(Error::NumericalFailure));
        }
    }

    #[test]
    fn cross_covariances_are_the_dense_posterior_covariances_for_every_n_to_ten() {
        // Up to ten representers: blocks of four and every remainder.
        let gp = DenseGp::toy(2, 6, 5);
        let x = [0.45, 0.3];
        let mut w = std::vec![0.0; 6];
        let (_, var) = mean_variance(&gp, &x, &mut w).unwrap();
        for n in 1..=10 {
            let (reps, _, p) = on_slice(&gp, (n, 8, 6), 0);
            let whitened = Whitened {
                wr: &p.wr,
                cap: 6,
                nobs: 6,
            };
            let q = Query { x: &x, w: &w, var };
            let (mut a, mut beta) = (std::vec![0.0; n], std::vec![0.0; n]);
            cross_covariances(&gp, &p.core[..2 * n], 2, &whitened, &q, &mut a, &mut beta);
            let mut pts = reps.clone();
            pts.push(x.to_vec());
            let (_, cov) = gp.joint(&pts);
            for i in 0..n {
                let want = cov[i * (n + 1) + n];
                assert!(
                    (a[i] - want).abs() < 1e-12,
                    "N = {n}, i = {i}: {} vs {want}",
                    a[i]
                );
                assert_eq!(a[i].to_bits(), beta[i].to_bits());
            }
        }
    }

    #[test]
    fn lines_are_ordered_by_slope_then_index_with_the_run_of_each_slope() {
        let mut rng = Rng::new(11, 0);
        for n in [1, 2, 7, 20, MAX_REPRESENTERS] {
            // Slopes from four values: many ties, in no order.
            let beta: Vec<f64> = (0..n)
                .map(|_| [0.5, -1.0, 0.0, 2.0][rng.below(4)])
                .collect();
            let lines = Lines::by_slope(&beta, n);
            let mut want: Vec<usize> = (0..n).collect();
            want.sort_by(|&i, &j| beta[i].total_cmp(&beta[j]).then(i.cmp(&j)));
            let order: Vec<usize> = lines.order[..n].iter().map(|&i| usize::from(i)).collect();
            assert_eq!(order, want, "N = {n}");
            for i in 0..n {
                let run: Vec<usize> = (0..n).filter(|&r| beta[want[r]] == beta[i]).collect();
                assert_eq!(usize::from(lines.from[i]), run[0], "N = {n}, line {i}");
                assert_eq!(
                    usize::from(lines.to[i]),
                    run[run.len() - 1],
                    "N = {n}, line {i}"
                );
            }
        }
    }

    /// Lines with intercepts `f` in lane 0 of a block.
    fn lines_of(f: &[f64]) -> [[f64; LANES]; MAX_REPRESENTERS] {
        let mut fb = [[0.0; LANES]; MAX_REPRESENTERS];
        for (row, &fi) in fb.iter_mut().zip(f) {
            row[0] = fi;
        }
        fb
    }

    /// Three outcomes, at t = −1, 0 and 1 for a sample with e = 0.
    const UNIT_OUTCOMES: [f64; 3] = [-1.0, 0.0, 1.0];

    #[test]
    fn equal_lines_go_to_the_lowest_index_at_both_ends() {
        let fb = lines_of(&[0.0, 1.0, 1.0, -1.0]);
        let beta = [0.0, 0.5, 0.5, 2.0];
        let outcomes = Outcomes {
            q: &UNIT_OUTCOMES,
            lo: -1.0,
            hi: 1.0,
        };
        let arg = top_at_both_ends(&fb, &beta, &outcomes, &[0.0; LANES]);
        // t = −1: 0, 0.5, 0.5, −3; t = 1: 0, 1.5, 1.5, 1.
        assert_eq!((arg[0][0].index(), arg[1][0].index()), (1, 1));
    }

    #[test]
    fn an_inner_outcome_where_lines_tie_counts_for_the_lowest_index() {
        // All three lines meet at t = 0; line 1 is on top at t = −1 and
        // line 2 at t = 1, and line 0 lies between them in slope order.
        let fb = lines_of(&[0.0, 0.0, 0.0]);
        let beta = [0.0, -1.0, 1.0];
        let lines = Lines::by_slope(&beta, 3);
        let outcomes = Outcomes {
            q: &UNIT_OUTCOMES,
            lo: -1.0,
            hi: 1.0,
        };
        let mut counts = [0.0; 9];
        envelope_counts(&lines, &fb, 0, 0.0, (1, 2), &outcomes, &mut counts);
        // Differences along the outcomes: line 1 at t = −1, line 0 takes
        // over at t = 0, line 2 at t = 1.
        assert_eq!(counts, [0.0, 1.0, 0.0, 1.0, -1.0, 0.0, -1.0, 0.0, 1.0]);
    }

    #[test]
    fn base_counts_give_a_tie_in_every_sample_to_the_lower_index() {
        // Two representers with the same mean and the same row of L: the
        // same value in every sample.
        let sz = sizes(2, 24, 1);
        let base = base_of(&sz, 3);
        let b = sz.base_plan().view(&base).unwrap();
        let factor = Factor {
            mean: &[0.5, 0.5],
            chol: &[1.0, 0.0, 1.0, 0.0],
        };
        let mut scratch = [0.0; 4];
        let counts = base_counts::<f64>(&factor, &b, 2, &mut [], &mut scratch);
        assert_eq!(&counts[..2], &[24.0, 0.0]);
    }

    #[test]
    fn midpoint_grid_and_entropy_table_are_filled() {
        let sz = sizes(3, 50, 1);
        let base = base_of(&sz, 0);
        let b = sz.base_plan().view(&base).unwrap();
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
