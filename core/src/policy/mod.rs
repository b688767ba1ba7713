//! Upper-level policies: maps from a context to low-level policy parameters.

pub mod creps;

/// How [`crate::Optimizer::policy`] maps a context s to parameters θ. Costs
/// for n trials, input dimension d = ds + dp, E = `inner_evaluations`; a
/// mean evaluation is O(n d) (one kernel row against the cached α).
/// Measured by `bench policy` (release, n = 100, d = 4, E = 100): Creps
/// 43 µs, Model 230 µs, CrepsModel 1.2 ms for the first read after new
/// trials.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PolicyKind {
    /// The paper's (Metzen 2015, §IV): the affine C-REPS policy
    /// θ = clip(W φ(s)) trained on the observed trials (s_i, θ_i, R_i), a
    /// failed trial with its imputed reward (see [`crate::engine`]).
    /// After new trials: one C-REPS fit over the n samples (bounded L-BFGS
    /// on the 2 + ds dual variables, O(n ds) per dual evaluation); a read
    /// with unchanged trials: W φ(s), O(dp ds).
    Creps,
    /// The policy on the surrogate (the paper's footnote to §IV):
    /// θ(s) = argmax_θ μ(s, θ) over the parameter box, by DIRECT with E
    /// mean evaluations, then a bounded L-BFGS from its point with the
    /// analytic gradient (at most 20 iterations, a few evaluations each),
    /// kept only if better; deterministic. Every read pays the
    /// maximisation (about E + 20 mean evaluations); α = (K + σ_n² I)⁻¹ ỹ,
    /// O(n²), once per model state (a few per cent of a read).
    Model,
    /// C-REPS trained on rewards predicted by the GP instead of observed
    /// ones: [`SYNTHETIC_CONTEXTS`] contexts spread over the context box
    /// (the shifted lattice of the ACES context set), [`SYNTHETIC_PARAMS`]
    /// uniform θ for each, reward μ(s, θ). Once per model state: α, 500 mean
    /// evaluations and one C-REPS fit over 500 samples (16–18 dual evaluations
    /// on the bench task); a read with unchanged model: W φ(s).
    CrepsModel,
}

/// Contexts of the synthetic data set of [`PolicyKind::CrepsModel`]: 50
/// lattice points spread over the context box (minimum spacing ≈ 0.8/√50
/// of the box in 2-D), many more than the 1 + ds coefficients per parameter
/// of the affine policy.
pub const SYNTHETIC_CONTEXTS: usize = 50;
/// Uniform parameter vectors per synthetic context: 10, so 500 samples, five
/// times the paper's 100 trials. After C-REPS' reweighting (KL bound ε = 1)
/// about a quarter of them count (effective samples 110–133 of 500 on the
/// engine's tests), several times the 1 + ds coefficients per parameter
/// (at most 40 in all, ds = 4, dp = 8). Memory: 500 (ds + dp + 2) f64 of
/// the shared scratch.
pub const SYNTHETIC_PARAMS: usize = 10;
