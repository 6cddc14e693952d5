//! The trainer's one random number generator and the few draws it makes: network
//! initialisation, action noise, minibatch order and discriminator samples.
//!
//! It is a serialisable ChaCha8 stream seeded from the run's seed, so a checkpoint carries its
//! exact position and a resumed run draws the same numbers as an uninterrupted one. burn's own
//! generator (process-global) is never used.

use rand::{Rng, RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The generator type the trainer uses.
pub type TrainRng = ChaCha8Rng;

/// A generator for `seed`.
pub fn seeded(seed: u64) -> TrainRng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// Fills `out` with independent standard normal samples (Box–Muller, in pairs).
pub fn fill_standard_normal(rng: &mut dyn Rng, out: &mut [f32]) {
    let mut chunks = out.chunks_exact_mut(2);
    for pair in &mut chunks {
        let (a, b) = box_muller(rng);
        pair[0] = a;
        pair[1] = b;
    }
    if let [last] = chunks.into_remainder() {
        *last = box_muller(rng).0;
    }
}

fn box_muller(rng: &mut dyn Rng) -> (f32, f32) {
    // u1 in (0, 1] so the logarithm is finite.
    let u1 = 1.0 - rng.random::<f64>();
    let u2 = rng.random::<f64>();
    let r = (-2.0 * u1.ln()).sqrt();
    let theta = std::f64::consts::TAU * u2;
    ((r * theta.cos()) as f32, (r * theta.sin()) as f32)
}

/// `0..n` in a uniformly random order (Fisher–Yates).
pub fn permutation(rng: &mut dyn Rng, n: usize) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..n).collect();
    for i in (1..n).rev() {
        let j = rng.random_range(0..=i);
        idx.swap(i, j);
    }
    idx
}

/// An index in `0..n` (n > 0).
pub fn index(rng: &mut dyn Rng, n: usize) -> usize {
    rng.random_range(0..n)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normals_have_unit_moments() {
        let mut rng = seeded(3);
        let mut x = vec![0.0f32; 20001];
        fill_standard_normal(&mut rng, &mut x);
        let n = x.len() as f64;
        let mean = x.iter().map(|&v| f64::from(v)).sum::<f64>() / n;
        let var = x
            .iter()
            .map(|&v| (f64::from(v) - mean).powi(2))
            .sum::<f64>()
            / n;
        assert!(mean.abs() < 0.03, "{mean}");
        assert!((var - 1.0).abs() < 0.05, "{var}");
    }

    #[test]
    fn permutation_is_a_permutation() {
        let mut rng = seeded(1);
        let mut p = permutation(&mut rng, 100);
        p.sort_unstable();
        assert_eq!(p, (0..100).collect::<Vec<_>>());
    }
}
