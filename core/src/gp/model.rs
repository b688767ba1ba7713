//! The GP model: storage layout, observations, factor and predictions.
//!
//! Posterior (Rasmussen & Williams 2006, Alg. 2.1, in standardised units):
//! with L Lᵀ = K + (σ_n² + jitter) I, z = L⁻¹ ỹ and w(x) = L⁻¹ k(X, x),
//! μ(x) = w(x)·z and cov(a, b) = k(a, b) − w(a)·w(b).

use super::{
    DEFAULT_LENGTH_SCALE, DEFAULT_NOISE_VARIANCE, DEFAULT_SIGNAL_VARIANCE, GpConfig,
    Hyperparameters, MAX_DIM, MAX_JITTER, MIN_ESCALATED_JITTER, ValidGpConfig,
    validate_hyperparameters,
};
use crate::Error;
use crate::Posterior;
use crate::kernel::Kernel;
use crate::linalg::{
    self, JitterLadder, cholesky_append_row, dot, dots, packed_len, solve_lower,
    solve_lower_transpose, solve_lower4,
};
use crate::plan::{Arena, Plan, regions};
use crate::random::Rng;
use crate::slices::{copy, head, head_mut, row, rows, rows_mut};

mod sealed {
    pub trait Sealed {}
    impl Sealed for &mut [f64] {}
    impl<const N: usize> Sealed for [f64; N] {}
}

/// Backing store of a [`GpModel`]: a borrowed slice or an owned array. Sealed,
/// so its length cannot change behind the model's back.
pub trait Storage: sealed::Sealed + Sync {
    /// The whole store.
    fn slice(&self) -> &[f64];
    /// The whole store, writable.
    fn slice_mut(&mut self) -> &mut [f64];
}

impl Storage for &mut [f64] {
    fn slice(&self) -> &[f64] {
        self
    }
    fn slice_mut(&mut self) -> &mut [f64] {
        self
    }
}

impl<const N: usize> Storage for [f64; N] {
    fn slice(&self) -> &[f64] {
        self
    }
    fn slice_mut(&mut self) -> &mut [f64] {
        self
    }
}

/// A GP whose storage is borrowed from a caller buffer of f64.
pub type Gp<'a> = GpModel<&'a mut [f64]>;
/// A GP owning an array of N f64 (N ≥ `required_len`), for Rust users.
pub type OwnedGp<const N: usize> = GpModel<[f64; N]>;

/// The model's buffer plan for a configuration: capacity × d inputs in user
/// units and in the unit box, capacity outputs y and entries of z = L⁻¹ỹ,
/// and the packed capacity × capacity factor L.
#[derive(Clone, Copy, Debug)]
pub(super) struct Layout {
    capacity: usize,
    dim: usize,
}

impl Layout {
    pub(super) fn of(config: &GpConfig) -> Self {
        Self {
            capacity: config.capacity,
            dim: config.dim,
        }
    }
}

regions! {
    /// The buffer's regions (see [`Layout`]).
    #[derive(Clone, Copy, Default)]
    pub(super) struct Regions<R> = Layout |plan, a|
        let cap = plan.capacity;
    {
        pub x_user: R = a.take_matrix(cap, plan.dim)?,
        pub x_unit: R = a.take_matrix(cap, plan.dim)?,
        pub y: R = a.take(cap)?,
        pub z: R = a.take(cap)?,
        pub l: R = a.take(packed_len(cap).unwrap_or(usize::MAX))?,
    }
}

/// Writable views of the buffer's parts.
pub(super) type Parts<'b> = Regions<&'b mut [f64]>;
/// Shared views of the buffer's parts.
pub(super) type View<'b> = Regions<&'b [f64]>;

/// A Gaussian process over a fixed-capacity buffer (see the module docs).
pub struct GpModel<S: Storage> {
    pub(super) config: GpConfig,
    pub(super) storage: S,
    pub(super) len: usize,
    /// Unit-box length scales, standardised signal variance.
    pub(super) kernel: Kernel,
    /// Unit-box length scales (kept as given, so they round-trip exactly).
    pub(super) length_scales: [f64; MAX_DIM],
    /// Standardised noise variance.
    pub(super) noise: f64,
    pub(super) jitter: f64,
    pub(super) y_mean: f64,
    pub(super) y_scale: f64,
}

/// The GP's jitter ladder in standardised units ([`JitterLadder`], the
/// crate's one escalation rule): from `base` (the configured jitter, which
/// may be 0), raised to `MIN_ESCALATED_JITTER`, ×10 per rung, up to
/// `MAX_JITTER` (×1.5: the products of ten are inexact). At most ten
/// factorisations: the base, then 1e-10, 1e-9, …, 1e-2.
pub(super) fn ladder(base: f64) -> JitterLadder {
    JitterLadder {
        first: base,
        floor: MIN_ESCALATED_JITTER,
        factor: 10.0,
        ceiling: 1.5 * MAX_JITTER,
        rungs: 10,
    }
}

/// Row i of K + (σ_n² + jitter) I into `row[..=i]`; the one place kernel
/// rows are formed, so incremental and full factors see identical inputs.
#[inline]
pub(super) fn kernel_row(
    kernel: &Kernel,
    diagonal_extra: f64,
    x_unit: &[f64],
    dim: usize,
    i: usize,
    row: &mut [f64],
) {
    let input = |j: usize| x_unit.get(j * dim..(j + 1) * dim).unwrap_or_default();
    let xi = input(i);
    for (j, r) in row.iter_mut().take(i).enumerate() {
        *r = kernel.value(xi, input(j));
    }
    if let Some(r) = row.get_mut(i) {
        *r = kernel.value(xi, xi) + diagonal_extra;
    }
}

/// Factorises the n × n kernel matrix row by row along `ladder`; returns
/// the jitter that succeeded.
pub(super) fn factorise(
    kernel: &Kernel,
    noise: f64,
    x_unit: &[f64],
    dim: usize,
    n: usize,
    l: &mut [f64],
    ladder: JitterLadder,
) -> Result<f64, Error> {
    let ((), jitter) =
        ladder.climb(|jitter| factorise_at(kernel, noise + jitter, x_unit, dim, n, l))?;
    Ok(jitter)
}

fn factorise_at(
    kernel: &Kernel,
    diagonal_extra: f64,
    x_unit: &[f64],
    dim: usize,
    n: usize,
    l: &mut [f64],
) -> Result<(), Error> {
    for i in 0..n {
        let start = i * (i + 1) / 2;
        let provided = l.len();
        let row = l.get_mut(start..=start + i).ok_or(Error::BufferTooSmall {
            required: start + i + 1,
            provided,
        })?;
        kernel_row(kernel, diagonal_extra, x_unit, dim, i, row);
    }
    // Bit-identical to appending the rows one by one (see `linalg::cholesky`).
    linalg::cholesky(l, n)
}

/// What a factor is of: L Lᵀ = K + (σ_n² + jitter) I under `kernel`
/// (docs/algorithm.md §2.3).
#[derive(Clone, Copy)]
struct Factored<'k> {
    kernel: &'k Kernel,
    noise: f64,
    jitter: f64,
}

impl Factored<'_> {
    /// Recomputes the n-row factor in `l`: the computation that made it,
    /// so the same bits.
    fn rebuild(&self, x_unit: &[f64], dim: usize, n: usize, l: &mut [f64]) -> Result<(), Error> {
        factorise_at(self.kernel, self.noise + self.jitter, x_unit, dim, n, l)
    }

    /// Stage of `add`: grows the n-row factor by the row of input n
    /// (Cholesky–Banachiewicz, one row in O(n²), docs/algorithm.md §2.3)
    /// or, if its pivot fails, refactorises all n + 1 rows along the jitter
    /// ladder above the current jitter. Returns the new factor's jitter and
    /// whether the row was appended (the first n rows are then untouched).
    /// On error the n-row factor is rebuilt.
    fn grow(
        &self,
        base: f64,
        x_unit: &[f64],
        dim: usize,
        n: usize,
        l: &mut [f64],
    ) -> Result<(f64, bool), Error> {
        let start = n * (n + 1) / 2;
        let row = l.get_mut(start..=start + n).ok_or(out_of_layout())?;
        kernel_row(self.kernel, self.noise + self.jitter, x_unit, dim, n, row);
        if cholesky_append_row(l, n).is_ok() {
            return Ok((self.jitter, true));
        }
        let escalation = ladder(base).after(self.jitter);
        match factorise(self.kernel, self.noise, x_unit, dim, n + 1, l, escalation) {
            Ok(jitter) => Ok((jitter, false)),
            Err(e) => {
                self.rebuild(x_unit, dim, n, l)?;
                Err(e)
            }
        }
    }

    /// Puts back the n-observation state after a failed step: the factor
    /// rebuilt when `refactor`, then z from the first n stored outputs
    /// under `standardisation`.
    fn restore(
        &self,
        parts: &mut Parts<'_>,
        dim: usize,
        n: usize,
        standardisation: (f64, f64),
        refactor: bool,
    ) -> Result<(), Error> {
        if refactor {
            self.rebuild(parts.x_unit, dim, n, parts.l)?;
        }
        let y = parts.y.iter().copied();
        solve_z(parts.l, n, parts.z, y, standardisation)
    }
}

/// Stage of `add`: the standardisation (ȳ, σ_y) of the outputs after the
/// step (docs/algorithm.md §2.2). Err(RewardRange) when a standardised
/// output is not finite, which only centred outputs (fixed
/// hyperparameters) can be.
fn standardisation_of_step(
    mut outputs: impl Iterator<Item = f64> + Clone,
    fixed: bool,
) -> Result<(f64, f64), Error> {
    let (mean, scale) = standardisation(outputs.clone(), fixed).ok_or(Error::NumericalFailure)?;
    if outputs.any(|v| !standardised(v, mean, scale).is_finite()) {
        return Err(Error::RewardRange);
    }
    Ok((mean, scale))
}

/// z = L⁻¹ỹ (docs/algorithm.md §2.3) into `z[..n]`, ỹ the first n
/// `outputs` standardised by (ȳ, σ_y). Err(NumericalFailure) when ỹ or z
/// is not finite.
fn solve_z(
    l: &[f64],
    n: usize,
    z: &mut [f64],
    outputs: impl Iterator<Item = f64>,
    (mean, scale): (f64, f64),
) -> Result<(), Error> {
    let z = z.get_mut(..n).ok_or(out_of_layout())?;
    for (zi, yi) in z.iter_mut().zip(outputs) {
        *zi = standardised(yi, mean, scale);
    }
    if z.iter().any(|v| !v.is_finite()) {
        return Err(Error::NumericalFailure);
    }
    solve_lower(l, n, z)?;
    if z.iter().any(|v| !v.is_finite()) {
        return Err(Error::NumericalFailure);
    }
    Ok(())
}

/// Output centring and scaling of y: the population mean ȳ and standard
/// deviation σ_y, σ_y replaced by 1 when `fixed` or when all values are
/// equal.
///
/// Both are computed on the values scaled by 2⁻ᵉ, 2ᵉ the binary order of
/// max |y| (`libm::frexp`), and scaled back: multiplying by a power of two
/// is exact, so the bits are those of the unscaled two-pass formulas
/// whenever those do not overflow (values more than 2¹⁰²² times smaller
/// than the largest aside, which scaling flushes towards 0 but which add
/// nothing at the largest value's precision), while Σy and Σ(y − ȳ)² of the
/// scaled values stay below 4n: every finite y is accepted, and |ȳ| and σ_y
/// are at most max |y|. None only if that somehow fails. Each pass walks a
/// clone of `y`, in order.
pub(crate) fn standardisation(
    y: impl Iterator<Item = f64> + Clone,
    fixed: bool,
) -> Option<(f64, f64)> {
    let count = y.clone().count();
    if count == 0 {
        return Some((0.0, 1.0));
    }
    let largest = y.clone().fold(0.0f64, |m, v| m.max(libm::fabs(v)));
    let e = libm::frexp(largest).1;
    let n = count as f64;
    let mean = y.clone().map(|v| libm::scalbn(v, -e)).sum::<f64>() / n;
    if !mean.is_finite() {
        return None;
    }
    if fixed {
        return Some((libm::scalbn(mean, e), 1.0));
    }
    let squares = y
        .map(|v| {
            let d = libm::scalbn(v, -e) - mean;
            d * d
        })
        .sum::<f64>();
    let std = libm::scalbn(libm::sqrt(squares / n), e);
    if !std.is_finite() {
        return None;
    }
    Some((libm::scalbn(mean, e), if std > 0.0 { std } else { 1.0 }))
}

/// ỹ = (y − ȳ) / σ_y, computed on the three values scaled by 2⁻ᵉ, 2ᵉ the
/// binary order of σ_y: the same bits as the plain formula where that does
/// not overflow, and finite for every finite y when σ_y is the population
/// standard deviation (|ỹ| ≤ √n). With fixed hyperparameters σ_y = 1 and ỹ
/// overflows when |y − ȳ| exceeds f64::MAX.
pub(super) fn standardised(y: f64, mean: f64, scale: f64) -> f64 {
    let e = libm::frexp(scale).1;
    (libm::scalbn(y, -e) - libm::scalbn(mean, -e)) / libm::scalbn(scale, -e)
}

impl<S: Storage> GpModel<S> {
    /// Number of f64 the storage needs for `config`; validates the config.
    pub fn required_len(config: &GpConfig) -> Result<usize, Error> {
        Self::valid_len(&config.check()?)
    }

    /// [`Self::required_len`] of a configuration validated already.
    pub(crate) fn valid_len(valid: &ValidGpConfig) -> Result<usize, Error> {
        match Layout::of(valid.config()).required_len() {
            // Saturated: no buffer has that length.
            usize::MAX => Err(Error::InvalidConfig("capacity")),
            len => Ok(len),
        }
    }

    /// A model without observations over `storage` (at least
    /// [`Self::required_len`] long), with the configured or default
    /// hyperparameters.
    pub fn new(config: &GpConfig, storage: S) -> Result<Self, Error> {
        Self::over(&config.check()?, storage)
    }

    /// [`Self::new`] of a configuration validated already.
    pub(crate) fn over(valid: &ValidGpConfig, storage: S) -> Result<Self, Error> {
        let config = valid.config();
        let required = Self::valid_len(valid)?;
        let provided = storage.slice().len();
        if provided < required {
            return Err(Error::BufferTooSmall { required, provided });
        }
        let mut length_scales = [0.0; MAX_DIM];
        let (signal, noise) = match &config.initial {
            Some(h) => {
                length_scales = unit_length_scales(config, h);
                (h.signal_variance, h.noise_variance)
            }
            None => {
                for l in length_scales.iter_mut().take(config.dim) {
                    *l = DEFAULT_LENGTH_SCALE;
                }
                (DEFAULT_SIGNAL_VARIANCE, DEFAULT_NOISE_VARIANCE)
            }
        };
        let kernel =
            kernel_from(config, &length_scales, signal).ok_or(Error::InvalidConfig("initial"))?;
        Ok(Self {
            config: *config,
            storage,
            len: 0,
            kernel,
            length_scales,
            noise,
            jitter: config.fit.jitter,
            y_mean: 0.0,
            y_scale: 1.0,
        })
    }

    /// The configuration the model was made with.
    pub fn config(&self) -> &GpConfig {
        &self.config
    }

    /// Number of observations.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether no observation is held.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Largest number of observations.
    pub fn capacity(&self) -> usize {
        self.config.capacity
    }

    /// Diagonal jitter (standardised units) in the current factor; it rises
    /// along 1e-10, 1e-9, … ≤ `MAX_JITTER` when a factorisation fails, and
    /// restarts from the configured base on every full refactorisation.
    pub fn jitter(&self) -> f64 {
        self.jitter
    }

    /// The buffer's regions, read-only. `new` checked the storage against
    /// the plan and `Storage` cannot change its length, so the regions are
    /// whole; were they not, they would be empty (and errors downstream).
    #[inline]
    pub(super) fn view(&self) -> View<'_> {
        Layout::of(&self.config)
            .view(self.storage.slice())
            .unwrap_or_default()
    }

    /// Input of observation i in user units.
    pub fn input(&self, i: usize) -> Option<&[f64]> {
        if i >= self.len {
            return None;
        }
        let d = self.config.dim;
        self.view().x_user.get(i * d..(i + 1) * d)
    }

    /// Output of observation i in user units.
    pub fn output(&self, i: usize) -> Option<f64> {
        if i >= self.len {
            return None;
        }
        self.view().y.get(i).copied()
    }

    /// Current output centring and scale: ỹ = (y − mean) / scale.
    pub fn output_standardisation(&self) -> (f64, f64) {
        (self.y_mean, self.y_scale)
    }

    /// Maps `x` (user units) into the unit box after checking length,
    /// finiteness and bounds.
    pub(super) fn to_unit(&self, x: &[f64]) -> Result<[f64; MAX_DIM], Error> {
        let d = self.config.dim_in_range();
        if x.len() != d {
            return Err(Error::DimensionMismatch {
                expected: d,
                found: x.len(),
            });
        }
        let mut u = [0.0; MAX_DIM];
        for (i, (ui, &xi)) in u.iter_mut().zip(x).enumerate() {
            if !xi.is_finite() {
                return Err(Error::NonFinite);
            }
            let (lower, upper) = bounds(&self.config, i);
            if xi < lower || xi > upper {
                return Err(Error::OutOfBounds);
            }
            *ui = unit(&self.config, i, xi);
        }
        Ok(u)
    }

    /// Adds the observation (x, y): validates, appends one row to the
    /// factor (O(n²)) and refreshes the standardisation and z = L⁻¹ỹ (O(n²)).
    /// If the row fails, the whole factor is rebuilt along the jitter ladder.
    ///
    /// Every finite y is accepted (see [`standardisation`]). Errors, with the
    /// model unchanged: `CapacityExhausted`, wrong length, `NonFinite`,
    /// `OutOfBounds`, `NotPositiveDefinite` beyond `MAX_JITTER`, and with
    /// `fit.fixed` (outputs only centred) `RewardRange` when some |y − ȳ|
    /// or some entry of z = L⁻¹ỹ exceeds f64::MAX (`NumericalFailure` for
    /// the latter without `fit.fixed`).
    pub fn add(&mut self, x: &[f64], y: f64) -> Result<(), Error> {
        self.add_revising(x, y, |_| None)
    }

    /// [`Self::add`], revising earlier outputs in the same step: observation
    /// i < `len()` gets output v where `revised(i)` is Some(v) (the engine's
    /// imputed rewards of failed trials). The factor depends on the inputs
    /// only, so a revision costs O(n) on top of `add`'s O(n²): the
    /// standardisation and z = L⁻¹ỹ are recomputed from every output anyway.
    /// Errors as `add` (a revised value that is not finite: `NonFinite`),
    /// checked before anything is written: the model, revised outputs
    /// included, is unchanged on error.
    pub(crate) fn add_revising(
        &mut self,
        x: &[f64],
        y: f64,
        revised: impl Fn(usize) -> Option<f64>,
    ) -> Result<(), Error> {
        let u = self.to_unit(x)?;
        let n = self.len;
        if !y.is_finite() || (0..n).any(|i| revised(i).is_some_and(|v| !v.is_finite())) {
            return Err(Error::NonFinite);
        }
        if n >= self.config.capacity {
            return Err(Error::CapacityExhausted);
        }
        let d = self.config.dim_in_range();
        let (fixed, base) = (self.config.fit.fixed, self.config.fit.jitter);
        let before = (self.y_mean, self.y_scale);
        let factored = Factored {
            kernel: &self.kernel,
            noise: self.noise,
            jitter: self.jitter,
        };
        let mut parts = Layout::of(&self.config).carve(self.storage.slice_mut())?;
        let revised = &revised;
        // The outputs after the step, read without writing any.
        let outputs = parts
            .y
            .iter()
            .take(n)
            .enumerate()
            .map(|(i, &v)| revised(i).unwrap_or(v))
            .chain([y]);
        let after = standardisation_of_step(outputs.clone(), fixed)?;
        let (Some(x_user), Some(x_unit)) = (
            parts.x_user.get_mut(n * d..(n + 1) * d),
            parts.x_unit.get_mut(n * d..(n + 1) * d),
        ) else {
            return Err(out_of_layout());
        };
        copy(x_user, x);
        copy(x_unit, &u);
        let (jitter, appended) = factored.grow(base, parts.x_unit, d, n, parts.l)?;
        // z = L⁻¹ỹ before any output is written: its solve can overflow
        // where every ỹ is finite (centred outputs near f64::MAX apart at
        // close inputs), and then the previous factor and z come back.
        if let Err(e) = solve_z(parts.l, n + 1, parts.z, outputs, after) {
            factored.restore(&mut parts, d, n, before, !appended)?;
            return Err(match e {
                Error::NumericalFailure if fixed => Error::RewardRange,
                e => e,
            });
        }
        for (i, yi) in parts.y.iter_mut().take(n + 1).enumerate() {
            if i == n {
                *yi = y;
            } else if let Some(v) = revised(i) {
                *yi = v;
            }
        }
        self.len = n + 1;
        self.jitter = jitter;
        (self.y_mean, self.y_scale) = after;
        Ok(())
    }

    /// Posterior mean and latent variance (without noise) at `x`, in user
    /// units. `scratch` holds at least `len()` f64.
    ///
    /// Err(NumericalFailure) when either is not finite in user units (a
    /// variance beyond f64::MAX: rewards of order 1e154 and above).
    pub fn predict(&self, x: &[f64], scratch: &mut [f64]) -> Result<(f64, f64), Error> {
        let u = self.to_unit(x)?;
        let (mean, var) = self.predict_unit(&u, scratch)?;
        finite2(
            self.y_mean + self.y_scale * mean,
            times_square(var, self.y_scale),
        )
    }

    /// The mean's weights α = L⁻ᵀ z = (K + σ_n² I)⁻¹ ỹ (Rasmussen & Williams
    /// 2006, Alg. 2.1, line 3) into `alpha[..len()]`, O(n²); with them
    /// [`Self::mean_with_gradient`] costs O(n d) per point instead of the
    /// O(n²) solve of [`Self::predict`]. Valid until the model changes (an
    /// `add` or new hyperparameters). Errors: `alpha` shorter than `len()`
    /// (`BufferTooSmall`), with `alpha` untouched.
    pub fn mean_weights(&self, alpha: &mut [f64]) -> Result<(), Error> {
        let n = self.len;
        let alpha = prefix_mut(alpha, n)?;
        let view = self.view();
        copy(alpha, view.z);
        solve_lower_transpose(view.l, n, alpha)
    }

    /// Posterior mean μ(x) = mean + scale · Σ_i α_i k(x, x_i) in user units,
    /// and its gradient ∂μ/∂x_j = scale · Σ_i α_i ∂k(x, x_i)/∂x_j (user
    /// units, the chain rule through the unit box) written to
    /// `gradient[..dim]`, from weights `alpha` that [`Self::mean_weights`]
    /// wrote for the model as it is. O(n d).
    ///
    /// Errors, with `gradient` untouched: `x` of the wrong length, not
    /// finite or outside the box; `alpha` shorter than `len()`
    /// (`BufferTooSmall`); `gradient` shorter than `dim`.
    pub fn mean_with_gradient(
        &self,
        alpha: &[f64],
        x: &[f64],
        gradient: &mut [f64],
    ) -> Result<f64, Error> {
        let u = self.to_unit(x)?;
        let (n, d) = (self.len, self.config.dim_in_range());
        check_len(alpha.len(), n)?;
        if gradient.len() < d {
            return Err(Error::DimensionMismatch {
                expected: d,
                found: gradient.len(),
            });
        }
        let view = self.view();
        let mut sum = 0.0;
        let mut total = [0.0; MAX_DIM];
        let mut g = [0.0; MAX_DIM];
        for (a, xi) in alpha.iter().take(n).zip(rows(view.x_unit, d)) {
            let k = self
                .kernel
                .value_and_input_gradient(head(&u, d), xi, head_mut(&mut g, d));
            sum += a * k;
            for (t, gj) in total.iter_mut().zip(&g).take(d) {
                *t += a * gj;
            }
        }
        for (j, (gj, t)) in gradient.iter_mut().zip(&total).take(d).enumerate() {
            let (lower, upper) = bounds(&self.config, j);
            let width = upper - lower;
            *gj = self.y_scale * t / width;
        }
        Ok(self.y_mean + self.y_scale * sum)
    }

    /// Standardised mean and variance at a unit-box point; w(x) is left in
    /// `scratch[..len()]`.
    fn predict_unit(&self, u: &[f64; MAX_DIM], scratch: &mut [f64]) -> Result<(f64, f64), Error> {
        let mean = self.whiten_unit(u, scratch)?;
        let w = scratch.get(..self.len).unwrap_or_default();
        let d = self.config.dim_in_range();
        let prior = self.kernel.value(head(u, d), head(u, d));
        Ok((mean, (prior - dot(w, w)).max(0.0)))
    }

    /// w = L⁻¹ k(X, u) into `w[..len()]`; returns μ = w·z (standardised).
    fn whiten_unit(&self, u: &[f64; MAX_DIM], w: &mut [f64]) -> Result<f64, Error> {
        let n = self.len;
        let w = prefix_mut(w, n)?;
        let d = self.config.dim_in_range();
        let view = self.view();
        for (wi, xi) in w.iter_mut().zip(rows(view.x_unit, d)) {
            *wi = self.kernel.value(head(u, d), xi);
        }
        solve_lower(view.l, n, w)?;
        Ok(dot(w, view.z))
    }

    /// Posterior covariance cov(a, b) of the latent function, user units.
    /// `scratch` holds at least 2 `len()` f64.
    pub fn posterior_covariance(
        &self,
        a: &[f64],
        b: &[f64],
        scratch: &mut [f64],
    ) -> Result<f64, Error> {
        let ua = self.to_unit(a)?;
        let ub = self.to_unit(b)?;
        let (wa, wb) = PairLayout { n: self.len }.carve(scratch)?;
        self.whiten_unit(&ua, wa)?;
        self.whiten_unit(&ub, wb)?;
        let d = self.config.dim_in_range();
        // `wa` holds exactly n entries, so the dot product stops at n.
        let c = self.kernel.value(head(&ua, d), head(&ub, d)) - dot(wa, wb);
        finite(times_square(c, self.y_scale))
    }

    /// Scratch for [`Self::joint_posterior`] of m points: m · capacity.
    pub fn joint_work_len(config: &GpConfig, m: usize) -> usize {
        JointLayout {
            m,
            rows: config.capacity,
        }
        .required_len()
    }

    /// Number of points in a flat m × d array, checking the shape.
    fn point_count(&self, points: &[f64]) -> Result<usize, Error> {
        let d = self.config.dim_in_range();
        let m = points.len() / d;
        if m * d != points.len() {
            return Err(Error::DimensionMismatch {
                expected: (m + 1) * d,
                found: points.len(),
            });
        }
        Ok(m)
    }

    /// Joint posterior of m points (row-major m × d in `points`, user units):
    /// mean into `mean[..m]` and covariance into `cov[..m·m]` (row-major,
    /// symmetric), user units. `work` ≥ m · len(). Err(NumericalFailure)
    /// when a value is not finite in user units.
    pub fn joint_posterior(
        &self,
        points: &[f64],
        mean: &mut [f64],
        cov: &mut [f64],
        work: &mut [f64],
    ) -> Result<(), Error> {
        let m = self.point_count(points)?;
        check_len(mean.len(), m)?;
        check_len(cov.len(), m.saturating_mul(m))?;
        let work = JointLayout { m, rows: self.len }.carve(work)?;
        self.joint_standardised(points, m, mean, work, |i, j, c| {
            for at in [i * m + j, j * m + i] {
                if let Some(v) = cov.get_mut(at) {
                    *v = c;
                }
            }
        })?;
        let (mean, cov) = (
            mean.iter_mut().take(m),
            cov.iter_mut().take(m.saturating_mul(m)),
        );
        let mut finite = true;
        for v in cov {
            *v = times_square(*v, self.y_scale);
            finite &= v.is_finite();
        }
        for v in mean {
            *v = self.y_mean + self.y_scale * *v;
            finite &= v.is_finite();
        }
        if finite {
            Ok(())
        } else {
            Err(Error::NumericalFailure)
        }
    }

    /// Standardised joint posterior: mean into `mean[..m]`, each covariance
    /// (i, j ≤ i) handed to `put`; w vectors in rows of `len()` entries of
    /// `w` (m of them, or errors).
    fn joint_standardised<F: FnMut(usize, usize, f64)>(
        &self,
        points: &[f64],
        m: usize,
        mean: &mut [f64],
        work: &mut [f64],
        mut put: F,
    ) -> Result<(), Error> {
        let n = self.len;
        let d = self.config.dim_in_range();
        let point = |p: usize| points.get(p * d..(p + 1) * d).ok_or(out_of_layout());
        for (p, mp) in mean.iter_mut().enumerate().take(m) {
            let u = self.to_unit(point(p)?)?;
            let wp = work.get_mut(p * n..(p + 1) * n).ok_or(out_of_layout())?;
            *mp = self.whiten_unit(&u, wp)?;
        }
        for i in 0..m {
            let ui = self.to_unit(point(i)?)?;
            for j in 0..=i {
                let uj = self.to_unit(point(j)?)?;
                let c = self.kernel.value(head(&ui, d), head(&uj, d))
                    - dot(row(work, i, n, n), row(work, j, n, n));
                put(i, j, c);
            }
        }
        Ok(())
    }

    /// Scratch for [`Self::joint_samples`] of m points: m · capacity for the
    /// w vectors, m for the mean, m(m+1)/2 for the covariance factor, m draws.
    pub fn joint_samples_work_len(config: &GpConfig, m: usize) -> usize {
        SamplesLayout(JointLayout {
            m,
            rows: config.capacity,
        })
        .required_len()
    }

    /// Joint posterior samples of the latent function at m points: each row
    /// of `samples` (count × m, count = samples.len() / m) is mean + C ε with
    /// C Cᵀ the joint covariance (+ jitter) and ε standard normal from `rng`.
    /// User units. Returns the jitter (standardised units) that made the
    /// covariance factorisable, escalated from the configured base.
    /// Err(NumericalFailure) when a sample is not finite in user units.
    pub fn joint_samples(
        &self,
        points: &[f64],
        rng: &mut Rng,
        samples: &mut [f64],
        work: &mut [f64],
    ) -> Result<f64, Error> {
        let m = self.point_count(points)?;
        if m == 0 {
            return Err(Error::DimensionMismatch {
                expected: self.config.dim,
                found: 0,
            });
        }
        let count = samples.len() / m;
        if count * m != samples.len() {
            return Err(Error::DimensionMismatch {
                expected: (count + 1) * m,
                found: samples.len(),
            });
        }
        let SamplesWork { w, mean, eps, chol } = SamplesLayout(JointLayout {
            m,
            rows: self.config.capacity,
        })
        .carve(work)?;
        let ((), jitter) = ladder(self.config.fit.jitter).climb(|jitter| {
            self.joint_standardised(points, m, mean, w, |i, j, c| {
                if let Some(v) = chol.get_mut(i * (i + 1) / 2 + j) {
                    *v = if i == j { c + jitter } else { c };
                }
            })?;
            linalg::cholesky(chol, m)
        })?;
        for sample in rows_mut(samples, m) {
            for e in eps.iter_mut() {
                *e = rng.normal();
            }
            for (i, (s, mi)) in sample.iter_mut().zip(mean.iter()).enumerate() {
                let row = chol
                    .get(i * (i + 1) / 2..=i * (i + 1) / 2 + i)
                    .unwrap_or_default();
                // `row` holds i + 1 entries, so the dot product stops there.
                *s = self.y_mean + self.y_scale * (mi + dot(row, eps));
            }
        }
        if samples.iter().all(|v| v.is_finite()) {
            Ok(jitter)
        } else {
            Err(Error::NumericalFailure)
        }
    }

    /// Hyperparameters in user units (σ², σ_n² scaled by the current output
    /// scale², so they move with the data when outputs are standardised).
    /// Err(NumericalFailure) when one is not finite in user units: σ² of
    /// rewards of order 1e154 and above exceeds f64::MAX.
    pub fn hyperparameters(&self) -> Result<Hyperparameters, Error> {
        let mut h = self.standardised_hyperparameters();
        let d = self.config.dim_in_range();
        for (l, width) in h.length_scales.iter_mut().zip(widths(&self.config)) {
            *l *= width;
        }
        h.signal_variance = times_square(h.signal_variance, self.y_scale);
        h.noise_variance = times_square(h.noise_variance, self.y_scale);
        let values = head(&h.length_scales, d)
            .iter()
            .chain([&h.signal_variance, &h.noise_variance]);
        if values.into_iter().all(|v| v.is_finite()) {
            Ok(h)
        } else {
            Err(Error::NumericalFailure)
        }
    }

    /// Hyperparameters as stored: unit-box length scales, standardised
    /// variances. With [`Self::set_standardised_hyperparameters`] they
    /// round-trip exactly (for checkpoints).
    pub fn standardised_hyperparameters(&self) -> Hyperparameters {
        Hyperparameters {
            length_scales: self.length_scales,
            signal_variance: self.kernel.signal_variance,
            noise_variance: self.noise,
        }
    }

    /// Sets hyperparameters given in user units and refactorises (O(n³)),
    /// jitter from the configured base. Errors (model unchanged): non-finite
    /// or non-positive values (σ_n² included), values that overflow in
    /// conversion, a factorisation failing beyond `MAX_JITTER`.
    pub fn set_hyperparameters(&mut self, h: &Hyperparameters) -> Result<(), Error> {
        validate_hyperparameters(h, self.config.dim)?;
        let mut s = *h;
        for (l, width) in s.length_scales.iter_mut().zip(widths(&self.config)) {
            *l /= width;
        }
        s.signal_variance = over_square(s.signal_variance, self.y_scale);
        s.noise_variance = over_square(s.noise_variance, self.y_scale);
        // Values so large that converting back overflows are refused.
        if !times_square(s.signal_variance, self.y_scale).is_finite()
            || !times_square(s.noise_variance, self.y_scale).is_finite()
        {
            return Err(Error::OutOfBounds);
        }
        self.set_standardised_hyperparameters(&s)
    }

    /// Sets hyperparameters in unit-box / standardised units and
    /// refactorises. On error the model is unchanged.
    pub fn set_standardised_hyperparameters(&mut self, h: &Hyperparameters) -> Result<(), Error> {
        validate_hyperparameters(h, self.config.dim)?;
        let kernel = kernel_from(&self.config, &h.length_scales, h.signal_variance)
            .ok_or(Error::OutOfBounds)?;
        self.refactorise(kernel, h.length_scales, h.noise_variance)
    }

    /// Full refactorisation under new hyperparameters; restores the old
    /// factor (bit-identically, by recomputing it) on failure.
    pub(super) fn refactorise(
        &mut self,
        kernel: Kernel,
        length_scales: [f64; MAX_DIM],
        noise: f64,
    ) -> Result<(), Error> {
        let n = self.len;
        let d = self.config.dim_in_range();
        let base = self.config.fit.jitter;
        let standardisation = (self.y_mean, self.y_scale);
        let mut parts = Layout::of(&self.config).carve(self.storage.slice_mut())?;
        let result = factorise(&kernel, noise, parts.x_unit, d, n, parts.l, ladder(base)).and_then(
            |jitter| {
                let y = parts.y.iter().copied();
                solve_z(parts.l, n, parts.z, y, standardisation).map(|()| jitter)
            },
        );
        match result {
            Ok(jitter) => {
                self.kernel = kernel;
                self.length_scales = length_scales;
                self.noise = noise;
                self.jitter = jitter;
                Ok(())
            }
            Err(e) => {
                let factored = Factored {
                    kernel: &self.kernel,
                    noise: self.noise,
                    jitter: self.jitter,
                };
                factored.restore(&mut parts, d, n, standardisation, true)?;
                Err(e)
            }
        }
    }

    /// log p(ỹ | X, θ) of the standardised outputs at the current
    /// hyperparameters (R&W eq. 2.30): −½ zᵀz − Σ log L_ii − (n/2) log 2π.
    /// The user-unit likelihood is this minus n log(scale).
    pub fn log_marginal_likelihood(&self) -> f64 {
        let n = self.len;
        let view = self.view();
        let z = view.z.get(..n).unwrap_or_default();
        let log_det_half: f64 = (0..n)
            .map(|i| libm::log(linalg::packed_get(view.l, i, i).unwrap_or(f64::NAN)))
            .sum();
        -0.5 * dot(z, z) - log_det_half - 0.5 * n as f64 * libm::log(2.0 * core::f64::consts::PI)
    }
}

/// v · s², formed as (f² v) · 2^(2e) with s = f · 2^e (`frexp`): the same
/// bits as (s · s) · v wherever s² does not overflow, and finite whenever
/// the product is (a variance in user units of rewards beyond 1e154).
pub(super) fn times_square(v: f64, s: f64) -> f64 {
    let (f, e) = libm::frexp(s);
    libm::scalbn(f * f * v, 2 * e)
}

/// v / s², as [`times_square`]: the bits of v / (s · s) where s² does not
/// overflow.
pub(super) fn over_square(v: f64, s: f64) -> f64 {
    let (f, e) = libm::frexp(s);
    libm::scalbn(v / (f * f), -2 * e)
}

fn finite(v: f64) -> Result<f64, Error> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(Error::NumericalFailure)
    }
}

fn finite2(a: f64, b: f64) -> Result<(f64, f64), Error> {
    Ok((finite(a)?, finite(b)?))
}

/// What a split past the end of one of the layout's regions returns, where
/// the length checks before it rule that out: an error, not a panic path.
fn out_of_layout() -> Error {
    Error::BufferTooSmall {
        required: usize::MAX,
        provided: 0,
    }
}

/// [`GpModel::posterior_covariance`]'s scratch: w(a) and w(b), n entries
/// each.
struct PairLayout {
    n: usize,
}

impl Plan for PairLayout {
    type Parts<R, I, F> = (R, R);

    fn lay_out<A: Arena>(&self, a: &mut A) -> Result<(A::Region, A::Region), Error> {
        Ok((a.take(self.n)?, a.take(self.n)?))
    }
}

/// The w vectors of m points, `rows` entries each: `len()` for
/// [`GpModel::joint_posterior`], capacity for the size of its workspace.
struct JointLayout {
    m: usize,
    rows: usize,
}

impl Plan for JointLayout {
    type Parts<R, I, F> = R;

    fn lay_out<A: Arena>(&self, a: &mut A) -> Result<A::Region, Error> {
        a.take_matrix(self.m, self.rows)
    }
}

/// [`GpModel::joint_samples`]' workspace for m points: the joint
/// posterior's (its w vectors, here of capacity entries each), then the
/// mean, one draw ε and the packed factor of the joint covariance.
struct SamplesLayout(JointLayout);

regions! {
    struct SamplesWork<R> = SamplesLayout |plan, a|
        let m = plan.0.m;
    {
        w: R = plan.0.lay_out(a)?,
        mean: R = a.take(m)?,
        eps: R = a.take(m)?,
        chol: R = a.take(packed_len(m).unwrap_or(usize::MAX))?,
    }
}

/// The first n entries of a caller's buffer; Err(BufferTooSmall) if it is
/// shorter.
fn prefix_mut(buf: &mut [f64], n: usize) -> Result<&mut [f64], Error> {
    check_len(buf.len(), n)?;
    Ok(head_mut(buf, n))
}

/// Err(BufferTooSmall) if a buffer of `len` is shorter than `required`.
fn check_len(len: usize, required: usize) -> Result<(), Error> {
    if len < required {
        return Err(Error::BufferTooSmall {
            required,
            provided: len,
        });
    }
    Ok(())
}

/// (lower, upper) of input i; NaN past `MAX_DIM`, which no caller reaches.
#[inline]
fn bounds(config: &GpConfig, i: usize) -> (f64, f64) {
    match (config.lower.get(i), config.upper.get(i)) {
        (Some(&lower), Some(&upper)) => (lower, upper),
        _ => (f64::NAN, f64::NAN),
    }
}

#[inline]
fn unit(config: &GpConfig, i: usize, x: f64) -> f64 {
    let (lower, upper) = bounds(config, i);
    (x - lower) / (upper - lower)
}

/// upper − lower of each of the `dim` inputs.
fn widths(config: &GpConfig) -> impl Iterator<Item = f64> + '_ {
    let bounds = config.lower.iter().zip(&config.upper);
    bounds.take(config.dim_in_range()).map(|(l, u)| u - l)
}

/// The first min(|a|, |b|, dim) inputs of a and b into the unit box.
fn normalise_pair(
    config: &GpConfig,
    a: &[f64],
    b: &[f64],
    ua: &mut [f64; MAX_DIM],
    ub: &mut [f64; MAX_DIM],
) {
    let pairs = ua.iter_mut().zip(ub.iter_mut()).zip(a.iter().zip(b));
    for (i, ((ua, ub), (a, b))) in pairs.take(config.dim_in_range()).enumerate() {
        *ua = unit(config, i, *a);
        *ub = unit(config, i, *b);
    }
}

/// User-unit length scales of `h` in unit-box units, ℓ / (upper − lower).
fn unit_length_scales(config: &GpConfig, h: &Hyperparameters) -> [f64; MAX_DIM] {
    let mut ls = [0.0; MAX_DIM];
    for ((l, user), width) in ls.iter_mut().zip(&h.length_scales).zip(widths(config)) {
        *l = user / width;
    }
    ls
}

/// The kernel of initial hyperparameters `h` (user units) over the
/// configured box; None if their unit-box values are unusable (a length
/// scale so long against its input's width that 1/ℓ² underflows to 0).
pub(super) fn initial_kernel(config: &GpConfig, h: &Hyperparameters) -> Option<Kernel> {
    kernel_from(config, &unit_length_scales(config, h), h.signal_variance)
}

/// Kernel in unit-box units; None if a length scale or σ² is not positive
/// and finite or 1/ℓ² overflows.
pub(super) fn kernel_from(
    config: &GpConfig,
    length_scales: &[f64; MAX_DIM],
    signal: f64,
) -> Option<Kernel> {
    let mut inv = [0.0; MAX_DIM];
    for (v, &l) in inv
        .iter_mut()
        .zip(length_scales)
        .take(config.dim_in_range())
    {
        *v = 1.0 / (l * l);
        if !(l > 0.0 && l.is_finite() && v.is_finite() && *v > 0.0) {
            return None;
        }
    }
    (signal > 0.0 && signal.is_finite()).then_some(Kernel {
        kind: config.kernel,
        dim: config.dim,
        inverse_squared_length_scales: inv,
        signal_variance: signal,
    })
}

impl<S: Storage> Posterior for GpModel<S> {
    fn input_dim(&self) -> usize {
        self.config.dim
    }

    fn len(&self) -> usize {
        self.len
    }

    fn prior_covariance(&self, a: &[f64], b: &[f64]) -> f64 {
        let d = self.config.dim_in_range();
        let mut ua = [0.0; MAX_DIM];
        let mut ub = [0.0; MAX_DIM];
        normalise_pair(&self.config, a, b, &mut ua, &mut ub);
        self.kernel.value(head(&ua, d), head(&ub, d))
    }

    fn noise_variance(&self) -> f64 {
        self.noise
    }

    fn whiten(&self, x: &[f64], w: &mut [f64]) -> Result<f64, Error> {
        let u = self.to_unit(x)?;
        self.whiten_unit(&u, w)
    }

    /// One forward substitution for the four cross-covariances
    /// ([`solve_lower4`]), the same bits as four [`Posterior::whiten`]s.
    fn whiten4(&self, x: [&[f64]; 4], w: [&mut [f64]; 4]) -> Result<[f64; 4], Error> {
        let n = self.len;
        let d = self.config.dim_in_range();
        let u = [
            self.to_unit(x[0])?,
            self.to_unit(x[1])?,
            self.to_unit(x[2])?,
            self.to_unit(x[3])?,
        ];
        if let Some(short) = w.iter().find(|wk| wk.len() < n) {
            return Err(Error::BufferTooSmall {
                required: n,
                provided: short.len(),
            });
        }
        let view = self.view();
        let [w0, w1, w2, w3] = w.map(|wk| wk.get_mut(..n).unwrap_or_default());
        let w = w0
            .iter_mut()
            .zip(w1.iter_mut())
            .zip(w2.iter_mut())
            .zip(w3.iter_mut());
        for (xi, (((a, b), c), e)) in rows(view.x_unit, d).zip(w) {
            // k(u, x_i) = k(x_i, u) bit for bit: the distance squares u − x_i.
            let k = self.kernel.value4(xi, u.each_ref().map(|uk| head(uk, d)));
            (*a, *b, *c, *e) = (k[0], k[1], k[2], k[3]);
        }
        solve_lower4(view.l, n, [&mut *w0, &mut *w1, &mut *w2, &mut *w3])?;
        // Each w_k holds exactly n entries, so the dot products stop at n.
        Ok(dots(view.z, [&*w0, &*w1, &*w2, &*w3]))
    }

    fn normalise(&self, x: &[f64]) -> [f64; MAX_DIM] {
        let mut u = [0.0; MAX_DIM];
        for (i, (ui, xi)) in u
            .iter_mut()
            .zip(x)
            .take(self.config.dim_in_range())
            .enumerate()
        {
            *ui = unit(&self.config, i, *xi);
        }
        u
    }

    fn prior_covariance_normalised(&self, ua: &[f64], ub: &[f64]) -> f64 {
        let d = self.config.dim_in_range();
        self.kernel.value(head(ua, d), head(ub, d))
    }

    fn prior_covariance_normalised4(&self, ua: &[f64], ub: [&[f64]; 4]) -> [f64; 4] {
        let d = self.config.dim_in_range();
        self.kernel.value4(head(ua, d), ub.map(|b| head(b, d)))
    }

    /// In unit-box coordinates with the unit-box length scales: for the
    /// first k = min(|a|, |b|, d) inputs, Σ (u(a_i) − u(b_i))² / ℓ̃_i², the
    /// kernel's own scaled distance on those inputs.
    fn squared_distance_in_length_scales(&self, a: &[f64], b: &[f64]) -> f64 {
        let k = self.config.dim_in_range().min(a.len()).min(b.len());
        let mut ua = [0.0; MAX_DIM];
        let mut ub = [0.0; MAX_DIM];
        normalise_pair(&self.config, a, b, &mut ua, &mut ub);
        self.kernel
            .scaled_squared_distance(head(&ua, k), head(&ub, k))
    }
}
