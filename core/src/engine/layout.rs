//! The optimiser's buffer as plans ([`crate::plan`]): the whole buffer
//! (the GP, the acquisition, the scratch, the state kept between calls)
//! and the regions each phase cuts from the scratch, each described once,
//! so that the size [`super::Optimizer::required_len`] reports and the
//! regions the optimiser uses cannot disagree.

use super::scratch::{CrepsOn, Maximise};
use super::{Config, MAX_BUFFER_LEN, gp_config, select};
use crate::Error;
use crate::acquisition::aces::{ValidAcesConfig, largest};
use crate::gp::{Gp, GpConfig, ValidGpConfig};
use crate::plan::{Plan, regions};

/// The whole buffer of a validated configuration, in this order: the GP,
/// the acquisition (empty for Random and UCB), the scratch every phase
/// shares (the phases never overlap), then the state kept between calls.
pub(super) struct Layout {
    pub(super) gp: ValidGpConfig,
    pub(super) aces: Option<ValidAcesConfig>,
    gp_len: usize,
    aces_len: usize,
    work: usize,
    kept: Kept,
}

regions! {
    /// The regions of [`Layout`].
    pub(super) struct Regions<R, F> = Layout |plan, a| {
        pub(super) gp: R = a.take(plan.gp_len)?,
        pub(super) acquisition: R = a.take(plan.aces_len)?,
        pub(super) work: R = a.take(plan.work)?,
        pub(super) kept: KeptRegions<R, F> = plan.kept.lay_out(a)?,
    }
}

impl Layout {
    /// Validates `c` and sizes its buffer. A size of more than
    /// [`MAX_BUFFER_LEN`] is Err(InvalidConfig) naming the field that
    /// drives the largest part.
    pub(super) fn new(c: &Config) -> Result<Self, Error> {
        let aces = c.check_fields()?;
        let gp = gp_config(c)?.check().map_err(engine_field)?;
        let gp_len = Gp::valid_len(&gp).map_err(engine_field)?;
        let (aces_len, aces_field) = match &aces {
            Some(a) => (a.required_len(), largest(&a.config().parts())),
            None => (0, "strategy"),
        };
        let (work, work_field) = work_len(c, gp.config());
        let kept = Kept {
            weights: c.param_dim * (1 + c.context_dim),
            capacity: c.capacity,
        };
        let layout = Layout {
            gp,
            aces,
            gp_len,
            aces_len,
            work,
            kept,
        };
        if layout.required_len() > MAX_BUFFER_LEN {
            let parts = [
                (gp_len, "capacity"),
                (aces_len, aces_field),
                (work, work_field),
                (layout.kept.required_len(), "capacity"),
            ];
            return Err(Error::InvalidConfig(largest(&parts)));
        }
        Ok(layout)
    }
}

regions! {
    /// The state kept between calls besides the GP and the acquisition: the
    /// C-REPS weights on the trials and on the model (param_dim × (1 +
    /// context_dim) each), the mean's weights α and a failure flag per trial
    /// (capacity each).
    struct Kept { weights: usize, capacity: usize }
    /// The regions of [`Kept`].
    pub(super) struct KeptRegions<R, F> |plan, a| {
        pub(super) policy_weights: R = a.take(plan.weights)?,
        pub(super) model_policy_weights: R = a.take(plan.weights)?,
        pub(super) mean_weights: R = a.take(plan.capacity)?,
        pub(super) failed: F = a.take_flags(plan.capacity)?,
    }
}

/// The engine's name for a field of the GP configuration it builds: the
/// GP's box is the engine's boxes (checked first by the same rule, so never
/// reported from here), its capacity the engine's, its initial
/// hyperparameters the engine's `hyperparameters`; its fit settings follow
/// from `refit`.
fn engine_field(e: Error) -> Error {
    match e {
        Error::InvalidConfig(field) => Error::InvalidConfig(match field {
            "initial" => "hyperparameters",
            "capacity" => "capacity",
            "dim" => "param_dim",
            "lower" => "param_lower",
            "upper" => "param_upper",
            _ => "refit",
        }),
        e => e,
    }
}

/// Scratch entries of the largest phase, with the field that drives it:
/// the hyperparameter fit, every policy kind (each can be read whatever
/// the configured one), the strategy's selection and a prediction
/// (capacity). Saturating: an impossible size fails as a configuration
/// error.
fn work_len(c: &Config, gp: &GpConfig) -> (usize, &'static str) {
    let cap = c.capacity;
    let fit = Gp::fit_work_len(gp);
    let policy = CrepsOn::trials(c, cap)
        .required_len()
        .max(Maximise::new(c, 0).required_len())
        .max(CrepsOn::synthetic(c).required_len());
    let select = select::of(c.strategy).work_len(c);
    let other = fit.max(policy).max(cap);
    if select > other {
        (select, "inner_evaluations")
    } else {
        (other, "capacity")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::Strategy;
    use crate::engine::tests::{STRATEGIES, small};
    use std::vec;

    #[test]
    fn every_phase_fits_in_the_scratch_the_layout_reserves() {
        for strategy in STRATEGIES {
            let c = small(strategy);
            let layout = Layout::new(&c).unwrap();
            let mut buf = vec![0.0; layout.required_len()];
            let work = layout.carve(&mut buf).unwrap().work;
            assert!(CrepsOn::trials(&c, c.capacity).carve(work).is_ok());
            assert!(CrepsOn::synthetic(&c).carve(work).is_ok());
            assert!(Maximise::new(&c, 0).carve(work).is_ok());
            if strategy == Strategy::Ucb {
                assert!(Maximise::new(&c, c.capacity).carve(work).is_ok());
            }
        }
    }
}
