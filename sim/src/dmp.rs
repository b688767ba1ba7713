//! A joint-space dynamical movement primitive (DMP) in BOLeRo's formulation:
//! the variant of Mülling et al. (2013, "Learning to select and generalize
//! striking movements in robot table tennis", eq. 9) with a fifth-order
//! moving goal.
//!
//! Per dimension, with execution time τ, start y₀ and goal g (both at rest):
//!
//! ```text
//! τ² ÿ = α_y (β_y (g_t − y) + τ ġ_t − τ ẏ) + τ² g̈_t + f(z)
//! ```
//!
//! where the moving goal g_t is the quintic from (y₀, 0, 0) at t = 0 to
//! (g, 0, 0) at t = τ, g_t = y₀ + (g − y₀)(10u³ − 15u⁴ + 6u⁵) with u = t/τ,
//! and g_t = g, ġ_t = g̈_t = 0 after τ (it keeps pulling to the goal). The
//! forcing term is f(z) = z Σᵢ wᵢ ψᵢ(z) / Σᵢ ψᵢ(z) with ψᵢ(z) = exp(−hᵢ (z −
//! cᵢ)²) over the phase z(t) = b^(t/δ), b = 1 − α_z δ/τ, δ = 1 ms, and α_z
//! chosen so that z(τ) = 0.01. Gains α_y = 25, β_y = α_y/4 (critically
//! damped). Integration is explicit Euler in sub-steps of 1 ms: y ← y + dt ẏ,
//! then ẏ ← ẏ + dt ÿ.
//!
//! With all weights zero, y_t = g_t solves the continuous system exactly
//! (the error e = y − g_t obeys a stable homogeneous equation with e(0) =
//! ė(0) = 0), so the discrete trajectory differs from the minimum-jerk
//! polynomial by the Euler error only: first order in dt.

use std::fmt;

/// Stiffness gain α_y of the transformation system.
pub const ALPHA_Y: f64 = 25.0;
/// Damping gain β_y = α_y / 4: critical damping.
pub const BETA_Y: f64 = ALPHA_Y / 4.0;
/// The phase's reference step δ (BOLeRo's fixed 1 ms), which also fixes the
/// phase's decay per step.
const PHASE_DT: f64 = 0.001;
/// The phase at the end of the movement.
const FINAL_PHASE: f64 = 0.01;
/// Each basis function's value at its neighbour's centre.
const BASIS_OVERLAP: f64 = 0.8;

/// Why a DMP cannot be built.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DmpError {
    /// A start, goal or weight is NaN or infinite.
    NonFinite,
    /// The execution time is not finite or shorter than two steps.
    ExecutionTime,
    /// The integration step is not finite and positive.
    TimeStep,
    /// A forcing term needs at least two basis functions.
    TooFewBasisFunctions,
}

impl fmt::Display for DmpError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            DmpError::NonFinite => "DMP start, goal or weight is not finite",
            DmpError::ExecutionTime => "DMP execution time must be at least two steps",
            DmpError::TimeStep => "DMP time step must be finite and positive",
            DmpError::TooFewBasisFunctions => "DMP forcing term needs at least two basis functions",
        })
    }
}

impl std::error::Error for DmpError {}

/// The forcing term's radial basis functions over the phase, and weights.
#[derive(Debug, Clone, PartialEq)]
struct ForcingTerm<const N: usize> {
    centers: Vec<f64>,
    widths: Vec<f64>,
    /// One row of N weights per basis function.
    weights: Vec<[f64; N]>,
}

/// A DMP over N joints with start and goal at rest.
#[derive(Debug, Clone, PartialEq)]
pub struct Dmp<const N: usize> {
    start: [f64; N],
    goal: [f64; N],
    execution_time: f64,
    dt: f64,
    alpha_z: f64,
    forcing: Option<ForcingTerm<N>>,
}

/// Position, velocity and acceleration of a DMP after `steps` steps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DmpState<const N: usize> {
    pub steps: u64,
    pub y: [f64; N],
    pub yd: [f64; N],
    pub ydd: [f64; N],
}

impl<const N: usize> Dmp<N> {
    /// A DMP from `start` to `goal` in `execution_time` seconds, integrated in
    /// steps of `dt`, without forcing term (all weights zero).
    pub fn new(
        start: [f64; N],
        goal: [f64; N],
        execution_time: f64,
        dt: f64,
    ) -> Result<Self, DmpError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(DmpError::TimeStep);
        }
        if !(execution_time.is_finite() && execution_time >= 2.0 * PHASE_DT.max(dt)) {
            return Err(DmpError::ExecutionTime);
        }
        if !start.iter().chain(&goal).all(|v| v.is_finite()) {
            return Err(DmpError::NonFinite);
        }
        Ok(Self {
            start,
            goal,
            execution_time,
            dt,
            alpha_z: phase_decay(execution_time),
            forcing: None,
        })
    }

    /// Gives the DMP a forcing term: `weights[i]` holds the weights of basis
    /// function i for each joint. Centres are the phase at evenly spaced
    /// times over [0, τ]; widths hᵢ = −ln(0.8)/(cᵢ₊₁ − cᵢ)², so each function
    /// has value 0.8 at its neighbour's centre (the last takes its
    /// predecessor's width), as BOLeRo initialises them. On error the DMP is
    /// unchanged.
    pub fn set_weights(&mut self, weights: Vec<[f64; N]>) -> Result<(), DmpError> {
        let m = weights.len();
        if m < 2 {
            return Err(DmpError::TooFewBasisFunctions);
        }
        if !weights.iter().flatten().all(|w| w.is_finite()) {
            return Err(DmpError::NonFinite);
        }
        let step = self.execution_time / (m - 1) as f64;
        let centers: Vec<f64> = (0..m).map(|i| self.phase(i as f64 * step)).collect();
        let mut widths: Vec<f64> = centers
            .windows(2)
            .map(|c| -BASIS_OVERLAP.ln() / ((c[1] - c[0]) * (c[1] - c[0])))
            .collect();
        widths.push(widths[m - 2]);
        self.forcing = Some(ForcingTerm {
            centers,
            widths,
            weights,
        });
        Ok(())
    }

    /// Execution time τ in seconds.
    pub fn execution_time(&self) -> f64 {
        self.execution_time
    }

    /// Integration step in seconds.
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// The state at t = 0: at the start, at rest.
    pub fn initial_state(&self) -> DmpState<N> {
        DmpState {
            steps: 0,
            y: self.start,
            yd: [0.0; N],
            ydd: [0.0; N],
        }
    }

    /// The phase z(t) = b^(t/δ), b = max(1 − α_z δ/τ, 10⁻¹⁰) (BOLeRo).
    pub fn phase(&self, t: f64) -> f64 {
        let b = (1.0 - self.alpha_z * PHASE_DT / self.execution_time).max(1e-10);
        b.powf(t / PHASE_DT)
    }

    /// The forcing term f(z) for every joint (zero without weights).
    pub fn forcing(&self, z: f64) -> [f64; N] {
        let mut f = [0.0; N];
        if let Some(term) = &self.forcing {
            let mut total = 0.0;
            for ((c, h), w) in term.centers.iter().zip(&term.widths).zip(&term.weights) {
                let psi = (-h * (z - c) * (z - c)).exp();
                total += psi;
                for (fj, wj) in f.iter_mut().zip(w) {
                    *fj += psi * wj;
                }
            }
            // Far outside every centre all ψ underflow: no force rather than 0/0.
            let scale = if total > 0.0 { z / total } else { 0.0 };
            for fj in &mut f {
                *fj *= scale;
            }
        }
        f
    }

    /// The moving goal (g_t, ġ_t, g̈_t) of joint `j` at time t.
    fn moving_goal(&self, j: usize, t: f64) -> (f64, f64, f64) {
        let (y0, g) = (self.start[j], self.goal[j]);
        if t >= self.execution_time {
            return (g, 0.0, 0.0);
        }
        let tau = self.execution_time;
        let u = t / tau;
        let (u2, u3) = (u * u, u * u * u);
        let d = g - y0;
        (
            y0 + d * u3 * (10.0 - 15.0 * u + 6.0 * u2),
            d * u2 * (30.0 - 60.0 * u + 30.0 * u2) / tau,
            d * u * (60.0 - 180.0 * u + 120.0 * u2) / (tau * tau),
        )
    }

    /// Advances `state` by one step dt (one Euler step; BOLeRo's sub-step).
    pub fn step(&self, state: &mut DmpState<N>) {
        let tau = self.execution_time;
        let t = (state.steps + 1) as f64 * self.dt;
        let f = self.forcing(self.phase(t));
        for (j, &fj) in f.iter().enumerate() {
            let (g, gd, gdd) = self.moving_goal(j, t);
            let ydd = (ALPHA_Y * (BETA_Y * (g - state.y[j]) + tau * gd - tau * state.yd[j])
                + tau * tau * gdd
                + fj)
                / (tau * tau);
            state.y[j] += self.dt * state.yd[j];
            state.yd[j] += self.dt * ydd;
            state.ydd[j] = ydd;
        }
        state.steps += 1;
    }
}

/// α_z such that the discrete phase reaches 0.01 after the movement's
/// ⌊τ/δ⌋ steps of δ: α_z = (1 − 0.01^(1/n)) n (BOLeRo's `calculateAlpha`).
fn phase_decay(execution_time: f64) -> f64 {
    let n = (execution_time / PHASE_DT).floor();
    (1.0 - FINAL_PHASE.powf(1.0 / n)) * n
}

#[cfg(test)]
mod tests {
    use super::*;

    fn minimum_jerk(y0: f64, g: f64, t: f64, tau: f64) -> f64 {
        let u = (t / tau).min(1.0);
        y0 + (g - y0) * (10.0 * u.powi(3) - 15.0 * u.powi(4) + 6.0 * u.powi(5))
    }

    /// Largest deviation from the analytic zero-weight trajectory over the
    /// movement and half its duration after, relative to the distance moved.
    fn max_relative_error(tau: f64, dt: f64) -> f64 {
        let start = [0.0, -0.3, 1.0];
        let goal = [1.5, 0.3, -2.0];
        let dmp = Dmp::new(start, goal, tau, dt).unwrap();
        let mut state = dmp.initial_state();
        let steps = (1.5 * tau / dt).round() as u64;
        let mut worst: f64 = 0.0;
        for _ in 0..steps {
            dmp.step(&mut state);
            let t = state.steps as f64 * dt;
            for j in 0..3 {
                let exact = minimum_jerk(start[j], goal[j], t, tau);
                worst = worst.max((state.y[j] - exact).abs() / (goal[j] - start[j]).abs());
            }
        }
        worst
    }

    #[test]
    fn zero_weights_follow_the_minimum_jerk_polynomial_within_euler_error() {
        // Explicit Euler makes the trajectory lag the polynomial by about one
        // step, so the error stays below the distance covered in one step at
        // the polynomial's peak speed, 1.875 (g − y₀)/τ: relative bound
        // 1.875 dt/τ (measured 1.79 dt/τ: 0.45 % at τ = 0.4 s, 0.09 % at 2 s).
        for tau in [0.4, 1.0, 2.0] {
            let dt = 0.001;
            let err = max_relative_error(tau, dt);
            assert!(err < 1.875 * dt / tau, "tau {tau}: {err}");
        }
    }

    #[test]
    fn the_deviation_from_the_polynomial_is_first_order_in_the_step() {
        // Explicit Euler: halving dt halves the error (ratio 2 ± 10 %), so the
        // deviation is integration error, not a wrong formula.
        for tau in [0.4, 1.0] {
            let ratio = max_relative_error(tau, 0.002) / max_relative_error(tau, 0.001);
            assert!((ratio - 2.0).abs() < 0.2, "tau {tau}: ratio {ratio}");
            let ratio = max_relative_error(tau, 0.001) / max_relative_error(tau, 0.0005);
            assert!((ratio - 2.0).abs() < 0.2, "tau {tau}: ratio {ratio}");
        }
    }

    #[test]
    fn after_the_execution_time_the_dmp_settles_at_the_goal() {
        let dmp = Dmp::new([0.2], [1.2], 0.5, 0.001).unwrap();
        let mut state = dmp.initial_state();
        for _ in 0..2000 {
            dmp.step(&mut state);
        }
        assert!((state.y[0] - 1.2).abs() < 1e-6);
        assert!(state.yd[0].abs() < 1e-5);
    }

    #[test]
    fn the_phase_decays_from_one_to_the_final_phase_over_the_movement() {
        let dmp = Dmp::new([0.0], [1.0], 0.8, 0.001).unwrap();
        assert_eq!(dmp.phase(0.0), 1.0);
        assert!((dmp.phase(0.8) - FINAL_PHASE).abs() < 1e-9);
    }

    #[test]
    fn the_forcing_term_is_the_phase_scaled_normalised_rbf_mixture() {
        let weights = vec![[1.0, -2.0], [3.0, 0.5], [-1.0, 4.0], [2.0, 2.0]];
        let mut dmp = Dmp::new([0.0; 2], [1.0; 2], 1.0, 0.001).unwrap();
        dmp.set_weights(weights.clone()).unwrap();
        // Slow reference: centres at z(0), z(1/3), z(2/3), z(1); widths from
        // the overlap of neighbours.
        let c: Vec<f64> = (0..4).map(|i| dmp.phase(i as f64 / 3.0)).collect();
        let h: Vec<f64> = (0..4)
            .map(|i| {
                let k = i.min(2);
                -(0.8f64.ln()) / (c[k + 1] - c[k]).powi(2)
            })
            .collect();
        for z in [1.0, 0.7, 0.3, 0.05, 0.01] {
            let psi: Vec<f64> = (0..4).map(|i| (-h[i] * (z - c[i]).powi(2)).exp()).collect();
            let sum: f64 = psi.iter().sum();
            let f = dmp.forcing(z);
            for j in 0..2 {
                let expected: f64 = z * (0..4).map(|i| weights[i][j] * psi[i]).sum::<f64>() / sum;
                assert!((f[j] - expected).abs() < 1e-12 * expected.abs().max(1.0));
            }
        }
    }

    #[test]
    fn nonzero_weights_bend_the_trajectory_and_zero_weights_do_not() {
        let plain = Dmp::new([0.0], [1.0], 0.5, 0.001).unwrap();
        let mut zero = plain.clone();
        zero.set_weights(vec![[0.0]; 5]).unwrap();
        let mut bent = plain.clone();
        bent.set_weights(vec![[50.0]; 5]).unwrap();
        let (mut a, mut b, mut c) = (
            plain.initial_state(),
            zero.initial_state(),
            bent.initial_state(),
        );
        for _ in 0..250 {
            plain.step(&mut a);
            zero.step(&mut b);
            bent.step(&mut c);
        }
        assert_eq!(a, b);
        assert!(c.y[0] - a.y[0] > 0.01);
    }

    #[test]
    fn invalid_arguments_are_rejected() {
        assert_eq!(
            Dmp::new([f64::NAN], [1.0], 1.0, 0.001),
            Err(DmpError::NonFinite)
        );
        assert_eq!(
            Dmp::new([0.0], [1.0], 0.001, 0.001),
            Err(DmpError::ExecutionTime)
        );
        assert_eq!(Dmp::new([0.0], [1.0], 1.0, 0.0), Err(DmpError::TimeStep));
        let mut dmp = Dmp::new([0.0], [1.0], 1.0, 0.001).unwrap();
        dmp.set_weights(vec![[2.0], [3.0]]).unwrap();
        let before = dmp.clone();
        assert_eq!(
            dmp.set_weights(vec![[1.0]]),
            Err(DmpError::TooFewBasisFunctions)
        );
        assert_eq!(
            dmp.set_weights(vec![[1.0], [f64::INFINITY]]),
            Err(DmpError::NonFinite)
        );
        // A refused change leaves the DMP as it was.
        assert_eq!(dmp, before);
    }
}
