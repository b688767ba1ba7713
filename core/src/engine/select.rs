//! The strategies' selections (module doc of [`super`]; Metzen 2015,
//! §II–IV; docs/algorithm.md §1.4), one type per strategy behind one trait.
//!
//! A selection reads its inputs from a [`Selection`]: the configuration by
//! reference, the model (the GP) and the acquisition's state, the scratch
//! and the selection index t that derives every random stream. The engine
//! keeps the refit and its rollback, the context drawn for the baselines
//! and the check that the choice lies in the boxes; a strategy only
//! chooses.

use super::scratch::{Maximise, MaximiseRegions};
use super::{
    ACQUISITION, Config, INNER, MAX_PARAM_DIM, Point, REFINE, Strategy, cmaes_config, joint_box,
    one_context, stream, uniform_in_box, with_params, zeros,
};
use crate::acquisition;
use crate::acquisition::AcesConfig;
use crate::acquisition::ucb::{ucb, ucb4};
use crate::bounds::Bounds;
use crate::gp::Gp;
use crate::optimise::cmaes;
use crate::optimise::lbfgs;
use crate::optimise::{Function, direct};
use crate::plan::Plan;
use crate::random::Rng;
use crate::slices::{copy, head, put, split_head};
use crate::{Error, MAX_DIM};

/// Relative step of the central differences in the UCB refinement.
const FD_STEP: f64 = 1e-6;

/// The inputs of one selection: configuration, state and scratch apart.
pub(super) struct Selection<'s, 'a> {
    /// The validated configuration.
    pub(super) config: &'s Config,
    /// The model, refitted already if the refit was due.
    pub(super) gp: &'s Gp<'a>,
    /// ES / ACES state (None for Random and UCB).
    pub(super) acquisition: &'s mut Option<acquisition::Aces<'a>>,
    /// Scratch of the selection (the layout's shared `work`).
    pub(super) work: &'s mut [f64],
    /// The selection's index (module doc of [`super`], "Randomness").
    pub(super) t: u64,
    /// The stream(t, RANDOM) generator, after the draw of a uniform context.
    pub(super) rng: Rng,
}

/// A selection's acquisition value at its choice (None: a uniform draw).
pub(super) type Chosen = Result<Option<f64>, Error>;

/// One strategy's choice of the next trial: context s and parameters θ.
/// Each method writes its choice and returns the acquisition value there.
pub(super) trait Select {
    /// Whether the strategy reads the model: only then is the refit due
    /// and the initial uniform trials precede it.
    fn uses_model(&self) -> bool {
        true
    }

    /// The sizes of the acquisition the strategy keeps (None: none).
    fn acquisition(&self, _c: &Config) -> Option<AcesConfig> {
        None
    }

    /// Scratch entries the selection cuts from the shared `work`.
    fn work_len(&self, c: &Config) -> usize;

    /// θ in the given context `s`.
    fn in_context(&self, sel: &mut Selection<'_, '_>, s: &[f64], th: &mut [f64]) -> Chosen;

    /// (s, θ) jointly. The baselines' (BO-CPS): `s` holds the
    /// uniform draw of the caller, and θ is chosen in it.
    fn joint(&self, sel: &mut Selection<'_, '_>, s: &mut [f64], th: &mut [f64]) -> Chosen {
        self.in_context(sel, s, th)
    }
}

/// Uniform θ from stream(t, RANDOM), after the context's draw; also every
/// strategy's first `initial_random` trials (docs/algorithm.md §1.4).
pub(super) struct Random;
/// BO-CPS-UCB: θ = argmax μ + κσ by DIRECT and L-BFGS (Metzen 2015, §II;
/// docs/algorithm.md §3, §6.2–6.3).
struct Ucb;
/// BO-CPS-ES: θ = argmax ES_s(θ) by CMA-ES (Metzen 2015, §II;
/// docs/algorithm.md §4, §6.1).
struct EntropySearch;
/// ACES over the context set, (s, θ) jointly (Metzen 2015, §III;
/// docs/algorithm.md §5).
struct Aces;
/// ACES_local: ES prepared in each query's own context (Metzen 2015, §III;
/// docs/algorithm.md §5.4).
struct AcesLocal;

/// The selection of `strategy`, one static instance each (no allocation).
pub(super) fn of(strategy: Strategy) -> &'static dyn Select {
    match strategy {
        Strategy::Random => &Random,
        Strategy::Ucb => &Ucb,
        Strategy::EntropySearch => &EntropySearch,
        Strategy::Aces => &Aces,
        Strategy::AcesLocal => &AcesLocal,
    }
}

impl Select for Random {
    fn uses_model(&self) -> bool {
        false
    }

    fn work_len(&self, _c: &Config) -> usize {
        0
    }

    fn in_context(&self, sel: &mut Selection<'_, '_>, _s: &[f64], th: &mut [f64]) -> Chosen {
        let (c, dp) = (sel.config, sel.config.param_dim);
        let (lower, upper) = (head(&c.param_lower, dp), head(&c.param_upper, dp));
        uniform_in_box(&mut sel.rng, lower, upper, th);
        Ok(None)
    }
}

/// UCB's scratch: the maximisation and four posterior vectors of
/// `capacity` entries (four points per pass over the factor).
fn ucb_plan(c: &Config) -> Maximise {
    Maximise::new(c, c.capacity.saturating_mul(4))
}

impl Select for Ucb {
    fn work_len(&self, c: &Config) -> usize {
        ucb_plan(c).required_len()
    }

    /// θ = argmax UCB(s, ·): DIRECT, then a bounded L-BFGS refinement with
    /// central differences; UCB at θ.
    fn in_context(&self, sel: &mut Selection<'_, '_>, s: &[f64], th: &mut [f64]) -> Chosen {
        let c = sel.config;
        let (ds, dp) = (c.context_dim, c.param_dim);
        let bounds = c.param_bounds()?;
        let plan = ucb_plan(c);
        let MaximiseRegions {
            direct: direct_work,
            refine: lbfgs_work,
            posterior: w,
        } = plan.carve(sel.work)?;
        let mut value = UcbInContext {
            gp: sel.gp,
            kappa: c.kappa,
            x: with_params(s, dp)?,
            ds,
            w,
        };
        let best = direct::maximise(&mut value, bounds, &plan.direct, direct_work, th)?;
        let mut objective = CentralDifferences { f: value, bounds };
        Ok(Some(refine_maximum(
            &mut objective,
            th,
            best,
            bounds,
            lbfgs_work,
        )))
    }
}

/// UCB(s, θ) as a function of θ in context s (a failed evaluation counts
/// as −∞; none fails in the box), four θ per pass over the GP's factor.
struct UcbInContext<'u, 'a> {
    gp: &'u Gp<'a>,
    kappa: f64,
    /// (s, θ): the context, then the parameters being evaluated.
    x: Point,
    ds: usize,
    /// Four posterior vectors.
    w: &'u mut [f64],
}

impl Function for UcbInContext<'_, '_> {
    fn value(&mut self, theta: &[f64]) -> f64 {
        copy(self.x.get_mut(self.ds..).unwrap_or_default(), theta);
        ucb(self.gp, &self.x, self.kappa, self.w).unwrap_or(f64::NEG_INFINITY)
    }

    fn values4(&mut self, theta: [&[f64]; 4]) -> [f64; 4] {
        let mut xs = [[0.0; MAX_DIM]; 4];
        for (x, th) in xs.iter_mut().zip(theta) {
            copy(x, &self.x);
            copy(x.get_mut(self.ds..).unwrap_or_default(), th);
        }
        let d = self.x.len();
        let xs = xs.each_ref().map(|x| head(x, d));
        match ucb4(self.gp, xs, self.kappa, self.w) {
            Ok(v) => v,
            // One by one, so that each point fails or not as alone.
            Err(_) => theta.map(|th| self.value(th)),
        }
    }
}

/// −f for L-BFGS, its gradient by [`central_differences`] only where the
/// line search accepts a point (a rejected trial point costs one
/// evaluation of f, not 2 dim(θ) + 1; the accepted iterates are the same).
struct CentralDifferences<'b, F> {
    f: F,
    bounds: Bounds<'b>,
}

impl<F: Function> lbfgs::Objective for CentralDifferences<'_, F> {
    fn value(&mut self, theta: &[f64], _gradient: &mut [f64]) -> (f64, bool) {
        (-self.f.value(theta), false)
    }

    fn gradient(&mut self, theta: &[f64], gradient: &mut [f64]) {
        central_differences(&mut self.f, theta, self.bounds, gradient);
    }
}

/// The gradient of −f at θ by central differences, step [`FD_STEP`] of
/// each range, clipped to the box (one-sided at a bound): two coordinates'
/// four probes per [`Function::values4`] (θ + h, θ − h of the first, then
/// of the second), a last odd coordinate's two one by one.
fn central_differences(f: &mut impl Function, theta: &[f64], bounds: Bounds<'_>, grad: &mut [f64]) {
    let dp = theta.len().min(MAX_PARAM_DIM);
    let (lower, upper) = (bounds.lower(), bounds.upper());
    // Coordinate k's probes θ_k + h_k and θ_k − h_k, clipped to the box.
    let ends = |k: usize| match (theta.get(k), lower.get(k), upper.get(k)) {
        (Some(&t), Some(&l), Some(&u)) => {
            let h = FD_STEP * (u - l);
            ((t + h).min(u), (t - h).max(l))
        }
        _ => (0.0, 0.0),
    };
    // θ with coordinate k at v.
    let probe = |k: usize, v: f64| {
        let mut p = [0.0; MAX_PARAM_DIM];
        copy(&mut p, theta);
        put(&mut p, k, v);
        p
    };
    let mut k = 0;
    // Bound: k rises by one or two per step up to dp.
    while k < dp {
        let (hi, lo) = ends(k);
        if k + 1 < dp {
            let (hi1, lo1) = ends(k + 1);
            let p = [
                probe(k, hi),
                probe(k, lo),
                probe(k + 1, hi1),
                probe(k + 1, lo1),
            ];
            let v = f.values4(p.each_ref().map(|p| head(p, dp)));
            put(grad, k, -(v[0] - v[1]) / (hi - lo));
            put(grad, k + 1, -(v[2] - v[3]) / (hi1 - lo1));
            k += 2;
        } else {
            let f_hi = f.value(head(&probe(k, hi), dp));
            let f_lo = f.value(head(&probe(k, lo), dp));
            put(grad, k, -(f_hi - f_lo) / (hi - lo));
            k += 1;
        }
    }
}

impl Select for EntropySearch {
    /// Entropy search in one context.
    fn acquisition(&self, c: &Config) -> Option<AcesConfig> {
        Some(one_context(c))
    }

    /// CMA-ES over the parameter box.
    fn work_len(&self, c: &Config) -> usize {
        cmaes_config(c).required_len(c.param_dim)
    }

    /// θ = argmax ES_s(θ) by CMA-ES from the centre of the parameter box
    /// (and the restarts); ES at θ.
    fn in_context(&self, sel: &mut Selection<'_, '_>, s: &[f64], th: &mut [f64]) -> Chosen {
        let (c, gp, t) = (sel.config, sel.gp, sel.t);
        let aces = prepare(sel.acquisition, gp, c, t, Prepare::At(s))?;
        maximise_in_context(|x| aces.entropy_search(gp, 0, x), s, c, t, sel.work, th).map(Some)
    }
}

impl Select for Aces {
    /// ACES over the context set.
    fn acquisition(&self, c: &Config) -> Option<AcesConfig> {
        Some(AcesConfig {
            n_contexts: c.n_contexts,
            n_neighbours: c.n_neighbours,
            threads: c.threads,
            ..one_context(c)
        })
    }

    /// CMA-ES over the joint box.
    fn work_len(&self, c: &Config) -> usize {
        cmaes_config(c).required_len(c.context_dim + c.param_dim)
    }

    /// θ = argmax ACES(s, ·) in a given context; ACES at (s, θ).
    fn in_context(&self, sel: &mut Selection<'_, '_>, s: &[f64], th: &mut [f64]) -> Chosen {
        let (c, gp, t) = (sel.config, sel.gp, sel.t);
        let aces = prepare(sel.acquisition, gp, c, t, Prepare::Set)?;
        maximise_in_context(|x| aces.value(gp, x), s, c, t, sel.work, th).map(Some)
    }

    /// (s, θ) = argmax of ACES over the joint box.
    fn joint(&self, sel: &mut Selection<'_, '_>, s: &mut [f64], th: &mut [f64]) -> Chosen {
        maximise_joint(sel, Prepare::Set, s, th).map(Some)
    }
}

impl Select for AcesLocal {
    /// One context prepared afresh at each query, with its own
    /// representer and trial-point counts.
    fn acquisition(&self, c: &Config) -> Option<AcesConfig> {
        Some(AcesConfig {
            n_representers: c.n_local_representers,
            n_trial_points: c.local_trial_points(),
            ..one_context(c)
        })
    }

    fn work_len(&self, c: &Config) -> usize {
        Aces.work_len(c)
    }

    /// In a given context ACES_local is entropy search there.
    fn in_context(&self, sel: &mut Selection<'_, '_>, s: &[f64], th: &mut [f64]) -> Chosen {
        EntropySearch.in_context(sel, s, th)
    }

    /// (s, θ) = argmax over the joint box of ES_s(s, θ) in the query's own
    /// context.
    fn joint(&self, sel: &mut Selection<'_, '_>, s: &mut [f64], th: &mut [f64]) -> Chosen {
        maximise_joint(sel, Prepare::Local, s, th).map(Some)
    }
}

/// (s, θ) = argmax over the joint box of the acquisition prepared `how`
/// (ACES or ACES_local), by CMA-ES from the box centre; the value there.
fn maximise_joint(
    sel: &mut Selection<'_, '_>,
    how: Prepare<'_>,
    context: &mut [f64],
    params: &mut [f64],
) -> Result<f64, Error> {
    let (c, gp, t) = (sel.config, sel.gp, sel.t);
    let (lower, upper) = joint_box(c)?;
    let aces = prepare(sel.acquisition, gp, c, t, how)?;
    let value = |x: &[f64]| -> f64 { aces.value(gp, x).unwrap_or(f64::NEG_INFINITY) };
    let mut best = zeros(lower.len())?;
    let best_value = maximise_from_centre(
        value,
        Bounds::new(&lower, &upper)?,
        c,
        t,
        sel.work,
        &mut best,
    )?;
    let (s, theta) = split_head(&best, c.context_dim);
    copy(context, s);
    copy(params, theta);
    Ok(best_value)
}

/// How a selection prepares the acquisition.
#[derive(Clone, Copy)]
enum Prepare<'s> {
    /// Entropy search in one given context (ES; ACES_local in a given one).
    At(&'s [f64]),
    /// ACES over the context set.
    Set,
    /// ACES_local: prepared afresh in each query's own context.
    Local,
}

/// The acquisition of selection `t`, prepared `how` on the GP with the
/// selection's acquisition streams (module doc of [`super`],
/// "Randomness"). Err(InvalidConfig("strategy")) for the strategies
/// without one.
fn prepare<'o, 'a>(
    acquisition: &'o mut Option<acquisition::Aces<'a>>,
    gp: &Gp<'_>,
    c: &Config,
    t: u64,
    how: Prepare<'_>,
) -> Result<&'o mut acquisition::Aces<'a>, Error> {
    let aces = acquisition
        .as_mut()
        .ok_or(Error::InvalidConfig("strategy"))?;
    let (seed, first) = (c.seed, stream(t, ACQUISITION));
    match how {
        Prepare::At(context) => aces.begin_at(gp, context, c.param_bounds()?, seed, first),
        Prepare::Set => aces.begin(gp, c.context_bounds()?, c.param_bounds()?, seed, first),
        Prepare::Local => aces.begin_local(gp, c.param_bounds()?, seed, first),
    }?;
    Ok(aces)
}

/// θ = argmax over the parameter box of `value((context, θ))`, an
/// acquisition already prepared for the selection; failed evaluations count
/// as −∞. Returns the value at θ.
fn maximise_in_context(
    mut value: impl FnMut(&[f64]) -> Result<f64, Error>,
    context: &[f64],
    c: &Config,
    t: u64,
    work: &mut [f64],
    params: &mut [f64],
) -> Result<f64, Error> {
    let ds = c.context_dim;
    let mut x = with_params(context, c.param_dim)?;
    let objective = |theta: &[f64]| -> f64 {
        copy(x.get_mut(ds..).unwrap_or_default(), theta);
        value(&x).unwrap_or(f64::NEG_INFINITY)
    };
    maximise_from_centre(objective, c.param_bounds()?, c, t, work, params)
}

/// CMA-ES (Metzen 2015, §III; docs/algorithm.md §6.1: unit cube, step 0.1,
/// default population) from the box centre with the selection's inner
/// stream, then `inner_restarts` more runs from uniform starts in the box,
/// run r drawing its start and its samples from stream(t, INNER) + r; every
/// run has the full `inner_evaluations`.
/// The best point of all runs (the earliest on ties) goes to `best` and its
/// value is returned. Run r's result depends on r alone, so more restarts
/// never give a worse value; with none this is the reference's single run.
fn maximise_from_centre<F: FnMut(&[f64]) -> f64>(
    mut f: F,
    bounds: Bounds<'_>,
    c: &Config,
    t: u64,
    work: &mut [f64],
    best: &mut [f64],
) -> Result<f64, Error> {
    let (lower, upper) = (bounds.lower(), bounds.upper());
    let mut start = zeros(bounds.dim())?;
    for (s, (l, u)) in start.iter_mut().zip(lower.iter().zip(upper)) {
        *s = 0.5 * (l + u);
    }
    let mut found = zeros(bounds.dim())?;
    let mut best_value = f64::NEG_INFINITY;
    // Bounded by the validated inner_restarts ≤ MAX_INNER_RESTARTS < 2²⁴, so
    // the streams stay below the next purpose's.
    for run in 0..=c.inner_restarts {
        let mut rng = Rng::new(c.seed, stream(t, INNER) + run as u64);
        if run > 0 {
            uniform_in_box(&mut rng, lower, upper, &mut start);
        }
        let value = cmaes::maximise(
            &mut f,
            bounds,
            &start,
            &cmaes_config(c),
            &mut rng,
            work,
            &mut found,
        )?;
        if run == 0 || value > best_value {
            best_value = value;
            copy(best, &found);
        }
    }
    if best_value.is_finite() {
        Ok(best_value)
    } else {
        Err(Error::NumericalFailure)
    }
}

/// The bounded L-BFGS refinement ([`REFINE`]) of a maximum `best` that
/// DIRECT found at `point`, run on `objective` (−f and its gradient): the
/// refined point replaces `point` and its value is returned only if it
/// beats `best`; otherwise, also when L-BFGS fails, `point` is kept and
/// `best` returned.
pub(super) fn refine_maximum(
    objective: &mut impl lbfgs::Objective,
    point: &mut [f64],
    best: f64,
    bounds: Bounds<'_>,
    work: &mut [f64],
) -> f64 {
    let mut refined = [0.0; MAX_PARAM_DIM];
    copy(&mut refined, point);
    let refined = crate::slices::head_mut(&mut refined, point.len());
    match lbfgs::minimise(
        objective,
        refined,
        bounds.lower(),
        bounds.upper(),
        &REFINE,
        work,
    ) {
        Ok(report) if -report.value > best => {
            copy(point, refined);
            -report.value
        }
        _ => best,
    }
}
