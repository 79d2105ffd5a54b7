//! The latency floor of the machine: one dependent fused multiply-add, measured in the same
//! run as the kernels it is compared with.
//!
//! The trapezoidal step is two dependent chains over the N segments (the pressure solve's
//! elimination and its back-substitution), one FMA per segment on each: `2 N` FMA latencies
//! per step is the floor no vector width removes.

use crate::cpu_time::CpuTimer;

/// Dependent FMAs per measurement: about 0.1–0.2 s at 1–2 ns each.
const CHAIN: u64 = 100_000_000;

/// `x ← x a + b`, `n` times, each FMA waiting for the one before.
#[inline(always)]
fn chain(n: u64, a: f64, b: f64, x0: f64) -> f64 {
    let mut x = x0;
    for _ in 0..n / 4 {
        x = x.mul_add(a, b);
        x = x.mul_add(a, b);
        x = x.mul_add(a, b);
        x = x.mul_add(a, b);
    }
    x
}

/// Whether the CPU has a fused multiply-add instruction (else `mul_add` is a library call and
/// measures nothing about the floor).
fn has_fma() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("fma")
    }
    #[cfg(target_arch = "aarch64")]
    {
        true
    }
    #[cfg(not(any(target_arch = "x86_64", target_arch = "aarch64")))]
    {
        false
    }
}

/// The latency of one dependent hardware FMA in nanoseconds (the best of three chains of
/// `CHAIN`), and whether it is CPU time. `None` where the CPU has no FMA instruction. The
/// chain runs under the same runtime dispatch (pulp, through faer) as the model's kernels.
pub fn latency_ns() -> Option<(f64, bool)> {
    if !has_fma() {
        return None;
    }
    let arch = faer::traits::pulp::Arch::new();
    let mut best: Option<(f64, bool)> = None;
    for _ in 0..3 {
        // Inputs the compiler cannot see through; |a| < 1 keeps x bounded and normal.
        let (a, b, x0) = (std::hint::black_box(0.999_999), std::hint::black_box(1e-3), std::hint::black_box(1.0));
        let timer = CpuTimer::start();
        let x = arch.dispatch(
            #[inline(always)]
            || chain(CHAIN, a, b, x0),
        );
        let (s, cpu) = timer.elapsed_s();
        std::hint::black_box(x);
        let ns = s * 1e9 / CHAIN as f64;
        if best.is_none_or(|(b, _)| ns < b) {
            best = Some((ns, cpu));
        }
    }
    best
}

/// The CPU's model name (Linux `/proc/cpuinfo`), or `unknown`.
pub fn cpu_model() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split_once(':'))
                .map(|(_, v)| v.trim().to_string())
        })
        .unwrap_or_else(|| "unknown".into())
}

#[cfg(test)]
mod tests {
    /// The loop computes the recurrence it times (not a timing test).
    #[test]
    fn the_chain_computes_the_recurrence() {
        let x = super::chain(8, 0.5, 1.0, 0.0);
        // x_k = 2 (1 - 0.5^k): after 8 steps 2 - 2^-7.
        assert!((x - (2.0 - 2f64.powi(-7))).abs() < 1e-15, "{x}");
    }
}
