//! Quality of the inner search (issue 9): on recorded optimiser states, the
//! acquisition value the engine's inner search reaches, as a fraction of the
//! best value a search 20 times larger finds on the same prepared
//! acquisition.
//!
//! States: the observations after 10, 30 and 60 trials of ACES_20 runs on
//! the synthetic problem of `core/tests/synthetic_benchmark.rs` (2-D
//! context, 2-D parameters, unit boxes), seeds 0–3, stored in
//! `bench/data/inner_states.csv` (`bench --record-inner-states` rewrites
//! it). For each state and case an optimiser at the paper's settings is told
//! the observations and makes one selection through `select_scored`; the
//! configurations differ only in `inner_restarts`, so the refit, the
//! prepared acquisition and its common random numbers are the same, and run
//! r of every search is the same run (its own stream), so the larger search
//! contains the smaller.
//!
//! Prints, per case and restart count,
//! `inner case=<case> restarts=<r> quality=<median fraction>
//! evaluations=<n> ms=<median ms per selection> edge=<share>` where `edge`
//! is the share of states whose chosen context lies within 2 % of the
//! context box's boundary in some coordinate (ACES only; ES does not choose).

use crate::{Filter, median, paper, time_us};
use aces::{Config, Optimizer, Strategy};
use std::fmt::Write as _;

/// The recorded states, relative to the workspace root.
const STATES: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/data/inner_states.csv");

/// Restart counts measured.
const RESTARTS: [usize; 4] = [0, 2, 4, 8];
/// Runs of the reference search: 20 × those of the largest measured one.
const REFERENCE_RUNS: usize = 20 * (8 + 1);

/// The synthetic problem's reward (core/tests/synthetic_benchmark.rs).
fn reward(s: &[f64], th: &[f64]) -> f64 {
    let o = [0.2 + 0.6 * s[0], 0.8 - 0.5 * s[1]];
    let best = 2.0 * s[0] - s[1];
    let curvature = 4.0 + 4.0 * s[1];
    best - curvature * ((th[0] - o[0]).powi(2) + (th[1] - o[1]).powi(2))
}

/// The synthetic problem's boxes: the unit squares.
const UNIT_BOXES: [&[f64]; 4] = [&[0.0, 0.0], &[1.0, 1.0], &[0.0, 0.0], &[1.0, 1.0]];

/// (seed, trials, observations (s, θ, reward)).
type State = (u64, usize, Vec<([f64; 2], [f64; 2], f64)>);

/// Runs ACES_20 (the synthetic test's reduced Monte Carlo sizes) for 60
/// trials on seeds 0–3 and writes every observation with its seed and
/// index; states are the first 10, 30 and 60 rows of a seed.
pub fn record() {
    let mut out = String::from("seed,trial,s0,s1,theta0,theta1,reward\n");
    for seed in 0..4u64 {
        let c = Config {
            capacity: 60,
            n_contexts: 40,
            n_representers: 10,
            n_trial_points: 200,
            n_samples: 300,
            seed,
            ..paper(UNIT_BOXES, Strategy::Aces, 20)
        };
        let mut buffer = vec![0.0; Optimizer::required_len(&c).expect("valid")];
        let mut opt = Optimizer::new(&c, &mut buffer).expect("buffer");
        for trial in 0..60 {
            let (mut s, mut th) = ([0.0; 2], [0.0; 2]);
            opt.select(&mut s, &mut th).expect("select");
            let r = reward(&s, &th);
            opt.tell(&s, &th, r).expect("tell");
            // {:e} prints the shortest string that reads back the same bits.
            writeln!(
                out,
                "{seed},{trial},{:e},{:e},{:e},{:e},{:e}",
                s[0], s[1], th[0], th[1], r
            )
            .expect("string");
        }
    }
    std::fs::write(STATES, out).expect("write the states");
    println!("wrote {STATES}");
}

fn states() -> Vec<State> {
    let text = std::fs::read_to_string(STATES).expect("bench/data/inner_states.csv");
    let mut rows: Vec<(u64, [f64; 5])> = Vec::new();
    for line in text.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let v: Vec<f64> = f[2..7].iter().map(|x| x.parse().expect("number")).collect();
        rows.push((f[0].parse().expect("seed"), [v[0], v[1], v[2], v[3], v[4]]));
    }
    let mut out = Vec::new();
    for seed in 0..4u64 {
        let of_seed: Vec<_> = rows
            .iter()
            .filter(|(s, _)| *s == seed)
            .map(|(_, v)| ([v[0], v[1]], [v[2], v[3]], v[4]))
            .collect();
        for trials in [10, 30, 60] {
            out.push((seed, trials, of_seed[..trials].to_vec()));
        }
    }
    out
}

/// One scored selection on a state: (value, chosen context, µs).
fn selection(config: &Config, state: &State) -> (f64, [f64; 2], f64) {
    let mut c = *config;
    c.capacity = state.2.len() + 1;
    let mut buffer = vec![0.0; Optimizer::required_len(&c).expect("valid")];
    let mut opt = Optimizer::new(&c, &mut buffer).expect("buffer");
    for (s, th, r) in &state.2 {
        opt.tell(s, th, *r).expect("tell");
    }
    let (mut s, mut th) = ([0.0; 2], [0.0; 2]);
    let mut value = None;
    let us = time_us(|| value = opt.select_scored(&mut s, &mut th).expect("select"));
    (value.expect("a model-based selection"), s, us)
}

fn at_edge(s: &[f64; 2]) -> bool {
    s.iter().any(|v| *v < 0.02 || *v > 0.98)
}

pub fn run(filter: &Filter) {
    let cases = [
        ("aces1", Strategy::Aces, 1),
        ("aces20", Strategy::Aces, 20),
        ("es", Strategy::EntropySearch, 1),
    ];
    if !cases
        .iter()
        .any(|(n, ..)| filter.asks_for(&format!("inner_{n}")))
    {
        return;
    }
    let states = states();
    for (name, strategy, neighbours) in cases {
        if !filter.asks_for(&format!("inner_{name}")) {
            continue;
        }
        let base = paper(UNIT_BOXES, strategy, neighbours);
        let big = Config {
            inner_restarts: REFERENCE_RUNS - 1,
            ..base
        };
        let reference: Vec<(f64, [f64; 2], f64)> =
            states.iter().map(|st| selection(&big, st)).collect();
        let reference_edge = reference.iter().filter(|r| at_edge(&r.1)).count();
        println!(
            "inner case={name} reference restarts={} evaluations={} ms={:.1} edge={:.2} uninformative={}",
            REFERENCE_RUNS - 1,
            REFERENCE_RUNS * big.inner_evaluations,
            median(reference.iter().map(|r| r.2 / 1e3).collect()),
            reference_edge as f64 / states.len() as f64,
            reference.iter().filter(|r| r.0 <= 0.0).count(),
        );
        for restarts in RESTARTS {
            let c = Config {
                inner_restarts: restarts,
                ..base
            };
            let (mut fractions, mut times, mut edge) = (Vec::new(), Vec::new(), 0);
            for (st, (best, ..)) in states.iter().zip(&reference) {
                let (value, s, us) = selection(&c, st);
                assert!(value <= *best, "the reference contains this search");
                // A state whose acquisition is nowhere positive has nothing
                // to find (all samples agree on the maximiser); it counts as
                // fully solved.
                fractions.push(if *best > 0.0 { value / best } else { 1.0 });
                times.push(us / 1e3);
                edge += usize::from(at_edge(&s));
            }
            let edge = if strategy == Strategy::Aces {
                format!("{:.2}", edge as f64 / states.len() as f64)
            } else {
                "-".into()
            };
            println!(
                "inner case={name} restarts={restarts} quality={:.3} min={:.3} evaluations={} ms={:.1} edge={edge}",
                median(fractions.clone()),
                fractions.iter().copied().fold(f64::INFINITY, f64::min),
                (restarts + 1) * c.inner_evaluations,
                median(times),
            );
        }
    }
}
