//! The context set {s^c} of ACES (Metzen 2015, §III; docs/algorithm.md §5.1).
//!
//! The reference code takes the k-means centres of 25·N_s uniform draws.
//! Here: a randomly shifted Kronecker lattice, u_i = frac(δ + i·α) with
//! α_k = φ_d^{−k}, φ_d the real root of x^{d+1} = x + 1 (Roberts' R_d
//! sequence, 2018) and δ uniform in the unit cube (a Cranley–Patterson
//! rotation), mapped onto the context box. It costs O(N_s·d) instead of
//! O(25·N_s²·d) per k-means sweep, spreads as evenly (tested: its minimum
//! spacing and covering radius against those of uniform draws), and the
//! random shift still makes every point uniform on the box marginally.

use crate::Error;
use crate::random::Rng;
use crate::slices::strided_mut;

/// φ_d by Newton's method on x^{d+1} − x − 1 from x = 2 (monotone from above).
fn harmonious_number(d: usize) -> f64 {
    let mut x: f64 = 2.0;
    let p = d as f64 + 1.0;
    for _ in 0..64 {
        let f = libm::pow(x, p) - x - 1.0;
        let df = p * libm::pow(x, p - 1.0) - 1.0;
        x -= f / df;
    }
    x
}

/// Writes `n` points (row-major n × dim) spread over [lower, upper] into
/// `out`. Errors: bounds of the wrong length, non-finite or not increasing,
/// `out` too short.
pub fn space_filling(
    lower: &[f64],
    upper: &[f64],
    n: usize,
    rng: &mut Rng,
    out: &mut [f64],
) -> Result<(), Error> {
    let dim = lower.len();
    if upper.len() != dim {
        return Err(Error::DimensionMismatch {
            expected: dim,
            found: upper.len(),
        });
    }
    if lower.iter().chain(upper).any(|v| !v.is_finite()) {
        return Err(Error::NonFinite);
    }
    if lower.iter().zip(upper).any(|(l, u)| l >= u) {
        return Err(Error::OutOfBounds);
    }
    if out.len() < n * dim {
        return Err(Error::BufferTooSmall {
            required: n * dim,
            provided: out.len(),
        });
    }
    let phi = harmonious_number(dim);
    for (k, (&lo, &hi)) in lower.iter().zip(upper).enumerate() {
        let alpha = libm::pow(phi, -(k as f64 + 1.0));
        let shift = rng.uniform();
        // Entry k of each of the n rows (dim ≥ 1 here: k < dim).
        for (i, v) in strided_mut(out, k, dim).take(n).enumerate() {
            let u = shift + (i as f64 + 1.0) * alpha;
            *v = lo + (hi - lo) * (u - libm::floor(u));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::vec::Vec;

    fn min_spacing(p: &[f64], d: usize) -> f64 {
        let n = p.len() / d;
        let mut best = f64::INFINITY;
        for i in 0..n {
            for j in 0..i {
                let r: f64 = (0..d).map(|k| (p[i * d + k] - p[j * d + k]).powi(2)).sum();
                best = best.min(r.sqrt());
            }
        }
        best
    }

    /// Largest distance from a point of a fine grid to its nearest point.
    fn covering_radius(p: &[f64]) -> f64 {
        let g = 60;
        let mut worst: f64 = 0.0;
        for a in 0..=g {
            for b in 0..=g {
                let q = [a as f64 / g as f64, b as f64 / g as f64];
                let near = p
                    .chunks(2)
                    .map(|x| ((x[0] - q[0]).powi(2) + (x[1] - q[1]).powi(2)).sqrt())
                    .fold(f64::INFINITY, f64::min);
                worst = worst.max(near);
            }
        }
        worst
    }

    #[test]
    fn harmonious_numbers_solve_their_equation() {
        assert!((harmonious_number(1) - 1.618_033_988_749_895).abs() < 1e-14);
        let p2 = harmonious_number(2);
        assert!((p2 * p2 * p2 - p2 - 1.0).abs() < 1e-14);
    }

    #[test]
    fn the_set_spreads_better_than_uniform_draws() {
        let n = 100;
        for seed in 0..10 {
            let mut lattice = std::vec![0.0; 2 * n];
            space_filling(
                &[0.0, 0.0],
                &[1.0, 1.0],
                n,
                &mut Rng::new(seed, 1),
                &mut lattice,
            )
            .unwrap();
            let mut rng = Rng::new(seed, 2);
            let uniform: Vec<f64> = (0..2 * n).map(|_| rng.uniform()).collect();
            // Hexagonal packing: spacing 1.07/√n, covering radius 0.62/√n.
            // The lattice keeps spacing 0.78/√n (a torus lattice shifted);
            // its covering radius in the box is 1.1–1.5/√n (the corners);
            // uniform draws: spacing 0.02–0.14/√n, covering 1.3–2.4/√n.
            let root = (n as f64).sqrt();
            assert!(min_spacing(&lattice, 2) > 0.6 / root, "seed {seed}");
            assert!(covering_radius(&lattice) < 1.7 / root, "seed {seed}");
            assert!(min_spacing(&lattice, 2) > 2.0 * min_spacing(&uniform, 2));
            assert!(covering_radius(&lattice) < covering_radius(&uniform));
        }
    }

    #[test]
    fn points_lie_in_the_box_and_the_shift_makes_them_uniform() {
        let mut sum = [0.0, 0.0];
        let draws = 2000;
        for seed in 0..draws {
            let mut p = [0.0; 6];
            space_filling(&[1.0, -1.0], &[2.5, 1.0], 3, &mut Rng::new(seed, 0), &mut p).unwrap();
            for x in p.chunks(2) {
                assert!((1.0..=2.5).contains(&x[0]) && (-1.0..=1.0).contains(&x[1]));
            }
            sum[0] += p[0];
            sum[1] += p[1];
        }
        // Uniform means 1.75 and 0, standard errors 0.43/√draws and 0.58/√draws.
        let d = draws as f64;
        assert!((sum[0] / d - 1.75).abs() < 5.0 * 0.434 / d.sqrt());
        assert!((sum[1] / d).abs() < 5.0 * 0.578 / d.sqrt());
    }

    #[test]
    fn bad_bounds_and_short_buffers_are_rejected() {
        let mut out = [0.0; 4];
        let mut rng = Rng::new(0, 0);
        assert_eq!(
            space_filling(&[0.0], &[0.0], 2, &mut rng, &mut out),
            Err(Error::OutOfBounds)
        );
        assert_eq!(
            space_filling(&[0.0], &[f64::NAN], 2, &mut rng, &mut out),
            Err(Error::NonFinite)
        );
        assert!(matches!(
            space_filling(&[0.0, 0.0], &[1.0, 1.0], 3, &mut rng, &mut out),
            Err(Error::BufferTooSmall { .. })
        ));
    }
}
