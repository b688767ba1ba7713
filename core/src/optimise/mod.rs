//! Optimisers over a box, for the inner problems of the acquisitions, the
//! policy and the GP's hyperparameter fit. None knows about the model.

pub use crate::bounds::Bounds;

pub mod cmaes;
pub mod direct;
pub mod lbfgs;

use crate::Error;

/// A function an inner search maximises. A search that has four points to
/// evaluate together asks [`Function::values4`], which a model can answer
/// in one pass over its factor (GP-UCB, the posterior mean); each of its
/// values must be the bits of [`Function::value`] at that point, so the
/// search takes the same steps either way. Every closure
/// `FnMut(&[f64]) -> f64` is one, answering four calls.
pub trait Function {
    /// f(x).
    fn value(&mut self, x: &[f64]) -> f64;
    /// [f(x_0), …, f(x_3)], bit for bit four calls of `value` in order.
    fn values4(&mut self, x: [&[f64]; 4]) -> [f64; 4] {
        let [a, b, c, d] = x;
        [self.value(a), self.value(b), self.value(c), self.value(d)]
    }
}

impl<F: FnMut(&[f64]) -> f64 + ?Sized> Function for F {
    fn value(&mut self, x: &[f64]) -> f64 {
        self(x)
    }
}

/// Ok if each `(length, expected)` pair agrees, else the first mismatch:
/// the optimisers' and the policy's check of their slices.
pub(crate) fn expect_lengths<const N: usize>(pairs: [(usize, usize); N]) -> Result<(), Error> {
    match pairs.into_iter().find(|(len, expected)| len != expected) {
        Some((found, expected)) => Err(Error::DimensionMismatch { expected, found }),
        None => Ok(()),
    }
}

/// The optimisers' shared test checks: of refused input (the same bad
/// boxes, and the same promise that a refused call neither calls f nor
/// writes to its buffers) and of a run's evaluations.
#[cfg(test)]
pub(crate) mod testing {
    use crate::Error;
    use core::f64::consts::PI;
    use std::vec;
    use std::vec::Vec;

    /// Boxes that [`crate::bounds::Bounds::new`] refuses, with the error:
    /// every optimiser takes its box as a `Bounds`, so none sees them.
    pub fn bad_boxes() -> [(&'static [f64], &'static [f64], Error); 8] {
        let short = Error::DimensionMismatch {
            expected: 2,
            found: 1,
        };
        [
            (&[], &[], Error::InvalidConfig("dimension")),
            (&[0.0, 0.0], &[1.0], short),
            (&[f64::NEG_INFINITY, 0.0], &[1.0, 1.0], Error::NonFinite),
            (&[0.0, f64::NAN], &[1.0, 1.0], Error::NonFinite),
            (&[0.0, 0.0], &[1.0, f64::INFINITY], Error::NonFinite),
            (&[0.0, 2.0], &[1.0, 1.0], Error::InvalidConfig("bounds")),
            (&[0.0, 1.0], &[1.0, 0.0], Error::InvalidConfig("bounds")),
            (&[0.0, 1.0], &[1.0, 1.0], Error::InvalidConfig("bounds")),
        ]
    }

    /// Runs `call` with an f that counts its calls, a `work` of `work_len`
    /// sevens and a `best` of `best_len` threes, and asserts that it
    /// returns `want` without calling f or writing to either buffer.
    pub fn assert_refused(
        case: usize,
        (work_len, best_len): (usize, usize),
        want: Error,
        call: impl FnOnce(&mut dyn FnMut(&[f64]) -> f64, &mut [f64], &mut [f64]) -> Result<f64, Error>,
    ) {
        let mut calls = 0;
        let mut work = vec![7.0; work_len];
        let mut best = vec![3.0; best_len];
        let mut f = |_: &[f64]| {
            calls += 1;
            0.0
        };
        assert_eq!(call(&mut f, &mut work, &mut best), Err(want), "case {case}");
        assert_eq!(calls, 0, "case {case}");
        assert!(work.iter().all(|&v| v == 7.0), "case {case}: work written");
        assert!(best.iter().all(|&v| v == 3.0), "case {case}: best written");
    }

    /// Asserts of each of [`bad_boxes`] that `Bounds::new` refuses it
    /// before `search` (which gets the box) sees it, as [`assert_refused`].
    pub fn assert_bad_boxes_refused(
        sizes: (usize, usize),
        mut search: impl FnMut(
            crate::bounds::Bounds<'_>,
            &mut dyn FnMut(&[f64]) -> f64,
            &mut [f64],
            &mut [f64],
        ) -> Result<f64, Error>,
    ) {
        for (i, (lower, upper, want)) in bad_boxes().into_iter().enumerate() {
            assert_refused(i, sizes, want, |f, work, best| {
                crate::bounds::Bounds::new(lower, upper).and_then(|b| search(b, f, work, best))
            });
        }
    }

    /// A box (lower, upper), as the tests write it.
    pub type TestBox<'a> = (&'a [f64], &'a [f64]);

    /// Runs `search` on the box [lower, upper] with a workspace of
    /// `work_len` zeros and a best point of the box's dimension, and returns
    /// the value it found and that point: the optimisers' tests' one run.
    pub fn run_in_box(
        (lower, upper): TestBox<'_>,
        work_len: usize,
        search: impl FnOnce(crate::bounds::Bounds<'_>, &mut [f64], &mut [f64]) -> Result<f64, Error>,
    ) -> (f64, Vec<f64>) {
        let mut work = vec![0.0; work_len];
        let mut best = vec![0.0; lower.len()];
        let bounds = crate::bounds::Bounds::new(lower, upper).unwrap();
        let v = search(bounds, &mut work, &mut best).unwrap();
        (v, best)
    }

    /// `f`, recording every point it is called at in `calls` and asserting
    /// that the point lies in [lower, upper].
    pub fn in_box_recorded<'a>(
        f: impl Fn(&[f64]) -> f64 + 'a,
        (lower, upper): TestBox<'a>,
        calls: &'a mut Vec<Vec<f64>>,
    ) -> impl FnMut(&[f64]) -> f64 + 'a {
        move |x| {
            let mut inside = x.iter().zip(lower).zip(upper);
            assert!(inside.all(|((v, l), u)| l <= v && v <= u), "{x:?}");
            calls.push(x.to_vec());
            f(x)
        }
    }

    /// Asserts that `value` is the largest f over `calls` and that `best`
    /// is one of them.
    pub fn assert_best_of(calls: &[Vec<f64>], f: impl Fn(&[f64]) -> f64, value: f64, best: &[f64]) {
        let top = calls.iter().map(|x| f(x)).fold(f64::NEG_INFINITY, f64::max);
        assert_eq!(value, top);
        assert!(calls.iter().any(|x| x == best), "{best:?} not evaluated");
    }

    /// Asserts that (v, x), a maximum found of −rosenbrock, is its minimum
    /// (1, 1) to 1e-6 in value and (1e-2, 2e-2) in x.
    pub fn assert_rosenbrock_solved(v: f64, x: &[f64]) {
        assert!(-v < 1e-6, "{v} at {x:?}");
        let near = |i: usize, tol: f64| x.get(i).is_some_and(|xi| (xi - 1.0).abs() < tol);
        assert!(near(0, 1e-2) && near(1, 2e-2), "{x:?}");
    }

    /// Asserts that (v, x), a maximum found of −sphere4, is its minimum
    /// to 1e-6 in value and 1e-3 in x.
    pub fn assert_sphere4_solved(v: f64, x: &[f64]) {
        assert!(-v < 1e-6, "{v} at {x:?}");
        assert!(
            x.iter()
                .zip(SPHERE4_CENTRE)
                .all(|(xi, ci)| (xi - ci).abs() < 1e-3),
            "{x:?}"
        );
    }

    // Test problems shared by CMA-ES's and DIRECT's tests, written as
    // minimisation.

    /// NaN on the left half x₀ < 0, +inf on the strip x₁ > 0.9, a bowl at
    /// (0.5, 0.2) elsewhere (written as maximisation): neither non-finite
    /// value may win.
    pub fn nan_left_inf_strip(x: &[f64]) -> f64 {
        if x[0] < 0.0 {
            f64::NAN
        } else if x[1] > 0.9 {
            f64::INFINITY
        } else {
            -(x[0] - 0.5) * (x[0] - 0.5) - (x[1] - 0.2) * (x[1] - 0.2)
        }
    }

    /// Branin–Hoo on [−5, 10] × [0, 15] (Dixon & Szegő 1978): three global
    /// minima (−π, 12.275), (π, 2.275), (3π, 2.475), value 5 / (4π).
    pub fn branin(x: &[f64]) -> f64 {
        let b = 5.1 / (4.0 * PI * PI);
        let c = 5.0 / PI;
        let t = 1.0 / (8.0 * PI);
        let q = x[1] - b * x[0] * x[0] + c * x[0] - 6.0;
        q * q + 10.0 * (1.0 - t) * libm::cos(x[0]) + 10.0
    }
    pub const BRANIN_MIN: f64 = 5.0 / (4.0 * PI);
    pub const BRANIN_BOX: TestBox<'static> = (&[-5.0, 0.0], &[10.0, 15.0]);

    /// Rosenbrock's valley, minimum 0 at (1, 1), searched on [−2, 2]².
    pub fn rosenbrock(x: &[f64]) -> f64 {
        (1.0 - x[0]) * (1.0 - x[0]) + 100.0 * (x[1] - x[0] * x[0]) * (x[1] - x[0] * x[0])
    }
    pub const ROSENBROCK_BOX: TestBox<'static> = (&[-2.0, -2.0], &[2.0, 2.0]);

    /// A 4-D sphere off the centre of [−1, 1]⁴, minimum 0.
    pub fn sphere4(x: &[f64]) -> f64 {
        x.iter()
            .zip(SPHERE4_CENTRE)
            .map(|(v, c)| (v - c) * (v - c))
            .sum()
    }
    pub const SPHERE4_CENTRE: [f64; 4] = [0.3, -0.55, 0.7, -0.1];
    pub const SPHERE4_BOX: TestBox<'static> = (&[-1.0; 4], &[1.0; 4]);
    /// [−1, 1]², the box of [`nan_left_inf_strip`] and of smaller checks.
    pub const SQUARE: TestBox<'static> = (&[-1.0, -1.0], &[1.0, 1.0]);
}
