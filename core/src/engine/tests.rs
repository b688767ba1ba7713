use super::config::MAX_CONTEXTS;
use super::state::State;
use super::*;
use crate::policy::PolicyKind;
use std::boxed::Box;
use std::vec;
use std::vec::Vec;

/// A small, fast configuration over s ∈ [0, 1] × [−1, 1], θ ∈ [0, 2] × [0, 1].
pub(super) fn small(strategy: Strategy) -> Config {
    let mut c = Config::paper(
        &[0.0, -1.0],
        &[1.0, 1.0],
        &[0.0, 0.0],
        &[2.0, 1.0],
        strategy,
    )
    .unwrap();
    c.capacity = 20;
    c.n_contexts = 6;
    c.n_representers = 5;
    c.n_trial_points = 40;
    c.n_samples = 100;
    c.n_outcomes = 4;
    c.n_neighbours = 3;
    c.inner_evaluations = 30;
    c.initial_random = 3;
    c.seed = 17;
    c
}

/// [`small`] with room for `capacity` trials.
pub(super) fn small_holding(strategy: Strategy, capacity: usize) -> Config {
    Config {
        capacity,
        ..small(strategy)
    }
}

/// [`small`] whose hyperparameters are never refitted.
fn small_fixed(strategy: Strategy) -> Config {
    Config {
        refit: Refit::Fixed,
        ..small(strategy)
    }
}

/// Every strategy.
pub(crate) const STRATEGIES: [Strategy; 5] = [
    Strategy::Random,
    Strategy::Ucb,
    Strategy::EntropySearch,
    Strategy::Aces,
    Strategy::AcesLocal,
];

pub(super) fn reward(s: &[f64], th: &[f64]) -> f64 {
    -(th[0] - 0.5 - s[0]).powi(2) - (th[1] - 0.5 - 0.3 * s[1]).powi(2) + 0.5 * s[1]
}

/// Runs `trials` select/tell rounds and returns the selections' bits.
pub(super) fn run(opt: &mut Optimizer<'_>, trials: usize) -> Vec<u64> {
    let (ds, dp) = (opt.config.context_dim, opt.config.param_dim);
    let mut bits = Vec::new();
    for _ in 0..trials {
        let mut s = vec![0.0; ds];
        let mut th = vec![0.0; dp];
        opt.select(&mut s, &mut th).unwrap();
        bits.extend(s.iter().chain(&th).map(|v| v.to_bits()));
        opt.tell(&s, &th, reward(&s, &th)).unwrap();
    }
    bits
}

pub(super) fn with_optimizer<R>(config: &Config, f: impl FnOnce(&mut Optimizer<'_>) -> R) -> R {
    let mut buf = vec![0.0; Optimizer::required_len(config).unwrap()];
    let mut opt = Optimizer::new(config, &mut buf).unwrap();
    f(&mut opt)
}

#[test]
fn the_recommended_settings_are_the_papers_with_the_model_policy_restarts_and_prior() {
    let b = ([1.0, -1.0], [2.5, 1.0], [0.4, -1.5], [2.0, 1.5]);
    for strategy in [Strategy::Random, Strategy::Ucb, Strategy::Aces] {
        let paper = Config::paper(&b.0, &b.1, &b.2, &b.3, strategy).unwrap();
        let recommended = Config::recommended(&b.0, &b.1, &b.2, &b.3, strategy).unwrap();
        assert_eq!(
            recommended,
            Config {
                policy: PolicyKind::Model,
                inner_restarts: RECOMMENDED_INNER_RESTARTS,
                inner_evaluations: RECOMMENDED_INNER_EVALUATIONS,
                hyperprior: Hyperprior::LogNormal,
                ..paper
            }
        );
    }
    assert_eq!(
        Config::recommended(&[0.0], &[0.0], &[0.0], &[1.0], Strategy::Aces),
        Err(Error::InvalidConfig("context_upper"))
    );
}

/// An edit of a configuration that needs nothing but the configuration.
type Edit = fn(&mut Config);

/// One invalid edit of `small(Aces)` per rule, with the field validation
/// must name.
const INVALID_FIELDS: [(&str, Edit); 30] = [
    ("context_dim", |c| c.context_dim = 0),
    ("context_dim", |c| c.context_dim = 5),
    ("param_dim", |c| c.param_dim = 0),
    ("param_dim", |c| c.param_dim = 9),
    ("context_lower", |c| c.context_lower[0] = f64::NAN),
    ("context_upper", |c| c.context_upper[1] = f64::INFINITY),
    ("param_lower", |c| c.param_lower[0] = f64::NAN),
    ("param_upper", |c| c.param_upper[1] = c.param_lower[1]),
    ("capacity", |c| c.capacity = 0),
    ("n_contexts", |c| c.n_contexts = 0),
    ("n_trial_points", |c| c.n_trial_points = 0),
    ("n_representers", |c| c.n_representers = 0),
    ("n_representers", |c| c.n_representers = 41),
    ("n_samples", |c| c.n_samples = 0),
    ("n_outcomes", |c| c.n_outcomes = 0),
    ("n_neighbours", |c| c.n_neighbours = 0),
    ("n_neighbours", |c| c.n_neighbours = 7),
    ("kappa", |c| (c.kappa, c.strategy) = (-1.0, Strategy::Ucb)),
    ("kappa", |c| {
        (c.kappa, c.strategy) = (f64::NAN, Strategy::Ucb)
    }),
    ("inner_evaluations", |c| c.inner_evaluations = 0),
    ("refit", |c| c.refit = Refit::Every(0)),
    ("inner_restarts", |c| {
        c.inner_restarts = MAX_INNER_RESTARTS + 1
    }),
    ("fit_restarts", |c| c.fit_restarts = MAX_FIT_RESTARTS + 1),
    ("fit_restarts", |c| {
        (c.fit_restarts, c.strategy) = (usize::MAX, Strategy::Random);
    }),
    ("hyperparameters", |c| c.hyperparameters = Some(noiseless())),
    ("n_local_representers", |c| {
        (c.n_local_representers, c.strategy) = (0, Strategy::AcesLocal);
    }),
    ("n_local_representers", |c| {
        (c.n_local_representers, c.strategy) = (41, Strategy::AcesLocal);
    }),
    ("n_local_representers", |c| {
        (c.n_local_representers, c.n_trial_points) = (65, 100);
        c.strategy = Strategy::AcesLocal;
    }),
    // No trial points is their own fault, not the representers'.
    ("n_trial_points", |c| {
        (c.n_trial_points, c.strategy) = (0, Strategy::AcesLocal);
    }),
    ("threads", |c| c.threads = 0),
];

/// Hyperparameters with σ_n² = 0, which the GP's rule refuses.
fn noiseless() -> Hyperparameters {
    Hyperparameters {
        length_scales: [1.0; MAX_DIM],
        signal_variance: 1.0,
        noise_variance: 0.0,
    }
}

#[test]
fn every_invalid_config_field_is_named() {
    let ok = small(Strategy::Aces);
    assert_eq!(ok.validate(), Ok(()));
    for (field, edit) in INVALID_FIELDS {
        let mut config = ok;
        edit(&mut config);
        assert_eq!(
            config.validate(),
            Err(Error::InvalidConfig(field)),
            "{field}"
        );
        assert_eq!(
            Optimizer::required_len(&config),
            Err(Error::InvalidConfig(field))
        );
    }
}

#[test]
fn the_papers_settings_refuse_an_empty_box_and_a_buffer_one_short_is_refused() {
    assert!(Config::paper(&[], &[], &[0.0], &[1.0], Strategy::Ucb).is_err());
    let ok = small(Strategy::Aces);
    let mut short = vec![0.0; Optimizer::required_len(&ok).unwrap() - 1];
    assert!(matches!(
        Optimizer::new(&ok, &mut short),
        Err(Error::BufferTooSmall { .. })
    ));
}

#[test]
fn the_papers_settings_name_the_dimension_of_a_box_that_is_empty_too_large_or_uneven() {
    let paper = |cl: &[f64], cu: &[f64], pl: &[f64], pu: &[f64]| {
        Config::paper(cl, cu, pl, pu, Strategy::Aces).map(|c| (c.context_dim, c.param_dim))
    };
    let (c4, p8) = ([0.0; MAX_CONTEXT_DIM], [0.0; MAX_PARAM_DIM]);
    let (c4u, p8u) = ([1.0; MAX_CONTEXT_DIM], [1.0; MAX_PARAM_DIM]);
    assert_eq!(
        paper(&c4, &c4u, &p8, &p8u),
        Ok((MAX_CONTEXT_DIM, MAX_PARAM_DIM))
    );
    let context = Err(Error::InvalidConfig("context_dim"));
    let params = Err(Error::InvalidConfig("param_dim"));
    let (c5, p9) = ([0.0; MAX_CONTEXT_DIM + 1], [0.0; MAX_PARAM_DIM + 1]);
    let (c5u, p9u) = ([1.0; MAX_CONTEXT_DIM + 1], [1.0; MAX_PARAM_DIM + 1]);
    assert_eq!(paper(&[], &[], &[0.0], &[1.0]), context);
    assert_eq!(paper(&c5, &c5u, &[0.0], &[1.0]), context);
    assert_eq!(paper(&[0.0, 0.0], &[1.0], &[0.0], &[1.0]), context);
    assert_eq!(paper(&[0.0], &[1.0, 1.0], &[0.0], &[1.0]), context);
    assert_eq!(paper(&[0.0], &[1.0], &[], &[]), params);
    assert_eq!(paper(&[0.0], &[1.0], &p9, &p9u), params);
    assert_eq!(paper(&[0.0], &[1.0], &[0.0, 0.0], &[1.0]), params);
    assert_eq!(paper(&[0.0], &[1.0], &[0.0], &[1.0, 1.0]), params);
}

#[test]
fn at_their_limits_the_restarts_and_contexts_keep_to_their_own_streams() {
    // Inner run r draws from stream(t, INNER) + r, context c's
    // preparation from stream(t, ACQUISITION) + 1 + c (engine::select,
    // acquisition::aces): the last of each stays below the next purpose.
    let t = 7;
    let last_run = stream(t, INNER) + MAX_INNER_RESTARTS as u64;
    assert!(last_run < stream(t, INNER + 1));
    let last_context = stream(t, ACQUISITION) + 1 + (MAX_CONTEXTS as u64 - 1);
    assert!(last_context < stream(t, INNER));
    // And the limits are what validation lets through: N_s up to
    // 2²⁴ − 2, as the C header promises.
    let ok = small(Strategy::Aces);
    let at_limit = Config {
        inner_restarts: MAX_INNER_RESTARTS,
        n_contexts: (1 << 24) - 2,
        ..ok
    };
    assert_eq!(at_limit.validate(), Ok(()));
    let beyond = Config {
        n_contexts: MAX_CONTEXTS + 1,
        ..ok
    };
    assert_eq!(beyond.validate(), Err(Error::InvalidConfig("n_contexts")));
}

#[test]
fn fields_a_strategy_does_not_read_are_ignored_with_the_same_size_and_selections() {
    // Each strategy's unread fields set to values validation would refuse
    // for a strategy that reads them.
    let unread = |c: Config| -> Config {
        let mut u = c;
        if c.strategy != Strategy::Aces {
            u.n_contexts = 0;
            u.n_neighbours = 0;
        }
        if !matches!(c.strategy, Strategy::EntropySearch | Strategy::Aces) {
            u.n_representers = 0;
        }
        if matches!(c.strategy, Strategy::Random | Strategy::Ucb) {
            u.n_trial_points = 0;
            u.n_samples = 0;
            u.n_outcomes = 0;
            u.inner_restarts = MAX_INNER_RESTARTS + 1;
        }
        if c.strategy != Strategy::AcesLocal {
            u.n_local_representers = 0;
        }
        if c.strategy != Strategy::Ucb {
            u.kappa = f64::NAN;
        }
        u
    };
    for strategy in STRATEGIES {
        let c = small(strategy);
        let u = unread(c);
        assert_ne!(u, c, "{strategy:?}");
        assert_eq!(u.validate(), Ok(()), "{strategy:?}");
        assert_eq!(
            Optimizer::required_len(&u),
            Optimizer::required_len(&c),
            "{strategy:?}"
        );
        assert_eq!(
            with_optimizer(&u, |o| run(o, 7)),
            with_optimizer(&c, |o| run(o, 7)),
            "{strategy:?}"
        );
    }
    // A field the strategy reads is still checked.
    let ucb = Config {
        kappa: f64::NAN,
        ..small(Strategy::Ucb)
    };
    assert_eq!(ucb.validate(), Err(Error::InvalidConfig("kappa")));
    let es = Config {
        n_samples: 0,
        ..small(Strategy::EntropySearch)
    };
    assert_eq!(es.validate(), Err(Error::InvalidConfig("n_samples")));
}

#[test]
fn same_seed_gives_bit_identical_selections_and_seeds_differ() {
    for strategy in STRATEGIES {
        let c = small(strategy);
        let a = with_optimizer(&c, |o| run(o, 7));
        let b = with_optimizer(&c, |o| run(o, 7));
        assert_eq!(a, b, "{strategy:?}");
        let other = with_optimizer(&Config { seed: 18, ..c }, |o| run(o, 7));
        assert_ne!(a, other, "{strategy:?}");
    }
}

/// The observations of `trials` rounds of `config` without restarts.
fn observations(config: &Config, trials: usize) -> Vec<(Vec<f64>, Vec<f64>, f64)> {
    let base = Config {
        inner_restarts: 0,
        ..*config
    };
    let bits = with_optimizer(&base, |o| run(o, trials));
    let (ds, dp) = (config.context_dim, config.param_dim);
    bits.chunks(ds + dp)
        .map(|x| {
            let v: Vec<f64> = x.iter().map(|b| f64::from_bits(*b)).collect();
            let (s, th) = v.split_at(ds);
            (s.to_vec(), th.to_vec(), reward(s, th))
        })
        .collect()
}

/// The scored selection of a fresh optimiser of `config` told `rows`; the
/// value is checked against the prepared acquisition at the chosen point.
fn scored(config: &Config, rows: &[(Vec<f64>, Vec<f64>, f64)]) -> (Vec<f64>, Vec<f64>, f64) {
    with_optimizer(config, |o| {
        for (s, th, r) in rows {
            o.tell(s, th, *r).unwrap();
        }
        let mut s = vec![0.0; config.context_dim];
        let mut th = vec![0.0; config.param_dim];
        let value = o.select_scored(&mut s, &mut th).unwrap().unwrap();
        let x: Vec<f64> = s.iter().chain(&th).copied().collect();
        let a = o.acquisition.as_mut().unwrap();
        let at_point = match config.strategy {
            Strategy::EntropySearch => a.entropy_search(&o.gp, 0, &x),
            _ => a.value(&o.gp, &x),
        };
        assert_eq!(at_point.unwrap().to_bits(), value.to_bits());
        (s, th, value)
    })
}

#[test]
fn more_inner_restarts_never_reach_a_lower_acquisition_value() {
    let mut improved = 0;
    for strategy in [Strategy::EntropySearch, Strategy::Aces] {
        for (seed, trials) in [(17, 6), (18, 9), (19, 12)] {
            let c = Config {
                seed,
                inner_evaluations: 20,
                ..small(strategy)
            };
            let rows = observations(&c, trials);
            let (_, _, base) = scored(&c, &rows);
            let mut last = base;
            for restarts in [1, 3, 6] {
                let (s, th, value) = scored(
                    &Config {
                        inner_restarts: restarts,
                        ..c
                    },
                    &rows,
                );
                assert!(value >= last, "{strategy:?} {seed}: {restarts} restarts");
                improved += usize::from(value > last);
                last = value;
                // The value is the acquisition's at the returned point.
                assert!(s.iter().chain(&th).all(|v| v.is_finite()));
            }
        }
    }
    // Restarts that never find anything better would be wasted work.
    assert!(improved > 0);
}

/// The log marginal likelihood after the refit of the selection that
/// follows `rows`, by a fresh optimiser of `config`.
fn fitted_likelihood(config: &Config, rows: &[(Vec<f64>, Vec<f64>, f64)]) -> f64 {
    with_optimizer(config, |o| {
        for (s, th, r) in rows {
            o.tell(s, th, *r).unwrap();
        }
        let mut s = vec![0.0; config.context_dim];
        let mut th = vec![0.0; config.param_dim];
        o.select(&mut s, &mut th).unwrap();
        assert_eq!(o.counters.fitted_trials, rows.len(), "refitted");
        assert_eq!(o.gp.config().fit.restarts, config.fit_restarts);
        o.gp.log_marginal_likelihood()
    })
}

#[test]
fn more_fit_restarts_never_reach_a_lower_likelihood() {
    // The fit's starts are drawn one after another from one stream, so
    // the starts of fewer restarts are among those of more.
    let mut improved = 0;
    for (seed, trials) in [(17, 6), (18, 9), (19, 12), (20, 15)] {
        let c = Config {
            seed,
            fit_restarts: 0,
            ..small(Strategy::Ucb)
        };
        let rows = observations(&c, trials);
        let mut last = fitted_likelihood(&c, &rows);
        for restarts in [1, 2, 4, 8] {
            let more = Config {
                fit_restarts: restarts,
                ..c
            };
            let value = fitted_likelihood(&more, &rows);
            assert!(value >= last, "{seed}: {restarts} restarts");
            improved += usize::from(value > last);
            last = value;
        }
    }
    assert!(improved > 0, "no restart found a better fit");
}

#[test]
fn fit_restarts_are_deterministic_by_seed_and_change_the_run() {
    let c = Config {
        fit_restarts: 0,
        ..small(Strategy::Ucb)
    };
    let a = with_optimizer(&c, |o| run(o, 8));
    assert_eq!(a, with_optimizer(&c, |o| run(o, 8)));
    let default = with_optimizer(&small(Strategy::Ucb), |o| run(o, 8));
    let three = Config {
        fit_restarts: 3,
        ..c
    };
    let b = with_optimizer(&three, |o| run(o, 8));
    assert_eq!(b, with_optimizer(&three, |o| run(o, 8)));
    assert!(a != default || b != default, "the count reaches the fit");
}

#[test]
fn inner_restarts_are_deterministic_by_seed() {
    for strategy in [Strategy::EntropySearch, Strategy::Aces] {
        let c = Config {
            inner_restarts: 3,
            ..small(strategy)
        };
        let a = with_optimizer(&c, |o| run(o, 6));
        assert_eq!(a, with_optimizer(&c, |o| run(o, 6)), "{strategy:?}");
        let other = with_optimizer(&Config { seed: 18, ..c }, |o| run(o, 6));
        assert_ne!(a, other, "{strategy:?}");
        // The restarts change the search: the selections differ from a
        // single run's.
        let single = with_optimizer(
            &Config {
                inner_restarts: 0,
                ..c
            },
            |o| run(o, 6),
        );
        assert_ne!(a, single, "{strategy:?}");
    }
}

#[test]
fn selections_stay_in_the_boxes_and_only_aces_leaves_the_context_uniform_draw() {
    for strategy in STRATEGIES {
        let c = small(strategy);
        with_optimizer(&c, |o| {
            let bits = run(o, 6);
            for x in bits.chunks(4) {
                let v: Vec<f64> = x.iter().map(|b| f64::from_bits(*b)).collect();
                assert!((0.0..=1.0).contains(&v[0]) && (-1.0..=1.0).contains(&v[1]));
                assert!((0.0..=2.0).contains(&v[2]) && (0.0..=1.0).contains(&v[3]));
            }
            assert_eq!(o.trial_count(), 6);
        });
    }
    // Passive strategies draw the context from the same stream as Random's.
    let context_of = |strategy| {
        with_optimizer(&small(strategy), |o| {
            let bits = run(o, 5);
            bits[16..18].to_vec()
        })
    };
    assert_eq!(context_of(Strategy::Ucb), context_of(Strategy::Random));
    assert_eq!(
        context_of(Strategy::EntropySearch),
        context_of(Strategy::Random)
    );
    assert_ne!(context_of(Strategy::Aces), context_of(Strategy::Random));
    assert_ne!(
        context_of(Strategy::AcesLocal),
        context_of(Strategy::Random)
    );
}

#[test]
fn aces_local_sizes_its_own_representers_and_trial_points() {
    let c = Config {
        n_trial_points: 500,
        ..small(Strategy::AcesLocal)
    };
    assert_eq!((c.n_local_representers, c.local_trial_points()), (10, 250));
    let a = aces_config(&c).unwrap();
    assert_eq!(
        (a.n_contexts, a.n_representers, a.n_trial_points),
        (1, 10, 250)
    );
    // At most the configured trial points.
    let few = Config {
        n_trial_points: 40,
        ..c
    };
    assert_eq!(few.local_trial_points(), 40);
    // The other strategies ignore it: any valid value sizes nothing.
    for strategy in [Strategy::Ucb, Strategy::EntropySearch, Strategy::Aces] {
        let one = Config { strategy, ..c };
        let two = Config {
            n_local_representers: 3,
            ..one
        };
        assert_eq!(
            Optimizer::required_len(&one),
            Optimizer::required_len(&two),
            "{strategy:?}"
        );
    }
}

#[test]
fn aces_local_select_params_is_plain_es_with_its_sizes() {
    let local = Config {
        n_local_representers: 4,
        ..small(Strategy::AcesLocal)
    };
    let es = Config {
        n_representers: 4,
        n_trial_points: local.local_trial_points(),
        ..small(Strategy::EntropySearch)
    };
    let params = |c: &Config| {
        with_optimizer(c, |o| {
            let mut rng = Rng::new(8, 0);
            for _ in 0..6 {
                let s = [rng.uniform(), rng.uniform_in(-1.0, 1.0)];
                let th = [rng.uniform_in(0.0, 2.0), rng.uniform()];
                o.tell(&s, &th, reward(&s, &th)).unwrap();
            }
            let mut th = [0.0; 2];
            o.select_params(&[0.3, -0.4], &mut th).unwrap();
            th.map(f64::to_bits)
        })
    };
    let got = params(&local);
    assert_eq!(got, params(&es));
    assert_ne!(got, params(&small(Strategy::EntropySearch)));
}

#[test]
fn aces_local_select_climbs_es_in_the_query_context_from_the_centre() {
    let c = small(Strategy::AcesLocal);
    with_optimizer(&c, |o| {
        run(o, 5);
        let t = o.counters.selections;
        let (mut s, mut th) = ([0.0; 2], [0.0; 2]);
        o.select(&mut s, &mut th).unwrap();
        // The objective rebuilt from the selection's streams, over the GP
        // as the selection left it (refitted).
        let a = aces_config(&c).unwrap();
        let mut buf = vec![0.0; a.required_len().unwrap()];
        let mut acq = Aces::new(&a, &mut buf).unwrap();
        acq.begin_local(
            &o.gp,
            c.param_bounds().unwrap(),
            c.seed,
            stream(t, ACQUISITION),
        )
        .unwrap();
        let chosen = acq.value(&o.gp, &[s[0], s[1], th[0], th[1]]).unwrap();
        let centre = acq.value(&o.gp, &[0.5, 0.0, 1.0, 0.5]).unwrap();
        // CMA-ES evaluates the centre first and returns its best point.
        assert!(chosen >= centre && chosen > 0.0, "{chosen} vs {centre}");
        assert_ne!(s, [0.5, 0.0], "the search moved the context");
    });
}

#[test]
fn select_params_keeps_the_given_context_and_checks_it() {
    for strategy in STRATEGIES {
        with_optimizer(&small(strategy), |o| {
            run(o, 4);
            let mut th = [0.0; 2];
            o.select_params(&[0.3, 0.2], &mut th).unwrap();
            assert!((0.0..=2.0).contains(&th[0]) && (0.0..=1.0).contains(&th[1]));
            assert_eq!(
                o.select_params(&[1.3, 0.2], &mut th),
                Err(Error::OutOfBounds)
            );
            assert_eq!(
                o.select_params(&[0.3], &mut th),
                Err(Error::DimensionMismatch {
                    expected: 2,
                    found: 1
                })
            );
        });
    }
}

/// Bits of everything observable about an optimiser.
pub(super) fn fingerprint(o: &mut Optimizer<'_>) -> Vec<u64> {
    let mut v = vec![
        o.trial_count() as u64,
        o.counters.selections,
        o.counters.fitted_trials as u64,
        o.failure_count() as u64,
    ];
    v.extend((0..o.trial_count()).map(|i| u64::from(o.is_failure(i))));
    v.extend((0..o.trial_count()).map(|i| o.gp.output(i).unwrap().to_bits()));
    // The state as stored (user-unit values of huge rewards may overflow).
    let h = o.gp.standardised_hyperparameters();
    v.extend(h.length_scales.iter().map(|x| x.to_bits()));
    v.push(h.signal_variance.to_bits());
    v.push(h.noise_variance.to_bits());
    v.push(o.gp.jitter().to_bits());
    let (mean, scale) = o.gp.output_standardisation();
    v.extend([mean.to_bits(), scale.to_bits()]);
    if o.trial_count() > 0 {
        match o.predict(&[0.5, 0.0], &[1.0, 0.5]) {
            Ok((m, var)) => v.extend([m.to_bits(), var.to_bits()]),
            Err(e) => v.push(error_code(e)),
        }
    }
    v
}

/// A number standing for an error in a fingerprint.
fn error_code(e: Error) -> u64 {
    let text = std::format!("{e:?}");
    text.bytes()
        .fold(0u64, |h, b| h.wrapping_mul(31).wrapping_add(u64::from(b)))
}

#[test]
fn every_bad_tell_is_rejected_and_changes_nothing() {
    let c = small_holding(Strategy::Ucb, 6);
    let mut buf = vec![0.0; Optimizer::required_len(&c).unwrap()];
    let mut o = Optimizer::new(&c, &mut buf).unwrap();
    run(&mut o, 5);
    let before = fingerprint(&mut o);
    let (s, th) = ([0.5, 0.0], [1.0, 0.5]);
    let bad: [(&[f64], &[f64], f64, Error); 8] = [
        (&s, &th, f64::NAN, Error::NonFinite),
        (&s, &th, f64::INFINITY, Error::NonFinite),
        (&[0.5, f64::NAN], &th, 0.0, Error::NonFinite),
        (&s, &[2.5, 0.5], 0.0, Error::OutOfBounds),
        (&[-0.1, 0.0], &th, 0.0, Error::OutOfBounds),
        (
            &[0.5],
            &th,
            0.0,
            Error::DimensionMismatch {
                expected: 2,
                found: 1,
            },
        ),
        (
            &s,
            &[1.0, 0.5, 0.1],
            0.0,
            Error::DimensionMismatch {
                expected: 2,
                found: 3,
            },
        ),
        (
            &s,
            &[1.0],
            0.0,
            Error::DimensionMismatch {
                expected: 2,
                found: 1,
            },
        ),
    ];
    for (s, th, r, e) in bad {
        assert_eq!(o.tell(s, th, r), Err(e));
        assert_eq!(fingerprint(&mut o), before);
    }
    // Bad arguments of the other operations change nothing either.
    let (mut s1, mut th2) = ([0.0; 1], [0.0; 2]);
    assert!(o.select(&mut s1, &mut th2).is_err());
    assert!(o.select_params(&[0.5, f64::NAN], &mut th2).is_err());
    assert!(o.policy(&[0.5, 3.0], &mut th2).is_err());
    assert!(o.predict(&[0.5, 0.0], &[1.0, 7.0]).is_err());
    assert_eq!(fingerprint(&mut o), before);
    o.tell(&s, &th, 0.0).unwrap();
    let full = fingerprint(&mut o);
    assert_eq!(o.tell(&s, &th, 0.0), Err(Error::CapacityExhausted));
    assert_eq!(fingerprint(&mut o), full);
}

#[test]
fn the_first_trials_are_uniform_whatever_the_strategy() {
    let bits = |strategy| with_optimizer(&small(strategy), |o| run(o, 3));
    let random = bits(Strategy::Random);
    for strategy in [
        Strategy::Ucb,
        Strategy::EntropySearch,
        Strategy::Aces,
        Strategy::AcesLocal,
    ] {
        assert_eq!(bits(strategy), random, "{strategy:?}");
    }
}

#[test]
fn ucb_selection_agrees_with_a_fine_grid_search() {
    // One context input, two parameters: a 2-D search at a given context.
    let mut c = Config::paper(&[0.0], &[1.0], &[0.0, 0.0], &[1.0, 1.0], Strategy::Ucb).unwrap();
    c.capacity = 20;
    c.kappa = 2.0;
    c.refit = Refit::Fixed;
    c.seed = 3;
    let f = |s: f64, a: f64, b: f64| (3.0 * a + s).sin() * (2.0 * b - s).cos() + 0.5 * a;
    with_optimizer(&c, |o| {
        let mut rng = Rng::new(5, 0);
        for _ in 0..12 {
            let (s, a, b) = (rng.uniform(), rng.uniform(), rng.uniform());
            o.tell(&[s], &[a, b], f(s, a, b)).unwrap();
        }
        let s = [0.4];
        let mut th = [0.0; 2];
        o.select_params(&s, &mut th).unwrap();
        // UCB in user units is a positive affine map of the standardised one.
        let mut ucb_at = |a: f64, b: f64| {
            let (m, v) = o.predict(&s, &[a, b]).unwrap();
            m + 2.0 * v.sqrt()
        };
        let chosen = ucb_at(th[0], th[1]);
        let g = 200;
        let mut best = (f64::NEG_INFINITY, 0.0, 0.0);
        for i in 0..=g {
            for j in 0..=g {
                let (a, b) = (i as f64 / g as f64, j as f64 / g as f64);
                let u = ucb_at(a, b);
                if u > best.0 {
                    best = (u, a, b);
                }
            }
        }
        // The optimiser refines below the grid spacing: at least as good
        // as the grid's best up to the grid's own resolution error.
        assert!(
            chosen >= best.0 - 1e-4,
            "chosen {chosen} vs grid {}",
            best.0
        );
        assert!(
            (th[0] - best.1).abs() < 0.02 && (th[1] - best.2).abs() < 0.02,
            "{th:?} vs {best:?}"
        );
    });
}

#[test]
fn the_policy_is_retrained_only_when_data_changed() {
    with_optimizer(&small(Strategy::Random), |o| {
        let mut th = [0.0; 2];
        assert_eq!(o.policy(&[0.5, 0.0], &mut th), Err(Error::NoObservations));
        run(o, 6);
        o.policy(&[0.5, 0.0], &mut th).unwrap();
        assert_eq!(o.policy_trials, 6);
        let w: Vec<u64> = o.policy_weights.iter().map(|v| v.to_bits()).collect();
        // Poisoned weights stay poisoned until new data arrive: no retraining.
        o.policy_weights[0] = 123.0;
        let mut again = [0.0; 2];
        o.policy(&[0.5, 0.0], &mut again).unwrap();
        assert_eq!(o.policy_weights[0], 123.0);
        o.tell(&[0.1, 0.1], &[1.0, 0.5], 0.3).unwrap();
        o.policy(&[0.5, 0.0], &mut again).unwrap();
        assert_eq!(o.policy_trials, 7);
        assert_ne!(o.policy_weights[0], 123.0);
        assert_ne!(
            w,
            o.policy_weights
                .iter()
                .map(|v| v.to_bits())
                .collect::<Vec<_>>()
        );
        assert!((0.0..=2.0).contains(&again[0]) && (0.0..=1.0).contains(&again[1]));
        assert_eq!(o.policy(&[0.5, 2.0], &mut again), Err(Error::OutOfBounds));
    });
}

impl Optimizer<'_> {
    /// Whether trial i was told by `tell_failure` (false beyond the trials).
    pub(super) fn is_failure(&self, i: usize) -> bool {
        self.state()
            .observation(i)
            .is_some_and(|(_, r)| r.is_none())
    }
}

/// The state of `o` as a checkpoint holds it, to rebuild from: its
/// observations (None: failed) and the view's other parts.
struct Saved {
    rows: Vec<(Vec<f64>, Option<f64>)>,
    hyperparameters: Hyperparameters,
    jitter: f64,
    counters: Counters,
}

impl Saved {
    fn of(o: &Optimizer<'_>) -> Self {
        let view = o.state();
        let rows = (0..view.trials())
            .map(|i| {
                let (x, y) = view.observation(i).unwrap();
                (x.to_vec(), y)
            })
            .collect();
        Saved {
            rows,
            hyperparameters: view.hyperparameters(),
            jitter: view.jitter(),
            counters: view.counters(),
        }
    }

    /// The state of `trials` observations (more than saved: the feed runs
    /// dry) with `jitter`, the observations handed out as a checkpoint
    /// reader hands them out.
    fn state(
        &self,
        trials: usize,
        jitter: f64,
    ) -> State<impl FnMut(&mut [f64]) -> Result<Option<f64>, Error> + '_> {
        let mut it = self.rows.iter();
        State {
            trials,
            next: move |x: &mut [f64]| {
                let (xi, yi) = it.next().ok_or(Error::CheckpointTruncated)?;
                x.copy_from_slice(xi);
                Ok(*yi)
            },
            hyperparameters: self.hyperparameters,
            jitter,
            counters: self.counters,
        }
    }
}

#[test]
fn a_restored_optimizer_continues_bit_identically() {
    for strategy in [Strategy::Ucb, Strategy::Aces, Strategy::AcesLocal] {
        let c = Config {
            refit: Refit::Every(2),
            ..small(strategy)
        };
        let len = Optimizer::required_len(&c).unwrap();
        let mut buf = vec![0.0; len];
        let mut live = Optimizer::new(&c, &mut buf).unwrap();
        run(&mut live, 8);
        // Failed trials too, the last one a success that revises them.
        live.tell_failure(&[0.2, 0.3], &[1.9, 0.9]).unwrap();
        live.tell_failure(&[0.7, -0.3], &[0.1, 0.2]).unwrap();
        run(&mut live, 1);
        let n = live.trial_count();
        let saved = Saved::of(&live);
        assert_eq!(saved.counters, live.counters);
        assert_eq!(saved.rows.iter().filter(|r| r.1.is_none()).count(), 2);
        let mut buf2 = vec![0.0; len];
        let valid = c.check().unwrap();
        let state = saved.state(n, saved.jitter);
        let mut restored = Optimizer::from_state(&valid, &mut buf2, state).unwrap();
        assert_eq!(
            fingerprint(&mut restored),
            fingerprint(&mut live),
            "{strategy:?}"
        );
        assert_eq!(run(&mut restored, 4), run(&mut live, 4), "{strategy:?}");
        let mut buf3 = vec![0.0; len];
        let wrong_jitter = Optimizer::from_state(&valid, &mut buf3, saved.state(n, 0.5));
        assert_eq!(wrong_jitter.err(), Some(Error::CheckpointMismatch));
        let short = Optimizer::from_state(&valid, &mut buf3, saved.state(n + 1, saved.jitter));
        assert_eq!(short.err(), Some(Error::CheckpointTruncated));
    }
}

#[test]
fn every_strategy_selects_from_the_prior_without_initial_random_trials() {
    for strategy in [
        Strategy::Ucb,
        Strategy::EntropySearch,
        Strategy::Aces,
        Strategy::AcesLocal,
    ] {
        let c = Config {
            initial_random: 0,
            ..small(strategy)
        };
        let bits = with_optimizer(&c, |o| run(o, 3));
        let random = with_optimizer(
            &Config {
                initial_random: 0,
                ..small(Strategy::Random)
            },
            |o| run(o, 3),
        );
        assert_eq!(bits.len(), 12, "{strategy:?}");
        assert_ne!(
            bits, random,
            "{strategy:?} should not fall back to random draws"
        );
    }
}

#[test]
fn impossible_sizes_are_configuration_errors_not_panics() {
    let ok = small(Strategy::Aces);
    let huge = [
        Config {
            capacity: usize::MAX,
            ..ok
        },
        Config {
            capacity: usize::MAX / 3,
            ..ok
        },
        Config {
            n_trial_points: usize::MAX,
            ..ok
        },
        Config {
            n_outcomes: usize::MAX,
            ..ok
        },
        Config {
            inner_evaluations: usize::MAX,
            ..ok
        },
        Config {
            capacity: 1 << 31,
            n_trial_points: 1 << 31,
            ..ok
        },
    ];
    for c in huge {
        for strategy in STRATEGIES {
            let c = Config { strategy, ..c };
            match Optimizer::required_len(&c) {
                Err(Error::InvalidConfig(_)) => {}
                // Fields a strategy does not use may be anything.
                Ok(n) if n < 1 << 24 => {
                    let mut buf = vec![0.0; n];
                    let mut o = Optimizer::new(&c, &mut buf).unwrap();
                    run(&mut o, 2);
                }
                Ok(_) => {
                    let mut buf = vec![0.0; 64];
                    assert!(matches!(
                        Optimizer::new(&c, &mut buf),
                        Err(Error::BufferTooSmall { .. })
                    ));
                }
                Err(e) => panic!("{e:?}"),
            }
        }
    }
}

/// Values a hostile caller passes: ordinary, extreme, subnormal, NaN, ±∞.
const HOSTILE: [f64; 12] = [
    0.0,
    0.5,
    1.0,
    -1.0,
    2.0,
    1e-300,
    1e300,
    -1e300,
    f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
    f64::MIN_POSITIVE,
];

/// Half the values valid in every box coordinate, half [`HOSTILE`].
fn hostile_value(rng: &mut Rng) -> f64 {
    if rng.below(2) == 0 {
        rng.uniform()
    } else {
        HOSTILE[rng.below(HOSTILE.len())]
    }
}

/// A point of mostly the right length (2), else of 1 to 3 coordinates.
fn hostile_point(rng: &mut Rng) -> Vec<f64> {
    let len = if rng.below(8) == 0 {
        1 + rng.below(3)
    } else {
        2
    };
    (0..len).map(|_| hostile_value(rng)).collect()
}

/// One call drawn from every operation of the API with the point (s, θ)
/// and (for `tell`) a reward mostly ordinary, sometimes [`HOSTILE`]: Ok(true)
/// if it added a trial, Ok(false) if it succeeded otherwise, Err if it failed.
fn hostile_call(
    o: &mut Optimizer<'_>,
    rng: &mut Rng,
    s: &[f64],
    th: &[f64],
) -> Result<bool, Error> {
    let mut t2 = vec![0.0; th.len()];
    match rng.below(6) {
        0 => o.select(&mut vec![0.0; s.len()], &mut t2).map(|()| false),
        1 => o.select_params(s, &mut t2).map(|()| false),
        2 => {
            let reward = if rng.below(4) == 0 {
                HOSTILE[rng.below(HOSTILE.len())]
            } else {
                rng.uniform_in(-5.0, 5.0)
            };
            o.tell(s, th, reward).map(|()| true)
        }
        3 => {
            let kinds = [PolicyKind::Creps, PolicyKind::Model, PolicyKind::CrepsModel];
            o.policy_of(kinds[rng.below(3)], s, &mut t2).map(|()| false)
        }
        4 => o.tell_failure(s, th).map(|()| true),
        _ => o.predict(s, th).map(|_| false),
    }
}

#[test]
fn random_operations_with_hostile_values_never_panic_and_failures_change_nothing() {
    for strategy in STRATEGIES {
        let c = Config {
            capacity: 10,
            initial_random: 2,
            ..small(strategy)
        };
        let mut rng = Rng::new(99, strategy as u64);
        let told = with_optimizer(&c, |o| {
            let mut told = 0;
            for _ in 0..300 {
                let s = hostile_point(&mut rng);
                let th = hostile_point(&mut rng);
                let before = fingerprint(o);
                match hostile_call(o, &mut rng, &s, &th) {
                    Ok(added) => told += usize::from(added),
                    Err(_) => assert_eq!(fingerprint(o), before, "{strategy:?}"),
                }
                assert!(o.trial_count() <= c.capacity);
            }
            told
        });
        assert!(
            told >= 5,
            "{strategy:?}: only {told} observations were accepted"
        );
    }
}

// Regressions of the hostile-caller review: no hang, no silent infinity,
// one validation path.

/// The throwing task's boxes (those of `aces_config_default`).
fn throwing(strategy: Strategy) -> Config {
    let h = core::f64::consts::FRAC_PI_2;
    Config::paper(&[1.0, -1.0], &[2.5, 1.0], &[0.4, -h], &[2.0, h], strategy).unwrap()
}

fn in_boxes(c: &Config, s: &[f64], th: &[f64]) -> bool {
    check_point(
        s,
        &c.context_lower[..c.context_dim],
        &c.context_upper[..c.context_dim],
    )
    .is_ok()
        && check_point(
            th,
            &c.param_lower[..c.param_dim],
            &c.param_upper[..c.param_dim],
        )
        .is_ok()
}

#[test]
fn a_subnormal_signal_variance_with_fixed_hyperparameters_selects_in_bounded_time() {
    // σ² = 4.9e-324: the representers' covariance has a subnormal mean
    // diagonal, and the sixth selection (the first by ES or ACES) used to
    // multiply a jitter of 0 by 100 forever.
    for strategy in [Strategy::EntropySearch, Strategy::Aces] {
        let c = Config {
            refit: Refit::Fixed,
            hyperparameters: Some(Hyperparameters {
                length_scales: [0.5; MAX_DIM],
                signal_variance: 4.9e-324,
                noise_variance: 0.01,
            }),
            initial_random: 5,
            ..small(strategy)
        };
        with_optimizer(&c, |o| {
            for t in 0..8 {
                let (mut s, mut th) = ([0.0; 2], [0.0; 2]);
                o.select(&mut s, &mut th).unwrap();
                assert!(in_boxes(&c, &s, &th), "{strategy:?} trial {t}");
                o.tell(&s, &th, reward(&s, &th)).unwrap();
            }
        });
    }
}

#[test]
fn rewards_of_order_1e153_give_finite_results_or_a_numerical_failure_never_infinity() {
    // UCB, seed 1: from trial 12 σ² in user units (standardised σ² times
    // the reward scale²) exceeds f64::MAX; it was returned as inf.
    let c = Config {
        seed: 1,
        ..throwing(Strategy::Ucb)
    };
    let mut overflowed = 0;
    with_optimizer(&c, |o| {
        for _ in 0..16 {
            let (mut s, mut th) = ([0.0; 2], [0.0; 2]);
            o.select(&mut s, &mut th).unwrap();
            assert!(in_boxes(&c, &s, &th));
            o.tell(&s, &th, 4e153 * (th[0] - s[0] + 0.3 * th[1] * s[1]))
                .unwrap();
            match o.hyperparameters() {
                Ok(h) => assert!(h.signal_variance.is_finite() && h.noise_variance.is_finite()),
                Err(e) => {
                    assert_eq!(e, Error::NumericalFailure);
                    overflowed += 1;
                }
            }
            match o.predict(&s, &th) {
                Ok((m, v)) => assert!(m.is_finite() && v.is_finite() && v >= 0.0),
                Err(e) => assert_eq!(e, Error::NumericalFailure),
            }
            let mut p = [0.0; 2];
            o.policy(&s, &mut p).unwrap();
            assert!(in_boxes(&c, &s, &p));
        }
    });
    assert!(overflowed > 0, "the run should reach σ² beyond f64::MAX");
}

#[test]
fn finite_rewards_of_any_magnitude_are_told_and_learnt_from() {
    // 1e155 used to be NonFinite: Σ(y − ȳ)² overflowed.
    for strategy in [Strategy::Ucb, Strategy::Aces] {
        let c = small(strategy);
        with_optimizer(&c, |o| {
            for (t, scale) in [1e155, -1e155, f64::MAX, -f64::MAX, 1e300, 0.0, 1e-300]
                .into_iter()
                .enumerate()
            {
                let (mut s, mut th) = ([0.0; 2], [0.0; 2]);
                o.select(&mut s, &mut th).unwrap();
                assert!(in_boxes(&c, &s, &th), "{strategy:?} trial {t}");
                o.tell(&s, &th, scale).unwrap();
                let (mean, std) = o.gp.output_standardisation();
                assert!(mean.is_finite() && std.is_finite() && std > 0.0);
            }
        });
    }
}

#[test]
fn with_fixed_hyperparameters_a_reward_beyond_the_centred_range_has_its_own_error() {
    let c = small_fixed(Strategy::Ucb);
    with_optimizer(&c, |o| {
        o.tell(&[0.5, 0.0], &[1.0, 0.5], f64::MAX).unwrap();
        o.tell(&[0.2, 0.1], &[1.5, 0.5], f64::MAX).unwrap();
        let before = fingerprint(o);
        assert_eq!(
            o.tell(&[0.7, 0.1], &[0.5, 0.5], -f64::MAX),
            Err(Error::RewardRange)
        );
        assert_eq!(fingerprint(o), before);
    });
}

#[test]
fn a_full_optimiser_refuses_to_select_and_changes_nothing() {
    // A selection whose trial cannot be told would make the caller run a
    // real trial for nothing.
    for strategy in [Strategy::Random, Strategy::Ucb, Strategy::Aces] {
        let c = small_holding(strategy, 4);
        with_optimizer(&c, |o| {
            run(o, 4);
            let before = fingerprint(o);
            let (mut s, mut th) = ([0.0; 2], [0.0; 2]);
            assert_eq!(o.select(&mut s, &mut th), Err(Error::CapacityExhausted));
            assert_eq!(
                o.select_params(&[0.5, 0.0], &mut th),
                Err(Error::CapacityExhausted)
            );
            assert_eq!((s, th), ([0.0; 2], [0.0; 2]));
            assert_eq!(fingerprint(o), before);
            // Argument errors still come first.
            assert!(matches!(
                o.select(&mut s[..1], &mut th),
                Err(Error::DimensionMismatch { .. })
            ));
        });
    }
}

#[test]
fn a_context_box_scaled_by_a_power_of_two_selects_the_same_points_scaled() {
    // The model and ACES work in the unit box, so the unit of a context is
    // irrelevant: [0, 2⁻¹⁰⁰⁰] gives the selections of [0, 1] times 2⁻¹⁰⁰⁰,
    // bit for bit. With the distances in user units (ℓ² underflowing to
    // 0) every ACES selection in a box this narrow was NumericalFailure.
    let unit = small_holding(Strategy::Aces, 10);
    let mut narrow = unit;
    narrow.context_upper[0] = libm::scalbn(1.0, -1000);
    let scaled_reward = |s: &[f64], th: &[f64]| reward(&[libm::scalbn(s[0], 1000), s[1]], th);
    // Eight selections of `c` told `r`, each as [s₀ 2^e, s₁, θ₀, θ₁].
    let selections = |c: &Config, r: &dyn Fn(&[f64], &[f64]) -> f64, e: i32| {
        with_optimizer(c, |o| {
            (0..8)
                .map(|_| {
                    let (mut s, mut th) = ([0.0; 2], [0.0; 2]);
                    o.select(&mut s, &mut th).unwrap();
                    o.tell(&s, &th, r(&s, &th)).unwrap();
                    [libm::scalbn(s[0], e), s[1], th[0], th[1]]
                })
                .collect::<Vec<_>>()
        })
    };
    let a = selections(&unit, &reward, 0);
    assert_eq!(a, selections(&narrow, &scaled_reward, 1000));
    // A width that is no power of two works too (the review's 1e-300).
    let mut odd = unit;
    odd.context_upper[0] = 1e-300;
    let odd_reward = |s: &[f64], th: &[f64]| reward(&[s[0] * 1e300, s[1]], th);
    for p in selections(&odd, &odd_reward, 0) {
        assert!(in_boxes(&odd, &p[..2], &p[2..]));
    }
}

/// Every field of `Config`, as `Error::InvalidConfig` may name it.
const CONFIG_FIELDS: [&str; 21] = [
    "context_dim",
    "param_dim",
    "context_lower",
    "context_upper",
    "param_lower",
    "param_upper",
    "strategy",
    "capacity",
    "n_contexts",
    "n_representers",
    "n_trial_points",
    "n_samples",
    "n_outcomes",
    "n_neighbours",
    "kappa",
    "inner_evaluations",
    "initial_random",
    "kernel",
    "refit",
    "hyperparameters",
    "seed",
];

/// One change of a configuration.
type Change = Box<dyn Fn(&mut Config)>;

/// Extreme values of every sized field, from 0 to usize::MAX.
fn extreme_counts() -> Vec<Change> {
    let big = [
        0,
        1,
        2,
        1 << 16,
        u32::MAX as usize,
        1 << 40,
        usize::MAX / 3,
        usize::MAX,
    ];
    let mut one: Vec<Change> = Vec::new();
    for &v in &big {
        one.push(Box::new(move |c| c.capacity = v));
        one.push(Box::new(move |c| c.n_contexts = v));
        one.push(Box::new(move |c| c.n_trial_points = v));
        one.push(Box::new(move |c| c.n_samples = v));
        one.push(Box::new(move |c| c.n_outcomes = v));
        one.push(Box::new(move |c| c.inner_evaluations = v));
        one.push(Box::new(move |c| c.n_representers = v.min(100)));
        one.push(Box::new(move |c| c.n_neighbours = v.min(100)));
        one.push(Box::new(move |c| c.initial_random = v));
    }
    one
}

/// Extreme boxes (huge, tiny, subnormal, empty, NaN, infinite) in one
/// context and one parameter coordinate.
fn extreme_boxes() -> Vec<Change> {
    let mut one: Vec<Change> = Vec::new();
    for (lo, hi) in [
        (-1e308, 1e308),
        (-f64::MAX, 0.0),
        (0.0, 1e-300),
        (0.0, f64::from_bits(1)),
        (1.0, 1.0),
        (f64::NAN, 1.0),
        (0.0, f64::INFINITY),
    ] {
        one.push(Box::new(move |c| {
            c.context_lower[0] = lo;
            c.context_upper[0] = hi;
        }));
        one.push(Box::new(move |c| {
            c.param_lower[1] = lo;
            c.param_upper[1] = hi;
        }));
    }
    one
}

/// Extreme hyperparameters, and length scales usable over one box but not
/// over a box 1e-300 wide.
fn extreme_hyperparameters() -> Vec<Change> {
    let mut one: Vec<Change> = Vec::new();
    for (ls, s2, n2) in [
        (0.5, 1.0, 0.0),
        (0.5, 4.9e-324, 0.01),
        (1e300, 1.0, 0.01),
        (1e-300, 1.0, 0.01),
        (0.5, f64::MAX, f64::MAX),
        (0.5, f64::INFINITY, 0.01),
        (-0.5, 1.0, 0.01),
    ] {
        one.push(Box::new(move |c| {
            c.hyperparameters = Some(Hyperparameters {
                length_scales: [ls; MAX_DIM],
                signal_variance: s2,
                noise_variance: n2,
            })
        }));
    }
    one.push(Box::new(move |c| {
        // Usable in [0, 1], not once the box is 1e-300 wide: ℓ / width = 5e299.
        c.context_upper[0] = 1e-300;
        c.hyperparameters = Some(Hyperparameters {
            length_scales: [0.5; MAX_DIM],
            signal_variance: 1.0,
            noise_variance: 0.01,
        });
    }));
    one
}

/// The extreme changes above, κ = ∞ and a refit period of 0, each applied
/// alone and in pairs to `base`.
fn extreme_configs(base: Config) -> Vec<Config> {
    let mut one = extreme_counts();
    one.extend(extreme_boxes());
    one.extend(extreme_hyperparameters());
    one.push(Box::new(|c| c.kappa = f64::INFINITY));
    one.push(Box::new(|c| c.refit = Refit::Every(0)));
    let mut configs = vec![base];
    for (i, f) in one.iter().enumerate() {
        let mut c = base;
        f(&mut c);
        configs.push(c);
        // Pairs with a stride, to keep the sweep quick.
        for g in one.iter().skip(i + 1).step_by(7) {
            let mut d = c;
            g(&mut d);
            configs.push(d);
        }
    }
    configs
}

#[test]
fn validation_succeeds_exactly_when_sizing_does_and_names_a_real_field() {
    let mut ok = 0;
    let mut refused = 0;
    for strategy in [
        Strategy::Random,
        Strategy::Ucb,
        Strategy::EntropySearch,
        Strategy::Aces,
    ] {
        for c in extreme_configs(small(strategy)) {
            let v = c.validate();
            let r = Optimizer::required_len(&c);
            assert_eq!(v.is_ok(), r.is_ok(), "{c:?}");
            match r {
                Ok(n) => {
                    assert!(n <= MAX_BUFFER_LEN);
                    ok += 1;
                }
                Err(Error::InvalidConfig(field)) => {
                    assert!(CONFIG_FIELDS.contains(&field), "{field} is no field");
                    assert_eq!(v, Err(Error::InvalidConfig(field)));
                    refused += 1;
                }
                Err(e) => panic!("{e:?} for {c:?}"),
            }
        }
    }
    assert!(ok > 100 && refused > 100, "{ok} valid, {refused} refused");
}

#[test]
fn the_reviews_inconsistent_configurations_are_refused_by_validation_with_their_field() {
    let base = throwing(Strategy::Aces);
    let named = |c: Config| {
        let e = c.validate().err();
        assert_eq!(Optimizer::required_len(&c).err(), e);
        e
    };
    let capacity = Config {
        capacity: u32::MAX as usize,
        ..base
    };
    assert_eq!(named(capacity), Some(Error::InvalidConfig("capacity")));
    let mut wide = base;
    wide.context_lower[0] = -1e308;
    wide.context_upper[0] = 1e308;
    assert_eq!(named(wide), Some(Error::InvalidConfig("context_upper")));
    let noiseless = Config {
        hyperparameters: Some(Hyperparameters {
            length_scales: [0.5; MAX_DIM],
            signal_variance: 1.0,
            noise_variance: 0.0,
        }),
        ..base
    };
    assert_eq!(
        named(noiseless),
        Some(Error::InvalidConfig("hyperparameters"))
    );
    // The GP applies the same rule to the same σ_n² = 0.
    let gp = gp_config(&noiseless).unwrap();
    assert_eq!(gp.validate(), Err(Error::InvalidConfig("initial")));
}

#[test]
fn the_log_normal_hyperprior_changes_the_fit_and_flat_is_plain_maximum_likelihood() {
    let c = small(Strategy::Ucb);
    let fitted = |config: &Config| {
        with_optimizer(config, |o| {
            run(o, 8);
            o.hyperparameters()
        })
    };
    let flat = fitted(&c);
    let map = fitted(&Config {
        hyperprior: Hyperprior::LogNormal,
        ..c
    });
    assert_ne!(flat, map);
    // Flat is the GP's plain maximum likelihood, LogNormal its default prior.
    let gpc = gp_config(&c).unwrap();
    assert_eq!(
        gpc.fit,
        FitConfig {
            prior: None,
            ..FitConfig::default()
        }
    );
    let mut map_config = gpc;
    map_config.fit.prior = Some(LogNormalPrior::default());
    assert_eq!(
        gp_config(&Config {
            hyperprior: Hyperprior::LogNormal,
            ..c
        }),
        Ok(map_config)
    );
}

// ---- failed trials ----

/// The imputation rule written out plainly: the worst success less the
/// population standard deviation (1 when zero), 0 without successes.
fn imputed_by_hand(successes: &[f64]) -> f64 {
    if successes.is_empty() {
        return 0.0;
    }
    let n = successes.len() as f64;
    let mean = successes.iter().sum::<f64>() / n;
    let sd = (successes.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / n).sqrt();
    let worst = successes.iter().copied().fold(f64::INFINITY, f64::min);
    worst - if sd > 0.0 { sd } else { 1.0 }
}

/// Outputs the GP holds for the failed trials of `o`.
fn failed_outputs(o: &Optimizer<'_>) -> Vec<f64> {
    (0..o.trial_count())
        .filter(|&i| o.is_failure(i))
        .map(|i| o.gp.output(i).unwrap())
        .collect()
}

#[test]
fn a_failed_trial_is_imputed_the_worst_success_less_one_standard_deviation() {
    with_optimizer(&small(Strategy::Ucb), |o| {
        let (s, th) = ([0.5, 0.0], [1.0, 0.5]);
        // Before any success: 0.
        o.tell_failure(&s, &th).unwrap();
        assert_eq!(failed_outputs(o), [0.0]);
        // One success: spread 1 (a single reward has none), 3 − 1.
        o.tell(&s, &[0.2, 0.1], 3.0).unwrap();
        assert_eq!(failed_outputs(o), [2.0]);
        // {3, 6}: worst 3, sd 1.5, so 1.5; the new failure gets it too.
        o.tell(&s, &[1.5, 0.9], 6.0).unwrap();
        o.tell_failure(&[0.1, 0.9], &[1.9, 0.0]).unwrap();
        assert_eq!(failed_outputs(o), [1.5, 1.5]);
        assert_eq!(o.failure_count(), 2);
        assert_eq!(o.trial_count(), 4);
        // {3, 6, 4}: sd √(14/9), within 1 ulp of the hand value.
        o.tell(&s, &[0.7, 0.3], 4.0).unwrap();
        let expected = 3.0 - (14.0f64 / 9.0).sqrt();
        for v in failed_outputs(o) {
            assert!((v - expected).abs() <= 1e-15, "{v} vs {expected}");
        }
        // A new worst moves it: {3, 6, 4, −2}.
        o.tell(&s, &[0.9, 0.6], -2.0).unwrap();
        let expected = imputed_by_hand(&[3.0, 6.0, 4.0, -2.0]);
        for v in failed_outputs(o) {
            assert!((v - expected).abs() <= 1e-14, "{v} vs {expected}");
        }
        assert!(expected < -2.0 - 2.9 && expected > -2.0 - 3.0);
        // Rewards told by `tell` are kept as told.
        let told: Vec<f64> = (0..o.trial_count())
            .filter(|&i| !o.is_failure(i))
            .map(|i| o.gp.output(i).unwrap())
            .collect();
        assert_eq!(told, [3.0, 6.0, 4.0, -2.0]);
    });
}

#[test]
fn the_imputed_reward_follows_every_success_as_the_rule_says() {
    let c = small_holding(Strategy::Random, 40);
    with_optimizer(&c, |o| {
        let mut rng = Rng::new(8, 1);
        let mut successes = Vec::new();
        for t in 0..40 {
            let mut s = [0.0; 2];
            let mut th = [0.0; 2];
            o.select(&mut s, &mut th).unwrap();
            if t % 3 == 1 {
                o.tell_failure(&s, &th).unwrap();
            } else {
                // Spread over orders of magnitude, so the spread matters.
                let r = rng.uniform_in(-3.0, 3.0) * 10f64.powi(t % 4);
                o.tell(&s, &th, r).unwrap();
                successes.push(r);
            }
            let expected = imputed_by_hand(&successes);
            let scale = successes.iter().fold(1.0f64, |m, r| m.max(r.abs()));
            for v in failed_outputs(o) {
                assert!(
                    (v - expected).abs() <= 1e-13 * scale,
                    "trial {t}: {v} vs {expected}"
                );
            }
        }
        assert_eq!(o.failure_count(), 13);
    });
}

#[test]
fn failures_give_the_model_and_the_policy_of_a_run_told_the_imputed_rewards() {
    // Refit::Fixed and no selections: the hyperparameters are the same in
    // both, so the two GPs hold the same inputs, outputs and factor.
    let c = small_fixed(Strategy::Random);
    let mut rng = Rng::new(4, 4);
    let trials: Vec<([f64; 2], [f64; 2], bool)> = (0..12)
        .map(|_| {
            let s = [rng.uniform(), rng.uniform_in(-1.0, 1.0)];
            let th = [rng.uniform_in(0.0, 2.0), rng.uniform()];
            (s, th, th[0] > 1.4)
        })
        .collect();
    assert!(trials.iter().filter(|t| t.2).count() >= 2);
    let len = Optimizer::required_len(&c).unwrap();
    let (mut ma, mut mb) = (vec![0.0; len], vec![0.0; len]);
    let mut failing = Optimizer::new(&c, &mut ma).unwrap();
    for (s, th, fails) in &trials {
        if *fails {
            failing.tell_failure(s, th).unwrap();
        } else {
            failing.tell(s, th, reward(s, th)).unwrap();
        }
    }
    let imputed = failed_outputs(&failing)[0];
    let mut direct = Optimizer::new(&c, &mut mb).unwrap();
    for (s, th, fails) in &trials {
        let r = if *fails { imputed } else { reward(s, th) };
        direct.tell(s, th, r).unwrap();
    }
    let mut f = fingerprint(&mut failing);
    let mut d = fingerprint(&mut direct);
    // Everything but the failure count and flags.
    let n = trials.len();
    f.drain(3..4 + n);
    d.drain(3..4 + n);
    assert_eq!(f, d);
    for kind in [PolicyKind::Creps, PolicyKind::Model, PolicyKind::CrepsModel] {
        let (mut a, mut b) = ([0.0; 2], [0.0; 2]);
        failing.policy_of(kind, &[0.3, 0.2], &mut a).unwrap();
        direct.policy_of(kind, &[0.3, 0.2], &mut b).unwrap();
        assert_eq!(a.map(f64::to_bits), b.map(f64::to_bits), "{kind:?}");
    }
}

#[test]
fn every_strategy_selects_and_reads_policies_after_failed_trials() {
    for strategy in STRATEGIES {
        let c = small_holding(strategy, 12);
        with_optimizer(&c, |o| {
            // The first trials all fail: the model starts from its prior.
            let mut fails = 0;
            for t in 0..10 {
                let (mut s, mut th) = ([0.0; 2], [0.0; 2]);
                if t % 2 == 0 {
                    o.select(&mut s, &mut th).unwrap();
                } else {
                    o.select_params(&[0.4, -0.2], &mut th).unwrap();
                    s = [0.4, -0.2];
                }
                assert!(in_boxes(&c, &s, &th), "{strategy:?}");
                // A forbidden region of the parameters.
                if t < 3 || th[0] > 1.5 {
                    o.tell_failure(&s, &th).unwrap();
                    fails += 1;
                } else {
                    o.tell(&s, &th, reward(&s, &th)).unwrap();
                }
                for kind in [PolicyKind::Creps, PolicyKind::Model, PolicyKind::CrepsModel] {
                    let mut p = [0.0; 2];
                    o.policy_of(kind, &[0.5, 0.5], &mut p).unwrap();
                    assert!(in_boxes(&c, &[0.5, 0.5], &p), "{strategy:?} {kind:?}");
                }
            }
            assert_eq!(o.failure_count(), fails, "{strategy:?}");
            assert!(o.predict(&[0.5, 0.0], &[1.0, 0.5]).is_ok());
        });
    }
}

#[test]
fn every_bad_tell_failure_is_rejected_and_changes_nothing() {
    let c = small_holding(Strategy::Ucb, 6);
    with_optimizer(&c, |o| {
        run(o, 3);
        o.tell_failure(&[0.1, 0.1], &[1.9, 0.9]).unwrap();
        let before = fingerprint(o);
        let th = [1.0, 0.5];
        let bad: [(&[f64], &[f64], Error); 6] = [
            (&[0.5, f64::NAN], &th, Error::NonFinite),
            (&[0.5, 0.0], &[f64::INFINITY, 0.5], Error::NonFinite),
            (&[0.5, 0.0], &[2.5, 0.5], Error::OutOfBounds),
            (&[-0.1, 0.0], &th, Error::OutOfBounds),
            (
                &[0.5],
                &th,
                Error::DimensionMismatch {
                    expected: 2,
                    found: 1,
                },
            ),
            (
                &[0.5, 0.0],
                &[1.0, 0.5, 0.1],
                Error::DimensionMismatch {
                    expected: 2,
                    found: 3,
                },
            ),
        ];
        for (s, th, e) in bad {
            assert_eq!(o.tell_failure(s, th), Err(e));
            assert_eq!(fingerprint(o), before);
        }
        o.tell_failure(&[0.5, 0.0], &th).unwrap();
        o.tell(&[0.5, 0.0], &th, 1.0).unwrap();
        let full = fingerprint(o);
        assert_eq!(
            o.tell_failure(&[0.5, 0.0], &th),
            Err(Error::CapacityExhausted)
        );
        assert_eq!(fingerprint(o), full);
        assert_eq!(o.failure_count(), 2);
    });
}

#[test]
fn with_fixed_hyperparameters_an_imputed_reward_out_of_range_is_refused_and_changes_nothing() {
    let c = small_fixed(Strategy::Random);
    with_optimizer(&c, |o| {
        let (s, th) = ([0.5, 0.0], [1.0, 0.5]);
        o.tell(&[0.0, -1.0], &[0.0, 0.0], f64::MAX).unwrap();
        // At the opposite corner: at the same input this reward would be
        // refused already (its weight in L⁻¹ỹ overflows).
        o.tell(&[1.0, 1.0], &[2.0, 1.0], -f64::MAX / 4.0).unwrap();
        // Worst −MAX/4 less sd 5/8 MAX: imputed −7/8 MAX, and the first
        // reward is then 25/24 MAX from the mean of the three.
        let before = fingerprint(o);
        assert_eq!(o.tell_failure(&s, &th), Err(Error::RewardRange));
        assert_eq!(fingerprint(o), before);
        assert_eq!(o.failure_count(), 0);
    });
}

#[test]
fn an_imputed_reward_that_would_overflow_is_minus_f64_max() {
    with_optimizer(&small(Strategy::Random), |o| {
        let (s, th) = ([0.5, 0.0], [1.0, 0.5]);
        o.tell(&s, &th, f64::MAX).unwrap();
        o.tell(&s, &th, -f64::MAX).unwrap();
        // −MAX less sd MAX is −∞ in f64.
        o.tell_failure(&s, &th).unwrap();
        assert_eq!(failed_outputs(o), [f64::MIN]);
        let (mean, scale) = o.gp.output_standardisation();
        assert!(mean.is_finite() && scale.is_finite());
    });
}

/// The buffer sizes of the paper's and the recommended settings on the
/// COMPI boxes and of `small`, as main computed them before the buffer
/// moved onto a plan: the C ABI's `aces_required_bytes` and the embedded
/// memory figures follow from these.
#[test]
fn the_reference_configurations_need_the_buffer_lengths_they_always_did() {
    let b = ([1.0, -1.0], [2.5, 1.0], [0.4, -1.57], [2.0, 1.57]);
    let table = [
        (Strategy::Random, 16_826, 3_686),
        (Strategy::Ucb, 16_826, 3_686),
        (Strategy::EntropySearch, 165_437, 7_190),
        (Strategy::Aces, 249_333, 7_440),
        (Strategy::AcesLocal, 92_037, 8_505),
    ];
    for (strategy, paper, small_len) in table {
        let p = Config::paper(&b.0, &b.1, &b.2, &b.3, strategy).unwrap();
        let r = Config::recommended(&b.0, &b.1, &b.2, &b.3, strategy).unwrap();
        let sizes = [&p, &r, &small(strategy)].map(|c| Optimizer::required_len(c).unwrap());
        assert_eq!(sizes, [paper, paper, small_len], "{strategy:?}");
    }
}
