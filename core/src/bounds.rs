//! The one rule for a box of inputs, shared by every validator: the GP's
//! input box, the engine's context and parameter boxes and the inner
//! optimisers' search boxes.

use crate::Error;

/// A search box [lower, upper] of d ≥ 1 inputs that passed the crate's box
/// rule ([`check`]) when it was made, so the optimisers taking one never
/// check it again.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bounds<'a> {
    lower: &'a [f64],
    upper: &'a [f64],
}

impl<'a> Bounds<'a> {
    /// The box [lower, upper]. Errors: empty (`InvalidConfig("dimension")`),
    /// lengths that differ (`DimensionMismatch`), a bound that is not finite
    /// (`NonFinite`), a width that is not finite and positive
    /// (`InvalidConfig("bounds")`).
    pub fn new(lower: &'a [f64], upper: &'a [f64]) -> Result<Self, Error> {
        if lower.is_empty() {
            return Err(Error::InvalidConfig("dimension"));
        }
        if upper.len() != lower.len() {
            return Err(Error::DimensionMismatch {
                expected: lower.len(),
                found: upper.len(),
            });
        }
        if lower.iter().chain(upper).any(|v| !v.is_finite()) {
            return Err(Error::NonFinite);
        }
        check(lower, upper).map_err(|_| Error::InvalidConfig("bounds"))?;
        Ok(Self { lower, upper })
    }

    /// The lower bounds.
    pub fn lower(&self) -> &'a [f64] {
        self.lower
    }

    /// The upper bounds.
    pub fn upper(&self) -> &'a [f64] {
        self.upper
    }

    /// The number of inputs d.
    pub fn dim(&self) -> usize {
        self.lower.len()
    }
}

/// The bound of a box that breaks the rule.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Fault {
    Lower,
    Upper,
}

/// `v.clamp(lo, hi)` without its assertion lo ≤ hi, a panic path the
/// compiler cannot remove when the bounds were checked elsewhere; the same
/// value whenever lo ≤ hi.
pub(crate) fn clamp(v: f64, lo: f64, hi: f64) -> f64 {
    if v < lo {
        lo
    } else if v > hi {
        hi
    } else {
        v
    }
}

/// Every lower bound finite, every upper bound finite, and every width
/// upper − lower finite and positive, so that the map to the unit box,
/// u = (x − lower) / width, and its inverse lower + u · width are finite
/// everywhere in the box. Any positive width is accepted: the model and the
/// acquisitions work in unit-box coordinates, so the unit of an input never
/// matters (a context in [0, 1e-300] behaves as one in [0, 1]). A width
/// that overflows (lower = −1e308, upper = 1e308) is the upper bound's
/// fault. Lengths are the caller's: pairs beyond the shorter are ignored.
pub(crate) fn check(lower: &[f64], upper: &[f64]) -> Result<(), Fault> {
    for (l, u) in lower.iter().zip(upper) {
        if !l.is_finite() {
            return Err(Fault::Lower);
        }
        let width = u - l;
        if !(u.is_finite() && width.is_finite() && width > 0.0) {
            return Err(Fault::Upper);
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bounds_must_be_finite_and_widths_finite_and_positive() {
        assert_eq!(check(&[0.0, -1.0], &[1.0, 1.0]), Ok(()));
        assert_eq!(check(&[0.0], &[1e-300]), Ok(()));
        assert_eq!(check(&[0.0], &[f64::from_bits(1)]), Ok(()));
        assert_eq!(check(&[-1e308], &[1e308]), Err(Fault::Upper));
        assert_eq!(check(&[-f64::MAX], &[0.0]), Ok(()));
        assert_eq!(check(&[1.0], &[1.0]), Err(Fault::Upper));
        assert_eq!(check(&[1.0], &[0.5]), Err(Fault::Upper));
        assert_eq!(check(&[f64::NAN], &[1.0]), Err(Fault::Lower));
        assert_eq!(check(&[f64::NEG_INFINITY], &[1.0]), Err(Fault::Lower));
        assert_eq!(check(&[0.0], &[f64::INFINITY]), Err(Fault::Upper));
        assert_eq!(check(&[0.0, 0.0], &[1.0, f64::NAN]), Err(Fault::Upper));
    }
}
