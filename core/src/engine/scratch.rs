//! The regions each phase of the engine cuts from the shared scratch
//! (`work` of [`super::layout::Layout`]): a maximisation over the parameter
//! box (UCB's selection, the model policy) and a C-REPS fit (the policy
//! kinds on the trials and on the model).

use super::{Config, REFINE};
use crate::optimise::direct::DirectConfig;
use crate::plan::regions;
use crate::policy::creps::CrepsConfig;
use crate::policy::{SYNTHETIC_CONTEXTS, SYNTHETIC_PARAMS};

/// The scratch of a maximisation over the parameter box by DIRECT with
/// the inner budget and the L-BFGS refinement of its point (UCB's
/// selection, the model policy), then `posterior` entries for the
/// objective's own scratch.
pub(super) struct Maximise {
    pub(super) direct: DirectConfig,
    param_dim: usize,
    posterior: usize,
}

impl Maximise {
    pub(super) fn new(c: &Config, posterior: usize) -> Self {
        Maximise {
            direct: DirectConfig {
                max_evaluations: c.inner_evaluations,
            },
            param_dim: c.param_dim,
            posterior,
        }
    }
}

regions! {
    /// The regions of [`Maximise`].
    pub(super) struct MaximiseRegions<R> = Maximise |plan, a| {
        pub(super) direct: R = a.take(plan.direct.required_len(plan.param_dim))?,
        pub(super) refine: R = a.take(REFINE.required_len(plan.param_dim))?,
        pub(super) posterior: R = a.take(plan.posterior)?,
    }
}

/// The scratch of a C-REPS fit on m samples: the synthetic contexts'
/// lattice (none on the trials), the samples' contexts (m × context_dim),
/// parameters (m × param_dim) and rewards, the weights being fitted
/// (param_dim × (1 + context_dim)) and C-REPS's own workspace.
pub(super) struct CrepsOn {
    lattice: usize,
    samples: usize,
    context_dim: usize,
    param_dim: usize,
}

impl CrepsOn {
    /// C-REPS on `n` trials.
    pub(super) fn trials(c: &Config, n: usize) -> Self {
        CrepsOn {
            lattice: 0,
            samples: n,
            context_dim: c.context_dim,
            param_dim: c.param_dim,
        }
    }

    /// C-REPS on the model's [`SYNTHETIC_CONTEXTS`] × [`SYNTHETIC_PARAMS`]
    /// predicted samples.
    pub(super) fn synthetic(c: &Config) -> Self {
        CrepsOn {
            lattice: SYNTHETIC_CONTEXTS * c.context_dim,
            samples: SYNTHETIC_CONTEXTS * SYNTHETIC_PARAMS,
            context_dim: c.context_dim,
            param_dim: c.param_dim,
        }
    }
}

regions! {
    /// The regions of [`CrepsOn`].
    pub(super) struct CrepsRegions<R> = CrepsOn |plan, a|
        let (m, ds, dp) = (plan.samples, plan.context_dim, plan.param_dim);
    {
        pub(super) lattice: R = a.take(plan.lattice)?,
        pub(super) contexts: R = a.take_matrix(m, ds)?,
        pub(super) params: R = a.take_matrix(m, dp)?,
        pub(super) rewards: R = a.take(m)?,
        pub(super) weights: R = a.take_matrix(dp, 1 + ds)?,
        pub(super) creps: R = a.take(CrepsConfig::default().required_len(m, ds, dp))?,
    }
}
