//! The method seam: a learner proposes trials, is told their rewards and
//! offers an upper-level policy θ = π(s). The engine-backed learner drives
//! `aces::Optimizer`; tests use simple learners of their own.

use super::environment::Bounds;
use super::error::ExperimentError;
use super::method::{Method, Readout};
use super::record::RunRecord;

/// One method's state during one run. Slices have the environment's context
/// and parameter dimensions.
pub trait Learner {
    /// Chooses the context and parameters of the next trial (active methods).
    fn select(&mut self, context: &mut [f64], params: &mut [f64]) -> Result<(), aces::Error>;

    /// Chooses the parameters of the next trial in a given context (passive
    /// methods).
    fn select_params(&mut self, context: &[f64], params: &mut [f64]) -> Result<(), aces::Error>;

    /// Records the reward of a trial.
    fn tell(&mut self, context: &[f64], params: &[f64], reward: f64) -> Result<(), aces::Error>;

    /// Records a trial that gave no reward (the environment's failed trial).
    fn tell_failure(&mut self, context: &[f64], params: &[f64]) -> Result<(), aces::Error>;

    /// The upper-level policy's parameters for a context, read as `readout`
    /// says. May fail with `NoObservations` before the first trial; the
    /// runner then skips the evaluation at episode 0. Reading a policy must
    /// not change what the learner selects next.
    fn policy(
        &mut self,
        readout: Readout,
        context: &[f64],
        params: &mut [f64],
    ) -> Result<(), aces::Error>;
}

/// What a learner for one run is built from.
#[derive(Clone, Copy, Debug)]
pub struct LearnerSpec<'a> {
    pub method: Method,
    /// The run's index (for error reports).
    pub run: usize,
    /// The run's seed: every random choice of the learner follows from it.
    pub seed: u64,
    pub context_bounds: &'a Bounds,
    pub param_bounds: &'a Bounds,
    /// Trials the run will tell (the learner's capacity).
    pub episodes: usize,
}

/// Builds learners. A learner may borrow storage that lives only as long as
/// the run (the engine's buffer), so it is lent to the run for its duration
/// rather than returned.
pub trait LearnerFactory: Sync {
    /// The learners' settings, recorded with the results (parts of a split
    /// experiment must agree on it) and printed in the summary.
    fn description(&self) -> String {
        String::new()
    }

    fn with_learner(
        &self,
        spec: &LearnerSpec<'_>,
        run: &mut dyn FnMut(&mut dyn Learner) -> Result<RunRecord, ExperimentError>,
    ) -> Result<RunRecord, ExperimentError>;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn methods_parse_from_names_and_slugs_in_any_case() {
        for m in Method::ALL {
            assert_eq!(m.name().parse::<Method>(), Ok(m));
            assert_eq!(m.slug().to_uppercase().parse::<Method>(), Ok(m));
        }
        assert!("aces".parse::<Method>().is_err());
    }

    #[test]
    fn readouts_parse_from_their_slugs() {
        for r in Readout::ALL {
            assert_eq!(r.slug().parse::<Readout>(), Ok(r));
        }
        assert!("policy".parse::<Readout>().is_err());
    }

    #[test]
    fn only_aces_chooses_its_contexts() {
        let active: Vec<Method> = Method::ALL.into_iter().filter(|m| m.is_active()).collect();
        assert_eq!(active, [Method::Aces1, Method::Aces20, Method::AcesLocal]);
    }
}
