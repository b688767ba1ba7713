//! The experiment runner end to end on an analytic environment with a simple
//! learner: files and rows, determinism across thread counts, split runs
//! merged, the optimum cache, error reports.

use std::fs;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use aces::random::Rng;
use sim::experiment::cli::Cli;
use sim::experiment::pipeline::{self, RunSettings};
use sim::experiment::{
    Bounds, BoxError, Environment, ExperimentError, Learner, LearnerFactory, LearnerSpec, Method,
    OptimumSearch, Protocol, Readout, RunRecord, TestSet,
};

/// A throw in closed form: the best θ is τ*(s) = 0.4 + 0.6 (s₀ − 1) and
/// g₀*(s) = atan2(s₁, s₀); the best reward −0.05 s₀ differs between
/// contexts, as in the paper.
struct AnalyticThrow {
    ctx: Bounds,
    par: Bounds,
    episodes: &'static AtomicUsize,
    /// Throws with a larger τ never land (a failed trial).
    fail_above_tau: f64,
    /// Throws with a larger τ crash the simulator (an error).
    crash_above_tau: f64,
    /// The last successful throw's "landing point".
    last: Option<Vec<f64>>,
}

static UNCOUNTED: AtomicUsize = AtomicUsize::new(0);

impl AnalyticThrow {
    fn new(episodes: &'static AtomicUsize) -> Self {
        let half_pi = std::f64::consts::FRAC_PI_2;
        Self {
            ctx: Bounds::new(vec![1.0, -1.0], vec![2.5, 1.0]).unwrap(),
            par: Bounds::new(vec![0.4, -half_pi], vec![2.0, half_pi]).unwrap(),
            episodes,
            fail_above_tau: f64::INFINITY,
            crash_above_tau: f64::INFINITY,
            last: None,
        }
    }

    fn optimum(s: &[f64]) -> f64 {
        -0.05 * s[0]
    }
}

#[derive(Debug)]
enum ThrowFault {
    MissedGround,
    Crash,
}

impl std::fmt::Display for ThrowFault {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            ThrowFault::MissedGround => "the ball never landed",
            ThrowFault::Crash => "the simulator crashed",
        })
    }
}

impl std::error::Error for ThrowFault {}

impl Environment for AnalyticThrow {
    type Error = ThrowFault;
    fn description(&self) -> String {
        "analytic throw v1".into()
    }
    fn context_bounds(&self) -> &Bounds {
        &self.ctx
    }
    fn param_bounds(&self) -> &Bounds {
        &self.par
    }
    fn run(&mut self, s: &[f64], p: &[f64]) -> Result<f64, ThrowFault> {
        self.episodes.fetch_add(1, Ordering::Relaxed);
        self.last = None;
        if p[0] > self.crash_above_tau {
            return Err(ThrowFault::Crash);
        }
        if p[0] > self.fail_above_tau {
            return Err(ThrowFault::MissedGround);
        }
        let tau = 0.4 + 0.6 * (s[0] - 1.0);
        let g0 = s[1].atan2(s[0]);
        self.last = Some(vec![s[0] + p[0] - tau, s[1] + p[1] - g0]);
        Ok(-(p[0] - tau).powi(2) - (p[1] - g0).powi(2) + Self::optimum(s))
    }
    fn is_failed_trial(&self, error: &ThrowFault) -> bool {
        matches!(error, ThrowFault::MissedGround)
    }
    /// The "landing": the target shifted by the θ error.
    fn outcome_point(&self) -> Option<Vec<f64>> {
        self.last.clone()
    }
}

fn make_env() -> Result<AnalyticThrow, BoxError> {
    Ok(AnalyticThrow::new(&UNCOUNTED))
}

/// Environments as `make_env`'s with a fault threshold set by `set`.
fn faulty(set: fn(&mut AnalyticThrow)) -> impl Fn() -> Result<AnalyticThrow, BoxError> + Sync {
    move || {
        let mut env = AnalyticThrow::new(&UNCOUNTED);
        set(&mut env);
        Ok(env)
    }
}

/// Random trials; the policy plays the best θ among the five trials nearest
/// in context (the box centre before any trial if `prior` is set).
struct NearestBest {
    rng: Rng,
    ctx: Bounds,
    par: Bounds,
    trials: Vec<(Vec<f64>, Vec<f64>, f64)>,
    failures: usize,
    prior: bool,
    prior_outside: bool,
    capacity: usize,
}

impl Learner for NearestBest {
    fn select(&mut self, c: &mut [f64], p: &mut [f64]) -> Result<(), aces::Error> {
        self.ctx.sample(&mut self.rng, c);
        self.par.sample(&mut self.rng, p);
        Ok(())
    }
    fn select_params(&mut self, _c: &[f64], p: &mut [f64]) -> Result<(), aces::Error> {
        self.par.sample(&mut self.rng, p);
        Ok(())
    }
    fn tell(&mut self, c: &[f64], p: &[f64], r: f64) -> Result<(), aces::Error> {
        if self.trials.len() + self.failures == self.capacity {
            return Err(aces::Error::CapacityExhausted);
        }
        self.trials.push((c.to_vec(), p.to_vec(), r));
        Ok(())
    }
    /// A failed trial counts against the capacity; the policy never plays it.
    fn tell_failure(&mut self, _c: &[f64], _p: &[f64]) -> Result<(), aces::Error> {
        if self.trials.len() + self.failures == self.capacity {
            return Err(aces::Error::CapacityExhausted);
        }
        self.failures += 1;
        Ok(())
    }
    fn policy(&mut self, _: Readout, c: &[f64], p: &mut [f64]) -> Result<(), aces::Error> {
        if self.trials.is_empty() {
            if !self.prior {
                return Err(aces::Error::NoObservations);
            }
            for ((x, lo), hi) in p.iter_mut().zip(self.par.lower()).zip(self.par.upper()) {
                *x = if self.prior_outside {
                    hi + 1.0
                } else {
                    0.5 * (lo + hi)
                };
            }
            return Ok(());
        }
        let dist = |t: &(Vec<f64>, Vec<f64>, f64)| -> f64 {
            t.0.iter().zip(c).map(|(a, b)| (a - b).powi(2)).sum()
        };
        let mut by_distance: Vec<&(Vec<f64>, Vec<f64>, f64)> = self.trials.iter().collect();
        by_distance.sort_by(|a, b| dist(a).total_cmp(&dist(b)));
        let best = by_distance
            .iter()
            .take(5)
            .max_by(|a, b| a.2.total_cmp(&b.2))
            .ok_or(aces::Error::NoObservations)?;
        p.copy_from_slice(&best.1);
        Ok(())
    }
}

struct Factory {
    prior: bool,
    /// Whether the prior policy proposes a θ outside the box.
    prior_outside: bool,
    /// Capacity short of the episodes for this method, to make `tell` fail.
    short: Option<(Method, usize)>,
}

const PLAIN: Factory = Factory {
    prior: false,
    prior_outside: false,
    short: None,
};

impl LearnerFactory for Factory {
    fn with_learner(
        &self,
        spec: &LearnerSpec<'_>,
        run: &mut dyn FnMut(&mut dyn Learner) -> Result<RunRecord, ExperimentError>,
    ) -> Result<RunRecord, ExperimentError> {
        let mut learner = NearestBest {
            rng: Rng::new(spec.seed, 1),
            ctx: spec.context_bounds.clone(),
            par: spec.param_bounds.clone(),
            trials: Vec::new(),
            failures: 0,
            prior: self.prior,
            prior_outside: self.prior_outside,
            capacity: match self.short {
                Some((m, by)) if m == spec.method => spec.episodes - by,
                _ => spec.episodes,
            },
        };
        run(&mut learner)
    }
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("aces-runner-{name}-{}", std::process::id()));
    let _ = fs::remove_dir_all(&dir);
    dir
}

fn settings(out: &Path, runs: std::ops::Range<usize>, threads: usize) -> RunSettings {
    RunSettings {
        protocol: Protocol {
            runs: 4,
            episodes: 25,
            ..Protocol::quick(3)
        },
        methods: vec![Method::Random, Method::BoCpsUcb, Method::Aces1],
        runs,
        out: out.to_path_buf(),
        cache_dir: None,
        search: OptimumSearch {
            grid: 17,
            refine_grid: 5,
            refinements: 4,
        },
        threads: Some(threads),
        progress: false,
        resume: false,
    }
}

/// Runs a one-run experiment that must fail with a message holding every
/// one of `parts`, in a scratch directory named after `name` and removed
/// afterwards.
fn assert_fails_naming<E: Environment>(
    name: &str,
    make_env: &(impl Fn() -> Result<E, BoxError> + Sync),
    learners: &Factory,
    parts: &[&str],
) {
    let out = scratch(name);
    let err = pipeline::run(&settings(&out, 0..1, 1), make_env, learners).unwrap_err();
    fs::remove_dir_all(&out).unwrap();
    let text = err.to_string();
    assert!(parts.iter().all(|p| text.contains(p)), "{text}");
}

/// Every result file of a directory except the timings, by relative path.
fn result_files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut files = Vec::new();
    for sub in ["", "runs"] {
        for entry in fs::read_dir(dir.join(sub)).unwrap() {
            let path = entry.unwrap().path();
            let name = path.file_name().unwrap().to_string_lossy().to_string();
            if path.is_file() && !name.starts_with("timing") {
                files.push((format!("{sub}/{name}"), fs::read(&path).unwrap()));
            }
        }
    }
    files.sort();
    files
}

fn csv_rows(path: &Path) -> Vec<Vec<String>> {
    fs::read_to_string(path)
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect()
}

#[test]
fn a_run_writes_every_file_with_one_row_per_evaluation_point_and_trial() {
    let out = scratch("rows");
    let report = pipeline::run(&settings(&out, 0..4, 2), &make_env, &PLAIN).unwrap();
    assert_eq!(report.runs, 3 * 4);
    for name in [
        "protocol.csv",
        "evaluations.csv",
        "selected_contexts.csv",
        "timing.csv",
        "summary.md",
        "landings.csv",
        "optimum_landings.csv",
        "learning_curves-creps",
        "regret_curves-creps",
        "learning_curves-model",
        "regret_curves-model",
        "learning_curves-creps-model",
        "regret_curves-creps-model",
        "selected_contexts",
        "landing_map-creps",
        "landing_map-model",
        "landing_map-creps-model",
    ] {
        if name.contains('.') {
            assert!(out.join(name).is_file(), "{name}");
        } else {
            for ext in ["svg", "png"] {
                assert!(out.join(format!("{name}.{ext}")).is_file(), "{name}.{ext}");
            }
        }
    }
    // No policy before the first trial: evaluations after episodes 10, 20,
    // 25, each with the three readouts.
    let evals = csv_rows(&out.join("evaluations.csv"));
    assert_eq!(evals.len(), 3 * 4 * 3 * 3);
    let episodes: Vec<&str> = evals.iter().take(9).map(|r| r[3].as_str()).collect();
    assert_eq!(
        episodes,
        ["10", "10", "10", "20", "20", "20", "25", "25", "25"]
    );
    let readouts: Vec<&str> = evals.iter().take(3).map(|r| r[2].as_str()).collect();
    assert_eq!(readouts, ["creps", "model", "creps-model"]);
    assert_eq!(evals[0][..2], ["Random".to_string(), "0".to_string()]);
    assert_eq!(
        evals.last().unwrap()[..2],
        ["ACES_1".to_string(), "3".to_string()]
    );
    let trials = csv_rows(&out.join("selected_contexts.csv"));
    assert_eq!(trials.len(), 3 * 4 * 25);
    assert!(
        trials
            .iter()
            .all(|r| r.len() == 3 + 2 + 2 + 2 && r[8] == "0")
    );
    // The last evaluation's landings: every readout at the 16 test contexts.
    let landings = csv_rows(&out.join("landings.csv"));
    assert_eq!(landings.len(), 3 * 4 * 3 * 16);
    assert!(
        landings
            .iter()
            .all(|r| r[3] == "25" && r.len() == 4 + 2 + 2)
    );
    // The optimum's landing at each test context; for the analytic throw its
    // θ error is below the dense search's spacing, so it lands on target.
    let optima = csv_rows(&out.join("optimum_landings.csv"));
    assert_eq!(optima.len(), 16);
    for row in &optima {
        let v: Vec<f64> = row.iter().map(|x| x.parse().unwrap()).collect();
        assert!(
            (v[0] - v[2]).abs() < 0.01 && (v[1] - v[3]).abs() < 0.01,
            "{row:?}"
        );
    }
    let summary = fs::read_to_string(out.join("summary.md")).unwrap();
    let rows: Vec<&str> = summary
        .lines()
        .filter(|l| l.starts_with("| ") && !l.starts_with("| Method"))
        .collect();
    // One table per readout and the failed trials, one row per method.
    assert_eq!(rows.len(), 3 * 3 + 3);
    assert!(summary.contains("| Random | 100 | 0 | 0 |"), "{summary}");
    assert!(rows[2].starts_with("| ACES_1 | 4 | "), "{}", rows[2]);
    assert_eq!(report.summary, summary);
    fs::remove_dir_all(&out).unwrap();
}

#[test]
fn a_learner_with_a_prior_policy_is_also_evaluated_at_episode_zero() {
    let out = scratch("prior");
    let prior = Factory {
        prior: true,
        ..PLAIN
    };
    pipeline::run(&settings(&out, 0..1, 1), &make_env, &prior).unwrap();
    let evals = csv_rows(&out.join("evaluations.csv"));
    let episodes: Vec<&str> = evals
        .iter()
        .step_by(3)
        .take(4)
        .map(|r| r[3].as_str())
        .collect();
    assert_eq!(episodes, ["0", "10", "20", "25"]);
    fs::remove_dir_all(&out).unwrap();
}

#[test]
fn the_same_seed_gives_identical_files_with_one_or_two_threads() {
    let (a, b) = (scratch("threads1"), scratch("threads2"));
    pipeline::run(&settings(&a, 0..4, 1), &make_env, &PLAIN).unwrap();
    pipeline::run(&settings(&b, 0..4, 2), &make_env, &PLAIN).unwrap();
    let files = result_files(&a);
    assert!(files.len() > 20);
    assert_eq!(files, result_files(&b));
    let c = scratch("otherseed");
    let mut other = settings(&c, 0..4, 2);
    other.protocol.seed = 4;
    pipeline::run(&other, &make_env, &PLAIN).unwrap();
    assert_ne!(
        fs::read(a.join("evaluations.csv")).unwrap(),
        fs::read(c.join("evaluations.csv")).unwrap()
    );
    for d in [a, b, c] {
        fs::remove_dir_all(d).unwrap();
    }
}

#[test]
fn merged_parts_of_a_split_experiment_equal_the_unsplit_experiment() {
    let (whole, p1, p2, merged) = (
        scratch("whole"),
        scratch("part1"),
        scratch("part2"),
        scratch("merged"),
    );
    pipeline::run(&settings(&whole, 0..4, 2), &make_env, &PLAIN).unwrap();
    pipeline::run(&settings(&p1, 0..1, 1), &make_env, &PLAIN).unwrap();
    pipeline::run(&settings(&p2, 1..4, 2), &make_env, &PLAIN).unwrap();
    let partial = fs::read_to_string(p1.join("summary.md")).unwrap();
    assert!(partial.contains("| Random | 1 of 4 |"), "{partial}");
    let report = pipeline::merge(&[p1.clone(), p2.clone()], &merged).unwrap();
    assert_eq!(report.runs, 12);
    let mut expected = result_files(&whole);
    let mut found = result_files(&merged);
    // The unsplit directory also holds the optimum cache; merged has none.
    expected.retain(|(n, _)| !n.contains("cache"));
    found.retain(|(n, _)| !n.contains("cache"));
    assert_eq!(expected, found);
    // A part of another protocol cannot be merged in.
    let odd = scratch("odd");
    let mut other = settings(&odd, 0..1, 1);
    other.protocol.episodes = 20;
    pipeline::run(&other, &make_env, &PLAIN).unwrap();
    assert!(pipeline::merge(&[p1.clone(), odd.clone()], &scratch("bad")).is_err());
    for d in [whole, p1, p2, merged, odd] {
        fs::remove_dir_all(d).unwrap();
    }
}

#[test]
fn resume_runs_only_the_missing_runs_and_gives_the_same_files() {
    static COUNT: AtomicUsize = AtomicUsize::new(0);
    let counted = || -> Result<AnalyticThrow, BoxError> { Ok(AnalyticThrow::new(&COUNT)) };
    let (whole, resumed) = (scratch("resume-whole"), scratch("resumed"));
    pipeline::run(&settings(&whole, 0..2, 2), &make_env, &PLAIN).unwrap();
    let mut s = settings(&resumed, 0..2, 2);
    s.methods = vec![Method::Random];
    pipeline::run(&s, &counted, &PLAIN).unwrap();
    // One run: 25 trials and 3 evaluations of 3 readouts at 16 contexts.
    let per_run = 25 + 3 * 3 * 16;
    let before = COUNT.load(Ordering::Relaxed);
    s.methods = settings(&resumed, 0..2, 2).methods;
    s.resume = true;
    pipeline::run(&s, &counted, &PLAIN).unwrap();
    // Besides the runs, one throw of each test context's optimum.
    assert_eq!(COUNT.load(Ordering::Relaxed) - before, 4 * per_run + 16);
    assert_eq!(result_files(&whole), result_files(&resumed));
    for d in [whole, resumed] {
        fs::remove_dir_all(d).unwrap();
    }
}

#[test]
fn passive_methods_of_one_run_see_the_same_environment_drawn_contexts() {
    let out = scratch("contexts");
    pipeline::run(&settings(&out, 0..2, 2), &make_env, &PLAIN).unwrap();
    let trials = csv_rows(&out.join("selected_contexts.csv"));
    let contexts = |method: &str, run: &str| -> Vec<Vec<String>> {
        trials
            .iter()
            .filter(|r| r[0] == method && r[1] == run)
            .map(|r| r[3..5].to_vec())
            .collect()
    };
    assert_eq!(contexts("Random", "0"), contexts("BO-CPS-UCB", "0"));
    assert_ne!(contexts("Random", "0"), contexts("Random", "1"));
    assert_ne!(contexts("Random", "0"), contexts("ACES_1", "0"));
    fs::remove_dir_all(&out).unwrap();
}

#[test]
fn optima_match_the_analytic_optimum_and_are_read_back_from_the_cache() {
    static COUNT: AtomicUsize = AtomicUsize::new(0);
    let counted = || -> Result<AnalyticThrow, BoxError> { Ok(AnalyticThrow::new(&COUNT)) };
    let cache = scratch("cache");
    let search = OptimumSearch::default();
    let tests = TestSet::prepare(&counted, 4, &search, Some(&cache)).unwrap();
    assert_eq!(COUNT.load(Ordering::Relaxed), 16 * search.episodes(2));
    for (s, o) in tests.contexts.iter().zip(&tests.optima) {
        // Final spacing 1.6/24/64 and π/24/64: the reward error is below 1e-5.
        assert!(
            (o.reward - AnalyticThrow::optimum(s)).abs() < 1e-5,
            "{s:?} {o:?}"
        );
        assert!(o.reward <= AnalyticThrow::optimum(s));
    }
    let again = TestSet::prepare(&counted, 4, &search, Some(&cache)).unwrap();
    assert_eq!(again, tests);
    assert_eq!(COUNT.load(Ordering::Relaxed), 16 * search.episodes(2));
    fs::remove_dir_all(&cache).unwrap();
}

#[test]
fn regret_is_the_optimum_minus_the_policy_reward() {
    let out = scratch("regret");
    pipeline::run(&settings(&out, 0..1, 1), &make_env, &PLAIN).unwrap();
    for row in csv_rows(&out.join("evaluations.csv")) {
        let (reward, regret, max_regret): (f64, f64, f64) = (
            row[4].parse().unwrap(),
            row[5].parse().unwrap(),
            row[6].parse().unwrap(),
        );
        // Mean optimum over the 16 cell centres: −0.05 · mean s₀ = −0.05 · 1.75;
        // the test search's final spacing (side / 16 / 2⁴) misses it by < 1e-4.
        assert!((reward + regret - (-0.0875)).abs() < 1e-4, "{row:?}");
        assert!(regret > -1e-4 && max_regret >= regret);
    }
    fs::remove_dir_all(&out).unwrap();
}

#[test]
fn failures_name_the_method_run_and_trial_and_keep_the_finished_runs() {
    let out = scratch("fail");
    let short = Factory {
        short: Some((Method::Random, 1)),
        ..PLAIN
    };
    let err = pipeline::run(&settings(&out, 0..1, 1), &make_env, &short).unwrap_err();
    let text = err.to_string();
    assert!(
        text.contains("Random run 0") && text.contains("episode 25"),
        "{text}"
    );
    // One thread runs the costliest methods first: the others finished.
    let runs = out.join("runs");
    assert!(runs.join("evaluations-aces-1-0000.csv").is_file());
    assert!(runs.join("evaluations-bo-cps-ucb-0000.csv").is_file());
    assert!(!runs.join("evaluations-random-0000.csv").exists());
    fs::remove_dir_all(&out).unwrap();
}

#[test]
fn a_policy_outside_the_parameter_box_is_refused_before_the_environment_runs() {
    let outside = Factory {
        prior: true,
        prior_outside: true,
        ..PLAIN
    };
    let parts = ["episode 0", "outside the boxes"];
    assert_fails_naming("outside", &make_env, &outside, &parts);
}

#[test]
fn an_environment_error_is_reported_with_its_trial() {
    let crashing = faulty(|env| env.crash_above_tau = 1.9);
    // The dense search for the optima reaches τ = 2 first.
    let parts = ["simulator crashed", "parameters [2.0"];
    assert_fails_naming("envfail", &crashing, &PLAIN, &parts);
}

#[test]
fn failed_trials_are_told_as_failures_counted_and_the_runs_go_on() {
    let out = scratch("failedtrials");
    // Throws with τ > 1.5 never land: about a third of the random trials.
    let failing = faulty(|env| env.fail_above_tau = 1.5);
    let report = pipeline::run(&settings(&out, 0..2, 1), &failing, &PLAIN).unwrap();
    assert_eq!(report.runs, 3 * 2);
    let trials = csv_rows(&out.join("selected_contexts.csv"));
    assert_eq!(trials.len(), 3 * 2 * 25);
    let failed: Vec<&Vec<String>> = trials.iter().filter(|r| r[8] == "1").collect();
    assert!(
        !failed.is_empty() && failed.len() < trials.len() / 2,
        "{}",
        failed.len()
    );
    for row in &trials {
        let tau: f64 = row[5].parse().unwrap();
        // Failed exactly when τ > 1.5, and then without a reward.
        assert_eq!(row[8] == "1", tau > 1.5, "{row:?}");
        assert_eq!(row[7].is_empty(), tau > 1.5, "{row:?}");
    }
    // The summary counts them per method.
    let summary = fs::read_to_string(out.join("summary.md")).unwrap();
    for method in ["Random", "BO-CPS-UCB", "ACES_1"] {
        let n = failed.iter().filter(|r| r[0] == method).count();
        let runs = (0..2)
            .filter(|run| {
                failed
                    .iter()
                    .any(|r| r[0] == method && r[1] == run.to_string())
            })
            .count();
        assert!(
            summary.contains(&format!("| {method} | 50 | {n} | {runs} |")),
            "{method}: {summary}"
        );
    }
    fs::remove_dir_all(&out).unwrap();
}

#[test]
fn an_output_directory_of_another_protocol_is_refused() {
    let out = scratch("refuse");
    pipeline::run(&settings(&out, 0..1, 1), &make_env, &PLAIN).unwrap();
    let mut other = settings(&out, 0..1, 1);
    other.protocol.seed = 99;
    let err = pipeline::run(&other, &make_env, &PLAIN).unwrap_err();
    assert!(err.to_string().contains("another protocol"), "{err}");
    fs::remove_dir_all(&out).unwrap();
}

#[test]
fn the_command_line_drives_a_split_run_and_its_merge() {
    use clap::Parser;
    let (p1, p2, merged) = (scratch("cli1"), scratch("cli2"), scratch("climerged"));
    for (dir, range) in [(&p1, "0..1"), (&p2, "1..2")] {
        let cli = Cli::parse_from([
            "experiment",
            "--methods",
            "random",
            "--runs",
            "2",
            "--episodes",
            "10",
            "--run-range",
            range,
            "--quiet",
            "--out",
            dir.to_str().unwrap(),
        ]);
        pipeline::run(&cli.run.settings().unwrap(), &make_env, &PLAIN).unwrap();
    }
    let report = pipeline::merge(&[p1.clone(), p2.clone()], &merged).unwrap();
    assert_eq!(report.runs, 2);
    assert!(
        report.summary.contains("| Random | 2 | "),
        "{}",
        report.summary
    );
    for d in [p1, p2, merged] {
        fs::remove_dir_all(d).unwrap();
    }
}
