//! The things the binary does: run (part of) an experiment into a
//! directory, report on a directory, merge the directories of a split
//! experiment, and re-plot a directory's curves from its `evaluations.csv`. A report is made from the files alone, so a merged experiment
//! reports exactly as an unsplit one.

use std::fs;
use std::ops::Range;
use std::path::{Path, PathBuf};

use indicatif::{ProgressBar, ProgressStyle};

use super::environment::Environment;
use super::error::{BoxError, ExperimentError, io_at};
use super::evaluation::{TestSet, optimum_landings};
use super::learner::LearnerFactory;
use super::method::Method;
use super::optimum::OptimumSearch;
use super::output::{
    ExperimentInfo, OPTIMUM_LANDINGS_FILE, PROTOCOL_FILE, RUN_FILE_KINDS, RUNS_DIR, SUMMARY_FILE,
    TIMING_SUMMARY_FILE, list_runs, read_evaluations, read_optimum_landings, read_runs, run_file,
    write_combined, write_optimum_landings, write_run,
};
use super::plot::write_plots;
use super::runner::{run_experiment, tasks};
use super::summary::{markdown, timing_markdown};

/// Everything a run command needs besides the environment and the methods.
#[derive(Clone, Debug, PartialEq)]
pub struct RunSettings {
    pub protocol: super::runner::Protocol,
    pub methods: Vec<Method>,
    /// The part of 0..runs to run here (all of it unless split).
    pub runs: Range<usize>,
    pub out: PathBuf,
    /// Where per-context optima are cached; `<out>/cache` by default.
    pub cache_dir: Option<PathBuf>,
    pub search: OptimumSearch,
    /// Worker threads; all cores by default.
    pub threads: Option<usize>,
    pub progress: bool,
    /// Skip the runs whose files `out` already holds (results are
    /// deterministic, so a rerun would write the same files).
    pub resume: bool,
}

/// What a report produced.
#[derive(Clone, Debug, PartialEq)]
pub struct Report {
    pub runs: usize,
    pub summary: String,
    pub files: Vec<PathBuf>,
}

/// Runs the settings' part of the experiment into `out`, writing each run's
/// files as it finishes, then reports on every run `out` holds. A directory
/// that already holds runs of another protocol or environment is refused.
pub fn run<E, F, L>(
    settings: &RunSettings,
    make_env: &F,
    learners: &L,
) -> Result<Report, ExperimentError>
where
    E: Environment,
    F: Fn() -> Result<E, BoxError> + Sync,
    L: LearnerFactory,
{
    settings.protocol.validate()?;
    if settings.methods.is_empty() {
        return Err(ExperimentError::Invalid("no methods to run".into()));
    }
    if settings.runs.is_empty() || settings.runs.end > settings.protocol.runs {
        return Err(ExperimentError::Invalid(format!(
            "run range {:?} must be a non-empty part of 0..{}",
            settings.runs, settings.protocol.runs
        )));
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(settings.threads.unwrap_or(0))
        .build()
        .map_err(|e| ExperimentError::Invalid(format!("thread pool: {e}")))?;
    let env = make_env().map_err(ExperimentError::EnvironmentSetup)?;
    let info = ExperimentInfo {
        description: env.description(),
        learners: learners.description(),
        protocol: settings.protocol,
        search: settings.search,
        context_bounds: env.context_bounds().clone(),
        param_bounds: env.param_bounds().clone(),
    };
    drop(env);
    let out = &settings.out;
    fs::create_dir_all(out).map_err(io_at(out))?;
    if out.join(PROTOCOL_FILE).exists() && ExperimentInfo::read(out)? != info {
        return Err(ExperimentError::Invalid(format!(
            "{} holds results of another protocol or environment; choose another --out",
            out.display()
        )));
    }
    info.write(out)?;
    let runs_dir = out.join(RUNS_DIR);
    let cache = settings
        .cache_dir
        .clone()
        .unwrap_or_else(|| out.join("cache"));
    pool.install(|| {
        if settings.progress {
            eprintln!(
                "optima at the test contexts: dense search of {} episodes each, cached in {}",
                settings.search.episodes(info.param_bounds.dim()),
                cache.display()
            );
        }
        let tests = TestSet::prepare(
            make_env,
            settings.protocol.test_grid,
            &settings.search,
            Some(&cache),
        )?;
        let mut env = make_env().map_err(ExperimentError::EnvironmentSetup)?;
        write_optimum_landings(out, &info, &optimum_landings(&mut env, &tests)?)?;
        drop(env);
        let mut todo = tasks(&settings.methods, settings.runs.clone());
        if settings.resume {
            todo.retain(|&(m, r)| {
                !RUN_FILE_KINDS
                    .iter()
                    .all(|kind| run_file(&runs_dir, kind, m, r).is_file())
            });
        }
        let total = todo.len() * settings.protocol.episodes;
        let progress = if settings.progress {
            ProgressBar::new(total as u64).with_style(
                ProgressStyle::with_template(
                    "{elapsed_precise} [{bar:40}] {pos}/{len} episodes, eta {eta}",
                )
                .map_err(|e| ExperimentError::Invalid(e.to_string()))?,
            )
        } else {
            ProgressBar::hidden()
        };
        let records = run_experiment(
            make_env,
            learners,
            &todo,
            &settings.protocol,
            &tests,
            &progress,
            &|record| write_run(&runs_dir, &info, record),
        );
        progress.finish_and_clear();
        records
    })?;
    report(out)
}

/// Writes the all-runs CSVs, the figures and `summary.md` for the runs in
/// `dir`.
pub fn report(dir: &Path) -> Result<Report, ExperimentError> {
    let info = ExperimentInfo::read(dir)?;
    let records = read_runs(&dir.join(RUNS_DIR), &info)?;
    write_combined(dir, &info, &records)?;
    let optima = read_optimum_landings(dir, &info)?;
    let mut files = write_plots(dir, &info, &records, &optima)?;
    let summary = markdown(&info, &records);
    let path = dir.join(SUMMARY_FILE);
    fs::write(&path, &summary).map_err(io_at(&path))?;
    files.push(path);
    let path = dir.join(TIMING_SUMMARY_FILE);
    fs::write(&path, timing_markdown(&records)).map_err(io_at(&path))?;
    files.push(path);
    Ok(Report {
        runs: records.len(),
        summary,
        files,
    })
}

/// Redraws the figures of `dir` from its files, changing no result: from
/// the per-run files if `dir` has them (every figure), else from
/// `protocol.csv` and `evaluations.csv` alone (the learning and regret
/// curves), as kept for the long protocols.
pub fn replot(dir: &Path) -> Result<Report, ExperimentError> {
    let info = ExperimentInfo::read(dir)?;
    let runs_dir = dir.join(RUNS_DIR);
    let records = if runs_dir.is_dir() {
        read_runs(&runs_dir, &info)?
    } else {
        read_evaluations(dir)?
    };
    let optima = read_optimum_landings(dir, &info)?;
    let files = write_plots(dir, &info, &records, &optima)?;
    Ok(Report {
        runs: records.len(),
        summary: String::new(),
        files,
    })
}

/// Joins the run files of the parts of a split experiment into `out` and
/// reports on them. The parts must share protocol and environment; a run
/// found twice must be identical in both.
pub fn merge(inputs: &[PathBuf], out: &Path) -> Result<Report, ExperimentError> {
    let Some(first) = inputs.first() else {
        return Err(ExperimentError::Invalid(
            "merge needs at least one input directory".into(),
        ));
    };
    let info = ExperimentInfo::read(first)?;
    for dir in inputs {
        if ExperimentInfo::read(dir)? != info {
            return Err(ExperimentError::Invalid(format!(
                "{} and {} hold different protocols or environments",
                first.display(),
                dir.display()
            )));
        }
    }
    if out.join(PROTOCOL_FILE).exists() && ExperimentInfo::read(out)? != info {
        return Err(ExperimentError::Invalid(format!(
            "{} holds results of another protocol or environment",
            out.display()
        )));
    }
    let out_runs = out.join(RUNS_DIR);
    fs::create_dir_all(&out_runs).map_err(io_at(&out_runs))?;
    // The parts share the environment and the test set, so their optima
    // land alike; the first part's file stands for all.
    let optima = first.join(OPTIMUM_LANDINGS_FILE);
    if optima.is_file() {
        let dst = out.join(OPTIMUM_LANDINGS_FILE);
        fs::copy(&optima, &dst).map_err(io_at(&dst))?;
    }
    for dir in inputs {
        let runs_dir = dir.join(RUNS_DIR);
        for (method, run) in list_runs(&runs_dir)? {
            for kind in RUN_FILE_KINDS {
                let src = run_file(&runs_dir, kind, method, run);
                let dst = run_file(&out_runs, kind, method, run);
                let bytes = fs::read(&src).map_err(io_at(&src))?;
                if dst.exists() {
                    let existing = fs::read(&dst).map_err(io_at(&dst))?;
                    // Timing differs between repeats of a run; results must not.
                    if existing != bytes && kind != "timing" {
                        return Err(ExperimentError::Invalid(format!(
                            "{method} run {run} is in several parts with different results ({})",
                            src.display()
                        )));
                    }
                    continue;
                }
                fs::write(&dst, bytes).map_err(io_at(&dst))?;
            }
        }
    }
    info.write(out)?;
    report(out)
}
