//! The command line of the `experiment` binary.
//!
//! `experiment [OPTIONS]` runs (part of) the experiment into `--out`;
//! `experiment merge --out DIR PART...` joins the parts of a split one;
//! `experiment plot DIR` redraws a results directory's figures.

use std::ops::Range;
use std::path::PathBuf;

use aces::{Hyperprior, SamplePrecision};
use clap::{Args, Parser, Subcommand};

use super::error::ExperimentError;
use super::method::Method;
use super::optimum::OptimumSearch;
use super::pipeline::RunSettings;
use super::runner::Protocol;

#[derive(Parser, Debug, PartialEq)]
#[command(
    name = "experiment",
    about = "The ACES paper's experiment: methods × runs × episodes, CSV, SVG and PNG plots and a summary",
    args_conflicts_with_subcommands = true
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Option<Command>,
    #[command(flatten)]
    pub run: RunArgs,
}

#[derive(Subcommand, Debug, PartialEq)]
pub enum Command {
    /// Join the run files of the parts of a split experiment and report on them.
    Merge(MergeArgs),
    /// Redraw the figures (SVG and PNG) of a results directory from its
    /// files; only the curves if it keeps no per-run files.
    Plot(PlotArgs),
}

#[derive(Args, Debug, PartialEq)]
pub struct PlotArgs {
    /// The results directory (an experiment's --out).
    pub dir: PathBuf,
}

#[derive(Args, Debug, PartialEq)]
pub struct MergeArgs {
    /// Directory for the merged results.
    #[arg(long)]
    pub out: PathBuf,
    /// The parts' --out directories.
    #[arg(required = true)]
    pub parts: Vec<PathBuf>,
}

#[derive(Args, Debug, PartialEq)]
pub struct RunArgs {
    /// Methods to compare, comma-separated: the paper's five by default;
    /// `aces-local` (ACES_local) on request.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "random,bo-cps-ucb,bo-cps-es,aces-1,aces-20"
    )]
    pub methods: Vec<Method>,
    /// Independent runs per method [default: 5; 20 with --full].
    #[arg(long)]
    pub runs: Option<usize>,
    /// Episodes (trials) per run [default: 50; 100 with --full].
    #[arg(long)]
    pub episodes: Option<usize>,
    /// Base seed; every run's randomness follows from it.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Output directory.
    #[arg(long, default_value = "results")]
    pub out: PathBuf,
    /// The paper's protocol: 20 runs of 100 episodes.
    #[arg(long)]
    pub full: bool,
    /// Run only runs a..b (0-based, end excluded) of the experiment, to split
    /// it across machines; join the parts with `merge`.
    #[arg(long, value_name = "A..B", value_parser = parse_range)]
    pub run_range: Option<Range<usize>>,
    /// Worker threads [default: all cores].
    #[arg(long)]
    pub threads: Option<usize>,
    /// Evaluate the policy every this many episodes.
    #[arg(long, default_value_t = 10)]
    pub eval_every: usize,
    /// Test contexts per side of the evaluation grid.
    #[arg(long, default_value_t = 4)]
    pub test_grid: usize,
    /// Cache directory for the per-context optima [default: OUT/cache].
    #[arg(long)]
    pub cache_dir: Option<PathBuf>,
    /// No progress bar or messages.
    #[arg(long)]
    pub quiet: bool,
    /// Skip runs whose files OUT already holds (after an interrupted job).
    #[arg(long)]
    pub resume: bool,
    /// Further CMA-ES runs of the inner search of ES, ACES and ACES_local
    /// (UCB's DIRECT and L-BFGS have none: they already reach a 20 times
    /// larger search's value) [default: the library's].
    #[arg(long)]
    pub inner_restarts: Option<usize>,
    /// Evaluations per run of the inner search (CMA-ES, and DIRECT for UCB
    /// and the model policy) [default: the library's, the paper's 100;
    /// `Config::recommended` runs 200].
    #[arg(long)]
    pub inner_evaluations: Option<usize>,
    /// Prior of the hyperparameter fit: `flat` (the paper's maximum
    /// likelihood) or `log-normal` (MAP) [default: the library's].
    #[arg(long, value_parser = parse_hyperprior)]
    pub hyperprior: Option<Hyperprior>,
    /// Arithmetic of the Monte Carlo samples of ES, ACES and ACES_local:
    /// `f64` (the reference code's) or `f32` [default: the library's,
    /// f64]. Recorded with the learners' settings only when given.
    #[arg(long, value_parser = parse_sample_precision)]
    pub sample_precision: Option<SamplePrecision>,
    /// Random L-BFGS restarts of the hyperparameter fit besides its warm
    /// start (0: the warm start alone, half the fit's work) [default: the
    /// library's, the reference's 1]. Recorded with the learners' settings
    /// only when given.
    #[arg(long)]
    pub fit_restarts: Option<usize>,
    /// Monte Carlo samples S of the argmax distribution in ES, ACES and
    /// ACES_local [default: the library's, the paper's 1000]. Recorded
    /// with the learners' settings only when given.
    #[arg(long)]
    pub samples: Option<usize>,
    /// Trial points per context from which ES, ACES and ACES_local draw
    /// their representers [default: the library's, the paper's 500].
    /// Recorded with the learners' settings only when given.
    #[arg(long)]
    pub trial_points: Option<usize>,
}

fn parse_hyperprior(text: &str) -> Result<Hyperprior, String> {
    match text {
        "flat" => Ok(Hyperprior::Flat),
        "log-normal" => Ok(Hyperprior::LogNormal),
        _ => Err(format!("`{text}` is not flat or log-normal")),
    }
}

fn parse_sample_precision(text: &str) -> Result<SamplePrecision, String> {
    match text {
        "f64" => Ok(SamplePrecision::F64),
        "f32" => Ok(SamplePrecision::F32),
        _ => Err(format!("`{text}` is not f64 or f32")),
    }
}

/// Parses `a..b` with a < b.
fn parse_range(text: &str) -> Result<Range<usize>, String> {
    let (a, b) = text
        .split_once("..")
        .ok_or_else(|| format!("`{text}` is not of the form a..b"))?;
    let a: usize = a
        .trim()
        .parse()
        .map_err(|_| format!("`{a}` is not a run index"))?;
    let b: usize = b
        .trim()
        .parse()
        .map_err(|_| format!("`{b}` is not a run index"))?;
    if a >= b {
        return Err(format!("empty run range {a}..{b}"));
    }
    Ok(a..b)
}

impl RunArgs {
    /// The settings these arguments stand for; explicit --runs/--episodes
    /// override those of --full.
    pub fn settings(&self) -> Result<RunSettings, ExperimentError> {
        let base = if self.full {
            Protocol::full(self.seed)
        } else {
            Protocol::quick(self.seed)
        };
        let protocol = Protocol {
            runs: self.runs.unwrap_or(base.runs),
            episodes: self.episodes.unwrap_or(base.episodes),
            eval_every: self.eval_every,
            test_grid: self.test_grid,
            ..base
        };
        protocol.validate()?;
        let runs = self.run_range.clone().unwrap_or(0..protocol.runs);
        if runs.end > protocol.runs {
            return Err(ExperimentError::Invalid(format!(
                "--run-range {runs:?} exceeds the {} runs of the experiment",
                protocol.runs
            )));
        }
        let mut methods = self.methods.clone();
        methods.sort();
        methods.dedup();
        Ok(RunSettings {
            protocol,
            methods,
            runs,
            out: self.out.clone(),
            cache_dir: self.cache_dir.clone(),
            search: OptimumSearch::default(),
            threads: self.threads,
            progress: !self.quiet,
            resume: self.resume,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(args: &[&str]) -> Result<Cli, clap::Error> {
        Cli::try_parse_from(std::iter::once("experiment").chain(args.iter().copied()))
    }

    #[test]
    fn defaults_are_the_quick_protocol_with_the_papers_methods_into_results() {
        let s = parse(&[]).unwrap().run.settings().unwrap();
        assert_eq!(s.protocol, Protocol::quick(0));
        assert_eq!(s.methods, Method::ALL[..5]);
        assert!(!s.methods.contains(&Method::AcesLocal));
        assert_eq!(s.runs, 0..5);
        assert_eq!(s.out, PathBuf::from("results"));
        assert!(s.progress && !s.resume);
        // The library's sample precision (f64) unless asked.
        assert_eq!(parse(&[]).unwrap().run.sample_precision, None);
        assert_eq!(parse(&[]).unwrap().run.fit_restarts, None);
        assert_eq!(parse(&[]).unwrap().run.samples, None);
        assert_eq!(parse(&[]).unwrap().run.trial_points, None);
    }

    #[test]
    fn full_is_the_paper_protocol_and_explicit_values_override_it() {
        let s = parse(&["--full"]).unwrap().run.settings().unwrap();
        assert_eq!((s.protocol.runs, s.protocol.episodes), (20, 100));
        let s = parse(&["--full", "--episodes", "60"])
            .unwrap()
            .run
            .settings()
            .unwrap();
        assert_eq!((s.protocol.runs, s.protocol.episodes), (20, 60));
    }

    #[test]
    fn every_option_reaches_the_settings() {
        let cli = parse(&[
            "--methods",
            "ACES_20,random,aces-local,aces-20",
            "--runs",
            "8",
            "--episodes",
            "30",
            "--seed",
            "11",
            "--out",
            "x",
            "--run-range",
            "2..5",
            "--threads",
            "3",
            "--eval-every",
            "5",
            "--test-grid",
            "3",
            "--cache-dir",
            "c",
            "--quiet",
            "--resume",
            "--inner-restarts",
            "4",
            "--inner-evaluations",
            "200",
            "--hyperprior",
            "log-normal",
            "--sample-precision",
            "f32",
            "--fit-restarts",
            "0",
            "--samples",
            "250",
            "--trial-points",
            "125",
        ])
        .unwrap();
        let s = cli.run.settings().unwrap();
        assert_eq!(
            s.methods,
            [Method::Random, Method::Aces20, Method::AcesLocal]
        );
        assert_eq!(
            s.protocol,
            Protocol {
                runs: 8,
                episodes: 30,
                eval_every: 5,
                seed: 11,
                test_grid: 3
            }
        );
        assert_eq!(s.runs, 2..5);
        assert_eq!(s.out, PathBuf::from("x"));
        assert_eq!(s.cache_dir, Some(PathBuf::from("c")));
        assert_eq!(s.threads, Some(3));
        assert!(!s.progress && s.resume);
        assert_eq!(cli.run.inner_restarts, Some(4));
        assert_eq!(cli.run.inner_evaluations, Some(200));
        assert_eq!(cli.run.hyperprior, Some(Hyperprior::LogNormal));
        assert_eq!(cli.run.sample_precision, Some(SamplePrecision::F32));
        assert_eq!(cli.run.fit_restarts, Some(0));
        assert_eq!(cli.run.samples, Some(250));
        assert_eq!(cli.run.trial_points, Some(125));
    }

    #[test]
    fn bad_methods_ranges_and_counts_are_refused() {
        assert!(parse(&["--methods", "aces"]).is_err());
        assert!(parse(&["--sample-precision", "f16"]).is_err());
        assert!(parse(&["--fit-restarts", "-1"]).is_err());
        assert!(parse(&["--hyperprior", "normal"]).is_err());
        assert!(parse(&["--run-range", "3..3"]).is_err());
        assert!(parse(&["--run-range", "3"]).is_err());
        assert!(
            parse(&["--run-range", "6..7"])
                .unwrap()
                .run
                .settings()
                .is_err()
        );
        assert!(parse(&["--runs", "0"]).unwrap().run.settings().is_err());
    }

    #[test]
    fn merge_takes_an_output_and_parts_and_excludes_run_options() {
        let cli = parse(&["merge", "--out", "all", "a", "b"]).unwrap();
        assert_eq!(
            cli.command,
            Some(Command::Merge(MergeArgs {
                out: "all".into(),
                parts: vec!["a".into(), "b".into()],
            }))
        );
        assert!(parse(&["merge", "--out", "all"]).is_err());
        assert!(parse(&["--runs", "3", "merge", "--out", "all", "a"]).is_err());
    }

    #[test]
    fn plot_takes_one_results_directory() {
        let cli = parse(&["plot", "sim/figures/full"]).unwrap();
        assert_eq!(
            cli.command,
            Some(Command::Plot(PlotArgs {
                dir: "sim/figures/full".into()
            }))
        );
        assert!(parse(&["plot"]).is_err());
    }
}
