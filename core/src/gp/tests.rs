//! Tests of the GP against a dense oracle: the kernel from the textbook
//! formula in r and K + σ_n² I factorised, solved and inverted by nalgebra,
//! with no factor reuse.

use super::fit::log_prior;
use super::model::Storage;
use super::*;
use crate::Posterior;
use crate::kernel::KernelKind;
use crate::kernel::tests::reference as kernel_reference;
use crate::linalg::packed_len;
use crate::random::Rng;
use nalgebra::{Cholesky, DMatrix, DVector, Dyn};
use std::vec;
use std::vec::Vec;

const LOWER: [f64; 4] = [-1.0, 2.0, 0.0, -5.0];
const UPPER: [f64; 4] = [1.0, 5.0, 0.5, 5.0];

fn config(dim: usize, capacity: usize, kernel: KernelKind) -> GpConfig {
    let mut c = GpConfig::new(&LOWER[..dim], &UPPER[..dim], capacity).unwrap();
    c.kernel = kernel;
    c
}

fn random_point(rng: &mut Rng, c: &GpConfig) -> Vec<f64> {
    (0..c.dim)
        .map(|i| rng.uniform_in(c.lower[i], c.upper[i]))
        .collect()
}

/// A smooth test function of the unit-box coordinates, in large user units
/// so that standardisation matters.
fn target(c: &GpConfig, x: &[f64]) -> f64 {
    let mut s = 0.0;
    for i in 0..c.dim {
        let u = (x[i] - c.lower[i]) / (c.upper[i] - c.lower[i]);
        s += (3.0 * u + i as f64).sin() * (1.0 + i as f64);
    }
    40.0 + 25.0 * s
}

fn user_hyperparameters(c: &GpConfig, ls_unit: &[f64], s2: f64, n2: f64) -> Hyperparameters {
    let mut h = Hyperparameters {
        length_scales: [1.0; MAX_DIM],
        signal_variance: s2,
        noise_variance: n2,
    };
    for i in 0..c.dim {
        h.length_scales[i] = ls_unit[i] * (c.upper[i] - c.lower[i]);
    }
    h
}

/// Everything that makes up a model's state, as bits.
fn snapshot<S: Storage>(gp: &GpModel<S>) -> Vec<u64> {
    let n = gp.len();
    let d = gp.config().dim;
    let v = gp.view();
    let h = gp.standardised_hyperparameters();
    let mut s: Vec<u64> = vec![n as u64];
    for x in [
        gp.jitter(),
        gp.y_mean,
        gp.y_scale,
        h.signal_variance,
        h.noise_variance,
    ] {
        s.push(x.to_bits());
    }
    s.extend(h.length_scales.iter().map(|x| x.to_bits()));
    let k = gp.kernel;
    s.extend(k.inverse_squared_length_scales.iter().map(|x| x.to_bits()));
    s.push(k.signal_variance.to_bits());
    for part in [
        &v.x_user[..n * d],
        &v.x_unit[..n * d],
        &v.y[..n],
        &v.z[..n],
        &v.l[..packed_len(n).unwrap()],
    ] {
        s.extend(part.iter().map(|x| x.to_bits()));
    }
    s
}

// ---- the dense oracle: nalgebra ----

/// ∂k/∂log ℓ_i of the textbook kernel (`kernel_reference`), written in r:
/// σ² c(r) (a_i − b_i)² / ℓ_i² with c(r) = −(dk/dr) / (σ² r), that is
/// (5/3)(1 + √5 r) e^{−√5 r}, 3 e^{−√3 r} and e^{−r²/2}.
fn reference_length_derivative(
    kind: KernelKind,
    ls: &[f64],
    s2: f64,
    a: &[f64],
    b: &[f64],
    i: usize,
) -> f64 {
    let scaled = |k: usize| (a[k] - b[k]) / ls[k];
    let r = (0..ls.len()).map(|k| scaled(k).powi(2)).sum::<f64>().sqrt();
    let c = match kind {
        KernelKind::Matern52 => 5.0 / 3.0 * (1.0 + 5f64.sqrt() * r) * (-(5f64.sqrt()) * r).exp(),
        KernelKind::Matern32 => 3.0 * (-(3f64.sqrt()) * r).exp(),
        KernelKind::SquaredExponential => (-0.5 * r * r).exp(),
    };
    s2 * c * scaled(i).powi(2)
}

/// The model computed densely in user units: the textbook kernel with
/// user-unit length scales, outputs standardised by the population mean and
/// standard deviation, and K_y = K + (σ_n² + jitter) I factorised, solved
/// and inverted by nalgebra (R&W Alg. 2.1, eqs. 2.30 and 5.9).
struct Dense {
    kind: KernelKind,
    ls: Vec<f64>,
    s2: f64,
    n2: f64,
    x: Vec<Vec<f64>>,
    y: DVector<f64>,
    mean: f64,
    std: f64,
    jitter: f64,
}

impl Dense {
    fn new<S: Storage>(gp: &GpModel<S>) -> Self {
        let c = gp.config();
        let n = gp.len();
        let x: Vec<Vec<f64>> = (0..n).map(|i| gp.input(i).unwrap().to_vec()).collect();
        let yu: Vec<f64> = (0..n).map(|i| gp.output(i).unwrap()).collect();
        let mean = yu.iter().sum::<f64>() / n as f64;
        let std = (yu.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n as f64).sqrt();
        let h = gp.standardised_hyperparameters();
        let ls = (0..c.dim)
            .map(|i| h.length_scales[i] * (c.upper[i] - c.lower[i]))
            .collect();
        Self {
            kind: c.kernel,
            ls,
            s2: h.signal_variance,
            n2: h.noise_variance,
            y: DVector::from_iterator(n, yu.iter().map(|v| (v - mean) / std)),
            x,
            mean,
            std,
            jitter: gp.jitter(),
        }
    }

    fn k(&self, a: &[f64], b: &[f64]) -> f64 {
        kernel_reference(self.kind, &self.ls, self.s2, a, b)
    }

    /// K(X, P), n × m.
    fn cross(&self, pts: &[Vec<f64>]) -> DMatrix<f64> {
        DMatrix::from_fn(self.x.len(), pts.len(), |i, j| self.k(&self.x[i], &pts[j]))
    }

    fn cholesky(&self) -> Cholesky<f64, Dyn> {
        let n = self.x.len();
        let extra = self.n2 + self.jitter;
        let gram = DMatrix::from_fn(n, n, |i, j| {
            self.k(&self.x[i], &self.x[j]) + if i == j { extra } else { 0.0 }
        });
        gram.cholesky().expect("K + σ_n² I is positive definite")
    }

    /// α = K_y⁻¹ ỹ.
    fn alpha(&self) -> DVector<f64> {
        self.cholesky().solve(&self.y)
    }

    /// Mean and covariance of the latent function at `pts`, user units:
    /// ȳ + σ_y K*ᵀ α and σ_y² (K(P, P) − K*ᵀ K_y⁻¹ K*).
    fn joint(&self, pts: &[Vec<f64>]) -> (DVector<f64>, DMatrix<f64>) {
        let chol = self.cholesky();
        let ks = self.cross(pts);
        let mean = (ks.transpose() * chol.solve(&self.y)).map(|v| self.mean + self.std * v);
        let prior = DMatrix::from_fn(pts.len(), pts.len(), |i, j| self.k(&pts[i], &pts[j]));
        let cov = (prior - ks.transpose() * chol.solve(&ks)) * (self.std * self.std);
        (mean, cov)
    }

    /// log p(ỹ | θ) = −½ ỹᵀ α − ½ log |K_y| − (n/2) log 2π.
    fn log_marginal_likelihood(&self) -> f64 {
        let chol = self.cholesky();
        let n = self.y.len() as f64;
        -0.5 * self.y.dot(&chol.solve(&self.y))
            - 0.5 * chol.ln_determinant()
            - 0.5 * n * (2.0 * std::f64::consts::PI).ln()
    }

    /// ½ tr((α αᵀ − K_y⁻¹) ∂K_y/∂θ_p) for θ = (log ℓ̃_0, …, log σ²,
    /// log σ_n²): ∂K_y/∂log σ² = K, ∂K_y/∂log σ_n² = σ_n² I (the jitter is
    /// not a parameter).
    fn gradient(&self) -> Vec<f64> {
        let (n, d) = (self.x.len(), self.ls.len());
        let chol = self.cholesky();
        let alpha = chol.solve(&self.y);
        let q = &alpha * alpha.transpose() - chol.inverse();
        let half_trace = |dk: &dyn Fn(usize, usize) -> f64| {
            0.5 * (0..n)
                .flat_map(|i| (0..n).map(move |j| (i, j)))
                .map(|(i, j)| q[(i, j)] * dk(i, j))
                .sum::<f64>()
        };
        let mut g: Vec<f64> = (0..d)
            .map(|p| {
                half_trace(&|i, j| {
                    reference_length_derivative(
                        self.kind, &self.ls, self.s2, &self.x[i], &self.x[j], p,
                    )
                })
            })
            .collect();
        g.push(half_trace(&|i, j| self.k(&self.x[i], &self.x[j])));
        g.push(half_trace(&|i, j| if i == j { self.n2 } else { 0.0 }));
        g
    }
}

fn relative_error(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(f64::MIN_POSITIVE)
}

/// Adds n observations of `target` at points drawn from `rng`.
fn add_targets<S: Storage>(gp: &mut GpModel<S>, n: usize, rng: &mut Rng) {
    let c = *gp.config();
    for _ in 0..n {
        let x = random_point(rng, &c);
        gp.add(&x, target(&c, &x)).unwrap();
    }
}

/// A model without observations over `buf`, resized to the model's length.
fn empty<'b>(c: &GpConfig, buf: &'b mut Vec<f64>) -> Gp<'b> {
    buf.resize(Gp::required_len(c).unwrap(), 0.0);
    Gp::new(c, &mut buf[..]).unwrap()
}

/// A model owning its storage, large enough for the tests' configurations.
type TestGp = OwnedGp<2048>;

/// A model over `c` with n observations of `target` at points drawn from
/// `Rng::new(seed, 0)`; the configuration and that generator come back
/// with it.
fn observed(c: GpConfig, n: usize, seed: u64) -> (GpConfig, TestGp, Rng) {
    let mut gp = TestGp::new(&c, [0.0; 2048]).unwrap();
    let mut rng = Rng::new(seed, 0);
    add_targets(&mut gp, n, &mut rng);
    (c, gp, rng)
}

/// A model with n observations of `target` at random points and the given
/// unit-box hyperparameters (standardised variances), set before the adds.
fn filled<'b>(
    c: &GpConfig,
    buf: &'b mut Vec<f64>,
    n: usize,
    seed: u64,
    ls_unit: &[f64],
    s2: f64,
    n2: f64,
) -> Gp<'b> {
    let mut gp = empty(c, buf);
    let mut h = gp.standardised_hyperparameters();
    h.length_scales[..c.dim].copy_from_slice(ls_unit);
    h.signal_variance = s2;
    h.noise_variance = n2;
    gp.set_standardised_hyperparameters(&h).unwrap();
    add_targets(&mut gp, n, &mut Rng::new(seed, 0));
    gp
}

/// Asserts that the model's predictions, covariances, joint posterior at
/// `pts`, log marginal likelihood and its gradient agree with the dense
/// oracle to `tol`: relative for means, variances and the likelihood;
/// covariances relative to √(var_i var_j), as they may be near zero;
/// gradients relative to 1 + |∂|.
fn assert_matches_dense<S: Storage>(gp: &GpModel<S>, pts: &[Vec<f64>], tol: f64) {
    let c = gp.config();
    let dense = Dense::new(gp);
    let (mean, cov) = dense.joint(pts);
    let m = pts.len();
    let sd = |i: usize, j: usize| (cov[(i, i)] * cov[(j, j)]).sqrt();
    let mut scratch = vec![0.0; 2 * gp.len()];
    for (i, p) in pts.iter().enumerate() {
        let (mu, var) = gp.predict(p, &mut scratch).unwrap();
        assert!(
            relative_error(mu, mean[i]) < tol,
            "mean {mu} vs {}",
            mean[i]
        );
        assert!(
            relative_error(var, cov[(i, i)]) < tol,
            "var {var} vs {}",
            cov[(i, i)]
        );
        let j = (i + 1) % m;
        let cv = gp.posterior_covariance(p, &pts[j], &mut scratch).unwrap();
        assert!((cv - cov[(i, j)]).abs() < tol * sd(i, j), "cov ({i},{j})");
    }
    let flat: Vec<f64> = pts.iter().flatten().copied().collect();
    let (mut jm, mut jc) = (vec![0.0; m], vec![0.0; m * m]);
    let mut work = vec![0.0; Gp::joint_work_len(c, m)];
    gp.joint_posterior(&flat, &mut jm, &mut jc, &mut work)
        .unwrap();
    for i in 0..m {
        assert!(relative_error(jm[i], mean[i]) < tol);
        for j in 0..m {
            assert!(
                (jc[i * m + j] - cov[(i, j)]).abs() < tol * sd(i, j),
                "joint ({i},{j})"
            );
        }
    }
    let lml = dense.log_marginal_likelihood();
    assert!(relative_error(gp.log_marginal_likelihood(), lml) < tol);
    let mut g = vec![0.0; c.dim + 2];
    let mut fw = vec![0.0; Gp::fit_work_len(c)];
    let value = gp
        .log_marginal_likelihood_gradient(&mut g, &mut fw)
        .unwrap();
    assert!(relative_error(value, lml) < tol);
    for (p, (got, want)) in g.iter().zip(dense.gradient()).enumerate() {
        assert!(
            (got - want).abs() < tol * (1.0 + want.abs()),
            "∂_{p}: {got} vs {want}"
        );
    }
}

macro_rules! per_kernel {
    ($($name:ident: $kind:expr,)*) => {$(
        mod $name {
            use super::*;

            #[test]
            fn the_posterior_and_likelihood_match_the_dense_oracle() {
                let c = config(3, 40, $kind);
                let mut buf = Vec::new();
                let gp = filled(&c, &mut buf, 35, 1, &[0.3, 0.5, 0.8], 1.7, 0.02);
                let mut rng = Rng::new(2, 0);
                let pts: Vec<Vec<f64>> = (0..8).map(|_| random_point(&mut rng, &c)).collect();
                // Well conditioned (σ_n² = 0.02): agreement to rounding,
                // amplified by cond(K_y) ≲ 1e3.
                assert_matches_dense(&gp, &pts, 1e-9);
            }

            #[test]
            fn likelihood_gradient_matches_central_differences() {
                let c = config(3, 30, $kind);
                let mut buf = Vec::new();
                let mut gp = filled(&c, &mut buf, 25, 3, &[0.2, 0.7, 0.4], 0.8, 0.05);
                let theta0 = [0.2f64.ln(), 0.7f64.ln(), 0.4f64.ln(), 0.8f64.ln(), 0.05f64.ln()];
                let set = |gp: &mut Gp<'_>, t: &[f64; 5]| {
                    let mut h = gp.standardised_hyperparameters();
                    for i in 0..3 {
                        h.length_scales[i] = t[i].exp();
                    }
                    h.signal_variance = t[3].exp();
                    h.noise_variance = t[4].exp();
                    gp.set_standardised_hyperparameters(&h).unwrap();
                };
                set(&mut gp, &theta0);
                let mut g = [0.0; 5];
                let mut fw = vec![0.0; Gp::fit_work_len(&c)];
                let v = gp.log_marginal_likelihood_gradient(&mut g, &mut fw).unwrap();
                assert!(relative_error(v, gp.log_marginal_likelihood()) < 1e-12);
                let h = 1e-5;
                for p in 0..5 {
                    let mut tp = theta0;
                    let mut tm = theta0;
                    tp[p] += h;
                    tm[p] -= h;
                    set(&mut gp, &tp);
                    let fp = gp.log_marginal_likelihood();
                    set(&mut gp, &tm);
                    let fm = gp.log_marginal_likelihood();
                    let fd = (fp - fm) / (2.0 * h);
                    // O(h²) truncation and O(ε |f| / h) rounding, both < 1e-8 here.
                    assert!((g[p] - fd).abs() < 1e-6 * (1.0 + fd.abs()), "param {p}: {} vs {fd}", g[p]);
                }
            }
        }
    )*};
}

per_kernel! {
    matern52: KernelKind::Matern52,
    matern32: KernelKind::Matern32,
    squared_exponential: KernelKind::SquaredExponential,
}

#[test]
fn the_model_matches_the_dense_oracle_after_a_fit_and_after_appends() {
    let (c, mut gp, mut rng) = observed(config(3, 40, KernelKind::Matern52), 20, 31);
    let pts: Vec<Vec<f64>> = (0..6).map(|_| random_point(&mut rng, &c)).collect();
    let mut work = vec![0.0; Gp::fit_work_len(&c)];
    gp.fit(5, 0, &mut work).unwrap();
    // The fitted noise may be small (cond(K_y) up to ~1e6 here): rounding
    // amplified by it.
    assert_matches_dense(&gp, &pts, 1e-7);
    // Rank-1 row appends on the fitted hyperparameters, z recomputed under
    // the new standardisation each time.
    add_targets(&mut gp, 15, &mut rng);
    assert_matches_dense(&gp, &pts, 1e-7);
}

#[test]
fn incremental_factor_equals_a_full_factorisation_bit_for_bit() {
    let c = config(4, 60, KernelKind::Matern52);
    let mut rng = Rng::new(11, 0);
    // 51: odd, so the pairwise full factorisation ends on a single row.
    let xs: Vec<Vec<f64>> = (0..51).map(|_| random_point(&mut rng, &c)).collect();
    let mut h = Hyperparameters {
        length_scales: [0.3; MAX_DIM],
        signal_variance: 1.3,
        noise_variance: 1e-3,
    };
    h.length_scales[1] = 0.7;
    // Incremental: hyperparameters first, then 51 row appends.
    let mut a = Vec::new();
    let mut inc = empty(&c, &mut a);
    inc.set_standardised_hyperparameters(&h).unwrap();
    for x in &xs {
        inc.add(x, target(&c, x)).unwrap();
    }
    // Rebuilt: observations under other hyperparameters, then one full
    // refactorisation, as after loading a checkpoint.
    let mut b = Vec::new();
    let mut full = empty(&c, &mut b);
    for i in 0..inc.len() {
        full.add(inc.input(i).unwrap(), inc.output(i).unwrap())
            .unwrap();
    }
    full.set_standardised_hyperparameters(&h).unwrap();
    assert_eq!(snapshot(&inc), snapshot(&full));
}

#[test]
fn an_add_revising_outputs_equals_the_model_built_with_the_revised_outputs() {
    for fixed in [false, true] {
        let mut c = config(3, 12, KernelKind::Matern52);
        c.fit.fixed = fixed;
        let mut rng = Rng::new(21, 0);
        let xs: Vec<Vec<f64>> = (0..8).map(|_| random_point(&mut rng, &c)).collect();
        let revise = |i: usize| (i % 3 == 1).then_some(-17.5);
        let (mut a, mut b) = (Vec::new(), Vec::new());
        let mut revising = empty(&c, &mut a);
        let mut plain = empty(&c, &mut b);
        for (i, x) in xs[..7].iter().enumerate() {
            revising.add(x, target(&c, x)).unwrap();
            plain.add(x, revise(i).unwrap_or(target(&c, x))).unwrap();
        }
        let last = &xs[7];
        revising
            .add_revising(last, target(&c, last), revise)
            .unwrap();
        plain.add(last, target(&c, last)).unwrap();
        // The factor is the same and z is recomputed from the same outputs.
        assert_eq!(snapshot(&revising), snapshot(&plain), "fixed {fixed}");
        // Errors change nothing, the outputs to revise included.
        let before = snapshot(&revising);
        let x = random_point(&mut rng, &c);
        let bad = |i: usize| (i == 2).then_some(f64::NAN);
        assert_eq!(revising.add_revising(&x, 1.0, bad), Err(Error::NonFinite));
        assert_eq!(snapshot(&revising), before);
        // Six outputs revised to −MAX: the mean is then below −MAX/2.
        let huge = |i: usize| (i < 6).then_some(-f64::MAX);
        let r = revising.add_revising(&x, f64::MAX, huge);
        if fixed {
            // Centred only: |y − ȳ| beyond f64::MAX.
            assert_eq!(r, Err(Error::RewardRange));
            assert_eq!(snapshot(&revising), before);
        } else {
            assert_eq!(r, Ok(()));
            assert_eq!(revising.output(0), Some(-f64::MAX));
        }
    }
}

#[test]
fn owned_array_storage_behaves_like_a_borrowed_buffer() {
    let c = config(2, 10, KernelKind::Matern32);
    let mut buf = Vec::new();
    let mut borrowed = empty(&c, &mut buf);
    assert!(OwnedGp::<200>::required_len(&c).unwrap() <= 200);
    let mut owned = OwnedGp::<200>::new(&c, [0.0; 200]).unwrap();
    let mut rng = Rng::new(4, 0);
    for _ in 0..10 {
        let x = random_point(&mut rng, &c);
        borrowed.add(&x, target(&c, &x)).unwrap();
        owned.add(&x, target(&c, &x)).unwrap();
    }
    assert_eq!(snapshot(&borrowed), snapshot(&owned));
    assert!(matches!(
        OwnedGp::<10>::new(&c, [0.0; 10]),
        Err(Error::BufferTooSmall { .. })
    ));
}

#[test]
fn a_full_model_rejects_a_new_point_and_is_unchanged() {
    let (c, mut gp, mut rng) = observed(config(2, 5, KernelKind::Matern52), 5, 5);
    let before = snapshot(&gp);
    let x = random_point(&mut rng, &c);
    assert_eq!(gp.add(&x, 1.0), Err(Error::CapacityExhausted));
    assert_eq!(snapshot(&gp), before);
}

#[test]
fn the_corners_of_the_box_are_inside_it_and_the_next_numbers_out() {
    let c = config(3, 10, KernelKind::Matern52);
    let mut gp = TestGp::new(&c, [0.0; 2048]).unwrap();
    let (lower, upper) = (&LOWER[..3], &UPPER[..3]);
    let mixed = [LOWER[0], UPPER[1], LOWER[2]];
    for (k, x) in [lower, upper, &mixed].into_iter().enumerate() {
        assert_eq!(gp.add(x, k as f64), Ok(()), "{x:?}");
    }
    let mut scratch = [0.0; 16];
    for x in [lower, upper] {
        assert!(gp.predict(x, &mut scratch).is_ok(), "{x:?}");
    }
    // LOWER[0] = −1 and UPPER[1] = 5: one ulp farther out, each is refused.
    let next_out = |v: f64| f64::from_bits(v.to_bits() + 1);
    let before = snapshot(&gp);
    for x in [
        [next_out(LOWER[0]), UPPER[1], LOWER[2]],
        [LOWER[0], next_out(UPPER[1]), LOWER[2]],
    ] {
        assert_eq!(gp.add(&x, 0.0), Err(Error::OutOfBounds), "{x:?}");
    }
    assert_eq!(snapshot(&gp), before);
}

#[test]
fn bad_inputs_are_rejected_and_leave_the_model_unchanged() {
    let (_, mut gp, _) = observed(config(3, 10, KernelKind::Matern52), 4, 6);
    let before = snapshot(&gp);
    let good = [0.0, 3.0, 0.25];
    let cases: [(&[f64], f64, Error); 8] = [
        (&[f64::NAN, 3.0, 0.25], 1.0, Error::NonFinite),
        (&[0.0, f64::INFINITY, 0.25], 1.0, Error::NonFinite),
        (&[0.0, 3.0, f64::NEG_INFINITY], 1.0, Error::NonFinite),
        (&good, f64::NAN, Error::NonFinite),
        (&good, f64::INFINITY, Error::NonFinite),
        (
            &[0.0, 3.0],
            1.0,
            Error::DimensionMismatch {
                expected: 3,
                found: 2,
            },
        ),
        (&[1.5, 3.0, 0.25], 1.0, Error::OutOfBounds),
        (&[0.0, 3.0, -0.01], 1.0, Error::OutOfBounds),
    ];
    let mut scratch = vec![0.0; 20];
    for (x, y, err) in cases {
        assert_eq!(gp.add(x, y), Err(err), "{x:?} {y}");
        assert_eq!(snapshot(&gp), before);
        if y.is_finite() {
            assert_eq!(gp.predict(x, &mut scratch), Err(err));
        }
    }
    assert!(matches!(
        gp.predict(&good, &mut scratch[..2]),
        Err(Error::BufferTooSmall { .. })
    ));
    let mut bad = gp.hyperparameters().unwrap();
    for (field, value, err) in [
        (0, f64::NAN, Error::NonFinite),
        (0, -1.0, Error::OutOfBounds),
        (0, 0.0, Error::OutOfBounds),
        (1, 0.0, Error::OutOfBounds),
        (2, -1e-3, Error::OutOfBounds),
        (2, f64::INFINITY, Error::NonFinite),
    ] {
        let mut h = bad;
        match field {
            0 => h.length_scales[1] = value,
            1 => h.signal_variance = value,
            _ => h.noise_variance = value,
        }
        assert_eq!(gp.set_hyperparameters(&h), Err(err));
        assert_eq!(snapshot(&gp), before);
    }
    // Valid but absurd: every factorisation overflows, so the old factor
    // must come back.
    bad = gp.standardised_hyperparameters();
    bad.signal_variance = f64::MAX;
    bad.noise_variance = f64::MAX;
    assert_eq!(
        gp.set_standardised_hyperparameters(&bad),
        Err(Error::NotPositiveDefinite)
    );
    assert_eq!(snapshot(&gp), before);
    // The fit's errors leave it unchanged too.
    assert_a_short_fit_changes_nothing(&mut gp, 3);
}

/// A fit given `len` < [`Gp::fit_work_len`] entries of work fails with
/// BufferTooSmall and leaves the model as it was.
fn assert_a_short_fit_changes_nothing<S: Storage>(gp: &mut GpModel<S>, len: usize) {
    let before = snapshot(gp);
    let mut short = vec![0.0; len];
    assert!(matches!(
        gp.fit(1, 0, &mut short),
        Err(Error::BufferTooSmall { .. })
    ));
    assert_eq!(snapshot(gp), before);
}

#[test]
fn an_append_that_cannot_be_factorised_leaves_the_model_unchanged() {
    let c = config(2, 4, KernelKind::Matern52);
    let mut buf = Vec::new();
    let mut gp = empty(&c, &mut buf);
    let mut h = gp.standardised_hyperparameters();
    h.signal_variance = f64::MAX;
    h.noise_variance = f64::MAX;
    gp.set_standardised_hyperparameters(&h).unwrap();
    let before = snapshot(&gp);
    assert_eq!(gp.add(&[0.0, 3.0], 1.0), Err(Error::NotPositiveDefinite));
    assert_eq!(snapshot(&gp), before);
}

#[test]
fn invalid_configurations_name_the_field() {
    let base = config(2, 10, KernelKind::Matern52);
    let mut c = base;
    c.dim = 0;
    assert_eq!(Gp::required_len(&c), Err(Error::InvalidConfig("dim")));
    c.dim = MAX_DIM + 1;
    assert_eq!(Gp::required_len(&c), Err(Error::InvalidConfig("dim")));
    let mut c = base;
    c.upper[1] = c.lower[1];
    assert_eq!(Gp::required_len(&c), Err(Error::InvalidConfig("upper")));
    let mut c = base;
    c.lower[0] = f64::NAN;
    assert_eq!(Gp::required_len(&c), Err(Error::InvalidConfig("lower")));
    let mut c = base;
    c.capacity = 0;
    assert_eq!(Gp::required_len(&c), Err(Error::InvalidConfig("capacity")));
    let mut c = base;
    c.capacity = usize::MAX / 2;
    assert_eq!(Gp::required_len(&c), Err(Error::InvalidConfig("capacity")));
    let mut c = base;
    c.fit.noise_variance_bounds = [0.0, 1.0];
    assert_eq!(
        Gp::required_len(&c),
        Err(Error::InvalidConfig("fit.noise_variance_bounds"))
    );
    let mut c = base;
    c.initial = Some(user_hyperparameters(&c, &[0.1, f64::NAN], 1.0, 0.1));
    assert_eq!(Gp::required_len(&c), Err(Error::InvalidConfig("initial")));
    let mut c = base;
    c.fit.jitter = -1.0;
    assert_eq!(
        Gp::required_len(&c),
        Err(Error::InvalidConfig("fit.jitter"))
    );
    // Each start is a bounded search, but 2⁶⁴ of them would never end.
    let mut c = base;
    c.fit.restarts = MAX_FIT_RESTARTS;
    assert!(Gp::required_len(&c).is_ok());
    c.fit.restarts = MAX_FIT_RESTARTS + 1;
    assert_eq!(
        Gp::required_len(&c),
        Err(Error::InvalidConfig("fit.restarts"))
    );
    for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        for entry in 0..6 {
            let mut prior = LogNormalPrior::default();
            let fields = [
                &mut prior.length_scale,
                &mut prior.signal_variance,
                &mut prior.noise_variance,
            ];
            if let Some(v) = fields.into_iter().flatten().nth(entry) {
                *v = bad;
            }
            let mut c = base;
            c.fit.prior = Some(prior);
            assert_eq!(
                Gp::required_len(&c),
                Err(Error::InvalidConfig("fit.prior")),
                "{entry} = {bad}"
            );
        }
    }
}

#[test]
fn user_units_convert_to_and_from_the_internal_units() {
    let (c, mut gp, _) = observed(config(2, 10, KernelKind::Matern52), 6, 8);
    let h = user_hyperparameters(&c, &[0.3, 0.6], 50.0, 0.5);
    gp.set_hyperparameters(&h).unwrap();
    let (_, scale) = gp.output_standardisation();
    let s = gp.standardised_hyperparameters();
    assert!(relative_error(s.length_scales[0], 0.3) < 1e-15);
    assert!(relative_error(s.length_scales[1], 0.6) < 1e-15);
    assert!(relative_error(s.signal_variance, 50.0 / (scale * scale)) < 1e-15);
    let back = gp.hyperparameters().unwrap();
    for i in 0..2 {
        assert!(relative_error(back.length_scales[i], h.length_scales[i]) < 1e-15);
    }
    // The seam's distance is in the user's length scales.
    let (a, b) = ([0.5, 2.5], [-0.25, 4.0]);
    let want =
        ((a[0] - b[0]) / h.length_scales[0]).powi(2) + ((a[1] - b[1]) / h.length_scales[1]).powi(2);
    let got = Posterior::squared_distance_in_length_scales(&gp, &a, &b);
    assert!(relative_error(got, want) < 1e-14, "{got} vs {want}");
    let first = Posterior::squared_distance_in_length_scales(&gp, &a[..1], &b);
    assert!(relative_error(first, ((a[0] - b[0]) / h.length_scales[0]).powi(2)) < 1e-14);
    assert!(relative_error(back.noise_variance, 0.5) < 1e-15);
}

#[test]
fn the_posterior_seam_agrees_with_predict() {
    let (c, gp, mut rng) = observed(config(3, 20, KernelKind::Matern52), 12, 9);
    let (mean, scale) = gp.output_standardisation();
    let x = random_point(&mut rng, &c);
    let mut w = vec![0.0; 12];
    let mu = gp.whiten(&x, &mut w).unwrap();
    let var = gp.prior_covariance(&x, &x) - w.iter().map(|v| v * v).sum::<f64>();
    let (pm, pv) = gp.predict(&x, &mut [0.0; 12]).unwrap();
    assert!(relative_error(mean + scale * mu, pm) < 1e-14);
    assert!(relative_error(scale * scale * var, pv) < 1e-12);
    assert_eq!(Posterior::len(&gp), 12);
    assert_eq!(gp.input_dim(), 3);
    assert_eq!(
        gp.noise_variance(),
        gp.standardised_hyperparameters().noise_variance
    );
    assert_eq!(
        gp.whiten(&x[..2], &mut w),
        Err(Error::DimensionMismatch {
            expected: 3,
            found: 2
        })
    );
}

#[test]
fn jitter_escalates_deterministically_on_a_duplicated_point() {
    let mut c = config(2, 6, KernelKind::Matern52);
    c.fit.fixed = true;
    c.fit.jitter = 0.0;
    // σ_n² = 1e-300 (the rule wants it positive) is lost against k(x, x) = 1.
    c.initial = Some(user_hyperparameters(&c, &[0.3, 0.3], 1.0, 1e-300));
    let mut buf = Vec::new();
    let mut gp = empty(&c, &mut buf);
    gp.add(&[0.2, 3.0], 1.0).unwrap();
    assert_eq!(gp.jitter(), 0.0);
    // Without jitter the duplicate makes K numerically singular.
    gp.add(&[0.2, 3.0], 1.5).unwrap();
    assert_eq!(gp.jitter(), MIN_ESCALATED_JITTER);
    gp.add(&[-0.5, 4.0], -1.0).unwrap();
    let (m, v) = gp.predict(&[0.2, 3.0], &mut [0.0; 6]).unwrap();
    assert!(m.is_finite() && v.is_finite() && v >= 0.0);
    // Two equal observations at jitter ε average: the mean sits between them.
    assert!(m > 1.0 && m < 1.5, "{m}");
    // A rebuild from the base jitter climbs the same ladder to the same bits.
    let before = snapshot(&gp);
    let h = gp.standardised_hyperparameters();
    gp.set_standardised_hyperparameters(&h).unwrap();
    assert_eq!(snapshot(&gp), before);
}

#[test]
fn joint_samples_have_the_joint_posterior_moments_and_fixed_bits() {
    let (c, gp, mut rng) = observed(config(2, 20, KernelKind::Matern52), 15, 10);
    let m = 4;
    let pts: Vec<f64> = (0..m).flat_map(|_| random_point(&mut rng, &c)).collect();
    let mut mean = vec![0.0; m];
    let mut cov = vec![0.0; m * m];
    let mut work = vec![0.0; Gp::joint_samples_work_len(&c, m)];
    gp.joint_posterior(&pts, &mut mean, &mut cov, &mut work)
        .unwrap();
    let count = 40_000;
    let mut samples = vec![0.0; count * m];
    let jitter = gp
        .joint_samples(&pts, &mut Rng::new(1, 2), &mut samples, &mut work)
        .unwrap();
    assert_eq!(jitter, c.fit.jitter);
    let mut again = vec![0.0; 10 * m];
    gp.joint_samples(&pts, &mut Rng::new(1, 2), &mut again, &mut work)
        .unwrap();
    assert_eq!(
        again.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
        samples[..10 * m]
            .iter()
            .map(|v| v.to_bits())
            .collect::<Vec<_>>()
    );
    for i in 0..m {
        for j in 0..m {
            let sd = (cov[i * m + i] * cov[j * m + j]).sqrt();
            let mi: f64 = samples.iter().skip(i).step_by(m).sum::<f64>() / count as f64;
            let mj: f64 = samples.iter().skip(j).step_by(m).sum::<f64>() / count as f64;
            let cij: f64 = samples
                .chunks_exact(m)
                .map(|s| (s[i] - mi) * (s[j] - mj))
                .sum::<f64>()
                / count as f64;
            // Monte Carlo: mean error σ/√N, covariance error ≈ σᵢσⱼ √2/√N; 5 of each.
            let n = (count as f64).sqrt();
            assert!((mi - mean[i]).abs() < 5.0 * cov[i * m + i].sqrt() / n);
            assert!(
                (cij - cov[i * m + j]).abs() < 5.0 * 1.5 * sd / n,
                "({i},{j})"
            );
        }
    }
    assert!(matches!(
        gp.joint_samples(&pts, &mut Rng::new(1, 2), &mut samples[..5], &mut work),
        Err(Error::DimensionMismatch { .. })
    ));
}

/// n points in the unit-box-scaled config with outputs drawn from the GP
/// with unit-box length scales `ls`, σ² = 1 and noise `noise`.
fn draw_from_gp(
    c: &GpConfig,
    n: usize,
    ls: &[f64],
    noise: f64,
    seed: u64,
) -> (Vec<Vec<f64>>, Vec<f64>) {
    let mut rng = Rng::new(seed, 0);
    let xs: Vec<Vec<f64>> = (0..n).map(|_| random_point(&mut rng, c)).collect();
    let user_ls: Vec<f64> = (0..c.dim)
        .map(|i| ls[i] * (c.upper[i] - c.lower[i]))
        .collect();
    let k = DMatrix::from_fn(n, n, |i, j| {
        kernel_reference(c.kernel, &user_ls, 1.0, &xs[i], &xs[j]) + if i == j { noise } else { 0.0 }
    });
    // y = 3 + 10 L ε with L Lᵀ = K + noise I.
    let l = k.cholesky().expect("K + noise I is positive definite").l();
    let eps = DVector::from_iterator(n, (0..n).map(|_| rng.normal()));
    let ys = (l * eps).iter().map(|v| 3.0 + 10.0 * v).collect();
    (xs, ys)
}

#[test]
fn the_fit_recovers_known_length_scales() {
    let mut c = config(2, 200, KernelKind::Matern52);
    c.fit.restarts = 2;
    let truth = [0.15, 0.5];
    let (xs, ys) = draw_from_gp(&c, 200, &truth, 1e-4, 21);
    let mut buf = Vec::new();
    let mut gp = empty(&c, &mut buf);
    for (x, y) in xs.iter().zip(&ys) {
        gp.add(x, *y).unwrap();
    }
    let lml_before = gp.log_marginal_likelihood();
    let mut work = vec![0.0; Gp::fit_work_len(&c)];
    let report = gp.fit(7, 0, &mut work).unwrap();
    assert!(report.log_marginal_likelihood > lml_before);
    assert_eq!(report.starts, 3);
    let s = gp.standardised_hyperparameters();
    // One GP draw of 200 points pins the length scales to about ±10 %;
    // 25 % is allowed.
    for i in 0..2 {
        assert!(
            relative_error(s.length_scales[i], truth[i]) < 0.25,
            "ℓ_{i} = {} vs {}",
            s.length_scales[i],
            truth[i]
        );
    }
    assert!(relative_error(report.log_marginal_likelihood, gp.log_marginal_likelihood()) < 1e-15);
}

#[test]
fn the_same_seed_gives_the_same_fit_bit_for_bit() {
    let c = config(3, 40, KernelKind::Matern52);
    let run = |seed: u64| {
        let mut buf = Vec::new();
        let mut gp = filled(&c, &mut buf, 30, 13, &[0.25, 0.25, 0.25], 1.0, 1e-3);
        let mut work = vec![0.0; Gp::fit_work_len(&c)];
        let report = gp.fit(seed, 4, &mut work).unwrap();
        (snapshot(&gp), report.evaluations)
    };
    assert_eq!(run(99), run(99));
}

#[test]
fn fitting_without_observations_or_with_fixed_hyperparameters_changes_nothing() {
    let mut c = config(2, 10, KernelKind::Matern52);
    let mut buf = Vec::new();
    let mut work = vec![0.0; Gp::fit_work_len(&c)];
    let mut gp = empty(&c, &mut buf);
    assert_eq!(gp.fit(1, 0, &mut work), Err(Error::NoObservations));
    c.fit.fixed = true;
    let mut gp = empty(&c, &mut buf);
    gp.add(&[0.0, 3.0], 5.0).unwrap();
    gp.add(&[0.5, 4.0], 9.0).unwrap();
    let before = snapshot(&gp);
    let report = gp.fit(1, 0, &mut work).unwrap();
    assert_eq!(report.starts, 0);
    assert_eq!(snapshot(&gp), before);
    // Fixed: outputs are centred, not scaled, so σ² keeps user units.
    assert_eq!(gp.output_standardisation(), (7.0, 1.0));
    assert_eq!(gp.hyperparameters().unwrap().signal_variance, 1.0);
}

/// One of a few awkward values, or an in-range one.
fn awkward(rng: &mut Rng, lo: f64, hi: f64) -> f64 {
    match rng.below(8) {
        0 => f64::NAN,
        1 => f64::INFINITY,
        2 => f64::NEG_INFINITY,
        3 => f64::MAX,
        4 => -1e-300,
        5 => hi + 1e-9,
        _ => rng.uniform_in(lo, hi),
    }
}

#[test]
fn arbitrary_inputs_give_errors_or_finite_results_never_panics() {
    let c = config(3, 12, KernelKind::Matern32);
    let mut buf = Vec::new();
    let mut gp = empty(&c, &mut buf);
    let mut work = vec![0.0; Gp::fit_work_len(&c)];
    let mut rng = Rng::new(77, 0);
    for round in 0..3000 {
        let len = rng.below(5);
        let x: Vec<f64> = (0..len)
            .map(|i| awkward(&mut rng, c.lower[i % 3], c.upper[i % 3]))
            .collect();
        let scratch_len = rng.below(30);
        let mut scratch = vec![0.0; scratch_len];
        let before = gp.len();
        match rng.below(7) {
            0 | 1 => {
                let y = awkward(&mut rng, -50.0, 50.0);
                let ok = gp.add(&x, y).is_ok();
                assert_eq!(gp.len(), before + usize::from(ok));
            }
            2 => {
                if let Ok((m, v)) = gp.predict(&x, &mut scratch) {
                    assert!(m.is_finite() && v.is_finite() && v >= 0.0);
                }
            }
            3 => {
                if let Ok(cv) = gp.posterior_covariance(&x, &x, &mut scratch) {
                    assert!(cv.is_finite());
                }
            }
            4 => {
                let m = rng.below(3);
                let mut mean = vec![0.0; rng.below(4)];
                let mut cov = vec![0.0; rng.below(10)];
                if gp
                    .joint_posterior(&x, &mut mean, &mut cov, &mut scratch)
                    .is_ok()
                {
                    assert!(mean.iter().chain(&cov).all(|v| v.is_finite()));
                }
                let mut samples = vec![0.0; m * 2];
                let mut w = vec![0.0; rng.below(200)];
                if gp
                    .joint_samples(&x, &mut Rng::new(1, round), &mut samples, &mut w)
                    .is_ok()
                {
                    assert!(samples.iter().all(|v| v.is_finite()));
                }
            }
            5 => {
                if let Ok(mut h) = gp.hyperparameters() {
                    h.length_scales[rng.below(3)] = awkward(&mut rng, 0.1, 2.0);
                    h.noise_variance = awkward(&mut rng, 0.0, 1.0);
                    let _ = gp.set_hyperparameters(&h);
                }
            }
            _ => {
                let cut = rng.below(work.len() + 1);
                let _ = gp.fit(round, 0, &mut work[..cut]);
                let _ = gp.fit(round, 0, &mut work);
            }
        }
        assert!(gp.log_marginal_likelihood().is_finite() || gp.is_empty());
        match gp.hyperparameters() {
            Ok(h) => assert!(h.signal_variance.is_finite() && h.noise_variance.is_finite()),
            // Only user-unit variances of rewards beyond 1e154 overflow.
            Err(e) => {
                assert_eq!(e, Error::NumericalFailure);
                assert!(gp.output_standardisation().1 > 1e150);
            }
        }
    }
    assert!(!gp.is_empty());
}

/// The two-pass formulas as they were before the scaling: Σy / n and
/// √(Σ(y − ȳ)² / n), plain.
fn plain_standardisation(y: &[f64]) -> (f64, f64) {
    let n = y.len() as f64;
    let mean = y.iter().sum::<f64>() / n;
    let std = (y.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / n).sqrt();
    (mean, if std > 0.0 { std } else { 1.0 })
}

#[test]
fn scaled_standardisation_has_the_bits_of_the_plain_formulas_on_ordinary_rewards() {
    let mut rng = Rng::new(41, 0);
    for round in 0..2000 {
        let n = 1 + rng.below(40);
        let magnitude = 10f64.powf(rng.uniform_in(-6.0, 6.0));
        let offset = if round % 3 == 0 {
            0.0
        } else {
            rng.normal() * 1e3
        };
        let y: Vec<f64> = (0..n).map(|_| offset + magnitude * rng.normal()).collect();
        let (mean, std) = plain_standardisation(&y);
        let got = model::standardisation(y.iter().copied(), false).unwrap();
        assert_eq!(
            (got.0.to_bits(), got.1.to_bits()),
            (mean.to_bits(), std.to_bits())
        );
        let fixed = model::standardisation(y.iter().copied(), true).unwrap();
        assert_eq!((fixed.0.to_bits(), fixed.1), (mean.to_bits(), 1.0));
        for v in &y {
            let plain = (v - mean) / std;
            assert_eq!(
                model::standardised(*v, mean, std).to_bits(),
                plain.to_bits()
            );
            assert_eq!(
                model::standardised(*v, mean, 1.0).to_bits(),
                (v - mean).to_bits()
            );
            let var = rng.uniform() * 3.0;
            assert_eq!(
                model::times_square(var, std).to_bits(),
                (std * std * var).to_bits()
            );
            assert_eq!(
                model::over_square(var, std).to_bits(),
                (var / (std * std)).to_bits()
            );
        }
    }
}

#[test]
fn rewards_of_any_finite_magnitude_are_standardised_without_overflow() {
    // Σy and Σ(y − ȳ)² of these overflow unscaled; the scaled statistics are
    // those of y / 1e300 times 1e300 (relative 1e-15).
    let y = [1e308, -1e308, 5e307, f64::MAX, -f64::MAX, 0.0];
    let (mean, std) = model::standardisation(y.iter().copied(), false).unwrap();
    let small: Vec<f64> = y.iter().map(|v| v / 1e300).collect();
    let (m_ref, s_ref) = plain_standardisation(&small);
    assert!((mean - m_ref * 1e300).abs() <= 1e-15 * (std));
    assert!((std / (s_ref * 1e300) - 1.0).abs() < 1e-15);
    for v in y {
        let z = model::standardised(v, mean, std);
        assert!(z.is_finite() && z.abs() <= (y.len() as f64).sqrt());
    }
    assert_eq!(
        model::standardisation([f64::MAX, f64::MAX].into_iter(), false),
        Some((f64::MAX, 1.0))
    );
}

#[test]
fn rewards_scaled_by_a_power_of_two_give_the_same_model_bit_for_bit() {
    // Standardisation makes the model invariant under y → 2ᵏ y, exactly:
    // the factor, z and the standardised posterior are the same bits, the
    // user-unit predictions 2ᵏ μ and 4ᵏ σ², or Err(NumericalFailure) when
    // 4ᵏ σ² exceeds f64::MAX. Before the scaling, k = 1000 was NonFinite.
    let c = config(2, 12, KernelKind::Matern52);
    let mut rng = Rng::new(8, 0);
    let xs: Vec<Vec<f64>> = (0..10).map(|_| random_point(&mut rng, &c)).collect();
    let queries: Vec<Vec<f64>> = (0..5).map(|_| random_point(&mut rng, &c)).collect();
    let build = |k: i32| {
        let mut buf = vec![0.0; Gp::required_len(&c).unwrap()];
        {
            let mut gp = Gp::new(&c, &mut buf[..]).unwrap();
            for x in &xs {
                gp.add(x, libm::scalbn(target(&c, x), k)).unwrap();
            }
        }
        buf
    };
    let reference = build(0);
    for k in [-1000, -60, 60, 500, 1000] {
        let mut buf = build(k);
        let gp = Gp::new(&c, &mut buf[..]).unwrap();
        let mut rebuilt = gp;
        for x in &xs {
            rebuilt.add(x, libm::scalbn(target(&c, x), k)).unwrap();
        }
        let mut ref_buf = reference.clone();
        let mut gp0 = Gp::new(&c, &mut ref_buf[..]).unwrap();
        for x in &xs {
            gp0.add(x, target(&c, x)).unwrap();
        }
        let (v0, v1) = (gp0.view(), rebuilt.view());
        assert_eq!(v0.l, v1.l, "factor, k = {k}");
        assert_eq!(v0.z, v1.z, "z, k = {k}");
        let mut w = vec![0.0; 12];
        for q in &queries {
            let (m0, s0) = gp0.predict(q, &mut w).unwrap();
            let mean = libm::scalbn(m0, k);
            let var = libm::scalbn(s0, 2 * k);
            match rebuilt.predict(q, &mut w) {
                Ok((m, s)) => assert_eq!((m, s), (mean, var), "k = {k}"),
                Err(e) => {
                    assert_eq!(e, Error::NumericalFailure);
                    assert!(!var.is_finite(), "k = {k}: {var} is representable");
                }
            }
        }
        let h0 = gp0.hyperparameters().unwrap();
        match rebuilt.hyperparameters() {
            Ok(h) => assert_eq!(h.signal_variance, libm::scalbn(h0.signal_variance, 2 * k)),
            Err(e) => {
                assert_eq!(e, Error::NumericalFailure);
                assert!(!libm::scalbn(h0.signal_variance, 2 * k).is_finite());
            }
        }
    }
}

/// An empty model over two inputs with fixed hyperparameters, whose
/// outputs are only centred.
fn centred_only() -> TestGp {
    let mut c = config(2, 6, KernelKind::Matern52);
    c.fit.fixed = true;
    TestGp::new(&c, [0.0; 2048]).unwrap()
}

#[test]
fn centred_rewards_beyond_the_range_are_refused_with_their_own_error() {
    // Fixed hyperparameters only centre: |y − ȳ| must stay below f64::MAX.
    let mut gp = centred_only();
    gp.add(&[0.0, 3.0], f64::MAX).unwrap();
    gp.add(&[0.5, 4.0], f64::MAX).unwrap();
    let before = snapshot(&gp);
    // ȳ would be MAX / 3, and −MAX − ȳ overflows.
    assert_eq!(gp.add(&[0.2, 2.5], -f64::MAX), Err(Error::RewardRange));
    assert_eq!(snapshot(&gp), before);
    // 1.0 is within range of ȳ but its weight overflows (see below); MAX
    // itself centres to 0.
    assert_eq!(gp.add(&[0.2, 2.5], 1.0), Err(Error::RewardRange));
    gp.add(&[0.2, 2.5], f64::MAX).unwrap();
}

#[test]
fn centred_rewards_whose_weights_overflow_are_refused_and_change_nothing() {
    // Found by the call_sequence fuzz target: every |y − ȳ| is below
    // f64::MAX, but two such outputs at one input make z = L⁻¹ỹ overflow
    // (its second entry divides by the small √(noise) pivot); the model
    // once kept the infinite z, and its checkpoint no longer loaded.
    let mut gp = centred_only();
    gp.add(&[0.0, 3.0], f64::MAX).unwrap();
    let before = snapshot(&gp);
    assert_eq!(gp.add(&[0.0, 3.0], 1e155), Err(Error::RewardRange));
    assert_eq!(snapshot(&gp), before);
    gp.add(&[0.0, 3.0], f64::MAX).unwrap();
    assert!(gp.view().z[..2].iter().all(|v| v.is_finite()));
}

#[test]
fn the_mean_from_its_weights_matches_predict_and_its_gradient_central_differences() {
    for kind in [
        KernelKind::Matern52,
        KernelKind::Matern32,
        KernelKind::SquaredExponential,
    ] {
        let c = config(3, 20, kind);
        let mut buf = Vec::new();
        let gp = filled(&c, &mut buf, 15, 4, &[0.3, 0.5, 0.4], 1.3, 1e-3);
        let mut alpha = vec![0.0; 15];
        gp.mean_weights(&mut alpha).unwrap();
        // α against the dense oracle: (K + σ_n² I)⁻¹ ỹ by nalgebra.
        let want = Dense::new(&gp).alpha();
        for (a, w) in alpha.iter().zip(want.iter()) {
            assert!(
                (a - w).abs() <= 1e-9 * (1.0 + w.abs()),
                "{kind:?}: {a} vs {w}"
            );
        }
        let mut rng = Rng::new(8, 1);
        let mut scratch = vec![0.0; 15];
        for _ in 0..10 {
            let x = random_point(&mut rng, &c);
            let mut g = [0.0; 3];
            let m = gp.mean_with_gradient(&alpha, &x, &mut g).unwrap();
            let (pm, _) = gp.predict(&x, &mut scratch).unwrap();
            // Two orders of the same sums: rounding only.
            assert!(relative_error(m, pm) < 1e-12, "{kind:?}: {m} vs {pm}");
            for j in 0..3 {
                let h = 1e-6 * (c.upper[j] - c.lower[j]);
                let (mut xp, mut xm) = (x.clone(), x.clone());
                xp[j] = (x[j] + h).min(c.upper[j]);
                xm[j] = (x[j] - h).max(c.lower[j]);
                let fd = (gp.predict(&xp, &mut scratch).unwrap().0
                    - gp.predict(&xm, &mut scratch).unwrap().0)
                    / (xp[j] - xm[j]);
                // O(h²) truncation, O(ε |μ| / h) rounding (|μ| ~ 100).
                assert!(
                    (g[j] - fd).abs() <= 1e-5 * (1.0 + fd.abs()),
                    "{kind:?} input {j}: {} vs {fd}",
                    g[j]
                );
            }
        }
    }
}

#[test]
fn mean_weights_and_mean_reject_bad_arguments_without_writing() {
    let c = config(2, 10, KernelKind::Matern52);
    let mut buf = Vec::new();
    let gp = filled(&c, &mut buf, 6, 2, &[0.3, 0.5], 1.0, 1e-3);
    let mut short = [7.0; 5];
    assert!(matches!(
        gp.mean_weights(&mut short),
        Err(Error::BufferTooSmall { .. })
    ));
    assert_eq!(short, [7.0; 5]);
    let mut alpha = [0.0; 6];
    gp.mean_weights(&mut alpha).unwrap();
    let mut g = [7.0; 2];
    for (x, e) in [
        (
            vec![0.0, 3.0, 1.0],
            Error::DimensionMismatch {
                expected: 2,
                found: 3,
            },
        ),
        (vec![f64::NAN, 3.0], Error::NonFinite),
        (vec![2.0, 3.0], Error::OutOfBounds),
    ] {
        assert_eq!(gp.mean_with_gradient(&alpha, &x, &mut g), Err(e));
    }
    assert!(
        gp.mean_with_gradient(&alpha[..5], &[0.0, 3.0], &mut g)
            .is_err()
    );
    assert!(
        gp.mean_with_gradient(&alpha, &[0.0, 3.0], &mut g[..1])
            .is_err()
    );
    assert_eq!(g, [7.0; 2]);
}

/// The analytic throw of the C examples (a stand-in for the paper's COMPI
/// throw): landing distance from τ, bearing g0, reward −‖s − b‖² − 0.01 v².
fn throw(s: &[f64], th: &[f64]) -> f64 {
    let u = ((2.0 - th[0]) / 1.6f64).max(0.0);
    let d = 0.8 + 3.7 * u.powf(1.5);
    let (dx, dy) = (s[0] - d * th[1].cos(), s[1] - d * th[1].sin());
    let v = 2.0 / th[0];
    -(dx * dx + dy * dy) - 0.01 * v * v
}

/// A GP over the COMPI boxes holding n uniform throws.
fn throws<'b>(buf: &'b mut Vec<f64>, n: usize, prior: Option<LogNormalPrior>) -> Gp<'b> {
    let half_pi = std::f64::consts::FRAC_PI_2;
    let lower = [1.0, -1.0, 0.4, -half_pi];
    let upper = [2.5, 1.0, 2.0, half_pi];
    let mut c = GpConfig::new(&lower, &upper, n).unwrap();
    c.fit.prior = prior;
    let mut gp = empty(&c, buf);
    let mut rng = Rng::new(0, 5);
    for _ in 0..n {
        let x: Vec<f64> = (0..4).map(|i| rng.uniform_in(lower[i], upper[i])).collect();
        gp.add(&x, throw(&x[..2], &x[2..])).unwrap();
    }
    gp
}

#[test]
fn log_prior_gradient_matches_central_differences() {
    let prior = LogNormalPrior {
        length_scale: [0.3, 1.2],
        signal_variance: [2.0, 0.7],
        noise_variance: [1e-2, 2.0],
    };
    let theta = [0.1f64, -1.5, 0.8, 2.0, 0.3, -6.0];
    let mut g = [0.0; 6];
    let v = log_prior(&prior, &theta, Some(&mut g));
    // The slow reference: the normal log density written out.
    let reference: f64 = theta
        .iter()
        .enumerate()
        .map(|(p, t)| {
            let [m, s] = match p {
                0..=3 => prior.length_scale,
                4 => prior.signal_variance,
                _ => prior.noise_variance,
            };
            -(t - m.ln()).powi(2) / (2.0 * s * s) - (s * (2.0 * std::f64::consts::PI).sqrt()).ln()
        })
        .sum();
    assert!(relative_error(v, reference) < 1e-14);
    let h = 1e-5;
    for p in 0..6 {
        let (mut tp, mut tm) = (theta, theta);
        tp[p] += h;
        tm[p] -= h;
        let fd = (log_prior(&prior, &tp, None) - log_prior(&prior, &tm, None)) / (2.0 * h);
        // A quadratic: central differences are exact up to rounding,
        // O(ε |f| / h) ≈ 1e-10 here.
        assert!((g[p] - fd).abs() < 1e-8, "param {p}: {} vs {fd}", g[p]);
    }
}

/// θ = log of the standardised hyperparameters of a d-input GP.
fn log_theta(gp: &Gp<'_>) -> Vec<f64> {
    let h = gp.standardised_hyperparameters();
    let d = gp.config().dim;
    let mut t: Vec<f64> = h.length_scales[..d].iter().map(|l| l.ln()).collect();
    t.push(h.signal_variance.ln());
    t.push(h.noise_variance.ln());
    t
}

#[test]
fn with_the_log_normal_prior_the_fit_leaves_the_bounds_that_ml_pins() {
    // 60 uniform throws: smooth and deterministic, so plain ML runs along
    // the ridge of long length scales and large σ² to the bounds.
    let n = 60;
    let fit = |prior| {
        let mut buf = Vec::new();
        let mut gp = throws(&mut buf, n, prior);
        let mut work = vec![0.0; Gp::fit_work_len(gp.config())];
        let report = gp.fit(1, 0, &mut work).unwrap();
        let h = gp.standardised_hyperparameters();
        std::println!(
            "{}: ℓ (box widths) {:.3?}, σ² {:.3}, σ_n² {:.2e} (standardised), \
             log p(y|θ) {:.3}, log p(θ) {:.3}",
            if prior.is_some() { "MAP" } else { "ML" },
            &h.length_scales[..4],
            h.signal_variance,
            h.noise_variance,
            report.log_marginal_likelihood,
            report.log_prior
        );
        // The stationarity of the objective the fit maximised.
        let mut g = [0.0; 6];
        gp.log_marginal_likelihood_gradient(&mut g, &mut work)
            .unwrap();
        let theta = log_theta(&gp);
        if let Some(p) = &prior {
            log_prior(p, &theta, Some(&mut g));
        }
        (h, report, g, theta)
    };
    let bounds = FitConfig::default();
    let (ml, ml_report, _, _) = fit(None);
    // On the bound up to the exp(log b) round trip.
    assert!(relative_error(ml.signal_variance, bounds.signal_variance_bounds[1]) < 1e-12);
    assert!(relative_error(ml.noise_variance, bounds.noise_variance_bounds[0]) < 1e-12);
    let (map, map_report, g, theta) = fit(Some(LogNormalPrior::default()));
    let inside = |v: f64, b: [f64; 2]| v > 1.5 * b[0] && v < b[1] / 1.5;
    assert!(inside(map.signal_variance, bounds.signal_variance_bounds));
    assert!(inside(map.noise_variance, bounds.noise_variance_bounds));
    for l in &map.length_scales[..4] {
        assert!(inside(*l, bounds.length_scale_bounds));
    }
    // An interior optimum of log p(y|θ) + log p(θ): its gradient vanishes
    // to the optimiser's tolerance (projected gradient 1e-5 on the
    // objective / n, a few times that after the final refactorisation).
    for (p, gp) in g.iter().enumerate() {
        assert!(gp.abs() < 1e-3 * n as f64, "∂_{p} = {gp} at θ = {theta:?}");
    }
    // ML has the higher likelihood, MAP the higher posterior.
    assert!(ml_report.log_marginal_likelihood > map_report.log_marginal_likelihood);
    let ml_prior = log_prior(
        &LogNormalPrior::default(),
        &[
            ml.length_scales[0].ln(),
            ml.length_scales[1].ln(),
            ml.length_scales[2].ln(),
            ml.length_scales[3].ln(),
            ml.signal_variance.ln(),
            ml.noise_variance.ln(),
        ],
        None,
    );
    assert!(
        map_report.log_marginal_likelihood + map_report.log_prior
            > ml_report.log_marginal_likelihood + ml_prior
    );
}

#[test]
fn a_failed_fit_with_the_prior_leaves_the_model_unchanged() {
    let mut buf = Vec::new();
    let mut gp = throws(&mut buf, 12, Some(LogNormalPrior::default()));
    let len = Gp::fit_work_len(gp.config()) - 1;
    assert_a_short_fit_changes_nothing(&mut gp, len);
}

#[test]
fn buffer_lengths_are_the_sums_of_their_regions() {
    // The figures the ffi's byte counts and the embedded build rely on:
    // x (user and unit box), y, z and the packed factor; the fit's two
    // packed triangles, three vectors and the optimiser's workspace; the
    // joint posterior's m w-vectors; the samples' w-vectors, mean, draws and
    // packed factor.
    for (dim, cap, m) in [(1, 1, 1), (2, 7, 3), (4, 100, 5), (MAX_DIM, 33, 12)] {
        let c = config_of_dim(dim, cap);
        let tri = cap * (cap + 1) / 2;
        assert_eq!(Gp::required_len(&c), Ok(2 * cap * dim + 2 * cap + tri));
        let lbfgs = c.fit.lbfgs.required_len(dim + 2);
        assert_eq!(Gp::fit_work_len(&c), 2 * tri + 3 * cap + lbfgs);
        assert_eq!(Gp::joint_work_len(&c, m), m * cap);
        let samples = m * cap + 2 * m + m * (m + 1) / 2;
        assert_eq!(Gp::joint_samples_work_len(&c, m), samples);
    }
}

/// A default configuration over [0, 1]^dim.
fn config_of_dim(dim: usize, capacity: usize) -> GpConfig {
    GpConfig::new(&[0.0; MAX_DIM][..dim], &[1.0; MAX_DIM][..dim], capacity).unwrap()
}
