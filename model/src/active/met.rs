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

/// `e^x` for `|x| ≤ 708`, branch-free so that it vectorises, relative error below 1e-15:
/// `x = n ln 2 + r`, `|r| ≤ ln 2 / 2`, `e^r` by its Taylor series to degree 13 (truncation
/// < 1e-17), `2^n` built in the exponent bits.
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
    // Estrin's scheme: a short dependency chain (the kernels are latency-bound here).
    const C: [f64; 14] = [
        1.0,
        1.0,
        0.5,
        1.0 / 6.0,
        1.0 / 24.0,
        1.0 / 120.0,
        1.0 / 720.0,
        1.0 / 5_040.0,
        1.0 / 40_320.0,
        1.0 / 362_880.0,
        1.0 / 3_628_800.0,
        1.0 / 39_916_800.0,
        1.0 / 479_001_600.0,
        1.0 / 6_227_020_800.0,
    ];
    let r2 = r * r;
    let r4 = r2 * r2;
    let r8 = r4 * r4;
    let p01 = C[1].mul_add(r, C[0]);
    let p23 = C[3].mul_add(r, C[2]);
    let p45 = C[5].mul_add(r, C[4]);
    let p67 = C[7].mul_add(r, C[6]);
    let p89 = C[9].mul_add(r, C[8]);
    let p1011 = C[11].mul_add(r, C[10]);
    let p1213 = C[13].mul_add(r, C[12]);
    let q0 = p23.mul_add(r2, p01);
    let q1 = p67.mul_add(r2, p45);
    let q2 = p1011.mul_add(r2, p89);
    let s0 = q1.mul_add(r4, q0);
    let s1 = p1213.mul_add(r4, q2);
    let poly = s1.mul_add(r8, s0);
    // n sits in the low bits of t (two's complement); 2^n has exponent field n + 1023.
    let bits = (t.to_bits().wrapping_add(1023)) << 52;
    poly * f64::from_bits(bits)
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
