//! Generated inputs for the readers of outside bytes: random bytes, and mutations of real
//! files (truncation, flipped bytes, numbers swapped for huge ones, NaN and other tokens,
//! swapped fields, duplicated slices, deep nesting). Deterministic for a seed, with no
//! dependencies, so every reader's test draws the same kinds of input.
//!
//! The count per reader is `STRIDE_FUZZ_CASES` (default [`CI_CASES`]); the full run is
//! `STRIDE_FUZZ_CASES=100000 cargo test --release fuzz`.

#![allow(dead_code)]

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::time::{Duration, Instant};

/// Cases per reader when `STRIDE_FUZZ_CASES` is not set: enough to cover every mutation
/// many times, small enough for CI.
pub const CI_CASES: usize = 10_000;

/// A case that takes longer than this is reported as a hang (a correctness check, not a
/// speed one: every reader finishes these inputs in milliseconds).
const HANG: Duration = Duration::from_secs(5);

/// Tokens put in place of a number.
const TOKENS: &[&str] = &[
    "1e999",
    "-1e308",
    "1e-400",
    "NaN",
    "nan",
    "inf",
    "-inf",
    "-0",
    "18446744073709551616",
    "-9223372036854775809",
    "9999999999999999999999999999",
    "0x10",
    "\"text\"",
    "[]",
    "{}",
    "null",
    "true",
    "",
    "1.5.5",
    "--1",
];

/// Cases to run: `STRIDE_FUZZ_CASES`, or [`CI_CASES`].
pub fn cases() -> usize {
    std::env::var("STRIDE_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(CI_CASES)
}

/// A splitmix64 stream.
pub struct Inputs {
    state: u64,
}

impl Inputs {
    pub fn new(seed: u64) -> Self {
        Inputs { state: seed }
    }

    fn next(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// A number in `0..n` (0 for n = 0).
    fn below(&mut self, n: usize) -> usize {
        if n == 0 {
            0
        } else {
            (self.next() % n as u64) as usize
        }
    }

    /// The next input: random bytes, or one of `seeds` mutated once or a few times.
    pub fn input(&mut self, seeds: &[&[u8]]) -> Vec<u8> {
        if seeds.is_empty() || self.below(8) == 0 {
            let len = self.below(2048);
            return (0..len).map(|_| self.next() as u8).collect();
        }
        let mut bytes = seeds[self.below(seeds.len())].to_vec();
        for _ in 0..1 + self.below(3) {
            self.mutate(&mut bytes);
        }
        bytes
    }

    fn mutate(&mut self, bytes: &mut Vec<u8>) {
        let len = bytes.len();
        match self.below(7) {
            0 => bytes.truncate(self.below(len + 1)),
            1 => {
                for _ in 0..1 + self.below(8) {
                    if len > 0 {
                        let i = self.below(len);
                        bytes[i] ^= 1 << self.below(8);
                    }
                }
            }
            2 => {
                // A number (a run of digits, signs, dots and exponents) becomes a token.
                let starts: Vec<usize> = (0..len)
                    .filter(|&i| {
                        bytes[i].is_ascii_digit() && (i == 0 || !is_number_byte(bytes[i - 1]))
                    })
                    .collect();
                if !starts.is_empty() {
                    let start = starts[self.below(starts.len())];
                    let end = (start..len)
                        .find(|&i| !is_number_byte(bytes[i]))
                        .unwrap_or(len);
                    let token = TOKENS[self.below(TOKENS.len())].as_bytes();
                    bytes.splice(start..end, token.iter().copied());
                }
            }
            3 => {
                // Two fields (between commas or line ends) trade places.
                let cuts: Vec<usize> = (0..len)
                    .filter(|&i| bytes[i] == b',' || bytes[i] == b'\n')
                    .collect();
                if cuts.len() >= 3 {
                    let a = self.below(cuts.len() - 2);
                    let b = a + 1 + self.below(cuts.len() - a - 2);
                    let first = bytes[cuts[a] + 1..cuts[a + 1]].to_vec();
                    let second = bytes[cuts[b] + 1..cuts[b + 1]].to_vec();
                    let mut out = bytes[..cuts[a] + 1].to_vec();
                    out.extend_from_slice(&second);
                    out.extend_from_slice(&bytes[cuts[a + 1]..cuts[b] + 1]);
                    out.extend_from_slice(&first);
                    out.extend_from_slice(&bytes[cuts[b + 1]..]);
                    *bytes = out;
                }
            }
            4 => {
                // A slice repeated: longer arrays, repeated keys.
                if len > 0 {
                    let start = self.below(len);
                    let end = start + self.below((len - start).min(512) + 1);
                    let slice = bytes[start..end].to_vec();
                    let at = self.below(len + 1);
                    for _ in 0..1 + self.below(4) {
                        bytes.splice(at..at, slice.iter().copied());
                    }
                }
            }
            5 => {
                // Deep nesting at a random place.
                let depth = 1 + self.below(100_000);
                let open = [b'[', b'{'][self.below(2)];
                let at = self.below(len + 1);
                bytes.splice(at..at, std::iter::repeat_n(open, depth));
            }
            _ => {
                // A random byte inserted or removed.
                if len > 0 && self.below(2) == 0 {
                    bytes.remove(self.below(len));
                } else {
                    let at = self.below(len + 1);
                    bytes.insert(at, self.next() as u8);
                }
            }
        }
    }
}

fn is_number_byte(b: u8) -> bool {
    b.is_ascii_digit() || matches!(b, b'.' | b'-' | b'+' | b'e' | b'E')
}

/// Runs `read` on [`cases`] inputs drawn from `seeds` (and `regressions`, inputs once found
/// to break a reader, replayed first). Fails naming the case, and writing its bytes to a file
/// in the system's temporary folder, if `read` panics or hangs.
pub fn survive(
    name: &str,
    seed: u64,
    seeds: &[&[u8]],
    regressions: &[&[u8]],
    read: impl Fn(&[u8]),
) {
    let mut inputs = Inputs::new(seed);
    let total = cases();
    let replay = regressions.iter().map(|r| r.to_vec());
    let generated = (0..total).map(|_| inputs.input(seeds));
    for (case, input) in replay.chain(generated).enumerate() {
        let started = Instant::now();
        let outcome = catch_unwind(AssertUnwindSafe(|| read(&input)));
        let took = started.elapsed();
        if outcome.is_err() || took > HANG {
            let path = std::env::temp_dir().join(format!("stride-fuzz-{name}-{case}.bin"));
            std::fs::write(&path, &input).unwrap();
            panic!(
                "{name}: case {case} {} ({} bytes, kept in {})",
                if outcome.is_err() { "panicked" } else { "hung" },
                input.len(),
                path.display()
            );
        }
    }
}
