//! Hyperparameter fit: maximum of the log marginal likelihood over the
//! log-parameters within the configured bounds, by projected L-BFGS
//! (`crate::optimise::lbfgs`) from a warm start at the current values plus
//! seeded uniform random starts in the log-box (the reference refits with
//! one L-BFGS-B run and one random restart; docs/algorithm.md §2.4). With a
//! [`LogNormalPrior`] the objective adds the log prior density of θ (MAP).

use super::likelihood::{
    Data, Scratch, ScratchIn, log_likelihood, log_likelihood_and_gradient, log_likelihood_gradient,
};
use super::model::{GpModel, Storage, kernel_from, standardised};
use super::{FitConfig, GpConfig, LogNormalPrior, MAX_DIM};
use crate::Error;
use crate::bounds::clamp;
use crate::optimise::lbfgs::{LbfgsConfig, Objective, minimise};
use crate::plan::{Plan, regions};
use crate::random::Rng;
use crate::slices::{head, head_mut};

/// What a fit did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FitReport {
    /// log p(ỹ | θ) of the standardised outputs at the chosen θ.
    pub log_marginal_likelihood: f64,
    /// log p(θ), the prior's log density at the chosen θ (0 without a
    /// prior); the fit maximised the sum of the two.
    pub log_prior: f64,
    /// Starts run (warm start + restarts; 0 when the config is `fixed`).
    pub starts: usize,
    /// Likelihood evaluations over all starts.
    pub evaluations: usize,
    /// Whether the optimiser run that gave the chosen θ met its tolerance.
    pub converged: bool,
    /// Jitter of the resulting factor (standardised units).
    pub jitter: f64,
}

const PARAMS: usize = MAX_DIM + 2;

/// log p(θ) = Σ_p log N(θ_p; log m_p, s_p²) for θ = (log ℓ_0, …,
/// log ℓ_{d−1}, log σ², log σ_n²) (`theta.len()` = d + 2), with [m, s] the
/// prior's entry of the parameter; adds ∂ log p / ∂θ_p = −(θ_p − log m_p) /
/// s_p² into `gradient` when given (same length as `theta`).
pub(super) fn log_prior(
    prior: &LogNormalPrior,
    theta: &[f64],
    mut gradient: Option<&mut [f64]>,
) -> f64 {
    let d = theta.len().saturating_sub(2);
    let half_log_two_pi = 0.5 * libm::log(2.0 * core::f64::consts::PI);
    let mut sum = 0.0;
    for (p, t) in theta.iter().enumerate() {
        let [median, sd] = if p < d {
            prior.length_scale
        } else if p == d {
            prior.signal_variance
        } else {
            prior.noise_variance
        };
        let z = (t - libm::log(median)) / sd;
        sum += -0.5 * z * z - libm::log(sd) - half_log_two_pi;
        if let Some(g) = gradient.as_deref_mut().and_then(|g| g.get_mut(p)) {
            *g += -z / sd;
        }
    }
    sum
}

/// −(log p(ỹ | θ) + log p(θ)) / n, the fit's objective (without a prior,
/// log p(θ) = 0): per observation, so that the optimiser's tolerances do not
/// scale with n. The gradient is computed only for points the line search
/// accepts.
pub(super) struct Negative<'a, 'd, 'w> {
    pub data: &'a Data<'d>,
    pub scratch: &'a mut ScratchIn<'w>,
    pub n: f64,
    pub prior: Option<LogNormalPrior>,
}

impl Objective for Negative<'_, '_, '_> {
    fn value(&mut self, theta: &[f64], _gradient: &mut [f64]) -> (f64, bool) {
        let prior = self
            .prior
            .as_ref()
            .map_or(0.0, |p| log_prior(p, theta, None));
        let v = log_likelihood(self.data, theta, self.scratch)
            .map_or(f64::NAN, |v| -(v + prior) / self.n);
        (v, false)
    }

    fn gradient(&mut self, theta: &[f64], gradient: &mut [f64]) {
        match log_likelihood_gradient(self.data, theta, self.scratch, gradient) {
            Ok(()) => {
                if let Some(p) = &self.prior {
                    log_prior(p, theta, Some(gradient));
                }
                gradient.iter_mut().for_each(|g| *g = -*g / self.n);
            }
            Err(_) => gradient.iter_mut().for_each(|g| *g = f64::NAN),
        }
    }
}

/// The fit's workspace plan: the likelihood's scratch and ỹ for capacity
/// observations, then the optimiser's workspace for the d + 2
/// log-parameters.
struct FitLayout {
    capacity: usize,
    params: usize,
    lbfgs: LbfgsConfig,
}

impl FitLayout {
    fn of(config: &GpConfig) -> Self {
        Self {
            capacity: config.capacity,
            params: config.dim.saturating_add(2),
            lbfgs: config.fit.lbfgs,
        }
    }
}

regions! {
    /// The fit's workspace regions (see [`FitLayout`]).
    struct FitWork<R> = FitLayout |plan, a| {
        scratch: Scratch<R> = Scratch::lay_out(a, plan.capacity)?,
        y: R = a.take(plan.capacity)?,
        lbfgs: R = a.take(plan.lbfgs.required_len(plan.params))?,
    }
}

/// The search box of θ = (log ℓ̃_0, …, log ℓ̃_{d−1}, log σ², log σ_n²): the
/// logs of the configured bounds (docs/algorithm.md §2.4) in its first
/// `len` = d + 2 entries.
struct LogBox {
    lower: [f64; PARAMS],
    upper: [f64; PARAMS],
    len: usize,
}

impl LogBox {
    fn new(fit: &FitConfig, d: usize) -> Self {
        let mut b = Self {
            lower: [0.0; PARAMS],
            upper: [0.0; PARAMS],
            len: d + 2,
        };
        let bounds = [
            fit.length_scale_bounds,
            fit.signal_variance_bounds,
            fit.noise_variance_bounds,
        ];
        let entries = b.lower.iter_mut().zip(b.upper.iter_mut()).take(b.len);
        for (i, (lo, up)) in entries.enumerate() {
            let [b0, b1] = match i.checked_sub(d) {
                None => bounds[0],
                Some(0) => bounds[1],
                Some(_) => bounds[2],
            };
            *lo = libm::log(b0);
            *up = libm::log(b1);
        }
        b
    }

    /// Start k of the multi-start search: the warm start clamped into the
    /// box for k = 0, else a uniform draw from the box (`len` draws from
    /// `rng`, in order).
    fn start(&self, k: usize, warm: &[f64; PARAMS], rng: &mut Rng) -> [f64; PARAMS] {
        let mut theta = [0.0; PARAMS];
        let box_ = self.lower.iter().zip(&self.upper);
        for ((t, &w), (&lo, &up)) in theta.iter_mut().zip(warm).zip(box_).take(self.len) {
            *t = if k == 0 {
                clamp(w, lo, up)
            } else {
                rng.uniform_in(lo, up)
            };
        }
        theta
    }
}

/// An end point of the search: θ, the objective's value, whether its run
/// met the tolerance.
type EndPoint = ([f64; PARAMS], f64, bool);

/// The multi-start search (docs/algorithm.md §2.4): one projected L-BFGS
/// run from each start 0..=`restarts` of `box_`, the lowest objective value
/// winning (the earlier start on a tie). Returns the winner, if any run
/// succeeded, and the evaluations of all runs (a failed run counts one).
fn best_of_starts(
    objective: &mut Negative<'_, '_, '_>,
    box_: &LogBox,
    warm: &[f64; PARAMS],
    fit: &FitConfig,
    rng: &mut Rng,
    work: &mut [f64],
) -> (Option<EndPoint>, usize) {
    let p = box_.len;
    let (lower, upper) = (head(&box_.lower, p), head(&box_.upper, p));
    let mut best: Option<EndPoint> = None;
    let mut evaluations = 0;
    for k in 0..=fit.restarts {
        let mut theta = box_.start(k, warm, rng);
        let x = head_mut(&mut theta, p);
        match minimise(objective, x, lower, upper, &fit.lbfgs, work) {
            Ok(report) => {
                evaluations += report.evaluations;
                if best.is_none_or(|(_, v, _)| report.value < v) {
                    best = Some((theta, report.value, report.converged));
                }
            }
            Err(_) => evaluations += 1,
        }
    }
    (best, evaluations)
}

impl<S: Storage> GpModel<S> {
    /// f64 scratch [`Self::fit`] and [`Self::log_marginal_likelihood_gradient`]
    /// need: two packed capacity² triangles, three capacity vectors (α, a
    /// row, ỹ) and the optimiser's workspace.
    pub fn fit_work_len(config: &GpConfig) -> usize {
        FitLayout::of(config).required_len()
    }

    /// θ of the current hyperparameters (unit-box / standardised units).
    fn log_parameters(&self) -> [f64; PARAMS] {
        let d = self.config.dim_in_range();
        let mut theta = [0.0; PARAMS];
        for (t, l) in theta.iter_mut().zip(&self.length_scales).take(d) {
            *t = libm::log(*l);
        }
        let variances = [self.kernel.signal_variance, self.noise];
        for (t, v) in theta.iter_mut().skip(d).zip(variances) {
            *t = libm::log(v);
        }
        theta
    }

    /// log p(ỹ | θ) at the current hyperparameters and its gradient in
    /// θ = (log ℓ_0, …, log ℓ_{d−1}, log σ², log σ_n²) into
    /// `gradient[..dim + 2]` (log-parameter gradients are the same in user
    /// and internal units). `work` ≥ [`Self::fit_work_len`].
    pub fn log_marginal_likelihood_gradient(
        &self,
        gradient: &mut [f64],
        work: &mut [f64],
    ) -> Result<f64, Error> {
        let d = self.config.dim_in_range();
        if gradient.len() < d + 2 {
            return Err(Error::DimensionMismatch {
                expected: d + 2,
                found: gradient.len(),
            });
        }
        let theta = self.log_parameters();
        let (mut scratch, y, _) = self.split_work(work)?;
        let data = self.data(y);
        log_likelihood_and_gradient(&data, head(&theta, d + 2), &mut scratch, gradient)
    }

    /// Carves the fit work buffer and fills ỹ; returns the likelihood
    /// scratch, ỹ and the optimiser's workspace.
    fn split_work<'w>(
        &self,
        work: &'w mut [f64],
    ) -> Result<(ScratchIn<'w>, &'w [f64], &'w mut [f64]), Error> {
        let FitWork { scratch, y, lbfgs } = FitLayout::of(&self.config).carve(work)?;
        for (t, v) in y.iter_mut().zip(self.view().y.iter().take(self.len)) {
            *t = standardised(*v, self.y_mean, self.y_scale);
        }
        Ok((scratch, y, lbfgs))
    }

    fn data<'d>(&'d self, y: &'d [f64]) -> Data<'d> {
        Data {
            kind: self.config.kernel,
            x_unit: self.view().x_unit,
            y,
            dim: self.config.dim,
            n: self.len,
            base_jitter: self.config.fit.jitter,
        }
    }

    /// Fits the hyperparameters (see the module docs). Restarts draw from
    /// `Rng::new(seed, stream)`, so the result follows from (seed, stream)
    /// and the data alone. With `fit.fixed` nothing changes.
    ///
    /// Errors, with the model unchanged: `NoObservations`, `BufferTooSmall`,
    /// `NumericalFailure` if no start could be evaluated.
    pub fn fit(&mut self, seed: u64, stream: u64, work: &mut [f64]) -> Result<FitReport, Error> {
        let fitc = self.config.fit;
        if fitc.fixed {
            return Ok(FitReport {
                log_marginal_likelihood: self.log_marginal_likelihood(),
                log_prior: 0.0,
                starts: 0,
                evaluations: 0,
                converged: true,
                jitter: self.jitter,
            });
        }
        if self.len == 0 {
            return Err(Error::NoObservations);
        }
        let box_ = LogBox::new(&fitc, self.config.dim_in_range());
        let warm = self.log_parameters();
        let (mut scratch, y, lbfgs_work) = self.split_work(work)?;
        let data = self.data(y);
        let mut objective = Negative {
            data: &data,
            scratch: &mut scratch,
            n: self.len as f64,
            prior: fitc.prior,
        };
        let mut rng = Rng::new(seed, stream);
        let (best, evaluations) =
            best_of_starts(&mut objective, &box_, &warm, &fitc, &mut rng, lbfgs_work);
        let (theta, _, converged) = best.ok_or(Error::NumericalFailure)?;
        self.adopt(&theta)?;
        Ok(FitReport {
            log_marginal_likelihood: self.log_marginal_likelihood(),
            log_prior: fitc
                .prior
                .map_or(0.0, |prior| log_prior(&prior, head(&theta, box_.len), None)),
            starts: fitc.restarts.saturating_add(1),
            evaluations,
            converged,
            jitter: self.jitter,
        })
    }

    /// The search's end point θ as the model's hyperparameters (ℓ̃_i =
    /// exp θ_i, σ² and σ_n² the exponentials of the last two), refactorised.
    /// Err(NumericalFailure), model unchanged, if they are unusable.
    fn adopt(&mut self, theta: &[f64; PARAMS]) -> Result<(), Error> {
        let d = self.config.dim_in_range();
        let mut length_scales = [0.0; MAX_DIM];
        for (l, t) in length_scales.iter_mut().zip(theta).take(d) {
            *l = libm::exp(*t);
        }
        let variance = |k: usize| theta.get(d + k).map_or(f64::NAN, |t| libm::exp(*t));
        let kernel = kernel_from(&self.config, &length_scales, variance(0))
            .ok_or(Error::NumericalFailure)?;
        self.refactorise(kernel, length_scales, variance(1))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_warm_start_is_clamped_into_the_log_box_and_restarts_draw_inside_it() {
        let fit = FitConfig::default();
        let d = 2;
        let box_ = LogBox::new(&fit, d);
        assert_eq!(box_.len, 4);
        // ℓ̃_0, ℓ̃_1, σ², σ_n²: each entry the log of its parameter's bound.
        let bounds = [
            fit.length_scale_bounds,
            fit.length_scale_bounds,
            fit.signal_variance_bounds,
            fit.noise_variance_bounds,
        ];
        for (i, [lo, up]) in bounds.into_iter().enumerate() {
            assert_eq!(
                (box_.lower[i], box_.upper[i]),
                (libm::log(lo), libm::log(up))
            );
        }
        // A warm start beyond the bounds (ℓ̃ = e⁹ > 10, σ_n² = e⁻²⁰ < 1e-6)
        // starts on them, and draws nothing.
        let mut warm = [0.0; PARAMS];
        (warm[0], warm[1], warm[2], warm[3]) = (9.0, -1.0, 0.5, -20.0);
        let mut rng = Rng::new(3, 0);
        let start = box_.start(0, &warm, &mut rng);
        assert_eq!(start[..4], [box_.upper[0], -1.0, 0.5, box_.lower[3]]);
        assert_eq!(rng.uniform(), Rng::new(3, 0).uniform());
        // A restart: len uniform draws in order, inside the box, the rest 0.
        let mut rng = Rng::new(4, 0);
        let mut again = Rng::new(4, 0);
        let restart = box_.start(1, &warm, &mut rng);
        for (i, t) in restart.iter().enumerate() {
            if i < box_.len {
                assert_eq!(*t, again.uniform_in(box_.lower[i], box_.upper[i]));
            } else {
                assert_eq!(*t, 0.0);
            }
        }
    }
}
