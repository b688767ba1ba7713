//! Optimisers over a box, for the inner problems of the acquisitions, the
//! policy and the GP's hyperparameter fit. None knows about the model.

pub mod cmaes;
pub mod direct;
pub mod lbfgs;

/// The rows of length `d` ≥ 1 of a row-major matrix (endless for d = 0),
/// for the optimisers and the policy fit: `chunks_exact` without its panic
/// paths (its length in a `zip`, a division by `d`, stays out of line at
/// opt-level z).
pub(crate) fn rows(m: &[f64], d: usize) -> impl Iterator<Item = &[f64]> {
    let mut rest = m;
    core::iter::from_fn(move || {
        let (row, tail) = rest.split_at_checked(d)?;
        rest = tail;
        Some(row)
    })
}

/// [`rows`], mutable.
pub(crate) fn rows_mut(m: &mut [f64], d: usize) -> impl Iterator<Item = &mut [f64]> {
    let mut rest = m;
    core::iter::from_fn(move || {
        let (row, tail) = core::mem::take(&mut rest).split_at_mut_checked(d)?;
        rest = tail;
        Some(row)
    })
}
