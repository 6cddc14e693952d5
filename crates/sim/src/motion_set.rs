//! A weighted set of clips: what the environments imitate and the discriminator's reference
//! samples are drawn from. One clip is a set of one; a dataset is several, each with a weight.

use std::sync::Arc;

use rand::{Rng, RngExt};

use crate::clip::Clip;

/// Clips with names and sampling weights (normalised to sum to 1).
#[derive(Clone, Debug)]
pub struct MotionSet {
    names: Vec<String>,
    clips: Vec<Arc<Clip>>,
    weights: Vec<f64>,
    /// Running sums of `weights`, the last one exactly 1.
    cumulative: Vec<f64>,
}

/// Why a set of clips was refused; `entry` is the clip's place in the set (from 0) and `name`
/// its name.
#[derive(Clone, Debug, PartialEq)]
pub enum MotionSetError {
    /// No clips at all.
    Empty,
    /// A weight that is negative, NaN or infinite.
    BadWeight {
        entry: usize,
        name: String,
        weight: f64,
    },
    /// Every weight is zero: no clip could ever be drawn.
    AllZero,
    /// Two entries with one name (names pick a clip for evaluation).
    DuplicateName { entry: usize, name: String },
}

impl std::fmt::Display for MotionSetError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Empty => write!(f, "the set has no clips"),
            Self::BadWeight {
                entry,
                name,
                weight,
            } => write!(
                f,
                "clip {} (`{name}`): weight {weight} is not a finite number >= 0",
                entry + 1
            ),
            Self::AllZero => write!(f, "every weight is 0: no clip could be drawn"),
            Self::DuplicateName { entry, name } => write!(
                f,
                "clip {} (`{name}`): the name is already taken by an earlier clip",
                entry + 1
            ),
        }
    }
}

impl std::error::Error for MotionSetError {}

impl MotionSet {
    /// One clip, always drawn.
    pub fn single(name: impl Into<String>, clip: Arc<Clip>) -> MotionSet {
        MotionSet {
            names: vec![name.into()],
            clips: vec![clip],
            weights: vec![1.0],
            cumulative: vec![1.0],
        }
    }

    /// One clip, named after its source, as a set of one (what the one-clip constructors of
    /// the environments take).
    pub fn of_clip(clip: Arc<Clip>) -> Arc<MotionSet> {
        Arc::new(MotionSet::single(clip.source().to_owned(), clip))
    }

    /// Clips `(name, clip, weight)`, drawn in proportion to their weights.
    ///
    /// # Errors
    ///
    /// No clips, a negative or non-finite weight, all weights zero, or a repeated name.
    pub fn new(entries: Vec<(String, Arc<Clip>, f64)>) -> Result<MotionSet, MotionSetError> {
        if entries.is_empty() {
            return Err(MotionSetError::Empty);
        }
        for (entry, (name, _, weight)) in entries.iter().enumerate() {
            if !(weight.is_finite() && *weight >= 0.0) {
                return Err(MotionSetError::BadWeight {
                    entry,
                    name: name.clone(),
                    weight: *weight,
                });
            }
            if entries[..entry].iter().any(|(other, _, _)| other == name) {
                return Err(MotionSetError::DuplicateName {
                    entry,
                    name: name.clone(),
                });
            }
        }
        let total: f64 = entries.iter().map(|(_, _, w)| w).sum();
        if !(total > 0.0 && total.is_finite()) {
            return Err(MotionSetError::AllZero);
        }
        let weights: Vec<f64> = entries.iter().map(|(_, _, w)| w / total).collect();
        let mut cumulative = Vec::with_capacity(weights.len());
        let mut sum = 0.0;
        for w in &weights {
            sum += w;
            cumulative.push(sum);
        }
        // Rounding must not leave a gap above the last clip.
        if let Some(last) = cumulative.last_mut() {
            *last = 1.0;
        }
        let (names, clips) = entries.into_iter().map(|(n, c, _)| (n, c)).unzip();
        Ok(MotionSet {
            names,
            clips,
            weights,
            cumulative,
        })
    }

    /// The same set (names, weights) with each clip replaced by `f` of its name and it.
    pub fn map_clips(&self, mut f: impl FnMut(&str, &Clip) -> Clip) -> MotionSet {
        MotionSet {
            clips: (self.names.iter().zip(&self.clips))
                .map(|(name, clip)| Arc::new(f(name, clip)))
                .collect(),
            ..self.clone()
        }
    }

    /// How many clips.
    pub fn len(&self) -> usize {
        self.clips.len()
    }

    /// Never true: a set has at least one clip.
    pub fn is_empty(&self) -> bool {
        self.clips.is_empty()
    }

    /// Clip `index`.
    ///
    /// # Panics
    ///
    /// If `index >= len()`.
    pub fn clip(&self, index: usize) -> &Arc<Clip> {
        &self.clips[index]
    }

    /// The name of clip `index`.
    pub fn name(&self, index: usize) -> &str {
        &self.names[index]
    }

    /// The names, in order.
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// The name of clip `index` as a file name or a `metrics.csv` column may carry it:
    /// letters, digits, `-` and `_` kept, anything else (a `/`, a comma) made `_`.
    pub fn safe_name(&self, index: usize) -> String {
        self.names[index]
            .chars()
            .map(|c| {
                if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                    c
                } else {
                    '_'
                }
            })
            .collect()
    }

    /// The weight of clip `index`, normalised.
    pub fn weight(&self, index: usize) -> f64 {
        self.weights[index]
    }

    /// The index of the clip named `name`.
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.names.iter().position(|n| n == name)
    }

    /// A clip index drawn by weight (clips of weight 0 are never drawn).
    pub fn draw<R: Rng + ?Sized>(&self, rng: &mut R) -> usize {
        if self.clips.len() == 1 {
            return 0;
        }
        let u: f64 = rng.random_range(0.0..1.0);
        // The first clip whose running sum exceeds u; a zero-weight clip's sum equals the one
        // before it, so it is skipped.
        self.cumulative
            .iter()
            .position(|&c| u < c)
            .unwrap_or(self.clips.len() - 1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn clip() -> Arc<Clip> {
        Arc::new(crate::motions::shipped_clip("jog").unwrap().clip().unwrap())
    }

    #[test]
    fn clips_are_drawn_in_proportion_to_their_weights() {
        let set = MotionSet::new(vec![
            ("a".into(), clip(), 1.0),
            ("never".into(), clip(), 0.0),
            ("b".into(), clip(), 3.0),
        ])
        .unwrap();
        assert_eq!(set.weight(2), 0.75);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut counts = [0usize; 3];
        for _ in 0..20_000 {
            counts[set.draw(&mut rng)] += 1;
        }
        assert_eq!(counts[1], 0, "a weight of 0 is never drawn");
        let share = counts[2] as f64 / 20_000.0;
        assert!((share - 0.75).abs() < 0.02, "{counts:?}");
        assert_eq!(set.index_of("b"), Some(2));
    }

    #[test]
    fn bad_sets_name_the_entry() {
        let bad = |entries| MotionSet::new(entries).unwrap_err().to_string();
        assert_eq!(bad(vec![]), "the set has no clips");
        assert!(
            bad(vec![("a".into(), clip(), 1.0), ("b".into(), clip(), -1.0)])
                .starts_with("clip 2 (`b`): weight -1")
        );
        assert!(bad(vec![("a".into(), clip(), f64::NAN)]).contains("clip 1 (`a`)"));
        assert!(
            bad(vec![("a".into(), clip(), 0.0), ("b".into(), clip(), 0.0)])
                .contains("every weight is 0")
        );
        assert!(
            bad(vec![("a".into(), clip(), 1.0), ("a".into(), clip(), 1.0)])
                .contains("clip 2 (`a`): the name")
        );
    }
}
