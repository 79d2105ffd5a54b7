//! Mutation fuzzing that runs in every `cargo test` on stable: valid inputs (seeds) are
//! mutated the ways malformed files and packets are malformed (flipped bits, bytes set to
//! edge values, 32-bit counts made huge, cuts, inserted and repeated runs), and each case is
//! handed to the code under test, which must return (an error is fine) and never panic, hang
//! or allocate without bound.
//!
//! [`run`] is deterministic (a fixed seed, xorshift64*), so a failure repeats; it prints the
//! case that panicked as hex before the panic goes on. `CORTI_FUZZ_CASES` raises the number of
//! cases per target for a longer run (the README says how).

/// A deterministic xorshift64* generator.
#[derive(Debug, Clone)]
pub struct Rng(u64);

impl Rng {
    /// A generator from `seed` (any value; 0 is mapped to a fixed non-zero state).
    pub fn new(seed: u64) -> Self {
        Self(if seed == 0 { 0x9E37_79B9_7F4A_7C15 } else { seed })
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        let mut x = self.0;
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        self.0 = x;
        x.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }

    /// A number in `0..n` (0 when `n` is 0).
    pub fn below(&mut self, n: usize) -> usize {
        if n == 0 {
            0
        } else {
            (self.next_u64() % n as u64) as usize
        }
    }
}

/// Byte values that sit on edges: signs, zero, all ones, ASCII controls.
const EDGES: [u8; 8] = [0x00, 0xFF, 0x7F, 0x80, 0x01, 0xFE, 0x0A, 0x3A];

/// 32-bit words that make counts and lengths absurd.
const WORDS: [u32; 6] = [0xFFFF_FFFF, 0x7FFF_FFFF, 0x8000_0000, 0x0001_0000, 0, 0x0000_FFFF];

/// One mutation of `input`: one to four edits.
pub fn mutate(rng: &mut Rng, input: &[u8]) -> Vec<u8> {
    let mut b = input.to_vec();
    for _ in 0..1 + rng.below(4) {
        let n = b.len();
        match rng.below(7) {
            0 if n > 0 => {
                let i = rng.below(n);
                b[i] ^= 1 << rng.below(8);
            }
            1 if n > 0 => {
                let i = rng.below(n);
                b[i] = EDGES[rng.below(EDGES.len())];
            }
            2 if n >= 4 => {
                let i = rng.below(n - 3);
                b[i..i + 4].copy_from_slice(&WORDS[rng.below(WORDS.len())].to_le_bytes());
            }
            3 if n > 0 => b.truncate(rng.below(n)),
            4 => {
                let at = rng.below(n + 1);
                let run: Vec<u8> = (0..1 + rng.below(16)).map(|_| rng.next_u64() as u8).collect();
                b.splice(at..at, run);
            }
            5 if n > 1 => {
                let (from, len) = (rng.below(n), 1 + rng.below(32));
                let run: Vec<u8> = b[from..(from + len).min(n)].to_vec();
                let at = rng.below(n + 1);
                b.splice(at..at, run);
            }
            _ if n > 1 => {
                let (i, j) = (rng.below(n), rng.below(n));
                b.swap(i, j);
            }
            _ => b.push(rng.next_u64() as u8),
        }
    }
    b
}

/// Cases per target: `default`, or `CORTI_FUZZ_CASES` when set.
pub fn cases(default: usize) -> usize {
    std::env::var("CORTI_FUZZ_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(default)
}

/// Runs `target` on the seeds themselves and on `cases` mutations of them (seeded by
/// `name`), printing the case before a panic propagates.
pub fn run(name: &str, seeds: &[Vec<u8>], cases: usize, mut target: impl FnMut(&[u8])) {
    let seed = name.bytes().fold(0xCBF2_9CE4_8422_2325_u64, |h, c| (h ^ u64::from(c)).wrapping_mul(0x100_0000_01B3));
    let mut rng = Rng::new(seed);
    let mut check = |case: &[u8], k: usize| {
        let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| target(case)));
        if let Err(panic) = outcome {
            let hex: String = case.iter().map(|b| format!("{b:02x}")).collect();
            eprintln!("fuzz target {name}: case {k} ({} bytes) panicked: {hex}", case.len());
            std::panic::resume_unwind(panic);
        }
    };
    for (k, s) in seeds.iter().enumerate() {
        check(s, k);
    }
    if seeds.is_empty() {
        return;
    }
    for k in 0..cases {
        let base = &seeds[rng.below(seeds.len())];
        let case = mutate(&mut rng, base);
        check(&case, seeds.len() + k);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mutations_are_deterministic_and_change_the_input() {
        let seed: Vec<u8> = (0..64).collect();
        let a: Vec<Vec<u8>> = {
            let mut r = Rng::new(7);
            (0..50).map(|_| mutate(&mut r, &seed)).collect()
        };
        let mut r = Rng::new(7);
        let b: Vec<Vec<u8>> = (0..50).map(|_| mutate(&mut r, &seed)).collect();
        assert_eq!(a, b);
        assert!(a.iter().filter(|m| **m != seed).count() >= 45);
        assert!(a.iter().any(|m| m.len() < seed.len()) && a.iter().any(|m| m.len() > seed.len()));
    }

    #[test]
    fn a_panicking_target_fails_the_run() {
        let r = std::panic::catch_unwind(|| {
            run("panics", &[vec![1, 2, 3]], 10, |b| assert!(b.len() > 100, "short"));
        });
        assert!(r.is_err());
    }
}
