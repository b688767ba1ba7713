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
use crate::Error;
use crate::bounds::Bounds;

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
        let n = self.max_evaluations;
        n.saturating_mul(dim.saturating_mul(2).saturating_add(4))
            .saturating_add(dim.saturating_mul(5))
    }
}

/// Jones et al.'s ε of the potentially-optimal test.
const EPSILON: f64 = 1e-4;
/// Smallest third of a side worth sampling in the unit cube.
const MIN_DELTA: f64 = 1e-15;
/// Marks an empty size class in the index lists.
const NONE: f64 = -1.0;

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
pub fn maximise<F: FnMut(&[f64]) -> f64>(
    mut f: F,
    bounds: Bounds<'_>,
    config: &DirectConfig,
    work: &mut [f64],
    best: &mut [f64],
) -> Result<f64, Error> {
    let (lower, upper) = (bounds.lower(), bounds.upper());
    let d = bounds.dim();
    if best.len() != d {
        return Err(Error::DimensionMismatch {
            expected: d,
            found: best.len(),
        });
    }
    if config.max_evaluations == 0 {
        return Err(Error::InvalidConfig("max_evaluations"));
    }
    let required = config.required_len(d);
    if work.len() < required {
        return Err(Error::BufferTooSmall {
            required,
            provided: work.len(),
        });
    }
    let provided = work.len();
    let mut search = Search::new(work, d, config.max_evaluations, lower, upper)
        .ok_or(Error::BufferTooSmall { required, provided })?;
    search.run(&mut f, best)
}

// Entries of the search's index lists and records, read and written
// without a panic path: every index is in range by construction, but the
// compiler cannot see it (an out-of-range read gives NaN, a write nothing).
fn at(a: &[f64], i: usize) -> f64 {
    a.get(i).copied().unwrap_or(f64::NAN)
}

fn put(a: &mut [f64], i: usize, v: f64) {
    if let Some(x) = a.get_mut(i) {
        *x = v;
    }
}

/// Rectangle record layout: centre (d), side levels (d), g, class t.
fn stride(d: usize) -> usize {
    2 * d + 2
}

struct Search<'a> {
    d: usize,
    capacity: usize,
    lower: &'a [f64],
    upper: &'a [f64],
    rects: &'a mut [f64],
    count: usize,
    /// Per size class t: index of its best rectangle, or NONE.
    class_best: &'a mut [f64],
    /// Hull stack of classes, then the selected rectangles.
    hull: &'a mut [f64],
    g_plus: &'a mut [f64],
    g_minus: &'a mut [f64],
    order: &'a mut [f64],
    unit: &'a mut [f64],
    point: &'a mut [f64],
    evaluations: usize,
    best_value: f64,
}

impl<'a> Search<'a> {
    fn new(
        work: &'a mut [f64],
        d: usize,
        capacity: usize,
        lower: &'a [f64],
        upper: &'a [f64],
    ) -> Option<Self> {
        let (rects, rest) = work.split_at_mut_checked(capacity.checked_mul(stride(d))?)?;
        let (class_best, rest) = rest.split_at_mut_checked(capacity)?;
        let (hull, rest) = rest.split_at_mut_checked(capacity)?;
        let (g_plus, rest) = rest.split_at_mut_checked(d)?;
        let (g_minus, rest) = rest.split_at_mut_checked(d)?;
        let (order, rest) = rest.split_at_mut_checked(d)?;
        let (unit, rest) = rest.split_at_mut_checked(d)?;
        let (point, _) = rest.split_at_mut_checked(d)?;
        Some(Self {
            d,
            capacity,
            lower,
            upper,
            rects,
            count: 0,
            class_best,
            hull,
            g_plus,
            g_minus,
            order,
            unit,
            point,
            evaluations: 0,
            best_value: f64::NEG_INFINITY,
        })
    }

    fn value(&self, r: usize) -> f64 {
        at(self.rects, r * stride(self.d) + 2 * self.d)
    }

    fn class(&self, r: usize) -> usize {
        at(self.rects, r * stride(self.d) + 2 * self.d + 1) as usize
    }

    /// Centre-to-vertex distance of size class t (module doc).
    fn size(&self, t: usize) -> f64 {
        // d ≥ 1 (validated).
        let (l, r) = (
            t.checked_div(self.d).unwrap_or(0),
            t.checked_rem(self.d).unwrap_or(0),
        );
        let long = libm::pow(1.0 / 9.0, l as f64);
        0.5 * libm::sqrt((self.d - r) as f64 * long + r as f64 * long / 9.0)
    }

    /// Evaluates f at `self.unit`, returns g = −f (+∞ for non-finite f) and
    /// tracks the best point.
    fn evaluate<F: FnMut(&[f64]) -> f64>(&mut self, f: &mut F, best: &mut [f64]) -> f64 {
        to_user(self.unit, self.lower, self.upper, self.point);
        let v = f(self.point);
        self.evaluations += 1;
        let v = if v.is_finite() { v } else { f64::NEG_INFINITY };
        if v > self.best_value || self.evaluations == 1 {
            self.best_value = v;
            for (b, p) in best.iter_mut().zip(&*self.point) {
                *b = *p;
            }
        }
        -v
    }

    fn run<F: FnMut(&[f64]) -> f64>(&mut self, f: &mut F, best: &mut [f64]) -> Result<f64, Error> {
        let d = self.d;
        self.unit.fill(0.5);
        let g = self.evaluate(f, best);
        // The first rectangle: centre ½, all levels 0, class 0.
        for (i, x) in self.rects.iter_mut().take(2 * d).enumerate() {
            *x = if i < d { 0.5 } else { 0.0 };
        }
        put(self.rects, 2 * d, g);
        put(self.rects, 2 * d + 1, 0.0);
        self.count = 1;
        // Bound: a pass that evaluates nothing stops (below), so at most
        // `capacity` passes.
        while self.evaluations < self.capacity {
            let selected = self.select();
            let before = self.evaluations;
            for i in 0..selected {
                let r = at(self.hull, i) as usize;
                if self.evaluations + 2 > self.capacity {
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

    /// Writes the potentially optimal rectangles to `hull[..k]`, best value
    /// first, and returns k (at least 1).
    fn select(&mut self) -> usize {
        self.class_best.fill(NONE);
        let mut largest = usize::MAX;
        for r in 0..self.count {
            let t = self.class(r);
            let Some(slot) = self.class_best.get(t) else {
                continue;
            };
            if *slot == NONE || self.value(r) < self.value(*slot as usize) {
                put(self.class_best, t, r as f64);
            }
            largest = largest.min(t);
        }
        // The hull starts at the class holding g_min (the largest such).
        let mut start = None;
        let mut g_min = f64::INFINITY;
        for (t, &c) in self.class_best.iter().enumerate() {
            if c == NONE {
                continue;
            }
            let g = self.value(c as usize);
            if g < g_min {
                g_min = g;
                start = Some(t);
            }
        }
        // Rectangle 0's lineage always holds a class below the capacity.
        let largest_best = self.class_best.get(largest).copied().unwrap_or(0.0);
        let Some(start) = start else {
            // Every value non-finite: divide the largest rectangle.
            put(self.hull, 0, largest_best);
            return 1;
        };
        // Lower hull from (d_start, g_min) towards larger d (smaller t),
        // finite classes only; collinear points are kept (they satisfy the
        // definition with equality).
        let mut top = 0;
        for t in (0..=start).rev() {
            let c = at(self.class_best, t);
            if c == NONE || !self.value(c as usize).is_finite() {
                continue;
            }
            let (x, y) = (self.size(t), self.value(c as usize));
            // Bound: each step pops a hull point; at most one is pushed per class.
            while top >= 2 {
                let (ta, tb) = (
                    at(self.hull, top - 2) as usize,
                    at(self.hull, top - 1) as usize,
                );
                let (xa, ya) = (self.size(ta), self.point_value(ta));
                let (xb, yb) = (self.size(tb), self.point_value(tb));
                let cross = (xb - xa) * (y - ya) - (yb - ya) * (x - xa);
                if cross < 0.0 {
                    top -= 1;
                } else {
                    break;
                }
            }
            put(self.hull, top, t as f64);
            top += 1;
        }
        // ε test with the largest K each hull point allows (the slope of its
        // edge to the next larger class; unbounded for the last).
        let threshold = g_min - EPSILON * g_min.abs();
        let mut kept = 0;
        for i in 0..top {
            let t = at(self.hull, i) as usize;
            let (x, y) = (self.size(t), self.point_value(t));
            let passes = if i + 1 < top {
                let tn = at(self.hull, i + 1) as usize;
                let k = (self.point_value(tn) - y) / (self.size(tn) - x);
                y - k * x <= threshold
            } else {
                true
            };
            if passes {
                put(self.hull, kept, at(self.class_best, t));
                kept += 1;
            }
        }
        if !self.value(largest_best as usize).is_finite() {
            put(self.hull, kept, largest_best);
            kept += 1;
        }
        kept
    }

    /// g of the best rectangle of class t.
    fn point_value(&self, t: usize) -> f64 {
        self.value(at(self.class_best, t) as usize)
    }

    /// Procedure DIVIDE on rectangle r (module doc).
    fn divide<F: FnMut(&[f64]) -> f64>(&mut self, r: usize, f: &mut F, best: &mut [f64]) {
        let d = self.d;
        let s = stride(d);
        let base = r * s;
        let levels = || self.rects.iter().skip(base + d).take(d);
        let level = levels().fold(f64::INFINITY, |m, &v| m.min(v));
        let delta = libm::pow(1.0 / 3.0, level + 1.0);
        if delta < MIN_DELTA {
            return;
        }
        let affordable = self.capacity.saturating_sub(self.evaluations) / 2;
        // order[..k] = the longest sides to divide, by index.
        let mut k = 0;
        for (i, &v) in levels().enumerate() {
            if k < affordable && v == level {
                put(self.order, k, i as f64);
                k += 1;
            }
        }
        for j in 0..k {
            let i = at(self.order, j) as usize;
            for (u, &x) in self.unit.iter_mut().zip(self.rects.iter().skip(base)) {
                *u = x;
            }
            let c = at(self.unit, i);
            put(self.unit, i, c + delta);
            let g = self.evaluate(f, best);
            put(self.g_plus, j, g);
            put(self.unit, i, c - delta);
            let g = self.evaluate(f, best);
            put(self.g_minus, j, g);
        }
        // Trisect in order of increasing w = min(g₊, g₋), ties by index:
        // the children of the rank-th side carry the divisions of ranks ≤ it.
        let t_parent = self.class(r);
        for rank in 0..k {
            let Some(j) = (0..k).find(|&j| self.rank_of(j, k) == rank) else {
                continue;
            };
            let i = at(self.order, j) as usize;
            // The parent's side along i shrinks now; its children copy it.
            put(self.rects, base + d + i, at(self.rects, base + d + i) + 1.0);
            for (sign, g) in [(1.0, at(self.g_plus, j)), (-1.0, at(self.g_minus, j))] {
                let child = self.count * s;
                // In range: the evaluations, which bound the records, were
                // counted against the capacity; the parent's record lies
                // before the child's (r < count).
                let Some((head, tail)) = self.rects.split_at_mut_checked(child) else {
                    return;
                };
                let (Some(parent), Some(copy)) = (head.get(base..base + s), tail.get_mut(..s))
                else {
                    return;
                };
                for (c, p) in copy.iter_mut().zip(parent) {
                    *c = *p;
                }
                put(
                    self.rects,
                    child + i,
                    at(self.rects, child + i) + sign * delta,
                );
                put(self.rects, child + 2 * d, g);
                put(self.rects, child + 2 * d + 1, (t_parent + rank + 1) as f64);
                self.count += 1;
            }
        }
        put(self.rects, base + 2 * d + 1, (t_parent + k) as f64);
    }

    /// Rank of the j-th divided dimension by w = min(g₊, g₋).
    fn rank_of(&self, j: usize, k: usize) -> usize {
        let w = |j: usize| at(self.g_plus, j).min(at(self.g_minus, j));
        let wj = w(j);
        (0..k)
            .filter(|&o| w(o) < wj || (w(o) == wj && o < j))
            .count()
    }
}

#[cfg(test)]
mod tests {
    use super::super::cmaes::test_functions::{
        BRANIN_MIN, SPHERE4_CENTRE, branin, rosenbrock, sphere4,
    };
    use super::*;
    use std::vec;
    use std::vec::Vec;

    fn run(
        f: impl FnMut(&[f64]) -> f64,
        lower: &[f64],
        upper: &[f64],
        budget: usize,
    ) -> (f64, Vec<f64>) {
        let config = DirectConfig {
            max_evaluations: budget,
        };
        let mut work = vec![0.0; config.required_len(lower.len())];
        let mut best = vec![0.0; lower.len()];
        let bounds = Bounds::new(lower, upper).unwrap();
        let v = maximise(f, bounds, &config, &mut work, &mut best).unwrap();
        (v, best)
    }

    #[test]
    fn finds_the_branin_minimum_within_jones_relative_1e_4_in_200_evaluations() {
        // Jones et al. (1993, Table 5) report 195 evaluations for this criterion.
        let (v, x) = run(|x| -branin(x), &[-5.0, 0.0], &[10.0, 15.0], 200);
        assert!((-v - BRANIN_MIN) / BRANIN_MIN < 1e-4, "{v} at {x:?}");
        assert_eq!(-branin(&x), v);
    }

    #[test]
    fn finds_the_rosenbrock_minimum_within_1e_6_in_2000_evaluations() {
        let (v, x) = run(|x| -rosenbrock(x), &[-2.0, -2.0], &[2.0, 2.0], 2000);
        assert!(-v < 1e-6, "{v} at {x:?}");
        assert!(
            (x[0] - 1.0).abs() < 1e-2 && (x[1] - 1.0).abs() < 2e-2,
            "{x:?}"
        );
    }

    #[test]
    fn finds_the_4d_sphere_minimum_within_1e_6_in_1000_evaluations() {
        let (v, x) = run(|x| -sphere4(x), &[-1.0; 4], &[1.0; 4], 1000);
        assert!(-v < 1e-6, "{v} at {x:?}");
        for (xi, ci) in x.iter().zip(SPHERE4_CENTRE) {
            assert!((xi - ci).abs() < 1e-3);
        }
    }

    #[test]
    fn spends_the_budget_starting_at_the_centre_with_points_in_the_box() {
        let (lower, upper) = ([-5.0, 0.0, 1.0], [10.0, 15.0, 2.0]);
        for budget in [1, 2, 3, 6, 7, 50, 101, 400] {
            let mut calls = Vec::new();
            let f = |x: &[f64]| {
                assert!(
                    x.iter()
                        .zip(&lower)
                        .zip(&upper)
                        .all(|((v, l), u)| l <= v && v <= u)
                );
                calls.push(x.to_vec());
                -branin(x) - (x[2] - 1.2) * (x[2] - 1.2)
            };
            let (v, best) = run(f, &lower, &upper, budget);
            // A division costs two evaluations, so an odd remainder of one is left.
            assert!(
                calls.len() == budget || calls.len() + 1 == budget,
                "{budget}: {}",
                calls.len()
            );
            assert_eq!(calls[0], vec![2.5, 7.5, 1.5]);
            let top = calls
                .iter()
                .map(|x| -branin(x) - (x[2] - 1.2) * (x[2] - 1.2))
                .fold(f64::NEG_INFINITY, f64::max);
            assert_eq!(v, top);
            assert!(calls.contains(&best));
        }
    }

    #[test]
    fn repeated_runs_give_bit_identical_evaluation_sequences() {
        let mut first = Vec::new();
        let mut second = Vec::new();
        run(
            |x| {
                first.extend(x.iter().map(|v| v.to_bits()));
                -rosenbrock(x)
            },
            &[-2.0, -2.0],
            &[2.0, 2.0],
            300,
        );
        run(
            |x| {
                second.extend(x.iter().map(|v| v.to_bits()));
                -rosenbrock(x)
            },
            &[-2.0, -2.0],
            &[2.0, 2.0],
            300,
        );
        assert_eq!(first, second);
    }

    #[test]
    fn non_finite_values_count_as_minus_infinity() {
        let f = |x: &[f64]| {
            if x[0] < 0.0 {
                f64::NAN
            } else if x[1] > 0.9 {
                f64::INFINITY
            } else {
                -(x[0] - 0.5) * (x[0] - 0.5) - (x[1] - 0.2) * (x[1] - 0.2)
            }
        };
        let (v, x) = run(f, &[-1.0, -1.0], &[1.0, 1.0], 400);
        assert!(v.is_finite() && v > -1e-4, "{v} at {x:?}");
        // All values non-finite: the whole (odd) budget is still spent, −∞ at the centre.
        let mut calls = 0;
        let (v, x) = run(
            |_| {
                calls += 1;
                f64::NAN
            },
            &[-1.0, -1.0],
            &[1.0, 1.0],
            31,
        );
        assert_eq!((v, x, calls), (f64::NEG_INFINITY, vec![0.0, 0.0], 31));
    }

    /// Definition 4.3 of Jones et al. checked directly: with the best
    /// rectangle of each size class, j qualifies iff the interval of K > 0
    /// allowed by every other class is non-empty and its top end passes the
    /// ε test.
    fn brute_force_potentially_optimal(search: &Search) -> Vec<usize> {
        let classes: Vec<(f64, f64, usize)> = (0..search.capacity)
            .filter(|&t| search.class_best[t] != NONE)
            .map(|t| {
                let r = search.class_best[t] as usize;
                (search.size(t), search.value(r), r)
            })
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
                let mut search = Search::new(&mut work, 2, budget, &lower, &upper).unwrap();
                let mut f = f;
                search.run(&mut f, &mut best).unwrap();
                let k = search.select();
                let mut got: Vec<usize> = search.hull[..k].iter().map(|&r| r as usize).collect();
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
    fn invalid_input_is_rejected_without_calling_f_or_touching_buffers() {
        let config = DirectConfig::default();
        let ok_len = config.required_len(2);
        // (lower, upper, config, work length, best length, error)
        type Case = (Vec<f64>, Vec<f64>, DirectConfig, usize, usize, Error);
        let cases: Vec<Case> = vec![
            (
                vec![],
                vec![],
                config,
                ok_len,
                0,
                Error::InvalidConfig("dimension"),
            ),
            (
                vec![0.0, 0.0],
                vec![1.0],
                config,
                ok_len,
                2,
                Error::DimensionMismatch {
                    expected: 2,
                    found: 1,
                },
            ),
            (
                vec![0.0, 0.0],
                vec![1.0, 1.0],
                config,
                ok_len,
                1,
                Error::DimensionMismatch {
                    expected: 2,
                    found: 1,
                },
            ),
            (
                vec![f64::NEG_INFINITY, 0.0],
                vec![1.0, 1.0],
                config,
                ok_len,
                2,
                Error::NonFinite,
            ),
            (
                vec![0.0, 0.0],
                vec![1.0, f64::NAN],
                config,
                ok_len,
                2,
                Error::NonFinite,
            ),
            (
                vec![0.0, 2.0],
                vec![1.0, 1.0],
                config,
                ok_len,
                2,
                Error::InvalidConfig("bounds"),
            ),
            (
                vec![0.0, 1.0],
                vec![1.0, 1.0],
                config,
                ok_len,
                2,
                Error::InvalidConfig("bounds"),
            ),
            (
                vec![0.0, 0.0],
                vec![1.0, 1.0],
                DirectConfig { max_evaluations: 0 },
                ok_len,
                2,
                Error::InvalidConfig("max_evaluations"),
            ),
            (
                vec![0.0, 0.0],
                vec![1.0, 1.0],
                config,
                ok_len - 1,
                2,
                Error::BufferTooSmall {
                    required: ok_len,
                    provided: ok_len - 1,
                },
            ),
        ];
        for (i, (lower, upper, config, work_len, best_len, want)) in cases.into_iter().enumerate() {
            let mut calls = 0;
            let mut work = vec![7.0; work_len];
            let mut best = vec![3.0; best_len];
            // A bad box is refused when the box is made, the rest by maximise.
            let got = Bounds::new(&lower, &upper).and_then(|bounds| {
                maximise(
                    |_| {
                        calls += 1;
                        0.0
                    },
                    bounds,
                    &config,
                    &mut work,
                    &mut best,
                )
            });
            assert_eq!(got, Err(want), "case {i}");
            assert_eq!(calls, 0, "case {i}");
            assert!(
                work.iter().all(|&v| v == 7.0) && best.iter().all(|&v| v == 3.0),
                "case {i}"
            );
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
