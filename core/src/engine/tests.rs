use super::*;
use std::vec;
use std::vec::Vec;

/// A small, fast configuration over s ∈ [0, 1] × [−1, 1], θ ∈ [0, 2] × [0, 1].
fn small(strategy: Strategy) -> Config {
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

fn reward(s: &[f64], th: &[f64]) -> f64 {
    -(th[0] - 0.5 - s[0]).powi(2) - (th[1] - 0.5 - 0.3 * s[1]).powi(2) + 0.5 * s[1]
}

/// Runs `trials` select/tell rounds and returns the selections' bits.
fn run(opt: &mut Optimizer<'_>, trials: usize) -> Vec<u64> {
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

fn with_optimizer<R>(config: &Config, f: impl FnOnce(&mut Optimizer<'_>) -> R) -> R {
    let mut buf = vec![0.0; Optimizer::required_len(config).unwrap()];
    let mut opt = Optimizer::new(config, &mut buf).unwrap();
    f(&mut opt)
}

#[test]
fn every_invalid_config_field_is_named() {
    let ok = small(Strategy::Aces);
    assert_eq!(ok.validate(), Ok(()));
    let h = Hyperparameters {
        length_scales: [1.0; MAX_DIM],
        signal_variance: 1.0,
        noise_variance: 0.0,
    };
    let mut bad_box = ok;
    bad_box.param_upper[1] = bad_box.param_lower[1];
    let mut nan_lower = ok;
    nan_lower.context_lower[0] = f64::NAN;
    let mut inf_upper = ok;
    inf_upper.context_upper[1] = f64::INFINITY;
    let mut nan_param = ok;
    nan_param.param_lower[0] = f64::NAN;
    let cases: Vec<(Config, &str)> = vec![
        (
            Config {
                context_dim: 0,
                ..ok
            },
            "context_dim",
        ),
        (
            Config {
                context_dim: 5,
                ..ok
            },
            "context_dim",
        ),
        (Config { param_dim: 0, ..ok }, "param_dim"),
        (Config { param_dim: 9, ..ok }, "param_dim"),
        (nan_lower, "context_lower"),
        (inf_upper, "context_upper"),
        (nan_param, "param_lower"),
        (bad_box, "param_upper"),
        (Config { capacity: 0, ..ok }, "capacity"),
        (
            Config {
                n_contexts: 0,
                ..ok
            },
            "n_contexts",
        ),
        (
            Config {
                n_trial_points: 0,
                ..ok
            },
            "n_trial_points",
        ),
        (
            Config {
                n_representers: 0,
                ..ok
            },
            "n_representers",
        ),
        (
            Config {
                n_representers: 41,
                ..ok
            },
            "n_representers",
        ),
        (Config { n_samples: 0, ..ok }, "n_samples"),
        (
            Config {
                n_outcomes: 0,
                ..ok
            },
            "n_outcomes",
        ),
        (
            Config {
                n_neighbours: 0,
                ..ok
            },
            "n_neighbours",
        ),
        (
            Config {
                n_neighbours: 7,
                ..ok
            },
            "n_neighbours",
        ),
        (Config { kappa: -1.0, ..ok }, "kappa"),
        (
            Config {
                kappa: f64::NAN,
                ..ok
            },
            "kappa",
        ),
        (
            Config {
                inner_evaluations: 0,
                ..ok
            },
            "inner_evaluations",
        ),
        (
            Config {
                refit: Refit::Every(0),
                ..ok
            },
            "refit",
        ),
        (
            Config {
                inner_restarts: MAX_INNER_RESTARTS + 1,
                ..ok
            },
            "inner_restarts",
        ),
        (
            Config {
                hyperparameters: Some(h),
                ..ok
            },
            "hyperparameters",
        ),
    ];
    for (config, field) in cases {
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
    assert!(Config::paper(&[], &[], &[0.0], &[1.0], Strategy::Ucb).is_err());
    let mut short = vec![0.0; Optimizer::required_len(&ok).unwrap() - 1];
    assert!(matches!(
        Optimizer::new(&ok, &mut short),
        Err(Error::BufferTooSmall { .. })
    ));
}

#[test]
fn same_seed_gives_bit_identical_selections_and_seeds_differ() {
    for strategy in [
        Strategy::Random,
        Strategy::Ucb,
        Strategy::EntropySearch,
        Strategy::Aces,
    ] {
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
    for strategy in [
        Strategy::Random,
        Strategy::Ucb,
        Strategy::EntropySearch,
        Strategy::Aces,
    ] {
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
}

#[test]
fn select_params_keeps_the_given_context_and_checks_it() {
    for strategy in [
        Strategy::Random,
        Strategy::Ucb,
        Strategy::EntropySearch,
        Strategy::Aces,
    ] {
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
fn fingerprint(o: &mut Optimizer<'_>) -> Vec<u64> {
    let mut v = vec![
        o.trial_count() as u64,
        o.counters.selections,
        o.counters.fitted_trials as u64,
    ];
    let h = o.hyperparameters();
    v.extend(h.length_scales.iter().map(|x| x.to_bits()));
    v.push(h.signal_variance.to_bits());
    v.push(h.noise_variance.to_bits());
    v.push(o.gp.jitter().to_bits());
    if o.trial_count() > 0 {
        let (m, var) = o.predict(&[0.5, 0.0], &[1.0, 0.5]).unwrap();
        v.extend([m.to_bits(), var.to_bits()]);
    }
    v
}

#[test]
fn every_bad_tell_is_rejected_and_changes_nothing() {
    let c = Config {
        capacity: 6,
        ..small(Strategy::Ucb)
    };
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
    for strategy in [Strategy::Ucb, Strategy::EntropySearch, Strategy::Aces] {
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

/// The observations as a checkpoint reader hands them out.
fn feed(rows: &[(Vec<f64>, f64)]) -> impl FnMut(&mut [f64]) -> Result<f64, Error> + '_ {
    let mut it = rows.iter();
    move |x: &mut [f64]| {
        let (xi, yi) = it.next().ok_or(Error::CheckpointTruncated)?;
        x.copy_from_slice(xi);
        Ok(*yi)
    }
}

#[test]
fn a_restored_optimizer_continues_bit_identically() {
    for strategy in [Strategy::Ucb, Strategy::Aces] {
        let c = Config {
            refit: Refit::Every(2),
            ..small(strategy)
        };
        let len = Optimizer::required_len(&c).unwrap();
        let mut buf = vec![0.0; len];
        let mut live = Optimizer::new(&c, &mut buf).unwrap();
        run(&mut live, 8);
        let d = 4;
        let n = live.trial_count();
        let rows: Vec<(Vec<f64>, f64)> = (0..n)
            .map(|i| {
                (
                    live.gp.input(i).unwrap()[..d].to_vec(),
                    live.gp.output(i).unwrap(),
                )
            })
            .collect();
        let h = live.gp.standardised_hyperparameters();
        let jitter = live.gp.jitter();
        let counters = Counters::from_words(live.counters.to_words()).unwrap();
        assert_eq!(counters, live.counters);
        let mut buf2 = vec![0.0; len];
        let mut restored =
            Optimizer::restore(&c, &mut buf2, n, feed(&rows), &h, jitter, counters).unwrap();
        assert_eq!(
            fingerprint(&mut restored),
            fingerprint(&mut live),
            "{strategy:?}"
        );
        assert_eq!(run(&mut restored, 4), run(&mut live, 4), "{strategy:?}");
        let mut buf3 = vec![0.0; len];
        let wrong_jitter = Optimizer::restore(&c, &mut buf3, n, feed(&rows), &h, 0.5, counters);
        assert_eq!(wrong_jitter.err(), Some(Error::CheckpointMismatch));
        let short = Optimizer::restore(&c, &mut buf3, n + 1, feed(&rows), &h, jitter, counters);
        assert_eq!(short.err(), Some(Error::CheckpointTruncated));
    }
}

#[test]
fn every_strategy_selects_from_the_prior_without_initial_random_trials() {
    for strategy in [Strategy::Ucb, Strategy::EntropySearch, Strategy::Aces] {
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
        for strategy in [
            Strategy::Random,
            Strategy::Ucb,
            Strategy::EntropySearch,
            Strategy::Aces,
        ] {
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

#[test]
fn random_operations_with_hostile_values_never_panic_and_failures_change_nothing() {
    let pool = [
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
    for strategy in [
        Strategy::Random,
        Strategy::Ucb,
        Strategy::EntropySearch,
        Strategy::Aces,
    ] {
        let c = Config {
            capacity: 10,
            initial_random: 2,
            ..small(strategy)
        };
        let mut buf = vec![0.0; Optimizer::required_len(&c).unwrap()];
        let mut o = Optimizer::new(&c, &mut buf).unwrap();
        let mut rng = Rng::new(99, strategy as u64);
        // Half the values valid in every box coordinate, half from the pool.
        let pick = |rng: &mut Rng| {
            if rng.below(2) == 0 {
                rng.uniform()
            } else {
                pool[rng.below(pool.len())]
            }
        };
        let mut told = 0;
        for _ in 0..300 {
            let len = |rng: &mut Rng| {
                if rng.below(8) == 0 {
                    1 + rng.below(3)
                } else {
                    2
                }
            };
            let s: Vec<f64> = (0..len(&mut rng)).map(|_| pick(&mut rng)).collect();
            let th: Vec<f64> = (0..len(&mut rng)).map(|_| pick(&mut rng)).collect();
            let before = fingerprint(&mut o);
            let failed = match rng.below(5) {
                0 => {
                    let (mut s2, mut t2) = (vec![0.0; s.len()], vec![0.0; th.len()]);
                    o.select(&mut s2, &mut t2).is_err()
                }
                1 => {
                    let mut t2 = vec![0.0; th.len()];
                    o.select_params(&s, &mut t2).is_err()
                }
                2 => {
                    // Rewards: mostly ordinary, sometimes from the pool.
                    let reward = if rng.below(4) == 0 {
                        pool[rng.below(pool.len())]
                    } else {
                        rng.uniform_in(-5.0, 5.0)
                    };
                    let r = o.tell(&s, &th, reward);
                    told += r.is_ok() as usize;
                    r.is_err()
                }
                3 => {
                    let mut t2 = vec![0.0; th.len()];
                    o.policy(&s, &mut t2).is_err()
                }
                _ => o.predict(&s, &th).is_err(),
            };
            if failed {
                assert_eq!(fingerprint(&mut o), before, "{strategy:?}");
            }
            assert!(o.trial_count() <= c.capacity);
        }
        assert!(
            told >= 5,
            "{strategy:?}: only {told} observations were accepted"
        );
    }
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
    let gpc = gp_config(&c);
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
        map_config
    );
}
