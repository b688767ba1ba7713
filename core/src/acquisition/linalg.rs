//! Small dense kernels on row-major slices, shared by the acquisitions.
//! Callers pass slices of the stated sizes (checked by their own
//! configuration), so the index arithmetic here stays in bounds.

use crate::Error;
use crate::linalg::JitterLadder;
use crate::slices::{strided, strided_mut};

pub(crate) use crate::linalg::dot;

/// Err(BufferTooSmall) of a slice of `provided` elements where `required`
/// are needed.
pub(crate) fn too_small(required: usize, provided: usize) -> Error {
    Error::BufferTooSmall { required, provided }
}

/// In-place Cholesky factorisation A = L Lᵀ of the n × n matrix in `a`
/// (lower triangle read, L written there, upper triangle zeroed).
/// Err(NotPositiveDefinite) if a pivot is not positive and finite; `a` is
/// then partly overwritten (callers keep the original). Err(BufferTooSmall)
/// if `a` holds fewer than n² entries.
pub(crate) fn cholesky(a: &mut [f64], n: usize) -> Result<(), Error> {
    let nn = n.saturating_mul(n);
    let provided = a.len();
    let Some(a) = a.get_mut(..nn) else {
        return Err(too_small(nn, provided));
    };
    for i in 0..n {
        // Rows 0..i (done, L) and row i: its first i entries (off), then
        // the diagonal and the entries above it.
        let Some((done, rest)) = a.split_at_mut_checked(i * n) else {
            return Err(too_small(nn, provided));
        };
        let Some((off, tail)) = rest.get_mut(..n).and_then(|r| r.split_at_mut_checked(i)) else {
            return Err(too_small(nn, provided));
        };
        for (j, lj) in done.chunks_exact(n.max(1)).enumerate() {
            let (Some((prev, cur)), Some((lj_head, lj_rest))) =
                (off.split_at_mut_checked(j), lj.split_at_checked(j))
            else {
                return Err(too_small(nn, provided));
            };
            let (Some(aij), Some(&ljj)) = (cur.first_mut(), lj_rest.first()) else {
                return Err(too_small(nn, provided));
            };
            *aij = (*aij - dot(prev, lj_head)) / ljj;
        }
        let Some((aii, upper)) = tail.split_first_mut() else {
            return Err(too_small(nn, provided));
        };
        let s = *aii - dot(off, off);
        if !(s > 0.0 && s.is_finite()) {
            return Err(Error::NotPositiveDefinite);
        }
        *aii = libm::sqrt(s);
        for v in upper {
            *v = 0.0;
        }
    }
    Ok(())
}

/// Factorises the symmetric matrix `a` (n × n) into `l`, adding to the
/// diagonal a jitter relative to its mean diagonal d̄ along the crate's one
/// ladder ([`JitterLadder::relative`]): 1e-10 d̄, ×100 per rung, up to
/// 1e-2 d̄, so at most five factorisations (Rasmussen & Williams 2006,
/// §A.4); the ceiling is 1.5e-2 d̄ so that rounding in 1e-10 · 100⁴ d̄ cannot
/// drop the fifth rung. For a d̄ so small that 1e-10 d̄ underflows the one
/// rung is 1e-300.
/// Returns the jitter used; `a` is left unchanged. Err(BufferTooSmall) if
/// `a` or `l` holds fewer than n² entries.
pub(crate) fn cholesky_with_jitter(a: &[f64], l: &mut [f64], n: usize) -> Result<f64, Error> {
    let nn = n.saturating_mul(n);
    let provided = a.len().min(l.len());
    let (Some(a), Some(l)) = (a.get(..nn), l.get_mut(..nn)) else {
        return Err(too_small(nn, provided));
    };
    // The diagonal: every (n + 1)-th entry from the first.
    let step = n.saturating_add(1).max(1);
    let mean_diag = strided(a, 0, step).take(n).sum::<f64>() / n.max(1) as f64;
    if !(mean_diag > 0.0 && mean_diag.is_finite()) {
        return Err(Error::NotPositiveDefinite);
    }
    let ladder = JitterLadder::relative(mean_diag, 1e-10, 1.5e-2, 100.0, 5);
    let ((), jitter) = ladder.climb(|jitter| {
        for (li, ai) in l.iter_mut().zip(a) {
            *li = *ai;
        }
        for v in strided_mut(l, 0, step).take(n) {
            *v += jitter;
        }
        cholesky(l, n)
    })?;
    Ok(jitter)
}

/// Solves L x = b in place for the lower-triangular n × n `l`.
/// Err(BufferTooSmall) if `l` holds fewer than n² or `b` fewer than n
/// entries.
pub(crate) fn forward_solve(l: &[f64], n: usize, b: &mut [f64]) -> Result<(), Error> {
    let nn = n.saturating_mul(n);
    if l.len() < nn || b.len() < n {
        return Err(too_small(nn, l.len().min(b.len())));
    }
    for (i, li) in l.chunks_exact(n.max(1)).take(n).enumerate() {
        let (Some((done, rest)), Some((lii, li_head))) = (
            b.split_at_mut_checked(i),
            li.get(..=i).and_then(|r| r.split_last()),
        ) else {
            return Err(too_small(nn, l.len().min(b.len())));
        };
        let Some(bi) = rest.first_mut() else {
            return Err(too_small(nn, l.len().min(b.len())));
        };
        *bi = (*bi - dot(li_head, done)) / lii;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::vec::Vec;

    #[test]
    fn dot_matches_the_naive_sum_for_every_length() {
        for n in 0..13 {
            let a: Vec<f64> = (0..n).map(|i| 0.5 + i as f64).collect();
            let b: Vec<f64> = (0..n).map(|i| 1.0 - 0.25 * i as f64).collect();
            let naive: f64 = a.iter().zip(&b).map(|(x, y)| x * y).sum();
            assert!((dot(&a, &b) - naive).abs() < 1e-12 * (1.0 + naive.abs()));
        }
    }

    #[test]
    fn cholesky_reproduces_the_matrix_and_solves() {
        let n = 5;
        // A = B Bᵀ + I is positive definite.
        let b: Vec<f64> = (0..n * n)
            .map(|i| ((i * 7 % 11) as f64 - 5.0) / 3.0)
            .collect();
        let mut a = std::vec![0.0; n * n];
        for i in 0..n {
            for j in 0..n {
                a[i * n + j] = (0..n).map(|k| b[i * n + k] * b[j * n + k]).sum::<f64>()
                    + if i == j { 1.0 } else { 0.0 };
            }
        }
        let mut l = a.clone();
        cholesky(&mut l, n).unwrap();
        for i in 0..n {
            for j in 0..n {
                let llt: f64 = (0..n).map(|k| l[i * n + k] * l[j * n + k]).sum();
                assert!((llt - a[i * n + j]).abs() < 1e-12, "({i},{j})");
            }
        }
        let rhs: Vec<f64> = (0..n).map(|i| i as f64 - 2.0).collect();
        let mut x = rhs.clone();
        forward_solve(&l, n, &mut x).unwrap();
        for i in 0..n {
            let lx: f64 = (0..n).map(|k| l[i * n + k] * x[k]).sum();
            assert!((lx - rhs[i]).abs() < 1e-12);
        }
    }

    #[test]
    fn jitter_rescues_a_singular_matrix_and_leaves_the_input() {
        // Two identical rows: singular, positive semi-definite.
        let a = [1.0, 1.0, 1.0, 1.0];
        let mut l = [0.0; 4];
        let jitter = cholesky_with_jitter(&a, &mut l, 2).unwrap();
        assert!(jitter > 0.0 && jitter <= 1e-2);
        assert_eq!(a, [1.0, 1.0, 1.0, 1.0]);
        assert!(cholesky_with_jitter(&[-1.0], &mut l, 1).is_err());
    }

    #[test]
    fn a_matrix_of_subnormal_variances_is_factorised_at_the_floor_not_looped_on() {
        // The covariance of a GP with σ² = 4.9e-324: 1e-10 × mean diagonal
        // underflows to 0 (the ladder used to multiply 0 by 100 forever).
        let a = [4.9e-324, 4.9e-324, 4.9e-324, 4.9e-324];
        let mut l = [0.0; 4];
        let jitter = cholesky_with_jitter(&a, &mut l, 2).unwrap();
        assert_eq!(jitter, crate::linalg::JITTER_FLOOR);
        assert!(l.iter().all(|v| v.is_finite()) && l[0] > 0.0 && l[3] > 0.0);
    }
}
