//! Bounded quasi-Newton minimisation: projected L-BFGS.
//!
//! Each iteration splits the variables into a bound set B (at a bound with
//! the gradient pushing outwards) and a free set F. The direction is
//! d_F = −H g_F from the L-BFGS two-loop recursion (Nocedal & Wright 2006,
//! Alg. 7.4) restricted to F, with H₀ = γI, γ = sᵀy / yᵀy of the newest pair,
//! and d_B = 0. The step is a projected backtracking line search
//! (Bertsekas 1982; Kelley 1999, §5.5.2): x(t) = P(x + t d), halving t until
//! the Armijo condition f(x(t)) ≤ f(x) + c₁ gᵀ(x(t) − x) holds, c₁ = 1e-4,
//! from t = 1 or the first breakpoint (a free variable reaching its bound),
//! whichever comes first.
//! A non-finite value or gradient counts as a failed trial and halves t.
//!
//! Convergence: ‖P(x − g) − x‖_∞ ≤ `gradient_tolerance` (the projected
//! gradient), or a relative decrease (f_k − f_{k+1}) ≤ `value_tolerance` ·
//! max(|f_k|, |f_{k+1}|, 1).

use super::expect_lengths;
use crate::Error;
use crate::bounds::clamp;
use crate::plan::{Plan, regions};
use crate::slices::copy;

/// Settings of [`minimise`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LbfgsConfig {
    /// Number m of stored correction pairs (0 gives projected steepest descent).
    pub memory: usize,
    /// Maximum number of accepted steps.
    pub max_iterations: usize,
    /// Convergence when the inf-norm of the projected gradient is at most this.
    pub gradient_tolerance: f64,
    /// Convergence when the relative decrease of one step is at most this.
    pub value_tolerance: f64,
}

impl Default for LbfgsConfig {
    fn default() -> Self {
        Self {
            memory: 6,
            max_iterations: 100,
            gradient_tolerance: 1e-6,
            value_tolerance: 1e-10,
        }
    }
}

impl LbfgsConfig {
    /// Length of the f64 workspace [`minimise`] needs for `dim` variables:
    /// m pairs (s, y), m values ρ and α, and four vectors.
    pub fn required_len(&self, dim: usize) -> usize {
        self.layout(dim).required_len()
    }

    fn layout(&self, dim: usize) -> Layout {
        Layout {
            n: dim,
            m: self.memory,
        }
    }

    fn validate(&self) -> Result<(), Error> {
        if self.gradient_tolerance.is_nan() || self.gradient_tolerance < 0.0 {
            return Err(Error::InvalidConfig("gradient_tolerance"));
        }
        if self.value_tolerance.is_nan() || self.value_tolerance < 0.0 {
            return Err(Error::InvalidConfig("value_tolerance"));
        }
        Ok(())
    }
}

/// Outcome of [`minimise`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LbfgsReport {
    /// f at the returned point.
    pub value: f64,
    /// Accepted steps.
    pub iterations: usize,
    /// Calls of f, including the one at the start.
    pub evaluations: usize,
    /// Whether a tolerance was met (false: iteration limit or line search failure).
    pub converged: bool,
}

const ARMIJO_C1: f64 = 1e-4;
/// Halvings of the step before a line search gives up: 2⁻⁴⁰ ≈ 1e-12.
const MAX_BACKTRACKS: usize = 40;

/// A function to minimise whose gradient can be computed apart from its
/// value, so that trial points the line search rejects cost only a value.
pub trait Objective {
    /// f(x). Either writes ∇f(x) into `gradient` and returns `(f, true)`, or
    /// returns `(f, false)` and leaves the gradient to [`Objective::gradient`].
    fn value(&mut self, x: &[f64], gradient: &mut [f64]) -> (f64, bool);
    /// Writes ∇f(x) for the `x` of the latest `value` call.
    fn gradient(&mut self, x: &[f64], gradient: &mut [f64]);
}

/// A closure computing value and gradient together, as an [`Objective`].
pub struct Joint<F>(pub F);

impl<F: FnMut(&[f64], &mut [f64]) -> f64> Objective for Joint<F> {
    fn value(&mut self, x: &[f64], gradient: &mut [f64]) -> (f64, bool) {
        ((self.0)(x, gradient), true)
    }
    fn gradient(&mut self, x: &[f64], gradient: &mut [f64]) {
        (self.0)(x, gradient);
    }
}

/// Minimises f within the box [lower, upper] (entries may be ±inf). `x` holds the start
/// (projected into the box) and receives the best point found. `f` is an [`Objective`]
/// (a closure returning the value and writing the gradient is one as [`Joint`]); a
/// non-finite value or gradient counts as a failed step (backtrack), never propagates.
/// The report's `evaluations` counts `value` calls.
///
/// Errors (with `x` untouched): slices of different lengths, `work` shorter than
/// [`LbfgsConfig::required_len`], a NaN bound or `lower > upper`, a non-finite
/// start, an invalid config, or f not finite at the projected start
/// (`NumericalFailure`).
pub fn minimise<O: Objective>(
    f: &mut O,
    x: &mut [f64],
    lower: &[f64],
    upper: &[f64],
    config: &LbfgsConfig,
    work: &mut [f64],
) -> Result<LbfgsReport, Error> {
    config.validate()?;
    let n = x.len();
    expect_lengths([(lower.len(), n), (upper.len(), n)])?;
    let mut ws = config.layout(n).carve(work)?;
    check_start(x, lower, upper)?;
    let limits = Limits { lower, upper };
    let mut fx = ws.start(f, x, limits)?;
    let mut report = LbfgsReport {
        value: fx,
        iterations: 0,
        evaluations: 1,
        converged: false,
    };
    let converged = |x: &[f64], g: &[f64]| {
        projected_gradient_norm(x, g, lower, upper) <= config.gradient_tolerance
    };
    // Bound: `iterations` rises by one per pass (or the pass stops), so at
    // most max_iterations passes.
    while report.iterations < config.max_iterations {
        if converged(x, ws.g) {
            report.converged = true;
            break;
        }
        let trial = ws.step(f, x, fx, limits);
        report.evaluations += trial.evaluations;
        let Some(ft) = trial.value else {
            break;
        };
        ws.memory.remember(x, ws.xt, ws.g, ws.gt);
        copy(x, ws.xt);
        copy(ws.g, ws.gt);
        report.iterations += 1;
        let f_old = fx;
        fx = ft;
        report.value = fx;
        let scale = f_old.abs().max(fx.abs()).max(1.0);
        // A step that stopped at a bound may be short by design: it changes
        // the active set, not necessarily the value.
        if !trial.at_breakpoint && f_old - fx <= config.value_tolerance * scale {
            report.converged = true;
            break;
        }
    }
    if !report.converged {
        report.converged = converged(x, ws.g);
    }
    Ok(report)
}

/// Err(NonFinite) for a start that is not finite, Err(InvalidConfig) for a
/// NaN bound, lower > upper or a bound that no finite point meets.
fn check_start(x: &[f64], lower: &[f64], upper: &[f64]) -> Result<(), Error> {
    for ((&xi, &lo), &hi) in x.iter().zip(lower).zip(upper) {
        if !xi.is_finite() {
            return Err(Error::NonFinite);
        }
        if lo.is_nan() || hi.is_nan() || lo > hi || lo == f64::INFINITY || hi == f64::NEG_INFINITY {
            return Err(Error::InvalidConfig("bounds"));
        }
    }
    Ok(())
}

regions! {
    /// The workspace plan for n variables and m pairs: 2 m n + 2 m + 4 n
    /// entries.
    struct Layout { n: usize, m: usize }
    /// The minimiser's workspace, carved by its [`Layout`]: the curvature
    /// pairs, the gradient g at x, the direction d, and the trial point and
    /// its gradient.
    struct Workspace<R> |plan, a|
        let (n, m) = (plan.n, plan.m);
    {
        memory: Memory<R> = Memory {
            s: a.take_matrix(m, n)?,
            y: a.take_matrix(m, n)?,
            rho: a.take(m)?,
            alpha: a.take(m)?,
            head: 0,
            count: 0,
            n,
        },
        g: R = a.take(n)?,
        d: R = a.take(n)?,
        xt: R = a.take(n)?,
        gt: R = a.take(n)?,
    }
}

impl Workspace<&mut [f64]> {
    /// f and g at the start projected into the box, the projection written
    /// to `x`; Err(NumericalFailure), `x` untouched, if either is not
    /// finite.
    #[inline]
    fn start<O: Objective>(
        &mut self,
        f: &mut O,
        x: &mut [f64],
        limits: Limits<'_>,
    ) -> Result<f64, Error> {
        let Limits { lower, upper } = limits;
        for (((t, &xi), &lo), &hi) in self.xt.iter_mut().zip(&*x).zip(lower).zip(upper) {
            *t = clamp(xi, lo, hi);
        }
        let (fx, has_gradient) = f.value(self.xt, self.g);
        if fx.is_finite() && !has_gradient {
            f.gradient(self.xt, self.g);
        }
        if !fx.is_finite() || self.g.iter().any(|v| !v.is_finite()) {
            return Err(Error::NumericalFailure);
        }
        copy(x, self.xt);
        Ok(fx)
    }

    /// One step from x (value `fx`, gradient `g`): the restricted
    /// quasi-Newton direction, steepest descent instead when that is not a
    /// descent direction, and the line search along it, retried once with
    /// steepest descent when it fails. Giving up on the curvature pairs
    /// forgets them. The accepted point is left in `xt`, `gt`; the trial
    /// counts the evaluations of both searches.
    fn step<O: Objective>(&mut self, f: &mut O, x: &[f64], fx: f64, limits: Limits<'_>) -> Trial {
        let Self {
            memory,
            g,
            d,
            xt,
            gt,
        } = self;
        let (g, lower, upper) = (&**g, limits.lower, limits.upper);
        let free = move |i: usize| match (x.get(i), g.get(i), lower.get(i), upper.get(i)) {
            (Some(&x), Some(&g), Some(&lo), Some(&hi)) => is_free(x, g, lo, hi),
            _ => false,
        };
        direction(d, g, memory, &free);
        let slope: f64 = g.iter().zip(&**d).map(|(g, d)| g * d).sum();
        if slope.is_nan() || slope >= 0.0 {
            // The restricted quasi-Newton direction is not a descent direction:
            // forget the curvature pairs and take steepest descent.
            memory.count = 0;
            direction(d, g, memory, &free);
        }
        let at = Iterate { x, g, value: fx };
        let trial = line_search(f, &at, d, xt, gt, memory.count, limits);
        if trial.value.is_some() || memory.count == 0 {
            return trial;
        }
        memory.count = 0;
        direction(d, g, memory, &free);
        let retry = line_search(f, &at, d, xt, gt, memory.count, limits);
        Trial {
            evaluations: trial.evaluations + retry.evaluations,
            ..retry
        }
    }
}

/// Result of one line search.
struct Trial {
    /// f at the accepted point (left in `xt`, `gt`); None if every trial failed.
    value: Option<f64>,
    evaluations: usize,
    /// Whether the accepted point is the first breakpoint (a variable newly
    /// at a bound).
    at_breakpoint: bool,
}

/// The curvature pairs (s, y) of the last iterations, a ring buffer: the
/// oldest at `head`, `count` of the capacity m = `rho.len()` in use, pair j
/// at entries j·n..(j + 1)·n of `s` and `y`, with ρ_j = 1 / (s_j · y_j);
/// `alpha` is the two-loop recursion's scratch.
struct Memory<R> {
    s: R,
    y: R,
    rho: R,
    alpha: R,
    head: usize,
    count: usize,
    n: usize,
}

impl Memory<&mut [f64]> {
    /// Stores the pair s = x⁺ − x, y = g⁺ − g of the step from (x, g) to
    /// (xt, gt) in the next slot, overwriting the oldest when the ring is
    /// full; kept only with positive curvature sᵀy > ε_mach yᵀy (which
    /// keeps H positive definite, Nocedal & Wright 2006, §7.2).
    #[inline]
    fn remember(&mut self, x: &[f64], xt: &[f64], g: &[f64], gt: &[f64]) {
        let (m, n) = (self.rho.len(), self.n);
        let Some(slot) = (self.head + self.count).checked_rem(m) else {
            return;
        };
        let (mut sy, mut yy) = (0.0, 0.0);
        let pairs = pair_mut(self.s, slot, n).zip(pair_mut(self.y, slot, n));
        for ((((sm, ym), &xt), &x), (&gt, &g)) in pairs.zip(xt).zip(x).zip(gt.iter().zip(g)) {
            let si = xt - x;
            let yi = gt - g;
            *sm = si;
            *ym = yi;
            sy += si * yi;
            yy += yi * yi;
        }
        if let Some(r) = self
            .rho
            .get_mut(slot)
            .filter(|_| sy > f64::EPSILON * yy && sy > 0.0)
        {
            *r = 1.0 / sy;
            if self.count < m {
                self.count += 1;
            } else {
                self.head = (self.head + 1).checked_rem(m).unwrap_or(0);
            }
        }
    }
}

/// The current point, its gradient and its value.
struct Iterate<'a> {
    x: &'a [f64],
    g: &'a [f64],
    value: f64,
}

/// The box the iterates are projected into (bounds may be infinite).
#[derive(Clone, Copy)]
struct Limits<'a> {
    lower: &'a [f64],
    upper: &'a [f64],
}

/// Projected backtracking along `d` from `at.x`, halving t from the first
/// breakpoint or the initial step, whichever is shorter; trial points and
/// their gradients go to `xt` and `gt`. `count` curvature pairs were used.
fn line_search<O: Objective>(
    f: &mut O,
    at: &Iterate<'_>,
    d: &[f64],
    xt: &mut [f64],
    gt: &mut [f64],
    count: usize,
    limits: Limits<'_>,
) -> Trial {
    let Iterate { x, g, value: fx } = *at;
    let Limits { lower, upper } = limits;
    let dmax = d.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    // Without curvature information, first move one unit along the largest
    // component of d.
    let mut t = if count == 0 && dmax > 0.0 {
        1.0 / dmax
    } else {
        1.0
    };
    // First breakpoint: where a variable not yet at a bound reaches one. A
    // step past it bends the path, which the quasi-Newton step did not
    // foresee, so the search starts there; that variable is set exactly to
    // its bound so that the next iteration sees it as active.
    let mut hit = None;
    let boxed = || x.iter().zip(d).zip(lower.iter().zip(upper));
    for (i, ((&xi, &di), (&lo, &hi))) in boxed().enumerate() {
        let (room, bound) = if di > 0.0 {
            (hi - xi, hi)
        } else if di < 0.0 {
            (lo - xi, lo)
        } else {
            continue;
        };
        if room != 0.0 && room / di < t {
            t = room / di;
            hit = Some((i, bound));
        }
    }
    for k in 0..MAX_BACKTRACKS {
        for (t_i, ((&xi, &di), (&lo, &hi))) in xt.iter_mut().zip(boxed()) {
            *t_i = clamp(xi + t * di, lo, hi);
        }
        let at_breakpoint = k == 0 && hit.is_some();
        if let (true, Some((i, bound))) = (at_breakpoint, hit)
            && let Some(v) = xt.get_mut(i)
        {
            *v = bound;
        }
        let (ft, has_gradient) = f.value(xt, gt);
        let decrease: f64 = g
            .iter()
            .zip(xt.iter().zip(x))
            .map(|(g, (t, x))| g * (t - x))
            .sum();
        let sufficient = ft.is_finite() && ft <= fx + ARMIJO_C1 * decrease;
        if sufficient && !has_gradient {
            f.gradient(xt, gt);
        }
        if sufficient && gt.iter().all(|v| v.is_finite()) {
            return Trial {
                value: Some(ft),
                evaluations: k + 1,
                at_breakpoint,
            };
        }
        t *= 0.5;
    }
    Trial {
        value: None,
        evaluations: MAX_BACKTRACKS,
        at_breakpoint: false,
    }
}

fn is_free(x: f64, g: f64, lo: f64, hi: f64) -> bool {
    !((x <= lo && g > 0.0) || (x >= hi && g < 0.0))
}

/// ‖P(x − g) − x‖_∞.
fn projected_gradient_norm(x: &[f64], g: &[f64], lower: &[f64], upper: &[f64]) -> f64 {
    let mut norm = 0.0f64;
    for ((&x, &g), (&lo, &hi)) in x.iter().zip(g).zip(lower.iter().zip(upper)) {
        let step = clamp(x - g, lo, hi) - x;
        norm = norm.max(step.abs());
    }
    norm
}

/// d = −H g on the free variables (two-loop recursion over `memory`), 0 on
/// the bound ones.
fn direction(
    d: &mut [f64],
    g: &[f64],
    memory: &mut Memory<&mut [f64]>,
    free: &dyn Fn(usize) -> bool,
) {
    let Memory {
        s: ref s_mem,
        y: ref y_mem,
        ref rho,
        ref mut alpha,
        head,
        count,
        n,
    } = *memory;
    let m = rho.len();
    for (i, (di, &gi)) in d.iter_mut().zip(g).enumerate() {
        *di = if free(i) { -gi } else { 0.0 };
    }
    let dot_free = |a: &[f64], b: &[f64]| -> f64 {
        a.iter()
            .zip(b)
            .enumerate()
            .filter(|&(i, _)| free(i))
            .map(|(_, (a, b))| a * b)
            .sum()
    };
    // count ≤ m, so m > 0 whenever a slot is asked for.
    let slot = |k: usize| (head + k).checked_rem(m).unwrap_or(0);
    let rho_at = |j: usize| rho.get(j).copied().unwrap_or(0.0);
    for k in (0..count).rev() {
        let j = slot(k);
        let (s, y) = (pair(s_mem, j, n), pair(y_mem, j, n));
        let a = rho_at(j) * dot_free(s, d);
        if let Some(alpha) = alpha.get_mut(j) {
            *alpha = a;
        }
        for (i, (di, &yi)) in d.iter_mut().zip(y).enumerate() {
            if free(i) {
                *di -= a * yi;
            }
        }
    }
    if count > 0 {
        let j = slot(count - 1);
        let (s, y) = (pair(s_mem, j, n), pair(y_mem, j, n));
        let yy = dot_free(y, y);
        let sy = dot_free(s, y);
        if yy > 0.0 && sy > 0.0 {
            let gamma = sy / yy;
            d.iter_mut().for_each(|v| *v *= gamma);
        }
    }
    for k in 0..count {
        let j = slot(k);
        let (s, y) = (pair(s_mem, j, n), pair(y_mem, j, n));
        let b = rho_at(j) * dot_free(y, d);
        let a = alpha.get(j).copied().unwrap_or(0.0);
        for (i, (di, &si)) in d.iter_mut().zip(s).enumerate() {
            if free(i) {
                *di += (a - b) * si;
            }
        }
    }
}

/// Pair `slot` of the s or y memory (n entries each); empty if out of range,
/// which the ring's indices never are.
fn pair(mem: &[f64], slot: usize, n: usize) -> &[f64] {
    let start = slot.saturating_mul(n);
    mem.get(start..start.saturating_add(n)).unwrap_or(&[])
}

/// [`pair`], writable, as an iterator.
fn pair_mut(mem: &mut [f64], slot: usize, n: usize) -> core::slice::IterMut<'_, f64> {
    let start = slot.saturating_mul(n);
    match mem.get_mut(start..start.saturating_add(n)) {
        Some(p) => p.iter_mut(),
        None => [].iter_mut(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::vec;
    use std::vec::Vec;

    fn rosenbrock(x: &[f64], g: &mut [f64]) -> f64 {
        let n = x.len();
        g.iter_mut().for_each(|v| *v = 0.0);
        let mut f = 0.0;
        for i in 0..n - 1 {
            let a = x[i + 1] - x[i] * x[i];
            let b = 1.0 - x[i];
            f += 100.0 * a * a + b * b;
            g[i] += -400.0 * a * x[i] - 2.0 * b;
            g[i + 1] += 200.0 * a;
        }
        f
    }

    fn run<F: FnMut(&[f64], &mut [f64]) -> f64>(
        f: F,
        x: &mut [f64],
        lower: &[f64],
        upper: &[f64],
        config: &LbfgsConfig,
    ) -> Result<LbfgsReport, Error> {
        let mut work = vec![0.0; config.required_len(x.len())];
        minimise(&mut Joint(f), x, lower, upper, config, &mut work)
    }

    /// ‖P(x − ∇f) − x‖_∞ at x from f's own gradient (no finite differences).
    fn kkt_residual<F: FnMut(&[f64], &mut [f64]) -> f64>(
        mut f: F,
        x: &[f64],
        lower: &[f64],
        upper: &[f64],
    ) -> f64 {
        let mut g = vec![0.0; x.len()];
        f(x, &mut g);
        projected_gradient_norm(x, &g, lower, upper)
    }

    #[test]
    fn rosenbrock_from_the_classic_start_reaches_the_minimum() {
        for n in [2usize, 5, 10] {
            let mut x: Vec<f64> = (0..n)
                .map(|i| if i % 2 == 0 { -1.2 } else { 1.0 })
                .collect();
            let lo = vec![f64::NEG_INFINITY; n];
            let hi = vec![f64::INFINITY; n];
            let config = LbfgsConfig {
                max_iterations: 500,
                gradient_tolerance: 1e-8,
                value_tolerance: 0.0,
                ..LbfgsConfig::default()
            };
            let report = run(rosenbrock, &mut x, &lo, &hi, &config).unwrap();
            assert!(report.converged, "n = {n}: {report:?}");
            for xi in &x {
                // Near the minimum f ≈ ‖H (x − 1)‖ scale; 1e-8 gradient gives ~1e-7 in x.
                assert!((xi - 1.0).abs() < 1e-6, "n = {n}: x = {x:?}");
            }
            assert!(report.value < 1e-12);
            assert!(kkt_residual(rosenbrock, &x, &lo, &hi) <= 1e-8);
        }
    }

    #[test]
    fn bounded_quadratic_stops_at_the_clipped_minimum_with_active_bounds() {
        // f = Σ a_i (x_i − c_i)² + coupling; minimiser of the separable part
        // outside the box in coordinates 0 and 2.
        let a = [1.0, 10.0, 0.5, 3.0];
        let c = [5.0, 0.3, -4.0, -0.2];
        let f = |x: &[f64], g: &mut [f64]| {
            let mut v = 0.0;
            for i in 0..4 {
                v += a[i] * (x[i] - c[i]) * (x[i] - c[i]);
                g[i] = 2.0 * a[i] * (x[i] - c[i]);
            }
            v
        };
        let lo = [-1.0, -1.0, -1.0, -1.0];
        let hi = [1.0, 1.0, 1.0, 1.0];
        let mut x = [0.0, 0.9, 0.5, -0.9];
        let config = LbfgsConfig {
            gradient_tolerance: 1e-9,
            value_tolerance: 0.0,
            ..LbfgsConfig::default()
        };
        let report = run(f, &mut x, &lo, &hi, &config).unwrap();
        assert!(report.converged, "{report:?}");
        let expected = [1.0, 0.3, -1.0, -0.2];
        for i in 0..4 {
            assert!((x[i] - expected[i]).abs() < 1e-9, "x = {x:?}");
        }
        // Active bounds are hit exactly, not approached.
        assert_eq!(x[0], 1.0);
        assert_eq!(x[2], -1.0);
        let r = kkt_residual(f, &x, &lo, &hi);
        // Values resolve x to ~√ε, so the gradient to ~‖H‖ √ε ≈ 1e-8 when the
        // run stops on stagnation rather than on the gradient.
        assert!(r <= 1e-8, "{r:e} {report:?}");
    }

    #[test]
    fn coupled_quadratic_with_one_active_bound_satisfies_kkt() {
        // f = ½ xᵀ A x − bᵀ x, A SPD with off-diagonal coupling; x₀ ≤ 0 binds.
        let a = [[4.0, 1.0, 0.5], [1.0, 3.0, 0.2], [0.5, 0.2, 2.0]];
        let b = [4.0, -1.0, 1.0];
        let f = |x: &[f64], g: &mut [f64]| {
            let mut v = 0.0;
            for i in 0..3 {
                let ax: f64 = (0..3).map(|j| a[i][j] * x[j]).sum();
                g[i] = ax - b[i];
                v += 0.5 * x[i] * ax - b[i] * x[i];
            }
            v
        };
        let lo = [f64::NEG_INFINITY; 3];
        let hi = [0.0, f64::INFINITY, f64::INFINITY];
        let mut x = [-3.0, 2.0, 2.0];
        let config = LbfgsConfig {
            gradient_tolerance: 1e-9,
            value_tolerance: 0.0,
            ..LbfgsConfig::default()
        };
        let report = run(f, &mut x, &lo, &hi, &config).unwrap();
        assert!(report.converged);
        assert_eq!(x[0], 0.0);
        // With x₀ = 0 the free block solves [[3, .2], [.2, 2]] y = (−1, 1).
        let det = 3.0 * 2.0 - 0.2 * 0.2;
        let y1 = (-2.0 - 0.2) / det;
        let y2 = (3.0 + 0.2) / det;
        // Armijo on values resolves x to about √ε ≈ 1e-8 near the minimum.
        assert!(
            (x[1] - y1).abs() < 1e-7 && (x[2] - y2).abs() < 1e-7,
            "{x:?}"
        );
        let r = kkt_residual(f, &x, &lo, &hi);
        // Values resolve x to ~√ε, so the gradient to ~‖H‖ √ε ≈ 1e-8 when the
        // run stops on stagnation rather than on the gradient.
        assert!(r <= 1e-8, "{r:e} {report:?}");
    }

    #[test]
    fn start_outside_the_box_is_projected() {
        let f = |x: &[f64], g: &mut [f64]| {
            g[0] = 2.0 * (x[0] - 0.5);
            (x[0] - 0.5) * (x[0] - 0.5)
        };
        let mut x = [7.0];
        let report = run(f, &mut x, &[0.0], &[1.0], &LbfgsConfig::default()).unwrap();
        assert!(report.converged);
        assert!((x[0] - 0.5).abs() < 1e-7);
    }

    #[test]
    fn non_finite_trials_are_backtracked_and_never_returned() {
        // Every third evaluation fails (NaN value or infinite gradient).
        let mut calls = 0usize;
        let f = |x: &[f64], g: &mut [f64]| {
            calls += 1;
            let v = rosenbrock(x, g);
            match calls % 3 {
                0 if calls.is_multiple_of(2) => f64::NAN,
                0 => {
                    g[0] = f64::INFINITY;
                    v
                }
                _ => v,
            }
        };
        let mut x = [-1.2, 1.0];
        let lo = [-2.0, -2.0];
        let hi = [2.0, 2.0];
        let config = LbfgsConfig {
            max_iterations: 1000,
            ..LbfgsConfig::default()
        };
        let report = run(f, &mut x, &lo, &hi, &config).unwrap();
        assert!(report.value.is_finite());
        assert!(x.iter().all(|v| v.is_finite()));
        assert!(
            (x[0] - 1.0).abs() < 1e-4 && (x[1] - 1.0).abs() < 1e-4,
            "{x:?} {report:?}"
        );
    }

    #[test]
    fn a_region_where_f_is_undefined_is_avoided() {
        // f undefined (NaN) for x > 1.5; the long first steps land there.
        let f = |x: &[f64], g: &mut [f64]| {
            if x[0] > 1.5 {
                g[0] = f64::NAN;
                return f64::NAN;
            }
            g[0] = 4.0 * (x[0] - 1.0).powi(3) + 2.0 * (x[0] - 1.0);
            (x[0] - 1.0).powi(4) + (x[0] - 1.0).powi(2)
        };
        let mut x = [-30.0];
        let report = run(f, &mut x, &[-100.0], &[100.0], &LbfgsConfig::default()).unwrap();
        assert!(report.converged);
        assert!((x[0] - 1.0).abs() < 1e-6, "{x:?}");
    }

    #[test]
    fn iteration_limit_is_reported_as_not_converged() {
        let mut x = [-1.2, 1.0];
        let inf = [f64::INFINITY; 2];
        let config = LbfgsConfig {
            max_iterations: 3,
            ..LbfgsConfig::default()
        };
        let report = run(rosenbrock, &mut x, &[-10.0; 2], &inf, &config).unwrap();
        assert_eq!(report.iterations, 3);
        assert!(!report.converged);
        assert!(report.evaluations >= 4);
        let mut g = [0.0; 2];
        assert_eq!(report.value, rosenbrock(&x, &mut g));
    }

    #[test]
    fn zero_memory_is_projected_steepest_descent_and_still_converges() {
        let f = |x: &[f64], g: &mut [f64]| {
            g[0] = 2.0 * x[0];
            g[1] = 6.0 * (x[1] - 1.0);
            x[0] * x[0] + 3.0 * (x[1] - 1.0) * (x[1] - 1.0)
        };
        let mut x = [3.0, -2.0];
        let config = LbfgsConfig {
            memory: 0,
            max_iterations: 1000,
            value_tolerance: 0.0,
            ..LbfgsConfig::default()
        };
        let report = run(f, &mut x, &[-5.0; 2], &[5.0; 2], &config).unwrap();
        assert!(report.converged);
        assert!(x[0].abs() < 1e-6 && (x[1] - 1.0).abs() < 1e-6);
    }

    #[test]
    fn bad_boxes_are_rejected_and_leave_x_untouched() {
        let config = LbfgsConfig::default();
        let start = [0.25, -0.5];
        let mut work = vec![0.0; config.required_len(2)];
        let cases: [(&[f64], &[f64], Error); 5] = [
            (
                &[0.0],
                &[1.0, 1.0],
                Error::DimensionMismatch {
                    expected: 2,
                    found: 1,
                },
            ),
            (
                &[0.0, 0.0],
                &[1.0],
                Error::DimensionMismatch {
                    expected: 2,
                    found: 1,
                },
            ),
            (&[0.0, 2.0], &[1.0, 1.0], Error::InvalidConfig("bounds")),
            (
                &[f64::NAN, 0.0],
                &[1.0, 1.0],
                Error::InvalidConfig("bounds"),
            ),
            (
                &[f64::INFINITY, 0.0],
                &[f64::INFINITY, 1.0],
                Error::InvalidConfig("bounds"),
            ),
        ];
        for (lo, hi, err) in cases {
            let mut x = start;
            let r = minimise(&mut Joint(rosenbrock), &mut x, lo, hi, &config, &mut work);
            assert_eq!(r, Err(err));
            assert_eq!(x, start);
        }
    }

    /// `minimise` of `f` from `x` in the box [−1, 1]².
    fn in_square<F: FnMut(&[f64], &mut [f64]) -> f64>(
        f: F,
        x: &mut [f64; 2],
        config: &LbfgsConfig,
        work: &mut [f64],
    ) -> Result<LbfgsReport, Error> {
        minimise(&mut Joint(f), x, &[-1.0; 2], &[1.0; 2], config, work)
    }

    #[test]
    fn bad_starts_buffers_and_configs_are_rejected_and_leave_x_untouched() {
        let config = LbfgsConfig::default();
        let start = [0.25, -0.5];
        let mut work = vec![0.0; config.required_len(2)];
        let mut x = [f64::NAN, 0.0];
        let r = in_square(rosenbrock, &mut x, &config, &mut work);
        assert_eq!(r, Err(Error::NonFinite));
        let mut x = start;
        let r = in_square(rosenbrock, &mut x, &config, &mut work[..3]);
        assert_eq!(
            r,
            Err(Error::BufferTooSmall {
                required: config.required_len(2),
                provided: 3
            })
        );
        assert_eq!(x, start);
        let nan_start = |_: &[f64], g: &mut [f64]| {
            g.iter_mut().for_each(|v| *v = 0.0);
            f64::NAN
        };
        let r = in_square(nan_start, &mut x, &config, &mut work);
        assert_eq!(r, Err(Error::NumericalFailure));
        assert_eq!(x, start);
        let bad = LbfgsConfig {
            gradient_tolerance: f64::NAN,
            ..config
        };
        let r = in_square(rosenbrock, &mut x, &bad, &mut work);
        assert_eq!(r, Err(Error::InvalidConfig("gradient_tolerance")));
        assert_eq!(x, start);
    }

    /// Rosenbrock whose gradient is only computed on request, counting both.
    struct Lazy {
        values: usize,
        gradients: usize,
    }

    impl Objective for Lazy {
        fn value(&mut self, x: &[f64], _: &mut [f64]) -> (f64, bool) {
            self.values += 1;
            let mut g = vec![0.0; x.len()];
            (rosenbrock(x, &mut g), false)
        }
        fn gradient(&mut self, x: &[f64], g: &mut [f64]) {
            self.gradients += 1;
            rosenbrock(x, g);
        }
    }

    #[test]
    fn a_lazy_objective_takes_the_same_path_with_gradients_only_where_accepted() {
        let lo = [-2.0; 3];
        let hi = [2.0; 3];
        let config = LbfgsConfig::default();
        let mut a = [-1.2, 1.0, -1.2];
        let mut b = a;
        let ra = run(rosenbrock, &mut a, &lo, &hi, &config).unwrap();
        let mut lazy = Lazy {
            values: 0,
            gradients: 0,
        };
        let mut work = vec![0.0; config.required_len(3)];
        let rb = minimise(&mut lazy, &mut b, &lo, &hi, &config, &mut work).unwrap();
        assert_eq!(ra, rb);
        assert_eq!(a.map(f64::to_bits), b.map(f64::to_bits));
        assert_eq!(lazy.values, rb.evaluations);
        // One gradient at the start and one per accepted step.
        assert_eq!(lazy.gradients, rb.iterations + 1);
        assert!(
            rb.evaluations > rb.iterations + 1,
            "no rejected trial exercised"
        );
    }

    #[test]
    fn required_len_is_m_pairs_m_rho_and_alpha_and_four_vectors() {
        for (m, n) in [(0, 1), (6, 3), (2, 10)] {
            let config = LbfgsConfig {
                memory: m,
                ..LbfgsConfig::default()
            };
            assert_eq!(config.required_len(n), 2 * m * n + 2 * m + 4 * n);
        }
    }

    #[test]
    fn the_memory_keeps_the_newest_pairs_of_positive_curvature() {
        let config = LbfgsConfig {
            memory: 2,
            ..LbfgsConfig::default()
        };
        let mut work = vec![0.0; config.required_len(1)];
        let ws = config.layout(1).carve(&mut work).unwrap();
        let mut memory = ws.memory;
        // Steps s = 1, 2, 3 with y = 2 s: the third overwrites the first.
        for (k, step) in [1.0, 2.0, 3.0].into_iter().enumerate() {
            memory.remember(&[0.0], &[step], &[0.0], &[2.0 * step]);
            assert_eq!(memory.count, (k + 1).min(2));
        }
        assert_eq!(
            (memory.head, &memory.s[..], &memory.y[..]),
            (1, &[3.0, 2.0][..], &[6.0, 4.0][..])
        );
        assert_eq!(memory.rho[..], [1.0 / 18.0, 1.0 / 8.0]);
        // sᵀy ≤ 0: the pair is written to the free slot but not counted.
        memory.remember(&[0.0], &[1.0], &[0.0], &[-1.0]);
        assert_eq!(
            (memory.head, memory.count, memory.rho[1]),
            (1, 2, 1.0 / 8.0)
        );
    }

    #[test]
    fn same_start_gives_the_same_bits() {
        let mut a = [-1.2, 1.0, -1.2];
        let mut b = a;
        let inf = [f64::INFINITY; 3];
        let ninf = [f64::NEG_INFINITY; 3];
        let ra = run(rosenbrock, &mut a, &ninf, &inf, &LbfgsConfig::default()).unwrap();
        let rb = run(rosenbrock, &mut b, &ninf, &inf, &LbfgsConfig::default()).unwrap();
        assert_eq!(ra.value.to_bits(), rb.value.to_bits());
        assert_eq!(a.map(f64::to_bits), b.map(f64::to_bits));
    }
}
