//! The ask/tell engine: contextual policy search by Random, BO-CPS-UCB,
//! BO-CPS-ES, ACES or ACES_local over one GP (Metzen 2015, §II–IV;
//! docs/algorithm.md §1.4).
//!
//! `select()` returns the next trial's context and parameters, `tell()`
//! records its reward, `policy()` maps a context to the parameters of the
//! configured upper-level policy ([`crate::PolicyKind`]). All storage is
//! carved from one caller buffer of [`Optimizer::required_len`] f64.
//!
//! Per selection: the first `initial_random` trials, and every trial of the
//! Random strategy, are uniform. Otherwise the hyperparameters are refitted
//! first if the [`Refit`] policy says so, then
//! - UCB: the context is drawn uniformly (the environment's role in BO-CPS),
//!   θ maximises μ + κσ by DIRECT, refined by bounded L-BFGS with central
//!   difference gradients (step 1e-6 of each range) and kept only if better;
//! - ES: the context is drawn uniformly, θ maximises ES in that context by
//!   CMA-ES from the centre of the parameter box;
//! - ACES: (s, θ) maximises ACES by CMA-ES over the joint box from its
//!   centre (`select_params` fixes s and searches θ);
//! - ACES_local: (s, θ) maximises ES_s(s, θ), entropy search prepared in the
//!   query's own context at each evaluation, by the same CMA-ES; the
//!   representers and base draws of every evaluation come from the
//!   selection's acquisition streams, so the objective is a deterministic
//!   function of (s, θ). `select_params` is then plain ES at the given s.
//! - for ES, ACES and ACES_local, `inner_restarts` further CMA-ES runs start at uniform
//!   draws in the box, each with the full budget, and the best point wins.
//!
//! Randomness: selection t (counted from 0 over successful `select` and
//! `select_params` calls) draws from Rng(seed, stream(t, purpose)) (CMA-ES
//! run r from stream(t, INNER) + r), so the
//! state to persist is the observations, the hyperparameters and jitter and
//! the counters; nothing of a generator.
//!
//! Failed trials ([`Optimizer::tell_failure`]: a safety stop, a ball that
//! never lands, a simulation that diverges) are kept with a flag, count
//! against the capacity and are told to the GP with an imputed reward, one
//! value for all of them:
//!
//!   r_fail = min_i r_i − sd(r),
//!
//! the worst successful reward less the population standard deviation of
//! the successful rewards r (taken as 1 when they are all equal, a single
//! one included, as in the GP's output standardisation), so about one
//! standardised unit below the worst success; −f64::MAX if that overflows.
//! Before the first success r_fail = 0: the stored outputs are then all
//! equal, standardise to 0 and leave the model at its prior. r_fail is
//! recomputed from the successes at every tell and written with the new row
//! in one step of the GP: the factor depends on the inputs only, so the
//! revision is exact and costs O(n) beyond the row's O(n²). Everything that
//! reads the trials sees the imputed reward, C-REPS on the trials
//! ([`PolicyKind::Creps`](crate::PolicyKind::Creps)) included: a failed
//! trial weighs like a trial worse than every success, consistently with
//! the model. The paper has no failed trials; the rule is this crate's.

mod checkpoint;
mod config;
mod layout;
mod policy;
#[cfg(test)]
mod policy_tests;
mod scratch;
mod select;
mod state;
#[cfg(test)]
pub(crate) mod tests;

pub use config::{
    Config, Hyperprior, MAX_CONTEXT_DIM, MAX_FIT_RESTARTS, MAX_INNER_RESTARTS, MAX_PARAM_DIM,
    RECOMMENDED_INNER_EVALUATIONS, RECOMMENDED_INNER_RESTARTS, Refit, Strategy,
};

use crate::Error;
use crate::acquisition::{Aces, AcesConfig};
use crate::gp::{
    FitConfig, Gp, GpConfig, Hyperparameters, LogNormalPrior, MAX_DIM, standardisation,
};
use crate::optimise::cmaes::CmaesConfig;
use crate::optimise::lbfgs::LbfgsConfig;
use crate::plan::{Flags, Plan};
use crate::random::Rng;
use crate::slices::{copy, head, head_mut};
use config::ValidConfig;
use layout::KeptRegions;
use policy::ModelStamp;
use select::{Select, Selection};

/// Stream purposes within one selection.
const RANDOM: u64 = 0;
const FIT: u64 = 1;
const ACQUISITION: u64 = 2;
const INNER: u64 = 3;

/// Stream of `purpose` in selection t. The acquisition uses the 2²⁴
/// streams from stream(t, ACQUISITION) up (one per context).
fn stream(t: u64, purpose: u64) -> u64 {
    (t << 28) | (purpose << 24)
}

/// Budget of the L-BFGS refinement of the UCB optimum.
const REFINE: LbfgsConfig = LbfgsConfig {
    memory: 5,
    max_iterations: 20,
    gradient_tolerance: 1e-8,
    value_tolerance: 1e-12,
};

/// A selection's context, parameters and acquisition value (None: drawn
/// uniformly).
type Choice = ([f64; MAX_CONTEXT_DIM], [f64; MAX_PARAM_DIM], Option<f64>);

/// Counters persisted with the observations (module doc, "Randomness";
/// [`state`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Counters {
    /// Successful selections so far: the t of the next one.
    selections: u64,
    /// Trial count at the last hyperparameter fit.
    fitted_trials: usize,
}

/// The ask/tell optimiser; storage borrowed from one buffer.
pub struct Optimizer<'a> {
    config: Config,
    gp: Gp<'a>,
    /// ES / ACES state (None for Random and UCB).
    acquisition: Option<Aces<'a>>,
    /// Scratch shared by the fit, the policy's training and the selection.
    work: &'a mut [f64],
    /// C-REPS weights W (param_dim × (1 + context_dim)).
    policy_weights: &'a mut [f64],
    /// Trial count the policy was trained on (0: never trained).
    policy_trials: usize,
    /// The GP mean's weights α (capacity), valid for the model state
    /// `mean_stamp` (None: not computed).
    mean_weights: &'a mut [f64],
    mean_stamp: Option<ModelStamp>,
    /// C-REPS weights trained on the model's predictions, valid for
    /// `model_policy_stamp`.
    model_policy_weights: &'a mut [f64],
    model_policy_stamp: Option<ModelStamp>,
    counters: Counters,
    /// Per trial (capacity): whether it failed (`tell_failure`).
    failed: Flags<'a>,
    /// Number of failed trials, the count of set flags in `failed`.
    failures: usize,
}

/// A point of at most MAX_DIM coordinates, its length part of the value:
/// a joint input (s, θ), a corner of the joint box, a CMA-ES start.
type Point = heapless::Vec<f64, MAX_DIM>;

/// The coordinates of `context` then `params` as one point;
/// Err(DimensionMismatch) beyond MAX_DIM (never for a validated
/// configuration's lengths).
fn concat(context: &[f64], params: &[f64]) -> Result<Point, Error> {
    let mut x = Point::new();
    x.extend_from_slice(context)
        .and_then(|()| x.extend_from_slice(params))
        .map_err(|()| Error::DimensionMismatch {
            expected: MAX_DIM,
            found: context.len() + params.len(),
        })?;
    Ok(x)
}

/// `context` followed by `dp` zeros, the parameters still to be written.
fn with_params(context: &[f64], dp: usize) -> Result<Point, Error> {
    concat(context, head(&[0.0; MAX_DIM], dp))
}

/// A point of `d` zeros.
fn zeros(d: usize) -> Result<Point, Error> {
    with_params(&[], d)
}

/// The joint box: context bounds then parameter bounds.
fn joint_box(c: &Config) -> Result<(Point, Point), Error> {
    let (ds, dp) = (c.context_dim, c.param_dim);
    Ok((
        concat(head(&c.context_lower, ds), head(&c.param_lower, dp))?,
        concat(head(&c.context_upper, ds), head(&c.param_upper, dp))?,
    ))
}

/// `x` padded to MAX_DIM coordinates with `fill`.
fn padded(x: &[f64], fill: f64) -> [f64; MAX_DIM] {
    let mut a = [fill; MAX_DIM];
    copy(&mut a, x);
    a
}

fn gp_config(c: &Config) -> Result<GpConfig, Error> {
    let (lower, upper) = joint_box(c)?;
    Ok(GpConfig {
        dim: lower.len(),
        lower: padded(&lower, 0.0),
        upper: padded(&upper, 1.0),
        capacity: c.capacity,
        kernel: c.kernel,
        initial: c.hyperparameters,
        fit: FitConfig {
            fixed: c.refit == Refit::Fixed,
            prior: match c.hyperprior {
                Hyperprior::Flat => None,
                Hyperprior::LogNormal => Some(LogNormalPrior::default()),
            },
            restarts: c.fit_restarts,
            ..FitConfig::default()
        },
    })
}

/// The acquisition's sizes for `c`'s strategy ([`select::Select::acquisition`]).
fn aces_config(c: &Config) -> Option<AcesConfig> {
    select::of(c.strategy).acquisition(c)
}

/// The sizes of entropy search in one context, from `c`.
fn one_context(c: &Config) -> AcesConfig {
    AcesConfig {
        context_dim: c.context_dim,
        param_dim: c.param_dim,
        capacity: c.capacity,
        n_contexts: 1,
        n_representers: c.n_representers,
        n_trial_points: c.n_trial_points,
        n_samples: c.n_samples,
        n_outcomes: c.n_outcomes,
        n_neighbours: 1,
        threads: 1,
        sample_precision: c.sample_precision,
    }
}

fn cmaes_config(c: &Config) -> CmaesConfig {
    CmaesConfig {
        max_evaluations: c.inner_evaluations,
        ..CmaesConfig::default()
    }
}

/// Most f64 one optimiser's buffer may hold: a quarter of the address
/// space in bytes (2^59 f64 on 64-bit targets, 2^27 = 1 GiB on 32-bit
/// ones). A Rust slice cannot exceed isize::MAX bytes, and the C ABI's
/// block adds its handle to 8 bytes per f64, which must not overflow either.
pub const MAX_BUFFER_LEN: usize = (isize::MAX as usize) / 2 / size_of::<f64>();

/// The imputed reward of every failed trial given the successful rewards
/// (module doc, "Failed trials"): min r − sd(r), sd by the GP's output
/// standardisation (1 when all are equal); 0 without successes; −f64::MAX
/// when the difference overflows. Err(NumericalFailure) only if the
/// standardisation does (it does not for finite rewards).
fn imputed_reward(successes: impl Iterator<Item = f64> + Clone) -> Result<f64, Error> {
    let Some(worst) = successes.clone().reduce(f64::min) else {
        return Ok(0.0);
    };
    let (_, spread) = standardisation(successes, false).ok_or(Error::NumericalFailure)?;
    let r = worst - spread;
    Ok(if r.is_finite() { r } else { f64::MIN })
}

impl<'a> Optimizer<'a> {
    /// f64 elements of the buffer [`Optimizer::new`] needs; validates (it
    /// is the computation behind [`Config::validate`]). A size of more than
    /// [`MAX_BUFFER_LEN`] f64 is Err(InvalidConfig) naming the field that
    /// drives the largest part.
    pub fn required_len(config: &Config) -> Result<usize, Error> {
        config.check().map(|valid| valid.layout().required_len())
    }

    /// An optimiser without observations over `buffer`.
    pub fn new(config: &Config, buffer: &'a mut [f64]) -> Result<Self, Error> {
        Self::over(&config.check()?, buffer)
    }

    /// [`Optimizer::new`] of a configuration validated already.
    fn over(valid: &ValidConfig, buffer: &'a mut [f64]) -> Result<Self, Error> {
        let (config, layout) = (valid.config(), valid.layout());
        let regions = layout.carve(buffer)?;
        let gp = Gp::over(&layout.gp, regions.gp)?;
        let acquisition = match &layout.aces {
            Some(a) => Some(Aces::over(a, regions.acquisition)?),
            None => None,
        };
        let KeptRegions {
            policy_weights,
            model_policy_weights,
            mean_weights,
            mut failed,
        } = regions.kept;
        failed.clear();
        Ok(Optimizer {
            config: *config,
            gp,
            acquisition,
            work: regions.work,
            policy_weights,
            policy_trials: 0,
            mean_weights,
            mean_stamp: None,
            model_policy_weights,
            model_policy_stamp: None,
            counters: Counters {
                selections: 0,
                fitted_trials: 0,
            },
            failed,
            failures: 0,
        })
    }

    /// The configuration it was built with.
    pub fn config(&self) -> &Config {
        &self.config
    }

    /// Number of observations told so far, failed trials included.
    pub fn trial_count(&self) -> usize {
        self.gp.len()
    }

    /// Number of trials told by [`Optimizer::tell_failure`].
    pub fn failure_count(&self) -> usize {
        self.failures
    }

    /// The GP's current hyperparameters (user units). Err(NumericalFailure)
    /// when one is not finite in those units (σ² of rewards of order 1e154
    /// and above exceeds f64::MAX; the model itself works in standardised
    /// units and is unaffected).
    pub fn hyperparameters(&self) -> Result<Hyperparameters, Error> {
        self.gp.hyperparameters()
    }

    /// The next trial: ACES and ACES_local choose the context; the other strategies draw
    /// it uniformly. Errors (state unchanged): wrong output lengths,
    /// `CapacityExhausted` when the trial could not be told, a failed
    /// acquisition (a refit made for this selection is then rolled back).
    /// A failed refit is not an error: the previous hyperparameters stay and
    /// the next selection tries again. On success the outputs are finite and
    /// inside the boxes.
    pub fn select(&mut self, context: &mut [f64], params: &mut [f64]) -> Result<(), Error> {
        self.select_scored(context, params).map(|_| ())
    }

    /// [`Optimizer::select`], also returning the acquisition value the inner
    /// search reached at the chosen point (None for a uniform draw). A
    /// measurement hook: two optimisers holding the same observations and
    /// configurations that differ only in `inner_evaluations` and
    /// `inner_restarts` prepare the same acquisition (same refit, same
    /// common random numbers), so their values compare inner searches.
    #[doc(hidden)]
    pub fn select_scored(
        &mut self,
        context: &mut [f64],
        params: &mut [f64],
    ) -> Result<Option<f64>, Error> {
        self.check_lengths(context.len(), params.len())?;
        self.check_capacity()?;
        let (s, th, value) = self.choose(None)?;
        // The lengths are the dimensions (checked above).
        copy(context, &s);
        copy(params, &th);
        self.counters.selections = self.counters.selections.wrapping_add(1);
        Ok(value)
    }

    /// Parameters of the next trial in the context the environment gives;
    /// errors as [`Optimizer::select`].
    pub fn select_params(&mut self, context: &[f64], params: &mut [f64]) -> Result<(), Error> {
        self.check_lengths(context.len(), params.len())?;
        self.check_context(context)?;
        self.check_capacity()?;
        let (_, th, _) = self.choose(Some(context))?;
        copy(params, &th);
        self.counters.selections = self.counters.selections.wrapping_add(1);
        Ok(())
    }

    /// Records the reward of a trial; any finite reward is accepted.
    /// Errors (state unchanged): wrong lengths, non-finite values, a context
    /// or parameters outside the boxes, capacity exhausted, and with
    /// `Refit::Fixed` a reward farther than f64::MAX from the mean of the
    /// rewards or whose model weights overflow (`RewardRange`, see
    /// [`Error::RewardRange`]). Each success
    /// revises the imputed reward of the failed trials (module doc, "Failed
    /// trials").
    pub fn tell(&mut self, context: &[f64], params: &[f64], reward: f64) -> Result<(), Error> {
        let x = self.joint(context, params)?;
        if !reward.is_finite() {
            return Err(Error::NonFinite);
        }
        self.check_capacity()?;
        self.record(&x, Some(reward))
    }

    /// Records a trial that gave no reward. It counts against the capacity
    /// like any trial and the model is told the imputed reward of the
    /// module doc ("Failed trials"): the worst successful reward less one
    /// standard deviation of the successful rewards, revised as successes
    /// arrive, 0 before the first. Errors (state unchanged): wrong lengths,
    /// non-finite values, a context or parameters outside the boxes,
    /// capacity exhausted, and with `Refit::Fixed` an imputed reward
    /// farther than f64::MAX from the mean of the rewards (`RewardRange`).
    pub fn tell_failure(&mut self, context: &[f64], params: &[f64]) -> Result<(), Error> {
        let x = self.joint(context, params)?;
        self.check_capacity()?;
        self.record(&x, None)
    }

    /// Appends trial `x` (joint input) with its reward, None for a failed
    /// trial, and in the same GP step sets every failed trial's output to
    /// the imputed reward of the successes including this one. The GP
    /// checks `x` and the reward; on error nothing changed.
    fn record(&mut self, x: &[f64], reward: Option<f64>) -> Result<(), Error> {
        self.check_capacity()?;
        let n = self.gp.len();
        let (failed, gp) = (&self.failed, &self.gp);
        let imputed = if self.failures > 0 || reward.is_none() {
            let successes = (0..n)
                .filter(|&i| !failed.get(i))
                .filter_map(|i| gp.output(i))
                .chain(reward);
            imputed_reward(successes)?
        } else {
            0.0
        };
        let revise = |i: usize| failed.get(i).then_some(imputed);
        self.gp.add_revising(x, reward.unwrap_or(imputed), revise)?;
        // n < capacity, the flags' length, after the check.
        self.failed.set(n, reward.is_none());
        self.failures += usize::from(reward.is_none());
        Ok(())
    }

    /// The GP's posterior mean and latent variance of the reward (user
    /// units); Err(NumericalFailure) when either is not finite in those
    /// units (the variance of rewards of order 1e154 and above).
    pub fn predict(&mut self, context: &[f64], params: &[f64]) -> Result<(f64, f64), Error> {
        let x = self.joint(context, params)?;
        self.gp.predict(&x, self.work)
    }

    /// A selection is only worth making when its trial can be told.
    fn check_capacity(&self) -> Result<(), Error> {
        if self.gp.len() >= self.config.capacity {
            return Err(Error::CapacityExhausted);
        }
        Ok(())
    }

    fn check_lengths(&self, ds: usize, dp: usize) -> Result<(), Error> {
        for (found, expected) in [(ds, self.config.context_dim), (dp, self.config.param_dim)] {
            if found != expected {
                return Err(Error::DimensionMismatch { expected, found });
            }
        }
        Ok(())
    }

    fn check_context(&self, context: &[f64]) -> Result<(), Error> {
        let ds = self.config.context_dim;
        check_point(
            context,
            head(&self.config.context_lower, ds),
            head(&self.config.context_upper, ds),
        )
    }

    /// (s, θ) as one input after checking lengths, finiteness and bounds.
    fn joint(&self, context: &[f64], params: &[f64]) -> Result<Point, Error> {
        let dp = self.config.param_dim;
        self.check_lengths(context.len(), params.len())?;
        self.check_context(context)?;
        check_point(
            params,
            head(&self.config.param_lower, dp),
            head(&self.config.param_upper, dp),
        )?;
        concat(context, params)
    }

    /// One selection: the refit (rolled back if the selection fails) and the
    /// strategy's choice ([`select`]) with its acquisition value (None: a
    /// uniform draw). The context is drawn first, from stream(t, RANDOM),
    /// unless it is given; the first `initial_random` trials, and Random's,
    /// draw θ next from the same stream.
    fn choose(&mut self, given: Option<&[f64]>) -> Result<Choice, Error> {
        let t = self.counters.selections;
        let c = self.config;
        let (ds, dp) = (c.context_dim, c.param_dim);
        let mut rng = Rng::new(c.seed, stream(t, RANDOM));
        let mut context = [0.0; MAX_CONTEXT_DIM];
        match given {
            Some(s) => copy(&mut context, s),
            None => uniform_in_box(
                &mut rng,
                head(&c.context_lower, ds),
                head(&c.context_upper, ds),
                head_mut(&mut context, ds),
            ),
        }
        let mut params = [0.0; MAX_PARAM_DIM];
        let strategy = select::of(c.strategy);
        let uniform = !strategy.uses_model() || self.gp.len() < c.initial_random;
        let before = (
            self.gp.standardised_hyperparameters(),
            self.counters.fitted_trials,
        );
        // The refit is rolled back if the rest of the selection fails.
        let refitted = !uniform && self.refit_if_due(t);
        let mut sel = Selection {
            config: &c,
            gp: &self.gp,
            acquisition: &mut self.acquisition,
            work: self.work,
            t,
            rng,
        };
        let (s, th) = (head_mut(&mut context, ds), head_mut(&mut params, dp));
        if uniform {
            let value = select::Random.in_context(&mut sel, s, th)?;
            return Ok((context, params, value));
        }
        let result = match given {
            Some(_) => strategy.in_context(&mut sel, s, th),
            None => strategy.joint(&mut sel, s, th),
        }
        .and_then(|value| {
            // The inner optimisers stay in the boxes; this makes it a promise.
            check_point(
                head(&context, ds),
                head(&c.context_lower, ds),
                head(&c.context_upper, ds),
            )
            .and(check_point(
                head(&params, dp),
                head(&c.param_lower, dp),
                head(&c.param_upper, dp),
            ))
            .map(|()| value)
            .map_err(|_| Error::NumericalFailure)
        });
        match result {
            Ok(value) => Ok((context, params, value)),
            Err(e) => {
                if refitted {
                    self.gp.set_standardised_hyperparameters(&before.0)?;
                    self.counters.fitted_trials = before.1;
                }
                Err(e)
            }
        }
    }

    /// Refits the hyperparameters if the policy says so; true if it did. A
    /// failed fit leaves the GP as it was (its contract) and is not fatal:
    /// the selection goes on with the previous hyperparameters and the next
    /// selection tries again.
    fn refit_if_due(&mut self, t: u64) -> bool {
        let n = self.gp.len();
        let since = n.saturating_sub(self.counters.fitted_trials);
        let due = match self.config.refit {
            Refit::EveryTrial => since >= 1,
            Refit::Every(k) => since >= k as usize,
            Refit::Fixed => false,
        };
        if !due
            || n < 2
            || self
                .gp
                .fit(self.config.seed, stream(t, FIT), self.work)
                .is_err()
        {
            return false;
        }
        self.counters.fitted_trials = n;
        true
    }
}

fn uniform_in_box(rng: &mut Rng, lower: &[f64], upper: &[f64], out: &mut [f64]) {
    for ((x, l), u) in out.iter_mut().zip(lower).zip(upper) {
        *x = rng.uniform_in(*l, *u);
    }
}

fn check_point(x: &[f64], lower: &[f64], upper: &[f64]) -> Result<(), Error> {
    if x.iter().any(|v| !v.is_finite()) {
        return Err(Error::NonFinite);
    }
    if x.iter()
        .zip(lower.iter().zip(upper))
        .any(|(v, (l, u))| v < l || v > u)
    {
        return Err(Error::OutOfBounds);
    }
    Ok(())
}
