//! The environment seam: a box of contexts, a box of parameters and one
//! episode `run(context, params) -> reward`. The COMPI throw implements it;
//! tests use analytic functions.

use aces::random::Rng;

use super::error::ExperimentError;
use super::method::Method;

/// An axis-aligned box: finite lower < upper in every dimension.
#[derive(Clone, Debug, PartialEq)]
pub struct Bounds {
    lower: Vec<f64>,
    upper: Vec<f64>,
}

impl Bounds {
    /// Checks that both corners have the same positive length and that every
    /// side is finite with lower < upper.
    pub fn new(lower: Vec<f64>, upper: Vec<f64>) -> Result<Self, ExperimentError> {
        if lower.is_empty() || lower.len() != upper.len() {
            return Err(ExperimentError::Invalid(format!(
                "bounds need equal, non-zero lengths (lower {}, upper {})",
                lower.len(),
                upper.len()
            )));
        }
        let valid = lower
            .iter()
            .zip(&upper)
            .all(|(lo, hi)| lo.is_finite() && hi.is_finite() && lo < hi);
        if !valid {
            return Err(ExperimentError::Invalid(format!(
                "bounds must be finite with lower < upper: {lower:?} .. {upper:?}"
            )));
        }
        Ok(Self { lower, upper })
    }

    pub fn dim(&self) -> usize {
        self.lower.len()
    }

    pub fn lower(&self) -> &[f64] {
        &self.lower
    }

    pub fn upper(&self) -> &[f64] {
        &self.upper
    }

    /// A uniform point of the box into `out` (length `dim`), one draw per
    /// dimension in order.
    pub fn sample(&self, rng: &mut Rng, out: &mut [f64]) {
        for ((x, lo), hi) in out.iter_mut().zip(&self.lower).zip(&self.upper) {
            *x = rng.uniform_in(*lo, *hi);
        }
    }

    /// Whether `point` has the box's dimension, is finite and lies in the
    /// closed box.
    pub fn contains(&self, point: &[f64]) -> bool {
        point.len() == self.dim()
            && point
                .iter()
                .zip(&self.lower)
                .zip(&self.upper)
                .all(|((x, lo), hi)| x.is_finite() && lo <= x && x <= hi)
    }

    /// Whether `point` lies within `fraction` of a side's width of the box's
    /// edge in any dimension (the boundary share of the summary uses 0.1).
    pub fn near_edge(&self, point: &[f64], fraction: f64) -> bool {
        point
            .iter()
            .zip(&self.lower)
            .zip(&self.upper)
            .any(|((x, lo), hi)| {
                let margin = fraction * (hi - lo);
                *x < lo + margin || *x > hi - margin
            })
    }
}

/// One episode of a task: a context is the task (a target), the parameters
/// are the low-level policy's (θ), the reward is what the episode earned.
///
/// `run` must be a function of its arguments alone (no state carried from one
/// episode to the next), so results do not depend on which thread's instance
/// ran an episode.
pub trait Environment {
    type Error: std::error::Error + Send + Sync + 'static;

    /// Identifies the environment and every setting that changes its rewards;
    /// the cache of per-context optima is keyed by it.
    fn description(&self) -> String;

    fn context_bounds(&self) -> &Bounds;

    fn param_bounds(&self) -> &Bounds;

    /// Runs one episode with parameters `params` in context `context`.
    fn run(&mut self, context: &[f64], params: &[f64]) -> Result<f64, Self::Error>;

    /// The context a passive method is given: uniform over the context box by
    /// default (BO-CPS with random context selection, Metzen 2015, §IV).
    fn draw_context(&mut self, rng: &mut Rng, context: &mut [f64]) {
        self.context_bounds().sample(rng, context);
    }

    /// Whether `error`, returned by `run`, is a failed trial: the episode
    /// ran and went wrong (a ball that never landed, a simulation that blew
    /// up) rather than being refused for its inputs or its set-up. A failed
    /// trial is told to the learner as such and the run goes on; any other
    /// error ends the run. No error is a failed trial by default.
    fn is_failed_trial(&self, error: &Self::Error) -> bool {
        let _ = error;
        false
    }

    /// Where the last successful episode ended, in context coordinates
    /// (the throw's landing point b against its target s), if the task has
    /// such a point; read right after `run` for the landing map.
    fn outcome_point(&self) -> Option<Vec<f64>> {
        None
    }
}

/// What one episode gave: a finite reward, or a failed trial and why.
#[derive(Clone, Debug, PartialEq)]
pub(crate) enum Episode {
    Reward(f64),
    Failed(String),
}

/// Runs one trial: a non-finite reward (a state that blew up) or an error
/// the environment calls a failed trial is [`Episode::Failed`]; any other
/// error is wrapped with its inputs.
pub(crate) fn run_trial<E: Environment>(
    env: &mut E,
    context: &[f64],
    params: &[f64],
) -> Result<Episode, ExperimentError> {
    match env.run(context, params) {
        Ok(reward) if reward.is_finite() => Ok(Episode::Reward(reward)),
        Ok(reward) => Ok(Episode::Failed(format!("non-finite reward {reward}"))),
        Err(e) if env.is_failed_trial(&e) => Ok(Episode::Failed(e.to_string())),
        Err(source) => Err(ExperimentError::Environment {
            context: context.to_vec(),
            params: params.to_vec(),
            source: Box::new(source),
        }),
    }
}

/// Runs one episode that must give a reward (a test throw of the
/// evaluation, whose regret needs one): a failed trial is an error too.
pub(crate) fn run_episode<E: Environment>(
    env: &mut E,
    context: &[f64],
    params: &[f64],
) -> Result<f64, ExperimentError> {
    match run_trial(env, context, params)? {
        Episode::Reward(reward) => Ok(reward),
        Episode::Failed(reason) => Err(ExperimentError::Environment {
            context: context.to_vec(),
            params: params.to_vec(),
            source: reason.into(),
        }),
    }
}

/// Refuses a context or parameters outside the environment's boxes before
/// the environment sees them.
pub(crate) fn check_proposal<E: Environment>(
    env: &E,
    method: Method,
    run: usize,
    episode: usize,
    context: &[f64],
    params: &[f64],
) -> Result<(), ExperimentError> {
    if env.context_bounds().contains(context) && env.param_bounds().contains(params) {
        return Ok(());
    }
    Err(ExperimentError::Proposal {
        method,
        run,
        episode,
        context: context.to_vec(),
        params: params.to_vec(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bounds_reject_mismatched_empty_inverted_and_non_finite_sides() {
        assert!(Bounds::new(vec![0.0], vec![1.0, 2.0]).is_err());
        assert!(Bounds::new(vec![], vec![]).is_err());
        assert!(Bounds::new(vec![1.0], vec![1.0]).is_err());
        assert!(Bounds::new(vec![f64::NAN], vec![1.0]).is_err());
        assert!(Bounds::new(vec![0.0], vec![f64::INFINITY]).is_err());
        assert!(Bounds::new(vec![0.0, -1.0], vec![1.0, 1.0]).is_ok());
    }

    #[test]
    fn contains_accepts_the_closed_box_only() {
        let b = Bounds::new(vec![1.0, -1.0], vec![2.5, 1.0]).unwrap();
        assert!(b.contains(&[1.0, 1.0]) && b.contains(&[2.5, -1.0]));
        assert!(!b.contains(&[0.99, 0.0]) && !b.contains(&[1.5, 1.01]));
        assert!(!b.contains(&[f64::NAN, 0.0]) && !b.contains(&[1.5]));
    }

    #[test]
    fn near_edge_marks_points_within_the_fraction_of_any_side() {
        let b = Bounds::new(vec![1.0, -1.0], vec![2.5, 1.0]).unwrap();
        // Margins: 0.15 in the first dimension, 0.2 in the second.
        assert!(!b.near_edge(&[1.75, 0.0], 0.1));
        assert!(b.near_edge(&[1.14, 0.0], 0.1));
        assert!(!b.near_edge(&[1.16, 0.0], 0.1));
        assert!(b.near_edge(&[1.75, 0.81], 0.1));
        assert!(!b.near_edge(&[1.75, -0.79], 0.1));
    }

    #[test]
    fn samples_stay_inside_the_box_and_follow_the_seed() {
        let b = Bounds::new(vec![1.0, -1.0], vec![2.5, 1.0]).unwrap();
        let (mut r1, mut r2) = (Rng::new(3, 1), Rng::new(3, 1));
        let (mut x, mut y) = ([0.0; 2], [0.0; 2]);
        for _ in 0..1000 {
            b.sample(&mut r1, &mut x);
            b.sample(&mut r2, &mut y);
            assert_eq!(x, y);
            assert!((1.0..2.5).contains(&x[0]) && (-1.0..1.0).contains(&x[1]));
        }
    }
}
