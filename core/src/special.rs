//! Special functions libm lacks: the standard normal CDF and its inverse,
//! and libm's exponential for four arguments side by side.

use core::f64::consts::{FRAC_1_SQRT_2, PI};

/// Standard normal CDF Φ(x) = ½ erfc(−x/√2), accurate in both tails.
pub fn normal_cdf(x: f64) -> f64 {
    0.5 * libm::erfc(-x * FRAC_1_SQRT_2)
}

/// Standard normal density φ(x).
pub fn normal_pdf(x: f64) -> f64 {
    libm::exp(-0.5 * x * x) / libm::sqrt(2.0 * PI)
}

/// Inverse standard normal CDF Φ⁻¹(p) for p in (0, 1); ±∞ at 0 and 1, NaN
/// outside [0, 1] or for NaN.
///
/// Acklam's rational approximation (relative error below 1.2e-9) polished by
/// two Halley steps on Φ(x) − p, which is cubically convergent, so the result
/// is accurate to about 1e-15 relative (tested against tabulated values).
/// In the upper half the residual is formed from the complementary
/// probability so that no precision is lost to 1 − p.
pub fn inverse_normal_cdf(p: f64) -> f64 {
    if p.is_nan() || !(0.0..=1.0).contains(&p) {
        return f64::NAN;
    }
    if p == 0.0 {
        return f64::NEG_INFINITY;
    }
    if p == 1.0 {
        return f64::INFINITY;
    }
    // Work in the lower half: Φ⁻¹(p) = −Φ⁻¹(1 − p); the residual below uses q
    // directly, so only the rounding of 1 − p itself is inherited.
    let (q, sign) = if p > 0.5 { (1.0 - p, -1.0) } else { (p, 1.0) };
    let mut x = acklam_lower(q);
    for _ in 0..2 {
        // Halley step for f(x) = Φ(x) − q: x ← x − u / (1 + x u / 2), u = f / φ(x).
        let e = normal_cdf(x) - q;
        let u = e * libm::sqrt(2.0 * PI) * libm::exp(0.5 * x * x);
        x -= u / (1.0 + 0.5 * x * u);
    }
    sign * x
}

/// Acklam's approximation on (0, ½].
fn acklam_lower(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969_683_028_665_376e1,
        2.209_460_984_245_205e2,
        -2.759_285_104_469_687e2,
        1.383_577_518_672_69e2,
        -3.066_479_806_614_716e1,
        2.506_628_277_459_239,
    ];
    const B: [f64; 5] = [
        -5.447_609_879_822_406e1,
        1.615_858_368_580_409e2,
        -1.556_989_798_598_866e2,
        6.680_131_188_771_972e1,
        -1.328_068_155_288_572e1,
    ];
    const C: [f64; 6] = [
        -7.784_894_002_430_293e-3,
        -3.223_964_580_411_365e-1,
        -2.400_758_277_161_838,
        -2.549_732_539_343_734,
        4.374_664_141_464_968,
        2.938_163_982_698_783,
    ];
    const D: [f64; 4] = [
        7.784_695_709_041_462e-3,
        3.224_671_290_700_398e-1,
        2.445_134_137_142_996,
        3.754_408_661_907_416,
    ];
    const P_LOW: f64 = 0.02425;
    if p < P_LOW {
        let q = libm::sqrt(-2.0 * libm::log(p));
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    } else {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    }
}

/// libm's `exp` of four arguments, bit for bit. The common range
/// 2⁻²⁸ < |x| < 708.39 (every kernel value that is neither 1 nor
/// underflowing) follows libm's own steps lane by lane, branch-free, so the
/// four run side by side: k = round(x / ln 2) (0 for |x| ≤ ln 2 / 2; x = k ln 2 + r, ln 2 split into
/// hi + lo), the same degree-5 rational form for e^r, then e^r · 2^k, which
/// is one exact multiplication since −1022 ≤ k ≤ 1022 here. Any other
/// argument is handed to `libm::exp` itself. The test compares every path
/// against `libm::exp` on millions of arguments and at the range's ends.
pub fn exp4(x: [f64; 4]) -> [f64; 4] {
    const LN2HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000);
    const LN2LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76);
    const INVLN2: f64 = f64::from_bits(0x3ff7_1547_652b_82fe);
    const P1: f64 = f64::from_bits(0x3fc5_5555_5555_553e);
    const P2: f64 = f64::from_bits(0xbf66_c16c_16be_bd93);
    const P3: f64 = f64::from_bits(0x3f11_566a_af25_de2c);
    const P4: f64 = f64::from_bits(0xbebb_bd41_c5d2_6bf1);
    const P5: f64 = f64::from_bits(0x3e66_3769_72be_a4d0);
    // Each step over the four lanes at once, with selects for libm's
    // branches, so that the compiler keeps the lanes in vector registers.
    let hx = x.map(|v| ((v.to_bits() >> 32) as u32) & 0x7fff_ffff);
    let common: [bool; 4] = core::array::from_fn(|l| hx[l] > 0x3e30_0000 && hx[l] < 0x4086_232b);
    let half = x.map(|v| if v.is_sign_negative() { -0.5 } else { 0.5 });
    let near = x.map(|v| if v.is_sign_negative() { -1 } else { 1 });
    // k: INVLN2·x ± ½ truncated (|x| < 709 in every lane that keeps it, so
    // i32 holds it), ±1 or 0, kept both as an integer and as a float.
    let ki: [i32; 4] = core::array::from_fn(|l| {
        let rounded = (INVLN2 * x[l] + half[l]) as i32;
        let small = if hx[l] > 0x3fd6_2e42 { near[l] } else { 0 };
        if hx[l] >= 0x3ff0_a2b2 { rounded } else { small }
    });
    let k = ki.map(f64::from);
    let hi: [f64; 4] = core::array::from_fn(|l| x[l] - k[l] * LN2HI);
    let lo = k.map(|k| k * LN2LO);
    let r: [f64; 4] = core::array::from_fn(|l| hi[l] - lo[l]);
    let rr = r.map(|r| r * r);
    let c: [f64; 4] = core::array::from_fn(|l| {
        r[l] - rr[l] * (P1 + rr[l] * (P2 + rr[l] * (P3 + rr[l] * (P4 + rr[l] * P5))))
    });
    let e: [f64; 4] = core::array::from_fn(|l| 1.0 + (r[l] * c[l] / (2.0 - c[l]) - lo[l] + hi[l]));
    // 2^k from its exponent bits; k is clamped only for lanes that are not
    // common (their value is replaced below).
    let scale = ki.map(|k| f64::from_bits(((0x3ff + k.clamp(-1022, 1023)) as u64) << 52));
    let mut y: [f64; 4] = core::array::from_fn(|l| e[l] * scale[l]);
    for l in 0..4 {
        if !common[l] {
            y[l] = libm::exp(x[l]);
        }
    }
    y
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exp4_is_libm_exp_bit_for_bit() {
        use crate::random::Rng;
        let check = |x: [f64; 4]| {
            let y = exp4(x);
            for l in 0..4 {
                assert_eq!(y[l].to_bits(), libm::exp(x[l]).to_bits(), "x = {:e}", x[l]);
            }
        };
        let mut rng = Rng::new(3, 0);
        for _ in 0..500_000 {
            let scale = [1e-9, 0.3, 2.0, 30.0, 800.0][rng.below(5)];
            check(core::array::from_fn(|_| rng.uniform_in(-scale, scale)));
        }
        // Every branch boundary of libm's exp (thresholds on the high word
        // of |x|), overflow and underflow, and the special values.
        let mut edges = std::vec![
            0.0,
            1e-300,
            709.782712893384,
            709.79,
            745.1332191019411,
            745.2,
            1e308,
            f64::INFINITY,
            f64::NAN,
            f64::MIN_POSITIVE,
        ];
        for hx in [0x3e30_0000u64, 0x3fd6_2e42, 0x3ff0_a2b2, 0x4086_232b] {
            edges.push(f64::from_bits(hx << 32));
            edges.push(f64::from_bits((hx << 32) | 0xffff_ffff));
        }
        for e in edges {
            for x in [
                e,
                -e,
                f64::from_bits(e.to_bits() + 1),
                f64::from_bits(e.to_bits().max(1) - 1),
            ] {
                check([x, -x, 0.5 * x, x]);
            }
        }
    }

    /// Φ⁻¹ at tabulated probabilities (20-digit values computed with mpmath
    /// by bisection on its arbitrary-precision Φ), kept at full length.
    #[allow(clippy::excessive_precision)]
    const TABLE: [(f64, f64); 11] = [
        (0.5, 0.0),
        (0.75, 0.674_489_750_196_081_743_2),
        (0.9, 1.281_551_565_544_600_467),
        (0.95, 1.644_853_626_951_472_714_9),
        (0.975, 1.959_963_984_540_054_235_5),
        (0.99, 2.326_347_874_040_841_100_9),
        (0.25, -0.674_489_750_196_081_743_2),
        (0.001, -3.090_232_306_167_813_541_5),
        (1e-10, -6.361_340_902_404_056_204_7),
        (1e-20, -9.262_340_089_798_407_573_7),
        (1e-300, -37.047_096_299_361_199_237),
    ];

    #[test]
    fn inverse_cdf_matches_tabulated_values_to_1e_15_relative() {
        for (p, x) in TABLE {
            let got = inverse_normal_cdf(p);
            let err = if x == 0.0 {
                got.abs()
            } else {
                ((got - x) / x).abs()
            };
            assert!(err < 1e-15, "p={p}: got {got}, want {x}, rel err {err:e}");
        }
    }

    #[test]
    fn inverse_cdf_inverts_the_cdf_across_the_range() {
        for i in 1..1000 {
            let p = i as f64 / 1000.0;
            let x = inverse_normal_cdf(p);
            // Φ's own rounding dominates: a few ulps of p.
            assert!((normal_cdf(x) - p).abs() <= 4.0 * f64::EPSILON * p, "p={p}");
        }
    }

    #[test]
    fn midpoint_quantile_grid_of_ten_outcomes() {
        // The N_y = 10 grid of docs/algorithm.md §4.4.
        let want = [-1.6449, -1.0364, -0.6745, -0.3853, -0.1257];
        for (j, w) in want.iter().enumerate() {
            let p = (2.0 * (j as f64 + 1.0) - 1.0) / 20.0;
            assert!((inverse_normal_cdf(p) - w).abs() < 5e-5);
            assert!((inverse_normal_cdf(1.0 - p) + w).abs() < 5e-5);
        }
    }

    #[test]
    fn density_matches_tabulated_values_to_1e_15_relative() {
        // e^(−x²/2) / √(2π), computed to 40 digits, rounded to f64.
        let table = [
            (0.0, 0.398_942_280_401_432_7),
            (0.5, 0.352_065_326_764_299_5),
            (1.0, 0.241_970_724_519_143_37),
            (-1.0, 0.241_970_724_519_143_37),
            (2.0, 0.053_990_966_513_188_05),
            (-3.0, 0.004_431_848_411_938_007),
            (10.0, 7.694_598_626_706_419e-23),
        ];
        for (x, want) in table {
            let got = normal_pdf(x);
            assert!(
                ((got - want) / want).abs() < 1e-15,
                "φ({x}) = {got}, want {want}"
            );
        }
        assert_eq!(normal_pdf(40.0), 0.0, "e^(−800) underflows");
        assert!(normal_pdf(f64::NAN).is_nan());
    }

    #[test]
    fn inverse_cdf_edges_are_infinite_and_invalid_input_is_nan() {
        assert_eq!(inverse_normal_cdf(0.0), f64::NEG_INFINITY);
        assert_eq!(inverse_normal_cdf(1.0), f64::INFINITY);
        // The median from the lower half's formula: +0, not −0.
        assert_eq!(inverse_normal_cdf(0.5).to_bits(), 0.0f64.to_bits());
        assert!(inverse_normal_cdf(-0.1).is_nan());
        assert!(inverse_normal_cdf(1.1).is_nan());
        assert!(inverse_normal_cdf(f64::NAN).is_nan());
    }
}
