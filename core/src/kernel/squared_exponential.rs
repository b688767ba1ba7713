//! Squared-exponential covariance (Rasmussen & Williams 2006, eq. 4.9) as a
//! profile of the squared scaled distance r² with unit signal variance.

/// κ(r²) = exp(−r²/2) and dκ/dr² = −κ/2.
#[inline]
pub fn squared_exponential(r2: f64) -> (f64, f64) {
    let k = libm::exp(-0.5 * r2);
    (k, -0.5 * k)
}
