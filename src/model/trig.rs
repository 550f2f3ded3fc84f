//! A fast sine/cosine pair for the mesh phases, accurate to a few units in the last place.
//!
//! The vector field needs sin and cos of the mesh phase four times per Gill step; the
//! C library's `sincos` is a large share of the step's cost. Here: reduction by π/2 in
//! three parts (Cody–Waite), then Taylor polynomials on [−π/4, π/4] whose truncation error
//! (r¹⁷/17! < 5·10⁻¹⁷, r¹⁸/18! < 3·10⁻¹⁸) is below half an ulp of 1. Arguments beyond
//! ±10⁵ rad fall back to the library, whose reduction is exact for any size.

const FRAC_2_PI: f64 = std::f64::consts::FRAC_2_PI;
const ROUNDER: f64 = 6_755_399_441_055_744.0;
// π/2 split into three parts whose products with an integer up to 2^30 are exact.
const PIO2_1: f64 = 1.570_796_326_734_125_6;
const PIO2_2: f64 = 6.077_100_506_303_966e-11;
const PIO2_3: f64 = 2.022_266_248_711_166_5e-21;

/// (sin x, cos x).
#[inline]
pub fn sin_cos(x: f64) -> (f64, f64) {
    if x.is_nan() || x.abs() >= 1e5 {
        return x.sin_cos();
    }
    let (s, c, k) = reduced(x);
    match (k as i64).rem_euclid(4) {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    }
}

/// [`sin_cos`] of each lane: the same operations lane by lane, the quadrant's choice made
/// without branches so that the lanes map onto vector registers (the library's lanes, NaN
/// or beyond ±10⁵, one at a time).
#[inline(always)]
pub fn sin_cos_lanes<const W: usize>(x: [f64; W]) -> ([f64; W], [f64; W]) {
    if x.iter()
        .fold(false, |a, v| a | v.is_nan() | (v.abs() >= 1e5))
    {
        let mut out = ([0.0; W], [0.0; W]);
        for (k, &v) in x.iter().enumerate() {
            (out.0[k], out.1[k]) = sin_cos(v);
        }
        return out;
    }
    const SIGN: u64 = 1 << 63;
    let (mut sin, mut cos) = ([0.0; W], [0.0; W]);
    for k in 0..W {
        let (s, c, q) = reduced(x[k]);
        // k mod 4 (Euclidean) from the rounded integer's low bits: 1.5·2⁵² + k has k + 2⁵¹
        // in its fraction field, and 2⁵¹ is a multiple of 4.
        let q = (q + ROUNDER).to_bits() & 3;
        let (a, b) = if q & 1 == 0 { (s, c) } else { (c, s) };
        // Quadrants 2 and 3 negate the sine's choice, 1 and 2 the cosine's.
        sin[k] = f64::from_bits(a.to_bits() ^ if q & 2 != 0 { SIGN } else { 0 });
        cos[k] = f64::from_bits(b.to_bits() ^ if (q + 1) & 2 != 0 { SIGN } else { 0 });
    }
    (sin, cos)
}

/// The sine and cosine of `x` reduced by the nearest multiple k of π/2, and k (|x| < 10⁵).
#[inline(always)]
fn reduced(x: f64) -> (f64, f64, f64) {
    // Round to the nearest integer by adding and removing 1.5·2⁵², which leaves no
    // fraction bits (exact for |x·2/π| < 2⁵¹; ties go to even, either side is in range).
    // `f64::round` is a library call on baseline x86-64.
    let k = (x * FRAC_2_PI + ROUNDER) - ROUNDER;
    let r = ((x - k * PIO2_1) - k * PIO2_2) - k * PIO2_3;
    let r2 = r * r;
    let s = r + r
        * r2
        * (-1.0 / 6.0
            + r2 * (1.0 / 120.0
                + r2 * (-1.0 / 5040.0
                    + r2 * (1.0 / 362_880.0
                        + r2 * (-1.0 / 39_916_800.0
                            + r2 * (1.0 / 6_227_020_800.0 + r2 * (-1.0 / 1_307_674_368_000.0)))))));
    let c = 1.0
        + r2 * (-0.5
            + r2 * (1.0 / 24.0
                + r2 * (-1.0 / 720.0
                    + r2 * (1.0 / 40_320.0
                        + r2 * (-1.0 / 3_628_800.0
                            + r2 * (1.0 / 479_001_600.0
                                + r2 * (-1.0 / 87_178_291_200.0
                                    + r2 * (1.0 / 20_922_789_888_000.0))))))));
    (s, c, k)
}

/// `x` reduced to [0, 2π). `rem_euclid` alone rounds a tiny negative `x` up to 2π itself
/// (−1e−17 + 2π = 2π in f64); that point is 0.
#[inline]
pub fn wrap_tau(x: f64) -> f64 {
    let tau = std::f64::consts::TAU;
    let r = x.rem_euclid(tau);
    if r < tau {
        r
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Error against the library in units of the larger of |value| and 2^-53 spacing at 1.
    fn ulps(got: f64, want: f64) -> f64 {
        (got - want).abs() / (f64::EPSILON * want.abs().max(1e-300)).max(f64::EPSILON * 0.5 * 1e-16)
    }

    #[test]
    fn agrees_with_the_library_to_a_few_ulp() {
        let mut worst_abs = 0.0_f64;
        let mut worst_rel = 0.0_f64;
        let mut x = -50.0;
        while x < 50.0 {
            let (s, c) = sin_cos(x);
            let (s0, c0) = x.sin_cos();
            worst_abs = worst_abs.max((s - s0).abs()).max((c - c0).abs());
            if s0.abs() > 1e-3 {
                worst_rel = worst_rel.max(ulps(s, s0));
            }
            if c0.abs() > 1e-3 {
                worst_rel = worst_rel.max(ulps(c, c0));
            }
            x += 0.000_123_7;
        }
        assert!(
            worst_abs < 4.0 * f64::EPSILON,
            "absolute error {worst_abs:e}"
        );
        assert!(worst_rel < 8.0, "relative error {worst_rel} ulp");
    }

    #[test]
    fn exact_at_zero_and_falls_back_for_huge_or_non_finite() {
        assert_eq!(sin_cos(0.0), (0.0, 1.0));
        assert_eq!(sin_cos(1e7), 1e7_f64.sin_cos());
        assert!(sin_cos(f64::NAN).0.is_nan());
        assert!(sin_cos(f64::INFINITY).1.is_nan());
    }

    #[test]
    fn lanes_give_the_bits_of_the_scalar_pair() {
        let mut xs: Vec<f64> = (-4000..4000).map(|i| i as f64 * 0.013_7).collect();
        xs.extend([
            0.0,
            -0.0,
            std::f64::consts::FRAC_PI_4,
            -std::f64::consts::FRAC_PI_2,
            std::f64::consts::PI,
            99_999.9,
            -99_999.9,
            1e5,
            -3e7,
            f64::NAN,
            f64::INFINITY,
            1e-310,
        ]);
        for w in xs.chunks(4) {
            let mut x = [0.5; 4];
            x[..w.len()].copy_from_slice(w);
            let (s, c) = sin_cos_lanes(x);
            for k in 0..4 {
                let (s1, c1) = sin_cos(x[k]);
                assert_eq!(
                    (s[k].to_bits(), c[k].to_bits()),
                    (s1.to_bits(), c1.to_bits()),
                    "{}",
                    x[k]
                );
            }
        }
    }

    #[test]
    fn wrap_tau_stays_below_two_pi() {
        let tau = std::f64::consts::TAU;
        for x in [
            -1e-17,
            -5e-324,
            -0.0,
            0.0,
            tau,
            3.0 * tau,
            -tau,
            7.0,
            -7.0,
            1e12,
            -1e12,
        ] {
            let w = wrap_tau(x);
            assert!((0.0..tau).contains(&w), "{x} -> {w}");
        }
        assert_eq!(wrap_tau(-1e-17), 0.0);
        assert_eq!(wrap_tau(1.0), 1.0);
    }
}
