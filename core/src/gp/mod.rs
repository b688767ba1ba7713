//! Gaussian-process regression in a fixed, caller-provided buffer
//! (Rasmussen & Williams 2006, ch. 2 and 5).
//!
//! Inputs are mapped to the unit box [0, 1]^d from the configured bounds and
//! outputs standardised (ỹ = (y − mean) / std, refreshed on every `add`);
//! hyperparameters live in those units inside and are converted at the API.
//! The Cholesky factor L of K + (σ_n² + jitter) I is stored packed and grows
//! by one row per observation (`crate::linalg`).

// Index loops mirror the formulas (several arrays per index).
#![allow(clippy::needless_range_loop)]

mod fit;
mod likelihood;
mod model;

pub use fit::FitReport;
pub(crate) use model::standardisation;
pub use model::{Gp, GpModel, OwnedGp, Storage};

use crate::Error;
use crate::bounds::Fault;
pub use crate::kernel::KernelKind;
use crate::optimise::lbfgs::LbfgsConfig;
use crate::slices::head;

/// Bound on the total input dimension (context plus parameters).
pub const MAX_DIM: usize = 12;

/// Smallest jitter the escalation ladder uses when the base is below it.
pub const MIN_ESCALATED_JITTER: f64 = 1e-10;
/// Largest jitter (standardised units) before a factorisation is given up.
pub const MAX_JITTER: f64 = 1e-2;

/// Largest number of random restarts of a fit (`FitConfig::restarts`, the
/// engine's `fit_restarts`): the evaluations of all the fit's starts, at
/// most 4801 each (L-BFGS's first evaluation and 60 iterations of two line
/// searches of at most 40 trials), are counted in a `usize`, which must not
/// overflow on 32-bit targets: 2¹⁶ starts make at most 3.2 × 10⁸.
pub const MAX_FIT_RESTARTS: usize = (1 << 16) - 1;

/// Kernel hyperparameters in the user's units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hyperparameters {
    /// Length scale of each input, in that input's units (first `dim` used).
    pub length_scales: [f64; MAX_DIM],
    /// Signal variance σ², in output units squared.
    pub signal_variance: f64,
    /// Observation noise variance σ_n², in output units squared.
    pub noise_variance: f64,
}

/// Hyperparameter fitting: bounds on the parameters (unit-box and
/// standardised units, searched in log space), restarts and optimiser.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FitConfig {
    /// Never fit; the configured hyperparameters are kept. Outputs are then
    /// only centred, not scaled, so σ² and σ_n² keep the user's units.
    pub fixed: bool,
    /// Random restarts besides the warm start from the current values (at
    /// most [`MAX_FIT_RESTARTS`]).
    pub restarts: usize,
    /// [min, max] of each length scale in unit-box units.
    pub length_scale_bounds: [f64; 2],
    /// [min, max] of σ² in standardised units.
    pub signal_variance_bounds: [f64; 2],
    /// [min, max] of σ_n² in standardised units.
    pub noise_variance_bounds: [f64; 2],
    /// Optimiser settings for each start.
    pub lbfgs: LbfgsConfig,
    /// Base diagonal jitter (standardised units), escalated ×10 on failure.
    pub jitter: f64,
    /// None: maximum likelihood within the bounds (the reference code's,
    /// docs/algorithm.md §2.4). Some: maximum a posteriori under this prior
    /// (§2.5 there).
    pub prior: Option<LogNormalPrior>,
}

/// Independent normal priors on the log-hyperparameters (log-normal on the
/// hyperparameters), in the fit's units: length scales in unit-box widths,
/// variances in standardised output units. Each entry is [median, standard
/// deviation of the natural log]. The fit then maximises
/// log p(ỹ | θ) + Σ_p log N(θ_p; log median_p, sd_p²) over the same bounds,
/// i.e. the MAP estimate, as current GP libraries do (BoTorch, GPyTorch:
/// priors on the hyperparameters of a GP on standardised outputs and
/// unit-cube inputs).
///
/// Why (issue 9): on smooth deterministic rewards such as the throw's, the
/// likelihood keeps rising along a ridge of long length scales and large
/// signal variance (the kernel tends to a low-order polynomial one whose
/// scale is not identified) and with vanishing noise, so plain ML stops on
/// the bounds (σ² = 100 times the output variance, σ_n² on its floor,
/// context length scales of 5–10 box widths) and the posterior variance away
/// from the data is inflated accordingly. A prior on σ² centred on the
/// standardised outputs' variance cuts the ridge.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LogNormalPrior {
    /// [median, log-sd] of every length scale (unit-box widths).
    pub length_scale: [f64; 2],
    /// [median, log-sd] of σ² (standardised units).
    pub signal_variance: [f64; 2],
    /// [median, log-sd] of σ_n² (standardised units).
    pub noise_variance: [f64; 2],
}

impl Default for LogNormalPrior {
    /// Weak priors: ℓ median 0.5 box widths and σ_n² median 1e-3 (σ_n about
    /// 3 % of the outputs' standard deviation), log-sd 1.5 (central 95 %: a
    /// factor 19 either way); σ² median 1, the standardised outputs'
    /// variance, log-sd 1 (central 95 %: 0.14 to 7). On the throw-like
    /// reward of the tests (60 and 100 uniform trials) a log-sd of 1.5 for
    /// σ² still let 100 trials reach the bound; 1 keeps σ² at 18–57 there.
    fn default() -> Self {
        Self {
            length_scale: [0.5, 1.5],
            signal_variance: [1.0, 1.0],
            noise_variance: [1e-3, 1.5],
        }
    }
}

impl Default for FitConfig {
    /// One random restart as in the reference; ℓ ∈ [0.01, 10], σ² ∈
    /// [0.01, 100], σ_n² ∈ [1e-6, 1] (σ_n at least 0.1 % of the output std:
    /// below that the likelihood is flat in σ_n and the fit crawls along it
    /// without changing predictions); jitter 1e-10 as in the reference.
    /// L-BFGS on −log p / n with 10 pairs (7 % fewer evaluations than 6 on
    /// the 4-D benchmark), at most 60 iterations per start, projected
    /// gradient 1e-5, relative decrease 1e-9.
    fn default() -> Self {
        Self {
            fixed: false,
            restarts: 1,
            length_scale_bounds: [1e-2, 1e1],
            signal_variance_bounds: [1e-2, 1e2],
            noise_variance_bounds: [1e-6, 1.0],
            lbfgs: LbfgsConfig {
                memory: 10,
                max_iterations: 60,
                gradient_tolerance: 1e-5,
                value_tolerance: 1e-9,
            },
            jitter: 1e-10,
            prior: None,
        }
    }
}

/// Everything that sizes and parameterises a GP; plain data.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GpConfig {
    /// Input dimension d (1..=MAX_DIM).
    pub dim: usize,
    /// Lower bounds of the inputs (first `dim` used).
    pub lower: [f64; MAX_DIM],
    /// Upper bounds of the inputs (first `dim` used), each above its lower bound.
    pub upper: [f64; MAX_DIM],
    /// Maximum number of observations.
    pub capacity: usize,
    /// Covariance function.
    pub kernel: KernelKind,
    /// Starting hyperparameters in user units; None: ℓ = 0.25 of each input's
    /// range, σ² = 1 and σ_n² = 1e-3 in standardised units.
    pub initial: Option<Hyperparameters>,
    /// How [`GpModel::fit`] searches the hyperparameters.
    pub fit: FitConfig,
}

/// A [`GpConfig`] that passed [`GpConfig::validate`] (made only by
/// [`GpConfig::check`]).
#[derive(Clone, Copy, Debug)]
pub(crate) struct ValidGpConfig(GpConfig);

impl ValidGpConfig {
    /// The configuration.
    pub(crate) fn config(&self) -> &GpConfig {
        &self.0
    }
}

/// Default length scale in unit-box units.
pub(crate) const DEFAULT_LENGTH_SCALE: f64 = 0.25;
/// Default signal variance in standardised units.
pub(crate) const DEFAULT_SIGNAL_VARIANCE: f64 = 1.0;
/// Default noise variance in standardised units.
pub(crate) const DEFAULT_NOISE_VARIANCE: f64 = 1e-3;

impl GpConfig {
    /// A configuration with default kernel, hyperparameters and fit over the
    /// box [lower, upper]. Errors as [`GpConfig::validate`].
    pub fn new(lower: &[f64], upper: &[f64], capacity: usize) -> Result<Self, Error> {
        if lower.len() != upper.len() {
            return Err(Error::DimensionMismatch {
                expected: lower.len(),
                found: upper.len(),
            });
        }
        if lower.is_empty() || lower.len() > MAX_DIM {
            return Err(Error::InvalidConfig("dim"));
        }
        let mut config = Self {
            dim: lower.len(),
            lower: [0.0; MAX_DIM],
            upper: [1.0; MAX_DIM],
            capacity,
            kernel: KernelKind::default(),
            initial: None,
            fit: FitConfig::default(),
        };
        crate::slices::copy(&mut config.lower, lower);
        crate::slices::copy(&mut config.upper, upper);
        config.validate()?;
        Ok(config)
    }

    /// `dim` clamped to 1..=MAX_DIM: a no-op on a validated configuration,
    /// through which the compiler sees every index below it in range.
    #[inline]
    pub(crate) fn dim_in_range(&self) -> usize {
        self.dim.clamp(1, MAX_DIM)
    }

    /// The configuration as [`ValidGpConfig`], which the crate's own
    /// constructors take without checking again; errors as
    /// [`GpConfig::validate`].
    pub(crate) fn check(&self) -> Result<ValidGpConfig, Error> {
        self.validate().map(|()| ValidGpConfig(*self))
    }

    /// Checks every field; the error names the first invalid one.
    pub fn validate(&self) -> Result<(), Error> {
        if self.dim == 0 || self.dim > MAX_DIM {
            return Err(Error::InvalidConfig("dim"));
        }
        let (lower, upper) = (head(&self.lower, self.dim), head(&self.upper, self.dim));
        crate::bounds::check(lower, upper).map_err(|f| {
            Error::InvalidConfig(match f {
                Fault::Lower => "lower",
                Fault::Upper => "upper",
            })
        })?;
        if self.capacity == 0 {
            return Err(Error::InvalidConfig("capacity"));
        }
        if let Some(h) = &self.initial {
            // The rule, and the conversion to the unit box must succeed.
            validate_hyperparameters(h, self.dim)
                .ok()
                .and_then(|()| model::initial_kernel(self, h))
                .ok_or(Error::InvalidConfig("initial"))?;
        }
        let fit = &self.fit;
        if fit.restarts > MAX_FIT_RESTARTS {
            return Err(Error::InvalidConfig("fit.restarts"));
        }
        let positive_range = |b: [f64; 2]| b[0] > 0.0 && b[0] <= b[1] && b[1].is_finite();
        if !positive_range(fit.length_scale_bounds) {
            return Err(Error::InvalidConfig("fit.length_scale_bounds"));
        }
        if !positive_range(fit.signal_variance_bounds) {
            return Err(Error::InvalidConfig("fit.signal_variance_bounds"));
        }
        if !positive_range(fit.noise_variance_bounds) {
            return Err(Error::InvalidConfig("fit.noise_variance_bounds"));
        }
        if !(fit.jitter.is_finite() && (0.0..=MAX_JITTER).contains(&fit.jitter)) {
            return Err(Error::InvalidConfig("fit.jitter"));
        }
        if let Some(prior) = &fit.prior {
            let ok = |p: [f64; 2]| p[0].is_finite() && p[0] > 0.0 && p[1].is_finite() && p[1] > 0.0;
            if ![
                prior.length_scale,
                prior.signal_variance,
                prior.noise_variance,
            ]
            .into_iter()
            .all(ok)
            {
                return Err(Error::InvalidConfig("fit.prior"));
            }
        }
        let tolerances = [fit.lbfgs.gradient_tolerance, fit.lbfgs.value_tolerance];
        if tolerances.iter().any(|t| t.is_nan() || *t < 0.0) {
            return Err(Error::InvalidConfig("fit.lbfgs"));
        }
        Ok(())
    }
}

/// The one hyperparameter rule (configurations, `set_hyperparameters` and
/// checkpoints): length scales of the first `dim` inputs, σ² and σ_n² all
/// finite and positive. σ_n² = 0 is refused: the reward of a physical trial
/// is always noisy, and entropy search divides by the predictive variance
/// σ²(x) + σ_n², which must not vanish at an observed point.
/// Err(NonFinite) if a value is not finite, else Err(OutOfBounds).
pub(crate) fn validate_hyperparameters(h: &Hyperparameters, dim: usize) -> Result<(), Error> {
    let ok_ls = head(&h.length_scales, dim)
        .iter()
        .all(|l| l.is_finite() && *l > 0.0);
    let ok_s = h.signal_variance.is_finite() && h.signal_variance > 0.0;
    let ok_n = h.noise_variance.is_finite() && h.noise_variance > 0.0;
    if ok_ls && ok_s && ok_n {
        Ok(())
    } else if head(&h.length_scales, dim)
        .iter()
        .chain([&h.signal_variance, &h.noise_variance])
        .any(|v| !v.is_finite())
    {
        Err(Error::NonFinite)
    } else {
        Err(Error::OutOfBounds)
    }
}

#[cfg(test)]
mod tests;
