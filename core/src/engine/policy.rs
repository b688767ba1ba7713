//! The upper-level policy of an optimiser, in the three kinds of
//! [`PolicyKind`]: C-REPS on the trials (Metzen 2015, §IV; docs/algorithm.md
//! §7), the maximiser of the GP's mean (the footnote to §IV), and C-REPS on
//! rewards predicted by the GP.
//!
//! A policy read never changes what the optimiser selects next. Creps reads
//! change nothing but caches. Model reads by Random, whose selections never
//! refit, first refit the hyperparameters if the refit policy says they are
//! due (with the stream the next selection would use; Random's selections
//! draw from none of it); the other strategies' reads use the GP as their
//! latest selection left it.

use super::scratch::{CrepsOn, CrepsRegions, Maximise, MaximiseRegions};
use super::select::refine_maximum;
use super::{
    Config, MAX_PARAM_DIM, Optimizer, Strategy, stream, uniform_in_box, with_params, zeros,
};
use crate::Error;
use crate::acquisition::contexts::space_filling;
use crate::gp::{Gp, MAX_DIM};
use crate::optimise::{direct, lbfgs};
use crate::plan::Plan;
use crate::policy::creps::{self, CrepsConfig, Samples};
use crate::policy::{PolicyKind, SYNTHETIC_CONTEXTS, SYNTHETIC_PARAMS};
use crate::random::Rng;
use crate::slices::{copy, head, head_mut, range, row_mut, split_head};

/// Stream purpose of the synthetic data of [`PolicyKind::CrepsModel`], past
/// the selection's purposes (`engine::stream`); its t is the trial count.
const SYNTHETIC: u64 = 4;

/// The GP state a cache was computed for, as bits: the trial count, the
/// standardised hyperparameters and the jitter (the data only grow, and the
/// imputed rewards of failed trials change only with a new trial, so these
/// fix the model).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) struct ModelStamp {
    trials: usize,
    bits: [u64; MAX_DIM + 3],
}

impl ModelStamp {
    fn of(gp: &Gp<'_>) -> Self {
        let h = gp.standardised_hyperparameters();
        let mut bits = [0; MAX_DIM + 3];
        for (b, l) in bits.iter_mut().zip(&h.length_scales) {
            *b = l.to_bits();
        }
        bits[MAX_DIM] = h.signal_variance.to_bits();
        bits[MAX_DIM + 1] = h.noise_variance.to_bits();
        bits[MAX_DIM + 2] = gp.jitter().to_bits();
        ModelStamp {
            trials: gp.len(),
            bits,
        }
    }
}

impl<'a> Optimizer<'a> {
    /// The parameters the configured policy ([`Config::policy`](super::Config::policy))
    /// gives for `context`; see [`Optimizer::policy_of`].
    pub fn policy(&mut self, context: &[f64], params: &mut [f64]) -> Result<(), Error> {
        self.policy_of(self.config.policy, context, params)
    }

    /// The parameters policy `kind` gives for `context`, whatever kind is
    /// configured (so one run can be evaluated under every kind). Caches:
    /// the C-REPS weights until the trial count changes, α and the
    /// C-REPS-on-model weights until the model changes. The next selection
    /// is the same whether or not policies were read (module doc).
    ///
    /// Errors, with `params` and the state unchanged (a refit made for the
    /// read is rolled back): wrong lengths, a non-finite context or one
    /// outside its box, no trials (`NoObservations`), a failed C-REPS fit
    /// or maximisation.
    pub fn policy_of(
        &mut self,
        kind: PolicyKind,
        context: &[f64],
        params: &mut [f64],
    ) -> Result<(), Error> {
        let dp = self.config.param_dim;
        self.check_lengths(context.len(), params.len())?;
        self.check_context(context)?;
        if self.gp.is_empty() {
            return Err(Error::NoObservations);
        }
        let mut out = [0.0; MAX_PARAM_DIM];
        match kind {
            PolicyKind::Creps => {
                self.creps_policy(context, head_mut(&mut out, dp))?;
                finite_in_box(head(&out, dp), &self.config)?;
            }
            PolicyKind::Model | PolicyKind::CrepsModel => {
                let before = (
                    self.gp.standardised_hyperparameters(),
                    self.counters.fitted_trials,
                );
                let refitted = self.config.strategy == Strategy::Random
                    && self.refit_if_due(self.counters.selections);
                let result = if kind == PolicyKind::Model {
                    self.model_policy(context, head_mut(&mut out, dp))
                } else {
                    self.creps_model_policy(context, head_mut(&mut out, dp))
                };
                let result = result.and_then(|()| finite_in_box(head(&out, dp), &self.config));
                if let Err(e) = result {
                    if refitted {
                        self.gp.set_standardised_hyperparameters(&before.0)?;
                        self.counters.fitted_trials = before.1;
                    }
                    return Err(e);
                }
            }
        }
        copy(params, head(&out, dp));
        Ok(())
    }

    /// C-REPS on the observed trials, retrained when they changed; a failed
    /// trial enters with the imputed reward the GP holds (engine module
    /// doc, "Failed trials").
    fn creps_policy(&mut self, context: &[f64], params: &mut [f64]) -> Result<(), Error> {
        let (ds, dp) = (self.config.context_dim, self.config.param_dim);
        let n = self.gp.len();
        if self.policy_trials != n {
            let CrepsRegions {
                contexts: s,
                params: th,
                rewards: r,
                weights: w,
                creps: creps_work,
                ..
            } = CrepsOn::trials(&self.config, n).carve(self.work)?;
            for (i, ri) in r.iter_mut().enumerate() {
                let x = self.gp.input(i).ok_or(Error::NumericalFailure)?;
                copy(row_mut(s, i, ds), head(x, ds));
                copy(row_mut(th, i, dp), range(x, ds, ds + dp));
                *ri = self.gp.output(i).ok_or(Error::NumericalFailure)?;
            }
            fit_creps(
                &Samples::new(s, th, r, ds, dp),
                creps_work,
                w,
                self.policy_weights,
            )?;
            self.policy_trials = n;
        }
        creps::evaluate(
            self.policy_weights,
            context,
            head(&self.config.param_lower, dp),
            head(&self.config.param_upper, dp),
            params,
        )
    }

    /// Recomputes α when the model changed since it was computed.
    fn refresh_mean_weights(&mut self) -> Result<(), Error> {
        let stamp = ModelStamp::of(&self.gp);
        if self.mean_stamp != Some(stamp) {
            self.mean_stamp = None;
            self.gp.mean_weights(self.mean_weights)?;
            self.mean_stamp = Some(stamp);
        }
        Ok(())
    }

    /// θ = argmax_θ μ(s, θ): DIRECT over the parameter box with the inner
    /// budget, then a bounded L-BFGS from its point with the analytic
    /// gradient, kept only if better (as UCB's selection).
    fn model_policy(&mut self, context: &[f64], params: &mut [f64]) -> Result<(), Error> {
        self.refresh_mean_weights()?;
        let c = &self.config;
        let (ds, dp) = (c.context_dim, c.param_dim);
        let bounds = c.param_bounds()?;
        let plan = Maximise::new(c, 0);
        let MaximiseRegions {
            direct: direct_work,
            refine: lbfgs_work,
            ..
        } = plan.carve(self.work)?;
        let gp = &self.gp;
        let alpha = head(self.mean_weights, gp.len());
        let mut x = with_params(context, dp)?;
        // ∂μ/∂(s, θ), written whole by every successful evaluation.
        let mut g = zeros(ds + dp)?;
        // μ(s, θ) and ∂μ/∂θ; a failed evaluation counts as −∞ (none fails
        // in the box).
        let mut mean = |theta: &[f64], grad: &mut [f64]| -> f64 {
            copy(x.get_mut(ds..).unwrap_or_default(), theta);
            match gp.mean_with_gradient(alpha, &x, &mut g) {
                Ok(m) => {
                    copy(grad, split_head(&g, ds).1);
                    m
                }
                Err(_) => f64::NEG_INFINITY,
            }
        };
        let mut theta = [0.0; MAX_PARAM_DIM];
        let best = direct::maximise(
            &mut |th: &[f64]| mean(th, head_mut(&mut [0.0; MAX_PARAM_DIM], dp)),
            bounds,
            &plan.direct,
            direct_work,
            head_mut(&mut theta, dp),
        )?;
        if !best.is_finite() {
            return Err(Error::NumericalFailure);
        }
        let objective = |th: &[f64], grad: &mut [f64]| -> f64 {
            let v = mean(th, grad);
            for g in grad.iter_mut() {
                *g = -*g;
            }
            -v
        };
        refine_maximum(
            &mut lbfgs::Joint(objective),
            head_mut(&mut theta, dp),
            best,
            bounds,
            lbfgs_work,
        );
        copy(params, head(&theta, dp));
        Ok(())
    }

    /// C-REPS on [`SYNTHETIC_CONTEXTS`] × [`SYNTHETIC_PARAMS`] predicted
    /// samples, retrained when the model changed. The draws come from
    /// Rng(seed, stream(n, SYNTHETIC)): the lattice's shift (ds draws), then
    /// θ row by row, context by context; sample k·M + j has the lattice's
    /// context k, a uniform θ and reward μ(s, θ).
    fn creps_model_policy(&mut self, context: &[f64], params: &mut [f64]) -> Result<(), Error> {
        let stamp = ModelStamp::of(&self.gp);
        let c = self.config;
        let (ds, dp) = (c.context_dim, c.param_dim);
        if self.model_policy_stamp != Some(stamp) {
            self.refresh_mean_weights()?;
            self.model_policy_stamp = None;
            let CrepsRegions {
                lattice,
                contexts: s,
                params: th,
                rewards: r,
                weights: w,
                creps: creps_work,
            } = CrepsOn::synthetic(&c).carve(self.work)?;
            let n = self.gp.len();
            let mut rng = Rng::new(c.seed, stream(n as u64, SYNTHETIC));
            space_filling(
                head(&c.context_lower, ds),
                head(&c.context_upper, ds),
                SYNTHETIC_CONTEXTS,
                &mut rng,
                lattice,
            )?;
            let alpha = head(self.mean_weights, n);
            let (mut x, mut g) = (zeros(ds + dp)?, zeros(ds + dp)?);
            for (i, ri) in r.iter_mut().enumerate() {
                let k = i / SYNTHETIC_PARAMS;
                let (si, ti) = (row_mut(s, i, ds), row_mut(th, i, dp));
                copy(si, range(lattice, k * ds, (k + 1) * ds));
                uniform_in_box(
                    &mut rng,
                    head(&c.param_lower, dp),
                    head(&c.param_upper, dp),
                    ti,
                );
                copy(&mut x, si);
                copy(x.get_mut(ds..).unwrap_or_default(), ti);
                *ri = self.gp.mean_with_gradient(alpha, &x, &mut g)?;
            }
            fit_creps(
                &Samples::new(s, th, r, ds, dp),
                creps_work,
                w,
                self.model_policy_weights,
            )?;
            self.model_policy_stamp = Some(stamp);
        }
        creps::evaluate(
            self.model_policy_weights,
            context,
            head(&c.param_lower, dp),
            head(&c.param_upper, dp),
            params,
        )
    }
}

/// Err(NumericalFailure) unless every parameter is finite and inside the
/// parameter box: a policy never hands out a θ the caller cannot run.
fn finite_in_box(params: &[f64], c: &Config) -> Result<(), Error> {
    let dp = c.param_dim;
    super::check_point(params, head(&c.param_lower, dp), head(&c.param_upper, dp))
        .map_err(|_| Error::NumericalFailure)
}

/// C-REPS with its default settings on `samples`, fitted into the scratch
/// `w` and copied to `weights` only on success.
fn fit_creps(
    samples: &Samples<'_>,
    work: &mut [f64],
    w: &mut [f64],
    weights: &mut [f64],
) -> Result<(), Error> {
    creps::fit(samples, &CrepsConfig::default(), work, w)?;
    copy(weights, w);
    Ok(())
}
