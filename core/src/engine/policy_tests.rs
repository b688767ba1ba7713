//! Tests of the three policy kinds (`engine::policy`).

use super::tests::{fingerprint, reward, run, small, small_holding, with_optimizer};
use super::*;
use crate::acquisition::contexts::space_filling;
use crate::gp::KernelKind;
use crate::policy::PolicyKind;
use crate::policy::creps::{self, CrepsConfig, Samples};
use crate::policy::{SYNTHETIC_CONTEXTS, SYNTHETIC_PARAMS};
use std::vec;
use std::vec::Vec;

const KINDS: [PolicyKind; 3] = [PolicyKind::Creps, PolicyKind::Model, PolicyKind::CrepsModel];
const STRATEGIES: [Strategy; 4] = [
    Strategy::Random,
    Strategy::Ucb,
    Strategy::EntropySearch,
    Strategy::Aces,
];

/// One context s ∈ [0, 1], parameters θ ∈ [0, 1]², UCB, fixed
/// hyperparameters (ℓ = 0.7, σ² = 0.25, σ_n² = 1e-6), 100 inner evaluations.
fn one_context(kernel: KernelKind) -> Config {
    let mut c = Config::paper(&[0.0], &[1.0], &[0.0, 0.0], &[1.0, 1.0], Strategy::Ucb).unwrap();
    c.capacity = 60;
    c.kernel = kernel;
    c.refit = Refit::Fixed;
    let mut h = Hyperparameters {
        length_scales: [0.7; MAX_DIM],
        signal_variance: 0.25,
        noise_variance: 1e-6,
    };
    h.length_scales[3..].fill(1.0);
    c.hyperparameters = Some(h);
    c
}

/// The best point of a (g + 1)² grid over the parameter box of μ(s, ·).
fn grid_argmax(o: &mut Optimizer<'_>, s: &[f64], g: usize) -> (f64, [f64; 2]) {
    let mut best = (f64::NEG_INFINITY, [0.0; 2]);
    for i in 0..=g {
        for j in 0..=g {
            let th = [i as f64 / g as f64, j as f64 / g as f64];
            let m = o.predict(s, &th).unwrap().0;
            if m > best.0 {
                best = (m, th);
            }
        }
    }
    best
}

#[test]
fn the_model_policy_finds_the_maximiser_of_a_quadratic_through_its_mean() {
    // R(s, θ) = −(θ₀ − 0.3 − 0.4 s)² − 0.5 (θ₁ − 0.6)²: maximiser
    // θ*(s) = (0.3 + 0.4 s, 0.6), inside the box for every s; the smooth
    // kernel suits it.
    let f = |s: f64, th: [f64; 2]| -(th[0] - 0.3 - 0.4 * s).powi(2) - 0.5 * (th[1] - 0.6).powi(2);
    let c = one_context(KernelKind::SquaredExponential);
    with_optimizer(&c, |o| {
        let mut rng = Rng::new(4, 0);
        for _ in 0..60 {
            let (s, th) = (rng.uniform(), [rng.uniform(), rng.uniform()]);
            o.tell(&[s], &th, f(s, th)).unwrap();
        }
        for s in [0.1, 0.5, 0.9] {
            let mut th = [0.0; 2];
            o.policy_of(PolicyKind::Model, &[s], &mut th).unwrap();
            let (grid_best, grid_th) = grid_argmax(o, &[s], 100);
            let m = o.predict(&[s], &th).unwrap().0;
            // The refinement converges below the grid's spacing of 0.01: at
            // least the grid's best up to rounding, within two spacings of
            // its point.
            assert!(m >= grid_best - 1e-12, "s {s}: {m} vs {grid_best}");
            assert!(
                (th[0] - grid_th[0]).abs() < 0.02 && (th[1] - grid_th[1]).abs() < 0.02,
                "s {s}: {th:?} vs grid {grid_th:?}"
            );
            // 60 noise-free samples: the mean's maximiser lies within 0.01
            // of the quadratic's (measured: 0.005).
            let want = [0.3 + 0.4 * s, 0.6];
            assert!(
                (th[0] - want[0]).abs() < 0.01 && (th[1] - want[1]).abs() < 0.01,
                "s {s}: {th:?} vs θ* {want:?}"
            );
        }
    });
}

#[test]
fn the_model_policy_is_at_least_as_good_in_the_mean_as_a_dense_grid() {
    // A multimodal mean: a wavy function seen at 12 random points.
    let f = |s: f64, a: f64, b: f64| (3.0 * a + s).sin() * (2.0 * b - s).cos() + 0.5 * a;
    let mut c = one_context(KernelKind::Matern52);
    c.hyperparameters = None;
    for seed in 0..4 {
        with_optimizer(&c, |o| {
            let mut rng = Rng::new(seed, 0);
            for _ in 0..12 {
                let (s, a, b) = (rng.uniform(), rng.uniform(), rng.uniform());
                o.tell(&[s], &[a, b], f(s, a, b)).unwrap();
            }
            for s in [0.0, 0.3, 0.7, 1.0] {
                let mut th = [0.0; 2];
                o.policy_of(PolicyKind::Model, &[s], &mut th).unwrap();
                let m = o.predict(&[s], &th).unwrap().0;
                let (grid_best, _) = grid_argmax(o, &[s], 200);
                // Tolerance: the refinement's own rounding (|μ| ~ 1).
                assert!(
                    m >= grid_best - 1e-9,
                    "seed {seed} s {s}: {m} vs grid {grid_best}"
                );
            }
        });
    }
}

#[test]
fn creps_model_weights_are_a_creps_fit_of_its_predicted_samples() {
    for strategy in [Strategy::Ucb, Strategy::Random] {
        let c = Config {
            policy: PolicyKind::CrepsModel,
            ..small(strategy)
        };
        with_optimizer(&c, |o| {
            run(o, 9);
            let mut th = [0.0; 2];
            o.policy(&[0.4, -0.2], &mut th).unwrap();
            // The documented data set, rebuilt with the GP's reference
            // prediction (the O(n²) solve rather than α).
            let (ds, dp, m) = (2, 2, SYNTHETIC_CONTEXTS * SYNTHETIC_PARAMS);
            let mut rng = Rng::new(c.seed, stream(9, 4));
            let mut lattice = vec![0.0; SYNTHETIC_CONTEXTS * ds];
            space_filling(
                &[0.0, -1.0],
                &[1.0, 1.0],
                SYNTHETIC_CONTEXTS,
                &mut rng,
                &mut lattice,
            )
            .unwrap();
            let (mut s, mut t, mut r) = (Vec::new(), Vec::new(), Vec::new());
            for i in 0..m {
                let si = &lattice[(i / SYNTHETIC_PARAMS) * ds..][..ds];
                let ti = [rng.uniform_in(0.0, 2.0), rng.uniform_in(0.0, 1.0)];
                r.push(o.predict(si, &ti).unwrap().0);
                s.extend_from_slice(si);
                t.extend_from_slice(&ti);
            }
            let cfg = CrepsConfig::default();
            let mut work = vec![0.0; cfg.required_len(m, ds, dp)];
            let mut w = vec![0.0; dp * (1 + ds)];
            let report =
                creps::fit(&Samples::new(&s, &t, &r, ds, dp), &cfg, &mut work, &mut w).unwrap();
            // The reweighting keeps many more samples than the policy has
            // coefficients (measured: 110 and 133 of 500).
            assert!(report.effective_samples > 4.0 * (dp * (1 + ds)) as f64);
            // Rewards equal to rounding (1e-15 relative) move the dual's
            // minimum and so W by far less than 1e-9.
            for (a, b) in o.model_policy_weights.iter().zip(&w) {
                assert!(
                    (a - b).abs() < 1e-9 * (1.0 + b.abs()),
                    "{strategy:?}: {a} vs {b}"
                );
            }
            let mut want = [0.0; 2];
            creps::evaluate(&w, &[0.4, -0.2], &[0.0, 0.0], &[2.0, 1.0], &mut want).unwrap();
            for k in 0..2 {
                assert!(
                    (th[k] - want[k]).abs() < 1e-9,
                    "{strategy:?}: {th:?} vs {want:?}"
                );
            }
        });
    }
}

#[test]
fn the_creps_policy_is_a_creps_fit_of_the_observed_trials_in_both_shapes() {
    // One context and two parameters, then two contexts and one parameter:
    // the trials' joint inputs split at context_dim either way.
    let two_one =
        Config::paper(&[0.0, -1.0], &[1.0, 1.0], &[0.0], &[2.0], Strategy::Random).unwrap();
    for c in [one_context(KernelKind::Matern52), two_one] {
        let c = Config {
            strategy: Strategy::Random,
            policy: PolicyKind::Creps,
            ..c
        };
        let (ds, dp) = (c.context_dim, c.param_dim);
        with_optimizer(&c, |o| {
            // The trials as the caller saw them, with a reward of any shape.
            let shaped = |s: &[f64], t: &[f64]| -> f64 {
                let target = 0.5 + 0.3 * s.iter().sum::<f64>();
                -t.iter().map(|v| (v - target).powi(2)).sum::<f64>()
            };
            let (mut s, mut t, mut r) = (Vec::new(), Vec::new(), Vec::new());
            for _ in 0..12 {
                let (mut si, mut ti) = (vec![0.0; ds], vec![0.0; dp]);
                o.select(&mut si, &mut ti).unwrap();
                let ri = shaped(&si, &ti);
                o.tell(&si, &ti, ri).unwrap();
                r.push(ri);
                s.extend_from_slice(&si);
                t.extend_from_slice(&ti);
            }
            let cfg = CrepsConfig::default();
            let mut work = vec![0.0; cfg.required_len(12, ds, dp)];
            let mut w = vec![0.0; dp * (1 + ds)];
            creps::fit(&Samples::new(&s, &t, &r, ds, dp), &cfg, &mut work, &mut w).unwrap();
            let context = vec![0.3; ds];
            let (mut got, mut want) = (vec![0.0; dp], vec![0.0; dp]);
            o.policy(&context, &mut got).unwrap();
            let (lower, upper) = (&c.param_lower[..dp], &c.param_upper[..dp]);
            creps::evaluate(&w, &context, lower, upper, &mut want).unwrap();
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&got), bits(&want), "{ds} + {dp}");
            // The readings through the model take either shape as well.
            for kind in [PolicyKind::Model, PolicyKind::CrepsModel] {
                let mut theta = vec![f64::NAN; dp];
                o.policy_of(kind, &context, &mut theta).unwrap();
                assert!(
                    (0..dp).all(|k| lower[k] <= theta[k] && theta[k] <= upper[k]),
                    "{kind:?}, {ds} + {dp}: {theta:?}"
                );
            }
        });
    }
}

/// Reads every kind's policy at two contexts.
fn read_all(o: &mut Optimizer<'_>) -> Vec<u64> {
    let mut bits = Vec::new();
    for kind in KINDS {
        for s in [[0.2, -0.5], [0.9, 0.7]] {
            let mut th = [0.0; 2];
            o.policy_of(kind, &s, &mut th).unwrap();
            bits.extend(th.map(f64::to_bits));
        }
    }
    bits
}

#[test]
fn a_policy_read_never_changes_the_next_selection() {
    for strategy in STRATEGIES {
        let c = small_holding(strategy, 8);
        let len = Optimizer::required_len(&c).unwrap();
        let (mut ma, mut mb) = (vec![0.0; len], vec![0.0; len]);
        let mut read = Optimizer::new(&c, &mut ma).unwrap();
        let mut plain = Optimizer::new(&c, &mut mb).unwrap();
        for _ in 0..7 {
            let (a, b) = (run(&mut read, 1), run(&mut plain, 1));
            assert_eq!(a, b, "{strategy:?}");
            read_all(&mut read);
        }
        let mut th = [0.0; 2];
        let (mut ta, mut tb) = ([0.0; 2], [0.0; 2]);
        read.select_params(&[0.5, 0.5], &mut ta).unwrap();
        plain.select_params(&[0.5, 0.5], &mut tb).unwrap();
        assert_eq!(ta.map(f64::to_bits), tb.map(f64::to_bits), "{strategy:?}");
        if strategy == Strategy::Random {
            // Its model reads fitted the hyperparameters: the selections
            // above did not notice.
            assert_eq!(read.counters.fitted_trials, 7);
            assert_eq!(plain.counters.fitted_trials, 0);
            assert_ne!(fingerprint(&mut read), fingerprint(&mut plain));
        } else {
            assert_eq!(
                fingerprint(&mut read),
                fingerprint(&mut plain),
                "{strategy:?}"
            );
            let save = |o: &Optimizer<'_>| {
                let mut bytes = vec![0u8; o.checkpoint_len()];
                o.save(&mut bytes).unwrap();
                bytes
            };
            assert_eq!(save(&read), save(&plain), "{strategy:?}");
        }
        // The Creps read after all that equals the plain one's.
        read.policy_of(PolicyKind::Creps, &[0.3, 0.1], &mut th)
            .unwrap();
        let mut other = [0.0; 2];
        plain
            .policy_of(PolicyKind::Creps, &[0.3, 0.1], &mut other)
            .unwrap();
        assert_eq!(th.map(f64::to_bits), other.map(f64::to_bits));
    }
}

#[test]
fn policy_reads_the_configured_kind_and_policy_of_any_kind() {
    let base = small(Strategy::Ucb);
    // Every kind's reads on one run, from policy_of.
    let all = with_optimizer(&base, |o| {
        run(o, 8);
        read_all(o)
    });
    for (k, kind) in KINDS.into_iter().enumerate() {
        let c = Config {
            policy: kind,
            ..base
        };
        with_optimizer(&c, |o| {
            run(o, 8);
            for (j, s) in [[0.2, -0.5], [0.9, 0.7]].iter().enumerate() {
                let (mut a, mut b) = ([0.0; 2], [0.0; 2]);
                o.policy(s, &mut a).unwrap();
                o.policy_of(kind, s, &mut b).unwrap();
                assert_eq!(a.map(f64::to_bits), b.map(f64::to_bits), "{kind:?}");
                let i = 4 * k + 2 * j;
                assert_eq!(a.map(f64::to_bits), [all[i], all[i + 1]], "{kind:?}");
                assert!((0.0..=2.0).contains(&a[0]) && (0.0..=1.0).contains(&a[1]));
            }
        });
    }
    // The kinds differ from each other on this run.
    assert_ne!(all[0..4], all[4..8]);
    assert_ne!(all[4..8], all[8..12]);
    assert_ne!(all[0..4], all[8..12]);
}

#[test]
fn random_with_a_model_policy_refits_when_due_and_finds_the_optimum() {
    let c = Config {
        capacity: 30,
        policy: PolicyKind::Model,
        ..small(Strategy::Random)
    };
    with_optimizer(&c, |o| {
        run(o, 25);
        let before = o.hyperparameters();
        let (s, mut th) = ([0.5, 0.4], [0.0; 2]);
        o.policy(&s, &mut th).unwrap();
        assert_eq!(o.counters.fitted_trials, 25);
        assert_ne!(o.hyperparameters(), before);
        // The reward's maximiser is θ* = (0.5 + s₀, 0.5 + 0.3 s₁) = (1, 0.62);
        // 25 uniform trials locate it within 0.1.
        assert!(
            (th[0] - 1.0).abs() < 0.1 && (th[1] - 0.62).abs() < 0.1,
            "{th:?}"
        );
        // Not due again without new trials: a second read changes nothing.
        let state = fingerprint(o);
        let mut again = [0.0; 2];
        o.policy(&s, &mut again).unwrap();
        assert_eq!(again, th);
        assert_eq!(fingerprint(o), state);
    });
    // Fixed hyperparameters are never refitted.
    let fixed = Config {
        refit: Refit::Fixed,
        ..c
    };
    with_optimizer(&fixed, |o| {
        run(o, 10);
        let before = fingerprint(o);
        let mut th = [0.0; 2];
        o.policy(&[0.5, 0.4], &mut th).unwrap();
        assert_eq!(fingerprint(o), before);
    });
}

#[test]
fn bad_policy_reads_are_refused_and_change_nothing() {
    for strategy in [Strategy::Random, Strategy::Ucb] {
        for kind in KINDS {
            with_optimizer(&small(strategy), |o| {
                let mut th = [7.0; 2];
                assert_eq!(
                    o.policy_of(kind, &[0.5, 0.0], &mut th),
                    Err(Error::NoObservations)
                );
                run(o, 6);
                let before = fingerprint(o);
                let bad: [(&[f64], usize, Error); 5] = [
                    (&[0.5, f64::NAN], 2, Error::NonFinite),
                    (&[0.5, 1.5], 2, Error::OutOfBounds),
                    (&[-0.1, 0.0], 2, Error::OutOfBounds),
                    (
                        &[0.5],
                        2,
                        Error::DimensionMismatch {
                            expected: 2,
                            found: 1,
                        },
                    ),
                    (
                        &[0.5, 0.0],
                        3,
                        Error::DimensionMismatch {
                            expected: 2,
                            found: 3,
                        },
                    ),
                ];
                for (s, len, e) in bad {
                    let mut out = [7.0; 3];
                    assert_eq!(o.policy_of(kind, s, &mut out[..len]), Err(e));
                    assert_eq!(out, [7.0; 3], "{strategy:?} {kind:?}");
                    assert_eq!(fingerprint(o), before, "{strategy:?} {kind:?}");
                }
            });
        }
    }
}

#[test]
fn the_model_caches_are_recomputed_only_when_the_model_changes() {
    with_optimizer(&small(Strategy::Ucb), |o| {
        run(o, 7);
        let mut th = [0.0; 2];
        o.policy_of(PolicyKind::CrepsModel, &[0.5, 0.0], &mut th)
            .unwrap();
        let stamp = o.model_policy_stamp;
        assert!(stamp.is_some() && o.mean_stamp == stamp);
        // Poisoned caches stay poisoned until the model changes.
        o.model_policy_weights[0] = 123.0;
        o.mean_weights[0] += 1.0;
        let alpha0 = o.mean_weights[0];
        o.policy_of(PolicyKind::CrepsModel, &[0.5, 0.0], &mut th)
            .unwrap();
        o.policy_of(PolicyKind::Model, &[0.5, 0.0], &mut th)
            .unwrap();
        assert_eq!(o.model_policy_weights[0], 123.0);
        assert_eq!(o.mean_weights[0], alpha0);
        // A new trial changes the model: both are recomputed.
        o.tell(&[0.1, 0.1], &[1.0, 0.5], reward(&[0.1, 0.1], &[1.0, 0.5]))
            .unwrap();
        o.policy_of(PolicyKind::CrepsModel, &[0.5, 0.0], &mut th)
            .unwrap();
        assert_ne!(o.model_policy_weights[0], 123.0);
        assert_ne!(o.mean_weights[0], alpha0);
        assert_ne!(o.model_policy_stamp, stamp);
        // So do new hyperparameters at the same trial count.
        let fresh = o.model_policy_stamp;
        let mut h = o.gp.standardised_hyperparameters();
        h.length_scales[0] *= 1.5;
        o.gp.set_standardised_hyperparameters(&h).unwrap();
        o.policy_of(PolicyKind::CrepsModel, &[0.5, 0.0], &mut th)
            .unwrap();
        assert_ne!(o.model_policy_stamp, fresh);
    });
}
