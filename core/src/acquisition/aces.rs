//! Active contextual entropy search (Metzen 2015, §III; docs/algorithm.md §5):
//! ACES(s_q, θ_q) = (1/N_nn) Σ_{c ∈ NN(s_q)} ES_c(s_q, θ_q), the mean of
//! the entropy search values (see [`super::es`]) of the N_nn contexts of the
//! set {s^c} nearest to s_q.
//!
//! Distance: d²(s, s') = Σ_k (s_k − s'_k)² / ℓ_k² with ℓ_k the GP's length
//! scale of context input k: the Mahalanobis distance with S = diag(ℓ²), the
//! textbook form. (The reference code divides by ℓ_k, not ℓ_k²; the paper
//! writes S = diag(ℓ), which reads either way.) Ties go to the lower index.
//!
//! Preparation is lazy but still once per selection and context: a context
//! is prepared (Thompson representers, their joint posterior, H0) the first
//! time a query needs it; its core (representers, mean, factor, H0) is kept
//! for the whole selection. The whitened representers w(r_i) = L⁻¹k(X, r_i)
//! (N_θ × n per context, the largest part) live in a bounded cache of slots;
//! an evicted context's are recomputed from its representers (N_θ
//! whitenings, bit-identical). A context's Thompson draws use their own
//! stream Rng(seed, stream + 1 + c), so the values depend neither on the
//! order of queries nor on the cache. With N_nn = 1 this is ACES_1; with a
//! single context set to the given one it is plain ES (BO-CPS-ES).
//!
//! Local mode ([`Aces::begin_local`], ACES_local): ES_{s_q}(s_q, θ_q), entropy
//! search in the query's own context, i.e. the loss L^{s_q}(s_q, θ_q) of
//! §III's "straightforward extension of ES to active learning" (ACES_local
//! of the draft list in §IV: only the uncertainty in the query's own task
//! counts).
//! The one context of the set follows the query: an evaluation whose
//! context differs (bitwise) from the prepared one prepares it afresh at
//! s_q (Thompson representers, their posterior, H0), always from the same
//! streams Rng(seed, stream) for the base draws and Rng(seed, stream + 1)
//! for the Thompson draws. So the value at (s, θ) is bit for bit plain ES
//! begun at s with the same seed and stream, a deterministic function of
//! (s, θ) within the selection (common random numbers: the same trial θ
//! and the same normals at every s). It is not continuous in s: a
//! representer jumps when another trial point wins a Thompson draw.

use super::contexts::space_filling;
use super::es::{self, EsSizes, MAX_REPRESENTERS, Query, SamplePrecision};
use super::thompson::{self, ThompsonConfig};
use crate::bounds::Bounds;
use crate::plan::{Flags, Plan, regions};
use crate::random::Rng;
use crate::slices::{head, head_mut};
use crate::{Error, MAX_DIM, Posterior};

/// Largest number of Monte Carlo samples: counts are kept in f64, exact to
/// 2⁵³, with a wide margin.
pub const MAX_SAMPLES: u64 = 1 << 40;
/// Largest number of contexts whose whitened representers are cached.
pub const MAX_SLOTS: usize = 64;
/// Cache slots beyond the N_nn of one query, so that the moving
/// neighbourhood of an inner optimiser recomputes fewer of them.
const SPARE_SLOTS: usize = 8;
/// Largest number of threads an evaluation spreads its contexts over.
pub const MAX_THREADS: usize = 8;

/// Contexts ranked beyond the neighbours of a query, among which threads
/// left idle by an evaluation prepare ahead of need.
const LOOKAHEAD: usize = 8;
/// Largest rank of the Thompson sampler's pivoted Cholesky factor; it is
/// also capped at half the trial points (memory: the factor is m × rank).
pub const MAX_RANK: usize = 96;

/// Sizes of an ACES (or ES) acquisition; plain data.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct AcesConfig {
    /// Context inputs (the leading inputs of the posterior).
    pub context_dim: usize,
    /// Parameter inputs (the trailing ones).
    pub param_dim: usize,
    /// Largest number of observations of the posterior.
    pub capacity: usize,
    /// N_s, contexts in the set (100 in the paper).
    pub n_contexts: usize,
    /// N_θ, representers per context (20).
    pub n_representers: usize,
    /// Uniform θ per context for Thompson sampling (500).
    pub n_trial_points: usize,
    /// Monte Carlo samples (1000).
    pub n_samples: usize,
    /// N_y outcomes (10).
    pub n_outcomes: usize,
    /// N_nn nearest contexts averaged (1 or 20).
    pub n_neighbours: usize,
    /// Threads over which an evaluation spreads the preparation and the ES
    /// values of its contexts (1 to [`MAX_THREADS`]; above 1 only with the
    /// `std` feature). The values are the same bits for every count: each
    /// context's work is a pure function of its inputs and the mean sums
    /// them in the order of the contexts; threads an evaluation's
    /// preparations would leave idle prepare the nearest contexts it does
    /// not need yet. Each thread beyond the first needs its own scratch
    /// region.
    pub threads: usize,
    /// Arithmetic of the Monte Carlo samples (the reference: F64).
    pub sample_precision: SamplePrecision,
}

impl AcesConfig {
    /// Err(InvalidConfig(field)) for the first invalid field.
    pub fn validate(&self) -> Result<(), Error> {
        let d = self.context_dim + self.param_dim;
        if self.context_dim == 0 || d > MAX_DIM {
            return Err(Error::InvalidConfig("context_dim"));
        }
        if self.param_dim == 0 {
            return Err(Error::InvalidConfig("param_dim"));
        }
        if self.n_contexts == 0 {
            return Err(Error::InvalidConfig("n_contexts"));
        }
        if self.n_trial_points == 0 {
            return Err(Error::InvalidConfig("n_trial_points"));
        }
        if self.n_representers == 0
            || self.n_representers > MAX_REPRESENTERS
            || self.n_representers > self.n_trial_points
        {
            return Err(Error::InvalidConfig("n_representers"));
        }
        if self.n_samples == 0 || self.n_samples as u64 > MAX_SAMPLES {
            return Err(Error::InvalidConfig("n_samples"));
        }
        if self.n_outcomes == 0 {
            return Err(Error::InvalidConfig("n_outcomes"));
        }
        if self.n_neighbours == 0
            || self.n_neighbours > self.n_contexts
            || self.n_neighbours > MAX_SLOTS
        {
            return Err(Error::InvalidConfig("n_neighbours"));
        }
        let most = if cfg!(feature = "std") {
            MAX_THREADS
        } else {
            1
        };
        if self.threads == 0 || self.threads > most {
            return Err(Error::InvalidConfig("threads"));
        }
        Ok(())
    }

    /// Whether each context keeps its Monte Carlo samples f = m + L z
    /// (N × S f64, 160 kB at the paper's settings) so that an evaluation
    /// reads them instead of regenerating them (S·N²/2 multiply-adds).
    /// Only plain ES (one context) does: N_s contexts would need N_s times
    /// that, beyond the memory target of the reference configuration.
    pub fn keeps_samples(&self) -> bool {
        self.n_contexts == 1
    }

    /// f64 elements of one context's kept samples (0 unless kept).
    fn kept_per_context(&self) -> usize {
        if self.keeps_samples() {
            self.sizes().samples_len()
        } else {
            0
        }
    }

    /// Number of contexts whose whitened representers are cached.
    pub fn n_slots(&self) -> usize {
        self.n_contexts
            .min(MAX_SLOTS)
            .min(self.n_neighbours + SPARE_SLOTS)
    }

    fn sizes(&self) -> EsSizes {
        EsSizes {
            input_dim: self.context_dim + self.param_dim,
            capacity: self.capacity,
            n_representers: self.n_representers,
            n_samples: self.n_samples,
            n_outcomes: self.n_outcomes,
            precision: self.sample_precision,
        }
    }

    fn thompson(&self) -> ThompsonConfig {
        ThompsonConfig {
            input_dim: self.context_dim + self.param_dim,
            context_dim: self.context_dim,
            capacity: self.capacity,
            n_trial_points: self.n_trial_points,
            n_draws: self.n_representers,
            max_rank: MAX_RANK.min(self.n_trial_points / 2).max(1),
        }
    }

    /// f64 elements of storage [`Aces::new`] needs; validates first. A
    /// size beyond the address space is Err(InvalidConfig) naming the
    /// field that drives it.
    pub fn required_len(&self) -> Result<usize, Error> {
        self.check(|e| e).map(|valid| valid.len)
    }

    /// The configuration as [`ValidAcesConfig`], with its storage's
    /// length; errors as [`AcesConfig::required_len`], those of
    /// [`AcesConfig::validate`] passed through `rule_error` (a caller's
    /// name for the field).
    pub(crate) fn check(
        &self,
        rule_error: impl FnOnce(Error) -> Error,
    ) -> Result<ValidAcesConfig, Error> {
        self.validate().map_err(rule_error)?;
        let parts = self.parts();
        for (len, field) in parts {
            if len == usize::MAX {
                return Err(Error::InvalidConfig(field));
            }
        }
        let len = self.plan().required_len();
        if len == usize::MAX {
            return Err(Error::InvalidConfig(largest(&parts)));
        }
        Ok(ValidAcesConfig { config: *self, len })
    }

    /// The storage's plan.
    fn plan(&self) -> StoragePlan {
        StoragePlan {
            config: *self,
            sizes: self.sizes(),
            scratch: self.scratch().0,
        }
    }

    /// The regions of the storage grouped by the field that drives each
    /// (saturating sizes, adding up to the plan's): the contexts with
    /// their flags and cores, the base draws, the kept samples, the
    /// whitened representers of the slots, the query's whitened
    /// cross-covariance, and one scratch region per thread shared by
    /// preparation and evaluation.
    pub(crate) fn parts(&self) -> [(usize, &'static str); 6] {
        let s = self.sizes();
        let contexts = self.n_contexts.saturating_mul(
            self.context_dim
                .saturating_add(1)
                .saturating_add(s.core_len()),
        );
        let kept = self.n_contexts.saturating_mul(self.kept_per_context());
        let (len, field) = self.scratch();
        [
            (contexts, "n_contexts"),
            (s.base_len(), "n_samples"),
            (kept, "n_samples"),
            (self.n_slots().saturating_mul(s.whitened_len()), "capacity"),
            (self.capacity.max(1), "capacity"),
            (len.saturating_mul(self.threads), field),
        ]
    }

    /// f64 elements of one thread's scratch, and the field that drives it:
    /// preparing a context (Σ, then the Thompson sampler) or evaluating ES.
    fn scratch(&self) -> (usize, &'static str) {
        let prepare = self.preparation().required_len();
        let eval = self.sizes().value_work_len();
        if prepare >= eval {
            (prepare, "n_trial_points")
        } else {
            (eval, "n_outcomes")
        }
    }

    fn preparation(&self) -> PreparationPlan {
        PreparationPlan {
            sigma: self.sizes().prepare_work_len(),
            thompson: self.thompson().work_len(),
        }
    }
}

/// The layout of an [`Aces`]'s storage (its regions in [`Storage`]).
struct StoragePlan {
    config: AcesConfig,
    sizes: EsSizes,
    /// One thread's scratch.
    scratch: usize,
}

regions! {
    /// The regions of the storage: the context set (N_s × context_dim),
    /// which contexts are prepared in this selection, their cores, the base
    /// draws, the kept samples (empty unless `keeps_samples`), the whitened
    /// representers of up to n_slots contexts, the query's whitened
    /// cross-covariance (read by every thread) and one scratch region per
    /// thread.
    pub(crate) struct Storage<R, F> = StoragePlan |plan, a|
        let c = &plan.config;
        let ns = c.n_contexts;
    {
        contexts: R = a.take_matrix(ns, c.context_dim)?,
        prepared: F = a.take_flags(ns)?,
        cores: R = a.take_matrix(ns, plan.sizes.core_len())?,
        base: R = a.take(plan.sizes.base_len())?,
        kept: R = a.take_matrix(ns, c.kept_per_context())?,
        slots: R = a.take_matrix(c.n_slots(), plan.sizes.whitened_len())?,
        query: R = a.take(c.capacity.max(1))?,
        work: R = a.take_matrix(c.threads, plan.scratch)?,
    }
}

regions! {
    /// One thread's scratch while it prepares a context: Σ for the core,
    /// then the Thompson sampler's.
    struct PreparationPlan { sigma: usize, thompson: usize }
    /// The regions of [`PreparationPlan`].
    struct Preparation<R> |plan, a| {
        sigma: R = a.take(plan.sigma)?,
        thompson: R = a.take(plan.thompson)?,
    }
}

/// The field of the largest part (the first of equals).
pub(crate) fn largest(parts: &[(usize, &'static str)]) -> &'static str {
    parts
        .iter()
        .fold((0, "capacity"), |best, &(len, field)| {
            if len > best.0 { (len, field) } else { best }
        })
        .1
}

/// ACES / ES acquisition state for one selection; storage borrowed.
pub struct Aces<'a> {
    pub(crate) config: AcesConfig,
    /// The regions of the storage ([`StoragePlan`]).
    pub(crate) storage: Storage<&'a mut [f64], Flags<'a>>,
    /// Contexts of the current set (N_s, or 1 for plain ES).
    pub(crate) n_active: usize,
    /// Observations of the posterior the selection was prepared for.
    pub(crate) n_obs: usize,
    pub(crate) ready: bool,
    /// Which context's whitened representers each slot holds.
    slots: Slots,
    pub(crate) param_lower: [f64; MAX_DIM],
    pub(crate) param_upper: [f64; MAX_DIM],
    pub(crate) seed: u64,
    pub(crate) stream: u64,
    /// Local mode: the one context follows each query's context.
    pub(crate) local: bool,
}

/// Slot bookkeeping value for "holds no context".
const EMPTY: usize = usize::MAX;

/// The least-recently-used cache of whitened representers: the context
/// each slot holds and the query that last used it.
#[derive(Clone, Copy)]
struct Slots {
    context: [usize; MAX_SLOTS],
    used: [u64; MAX_SLOTS],
    /// The current query's stamp.
    now: u64,
}

impl Slots {
    const EMPTY: Slots = Slots {
        context: [EMPTY; MAX_SLOTS],
        used: [0; MAX_SLOTS],
        now: 0,
    };

    /// Forgets which contexts the slots hold (their use is kept).
    fn forget(&mut self) {
        self.context = [EMPTY; MAX_SLOTS];
    }

    /// Starts a query.
    fn tick(&mut self) {
        self.now = self.now.wrapping_add(1);
    }

    /// The slot for context c among the first `n` and whether it holds c:
    /// its own slot if it does, else the least recently used slot not
    /// claimed by the current query, marked empty until its work is done
    /// ([`Slots::hold`]). Err(CapacityExhausted) if the query claimed all.
    fn claim(&mut self, c: usize, n: usize) -> Result<(usize, bool), Error> {
        if let Some(s) = self.context[..n].iter().position(|&o| o == c) {
            self.used[s] = self.now;
            return Ok((s, true));
        }
        let mut victim = 0;
        for s in 1..n {
            if self.used[s] < self.used[victim] {
                victim = s;
            }
        }
        if self.used[victim] == self.now {
            return Err(Error::CapacityExhausted);
        }
        self.context[victim] = EMPTY;
        self.used[victim] = self.now;
        Ok((victim, false))
    }

    /// Slot `slot` now holds context c.
    fn hold(&mut self, slot: usize, c: usize) -> Result<(), Error> {
        let held = self.context.get_mut(slot).ok_or(Error::NumericalFailure)?;
        *held = c;
        Ok(())
    }
}

/// An [`AcesConfig`] that passed [`AcesConfig::validate`] and whose
/// storage has an addressable length (made only by [`AcesConfig::check`]).
#[derive(Clone, Copy, Debug)]
pub(crate) struct ValidAcesConfig {
    config: AcesConfig,
    len: usize,
}

impl ValidAcesConfig {
    /// The configuration.
    pub(crate) fn config(&self) -> &AcesConfig {
        &self.config
    }

    /// f64 elements of its storage.
    pub(crate) fn required_len(&self) -> usize {
        self.len
    }
}

impl<'a> Aces<'a> {
    /// Carves the storage from `buffer` (at least `required_len()` long).
    pub fn new(config: &AcesConfig, buffer: &'a mut [f64]) -> Result<Self, Error> {
        Self::over(&config.check(|e| e)?, buffer)
    }

    /// [`Aces::new`] of a configuration validated already.
    pub(crate) fn over(valid: &ValidAcesConfig, buffer: &'a mut [f64]) -> Result<Self, Error> {
        let config = valid.config();
        Ok(Aces {
            config: *config,
            storage: config.plan().carve(buffer)?,
            n_active: 0,
            n_obs: 0,
            ready: false,
            slots: Slots::EMPTY,
            param_lower: [0.0; MAX_DIM],
            param_upper: [0.0; MAX_DIM],
            seed: 0,
            stream: 0,
            local: false,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &AcesConfig {
        &self.config
    }

    /// Starts a selection for ACES: a fresh context set spread over the
    /// context box and fresh base draws, both from Rng(seed, stream).
    pub fn begin<P: Posterior>(
        &mut self,
        posterior: &P,
        contexts: Bounds<'_>,
        params: Bounds<'_>,
        seed: u64,
        stream: u64,
    ) -> Result<(), Error> {
        self.check_setup(posterior, params)?;
        if contexts.dim() != self.config.context_dim {
            return Err(Error::DimensionMismatch {
                expected: self.config.context_dim,
                found: contexts.dim(),
            });
        }
        let mut rng = Rng::new(seed, stream);
        space_filling(
            contexts.lower(),
            contexts.upper(),
            self.config.n_contexts,
            &mut rng,
            self.storage.contexts,
        )?;
        let n = self.config.n_contexts;
        self.start(posterior, params, n, (seed, stream), &mut rng)
    }

    /// Starts a selection for plain ES in the given context (the set is that
    /// one context).
    pub fn begin_at<P: Posterior>(
        &mut self,
        posterior: &P,
        context: &[f64],
        params: Bounds<'_>,
        seed: u64,
        stream: u64,
    ) -> Result<(), Error> {
        self.check_setup(posterior, params)?;
        let ds = self.config.context_dim;
        finite_point(context, ds)?;
        let provided = self.storage.contexts.len();
        let Some(dst) = self.storage.contexts.get_mut(..ds) else {
            return Err(Error::BufferTooSmall {
                required: ds,
                provided,
            });
        };
        for (v, c) in dst.iter_mut().zip(context) {
            *v = *c;
        }
        let mut rng = Rng::new(seed, stream);
        self.start(posterior, params, 1, (seed, stream), &mut rng)
    }

    /// Starts a selection in local mode (module documentation): every
    /// [`Aces::value`] is ES in the query's own context, prepared there
    /// when the context changes. Base draws from Rng(seed, stream), as
    /// [`Aces::begin_at`]; nothing is prepared yet.
    pub fn begin_local<P: Posterior>(
        &mut self,
        posterior: &P,
        params: Bounds<'_>,
        seed: u64,
        stream: u64,
    ) -> Result<(), Error> {
        self.check_setup(posterior, params)?;
        let mut rng = Rng::new(seed, stream);
        self.start(posterior, params, 1, (seed, stream), &mut rng)?;
        self.local = true;
        Ok(())
    }

    fn check_setup<P: Posterior>(&self, posterior: &P, params: Bounds<'_>) -> Result<(), Error> {
        let dp = self.config.param_dim;
        let d = self.config.context_dim + dp;
        if posterior.input_dim() != d {
            return Err(Error::DimensionMismatch {
                expected: d,
                found: posterior.input_dim(),
            });
        }
        if posterior.len() > self.config.capacity {
            return Err(Error::CapacityExhausted);
        }
        // The box itself was checked when it was made.
        if params.dim() != dp {
            return Err(Error::DimensionMismatch {
                expected: dp,
                found: params.dim(),
            });
        }
        Ok(())
    }

    fn start<P: Posterior>(
        &mut self,
        posterior: &P,
        params: Bounds<'_>,
        n_active: usize,
        (seed, stream): (u64, u64),
        rng: &mut Rng,
    ) -> Result<(), Error> {
        // The box has param_dim ≤ MAX_DIM entries (check_setup).
        for (v, l) in self.param_lower.iter_mut().zip(params.lower()) {
            *v = *l;
        }
        for (v, u) in self.param_upper.iter_mut().zip(params.upper()) {
            *v = *u;
        }
        es::fill_base(&self.config.sizes(), rng, self.storage.base)?;
        self.n_active = n_active;
        self.storage.prepared.clear();
        self.n_obs = posterior.len();
        self.slots = Slots::EMPTY;
        self.seed = seed;
        self.stream = stream;
        self.local = false;
        self.ready = true;
        Ok(())
    }

    /// Contexts in the current set.
    pub fn n_active(&self) -> usize {
        self.n_active
    }

    /// Context c of the current set.
    pub fn context(&self, c: usize) -> Option<&[f64]> {
        let ds = self.config.context_dim;
        if c < self.n_active {
            self.storage.contexts.get(c * ds..(c + 1) * ds)
        } else {
            None
        }
    }

    /// ACES(x): the mean of ES over the N_nn contexts nearest to x's context;
    /// in local mode ES in x's own context. `posterior` must be the one the
    /// selection began with (its size is checked; its contents are the
    /// caller's promise).
    pub fn value<P: Posterior>(&mut self, posterior: &P, x: &[f64]) -> Result<f64, Error> {
        self.check_query(posterior, x)?;
        let ds = self.config.context_dim;
        // x has context_dim + param_dim entries (check_query).
        let xs = x.get(..ds).ok_or(Error::DimensionMismatch {
            expected: ds,
            found: x.len(),
        })?;
        if self.local {
            self.follow(xs)?;
            return self.evaluate(posterior, x, &[0]);
        }
        let mut near = [(f64::INFINITY, 0usize); MAX_SLOTS];
        // n_neighbours ≤ MAX_SLOTS (validate).
        let k = self.config.n_neighbours.min(self.n_active).min(MAX_SLOTS);
        // Ranked beyond the neighbours: candidates an idle thread may
        // prepare ahead of need (one thread ranks none).
        let lookahead = if self.config.threads > 1 {
            LOOKAHEAD
        } else {
            0
        };
        let ranked = (k + lookahead).min(self.n_active).min(MAX_SLOTS);
        let mut filled = 0;
        // Distances in length scales, formed by the model in its unit box:
        // a context box of any width (1e-300 as well as 1e300) ranks alike.
        // context_dim ≥ 1 (validate).
        let rows = self
            .storage
            .contexts
            .chunks_exact(ds.max(1))
            .take(self.n_active);
        for (c, sc) in rows.enumerate() {
            let d2 = posterior.squared_distance_in_length_scales(xs, sc);
            // Insertion into the sorted `ranked` best; strict < keeps lower
            // indices first, so the first k are the k best whatever
            // `ranked` is. (k ≥ 1 here: the set is not empty.)
            let worst = ranked.saturating_sub(1);
            let mut j = if filled < ranked {
                filled += 1;
                filled - 1
            } else if d2 < near[worst].0 {
                worst
            } else {
                continue;
            };
            // Bound: j < ranked ≤ MAX_SLOTS and falls by one per step.
            while j > 0 && d2 < near[j - 1].0 {
                near[j] = near[j - 1];
                j -= 1;
            }
            near[j] = (d2, c);
        }
        if head(&near, ranked).iter().any(|(d2, _)| d2.is_nan()) {
            return Err(Error::NumericalFailure);
        }
        let mut contexts = [0usize; MAX_SLOTS];
        for (dst, src) in contexts.iter_mut().zip(head(&near, ranked)) {
            *dst = src.1;
        }
        // k ≤ ranked, so the candidates are what follows the neighbours.
        let ranked = head(&contexts, ranked);
        let (needed, candidates) = ranked.split_at_checked(k).unwrap_or((ranked, &[]));
        self.evaluate_ahead(posterior, x, needed, candidates)
    }

    /// ES_c(x) of context c of the current set alone.
    pub fn entropy_search<P: Posterior>(
        &mut self,
        posterior: &P,
        c: usize,
        x: &[f64],
    ) -> Result<f64, Error> {
        self.check_query(posterior, x)?;
        if c >= self.n_active {
            return Err(Error::OutOfBounds);
        }
        self.evaluate(posterior, x, &[c])
    }

    /// Local mode: makes `context` the set's one context, to be prepared by
    /// the next evaluation unless it is the prepared one already (bitwise,
    /// so a repeated context reuses its preparation with the same bits).
    fn follow(&mut self, context: &[f64]) -> Result<(), Error> {
        let ds = self.config.context_dim;
        let provided = self.storage.contexts.len();
        let Some(own) = self.storage.contexts.get_mut(..ds) else {
            return Err(Error::BufferTooSmall {
                required: ds,
                provided,
            });
        };
        let same = self.storage.prepared.get(0)
            && own
                .iter()
                .zip(context)
                .all(|(a, b)| a.to_bits() == b.to_bits());
        if !same {
            for (v, c) in own.iter_mut().zip(context) {
                *v = *c;
            }
            self.storage.prepared.set(0, false);
            self.slots.forget();
        }
        Ok(())
    }

    fn check_query<P: Posterior>(&self, posterior: &P, x: &[f64]) -> Result<(), Error> {
        let d = self.config.context_dim + self.config.param_dim;
        if !self.ready || posterior.len() != self.n_obs || posterior.input_dim() != d {
            return Err(Error::InvalidConfig("posterior"));
        }
        finite_point(x, d)
    }

    /// Mean of ES over `contexts` (distinct, at most n_slots of them):
    /// a cache slot for each, then each context's preparation (if this
    /// selection has not prepared it, or its slot was evicted) and value,
    /// spread over the configured threads, then the sum in the order of
    /// `contexts`, so the result has the same bits for any thread count.
    fn evaluate<P: Posterior>(
        &mut self,
        posterior: &P,
        x: &[f64],
        contexts: &[usize],
    ) -> Result<f64, Error> {
        self.evaluate_ahead(posterior, x, contexts, &[])
    }

    /// [`Self::evaluate`], and where the evaluation's preparations leave a
    /// thread idle, the preparation of as many unprepared `candidates` (in
    /// their order) as fill the threads' share of preparations: a
    /// preparation depends only on its context and the selection, so one
    /// made ahead of need has the bits it would have later, and the value
    /// is the same on any thread count.
    fn evaluate_ahead<P: Posterior>(
        &mut self,
        posterior: &P,
        x: &[f64],
        contexts: &[usize],
        candidates: &[usize],
    ) -> Result<f64, Error> {
        self.slots.tick();
        let contexts = head(contexts, MAX_SLOTS);
        let k = contexts.len();
        let mut all = [0usize; MAX_SLOTS];
        let mut slot_of = [0usize; MAX_SLOTS];
        let mut needs = [Needs::Nothing; MAX_SLOTS];
        let claims = all.iter_mut().zip(slot_of.iter_mut().zip(needs.iter_mut()));
        for (&c, (own, (slot, need))) in contexts.iter().zip(claims) {
            *own = c;
            (*slot, *need) = self.claim_slot(c)?;
        }
        let ahead = self.claim_ahead(candidates, (&mut all, &mut slot_of, &mut needs), k);
        let all = head(&all, k + ahead);
        let var = self.whiten_query(posterior, x)?;
        let config = self.config;
        let dp = config.param_dim;
        let shared = Shared {
            posterior,
            sizes: config.sizes(),
            thompson: config.thompson(),
            preparation: config.preparation(),
            base: self.storage.base,
            query: Query {
                x,
                w: self.storage.query,
                var,
            },
            // param_dim ≤ MAX_DIM (validate); the box was checked in begin.
            params: Bounds::new(head(&self.param_lower, dp), head(&self.param_upper, dp))?,
            seed: self.seed,
            stream: self.stream,
        };
        let regions = Regions {
            contexts: self.storage.contexts,
            cores: self.storage.cores,
            kept: self.storage.kept,
            slots: self.storage.slots,
        };
        let claimed = Claimed {
            contexts: all,
            slot_of: &slot_of,
            needs: &needs,
        };
        let mut tasks = assign_tasks(&config, regions, &claimed);
        let threads = (config.threads, config.scratch().0);
        run_tasks(
            &shared,
            head_mut(&mut tasks, all.len()),
            self.storage.work,
            threads,
        );
        let cache = Cache {
            prepared: &mut self.storage.prepared,
            slots: &mut self.slots,
        };
        // all holds the k contexts, then those prepared ahead.
        mean_value(head(&tasks, all.len()), k, &slot_of, cache)
    }

    /// Claims slots for the unprepared `candidates` to prepare ahead of need
    /// after the `k` contexts already in `claimed`: as many as make the
    /// evaluation's preparations a multiple of the thread count, none when
    /// it has none (an evaluation without preparations stays short) or no
    /// slot is free. Returns their number.
    fn claim_ahead(
        &mut self,
        candidates: &[usize],
        claimed: (
            &mut [usize; MAX_SLOTS],
            &mut [usize; MAX_SLOTS],
            &mut [Needs; MAX_SLOTS],
        ),
        k: usize,
    ) -> usize {
        let (all, slot_of, needs) = claimed;
        let threads = self.config.threads.max(1);
        let preparations = head(needs, k)
            .iter()
            .filter(|&&n| n == Needs::Preparation)
            .count();
        if preparations == 0 {
            return 0;
        }
        let short = (threads - preparations % threads) % threads;
        let mut ahead = 0;
        for &c in candidates {
            if ahead == short || k + ahead >= MAX_SLOTS {
                break;
            }
            // A slot holds only prepared contexts.
            if self.storage.prepared.get(c) {
                continue;
            }
            let Ok((slot, _)) = self.slots.claim(c, self.config.n_slots()) else {
                break;
            };
            let j = k + ahead;
            if let (Some(own), Some(s), Some(n)) =
                (all.get_mut(j), slot_of.get_mut(j), needs.get_mut(j))
            {
                (*own, *s, *n) = (c, slot, Needs::Ahead);
                ahead += 1;
            }
        }
        ahead
    }

    /// Writes the query's whitened cross-covariance w(x) for every thread
    /// to read and returns its latent variance σ²(x) = k(x, x) − w·w
    /// (clamped at 0 against rounding).
    fn whiten_query<P: Posterior>(&mut self, posterior: &P, x: &[f64]) -> Result<f64, Error> {
        let (mean, var) = super::ucb::mean_variance(posterior, x, self.storage.query)?;
        if !(mean.is_finite() && var.is_finite()) {
            return Err(Error::NumericalFailure);
        }
        Ok(var)
    }

    /// The cache slot for context c and what its preparation needs: its own
    /// slot if it holds c, else the least recently used slot not claimed by
    /// the current query, marked empty until the work is done.
    fn claim_slot(&mut self, c: usize) -> Result<(usize, Needs), Error> {
        let (slot, holds) = self.slots.claim(c, self.config.n_slots())?;
        let needs = if holds {
            Needs::Nothing
        } else if !self.storage.prepared.get(c) {
            Needs::Preparation
        } else {
            Needs::Whitening
        };
        Ok((slot, needs))
    }
}

/// The storage regions an evaluation deals out to its contexts.
struct Regions<'t> {
    contexts: &'t [f64],
    cores: &'t mut [f64],
    kept: &'t mut [f64],
    slots: &'t mut [f64],
}

/// The contexts of an evaluation with the slot each claimed and what each
/// needs (entry j for `contexts[j]`).
struct Claimed<'c> {
    contexts: &'c [usize],
    slot_of: &'c [usize; MAX_SLOTS],
    needs: &'c [Needs; MAX_SLOTS],
}

/// Each claimed context's disjoint parts of the storage: its core and kept
/// samples (one pass over the contexts' chunks, N_s × N_nn comparisons),
/// then its slot's whitened representers.
fn assign_tasks<'t>(
    config: &AcesConfig,
    regions: Regions<'t>,
    claimed: &Claimed<'_>,
) -> [Option<Task<'t>>; MAX_SLOTS] {
    let sizes = config.sizes();
    let (core_len, wr_len) = (sizes.core_len(), sizes.whitened_len());
    let kept_len = config.kept_per_context();
    let ds = config.context_dim;
    let Claimed {
        contexts,
        slot_of,
        needs,
    } = *claimed;
    let k = contexts.len().min(MAX_SLOTS);
    let mut tasks: [Option<Task<'t>>; MAX_SLOTS] = core::array::from_fn(|_| None);
    let mut kept = regions.kept.chunks_exact_mut(kept_len.max(1));
    for (c, core) in regions.cores.chunks_exact_mut(core_len.max(1)).enumerate() {
        let kept: &mut [f64] = match (kept_len, kept.next()) {
            (0, _) => &mut [],
            (_, Some(part)) => part,
            (_, None) => break,
        };
        let Some(j) = head(contexts, k).iter().position(|&x| x == c) else {
            continue;
        };
        let (Some(task), Some(context), Some(&needs)) = (
            tasks.get_mut(j),
            regions.contexts.get(c * ds..(c + 1) * ds),
            needs.get(j),
        ) else {
            continue;
        };
        *task = Some(Task {
            context,
            index: c,
            core,
            kept,
            wr: &mut [],
            needs,
            value: Err(Error::NumericalFailure),
        });
    }
    for (s, wr) in regions.slots.chunks_exact_mut(wr_len.max(1)).enumerate() {
        if let Some(j) = head(slot_of, k).iter().position(|&v| v == s)
            && let Some(Some(task)) = tasks.get_mut(j)
        {
            task.wr = wr;
        }
    }
    tasks
}

/// The slot cache an evaluation updates.
struct Cache<'c, 'a> {
    prepared: &'c mut Flags<'a>,
    slots: &'c mut Slots,
}

/// The mean of the values of the first `needed` tasks, summed in their
/// order (the same bits for any thread count), or the first error among
/// them; the rest were prepared ahead of need and give no value. Each task
/// that succeeded is marked prepared and its slot as holding it.
fn mean_value(
    tasks: &[Option<Task<'_>>],
    needed: usize,
    slot_of: &[usize; MAX_SLOTS],
    cache: Cache<'_, '_>,
) -> Result<f64, Error> {
    let mut sum = 0.0;
    let mut first_error = None;
    for (j, (task, &slot)) in tasks.iter().zip(slot_of).enumerate() {
        let Some(task) = task else {
            if j < needed {
                return Err(Error::NumericalFailure);
            }
            continue;
        };
        match task.value {
            Ok(v) => {
                if j < needed {
                    sum += v;
                }
                cache.slots.hold(slot, task.index)?;
                cache.prepared.set(task.index, true);
            }
            Err(e) if j < needed => {
                first_error.get_or_insert(e);
            }
            Err(_) => {}
        }
    }
    match first_error {
        Some(e) => Err(e),
        None => Ok(sum / needed as f64),
    }
}

/// Err(DimensionMismatch) unless `x` has `dim` entries, then Err(NonFinite)
/// unless they are all finite.
fn finite_point(x: &[f64], dim: usize) -> Result<(), Error> {
    if x.len() != dim {
        return Err(Error::DimensionMismatch {
            expected: dim,
            found: x.len(),
        });
    }
    if x.iter().any(|v| !v.is_finite()) {
        return Err(Error::NonFinite);
    }
    Ok(())
}

/// What a context needs before its value in an evaluation.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Needs {
    /// Prepared, its whitened representers in its slot.
    Nothing,
    /// Prepared, its slot evicted: whiten its representers again.
    Whitening,
    /// Not yet prepared in this selection.
    Preparation,
    /// Not needed by this evaluation: prepared ahead of need, no value.
    Ahead,
}

/// What every context's work reads.
struct Shared<'s, P> {
    posterior: &'s P,
    sizes: EsSizes,
    thompson: ThompsonConfig,
    preparation: PreparationPlan,
    base: &'s [f64],
    query: Query<'s>,
    params: Bounds<'s>,
    seed: u64,
    stream: u64,
}

/// One context of an evaluation: its own parts of the storage and, once
/// done, its ES value.
struct Task<'t> {
    context: &'t [f64],
    index: usize,
    core: &'t mut [f64],
    kept: &'t mut [f64],
    wr: &'t mut [f64],
    needs: Needs,
    value: Result<f64, Error>,
}

impl Task<'_> {
    /// Prepares the context if needed, then its ES value. `work` is one
    /// thread's scratch.
    fn run<P: Posterior>(&mut self, shared: &Shared<'_, P>, work: &mut [f64]) {
        if self.needs == Needs::Ahead {
            self.value = self.prepare(shared, work).map(|()| 0.0);
            return;
        }
        self.value = self.prepare(shared, work).and_then(|()| {
            let context = es::PreparedContext {
                core: self.core,
                wr: self.wr,
                kept: self.kept,
            };
            es::value(
                shared.posterior,
                &shared.sizes,
                shared.base,
                &context,
                &shared.query,
                work,
            )
        });
    }

    fn prepare<P: Posterior>(
        &mut self,
        shared: &Shared<'_, P>,
        work: &mut [f64],
    ) -> Result<(), Error> {
        let sizes = &shared.sizes;
        match self.needs {
            Needs::Nothing => Ok(()),
            Needs::Whitening => {
                es::whiten_representers(shared.posterior, sizes, self.core, self.wr)
            }
            Needs::Preparation | Needs::Ahead => {
                let mut rng = Rng::new(
                    shared.seed,
                    shared.stream.wrapping_add(1 + self.index as u64),
                );
                let Preparation { sigma, thompson } = shared.preparation.carve(work)?;
                thompson::representers(
                    shared.posterior,
                    &shared.thompson,
                    self.context,
                    shared.params,
                    &mut rng,
                    thompson,
                    self.core,
                )?;
                es::whiten_representers(shared.posterior, sizes, self.core, self.wr)?;
                es::prepare_core(
                    shared.posterior,
                    sizes,
                    shared.base,
                    self.core,
                    self.wr,
                    sigma,
                    self.kept,
                )
            }
        }
    }
}

/// Runs the tasks: on the calling thread alone, or (with the `std` feature)
/// spread over up to `threads.0` scoped threads, each with its own scratch
/// of `threads.1` elements from `work`.
fn run_tasks<P: Posterior>(
    shared: &Shared<'_, P>,
    tasks: &mut [Option<Task<'_>>],
    work: &mut [f64],
    threads: (usize, usize),
) {
    #[cfg(feature = "std")]
    if threads.0 > 1 && tasks.len() > 1 {
        run_tasks_in_threads(shared, tasks, work, threads);
        return;
    }
    let _ = threads;
    for task in tasks.iter_mut().flatten() {
        task.run(shared, work);
    }
}

/// Deals the tasks to the threads, the least loaded first (a preparation
/// costs about as much as 50 evaluations: 11 M against 0.27 M multiply-adds
/// at the paper's sizes), preparations before the rest, and runs each group
/// on its own scoped thread; the first group on the calling thread.
///
/// Each thread is joined before this returns. The scope alone waits only for
/// the closures, and a thread may then still be running its thread-local
/// destructors in this library, after the call has returned to a C caller
/// that might unload it.
#[cfg(feature = "std")]
fn run_tasks_in_threads<P: Posterior>(
    shared: &Shared<'_, P>,
    tasks: &mut [Option<Task<'_>>],
    work: &mut [f64],
    (threads, scratch): (usize, usize),
) {
    const PREPARATION_COST: usize = 50;
    let threads = threads.min(tasks.len()).min(MAX_THREADS);
    let mut thread_of = [0usize; MAX_SLOTS];
    let mut load = [0usize; MAX_THREADS];
    for heavy in [true, false] {
        for (j, task) in tasks.iter().enumerate() {
            let Some(task) = task else { continue };
            if matches!(task.needs, Needs::Preparation | Needs::Ahead) != heavy {
                continue;
            }
            let t = (0..threads).fold(0, |b, t| if load[t] < load[b] { t } else { b });
            load[t] += if heavy { PREPARATION_COST } else { 1 };
            if let Some(slot) = thread_of.get_mut(j) {
                *slot = t;
            }
        }
    }
    let mut groups: [[Option<&mut Task<'_>>; MAX_SLOTS]; MAX_THREADS] =
        core::array::from_fn(|_| core::array::from_fn(|_| None));
    for (j, task) in tasks.iter_mut().enumerate() {
        if let (Some(task), Some(&t)) = (task.as_mut(), thread_of.get(j))
            && let Some(place) = groups[t].get_mut(j)
        {
            *place = Some(task);
        }
    }
    let mut works = work.chunks_exact_mut(scratch.max(1));
    std::thread::scope(|scope| {
        let (first, others) = groups.split_at_mut(1);
        let first_work = works.next();
        let mut handles: [Option<std::thread::ScopedJoinHandle<'_, ()>>; MAX_THREADS] =
            core::array::from_fn(|_| None);
        let spawned = others.iter_mut().take(threads - 1).zip(&mut works);
        for (handle, (group, w)) in handles.iter_mut().zip(spawned) {
            *handle = Some(scope.spawn(move || {
                for task in group.iter_mut().flatten() {
                    task.run(shared, w);
                }
            }));
        }
        if let Some(w) = first_work {
            for task in first[0].iter_mut().flatten() {
                task.run(shared, w);
            }
        }
        for handle in handles.into_iter().flatten() {
            // A worker's panic goes on as the scope would have sent it on.
            if let Err(panic) = handle.join() {
                std::panic::resume_unwind(panic);
            }
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::acquisition::testgp::DenseGp;
    use std::vec::Vec;

    /// A valid box.
    fn bx<'a>(lower: &'a [f64], upper: &'a [f64]) -> Bounds<'a> {
        Bounds::new(lower, upper).unwrap()
    }

    fn config(n_contexts: usize, n_neighbours: usize) -> AcesConfig {
        AcesConfig {
            context_dim: 2,
            param_dim: 1,
            capacity: 12,
            n_contexts,
            n_representers: 6,
            n_trial_points: 40,
            n_samples: 300,
            n_outcomes: 5,
            n_neighbours,
            threads: 1,
            sample_precision: SamplePrecision::F64,
        }
    }

    fn gp() -> DenseGp {
        DenseGp::toy(3, 12, 4)
    }

    fn started<'b>(cfg: &AcesConfig, gp: &DenseGp, buf: &'b mut Vec<f64>, stream: u64) -> Aces<'b> {
        buf.resize(cfg.required_len().unwrap(), 0.0);
        let mut a = Aces::new(cfg, buf).unwrap();
        a.begin(
            gp,
            bx(&[0.0, 0.0], &[1.0, 1.0]),
            bx(&[0.0], &[1.0]),
            7,
            stream,
        )
        .unwrap();
        a
    }

    /// The bits of `a`'s values at `queries`, in their order.
    fn value_bits<'q>(
        a: &mut Aces<'_>,
        gp: &DenseGp,
        queries: impl Iterator<Item = &'q [f64; 3]>,
    ) -> Vec<u64> {
        queries.map(|x| a.value(gp, x).unwrap().to_bits()).collect()
    }

    /// The contexts of `a`'s set by distance to `x`'s context in length
    /// scales of `gp` (the box is the unit square), nearest first.
    fn by_distance(a: &Aces<'_>, gp: &DenseGp, x: &[f64]) -> Vec<usize> {
        let d2 = |c: usize| {
            let s = a.context(c).unwrap();
            (0..2)
                .map(|i| ((x[i] - s[i]) / gp.length_scales[i]).powi(2))
                .sum::<f64>()
        };
        let mut order: Vec<usize> = (0..a.n_active()).collect();
        order.sort_by(|&b, &c| d2(b).total_cmp(&d2(c)));
        order
    }

    const QUERIES: [[f64; 3]; 4] = [
        [0.2, 0.3, 0.5],
        [0.8, 0.7, 0.1],
        [0.5, 0.5, 0.9],
        [0.1, 0.9, 0.4],
    ];

    #[test]
    fn aces_with_every_context_as_neighbour_is_the_mean_of_es_over_all() {
        let gp = gp();
        let cfg = config(6, 6);
        let mut buf = Vec::new();
        let mut a = started(&cfg, &gp, &mut buf, 0);
        for x in QUERIES {
            let aces = a.value(&gp, &x).unwrap();
            let es: Vec<f64> = (0..6)
                .map(|c| a.entropy_search(&gp, c, &x).unwrap())
                .collect();
            let mean = es.iter().sum::<f64>() / 6.0;
            assert!((aces - mean).abs() < 1e-12, "{aces} vs {mean}");
            assert!(es.iter().any(|&v| v != es[0]), "contexts should differ");
        }
    }

    #[test]
    fn aces_1_is_es_of_the_context_nearest_in_length_scale_units() {
        let gp = gp();
        let cfg = config(10, 1);
        let mut buf = Vec::new();
        let mut a = started(&cfg, &gp, &mut buf, 0);
        for x in QUERIES {
            let nearest = by_distance(&a, &gp, &x)[0];
            let want = a.entropy_search(&gp, nearest, &x).unwrap();
            assert_eq!(a.value(&gp, &x).unwrap().to_bits(), want.to_bits());
        }
    }

    #[test]
    fn aces_k_is_the_mean_of_es_over_the_k_nearest_contexts() {
        let gp = gp();
        let (n_contexts, k) = (10, 4);
        let cfg = config(n_contexts, k);
        let mut buf = Vec::new();
        let mut a = started(&cfg, &gp, &mut buf, 0);
        assert_eq!(a.n_active(), n_contexts);
        assert!(a.context(n_contexts - 1).is_some() && a.context(n_contexts).is_none());
        for (q, x) in QUERIES.iter().enumerate() {
            let mut nearest = by_distance(&a, &gp, x);
            nearest.truncate(k);
            let es: Vec<f64> = nearest
                .iter()
                .map(|&c| a.entropy_search(&gp, c, x).unwrap())
                .collect();
            let want = es.iter().sum::<f64>() / k as f64;
            let got = a.value(&gp, x).unwrap();
            assert!((got - want).abs() < 1e-12, "{got} vs {want}");
            if q == 0 {
                // The first query's neighbours are what the slots hold.
                let mut held: Vec<usize> = a.slots.context[..cfg.n_slots()]
                    .iter()
                    .copied()
                    .filter(|&c| c != EMPTY)
                    .collect();
                held.sort_unstable();
                nearest.sort_unstable();
                assert_eq!(held, nearest);
            }
        }
    }

    #[test]
    fn queries_are_refused_before_a_selection_and_for_another_posterior() {
        let cfg = config(6, 3);
        let mut buf = std::vec![0.0; cfg.required_len().unwrap()];
        let mut a = Aces::new(&cfg, &mut buf).unwrap();
        let x = QUERIES[0];
        // Not begun: refused even for a posterior of the size it holds (0).
        let empty = DenseGp::new(&[0.3, 0.3, 0.3], 1.0, 1e-4, &[], &[]);
        assert_eq!(a.value(&empty, &x), Err(Error::InvalidConfig("posterior")));
        let gp = gp();
        a.begin(&gp, bx(&[0.0, 0.0], &[1.0, 1.0]), bx(&[0.0], &[1.0]), 7, 0)
            .unwrap();
        let want = a.value(&gp, &x).unwrap();
        let more = gp.with_observation(&[0.5, 0.5, 0.5], 0.1);
        assert_eq!(a.value(&more, &x), Err(Error::InvalidConfig("posterior")));
        let wide = DenseGp::toy(4, 12, 4);
        assert_eq!(
            a.value(&wide, &[0.2, 0.3, 0.5, 0.5]),
            Err(Error::InvalidConfig("posterior"))
        );
        assert_eq!(a.value(&gp, &x).unwrap().to_bits(), want.to_bits());
    }

    #[test]
    fn every_limit_is_accepted_and_the_next_value_refused() {
        let ok = config(8, 3);
        let many = AcesConfig {
            n_contexts: 100,
            ..ok
        };
        let wide = |param_dim| AcesConfig {
            context_dim: 1,
            param_dim,
            ..ok
        };
        let reps = |n_representers, n_trial_points| AcesConfig {
            n_representers,
            n_trial_points,
            ..ok
        };
        let samples = |n_samples| AcesConfig { n_samples, ..ok };
        let neighbours = |n_neighbours| AcesConfig {
            n_neighbours,
            ..many
        };
        let most = if cfg!(feature = "std") {
            MAX_THREADS
        } else {
            1
        };
        let max_samples = usize::try_from(MAX_SAMPLES).unwrap();
        let cases = [
            (wide(MAX_DIM - 1), None),
            (wide(MAX_DIM), Some("context_dim")),
            (reps(0, 40), Some("n_representers")),
            (reps(40, 40), None),
            (reps(MAX_REPRESENTERS, MAX_REPRESENTERS), None),
            (reps(MAX_REPRESENTERS + 1, 100), Some("n_representers")),
            (samples(max_samples), None),
            (samples(max_samples + 1), Some("n_samples")),
            (neighbours(MAX_SLOTS), None),
            (neighbours(MAX_SLOTS + 1), Some("n_neighbours")),
            (
                AcesConfig {
                    n_neighbours: 8,
                    ..ok
                },
                None,
            ),
            (
                AcesConfig {
                    threads: most,
                    ..ok
                },
                None,
            ),
        ];
        for (cfg, refusal) in cases {
            assert_eq!(
                cfg.validate(),
                refusal.map_or(Ok(()), |f| Err(Error::InvalidConfig(f))),
                "{cfg:?}"
            );
        }
    }

    #[test]
    fn the_slots_are_the_neighbours_and_spares_up_to_the_set_and_the_limit() {
        let slots = |n_contexts, n_neighbours| config(n_contexts, n_neighbours).n_slots();
        assert_eq!(slots(100, 1), 1 + SPARE_SLOTS);
        assert_eq!(slots(100, 20), 20 + SPARE_SLOTS);
        assert_eq!(slots(5, 1), 5);
        assert_eq!(slots(100, MAX_SLOTS), MAX_SLOTS);
    }

    #[test]
    fn the_thompson_rank_cap_is_half_the_trial_points_up_to_max_rank() {
        for (points, cap) in [
            (1, 1),
            (3, 1),
            (40, 20),
            (2 * MAX_RANK, MAX_RANK),
            (500, MAX_RANK),
        ] {
            let cfg = AcesConfig {
                n_trial_points: points,
                ..config(8, 3)
            };
            assert_eq!(cfg.thompson().max_rank, cap, "{points} trial points");
        }
    }

    #[test]
    fn the_largest_part_names_its_field_and_the_first_of_equals() {
        assert_eq!(largest(&[(3, "a"), (5, "b"), (5, "c"), (1, "d")]), "b");
    }

    #[test]
    fn es_of_a_context_is_the_es_of_its_core_rebuilt_from_its_own_stream() {
        let gp = gp();
        let cfg = config(6, 2);
        let (seed, stream) = (7, 5);
        let mut buf = Vec::new();
        let mut a = started(&cfg, &gp, &mut buf, stream);
        let (sizes, t) = (cfg.sizes(), cfg.thompson());
        let base = a.storage.base.to_vec();
        let x = QUERIES[1];
        for c in [0, 3] {
            let got = a.entropy_search(&gp, c, &x).unwrap();
            // From scratch: the representers drawn from stream + 1 + c, their
            // core, and ES at x with the query's own posterior variance.
            let context = a.context(c).unwrap().to_vec();
            let mut core = std::vec![0.0; sizes.core_len()];
            let mut work = std::vec![0.0; t.work_len()];
            let mut rng = Rng::new(seed, stream + 1 + c as u64);
            let params = bx(&[0.0], &[1.0]);
            thompson::representers(&gp, &t, &context, params, &mut rng, &mut work, &mut core)
                .unwrap();
            let mut wr = std::vec![0.0; sizes.whitened_len()];
            es::whiten_representers(&gp, &sizes, &mut core, &mut wr).unwrap();
            let mut sigma = std::vec![0.0; sizes.prepare_work_len()];
            es::prepare_core(&gp, &sizes, &base, &mut core, &wr, &mut sigma, &mut []).unwrap();
            let mut w = std::vec![0.0; cfg.capacity];
            let (_, var) = crate::acquisition::ucb::mean_variance(&gp, &x, &mut w).unwrap();
            let query = Query { x: &x, w: &w, var };
            let prepared = es::PreparedContext {
                core: &core,
                wr: &wr,
                kept: &[],
            };
            let mut scratch = std::vec![0.0; sizes.value_work_len()];
            let want = es::value(&gp, &sizes, &base, &prepared, &query, &mut scratch).unwrap();
            assert_eq!(got.to_bits(), want.to_bits(), "context {c}");
        }
    }

    /// [`DenseGp`] whose whitening reports a NaN mean at the points of the
    /// contexts in `bad`: a preparation there fails.
    struct Poisoned {
        gp: DenseGp,
        bad: Vec<Vec<f64>>,
    }

    impl Posterior for Poisoned {
        fn input_dim(&self) -> usize {
            self.gp.input_dim()
        }
        fn len(&self) -> usize {
            self.gp.len()
        }
        fn prior_covariance(&self, a: &[f64], b: &[f64]) -> f64 {
            self.gp.prior_covariance(a, b)
        }
        fn noise_variance(&self) -> f64 {
            self.gp.noise_variance()
        }
        fn whiten(&self, x: &[f64], w: &mut [f64]) -> Result<f64, Error> {
            let mean = self.gp.whiten(x, w)?;
            let poisoned = self.bad.iter().any(|s| s[..] == x[..2]);
            Ok(if poisoned { f64::NAN } else { mean })
        }
        fn squared_distance_in_length_scales(&self, a: &[f64], b: &[f64]) -> f64 {
            self.gp.squared_distance_in_length_scales(a, b)
        }
    }

    /// The bits of ACES's value at the first query, for `cfg` begun on the
    /// toy posterior, where the points whose context `bad` gives fail;
    /// `bad` is given the set and its order of distance to the query.
    fn value_with_failing(
        cfg: &AcesConfig,
        bad: impl Fn(&Aces<'_>, &[usize]) -> Vec<Vec<f64>>,
    ) -> Result<u64, Error> {
        let gp = gp();
        let mut buf = Vec::new();
        let mut a = started(cfg, &gp, &mut buf, 0);
        let x = QUERIES[0];
        let order = by_distance(&a, &gp, &x);
        let poisoned = Poisoned {
            bad: bad(&a, &order),
            gp,
        };
        a.value(&poisoned, &x).map(f64::to_bits)
    }

    /// The contexts `which` of `a`'s set.
    fn contexts_of(a: &Aces<'_>, which: &[usize]) -> Vec<Vec<f64>> {
        which
            .iter()
            .map(|&c| a.context(c).unwrap().to_vec())
            .collect()
    }

    #[test]
    fn a_needed_context_that_fails_fails_the_value() {
        // The second nearest of three neighbours.
        let got = value_with_failing(&config(10, 3), |a, order| contexts_of(a, &order[1..2]));
        assert_eq!(got, Err(Error::NumericalFailure));
    }

    #[test]
    fn a_query_whose_own_mean_is_not_finite_is_refused() {
        // ES reads the query's variance, not its mean; the mean is checked.
        let own = |_: &Aces<'_>, _: &[usize]| std::vec![QUERIES[0][..2].to_vec()];
        assert_eq!(
            value_with_failing(&config(6, 3), own),
            Err(Error::NumericalFailure)
        );
    }

    #[cfg(feature = "std")]
    #[test]
    fn a_context_prepared_ahead_of_need_that_fails_leaves_the_value_alone() {
        // One neighbour; every other context fails, so the one a second
        // thread prepares ahead of need does.
        let others = |a: &Aces<'_>, order: &[usize]| contexts_of(a, &order[1..]);
        let one = value_with_failing(&config(10, 1), others).unwrap();
        let two = AcesConfig {
            threads: 2,
            ..config(10, 1)
        };
        assert_eq!(value_with_failing(&two, others), Ok(one));
    }

    #[cfg(feature = "std")]
    #[test]
    fn values_are_the_same_bits_on_every_thread_count() {
        let gp = gp();
        // 40 contexts, 5 neighbours, 13 slots: queries prepare, re-whiten
        // evicted contexts and reuse cached ones.
        let grid: Vec<[f64; 3]> = (0..50)
            .map(|i| {
                [
                    (i % 7) as f64 / 6.0,
                    ((i * 3) % 11) as f64 / 10.0,
                    (i % 5) as f64 / 4.0,
                ]
            })
            .collect();
        let run = |threads: usize| -> Vec<u64> {
            let cfg = AcesConfig {
                threads,
                ..config(40, 5)
            };
            let mut buf = Vec::new();
            let mut a = started(&cfg, &gp, &mut buf, 2);
            grid.iter()
                .map(|x| a.value(&gp, x).unwrap().to_bits())
                .collect()
        };
        let one = run(1);
        for threads in [2, 3, MAX_THREADS] {
            assert_eq!(run(threads), one, "{threads} threads");
        }
        // Each thread beyond the first brings its own scratch region.
        let (one, two) = (
            config(40, 5).required_len().unwrap(),
            AcesConfig {
                threads: 2,
                ..config(40, 5)
            }
            .required_len()
            .unwrap(),
        );
        assert_eq!(two - one, config(40, 5).scratch().0);
    }

    #[cfg(feature = "std")]
    #[test]
    fn idle_threads_prepare_the_nearest_unneeded_contexts_ahead_of_need() {
        let gp = gp();
        let x = [0.3, 0.6, 0.5];
        let prepared = |threads: usize| {
            let cfg = AcesConfig {
                threads,
                ..config(40, 5)
            };
            let mut buf = Vec::new();
            let mut a = started(&cfg, &gp, &mut buf, 2);
            let value = a.value(&gp, &x).unwrap();
            let count = (0..40).filter(|&c| a.storage.prepared.get(c)).count();
            (value.to_bits(), count)
        };
        let (one, alone) = prepared(1);
        assert_eq!(alone, 5, "one thread prepares the neighbours only");
        // Five preparations: one more fills two threads' (and three's) share.
        for threads in [2, 3] {
            assert_eq!(prepared(threads), (one, 6), "{threads} threads");
        }
        // Eight threads: three more, from the ranked candidates.
        assert_eq!(prepared(MAX_THREADS), (one, 8));
    }

    #[test]
    fn values_do_not_depend_on_query_order_or_slot_evictions() {
        let gp = gp();
        // 40 contexts, 9 cache slots: the sweep below recomputes evicted ones.
        let cfg = config(40, 1);
        assert!(cfg.n_slots() < 40);
        let mut b1 = Vec::new();
        let mut b2 = Vec::new();
        let mut a = started(&cfg, &gp, &mut b1, 3);
        let mut b = started(&cfg, &gp, &mut b2, 3);
        let grid: Vec<[f64; 3]> = (0..60)
            .map(|i| [(i % 8) as f64 / 7.0, (i / 8) as f64 / 7.0, 0.5])
            .collect();
        let forward = value_bits(&mut a, &gp, grid.iter());
        let mut backward = value_bits(&mut b, &gp, grid.iter().rev());
        backward.reverse();
        assert_eq!(forward, backward);
        let again = value_bits(&mut a, &gp, grid.iter());
        assert_eq!(forward, again);
    }

    /// An acquisition over `buf` begun from seed 7 and a stream.
    type Begin = for<'b> fn(&AcesConfig, &DenseGp, &'b mut Vec<f64>, u64) -> Aces<'b>;

    #[test]
    fn same_seed_and_stream_give_bit_identical_values_and_streams_differ() {
        let gp = gp();
        let modes: [(&str, AcesConfig, Begin); 2] = [
            ("ACES", config(8, 3), started),
            ("local", config(1, 1), local),
        ];
        for (mode, cfg, begin) in modes {
            let (mut b1, mut b2, mut b3) = (Vec::new(), Vec::new(), Vec::new());
            let mut a = begin(&cfg, &gp, &mut b1, 5);
            let mut b = begin(&cfg, &gp, &mut b2, 5);
            let mut c = begin(&cfg, &gp, &mut b3, 6);
            for x in QUERIES {
                let va = a.value(&gp, &x).unwrap();
                assert_eq!(va.to_bits(), b.value(&gp, &x).unwrap().to_bits(), "{mode}");
                assert_ne!(va.to_bits(), c.value(&gp, &x).unwrap().to_bits(), "{mode}");
            }
        }
    }

    #[test]
    fn plain_es_uses_the_given_context_only() {
        let gp = gp();
        let cfg = config(8, 3);
        let mut buf = std::vec![0.0; cfg.required_len().unwrap()];
        let mut a = Aces::new(&cfg, &mut buf).unwrap();
        a.begin_at(&gp, &[0.3, 0.6], bx(&[0.0], &[1.0]), 1, 2)
            .unwrap();
        assert_eq!(a.n_active(), 1);
        assert_eq!(a.context(0), Some(&[0.3, 0.6][..]));
        let x = [0.3, 0.6, 0.2];
        assert_eq!(
            a.value(&gp, &x).unwrap(),
            a.entropy_search(&gp, 0, &x).unwrap()
        );
        assert!(a.entropy_search(&gp, 1, &x).is_err());
    }

    /// Plain ES begun at context `s` from seed 7 and `stream`, at x.
    fn plain_es_at(cfg: &AcesConfig, gp: &DenseGp, stream: u64, x: &[f64; 3]) -> f64 {
        let mut buf = std::vec![0.0; cfg.required_len().unwrap()];
        let mut a = Aces::new(cfg, &mut buf).unwrap();
        a.begin_at(gp, &x[..2], bx(&[0.0], &[1.0]), 7, stream)
            .unwrap();
        a.entropy_search(gp, 0, x).unwrap()
    }

    fn local<'b>(cfg: &AcesConfig, gp: &DenseGp, buf: &'b mut Vec<f64>, stream: u64) -> Aces<'b> {
        buf.resize(cfg.required_len().unwrap(), 0.0);
        let mut a = Aces::new(cfg, buf).unwrap();
        a.begin_local(gp, bx(&[0.0], &[1.0]), 7, stream).unwrap();
        a
    }

    #[test]
    fn local_mode_is_plain_es_prepared_at_the_query_context_bit_for_bit() {
        let gp = gp();
        let cfg = config(1, 1);
        let mut buf = Vec::new();
        let mut a = local(&cfg, &gp, &mut buf, 4);
        // Contexts change from query to query, and come back.
        let queries = [
            QUERIES[0],
            QUERIES[1],
            [0.2, 0.3, 0.1],
            QUERIES[2],
            QUERIES[0],
        ];
        let mut values = Vec::new();
        for x in queries {
            let v = a.value(&gp, &x).unwrap();
            assert_eq!(
                v.to_bits(),
                plain_es_at(&cfg, &gp, 4, &x).to_bits(),
                "{x:?}"
            );
            assert_eq!(a.context(0), Some(&x[..2]));
            values.push(v);
        }
        // The test can fail: the values are positive and differ with s.
        assert!(values.iter().all(|&v| v > 0.0), "{values:?}");
        assert_ne!(values[0], values[1]);
    }

    #[test]
    fn local_values_are_a_function_of_the_query_within_a_selection() {
        let gp = gp();
        let cfg = config(1, 1);
        let (mut b1, mut b2) = (Vec::new(), Vec::new());
        let mut a = local(&cfg, &gp, &mut b1, 5);
        let mut b = local(&cfg, &gp, &mut b2, 5);
        let forward = value_bits(&mut a, &gp, QUERIES.iter());
        // Another order, each query twice in a row: the same bits.
        let mut backward: Vec<u64> = QUERIES
            .iter()
            .rev()
            .map(|x| {
                let v = b.value(&gp, x).unwrap().to_bits();
                assert_eq!(b.value(&gp, x).unwrap().to_bits(), v);
                v
            })
            .collect();
        backward.reverse();
        assert_eq!(forward, backward);
        let again = value_bits(&mut a, &gp, QUERIES.iter());
        assert_eq!(forward, again);
    }

    #[test]
    fn local_mode_refuses_bad_queries_and_values_stay_the_same() {
        let gp = gp();
        let cfg = config(1, 1);
        let mut buf = Vec::new();
        let mut a = local(&cfg, &gp, &mut buf, 2);
        let x = QUERIES[1];
        let want = a.value(&gp, &x).unwrap().to_bits();
        assert_eq!(a.value(&gp, &[0.5, f64::NAN, 0.5]), Err(Error::NonFinite));
        assert!(a.value(&gp, &[0.5, 0.5]).is_err());
        assert!(a.value(&gp.with_observation(&x, 0.0), &x).is_err());
        assert_eq!(a.context(0), Some(&x[..2]), "a refused query moves nothing");
        assert_eq!(a.value(&gp, &x).unwrap().to_bits(), want);
        // A reversed box is refused when it is made.
        assert!(Bounds::new(&[1.0], &[0.0]).is_err());
        assert!(
            a.begin_local(&gp, bx(&[0.0, 0.0], &[1.0, 1.0]), 7, 2)
                .is_err()
        );
        // begin() and begin_at() leave local mode.
        a.begin_at(&gp, &[0.3, 0.6], bx(&[0.0], &[1.0]), 7, 2)
            .unwrap();
        let y = [0.8, 0.1, 0.5];
        assert_eq!(
            a.value(&gp, &y).unwrap(),
            a.entropy_search(&gp, 0, &y).unwrap()
        );
        assert_eq!(a.context(0), Some(&[0.3, 0.6][..]));
    }

    #[test]
    fn only_a_single_context_keeps_its_samples() {
        let one = config(1, 1);
        let many = config(8, 1);
        assert!(one.keeps_samples() && !many.keeps_samples());
        let s = one.sizes();
        // Compared with the same sizes without kept samples.
        let per_context = one.context_dim + 1 + s.core_len();
        // Kept samples make the single context's buffer the larger one.
        assert_eq!(
            many.required_len().unwrap() + s.samples_len(),
            one.required_len().unwrap()
                + 7 * per_context
                + (many.n_slots() - one.n_slots()) * s.whitened_len()
        );
    }

    #[test]
    fn the_plan_adds_up_to_the_parts_that_name_the_fields() {
        let threads = if cfg!(feature = "std") { 3 } else { 1 };
        for cfg in [
            config(1, 1),
            config(8, 3),
            config(40, 5),
            AcesConfig {
                threads,
                ..config(40, 5)
            },
        ] {
            let parts: usize = cfg.parts().iter().map(|(len, _)| len).sum();
            assert_eq!(cfg.required_len(), Ok(parts), "{cfg:?}");
        }
    }

    #[test]
    fn invalid_configs_name_their_field() {
        let ok = config(8, 3);
        let cases: [(AcesConfig, &str); 10] = [
            (
                AcesConfig {
                    context_dim: 0,
                    ..ok
                },
                "context_dim",
            ),
            (AcesConfig { param_dim: 0, ..ok }, "param_dim"),
            (
                AcesConfig {
                    n_contexts: 0,
                    ..ok
                },
                "n_contexts",
            ),
            (
                AcesConfig {
                    n_trial_points: 0,
                    ..ok
                },
                "n_trial_points",
            ),
            (
                AcesConfig {
                    n_representers: 41,
                    ..ok
                },
                "n_representers",
            ),
            (AcesConfig { n_samples: 0, ..ok }, "n_samples"),
            (
                AcesConfig {
                    n_outcomes: 0,
                    ..ok
                },
                "n_outcomes",
            ),
            (
                AcesConfig {
                    n_neighbours: 9,
                    ..ok
                },
                "n_neighbours",
            ),
            (AcesConfig { threads: 0, ..ok }, "threads"),
            (
                AcesConfig {
                    threads: if cfg!(feature = "std") {
                        MAX_THREADS + 1
                    } else {
                        2
                    },
                    ..ok
                },
                "threads",
            ),
        ];
        for (cfg, field) in cases {
            assert_eq!(cfg.required_len(), Err(Error::InvalidConfig(field)));
        }
    }

    #[test]
    fn misuse_is_an_error_not_a_panic() {
        let gp = gp();
        let cfg = config(8, 3);
        let need = cfg.required_len().unwrap();
        let mut buf = std::vec![0.0; need];
        assert!(Aces::new(&cfg, &mut buf[..need - 1]).is_err());
        let mut a = Aces::new(&cfg, &mut buf).unwrap();
        let x = [0.5, 0.5, 0.5];
        assert!(a.value(&gp, &x).is_err(), "before begin");
        assert!(
            a.begin(&gp, bx(&[0.0], &[1.0]), bx(&[0.0], &[1.0]), 0, 0)
                .is_err()
        );
        // A reversed parameter box is refused when it is made.
        assert!(Bounds::new(&[1.0], &[0.0]).is_err());
        a.begin(&gp, bx(&[0.0, 0.0], &[1.0, 1.0]), bx(&[0.0], &[1.0]), 0, 0)
            .unwrap();
        assert!(a.value(&gp, &[0.5, 0.5]).is_err());
        assert_eq!(a.value(&gp, &[0.5, f64::NAN, 0.5]), Err(Error::NonFinite));
        // A posterior that changed since begin() is refused.
        let other = gp.with_observation(&x, 0.0);
        assert!(a.value(&other, &x).is_err());
        let small = DenseGp::toy(3, 20, 1);
        assert_eq!(
            a.begin(
                &small,
                bx(&[0.0, 0.0], &[1.0, 1.0]),
                bx(&[0.0], &[1.0]),
                0,
                0
            ),
            Err(Error::CapacityExhausted)
        );
    }
}
