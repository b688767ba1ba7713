//! DIRECT, the Lipschitzian global optimiser without a Lipschitz constant
//! (Jones, Perttunen & Stuckman 1993, "Lipschitzian optimization without the
//! Lipschitz constant", J. Optim. Theory Appl. 79(1)), maximising a closure
//! over a box.
//!
//! The box is normalised to the unit cube and partitioned into hyper-
//! rectangles, each sampled at its centre. Internally f is negated (DIRECT
//! minimises g = −f). Each iteration:
//!
//! 1. selects the potentially optimal rectangles: j is potentially optimal if
//!    some K > 0 gives g_j − K d_j ≤ g_i − K d_i for all i and
//!    g_j − K d_j ≤ g_min − ε |g_min| (ε = 1e-4; d the centre-to-vertex
//!    distance; the paper's Definition 4.3). These are the best rectangle of
//!    each size class on the lower-right convex hull of (d, g), kept when the
//!    largest K their hull edges allow passes the ε test (Lemma 4.1);
//! 2. divides each (the paper's Procedure DIVIDE): along the set I of its
//!    longest sides, with δ one third of that side, samples c ± δ eᵢ,
//!    wᵢ = min(g(c + δ eᵢ), g(c − δ eᵢ)), and trisects along I in order of
//!    increasing wᵢ, so the best samples get the largest rectangles.
//!
//! Choices the paper leaves open: collinear hull points count as potentially
//! optimal (they meet the definition with equality); the selected rectangles
//! are divided from the lowest value towards the largest size.
//!
//! Differences from the paper, all for a fixed budget and fixed storage: a
//! size class contributes one rectangle (the lowest index among equal
//! values); when the budget left cannot pay for a full division, the
//! rectangle is trisected along the first ⌊left / 2⌋ of its longest sides
//! only; rectangles whose third of a side would be below 1e-15 are not
//! divided. Sides of one rectangle never differ by more than one level of
//! trisection, so its size class is the total number of trisections t:
//! with l = ⌊t / n⌋ and r = t mod n, d = ½ √((n − r) 9^(−l) + r 9^(−l−1)).

use super::cmaes::to_user;
use super::{Function, expect_lengths};
use crate::Error;
use crate::MAX_DIM;
use crate::bounds::Bounds;
use crate::plan::{Indices, Plan, regions};
use crate::slices::put;

/// Settings of [`maximise`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DirectConfig {
    /// Largest number of evaluations of f (the centre of the box included).
    pub max_evaluations: usize,
}

impl Default for DirectConfig {
    /// The reference code's default (docs/algorithm.md §6.2): 100 evaluations.
    fn default() -> Self {
        Self {
            max_evaluations: 100,
        }
    }
}

impl DirectConfig {
    /// Length of the f64 workspace [`maximise`] needs for dimension `dim`:
    /// one rectangle (centre, side levels, value, class) per evaluation, two
    /// index lists over size classes and five vectors of length d:
    /// N (2d + 2) + 2 N + 5 d.
    pub fn required_len(&self, dim: usize) -> usize {
        self.layout(dim).required_len()
    }

    fn layout(&self, dim: usize) -> Layout {
        Layout {
            d: dim,
            capacity: self.max_evaluations,
        }
    }
}

/// Jones et al.'s ε of the potentially-optimal test.
const EPSILON: f64 = 1e-4;
/// Smallest third of a side worth sampling in the unit cube.
const MIN_DELTA: f64 = 1e-15;

/// Maximises `f` over [lower, upper] by DIRECT (module doc) with at most
/// `config.max_evaluations` evaluations; the centre of the box comes first.
/// A non-finite value counts as −∞ (such rectangles are divided only when
/// they are the largest). The best evaluated point is written to `best` and
/// its value returned (−∞ if every value was non-finite; `best` is then the
/// centre). The search ends early only when no selected rectangle can be
/// divided any more. Deterministic: no randomness.
///
/// Errors, before any call of f and with `best` and `work` untouched: `best`
/// of another length than the box; zero budget; `work` shorter than
/// [`DirectConfig::required_len`].
pub fn maximise<F: Function + ?Sized>(
    f: &mut F,
    bounds: Bounds<'_>,
    config: &DirectConfig,
    work: &mut [f64],
    best: &mut [f64],
) -> Result<f64, Error> {
    let d = bounds.dim();
    expect_lengths([(best.len(), d)])?;
    if config.max_evaluations == 0 {
        return Err(Error::InvalidConfig("max_evaluations"));
    }
    Search::new(config.layout(d).carve(work)?, bounds).run(f, best)
}

// Entries of the rectangle records, read and written without a panic path
// (`put` writes nothing out of range): every index is in range by
// construction, but the compiler cannot see it (an out-of-range read gives
// NaN).
fn at(a: &[f64], i: usize) -> f64 {
    a.get(i).copied().unwrap_or(f64::NAN)
}

/// Rectangle record layout: centre (d), side levels (d), g, class t.
fn stride(d: usize) -> usize {
    2 * d + 2
}

regions! {
    /// The workspace plan of dimension d and budget N: N (2d + 2) + 2 N + 5 d
    /// entries.
    struct Layout { d: usize, capacity: usize }
    /// The search's workspace, carved by its [`Layout`].
    struct Regions<R, I> |plan, a|
        let (d, capacity) = (plan.d, plan.capacity);
    {
        d: usize = d,
        capacity: usize = capacity,
        /// `capacity` rectangle records of [`stride`] entries.
        // stride(d), saturating for a dimension no box has.
        rects: R = a.take_matrix(capacity, d.saturating_mul(2).saturating_add(2))?,
        /// Per size class t: its best rectangle (None: an empty class).
        class_best: I = a.take_indices(capacity)?,
        /// Hull stack of classes, then the selected rectangles.
        hull: I = a.take_indices(capacity)?,
        g_plus: R = a.take(d)?,
        g_minus: R = a.take(d)?,
        /// The longest sides of the rectangle being divided.
        order: I = a.take_indices(d)?,
        unit: R = a.take(d)?,
        point: R = a.take(d)?,
    }
}

struct Search<'a> {
    regions: Regions<&'a mut [f64], Indices<'a>>,
    bounds: Bounds<'a>,
    /// Rectangles in use.
    count: usize,
    evaluations: usize,
    best_value: f64,
}

/// The lowest point of the lower-right convex hull of the classes' best
/// values: the class holding g_min (the largest such) and g_min.
struct HullStart {
    class: usize,
    g_min: f64,
}

impl<'a> Search<'a> {
    /// A search yet to evaluate anything.
    fn new(regions: Regions<&'a mut [f64], Indices<'a>>, bounds: Bounds<'a>) -> Self {
        Self {
            regions,
            bounds,
            count: 0,
            evaluations: 0,
            best_value: f64::NEG_INFINITY,
        }
    }

    fn value(&self, r: usize) -> f64 {
        let d = self.regions.d;
        at(self.regions.rects, r * stride(d) + 2 * d)
    }

    fn class(&self, r: usize) -> usize {
        let d = self.regions.d;
        at(self.regions.rects, r * stride(d) + 2 * d + 1) as usize
    }

    /// Centre-to-vertex distance of size class t (module doc).
    fn size(&self, t: usize) -> f64 {
        let d = self.regions.d;
        // d ≥ 1 (validated).
        let (l, r) = (t.checked_div(d).unwrap_or(0), t.checked_rem(d).unwrap_or(0));
        let long = libm::pow(1.0 / 9.0, l as f64);
        0.5 * libm::sqrt((d - r) as f64 * long + r as f64 * long / 9.0)
    }

    /// Evaluates f at `unit`, returns g = −f (+∞ for non-finite f) and
    /// tracks the best point.
    fn evaluate<F: Function + ?Sized>(&mut self, f: &mut F, best: &mut [f64]) -> f64 {
        let r = &mut self.regions;
        to_user(r.unit, self.bounds.lower(), self.bounds.upper(), r.point);
        let v = f.value(r.point);
        self.record(v, None, best)
    }

    /// Counts one evaluation of value `v` at `point` (None: at
    /// `regions.point`), keeps the best point and returns g = −v (+∞ for a
    /// non-finite v).
    fn record(&mut self, v: f64, point: Option<&[f64]>, best: &mut [f64]) -> f64 {
        self.evaluations += 1;
        let v = if v.is_finite() { v } else { f64::NEG_INFINITY };
        if v > self.best_value || self.evaluations == 1 {
            self.best_value = v;
            let point = point.unwrap_or(&*self.regions.point);
            for (b, p) in best.iter_mut().zip(point) {
                *b = *p;
            }
        }
        -v
    }

    fn run<F: Function + ?Sized>(&mut self, f: &mut F, best: &mut [f64]) -> Result<f64, Error> {
        let d = self.regions.d;
        self.regions.unit.fill(0.5);
        let g = self.evaluate(f, best);
        // The first rectangle: centre ½, all levels 0, class 0.
        let rects = &mut *self.regions.rects;
        for (i, x) in rects.iter_mut().take(2 * d).enumerate() {
            *x = if i < d { 0.5 } else { 0.0 };
        }
        put(rects, 2 * d, g);
        put(rects, 2 * d + 1, 0.0);
        self.count = 1;
        // Bound: a pass that evaluates nothing stops (below), so at most
        // `capacity` passes.
        while self.evaluations < self.regions.capacity {
            let selected = self.select();
            let before = self.evaluations;
            for i in 0..selected {
                let Some(r) = self.regions.hull.get(i) else {
                    continue;
                };
                if self.evaluations + 2 > self.regions.capacity {
                    break;
                }
                self.divide(r, f, best);
            }
            if self.evaluations == before {
                break;
            }
        }
        Ok(self.best_value)
    }

    /// Writes the potentially optimal rectangles (Definition 4.3 of Jones
    /// et al.) to `hull[..k]`, best value first, and returns k (at least 1):
    /// the best of each class, the lower hull from g_min towards larger
    /// rectangles, its ε test, and the largest rectangle when its value is
    /// not finite.
    fn select(&mut self) -> usize {
        let largest = self.best_per_class();
        // Rectangle 0's lineage always holds a class below the capacity.
        let largest_best = self.regions.class_best.get(largest).unwrap_or(0);
        let Some(start) = self.hull_start() else {
            // Every value non-finite: divide the largest rectangle.
            self.regions.hull.set(0, Some(largest_best));
            return 1;
        };
        let top = self.lower_hull(start.class);
        let mut kept = self.keep_epsilon_optimal(top, start.g_min);
        if !self.value(largest_best).is_finite() {
            self.regions.hull.set(kept, Some(largest_best));
            kept += 1;
        }
        kept
    }

    /// Fills `class_best` with the lowest-g rectangle of each size class
    /// (the lowest index among equal values) and returns the smallest class
    /// in use, the largest rectangles' (usize::MAX if there is none).
    #[inline]
    fn best_per_class(&mut self) -> usize {
        self.regions.class_best.clear();
        let mut largest = usize::MAX;
        for r in 0..self.count {
            let t = self.class(r);
            if t >= self.regions.class_best.len() {
                continue;
            }
            let better = match self.regions.class_best.get(t) {
                None => true,
                Some(b) => self.value(r) < self.value(b),
            };
            if better {
                self.regions.class_best.set(t, Some(r));
            }
            largest = largest.min(t);
        }
        largest
    }

    /// The class holding g_min = min_t g(class_best[t]), the last (smallest
    /// rectangles) among equal values; None if no value is below +∞.
    #[inline]
    fn hull_start(&self) -> Option<HullStart> {
        let mut start = None;
        let mut g_min = f64::INFINITY;
        for t in 0..self.regions.class_best.len() {
            let Some(c) = self.regions.class_best.get(t) else {
                continue;
            };
            let g = self.value(c);
            if g < g_min {
                g_min = g;
                start = Some(t);
            }
        }
        start.map(|class| HullStart { class, g_min })
    }

    /// The lower-right convex hull of the points (d_t, g_t) of the finite
    /// classes t ≤ `start`, from (d_start, g_min) towards larger d (smaller
    /// t), by a monotone-chain scan: its classes go to `hull[..top]`, top
    /// returned. Collinear points are kept (they satisfy the definition
    /// with equality).
    #[inline]
    fn lower_hull(&mut self, start: usize) -> usize {
        let mut top = 0;
        for t in (0..=start).rev() {
            let Some(c) = self.regions.class_best.get(t) else {
                continue;
            };
            if !self.value(c).is_finite() {
                continue;
            }
            let (x, y) = (self.size(t), self.value(c));
            // Bound: each step pops a hull point; at most one is pushed per class.
            while top >= 2 {
                let hull = &self.regions.hull;
                let (Some(ta), Some(tb)) = (hull.get(top - 2), hull.get(top - 1)) else {
                    break;
                };
                let (xa, ya) = (self.size(ta), self.point_value(ta));
                let (xb, yb) = (self.size(tb), self.point_value(tb));
                let cross = (xb - xa) * (y - ya) - (yb - ya) * (x - xa);
                if cross < 0.0 {
                    top -= 1;
                } else {
                    break;
                }
            }
            self.regions.hull.set(top, Some(t));
            top += 1;
        }
        top
    }

    /// Replaces the hull's classes `hull[..top]` by the best rectangles of
    /// those that pass the ε test (Lemma 4.1) with the largest K their hull
    /// edge allows, the slope to the next larger class (unbounded for the
    /// last): g_t − K d_t ≤ g_min − ε |g_min|. Returns how many passed.
    #[inline]
    fn keep_epsilon_optimal(&mut self, top: usize, g_min: f64) -> usize {
        let threshold = g_min - EPSILON * g_min.abs();
        let mut kept = 0;
        for i in 0..top {
            let Some(t) = self.regions.hull.get(i) else {
                continue;
            };
            let (x, y) = (self.size(t), self.point_value(t));
            let passes = match self.regions.hull.get(i + 1).filter(|_| i + 1 < top) {
                Some(tn) => {
                    let k = (self.point_value(tn) - y) / (self.size(tn) - x);
                    y - k * x <= threshold
                }
                None => true,
            };
            if passes {
                let best = self.regions.class_best.get(t);
                self.regions.hull.set(kept, best);
                kept += 1;
            }
        }
        kept
    }

    /// g of the best rectangle of class t.
    fn point_value(&self, t: usize) -> f64 {
        self.regions
            .class_best
            .get(t)
            .map_or(f64::NAN, |r| self.value(r))
    }

    /// Procedure DIVIDE on rectangle r (module doc): its longest sides that
    /// the budget affords, sampled at c ± δ eᵢ, then trisected.
    fn divide<F: Function + ?Sized>(&mut self, r: usize, f: &mut F, best: &mut [f64]) {
        let d = self.regions.d;
        let base = r * stride(d);
        let levels = || self.regions.rects.iter().skip(base + d).take(d);
        let level = levels().fold(f64::INFINITY, |m, &v| m.min(v));
        let delta = libm::pow(1.0 / 3.0, level + 1.0);
        if delta < MIN_DELTA {
            return;
        }
        let affordable = self.regions.capacity.saturating_sub(self.evaluations) / 2;
        // order[..k] = the longest sides to divide, by index.
        let mut k = 0;
        for (i, &v) in levels().enumerate() {
            if k < affordable && v == level {
                self.regions.order.set(k, Some(i));
                k += 1;
            }
        }
        self.sample_sides(base, k, delta, f, best);
        self.trisect(r, k, delta);
    }

    /// g₊ⱼ = g(c + δ eᵢ) and g₋ⱼ = g(c − δ eᵢ) for the sides i = order[j],
    /// j < k, of the rectangle whose record starts at `base`: two sides'
    /// four points per [`Function::values4`], a last odd side's two one by
    /// one, each recorded in the order of j, + before −.
    #[inline]
    fn sample_sides<F: Function + ?Sized>(
        &mut self,
        base: usize,
        k: usize,
        delta: f64,
        f: &mut F,
        best: &mut [f64],
    ) {
        let d = self.regions.d;
        let mut j = 0;
        // Bound: j rises by one or two per step up to k.
        while j < k {
            if j + 1 < k && d <= MAX_DIM {
                let mut points = [[0.0; MAX_DIM]; 4];
                for (q, point) in points.iter_mut().enumerate() {
                    self.side_point(base, j + q / 2, if q % 2 == 0 { delta } else { -delta });
                    let r = &self.regions;
                    to_user(r.unit, self.bounds.lower(), self.bounds.upper(), point);
                }
                let [p0, p1, p2, p3] = points.each_ref().map(|p| p.get(..d).unwrap_or(&[]));
                let v = f.values4([p0, p1, p2, p3]);
                for (q, (&vq, point)) in v.iter().zip([p0, p1, p2, p3]).enumerate() {
                    let g = self.record(vq, Some(point), best);
                    let side = if q % 2 == 0 {
                        &mut *self.regions.g_plus
                    } else {
                        &mut *self.regions.g_minus
                    };
                    put(side, j + q / 2, g);
                }
                j += 2;
            } else {
                self.side_point(base, j, delta);
                let g = self.evaluate(f, best);
                put(self.regions.g_plus, j, g);
                self.side_point(base, j, -delta);
                let g = self.evaluate(f, best);
                put(self.regions.g_minus, j, g);
                j += 1;
            }
        }
    }

    /// Writes c + step eᵢ to `unit`, for the centre c of the rectangle
    /// whose record starts at `base` and its side i = order[j].
    #[inline]
    fn side_point(&mut self, base: usize, j: usize, step: f64) {
        let Some(i) = self.regions.order.get(j) else {
            return;
        };
        // A loop, not a memcpy call: d is small.
        let centre = self.regions.rects.iter().skip(base);
        for (u, &x) in self.regions.unit.iter_mut().zip(centre) {
            *u = x;
        }
        let c = at(self.regions.unit, i);
        put(self.regions.unit, i, c + step);
    }

    /// Trisects rectangle r along its k sampled sides in order of
    /// increasing w = min(g₊, g₋), ties by index: the two children of the
    /// rank-th side are centred at c ± δ eᵢ with the sides of ranks ≤ it
    /// shrunk, so the best samples get the largest rectangles; r keeps the
    /// middle third of every side.
    #[inline(always)]
    fn trisect(&mut self, r: usize, k: usize, delta: f64) {
        let d = self.regions.d;
        let s = stride(d);
        let base = r * s;
        let t_parent = self.class(r);
        for rank in 0..k {
            let Some(j) = (0..k).find(|&j| self.rank_of(j, k) == rank) else {
                continue;
            };
            let Some(i) = self.regions.order.get(j) else {
                continue;
            };
            // The parent's side along i shrinks now; its children copy it.
            let rects = &mut *self.regions.rects;
            put(rects, base + d + i, at(rects, base + d + i) + 1.0);
            for (sign, g) in [
                (1.0, at(self.regions.g_plus, j)),
                (-1.0, at(self.regions.g_minus, j)),
            ] {
                let child = self.count * s;
                let rects = &mut *self.regions.rects;
                // In range: the evaluations, which bound the records, were
                // counted against the capacity; the parent's record lies
                // before the child's (r < count).
                let Some((head, tail)) = rects.split_at_mut_checked(child) else {
                    return;
                };
                let (Some(parent), Some(record)) = (head.get(base..base + s), tail.get_mut(..s))
                else {
                    return;
                };
                for (c, p) in record.iter_mut().zip(parent) {
                    *c = *p;
                }
                put(rects, child + i, at(rects, child + i) + sign * delta);
                put(rects, child + 2 * d, g);
                put(rects, child + 2 * d + 1, (t_parent + rank + 1) as f64);
                self.count += 1;
            }
        }
        put(self.regions.rects, base + 2 * d + 1, (t_parent + k) as f64);
    }

    /// Rank of the j-th divided dimension by w = min(g₊, g₋).
    fn rank_of(&self, j: usize, k: usize) -> usize {
        let w = |j: usize| at(self.regions.g_plus, j).min(at(self.regions.g_minus, j));
        let wj = w(j);
        (0..k)
            .filter(|&o| w(o) < wj || (w(o) == wj && o < j))
            .count()
    }
}

#[cfg(test)]
mod tests {
    use super::super::testing::*;
    use super::*;
    use std::vec;
    use std::vec::Vec;

    fn run(mut f: impl FnMut(&[f64]) -> f64, bx: TestBox<'_>, budget: usize) -> (f64, Vec<f64>) {
        let config = DirectConfig {
            max_evaluations: budget,
        };
        let len = config.required_len(bx.0.len());
        run_in_box(bx, len, |bounds, work, best| {
            maximise(&mut f, bounds, &config, work, best)
        })
    }

    #[test]
    fn finds_the_branin_minimum_within_jones_relative_1e_4_in_200_evaluations() {
        // Jones et al. (1993, Table 5) report 195 evaluations for this criterion.
        let (v, x) = run(|x| -branin(x), BRANIN_BOX, 200);
        assert!((-v - BRANIN_MIN) / BRANIN_MIN < 1e-4, "{v} at {x:?}");
        assert_eq!(-branin(&x), v);
    }

    #[test]
    fn finds_the_rosenbrock_minimum_within_1e_6_in_2000_evaluations() {
        let (v, x) = run(|x| -rosenbrock(x), ROSENBROCK_BOX, 2000);
        assert_rosenbrock_solved(v, &x);
    }

    #[test]
    fn finds_the_4d_sphere_minimum_within_1e_6_in_1000_evaluations() {
        let (v, x) = run(|x| -sphere4(x), SPHERE4_BOX, 1000);
        assert_sphere4_solved(v, &x);
    }

    /// Branin as a [`Function`] whose `values4` answers the four points
    /// itself (as a model's one pass would) and counts the batches.
    struct Batched {
        calls: Vec<Vec<f64>>,
        batches: usize,
    }

    impl Function for Batched {
        fn value(&mut self, x: &[f64]) -> f64 {
            self.calls.push(x.to_vec());
            -branin(x)
        }

        fn values4(&mut self, x: [&[f64]; 4]) -> [f64; 4] {
            self.batches += 1;
            self.calls.extend(x.iter().map(|p| p.to_vec()));
            x.map(|p| -branin(p))
        }
    }

    #[test]
    fn four_point_batches_take_the_steps_of_single_evaluations() {
        let (lower, upper) = ([-5.0, 0.0], [10.0, 15.0]);
        let config = DirectConfig {
            max_evaluations: 200,
        };
        let bounds = Bounds::new(&lower, &upper).unwrap();
        let mut singles = Vec::new();
        let mut one = |x: &[f64]| {
            singles.push(x.to_vec());
            -branin(x)
        };
        let (mut work, mut best) = (vec![0.0; config.required_len(2)], vec![0.0; 2]);
        let v = maximise(&mut one, bounds, &config, &mut work, &mut best).unwrap();
        let mut batched = Batched {
            calls: Vec::new(),
            batches: 0,
        };
        let (mut work4, mut best4) = (vec![0.0; config.required_len(2)], vec![0.0; 2]);
        let v4 = maximise(&mut batched, bounds, &config, &mut work4, &mut best4).unwrap();
        assert_eq!((v4.to_bits(), best4), (v.to_bits(), best));
        assert_eq!(batched.calls, singles);
        // A square's two sides are divided together: batches do occur.
        assert!(batched.batches > 0);
    }

    #[test]
    fn spends_the_budget_starting_at_the_centre_with_points_in_the_box() {
        let (lower, upper) = ([-5.0, 0.0, 1.0], [10.0, 15.0, 2.0]);
        for budget in [1, 2, 3, 6, 7, 50, 101, 400] {
            let g = |x: &[f64]| -branin(x) - (x[2] - 1.2) * (x[2] - 1.2);
            let mut calls = Vec::new();
            let (v, best) = run(
                in_box_recorded(g, (&lower, &upper), &mut calls),
                (&lower, &upper),
                budget,
            );
            // A division costs two evaluations, so an odd remainder of one is left.
            assert!(
                calls.len() == budget || calls.len() + 1 == budget,
                "{budget}: {}",
                calls.len()
            );
            assert_eq!(calls[0], vec![2.5, 7.5, 1.5]);
            assert_best_of(&calls, g, v, &best);
        }
    }

    #[test]
    fn repeated_runs_give_bit_identical_evaluation_sequences() {
        let trace = || {
            let mut points = Vec::new();
            let f = |x: &[f64]| {
                points.extend(x.iter().map(|v| v.to_bits()));
                -rosenbrock(x)
            };
            run(f, ROSENBROCK_BOX, 300);
            points
        };
        assert_eq!(trace(), trace());
    }

    #[test]
    fn non_finite_values_count_as_minus_infinity() {
        let (v, x) = run(nan_left_inf_strip, SQUARE, 400);
        assert!(v.is_finite() && v > -1e-4, "{v} at {x:?}");
        // All values non-finite: the whole (odd) budget is still spent, −∞ at the centre.
        let mut calls = 0;
        let (v, x) = run(
            |_| {
                calls += 1;
                f64::NAN
            },
            SQUARE,
            31,
        );
        assert_eq!((v, x, calls), (f64::NEG_INFINITY, vec![0.0, 0.0], 31));
    }

    /// Definition 4.3 of Jones et al. checked directly: with the best
    /// rectangle of each size class, j qualifies iff the interval of K > 0
    /// allowed by every other class is non-empty and its top end passes the
    /// ε test.
    fn brute_force_potentially_optimal(search: &Search) -> Vec<usize> {
        let class_best = &search.regions.class_best;
        let classes: Vec<(f64, f64, usize)> = (0..search.regions.capacity)
            .filter_map(|t| class_best.get(t).map(|r| (t, r)))
            .map(|(t, r)| (search.size(t), search.value(r), r))
            .filter(|c| c.1.is_finite())
            .collect();
        let g_min = classes.iter().map(|c| c.1).fold(f64::INFINITY, f64::min);
        let mut out = Vec::new();
        for &(dj, gj, r) in &classes {
            let (mut k_low, mut k_high) = (0.0f64, f64::INFINITY);
            for &(di, gi, _) in &classes {
                if di < dj {
                    k_low = k_low.max((gj - gi) / (dj - di));
                } else if di > dj {
                    k_high = k_high.min((gi - gj) / (di - dj));
                }
            }
            let eps_ok =
                k_high == f64::INFINITY || gj - k_high * dj <= g_min - EPSILON * g_min.abs();
            // Rounding of equal slopes: allow a relative 1e-12 overlap.
            if k_low <= k_high * (1.0 + 1e-12) + 1e-300 && k_high > 0.0 && eps_ok {
                out.push(r);
            }
        }
        out.sort();
        out
    }

    #[test]
    fn selection_matches_the_brute_force_definition_of_potentially_optimal() {
        let functions: [fn(&[f64]) -> f64; 3] = [
            |x| -branin(&[x[0] * 7.5 + 2.5, x[1] * 7.5 + 7.5]),
            |x| -rosenbrock(x),
            |x| -libm::sin(5.0 * x[0]) * libm::cos(3.0 * x[1]) - x[0] * x[1],
        ];
        let mut checked = 0;
        for f in functions {
            for budget in (5..300).step_by(17) {
                let config = DirectConfig {
                    max_evaluations: budget,
                };
                let mut work = vec![0.0; config.required_len(2)];
                let mut best = vec![0.0; 2];
                let (lower, upper) = ([-1.0, -1.0], [1.0, 1.0]);
                let regions = config.layout(2).carve(&mut work).unwrap();
                let mut search = Search::new(regions, Bounds::new(&lower, &upper).unwrap());
                let mut f = f;
                search.run(&mut f, &mut best).unwrap();
                let k = search.select();
                let hull = &search.regions.hull;
                let mut got: Vec<usize> = (0..k).map(|i| hull.get(i).unwrap()).collect();
                got.sort();
                assert_eq!(
                    got,
                    brute_force_potentially_optimal(&search),
                    "budget {budget}"
                );
                checked += got.len();
            }
        }
        assert!(checked > 50);
    }

    #[test]
    fn trisection_gives_the_side_of_the_best_samples_the_largest_children() {
        // f rises towards x₁ = 1, so the samples along side 1 are better:
        // its children are trisected once (class 1), those along side 0 and
        // the parent twice (class 2).
        let config = DirectConfig { max_evaluations: 5 };
        let mut work = vec![0.0; config.required_len(2)];
        let bounds = Bounds::new(&[0.0, 0.0], &[1.0, 1.0]).unwrap();
        let mut search = Search::new(config.layout(2).carve(&mut work).unwrap(), bounds);
        let mut f = |x: &[f64]| -(x[1] - 1.0) * (x[1] - 1.0);
        search.run(&mut f, &mut [0.0; 2]).unwrap();
        assert_eq!((search.count, search.evaluations), (5, 5));
        let third = 1.0 / 3.0;
        // (centre, side levels, class) in the order the records were made.
        let want = [
            ([0.5, 0.5], [1.0, 1.0], 2.0),
            ([0.5, 0.5 + third], [0.0, 1.0], 1.0),
            ([0.5, 0.5 - third], [0.0, 1.0], 1.0),
            ([0.5 + third, 0.5], [1.0, 1.0], 2.0),
            ([0.5 - third, 0.5], [1.0, 1.0], 2.0),
        ];
        for (r, (centre, levels, class)) in want.into_iter().enumerate() {
            let record = &search.regions.rects[r * 6..(r + 1) * 6];
            for (got, want) in record[..2].iter().zip(centre) {
                assert!((got - want).abs() < 1e-15, "rectangle {r}: {record:?}");
            }
            assert_eq!(
                (&record[2..4], record[5]),
                (&levels[..], class),
                "rectangle {r}"
            );
        }
    }

    #[test]
    fn a_box_that_bounds_refuses_never_reaches_f() {
        let config = DirectConfig::default();
        let sizes = (config.required_len(2), 2);
        assert_bad_boxes_refused(sizes, |b, f, work, best| {
            maximise(f, b, &config, work, best)
        });
    }

    #[test]
    fn invalid_input_is_rejected_without_calling_f_or_touching_buffers() {
        let ok = DirectConfig::default();
        let ok_len = ok.required_len(2);
        let none = DirectConfig { max_evaluations: 0 };
        let short = |found| Error::DimensionMismatch { expected: 2, found };
        let small = Error::BufferTooSmall {
            required: ok_len,
            provided: ok_len - 1,
        };
        // (config, work length, best length, error)
        let cases = [
            (ok, ok_len, 1, short(1)),
            (ok, ok_len, 3, short(3)),
            (none, ok_len, 2, Error::InvalidConfig("max_evaluations")),
            (ok, ok_len - 1, 2, small),
        ];
        let bounds = Bounds::new(&[0.0, 0.0], &[1.0, 1.0]).unwrap();
        for (i, (config, work_len, best_len, want)) in cases.into_iter().enumerate() {
            assert_refused(i, (work_len, best_len), want, |f, work, best| {
                maximise(f, bounds, &config, work, best)
            });
        }
    }

    #[test]
    fn required_len_counts_one_rectangle_per_evaluation() {
        let c = DirectConfig {
            max_evaluations: 100,
        };
        assert_eq!(c.required_len(3), 100 * (2 * 3 + 2) + 2 * 100 + 5 * 3);
    }
}
