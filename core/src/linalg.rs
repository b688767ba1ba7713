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
    let (a, b, c) = (&a[..n], &b[..n], &c[..n]);
    let mut s = [0.0f64; 4];
    let mut t = [0.0f64; 4];
    let mut ca = a.chunks_exact(4);
    let mut cb = b.chunks_exact(4);
    let mut cc = c.chunks_exact(4);
    for ((x, y), z) in (&mut ca).zip(&mut cb).zip(&mut cc) {
        for k in 0..4 {
            s[k] += x[k] * z[k];
            t[k] += y[k] * z[k];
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
    let mut ca = a[..n].chunks_exact(4);
    let mut cb = b.map(|bk| bk[..n].chunks_exact(4));
    let mut acc = [[0.0f64; 4]; K];
    for x in &mut ca {
        for (acc_k, cb_k) in acc.iter_mut().zip(cb.iter_mut()) {
            // Every b_k has n entries, so its chunks end with a's.
            if let Some(y) = cb_k.next() {
                for l in 0..4 {
                    acc_k[l] += x[l] * y[l];
                }
            }
        }
    }
    let mut out = [0.0; K];
    for ((o, acc_k), cb_k) in out.iter_mut().zip(&acc).zip(&cb) {
        let mut tail = 0.0;
        for (x, y) in ca.remainder().iter().zip(cb_k.remainder()) {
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
    let start = row_start(i);
    let (previous, current) = l.split_at_mut(start);
    let row = &mut current[..=i];
    for j in 0..i {
        let lj = &previous[row_start(j)..row_start(j) + j + 1];
        // Multiplying by the reciprocal keeps the division off the chain
        // of dependent entries.
        let inv = 1.0 / lj[j];
        row[j] = (row[j] - dot(&row[..j], &lj[..j])) * inv;
    }
    row[i] = pivot_root(row[i], dot(&row[..i], &row[..i]))?;
    Ok(())
}

/// Cholesky factor of the packed n × n matrix in `l`, in place. Rows are
/// formed two at a time (each row of L_j is then read once for both), with
/// every entry summed exactly as [`cholesky_append_row`] sums it, so the
/// result is bit-identical to n row appends. On error the contents are
/// unspecified.
pub fn cholesky(l: &mut [f64], n: usize) -> Result<(), Error> {
    check_packed(l.len(), n)?;
    let mut i = 0;
    // Bound: i rises by two up to n.
    while i + 1 < n {
        let start = row_start(i);
        let (previous, current) = l.split_at_mut(start);
        let (ri, ri1) = current.split_at_mut(i + 1);
        let ri1 = &mut ri1[..i + 2];
        for j in 0..i {
            let lj = &previous[row_start(j)..row_start(j) + j + 1];
            let inv = 1.0 / lj[j];
            let (s1, s2) = dot2(&ri[..j], &ri1[..j], &lj[..j]);
            ri[j] = (ri[j] - s1) * inv;
            ri1[j] = (ri1[j] - s2) * inv;
        }
        ri[i] = pivot_root(ri[i], dot(&ri[..i], &ri[..i]))?;
        ri1[i] = (ri1[i] - dot(&ri1[..i], &ri[..i])) * (1.0 / ri[i]);
        ri1[i + 1] = pivot_root(ri1[i + 1], dot(&ri1[..i + 1], &ri1[..i + 1]))?;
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
    for i in 0..n {
        let row = &l[row_start(i)..row_start(i) + i + 1];
        b[i] = (b[i] - dot(&row[..i], &b[..i])) / row[i];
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
    for i in 0..n {
        let row = &l[row_start(i)..row_start(i) + i + 1];
        let s = dots(&row[..i], [&b0[..i], &b1[..i], &b2[..i], &b3[..i]]);
        b0[i] = (b0[i] - s[0]) / row[i];
        b1[i] = (b1[i] - s[1]) / row[i];
        b2[i] = (b2[i] - s[2]) / row[i];
        b3[i] = (b3[i] - s[3]) / row[i];
    }
    Ok(())
}

/// Solves Lᵀ x = b in place (back substitution, column-oriented so that the
/// packed rows are read contiguously).
pub fn solve_lower_transpose(l: &[f64], n: usize, b: &mut [f64]) -> Result<(), Error> {
    check_packed(l.len(), n)?;
    check_vector(b.len(), n)?;
    for i in (0..n).rev() {
        let row = &l[row_start(i)..row_start(i) + i + 1];
        let xi = b[i] / row[i];
        b[i] = xi;
        axpy(-xi, &row[..i], &mut b[..i]);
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
        let start = row_start(i);
        let (previous, current) = l.split_at_mut(start);
        let row = &mut current[..=i];
        temp[..i].copy_from_slice(&row[..i]);
        let inv = 1.0 / row[i];
        row.iter_mut().for_each(|v| *v = 0.0);
        // Rows k and k + 1 together over their common prefix 0..=k.
        let mut k = 0;
        // Bound: k rises by two up to i.
        while k + 1 < i {
            let mk = &previous[row_start(k)..row_start(k) + k + 1];
            let mk1 = &previous[row_start(k + 1)..row_start(k + 1) + k + 2];
            axpy2(temp[k], mk, temp[k + 1], mk1, &mut row[..=k]);
            row[k + 1] += temp[k + 1] * mk1[k + 1];
            k += 2;
        }
        if k < i {
            let mk = &previous[row_start(k)..row_start(k) + k + 1];
            axpy(temp[k], mk, &mut row[..=k]);
        }
        row[..i].iter_mut().for_each(|v| *v *= -inv);
        row[i] = inv;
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
        let acc = &mut temp[..=i];
        acc.iter_mut().for_each(|v| *v = 0.0);
        let mut k = i;
        // Bound: k rises by two up to n.
        while k + 1 < n {
            let mk = &m[row_start(k)..row_start(k) + k + 1];
            let mk1 = &m[row_start(k + 1)..row_start(k + 1) + k + 2];
            axpy2(mk[i], &mk[..=i], mk1[i], &mk1[..=i], acc);
            k += 2;
        }
        if k < n {
            let mk = &m[row_start(k)..row_start(k) + k + 1];
            axpy(mk[i], &mk[..=i], acc);
        }
        m[row_start(i)..row_start(i) + i + 1].copy_from_slice(acc);
    }
    Ok(())
}

/// Entry (i, j) of a packed symmetric matrix (either triangle).
#[inline]
pub fn packed_get(a: &[f64], i: usize, j: usize) -> Option<f64> {
    let (r, c) = if j <= i { (i, j) } else { (j, i) };
    a.get(row_start(r).checked_add(c)?).copied()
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
    let (Some(a), Some(v)) = (a.get_mut(..n * n), v.get_mut(..n * n)) else {
        return;
    };
    for i in 0..n {
        for j in 0..n {
            v[i * n + j] = if i == j { 1.0 } else { 0.0 };
        }
    }
    for _ in 0..MAX_SWEEPS {
        let mut off = 0.0;
        let mut total = 0.0;
        for i in 0..n {
            for j in 0..n {
                let x = a[i * n + j] * a[i * n + j];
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
                let apq = a[p * n + q];
                if apq == 0.0 {
                    continue;
                }
                let tau = (a[q * n + q] - a[p * n + p]) / (2.0 * apq);
                let t = if tau >= 0.0 {
                    1.0 / (tau + libm::hypot(1.0, tau))
                } else {
                    -1.0 / (-tau + libm::hypot(1.0, tau))
                };
                let c = 1.0 / libm::sqrt(1.0 + t * t);
                let s = t * c;
                // A ← Jᵀ A J: columns p, q, then rows p, q.
                for k in 0..n {
                    let (akp, akq) = (a[k * n + p], a[k * n + q]);
                    a[k * n + p] = c * akp - s * akq;
                    a[k * n + q] = s * akp + c * akq;
                }
                for k in 0..n {
                    let (apk, aqk) = (a[p * n + k], a[q * n + k]);
                    a[p * n + k] = c * apk - s * aqk;
                    a[q * n + k] = s * apk + c * aqk;
                }
                // Exact zero where rounding left a trace.
                a[p * n + q] = 0.0;
                a[q * n + p] = 0.0;
                for k in 0..n {
                    let (vkp, vkq) = (v[k * n + p], v[k * n + q]);
                    v[k * n + p] = c * vkp - s * vkq;
                    v[k * n + q] = s * vkp + c * vkq;
                }
            }
        }
    }
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)]
mod tests {
    use super::*;
    use crate::random::Rng;
    use std::vec;
    use std::vec::Vec;

    /// A random SPD matrix B Bᵀ + n I as dense rows.
    fn random_spd(n: usize, seed: u64) -> Vec<Vec<f64>> {
        let mut rng = Rng::new(seed, 0);
        let b: Vec<Vec<f64>> = (0..n)
            .map(|_| (0..n).map(|_| rng.normal()).collect())
            .collect();
        (0..n)
            .map(|i| {
                (0..n)
                    .map(|j| {
                        let s: f64 = (0..n).map(|k| b[i][k] * b[j][k]).sum();
                        s + if i == j { n as f64 } else { 0.0 }
                    })
                    .collect()
            })
            .collect()
    }

    fn pack(a: &[Vec<f64>]) -> Vec<f64> {
        let mut p = Vec::new();
        for (i, row) in a.iter().enumerate() {
            p.extend_from_slice(&row[..=i]);
        }
        p
    }

    fn unpack_lower(p: &[f64], n: usize) -> Vec<Vec<f64>> {
        (0..n)
            .map(|i| {
                (0..n)
                    .map(|j| if j <= i { p[row_start(i) + j] } else { 0.0 })
                    .collect()
            })
            .collect()
    }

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
            let mut l = pack(&random_spd(n, seed));
            cholesky(&mut l, n).unwrap();
            let mut rng = Rng::new(seed, 1);
            let rhs: Vec<Vec<f64>> = (0..4)
                .map(|_| (0..n).map(|_| rng.normal()).collect())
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
    fn factor_times_its_transpose_reproduces_the_matrix() {
        for (n, seed) in [(1, 1), (2, 2), (7, 3), (40, 4)] {
            let a = random_spd(n, seed);
            let mut l = pack(&a);
            cholesky(&mut l, n).unwrap();
            let ld = unpack_lower(&l, n);
            let scale = a.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
            for i in 0..n {
                for j in 0..n {
                    let s: f64 = (0..n).map(|k| ld[i][k] * ld[j][k]).sum();
                    // Backward error of Cholesky: O(n ε ‖A‖).
                    assert!((s - a[i][j]).abs() <= 1e-13 * scale, "{n}: ({i},{j})");
                }
            }
        }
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
                inc[row_start(i)..row_start(i) + i + 1].copy_from_slice(&a[i][..=i]);
                cholesky_append_row(&mut inc, i).unwrap();
            }
            let fb: Vec<u64> = full.iter().map(|v| v.to_bits()).collect();
            let ib: Vec<u64> = inc.iter().map(|v| v.to_bits()).collect();
            assert_eq!(fb, ib, "n = {n}");
        }
    }

    #[test]
    fn triangular_solves_invert_the_products() {
        let n = 25;
        let a = random_spd(n, 5);
        let mut l = pack(&a);
        cholesky(&mut l, n).unwrap();
        let ld = unpack_lower(&l, n);
        let mut rng = Rng::new(6, 0);
        let x: Vec<f64> = (0..n).map(|_| rng.normal()).collect();
        // b = L x, then solve L x' = b.
        let mut b: Vec<f64> = (0..n)
            .map(|i| (0..n).map(|k| ld[i][k] * x[k]).sum())
            .collect();
        solve_lower(&l, n, &mut b).unwrap();
        for i in 0..n {
            assert!((b[i] - x[i]).abs() < 1e-12, "forward {i}");
        }
        // b = Lᵀ x, then solve Lᵀ x' = b.
        let mut b: Vec<f64> = (0..n)
            .map(|i| (0..n).map(|k| ld[k][i] * x[k]).sum())
            .collect();
        solve_lower_transpose(&l, n, &mut b).unwrap();
        for i in 0..n {
            assert!((b[i] - x[i]).abs() < 1e-12, "backward {i}");
        }
    }

    #[test]
    fn inverse_gram_is_the_inverse_of_the_matrix() {
        let n = 20;
        let a = random_spd(n, 8);
        let mut l = pack(&a);
        cholesky(&mut l, n).unwrap();
        let mut temp = vec![0.0; n];
        let mut inv = l.clone();
        invert_lower_in_place(&mut inv, n, &mut temp).unwrap();
        // M L = I for the triangular inverse alone.
        let ld = unpack_lower(&l, n);
        let md = unpack_lower(&inv, n);
        for i in 0..n {
            for j in 0..n {
                let s: f64 = (0..n).map(|k| md[i][k] * ld[k][j]).sum();
                let e = if i == j { 1.0 } else { 0.0 };
                assert!((s - e).abs() < 1e-12, "M L ({i},{j}): {s}");
            }
        }
        gram_transpose_in_place(&mut inv, n, &mut temp).unwrap();
        for i in 0..n {
            for j in 0..n {
                let s: f64 = (0..n)
                    .map(|k| a[i][k] * packed_get(&inv, k, j).unwrap())
                    .sum();
                let e = if i == j { 1.0 } else { 0.0 };
                assert!((s - e).abs() < 1e-12, "({i},{j}): {s}");
            }
        }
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
    fn short_buffers_are_errors_not_panics() {
        let mut l = vec![1.0; 5];
        assert!(matches!(
            cholesky(&mut l, 3),
            Err(Error::BufferTooSmall { required: 6, .. })
        ));
        assert!(cholesky_append_row(&mut l, 2).is_err());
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
    fn jacobi_diagonalises_random_symmetric_matrices_to_1e_12() {
        let mut rng = Rng::new(11, 0);
        for n in 1..=7 {
            let mut a = vec![0.0; n * n];
            for i in 0..n {
                for j in 0..=i {
                    let x = rng.uniform_in(-3.0, 3.0);
                    a[i * n + j] = x;
                    a[j * n + i] = x;
                }
            }
            let original = a.clone();
            let mut v = vec![0.0; n * n];
            symmetric_eigen(&mut a, &mut v, n);
            let scale = original.iter().fold(0.0f64, |m, x| m.max(x.abs()));
            for i in 0..n {
                for j in 0..n {
                    // V Λ Vᵀ = A and Vᵀ V = I, entry by entry.
                    let rebuilt: f64 = (0..n)
                        .map(|k| v[i * n + k] * a[k * n + k] * v[j * n + k])
                        .sum();
                    assert!(
                        (rebuilt - original[i * n + j]).abs() < 1e-12 * scale,
                        "n={n}"
                    );
                    let gram: f64 = (0..n).map(|k| v[k * n + i] * v[k * n + j]).sum();
                    let eye = if i == j { 1.0 } else { 0.0 };
                    assert!((gram - eye).abs() < 1e-12, "n={n}");
                    if i != j {
                        assert!(a[i * n + j].abs() < 1e-12 * scale);
                    }
                }
            }
        }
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
