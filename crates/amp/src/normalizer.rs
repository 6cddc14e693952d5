//! Running observation normalisation: per-feature mean and variance over every sample seen,
//! merged batch by batch (Chan et al.'s parallel form of Welford's update), so the networks see
//! inputs of unit scale whatever the simulator's units.

use serde::{Deserialize, Serialize};

/// Per-feature running mean and variance; normalises to `(x − μ)/√(σ² + ε)`, clipped.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Normalizer {
    count: f64,
    mean: Vec<f64>,
    /// Sum of squared deviations from the mean (M2 of Welford's algorithm).
    m2: Vec<f64>,
    clip: f32,
}

/// Keeps features that never vary (σ = 0) from blowing up.
const EPSILON: f64 = 1e-4;

impl Normalizer {
    /// A normaliser of `dim` features that has seen nothing (identity until the first update).
    pub fn new(dim: usize, clip: f32) -> Self {
        Self {
            count: 0.0,
            mean: vec![0.0; dim],
            m2: vec![0.0; dim],
            clip,
        }
    }

    /// This normaliser with `dim` features, at least its own: those beyond its own (appended)
    /// start at mean 0 and variance 1, as if seen as often as the others. `None` when `dim` is
    /// smaller.
    pub fn widened(&self, dim: usize) -> Option<Normalizer> {
        let own = self.dim();
        (dim >= own).then(|| {
            let mut widened = self.clone();
            widened.mean.resize(dim, 0.0);
            widened.m2.resize(dim, self.count);
            widened
        })
    }

    /// The normaliser whose [`shift_scale`](Self::shift_scale) is `shift` and `scale` (an
    /// exported network's), as if it had seen `count` samples. `None` when the two differ in
    /// length or a number is not finite or a scale not positive.
    pub fn from_shift_scale(shift: &[f32], scale: &[f32], clip: f32, count: f64) -> Option<Self> {
        let valid = shift.len() == scale.len()
            && shift.iter().all(|m| m.is_finite())
            && scale.iter().all(|s| s.is_finite() && *s > 0.0)
            && clip.is_finite()
            && clip > 0.0
            && count.is_finite()
            && count > 0.0;
        valid.then(|| Self {
            count,
            mean: shift.iter().map(|&m| f64::from(m)).collect(),
            m2: scale
                .iter()
                .map(|&s| (1.0 / (f64::from(s) * f64::from(s)) - EPSILON).max(0.0) * count)
                .collect(),
            clip,
        })
    }

    /// Number of features.
    pub fn dim(&self) -> usize {
        self.mean.len()
    }

    /// Samples folded in so far.
    pub fn count(&self) -> f64 {
        self.count
    }

    /// The running mean.
    pub fn mean(&self) -> &[f64] {
        &self.mean
    }

    /// The running (population) variance.
    pub fn variance(&self) -> Vec<f64> {
        if self.count > 0.0 {
            self.m2.iter().map(|m2| m2 / self.count).collect()
        } else {
            vec![1.0; self.dim()]
        }
    }

    /// Folds a batch of rows (`[n, dim]`) into the statistics.
    ///
    /// # Panics
    ///
    /// If `rows.len()` is not a multiple of the dimension.
    pub fn update(&mut self, rows: &[f32]) {
        let dim = self.dim();
        assert_eq!(
            rows.len() % dim.max(1),
            0,
            "rows of {dim} features expected"
        );
        if dim == 0 || rows.is_empty() {
            return;
        }
        let n = (rows.len() / dim) as f64;
        // Batch mean and M2 first, then merge: exact in f64 and independent of batch order
        // within a batch.
        let mut batch_mean = vec![0.0f64; dim];
        for row in rows.chunks_exact(dim) {
            for (m, &x) in batch_mean.iter_mut().zip(row) {
                *m += f64::from(x);
            }
        }
        for m in &mut batch_mean {
            *m /= n;
        }
        let mut batch_m2 = vec![0.0f64; dim];
        for row in rows.chunks_exact(dim) {
            for ((s, &x), m) in batch_m2.iter_mut().zip(row).zip(&batch_mean) {
                let d = f64::from(x) - m;
                *s += d * d;
            }
        }
        let total = self.count + n;
        for i in 0..dim {
            let delta = batch_mean[i] - self.mean[i];
            self.mean[i] += delta * n / total;
            self.m2[i] += batch_m2[i] + delta * delta * self.count * n / total;
        }
        self.count = total;
    }

    /// Normalises `rows` (`[n, dim]`) in place.
    pub fn normalize_in_place(&self, rows: &mut [f32]) {
        let dim = self.dim();
        if dim == 0 {
            return;
        }
        let (shift, scale) = self.shift_scale();
        let clip = self.clip;
        for row in rows.chunks_exact_mut(dim) {
            for ((x, &m), &s) in row.iter_mut().zip(&shift).zip(&scale) {
                *x = ((*x - m) * s).clamp(-clip, clip);
            }
        }
    }

    /// A normalised copy of `rows`.
    pub fn normalize(&self, rows: &[f32]) -> Vec<f32> {
        let mut out = rows.to_vec();
        self.normalize_in_place(&mut out);
        out
    }

    /// The clip: normalised features are clamped into `[−clip, clip]`.
    pub fn clip(&self) -> f32 {
        self.clip
    }

    /// Mean and inverse standard deviation as `f32`, computed once per batch: a feature is
    /// normalised to `((x − shift)·scale).clamp(−clip, clip)` in `f32`.
    pub fn shift_scale(&self) -> (Vec<f32>, Vec<f32>) {
        let var = self.variance();
        let shift = self.mean.iter().map(|&m| m as f32).collect();
        let scale = var
            .iter()
            .map(|&v| (1.0 / (v + EPSILON).sqrt()) as f32)
            .collect();
        (shift, scale)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_widened_normaliser_keeps_its_features_and_passes_new_ones_through() {
        let mut norm = Normalizer::new(2, 10.0);
        norm.update(&[1.0, 5.0, 3.0, 9.0, 2.0, 4.0]);
        let wide = norm.widened(4).unwrap();
        assert_eq!(wide.dim(), 4);
        assert_eq!(wide.count(), norm.count());
        assert_eq!(wide.mean()[..2], norm.mean()[..]);
        assert_eq!(wide.variance()[..2], norm.variance()[..]);
        assert_eq!(wide.variance()[2..], [1.0, 1.0]);
        let row = [2.0, 6.0, 0.25, -0.5];
        let out = wide.normalize(&row);
        assert_eq!(out[..2], norm.normalize(&row[..2])[..]);
        for (got, x) in out[2..].iter().zip(&row[2..]) {
            assert!((got - x).abs() < 1e-3, "{got} for {x}");
        }
        assert!(norm.widened(1).is_none());
    }

    #[test]
    fn batched_update_matches_the_two_pass_statistics() {
        let data: Vec<f32> = (0..60)
            .map(|i| ((i * 37) % 11) as f32 * 0.5 - 1.0)
            .collect();
        let mut norm = Normalizer::new(3, 10.0);
        norm.update(&data[..18]);
        norm.update(&data[18..21]);
        norm.update(&data[21..]);
        for j in 0..3 {
            let column: Vec<f64> = data.iter().skip(j).step_by(3).map(|&x| x as f64).collect();
            let mean = column.iter().sum::<f64>() / column.len() as f64;
            let var = column.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / column.len() as f64;
            assert!((norm.mean()[j] - mean).abs() < 1e-12);
            assert!((norm.variance()[j] - var).abs() < 1e-12);
        }
        let normalized = norm.normalize(&data);
        let m0: f32 = normalized.iter().step_by(3).sum::<f32>() / 20.0;
        assert!(m0.abs() < 1e-5);
    }

    #[test]
    fn clips_and_survives_constant_features() {
        let mut norm = Normalizer::new(2, 5.0);
        norm.update(&[1.0, 0.0, 1.0, 1.0]);
        let out = norm.normalize(&[1.0, 100.0]);
        assert_eq!(out[0], 0.0);
        assert_eq!(out[1], 5.0);
    }
}
