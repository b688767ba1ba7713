//! The methods as `aces::Optimizer` configurations: one optimiser per run,
//! its storage one `Vec<f64>` sized by `Optimizer::required_len`.

use aces::{Config, Hyperprior, Optimizer, PolicyKind, SamplePrecision, Strategy};

use super::error::ExperimentError;
use super::learner::{Learner, LearnerFactory, LearnerSpec};
use super::method::{Method, Readout};
use super::record::RunRecord;

/// The paper's settings for a method (Metzen 2015, §III–IV;
/// docs/algorithm.md §1.5 and §8.4): BO-CPS-UCB is GP-UCB with κ = 5 over
/// θ, BO-CPS-ES entropy search over θ, ACES_1 and ACES_20 ACES with
/// N_nn = 1 and 20, ACES_local the engine's AcesLocal (its default
/// representer count); Random draws θ uniformly. Capacity is the run's
/// episode count, the seed the run's seed.
pub fn engine_config(spec: &LearnerSpec<'_>) -> Result<Config, aces::Error> {
    let strategy = match spec.method {
        Method::Random => Strategy::Random,
        Method::BoCpsUcb => Strategy::Ucb,
        Method::BoCpsEs => Strategy::EntropySearch,
        Method::Aces1 | Method::Aces20 => Strategy::Aces,
        Method::AcesLocal => Strategy::AcesLocal,
    };
    let mut config = Config::paper(
        spec.context_bounds.lower(),
        spec.context_bounds.upper(),
        spec.param_bounds.lower(),
        spec.param_bounds.upper(),
        strategy,
    )?;
    config.capacity = spec.episodes;
    config.seed = spec.seed;
    config.n_neighbours = if spec.method == Method::Aces1 { 1 } else { 20 };
    config.validate()?;
    Ok(config)
}

/// The engine's policy kind behind a readout.
pub fn policy_kind(readout: Readout) -> PolicyKind {
    match readout {
        Readout::Creps => PolicyKind::Creps,
        Readout::Model => PolicyKind::Model,
        Readout::CrepsModel => PolicyKind::CrepsModel,
    }
}

/// A run's optimiser.
pub struct EngineLearner<'a>(pub Optimizer<'a>);

impl Learner for EngineLearner<'_> {
    fn select(&mut self, context: &mut [f64], params: &mut [f64]) -> Result<(), aces::Error> {
        self.0.select(context, params)
    }
    fn select_params(&mut self, context: &[f64], params: &mut [f64]) -> Result<(), aces::Error> {
        self.0.select_params(context, params)
    }
    fn tell(&mut self, context: &[f64], params: &[f64], reward: f64) -> Result<(), aces::Error> {
        self.0.tell(context, params, reward)
    }
    fn tell_failure(&mut self, context: &[f64], params: &[f64]) -> Result<(), aces::Error> {
        self.0.tell_failure(context, params)
    }
    fn policy(
        &mut self,
        readout: Readout,
        context: &[f64],
        params: &mut [f64],
    ) -> Result<(), aces::Error> {
        self.0.policy_of(policy_kind(readout), context, params)
    }
}

/// Builds an [`EngineLearner`] per run from [`engine_config`], changed by
/// `adjust` (the identity for the paper's settings), then given
/// `inner_restarts`, `inner_evaluations`, `hyperprior`, `sample_precision`,
/// `fit_restarts`, `n_samples` and `n_trial_points` where set.
#[derive(Clone, Copy, Debug)]
pub struct EngineLearners {
    pub adjust: fn(&mut Config),
    /// CMA-ES restarts of the inner search; `None` keeps the
    /// configuration's.
    pub inner_restarts: Option<usize>,
    /// Evaluations per inner run; `None` keeps the configuration's.
    pub inner_evaluations: Option<usize>,
    /// The hyperparameter fit's prior; `None` keeps the configuration's.
    pub hyperprior: Option<Hyperprior>,
    /// The arithmetic of entropy search's samples; `None` keeps the
    /// configuration's.
    pub sample_precision: Option<SamplePrecision>,
    /// Random L-BFGS restarts of the hyperparameter fit; `None` keeps the
    /// configuration's.
    pub fit_restarts: Option<usize>,
    /// Monte Carlo samples of entropy search; `None` keeps the
    /// configuration's.
    pub n_samples: Option<usize>,
    /// Trial points per context of entropy search; `None` keeps the
    /// configuration's.
    pub n_trial_points: Option<usize>,
}

impl EngineLearners {
    /// The paper's settings, unchanged.
    pub const PAPER: EngineLearners = EngineLearners {
        adjust: |_| {},
        inner_restarts: None,
        inner_evaluations: None,
        hyperprior: None,
        sample_precision: None,
        fit_restarts: None,
        n_samples: None,
        n_trial_points: None,
    };

    /// The configuration of `spec`'s run.
    pub fn config(&self, spec: &LearnerSpec<'_>) -> Result<Config, aces::Error> {
        let mut config = engine_config(spec)?;
        (self.adjust)(&mut config);
        override_with(&mut config.inner_restarts, self.inner_restarts);
        override_with(&mut config.inner_evaluations, self.inner_evaluations);
        override_with(&mut config.hyperprior, self.hyperprior);
        override_with(&mut config.sample_precision, self.sample_precision);
        override_with(&mut config.fit_restarts, self.fit_restarts);
        override_with(&mut config.n_samples, self.n_samples);
        override_with(&mut config.n_trial_points, self.n_trial_points);
        config.validate()?;
        Ok(config)
    }
}

/// `setting` replaced by `value` where one is given.
fn override_with<T>(setting: &mut T, value: Option<T>) {
    if let Some(v) = value {
        *setting = v;
    }
}

impl LearnerFactory for EngineLearners {
    fn description(&self) -> String {
        let restarts = self
            .inner_restarts
            .map_or("as configured".to_string(), |r| r.to_string());
        let prior = match self.hyperprior {
            None => "as configured",
            Some(Hyperprior::Flat) => "flat (maximum likelihood)",
            Some(Hyperprior::LogNormal) => "log-normal (MAP)",
        };
        // Named only when set, so that earlier results keep their protocol.
        let evaluations = self
            .inner_evaluations
            .map_or(String::new(), |e| format!(" of {e} evaluations"));
        let precision = match self.sample_precision {
            None => "",
            Some(SamplePrecision::F64) => "; sample precision f64",
            Some(SamplePrecision::F32) => "; sample precision f32",
        };
        let named = |name: &str, value: Option<usize>| {
            value.map_or(String::new(), |v| format!("; {name} {v}"))
        };
        let fit = named("fit_restarts", self.fit_restarts);
        let samples = named("samples", self.n_samples);
        let points = named("trial_points", self.n_trial_points);
        format!(
            "aces engine, paper settings; inner_restarts {restarts}{evaluations}; hyperprior {prior}{precision}{fit}{samples}{points}"
        )
    }

    fn with_learner(
        &self,
        spec: &LearnerSpec<'_>,
        run: &mut dyn FnMut(&mut dyn Learner) -> Result<RunRecord, ExperimentError>,
    ) -> Result<RunRecord, ExperimentError> {
        let setup = |source| ExperimentError::Learner {
            method: spec.method,
            run: spec.run,
            episode: 0,
            source,
        };
        let config = self.config(spec).map_err(setup)?;
        let mut buffer = vec![0.0; Optimizer::required_len(&config).map_err(setup)?];
        let optimizer = Optimizer::new(&config, &mut buffer).map_err(setup)?;
        run(&mut EngineLearner(optimizer))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiment::environment::Bounds;
    use aces::Error;

    fn unit_interval() -> Bounds {
        Bounds::new(vec![0.0], vec![1.0]).unwrap()
    }

    fn spec<'a>(method: Method, ctx: &'a Bounds, par: &'a Bounds) -> LearnerSpec<'a> {
        LearnerSpec {
            method,
            run: 3,
            seed: 77,
            context_bounds: ctx,
            param_bounds: par,
            episodes: 40,
        }
    }

    #[test]
    fn each_method_maps_to_its_strategy_neighbours_seed_and_capacity() {
        let ctx = Bounds::new(vec![1.0, -1.0], vec![2.5, 1.0]).unwrap();
        let par = Bounds::new(vec![0.4, -1.5], vec![2.0, 1.5]).unwrap();
        let expect = [
            (Method::Random, Strategy::Random, 20),
            (Method::BoCpsUcb, Strategy::Ucb, 20),
            (Method::BoCpsEs, Strategy::EntropySearch, 20),
            (Method::Aces1, Strategy::Aces, 1),
            (Method::Aces20, Strategy::Aces, 20),
            (Method::AcesLocal, Strategy::AcesLocal, 20),
        ];
        for (method, strategy, neighbours) in expect {
            let c = engine_config(&spec(method, &ctx, &par)).unwrap();
            assert_eq!(c.strategy, strategy, "{method}");
            assert_eq!(c.n_neighbours, neighbours, "{method}");
            assert_eq!((c.seed, c.capacity), (77, 40));
            assert_eq!(c.context_lower[..2], [1.0, -1.0]);
            assert_eq!(c.param_upper[..2], [2.0, 1.5]);
            // The rest is the paper's (Metzen 2015, §III–IV) and, for the
            // 5 initial random trials, the reference code's
            // (docs/algorithm.md §1.5).
            assert_eq!(
                (c.n_contexts, c.n_representers, c.n_samples),
                (100, 20, 1000)
            );
            assert_eq!((c.kappa, c.initial_random), (5.0, 5));
        }
    }

    /// The run and the engine's error of a learner `learners` refuses to
    /// build for `method` on `context_dim` unit context inputs and one
    /// parameter, before the run starts.
    fn refusal(learners: &EngineLearners, method: Method, context_dim: usize) -> (usize, Error) {
        let ctx = Bounds::new(vec![0.0; context_dim], vec![1.0; context_dim]).unwrap();
        let par = unit_interval();
        let err = learners
            .with_learner(&spec(method, &ctx, &par), &mut |_| unreachable!())
            .unwrap_err();
        match err {
            ExperimentError::Learner { run, source, .. } => (run, source),
            other => panic!("not a learner error: {other}"),
        }
    }

    #[test]
    fn the_sample_precision_is_set_and_described_only_when_given() {
        let (ctx, par) = (unit_interval(), unit_interval());
        let spec = spec(Method::BoCpsEs, &ctx, &par);
        let paper = EngineLearners::PAPER;
        assert_eq!(
            paper.config(&spec).unwrap().sample_precision,
            SamplePrecision::F64
        );
        // Unset, the description is the one earlier results recorded.
        assert_eq!(
            paper.description(),
            "aces engine, paper settings; inner_restarts as configured; hyperprior as configured"
        );
        let f32 = EngineLearners {
            sample_precision: Some(SamplePrecision::F32),
            ..paper
        };
        assert_eq!(
            f32.config(&spec).unwrap().sample_precision,
            SamplePrecision::F32
        );
        assert!(f32.description().ends_with("; sample precision f32"));
    }

    #[test]
    fn the_fit_restarts_are_set_and_described_only_when_given() {
        let (ctx, par) = (unit_interval(), unit_interval());
        let spec = spec(Method::BoCpsUcb, &ctx, &par);
        let paper = EngineLearners::PAPER;
        assert_eq!(paper.config(&spec).unwrap().fit_restarts, 1);
        assert!(!paper.description().contains("fit_restarts"));
        let none = EngineLearners {
            fit_restarts: Some(0),
            ..paper
        };
        assert_eq!(none.config(&spec).unwrap().fit_restarts, 0);
        assert!(none.description().ends_with("; fit_restarts 0"));
        let too_many = EngineLearners {
            fit_restarts: Some(aces::MAX_FIT_RESTARTS + 1),
            ..paper
        };
        assert_eq!(
            too_many.config(&spec).unwrap_err(),
            Error::InvalidConfig("fit_restarts")
        );
    }

    #[test]
    fn the_sample_and_trial_point_counts_are_set_and_described_only_when_given() {
        let (ctx, par) = (unit_interval(), unit_interval());
        let spec = spec(Method::Aces20, &ctx, &par);
        let paper = EngineLearners::PAPER;
        let config = paper.config(&spec).unwrap();
        assert_eq!((config.n_samples, config.n_trial_points), (1000, 500));
        assert!(!paper.description().contains("samples"));
        assert!(!paper.description().contains("trial_points"));
        let lean = EngineLearners {
            n_samples: Some(250),
            n_trial_points: Some(125),
            ..paper
        };
        let config = lean.config(&spec).unwrap();
        assert_eq!((config.n_samples, config.n_trial_points), (250, 125));
        assert!(
            lean.description()
                .ends_with("; samples 250; trial_points 125")
        );
        let none = EngineLearners {
            n_samples: Some(0),
            ..paper
        };
        assert_eq!(
            none.config(&spec).unwrap_err(),
            Error::InvalidConfig("n_samples")
        );
    }

    #[test]
    fn an_invalid_adjustment_is_refused_before_the_run() {
        let bad = EngineLearners {
            adjust: |c| c.n_samples = 0,
            ..EngineLearners::PAPER
        };
        let (_, source) = refusal(&bad, Method::Aces1, 1);
        assert_eq!(source, Error::InvalidConfig("n_samples"));
    }

    #[test]
    fn too_many_dimensions_are_a_learner_error_naming_the_run() {
        let (run, source) = refusal(&EngineLearners::PAPER, Method::Aces20, 5);
        assert_eq!(run, 3);
        assert!(matches!(source, Error::InvalidConfig(_)), "{source}");
    }
}
