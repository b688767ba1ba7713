//! Quality of the inner search (issue 9): on recorded optimiser states, the
//! acquisition value the engine's inner search reaches, as a fraction of the
//! best value a search at least 20 times larger finds on the same prepared
//! acquisition. The reference's values are stored in
//! `bench/data/inner_reference.csv` (`bench --record-inner-reference`
//! recomputes them, about half an hour; needed after a change of the
//! library's bits, which the golden digests would show), so that a
//! measurement costs only the searches measured.
//!
//! States: the observations after 10, 30 and 60 trials of ACES_20 runs on
//! the synthetic problem of `core/tests/synthetic_benchmark.rs` (2-D
//! context, 2-D parameters, unit boxes), seeds 0–3, stored in
//! `bench/data/inner_states.csv` (`bench --record-inner-states` rewrites
//! it). For each state and case an optimiser at the paper's settings is told
//! the observations and makes one selection through `select_scored`; the
//! configurations differ only in `inner_restarts` and `inner_evaluations`
//! (per run), so the refit, the prepared acquisition and its common random
//! numbers are the same, run r of every search is the same run (its own
//! stream), and a run's first evaluations are those of a shorter run (CMA-ES
//! draws its candidates in the same order whatever the budget), so the
//! reference, 180 runs of the longest budget, contains every search
//! measured.
//!
//! Prints, per case, restart count and budget per run (`make bench`: the
//! paper's and the recommended search, labelled `settings=paper` and
//! `settings=recommended`; `make bench-inner`: the grid),
//! `inner case=<case> restarts=<r> per_run=<e> quality=<median fraction>
//! min=<worst state> evaluations=<(r + 1) e> ms=<median ms per selection>
//! edge=<share>` where `edge` is the share of states whose chosen context
//! lies within 2 % of the context box's boundary in some coordinate (ACES
//! only; ES does not choose).

use crate::{Filter, median, paper, time_us};
use aces::{
    Config, Optimizer, RECOMMENDED_INNER_EVALUATIONS, RECOMMENDED_INNER_RESTARTS, Strategy,
};
use std::fmt::Write as _;

/// The recorded states, relative to the workspace root.
const STATES: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/data/inner_states.csv");
/// The reference search's value on every state of every case.
const REFERENCE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/data/inner_reference.csv");

/// Restart counts measured.
const RESTARTS: [usize; 5] = [0, 2, 4, 6, 8];
/// Evaluations per CMA-ES run measured: the paper's 100, and twice that.
const PER_RUN: [usize; 2] = [100, 200];
/// Runs of the reference search: 20 × those of the largest measured one,
/// each with the largest budget per run.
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

/// UCB's inner search (DIRECT with the budget, then the L-BFGS
/// refinement) against the same search with 20 times the budget. UCB
/// values can be negative, so the shortfall is measured as a gap in units
/// of the state's reward range (max − min of its observations); prints
/// `inner case=ucb per_run=<e> gap=<median> max_gap=<worst state>
/// solved=<share of states within 1e-9 of the range> ms=<median>`.
fn run_ucb(states: &[State]) {
    let base = paper(UNIT_BOXES, Strategy::Ucb, 1);
    let big = Config {
        inner_evaluations: 20 * base.inner_evaluations,
        ..base
    };
    let (mut gaps, mut times) = (Vec::new(), Vec::new());
    for st in states {
        let (best, ..) = selection(&big, st);
        let (value, _, us) = selection(&base, st);
        let rewards = st.2.iter().map(|o| o.2);
        let range = rewards.clone().fold(f64::NEG_INFINITY, f64::max)
            - rewards.fold(f64::INFINITY, f64::min);
        // The larger search need not contain the smaller (the refinement
        // starts elsewhere): a better small search is no gap.
        gaps.push((best - value).max(0.0) / range);
        times.push(us / 1e3);
    }
    let solved = gaps.iter().filter(|g| **g <= 1e-9).count();
    println!(
        "inner case=ucb per_run={} gap={:.2e} max_gap={:.2e} solved={:.2} ms={:.2}",
        base.inner_evaluations,
        median(gaps.clone()),
        gaps.iter().copied().fold(0.0, f64::max),
        solved as f64 / states.len() as f64,
        median(times),
    );
}

/// The cases: name, strategy, N_nn.
const CASES: [(&str, Strategy, usize); 3] = [
    ("aces1", Strategy::Aces, 1),
    ("aces20", Strategy::Aces, 20),
    ("es", Strategy::EntropySearch, 1),
];

/// The reference search of a case: [`REFERENCE_RUNS`] runs of the largest
/// budget per run.
fn reference_config(base: &Config) -> Config {
    Config {
        inner_restarts: REFERENCE_RUNS - 1,
        inner_evaluations: PER_RUN[PER_RUN.len() - 1],
        ..*base
    }
}

/// Computes every case's reference value on every state and writes them
/// to [`REFERENCE`] (`bench --record-inner-reference`; about half an hour,
/// most of it ACES_20's).
pub fn record_reference() {
    let states = states();
    let mut out = String::from("case,seed,trials,value\n");
    for (name, strategy, neighbours) in CASES {
        let big = reference_config(&paper(UNIT_BOXES, strategy, neighbours));
        for st in &states {
            let (value, ..) = selection(&big, st);
            writeln!(out, "{name},{},{},{value:e}", st.0, st.1).expect("string");
        }
    }
    std::fs::write(REFERENCE, out).expect("write the reference");
    println!("wrote {REFERENCE}");
}

/// The stored reference values of case `name`, in the order of `states`.
fn stored_reference(name: &str, states: &[State]) -> Vec<f64> {
    let text = std::fs::read_to_string(REFERENCE).expect("bench/data/inner_reference.csv");
    let rows: Vec<(String, u64, usize, f64)> = text
        .lines()
        .skip(1)
        .map(|line| {
            let f: Vec<&str> = line.split(',').collect();
            let field = |i: usize| *f.get(i).expect("four fields");
            (
                field(0).to_string(),
                field(1).parse().expect("seed"),
                field(2).parse().expect("trials"),
                field(3).parse().expect("value"),
            )
        })
        .collect();
    states
        .iter()
        .map(|st| {
            rows.iter()
                .find(|r| r.0 == name && r.1 == st.0 && r.2 == st.1)
                .map(|r| r.3)
                .expect("a reference value for every state (bench --record-inner-reference)")
        })
        .collect()
}

/// One search's quality against the reference values `best` (one per
/// state): the line `inner case=<name> <label>restarts=…`.
fn measure(name: &str, label: &str, c: &Config, states: &[State], best: &[f64]) {
    let (mut fractions, mut times, mut edge) = (Vec::new(), Vec::new(), 0);
    for (st, &best) in states.iter().zip(best) {
        let (value, s, us) = selection(c, st);
        // The reference contains this search; a stored one recorded from
        // other library bits need not.
        assert!(
            value <= best,
            "the reference contains this search (re-record it)"
        );
        // A state whose acquisition is nowhere positive has nothing to find
        // (all samples agree on the maximiser); it counts as fully solved.
        fractions.push(if best > 0.0 { value / best } else { 1.0 });
        times.push(us / 1e3);
        edge += usize::from(at_edge(&s));
    }
    let edge = if c.strategy == Strategy::Aces {
        format!("{:.2}", edge as f64 / states.len() as f64)
    } else {
        "-".into()
    };
    println!(
        "inner case={name} {label}restarts={} per_run={} quality={:.3} min={:.3} evaluations={} ms={:.1} edge={edge}",
        c.inner_restarts,
        c.inner_evaluations,
        median(fractions.clone()),
        fractions.iter().copied().fold(f64::INFINITY, f64::min),
        (c.inner_restarts + 1) * c.inner_evaluations,
        median(times),
    );
}

/// `inner_<case>` (by name, `make bench-inner`): the whole grid of
/// restarts and budgets against the stored reference; `inner_ucb`: UCB's
/// search; otherwise (`make bench`) the paper's and the recommended
/// search of every case against the stored reference, about a minute.
pub fn run(filter: &Filter) {
    if filter.asks_for("inner_ucb") {
        run_ucb(&states());
    }
    let grid = CASES
        .iter()
        .any(|(n, ..)| filter.asks_for(&format!("inner_{n}")));
    if !grid && !filter.wants("inner_quality") {
        return;
    }
    let states = states();
    for (name, strategy, neighbours) in CASES {
        if grid && !filter.asks_for(&format!("inner_{name}")) {
            continue;
        }
        let base = paper(UNIT_BOXES, strategy, neighbours);
        let best = stored_reference(name, &states);
        if !grid {
            let recommended = Config {
                inner_restarts: RECOMMENDED_INNER_RESTARTS,
                inner_evaluations: RECOMMENDED_INNER_EVALUATIONS,
                ..base
            };
            measure(name, "settings=paper ", &base, &states, &best);
            measure(name, "settings=recommended ", &recommended, &states, &best);
            continue;
        }
        let reference = reference_config(&base);
        println!(
            "inner case={name} reference restarts={} per_run={} evaluations={} uninformative={}",
            reference.inner_restarts,
            reference.inner_evaluations,
            (reference.inner_restarts + 1) * reference.inner_evaluations,
            best.iter().filter(|v| **v <= 0.0).count(),
        );
        for per_run in PER_RUN {
            for restarts in RESTARTS {
                let c = Config {
                    inner_restarts: restarts,
                    inner_evaluations: per_run,
                    ..base
                };
                measure(name, "", &c, &states, &best);
            }
        }
    }
}
