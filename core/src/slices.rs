//! Slices of checked lengths without a panic path: an unchecked copy, range
//! or chunk iterator is one on bare metal wherever the compiler cannot see
//! the configuration's checks, and at opt-level z core's out-of-line helpers
//! keep their bounds checks however well the caller's lengths are known.
//! Each function here does what its std counterpart does on lengths that
//! are right, and something harmless (a shorter result) on lengths that are
//! not, which the callers' checks rule out.

use crate::Error;

/// x[..n], or all of a shorter x: a prefix without the range index's panic
/// path (which at opt-level z stays in an out-of-line helper).
#[inline]
pub(crate) fn first(x: &[f64], n: usize) -> &[f64] {
    x.get(..n).unwrap_or(x)
}

/// [`first`], writable.
#[inline]
pub(crate) fn first_mut(x: &mut [f64], n: usize) -> &mut [f64] {
    let n = n.min(x.len());
    x.split_at_mut_checked(n).map_or(&mut [], |(head, _)| head)
}

/// dst[..k] ← src[..k], k the shorter length: `copy_from_slice` without its
/// length-mismatch panic.
#[inline]
pub(crate) fn copy(dst: &mut [f64], src: &[f64]) {
    for (d, s) in dst.iter_mut().zip(src) {
        *d = *s;
    }
}

/// `buf` split at `at`, or `BufferTooSmall` past its end (which a caller's
/// sizing rules out).
#[inline]
pub(crate) fn split_mut(buf: &mut [f64], at: usize) -> Result<(&mut [f64], &mut [f64]), Error> {
    let provided = buf.len();
    buf.split_at_mut_checked(at).ok_or(Error::BufferTooSmall {
        required: at,
        provided,
    })
}

/// The rows of a row-major matrix of width d (the consecutive d-vectors of
/// a flat array), as `chunks_exact(d)` yields
/// them (a shorter tail is left out) but without its panic paths: d = 0
/// yields nothing instead of panicking, and no length division is done
/// (ChunksExact divides by d whenever it is zipped, in a helper that
/// opt-level z leaves out of line with its division-by-zero check).
#[derive(Clone, Debug)]
pub(crate) struct Rows<'a> {
    rest: &'a [f64],
    d: usize,
}

/// [`Rows`] of `x`.
#[inline]
pub(crate) fn rows(x: &[f64], d: usize) -> Rows<'_> {
    Rows { rest: x, d }
}

impl<'a> Iterator for Rows<'a> {
    type Item = &'a [f64];

    #[inline]
    fn next(&mut self) -> Option<&'a [f64]> {
        if self.d == 0 {
            return None;
        }
        let (row, rest) = self.rest.split_at_checked(self.d)?;
        self.rest = rest;
        Some(row)
    }
}

/// [`Rows`], writable.
#[derive(Debug)]
pub(crate) struct RowsMut<'a> {
    rest: &'a mut [f64],
    d: usize,
}

/// [`RowsMut`] of `x`.
#[inline]
pub(crate) fn rows_mut(x: &mut [f64], d: usize) -> RowsMut<'_> {
    RowsMut { rest: x, d }
}

impl<'a> Iterator for RowsMut<'a> {
    type Item = &'a mut [f64];

    #[inline]
    fn next(&mut self) -> Option<&'a mut [f64]> {
        if self.d == 0 {
            return None;
        }
        let (row, rest) = core::mem::take(&mut self.rest).split_at_mut_checked(self.d)?;
        self.rest = rest;
        Some(row)
    }
}

/// Entries `from..to` of `a` (fewer at its end).
pub(crate) fn range(a: &[f64], from: usize, to: usize) -> &[f64] {
    a.get(from..to.min(a.len())).unwrap_or_default()
}

/// Row `i` of a matrix of rows of `n` (empty past its end).
pub(crate) fn row_mut(a: &mut [f64], i: usize, n: usize) -> &mut [f64] {
    let len = a.len();
    let start = i.saturating_mul(n).min(len);
    a.get_mut(start..start.saturating_add(n).min(len))
        .unwrap_or_default()
}

/// Every `step`-th entry of `x` from entry `start`, as
/// `x.iter().skip(start).step_by(step)` yields them, without step_by's
/// assertion (out of line at opt-level z); a step of 0 counts as 1.
#[inline]
pub(crate) fn strided(x: &[f64], start: usize, step: usize) -> Strided<'_> {
    Strided {
        rest: x.get(start..).unwrap_or_default(),
        gap: step.saturating_sub(1),
    }
}

/// [`strided`]'s iterator.
#[derive(Clone, Debug)]
pub(crate) struct Strided<'a> {
    rest: &'a [f64],
    gap: usize,
}

impl<'a> Iterator for Strided<'a> {
    type Item = &'a f64;

    #[inline]
    fn next(&mut self) -> Option<&'a f64> {
        let (first, tail) = self.rest.split_first()?;
        self.rest = tail.get(self.gap..).unwrap_or_default();
        Some(first)
    }
}

/// [`strided`], writable.
#[inline]
pub(crate) fn strided_mut(x: &mut [f64], start: usize, step: usize) -> StridedMut<'_> {
    let len = x.len();
    StridedMut {
        rest: x.get_mut(start.min(len)..).unwrap_or_default(),
        gap: step.saturating_sub(1),
    }
}

/// [`strided_mut`]'s iterator.
#[derive(Debug)]
pub(crate) struct StridedMut<'a> {
    rest: &'a mut [f64],
    gap: usize,
}

impl<'a> Iterator for StridedMut<'a> {
    type Item = &'a mut f64;

    #[inline]
    fn next(&mut self) -> Option<&'a mut f64> {
        let (first, tail) = core::mem::take(&mut self.rest).split_first_mut()?;
        let at = self.gap.min(tail.len());
        self.rest = tail
            .split_at_mut_checked(at)
            .map_or(&mut [], |(_, rest)| rest);
        Some(first)
    }
}
