//! The paper's experiment on the simulated COMPI arm (Metzen 2015, section 4).
//!
//! ```text
//! experiment [--methods random,bo-cps-ucb,bo-cps-es,aces-1,aces-20,aces-local]
//!            [--runs R] [--episodes E] [--full] [--seed S] [--out DIR]
//!            [--run-range A..B] [--threads N] [--inner-restarts N]
//!            [--hyperprior flat|log-normal] [--sample-precision f64|f32]
//!            [--resume] [--quiet]
//! experiment merge --out DIR PART_DIR...
//! experiment plot DIR
//! ```
//!
//! Default: 5 runs × 50 episodes into `results/`; `--full` is the paper's 20
//! runs (× 100 episodes, our choice of horizon). Outputs: see
//! `sim::experiment::output` and `sim::experiment::plot`.

use std::process::ExitCode;
use std::time::Instant;

use clap::Parser;
use sim::experiment::cli::{Cli, Command};
use sim::experiment::compi::Compi;
use sim::experiment::engine::EngineLearners;
use sim::experiment::pipeline;

fn main() -> ExitCode {
    let cli = Cli::parse();
    let start = Instant::now();
    let result = match &cli.command {
        Some(Command::Merge(args)) => pipeline::merge(&args.parts, &args.out),
        Some(Command::Plot(args)) => pipeline::replot(&args.dir),
        None => cli.run.settings().and_then(|settings| {
            let learners = EngineLearners {
                inner_restarts: cli.run.inner_restarts,
                inner_evaluations: cli.run.inner_evaluations,
                hyperprior: cli.run.hyperprior,
                sample_precision: cli.run.sample_precision,
                fit_restarts: cli.run.fit_restarts,
                n_samples: cli.run.samples,
                n_trial_points: cli.run.trial_points,
                ..EngineLearners::PAPER
            };
            pipeline::run(&settings, &Compi::paper, &learners)
        }),
    };
    match result {
        Ok(report) => {
            if !report.summary.is_empty() {
                println!("{}", report.summary);
            }
            for file in &report.files {
                println!("wrote {}", file.display());
            }
            println!(
                "{} runs, {:.1} s",
                report.runs,
                start.elapsed().as_secs_f64()
            );
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("experiment: {e}");
            ExitCode::FAILURE
        }
    }
}
