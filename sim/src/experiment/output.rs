//! Files of an experiment directory:
//!
//! - `protocol.csv` (key, value): environment description, protocol, optimum
//!   search and bounds; parts of a split experiment must agree on it to be
//!   merged;
//! - `runs/evaluations-<method>-<run>.csv`, `runs/trials-<method>-<run>.csv`,
//!   `runs/landings-<method>-<run>.csv`, `runs/timing-<method>-<run>.csv`:
//!   one run's results;
//! - `evaluations.csv` (method, run, policy, episode, mean_reward,
//!   mean_regret, max_regret): one row per run, evaluation point and policy
//!   readout, the means over the test contexts;
//! - `selected_contexts.csv` (method, run, episode, s0.., theta0.., reward,
//!   failed): every trial; a failed trial (a throw that never landed or
//!   blew up) has `failed` 1 and no reward;
//! - `landings.csv` (method, run, policy, episode, s0.., b0..): where the
//!   throws of each run's last evaluation landed, per test context s;
//! - `optimum_landings.csv` (s0.., b0..): where the dense search's best
//!   throw for each test context lands;
//! - `timing.csv` (method, run, seconds) and `timing.md`: wall time, the
//!   only files that differ between repeats;
//! - `summary.md` and the figures, SVG and PNG (see `plot`).
//!
//! Numbers are written in Rust's shortest round-trip form, so a file read
//! back gives the same bits and a report made from files equals one made
//! from memory.

use std::fs;
use std::path::{Path, PathBuf};

use super::environment::Bounds;
use super::error::{ExperimentError, csv_at, io_at};
use super::evaluation::OptimumLanding;
use super::method::Method;
use super::optimum::OptimumSearch;
use super::record::{Evaluation, LandingPoint, RunRecord, Trial};
use super::runner::Protocol;

pub const PROTOCOL_FILE: &str = "protocol.csv";
pub const RUNS_DIR: &str = "runs";
pub const EVALUATIONS_FILE: &str = "evaluations.csv";
pub const CONTEXTS_FILE: &str = "selected_contexts.csv";
pub const LANDINGS_FILE: &str = "landings.csv";
pub const OPTIMUM_LANDINGS_FILE: &str = "optimum_landings.csv";
pub const TIMING_FILE: &str = "timing.csv";
pub const SUMMARY_FILE: &str = "summary.md";
pub const TIMING_SUMMARY_FILE: &str = "timing.md";

const EVALUATION_HEADER: [&str; 7] = [
    "method",
    "run",
    "policy",
    "episode",
    "mean_reward",
    "mean_regret",
    "max_regret",
];

const TIMING_HEADER: [&str; 3] = ["method", "run", "seconds"];

/// What a set of runs was made with; equal for every part of a split
/// experiment.
#[derive(Clone, Debug, PartialEq)]
pub struct ExperimentInfo {
    pub description: String,
    /// The learners' settings ([`LearnerFactory::description`]).
    ///
    /// [`LearnerFactory::description`]: super::learner::LearnerFactory::description
    pub learners: String,
    pub protocol: Protocol,
    pub search: OptimumSearch,
    pub context_bounds: Bounds,
    pub param_bounds: Bounds,
}

fn join(values: &[f64]) -> String {
    values
        .iter()
        .map(f64::to_string)
        .collect::<Vec<_>>()
        .join(" ")
}

fn format_error(path: &Path, message: impl Into<String>) -> ExperimentError {
    ExperimentError::Format {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

fn parse<T: std::str::FromStr>(path: &Path, field: &str, text: &str) -> Result<T, ExperimentError> {
    text.parse()
        .map_err(|_| format_error(path, format!("field `{field}`: cannot read `{text}`")))
}

fn parse_list(path: &Path, field: &str, text: &str) -> Result<Vec<f64>, ExperimentError> {
    text.split_whitespace()
        .map(|t| parse(path, field, t))
        .collect()
}

impl ExperimentInfo {
    fn rows(&self) -> Vec<(&'static str, String)> {
        let p = &self.protocol;
        vec![
            ("description", self.description.clone()),
            ("learners", self.learners.clone()),
            ("seed", p.seed.to_string()),
            ("runs", p.runs.to_string()),
            ("episodes", p.episodes.to_string()),
            ("eval_every", p.eval_every.to_string()),
            ("test_grid", p.test_grid.to_string()),
            ("optimum_grid", self.search.grid.to_string()),
            ("optimum_refine_grid", self.search.refine_grid.to_string()),
            ("optimum_refinements", self.search.refinements.to_string()),
            ("context_lower", join(self.context_bounds.lower())),
            ("context_upper", join(self.context_bounds.upper())),
            ("param_lower", join(self.param_bounds.lower())),
            ("param_upper", join(self.param_bounds.upper())),
        ]
    }

    pub fn write(&self, dir: &Path) -> Result<(), ExperimentError> {
        let path = dir.join(PROTOCOL_FILE);
        let mut w = csv::Writer::from_path(&path).map_err(csv_at(&path))?;
        w.write_record(["key", "value"]).map_err(csv_at(&path))?;
        for (key, value) in self.rows() {
            w.write_record([key, value.as_str()])
                .map_err(csv_at(&path))?;
        }
        w.flush().map_err(io_at(&path))
    }

    pub fn read(dir: &Path) -> Result<Self, ExperimentError> {
        let path = dir.join(PROTOCOL_FILE);
        let mut r = csv::Reader::from_path(&path).map_err(csv_at(&path))?;
        let mut values = std::collections::BTreeMap::new();
        for record in r.records() {
            let record = record.map_err(csv_at(&path))?;
            if record.len() != 2 {
                return Err(format_error(&path, "every row needs a key and a value"));
            }
            values.insert(record[0].to_string(), record[1].to_string());
        }
        let get = |key: &str| {
            values
                .get(key)
                .map(String::as_str)
                .ok_or_else(|| format_error(&path, format!("missing `{key}`")))
        };
        let num = |key: &str| -> Result<usize, ExperimentError> { parse(&path, key, get(key)?) };
        let list = |key: &str| parse_list(&path, key, get(key)?);
        let info = ExperimentInfo {
            description: get("description")?.to_string(),
            learners: get("learners")?.to_string(),
            protocol: Protocol {
                runs: num("runs")?,
                episodes: num("episodes")?,
                eval_every: num("eval_every")?,
                seed: parse(&path, "seed", get("seed")?)?,
                test_grid: num("test_grid")?,
            },
            search: OptimumSearch {
                grid: num("optimum_grid")?,
                refine_grid: num("optimum_refine_grid")?,
                refinements: num("optimum_refinements")?,
            },
            context_bounds: Bounds::new(list("context_lower")?, list("context_upper")?)?,
            param_bounds: Bounds::new(list("param_lower")?, list("param_upper")?)?,
        };
        if info.rows().len() != values.len() {
            return Err(format_error(&path, "unknown keys"));
        }
        Ok(info)
    }
}

/// The kinds of per-run files.
pub(crate) const RUN_FILE_KINDS: [&str; 4] = ["evaluations", "trials", "landings", "timing"];

pub(crate) fn run_file(dir: &Path, kind: &str, method: Method, run: usize) -> PathBuf {
    dir.join(format!("{kind}-{}-{run:04}.csv", method.slug()))
}

fn trials_header(context_dim: usize, param_dim: usize) -> Vec<String> {
    let mut h = vec!["method".to_string(), "run".into(), "episode".into()];
    h.extend((0..context_dim).map(|i| format!("s{i}")));
    h.extend((0..param_dim).map(|i| format!("theta{i}")));
    h.push("reward".into());
    h.push("failed".into());
    h
}

fn landings_header(context_dim: usize) -> Vec<String> {
    let mut h = strings(&["method", "run", "policy", "episode"]);
    h.extend((0..context_dim).map(|i| format!("s{i}")));
    h.extend((0..context_dim).map(|i| format!("b{i}")));
    h
}

fn landing_row(method: Method, run: usize, l: &LandingPoint) -> Vec<String> {
    let mut row = vec![
        method.name().to_string(),
        run.to_string(),
        l.readout.slug().to_string(),
        l.episode.to_string(),
    ];
    row.extend(l.target.iter().chain(&l.point).map(f64::to_string));
    row
}

fn evaluation_row(method: Method, run: usize, e: &Evaluation) -> [String; 7] {
    [
        method.name().to_string(),
        run.to_string(),
        e.readout.slug().to_string(),
        e.episode.to_string(),
        e.mean_reward.to_string(),
        e.mean_regret.to_string(),
        e.max_regret.to_string(),
    ]
}

fn trial_row(method: Method, run: usize, t: &Trial) -> Vec<String> {
    let mut row = vec![
        method.name().to_string(),
        run.to_string(),
        t.episode.to_string(),
    ];
    row.extend(t.context.iter().chain(&t.params).map(f64::to_string));
    row.push(t.reward.map_or(String::new(), |r| r.to_string()));
    row.push(u8::from(t.reward.is_none()).to_string());
    row
}

/// Writes a CSV file through a temporary file and a rename, so a file that
/// exists is complete (an interrupted run leaves no half file to resume on).
fn write_rows<I, R>(path: &Path, header: &[String], rows: I) -> Result<(), ExperimentError>
where
    I: IntoIterator<Item = R>,
    R: IntoIterator<Item = String>,
{
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".partial");
    let tmp = PathBuf::from(tmp);
    let mut w = csv::Writer::from_path(&tmp).map_err(csv_at(&tmp))?;
    w.write_record(header).map_err(csv_at(&tmp))?;
    for row in rows {
        w.write_record(row).map_err(csv_at(&tmp))?;
    }
    w.flush().map_err(io_at(&tmp))?;
    drop(w);
    fs::rename(&tmp, path).map_err(io_at(path))
}

fn strings(fields: &[&str]) -> Vec<String> {
    fields.iter().map(|s| s.to_string()).collect()
}

/// Writes one run's four files into `runs_dir`.
pub fn write_run(
    runs_dir: &Path,
    info: &ExperimentInfo,
    record: &RunRecord,
) -> Result<(), ExperimentError> {
    fs::create_dir_all(runs_dir).map_err(io_at(runs_dir))?;
    let paths = RUN_FILE_KINDS.map(|kind| run_file(runs_dir, kind, record.method, record.run));
    write_tables(info, std::slice::from_ref(record), paths)
}

/// Writes the four tables of `records` (evaluations, trials, landings and
/// timing, the order of [`RUN_FILE_KINDS`]) to `paths`, each row led by its
/// run's method and number: one run's files or the all-runs files.
fn write_tables(
    info: &ExperimentInfo,
    records: &[RunRecord],
    paths: [PathBuf; 4],
) -> Result<(), ExperimentError> {
    let [evaluations, trials, landings, timing] = paths;
    let (cd, pd) = (info.context_bounds.dim(), info.param_bounds.dim());
    write_rows(
        &evaluations,
        &strings(&EVALUATION_HEADER),
        per_run(records, |rec| &rec.evaluations, evaluation_row),
    )?;
    write_rows(
        &trials,
        &trials_header(cd, pd),
        per_run(records, |rec| &rec.trials, trial_row),
    )?;
    write_rows(
        &landings,
        &landings_header(cd),
        per_run(records, |rec| &rec.landings, landing_row),
    )?;
    write_rows(
        &timing,
        &strings(&TIMING_HEADER),
        records.iter().map(|rec| {
            [
                rec.method.name().to_string(),
                rec.run.to_string(),
                rec.seconds.to_string(),
            ]
        }),
    )
}

/// The rows `row` makes of the items (evaluations, trials or landings) of
/// every run in `records`, run by run.
fn per_run<'a, T: 'a, R: 'a>(
    records: &'a [RunRecord],
    items: fn(&RunRecord) -> &Vec<T>,
    row: fn(Method, usize, &T) -> R,
) -> impl Iterator<Item = R> + 'a {
    records
        .iter()
        .flat_map(move |rec| items(rec).iter().map(move |x| row(rec.method, rec.run, x)))
}

/// Reads a CSV file's rows after checking its header.
fn read_rows(path: &Path, header: &[String]) -> Result<Vec<csv::StringRecord>, ExperimentError> {
    let mut r = csv::Reader::from_path(path).map_err(csv_at(path))?;
    let found = r.headers().map_err(csv_at(path))?;
    if found.iter().ne(header.iter().map(String::as_str)) {
        return Err(format_error(
            path,
            format!("header {found:?}, expected {header:?}"),
        ));
    }
    r.records().map(|rec| rec.map_err(csv_at(path))).collect()
}

/// Checks that a row belongs to the run its file is named after.
fn check_owner(
    path: &Path,
    row: &csv::StringRecord,
    method: Method,
    run: usize,
) -> Result<(), ExperimentError> {
    let m: Method = parse(path, "method", &row[0])?;
    let r: usize = parse(path, "run", &row[1])?;
    if (m, r) != (method, run) {
        return Err(format_error(
            path,
            format!("row of {m} run {r} in the file of {method} run {run}"),
        ));
    }
    Ok(())
}

fn read_run(
    runs_dir: &Path,
    info: &ExperimentInfo,
    method: Method,
    run: usize,
) -> Result<RunRecord, ExperimentError> {
    let (cd, pd) = (info.context_bounds.dim(), info.param_bounds.dim());
    let file = |kind| run_file(runs_dir, kind, method, run);
    let evaluations = read_owned(
        &file("evaluations"),
        &strings(&EVALUATION_HEADER),
        (method, run),
        evaluation_of,
    )?;
    let trials = read_owned(
        &file("trials"),
        &trials_header(cd, pd),
        (method, run),
        |path, row| trial_of(path, row, cd, pd),
    )?;
    let landings = read_owned(
        &file("landings"),
        &landings_header(cd),
        (method, run),
        |path, row| landing_of(path, row, cd),
    )?;
    let path = run_file(runs_dir, "timing", method, run);
    let rows = read_rows(&path, &strings(&TIMING_HEADER))?;
    let [row] = rows.as_slice() else {
        return Err(format_error(&path, "expected one row"));
    };
    check_owner(&path, row, method, run)?;
    Ok(RunRecord {
        method,
        run,
        evaluations,
        trials,
        landings,
        seconds: parse(&path, "seconds", &row[2])?,
    })
}

/// The rows of the run file `path` read by `of`, each first checked to
/// belong to `owner`, the run's method and number.
fn read_owned<T>(
    path: &Path,
    header: &[String],
    owner: (Method, usize),
    of: impl Fn(&Path, &csv::StringRecord) -> Result<T, ExperimentError>,
) -> Result<Vec<T>, ExperimentError> {
    let (method, run) = owner;
    read_rows(path, header)?
        .iter()
        .map(|row| {
            check_owner(path, row, method, run)?;
            of(path, row)
        })
        .collect()
}

/// The evaluation of a row written by `evaluation_row`.
fn evaluation_of(path: &Path, row: &csv::StringRecord) -> Result<Evaluation, ExperimentError> {
    Ok(Evaluation {
        readout: parse(path, "policy", &row[2])?,
        episode: parse(path, "episode", &row[3])?,
        mean_reward: parse(path, "mean_reward", &row[4])?,
        mean_regret: parse(path, "mean_regret", &row[5])?,
        max_regret: parse(path, "max_regret", &row[6])?,
    })
}

/// The trial of a row written by `trial_row`, `cd` context and `pd`
/// parameter values.
fn trial_of(
    path: &Path,
    row: &csv::StringRecord,
    cd: usize,
    pd: usize,
) -> Result<Trial, ExperimentError> {
    let values: Vec<f64> = (3..3 + cd + pd)
        .map(|i| parse(path, "trial value", &row[i]))
        .collect::<Result<_, _>>()?;
    let (reward, failed) = (&row[3 + cd + pd], &row[4 + cd + pd]);
    let reward = match failed {
        "0" => Some(parse(path, "reward", reward)?),
        "1" if reward.is_empty() => None,
        _ => return Err(format_error(path, "a failed trial has no reward")),
    };
    Ok(Trial {
        episode: parse(path, "episode", &row[2])?,
        context: values[..cd].to_vec(),
        params: values[cd..].to_vec(),
        reward,
    })
}

/// The landing of a row written by `landing_row`, in `cd` dimensions.
fn landing_of(
    path: &Path,
    row: &csv::StringRecord,
    cd: usize,
) -> Result<LandingPoint, ExperimentError> {
    let values: Vec<f64> = (4..4 + 2 * cd)
        .map(|i| parse(path, "landing value", &row[i]))
        .collect::<Result<_, _>>()?;
    Ok(LandingPoint {
        readout: parse(path, "policy", &row[2])?,
        episode: parse(path, "episode", &row[3])?,
        target: values[..cd].to_vec(),
        point: values[cd..].to_vec(),
    })
}

/// The (method, run) pairs whose files are in `runs_dir`, found by the
/// evaluation files' names, in method order then run.
pub fn list_runs(runs_dir: &Path) -> Result<Vec<(Method, usize)>, ExperimentError> {
    let mut found = Vec::new();
    if !runs_dir.exists() {
        return Ok(found);
    }
    for entry in fs::read_dir(runs_dir).map_err(io_at(runs_dir))? {
        let name = entry.map_err(io_at(runs_dir))?.file_name();
        let Some(stem) = name
            .to_str()
            .and_then(|n| n.strip_prefix("evaluations-"))
            .and_then(|n| n.strip_suffix(".csv"))
        else {
            continue;
        };
        let parsed = stem.rsplit_once('-').and_then(|(slug, run)| {
            Some((slug.parse::<Method>().ok()?, run.parse::<usize>().ok()?))
        });
        match parsed {
            Some(pair) => found.push(pair),
            None => return Err(format_error(&runs_dir.join(&name), "not a run file name")),
        }
    }
    found.sort();
    Ok(found)
}

/// Every run in `runs_dir`, in method order then run.
pub fn read_runs(
    runs_dir: &Path,
    info: &ExperimentInfo,
) -> Result<Vec<RunRecord>, ExperimentError> {
    list_runs(runs_dir)?
        .into_iter()
        .map(|(m, r)| read_run(runs_dir, info, m, r))
        .collect()
}

fn optimum_landings_header(context_dim: usize) -> Vec<String> {
    let mut h: Vec<String> = (0..context_dim).map(|i| format!("s{i}")).collect();
    h.extend((0..context_dim).map(|i| format!("b{i}")));
    h
}

/// Writes `optimum_landings.csv` into `dir`.
pub fn write_optimum_landings(
    dir: &Path,
    info: &ExperimentInfo,
    landings: &[OptimumLanding],
) -> Result<(), ExperimentError> {
    write_rows(
        &dir.join(OPTIMUM_LANDINGS_FILE),
        &optimum_landings_header(info.context_bounds.dim()),
        landings
            .iter()
            .map(|l| l.target.iter().chain(&l.point).map(f64::to_string)),
    )
}

/// The optima's landings of `dir`, empty if it has no such file (a
/// directory made before they were recorded).
pub fn read_optimum_landings(
    dir: &Path,
    info: &ExperimentInfo,
) -> Result<Vec<OptimumLanding>, ExperimentError> {
    let path = dir.join(OPTIMUM_LANDINGS_FILE);
    if !path.is_file() {
        return Ok(Vec::new());
    }
    let cd = info.context_bounds.dim();
    read_rows(&path, &optimum_landings_header(cd))?
        .iter()
        .map(|row| {
            let values: Vec<f64> = (0..2 * cd)
                .map(|i| parse(&path, "landing value", &row[i]))
                .collect::<Result<_, _>>()?;
            Ok(OptimumLanding {
                target: values[..cd].to_vec(),
                point: values[cd..].to_vec(),
            })
        })
        .collect()
}

/// The runs of the all-runs `evaluations.csv` in `dir`, evaluations only
/// (no trials, landings or times): enough to re-plot the curves of a
/// directory that keeps no per-run files.
pub fn read_evaluations(dir: &Path) -> Result<Vec<RunRecord>, ExperimentError> {
    let path = dir.join(EVALUATIONS_FILE);
    let mut records: Vec<RunRecord> = Vec::new();
    for row in read_rows(&path, &strings(&EVALUATION_HEADER))? {
        let method: Method = parse(&path, "method", &row[0])?;
        let run: usize = parse(&path, "run", &row[1])?;
        let evaluation = evaluation_of(&path, &row)?;
        match records.last_mut() {
            Some(last) if (last.method, last.run) == (method, run) => {
                last.evaluations.push(evaluation)
            }
            _ => records.push(RunRecord {
                method,
                run,
                evaluations: vec![evaluation],
                trials: Vec::new(),
                landings: Vec::new(),
                seconds: 0.0,
            }),
        }
    }
    Ok(records)
}

/// Writes the four all-runs files into `dir`.
pub fn write_combined(
    dir: &Path,
    info: &ExperimentInfo,
    records: &[RunRecord],
) -> Result<(), ExperimentError> {
    let paths = [EVALUATIONS_FILE, CONTEXTS_FILE, LANDINGS_FILE, TIMING_FILE].map(|f| dir.join(f));
    write_tables(info, records, paths)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::experiment::method::Readout;

    pub(crate) fn scratch_dir(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("aces-sim-{name}-{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(&dir).unwrap();
        dir
    }

    pub(crate) fn info() -> ExperimentInfo {
        ExperimentInfo {
            description: "toy, with a comma".into(),
            learners: "toy learners, inner_restarts = 2".into(),
            protocol: Protocol::quick(7),
            search: OptimumSearch::default(),
            context_bounds: Bounds::new(vec![1.0, -1.0], vec![2.5, 1.0]).unwrap(),
            param_bounds: Bounds::new(
                vec![0.4, -std::f64::consts::FRAC_PI_2],
                vec![2.0, std::f64::consts::FRAC_PI_2],
            )
            .unwrap(),
        }
    }

    /// [`record`] of each (method, run), in order.
    fn records(of: &[(Method, usize)]) -> Vec<RunRecord> {
        of.iter()
            .map(|&(method, run)| record(method, run))
            .collect()
    }

    pub(crate) fn record(method: Method, run: usize) -> RunRecord {
        let x = run as f64 + 0.1;
        RunRecord {
            method,
            run,
            evaluations: vec![
                Evaluation {
                    readout: Readout::Creps,
                    episode: 0,
                    mean_reward: -x / 3.0,
                    mean_regret: x / 7.0,
                    max_regret: x,
                },
                Evaluation {
                    readout: Readout::Creps,
                    episode: 10,
                    mean_reward: -x / 9.0,
                    mean_regret: 1e-17,
                    max_regret: 0.3,
                },
                Evaluation {
                    readout: Readout::Model,
                    episode: 10,
                    mean_reward: -x / 8.0,
                    mean_regret: 2e-3,
                    max_regret: 0.2,
                },
            ],
            trials: (1..=3)
                .map(|e| Trial {
                    episode: e,
                    context: vec![1.0 + 0.1 * e as f64, -0.3],
                    params: vec![1.0 / 3.0, x],
                    // The second trial failed.
                    reward: (e != 2).then(|| -(e as f64).sqrt()),
                })
                .collect(),
            landings: vec![
                LandingPoint {
                    readout: Readout::Creps,
                    episode: 10,
                    target: vec![1.1875, -0.75],
                    point: vec![1.2 + x / 10.0, -0.7],
                },
                LandingPoint {
                    readout: Readout::Model,
                    episode: 10,
                    target: vec![1.1875, -0.75],
                    point: vec![1.19, -0.76 + x / 100.0],
                },
            ],
            seconds: 0.25,
        }
    }

    #[test]
    fn protocol_file_round_trips() {
        let dir = scratch_dir("protocol");
        info().write(&dir).unwrap();
        assert_eq!(ExperimentInfo::read(&dir).unwrap(), info());
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn run_files_round_trip_bit_exactly() {
        let dir = scratch_dir("runfiles");
        let records = records(&[
            (Method::Random, 3),
            (Method::Aces20, 0),
            (Method::Random, 1),
        ]);
        for r in &records {
            write_run(&dir, &info(), r).unwrap();
        }
        let back = read_runs(&dir, &info()).unwrap();
        let order: Vec<_> = back.iter().map(|r| (r.method, r.run)).collect();
        assert_eq!(
            order,
            [
                (Method::Random, 1),
                (Method::Random, 3),
                (Method::Aces20, 0)
            ]
        );
        for r in &back {
            assert_eq!(
                r,
                records
                    .iter()
                    .find(|x| (x.method, x.run) == (r.method, r.run))
                    .unwrap()
            );
        }
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn combined_files_hold_one_row_per_evaluation_and_trial() {
        let dir = scratch_dir("combined");
        let records = records(&[(Method::Random, 0), (Method::BoCpsEs, 0)]);
        write_combined(&dir, &info(), &records).unwrap();
        let rows = rows_under(
            &dir,
            EVALUATIONS_FILE,
            "method,run,policy,episode,mean_reward,mean_regret,max_regret",
        );
        assert_eq!(rows.len(), 6);
        assert!(rows[3].starts_with("BO-CPS-ES,0,creps,0,"));
        assert!(rows[5].starts_with("BO-CPS-ES,0,model,10,"));
        let rows = rows_under(
            &dir,
            CONTEXTS_FILE,
            "method,run,episode,s0,s1,theta0,theta1,reward,failed",
        );
        assert_eq!(rows.len(), 6);
        let failed: Vec<&str> = rows.iter().map(|l| l.rsplit(',').next().unwrap()).collect();
        assert_eq!(failed, ["0", "1", "0", "0", "1", "0"]);
        assert!(rows[1].ends_with(",,1"));
        let rows = rows_under(&dir, LANDINGS_FILE, "method,run,policy,episode,s0,s1,b0,b1");
        assert_eq!(rows.len(), 4);
        fs::remove_dir_all(&dir).unwrap();
    }

    /// The rows of the file `name` in `dir` below its header line, which
    /// must be `header`.
    fn rows_under(dir: &Path, name: &str, header: &str) -> Vec<String> {
        let text = fs::read_to_string(dir.join(name)).unwrap();
        let mut lines = text.lines().map(str::to_string);
        assert_eq!(lines.next().as_deref(), Some(header));
        lines.collect()
    }

    #[test]
    fn the_combined_evaluations_read_back_as_runs_without_trials() {
        let dir = scratch_dir("readevals");
        let records = records(&[(Method::Random, 0), (Method::Random, 1), (Method::Aces1, 0)]);
        write_combined(&dir, &info(), &records).unwrap();
        let back = read_evaluations(&dir).unwrap();
        assert_eq!(back.len(), 3);
        for (b, r) in back.iter().zip(&records) {
            assert_eq!((b.method, b.run), (r.method, r.run));
            assert_eq!(b.evaluations, r.evaluations);
            assert!(b.trials.is_empty() && b.landings.is_empty());
        }
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn optimum_landings_round_trip_and_a_missing_file_reads_as_none() {
        let dir = scratch_dir("optlandings");
        assert!(read_optimum_landings(&dir, &info()).unwrap().is_empty());
        let landings = vec![
            OptimumLanding {
                target: vec![1.1875, -0.75],
                point: vec![1.0 / 3.0, -0.2],
            },
            OptimumLanding {
                target: vec![2.3125, 0.75],
                point: vec![1.9, 0.3],
            },
        ];
        write_optimum_landings(&dir, &info(), &landings).unwrap();
        assert_eq!(read_optimum_landings(&dir, &info()).unwrap(), landings);
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_row_in_the_wrong_file_is_an_error() {
        let dir = scratch_dir("owner");
        write_run(&dir, &info(), &record(Method::Random, 2)).unwrap();
        fs::rename(
            run_file(&dir, "evaluations", Method::Random, 2),
            run_file(&dir, "evaluations", Method::Random, 5),
        )
        .unwrap();
        for kind in ["trials", "landings", "timing"] {
            fs::copy(
                run_file(&dir, kind, Method::Random, 2),
                run_file(&dir, kind, Method::Random, 5),
            )
            .unwrap();
        }
        assert!(matches!(
            read_runs(&dir, &info()),
            Err(ExperimentError::Format { .. })
        ));
        fs::remove_dir_all(&dir).unwrap();
    }
}
