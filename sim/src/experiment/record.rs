//! What a run records: its trials, the offline evaluations of its policy
//! and where the last evaluation's throws landed.

use super::method::{Method, Readout};

/// One trial of a run.
#[derive(Clone, Debug, PartialEq)]
pub struct Trial {
    /// 1-based episode number.
    pub episode: usize,
    pub context: Vec<f64>,
    pub params: Vec<f64>,
    /// None for a failed trial (told to the learner as such).
    pub reward: Option<f64>,
}

/// Everything one run of one method produced.
#[derive(Clone, Debug, PartialEq)]
pub struct RunRecord {
    pub method: Method,
    pub run: usize,
    pub evaluations: Vec<Evaluation>,
    pub trials: Vec<Trial>,
    /// Where the throws of the last evaluation ended, every readout and test
    /// context (empty for an environment without outcome points).
    pub landings: Vec<LandingPoint>,
    /// Wall time of the run; the only value that differs between repeats.
    pub seconds: f64,
}

/// One offline evaluation of a run's policy, read one way.
#[derive(Clone, Debug, PartialEq)]
pub struct Evaluation {
    /// How the policy was read off the learner.
    pub readout: Readout,
    /// Trials told before the evaluation.
    pub episode: usize,
    /// Mean over test contexts of r(s, π(s)).
    pub mean_reward: f64,
    /// Mean over test contexts of r*(s) − r(s, π(s)). Slightly negative
    /// values are possible where π(s) beats the dense search.
    pub mean_regret: f64,
    /// Largest regret over the test contexts.
    pub max_regret: f64,
}

/// Where the policy's throw at one test context ended (the environment's
/// [`Environment::outcome_point`]), for the landing map.
#[derive(Clone, Debug, PartialEq)]
pub struct LandingPoint {
    pub readout: Readout,
    /// Trials told before the evaluation.
    pub episode: usize,
    /// The test context (the target).
    pub target: Vec<f64>,
    /// Where the throw landed, in context coordinates.
    pub point: Vec<f64>,
}
