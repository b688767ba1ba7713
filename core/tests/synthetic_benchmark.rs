//! A synthetic contextual problem without MuJoCo (issue 3): 2-D context,
//! 2-D parameters, an optimum θ*(s) and a best reward b(s) that both depend
//! on the context. Averaged over seeds, after 60 trials the C-REPS policy
//! learned from ACES_20's (and from ACES_local's) trials must have clearly
//! lower regret than the one learned from uniform random trials. Release
//! only (`make test`).
#![allow(clippy::expect_used)] // test helpers: a failed setup is a failed test

use aces::{Config, Optimizer, Strategy};

/// θ*(s): affine, so the affine C-REPS policy can represent it.
fn optimum(s: &[f64]) -> [f64; 2] {
    [0.2 + 0.6 * s[0], 0.8 - 0.5 * s[1]]
}

/// b(s): the best reward differs by 3 across the box (incommensurable tasks).
fn best(s: &[f64]) -> f64 {
    2.0 * s[0] - s[1]
}

fn curvature(s: &[f64]) -> f64 {
    4.0 + 4.0 * s[1]
}

fn reward(s: &[f64], th: &[f64]) -> f64 {
    let o = optimum(s);
    best(s) - curvature(s) * ((th[0] - o[0]).powi(2) + (th[1] - o[1]).powi(2))
}

/// Mean regret b(s) − R(s, π(s)) over a 4 × 4 grid of test contexts.
fn policy_regret(opt: &mut Optimizer<'_>) -> f64 {
    let mut sum = 0.0;
    for i in 0..4 {
        for j in 0..4 {
            let s = [(i as f64 + 0.5) / 4.0, (j as f64 + 0.5) / 4.0];
            let mut th = [0.0; 2];
            opt.policy(&s, &mut th).expect("policy");
            sum += best(&s) - reward(&s, &th);
        }
    }
    sum / 16.0
}

fn regret_after(strategy: Strategy, trials: usize, seed: u64) -> f64 {
    let mut c =
        Config::paper(&[0.0, 0.0], &[1.0, 1.0], &[0.0, 0.0], &[1.0, 1.0], strategy).expect("valid");
    // ACES_20 at reduced Monte Carlo sizes, to keep the test short
    // (ACES_local keeps its default 10 representers, on 200 trial points).
    c.capacity = trials;
    c.n_contexts = 40;
    c.n_representers = 10;
    c.n_trial_points = 200;
    c.n_samples = 300;
    c.seed = seed;
    let mut buffer = vec![0.0; Optimizer::required_len(&c).expect("valid")];
    let mut opt = Optimizer::new(&c, &mut buffer).expect("buffer");
    for _ in 0..trials {
        let (mut s, mut th) = ([0.0; 2], [0.0; 2]);
        opt.select(&mut s, &mut th).expect("select");
        opt.tell(&s, &th, reward(&s, &th)).expect("tell");
    }
    policy_regret(&mut opt)
}

/// Mean regrets (strategy, Random) over 6 seeds after 60 trials.
fn mean_regrets(strategy: Strategy, name: &str) -> (f64, f64) {
    let seeds = 6;
    let mut active = 0.0;
    let mut random = 0.0;
    for seed in 0..seeds {
        let a = regret_after(strategy, 60, seed);
        let r = regret_after(Strategy::Random, 60, seed);
        println!("seed {seed}: {name} regret {a:.4}, Random regret {r:.4}");
        active += a / seeds as f64;
        random += r / seeds as f64;
    }
    println!("mean: {name} {active:.4}, Random {random:.4}");
    (active, random)
}

/// A test that `strategy`'s mean policy regret after 60 trials is under
/// half Random's; minutes in a debug build, so run in release.
macro_rules! clearly_below_random {
    ($test:ident, $strategy:expr, $name:literal) => {
        #[test]
        #[cfg_attr(
            debug_assertions,
            ignore = "minutes in a debug build; run in release (make test)"
        )]
        fn $test() {
            let (active, random) = mean_regrets($strategy, $name);
            assert!(
                active < 0.5 * random,
                "{} {active} vs Random {random}",
                $name
            );
        }
    };
}

clearly_below_random!(
    aces_20_policy_regret_is_clearly_below_random_after_60_trials,
    Strategy::Aces,
    "ACES_20"
);
clearly_below_random!(
    aces_local_policy_regret_is_clearly_below_random_after_60_trials,
    Strategy::AcesLocal,
    "ACES_local"
);
