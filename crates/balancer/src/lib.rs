//! Bounded dynamic loss balancing for Adversarial Motion Priors.
//!
//! An AMP trainer rewards each step with a mix of a task (imitation) reward `r_t` and a style
//! (discriminator) reward `r_s`: `r = α·r_t + (1−α)·r_s`. This crate recomputes the task weight
//! α once per training iteration from running magnitudes of the two rewards, so that neither
//! term drowns the other, and keeps α inside bounds chosen for the motion. It is pure numeric
//! logic with no simulator and no tensor library; it is meant to be used from any trainer.
//!
//! What it is not: it does not compute rewards, and it keeps no per-step history — the caller
//! hands it one [`IterationRewards`] (batch means) per iteration.
//!
//! # The update
//!
//! For iteration k, with batch means `|r_t|`, `|r_s|` and `r_s^(k)`:
//!
//! 1. EMAs: `m_t ← β·m_t + (1−β)·|r_t|` and `m_s ← β·m_s + (1−β)·|r_s|`, each started at its
//!    first observation.
//! 2. Temperature softmax, first component: `α_raw = (m_s+ε)^(1/T) / ((m_s+ε)^(1/T) + (m_t+ε)^(1/T))`.
//!    A larger style magnitude raises the task weight, pulling both terms toward an equal share.
//! 3. Bounds: `α_clip = clamp(α_raw, α_min, α_max)`.
//! 4. Adaptive smoothing (when on): `γ = clamp(|r_s^(k) − r_s^(k−1)|, γ_min, γ_max)` and
//!    `α^(k) = (1−γ)·α^(k−1) + γ·α_clip`; on the first update γ = 1.
//! 5. Mixing: `r = α·r_t + (1−α)·r_s` for every step of the batch ([`mix`]).
//!
//! The seven named presets ([`Scheme`]) are the fixed-weight baseline, the paper's five
//! variants and `auto`, which chooses its bounds during training (the paper's future work:
//! see below); [`BalancerConfig`] holds every number and can be changed field by field.
//!
//! # Automatic bounds (`auto`)
//!
//! The paper tunes α's bounds per motion. `auto` chooses them from the run itself:
//!
//! 1. Calibration: for the first `calibration_fraction` of training (10 %) α is held at
//!    `alpha0` (0.5, the `fixed` baseline), while the softmax `α_raw` is computed as usual.
//!    Over the window's second half (when the discriminator has started to learn) the mean μ
//!    and standard deviation σ of `α_raw` are kept.
//! 2. Choice: the bounds become `[μ − h, μ + h]` with `h = clamp(3σ, 0.1, 0.2)`: wide enough to
//!    hold the ratio's own fluctuations, never narrower than ±0.1 (α must still be able to move)
//!    nor wider than the paper's hand-tuned bands (±0.2). The band is shifted, keeping its
//!    width, to lie inside the configuration's `bounds` ([0, 1] by default).
//! 3. From then on the update is `full`'s, with the chosen bounds ([`Balancer::bounds`]).
//!
//! μ is where the softmax puts the balance of the two rewards' magnitudes under the
//! baseline's mix, measured on the motion at hand instead of tuned for it.
//!
//! # Example
//!
//! ```
//! use balancer::{mix, Balancer, BalancerConfig, IterationRewards, Scheme};
//!
//! // The full method, with the bounds for a jog clip ([0.3, 0.7]).
//! let config = BalancerConfig::for_motion(Scheme::Full, "jog")?;
//! let mut balancer = Balancer::new(config)?;
//!
//! // Once per iteration: batch means of the rewards, then mix the batch with the new α.
//! let task = [0.8_f32, 0.6, 0.7];
//! let style = [0.2_f32, 0.1, 0.3];
//! let update = balancer.update(IterationRewards::from_batch(&task, &style, 0.0))?;
//! assert!((0.3..=0.7).contains(&update.alpha));
//!
//! let mut reward = [0.0_f32; 3];
//! mix(update.alpha, &task, &style, &mut reward);
//! assert!((reward[0] - (update.alpha * 0.8 + (1.0 - update.alpha) * 0.2)).abs() < 1e-6);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! # Feature flags
//!
//! * `serde`: `Serialize`/`Deserialize` for the configuration and the balancer state (for
//!   configs and checkpoints).

#![deny(missing_docs)]

// The README's example runs as a doctest.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
struct ReadmeDoctests;

#[cfg(feature = "ndarray")]
mod arrays;
mod config;
mod mixing;

#[cfg(feature = "ndarray")]
pub use arrays::mix_arrays;
pub use config::{BalancerConfig, Bounds, ConfigError, Scheme, UnknownScheme};
pub use mixing::mix;

/// What the balancer needs from one training iteration: batch means and the training progress.
///
/// Build it with [`IterationRewards::from_batch`] from the per-step rewards (or
/// `from_arrays` with the `ndarray` feature), or with [`IterationRewards::new`] from means a
/// trainer already has. The struct may gain fields (e.g. variances for schemes to come), so it
/// cannot be written as a literal outside this crate.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub struct IterationRewards {
    /// Mean of `|r_t|` over the iteration's steps.
    pub task_abs: f32,
    /// Mean of `|r_s|` over the iteration's steps.
    pub style_abs: f32,
    /// Mean of `r_s` (signed) over the iteration's steps; drives the adaptive smoothing.
    pub style_mean: f32,
    /// Fraction of the training budget done, in [0, 1]; used by the `phase` scheme.
    pub progress: f32,
}

/// The means of one reward over a batch, accumulated in f64 in one pass.
pub(crate) struct RewardStats {
    abs_mean: f32,
    mean: f32,
}

impl RewardStats {
    pub(crate) fn of(rewards: impl Iterator<Item = f32>) -> Self {
        let (mut count, mut abs_sum, mut sum) = (0usize, 0.0f64, 0.0f64);
        for r in rewards {
            count += 1;
            abs_sum += f64::from(r.abs());
            sum += f64::from(r);
        }
        if count == 0 {
            return Self {
                abs_mean: 0.0,
                mean: 0.0,
            };
        }
        Self {
            abs_mean: (abs_sum / count as f64) as f32,
            mean: (sum / count as f64) as f32,
        }
    }
}

impl IterationRewards {
    /// The four statistics as they are (checked when the balancer folds them in).
    pub fn new(task_abs: f32, style_abs: f32, style_mean: f32, progress: f32) -> Self {
        Self {
            task_abs,
            style_abs,
            style_mean,
            progress,
        }
    }

    /// Batch means of per-step task and style rewards (empty batches give zeros).
    pub fn from_batch(task: &[f32], style: &[f32], progress: f32) -> Self {
        Self::from_stats(
            RewardStats::of(task.iter().copied()),
            RewardStats::of(style.iter().copied()),
            progress,
        )
    }

    pub(crate) fn from_stats(task: RewardStats, style: RewardStats, progress: f32) -> Self {
        Self::new(task.abs_mean, style.abs_mean, style.mean, progress)
    }

    fn check(&self) -> Result<(), InputError> {
        // One branch on the hot path; the field is looked up only for a refusal.
        let valid = self.task_abs >= 0.0
            && self.task_abs < f32::INFINITY
            && self.style_abs >= 0.0
            && self.style_abs < f32::INFINITY
            && self.style_mean.is_finite()
            && self.progress >= 0.0
            && self.progress <= 1.0;
        if valid {
            return Ok(());
        }
        self.find_problem()
    }

    #[cold]
    fn find_problem(&self) -> Result<(), InputError> {
        for (field, value) in [
            ("task_abs", self.task_abs),
            ("style_abs", self.style_abs),
            ("style_mean", self.style_mean),
            ("progress", self.progress),
        ] {
            if !value.is_finite() {
                return Err(InputError::NonFinite { field, value });
            }
        }
        for (field, value) in [("task_abs", self.task_abs), ("style_abs", self.style_abs)] {
            if value < 0.0 {
                return Err(InputError::NegativeMagnitude { field, value });
            }
        }
        if !(0.0..=1.0).contains(&self.progress) {
            return Err(InputError::ProgressOutOfRange(self.progress));
        }
        Ok(())
    }
}

/// Why an update was refused. The balancer's state is unchanged (only [`Balancer::skipped`]
/// counts the refusal), so α keeps its last value.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum InputError {
    /// A reward statistic or the progress is NaN or infinite.
    NonFinite {
        /// The field of [`IterationRewards`] that holds it.
        field: &'static str,
        /// Its value.
        value: f32,
    },
    /// A magnitude (`task_abs` or `style_abs`) is negative.
    NegativeMagnitude {
        /// The field of [`IterationRewards`] that holds it.
        field: &'static str,
        /// Its value.
        value: f32,
    },
    /// The progress lies outside [0, 1].
    ProgressOutOfRange(f32),
}

impl std::fmt::Display for InputError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::NonFinite { field, value } => {
                write!(f, "{field} is {value}, not a finite number; update skipped")
            }
            Self::NegativeMagnitude { field, value } => {
                write!(f, "{field} is {value}, but a magnitude cannot be negative")
            }
            Self::ProgressOutOfRange(p) => {
                write!(f, "progress is {p}, expected a fraction in [0, 1]")
            }
        }
    }
}

impl std::error::Error for InputError {}

/// The result of one update.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub struct Update {
    /// The task weight to mix this iteration's rewards with.
    pub alpha: f32,
    /// The softmax output before bounds and smoothing (the fixed weight for `fixed`).
    pub alpha_raw: f32,
    /// The smoothing factor used (1 when smoothing is off or on the first update).
    pub gamma: f32,
}

/// The balancer: its configuration and running state. Small and `Copy`, so a trainer can keep
/// it in a checkpoint or clone it for evaluation.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Balancer {
    config: BalancerConfig,
    task_ema: f32,
    style_ema: f32,
    last_style_mean: f32,
    alpha: f32,
    alpha_raw: f32,
    updates: u64,
    skipped: u64,
    /// Observations of `α_raw` in the calibration window (automatic bounds only).
    #[cfg_attr(feature = "serde", serde(default))]
    calibration: Welford,
    /// The bounds chosen at the end of the calibration window.
    #[cfg_attr(feature = "serde", serde(default))]
    chosen_bounds: Option<Bounds>,
}

/// A running mean and variance (Welford), in f64 so that long windows do not lose precision.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
struct Welford {
    count: u64,
    mean: f64,
    m2: f64,
}

impl Welford {
    fn push(&mut self, x: f32) {
        let x = f64::from(x);
        self.count += 1;
        let delta = x - self.mean;
        self.mean += delta / self.count as f64;
        self.m2 += delta * (x - self.mean);
    }

    fn std_dev(&self) -> f64 {
        if self.count < 2 {
            0.0
        } else {
            (self.m2 / self.count as f64).sqrt()
        }
    }
}

/// The automatic band: `mean ± clamp(sigmas · sd, h_min, h_max)` of the observed `α_raw`,
/// shifted (not cut) to lie inside `outer` where it fits, so its width is kept.
fn choose_bounds(observed: &Welford, fallback_centre: f32, config: &BalancerConfig) -> Bounds {
    let centre = if observed.count == 0 {
        f64::from(fallback_centre)
    } else {
        observed.mean
    };
    let half = (f64::from(config.calibration_sigmas) * observed.std_dev()).clamp(
        f64::from(config.half_width_min),
        f64::from(config.half_width_max),
    );
    let (outer_min, outer_max) = (f64::from(config.bounds.min), f64::from(config.bounds.max));
    let width = (2.0 * half).min(outer_max - outer_min);
    // `max` last, so that rounding can never put the band below the outer minimum.
    let min = (centre - half).min(outer_max - width).max(outer_min);
    let max = (min + width).min(outer_max);
    Bounds::new(min as f32, max as f32)
}

impl Balancer {
    /// A balancer at α^(0) (`alpha0` clipped into the bounds, or the fixed weight).
    ///
    /// # Errors
    ///
    /// The configuration's first invalid field ([`BalancerConfig::validate`]).
    pub fn new(config: BalancerConfig) -> Result<Self, ConfigError> {
        config.validate()?;
        let alpha = config
            .fixed_alpha
            .unwrap_or_else(|| config.bounds.clamp(config.alpha0));
        Ok(Self {
            config,
            task_ema: 0.0,
            style_ema: 0.0,
            last_style_mean: 0.0,
            alpha,
            alpha_raw: alpha,
            updates: 0,
            skipped: 0,
            calibration: Welford::default(),
            chosen_bounds: None,
        })
    }

    /// Folds one iteration's rewards into the state and returns the new α.
    ///
    /// # Errors
    ///
    /// Refuses a non-finite statistic, a negative magnitude or a progress outside [0, 1]; the
    /// state is left as it was, so α keeps its last value, and [`Balancer::skipped`] counts it.
    pub fn update(&mut self, rewards: IterationRewards) -> Result<Update, InputError> {
        if let Err(e) = rewards.check() {
            self.skipped += 1;
            return Err(e);
        }
        let c = &self.config;
        if self.updates == 0 {
            self.task_ema = rewards.task_abs;
            self.style_ema = rewards.style_abs;
        } else {
            self.task_ema = c.beta * self.task_ema + (1.0 - c.beta) * rewards.task_abs;
            self.style_ema = c.beta * self.style_ema + (1.0 - c.beta) * rewards.style_abs;
        }
        let mut gamma = 1.0;
        let (alpha, alpha_raw) = if let Some(fixed) = c.fixed_alpha {
            (fixed, fixed)
        } else {
            let softmax = task_share(self.task_ema, self.style_ema, c.temperature, c.epsilon);
            let alpha = if rewards.progress < c.warmup_fraction {
                c.warmup_alpha
            } else if self.chosen_bounds.is_none() && rewards.progress < c.calibration_fraction {
                // The first half of the window is skipped: the discriminator is still untrained.
                if rewards.progress >= 0.5 * c.calibration_fraction {
                    self.calibration.push(softmax);
                }
                c.bounds.clamp(c.alpha0)
            } else {
                if c.calibration_fraction > 0.0 && self.chosen_bounds.is_none() {
                    let band = choose_bounds(&self.calibration, softmax, c);
                    // Smoothing starts from inside the band, so α never leaves it.
                    self.alpha = band.clamp(self.alpha);
                    self.chosen_bounds = Some(band);
                }
                let clipped = self.bounds().clamp(softmax);
                if c.smoothing && self.updates > 0 {
                    gamma = (rewards.style_mean - self.last_style_mean)
                        .abs()
                        .max(c.gamma_min)
                        .min(c.gamma_max);
                }
                // Rounding can put the blend a hair outside its two ends (and so outside the
                // bounds); it is held between them.
                let blended = (1.0 - gamma) * self.alpha + gamma * clipped;
                let (low, high) = (self.alpha.min(clipped), self.alpha.max(clipped));
                blended.max(low).min(high)
            };
            (alpha, softmax)
        };

        self.alpha = alpha;
        self.alpha_raw = alpha_raw;
        self.last_style_mean = rewards.style_mean;
        self.updates += 1;
        Ok(Update {
            alpha,
            alpha_raw,
            gamma,
        })
    }

    /// The bounds α is clipped to now: the configuration's, or with automatic bounds
    /// ([`BalancerConfig::calibration_fraction`] > 0) the band chosen at the end of the
    /// calibration window (the configuration's outer bounds until then).
    pub fn bounds(&self) -> Bounds {
        self.chosen_bounds.unwrap_or(self.config.bounds)
    }

    /// Whether automatic bounds have been chosen (always false without them).
    pub fn bounds_chosen(&self) -> bool {
        self.chosen_bounds.is_some()
    }

    /// The current task weight α.
    pub fn alpha(&self) -> f32 {
        self.alpha
    }

    /// The last softmax output (α^(0) before the first update).
    pub fn alpha_raw(&self) -> f32 {
        self.alpha_raw
    }

    /// The EMA of `|r_t|` (0 before the first update).
    pub fn task_ema(&self) -> f32 {
        self.task_ema
    }

    /// The EMA of `|r_s|` (0 before the first update).
    pub fn style_ema(&self) -> f32 {
        self.style_ema
    }

    /// How many updates were folded in.
    pub fn updates(&self) -> u64 {
        self.updates
    }

    /// How many updates were refused for bad input.
    pub fn skipped(&self) -> u64 {
        self.skipped
    }

    /// The configuration this balancer runs.
    pub fn config(&self) -> &BalancerConfig {
        &self.config
    }
}

/// The first component of `softmax(log(m_s+ε)/T, log(m_t+ε)/T)`, which is
/// `(m_s+ε)^(1/T) / ((m_s+ε)^(1/T) + (m_t+ε)^(1/T))`: at the paper's T = 2 two square roots
/// (computed side by side) and one division, otherwise written through the ratio of the
/// magnitudes so that no power can overflow.
fn task_share(task_ema: f32, style_ema: f32, temperature: f32, epsilon: f32) -> f32 {
    let (task, style) = (task_ema + epsilon, style_ema + epsilon);
    if temperature == 2.0 {
        let (task, style) = (task.sqrt(), style.sqrt());
        return style / (style + task);
    }
    let ratio = task / style;
    let scaled = if temperature == 1.0 {
        ratio
    } else {
        ratio.powf(temperature.recip())
    };
    // An infinite ratio (a zero style EMA with ε = 0) gives 0, its limit.
    1.0 / (1.0 + scaled)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn task_share_is_square_root_normalisation_at_t2() {
        let (mt, ms) = (0.64_f32, 0.04_f32);
        let expected = ms.sqrt() / (ms.sqrt() + mt.sqrt()); // 0.2 / 1.0
        assert!((task_share(mt, ms, 2.0, 0.0) - expected).abs() < 1e-6);
    }

    #[test]
    fn task_share_matches_the_softmax_at_any_temperature() {
        for t in [0.5_f32, 1.0, 2.0, 3.7] {
            let (mt, ms, eps) = (0.3_f32, 1.1_f32, 1e-8_f32);
            let (a, b) = ((ms + eps).ln() / t, (mt + eps).ln() / t);
            let softmax = a.exp() / (a.exp() + b.exp());
            assert!(
                (task_share(mt, ms, t, eps) - softmax).abs() < 1e-6,
                "T = {t}"
            );
        }
    }

    #[test]
    fn task_share_survives_extreme_magnitudes() {
        assert_eq!(task_share(0.0, 1e30, 1.0, 1e-8), 1.0);
        assert_eq!(task_share(1.0, 0.0, 2.0, 0.0), 0.0);
        assert!(task_share(1e30, 0.0, 1.0, 1e-8) < 1e-30);
    }
}
