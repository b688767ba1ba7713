//! The engine's configuration: plain data, validated once.

use crate::acquisition::aces::ValidAcesConfig;
use crate::bounds::Bounds;
use crate::bounds::Fault;
pub use crate::gp::MAX_FIT_RESTARTS;
use crate::gp::{Hyperparameters, KernelKind};
use crate::policy::PolicyKind;
use crate::slices::{copy, head};
use crate::{Error, SamplePrecision};

use super::layout::Layout;

/// Largest context dimension.
pub const MAX_CONTEXT_DIM: usize = 4;
/// Largest parameter dimension.
pub const MAX_PARAM_DIM: usize = 8;

/// How the next trial is chosen (Metzen 2015, §II–IV; docs/algorithm.md §1.3).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Strategy {
    /// Uniform random context and parameters.
    Random,
    /// BO-CPS with GP-UCB: the context is drawn uniformly by `select()`.
    Ucb,
    /// BO-CPS with entropy search: the context is drawn uniformly by `select()`.
    EntropySearch,
    /// ACES: context and parameters chosen jointly.
    Aces,
    /// ACES_local: context and parameters chosen jointly by entropy search
    /// in the query's own context, argmax L^{s}(s, θ) (Metzen 2015, §III's
    /// "straightforward extension"; ACES_local in §IV's draft list),
    /// prepared afresh at each query's s with `n_local_representers`
    /// representers.
    AcesLocal,
}

/// When the GP's hyperparameters are refitted (by maximum marginal
/// likelihood, or MAP with [`Hyperprior::LogNormal`], at the start of the
/// next selection).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Refit {
    /// After every new observation (the reference).
    EveryTrial,
    /// After every k new observations (k ≥ 1).
    Every(u32),
    /// Never: the configured (or default) hyperparameters are kept.
    Fixed,
}

/// What the hyperparameter fit maximises.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Hyperprior {
    /// The log marginal likelihood alone, within the bounds (the
    /// reference code's maximum likelihood, docs/algorithm.md §2.4).
    Flat,
    /// The log marginal likelihood plus the log density of the weak
    /// log-normal priors of [`crate::gp::LogNormalPrior::default`] (MAP).
    LogNormal,
}

/// Everything that sizes and parameterises an [`super::Optimizer`].
///
/// A field the strategy does not read is ignored by [`Config::validate`],
/// whatever its value: `n_contexts` and `n_neighbours` are read by `Aces`
/// only; `n_trial_points`, `n_samples`, `n_outcomes` and `inner_restarts` by
/// `EntropySearch`, `Aces` and `AcesLocal`; `n_representers` by
/// `EntropySearch` and `Aces`; `n_local_representers` by `AcesLocal`;
/// `kappa` by `Ucb`. The other fields are checked for every strategy.
/// Unread fields still belong to the configuration: a checkpoint loads
/// only into a bit-for-bit equal one, those fields included.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Config {
    /// Context dimension (1 to `MAX_CONTEXT_DIM`).
    pub context_dim: usize,
    /// Parameter dimension (1 to `MAX_PARAM_DIM`).
    pub param_dim: usize,
    /// Context box, lower corner (the first `context_dim` entries are read).
    pub context_lower: [f64; MAX_CONTEXT_DIM],
    /// Context box, upper corner; every upper bound above its lower one.
    pub context_upper: [f64; MAX_CONTEXT_DIM],
    /// Parameter box, lower corner (the first `param_dim` entries).
    pub param_lower: [f64; MAX_PARAM_DIM],
    /// Parameter box, upper corner.
    pub param_upper: [f64; MAX_PARAM_DIM],
    /// How the next trial is chosen.
    pub strategy: Strategy,
    /// Maximum number of trials (observations).
    pub capacity: usize,
    /// N_s, contexts in the ACES set (100).
    pub n_contexts: usize,
    /// N_θ, representers per context (20).
    pub n_representers: usize,
    /// Uniform θ per context for the Thompson draws of the representers (500).
    pub n_trial_points: usize,
    /// Monte Carlo samples of p_max (1000).
    pub n_samples: usize,
    /// N_y fantasised outcomes per query (10).
    pub n_outcomes: usize,
    /// N_nn contexts averaged by ACES (20 for ACES_20, 1 for ACES_1).
    pub n_neighbours: usize,
    /// κ of GP-UCB (5).
    pub kappa: f64,
    /// Evaluation budget of the inner optimiser (CMA-ES or DIRECT; 100).
    pub inner_evaluations: usize,
    /// Uniform random trials before the strategy takes over (5).
    pub initial_random: usize,
    /// Covariance function of the GP (the paper's: Matérn 5/2).
    pub kernel: KernelKind,
    /// When the hyperparameters are refitted.
    pub refit: Refit,
    /// Initial hyperparameters (user units); kept when `refit` is `Fixed`.
    /// None: the GP's defaults relative to the box. Every value finite and
    /// positive (σ_n² included) and each length scale usable over its box
    /// (the GP's one rule, `validate`).
    pub hyperparameters: Option<Hyperparameters>,
    /// Seed of every random stream: the same seed gives the same run, bit
    /// for bit.
    pub seed: u64,
    /// What [`super::Optimizer::policy`] returns (the paper's: `Creps`).
    pub policy: PolicyKind,
    /// N_θ of `AcesLocal`, representers per evaluation (10); its Thompson
    /// draws use [`Config::local_trial_points`]. Read (and validated) by
    /// `AcesLocal` only.
    pub n_local_representers: usize,
    /// CMA-ES runs of ES, ACES and ACES_local besides the first one from the centre of
    /// the search box: each starts at a uniform draw in the box and has the
    /// full `inner_evaluations` budget; the best point of all runs wins
    /// (0: the reference code's single centre start, docs/algorithm.md
    /// §6.1). At most [`MAX_INNER_RESTARTS`].
    pub inner_restarts: usize,
    /// Prior of the hyperparameter fit (`Flat`: the reference code's plain
    /// ML, docs/algorithm.md §2.4).
    pub hyperprior: Hyperprior,
    /// Arithmetic of entropy search's Monte Carlo samples and argmaxes (ES,
    /// ACES, ACES_local; `F64`: the reference code's). `F32` cuts an
    /// evaluation's work where single precision is the hardware's (the
    /// Cortex-M4F computes f64 in software); its values differ from F64's
    /// within the rounding of the samples (docs/algorithm.md §4.7).
    pub sample_precision: SamplePrecision,
    /// Random L-BFGS restarts of the hyperparameter fit besides its warm
    /// start from the current hyperparameters: each starts at a uniform
    /// draw in the fit's log box, and the lowest objective of all starts
    /// wins (default 1, the reference code's; docs/algorithm.md §2.4). 0,
    /// the warm start alone, halves the fit's work: on a Cortex-M4F the
    /// fit of a GP of 100 trials in 4-D takes 3.51 G instead of 7.16 G
    /// instructions (22 likelihood evaluations instead of 47), reaching the
    /// same optimum on that data. The restart is the fit's protection
    /// against a local optimum of the likelihood, which a warm start does
    /// not leave once it is in one; more restarts cost a start's work each.
    /// Read by every strategy (Random's too, for the model policy) unless
    /// `refit` is `Fixed`, and checked for every one. At most
    /// [`MAX_FIT_RESTARTS`].
    pub fit_restarts: usize,
    /// Threads over which ACES spreads the contexts of each evaluation
    /// (their preparation and ES values): 1 to
    /// [`crate::acquisition::aces::MAX_THREADS`], above 1 only with the
    /// `std` feature. Every count gives the same bits; each thread beyond
    /// the first adds one scratch region to [`super::Optimizer::required_len`].
    /// Other strategies run on the calling thread. Not part of a checkpoint,
    /// which restores into an optimiser with any thread count.
    pub threads: usize,
}

/// A configuration that passed [`Config::validate`], with the buffer
/// layout it sizes.
pub(super) struct ValidConfig {
    config: Config,
    layout: Layout,
}

impl ValidConfig {
    /// The configuration.
    pub(super) fn config(&self) -> &Config {
        &self.config
    }

    /// Its buffer layout.
    pub(super) fn layout(&self) -> &Layout {
        &self.layout
    }
}

/// Thompson trial points per representer of `AcesLocal`: the paper's ratio
/// 500 / 20 (§III).
pub const LOCAL_TRIAL_POINTS_PER_REPRESENTER: usize = 25;

/// Inner restarts of [`Config::recommended`], each run of
/// [`RECOMMENDED_INNER_EVALUATIONS`]. On 12 recorded states the median
/// share of the acquisition value that 180 runs of 200 find (bench
/// `inner_*`) is, for the paper's single run of 100 and for 6 restarts of
/// 200: ACES_1 0.68 → 0.990, ACES_20 0.80 → ≥ 0.986 (0.986 with 2
/// restarts already), ES 0.977 → ≥ 0.997. Runs of 100 plateau below the
/// target of 0.97 (ACES_1 0.947, ACES_20 0.963 with 8 restarts): a run must
/// converge, not only start in the right basin.
pub const RECOMMENDED_INNER_RESTARTS: usize = 6;

/// Evaluations per inner run of [`Config::recommended`] (see
/// [`RECOMMENDED_INNER_RESTARTS`]); also DIRECT's budget for UCB and the
/// model policy, which reach their optimum with the paper's 100 already.
pub const RECOMMENDED_INNER_EVALUATIONS: usize = 200;

/// Largest `inner_restarts`: each run draws from its own stream below the
/// selection's next purpose (see `engine::stream`).
pub const MAX_INNER_RESTARTS: usize = (1 << 24) - 1;

/// Largest N_s: each context's preparation has its own stream below the
/// selection's next purpose (see `engine::stream`).
pub(super) const MAX_CONTEXTS: usize = (1 << 24) - 2;

impl Config {
    /// The settings this crate recommends: the paper's ([`Config::paper`])
    /// with the three changes the ablation of the paper's experiment
    /// supports (README, "The experiment"): the policy read off the model
    /// ([`PolicyKind::Model`]: on COMPI about 7× less final regret than
    /// C-REPS, but worse before about 30 trials), [`RECOMMENDED_INNER_RESTARTS`]
    /// inner restarts of [`RECOMMENDED_INNER_EVALUATIONS`] evaluations (the
    /// acquisition's optimum found far more often, at 14 times the paper's
    /// evaluations per selection) and the log-normal hyperprior
    /// (a fit off its bounds on smooth, noise-free rewards; docs/algorithm.md
    /// §2.5).
    pub fn recommended(
        context_lower: &[f64],
        context_upper: &[f64],
        param_lower: &[f64],
        param_upper: &[f64],
        strategy: Strategy,
    ) -> Result<Config, Error> {
        let c = Config {
            policy: PolicyKind::Model,
            inner_restarts: RECOMMENDED_INNER_RESTARTS,
            inner_evaluations: RECOMMENDED_INNER_EVALUATIONS,
            hyperprior: Hyperprior::LogNormal,
            ..Config::paper(
                context_lower,
                context_upper,
                param_lower,
                param_upper,
                strategy,
            )?
        };
        c.validate()?;
        Ok(c)
    }

    /// The paper's settings (Metzen 2015, §III–IV; the rest the reference
    /// code's, docs/algorithm.md §1.5) for the given boxes and strategy:
    /// N_s = 100, N_θ = 20, 500 trial points, 1000 samples, N_y = 10,
    /// N_nn = 20, κ = 5, 100 inner evaluations, 5 initial random trials,
    /// Matérn 5/2, refit every trial, capacity 100, seed 0, the C-REPS
    /// policy on the observed trials, one CMA-ES run from the centre (no
    /// inner restarts), maximum-likelihood fit; ACES_local with 10
    /// representers per evaluation (so 250 trial points): its
    /// per-evaluation preparation is the cost (see `Strategy::AcesLocal`).
    pub fn paper(
        context_lower: &[f64],
        context_upper: &[f64],
        param_lower: &[f64],
        param_upper: &[f64],
        strategy: Strategy,
    ) -> Result<Config, Error> {
        let (ds, dp) = (context_lower.len(), param_lower.len());
        if ds == 0 || ds > MAX_CONTEXT_DIM || context_upper.len() != ds {
            return Err(Error::InvalidConfig("context_dim"));
        }
        if dp == 0 || dp > MAX_PARAM_DIM || param_upper.len() != dp {
            return Err(Error::InvalidConfig("param_dim"));
        }
        let mut c = Config {
            context_dim: ds,
            param_dim: dp,
            context_lower: [0.0; MAX_CONTEXT_DIM],
            context_upper: [1.0; MAX_CONTEXT_DIM],
            param_lower: [0.0; MAX_PARAM_DIM],
            param_upper: [1.0; MAX_PARAM_DIM],
            strategy,
            capacity: 100,
            n_contexts: 100,
            n_representers: 20,
            n_trial_points: 500,
            n_samples: 1000,
            n_outcomes: 10,
            n_neighbours: 20,
            kappa: 5.0,
            inner_evaluations: 100,
            initial_random: 5,
            kernel: KernelKind::Matern52,
            refit: Refit::EveryTrial,
            hyperparameters: None,
            seed: 0,
            policy: PolicyKind::Creps,
            n_local_representers: 10,
            inner_restarts: 0,
            hyperprior: Hyperprior::Flat,
            sample_precision: SamplePrecision::F64,
            fit_restarts: 1,
            threads: 1,
        };
        copy(&mut c.context_lower, context_lower);
        copy(&mut c.context_upper, context_upper);
        copy(&mut c.param_lower, param_lower);
        copy(&mut c.param_upper, param_upper);
        c.validate()?;
        Ok(c)
    }

    /// Checks every field and that the storage it needs can exist:
    /// Ok exactly when [`super::Optimizer::required_len`] is Ok, because it
    /// is that computation. Err(InvalidConfig(name)) names the first bad
    /// field, always one of this struct's (as the C header spells them).
    pub fn validate(&self) -> Result<(), Error> {
        self.check().map(|_| ())
    }

    /// The one validation ([`Config::validate`]), keeping what it
    /// computed: the optimiser, its size and the checkpoint take the result,
    /// so nothing validates twice.
    pub(super) fn check(&self) -> Result<ValidConfig, Error> {
        Ok(ValidConfig {
            config: *self,
            layout: Layout::new(self)?,
        })
    }

    /// The context box, checked.
    pub(super) fn context_bounds(&self) -> Result<Bounds<'_>, Error> {
        let ds = self.context_dim;
        Bounds::new(head(&self.context_lower, ds), head(&self.context_upper, ds))
    }

    /// The parameter box, checked.
    pub(super) fn param_bounds(&self) -> Result<Bounds<'_>, Error> {
        let dp = self.param_dim;
        Bounds::new(head(&self.param_lower, dp), head(&self.param_upper, dp))
    }

    /// The rules on the fields themselves, before any sizing: dimensions,
    /// the boxes (the crate's one box rule, [`crate::bounds::check`]), the
    /// engine's own rules ([`Config::engine_rules`]) in their order, then
    /// the acquisition's rule ([`crate::acquisition::AcesConfig::validate`]) on the
    /// acquisition the strategy builds, which it returns validated and
    /// sized (None for Random and UCB). The hyperparameters are checked by
    /// the GP's rule where the GP's configuration is sized
    /// (`Optimizer::required_len`).
    pub(super) fn check_fields(&self) -> Result<Option<ValidAcesConfig>, Error> {
        self.check_boxes()?;
        for (read, holds, name) in self.engine_rules() {
            if read && !holds {
                return Err(Error::InvalidConfig(name));
            }
        }
        super::aces_config(self)
            .map(|a| a.check(|e| self.acquisition_field(e)))
            .transpose()
    }

    /// Both dimensions in range, then each box by the crate's box rule.
    fn check_boxes(&self) -> Result<(), Error> {
        let (ds, dp) = (self.context_dim, self.param_dim);
        if ds == 0 || ds > MAX_CONTEXT_DIM {
            return Err(Error::InvalidConfig("context_dim"));
        }
        if dp == 0 || dp > MAX_PARAM_DIM {
            return Err(Error::InvalidConfig("param_dim"));
        }
        check_box(
            head(&self.context_lower, ds),
            head(&self.context_upper, ds),
            "context_lower",
            "context_upper",
        )?;
        check_box(
            head(&self.param_lower, dp),
            head(&self.param_upper, dp),
            "param_lower",
            "param_upper",
        )
    }

    /// Every rule of the engine's own as (read by the strategy, holds,
    /// field), in the order validation names the first that fails; the
    /// acquisition's counts are its own rule's. A field the strategy does
    /// not read is not checked (docs/algorithm.md §1.3): it does not size
    /// the buffer either (`aces_config` and `work_len` read it only for
    /// the strategies listed here), so `required_len` and `validate` still
    /// agree.
    fn engine_rules(&self) -> [(bool, bool, &'static str); 7] {
        let s = self.strategy;
        let entropy = matches!(
            s,
            Strategy::EntropySearch | Strategy::Aces | Strategy::AcesLocal
        );
        [
            (true, self.capacity >= 1, "capacity"),
            (
                s == Strategy::Aces,
                self.n_contexts <= MAX_CONTEXTS,
                "n_contexts",
            ),
            (
                s == Strategy::Ucb,
                self.kappa.is_finite() && self.kappa >= 0.0,
                "kappa",
            ),
            (true, self.inner_evaluations >= 1, "inner_evaluations"),
            (true, !matches!(self.refit, Refit::Every(0)), "refit"),
            (
                entropy,
                self.inner_restarts <= MAX_INNER_RESTARTS,
                "inner_restarts",
            ),
            (true, self.fit_restarts <= MAX_FIT_RESTARTS, "fit_restarts"),
        ]
    }

    /// The engine's name for a field of the acquisition it builds
    /// (`aces_config`): ACES_local's representers are
    /// `n_local_representers`, and its trial points
    /// ([`Config::local_trial_points`]) are none when `n_trial_points` or
    /// `n_local_representers` is 0.
    fn acquisition_field(&self, e: Error) -> Error {
        match e {
            Error::InvalidConfig(field) if self.strategy == Strategy::AcesLocal => {
                Error::InvalidConfig(match field {
                    "n_representers" => "n_local_representers",
                    "n_trial_points" if self.n_trial_points >= 1 => "n_local_representers",
                    field => field,
                })
            }
            e => e,
        }
    }

    /// Uniform θ per Thompson draw of `AcesLocal`:
    /// min(n_trial_points, 25 × n_local_representers), the paper's 25
    /// candidates per representer; fewer points than the other strategies'
    /// 500 make its per-evaluation preparation cheaper (the whitening and
    /// the pivoted Cholesky scale with the trial points).
    pub fn local_trial_points(&self) -> usize {
        self.n_trial_points
            .min(LOCAL_TRIAL_POINTS_PER_REPRESENTER.saturating_mul(self.n_local_representers))
    }
}

fn check_box(
    lower: &[f64],
    upper: &[f64],
    lo: &'static str,
    hi: &'static str,
) -> Result<(), Error> {
    crate::bounds::check(lower, upper).map_err(|f| {
        Error::InvalidConfig(match f {
            Fault::Lower => lo,
            Fault::Upper => hi,
        })
    })
}
