//! Upper-level policies: maps from a context to low-level policy parameters.

pub mod creps;

/// How [`crate::Optimizer::policy`] maps a context s to parameters θ. Costs
/// for n trials, input dimension d = ds + dp, E = `inner_evaluations`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PolicyKind {
    /// The paper's (Metzen 2015, §IV): the affine C-REPS policy
    /// θ = clip(W φ(s)) trained on the observed trials (s_i, θ_i, R_i).
    /// Training after new trials: one C-REPS fit over n samples (a bounded
    /// L-BFGS on the 2 + ds dual variables, O(n ds) per dual evaluation);
    /// a read with unchanged trials: W φ(s), O(dp ds).
    Creps,
    /// The policy on the surrogate (the paper's footnote to §IV):
    /// θ(s) = argmax_θ μ(s, θ) over the parameter box, by DIRECT with E
    /// evaluations and a bounded L-BFGS refinement (analytic gradient of
    /// μ; at most 20 iterations), kept only if better; deterministic. Per
    /// read: O(E + refinement evaluations) mean evaluations of O(n d)
    /// each, plus α = (K + σ_n² I)⁻¹ ỹ, O(n²), once per model state.
    Model,
    /// C-REPS trained on rewards predicted by the GP instead of observed
    /// ones: [`SYNTHETIC_CONTEXTS`] contexts spread over the context box
    /// (the shifted lattice of the ACES context set), [`SYNTHETIC_PARAMS`]
    /// uniform θ for each, reward μ(s, θ). Training once per model state:
    /// α (O(n²)), 500 mean evaluations of O(n d) and one C-REPS fit over
    /// 500 samples; a read with unchanged model: W φ(s).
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
