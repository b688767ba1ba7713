//! The optimiser's checkpoint (format version 4): the payload inside the
//! envelope of [`crate::checkpoint`]. It serialises the state view the
//! engine gives ([`Optimizer::state`]) and parses bytes into the state it
//! rebuilds from ([`Optimizer::from_state`]); it reads none of the
//! optimiser's fields. Payload, every word a little-endian u64 (f64 by its
//! bits):
//!
//! 1. the configuration, field by field in declaration order, only the used
//!    entries of the bound arrays: dims, bounds, strategy code, sizes, κ,
//!    kernel code, refit code and period, hyperparameters flag and values,
//!    seed, policy code, n_local_representers, inner restarts, hyperprior
//!    code, sample precision code, fit restarts (`config_words`);
//! 2. the state: trial count n, the engine's counters (selections, trial
//!    count at the last fit), the GP's hyperparameters (its standardised
//!    units) and jitter;
//! 3. the n observations, each context, parameters, reward and failure flag
//!    (0: told by `tell`; 1: by `tell_failure`, and then the reward word is
//!    +0.0: the imputed reward follows from the other trials on load).
//!
//! No generator state is stored: every random stream is derived from the
//! seed and the counters (`crate::random`).

use super::state::{State, StateView};
use super::{Config, Counters, Hyperprior, Optimizer, Refit, Strategy};
use crate::checkpoint::{Reader, Writer, envelope_len};
use crate::gp::{Hyperparameters, KernelKind, MAX_DIM};
use crate::policy::PolicyKind;
use crate::{Error, SamplePrecision};

/// Engine counters stored: selections so far, trial count at the last fit.
const COUNTERS: usize = 2;

/// Calls `each` with every word of the configuration, in format order. The
/// writer and the comparison on load share this one definition.
fn config_words(c: &Config, mut each: impl FnMut(u64) -> Result<(), Error>) -> Result<(), Error> {
    let dims = (c.context_dim, c.param_dim);
    each(dims.0 as u64)?;
    each(dims.1 as u64)?;
    let bounds = [
        c.context_lower.get(..dims.0),
        c.context_upper.get(..dims.0),
        c.param_lower.get(..dims.1),
        c.param_upper.get(..dims.1),
    ];
    for b in bounds {
        for v in b.ok_or(Error::InvalidConfig("context_dim"))? {
            each(v.to_bits())?;
        }
    }
    each(match c.strategy {
        Strategy::Random => 0,
        Strategy::Ucb => 1,
        Strategy::EntropySearch => 2,
        Strategy::Aces => 3,
        Strategy::AcesLocal => 4,
    })?;
    for n in [
        c.capacity,
        c.n_contexts,
        c.n_representers,
        c.n_trial_points,
        c.n_samples,
        c.n_outcomes,
        c.n_neighbours,
    ] {
        each(n as u64)?;
    }
    each(c.kappa.to_bits())?;
    each(c.inner_evaluations as u64)?;
    each(c.initial_random as u64)?;
    each(match c.kernel {
        KernelKind::Matern52 => 0,
        KernelKind::Matern32 => 1,
        KernelKind::SquaredExponential => 2,
    })?;
    let (refit, every) = match c.refit {
        Refit::EveryTrial => (0, 0),
        Refit::Every(k) => (1, u64::from(k)),
        Refit::Fixed => (2, 0),
    };
    each(refit)?;
    each(every)?;
    match &c.hyperparameters {
        None => each(0)?,
        Some(h) => {
            each(1)?;
            hyperparameter_words(h, dims.0 + dims.1, &mut each)?;
        }
    }
    each(c.seed)?;
    // Since format version 2.
    each(match c.policy {
        PolicyKind::Creps => 0,
        PolicyKind::Model => 1,
        PolicyKind::CrepsModel => 2,
    })?;
    each(c.n_local_representers as u64)?;
    each(c.inner_restarts as u64)?;
    each(match c.hyperprior {
        Hyperprior::Flat => 0,
        Hyperprior::LogNormal => 1,
    })?;
    // Since format version 3.
    each(match c.sample_precision {
        SamplePrecision::F64 => 0,
        SamplePrecision::F32 => 1,
    })?;
    // Since format version 4.
    each(c.fit_restarts as u64)
}

fn hyperparameter_words(
    h: &Hyperparameters,
    dim: usize,
    each: &mut impl FnMut(u64) -> Result<(), Error>,
) -> Result<(), Error> {
    for l in h
        .length_scales
        .get(..dim)
        .ok_or(Error::InvalidConfig("param_dim"))?
    {
        each(l.to_bits())?;
    }
    each(h.signal_variance.to_bits())?;
    each(h.noise_variance.to_bits())
}

fn count_words(c: &Config) -> Result<usize, Error> {
    let mut n = 0;
    config_words(c, |_| {
        n += 1;
        Ok(())
    })?;
    Ok(n)
}

/// Words of the state before the observations: n, the counters, the
/// hyperparameters (length scales, σ², σ_n²), the jitter.
fn state_words(dim: usize) -> usize {
    1 + COUNTERS + dim + 2 + 1
}

/// The failure flag of an observation's last word; None if neither 0 nor 1.
fn failure_flag(word: u64) -> Option<bool> {
    match word {
        0 => Some(false),
        1 => Some(true),
        _ => None,
    }
}

fn corrupt_unless(ok: bool) -> Result<(), Error> {
    if ok {
        Ok(())
    } else {
        Err(Error::CheckpointCorrupt)
    }
}

/// Checks everything of a checkpoint that can be checked without building
/// an optimiser (see [`Optimizer::load`]) and returns its state, the
/// observations as a reader positioned at the first (checked, still to be
/// read by [`observation`]).
fn parse<'b>(c: &Config, bytes: &'b [u8]) -> Result<State<Reader<'b>>, Error> {
    let (dc, dp) = (c.context_dim, c.param_dim);
    let mut r = Reader::open(bytes)?;
    config_words(c, |x| {
        if r.u64()? == x {
            Ok(())
        } else {
            Err(Error::CheckpointMismatch)
        }
    })?;
    let trials = r.usize()?;
    corrupt_unless(trials <= c.capacity)?;
    let counters = Counters {
        selections: r.u64()?,
        fitted_trials: r.usize()?,
    };
    corrupt_unless(counters.fitted_trials <= trials)?;
    let mut h = Hyperparameters {
        length_scales: [0.0; MAX_DIM],
        signal_variance: 0.0,
        noise_variance: 0.0,
    };
    r.f64s(
        h.length_scales
            .get_mut(..dc + dp)
            .ok_or(Error::CheckpointCorrupt)?,
    )?;
    h.signal_variance = r.f64()?;
    h.noise_variance = r.f64()?;
    // The GP's one hyperparameter rule, in its stored units.
    corrupt_unless(crate::gp::validate_hyperparameters(&h, dc + dp).is_ok())?;
    let jitter = r.f64()?;
    corrupt_unless(jitter.is_finite() && jitter >= 0.0)?;
    let observations = r.clone();
    let in_box = |v: f64, lo: f64, hi: f64| v.is_finite() && lo <= v && v <= hi;
    for _ in 0..trials {
        for (lo, hi) in c.context_lower.iter().zip(&c.context_upper).take(dc) {
            corrupt_unless(in_box(r.f64()?, *lo, *hi))?;
        }
        for (lo, hi) in c.param_lower.iter().zip(&c.param_upper).take(dp) {
            corrupt_unless(in_box(r.f64()?, *lo, *hi))?;
        }
        let reward = r.f64()?;
        let failed = failure_flag(r.u64()?).ok_or(Error::CheckpointCorrupt)?;
        corrupt_unless(if failed {
            reward.to_bits() == 0
        } else {
            reward.is_finite()
        })?;
    }
    r.finish()?;
    Ok(State {
        trials,
        next: observations,
        hyperparameters: h,
        jitter,
        counters,
    })
}

/// The next observation of a parsed checkpoint: its joint input into `x`,
/// its reward returned (None for a failed trial).
fn observation(r: &mut Reader<'_>, x: &mut [f64]) -> Result<Option<f64>, Error> {
    r.f64s(x)?;
    let reward = r.f64()?;
    let failed = failure_flag(r.u64()?).ok_or(Error::CheckpointCorrupt)?;
    Ok((!failed).then_some(reward))
}

/// Writes the checkpoint of `state`, an optimiser of `c`, into `out` (see
/// [`Optimizer::save`]); `payload_len` bytes between the envelope's header
/// and checksum.
fn write(
    c: &Config,
    state: &StateView<'_, '_>,
    payload_len: usize,
    out: &mut [u8],
) -> Result<usize, Error> {
    let mut w = Writer::begin(out, payload_len)?;
    config_words(c, |x| w.u64(x))?;
    w.usize(state.trials())?;
    let counters = state.counters();
    w.u64(counters.selections)?;
    w.usize(counters.fitted_trials)?;
    hyperparameter_words(
        &state.hyperparameters(),
        c.context_dim + c.param_dim,
        &mut |x| w.u64(x),
    )?;
    w.f64(state.jitter())?;
    for i in 0..state.trials() {
        let (x, reward) = state.observation(i).ok_or(Error::NumericalFailure)?;
        w.f64s(x)?;
        w.f64(reward.unwrap_or(0.0))?;
        w.u64(u64::from(reward.is_none()))?;
    }
    w.finish()
}

impl<'a> Optimizer<'a> {
    /// Bytes [`Optimizer::save`] writes now; it grows by
    /// 8 (context_dim + param_dim + 2) bytes per trial.
    pub fn checkpoint_len(&self) -> usize {
        let c = self.config();
        let row = c.context_dim + c.param_dim + 2;
        let words = count_words(c).unwrap_or(0)
            + state_words(c.context_dim + c.param_dim)
            + self.trial_count() * row;
        envelope_len(8 * words)
    }

    /// Writes a checkpoint of the whole state into `out` and returns its
    /// length ([`Optimizer::checkpoint_len`]): the configuration, the
    /// observations with their failure flags, the GP's hyperparameters (in its internal standardised
    /// units, so that nothing is rounded) and jitter, and the counters that
    /// derive every random stream. A run saved on one platform continues on
    /// any other.
    ///
    /// Errors: `out` shorter than `checkpoint_len()` (`BufferTooSmall`);
    /// nothing is written then.
    pub fn save(&self, out: &mut [u8]) -> Result<usize, Error> {
        let payload_len = self.checkpoint_len() - envelope_len(0);
        write(self.config(), &self.state(), payload_len, out)
    }

    /// Checks a checkpoint against `config` without building anything:
    /// `Ok` means [`Optimizer::load`] gets past every check but the
    /// rebuild itself.
    pub fn check_checkpoint(config: &Config, bytes: &[u8]) -> Result<(), Error> {
        parse(config.check()?.config(), bytes).map(|_| ())
    }

    /// An optimiser over `buffer` (as for [`Optimizer::new`]) restored from
    /// a checkpoint that [`Optimizer::save`] wrote for the same `config`;
    /// it continues bit-identically to the one that was saved. The GP is
    /// rebuilt from the observations row by row and refactorised once under
    /// the saved hyperparameters, without refitting.
    ///
    /// Checked before `buffer` is touched: the envelope
    /// (`CheckpointTruncated`, `CheckpointCorrupt`, `CheckpointVersion`),
    /// the configuration, every field bit for bit (`CheckpointMismatch`),
    /// then the shape and values of the state (`CheckpointCorrupt`: a count
    /// beyond the capacity, impossible counters, non-finite or non-positive
    /// hyperparameters, observations outside the boxes, a failure flag
    /// other than 0 or 1, a failed trial's reward word other than +0.0, a
    /// word too many or too few). Last, a rebuild that does not reproduce the saved jitter is
    /// `CheckpointCorrupt` too: only a checkpoint altered with its checksum
    /// recomputed gets there.
    pub fn load(config: &Config, buffer: &'a mut [f64], bytes: &[u8]) -> Result<Self, Error> {
        let valid = config.check()?;
        let State {
            trials,
            next: mut observations,
            hyperparameters,
            jitter,
            counters,
        } = parse(valid.config(), bytes)?;
        let state = State {
            trials,
            next: |x: &mut [f64]| observation(&mut observations, x),
            hyperparameters,
            jitter,
            counters,
        };
        Optimizer::from_state(&valid, buffer, state).map_err(|e| match e {
            e @ (Error::BufferTooSmall { .. } | Error::InvalidConfig(_)) => e,
            // The configuration matched and every value passed its check:
            // a state that still does not rebuild was altered.
            _ => Error::CheckpointCorrupt,
        })
    }
}

#[cfg(test)]
mod tests;
