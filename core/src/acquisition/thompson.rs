//! Representer points by discretised Thompson sampling (Metzen 2015, §III;
//! docs/algorithm.md §4.1): draw `n_trial_points` uniform θ in the
//! parameter box, draw joint posterior samples of f(s, ·) over them, keep
//! each sample's argmax.
//!
//! Cost. A dense sampler factorises the m × m posterior covariance
//! C = K_TT − W_Tᵀ W_T (W_T = L⁻¹ K_XT) in O(m³) per draw. Here the draws of
//! one context share one trial set, and C is factorised once by a pivoted
//! Cholesky C ≈ G Gᵀ (Harbrecht, Peters & Schneider 2012) of rank
//! r ≤ `max_rank`, stopped when every residual variance is at most
//! `RELATIVE_TOLERANCE` × the largest posterior variance on the trial set.
//! Pivots are taken in batches from the 8 largest residuals, each kept only
//! while its updated residual is at least half the largest of the pass
//! (relaxed greedy pivoting): one pass over W_T and G then serves several
//! columns, and those passes, not the arithmetic, bound the cost. A draw is f = μ_T + G z + diag(R)^{1/2} ξ with z, ξ
//! standard normal: adding the residual diagonal R = diag(C − G Gᵀ) keeps
//! every marginal variance exact, and each covariance entry is off by at
//! most max R (Cauchy–Schwarz on the positive semi-definite remainder).
//! Work: m·n²/2 for W_T, r·m·(n + r) for G, N_θ·m·r for the draws.
//!
//! Deliberate differences to the reference code, which draws a fresh trial
//! set per draw and samples exactly: one shared set keeps each draw's trial
//! points uniform in the box but makes the draws share them, and the
//! low-rank factor above approximates the joint law (marginal variances
//! exact, covariances off by at most the largest residual), so a
//! representer's distribution is close to the reference's, not equal. Two
//! draws may pick the same point; a draw whose argmax is already a
//! representer takes its best point not yet chosen, so the N_θ
//! representers are distinct (their joint covariance stays regular).

use crate::bounds::Bounds;
use crate::linalg::{dot, dots};
use crate::plan::{Flags, Plan, regions};
use crate::posterior::whiten_rows;
use crate::random::Rng;
use crate::slices::{head, row, rows, rows_mut};
use crate::{Error, MAX_DIM, Posterior};

/// Pivoted Cholesky stops once every residual variance is below this share
/// of the largest posterior variance over the trial points.
pub const RELATIVE_TOLERANCE: f64 = 1e-8;

/// Pivot columns computed per pass over the trial points' whitened rows:
/// the pass is bound by memory traffic (m × (n + r) values), not arithmetic.
const BATCH: usize = 8;

/// Sizes of one Thompson-sampling run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ThompsonConfig {
    /// Input dimension d = context + parameter dimensions.
    pub input_dim: usize,
    /// Number of leading inputs that form the (fixed) context.
    pub context_dim: usize,
    /// Largest number of observations the posterior may hold.
    pub capacity: usize,
    /// Uniform trial points per context (500 in the paper).
    pub n_trial_points: usize,
    /// Draws, i.e. representers (N_θ = 20 in the paper).
    pub n_draws: usize,
    /// Largest rank of the pivoted Cholesky factor.
    pub max_rank: usize,
}

impl ThompsonConfig {
    /// f64 elements of scratch that [`representers`] needs (saturating, so
    /// an impossible size fails as a too-small buffer, never wraps): the
    /// run's plan at `capacity` observations and rank `max_rank`.
    pub fn work_len(&self) -> usize {
        WorkPlan {
            m: self.n_trial_points,
            d: self.input_dim,
            n: self.capacity,
            rmax: self.max_rank,
        }
        .required_len()
    }

    /// The plan of a run on `n` observations (at most `capacity`, so within
    /// [`ThompsonConfig::work_len`]), the rank capped at the trial points.
    fn plan(&self, n: usize) -> WorkPlan {
        WorkPlan {
            m: self.n_trial_points,
            d: self.input_dim,
            n,
            rmax: self.max_rank.min(self.n_trial_points),
        }
    }
}

/// What the factorisation achieved.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ThompsonReport {
    /// Rank r of the pivoted Cholesky factor.
    pub rank: usize,
    /// Largest residual variance left on the diagonal, relative to the
    /// largest posterior variance over the trial points.
    pub relative_residual: f64,
}

/// Writes `n_draws` distinct representers (full inputs (s, θ), row-major
/// n_draws × input_dim) for the context `context` into `out`.
///
/// Errors: inconsistent sizes or bounds, a posterior of another dimension or
/// with more observations than `capacity`, short buffers, a non-finite value
/// from the posterior.
pub fn representers<P: Posterior>(
    posterior: &P,
    config: &ThompsonConfig,
    context: &[f64],
    params: Bounds<'_>,
    rng: &mut Rng,
    work: &mut [f64],
    out: &mut [f64],
) -> Result<ThompsonReport, Error> {
    let d = config.input_dim;
    let ds = config.context_dim;
    let m = config.n_trial_points;
    let n = posterior.len();
    if d == 0 || d > MAX_DIM {
        return Err(Error::InvalidConfig("input_dim"));
    }
    if posterior.input_dim() != d || context.len() != ds || ds > d {
        return Err(Error::DimensionMismatch {
            expected: d,
            found: posterior.input_dim(),
        });
    }
    let (param_lower, param_upper) = (params.lower(), params.upper());
    if param_lower.len() != d - ds || param_upper.len() != d - ds {
        return Err(Error::DimensionMismatch {
            expected: d - ds,
            found: param_lower.len(),
        });
    }
    if n > config.capacity {
        return Err(Error::CapacityExhausted);
    }
    if config.n_draws > m || config.n_draws == 0 {
        return Err(Error::InvalidConfig("n_representers"));
    }
    // Each buffer against its own length, so the error names the short one.
    for (required, provided) in [
        (config.work_len(), work.len()),
        (config.n_draws.saturating_mul(d), out.len()),
    ] {
        if provided < required {
            return Err(Error::BufferTooSmall { required, provided });
        }
    }
    let mut parts = split_work(config, n, work)?;
    for x in parts.xt.chunks_exact_mut(d.max(1)).take(m) {
        let (xc, xp) = x.split_at_mut(ds.min(x.len()));
        for (v, c) in xc.iter_mut().zip(context) {
            *v = *c;
        }
        for (v, (&lo, &hi)) in xp.iter_mut().zip(param_lower.iter().zip(param_upper)) {
            *v = rng.uniform_in(lo, hi);
        }
    }
    let (rank, relative_residual) = factorise(posterior, config, &mut parts)?;
    draw(config, parts, rank, rng, out)?;
    Ok(ThompsonReport {
        rank,
        relative_residual,
    })
}

/// [`Parts`] carved from a buffer.
pub(crate) type Work<'w> = Parts<&'w mut [f64], Flags<'w>>;

/// The layout of [`Parts`]: m trial points in d dimensions, n observations,
/// rank at most `rmax`.
struct WorkPlan {
    m: usize,
    d: usize,
    n: usize,
    rmax: usize,
}

regions! {
    /// The scratch of one run: trial points (m × d) and the same in the
    /// model's normalised coordinates, their whitened cross-covariances
    /// (m × n), means, residual variances, chosen flags, the factor G
    /// (m × max_rank) and one draw's normals.
    pub(crate) struct Parts<R, F> = WorkPlan |plan, a|
        let WorkPlan { m, d, n, rmax } = *plan;
    {
        pub xt: R = a.take_matrix(m, d)?,
        pub ut: R = a.take_matrix(m, d)?,
        pub wt: R = a.take_matrix(m, n)?,
        pub mu: R = a.take(m)?,
        pub resid: R = a.take(m)?,
        pub chosen: F = a.take_flags(m)?,
        pub g: R = a.take_matrix(m, rmax)?,
        pub z: R = a.take(rmax.max(1))?,
    }
}

/// The parts of a run on `n` observations, carved from `work`.
/// Err(BufferTooSmall) if `work` is shorter than they are.
pub(crate) fn split_work<'w>(
    config: &ThompsonConfig,
    n: usize,
    work: &'w mut [f64],
) -> Result<Work<'w>, Error> {
    config.plan(n).carve(work)
}

/// Whitens the trial points in `parts.xt` and factorises their posterior
/// covariance: G (rank r) into `parts.g`, residual variances into
/// `parts.resid`. Returns r and the largest residual relative to the
/// largest posterior variance.
pub(crate) fn factorise<P: Posterior>(
    posterior: &P,
    config: &ThompsonConfig,
    parts: &mut Work<'_>,
) -> Result<(usize, f64), Error> {
    let (m, d, n) = (config.n_trial_points, config.input_dim, posterior.len());
    let rmax = config.max_rank.min(m);
    if d == 0 || d > MAX_DIM {
        return Err(Error::InvalidConfig("input_dim"));
    }
    let Parts {
        xt,
        ut,
        wt,
        mu,
        resid,
        g,
        ..
    } = parts;
    for (x, u) in rows(xt, d).zip(rows_mut(ut, d)).take(m) {
        for (ui, vi) in u.iter_mut().zip(head(&posterior.normalise(x), d)) {
            *ui = *vi;
        }
    }
    whiten_rows(posterior, xt, d, wt, n, mu)?;
    let largest = posterior_variances(posterior, ut, wt, mu, resid, (d, n, m))?;
    // Pivoted Cholesky of C = K_TT − W_Tᵀ W_T, up to BATCH columns per pass.
    let tol = RELATIVE_TOLERANCE * largest;
    let mut rank = 0;
    // Bound: each pass adds a member to the rank or stops (below), so at
    // most rmax passes.
    while rank < rmax {
        let (piv, np) = candidates(resid, BATCH.min(rmax - rank), tol);
        // The candidates are entries of `resid` (argmax_excluding).
        let (Some(&top), true) = (resid.get(piv[0]), np > 0) else {
            break;
        };
        let trials = TrialRows {
            ut,
            wt,
            g,
            d,
            n,
            rmax,
            rank,
        };
        let batch = Batch::of(posterior, &trials, head(&piv, np), top, tol);
        let dims = (d, n, rmax);
        member_columns(posterior, (ut, wt, g), dims, &batch, rank, resid);
        let cols = head(&batch.members, batch.len);
        for &p in cols {
            if let Some(r) = resid.get_mut(p) {
                *r = 0.0;
            }
        }
        if cols.is_empty() {
            break;
        }
        rank += cols.len();
    }
    let residual = resid.iter().fold(0.0f64, |a, &b| a.max(b));
    Ok((
        rank,
        if largest > 0.0 {
            residual / largest
        } else {
            0.0
        },
    ))
}

/// The posterior variances C_tt = k(t, t) − w_t·w_t (clamped at 0) of the
/// trial points into `resid`, the residuals of the empty factor; returns
/// the largest. Err(NumericalFailure) on a non-finite mean or variance.
fn posterior_variances<P: Posterior>(
    posterior: &P,
    ut: &[f64],
    wt: &[f64],
    mu: &[f64],
    resid: &mut [f64],
    (d, n, m): (usize, usize, usize),
) -> Result<f64, Error> {
    let mut largest: f64 = 0.0;
    let trials = rows(ut, d).zip(mu.iter().zip(resid.iter_mut()));
    for (t, (u, (mu_t, resid_t))) in trials.enumerate().take(m) {
        let w = row(wt, t, n, n);
        *resid_t = (posterior.prior_covariance_normalised(u, u) - dot(w, w)).max(0.0);
        if !(mu_t.is_finite() && resid_t.is_finite()) {
            return Err(Error::NumericalFailure);
        }
        largest = largest.max(*resid_t);
    }
    Ok(largest)
}

/// A pass's candidate pivots: the (at most `want`) largest residual
/// variances above `tol`, largest first, and their number.
fn candidates(resid: &[f64], want: usize, tol: f64) -> ([usize; BATCH], usize) {
    let mut piv = [0usize; BATCH];
    let mut np = 0;
    // Bound: np rises by one per step up to want ≤ BATCH.
    while np < want.min(BATCH) {
        let (p, dp) = argmax_excluding(resid, head(&piv, np));
        if dp <= tol {
            break;
        }
        piv[np] = p;
        np += 1;
    }
    (piv, np)
}

/// The candidates of a pass that join the factor, with the Cholesky factor
/// of their residual covariance S (row a of `small` is member a's row).
struct Batch {
    small: [[f64; BATCH]; BATCH],
    /// The members' trial points.
    members: [usize; BATCH],
    len: usize,
}

impl Batch {
    /// A small pivoted Cholesky of the candidates' residual covariance S: a
    /// candidate joins while its updated residual exceeds `tol` and is at
    /// least half the largest residual of the pass, `top` (relaxed greedy
    /// pivoting, Harbrecht et al. 2012: a batch of near-duplicates cannot
    /// fill the rank), so full columns are computed only for members.
    fn of<P: Posterior>(
        posterior: &P,
        trials: &TrialRows<'_>,
        piv: &[usize],
        top: f64,
        tol: f64,
    ) -> Self {
        let mut small = [[0.0; BATCH]; BATCH];
        let mut members = [0usize; BATCH];
        let mut nm = 0;
        for &pj in piv {
            // Row of the candidate in the small factor.
            let mut lj = [0.0; BATCH];
            for (a, (sa, &pa)) in small.iter().zip(&members).take(nm).enumerate() {
                let mut v = residual_covariance(posterior, trials, pj, pa);
                for (lb, sab) in lj.iter().zip(sa).take(a) {
                    v -= lb * sab;
                }
                if let (Some(la), Some(&saa)) = (lj.get_mut(a), sa.get(a)) {
                    *la = v / saa;
                }
            }
            let dj = residual_covariance(posterior, trials, pj, pj)
                - lj.iter().take(nm).map(|v| v * v).sum::<f64>();
            if dj > tol && dj >= 0.5 * top {
                // nm ≤ the candidates before this one < BATCH.
                if let (Some(l), Some(s), Some(mem)) =
                    (lj.get_mut(nm), small.get_mut(nm), members.get_mut(nm))
                {
                    *l = libm::sqrt(dj);
                    *s = lj;
                    *mem = pj;
                    nm += 1;
                }
            }
        }
        Batch {
            small,
            members,
            len: nm,
        }
    }
}

/// C_ip − G_i·G_p, one residual covariance (the bits of
/// [`residual_covariances`]).
fn residual_covariance<P: Posterior>(
    posterior: &P,
    trials: &TrialRows<'_>,
    i: usize,
    p: usize,
) -> f64 {
    posterior.prior_covariance_normalised(trials.u(i), trials.u(p))
        - dot(trials.w(i), trials.w(p))
        - dot(trials.g(i), trials.g(p))
}

/// The batch members' columns rank.. of G in one pass over the trial
/// points' rows: G_ia = (C_ia − G_i·G_a − Σ_{b<a} G_ib S_ab) / S_aa, and
/// each residual variance R_i less G_ia² (clamped at 0).
fn member_columns<P: Posterior>(
    posterior: &P,
    (ut, wt, g): (&[f64], &[f64], &mut [f64]),
    (d, n, rmax): (usize, usize, usize),
    batch: &Batch,
    rank: usize,
    resid: &mut [f64],
) {
    let cols = head(&batch.members, batch.len);
    for (i, resid_i) in resid.iter_mut().enumerate() {
        let mut r = [0.0; BATCH];
        // Borrowed anew for each i: row i of `g` is written below.
        let trials = TrialRows {
            ut,
            wt,
            g,
            d,
            n,
            rmax,
            rank,
        };
        residual_covariances(posterior, &trials, i, cols, &mut r);
        let mut gi = [0.0; BATCH];
        for (a, (sa, &ra)) in batch.small.iter().zip(&r).take(cols.len()).enumerate() {
            let mut v = ra;
            for (gb, sab) in gi.iter().zip(sa).take(a) {
                v -= gb * sab;
            }
            if let (Some(ga), Some(&saa)) = (gi.get_mut(a), sa.get(a)) {
                *ga = v / saa;
            }
        }
        let gi_row = g
            .get_mut(i.saturating_mul(rmax)..)
            .and_then(|r| r.get_mut(rank..))
            .unwrap_or(&mut []);
        for (slot, &ga) in gi_row.iter_mut().zip(&gi).take(cols.len()) {
            *slot = ga;
            *resid_i = (*resid_i - ga * ga).max(0.0);
        }
    }
}

/// The trial points' rows a residual covariance reads: normalised inputs
/// `ut` (rows of d), whitened cross-covariances `wt` (rows of n) and the
/// pivoted factor `g` so far (rows of stride `rmax`, `rank` columns used).
struct TrialRows<'a> {
    ut: &'a [f64],
    wt: &'a [f64],
    g: &'a [f64],
    d: usize,
    n: usize,
    rmax: usize,
    rank: usize,
}

impl TrialRows<'_> {
    /// Trial point t in normalised coordinates.
    #[inline]
    fn u(&self, t: usize) -> &[f64] {
        row(self.ut, t, self.d, self.d)
    }

    /// w_t, trial point t's whitened cross-covariance.
    #[inline]
    fn w(&self, t: usize) -> &[f64] {
        row(self.wt, t, self.n, self.n)
    }

    /// G_t, trial point t's row of the factor so far.
    #[inline]
    fn g(&self, t: usize) -> &[f64] {
        row(self.g, t, self.rmax, self.rank)
    }
}

/// The residual covariances C_ij − G_i·G_j (C = K_TT − W_Tᵀ W_T, G of rank
/// `rank`) of trial point i with the trial points `cols`, into `out`: each
/// bit for bit as one at a time (k − w_i·w_j − g_i·g_j), four columns per
/// pass over row i ([`dots`]).
fn residual_covariances<P: Posterior>(
    posterior: &P,
    trials: &TrialRows<'_>,
    i: usize,
    cols: &[usize],
    out: &mut [f64],
) {
    let u = |t: usize| trials.u(t);
    let w = |t: usize| trials.w(t);
    let gr = |t: usize| trials.g(t);
    let mut quads = cols.chunks_exact(4);
    let mut outs = out.chunks_exact_mut(4);
    for (p, o) in (&mut quads).zip(&mut outs) {
        let &[p0, p1, p2, p3] = p else {
            continue;
        };
        let ww = dots(w(i), [w(p0), w(p1), w(p2), w(p3)]);
        let gg = dots(gr(i), [gr(p0), gr(p1), gr(p2), gr(p3)]);
        let kk = posterior.prior_covariance_normalised4(u(i), [u(p0), u(p1), u(p2), u(p3)]);
        for (ok, ((kk, ww), gg)) in o.iter_mut().zip(kk.iter().zip(&ww).zip(&gg)) {
            *ok = kk - ww - gg;
        }
    }
    let rest = quads.remainder();
    let done = cols.len() - rest.len();
    let (ww, gg): ([f64; 3], [f64; 3]) = match *rest {
        [p] => {
            let (ww, gg) = (dots(w(i), [w(p)]), dots(gr(i), [gr(p)]));
            ([ww[0], 0.0, 0.0], [gg[0], 0.0, 0.0])
        }
        [p, q] => {
            let (ww, gg) = (dots(w(i), [w(p), w(q)]), dots(gr(i), [gr(p), gr(q)]));
            ([ww[0], ww[1], 0.0], [gg[0], gg[1], 0.0])
        }
        [p, q, r] => (
            dots(w(i), [w(p), w(q), w(r)]),
            dots(gr(i), [gr(p), gr(q), gr(r)]),
        ),
        _ => ([0.0; 3], [0.0; 3]),
    };
    let tail = rest.iter().zip(out.iter_mut().skip(done));
    for ((&p, o), (ww, gg)) in tail.zip(ww.iter().zip(&gg)) {
        *o = posterior.prior_covariance_normalised(u(i), u(p)) - ww - gg;
    }
}

/// N_θ draws f = μ + G z + √R ξ over the factorised trial set; each keeps
/// its best point not yet chosen and writes it to `out`.
pub(crate) fn draw(
    config: &ThompsonConfig,
    parts: Work<'_>,
    rank: usize,
    rng: &mut Rng,
    out: &mut [f64],
) -> Result<(), Error> {
    let (m, d) = (config.n_trial_points, config.input_dim);
    let rmax = config.max_rank.min(m);
    let Parts {
        xt,
        mu,
        resid,
        chosen,
        g,
        z,
        ..
    } = parts;
    let draws = config.n_draws;
    if d == 0 || out.len() < draws.saturating_mul(d) {
        return Err(Error::BufferTooSmall {
            required: draws.saturating_mul(d),
            provided: out.len(),
        });
    }
    let provided = z.len();
    let z = z.get_mut(..rank).ok_or(Error::BufferTooSmall {
        required: rank,
        provided,
    })?;
    let mut chosen = chosen;
    chosen.clear();
    for out_r in out.chunks_exact_mut(d.max(1)).take(draws) {
        for v in z.iter_mut() {
            *v = rng.normal();
        }
        let z: &[f64] = z;
        let mut best = (0usize, f64::NEG_INFINITY);
        let gr = |t: usize| row(g, t, rmax, rank);
        // G z four rows per pass over z; the normals still in row order.
        let mut gz = [0.0; 4];
        for (t, (&mu_t, &resid_t)) in mu.iter().zip(resid.iter()).enumerate().take(m) {
            if t % 4 == 0 {
                gz = if t + 4 <= m {
                    dots(z, [gr(t), gr(t + 1), gr(t + 2), gr(t + 3)])
                } else {
                    core::array::from_fn(|k| if t + k < m { dot(gr(t + k), z) } else { 0.0 })
                };
            }
            let f = mu_t + gz[t % 4] + libm::sqrt(resid_t) * rng.normal();
            if !chosen.get(t) && f > best.1 {
                best = (t, f);
            }
        }
        if !best.1.is_finite() {
            return Err(Error::NumericalFailure);
        }
        chosen.set(best.0, true);
        for (o, x) in out_r.iter_mut().zip(row(xt, best.0, d, d)) {
            *o = *x;
        }
    }
    Ok(())
}

/// Index and value of the largest entry not in `skip` (lowest index on ties).
fn argmax_excluding(v: &[f64], skip: &[usize]) -> (usize, f64) {
    let mut best = (0, f64::NEG_INFINITY);
    for (i, &x) in v.iter().enumerate() {
        if x > best.1 && !skip.contains(&i) {
            best = (i, x);
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::acquisition::testgp::{DenseGp, dense_cholesky};
    use std::vec::Vec;

    /// A valid box.
    fn bx<'a>(lower: &'a [f64], upper: &'a [f64]) -> Bounds<'a> {
        Bounds::new(lower, upper).unwrap()
    }

    fn config(m: usize, max_rank: usize, capacity: usize) -> ThompsonConfig {
        ThompsonConfig {
            input_dim: 2,
            context_dim: 1,
            capacity,
            n_trial_points: m,
            n_draws: 1,
            max_rank,
        }
    }

    /// A GP on (s, θ) ∈ [0, 1]² and `m` trial points at s = 0.5.
    fn setup(m: usize) -> (DenseGp, Vec<Vec<f64>>) {
        let gp = DenseGp::toy(2, 8, 3);
        let pts = (0..m)
            .map(|i| std::vec![0.5, (i as f64 + 0.5) / m as f64])
            .collect();
        (gp, pts)
    }

    fn fill(parts: &mut Work<'_>, pts: &[Vec<f64>]) {
        for (t, p) in pts.iter().enumerate() {
            parts.xt[2 * t..2 * t + 2].copy_from_slice(p);
        }
    }

    /// The `m` trial points of [`setup`] factorised at rank cap `max_rank`:
    /// the GP, the points, the work holding the parts and the rank and
    /// relative residual.
    struct Factorised {
        gp: DenseGp,
        pts: Vec<Vec<f64>>,
        cfg: ThompsonConfig,
        work: Vec<f64>,
        rank: usize,
        rel: f64,
    }

    fn factorised(m: usize, max_rank: usize) -> Factorised {
        let (gp, pts) = setup(m);
        factorised_at(gp, pts, max_rank)
    }

    /// The trial points `pts` factorised at rank cap `max_rank`.
    fn factorised_at(gp: DenseGp, pts: Vec<Vec<f64>>, max_rank: usize) -> Factorised {
        let m = pts.len();
        let cfg = config(m, max_rank, gp.x.len());
        let mut work = std::vec![0.0; cfg.work_len()];
        let mut parts = split_work(&cfg, gp.x.len(), &mut work).unwrap();
        fill(&mut parts, &pts);
        let (rank, rel) = factorise(&gp, &cfg, &mut parts).unwrap();
        Factorised {
            gp,
            pts,
            cfg,
            work,
            rank,
            rel,
        }
    }

    /// The 49 points of a 7 × 7 grid over the unit square.
    fn grid_7x7() -> Vec<Vec<f64>> {
        (0..49)
            .map(|i| std::vec![(i / 7) as f64 / 6.0, (i % 7) as f64 / 6.0])
            .collect()
    }

    impl Factorised {
        fn parts(&mut self) -> Work<'_> {
            split_work(&self.cfg, self.gp.x.len(), &mut self.work).unwrap()
        }
    }

    #[test]
    fn low_rank_factor_reproduces_the_dense_posterior_covariance() {
        let m = 40;
        let mut f = factorised(m, m);
        assert!(
            f.rank < m,
            "smooth kernel: rank {} should be below {m}",
            f.rank
        );
        assert_factor_reproduces_the_dense_covariance(&mut f);
    }

    #[test]
    fn low_rank_factor_of_scattered_points_reproduces_the_dense_posterior_covariance() {
        // A 7 × 7 grid over the box: points a length scale or more apart
        // fill whole batches of pivots, whose small factor then has rows
        // below its second.
        let pts = grid_7x7();
        let mut f = factorised_at(DenseGp::toy(2, 8, 3), pts.clone(), 49);
        assert_factor_reproduces_the_dense_covariance(&mut f);
        // The stopping tolerance is relative to the largest variance: a
        // signal variance of 1e-3 is factorised as far.
        let toy = DenseGp::toy(2, 8, 3);
        let quiet = DenseGp::new(&toy.length_scales, 1e-3, 1e-5, &toy.x, &toy.y);
        let mut f = factorised_at(quiet, pts, 49);
        assert_factor_reproduces_the_dense_covariance(&mut f);
    }

    #[test]
    fn the_rank_never_exceeds_its_cap() {
        // Caps that a pass of pivots can overshoot when some of its
        // candidates are turned away: the last pass is cut to what is left.
        for cap in 1..=20 {
            let f = factorised_at(DenseGp::toy(2, 8, 3), grid_7x7(), cap);
            assert_eq!(f.rank, cap, "cap {cap}");
            let f = factorised(40, cap);
            assert!(f.rank <= cap, "line, cap {cap}: rank {}", f.rank);
        }
    }

    /// G Gᵀ + diag(R) of a factorisation at full rank cap against the dense
    /// posterior covariance of its trial points, entry by entry.
    fn assert_factor_reproduces_the_dense_covariance(f: &mut Factorised) {
        let (rank, rel, m) = (f.rank, f.rel, f.pts.len());
        let (gp, pts) = (f.gp.clone(), f.pts.clone());
        let parts = f.parts();
        assert!(rel <= RELATIVE_TOLERANCE);
        let (_, cov) = gp.joint(&pts);
        let largest = (0..m).map(|i| cov[i * m + i]).fold(0.0, f64::max);
        for i in 0..m {
            for j in 0..m {
                let mut approx: f64 = (0..rank)
                    .map(|k| parts.g[i * m + k] * parts.g[j * m + k])
                    .sum();
                if i == j {
                    approx += parts.resid[i];
                }
                // Entries within the stated bound (plus rounding of the sums).
                let err = (approx - cov[i * m + j]).abs();
                assert!(
                    err <= RELATIVE_TOLERANCE * largest + 1e-12,
                    "({i},{j}) {err:e}"
                );
            }
        }
    }

    #[test]
    fn a_rank_cap_keeps_the_marginal_variances_exact() {
        let m = 30;
        let mut f = factorised(m, 3);
        let (rank, rel) = (f.rank, f.rel);
        let (gp, pts) = (f.gp.clone(), f.pts.clone());
        let parts = f.parts();
        assert_eq!(rank, 3);
        assert!(rel > RELATIVE_TOLERANCE);
        let (_, cov) = gp.joint(&pts);
        for i in 0..m {
            let var: f64 =
                (0..rank).map(|k| parts.g[i * 3 + k].powi(2)).sum::<f64>() + parts.resid[i];
            assert!((var - cov[i * m + i]).abs() < 1e-12);
        }
        // The reported residual: the largest left, relative to the largest
        // posterior variance.
        let left = parts.resid[..m].iter().fold(0.0, |a: f64, &b| a.max(b));
        let largest = (0..m).map(|i| cov[i * m + i]).fold(0.0, f64::max);
        assert!(
            (rel - left / largest).abs() <= 1e-9 * rel,
            "{rel} vs {}",
            left / largest
        );
    }

    #[test]
    fn each_draw_is_the_bits_of_its_rows_taken_one_at_a_time() {
        // 31 trial points: 7 passes of four rows of G z, then a pass of
        // three; as many draws as points, so the order of the picks depends
        // on every row's value.
        let (m, draws) = (31, 31);
        let mut f = factorised(m, 5);
        let rank = f.rank;
        assert_eq!(rank, 5, "the rank stops at its cap");
        let (mu, resid, g, xt) = {
            let p = f.parts();
            (p.mu.to_vec(), p.resid.to_vec(), p.g.to_vec(), p.xt.to_vec())
        };
        let cfg = ThompsonConfig {
            n_draws: draws,
            ..f.cfg
        };
        let mut out = std::vec![0.0; draws * 2];
        let mut rng = Rng::new(4, 0);
        let mut reference = rng.clone();
        draw(&cfg, f.parts(), rank, &mut rng, &mut out).unwrap();
        let mut chosen = Vec::new();
        for r in 0..draws {
            let z: Vec<f64> = (0..rank).map(|_| reference.normal()).collect();
            let mut best = (0, f64::NEG_INFINITY);
            for t in 0..m {
                let gz = dot(&g[t * 5..t * 5 + rank], &z);
                let v = mu[t] + gz + libm::sqrt(resid[t]) * reference.normal();
                if !chosen.contains(&t) && v > best.1 {
                    best = (t, v);
                }
            }
            chosen.push(best.0);
            assert_eq!(
                out[2 * r..2 * r + 2],
                xt[2 * best.0..2 * best.0 + 2],
                "draw {r}"
            );
        }
        assert_eq!(
            rng.next_u64(),
            reference.next_u64(),
            "the same normals drawn"
        );
    }

    /// Frequencies of the argmax over the `m` points of [`setup`] of
    /// `draws` posterior draws.
    fn low_rank_frequencies(m: usize, draws: usize) -> Vec<f64> {
        let mut f = factorised(m, m);
        let mut counts = std::vec![0.0; m];
        let mut rng = Rng::new(11, 0);
        let mut out = [0.0; 2];
        let cfg = f.cfg;
        for _ in 0..draws {
            let rank = f.rank;
            draw(&cfg, f.parts(), rank, &mut rng, &mut out).unwrap();
            let t = f.pts.iter().position(|p| p[1] == out[1]).unwrap();
            counts[t] += 1.0 / draws as f64;
        }
        counts
    }

    #[test]
    fn low_rank_draws_pick_maxima_like_the_dense_sampler() {
        let m = 25;
        let (gp, pts) = setup(m);
        let draws = 20_000;
        let got = low_rank_frequencies(m, draws);
        // Dense reference: full Cholesky of C (+1e-10 jitter), fresh normals.
        let (mean, mut cov) = gp.joint(&pts);
        for i in 0..m {
            cov[i * m + i] += 1e-10;
        }
        let l = dense_cholesky(&cov, m);
        let mut rng = Rng::new(12, 0);
        let mut want = std::vec![0.0; m];
        for _ in 0..draws {
            let z: Vec<f64> = (0..m).map(|_| rng.normal()).collect();
            let f: Vec<f64> = (0..m)
                .map(|i| mean[i] + (0..=i).map(|k| l[i * m + k] * z[k]).sum::<f64>())
                .collect();
            let best = (0..m).fold(0, |b, i| if f[i] > f[b] { i } else { b });
            want[best] += 1.0 / draws as f64;
        }
        // Total variation distance; each of 25 cells has standard error at
        // most √(0.25/20000) ≈ 0.0035 per sampler, so TV noise ≈ 0.03.
        let tv: f64 = got
            .iter()
            .zip(&want)
            .map(|(a, b)| (a - b).abs())
            .sum::<f64>()
            / 2.0;
        assert!(tv < 0.05, "total variation {tv}");
        // The test can fail: the distribution is far from uniform.
        let uniform_tv: f64 = want.iter().map(|p| (p - 1.0 / m as f64).abs()).sum::<f64>() / 2.0;
        assert!(uniform_tv > 0.2, "{uniform_tv}");
    }

    #[test]
    fn representers_are_distinct_points_of_the_context_slice() {
        let gp = DenseGp::toy(2, 8, 3);
        let cfg = ThompsonConfig {
            n_draws: 20,
            ..config(50, 50, 8)
        };
        let mut work = std::vec![0.0; cfg.work_len()];
        let mut run = |out: &mut [f64]| {
            let bounds = bx(&[-1.0], &[2.0]);
            let mut rng = Rng::new(1, 1);
            representers(&gp, &cfg, &[0.3], bounds, &mut rng, &mut work, out).unwrap()
        };
        let mut out = std::vec![0.0; 40];
        let report = run(&mut out);
        assert!(report.rank > 0);
        for (i, r) in out.chunks(2).enumerate() {
            assert_eq!(r[0], 0.3);
            assert!((-1.0..2.0).contains(&r[1]));
            assert!(
                out.chunks(2).take(i).all(|q| q[1] != r[1]),
                "duplicate representer"
            );
        }
        // Same stream, same representers.
        let mut again = std::vec![0.0; 40];
        run(&mut again);
        assert_eq!(out, again);
    }

    #[test]
    fn the_work_is_the_pre_plan_count() {
        // m (2d + capacity + max_rank + 3) + max(max_rank, 1), as it was
        // summed by hand, whatever the rank cap against m.
        for (m, rank, capacity) in [(40, 40, 8), (30, 3, 8), (10, 50, 0), (500, 96, 100)] {
            let cfg = config(m, rank, capacity);
            let want = m * (2 * 2 + capacity + rank + 3) + rank.max(1);
            assert_eq!(cfg.work_len(), want, "m = {m}, rank = {rank}");
        }
    }

    #[test]
    fn batched_residual_covariances_are_the_bits_of_one_at_a_time() {
        // A factor of rank 4 so that the G term is not zero.
        let mut f = factorised(20, 4);
        let rank = f.rank;
        assert_eq!(rank, 4);
        let gp = f.gp.clone();
        let parts = f.parts();
        let trials = TrialRows {
            ut: parts.ut,
            wt: parts.wt,
            g: parts.g,
            d: 2,
            n: gp.x.len(),
            rmax: 4,
            rank,
        };
        let cols = [3, 17, 0, 9, 12, 5, 19, 8];
        for len in 1..=cols.len() {
            let mut out = [0.0; BATCH];
            residual_covariances(&gp, &trials, 6, &cols[..len], &mut out);
            for (&p, got) in cols[..len].iter().zip(&out) {
                let one = residual_covariance(&gp, &trials, 6, p);
                assert_eq!(got.to_bits(), one.to_bits(), "{len} columns, p = {p}");
            }
        }
    }

    #[test]
    fn representers_reject_inconsistent_inputs() {
        let gp = DenseGp::toy(2, 8, 3);
        let cfg = config(10, 10, 8);
        let mut work = std::vec![0.0; cfg.work_len()];
        let mut out = [0.0; 2];
        let mut rng = Rng::new(0, 0);
        let small = ThompsonConfig { capacity: 4, ..cfg };
        assert_eq!(
            representers(
                &gp,
                &small,
                &[0.3],
                bx(&[0.0], &[1.0]),
                &mut rng,
                &mut work,
                &mut out
            ),
            Err(Error::CapacityExhausted)
        );
        assert!(
            representers(
                &gp,
                &cfg,
                &[0.3, 0.1],
                bx(&[0.0], &[1.0]),
                &mut rng,
                &mut work,
                &mut out
            )
            .is_err()
        );
        assert!(
            representers(
                &gp,
                &cfg,
                &[0.3],
                bx(&[0.0], &[1.0]),
                &mut rng,
                &mut work[..5],
                &mut out
            )
            .is_err()
        );
    }

    /// The configuration and model of the refusal tests: 10 trial points,
    /// 2 draws, capacity 8, a GP of 8 observations on (s, θ).
    fn refusal_setup() -> (DenseGp, ThompsonConfig) {
        let cfg = ThompsonConfig {
            n_draws: 2,
            ..config(10, 10, 8)
        };
        (DenseGp::toy(2, 8, 3), cfg)
    }

    #[test]
    fn each_refusal_of_representers_names_its_cause_and_draws_nothing() {
        let (gp, cfg) = refusal_setup();
        let need = cfg.work_len();
        let (unit, wide) = (bx(&[0.0], &[1.0]), bx(&[0.0, 0.0], &[1.0, 1.0]));
        let mismatch = |expected, found| Error::DimensionMismatch { expected, found };
        let short = |required, provided| Error::BufferTooSmall { required, provided };
        let bad = Error::InvalidConfig;
        // cfg with one change.
        let with = |change: fn(&mut ThompsonConfig)| {
            let mut c = cfg;
            change(&mut c);
            c
        };
        // (config, context length, parameter box, (work, out) lengths, error)
        let cases = [
            (
                with(|c| c.input_dim = 0),
                1,
                unit,
                (need, 4),
                bad("input_dim"),
            ),
            (
                with(|c| c.input_dim = MAX_DIM + 1),
                1,
                unit,
                (need, 4),
                bad("input_dim"),
            ),
            (
                with(|c| c.input_dim = 3),
                1,
                unit,
                (need, 4),
                mismatch(3, 2),
            ),
            (cfg, 2, unit, (need, 4), mismatch(2, 2)),
            (
                with(|c| c.context_dim = 3),
                3,
                unit,
                (need, 4),
                mismatch(2, 2),
            ),
            (cfg, 1, wide, (need, 4), mismatch(1, 2)),
            (
                with(|c| c.capacity = 7),
                1,
                unit,
                (need, 4),
                Error::CapacityExhausted,
            ),
            (
                with(|c| c.n_draws = 11),
                1,
                unit,
                (need, 22),
                bad("n_representers"),
            ),
            (
                with(|c| c.n_draws = 0),
                1,
                unit,
                (need, 4),
                bad("n_representers"),
            ),
            (cfg, 1, unit, (need - 1, 4), short(need, need - 1)),
            (cfg, 1, unit, (need, 3), short(4, 3)),
        ];
        for (i, (c, ds, params, (work_len, out_len), want)) in cases.into_iter().enumerate() {
            let context = [0.3; 3];
            let (mut rng, fresh) = (Rng::new(0, 0), Rng::new(0, 0));
            let (mut work, mut out) = (std::vec![7.0; work_len], std::vec![5.0; out_len]);
            let (context, r) = (&context[..ds], &mut rng);
            let got = representers(&gp, &c, context, params, r, &mut work, &mut out);
            assert_eq!(got.map(|_| ()), Err(want), "case {i}");
            assert!(work.iter().all(|&v| v == 7.0), "case {i}: work written");
            assert!(out.iter().all(|&v| v == 5.0), "case {i}: out written");
            assert_eq!(rng.next_u64(), fresh.clone().next_u64(), "case {i}: drew");
        }
    }

    #[test]
    fn representers_accept_the_bounds_of_their_rules() {
        // As many observations as the capacity, as many draws as trial
        // points.
        let (gp, cfg) = refusal_setup();
        for c in [
            ThompsonConfig { capacity: 8, ..cfg },
            ThompsonConfig { n_draws: 10, ..cfg },
        ] {
            let mut work = std::vec![0.0; c.work_len()];
            let mut out = std::vec![0.0; c.n_draws * 2];
            let mut rng = Rng::new(0, 0);
            representers(
                &gp,
                &c,
                &[0.3],
                bx(&[0.0], &[1.0]),
                &mut rng,
                &mut work,
                &mut out,
            )
            .unwrap();
        }
        // And inputs of MAX_DIM dimensions.
        let gp = DenseGp::toy(MAX_DIM, 8, 3);
        let c = ThompsonConfig {
            input_dim: MAX_DIM,
            ..cfg
        };
        let (lower, upper) = ([0.0; MAX_DIM - 1], [1.0; MAX_DIM - 1]);
        let (mut work, mut out) = (std::vec![0.0; c.work_len()], std::vec![0.0; 2 * MAX_DIM]);
        let (params, mut rng) = (bx(&lower, &upper), Rng::new(0, 0));
        representers(&gp, &c, &[0.3], params, &mut rng, &mut work, &mut out).unwrap();
    }
}
