//! Offline evaluation (paper, Fig. 1): the policy's θ = π(s) at fixed test
//! contexts, each run in the environment; mean reward and mean regret
//! r*(s) − r(s, π(s)) against the per-context optimum.

use std::path::Path;

use super::environment::check_proposal;
use super::environment::{Bounds, Environment, run_episode};
use super::error::{BoxError, ExperimentError};
use super::learner::Learner;
use super::method::{Method, Readout};
use super::optimum::{self, Optimum, OptimumSearch, search_optima};
use super::record::{Evaluation, LandingPoint};

/// The test contexts: the centres of a `per_dim`-per-side grid of cells over
/// the context box (16 for 4 × 4 in two dimensions), in row-major order with
/// the last dimension fastest. Cell centres rather than corners, so that
/// every test context stands for an equal share of the box and none lies
/// on its edge.
pub fn test_contexts(bounds: &Bounds, per_dim: usize) -> Vec<Vec<f64>> {
    let dim = bounds.dim();
    let count = per_dim.pow(dim as u32);
    (0..count)
        .map(|mut k| {
            let mut c = vec![0.0; dim];
            for i in (0..dim).rev() {
                let cell = k % per_dim;
                k /= per_dim;
                let (lo, hi) = (bounds.lower()[i], bounds.upper()[i]);
                c[i] = lo + (hi - lo) * (cell as f64 + 0.5) / per_dim as f64;
            }
            c
        })
        .collect()
}

/// The test contexts with their optima.
#[derive(Clone, Debug, PartialEq)]
pub struct TestSet {
    pub contexts: Vec<Vec<f64>>,
    pub optima: Vec<Optimum>,
}

impl TestSet {
    /// Test contexts of a `per_dim` grid and their optima: read from the cache
    /// in `cache_dir` when it holds them for this environment and search,
    /// otherwise searched ([`search_optima`]) and stored there.
    pub fn prepare<E, F>(
        make_env: &F,
        per_dim: usize,
        search: &OptimumSearch,
        cache_dir: Option<&Path>,
    ) -> Result<TestSet, ExperimentError>
    where
        E: Environment,
        F: Fn() -> Result<E, BoxError> + Sync,
    {
        if per_dim == 0 {
            return Err(ExperimentError::Invalid(
                "the test grid needs at least one point per side".into(),
            ));
        }
        let env = make_env().map_err(ExperimentError::EnvironmentSetup)?;
        let contexts = test_contexts(env.context_bounds(), per_dim);
        let key = optimum::cache_key(&env.description(), env.param_bounds(), search, &contexts);
        let param_dim = env.param_bounds().dim();
        drop(env);
        let path = cache_dir.map(|dir| optimum::cache_path(dir, &key));
        if let Some(path) = &path
            && let Some(optima) = optimum::load_cache(path, &key, contexts.len(), param_dim)?
        {
            return Ok(TestSet { contexts, optima });
        }
        let optima = search_optima(make_env, &contexts, search)?;
        if let Some(path) = &path {
            optimum::store_cache(path, &key, &optima)?;
        }
        Ok(TestSet { contexts, optima })
    }
}

/// Where the dense search's best throw for a test context lands (its
/// [`Environment::outcome_point`]): the target and the landing point.
#[derive(Clone, Debug, PartialEq)]
pub struct OptimumLanding {
    pub target: Vec<f64>,
    pub point: Vec<f64>,
}

/// Throws each test context's optimum once and returns where the throws
/// land; empty for an environment without outcome points.
pub fn optimum_landings<E: Environment>(
    env: &mut E,
    tests: &TestSet,
) -> Result<Vec<OptimumLanding>, ExperimentError> {
    let mut landings = Vec::new();
    for (context, optimum) in tests.contexts.iter().zip(&tests.optima) {
        run_episode(env, context, &optimum.params)?;
        if let Some(point) = env.outcome_point() {
            landings.push(OptimumLanding {
                target: context.clone(),
                point,
            });
        }
    }
    Ok(landings)
}

/// Evaluates the learner's policy at every test context, once per readout
/// (in [`Readout::ALL`] order), and puts where each throw ended into
/// `landings` (cleared first; empty for an environment without outcome
/// points). Empty if the learner has no policy yet (`NoObservations`,
/// before the first trial). A test throw that fails is an error: its
/// regret has no value.
pub fn evaluate<E: Environment>(
    env: &mut E,
    learner: &mut dyn Learner,
    tests: &TestSet,
    method: Method,
    run: usize,
    episode: usize,
    landings: &mut Vec<LandingPoint>,
) -> Result<Vec<Evaluation>, ExperimentError> {
    landings.clear();
    // One pass over the test contexts with the policy read as `readout`;
    // None before the first trial.
    let mut evaluate_readout = |readout, landings: &mut Vec<LandingPoint>| {
        let mut params = vec![0.0; env.param_bounds().dim()];
        let (mut reward_sum, mut regret_sum, mut max_regret) = (0.0, 0.0, f64::NEG_INFINITY);
        for (context, optimum) in tests.contexts.iter().zip(&tests.optima) {
            match learner.policy(readout, context, &mut params) {
                Ok(()) => {}
                Err(aces::Error::NoObservations) if episode == 0 => return Ok(None),
                Err(source) => {
                    return Err(ExperimentError::Learner {
                        method,
                        run,
                        episode,
                        source,
                    });
                }
            }
            check_proposal(env, method, run, episode, context, &params)?;
            let reward = run_episode(env, context, &params)?;
            if let Some(point) = env.outcome_point() {
                landings.push(LandingPoint {
                    readout,
                    episode,
                    target: context.clone(),
                    point,
                });
            }
            let regret = optimum.reward - reward;
            reward_sum += reward;
            regret_sum += regret;
            max_regret = max_regret.max(regret);
        }
        let n = tests.contexts.len() as f64;
        Ok(Some(Evaluation {
            readout,
            episode,
            mean_reward: reward_sum / n,
            mean_regret: regret_sum / n,
            max_regret,
        }))
    };
    let mut evaluations = Vec::with_capacity(Readout::ALL.len());
    for readout in Readout::ALL {
        match evaluate_readout(readout, landings)? {
            Some(e) => evaluations.push(e),
            None => {
                landings.clear();
                return Ok(Vec::new());
            }
        }
    }
    Ok(evaluations)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn test_contexts_are_the_cell_centres_of_the_paper_grid() {
        let b = Bounds::new(vec![1.0, -1.0], vec![2.5, 1.0]).unwrap();
        let c = test_contexts(&b, 4);
        assert_eq!(c.len(), 16);
        let xs = [1.1875, 1.5625, 1.9375, 2.3125];
        let ys = [-0.75, -0.25, 0.25, 0.75];
        for (k, point) in c.iter().enumerate() {
            assert!((point[0] - xs[k / 4]).abs() < 1e-15, "{point:?}");
            assert!((point[1] - ys[k % 4]).abs() < 1e-15, "{point:?}");
        }
    }

    #[test]
    fn test_contexts_cover_every_dimension() {
        let b = Bounds::new(vec![0.0, 0.0, 0.0], vec![1.0, 2.0, 4.0]).unwrap();
        let c = test_contexts(&b, 2);
        assert_eq!(c.len(), 8);
        assert_eq!(c[0], vec![0.25, 0.5, 1.0]);
        assert_eq!(c[7], vec![0.75, 1.5, 3.0]);
    }
}
