//! The method seam: a learner proposes trials, is told their rewards and
//! offers an upper-level policy θ = π(s). The engine-backed learner drives
//! `aces::Optimizer`; tests use simple learners of their own.

use std::fmt;
use std::str::FromStr;

use super::environment::Bounds;
use super::error::ExperimentError;
use super::runner::RunRecord;

/// The methods compared in the paper (section 4), and ACES_local (the
/// paper's draft list: entropy search in the query's own context).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Method {
    /// Uniform random parameters in an environment-drawn context.
    Random,
    /// BO-CPS: environment-drawn context, GP-UCB (κ = 5) over θ.
    BoCpsUcb,
    /// BO-CPS: environment-drawn context, entropy search over θ.
    BoCpsEs,
    /// ACES with one nearest context of the set (N_nn = 1).
    Aces1,
    /// ACES with twenty nearest contexts of the set (N_nn = 20).
    Aces20,
    /// ACES_local: context and θ by entropy search in the query's own context.
    AcesLocal,
}

impl Method {
    /// Every method, in the order of tables and plots.
    pub const ALL: [Method; 6] = [
        Method::Random,
        Method::BoCpsUcb,
        Method::BoCpsEs,
        Method::Aces1,
        Method::Aces20,
        Method::AcesLocal,
    ];

    /// The paper's name, used in tables, plots and CSV rows.
    pub fn name(self) -> &'static str {
        match self {
            Method::Random => "Random",
            Method::BoCpsUcb => "BO-CPS-UCB",
            Method::BoCpsEs => "BO-CPS-ES",
            Method::Aces1 => "ACES_1",
            Method::Aces20 => "ACES_20",
            Method::AcesLocal => "ACES_local",
        }
    }

    /// A lower-case name for the command line and file names.
    pub fn slug(self) -> &'static str {
        match self {
            Method::Random => "random",
            Method::BoCpsUcb => "bo-cps-ucb",
            Method::BoCpsEs => "bo-cps-es",
            Method::Aces1 => "aces-1",
            Method::Aces20 => "aces-20",
            Method::AcesLocal => "aces-local",
        }
    }

    /// Active methods choose the context of each trial; passive ones are
    /// given a context drawn by the environment.
    pub fn is_active(self) -> bool {
        matches!(self, Method::Aces1 | Method::Aces20 | Method::AcesLocal)
    }
}

impl fmt::Display for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Method {
    type Err = String;

    /// Accepts the paper's name or the slug, in any case.
    fn from_str(s: &str) -> Result<Self, String> {
        Method::ALL
            .into_iter()
            .find(|m| s.eq_ignore_ascii_case(m.name()) || s.eq_ignore_ascii_case(m.slug()))
            .ok_or_else(|| {
                let names: Vec<&str> = Method::ALL.iter().map(|m| m.slug()).collect();
                format!("unknown method `{s}` (one of {})", names.join(", "))
            })
    }
}

/// How the upper-level policy θ = π(s) is read off a learner (the
/// engine's policy kinds): every evaluation reads all of them from the same
/// run, so they are compared on identical trials.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Readout {
    /// C-REPS on the observed trials (the paper's, §IV).
    Creps,
    /// θ maximising the GP's posterior mean in the context (the policy on
    /// the surrogate of the paper's footnote in §IV).
    Model,
    /// C-REPS on rewards predicted by the GP over the context box.
    CrepsModel,
}

impl Readout {
    pub const ALL: [Readout; 3] = [Readout::Creps, Readout::Model, Readout::CrepsModel];

    /// The name used in tables and plots.
    pub fn name(self) -> &'static str {
        match self {
            Readout::Creps => "C-REPS",
            Readout::Model => "model",
            Readout::CrepsModel => "C-REPS on the model",
        }
    }

    /// The name used in CSV rows and file names.
    pub fn slug(self) -> &'static str {
        match self {
            Readout::Creps => "creps",
            Readout::Model => "model",
            Readout::CrepsModel => "creps-model",
        }
    }
}

impl FromStr for Readout {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        Readout::ALL
            .into_iter()
            .find(|r| s.eq_ignore_ascii_case(r.slug()))
            .ok_or_else(|| format!("unknown policy readout `{s}`"))
    }
}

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
