//! Engine cases (issue 3) at the paper's settings (N_s = 100, N_θ = 20, 500
//! trial points, 1000 samples, N_y = 10, 100 inner evaluations) in 4-D
//! (2 context + 2 parameter inputs) after 50, 100 and 200 trials:
//! - `select_*`: one `Optimizer::select` (hyperparameters already fitted to
//!   the trials, so the refit is not in the time); `select_aces20_2threads`
//!   with `threads = 2`, `select_es_recommended` and
//!   `select_aces20_recommended` with the recommended inner search
//!   (`Config::recommended`'s restarts and evaluations per run),
//!   `select_es_f32` and `select_aces20_f32` with the samples in single
//!   precision (`SamplePrecision::F32`), `select_es_lean` and
//!   `select_aces20_lean` with a quarter of the samples and trial points
//!   (S = 250, 125 trial points per context; `select_aces20_lean_2threads`
//!   on two threads); `select_aceslocal` at
//!   the paper default of ACES_local (10 representers and 250 trial points
//!   per evaluation);
//! - `eval_*`: one acquisition evaluation with its contexts prepared
//!   (`eval_aces20_f32`: as `eval_aces20` in single precision);
//! - `policy_*`: the first `Optimizer::policy_of` read of each kind after
//!   the trials changed (C-REPS or α and the C-REPS-on-model fit included;
//!   UCB's optimiser with its hyperparameters fitted, restored from a
//!   checkpoint before each sample); `policy_model_cached`: the same Model
//!   read again, α already computed;
//! - `memory case=<config> bytes=<n>`: `Optimizer::required_len` × 8 for the
//!   reference (ACES_20, 100 trials) and embedded (N_s = 16, N_θ = 10, 100
//!   trial points, 256 samples, 50 trials) configurations.

use crate::{Filter, median, report, time_us};
use aces::acquisition::ucb::ucb;
use aces::acquisition::{Aces, AcesConfig};
use aces::gp::{Gp, GpConfig};
use aces::optimise::Bounds;
use aces::random::Rng;
use aces::{
    Config, Optimizer, PolicyKind, RECOMMENDED_INNER_EVALUATIONS, RECOMMENDED_INNER_RESTARTS,
    SamplePrecision, Strategy,
};
use std::hint::black_box;

const CONTEXT_LOWER: [f64; 2] = [1.0, -1.0];
const CONTEXT_UPPER: [f64; 2] = [2.5, 1.0];
const PARAM_LOWER: [f64; 2] = [0.4, -1.5];
const PARAM_UPPER: [f64; 2] = [2.0, 1.5];

/// A smooth contextual reward whose optimum moves with the context.
fn reward(s: &[f64], th: &[f64]) -> f64 {
    let best = [0.6 + 0.5 * (s[0] - 1.0), 0.7 * s[1]];
    -(th[0] - best[0]).powi(2) - 0.5 * (th[1] - best[1]).powi(2) - 0.1 * s[0]
        + 0.05 * (3.0 * th[0]).sin()
}

/// n uniform random trials, the same for every case.
fn trials(n: usize) -> Vec<([f64; 2], [f64; 2], f64)> {
    let mut rng = Rng::new(2024, 0);
    (0..n)
        .map(|_| {
            let s = [rng.uniform_in(1.0, 2.5), rng.uniform_in(-1.0, 1.0)];
            let th = [rng.uniform_in(0.4, 2.0), rng.uniform_in(-1.5, 1.5)];
            (s, th, reward(&s, &th))
        })
        .collect()
}

fn paper(strategy: Strategy, neighbours: usize, capacity: usize) -> Config {
    let boxes = [
        &CONTEXT_LOWER[..],
        &CONTEXT_UPPER,
        &PARAM_LOWER,
        &PARAM_UPPER,
    ];
    Config {
        capacity,
        ..crate::paper(boxes, strategy, neighbours)
    }
}

/// How a select case departs from the paper's settings.
#[derive(Clone, Copy)]
struct Variant {
    threads: usize,
    inner_restarts: usize,
    inner_evaluations: usize,
    sample_precision: SamplePrecision,
    /// Monte Carlo samples S and trial points per context.
    n_samples: usize,
    n_trial_points: usize,
}

const PAPER: Variant = Variant {
    threads: 1,
    inner_restarts: 0,
    inner_evaluations: 100,
    sample_precision: SamplePrecision::F64,
    n_samples: 1000,
    n_trial_points: 500,
};

fn select_case(name: &str, strategy: Strategy, neighbours: usize, n: usize, variant: Variant) {
    // Room for one more trial: a full optimiser refuses to select.
    let config = Config {
        threads: variant.threads,
        inner_restarts: variant.inner_restarts,
        inner_evaluations: variant.inner_evaluations,
        sample_precision: variant.sample_precision,
        n_samples: variant.n_samples,
        n_trial_points: variant.n_trial_points,
        ..paper(strategy, neighbours, n + 1)
    };
    let mut buffer = vec![0.0; Optimizer::required_len(&config).expect("valid bench config")];
    let mut opt = Optimizer::new(&config, &mut buffer).expect("buffer sized by required_len");
    for (s, th, r) in trials(n) {
        opt.tell(&s, &th, r).expect("in-box trial");
    }
    let (mut s, mut th) = ([0.0; 2], [0.0; 2]);
    // The first selection refits the hyperparameters; the timed ones do not
    // (no new data), and each draws from its own streams.
    opt.select(&mut s, &mut th).expect("selection");
    let reps = if matches!(strategy, Strategy::Aces | Strategy::AcesLocal) {
        5
    } else {
        21
    };
    let times = (0..reps)
        .map(|_| time_us(|| opt.select(black_box(&mut s), &mut th).expect("selection")))
        .collect();
    report(name, n, median(times));
}

fn policy_cases(filter: &Filter, n: usize) {
    let cases = [
        ("policy_creps", PolicyKind::Creps),
        ("policy_model", PolicyKind::Model),
        ("policy_creps_model", PolicyKind::CrepsModel),
    ];
    let cached = filter.wants("policy_model_cached");
    if !cached && !cases.iter().any(|(name, _)| filter.wants(name)) {
        return;
    }
    // Room for the one selection that fits the hyperparameters.
    let config = paper(Strategy::Ucb, 20, n + 1);
    let len = Optimizer::required_len(&config).expect("valid bench config");
    let mut buffer = vec![0.0; len];
    let mut opt = Optimizer::new(&config, &mut buffer).expect("buffer sized by required_len");
    for (s, th, r) in trials(n) {
        opt.tell(&s, &th, r).expect("in-box trial");
    }
    // The selection fits the hyperparameters to the trials.
    let (mut s, mut th) = ([0.0; 2], [0.0; 2]);
    opt.select(&mut s, &mut th).expect("selection");
    let mut checkpoint = vec![0u8; opt.checkpoint_len()];
    opt.save(&mut checkpoint).expect("checkpoint");
    let mut fresh = vec![0.0; len];
    let mut sample = |kind: PolicyKind, again: bool| {
        let mut o = Optimizer::load(&config, &mut fresh, &checkpoint).expect("own checkpoint");
        if again {
            o.policy_of(kind, &[1.7, 0.2], &mut th).expect("policy");
        }
        time_us(|| {
            o.policy_of(kind, black_box(&[1.7, 0.2]), &mut th)
                .expect("policy")
        })
    };
    for (name, kind) in cases {
        if filter.wants(name) {
            let times = (0..21).map(|_| sample(kind, false)).collect();
            report(name, n, median(times));
        }
    }
    if cached {
        let times = (0..21).map(|_| sample(PolicyKind::Model, true)).collect();
        report("policy_model_cached", n, median(times));
    }
}

/// A GP holding the n bench trials with fitted hyperparameters.
fn fitted_gp(buffer: &mut Vec<f64>, n: usize) -> Gp<'_> {
    let lower = [1.0, -1.0, 0.4, -1.5];
    let upper = [2.5, 1.0, 2.0, 1.5];
    let config = GpConfig::new(&lower, &upper, n).expect("valid bench config");
    let need = Gp::required_len(&config).expect("valid bench config");
    buffer.resize(need + Gp::fit_work_len(&config), 0.0);
    let (gp_buf, work) = buffer.split_at_mut(need);
    let mut gp = Gp::new(&config, gp_buf).expect("buffer sized by required_len");
    for (s, th, r) in trials(n) {
        gp.add(&[s[0], s[1], th[0], th[1]], r)
            .expect("in-box trial");
    }
    gp.fit(1, 0, work).expect("fit");
    gp
}

fn eval_cases(filter: &Filter, n: usize) {
    let mut gp_buf = Vec::new();
    let gp = fitted_gp(&mut gp_buf, n);
    let x = [1.7, 0.2, 1.1, 0.3];
    if filter.wants("eval_ucb") {
        let mut w = vec![0.0; n];
        // 100 evaluations per sample: one is below the clock's resolution.
        let times = (0..21)
            .map(|_| {
                time_us(|| {
                    for _ in 0..100 {
                        black_box(ucb(&gp, black_box(&x), 5.0, &mut w).expect("in-box query"));
                    }
                }) / 100.0
            })
            .collect();
        report("eval_ucb", n, median(times));
    }
    for (name, contexts, neighbours, sample_precision) in [
        ("eval_es", 1, 1, SamplePrecision::F64),
        ("eval_aces1", 100, 1, SamplePrecision::F64),
        ("eval_aces20", 100, 20, SamplePrecision::F64),
        ("eval_aces20_f32", 100, 20, SamplePrecision::F32),
    ] {
        if !filter.wants(name) {
            continue;
        }
        let config = AcesConfig {
            context_dim: 2,
            param_dim: 2,
            capacity: n,
            n_contexts: contexts,
            n_representers: 20,
            n_trial_points: 500,
            n_samples: 1000,
            n_outcomes: 10,
            n_neighbours: neighbours,
            threads: 1,
            sample_precision,
        };
        let mut buf = vec![0.0; config.required_len().expect("valid bench config")];
        let mut a = Aces::new(&config, &mut buf).expect("buffer sized by required_len");
        let params = Bounds::new(&PARAM_LOWER, &PARAM_UPPER).expect("valid box");
        if contexts == 1 {
            a.begin_at(&gp, &x[..2], params, 3, 0).expect("begin");
        } else {
            let contexts = Bounds::new(&CONTEXT_LOWER, &CONTEXT_UPPER).expect("valid box");
            a.begin(&gp, contexts, params, 3, 0).expect("begin");
        }
        // The first evaluation prepares the query's contexts.
        a.value(&gp, &x).expect("in-box query");
        let times = (0..21)
            .map(|_| time_us(|| a.value(&gp, black_box(&x)).expect("in-box query")))
            .collect();
        report(name, n, median(times));
    }
}

fn memory() {
    let reference = paper(Strategy::Aces, 20, 100);
    let embedded = Config {
        n_contexts: 16,
        n_representers: 10,
        n_trial_points: 100,
        n_samples: 256,
        ..paper(Strategy::Aces, 16, 50)
    };
    let reference_2threads = Config {
        threads: 2,
        ..reference
    };
    // The memory targets: 2 MiB for the reference configuration, 256 KiB
    // for the embedded one.
    for (name, c, limit) in [
        ("reference", reference, Some(2 << 20)),
        ("reference_2threads", reference_2threads, None),
        ("embedded", embedded, Some(256 << 10)),
    ] {
        let bytes = Optimizer::required_len(&c).expect("valid bench config") * 8;
        println!("memory case={name} bytes={bytes}");
        if let Some(limit) = limit {
            let met = if bytes <= limit { "yes" } else { "no" };
            println!("target case=memory_{name} bytes={bytes} limit_bytes={limit} met={met}");
        }
    }
}

pub fn run(filter: &Filter) {
    if filter.wants("memory") {
        memory();
    }
    for n in filter.trials() {
        eval_cases(filter, n);
        policy_cases(filter, n);
        let two = Variant {
            threads: 2,
            ..PAPER
        };
        let recommended = Variant {
            inner_restarts: RECOMMENDED_INNER_RESTARTS,
            inner_evaluations: RECOMMENDED_INNER_EVALUATIONS,
            ..PAPER
        };
        let f32 = Variant {
            sample_precision: SamplePrecision::F32,
            ..PAPER
        };
        // A quarter of the samples and trial points: the settings whose
        // learning curves the README compares with the paper's.
        let lean = Variant {
            n_samples: 250,
            n_trial_points: 125,
            ..PAPER
        };
        let lean_two = Variant { threads: 2, ..lean };
        for (name, strategy, neighbours, variant) in [
            ("select_ucb", Strategy::Ucb, 20, PAPER),
            ("select_es", Strategy::EntropySearch, 1, PAPER),
            ("select_es_f32", Strategy::EntropySearch, 1, f32),
            (
                "select_es_recommended",
                Strategy::EntropySearch,
                1,
                recommended,
            ),
            ("select_aces1", Strategy::Aces, 1, PAPER),
            ("select_aces20", Strategy::Aces, 20, PAPER),
            ("select_aces20_2threads", Strategy::Aces, 20, two),
            ("select_aces20_f32", Strategy::Aces, 20, f32),
            ("select_aces20_recommended", Strategy::Aces, 20, recommended),
            ("select_es_lean", Strategy::EntropySearch, 1, lean),
            ("select_aces20_lean", Strategy::Aces, 20, lean),
            ("select_aces20_lean_2threads", Strategy::Aces, 20, lean_two),
            ("select_aceslocal", Strategy::AcesLocal, 1, PAPER),
        ] {
            if filter.wants(name) {
                select_case(name, strategy, neighbours, n, variant);
            }
        }
    }
}
