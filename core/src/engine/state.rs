//! The optimiser's persistent state: what a run needs to continue
//! bit-identically (module doc of [`super`], "Randomness"): the
//! observations with their failure flags, the GP's standardised
//! hyperparameters and jitter, and the counters; nothing of a generator.
//! [`Optimizer::state`] reads it, [`Optimizer::from_state`] rebuilds an
//! optimiser from it; the checkpoint serialises the one and parses into
//! the other.

use super::{Counters, Optimizer, ValidConfig, zeros};
use crate::Error;
use crate::gp::{Gp, Hyperparameters};
use crate::plan::Flags;

/// A read-only view of an optimiser's persistent state.
pub(super) struct StateView<'s, 'a> {
    gp: &'s Gp<'a>,
    failed: &'s Flags<'a>,
    counters: Counters,
    dim: usize,
}

impl StateView<'_, '_> {
    /// Observations told so far, failed trials included.
    pub(super) fn trials(&self) -> usize {
        self.gp.len()
    }

    /// Observation i: its joint input (s, θ) and its reward, None for a
    /// failed trial (whose imputed reward follows from the others); None
    /// beyond the trials.
    pub(super) fn observation(&self, i: usize) -> Option<(&[f64], Option<f64>)> {
        let x = self.gp.input(i)?.get(..self.dim)?;
        let y = self.gp.output(i)?;
        Some((x, (!self.failed.get(i)).then_some(y)))
    }

    /// The GP's hyperparameters in its standardised units, which round-trip
    /// exactly (the user-unit ones do not).
    pub(super) fn hyperparameters(&self) -> Hyperparameters {
        self.gp.standardised_hyperparameters()
    }

    /// The GP's jitter.
    pub(super) fn jitter(&self) -> f64 {
        self.gp.jitter()
    }

    /// The engine's counters.
    pub(super) fn counters(&self) -> Counters {
        self.counters
    }
}

/// A persisted state to rebuild an optimiser from: `trials` observations,
/// each written by `next` (the joint input (s, θ) into its slice, the
/// reward returned, None for a failed trial), the GP's hyperparameters and
/// jitter, and the counters.
pub(super) struct State<F> {
    /// Observations to append, at most the capacity.
    pub(super) trials: usize,
    /// Writes the next observation's joint input, returns its reward.
    pub(super) next: F,
    /// In the GP's standardised units.
    pub(super) hyperparameters: Hyperparameters,
    /// What the refactorisation must reproduce, bit for bit.
    pub(super) jitter: f64,
    /// The engine's counters (fitted trials at most `trials`).
    pub(super) counters: Counters,
}

impl<'a> Optimizer<'a> {
    /// The state a checkpoint holds.
    pub(super) fn state(&self) -> StateView<'_, 'a> {
        let c = &self.config;
        StateView {
            gp: &self.gp,
            failed: &self.failed,
            counters: self.counters,
            dim: c.context_dim + c.param_dim,
        }
    }

    /// Rebuilds an optimiser over `buffer` from `state` without refitting.
    /// The observations are appended as `tell` and `tell_failure` append
    /// them, the failed trials' imputed rewards recomputed as they were
    /// told, so the factor is the live one's and the result continues
    /// bit-identically. Errors: those of `next` and of the GP's `add`;
    /// Err(CheckpointMismatch) if the counters do not fit the trial count
    /// or the refactorisation does not reproduce the jitter.
    pub(super) fn from_state(
        valid: &ValidConfig,
        buffer: &'a mut [f64],
        state: State<impl FnMut(&mut [f64]) -> Result<Option<f64>, Error>>,
    ) -> Result<Self, Error> {
        let State {
            trials,
            mut next,
            hyperparameters,
            jitter,
            counters,
        } = state;
        if counters.fitted_trials > trials {
            return Err(Error::CheckpointMismatch);
        }
        let mut opt = Self::over(valid, buffer)?;
        let config = valid.config();
        let mut x = zeros(config.context_dim + config.param_dim)?;
        for _ in 0..trials {
            let reward = next(&mut x)?;
            opt.record(&x, reward)?;
        }
        opt.gp.set_standardised_hyperparameters(&hyperparameters)?;
        if opt.gp.jitter().to_bits() != jitter.to_bits() {
            return Err(Error::CheckpointMismatch);
        }
        opt.counters = counters;
        Ok(opt)
    }
}
