//! The configuration as a plain C struct, and its conversion to and from
//! `aces_core::Config`.

use aces_core::gp::{Hyperparameters, KernelKind};
use aces_core::{Config, Error, Hyperprior, PolicyKind, Refit, SamplePrecision, Strategy};

/// Bound on the total input dimension (context + parameters).
pub const ACES_MAX_DIM: usize = 12;
/// Bound on the context dimension.
pub const ACES_MAX_CONTEXT_DIM: usize = 4;
/// Bound on the parameter dimension.
pub const ACES_MAX_PARAM_DIM: usize = 8;

/// Bound on `aces_config.threads` in the hosted library.
pub const ACES_MAX_THREADS: usize = 8;

// cbindgen writes the literals above into the header; they must be the
// library's.
const _: () = assert!(ACES_MAX_THREADS == aces_core::acquisition::aces::MAX_THREADS);
const _: () = assert!(ACES_MAX_DIM == aces_core::MAX_DIM);
const _: () = assert!(ACES_MAX_CONTEXT_DIM == aces_core::MAX_CONTEXT_DIM);
const _: () = assert!(ACES_MAX_PARAM_DIM == aces_core::MAX_PARAM_DIM);

/// How the next trial is chosen (`aces_config.strategy`).
#[repr(C)]
#[allow(non_camel_case_types, clippy::upper_case_acronyms)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum aces_strategy {
    /// Uniform random context and parameters.
    ACES_STRATEGY_RANDOM = 0,
    /// BO-CPS with GP-UCB: parameters maximising μ + κσ for a given context.
    ACES_STRATEGY_UCB = 1,
    /// BO-CPS with entropy search over the parameters of a given context.
    ACES_STRATEGY_ENTROPY_SEARCH = 2,
    /// Active contextual entropy search: chooses context and parameters.
    ACES_STRATEGY_ACES = 3,
    /// ACES_local: chooses context and parameters by entropy search in the
    /// query's own context, prepared afresh at each query's context with
    /// `n_local_representers` representers.
    ACES_STRATEGY_ACES_LOCAL = 4,
}

/// Covariance function of the GP (`aces_config.kernel`).
#[repr(C)]
#[allow(non_camel_case_types, clippy::upper_case_acronyms)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum aces_kernel {
    /// Matérn ν = 5/2 (the paper's).
    ACES_KERNEL_MATERN52 = 0,
    /// Matérn ν = 3/2.
    ACES_KERNEL_MATERN32 = 1,
    /// Squared exponential.
    ACES_KERNEL_SQUARED_EXPONENTIAL = 2,
}

/// When the GP's hyperparameters are refitted (`aces_config.refit`).
#[repr(C)]
#[allow(non_camel_case_types, clippy::upper_case_acronyms)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum aces_refit {
    /// After every trial (the paper's).
    ACES_REFIT_EVERY_TRIAL = 0,
    /// After every `refit_every` trials.
    ACES_REFIT_EVERY = 1,
    /// Never: `hyperparameters` are used as given.
    ACES_REFIT_FIXED = 2,
}

/// The upper-level policy `aces_policy` reads (`aces_config.policy`, and
/// the `kind` of `aces_policy_kind`).
#[repr(C)]
#[allow(non_camel_case_types, clippy::upper_case_acronyms)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum aces_policy_type {
    /// C-REPS trained on the observed trials (the paper's).
    ACES_POLICY_CREPS = 0,
    /// The parameters maximising the GP's posterior mean in the context.
    ACES_POLICY_MODEL = 1,
    /// C-REPS trained on rewards the GP predicts at spread-out samples.
    ACES_POLICY_CREPS_MODEL = 2,
}

/// The Rust policy kind of an `aces_policy_type` value.
pub(crate) fn policy_kind(v: u32) -> Result<PolicyKind, Error> {
    match v {
        0 => Ok(PolicyKind::Creps),
        1 => Ok(PolicyKind::Model),
        2 => Ok(PolicyKind::CrepsModel),
        _ => Err(Error::InvalidConfig("policy")),
    }
}

/// What the hyperparameter fit maximises (`aces_config.hyperprior`).
#[repr(C)]
#[allow(non_camel_case_types, clippy::upper_case_acronyms)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum aces_hyperprior {
    /// The log marginal likelihood (the reference code's maximum likelihood).
    ACES_HYPERPRIOR_FLAT = 0,
    /// Plus weak log-normal priors on the hyperparameters (MAP).
    ACES_HYPERPRIOR_LOG_NORMAL = 1,
}

/// The arithmetic of entropy search's Monte Carlo samples and argmaxes
/// (`aces_config.sample_precision`).
#[repr(C)]
#[allow(non_camel_case_types, clippy::upper_case_acronyms)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum aces_sample_precision {
    /// Double precision (the reference code's).
    ACES_SAMPLE_PRECISION_F64 = 0,
    /// Single precision: less work where f32 is the hardware's and f64 is
    /// not (the Cortex-M4F); values within the rounding of the samples.
    ACES_SAMPLE_PRECISION_F32 = 1,
}

/// GP hyperparameters in user units.
#[repr(C)]
#[allow(non_camel_case_types)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct aces_gp_hyperparameters {
    /// One length scale per input, context first, in that input's units;
    /// entries past `context_dim + param_dim` are ignored.
    pub length_scales: [f64; ACES_MAX_DIM],
    /// Signal variance, in reward units squared.
    pub signal_variance: f64,
    /// Observation noise variance, in reward units squared.
    pub noise_variance: f64,
}

/// Everything that defines an optimiser; plain data. Start from
/// `aces_config_default` and change what differs. Enumerations are stored
/// as `uint32_t` so that any value can be checked: `strategy` holds an
/// `aces_strategy`, `kernel` an `aces_kernel`, `refit` an `aces_refit`,
/// `policy` an `aces_policy_type`, `hyperprior` an `aces_hyperprior`,
/// `sample_precision` an `aces_sample_precision`.
///
/// Each field's comment gives its valid range; `aces_config_validate`
/// refuses a value outside it with `ACES_ERR_INVALID_CONFIG` and the
/// field's name. A field the strategy does not read ("read by ..." below)
/// is ignored, whatever its value, and does not change
/// `aces_required_bytes`. Besides the per-field ranges, the storage the
/// sizes imply must fit in a quarter of the address space (else the field
/// driving the largest part is named, usually `capacity`).
#[repr(C)]
#[allow(non_camel_case_types)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct aces_config {
    /// Context dimension, 1 to `ACES_MAX_CONTEXT_DIM`.
    pub context_dim: u32,
    /// Parameter dimension, 1 to `ACES_MAX_PARAM_DIM`.
    pub param_dim: u32,
    /// Lower bounds of the context box (first `context_dim` used, the rest
    /// ignored): finite, each below its upper bound.
    pub context_lower: [f64; ACES_MAX_CONTEXT_DIM],
    /// Upper bounds of the context box: finite, and the width upper −
    /// lower finite and positive (any positive width: the model works in
    /// unit-box coordinates).
    pub context_upper: [f64; ACES_MAX_CONTEXT_DIM],
    /// Lower bounds of the parameter box (first `param_dim` used), as
    /// `context_lower`.
    pub param_lower: [f64; ACES_MAX_PARAM_DIM],
    /// Upper bounds of the parameter box, as `context_upper`.
    pub param_upper: [f64; ACES_MAX_PARAM_DIM],
    /// An `aces_strategy`, 0 to 4.
    pub strategy: u32,
    /// Maximum number of trials, at least 1.
    pub capacity: u32,
    /// N_s, contexts in the set ACES averages over (paper: 100): 1 to
    /// 2^24 − 2. Read by `ACES_STRATEGY_ACES` only.
    pub n_contexts: u32,
    /// N_θ, representer points per context (paper: 20): 1 to 64 and at most
    /// `n_trial_points`. Read by entropy search and ACES.
    pub n_representers: u32,
    /// Uniform candidates per Thompson draw of a representer (paper: 500):
    /// at least 1. Read by entropy search, ACES and ACES_local.
    pub n_trial_points: u32,
    /// Joint posterior samples for the maximiser's distribution (paper:
    /// 1000): at least 1. Read by entropy search, ACES and ACES_local.
    pub n_samples: u32,
    /// N_y, predictive-outcome quantiles per query (paper: 10): at least 1.
    /// Read by entropy search, ACES and ACES_local.
    pub n_outcomes: u32,
    /// N_nn, nearest contexts ACES averages over (ACES_20: 20, ACES_1: 1):
    /// 1 to min(`n_contexts`, 64). Read by `ACES_STRATEGY_ACES` only.
    pub n_neighbours: u32,
    /// κ of GP-UCB (paper: 5): finite and ≥ 0. Read by `ACES_STRATEGY_UCB`
    /// only.
    pub kappa: f64,
    /// Budget of acquisition evaluations of the inner optimiser (100): at
    /// least 1. Read by every strategy (the model policy's search uses it
    /// too).
    pub inner_evaluations: u32,
    /// Uniform random trials before the model is used (paper: 5): any value.
    pub initial_random: u32,
    /// An `aces_kernel`, 0 to 2.
    pub kernel: u32,
    /// An `aces_refit`, 0 to 2.
    pub refit: u32,
    /// The period of `ACES_REFIT_EVERY`, in trials: at least 1 with that
    /// refit, ignored otherwise.
    pub refit_every: u32,
    /// 1: `hyperparameters` holds the initial (or, with `ACES_REFIT_FIXED`,
    /// the fixed) values; 0: defaults relative to the boxes. No other value.
    pub has_hyperparameters: u32,
    /// See `has_hyperparameters`; read only when it is 1. The length scales
    /// of the `context_dim + param_dim` inputs, the signal and the noise
    /// variance all finite and positive, and no length scale so long
    /// against its box's width that 1/ℓ² underflows to 0.
    pub hyperparameters: aces_gp_hyperparameters,
    /// Seed of every random stream: same seed, same run, bit for bit. Any
    /// value.
    pub seed: u64,
    /// An `aces_policy_type`, 0 to 2: what `aces_policy` returns (the
    /// paper's: `ACES_POLICY_CREPS`).
    pub policy: u32,
    /// Representers per evaluation of `ACES_STRATEGY_ACES_LOCAL` (default
    /// 10): 1 to 64 and at most `n_trial_points`; its Thompson draws use
    /// min(`n_trial_points`, 25 × this) candidates. Read by that strategy
    /// only.
    pub n_local_representers: u32,
    /// CMA-ES runs of entropy search, ACES and ACES_local from uniform
    /// starts besides the one from the box centre, each with
    /// `inner_evaluations` (paper: 0): at most 2^24 − 1. Read by those
    /// three strategies only.
    pub inner_restarts: u32,
    /// An `aces_hyperprior`, 0 or 1 (paper: `ACES_HYPERPRIOR_FLAT`).
    pub hyperprior: u32,
    /// An `aces_sample_precision`, 0 or 1 (paper:
    /// `ACES_SAMPLE_PRECISION_F64`). Only entropy search, ACES and
    /// ACES_local compute with it, but it is checked and saved in a
    /// checkpoint whatever the strategy.
    pub sample_precision: u32,
    /// Random L-BFGS restarts of the hyperparameter fit besides its warm
    /// start from the current values (paper: 1, the reference code's): at
    /// most 2^16 − 1. 0, the warm start alone, halves the fit's work (on a
    /// Cortex-M4F a GP of 100 trials in 4-D: 3.51 G against 7.16 G
    /// instructions, the same optimum on that data), at the cost of the
    /// restart's protection against a local optimum. Read by every strategy
    /// unless `refit` is `ACES_REFIT_FIXED`, checked for every one, and
    /// saved in a checkpoint.
    pub fit_restarts: u32,
    /// Threads over which ACES spreads the contexts of each evaluation
    /// (1 to `ACES_MAX_THREADS`; above 1 only in the hosted library, the
    /// bare-metal build takes 1). Every count gives the same bits; each
    /// thread beyond the first adds one scratch region to
    /// `aces_required_bytes`. Not saved in a checkpoint.
    pub threads: u32,
}

fn count(v: u32) -> usize {
    // u32 always fits in usize on the 32- and 64-bit targets supported.
    v as usize
}

fn narrow(v: usize, field: &'static str) -> Result<u32, Error> {
    u32::try_from(v).map_err(|_| Error::InvalidConfig(field))
}

impl aces_gp_hyperparameters {
    pub(crate) fn from_rust(h: &Hyperparameters) -> Self {
        aces_gp_hyperparameters {
            length_scales: h.length_scales,
            signal_variance: h.signal_variance,
            noise_variance: h.noise_variance,
        }
    }

    fn to_rust(self) -> Hyperparameters {
        Hyperparameters {
            length_scales: self.length_scales,
            signal_variance: self.signal_variance,
            noise_variance: self.noise_variance,
        }
    }
}

impl aces_config {
    /// The Rust configuration, validated: an error names the offending field.
    pub fn to_config(&self) -> Result<Config, Error> {
        let config = self.convert()?;
        config.validate()?;
        Ok(config)
    }

    /// The Rust configuration, its enumerations decoded but not validated:
    /// for callers that go on to size or build an optimiser, which runs the
    /// validation itself.
    pub(crate) fn convert(&self) -> Result<Config, Error> {
        let strategy = match self.strategy {
            0 => Strategy::Random,
            1 => Strategy::Ucb,
            2 => Strategy::EntropySearch,
            3 => Strategy::Aces,
            4 => Strategy::AcesLocal,
            _ => return Err(Error::InvalidConfig("strategy")),
        };
        let kernel = match self.kernel {
            0 => KernelKind::Matern52,
            1 => KernelKind::Matern32,
            2 => KernelKind::SquaredExponential,
            _ => return Err(Error::InvalidConfig("kernel")),
        };
        let refit = match self.refit {
            0 => Refit::EveryTrial,
            1 => Refit::Every(self.refit_every),
            2 => Refit::Fixed,
            _ => return Err(Error::InvalidConfig("refit")),
        };
        let hyperprior = match self.hyperprior {
            0 => Hyperprior::Flat,
            1 => Hyperprior::LogNormal,
            _ => return Err(Error::InvalidConfig("hyperprior")),
        };
        let sample_precision = match self.sample_precision {
            0 => SamplePrecision::F64,
            1 => SamplePrecision::F32,
            _ => return Err(Error::InvalidConfig("sample_precision")),
        };
        let hyperparameters = match self.has_hyperparameters {
            0 => None,
            1 => Some(self.hyperparameters.to_rust()),
            _ => return Err(Error::InvalidConfig("has_hyperparameters")),
        };
        let policy = policy_kind(self.policy)?;
        let config = Config {
            context_dim: count(self.context_dim),
            param_dim: count(self.param_dim),
            context_lower: self.context_lower,
            context_upper: self.context_upper,
            param_lower: self.param_lower,
            param_upper: self.param_upper,
            strategy,
            capacity: count(self.capacity),
            n_contexts: count(self.n_contexts),
            n_representers: count(self.n_representers),
            n_trial_points: count(self.n_trial_points),
            n_samples: count(self.n_samples),
            n_outcomes: count(self.n_outcomes),
            n_neighbours: count(self.n_neighbours),
            kappa: self.kappa,
            inner_evaluations: count(self.inner_evaluations),
            initial_random: count(self.initial_random),
            kernel,
            refit,
            hyperparameters,
            seed: self.seed,
            policy,
            n_local_representers: count(self.n_local_representers),
            inner_restarts: count(self.inner_restarts),
            hyperprior,
            sample_precision,
            fit_restarts: count(self.fit_restarts),
            threads: count(self.threads),
        };
        Ok(config)
    }

    /// The C view of a Rust configuration; a size beyond `u32` is invalid.
    pub fn from_config(c: &Config) -> Result<Self, Error> {
        let (refit, refit_every) = match c.refit {
            Refit::EveryTrial => (aces_refit::ACES_REFIT_EVERY_TRIAL, 0),
            Refit::Every(k) => (aces_refit::ACES_REFIT_EVERY, k),
            Refit::Fixed => (aces_refit::ACES_REFIT_FIXED, 0),
        };
        let strategy = match c.strategy {
            Strategy::Random => aces_strategy::ACES_STRATEGY_RANDOM,
            Strategy::Ucb => aces_strategy::ACES_STRATEGY_UCB,
            Strategy::EntropySearch => aces_strategy::ACES_STRATEGY_ENTROPY_SEARCH,
            Strategy::Aces => aces_strategy::ACES_STRATEGY_ACES,
            Strategy::AcesLocal => aces_strategy::ACES_STRATEGY_ACES_LOCAL,
        };
        let kernel = match c.kernel {
            KernelKind::Matern52 => aces_kernel::ACES_KERNEL_MATERN52,
            KernelKind::Matern32 => aces_kernel::ACES_KERNEL_MATERN32,
            KernelKind::SquaredExponential => aces_kernel::ACES_KERNEL_SQUARED_EXPONENTIAL,
        };
        let policy = match c.policy {
            PolicyKind::Creps => aces_policy_type::ACES_POLICY_CREPS,
            PolicyKind::Model => aces_policy_type::ACES_POLICY_MODEL,
            PolicyKind::CrepsModel => aces_policy_type::ACES_POLICY_CREPS_MODEL,
        };
        let zero = aces_gp_hyperparameters {
            length_scales: [0.0; ACES_MAX_DIM],
            signal_variance: 0.0,
            noise_variance: 0.0,
        };
        Ok(aces_config {
            context_dim: narrow(c.context_dim, "context_dim")?,
            param_dim: narrow(c.param_dim, "param_dim")?,
            context_lower: c.context_lower,
            context_upper: c.context_upper,
            param_lower: c.param_lower,
            param_upper: c.param_upper,
            strategy: strategy as u32,
            capacity: narrow(c.capacity, "capacity")?,
            n_contexts: narrow(c.n_contexts, "n_contexts")?,
            n_representers: narrow(c.n_representers, "n_representers")?,
            n_trial_points: narrow(c.n_trial_points, "n_trial_points")?,
            n_samples: narrow(c.n_samples, "n_samples")?,
            n_outcomes: narrow(c.n_outcomes, "n_outcomes")?,
            n_neighbours: narrow(c.n_neighbours, "n_neighbours")?,
            kappa: c.kappa,
            inner_evaluations: narrow(c.inner_evaluations, "inner_evaluations")?,
            initial_random: narrow(c.initial_random, "initial_random")?,
            kernel: kernel as u32,
            refit: refit as u32,
            refit_every,
            has_hyperparameters: u32::from(c.hyperparameters.is_some()),
            hyperparameters: c
                .hyperparameters
                .as_ref()
                .map_or(zero, aces_gp_hyperparameters::from_rust),
            seed: c.seed,
            policy: policy as u32,
            n_local_representers: narrow(c.n_local_representers, "n_local_representers")?,
            inner_restarts: narrow(c.inner_restarts, "inner_restarts")?,
            hyperprior: match c.hyperprior {
                Hyperprior::Flat => aces_hyperprior::ACES_HYPERPRIOR_FLAT,
                Hyperprior::LogNormal => aces_hyperprior::ACES_HYPERPRIOR_LOG_NORMAL,
            } as u32,
            sample_precision: match c.sample_precision {
                SamplePrecision::F64 => aces_sample_precision::ACES_SAMPLE_PRECISION_F64,
                SamplePrecision::F32 => aces_sample_precision::ACES_SAMPLE_PRECISION_F32,
            } as u32,
            fit_restarts: narrow(c.fit_restarts, "fit_restarts")?,
            threads: narrow(c.threads, "threads")?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paper() -> Config {
        Config::paper(
            &[1.0, -1.0],
            &[2.5, 1.0],
            &[0.4, -1.5],
            &[2.0, 1.5],
            Strategy::Aces,
        )
        .unwrap()
    }

    #[test]
    fn c_config_round_trips_every_field() {
        let mut c = paper();
        c.refit = Refit::Every(3);
        c.kernel = KernelKind::Matern32;
        c.seed = u64::MAX - 5;
        c.policy = PolicyKind::CrepsModel;
        c.n_local_representers = 7;
        c.inner_restarts = 7;
        c.hyperprior = Hyperprior::LogNormal;
        c.sample_precision = SamplePrecision::F32;
        c.fit_restarts = 5;
        c.threads = 3;
        c.hyperparameters = Some(Hyperparameters {
            length_scales: [0.5; aces_core::MAX_DIM],
            signal_variance: 2.0,
            noise_variance: 0.01,
        });
        assert_eq!(
            aces_config::from_config(&c).unwrap().to_config().unwrap(),
            c
        );
    }

    #[test]
    fn unknown_enumeration_values_name_their_field() {
        let good = aces_config::from_config(&paper()).unwrap();
        for (field, set) in [
            (
                "strategy",
                (|c: &mut aces_config| c.strategy = 5) as fn(&mut aces_config),
            ),
            ("kernel", |c| c.kernel = 3),
            ("refit", |c| c.refit = 7),
            ("has_hyperparameters", |c| c.has_hyperparameters = 2),
            ("policy", |c| c.policy = 3),
            ("policy", |c| c.policy = u32::MAX),
            ("hyperprior", |c| c.hyperprior = 2),
            ("sample_precision", |c| c.sample_precision = 2),
        ] {
            let mut c = good;
            set(&mut c);
            assert_eq!(c.to_config(), Err(Error::InvalidConfig(field)));
        }
    }

    #[test]
    fn fit_restarts_up_to_the_bound_convert_and_beyond_it_are_named() {
        let good = aces_config::from_config(&paper()).unwrap();
        assert_eq!(good.fit_restarts, 1, "the paper's");
        let most = u32::try_from(aces_core::MAX_FIT_RESTARTS).unwrap();
        for v in [0, 2, most] {
            let c = aces_config {
                fit_restarts: v,
                ..good
            };
            assert_eq!(c.to_config().unwrap().fit_restarts, count(v));
        }
        for v in [most + 1, u32::MAX] {
            let c = aces_config {
                fit_restarts: v,
                ..good
            };
            assert_eq!(c.to_config(), Err(Error::InvalidConfig("fit_restarts")));
        }
    }
}
