//! Benchmarks printed as `bench case=<name> trials=<n> median_us=<x>`; a
//! case with a target (the selections' speed at 100 trials, the reference
//! and embedded memory) adds `target case=<name> … met=yes|no`.
//!
//! Each case module exposes `run(&Filter)`, times single operations with
//! [`time_us`], takes the [`median`] and prints with [`report`]; add a module and one line in
//! `main` for a new group. Single thread throughout.
//!
//! Usage: `bench [substring] [trials]` runs the cases whose name contains
//! the substring (`=name`: the case of that whole name only, as for a
//! profiler), at the given number of trials only (50, 100 and 200 if
//! none is given); the inner-search cases (`inner` module) run on recorded
//! states, which `bench --record-inner-states` rewrites, against the stored
//! values of a larger search (`bench --record-inner-reference`):
//! `inner_quality` (the paper's and the recommended search, about a minute)
//! with every run, the grid of restarts and budgets (`inner_<case>`,
//! `make bench-inner`, minutes) when a name selects it. `bench
//! edge_share [trials]` (where active strategies put their contexts,
//! minutes) runs only when named.

mod edges;
mod engine;
mod gp;
mod inner;

use std::time::Instant;

use aces::{Config, Strategy};

/// Which cases to run: those whose name contains the optional substring,
/// at the optional number of trials.
pub struct Filter {
    name: Option<String>,
    trials: Option<usize>,
}

impl Filter {
    pub fn wants(&self, case: &str) -> bool {
        self.name
            .as_deref()
            .is_none_or(|f| match f.strip_prefix('=') {
                Some(whole) => case == whole,
                None => case.contains(f),
            })
    }

    /// Whether a substring was given and the case's name contains it: for
    /// the cases too slow for a plain `make bench`.
    pub fn asks_for(&self, case: &str) -> bool {
        self.name.is_some() && self.wants(case)
    }

    /// Whether the case was asked for by its whole name.
    pub fn names(&self, case: &str) -> bool {
        self.name.as_deref() == Some(case)
    }

    /// The trial count given, if any.
    pub fn trial_count(&self) -> Option<usize> {
        self.trials
    }

    /// The trial counts to run: 50, 100 and 200, or the one asked for.
    pub fn trials(&self) -> Vec<usize> {
        self.trials.map_or_else(|| vec![50, 100, 200], |n| vec![n])
    }
}

/// `Config::paper` on `boxes` (context lower and upper, parameter lower
/// and upper) with ACES over the `neighbours` nearest contexts: the
/// settings every case starts from.
pub fn paper(boxes: [&[f64]; 4], strategy: Strategy, neighbours: usize) -> Config {
    Config {
        n_neighbours: neighbours,
        ..Config::paper(boxes[0], boxes[1], boxes[2], boxes[3], strategy)
            .expect("valid bench config")
    }
}

/// Wall time of one call of `f` in µs (its result kept alive past the clock).
pub fn time_us<R>(f: impl FnOnce() -> R) -> f64 {
    let start = Instant::now();
    let r = f();
    let t = start.elapsed().as_secs_f64() * 1e6;
    std::hint::black_box(r);
    t
}

/// Median of the samples.
pub fn median(mut samples: Vec<f64>) -> f64 {
    samples.sort_by(f64::total_cmp);
    let mid = samples.len() / 2;
    match samples.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => samples[mid],
        _ => 0.5 * (samples[mid - 1] + samples[mid]),
    }
}

/// The speed targets of the selection (100 trials, paper settings): case
/// and largest median in µs.
const TARGETS: [(&str, f64); 4] = [
    ("select_ucb", 1_000.0),
    ("select_es", 5_000.0),
    ("select_aces20", 100_000.0),
    ("select_aces20_2threads", 60_000.0),
];

/// Prints a case's median, and for a case with a target whether it is met.
pub fn report(case: &str, trials: usize, median_us: f64) {
    println!("bench case={case} trials={trials} median_us={median_us:.2}");
    if trials == 100
        && let Some(&(_, limit)) = TARGETS.iter().find(|(name, _)| *name == case)
    {
        let met = if median_us <= limit { "yes" } else { "no" };
        println!(
            "target case={case} trials={trials} median_us={median_us:.2} limit_us={limit:.0} met={met}"
        );
    }
}

fn main() {
    let mut args = std::env::args().skip(1);
    let name = args.next();
    if name.as_deref() == Some("--record-inner-states") {
        inner::record();
        return;
    }
    if name.as_deref() == Some("--record-inner-reference") {
        inner::record_reference();
        return;
    }
    let trials = args
        .next()
        .map(|t| t.parse().expect("trials: a positive integer"));
    let filter = Filter { name, trials };
    gp::run(&filter);
    engine::run(&filter);
    edges::run_cases(&filter);
    inner::run(&filter);
}
