//! The per-context optimum r*(s) = max_θ r(s, θ) that regret is measured
//! against, found by dense search over the parameter box and cached in a
//! file keyed by the environment's description and the search settings.

use std::fs;
use std::path::{Path, PathBuf};

use rayon::prelude::*;

use super::environment::{Bounds, Environment, Episode, run_trial};
use super::error::{BoxError, ExperimentError, csv_at, io_at};

/// Dense search: a full grid of `grid` points per dimension (box corners
/// included), then `refinements` rounds of a `refine_grid`-point grid over
/// the box of ± one previous spacing around the best point so far.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct OptimumSearch {
    pub grid: usize,
    pub refine_grid: usize,
    pub refinements: usize,
}

impl Default for OptimumSearch {
    /// 25² + 3 · 9² = 868 episodes per context for two parameters; each
    /// round shrinks the spacing fourfold, to 1/1536 of the box side.
    fn default() -> Self {
        Self {
            grid: 25,
            refine_grid: 9,
            refinements: 3,
        }
    }
}

/// The most cells one grid may have: keeps a mistyped setting or a
/// high-dimensional parameter box from running for days.
const MAX_GRID_CELLS: usize = 10_000_000;

impl OptimumSearch {
    fn validate(&self, dim: usize) -> Result<(), ExperimentError> {
        let cells = |n: usize| u32::try_from(dim).ok().and_then(|d| n.checked_pow(d));
        let too_big = |n| cells(n).is_none_or(|c| c > MAX_GRID_CELLS);
        if self.grid < 2 || (self.refinements > 0 && self.refine_grid < 2) {
            return Err(ExperimentError::Invalid(
                "optimum search grids need at least 2 points per dimension".into(),
            ));
        }
        if too_big(self.grid) || (self.refinements > 0 && too_big(self.refine_grid)) {
            return Err(ExperimentError::Invalid(format!(
                "optimum search grid too large for {dim} parameters (more than {MAX_GRID_CELLS} cells)"
            )));
        }
        Ok(())
    }

    /// Episodes one search costs for `dim` parameters.
    pub fn episodes(&self, dim: usize) -> usize {
        let d = dim as u32;
        self.grid.pow(d) + self.refinements * self.refine_grid.pow(d)
    }
}

/// The best parameters found for one context and their reward.
#[derive(Clone, Debug, PartialEq)]
pub struct Optimum {
    pub params: Vec<f64>,
    pub reward: f64,
}

/// The points of a grid over the box [lower, upper] with `n` points per
/// dimension (corners included), the first dimension fastest.
fn grid_points(lower: &[f64], upper: &[f64], n: usize) -> Vec<Vec<f64>> {
    let dim = lower.len();
    let count = n.pow(dim as u32);
    (0..count)
        .map(|mut k| {
            (0..dim)
                .map(|i| {
                    let step = k % n;
                    k /= n;
                    // Clamped: rounding can step past the upper corner.
                    let x = lower[i] + (upper[i] - lower[i]) * step as f64 / (n - 1) as f64;
                    x.clamp(lower[i], upper[i])
                })
                .collect()
        })
        .collect()
}

/// The reward of θ in the dense search; a failed trial counts as −∞, so
/// that it is never the optimum.
fn reward_or_worst<E: Environment>(
    env: &mut E,
    context: &[f64],
    params: &[f64],
) -> Result<f64, ExperimentError> {
    Ok(match run_trial(env, context, params)? {
        Episode::Reward(reward) => reward,
        Episode::Failed(_) => f64::NEG_INFINITY,
    })
}

/// The first best of `rewards` (ties keep the earlier point, so the result
/// does not depend on evaluation order).
fn first_best(points: &[Vec<f64>], rewards: impl Iterator<Item = f64>, best: &mut Optimum) {
    for (p, r) in points.iter().zip(rewards) {
        if r > best.reward {
            best.reward = r;
            best.params.clone_from(p);
        }
    }
}

/// The refinement rounds for one context, from the best coarse point.
fn refine<E: Environment>(
    env: &mut E,
    context: &[f64],
    search: &OptimumSearch,
    mut best: Optimum,
) -> Result<Optimum, ExperimentError> {
    let bounds = env.param_bounds().clone();
    let (lo, hi) = (bounds.lower(), bounds.upper());
    let mut spacing: Vec<f64> = (0..bounds.dim())
        .map(|i| (hi[i] - lo[i]) / (search.grid - 1) as f64)
        .collect();
    for _ in 0..search.refinements {
        let lower: Vec<f64> = (0..bounds.dim())
            .map(|i| (best.params[i] - spacing[i]).max(lo[i]))
            .collect();
        let upper: Vec<f64> = (0..bounds.dim())
            .map(|i| (best.params[i] + spacing[i]).min(hi[i]))
            .collect();
        let points = grid_points(&lower, &upper, search.refine_grid);
        let rewards = points
            .iter()
            .map(|p| reward_or_worst(env, context, p))
            .collect::<Result<Vec<_>, _>>()?;
        first_best(&points, rewards.into_iter(), &mut best);
        for i in 0..bounds.dim() {
            spacing[i] = (upper[i] - lower[i]) / (search.refine_grid - 1) as f64;
        }
    }
    Ok(best)
}

fn unset(dim: usize) -> Optimum {
    Optimum {
        params: vec![0.0; dim],
        reward: f64::NEG_INFINITY,
    }
}

/// Dense search for max_θ r(context, θ) over the environment's parameter
/// box, for one context.
pub fn search_optimum<E: Environment>(
    env: &mut E,
    context: &[f64],
    search: &OptimumSearch,
) -> Result<Optimum, ExperimentError> {
    let bounds = env.param_bounds().clone();
    search.validate(bounds.dim())?;
    let points = grid_points(bounds.lower(), bounds.upper(), search.grid);
    let rewards = points
        .iter()
        .map(|p| reward_or_worst(env, context, p))
        .collect::<Result<Vec<_>, _>>()?;
    let mut best = unset(bounds.dim());
    first_best(&points, rewards.into_iter(), &mut best);
    refine(env, context, search, best)
}

/// [`search_optimum`] for many contexts at once, in parallel on the current
/// rayon pool with one environment per worker job. The coarse grid runs θ by
/// θ over all contexts, so an environment whose costly part does not depend
/// on the context (the COMPI throw: the landing point) can reuse it; the
/// results equal those of [`search_optimum`] per context.
pub fn search_optima<E, F>(
    make_env: &F,
    contexts: &[Vec<f64>],
    search: &OptimumSearch,
) -> Result<Vec<Optimum>, ExperimentError>
where
    E: Environment,
    F: Fn() -> Result<E, BoxError> + Sync,
{
    let setup = |e: &BoxError| ExperimentError::EnvironmentSetup(e.to_string().into());
    let bounds = make_env()
        .map_err(ExperimentError::EnvironmentSetup)?
        .param_bounds()
        .clone();
    search.validate(bounds.dim())?;
    let points = grid_points(bounds.lower(), bounds.upper(), search.grid);
    let rewards = points
        .par_iter()
        .map_init(make_env, |env, p| {
            let env = env.as_mut().map_err(|e| setup(e))?;
            contexts
                .iter()
                .map(|c| reward_or_worst(env, c, p))
                .collect::<Result<Vec<_>, _>>()
        })
        .collect::<Result<Vec<_>, _>>()?;
    let coarse: Vec<Optimum> = (0..contexts.len())
        .map(|c| {
            let mut best = unset(bounds.dim());
            first_best(&points, rewards.iter().map(|r| r[c]), &mut best);
            best
        })
        .collect();
    contexts
        .par_iter()
        .zip(coarse)
        .map_init(make_env, |env, (context, best)| {
            let env = env.as_mut().map_err(|e| setup(e))?;
            refine(env, context, search, best)
        })
        .collect()
}

/// FNV-1a, 64 bit (Fowler, Noll & Vo): a stable file name for a cache key
/// (std's hasher may change between Rust releases).
fn fnv1a(text: &str) -> u64 {
    text.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// Everything the optima depend on; stored in the cache file and compared
/// in full on loading, so a hash collision cannot serve wrong values.
pub(crate) fn cache_key(
    description: &str,
    params: &Bounds,
    search: &OptimumSearch,
    contexts: &[Vec<f64>],
) -> String {
    let join = |v: &[f64]| v.iter().map(f64::to_string).collect::<Vec<_>>().join(" ");
    let contexts: Vec<String> = contexts.iter().map(|c| join(c)).collect();
    format!(
        "{description}; parameters {} .. {}; grid {} refine {} x {}; contexts {}",
        join(params.lower()),
        join(params.upper()),
        search.grid,
        search.refine_grid,
        search.refinements,
        contexts.join(", ")
    )
}

pub(crate) fn cache_path(dir: &Path, key: &str) -> PathBuf {
    dir.join(format!("optimum-{:016x}.csv", fnv1a(key)))
}

/// Optima cached under `key`, if the file exists, holds that very key and
/// one row per context; `None` otherwise (the caller recomputes).
pub(crate) fn load_cache(
    path: &Path,
    key: &str,
    contexts: usize,
    param_dim: usize,
) -> Result<Option<Vec<Optimum>>, ExperimentError> {
    if !path.exists() {
        return Ok(None);
    }
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .from_path(path)
        .map_err(csv_at(path))?;
    let mut records = reader.records();
    match records.next() {
        Some(Ok(first)) if first.len() == 2 && &first[0] == "key" && &first[1] == key => {}
        _ => return Ok(None),
    }
    let mut optima = Vec::with_capacity(contexts);
    for record in records {
        let record = record.map_err(csv_at(path))?;
        let values: Result<Vec<f64>, _> = record.iter().map(str::parse::<f64>).collect();
        match values {
            Ok(v) if v.len() == param_dim + 1 && v.iter().all(|x| x.is_finite()) => {
                optima.push(Optimum {
                    params: v[..param_dim].to_vec(),
                    reward: v[param_dim],
                });
            }
            _ => return Ok(None),
        }
    }
    Ok((optima.len() == contexts).then_some(optima))
}

pub(crate) fn store_cache(
    path: &Path,
    key: &str,
    optima: &[Optimum],
) -> Result<(), ExperimentError> {
    if let Some(dir) = path.parent() {
        fs::create_dir_all(dir).map_err(io_at(dir))?;
    }
    let mut writer = csv::WriterBuilder::new()
        .flexible(true)
        .from_path(path)
        .map_err(csv_at(path))?;
    writer.write_record(["key", key]).map_err(csv_at(path))?;
    for o in optima {
        let row: Vec<String> = o
            .params
            .iter()
            .chain(std::iter::once(&o.reward))
            .map(f64::to_string)
            .collect();
        writer.write_record(&row).map_err(csv_at(path))?;
    }
    writer.flush().map_err(io_at(path))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::convert::Infallible;

    /// r = −(θ₀ − a)² − 2 (θ₁ − b)² with the peak off every grid line.
    struct Bowl {
        ctx: Bounds,
        par: Bounds,
        calls: usize,
    }

    impl Bowl {
        fn new() -> Self {
            Self {
                ctx: Bounds::new(vec![0.0], vec![1.0]).unwrap(),
                par: Bounds::new(vec![-1.0, 0.0], vec![1.0, 3.0]).unwrap(),
                calls: 0,
            }
        }
        fn peak(s: f64) -> [f64; 2] {
            [0.123 + 0.3 * s, 2.71]
        }
    }

    impl Environment for Bowl {
        type Error = Infallible;
        fn description(&self) -> String {
            "bowl".into()
        }
        fn context_bounds(&self) -> &Bounds {
            &self.ctx
        }
        fn param_bounds(&self) -> &Bounds {
            &self.par
        }
        fn run(&mut self, c: &[f64], p: &[f64]) -> Result<f64, Infallible> {
            self.calls += 1;
            let [a, b] = Self::peak(c[0]);
            Ok(-(p[0] - a).powi(2) - 2.0 * (p[1] - b).powi(2))
        }
    }

    #[test]
    fn dense_search_finds_the_peak_within_the_final_spacing() {
        let mut env = Bowl::new();
        let search = OptimumSearch::default();
        for s in [0.0, 0.5, 1.0] {
            let found = search_optimum(&mut env, &[s], &search).unwrap();
            let peak = Bowl::peak(s);
            // Final spacing: side / 24 / 4³; the best point is within half of it.
            for (i, side) in [2.0, 3.0].into_iter().enumerate() {
                let tol = side / 24.0 / 64.0 / 2.0 + 1e-12;
                assert!(
                    (found.params[i] - peak[i]).abs() <= tol,
                    "{found:?} vs {peak:?}"
                );
            }
            let direct = env.run(&[s], &found.params).unwrap();
            assert_eq!(found.reward, direct);
        }
    }

    #[test]
    fn the_parallel_search_over_many_contexts_equals_the_search_per_context() {
        let contexts: Vec<Vec<f64>> = (0..5).map(|i| vec![i as f64 / 4.0]).collect();
        let search = OptimumSearch::default();
        let make = || -> Result<Bowl, BoxError> { Ok(Bowl::new()) };
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap();
        let all = pool
            .install(|| search_optima(&make, &contexts, &search))
            .unwrap();
        let mut env = Bowl::new();
        for (c, o) in contexts.iter().zip(&all) {
            assert_eq!(o, &search_optimum(&mut env, c, &search).unwrap());
        }
    }

    #[test]
    fn grid_points_run_the_first_dimension_fastest_and_include_the_corners() {
        let g = grid_points(&[0.0, 10.0], &[1.0, 20.0], 3);
        assert_eq!(g.len(), 9);
        assert_eq!(g[0], [0.0, 10.0]);
        assert_eq!(g[1], [0.5, 10.0]);
        assert_eq!(g[3], [0.0, 15.0]);
        assert_eq!(g[8], [1.0, 20.0]);
        // 0.4 + 1.6 · 24/24 rounds to 2.0000000000000004 unclamped.
        let g = grid_points(&[0.4], &[2.0], 25);
        assert_eq!(g[24], [2.0]);
    }

    #[test]
    fn dense_search_spends_the_stated_number_of_episodes() {
        let mut env = Bowl::new();
        let search = OptimumSearch {
            grid: 7,
            refine_grid: 3,
            refinements: 2,
        };
        search_optimum(&mut env, &[0.3], &search).unwrap();
        assert_eq!(env.calls, search.episodes(2));
        assert_eq!(env.calls, 49 + 2 * 9);
    }

    #[test]
    fn dense_search_beats_every_point_of_a_plain_grid() {
        let mut env = Bowl::new();
        let found = search_optimum(&mut env, &[0.7], &OptimumSearch::default()).unwrap();
        for i in 0..=40 {
            for j in 0..=40 {
                let p = [-1.0 + 2.0 * i as f64 / 40.0, 3.0 * j as f64 / 40.0];
                assert!(env.run(&[0.7], &p).unwrap() <= found.reward);
            }
        }
    }

    #[test]
    fn oversized_or_degenerate_grids_are_refused() {
        let mut env = Bowl::new();
        let bad = [
            OptimumSearch {
                grid: 1,
                refine_grid: 3,
                refinements: 1,
            },
            OptimumSearch {
                grid: 5,
                refine_grid: 1,
                refinements: 1,
            },
            OptimumSearch {
                grid: 100_000,
                refine_grid: 3,
                refinements: 0,
            },
        ];
        for search in bad {
            assert!(search_optimum(&mut env, &[0.0], &search).is_err());
        }
        assert_eq!(env.calls, 0);
    }

    #[test]
    fn cache_round_trips_bit_exactly_and_ignores_other_keys() {
        let dir = std::env::temp_dir().join(format!("aces-optimum-cache-{}", std::process::id()));
        let optima = vec![
            Optimum {
                params: vec![0.1, 1.0 / 3.0],
                reward: -0.25,
            },
            Optimum {
                params: vec![-1.0, 2.9999999999],
                reward: -1e-300,
            },
        ];
        let par = Bowl::new().par;
        let key = cache_key(
            "bowl",
            &par,
            &OptimumSearch::default(),
            &[vec![0.0], vec![1.0]],
        );
        let path = cache_path(&dir, &key);
        store_cache(&path, &key, &optima).unwrap();
        assert_eq!(load_cache(&path, &key, 2, 2).unwrap(), Some(optima));
        assert_eq!(load_cache(&path, "other", 2, 2).unwrap(), None);
        assert_eq!(load_cache(&path, &key, 3, 2).unwrap(), None);
        assert_eq!(
            load_cache(&dir.join("absent.csv"), &key, 2, 2).unwrap(),
            None
        );
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn cache_keys_differ_by_description_bounds_search_and_contexts() {
        let s = OptimumSearch::default();
        let c = vec![vec![0.5]];
        let p = Bounds::new(vec![0.0], vec![1.0]).unwrap();
        let base = cache_key("a", &p, &s, &c);
        assert_ne!(base, cache_key("b", &p, &s, &c));
        let wider = Bounds::new(vec![0.0], vec![2.0]).unwrap();
        assert_ne!(base, cache_key("a", &wider, &s, &c));
        assert_ne!(
            base,
            cache_key("a", &p, &OptimumSearch { grid: 26, ..s }, &c)
        );
        assert_ne!(base, cache_key("a", &p, &s, &[vec![0.25]]));
    }
}
