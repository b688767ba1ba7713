//! A short statistical check on COMPI (issue 5): at a small budget, over a
//! few seeds, ACES_20 and BO-CPS-UCB learn better upper-level policies than
//! Random. ACES runs with fewer Monte Carlo samples, representer candidates
//! and contexts than the paper, so that the check stays fast in a debug
//! build; the paper's sizes are what the `experiment` binary runs.

use std::fs;

use sim::experiment::compi::Compi;
use sim::experiment::engine::EngineLearners;
use sim::experiment::pipeline::{self, RunSettings};
use sim::experiment::summary::curve;
use sim::experiment::{ExperimentInfo, Method, OptimumSearch, Protocol, Readout};

const LIGHT: EngineLearners = EngineLearners {
    adjust: |c| {
        c.n_contexts = 20;
        c.n_trial_points = 100;
        c.n_samples = 200;
        c.inner_evaluations = 60;
    },
    ..EngineLearners::PAPER
};

#[test]
fn aces_20_and_bo_cps_ucb_beat_random_after_30_episodes_over_3_seeds() {
    let out = std::env::temp_dir().join(format!("aces-statistics-{}", std::process::id()));
    let _ = fs::remove_dir_all(&out);
    let settings = RunSettings {
        protocol: Protocol {
            runs: 3,
            episodes: 30,
            eval_every: 30,
            seed: 0,
            test_grid: 4,
        },
        methods: vec![Method::Random, Method::BoCpsUcb, Method::Aces20],
        runs: 0..3,
        out: out.clone(),
        cache_dir: None,
        // Only the rewards are compared here, so a coarse search will do.
        search: OptimumSearch {
            grid: 9,
            refine_grid: 3,
            refinements: 1,
        },
        threads: None,
        progress: false,
        resume: false,
    };
    pipeline::run(&settings, &Compi::paper, &LIGHT).unwrap();
    let info = ExperimentInfo::read(&out).unwrap();
    let records = sim::experiment::output::read_runs(&out.join("runs"), &info).unwrap();
    // The paper's policy: C-REPS on the observed trials.
    let final_reward = |m| curve(&records, m, Readout::Creps).last().unwrap().reward;
    let (random, random_se) = final_reward(Method::Random);
    for method in [Method::BoCpsUcb, Method::Aces20] {
        let (mean, se) = final_reward(method);
        // Better by more than the two standard errors combined.
        let margin = 2.0 * (se.unwrap().powi(2) + random_se.unwrap().powi(2)).sqrt();
        assert!(
            mean - random > margin,
            "{method}: {mean:.4} ± {:.4} against Random {random:.4} ± {:.4}",
            se.unwrap(),
            random_se.unwrap()
        );
    }
    fs::remove_dir_all(&out).unwrap();
}
