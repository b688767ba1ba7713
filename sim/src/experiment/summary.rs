//! Statistics over runs and the Markdown summary table.

use std::collections::BTreeMap;

use super::environment::Bounds;
use super::method::{Method, Readout};
use super::output::ExperimentInfo;
use super::record::RunRecord;

/// Share of a side's width within which a context counts as near the edge.
pub const BOUNDARY_FRACTION: f64 = 0.1;

/// Sample mean and standard error of the mean, s / √n with the n − 1 sample
/// standard deviation s; the error is `None` for fewer than two values.
pub fn mean_and_standard_error(values: &[f64]) -> (f64, Option<f64>) {
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    if values.len() < 2 {
        return (mean, None);
    }
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, Some((var / n).sqrt()))
}

/// One point of a learning curve: the mean over runs at one episode.
#[derive(Clone, Debug, PartialEq)]
pub struct CurvePoint {
    pub episode: usize,
    pub runs: usize,
    pub reward: (f64, Option<f64>),
    pub regret: (f64, Option<f64>),
}

/// A method's learning curve with the policy read as `readout`, episode by
/// episode, over the runs that were evaluated at that episode.
pub fn curve(records: &[RunRecord], method: Method, readout: Readout) -> Vec<CurvePoint> {
    let mut by_episode: BTreeMap<usize, (Vec<f64>, Vec<f64>)> = BTreeMap::new();
    for rec in records.iter().filter(|r| r.method == method) {
        for e in rec.evaluations.iter().filter(|e| e.readout == readout) {
            let entry = by_episode.entry(e.episode).or_default();
            entry.0.push(e.mean_reward);
            entry.1.push(e.mean_regret);
        }
    }
    by_episode
        .into_iter()
        .map(|(episode, (rewards, regrets))| CurvePoint {
            episode,
            runs: rewards.len(),
            reward: mean_and_standard_error(&rewards),
            regret: mean_and_standard_error(&regrets),
        })
        .collect()
}

/// Fraction of the contexts of `method`'s trials (all runs, all episodes)
/// that lie near the context box's edge.
pub fn boundary_share(records: &[RunRecord], method: Method, bounds: &Bounds) -> f64 {
    let (mut near, mut all) = (0usize, 0usize);
    for t in records
        .iter()
        .filter(|r| r.method == method)
        .flat_map(|r| &r.trials)
    {
        all += 1;
        near += usize::from(bounds.near_edge(&t.context, BOUNDARY_FRACTION));
    }
    near as f64 / all.max(1) as f64
}

/// The run whose last evaluation (read as `readout`) has the median mean
/// reward (the lower median for an even count; ties go to the lower run
/// index): the paper's "single representative run".
pub fn representative_run(
    records: &[RunRecord],
    method: Method,
    readout: Readout,
) -> Option<usize> {
    let mut finals: Vec<(f64, usize)> = records
        .iter()
        .filter(|r| r.method == method)
        .filter_map(|r| {
            let last = r.evaluations.iter().rev().find(|e| e.readout == readout)?;
            Some((last.mean_reward, r.run))
        })
        .collect();
    finals.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    finals.get(finals.len().checked_sub(1)? / 2).map(|f| f.1)
}

/// The methods present in `records`, in the paper's order.
pub fn methods_in(records: &[RunRecord]) -> Vec<Method> {
    Method::ALL
        .into_iter()
        .filter(|m| records.iter().any(|r| r.method == *m))
        .collect()
}

/// The readouts present in `records`, in [`Readout::ALL`] order.
pub fn readouts_in(records: &[RunRecord]) -> Vec<Readout> {
    Readout::ALL
        .into_iter()
        .filter(|r| {
            records
                .iter()
                .any(|rec| rec.evaluations.iter().any(|e| e.readout == *r))
        })
        .collect()
}

/// Episodes the ablation tables report regret at (those the protocol has).
pub const TABLE_EPISODES: [usize; 4] = [10, 20, 50, 100];

/// Per run of `method`, its mean regret over all evaluations read as
/// `readout`.
pub fn mean_regret_per_run(records: &[RunRecord], method: Method, readout: Readout) -> Vec<f64> {
    records
        .iter()
        .filter(|r| r.method == method)
        .filter_map(|r| {
            let regrets: Vec<f64> = r
                .evaluations
                .iter()
                .filter(|e| e.readout == readout)
                .map(|e| e.mean_regret)
                .collect();
            (!regrets.is_empty()).then(|| regrets.iter().sum::<f64>() / regrets.len() as f64)
        })
        .collect()
}

/// One readout's table: per method the final reward, the regret at
/// [`TABLE_EPISODES`], the mean regret over evaluations and the boundary
/// share.
fn readout_table(info: &ExperimentInfo, records: &[RunRecord], readout: Readout) -> String {
    let p = &info.protocol;
    let episodes: Vec<usize> = TABLE_EPISODES
        .into_iter()
        .filter(|&e| e <= p.episodes && p.is_evaluation_point(e))
        .collect();
    let mut s = format!(
        "## Policy: {}\n\n| Method | Runs | Final reward |",
        readout.name()
    );
    for e in &episodes {
        s.push_str(&format!(" Regret ep {e} |"));
    }
    s.push_str(" Mean regret | Boundary share |\n|---|---|---|");
    s.push_str(&"---|".repeat(episodes.len() + 2));
    s.push('\n');
    for method in methods_in(records) {
        let runs = records.iter().filter(|r| r.method == method).count();
        let runs_text = if runs < p.runs {
            format!("{runs} of {}", p.runs)
        } else {
            runs.to_string()
        };
        let points = curve(records, method, readout);
        let final_reward = points
            .last()
            .map_or("–".to_string(), |last| with_error(last.reward));
        s.push_str(&format!(
            "| {} | {runs_text} | {final_reward} |",
            method.name()
        ));
        for e in &episodes {
            let cell = points
                .iter()
                .find(|pt| pt.episode == *e)
                .map_or("–".to_string(), |pt| with_error(pt.regret));
            s.push_str(&format!(" {cell} |"));
        }
        let auc = mean_regret_per_run(records, method, readout);
        let auc = if auc.is_empty() {
            "–".to_string()
        } else {
            with_error(mean_and_standard_error(&auc))
        };
        let share = boundary_share(records, method, &info.context_bounds);
        s.push_str(&format!(" {auc} | {share:.3} |\n"));
    }
    s.push('\n');
    s
}

/// Trials and failed trials (a throw that never landed or blew up) of
/// `method`, over all runs.
pub fn failed_trials(records: &[RunRecord], method: Method) -> (usize, usize) {
    records
        .iter()
        .filter(|r| r.method == method)
        .flat_map(|r| &r.trials)
        .fold((0, 0), |(all, failed), t| {
            (all + 1, failed + usize::from(t.reward.is_none()))
        })
}

/// Per method: trials and failed trials, told to the learner as failures.
fn failure_table(records: &[RunRecord]) -> String {
    let mut s = String::from(
        "## Failed trials\n\nThrows that never landed or blew up, told to the learner as failed \
         trials (`Optimizer::tell_failure`).\n\n| Method | Trials | Failed trials | Runs with a \
         failure |\n|---|---|---|---|\n",
    );
    for method in methods_in(records) {
        let (all, failed) = failed_trials(records, method);
        let runs = records
            .iter()
            .filter(|r| r.method == method && r.trials.iter().any(|t| t.reward.is_none()))
            .count();
        s.push_str(&format!(
            "| {} | {all} | {failed} | {runs} |\n",
            method.name()
        ));
    }
    s
}

fn with_error((mean, se): (f64, Option<f64>)) -> String {
    match se {
        Some(se) => format!("{mean:.4} ± {se:.4}"),
        None => format!("{mean:.4}"),
    }
}

/// The Markdown summary: protocol, then per method the final mean reward
/// and regret (± standard error over runs) and the boundary share.
pub fn markdown(info: &ExperimentInfo, records: &[RunRecord]) -> String {
    let p = &info.protocol;
    let d = info.context_bounds.dim();
    let uniform = 1.0 - (1.0 - 2.0 * BOUNDARY_FRACTION).powi(d as i32);
    let mut s = String::new();
    s.push_str("# Experiment summary\n\n");
    s.push_str(&format!("Environment: {}.\n\n", info.description));
    if !info.learners.is_empty() {
        s.push_str(&format!("Learners: {}.\n\n", info.learners));
    }
    s.push_str(&format!(
        "Protocol: {} runs × {} episodes per method, seed {}; the policy is evaluated every {} \
         episodes at the {} test contexts (cell centres of a {g} per side grid over the context \
         box), regret against optima from a dense search ({}-point grid per parameter, {} \
         refinements of {} points).\n\n",
        p.runs,
        p.episodes,
        p.seed,
        p.eval_every,
        p.test_grid.pow(d as u32),
        info.search.grid,
        info.search.refinements,
        info.search.refine_grid,
        g = p.test_grid,
    ));
    for readout in readouts_in(records) {
        s.push_str(&readout_table(info, records, readout));
    }
    s.push_str(&format!(
        "Regret: mean over the test contexts of r*(s) − r(s, π(s)), then mean ± standard \
         error over the runs. Mean regret: each run's regret averaged over all its evaluations \
         (the area under its regret curve per evaluation), then mean ± s.e. over runs. \
         Boundary share: fraction of the selected contexts (all runs, all episodes) within \
         {:.0} % of a side's width of the context box's edge; uniform contexts give \
         {uniform:.3}. The readouts are of the same runs: only the policy differs.\n\n",
        BOUNDARY_FRACTION * 100.0
    ));
    s.push_str(&failure_table(records));
    s
}

/// Wall time per method: mean seconds per run and the sum over runs (CPU
/// time spent; the wall time of a parallel experiment is less). Kept out of
/// the summary, which must not differ between repeats.
pub fn timing_markdown(records: &[RunRecord]) -> String {
    let mut s = String::from(
        "# Wall time\n\n| Method | Runs | Seconds per run (mean) | Seconds, all runs |\n|---|---|---|---|\n",
    );
    for method in methods_in(records) {
        let secs: Vec<f64> = records
            .iter()
            .filter(|r| r.method == method)
            .map(|r| r.seconds)
            .collect();
        let total: f64 = secs.iter().sum();
        s.push_str(&format!(
            "| {} | {} | {:.2} | {total:.1} |\n",
            method.name(),
            secs.len(),
            total / secs.len() as f64
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiment::output::tests::{info, record};
    use crate::experiment::record::Evaluation;
    use crate::experiment::record::Trial;

    #[test]
    fn mean_and_standard_error_match_the_textbook_formula() {
        let (m, se) = mean_and_standard_error(&[1.0, 2.0, 4.0, 7.0]);
        assert!((m - 3.5).abs() < 1e-15);
        // s² = (6.25 + 2.25 + 0.25 + 12.25) / 3 = 7, s.e. = √(7/4).
        assert!((se.unwrap() - (7.0f64 / 4.0).sqrt()).abs() < 1e-15);
        assert_eq!(mean_and_standard_error(&[2.5]), (2.5, None));
    }

    fn with_finals(method: Method, finals: &[f64]) -> Vec<RunRecord> {
        finals
            .iter()
            .enumerate()
            .map(|(run, &f)| {
                let mut r = record(method, run);
                // The last C-REPS evaluation.
                r.evaluations[1].mean_reward = f;
                r
            })
            .collect()
    }

    #[test]
    fn representative_run_is_the_lower_median_of_final_rewards() {
        let recs = with_finals(Method::Aces1, &[-3.0, -1.0, -2.0, -5.0]);
        // Sorted: -5 (run 3), -3 (run 0), -2 (run 2), -1 (run 1); lower median run 0.
        assert_eq!(
            representative_run(&recs, Method::Aces1, Readout::Creps),
            Some(0)
        );
        assert_eq!(
            representative_run(&recs, Method::Aces20, Readout::Creps),
            None
        );
    }

    #[test]
    fn curve_averages_each_episode_over_runs() {
        let recs = with_finals(Method::Random, &[-1.0, -3.0]);
        let c = curve(&recs, Method::Random, Readout::Creps);
        assert_eq!(c.len(), 2);
        assert_eq!(c[1].episode, 10);
        assert_eq!(c[1].runs, 2);
        assert_eq!(c[1].reward, (-2.0, Some(1.0)));
        // The model readout of the same runs is its own curve.
        let m = curve(&recs, Method::Random, Readout::Model);
        assert_eq!(m.len(), 1);
        assert_eq!(m[0].regret.0, 2e-3);
    }

    #[test]
    fn boundary_share_counts_contexts_near_any_edge() {
        let mut r = record(Method::Aces20, 0);
        // Margins 0.15 and 0.2 on [1, 2.5] × [−1, 1].
        r.trials = [[1.75, 0.0], [1.1, 0.0], [1.75, 0.9], [2.0, 0.5]]
            .iter()
            .enumerate()
            .map(|(i, c)| Trial {
                episode: i + 1,
                context: c.to_vec(),
                params: vec![1.0, 0.0],
                reward: Some(0.0),
            })
            .collect();
        assert_eq!(
            boundary_share(&[r], Method::Aces20, &info().context_bounds),
            0.5
        );
    }

    #[test]
    fn timing_table_gives_mean_and_total_seconds_per_method() {
        let mut recs = vec![record(Method::BoCpsUcb, 0), record(Method::BoCpsUcb, 1)];
        recs[0].seconds = 1.0;
        recs[1].seconds = 2.0;
        let md = timing_markdown(&recs);
        assert!(md.contains("| BO-CPS-UCB | 2 | 1.50 | 3.0 |"), "{md}");
    }

    #[test]
    fn mean_regret_per_run_averages_each_runs_evaluations_of_one_readout() {
        let recs = [record(Method::BoCpsEs, 0), record(Method::BoCpsEs, 1)];
        let creps = mean_regret_per_run(&recs, Method::BoCpsEs, Readout::Creps);
        // Run r: regrets (r + 0.1)/7 at episode 0 and 1e-17 at episode 10.
        assert_eq!(
            creps,
            [(0.1 / 7.0 + 1e-17) / 2.0, (1.1 / 7.0 + 1e-17) / 2.0]
        );
        let model = mean_regret_per_run(&recs, Method::BoCpsEs, Readout::Model);
        assert_eq!(model, [2e-3, 2e-3]);
        assert!(mean_regret_per_run(&recs, Method::BoCpsEs, Readout::CrepsModel).is_empty());
    }

    #[test]
    fn summary_has_one_table_per_readout_and_one_row_per_method_in_paper_order() {
        let mut recs = with_finals(Method::Aces20, &[-1.0, -2.0]);
        recs.insert(0, record(Method::Random, 0));
        recs[0].evaluations = vec![Evaluation {
            readout: Readout::Creps,
            episode: 50,
            mean_reward: -0.5,
            mean_regret: 0.25,
            max_regret: 1.0,
        }];
        let md = markdown(&info(), &recs);
        assert_eq!(md.matches("## Policy: ").count(), 2, "{md}");
        let creps = md.split("## Policy: model").next().unwrap();
        let rows: Vec<&str> = creps
            .lines()
            .filter(|l| l.starts_with("| ") && !l.starts_with("| Method"))
            .collect();
        assert_eq!(rows.len(), 2);
        // Quick protocol (50 episodes): regret at episodes 10, 20 and 50.
        assert!(
            rows[0].starts_with("| Random | 1 of 5 | -0.5000 | – | – | 0.2500 | 0.2500 |"),
            "{}",
            rows[0]
        );
        assert!(
            rows[1].starts_with("| ACES_20 | 2 of 5 | -1.5000 ± 0.5000 | 0.0000 ± 0.0000 |"),
            "{}",
            rows[1]
        );
        assert!(md.contains("uniform contexts give 0.360"));
        // Each test record's second trial failed.
        assert!(md.contains("| Random | 3 | 1 | 1 |"), "{md}");
        assert!(md.contains("| ACES_20 | 6 | 2 | 2 |"), "{md}");
    }
}
