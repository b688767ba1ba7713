//! Slices of checked lengths without a panic path: an unchecked copy, range
//! or chunk iterator is one on bare metal wherever the compiler cannot see
//! the configuration's checks, and at opt-level z core's out-of-line helpers
//! keep their bounds checks however well the caller's lengths are known.
//! Each function here does what its std counterpart does on lengths that
//! are right, and something harmless (a shorter result) on lengths that are
//! not, which the callers' checks rule out.

/// Entries `i·stride ..` of `m`, at most `len` of them: row i of a
/// row-major matrix of row stride `stride`, bit for bit
/// `&m[i * stride..i * stride + len]` when that is in bounds, and shorter
/// (empty past the end) otherwise, so that it never panics.
#[inline]
pub(crate) fn row(m: &[f64], i: usize, stride: usize, len: usize) -> &[f64] {
    let r = m.get(i.saturating_mul(stride)..).unwrap_or(&[]);
    r.get(..len).unwrap_or(r)
}

/// The first `len` entries of `s` (all of them if it is shorter): a
/// prefix without the range index's panic path (which at opt-level z stays
/// in an out-of-line helper however well the length is known).
#[inline]
pub(crate) fn head<T>(s: &[T], len: usize) -> &[T] {
    s.get(..len).unwrap_or(s)
}

/// The first `len` entries of `s` (all of them if it is shorter).
#[inline]
pub(crate) fn head_mut<T>(s: &mut [T], len: usize) -> &mut [T] {
    let len = len.min(s.len());
    s.split_at_mut_checked(len).map_or(&mut [], |(h, _)| h)
}

/// The consecutive rows of `len` entries of `s`, a shorter tail left out
/// (no rows if `len` is 0): [`slice::chunks_exact`] without the division by
/// `len` that a zip of chunks computes, so that no size can fail (a zip of
/// two of these steps both, as a zip of any iterators).
#[inline]
pub(crate) fn rows<T>(s: &[T], len: usize) -> Rows<'_, T> {
    Rows { rest: s, len }
}

/// The first min(`len`, |s|) entries of `s` and the rest.
#[inline]
pub(crate) fn split_head<T>(s: &[T], len: usize) -> (&[T], &[T]) {
    s.split_at_checked(len.min(s.len())).unwrap_or((s, &[]))
}

/// [`rows`] of a mutable slice.
#[inline]
pub(crate) fn rows_mut<T>(s: &mut [T], len: usize) -> RowsMut<'_, T> {
    RowsMut { rest: s, len }
}

/// The iterator of [`rows`].
pub(crate) struct Rows<'a, T> {
    rest: &'a [T],
    len: usize,
}

// By hand: a derive would ask for T: Clone, which a shared slice never needs.
impl<T> Clone for Rows<'_, T> {
    fn clone(&self) -> Self {
        Rows {
            rest: self.rest,
            len: self.len,
        }
    }
}

impl<'a, T> Rows<'a, T> {
    /// The entries not yet returned (after the last row, the tail).
    pub(crate) fn remainder(&self) -> &'a [T] {
        self.rest
    }
}

impl<'a, T> Iterator for Rows<'a, T> {
    type Item = &'a [T];
    #[inline]
    fn next(&mut self) -> Option<&'a [T]> {
        if self.len == 0 {
            return None;
        }
        let (row, rest) = self.rest.split_at_checked(self.len)?;
        self.rest = rest;
        Some(row)
    }
}

/// The iterator of [`rows_mut`].
pub(crate) struct RowsMut<'a, T> {
    rest: &'a mut [T],
    len: usize,
}

impl<'a, T> RowsMut<'a, T> {
    /// The entries not yet returned (after the last row, the tail).
    pub(crate) fn into_remainder(self) -> &'a mut [T] {
        self.rest
    }
}

impl<'a, T> Iterator for RowsMut<'a, T> {
    type Item = &'a mut [T];
    #[inline]
    fn next(&mut self) -> Option<&'a mut [T]> {
        if self.len == 0 || self.rest.len() < self.len {
            return None;
        }
        let (row, tail) = core::mem::take(&mut self.rest).split_at_mut_checked(self.len)?;
        self.rest = tail;
        Some(row)
    }
}

/// dst[..k] ← src[..k], k the shorter length: `copy_from_slice` without its
/// length-mismatch panic.
#[inline]
pub(crate) fn copy(dst: &mut [f64], src: &[f64]) {
    for (d, s) in dst.iter_mut().zip(src) {
        *d = *s;
    }
}

/// Writes `v` to `a[i]` if it exists (an index out of range writes
/// nothing, without a panic path).
#[inline]
pub(crate) fn put(a: &mut [f64], i: usize, v: f64) {
    if let Some(x) = a.get_mut(i) {
        *x = v;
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

#[cfg(test)]
mod tests {
    use super::*;
    use std::vec::Vec;

    fn data(n: usize) -> Vec<f64> {
        (0..n).map(|i| i as f64).collect()
    }

    #[test]
    fn rows_yield_what_chunks_exact_yields_and_nothing_for_width_zero() {
        for n in 0..14 {
            let x = data(n);
            for d in 1..6 {
                let ours: Vec<&[f64]> = rows(&x, d).collect();
                let theirs: Vec<&[f64]> = x.chunks_exact(d).collect();
                assert_eq!(ours, theirs, "n {n}, d {d}");
                let mut y = x.clone();
                let widths: Vec<usize> = rows_mut(&mut y, d).map(|r| r.len()).collect();
                assert_eq!(widths.len(), n / d);
                assert_eq!(rows(&x, d).remainder().len(), n);
            }
            assert_eq!(rows(&x, 0).count(), 0);
            assert_eq!(rows_mut(&mut x.clone(), 0).count(), 0);
        }
    }

    #[test]
    fn strided_yields_what_skip_then_step_by_yields() {
        for n in 0..14 {
            let x = data(n);
            for start in 0..n + 2 {
                for step in 1..5 {
                    let want: Vec<f64> = x.iter().skip(start).step_by(step).copied().collect();
                    let got: Vec<f64> = strided(&x, start, step).copied().collect();
                    assert_eq!(got, want, "n {n}, start {start}, step {step}");
                    let mut y = x.clone();
                    let got: Vec<f64> = strided_mut(&mut y, start, step).map(|v| *v).collect();
                    assert_eq!(got, want, "mut: n {n}, start {start}, step {step}");
                }
            }
            // A step of 0 counts as 1 instead of panicking.
            assert_eq!(strided(&x, 0, 0).count(), n);
        }
    }

    #[test]
    fn prefixes_copies_and_splits_stop_at_the_end_instead_of_panicking() {
        let x = data(5);
        assert_eq!(head(&x, 3), &x[..3]);
        assert_eq!(head(&x, 9), &x[..]);
        let mut y = x.clone();
        assert_eq!(head_mut(&mut y, 9).len(), 5);
        assert_eq!(split_head(&x, 2), (&x[..2], &x[2..]));
        assert_eq!(split_head(&x, 9), (&x[..], &[][..]));
        assert_eq!(row(&x, 1, 2, 2), &x[2..4]);
        assert_eq!(row(&x, 2, 2, 2), &x[4..]);
        assert!(row(&x, 7, 2, 2).is_empty());
        assert_eq!(range(&x, 3, 9), &x[3..]);
        assert_eq!(row_mut(&mut y, 2, 2), &mut [4.0][..]);
        let mut z = [0.0; 3];
        copy(&mut z, &x);
        assert_eq!(z, [0.0, 1.0, 2.0]);
    }
}
