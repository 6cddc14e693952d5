//! The balancer's parameters, the seven named presets and their validation.

use std::fmt;
use std::str::FromStr;

/// The closed interval α is clipped to.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Bounds {
    /// The lowest α allowed.
    pub min: f32,
    /// The highest α allowed.
    pub max: f32,
}

impl Bounds {
    /// No clipping: [0, 1].
    pub const UNBOUNDED: Bounds = Bounds { min: 0.0, max: 1.0 };

    /// `[min, max]` (checked by [`BalancerConfig::validate`], not here).
    pub const fn new(min: f32, max: f32) -> Self {
        Self { min, max }
    }

    /// The bounds of the motions the method was tuned on: walk [0.4, 0.8], jog [0.3, 0.7],
    /// run [0.2, 0.6]. Any other motion has none: configure them.
    pub fn for_motion(motion: &str) -> Option<Bounds> {
        match motion {
            "walk" => Some(Bounds::new(0.4, 0.8)),
            "jog" => Some(Bounds::new(0.3, 0.7)),
            "run" => Some(Bounds::new(0.2, 0.6)),
            _ => None,
        }
    }

    /// `x` clamped into the bounds. (Written as max/min rather than `f32::clamp`, which
    /// asserts `min <= max` on every call; validated configs guarantee it once.)
    pub fn clamp(&self, x: f32) -> f32 {
        x.max(self.min).min(self.max)
    }

    /// Whether `x` lies in the bounds.
    pub fn contains(&self, x: f32) -> bool {
        (self.min..=self.max).contains(&x)
    }
}

impl fmt::Display for Bounds {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "[{}, {}]", self.min, self.max)
    }
}

/// The named presets: the fixed-weight AMP baseline and the paper's five variants.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "lowercase"))]
#[non_exhaustive]
pub enum Scheme {
    /// Baseline AMP: α = 0.5 throughout.
    Fixed,
    /// Dynamic balancing with T = 1, β = 0.95, no bounds and no smoothing.
    Basic,
    /// Temperature softmax (T = 2, β = 0.9) clipped to the motion's bounds.
    Bounded,
    /// α = 0.7 for the first 20 % of training, then `bounded`.
    Phase,
    /// Bounds [0.3, 0.7] for every motion, with adaptive smoothing.
    Smoothing,
    /// Motion bounds and adaptive smoothing: the method as a whole.
    Full,
    /// `full` with bounds chosen during training instead of per motion: α is held at 0.5 for
    /// the first 10 % of training, then clipped to the band that `α_raw` kept in its second
    /// half (see [`BalancerConfig::calibration_fraction`]).
    Auto,
}

impl Scheme {
    /// Every scheme, in the order reports list them (a slice: schemes may be added).
    pub const ALL: &'static [Scheme] = &[
        Scheme::Fixed,
        Scheme::Basic,
        Scheme::Bounded,
        Scheme::Phase,
        Scheme::Smoothing,
        Scheme::Full,
        Scheme::Auto,
    ];

    /// The name configs, flags and reports use.
    pub const fn name(self) -> &'static str {
        match self {
            Scheme::Fixed => "fixed",
            Scheme::Basic => "basic",
            Scheme::Bounded => "bounded",
            Scheme::Phase => "phase",
            Scheme::Smoothing => "smoothing",
            Scheme::Full => "full",
            Scheme::Auto => "auto",
        }
    }

    /// Whether the preset clips α to bounds that depend on the motion.
    pub const fn uses_motion_bounds(self) -> bool {
        matches!(self, Scheme::Bounded | Scheme::Phase | Scheme::Full)
    }
}

impl fmt::Display for Scheme {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A scheme name that is none of [`Scheme::ALL`].
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct UnknownScheme(pub String);

impl fmt::Display for UnknownScheme {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let names: Vec<&str> = Scheme::ALL.iter().map(|s| s.name()).collect();
        write!(
            f,
            "unknown scheme `{}`; expected one of: {}",
            self.0,
            names.join(", ")
        )
    }
}

impl std::error::Error for UnknownScheme {}

impl FromStr for Scheme {
    type Err = UnknownScheme;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Scheme::ALL
            .iter()
            .copied()
            .find(|scheme| scheme.name() == s)
            .ok_or_else(|| UnknownScheme(s.to_owned()))
    }
}

/// Every number of the update. Presets fill it in; any field may then be changed:
///
/// ```
/// use balancer::{BalancerConfig, Bounds, Scheme};
///
/// let mut config = BalancerConfig::preset(Scheme::Full, Bounds::new(0.25, 0.65));
/// config.temperature = 3.0;
/// assert!(config.validate().is_ok());
/// ```
///
/// New schemes may add fields, so a configuration is made from a preset, not written as a
/// literal, outside this crate.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[non_exhaustive]
pub struct BalancerConfig {
    /// When set, α is this weight at every update (the `fixed` baseline).
    pub fixed_alpha: Option<f32>,
    /// Softmax temperature T (> 0).
    pub temperature: f32,
    /// EMA decay β, in [0, 1).
    pub beta: f32,
    /// ε added to the magnitudes before the logarithm (≥ 0).
    pub epsilon: f32,
    /// The interval α_clip is clamped to.
    pub bounds: Bounds,
    /// Adaptive smoothing of α by the change in the mean style reward.
    pub smoothing: bool,
    /// Lower clamp of the smoothing factor γ.
    pub gamma_min: f32,
    /// Upper clamp of the smoothing factor γ.
    pub gamma_max: f32,
    /// α^(0), clipped into the bounds.
    pub alpha0: f32,
    /// While the training progress is below this fraction, α is `warmup_alpha` (0 = never).
    pub warmup_fraction: f32,
    /// The weight held during the warm-up.
    pub warmup_alpha: f32,
    /// Automatic bounds (0 = off): while the progress is below this fraction α is `alpha0`
    /// (clipped into `bounds`), and `α_raw` is observed over the window's second half; at its
    /// end the bounds become `mean ± h`, `h = clamp(calibration_sigmas · sd, half_width_min,
    /// half_width_max)`, intersected with `bounds`. See [`Balancer::bounds`](crate::Balancer::bounds).
    #[cfg_attr(feature = "serde", serde(default))]
    pub calibration_fraction: f32,
    /// How many standard deviations of `α_raw` the automatic band spans on each side.
    #[cfg_attr(feature = "serde", serde(default))]
    pub calibration_sigmas: f32,
    /// The narrowest half-width of the automatic band.
    #[cfg_attr(feature = "serde", serde(default))]
    pub half_width_min: f32,
    /// The widest half-width of the automatic band.
    #[cfg_attr(feature = "serde", serde(default))]
    pub half_width_max: f32,
}

impl BalancerConfig {
    /// The preset of `scheme`; `motion_bounds` is used by the schemes that clip to the motion's
    /// bounds (`bounded`, `phase`, `full`) and ignored by the others.
    pub fn preset(scheme: Scheme, motion_bounds: Bounds) -> Self {
        let bounded = BalancerConfig {
            fixed_alpha: None,
            temperature: 2.0,
            beta: 0.9,
            epsilon: 1e-8,
            bounds: motion_bounds,
            smoothing: false,
            gamma_min: 0.1,
            gamma_max: 0.5,
            alpha0: 0.5,
            warmup_fraction: 0.0,
            warmup_alpha: 0.7,
            calibration_fraction: 0.0,
            calibration_sigmas: 3.0,
            half_width_min: 0.1,
            half_width_max: 0.2,
        };
        match scheme {
            Scheme::Fixed => BalancerConfig {
                fixed_alpha: Some(0.5),
                bounds: Bounds::UNBOUNDED,
                ..bounded
            },
            Scheme::Basic => BalancerConfig {
                temperature: 1.0,
                beta: 0.95,
                bounds: Bounds::UNBOUNDED,
                ..bounded
            },
            Scheme::Bounded => bounded,
            Scheme::Phase => BalancerConfig {
                warmup_fraction: 0.2,
                ..bounded
            },
            Scheme::Smoothing => BalancerConfig {
                bounds: Bounds::new(0.3, 0.7),
                smoothing: true,
                ..bounded
            },
            Scheme::Full => BalancerConfig {
                smoothing: true,
                ..bounded
            },
            Scheme::Auto => BalancerConfig {
                bounds: Bounds::UNBOUNDED,
                smoothing: true,
                calibration_fraction: 0.1,
                ..bounded
            },
        }
    }

    /// The preset of `scheme` for a named motion (walk, jog or run have bounds built in).
    ///
    /// # Errors
    ///
    /// [`ConfigError::NoMotionBounds`] when the scheme needs motion bounds and `motion` has
    /// none built in: use [`BalancerConfig::preset`] with bounds of your own.
    pub fn for_motion(scheme: Scheme, motion: &str) -> Result<Self, ConfigError> {
        match Bounds::for_motion(motion) {
            Some(bounds) => Ok(Self::preset(scheme, bounds)),
            None if !scheme.uses_motion_bounds() => Ok(Self::preset(scheme, Bounds::UNBOUNDED)),
            None => Err(ConfigError::NoMotionBounds {
                scheme,
                motion: motion.to_owned(),
            }),
        }
    }

    /// Checks every field; the error names the first bad one.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let fraction = |field: &'static str, value: f32| {
            if value.is_finite() && (0.0..=1.0).contains(&value) {
                Ok(())
            } else {
                Err(ConfigError::Field {
                    field,
                    value,
                    expected: "a number in [0, 1]",
                })
            }
        };
        if let Some(alpha) = self.fixed_alpha {
            fraction("fixed_alpha", alpha)?;
        }
        if !(self.temperature.is_finite() && self.temperature > 0.0) {
            return Err(ConfigError::Field {
                field: "temperature",
                value: self.temperature,
                expected: "a finite number > 0",
            });
        }
        if !(self.beta.is_finite() && (0.0..1.0).contains(&self.beta)) {
            return Err(ConfigError::Field {
                field: "beta",
                value: self.beta,
                expected: "a number in [0, 1)",
            });
        }
        if !(self.epsilon.is_finite() && self.epsilon >= 0.0) {
            return Err(ConfigError::Field {
                field: "epsilon",
                value: self.epsilon,
                expected: "a finite number >= 0",
            });
        }
        fraction("bounds.min", self.bounds.min)?;
        fraction("bounds.max", self.bounds.max)?;
        if self.bounds.min > self.bounds.max {
            return Err(ConfigError::BoundsOrder(self.bounds));
        }
        fraction("gamma_min", self.gamma_min)?;
        fraction("gamma_max", self.gamma_max)?;
        if self.gamma_min > self.gamma_max {
            return Err(ConfigError::Field {
                field: "gamma_min",
                value: self.gamma_min,
                expected: "a number <= gamma_max",
            });
        }
        fraction("alpha0", self.alpha0)?;
        fraction("warmup_fraction", self.warmup_fraction)?;
        fraction("warmup_alpha", self.warmup_alpha)?;
        fraction("calibration_fraction", self.calibration_fraction)?;
        if self.calibration_fraction > 0.0 {
            if !(self.calibration_sigmas.is_finite() && self.calibration_sigmas >= 0.0) {
                return Err(ConfigError::Field {
                    field: "calibration_sigmas",
                    value: self.calibration_sigmas,
                    expected: "a finite number >= 0",
                });
            }
            for (field, value) in [
                ("half_width_min", self.half_width_min),
                ("half_width_max", self.half_width_max),
            ] {
                if !(value.is_finite() && (0.0..=0.5).contains(&value)) {
                    return Err(ConfigError::Field {
                        field,
                        value,
                        expected: "a number in [0, 0.5]",
                    });
                }
            }
            if self.half_width_min > self.half_width_max {
                return Err(ConfigError::Field {
                    field: "half_width_min",
                    value: self.half_width_min,
                    expected: "a number <= half_width_max",
                });
            }
        }
        Ok(())
    }
}

/// A configuration the balancer cannot run.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum ConfigError {
    /// A field holds a value outside its range.
    Field {
        /// The field's name (`bounds.min` for a field of a field).
        field: &'static str,
        /// Its value.
        value: f32,
        /// What it may be, in words.
        expected: &'static str,
    },
    /// `bounds.min` > `bounds.max`.
    BoundsOrder(Bounds),
    /// The scheme clips to motion bounds, and the motion has none built in.
    NoMotionBounds {
        /// The scheme asked for.
        scheme: Scheme,
        /// The motion's name.
        motion: String,
    },
}

impl ConfigError {
    /// The name of the offending field.
    pub fn field(&self) -> &'static str {
        match self {
            ConfigError::Field { field, .. } => field,
            ConfigError::BoundsOrder(_) | ConfigError::NoMotionBounds { .. } => "bounds",
        }
    }
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ConfigError::Field {
                field,
                value,
                expected,
            } => write!(f, "{field} is {value}, expected {expected}"),
            ConfigError::BoundsOrder(b) => write!(
                f,
                "bounds {b} are reversed: bounds.min must not exceed bounds.max"
            ),
            ConfigError::NoMotionBounds { scheme, motion } => write!(
                f,
                "scheme `{scheme}` clips α to the motion's bounds, and motion `{motion}` has none \
                 built in (walk, jog and run have); set bounds explicitly"
            ),
        }
    }
}

impl std::error::Error for ConfigError {}
