//! Where the active strategies put their contexts (issue 9): the edge share,
//! the fraction of the strategy's chosen contexts (the trials after the
//! uniform initial ones) within 10 % of a side's width of the context box's
//! edge; uniform draws give 1 − 0.8² = 0.36 in 2-D. The paper (§IV) reports
//! that ACES_1 samples more often near the boundary and ACES_20 avoids it.
//!
//! Task: the throw-like reward of the golden tests on the COMPI boxes, the
//! paper's settings, seeds 0..SEEDS, 40 trials per run (or the trial count
//! given). Prints `edges case=<strategy> seed=<s> chosen=<n> share=<x>` per
//! run and `seed=all` pooled.
//!
//! To tell the acquisition's preference from the inner optimiser's reach
//! (CMA-ES from the box centre, step 0.1, 100 evaluations), `<strategy>_grid`
//! is the same share for the context of the grid maximum of the
//! acquisition (10 × 10 contexts × 12 × 12 θ, cell centres: the grid's own
//! edge share is 0.36) over each run's model after every 10 trials.
//!
//! Minutes of work, so it runs only when asked for by name:
//! `bench edge_share [trials]`.

use crate::{Filter, paper};
use aces::acquisition::{Aces, AcesConfig};
use aces::gp::{Gp, GpConfig, Hyperparameters};
use aces::optimise::Bounds;
use aces::{Config, Optimizer, Strategy};

const CONTEXT_LOWER: [f64; 2] = [1.0, -1.0];
const CONTEXT_UPPER: [f64; 2] = [2.5, 1.0];
const PARAM_LOWER: [f64; 2] = [0.4, -1.57];
const PARAM_UPPER: [f64; 2] = [2.0, 1.57];

/// Runs per strategy.
const SEEDS: u64 = 4;
/// Share of a side's width that counts as near its edge.
const EDGE: f64 = 0.1;

/// The throw-like reward of `core/tests/golden.rs`: the best τ falls with
/// the distance, the best g0 follows the bearing, the best reward falls
/// with the distance (incommensurable contexts).
fn reward(s: &[f64], th: &[f64]) -> f64 {
    let distance = s[0].hypot(s[1]);
    let tau = 2.2 - 0.7 * distance;
    let g0 = s[1].atan2(s[0]);
    -0.3 * distance - 2.0 * (th[0] - tau).powi(2) - (th[1] - g0).powi(2)
}

fn near_edge(s: &[f64; 2]) -> bool {
    (0..2).any(|k| {
        let w = CONTEXT_UPPER[k] - CONTEXT_LOWER[k];
        s[k] - CONTEXT_LOWER[k] < EDGE * w || CONTEXT_UPPER[k] - s[k] < EDGE * w
    })
}

/// Counts of contexts near the edge among those counted.
#[derive(Clone, Copy, Default)]
struct Share {
    near: usize,
    all: usize,
}

impl Share {
    fn add(&mut self, s: &[f64; 2]) {
        self.all += 1;
        self.near += usize::from(near_edge(s));
    }
    fn merge(&mut self, o: Share) {
        self.near += o.near;
        self.all += o.all;
    }
    fn print(&self, case: &str, seed: &str) {
        let share = self.near as f64 / self.all.max(1) as f64;
        println!(
            "edges case={case} seed={seed} chosen={} share={share:.3}",
            self.all
        );
    }
}

/// Cell centres of a g-point grid over [lo, hi].
fn cell(lo: f64, hi: f64, i: usize, g: usize) -> f64 {
    lo + (hi - lo) * (i as f64 + 0.5) / g as f64
}

/// The context of the grid maximum of the acquisition `config` (ACES_1 or
/// ACES_local at the engine's sizes) over a GP of `data` under `h`.
fn grid_argmax(config: &Config, data: &[[f64; 5]], h: &Hyperparameters) -> [f64; 2] {
    let (lower, upper) = ([1.0, -1.0, 0.4, -1.57], [2.5, 1.0, 2.0, 1.57]);
    let gpc = GpConfig::new(&lower, &upper, data.len()).expect("valid bench config");
    let mut gp_buf = vec![0.0; Gp::required_len(&gpc).expect("valid bench config")];
    let mut gp = Gp::new(&gpc, &mut gp_buf[..]).expect("buffer sized by required_len");
    for row in data {
        gp.add(&row[..4], row[4]).expect("in-box trial");
    }
    gp.set_hyperparameters(h)
        .expect("the run's hyperparameters");
    let local = config.strategy == Strategy::AcesLocal;
    let a = AcesConfig {
        context_dim: 2,
        param_dim: 2,
        capacity: data.len(),
        n_contexts: if local { 1 } else { config.n_contexts },
        n_representers: if local {
            config.n_local_representers
        } else {
            config.n_representers
        },
        n_trial_points: if local {
            config.local_trial_points()
        } else {
            config.n_trial_points
        },
        n_samples: config.n_samples,
        n_outcomes: config.n_outcomes,
        n_neighbours: 1,
        threads: 1,
        sample_precision: config.sample_precision,
    };
    let mut buf = vec![0.0; a.required_len().expect("valid bench config")];
    let mut acq = Aces::new(&a, &mut buf).expect("buffer sized by required_len");
    let stream = data.len() as u64;
    let params = Bounds::new(&PARAM_LOWER, &PARAM_UPPER).expect("valid box");
    if local {
        acq.begin_local(&gp, params, config.seed, stream)
    } else {
        let contexts = Bounds::new(&CONTEXT_LOWER, &CONTEXT_UPPER).expect("valid box");
        acq.begin(&gp, contexts, params, config.seed, stream)
    }
    .expect("begin");
    let (gs, gt) = (10, 12);
    let mut best = (f64::NEG_INFINITY, [0.0; 2]);
    // Context outer, θ inner: ACES_local prepares each context once.
    for i in 0..gs * gs {
        let s = [
            cell(CONTEXT_LOWER[0], CONTEXT_UPPER[0], i / gs, gs),
            cell(CONTEXT_LOWER[1], CONTEXT_UPPER[1], i % gs, gs),
        ];
        for j in 0..gt * gt {
            let x = [
                s[0],
                s[1],
                cell(PARAM_LOWER[0], PARAM_UPPER[0], j / gt, gt),
                cell(PARAM_LOWER[1], PARAM_UPPER[1], j % gt, gt),
            ];
            let v = acq.value(&gp, &x).unwrap_or(f64::NEG_INFINITY);
            if v > best.0 {
                best = (v, s);
            }
        }
    }
    best.1
}

/// Shares of one run: the strategy-chosen contexts, and the grid maxima of
/// the acquisition after every 10 trials.
fn run(config: &Config, trials: usize) -> (Share, Share) {
    let mut buffer = vec![0.0; Optimizer::required_len(config).expect("valid bench config")];
    let mut opt = Optimizer::new(config, &mut buffer).expect("buffer sized by required_len");
    let (mut chosen, mut grid) = (Share::default(), Share::default());
    let mut data = Vec::new();
    for i in 0..trials {
        let (mut s, mut th) = ([0.0; 2], [0.0; 2]);
        opt.select(&mut s, &mut th).expect("selection");
        let r = reward(&s, &th);
        opt.tell(&s, &th, r).expect("in-box trial");
        data.push([s[0], s[1], th[0], th[1], r]);
        if i >= config.initial_random {
            chosen.add(&s);
        }
        if (i + 1) % 10 == 0 {
            let h = opt.hyperparameters().expect("finite hyperparameters");
            grid.add(&grid_argmax(config, &data, &h));
        }
    }
    (chosen, grid)
}

pub fn run_cases(filter: &Filter) {
    if !filter.names("edge_share") {
        return;
    }
    let trials = filter.trial_count().unwrap_or(40);
    for (name, strategy, neighbours) in [
        ("aces1", Strategy::Aces, 1),
        ("aceslocal", Strategy::AcesLocal, 1),
    ] {
        let (mut chosen, mut grid) = (Share::default(), Share::default());
        for seed in 0..SEEDS {
            let boxes = [
                &CONTEXT_LOWER[..],
                &CONTEXT_UPPER,
                &PARAM_LOWER,
                &PARAM_UPPER,
            ];
            let c = Config {
                capacity: trials,
                seed,
                ..paper(boxes, strategy, neighbours)
            };
            let (c_run, g_run) = run(&c, trials);
            c_run.print(name, &seed.to_string());
            chosen.merge(c_run);
            grid.merge(g_run);
        }
        chosen.print(name, "all");
        grid.print(&format!("{name}_grid"), "all");
    }
}
