//! Dense linear algebra on packed lower-triangular storage, in place, without
//! allocation.
//!
//! A symmetric or lower-triangular n × n matrix is stored row by row, lower
//! part only: row i occupies `[i(i+1)/2, i(i+1)/2 + i]`, so every row is
//! contiguous (the inner products below run over contiguous memory) and a
//! factor grows by appending a row without moving anything.
//!
//! The Cholesky factor is computed row by row (Cholesky–Banachiewicz,
//! Golub & Van Loan 2013, Alg. 4.2.1 in its row-oriented form): with rows
//! 0..i of L known,
//! L_ij = (A_ij − Σ_{k<j} L_ik L_jk) · (1 / L_jj) for j < i and
//! L_ii = √(A_ii − Σ_{k<i} L_ik²).
//! A full factorisation is exactly a sequence of row appends, so a factor
//! built incrementally and one built at once agree bit for bit.

use crate::Error;
use crate::slices::{copy, head, head_mut, rows, rows_mut, strided, strided_mut};

/// Elements of a packed n × n lower triangle, n(n+1)/2; None on overflow.
pub fn packed_len(n: usize) -> Option<usize> {
    n.checked_add(1)?.checked_mul(n).map(|v| v / 2)
}

/// Start of row i in packed storage.
#[inline]
fn row_start(i: usize) -> usize {
    i * (i + 1) / 2
}

fn check_packed(len: usize, n: usize) -> Result<(), Error> {
    let required = packed_len(n).ok_or(Error::BufferTooSmall {
        required: usize::MAX,
        provided: len,
    })?;
    if len < required {
        return Err(Error::BufferTooSmall {
            required,
            provided: len,
        });
    }
    Ok(())
}

/// What a split past a slice's end returns where the length checks above it
/// rule that out: an error instead of a panic path.
const OUT_OF_LAYOUT: Error = Error::BufferTooSmall {
    required: usize::MAX,
    provided: 0,
};

/// The rows of a packed triangle, split off its front in turn: row i has
/// i + 1 entries. Ends where the storage does.
pub(crate) struct PackedRows<'a> {
    rest: &'a [f64],
    len: usize,
}

impl<'a> PackedRows<'a> {
    /// The rows from row 0.
    pub(crate) fn new(packed: &'a [f64]) -> Self {
        PackedRows {
            rest: packed,
            len: 1,
        }
    }

    /// The rows from row `first`.
    fn from(packed: &'a [f64], first: usize) -> Self {
        PackedRows {
            rest: packed.get(row_start(first)..).unwrap_or(&[]),
            len: first + 1,
        }
    }
}

impl<'a> Iterator for PackedRows<'a> {
    type Item = &'a [f64];

    fn next(&mut self) -> Option<&'a [f64]> {
        let (row, rest) = self.rest.split_at_checked(self.len)?;
        self.rest = rest;
        self.len += 1;
        Some(row)
    }
}

/// [`PackedRows`], writable.
pub(crate) struct PackedRowsMut<'a> {
    rest: &'a mut [f64],
    len: usize,
}

impl<'a> PackedRowsMut<'a> {
    /// The rows from row 0.
    pub(crate) fn new(packed: &'a mut [f64]) -> Self {
        PackedRowsMut {
            rest: packed,
            len: 1,
        }
    }
}

impl<'a> Iterator for PackedRowsMut<'a> {
    type Item = &'a mut [f64];

    fn next(&mut self) -> Option<&'a mut [f64]> {
        let (row, rest) = core::mem::take(&mut self.rest).split_at_mut_checked(self.len)?;
        self.rest = rest;
        self.len += 1;
        Some(row)
    }
}

/// (b[..i], b[i]), for a solve's finished prefix and its next entry.
#[inline]
fn prefix_and_entry(b: &mut [f64], i: usize) -> Result<(&mut [f64], &mut f64), Error> {
    let (prefix, rest) = b.split_at_mut_checked(i).ok_or(OUT_OF_LAYOUT)?;
    Ok((prefix, rest.first_mut().ok_or(OUT_OF_LAYOUT)?))
}

fn check_vector(len: usize, n: usize) -> Result<(), Error> {
    if len < n {
        return Err(Error::DimensionMismatch {
            expected: n,
            found: len,
        });
    }
    Ok(())
}

/// Σ a_i b_i over the shorter length, with four interleaved partial sums
/// (so the compiler can vectorise it) combined in a fixed order: the result
/// depends only on the inputs, never on the call site.
#[inline]
pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    dot2(a, a, b).0
}

/// (a·c, b·c) in one pass over c, each summed exactly as [`dot`] sums it.
#[inline]
fn dot2(a: &[f64], b: &[f64], c: &[f64]) -> (f64, f64) {
    let n = a.len().min(b.len()).min(c.len());
    let (a, b, c) = (head(a, n), head(b, n), head(c, n));
    let mut s = [0.0f64; 4];
    let mut t = [0.0f64; 4];
    let mut ca = a.chunks_exact(4);
    let mut cb = b.chunks_exact(4);
    let mut cc = c.chunks_exact(4);
    for ((x, y), z) in (&mut ca).zip(&mut cb).zip(&mut cc) {
        for (((sk, tk), (xk, yk)), zk) in s.iter_mut().zip(&mut t).zip(x.iter().zip(y)).zip(z) {
            *sk += xk * zk;
            *tk += yk * zk;
        }
    }
    let (mut sa, mut sb) = (0.0, 0.0);
    for ((x, y), z) in ca
        .remainder()
        .iter()
        .zip(cb.remainder())
        .zip(cc.remainder())
    {
        sa += x * z;
        sb += y * z;
    }
    (
        ((s[0] + s[1]) + (s[2] + s[3])) + sa,
        ((t[0] + t[1]) + (t[2] + t[3])) + sb,
    )
}

/// [a·b_0, …, a·b_{K−1}] in one pass over `a`, each summed bit for bit as
/// [`dot`] sums it (four partial sums, the same combination), over the
/// shortest of all the lengths: the K independent sums keep the adder
/// pipeline full where one `dot` waits on its own partial sums.
#[inline]
pub fn dots<const K: usize>(a: &[f64], b: [&[f64]; K]) -> [f64; K] {
    let n = b.iter().fold(a.len(), |n, bk| n.min(bk.len()));
    let (a4, a_tail) = head(a, n).as_chunks::<4>();
    let b4 = b.map(|bk| head(bk, n).as_chunks::<4>());
    let mut acc = [[0.0f64; 4]; K];
    // Whole arrays of four, indexed: every b_k has as many as a, and the
    // chunk iterators' per-chunk bookkeeping cost more than the products.
    for (c, x) in a4.iter().enumerate() {
        for (acc_k, (bk4, _)) in acc.iter_mut().zip(&b4) {
            if let Some(y) = bk4.get(c) {
                for l in 0..4 {
                    acc_k[l] += x[l] * y[l];
                }
            }
        }
    }
    let mut out = [0.0; K];
    for ((o, acc_k), (_, bk_tail)) in out.iter_mut().zip(&acc).zip(&b4) {
        let mut tail = 0.0;
        for (x, y) in a_tail.iter().zip(*bk_tail) {
            tail += x * y;
        }
        *o = ((acc_k[0] + acc_k[1]) + (acc_k[2] + acc_k[3])) + tail;
    }
    out
}

/// y ← y + a x over the shorter length.
#[inline]
fn axpy(a: f64, x: &[f64], y: &mut [f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += a * xi;
    }
}

/// Replaces row i of a packed matrix, which holds row i of A (A_i0..A_ii) on
/// entry, by row i of its Cholesky factor, given rows 0..i of the factor.
///
/// Errors: `l` too short; `NotPositiveDefinite` when the pivot
/// A_ii − Σ L_ik² is not finite or not above ε·A_ii (numerically zero); the
/// row is then unspecified, rows 0..i are untouched.
pub fn cholesky_append_row(l: &mut [f64], i: usize) -> Result<(), Error> {
    check_packed(l.len(), i + 1)?;
    let (previous, current) = l.split_at_mut_checked(row_start(i)).ok_or(OUT_OF_LAYOUT)?;
    let row = current.get_mut(..=i).ok_or(OUT_OF_LAYOUT)?;
    for (j, lj) in PackedRows::new(previous).enumerate() {
        let (&ljj, lj_head) = lj.split_last().ok_or(OUT_OF_LAYOUT)?;
        // Multiplying by the reciprocal keeps the division off the chain
        // of dependent entries.
        let inv = 1.0 / ljj;
        let (done, rij) = prefix_and_entry(row, j)?;
        *rij = (*rij - dot(done, lj_head)) * inv;
    }
    let (rii, head) = row.split_last_mut().ok_or(OUT_OF_LAYOUT)?;
    *rii = pivot_root(*rii, dot(head, head))?;
    Ok(())
}

/// Cholesky factor of the packed n × n matrix in `l`, in place. PackedRows are
/// formed two at a time (each row of L_j is then read once for both), with
/// every entry summed exactly as [`cholesky_append_row`] sums it, so the
/// result is bit-identical to n row appends. On error the contents are
/// unspecified.
pub fn cholesky(l: &mut [f64], n: usize) -> Result<(), Error> {
    check_packed(l.len(), n)?;
    let mut i = 0;
    // Bound: i rises by two up to n.
    while i + 1 < n {
        let (previous, current) = l.split_at_mut_checked(row_start(i)).ok_or(OUT_OF_LAYOUT)?;
        let (ri, ri1) = current.split_at_mut_checked(i + 1).ok_or(OUT_OF_LAYOUT)?;
        let ri1 = ri1.get_mut(..i + 2).ok_or(OUT_OF_LAYOUT)?;
        for (j, lj) in PackedRows::new(previous).enumerate() {
            let (&ljj, lj_head) = lj.split_last().ok_or(OUT_OF_LAYOUT)?;
            let inv = 1.0 / ljj;
            let (ri_done, rij) = prefix_and_entry(ri, j)?;
            let (ri1_done, ri1j) = prefix_and_entry(ri1, j)?;
            let (s1, s2) = dot2(ri_done, ri1_done, lj_head);
            *rij = (*rij - s1) * inv;
            *ri1j = (*ri1j - s2) * inv;
        }
        let (rii, ri_head) = ri.split_last_mut().ok_or(OUT_OF_LAYOUT)?;
        *rii = pivot_root(*rii, dot(ri_head, ri_head))?;
        let (ri1_done, ri1i) = prefix_and_entry(ri1, i)?;
        *ri1i = (*ri1i - dot(ri1_done, ri_head)) * (1.0 / *rii);
        let (ri1i1, ri1_head) = ri1.split_last_mut().ok_or(OUT_OF_LAYOUT)?;
        *ri1i1 = pivot_root(*ri1i1, dot(ri1_head, ri1_head))?;
        i += 2;
    }
    if i < n {
        cholesky_append_row(l, i)?;
    }
    Ok(())
}

/// √(A_ii − Σ L_ik²), or `NotPositiveDefinite` when the pivot is not finite
/// or not above ε·A_ii (numerically zero).
#[inline]
fn pivot_root(diagonal: f64, sum_of_squares: f64) -> Result<f64, Error> {
    let pivot = diagonal - sum_of_squares;
    if !(pivot.is_finite() && diagonal.is_finite() && pivot > f64::EPSILON * diagonal) {
        return Err(Error::NotPositiveDefinite);
    }
    Ok(libm::sqrt(pivot))
}

/// Smallest jitter any rung after a ladder's first may have. Far below any
/// variance that matters and far above the subnormal range, so a rung
/// computed from it (or from a relative jitter raised to it) never
/// underflows to 0 and a ladder always climbs.
pub const JITTER_FLOOR: f64 = 1e-300;

/// Most factorisations any ladder attempts, whatever its fields say.
pub const MAX_JITTER_RUNGS: u32 = 16;

/// The one rule by which every factorisation in the crate escalates its
/// diagonal jitter when a Cholesky factorisation fails (adding a small
/// multiple of I, Rasmussen & Williams 2006, §3.4.3 and §A.4).
///
/// Rungs: j₀ = `first`; j_{k+1} = f if j_k < f, else max(`factor` · j_k, f),
/// with f = max(`floor`, [`JITTER_FLOOR`]). A rung is tried only while
/// 0 ≤ j_k ≤ `ceiling`, and at most min(`rungs`, [`MAX_JITTER_RUNGS`]) rungs
/// are tried: the bound on the work of [`JitterLadder::climb`] holds for every
/// input, NaN, 0 and subnormal scales included (a NaN rung or ceiling stops
/// the climb, it never loops).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JitterLadder {
    /// The first jitter tried after none.
    pub first: f64,
    /// The smallest jitter of any rung (so a rung never underflows to 0).
    pub floor: f64,
    /// Growth from one rung to the next.
    pub factor: f64,
    /// The largest jitter tried.
    pub ceiling: f64,
    /// Most rungs tried (at most `MAX_JITTER_RUNGS`).
    pub rungs: u32,
}

impl JitterLadder {
    /// A ladder relative to a matrix's scale (its mean diagonal d̄): from
    /// `low` · d̄ to `high` · d̄, × `factor` per rung, `rungs` rungs; both
    /// ends are raised to [`JITTER_FLOOR`], so a d̄ so small that `low` · d̄
    /// underflows still gets one rung of 1e-300 instead of a ladder of
    /// zeros that never grows.
    pub fn relative(scale: f64, low: f64, high: f64, factor: f64, rungs: u32) -> Self {
        let first = (low * scale).max(JITTER_FLOOR);
        JitterLadder {
            first,
            floor: first,
            factor,
            ceiling: (high * scale).max(JITTER_FLOOR),
            rungs,
        }
    }

    /// The rung after `jitter`.
    pub fn next(&self, jitter: f64) -> f64 {
        let floor = self.floor.max(JITTER_FLOOR);
        if jitter < floor {
            floor
        } else {
            (self.factor * jitter).max(floor)
        }
    }

    /// The same ladder started at the rung after `jitter` (for a factor
    /// that failed at `jitter`).
    pub fn after(&self, jitter: f64) -> Self {
        JitterLadder {
            first: self.next(jitter),
            ..*self
        }
    }

    /// Calls `attempt(j)` on the rungs in turn until it returns anything but
    /// Err(NotPositiveDefinite); returns its value with the rung that
    /// succeeded, or Err(NotPositiveDefinite) after the last rung. At most
    /// min(`rungs`, [`MAX_JITTER_RUNGS`]) calls.
    pub fn climb<T>(
        &self,
        mut attempt: impl FnMut(f64) -> Result<T, Error>,
    ) -> Result<(T, f64), Error> {
        let mut jitter = self.first;
        // Bound: at most MAX_JITTER_RUNGS iterations.
        for _ in 0..self.rungs.min(MAX_JITTER_RUNGS) {
            if !(0.0 <= jitter && jitter <= self.ceiling) {
                break;
            }
            match attempt(jitter) {
                Ok(v) => return Ok((v, jitter)),
                Err(Error::NotPositiveDefinite) => jitter = self.next(jitter),
                Err(e) => return Err(e),
            }
        }
        Err(Error::NotPositiveDefinite)
    }
}

/// Solves L x = b in place (forward substitution, row-oriented).
pub fn solve_lower(l: &[f64], n: usize, b: &mut [f64]) -> Result<(), Error> {
    check_packed(l.len(), n)?;
    check_vector(b.len(), n)?;
    forward_substitute(PackedRows::new(l), n, b)
}

/// Forward substitution x_i = (b_i − Σ_{k<i} L_ik x_k) / L_ii over the rows
/// of L in order, row i read over its first i + 1 entries: the one solve of
/// the packed and the dense (row-major) forms.
#[inline]
fn forward_substitute<'a>(
    rows: impl Iterator<Item = &'a [f64]>,
    n: usize,
    b: &mut [f64],
) -> Result<(), Error> {
    for (i, row) in rows.take(n).enumerate() {
        let (&rii, head) = row
            .get(..=i)
            .and_then(<[f64]>::split_last)
            .ok_or(OUT_OF_LAYOUT)?;
        let (done, bi) = prefix_and_entry(b, i)?;
        *bi = (*bi - dot(head, done)) / rii;
    }
    Ok(())
}

/// [`solve_lower`] for four right-hand sides at once, each bit for bit as
/// alone: row i of L is read once for the four dot products.
pub fn solve_lower4(l: &[f64], n: usize, b: [&mut [f64]; 4]) -> Result<(), Error> {
    check_packed(l.len(), n)?;
    for bk in &b {
        check_vector(bk.len(), n)?;
    }
    let [b0, b1, b2, b3] = b;
    for (i, row) in PackedRows::new(l).take(n).enumerate() {
        let (&rii, head) = row.split_last().ok_or(OUT_OF_LAYOUT)?;
        let (d0, e0) = prefix_and_entry(b0, i)?;
        let (d1, e1) = prefix_and_entry(b1, i)?;
        let (d2, e2) = prefix_and_entry(b2, i)?;
        let (d3, e3) = prefix_and_entry(b3, i)?;
        let s = dots(head, [d0, d1, d2, d3]);
        *e0 = (*e0 - s[0]) / rii;
        *e1 = (*e1 - s[1]) / rii;
        *e2 = (*e2 - s[2]) / rii;
        *e3 = (*e3 - s[3]) / rii;
    }
    Ok(())
}

/// Solves Lᵀ x = b in place (back substitution, column-oriented so that the
/// packed rows are read contiguously).
pub fn solve_lower_transpose(l: &[f64], n: usize, b: &mut [f64]) -> Result<(), Error> {
    check_packed(l.len(), n)?;
    check_vector(b.len(), n)?;
    for i in (0..n).rev() {
        let row = l
            .get(row_start(i)..row_start(i) + i + 1)
            .ok_or(OUT_OF_LAYOUT)?;
        let (&rii, head) = row.split_last().ok_or(OUT_OF_LAYOUT)?;
        let (done, bi) = prefix_and_entry(b, i)?;
        let xi = *bi / rii;
        *bi = xi;
        axpy(-xi, head, done);
    }
    Ok(())
}

/// y ← y + a₁ x₁ + a₂ x₂ over the shortest length: one pass over y for two
/// rows, so y is loaded and stored half as often as by two `axpy`s.
#[inline]
fn axpy2(a1: f64, x1: &[f64], a2: f64, x2: &[f64], y: &mut [f64]) {
    for ((yi, u), v) in y.iter_mut().zip(x1).zip(x2) {
        *yi += a1 * u + a2 * v;
    }
}

/// Replaces L by M = L⁻¹ in place: from L M = I, row i of M is
/// −(1/L_ii) Σ_{k<i} L_ik M_k· with M_ii = 1/L_ii, and rows k < i are
/// already inverted when row i is formed. `temp` holds n f64 (row i of L).
pub fn invert_lower_in_place(l: &mut [f64], n: usize, temp: &mut [f64]) -> Result<(), Error> {
    check_packed(l.len(), n)?;
    check_vector(temp.len(), n)?;
    for i in 0..n {
        let (previous, current) = l.split_at_mut_checked(row_start(i)).ok_or(OUT_OF_LAYOUT)?;
        let row = current.get_mut(..=i).ok_or(OUT_OF_LAYOUT)?;
        let (&mut lii, head) = row.split_last_mut().ok_or(OUT_OF_LAYOUT)?;
        for (t, v) in temp.iter_mut().zip(head.iter()) {
            *t = *v;
        }
        let inv = 1.0 / lii;
        row.iter_mut().for_each(|v| *v = 0.0);
        // PackedRows k and k + 1 together over their common prefix 0..=k.
        let mut rows = PackedRows::new(previous);
        let mut k = 0;
        // Bound: k rises by two up to i.
        while k + 1 < i {
            let (Some(mk), Some(mk1), Some(&tk), Some(&tk1)) =
                (rows.next(), rows.next(), temp.get(k), temp.get(k + 1))
            else {
                return Err(OUT_OF_LAYOUT);
            };
            let (done, rk1) = prefix_and_entry(row, k + 1)?;
            axpy2(tk, mk, tk1, mk1, done);
            *rk1 += tk1 * mk1.last().copied().unwrap_or(0.0);
            k += 2;
        }
        if k < i {
            let (Some(mk), Some(&tk)) = (rows.next(), temp.get(k)) else {
                return Err(OUT_OF_LAYOUT);
            };
            axpy(tk, mk, row);
        }
        let (rii, head) = row.split_last_mut().ok_or(OUT_OF_LAYOUT)?;
        head.iter_mut().for_each(|v| *v *= -inv);
        *rii = inv;
    }
    Ok(())
}

/// Replaces a packed lower-triangular M by Mᵀ M (packed lower) in place;
/// with M = L⁻¹ this is (L Lᵀ)⁻¹. Row i of the result,
/// (Mᵀ M)_ij = Σ_{k≥i} M_ki M_kj for j ≤ i, reads only rows k ≥ i of M, so
/// rows can be overwritten in increasing order. `temp` holds n f64.
pub fn gram_transpose_in_place(m: &mut [f64], n: usize, temp: &mut [f64]) -> Result<(), Error> {
    check_packed(m.len(), n)?;
    check_vector(temp.len(), n)?;
    for i in 0..n {
        let acc = temp.get_mut(..=i).ok_or(OUT_OF_LAYOUT)?;
        acc.iter_mut().for_each(|v| *v = 0.0);
        // Each row k ≥ i is read over its first i + 1 entries only, which
        // is as far as `acc` reaches.
        let mut rows = PackedRows::from(m, i);
        let mut k = i;
        // Bound: k rises by two up to n.
        while k + 1 < n {
            let (Some(mk), Some(mk1)) = (rows.next(), rows.next()) else {
                return Err(OUT_OF_LAYOUT);
            };
            let (Some(&mki), Some(&mk1i)) = (mk.get(i), mk1.get(i)) else {
                return Err(OUT_OF_LAYOUT);
            };
            axpy2(mki, mk, mk1i, mk1, acc);
            k += 2;
        }
        if k < n {
            let Some((mk, &mki)) = rows.next().and_then(|mk| Some((mk, mk.get(i)?))) else {
                return Err(OUT_OF_LAYOUT);
            };
            axpy(mki, mk, acc);
        }
        let row = m
            .get_mut(row_start(i)..row_start(i) + i + 1)
            .ok_or(OUT_OF_LAYOUT)?;
        for (r, a) in row.iter_mut().zip(acc.iter()) {
            *r = *a;
        }
    }
    Ok(())
}

/// Entry (i, j) of a packed symmetric matrix (either triangle).
#[inline]
pub fn packed_get(a: &[f64], i: usize, j: usize) -> Option<f64> {
    let (r, c) = if j <= i { (i, j) } else { (j, i) };
    a.get(row_start(r).checked_add(c)?).copied()
}

/// Err(BufferTooSmall) unless a dense n × n matrix fits in `len` entries.
fn check_dense(len: usize, n: usize) -> Result<usize, Error> {
    let nn = n.saturating_mul(n);
    if len < nn {
        return Err(Error::BufferTooSmall {
            required: nn,
            provided: len,
        });
    }
    Ok(nn)
}

/// In-place Cholesky factorisation A = L Lᵀ of the dense row-major n × n
/// matrix in `a` (lower triangle read, L written there, upper triangle
/// zeroed), row by row as [`cholesky`] but dividing by L_jj (the dense
/// callers' rounding), with the same pivot rule ([`pivot_root`]).
/// Err(NotPositiveDefinite) on a pivot that rule rejects; `a` is then
/// partly overwritten. Err(BufferTooSmall) if `a` holds fewer than n².
pub(crate) fn cholesky_dense(a: &mut [f64], n: usize) -> Result<(), Error> {
    let nn = check_dense(a.len(), n)?;
    let a = head_mut(a, nn);
    for i in 0..n {
        // Rows 0..i (done, L) and row i: its first i entries (off), then
        // the diagonal and the entries above it.
        let (done, rest) = a.split_at_mut_checked(i * n).ok_or(OUT_OF_LAYOUT)?;
        let (off, tail) = rest
            .get_mut(..n)
            .and_then(|r| r.split_at_mut_checked(i))
            .ok_or(OUT_OF_LAYOUT)?;
        for (j, lj) in rows(done, n).enumerate() {
            let (prev, aij) = prefix_and_entry(off, j)?;
            let (&ljj, lj_head) = lj
                .get(..=j)
                .and_then(<[f64]>::split_last)
                .ok_or(OUT_OF_LAYOUT)?;
            *aij = (*aij - dot(prev, lj_head)) / ljj;
        }
        let (aii, upper) = tail.split_first_mut().ok_or(OUT_OF_LAYOUT)?;
        *aii = pivot_root(*aii, dot(off, off))?;
        upper.fill(0.0);
    }
    Ok(())
}

/// Factorises the symmetric dense n × n matrix `a` into `l`, adding to the
/// diagonal a jitter relative to its mean diagonal d̄ along the crate's one
/// ladder ([`JitterLadder::relative`]): 1e-10 d̄, ×100 per rung, up to
/// 1e-2 d̄, so at most five factorisations (Rasmussen & Williams 2006,
/// §A.4); the ceiling is 1.5e-2 d̄ so that rounding in 1e-10 · 100⁴ d̄ cannot
/// drop the fifth rung. For a d̄ so small that 1e-10 d̄ underflows the one
/// rung is [`JITTER_FLOOR`].
/// Returns the jitter used; `a` is left unchanged. Err(BufferTooSmall) if
/// `a` or `l` holds fewer than n² entries.
pub(crate) fn cholesky_dense_with_jitter(a: &[f64], l: &mut [f64], n: usize) -> Result<f64, Error> {
    let nn = check_dense(a.len().min(l.len()), n)?;
    let (a, l) = (head(a, nn), head_mut(l, nn));
    // The diagonal: every (n + 1)-th entry from the first.
    let step = n.saturating_add(1);
    let mean_diag = strided(a, 0, step).take(n).sum::<f64>() / n.max(1) as f64;
    if !(mean_diag > 0.0 && mean_diag.is_finite()) {
        return Err(Error::NotPositiveDefinite);
    }
    let ladder = JitterLadder::relative(mean_diag, 1e-10, 1.5e-2, 100.0, 5);
    let ((), jitter) = ladder.climb(|jitter| {
        copy(l, a);
        for v in strided_mut(l, 0, step).take(n) {
            *v += jitter;
        }
        cholesky_dense(l, n)
    })?;
    Ok(jitter)
}

/// Solves L x = b in place for the lower-triangular dense row-major n × n
/// `l` ([`solve_lower`]'s substitution). Err(BufferTooSmall) if `l` holds
/// fewer than n² or `b` fewer than n entries.
pub(crate) fn solve_lower_dense(l: &[f64], n: usize, b: &mut [f64]) -> Result<(), Error> {
    let nn = n.saturating_mul(n);
    if l.len() < nn || b.len() < n {
        return Err(Error::BufferTooSmall {
            required: nn,
            provided: l.len().min(b.len()),
        });
    }
    forward_substitute(rows(l, n), n, b)
}

/// Maximum number of Jacobi sweeps; convergence is quadratic, a handful
/// suffice for the small matrices here.
const MAX_SWEEPS: usize = 60;

/// Eigendecomposition A = V Λ Vᵀ of the symmetric n × n row-major matrix `a`
/// by the cyclic Jacobi method (Golub & Van Loan, Matrix Computations, 4th
/// ed., Alg. 8.5.2–8.5.3): rotations J(p, q, θ) with tan θ = t, t the
/// smaller root of t² + 2τt − 1 = 0, τ = (a_qq − a_pp) / (2 a_pq), zero
/// a_pq in turn until the off-diagonal mass is below ε² ‖A‖_F².
///
/// On return the diagonal of `a` holds the eigenvalues (unsorted) and the
/// columns of `v` the matching orthonormal eigenvectors. The caller
/// guarantees `a.len() ≥ n²` and `v.len() ≥ n²`; non-finite entries give
/// non-finite output, never a panic.
pub fn symmetric_eigen(a: &mut [f64], v: &mut [f64], n: usize) {
    let Some(nn) = n.checked_mul(n) else {
        return;
    };
    if n == 0 {
        return;
    }
    let (Some(a), Some(v)) = (a.get_mut(..nn), v.get_mut(..nn)) else {
        return;
    };
    for (i, row) in rows_mut(v, n).enumerate() {
        for (j, x) in row.iter_mut().enumerate() {
            *x = if i == j { 1.0 } else { 0.0 };
        }
    }
    // Entry (i, j); NaN past the end, which the length check above rules out.
    let at = |a: &[f64], i: usize, j: usize| a.get(i * n + j).copied().unwrap_or(f64::NAN);
    for _ in 0..MAX_SWEEPS {
        let mut off = 0.0;
        let mut total = 0.0;
        for (i, row) in rows(a, n).enumerate() {
            for (j, &aij) in row.iter().enumerate() {
                let x = aij * aij;
                total += x;
                if i != j {
                    off += x;
                }
            }
        }
        // NaN entries stop the sweeps too: nothing more can be learnt.
        if off <= f64::EPSILON * f64::EPSILON * total || off.is_nan() {
            break;
        }
        for p in 0..n {
            for q in p + 1..n {
                let apq = at(a, p, q);
                if apq == 0.0 {
                    continue;
                }
                let tau = (at(a, q, q) - at(a, p, p)) / (2.0 * apq);
                let t = if tau >= 0.0 {
                    1.0 / (tau + libm::hypot(1.0, tau))
                } else {
                    -1.0 / (-tau + libm::hypot(1.0, tau))
                };
                let c = 1.0 / libm::sqrt(1.0 + t * t);
                let s = t * c;
                // A ← Jᵀ A J: columns p, q, then rows p, q.
                rotate_columns(a, n, p, q, c, s);
                rotate_rows(a, n, p, q, c, s);
                // Exact zero where rounding left a trace.
                for (i, j) in [(p, q), (q, p)] {
                    if let Some(x) = a.get_mut(i * n + j) {
                        *x = 0.0;
                    }
                }
                rotate_columns(v, n, p, q, c, s);
            }
        }
    }
}

/// Columns p and q of the row-major n-column matrix `m` ← (c m_p − s m_q,
/// s m_p + c m_q), row by row.
fn rotate_columns(m: &mut [f64], n: usize, p: usize, q: usize, c: f64, s: f64) {
    if n == 0 {
        return;
    }
    for row in rows_mut(m, n) {
        let (Some(&xp), Some(&xq)) = (row.get(p), row.get(q)) else {
            return;
        };
        if let Some(x) = row.get_mut(p) {
            *x = c * xp - s * xq;
        }
        if let Some(x) = row.get_mut(q) {
            *x = s * xp + c * xq;
        }
    }
}

/// PackedRows p < q of the row-major n-column matrix `m` ← (c m_p − s m_q,
/// s m_p + c m_q), entry by entry.
fn rotate_rows(m: &mut [f64], n: usize, p: usize, q: usize, c: f64, s: f64) {
    let Some((head, tail)) = m.split_at_mut_checked(q * n) else {
        return;
    };
    let (Some(rp), Some(rq)) = (head.get_mut(p * n..p * n + n), tail.get_mut(..n)) else {
        return;
    };
    for (x, y) in rp.iter_mut().zip(rq.iter_mut()) {
        let (apk, aqk) = (*x, *y);
        *x = c * apk - s * aqk;
        *y = s * apk + c * aqk;
    }
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)]
mod tests {
    use super::*;
    use crate::random::Rng;
    use nalgebra::{DMatrix, DVector};
    use std::vec;
    use std::vec::Vec;

    /// The sizes the oracle comparisons run over: 1, even and odd (the
    /// factorisation works on pairs of rows), and beyond a cache line.
    const SIZES: [usize; 5] = [1, 2, 7, 25, 40];

    /// A random SPD matrix B Bᵀ + n I (B standard normal, so its condition
    /// number stays below about 10 at every size here).
    fn random_spd(n: usize, seed: u64) -> DMatrix<f64> {
        let mut rng = Rng::new(seed, 0);
        let b = DMatrix::from_fn(n, n, |_, _| rng.normal());
        &b * b.transpose() + DMatrix::identity(n, n) * n as f64
    }

    fn random_vector(n: usize, seed: u64) -> DVector<f64> {
        let mut rng = Rng::new(seed, 1);
        DVector::from_fn(n, |_, _| rng.normal())
    }

    /// A random SPD matrix ([`random_spd`]) and its packed factor.
    fn factored(n: usize, seed: u64) -> (DMatrix<f64>, Vec<f64>) {
        let a = random_spd(n, seed);
        let mut l = pack(&a);
        cholesky(&mut l, n).unwrap();
        (a, l)
    }

    /// The lower triangle of `a`, packed.
    fn pack(a: &DMatrix<f64>) -> Vec<f64> {
        let n = a.nrows();
        (0..n)
            .flat_map(|i| (0..=i).map(move |j| a[(i, j)]))
            .collect()
    }

    /// A packed lower triangle as a dense matrix (zeros above).
    fn unpack_lower(p: &[f64], n: usize) -> DMatrix<f64> {
        DMatrix::from_fn(n, n, |i, j| if j <= i { p[row_start(i) + j] } else { 0.0 })
    }

    /// A dense matrix in row-major storage.
    fn row_major(a: &DMatrix<f64>) -> Vec<f64> {
        a.transpose().as_slice().to_vec()
    }

    /// nalgebra's Cholesky factor, the oracle.
    fn oracle_factor(a: &DMatrix<f64>) -> DMatrix<f64> {
        a.clone().cholesky().unwrap().l()
    }

    /// max |x − y| / max(1, max |y|) over the entries.
    fn relative_error(x: &[f64], y: &[f64]) -> f64 {
        assert_eq!(x.len(), y.len());
        let scale = y.iter().fold(1.0f64, |m, v| m.max(v.abs()));
        x.iter()
            .zip(y)
            .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()))
            / scale
    }

    /// The tolerance of every oracle comparison: the matrices are well
    /// conditioned (κ ≲ 10), so the forward error of a factor or a solve
    /// is a small multiple of n ε, far below this for n ≤ 40.
    const TOLERANCE: f64 = 1e-12;

    #[test]
    fn dots_sum_each_product_bit_for_bit_as_dot() {
        let mut rng = Rng::new(11, 0);
        for n in 0..19 {
            let a: Vec<f64> = (0..n).map(|_| rng.normal() * 1e3).collect();
            let b: Vec<Vec<f64>> = (0..4)
                .map(|_| (0..n).map(|_| rng.normal()).collect())
                .collect();
            let four = dots(&a, [&b[0], &b[1], &b[2], &b[3]]);
            for (k, bk) in b.iter().enumerate() {
                assert_eq!(four[k].to_bits(), dot(&a, bk).to_bits(), "n = {n}, k = {k}");
            }
            assert_eq!(dots(&a, [&b[1]])[0].to_bits(), dot(&a, &b[1]).to_bits());
        }
        // The shortest length rules, as for dot.
        let (a, b) = ([1.0, 2.0, 3.0], [4.0, 5.0]);
        assert_eq!(dots(&a, [&b[..], &a[..]]), [14.0, 5.0]);
    }

    #[test]
    fn four_right_hand_sides_solve_bit_for_bit_as_one() {
        for (n, seed) in [(1, 5), (6, 6), (33, 7)] {
            let (_, l) = factored(n, seed);
            let rhs: Vec<Vec<f64>> = (0..4)
                .map(|k| random_vector(n, seed + k).as_slice().to_vec())
                .collect();
            let mut four = rhs.clone();
            let [b0, b1, b2, b3] = four.get_disjoint_mut([0, 1, 2, 3]).unwrap();
            solve_lower4(&l, n, [b0, b1, b2, b3]).unwrap();
            for (one, got) in rhs.iter().zip(&four) {
                let mut one = one.clone();
                solve_lower(&l, n, &mut one).unwrap();
                let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&one), bits(got));
            }
        }
        let l = [1.0];
        let (mut b0, mut b1, mut b2, mut b3) = ([1.0], [1.0], [1.0], [0.0; 0]);
        assert!(solve_lower4(&l, 1, [&mut b0, &mut b1, &mut b2, &mut b3]).is_err());
    }

    #[test]
    fn appending_rows_equals_factorising_at_once_bit_for_bit() {
        // Odd and even n: the full factorisation works on pairs of rows.
        for n in [29, 30] {
            let a = random_spd(n, 9);
            let mut full = pack(&a);
            cholesky(&mut full, n).unwrap();
            let mut inc = vec![0.0; packed_len(n).unwrap()];
            for i in 0..n {
                for j in 0..=i {
                    inc[row_start(i) + j] = a[(i, j)];
                }
                cholesky_append_row(&mut inc, i).unwrap();
            }
            let fb: Vec<u64> = full.iter().map(|v| v.to_bits()).collect();
            let ib: Vec<u64> = inc.iter().map(|v| v.to_bits()).collect();
            assert_eq!(fb, ib, "n = {n}");
        }
    }

    #[test]
    fn packed_and_dense_factors_match_nalgebra() {
        for (n, seed) in SIZES.iter().zip(1..) {
            let n = *n;
            let a = random_spd(n, seed);
            let want = oracle_factor(&a);
            let mut packed = pack(&a);
            cholesky(&mut packed, n).unwrap();
            let got = unpack_lower(&packed, n);
            assert!(
                relative_error(got.as_slice(), want.as_slice()) < TOLERANCE,
                "packed, n = {n}"
            );
            let mut dense = row_major(&a);
            cholesky_dense(&mut dense, n).unwrap();
            assert!(
                relative_error(&dense, &row_major(&want)) < TOLERANCE,
                "dense, n = {n}"
            );
        }
    }

    #[test]
    fn each_appended_row_completes_the_factor_of_the_leading_block() {
        let n = 12;
        let a = random_spd(n, 21);
        let mut l = vec![0.0; packed_len(n).unwrap()];
        for i in 0..n {
            for j in 0..=i {
                l[row_start(i) + j] = a[(i, j)];
            }
            cholesky_append_row(&mut l, i).unwrap();
            let block = a.view((0, 0), (i + 1, i + 1)).into_owned();
            let want = oracle_factor(&block);
            let got = unpack_lower(&l, i + 1);
            assert!(relative_error(got.as_slice(), want.as_slice()) < TOLERANCE);
        }
    }

    #[test]
    fn triangular_solves_match_nalgebra() {
        for (n, seed) in SIZES.iter().zip(30..) {
            let n = *n;
            let (_, l) = factored(n, seed);
            let ld = unpack_lower(&l, n);
            let b = random_vector(n, seed);
            let lower = ld.solve_lower_triangular(&b).unwrap();
            let upper = ld.transpose().solve_upper_triangular(&b).unwrap();
            let dense = row_major(&ld);
            type Solve = fn(&[f64], &[f64], usize, &mut [f64]) -> Result<(), Error>;
            let cases: [(&str, Solve, &DVector<f64>); 3] = [
                ("L x = b", |l, _, n, x| solve_lower(l, n, x), &lower),
                (
                    "Lᵀ x = b",
                    |l, _, n, x| solve_lower_transpose(l, n, x),
                    &upper,
                ),
                (
                    "dense L x = b",
                    |_, d, n, x| solve_lower_dense(d, n, x),
                    &lower,
                ),
            ];
            for (name, solve, want) in cases {
                let mut x = b.as_slice().to_vec();
                solve(&l, &dense, n, &mut x).unwrap();
                assert!(
                    relative_error(&x, want.as_slice()) < TOLERANCE,
                    "{name}, n = {n}"
                );
            }
        }
    }

    #[test]
    fn inverse_via_the_factor_matches_nalgebra() {
        for (n, seed) in SIZES.iter().zip(40..) {
            let n = *n;
            let (a, mut m) = factored(n, seed);
            let mut temp = vec![0.0; n];
            invert_lower_in_place(&mut m, n, &mut temp).unwrap();
            let want = oracle_factor(&a).try_inverse().unwrap();
            let got = unpack_lower(&m, n);
            assert!(
                relative_error(got.as_slice(), want.as_slice()) < TOLERANCE,
                "L⁻¹, n = {n}"
            );
            gram_transpose_in_place(&mut m, n, &mut temp).unwrap();
            let want = a.clone().try_inverse().unwrap();
            let got = DMatrix::from_fn(n, n, |i, j| packed_get(&m, i, j).unwrap());
            assert!(
                relative_error(got.as_slice(), want.as_slice()) < TOLERANCE,
                "A⁻¹, n = {n}"
            );
        }
    }

    #[test]
    fn jacobi_eigenpairs_match_nalgebra() {
        let mut rng = Rng::new(11, 0);
        for n in 1..=7 {
            let a = DMatrix::from_fn(n, n, |_, _| rng.uniform_in(-3.0, 3.0));
            let a = (&a + a.transpose()) * 0.5;
            let mut m = row_major(&a);
            let mut v = vec![0.0; n * n];
            symmetric_eigen(&mut m, &mut v, n);
            let oracle = a.clone().symmetric_eigen();
            let scale = a.amax();
            // Eigenvalues in ascending order, each with its eigenvector
            // (the random spectra are simple, so each is unique up to sign).
            let ours = |k: usize| (m[k * n + k], k);
            let mut mine: Vec<(f64, usize)> = (0..n).map(ours).collect();
            mine.sort_by(|x, y| x.0.total_cmp(&y.0));
            let mut theirs: Vec<(f64, usize)> =
                oracle.eigenvalues.iter().copied().zip(0..).collect();
            theirs.sort_by(|x, y| x.0.total_cmp(&y.0));
            for ((lm, km), (lt, kt)) in mine.into_iter().zip(theirs) {
                assert!((lm - lt).abs() < TOLERANCE * scale, "n = {n}: {lm} vs {lt}");
                let column = DVector::from_fn(n, |i, _| v[i * n + km]);
                let cos = column.dot(&oracle.eigenvectors.column(kt)).abs();
                assert!((cos - 1.0).abs() < 1e-10, "n = {n}: |cos| = {cos}");
            }
        }
    }

    #[test]
    fn a_dense_singular_matrix_is_rescued_by_jitter_and_left_unchanged() {
        // Two identical rows: singular, positive semi-definite.
        let a = [1.0, 1.0, 1.0, 1.0];
        let mut l = [0.0; 4];
        let jitter = cholesky_dense_with_jitter(&a, &mut l, 2).unwrap();
        assert!(jitter > 0.0 && jitter <= 1e-2);
        assert_eq!(a, [1.0, 1.0, 1.0, 1.0]);
        assert_eq!(l[1], 0.0, "the upper triangle is zeroed");
        assert!(cholesky_dense_with_jitter(&[-1.0], &mut l, 1).is_err());
        assert!(cholesky_dense_with_jitter(&a, &mut l[..3], 2).is_err());
    }

    #[test]
    fn the_dense_jitter_is_a_rung_relative_to_the_mean_diagonal() {
        // Singular with mean diagonal 3 (diagonal 2 and 4): the jitter is
        // 1e-10 · 3 · 100^k for some k < 5, as the ladder forms its rungs.
        let a = [2.0, 8f64.sqrt(), 8f64.sqrt(), 4.0];
        let mut l = [0.0; 4];
        let jitter = cholesky_dense_with_jitter(&a, &mut l, 2).unwrap();
        let rungs: Vec<f64> = core::iter::successors(Some(1e-10 * 3.0), |r| Some(100.0 * r))
            .take(5)
            .collect();
        assert!(rungs.contains(&jitter), "{jitter} not in {rungs:?}");
        // A zero matrix has no scale to be relative to: refused, not
        // factorised at the floor.
        assert_eq!(
            cholesky_dense_with_jitter(&[0.0; 4], &mut l, 2),
            Err(Error::NotPositiveDefinite)
        );
    }

    #[test]
    fn dense_buffers_are_checked_against_n_squared_and_longer_ones_accepted() {
        let short = Error::BufferTooSmall {
            required: 4,
            provided: 3,
        };
        let (a, mut l) = ([4.0, 0.0, 0.0, 9.0], [0.0; 5]);
        assert_eq!(cholesky_dense(&mut [4.0, 0.0, 0.0], 2), Err(short));
        assert_eq!(cholesky_dense_with_jitter(&a, &mut l[..3], 2), Err(short));
        assert_eq!(cholesky_dense_with_jitter(&a, &mut l, 2), Ok(1e-10 * 6.5));
        let mut b = [2.0, 3.0, 7.0];
        assert_eq!(solve_lower_dense(&l[..3], 2, &mut b), Err(short));
        let short_b = Err(Error::BufferTooSmall {
            required: 4,
            provided: 1,
        });
        assert_eq!(solve_lower_dense(&l, 2, &mut b[..1]), short_b);
        assert_eq!(b, [2.0, 3.0, 7.0]);
        // Longer than n² and n: the leading parts are used.
        solve_lower_dense(&l, 2, &mut b).unwrap();
        let jittered = |d: f64| libm::sqrt(d + 1e-10 * 6.5);
        assert_eq!(b, [2.0 / jittered(4.0), 3.0 / jittered(9.0), 7.0]);
    }

    #[test]
    fn a_dense_matrix_of_subnormal_variances_is_factorised_at_the_floor_not_looped_on() {
        // The covariance of a GP with σ² = 4.9e-324: 1e-10 × mean diagonal
        // underflows to 0 (the ladder used to multiply 0 by 100 forever).
        let a = [4.9e-324, 4.9e-324, 4.9e-324, 4.9e-324];
        let mut l = [0.0; 4];
        let jitter = cholesky_dense_with_jitter(&a, &mut l, 2).unwrap();
        assert_eq!(jitter, JITTER_FLOOR);
        assert!(l.iter().all(|v| v.is_finite()) && l[0] > 0.0 && l[3] > 0.0);
    }

    #[test]
    fn a_singular_matrix_is_reported_not_factorised() {
        // Rank one: the second pivot is exactly zero.
        let mut l = vec![1.0, 1.0, 1.0];
        assert_eq!(cholesky(&mut l, 2), Err(Error::NotPositiveDefinite));
        let mut l = vec![1.0, f64::NAN, 1.0];
        assert_eq!(cholesky(&mut l, 2), Err(Error::NotPositiveDefinite));
        let mut l = vec![-1.0];
        assert_eq!(cholesky(&mut l, 1), Err(Error::NotPositiveDefinite));
    }

    #[test]
    fn a_pivot_of_exactly_epsilon_times_its_diagonal_is_refused_and_the_next_float_up_kept() {
        // 1 − (1 − ε) and 1 − (1 − 2ε) are exact (Sterbenz).
        assert_eq!(
            pivot_root(1.0, 1.0 - f64::EPSILON),
            Err(Error::NotPositiveDefinite)
        );
        assert_eq!(
            pivot_root(1.0, 1.0 - 2.0 * f64::EPSILON),
            Ok(libm::sqrt(2.0 * f64::EPSILON))
        );
        assert_eq!(pivot_root(4.0, 0.0), Ok(2.0));
        assert_eq!(
            pivot_root(f64::INFINITY, 0.0),
            Err(Error::NotPositiveDefinite)
        );
    }

    #[test]
    fn short_buffers_are_errors_not_panics() {
        let mut l = vec![1.0; 5];
        assert!(matches!(
            cholesky(&mut l, 3),
            Err(Error::BufferTooSmall { required: 6, .. })
        ));
        // Row 2 needs rows 0..=2: 6 entries, named as such.
        assert_eq!(
            cholesky_append_row(&mut l, 2),
            Err(Error::BufferTooSmall {
                required: 6,
                provided: 5
            })
        );
        let mut b = vec![0.0; 2];
        assert!(solve_lower(&l, 3, &mut b).is_err());
        let l6 = vec![1.0; 6];
        assert!(solve_lower_transpose(&l6, 3, &mut b).is_err());
        let mut m = vec![0.0; 5];
        let mut temp = vec![0.0; 3];
        assert!(invert_lower_in_place(&mut m, 3, &mut temp).is_err());
        assert!(gram_transpose_in_place(&mut m, 3, &mut temp).is_err());
        let mut m6 = vec![1.0; 6];
        assert!(invert_lower_in_place(&mut m6, 3, &mut temp[..2]).is_err());
        assert!(gram_transpose_in_place(&mut m6, 3, &mut temp[..2]).is_err());
        assert!(packed_len(usize::MAX).is_none());
        assert_eq!(packed_get(&l6, 9, 9), None);
    }

    /// The rungs a ladder tries when every attempt fails.
    fn rungs_tried(ladder: JitterLadder) -> Vec<f64> {
        let mut tried = Vec::new();
        let r: Result<((), f64), Error> = ladder.climb(|j| {
            tried.push(j);
            Err(Error::NotPositiveDefinite)
        });
        assert_eq!(r, Err(Error::NotPositiveDefinite));
        tried
    }

    #[test]
    fn a_relative_ladder_climbs_by_its_factor_between_its_ends() {
        let tried = rungs_tried(JitterLadder::relative(2.0, 1e-10, 1e-2, 100.0, 5));
        let mut want = vec![2e-10];
        while want.len() < 5 && want[want.len() - 1] * 100.0 <= 2e-2 {
            want.push(want[want.len() - 1] * 100.0);
        }
        assert_eq!(tried, want);
        assert!(tried.len() >= 4);
    }

    #[test]
    fn a_ladder_on_a_subnormal_scale_tries_the_floor_instead_of_stalling_at_zero() {
        // 1e-10 × 4.9e-324 underflows to 0, and 0 × 100 never grows: the
        // rule raises the rung to the floor, and the count bounds it anyway.
        let tried = rungs_tried(JitterLadder::relative(4.9e-324, 1e-10, 1e-2, 100.0, 5));
        assert_eq!(tried, vec![JITTER_FLOOR]);
        let ok = JitterLadder::relative(4.9e-324, 1e-10, 1e-2, 100.0, 5).climb(|j| {
            if j > 0.0 {
                Ok(j)
            } else {
                Err(Error::NotPositiveDefinite)
            }
        });
        assert_eq!(ok, Ok((JITTER_FLOOR, JITTER_FLOOR)));
    }

    #[test]
    fn every_ladder_stops_within_its_bound_whatever_its_fields() {
        for factor in [0.0, 1.0, -3.0, f64::NAN, 1e300, f64::INFINITY] {
            for (first, floor, ceiling) in [
                (0.0, 0.0, f64::INFINITY),
                (f64::NAN, f64::NAN, f64::INFINITY),
                (0.0, 1e-10, f64::MAX),
                (-1.0, -1.0, f64::NAN),
            ] {
                let tried = rungs_tried(JitterLadder {
                    first,
                    floor,
                    factor,
                    ceiling,
                    rungs: u32::MAX,
                });
                assert!(tried.len() <= MAX_JITTER_RUNGS as usize);
                assert!(tried.iter().all(|&j| j >= 0.0));
                // After the first, every rung is at least the floor or not
                // tried at all (a NaN rung stops the climb).
                assert!(tried.iter().skip(1).all(|&j| j >= JITTER_FLOOR));
            }
        }
    }

    #[test]
    fn a_ladder_after_a_rung_starts_at_the_next_one_and_passes_other_errors_on() {
        let ladder = JitterLadder {
            first: 0.0,
            floor: 1e-10,
            factor: 10.0,
            ceiling: 1.5e-2,
            rungs: 10,
        };
        let tried = rungs_tried(ladder);
        assert_eq!(tried.len(), 10);
        assert_eq!((tried[0], tried[1], tried[2]), (0.0, 1e-10, 1e-9));
        assert_eq!(rungs_tried(ladder.after(1e-3)), vec![1e-2]);
        assert!(rungs_tried(ladder.after(1e-2)).is_empty());
        let mut calls = 0;
        let r: Result<((), f64), Error> = ladder.climb(|_| {
            calls += 1;
            Err(Error::NumericalFailure)
        });
        assert_eq!((r, calls), (Err(Error::NumericalFailure), 1));
    }

    #[test]
    fn jacobi_matches_the_closed_form_eigenvalues_of_a_2x2_matrix() {
        // [[a, b], [b, c]]: (a + c)/2 ± √(((a − c)/2)² + b²).
        let (p, b, c) = (2.0, -1.5, -0.5);
        let mut m = [p, b, b, c];
        let mut v = [0.0; 4];
        symmetric_eigen(&mut m, &mut v, 2);
        let r = libm::sqrt(((p - c) / 2.0) * ((p - c) / 2.0) + b * b);
        let (hi, lo) = ((p + c) / 2.0 + r, (p + c) / 2.0 - r);
        let (e0, e1) = (m[0].max(m[3]), m[0].min(m[3]));
        assert!((e0 - hi).abs() < 1e-14 && (e1 - lo).abs() < 1e-14);
    }
}
