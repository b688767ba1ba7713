//! The COMPI throw ([`crate::throw::ThrowEnvironment`]) as an experiment
//! [`Environment`].

use crate::throw::{COMPI_XML, Landing, ModelSource, ThrowConfig, ThrowEnvironment, ThrowError};

use super::environment::{Bounds, Environment};
use super::error::{BoxError, ExperimentError};

/// One simulated COMPI (own MuJoCo model and data), so one per thread.
///
/// The landing point does not depend on the target, so the last θ's landing
/// is kept and a throw with the same θ at another target is not simulated
/// again (the dense search for the optima runs θ by θ over all targets).
pub struct Compi {
    inner: ThrowEnvironment,
    last: Option<([u64; 2], Landing)>,
    context: Bounds,
    params: Bounds,
    description: String,
}

fn bounds(b: [[f64; 2]; 2]) -> Result<Bounds, ExperimentError> {
    Bounds::new(vec![b[0][0], b[1][0]], vec![b[0][1], b[1][1]])
}

/// FNV-1a, 64 bit: tells model texts apart in the description.
fn fnv1a(text: &str) -> u64 {
    text.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

impl Compi {
    pub fn new(config: ThrowConfig) -> Result<Self, BoxError> {
        // The model text's hash joins the settings, so an edited model does
        // not reuse optima cached for the old one.
        let model = match &config.model {
            ModelSource::Compi => format!("shipped COMPI model {:016x}", fnv1a(COMPI_XML)),
            ModelSource::Xml(xml) => format!("MJCF text {:016x}", fnv1a(xml)),
            ModelSource::File(path) => {
                let text = std::fs::read_to_string(path)?;
                format!("MJCF file {} {:016x}", path.display(), fnv1a(&text))
            }
        };
        let inner = ThrowEnvironment::new(config)?;
        let c = inner.config();
        let description = format!(
            "COMPI throw ({model}; start {:?}, goal {:?}, release at {} τ, penalty {} × {:?} every {} s, landing height {} m, time limit {} s)",
            c.start_angles,
            c.goal_angles,
            c.release_fraction,
            c.penalty_weight,
            c.velocity_penalty,
            c.control_period,
            c.landing_height,
            c.time_limit
        );
        Ok(Self {
            context: bounds(inner.context_bounds())?,
            params: bounds(inner.parameter_bounds())?,
            inner,
            last: None,
            description,
        })
    }

    /// The paper's task with the default settings.
    pub fn paper() -> Result<Self, BoxError> {
        Self::new(ThrowConfig::default())
    }
}

/// A failed COMPI episode.
#[derive(Debug)]
pub enum CompiError {
    /// The throw failed (never landed, blew up, input out of bounds).
    Throw(ThrowError),
    /// Context and parameters need two values each.
    Dimension { context: usize, params: usize },
}

impl std::fmt::Display for CompiError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CompiError::Throw(e) => write!(f, "{e}"),
            CompiError::Dimension { context, params } => write!(
                f,
                "COMPI needs 2 context and 2 parameter values, got {context} and {params}"
            ),
        }
    }
}

impl std::error::Error for CompiError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            CompiError::Throw(e) => Some(e),
            CompiError::Dimension { .. } => None,
        }
    }
}

impl Environment for Compi {
    type Error = CompiError;

    fn description(&self) -> String {
        self.description.clone()
    }

    fn context_bounds(&self) -> &Bounds {
        &self.context
    }

    fn param_bounds(&self) -> &Bounds {
        &self.params
    }

    fn run(&mut self, context: &[f64], params: &[f64]) -> Result<f64, CompiError> {
        let (&[s0, s1], &[t0, t1]) = (context, params) else {
            return Err(CompiError::Dimension {
                context: context.len(),
                params: params.len(),
            });
        };
        let key = [t0.to_bits(), t1.to_bits()];
        match self.last {
            Some((k, landing)) if k == key && self.context.contains(context) => {
                // The throw's reward (paper, section 4): −‖s − b‖² − w Σ_t v_t².
                let [dx, dy] = [s0 - landing.point[0], s1 - landing.point[1]];
                let distance_term = -(dx * dx + dy * dy);
                let velocity_term = -self.inner.config().penalty_weight * landing.velocity_sum;
                Ok(distance_term + velocity_term)
            }
            _ => {
                // A failed throw leaves no landing to report or reuse.
                self.last = None;
                let outcome = self
                    .inner
                    .throw(&[s0, s1], &[t0, t1])
                    .map_err(CompiError::Throw)?;
                self.last = Some((key, outcome.landing));
                Ok(outcome.reward)
            }
        }
    }

    /// A ball that never lands and a simulation that blows up are failed
    /// trials; bad inputs and model errors are not.
    fn is_failed_trial(&self, error: &CompiError) -> bool {
        matches!(
            error,
            CompiError::Throw(ThrowError::NeverLanded { .. } | ThrowError::Unstable { .. })
        )
    }

    /// The landing point b of the last throw.
    fn outcome_point(&self) -> Option<Vec<f64>> {
        self.last.map(|(_, landing)| landing.point.to_vec())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::throw::VelocityPenalty;

    #[test]
    fn compi_has_the_paper_boxes_and_the_throw_reward() {
        let mut env = Compi::paper().unwrap();
        assert_eq!(env.context_bounds().lower(), [1.0, -1.0]);
        assert_eq!(env.context_bounds().upper(), [2.5, 1.0]);
        assert_eq!(env.param_bounds().lower()[0], 0.4);
        assert_eq!(env.param_bounds().upper()[0], 2.0);
        let mut direct = ThrowEnvironment::compi().unwrap();
        let expected = direct.throw(&[1.7, 0.2], &[1.1, 0.3]).unwrap().reward;
        assert_eq!(env.run(&[1.7, 0.2], &[1.1, 0.3]).unwrap(), expected);
    }

    #[test]
    fn a_repeated_theta_at_other_targets_gives_the_simulated_reward_bit_exactly() {
        let mut env = Compi::paper().unwrap();
        let mut direct = ThrowEnvironment::compi().unwrap();
        let theta = [0.9, -0.4];
        for target in [[1.2, -0.9], [2.4, 0.7], [1.0, 1.0], [1.8, 0.0]] {
            let expected = direct.throw(&target, &theta).unwrap().reward;
            assert_eq!(
                env.run(&target, &theta).unwrap().to_bits(),
                expected.to_bits()
            );
        }
        // A target outside the box is still refused.
        assert!(env.run(&[0.5, 0.0], &theta).is_err());
    }

    #[test]
    fn only_throws_that_never_land_or_blow_up_are_failed_trials() {
        let env = Compi::paper().unwrap();
        let failed = [
            ThrowError::NeverLanded { time_limit: 5.0 },
            ThrowError::Unstable {
                time: 0.3,
                reason: "non-finite state".into(),
            },
        ];
        for e in failed {
            assert!(env.is_failed_trial(&CompiError::Throw(e)));
        }
        assert!(!env.is_failed_trial(&CompiError::Throw(ThrowError::NonFinite("parameters"))));
        assert!(!env.is_failed_trial(&CompiError::Dimension {
            context: 1,
            params: 2
        }));
    }

    #[test]
    fn the_outcome_point_is_the_last_landing_and_none_after_a_failure() {
        let mut env = Compi::paper().unwrap();
        assert_eq!(env.outcome_point(), None);
        let mut direct = ThrowEnvironment::compi().unwrap();
        let landing = direct.throw(&[1.7, 0.2], &[1.1, 0.3]).unwrap().landing;
        env.run(&[1.7, 0.2], &[1.1, 0.3]).unwrap();
        assert_eq!(env.outcome_point(), Some(landing.point.to_vec()));
        assert!(env.run(&[1.7, 0.2], &[f64::NAN, 0.3]).is_err());
        assert_eq!(env.outcome_point(), None);
    }

    #[test]
    fn wrong_lengths_and_failed_throws_are_errors() {
        let mut env = Compi::paper().unwrap();
        assert!(matches!(
            env.run(&[1.7], &[1.1, 0.3]),
            Err(CompiError::Dimension {
                context: 1,
                params: 2
            })
        ));
        assert!(matches!(
            env.run(&[1.7, 0.2], &[f64::NAN, 0.3]),
            Err(CompiError::Throw(_))
        ));
    }

    #[test]
    fn the_description_changes_with_every_reward_setting_and_the_model() {
        let base = Compi::paper().unwrap().description();
        assert!(base.contains("shipped COMPI model"));
        let other = ThrowConfig {
            velocity_penalty: VelocityPenalty::Integral,
            ..ThrowConfig::default()
        };
        assert_ne!(Compi::new(other).unwrap().description(), base);
        let other = ThrowConfig {
            penalty_weight: 0.02,
            ..ThrowConfig::default()
        };
        assert_ne!(Compi::new(other).unwrap().description(), base);
        let other = ThrowConfig {
            model: ModelSource::Xml(COMPI_XML.to_string()),
            ..ThrowConfig::default()
        };
        let text = Compi::new(other).unwrap().description();
        assert_ne!(text, base);
        // Same text, same hash.
        assert_eq!(
            text.split("MJCF text ").nth(1),
            base.split("shipped COMPI model ").nth(1)
        );
    }
}
