//! The protocol (paper, section 4): for every method, R independent runs of
//! E episodes; in each episode the method proposes a trial (an active method
//! its context too, a passive one gets a context drawn by the environment),
//! the environment runs it and the method is told the reward; every
//! `eval_every` episodes the policy is evaluated offline.

use std::ops::Range;
use std::time::Instant;

use aces::random::Rng;
use indicatif::ProgressBar;
use rayon::prelude::*;

use super::environment::{Environment, Episode, check_proposal, run_trial};
use super::error::{BoxError, ExperimentError};
use super::evaluation::{TestSet, evaluate};
use super::learner::{Learner, LearnerFactory, LearnerSpec};
use super::method::Method;
use super::record::{RunRecord, Trial};

/// Runs, episodes, evaluation spacing, seed and test grid of an experiment.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Protocol {
    pub runs: usize,
    pub episodes: usize,
    pub eval_every: usize,
    pub seed: u64,
    /// Test contexts per side of the evaluation grid (4: 4 × 4 = 16).
    pub test_grid: usize,
}

impl Protocol {
    /// The README's quick default: 5 runs × 50 episodes.
    pub fn quick(seed: u64) -> Self {
        Self {
            runs: 5,
            episodes: 50,
            eval_every: 10,
            seed,
            test_grid: 4,
        }
    }

    /// The paper's protocol: 20 runs, evaluation every 10 episodes at 16 test
    /// contexts. The paper's source does not include the figure, so its
    /// horizon is not known; 100 episodes is our choice.
    pub fn full(seed: u64) -> Self {
        Self {
            runs: 20,
            episodes: 100,
            ..Self::quick(seed)
        }
    }

    pub fn validate(&self) -> Result<(), ExperimentError> {
        if self.runs == 0 || self.episodes == 0 || self.eval_every == 0 || self.test_grid == 0 {
            return Err(ExperimentError::Invalid(format!(
                "runs, episodes, evaluation spacing and test grid must be positive: {self:?}"
            )));
        }
        Ok(())
    }

    /// Episodes after which the policy is evaluated: 0 (if the learner has a
    /// policy then), every multiple of `eval_every`, and the last episode.
    pub fn is_evaluation_point(&self, episode: usize) -> bool {
        episode.is_multiple_of(self.eval_every) || episode == self.episodes
    }
}

/// The seed of run `run`: every method's learner in that run gets it, and the
/// contexts of passive methods are drawn from it, so all passive methods of a
/// run see the same context sequence.
pub fn run_seed(seed: u64, run: usize) -> u64 {
    Rng::new(seed, run as u64).next_u64()
}

/// The stream (of the run seed) that passive methods' contexts come from.
const CONTEXT_STREAM: u64 = 0;

/// Runs one method for one run in `env`, ticking `progress` once per episode.
pub fn run_one<E: Environment>(
    env: &mut E,
    learner: &mut dyn Learner,
    method: Method,
    run: usize,
    protocol: &Protocol,
    tests: &TestSet,
    progress: &ProgressBar,
) -> Result<RunRecord, ExperimentError> {
    let start = Instant::now();
    let mut contexts = Rng::new(run_seed(protocol.seed, run), CONTEXT_STREAM);
    let mut context = vec![0.0; env.context_bounds().dim()];
    let mut params = vec![0.0; env.param_bounds().dim()];
    let learner_error = |episode, source| ExperimentError::Learner {
        method,
        run,
        episode,
        source,
    };
    let mut evaluations = Vec::new();
    let (mut landings, mut current) = (Vec::new(), Vec::new());
    evaluations.extend(evaluate(
        env,
        learner,
        tests,
        method,
        run,
        0,
        &mut landings,
    )?);
    let mut trials = Vec::with_capacity(protocol.episodes);
    for episode in 1..=protocol.episodes {
        if method.is_active() {
            learner.select(&mut context, &mut params)
        } else {
            env.draw_context(&mut contexts, &mut context);
            learner.select_params(&context, &mut params)
        }
        .map_err(|e| learner_error(episode, e))?;
        check_proposal(env, method, run, episode, &context, &params)?;
        let reward = match run_trial(env, &context, &params)? {
            Episode::Reward(reward) => learner
                .tell(&context, &params, reward)
                .map(|()| Some(reward)),
            Episode::Failed(_) => learner.tell_failure(&context, &params).map(|()| None),
        }
        .map_err(|e| learner_error(episode, e))?;
        trials.push(Trial {
            episode,
            context: context.clone(),
            params: params.clone(),
            reward,
        });
        if protocol.is_evaluation_point(episode) {
            let made = evaluate(env, learner, tests, method, run, episode, &mut current)?;
            if !made.is_empty() {
                std::mem::swap(&mut landings, &mut current);
            }
            evaluations.extend(made);
        }
        progress.inc(1);
    }
    Ok(RunRecord {
        method,
        run,
        evaluations,
        trials,
        landings,
        seconds: start.elapsed().as_secs_f64(),
    })
}

/// The (method, run) tasks of `methods` × `runs`, by method then run.
pub fn tasks(methods: &[Method], runs: Range<usize>) -> Vec<(Method, usize)> {
    methods
        .iter()
        .flat_map(|&m| runs.clone().map(move |r| (m, r)))
        .collect()
}

/// Runs the (method, run) `tasks` in parallel on the current rayon pool,
/// one environment per worker job, the paper's last (costliest) methods
/// first, handing each finished run to `finished` at once (so a later
/// failure keeps it). Records come back in task order, whatever the thread
/// count.
pub fn run_experiment<E, F, L>(
    make_env: &F,
    learners: &L,
    tasks: &[(Method, usize)],
    protocol: &Protocol,
    tests: &TestSet,
    progress: &ProgressBar,
    finished: &(dyn Fn(&RunRecord) -> Result<(), ExperimentError> + Sync),
) -> Result<Vec<RunRecord>, ExperimentError>
where
    E: Environment,
    F: Fn() -> Result<E, BoxError> + Sync,
    L: LearnerFactory,
{
    protocol.validate()?;
    if let Some((method, run)) = tasks.iter().find(|t| t.1 >= protocol.runs) {
        return Err(ExperimentError::Invalid(format!(
            "{method} run {run} is not one of the {} runs",
            protocol.runs
        )));
    }
    // Costliest methods first (ACES_20 takes most of the time), so that no
    // long run is left to one thread at the end; results go back in order.
    let mut order: Vec<usize> = (0..tasks.len()).collect();
    order.sort_by_key(|&i| (std::cmp::Reverse(tasks[i].0), tasks[i].1));
    let mut records = order
        .par_iter()
        .map_init(make_env, |env, &i| {
            let (method, run) = tasks[i];
            let env = env
                .as_mut()
                .map_err(|e| ExperimentError::EnvironmentSetup(e.to_string().into()))?;
            let context_bounds = env.context_bounds().clone();
            let param_bounds = env.param_bounds().clone();
            let spec = LearnerSpec {
                method,
                run,
                seed: run_seed(protocol.seed, run),
                context_bounds: &context_bounds,
                param_bounds: &param_bounds,
                episodes: protocol.episodes,
            };
            let record = learners
                .with_learner(&spec, &mut |learner| {
                    run_one(env, learner, method, run, protocol, tests, progress)
                })
                .map_err(|e| ExperimentError::Run {
                    method,
                    run,
                    source: Box::new(e),
                })?;
            finished(&record)?;
            Ok((i, record))
        })
        .collect::<Result<Vec<_>, ExperimentError>>()?;
    records.sort_by_key(|(i, _)| *i);
    Ok(records.into_iter().map(|(_, r)| r).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn evaluation_points_are_multiples_of_the_spacing_and_the_last_episode() {
        let p = Protocol {
            episodes: 25,
            ..Protocol::quick(0)
        };
        let points: Vec<usize> = (0..=25).filter(|&e| p.is_evaluation_point(e)).collect();
        assert_eq!(points, [0, 10, 20, 25]);
    }

    #[test]
    fn run_seeds_differ_between_runs_and_base_seeds() {
        assert_ne!(run_seed(0, 0), run_seed(0, 1));
        assert_ne!(run_seed(0, 0), run_seed(1, 0));
        assert_eq!(run_seed(5, 3), run_seed(5, 3));
    }

    #[test]
    fn degenerate_protocols_are_refused() {
        for zero in [
            (|p: &mut Protocol| p.runs = 0) as fn(&mut Protocol),
            |p| p.episodes = 0,
            |p| p.eval_every = 0,
            |p| p.test_grid = 0,
        ] {
            let mut p = Protocol::quick(0);
            zero(&mut p);
            assert!(p.validate().is_err(), "{p:?}");
        }
        assert!(Protocol::full(0).validate().is_ok());
    }
}
