//! Matérn covariances with half-integer smoothness (Rasmussen & Williams
//! 2006, eq. 4.17), as profiles of the squared scaled distance r² with unit
//! signal variance.

/// ν = 5/2: κ(r²) = (1 + a + a²/3) e^{−a}, a = √5 r, and
/// dκ/dr² = −(5/6)(1 + a) e^{−a} (finite at r = 0).
#[inline]
pub fn matern52(r2: f64) -> (f64, f64) {
    let a = libm::sqrt(5.0 * r2);
    let e = libm::exp(-a);
    ((1.0 + a + a * a / 3.0) * e, -(5.0 / 6.0) * (1.0 + a) * e)
}

/// ν = 3/2: κ(r²) = (1 + a) e^{−a}, a = √3 r, and dκ/dr² = −(3/2) e^{−a}.
#[inline]
pub fn matern32(r2: f64) -> (f64, f64) {
    let a = libm::sqrt(3.0 * r2);
    let e = libm::exp(-a);
    ((1.0 + a) * e, -1.5 * e)
}
