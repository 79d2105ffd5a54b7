//! Mechanoelectrical transduction (MET) of the outer hair cells: a first-order Boltzmann,
//!
//! ```text
//! I(z) = Imax [sig(y0 + z / Is) - p0],  sig(y) = 1 / (1 + e^-y),
//! y0 = ln(p0 / (1 - p0)),  Is = Imax p0 (1 - p0)
//! ```
//!
//! in amperes, driven by `z = alpha_d xi_r + alpha_v u_r` (also in amperes: the small-signal
//! current). `I(0) = 0` and `I'(0) = 1`, so the linearised model has `I(z) = z`; the IMEX
//! integrator treats `I(z) - z` explicitly.

/// Boltzmann constants of one segment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Boltzmann {
    /// `Imax`, the saturation current in amperes.
    pub imax_a: f64,
    /// `1 / Is` in 1/A.
    pub inv_is: f64,
    /// `y0 = ln(p0 / (1 - p0))`.
    pub y0: f64,
    /// `p0`, the resting open probability.
    pub p0: f64,
}

impl Boltzmann {
    /// The MET of a segment with saturation `imax_a` (A) and resting open probability `p0`.
    pub fn new(imax_a: f64, p0: f64) -> Self {
        Self { imax_a, inv_is: 1.0 / (imax_a * p0 * (1.0 - p0)), y0: (p0 / (1.0 - p0)).ln(), p0 }
    }

    /// `I(z)` in amperes.
    #[inline(always)]
    pub fn current(&self, z: f64) -> f64 {
        let y = (self.y0 + z * self.inv_is).clamp(-700.0, 700.0);
        self.imax_a * (1.0 / (1.0 + exp(-y)) - self.p0)
    }

    /// `dI/dz` (dimensionless), for the linearisation about a working point.
    pub fn slope(&self, z: f64) -> f64 {
        let y = (self.y0 + z * self.inv_is).clamp(-700.0, 700.0);
        let s = 1.0 / (1.0 + (-y).exp());
        self.imax_a * self.inv_is * s * (1.0 - s)
    }
}

/// `e^x` for `|x| ≤ 708` (clamped beyond), branch-free so that it vectorises, relative error
/// below 1e-15: `x = n ln 2 + r`, `|r| ≤ ln 2 / 2`, `e^r` by a degree-10 Chebyshev
/// interpolant, `2^n` built in the exponent bits.
#[inline(always)]
pub fn exp(x: f64) -> f64 {
    const LOG2E: f64 = std::f64::consts::LOG2_E;
    const LN2_HI: f64 = 6.931_471_803_691_238e-1;
    const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;
    // 1.5 · 2^52: adding it rounds to an integer held in the low mantissa bits.
    const SHIFT: f64 = 6_755_399_441_055_744.0;
    let x = x.clamp(-708.0, 708.0);
    let t = x.mul_add(LOG2E, SHIFT);
    let n = t - SHIFT;
    let r = (-n).mul_add(LN2_LO, (-n).mul_add(LN2_HI, x));
    // e^r on |r| <= ln2/2: the degree-10 polynomial interpolating e^r at the Chebyshev nodes
    // of that interval (computed once in 60-digit arithmetic; interpolation error 2e-16,
    // 4.5e-16 with rounding), evaluated by Estrin's scheme for a short dependency chain (the
    // kernels are latency-bound here).
    const C: [f64; 11] = [
        1.0,
        1.000_000_000_000_006_7,
        0.500_000_000_000_000_6,
        0.166_666_666_665_544_06,
        0.041_666_666_666_573_14,
        0.008_333_333_385_667_782,
        0.001_388_888_893_248_859_9,
        0.000_198_411_702_704_400_67,
        2.480_150_434_699_768_6e-5,
        2.764_018_079_620_985e-6,
        2.762_635_724_144_722_3e-7,
    ];
    let r2 = r * r;
    let r4 = r2 * r2;
    let r8 = r4 * r4;
    let p01 = C[1].mul_add(r, C[0]);
    let p23 = C[3].mul_add(r, C[2]);
    let p45 = C[5].mul_add(r, C[4]);
    let p67 = C[7].mul_add(r, C[6]);
    let p89 = C[9].mul_add(r, C[8]);
    let q0 = p23.mul_add(r2, p01);
    let q1 = p67.mul_add(r2, p45);
    let q2 = C[10].mul_add(r2, p89);
    let s0 = q1.mul_add(r4, q0);
    let poly = q2.mul_add(r8, s0);
    // n sits in the low bits of t (two's complement); 2^n has exponent field n + 1023.
    let bits = (t.to_bits().wrapping_add(1023)) << 52;
    poly * f64::from_bits(bits)
}

/// `e^x` in f32 for `|x| ≤ 87` (clamped beyond), branch-free, relative error below 2e-7:
/// `x = n ln 2 + r`, `|r| ≤ ln 2 / 2`, `e^r` by its Taylor polynomial of degree 7 (truncation
/// 5e-9), `2^n` built in the exponent bits.
#[inline(always)]
pub fn exp_f32(x: f32) -> f32 {
    const LOG2E: f32 = std::f32::consts::LOG2_E;
    const LN2_HI: f32 = 0.693_145_75;
    const LN2_LO: f32 = 1.428_606_8e-6;
    // 1.5 · 2^23: adding it rounds to an integer held in the low mantissa bits.
    const SHIFT: f32 = 12_582_912.0;
    let x = x.clamp(-87.0, 87.0);
    let t = x.mul_add(LOG2E, SHIFT);
    let n = t - SHIFT;
    let r = (-n).mul_add(LN2_LO, (-n).mul_add(LN2_HI, x));
    const C: [f32; 8] = [1.0, 1.0, 0.5, 1.0 / 6.0, 1.0 / 24.0, 1.0 / 120.0, 1.0 / 720.0, 1.0 / 5040.0];
    let r2 = r * r;
    let r4 = r2 * r2;
    let q0 = C[3].mul_add(r, C[2]).mul_add(r2, C[1].mul_add(r, C[0]));
    let q1 = C[7].mul_add(r, C[6]).mul_add(r2, C[5].mul_add(r, C[4]));
    let poly = q1.mul_add(r4, q0);
    let bits = (t.to_bits().wrapping_add(127)) << 23;
    poly * f32::from_bits(bits)
}

/// The Boltzmann remainder `I(z) - z` over `Is` (dimensionless) of the deflection
/// `d = z / Is` in f32, without the cancellation of `sig(y0 + d) - p0 - p0 (1 - p0) d`
/// (a difference of order `d²` between terms of order 1, which f32 would drown in rounding
/// at low levels). With `E = e^d - 1`:
///
/// ```text
/// (I - z) / Is = E / (1 + p0 E) - d                                (|d| ≥ 1, E from exp)
///              = d² (1/2 - p0 + d (psi - p0 phi)) / (1 + p0 E)     (|d| < 1)
/// phi = (E - d) / d² = 1/2 + d psi,   psi = (E - d - d²/2) / d³ = Σ d^k / (k + 3)!
/// ```
///
/// Its error is below 1e-6 of the linear current `d` for every `d`. `half_minus_p0` is
/// `1/2 - p0`, rounded once.
#[inline(always)]
pub fn remainder_f32(d: f32, p0: f32, half_minus_p0: f32) -> f32 {
    // Below 1e-15 the remainder is under 1e-15 of the linear current: zero, so that `d²` never
    // becomes subnormal (slow) in the quiet parts of the cochlea.
    let d = if d.abs() < 1e-15 { 0.0 } else { d };
    // psi(d) by Estrin on the Taylor series (|d| < 1: truncation below 3e-8 of psi).
    const C: [f32; 8] = [
        1.0 / 6.0,
        1.0 / 24.0,
        1.0 / 120.0,
        1.0 / 720.0,
        1.0 / 5040.0,
        1.0 / 40_320.0,
        1.0 / 362_880.0,
        1.0 / 3_628_800.0,
    ];
    let d2 = d * d;
    let d4 = d2 * d2;
    let q0 = C[3].mul_add(d, C[2]).mul_add(d2, C[1].mul_add(d, C[0]));
    let q1 = C[7].mul_add(d, C[6]).mul_add(d2, C[5].mul_add(d, C[4]));
    let psi = q1.mul_add(d4, q0);
    let phi = d.mul_add(psi, 0.5);
    let small = d.abs() < 1.0;
    let e = if small { d2.mul_add(phi, d) } else { exp_f32(d) - 1.0 };
    let den = p0.mul_add(e, 1.0);
    let num = if small { d2 * d.mul_add((-p0).mul_add(phi, psi), half_minus_p0) } else { e };
    let ratio = num / den;
    if small {
        ratio
    } else {
        ratio - d
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exp_is_accurate() {
        let mut worst = 0.0f64;
        let mut x = -700.0;
        while x < 700.0 {
            let rel = (exp(x) - x.exp()).abs() / x.exp();
            worst = worst.max(rel);
            x += 0.0137;
        }
        assert!(worst < 2e-15, "worst relative error {worst}");
        assert_eq!(exp(0.0), 1.0);
    }

    #[test]
    fn exp_f32_is_accurate() {
        let mut worst = 0.0f64;
        let mut x = -87.0f32;
        while x < 87.0 {
            let exact = f64::from(x).exp();
            worst = worst.max((f64::from(exp_f32(x)) - exact).abs() / exact);
            x += 0.0137;
        }
        assert!(worst < 2e-7, "worst relative error {worst}");
    }

    /// The f32 remainder against the f64 Boltzmann, relative to the linear current `|d|`,
    /// from the smallest deflections to deep saturation, for symmetric and skewed MET.
    #[test]
    fn f32_remainder_matches_the_f64_boltzmann() {
        for p0 in [0.5f64, 0.3, 0.8] {
            let b = Boltzmann::new(1.0, p0);
            let is = 1.0 / b.inv_is;
            let mut worst = 0.0f64;
            for k in -400i32..=400 {
                // d from 1e-8 to 300 on a log scale, both signs.
                let mag = 10f64.powf(-8.0 + 10.5 * f64::from(k.abs()) / 400.0);
                let d = (mag * f64::from(k.signum())) as f32;
                if d == 0.0 {
                    continue;
                }
                let d64 = f64::from(d);
                let exact = (b.current(d64 * is) - d64 * is) / is;
                let got = f64::from(remainder_f32(d, p0 as f32, (0.5 - p0) as f32));
                worst = worst.max((got - exact).abs() / d64.abs());
            }
            assert!(worst < 1e-6, "p0 {p0}: worst error {worst:e} of the linear current");
        }
    }

    #[test]
    fn boltzmann_has_unit_slope_and_saturates() {
        for p0 in [0.5, 0.3, 0.8] {
            let b = Boltzmann::new(670e-12, p0);
            assert!(b.current(0.0).abs() < 1e-25);
            let h = 1e-16;
            let slope = (b.current(h) - b.current(-h)) / (2.0 * h);
            assert!((slope - 1.0).abs() < 1e-5, "p0 {p0}: slope {slope}");
            assert!((b.slope(0.0) - 1.0).abs() < 1e-12);
            // Saturation: all channels open or closed.
            assert!((b.current(1.0) - 670e-12 * (1.0 - p0)).abs() < 1e-20);
            assert!((b.current(-1.0) + 670e-12 * p0).abs() < 1e-20);
        }
    }
}
