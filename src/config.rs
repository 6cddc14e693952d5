//! The configuration of a training run: built-in defaults, then a TOML file, then flags.
//!
//! A file needs to list only what it changes. Its sections are `[run]`, `[env]`, `[balancer]`
//! and `[train]` (the trainer's keys, [`amp::TrainConfig`]); `configs/default.toml` documents
//! every key with its default value. An unknown key, a wrong type or a value out of range is
//! an error that names the key and the file.

use std::path::Path;

use amp::TrainConfig;
use balancer::{BalancerConfig, Bounds, Scheme};
use serde::{Deserialize, Serialize};

use crate::error::bad_input;

/// What a run is: which motion, which scheme, how many environments, how often to log.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RunSection {
    /// The motion: a name (walk, jog, run, …) or a clip file's path.
    pub motion: String,
    /// The balancing scheme: fixed, basic, bounded, phase, smoothing, full or auto.
    pub scheme: Scheme,
    /// Seeds everything: networks, environments, sampling.
    pub seed: u64,
    /// Worker threads (environments and tensor kernels); 0 uses every core.
    pub threads: usize,
    /// Environments stepped together.
    pub num_envs: usize,
    /// Iterations between rows of metrics.csv (and progress lines).
    pub log_every: u64,
    /// Iterations between checkpoints (one is also written at the end and on Ctrl-C).
    pub checkpoint_every: u64,
    /// Iterations between the short evaluations that keep the best policy so far in
    /// `best.ckpt` (also one at the end); 0 never evaluates ([`crate::best`]).
    pub evaluate_every: u64,
    /// Also write every metrics.csv row to TensorBoard event files in the run's `tb/`.
    pub tensorboard: bool,
}

impl Default for RunSection {
    fn default() -> Self {
        RunSection {
            motion: "walk".to_owned(),
            scheme: Scheme::Full,
            seed: 0,
            threads: 0,
            num_envs: 32,
            log_every: 1,
            checkpoint_every: 100,
            evaluate_every: 1000,
            tensorboard: true,
        }
    }
}

/// The imitation environment.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EnvSection {
    /// Episode time limit in simulated seconds (time-outs bootstrap; falls do not).
    pub episode_seconds: f64,
    /// End an episode when a body touches the ground that `fall_contact` names.
    pub early_termination: bool,
    /// Which bodies' ground contact is a fall: `clip` (every body but the feet, except those
    /// the clip itself puts on the floor), `non-foot` (every body but the feet) or
    /// `deepmimic` (root, chest and neck, DeepMimic's `EnableFallContact`).
    pub fall_contact: sim::FallContact,
    /// End an episode as a fall when the root strays farther than this (metres, horizontal)
    /// from the reference root; `inf` never does. Training only: evaluation measures the
    /// stray instead.
    pub max_root_distance: f64,
    /// What the policy's actions are added to: `none` (the actions are the PD targets) or
    /// `reference` (the clip's pose at the end of the step).
    pub action_offset: sim::ActionOffset,
    /// What the joints' torque limits bound: `total` (the whole PD torque, DeepMimic's) or
    /// `proportional` (the proportional part; the damping is unbounded).
    pub torque_limit: sim::TorqueLimit,
    /// The imitation (task) reward's weights, scales and centre-of-mass term.
    pub reward: sim::RewardConfig,
    /// What the reference does in the air: `clip` (what the clip does) or `physical` (each
    /// flight re-integrated to keep one angular momentum, `sim::flight`).
    pub flight: sim::flight::ReferenceFlight,
    /// Which axis of the root the heading frame of the observation and the discriminator's
    /// frames is read off: `forward` (DeepMimic's and AMP's) or `lateral` (the root's left,
    /// level through a flip about it, where the forward heading turns half round).
    pub heading: sim::HeadingAxis,
    /// Which hinges MuJoCo holds within their ranges: `hinges` (every hinge with a range, the
    /// three of each spherical joint too) or `deepmimic` (the knees and elbows only; the
    /// spherical joints turn freely, as DeepMimic's do).
    pub joint_limits: sim::JointLimits,
    /// Where the reference's root goes at each new cycle of a looping clip: `none` (on along
    /// the clip's path from the episode's start, so the character is held to the clip's line)
    /// or `cycle` (onto the character's root, horizontally, as DeepMimic's
    /// `sync_char_root_pos` does; drift no longer carries over from one cycle to the next)
    /// or `cycle-heading` (that, and the cycle's path turned to the character's heading).
    pub root_sync: sim::RootSync,
    /// Where training episodes start in their clip: `uniform` (DeepMimic's and AMP's) or
    /// `fall-weighted` (half uniformly, half toward the stretches whose starts fall within a
    /// cycle, `sim::env::start_sampling`). Evaluation always starts uniformly.
    pub start_sampling: sim::StartSampling,
    /// Whether the policy sees which clip of a dataset its episode imitates: one input a
    /// clip (1 for the episode's), after the imitation's 229 and before a steered run's
    /// command. Off: the policy tells the clips apart by the character's own motion.
    pub observe_clip: bool,
}

/// Training episodes end when the root is farther than this (metres) from the clip's: the
/// policy, which sees where the clip's root is, learns to stay on its line (without it, three
/// of four walk seeds and both run seeds drifted 1.1–1.9 m per 10 m; docs/learning.md row 28).
const DEFAULT_MAX_ROOT_DISTANCE: f64 = 1.0;

impl Default for EnvSection {
    fn default() -> Self {
        let env = sim::EnvConfig::default();
        EnvSection {
            episode_seconds: env.episode_seconds,
            early_termination: env.early_termination,
            fall_contact: env.fall_contact,
            max_root_distance: DEFAULT_MAX_ROOT_DISTANCE,
            action_offset: sim::ActionOffset::Reference,
            torque_limit: env.torque_limit,
            reward: env.reward,
            flight: sim::flight::ReferenceFlight::Clip,
            heading: env.heading_axis,
            joint_limits: sim::JointLimits::Hinges,
            root_sync: env.root_sync,
            start_sampling: env.start_sampling,
            observe_clip: env.observe_clip,
        }
    }
}

impl EnvSection {
    /// The simulator's configuration for training (random reference starts) or evaluation
    /// (episodes from the clip's start, never cut short for straying from the reference).
    pub fn env_config(&self, evaluation: bool) -> sim::EnvConfig {
        let base = if evaluation {
            sim::EnvConfig::eval()
        } else {
            sim::EnvConfig::default()
        };
        sim::EnvConfig {
            episode_seconds: self.episode_seconds,
            early_termination: self.early_termination,
            fall_contact: self.fall_contact,
            // Evaluation measures how far the character strays; it does not cut it short.
            // Any other value than `inf`, NaN included, goes to the simulator's check.
            max_root_distance: Some(self.max_root_distance)
                .filter(|&d| !evaluation && d != f64::INFINITY),
            action_offset: self.action_offset,
            torque_limit: self.torque_limit,
            reward: self.reward,
            heading_axis: self.heading,
            root_sync: self.root_sync,
            observe_clip: self.observe_clip,
            // Evaluation's random phases are the measure: they stay uniform.
            start_sampling: if evaluation {
                sim::StartSampling::Uniform
            } else {
                self.start_sampling
            },
            ..base
        }
    }
}

/// Steering (`[steer]`, or `train --steer`): the reference's path turns to commanded headings
/// drawn during training, and the policy sees the command (`sim::env::steer`). Off, the run is
/// the clip's straight imitation, as runs without the section were.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SteerSection {
    /// Steer the reference (and observe the command).
    pub enabled: bool,
    /// The reference's largest rate of turn, degrees per second.
    pub turn_rate: f64,
    /// A new command is drawn within this many degrees of the current one (at most 180).
    pub max_turn: f64,
    /// Seconds between commands: drawn uniformly between the two.
    pub interval: [f64; 2],
    /// The discriminator's samples of the clip turn as the steered reference does (a yaw
    /// rate within ±`turn_rate` each), so that turning itself does not look unlike the clip.
    pub style_turning: bool,
    /// The share of the task reward given to travelling the commanded way at the clip's
    /// speed (AMP's target-heading reward), 0 to 1; 0: the imitation reward alone.
    pub heading_reward_weight: f64,
    /// What that reward prices: `speed` (AMP's, the shortfall of the speed along the
    /// command) or `velocity` (the velocity's distance from the clip's speed along the
    /// command: sideways travel costs too).
    pub heading_reward: sim::HeadingReward,
    /// `k` of that reward's `exp(−k·miss²)`, the miss in m/s (AMP's 0.25 by default).
    pub heading_reward_scale: f64,
    /// Each new command restarts the reference's path at the character's root, so that the
    /// stray limit (`env.max_root_distance`) counts from the last command.
    pub recenter: bool,
    /// The reference leans into its turns as a runner does (atan(v·ω/g) toward the inside),
    /// its rate of turn coming on gradually; the discriminator's turning samples lean alike.
    pub bank: bool,
}

impl Default for SteerSection {
    fn default() -> Self {
        let steer = sim::SteerConfig::default();
        SteerSection {
            enabled: false,
            turn_rate: steer.turn_rate.to_degrees(),
            max_turn: steer.max_turn.to_degrees(),
            interval: steer.interval,
            style_turning: steer.style_turning,
            heading_reward_weight: steer.heading_reward_weight,
            heading_reward: steer.heading_reward,
            heading_reward_scale: steer.heading_reward_scale,
            recenter: steer.recenter,
            bank: steer.bank,
        }
    }
}

impl SteerSection {
    /// The simulator's steering when enabled: commands drawn at random (training) or set from
    /// outside (`external`, an evaluation's schedule).
    pub fn steer_config(&self, external: bool) -> Option<sim::SteerConfig> {
        self.enabled.then(|| sim::SteerConfig {
            turn_rate: self.turn_rate.to_radians(),
            max_turn: self.max_turn.to_radians(),
            interval: self.interval,
            commands: if external {
                sim::Commands::External
            } else {
                sim::Commands::Random
            },
            style_turning: self.style_turning,
            heading_reward_weight: self.heading_reward_weight,
            heading_reward: self.heading_reward,
            heading_reward_scale: self.heading_reward_scale,
            recenter: self.recenter,
            bank: self.bank,
        })
    }

    /// The first key out of range, with what is expected, named as in a config file.
    fn invalid(&self) -> Option<(&'static str, String)> {
        if !(self.turn_rate.is_finite() && self.turn_rate > 0.0) {
            return Some((
                "steer.turn_rate",
                format!("is {}, expected degrees per second > 0", self.turn_rate),
            ));
        }
        if !(self.max_turn.is_finite() && (0.0..=180.0).contains(&self.max_turn)) {
            return Some((
                "steer.max_turn",
                format!("is {}, expected 0 to 180 degrees", self.max_turn),
            ));
        }
        let [lo, hi] = self.interval;
        if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && lo <= hi) {
            return Some((
                "steer.interval",
                format!("is [{lo}, {hi}], expected seconds with 0 < first ≤ second"),
            ));
        }
        if !(0.0..=1.0).contains(&self.heading_reward_weight) {
            return Some((
                "steer.heading_reward_weight",
                format!("is {}, expected 0 to 1", self.heading_reward_weight),
            ));
        }
        if !(self.heading_reward_scale.is_finite() && self.heading_reward_scale > 0.0) {
            return Some((
                "steer.heading_reward_scale",
                format!(
                    "is {}, expected a finite scale > 0",
                    self.heading_reward_scale
                ),
            ));
        }
        None
    }
}

/// Changes to the scheme's preset numbers, from the `[balancer]` section or from flags.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize, clap::Args)]
#[serde(default, deny_unknown_fields)]
#[command(next_help_heading = "Balancing")]
pub struct BalancerOverrides {
    /// α bounds, overriding the motion's (e.g. `0.3,0.7`).
    #[arg(long, value_name = "MIN,MAX", value_parser = parse_bounds)]
    pub bounds: Option<Bounds>,

    /// Softmax temperature T.
    #[arg(long, value_name = "T")]
    pub temperature: Option<f32>,

    /// EMA decay β of the reward magnitudes.
    #[arg(long, value_name = "BETA")]
    pub beta: Option<f32>,

    /// Initial task weight α⁽⁰⁾ (clipped into the bounds).
    #[arg(long, value_name = "ALPHA")]
    pub alpha0: Option<f32>,

    /// ε added to the magnitudes before the logarithm.
    #[arg(long, value_name = "EPS")]
    pub epsilon: Option<f32>,

    /// Adaptive smoothing on or off.
    #[arg(long, value_name = "BOOL")]
    pub smoothing: Option<bool>,

    /// Smoothing factor clamp, lower end.
    #[arg(long, value_name = "GAMMA")]
    pub gamma_min: Option<f32>,

    /// Smoothing factor clamp, upper end.
    #[arg(long, value_name = "GAMMA")]
    pub gamma_max: Option<f32>,

    /// Fraction of training during which α is held at the warm-up weight (`phase`: 0.2).
    #[arg(long, value_name = "FRACTION")]
    pub warmup_fraction: Option<f32>,

    /// The weight held during the warm-up (`phase`: 0.7).
    #[arg(long, value_name = "ALPHA")]
    pub warmup_alpha: Option<f32>,

    /// Fraction of training that `auto` observes before choosing α's bounds (`auto`: 0.1).
    #[arg(long, value_name = "FRACTION")]
    pub calibration_fraction: Option<f32>,
}

impl BalancerOverrides {
    /// `later`'s values where it has them, else these.
    pub fn then(self, later: BalancerOverrides) -> BalancerOverrides {
        BalancerOverrides {
            bounds: later.bounds.or(self.bounds),
            temperature: later.temperature.or(self.temperature),
            beta: later.beta.or(self.beta),
            alpha0: later.alpha0.or(self.alpha0),
            epsilon: later.epsilon.or(self.epsilon),
            smoothing: later.smoothing.or(self.smoothing),
            gamma_min: later.gamma_min.or(self.gamma_min),
            gamma_max: later.gamma_max.or(self.gamma_max),
            warmup_fraction: later.warmup_fraction.or(self.warmup_fraction),
            warmup_alpha: later.warmup_alpha.or(self.warmup_alpha),
            calibration_fraction: later.calibration_fraction.or(self.calibration_fraction),
        }
    }

    /// The preset of `scheme` for `motion` with these changes, checked. `flag_names` words
    /// the error for flags (`--beta`) rather than config keys (`balancer.beta`).
    pub fn resolve(
        &self,
        scheme: Scheme,
        motion: Option<&str>,
        flag_names: bool,
    ) -> anyhow::Result<BalancerConfig> {
        let name = |field: &str| {
            if flag_names {
                format!("--{}", field.replace('_', "-"))
            } else {
                format!("balancer.{field}")
            }
        };
        let mut config = match (self.bounds, motion) {
            (Some(bounds), _) => {
                // Explicit bounds win over the preset's own (`smoothing` has [0.3, 0.7]).
                let mut config = BalancerConfig::preset(scheme, bounds);
                config.bounds = bounds;
                config
            }
            (None, Some(motion)) => match Bounds::for_motion(motion) {
                Some(bounds) => BalancerConfig::preset(scheme, bounds),
                None => BalancerConfig::preset(scheme, OTHER_MOTION_BOUNDS),
            },
            (None, None) if scheme.uses_motion_bounds() => {
                return Err(bad_input(format!(
                    "scheme `{scheme}` clips α to a motion's bounds: pass --motion walk|jog|run or --bounds MIN,MAX"
                )));
            }
            (None, None) => BalancerConfig::preset(scheme, Bounds::UNBOUNDED),
        };
        let set = |field: &mut f32, value: Option<f32>| {
            if let Some(v) = value {
                *field = v;
            }
        };
        set(&mut config.temperature, self.temperature);
        set(&mut config.beta, self.beta);
        set(&mut config.alpha0, self.alpha0);
        set(&mut config.epsilon, self.epsilon);
        set(&mut config.gamma_min, self.gamma_min);
        set(&mut config.gamma_max, self.gamma_max);
        set(&mut config.warmup_fraction, self.warmup_fraction);
        set(&mut config.warmup_alpha, self.warmup_alpha);
        set(&mut config.calibration_fraction, self.calibration_fraction);
        if let Some(smoothing) = self.smoothing {
            config.smoothing = smoothing;
        }
        config.validate().map_err(|e| {
            let field = e.field().split('.').next().unwrap_or("").to_owned();
            bad_input(format!("{}: {e}", name(&field)))
        })?;
        Ok(config)
    }
}

/// α's bounds for a motion other than walk, jog and run when none are given: the middle band
/// the paper's `smoothing` run uses for every motion, around DeepMimic's even mix
/// (`TaskRewardLerp` 0.5), so that neither reward can drown the other while the motion's own
/// bounds are unknown.
pub const OTHER_MOTION_BOUNDS: Bounds = Bounds::new(0.3, 0.7);

/// `MIN,MAX` as bounds.
pub fn parse_bounds(text: &str) -> Result<Bounds, String> {
    let expected = || format!("`{text}` is not MIN,MAX (two numbers, e.g. 0.3,0.7)");
    let (min, max) = text.split_once(',').ok_or_else(expected)?;
    let number = |s: &str| s.trim().parse::<f32>().map_err(|_| expected());
    Ok(Bounds::new(number(min)?, number(max)?))
}

/// A whole run's configuration, as written to the run directory's `config.toml`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RunConfig {
    pub run: RunSection,
    pub env: EnvSection,
    pub balancer: BalancerOverrides,
    pub steer: SteerSection,
    pub train: TrainConfig,
}

/// Samples a run of a clip without a budget of its own trains for when no budget is given: run's
/// budget before it was measured again (the jump, kick, punch and dance_b were measured at it),
/// at most 17 minutes on two cores at the default configuration's 6,000 samples per second
/// (the rate early in training, when episodes are shortest).
pub const DEFAULT_SAMPLES: u64 = 6_000_000;

/// Samples a run of run trains for when no budget is given. At 6M it stood on every seed but
/// missed the 0.15 rad pose target on all six of two builds on one machine (0.154–0.186); at
/// 9M it met every target on seeds 1 and 2 and missed the pose on seed 0 by 0.009 rad; 12M did
/// no better (0.152, 0.159 and 0.157 on seeds 0–2; docs/learning.md, "Default budgets"); about
/// 25 minutes on two cores.
pub const RUN_SAMPLES: u64 = 9_000_000;

/// Samples a walk run trains for when no budget is given: the fewest at which walk met its
/// targets on seeds 0 and 1 with the discriminator and the PPO update on host buffers (at 1.6M
/// seed 0 strayed 1.17 m per 10 m and seed 1 fell once; an earlier build met them at 1.6M and
/// missed the falls at 1M), about 5½ minutes on two cores (docs/learning.md, "Default
/// budgets").
pub const WALK_SAMPLES: u64 = 2_000_000;

/// Samples a jog run trains for when no budget is given: the fewest at which jog met its
/// targets on seeds 0 and 1 with the discriminator and the PPO update on host buffers (at 2M
/// seed 1 fell from 4 of 20 random phases; an earlier build met them at 2M on seeds 0–2 and
/// fell on seed 1 at 1.5M), about 8 minutes on two cores (docs/learning.md, "Default budgets").
pub const JOG_SAMPLES: u64 = 3_000_000;

/// Samples a run of an acrobatic clip (one that turns its root over or round) trains for when
/// no budget is given: the cartwheel met every target on seeds 0 and 1 at 18M and fell from
/// most starts at 6M, the spin kick met them only at 24M (docs/learning.md, "What a larger
/// budget does"); about an hour on two cores.
pub const ACROBATICS_SAMPLES: u64 = 24_000_000;

/// A clip whose root leans further than this from upright somewhere (radians; 120°) turns
/// over, and gets [`ACROBATICS_SAMPLES`]. DeepMimic's clips fall into two groups: those
/// that stay on their feet or hands and knees lean at most 99° (a kick's or a spin's 94–95°,
/// a crawl's 93°), the cartwheel, roll, backflip and face-up get-up 149–171°.
pub const TURNING_OVER_TILT: f64 = 120.0 * std::f64::consts::PI / 180.0;

/// A clip whose root turns further than this from its first frame's orientation (radians;
/// 270°, `Clip::largest_root_turn`) turns round, and gets [`ACROBATICS_SAMPLES`] too.
/// DeepMimic's clips fall into two groups: locomotion turns 8–18°, a crawl, dance, get-up,
/// jump, kick or punch 24–153°; the spin kick, spin, dance_a, cartwheel, roll and backflip a
/// full circle or more (360–714°).
pub const TURNING_ROUND_TURN: f64 = 270.0 * std::f64::consts::PI / 180.0;

/// How far a motion's root leans and turns (radians; the largest over a dataset's clips), the
/// clip properties its default budget is chosen by.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RootExcursion {
    /// `Clip::largest_root_tilt`: from upright.
    pub tilt: f64,
    /// `Clip::largest_root_turn`: from the first frame's orientation.
    pub turn: f64,
}

impl RootExcursion {
    /// The largest over `clips`.
    pub fn of<'a>(clips: impl IntoIterator<Item = &'a sim::Clip>) -> Self {
        clips
            .into_iter()
            .fold(RootExcursion::default(), |most, clip| RootExcursion {
                tilt: most.tilt.max(clip.largest_root_tilt()),
                turn: most.turn.max(clip.largest_root_turn()),
            })
    }

    /// Whether the root turns over (leans past [`TURNING_OVER_TILT`]) or round (turns past
    /// [`TURNING_ROUND_TURN`]).
    pub fn is_acrobatic(self) -> bool {
        self.tilt > TURNING_OVER_TILT || self.turn > TURNING_ROUND_TURN
    }

    /// What makes the motion acrobatic, in words, or `None` if it is not: `turns its root over
    /// (171° from upright)`, `turns its root round (360°)`.
    pub fn acrobatics(self) -> Option<String> {
        if self.tilt > TURNING_OVER_TILT {
            Some(format!(
                "turns its root over ({:.0}° from upright)",
                self.tilt.to_degrees()
            ))
        } else if self.turn > TURNING_ROUND_TURN {
            Some(format!(
                "turns its root round ({:.0}°)",
                self.turn.to_degrees()
            ))
        } else {
            None
        }
    }
}

/// The budget `stride train` gives a run of `motion` (a name or a clip path) when neither its
/// configuration file nor a flag sets one: walk and jog learn in under a quarter of run's
/// samples, and an acrobatic clip (one of a dataset's clips leaning past [`TURNING_OVER_TILT`]
/// or turning past [`TURNING_ROUND_TURN`]) needs [`ACROBATICS_SAMPLES`].
pub fn default_budget(motion: &str, root: RootExcursion) -> amp::Budget {
    let samples = match motion {
        "walk" => WALK_SAMPLES,
        "jog" => JOG_SAMPLES,
        "run" => RUN_SAMPLES,
        _ if root.is_acrobatic() => ACROBATICS_SAMPLES,
        _ => DEFAULT_SAMPLES,
    };
    amp::Budget::Samples(samples)
}

impl Default for RunConfig {
    /// What learns best on a 2-core CPU (see `configs/default.toml`, which lists the same
    /// values with their documentation).
    fn default() -> Self {
        RunConfig {
            run: RunSection::default(),
            env: EnvSection::default(),
            balancer: BalancerOverrides::default(),
            steer: SteerSection::default(),
            train: TrainConfig {
                budget: amp::Budget::Samples(DEFAULT_SAMPLES),
                steps_per_env: 32,
                actor_hidden: vec![256, 256],
                critic_hidden: vec![256, 256],
                disc_hidden: vec![256, 256],
                minibatch_size: 1024,
                epochs: 2,
                disc_lr: 1e-5,
                disc_minibatch_size: 256,
                disc_updates_per_iteration: 2,
                replay_capacity: 100_000,
                ..TrainConfig::default()
            },
        }
    }
}

/// `text`, said of `source` (a file's path); alone where `source` is empty, as for a `--set`
/// whose caller names the key and value itself.
fn of_source(source: &str, text: impl std::fmt::Display) -> String {
    if source.is_empty() {
        text.to_string()
    } else {
        format!("{source}: {text}")
    }
}

impl RunConfig {
    /// The defaults with `path`'s values on top.
    ///
    /// # Errors
    ///
    /// An unreadable file, bad TOML, an unknown key or a wrong type (naming the key and the
    /// file), or keys that belong elsewhere.
    pub fn from_file(path: &Path) -> anyhow::Result<RunConfig> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| bad_input(format!("cannot read config {}: {e}", path.display())))?;
        RunConfig::from_toml(&text, &path.display().to_string())
    }

    /// Whether the configuration file sets `key` in `[section]` (read after
    /// [`RunConfig::from_file`] has accepted it), e.g. `("run", "scheme")`.
    pub fn file_sets(path: &Path, section: &str, key: &str) -> anyhow::Result<bool> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| bad_input(format!("cannot read config {}: {e}", path.display())))?;
        let table: toml::Table =
            toml::from_str(&text).map_err(|e| bad_input(format!("{}: {e}", path.display())))?;
        Ok(table
            .get(section)
            .and_then(toml::Value::as_table)
            .is_some_and(|values| values.contains_key(key)))
    }

    /// A run directory's `config.toml`. Every key of the run's own version is in it; a key
    /// added since takes the value that reproduces what that version did, not today's
    /// default: runs written before `env.action_offset` existed trained on absolute targets,
    /// runs written before `env.torque_limit` existed with the proportional limit, and runs
    /// that do not state `env.max_root_distance` (older versions left it out when unset)
    /// never ended an episode for straying, and runs before `env.fall_contact` ended one
    /// whenever a body other than the feet touched the ground; steered runs before `steer.style_turning` showed
    /// the discriminator the clip's own straight samples, and before `steer.bank` turned upright.
    pub fn from_run_file(path: &Path) -> anyhow::Result<RunConfig> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| bad_input(format!("cannot read config {}: {e}", path.display())))?;
        RunConfig::from_run_toml(&text, &path.display().to_string())
    }

    /// A run's whole configuration as its version wrote it (a run directory's `config.toml`,
    /// an exported policy's contract), the keys added since taking the values that reproduce
    /// that version ([`RunConfig::from_run_file`]); `source` names it in errors.
    pub fn from_run_toml(text: &str, source: &str) -> anyhow::Result<RunConfig> {
        let mut table: toml::Table =
            toml::from_str(text).map_err(|e| bad_input(of_source(source, e)))?;
        if let Some(toml::Value::Table(env)) = table.get_mut("env") {
            env.entry("action_offset")
                .or_insert_with(|| toml::Value::String("none".into()));
            env.entry("torque_limit")
                .or_insert_with(|| toml::Value::String("proportional".into()));
            env.entry("max_root_distance")
                .or_insert(toml::Value::Float(f64::INFINITY));
            env.entry("fall_contact")
                .or_insert_with(|| toml::Value::String("non-foot".into()));
        }
        if let Some(toml::Value::Table(steer)) = table.get_mut("steer") {
            steer
                .entry("style_turning")
                .or_insert(toml::Value::Boolean(false));
            steer.entry("bank").or_insert(toml::Value::Boolean(false));
        }
        RunConfig::from_toml(&toml::to_string(&table)?, source)
    }

    /// The defaults with the TOML `text` on top; `source` names it in errors (empty: a caller
    /// that names the text itself).
    pub fn from_toml(text: &str, source: &str) -> anyhow::Result<RunConfig> {
        // Parsed alone first: toml's errors then point at the line and key in the file.
        toml::from_str::<RunConfig>(text).map_err(|e| bad_input(of_source(source, e)))?;
        let table: toml::Table =
            toml::from_str(text).map_err(|e| bad_input(of_source(source, e)))?;
        if let Some(train) = table.get("train").and_then(|t| t.as_table()) {
            for key in ["motion", "scheme"] {
                if train.contains_key(key) {
                    return Err(bad_input(of_source(
                        source,
                        format!("set `{key}` in [run], not in [train]"),
                    )));
                }
            }
        }
        // Then laid over the defaults, section by section: a key replaces the default's whole
        // value (so `budget = { samples = … }` replaces `{ iterations = … }`).
        let mut merged = RunConfig::default().to_table();
        for (section, values) in table {
            match (merged.get_mut(&section), values) {
                (Some(toml::Value::Table(base)), toml::Value::Table(values)) => base.extend(values),
                (_, values) => {
                    merged.insert(section, values);
                }
            }
        }
        let config: RunConfig = merged
            .try_into()
            .map_err(|e| bad_input(of_source(source, e)))?;
        config.validate(source)?;
        Ok(config)
    }

    /// Checks the ranges the types cannot: the error names the key and `source`.
    pub fn validate(&self, source: &str) -> anyhow::Result<()> {
        let fail = |key: &str, message: String| {
            Err(bad_input(of_source(source, format!("{key}: {message}"))))
        };
        if self.run.num_envs == 0 {
            return fail("run.num_envs", "is 0, expected at least 1".into());
        }
        if self.run.log_every == 0 {
            return fail("run.log_every", "is 0, expected at least 1".into());
        }
        if self.run.checkpoint_every == 0 {
            return fail("run.checkpoint_every", "is 0, expected at least 1".into());
        }
        if self.run.motion.is_empty() {
            return fail(
                "run.motion",
                "is empty, expected a motion name or a clip path".into(),
            );
        }
        if let Some((key, message)) = self.steer.invalid() {
            return fail(key, message);
        }
        if let Err(e) = self.env_config(false).validate() {
            return fail("env", e.to_string());
        }
        let mut train = self.train.clone();
        train.balancer = None;
        train.scheme = self.run.scheme;
        train.motion = "walk".into();
        if let Err(e) = train.validate() {
            return fail(&format!("train.{}", e.field()), e.to_string());
        }
        Ok(())
    }

    /// The simulator's configuration for training or evaluation ([`EnvSection::env_config`]),
    /// steered by `[steer]` when it is enabled (an evaluation sets the commands itself).
    pub fn env_config(&self, evaluation: bool) -> sim::EnvConfig {
        sim::EnvConfig {
            steer: self.steer.steer_config(evaluation),
            ..self.env.env_config(evaluation)
        }
    }

    /// The configuration as a TOML table, without the trainer's `motion` and `scheme` (which
    /// `[run]` sets).
    pub fn to_table(&self) -> toml::Table {
        let mut table = toml::Table::try_from(self).expect("a run configuration serialises");
        if let Some(train) = table.get_mut("train").and_then(|t| t.as_table_mut()) {
            train.remove("motion");
            train.remove("scheme");
        }
        table
    }

    /// The configuration as `config.toml` text, which [`RunConfig::from_toml`] reads back.
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(&self.to_table()).expect("a TOML table serialises")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_budget_follows_the_motion_and_how_far_its_root_leans_and_turns() {
        let samples = |motion: &str, tilt: f64, turn: f64| {
            let root = RootExcursion {
                tilt: tilt.to_radians(),
                turn: turn.to_radians(),
            };
            match default_budget(motion, root) {
                amp::Budget::Samples(n) => n,
                other => panic!("{other:?}"),
            }
        };
        assert_eq!(samples("walk", 7.0, 8.0), 2_000_000);
        assert_eq!(samples("jog", 23.0, 16.0), 3_000_000);
        assert_eq!(samples("run", 32.0, 18.0), 9_000_000);
        // A kick leans its pelvis past a right angle, turns it through 153°, and stays on its feet.
        assert_eq!(samples("kick", 94.0, 153.0), 6_000_000);
        // A cartwheel turns over, and so does a user's clip that does, whatever its name.
        assert_eq!(samples("cartwheel", 149.0, 369.0), 24_000_000);
        assert_eq!(samples("my_flip", 171.0, 200.0), 24_000_000);
        // A spin kick stays upright but spins round.
        assert_eq!(samples("spinkick", 42.0, 360.0), 24_000_000);
        assert_eq!(samples("my_pirouette", 10.0, 300.0), 24_000_000);
        let words = |tilt: f64, turn: f64| {
            RootExcursion {
                tilt: tilt.to_radians(),
                turn: turn.to_radians(),
            }
            .acrobatics()
        };
        assert_eq!(
            words(171.0, 360.0).as_deref(),
            Some("turns its root over (171° from upright)")
        );
        assert_eq!(
            words(42.0, 360.0).as_deref(),
            Some("turns its root round (360°)")
        );
        assert_eq!(words(94.0, 153.0), None);
    }

    #[test]
    fn fuzz_config_toml_never_panics_and_names_the_file() {
        let default_text = RunConfig::default().to_toml();
        let seeds: [&[u8]; 6] = [
            include_bytes!("../configs/default.toml"),
            include_bytes!("../configs/paper.toml"),
            include_bytes!("../configs/quick.toml"),
            include_bytes!("../configs/steer.toml"),
            include_bytes!("../configs/steer-walk.toml"),
            default_text.as_bytes(),
        ];
        crate::fuzz::survive("config", 2, &seeds, &[], |bytes| {
            let text = String::from_utf8_lossy(bytes);
            match RunConfig::from_toml(&text, "fuzz.toml") {
                Ok(config) => {
                    // What loads goes on as a run would take it: written back, read again,
                    // and its balancer resolved (which may refuse, naming the key).
                    let again = RunConfig::from_toml(&config.to_toml(), "again.toml");
                    assert!(again.is_ok(), "{again:?}");
                    if let Err(e) = config
                        .balancer
                        .resolve(config.run.scheme, Some("walk"), false)
                    {
                        assert!(e.to_string().contains("balancer."), "{e}");
                    }
                }
                Err(e) => assert!(e.to_string().starts_with("fuzz.toml"), "{e}"),
            }
        });
    }

    #[test]
    fn the_documented_defaults_are_the_built_in_ones() {
        let text = include_str!("../configs/default.toml");
        assert_eq!(
            RunConfig::from_toml(text, "default.toml").unwrap(),
            RunConfig::default()
        );
        // And the file states every key of every section.
        let table: toml::Table = toml::from_str(text).unwrap();
        let defaults = RunConfig::default().to_table();
        for (section, values) in defaults {
            let documented = table[&section].as_table().unwrap();
            for key in values.as_table().unwrap().keys() {
                assert!(
                    documented.contains_key(key),
                    "configs/default.toml lacks {section}.{key}"
                );
            }
        }
    }

    #[test]
    fn a_run_written_before_action_offsets_keeps_absolute_targets() {
        let dir = std::env::temp_dir().join(format!("stride-config-legacy-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("config.toml");
        let mut legacy = RunConfig::default().to_table();
        let env = legacy["env"].as_table_mut().unwrap();
        env.remove("action_offset");
        env.remove("torque_limit");
        env.remove("max_root_distance");
        env.remove("fall_contact");
        std::fs::write(&path, toml::to_string(&legacy).unwrap()).unwrap();
        let old = RunConfig::from_run_file(&path).unwrap().env;
        assert_eq!(old.action_offset, sim::ActionOffset::None);
        assert_eq!(old.fall_contact, sim::FallContact::NonFoot);
        // An exported policy's contract carries the same text and is read the same way.
        let text = toml::to_string(&legacy).unwrap();
        let contract = RunConfig::from_run_toml(&text, "policy.json's config_toml").unwrap();
        assert_eq!(contract.env, old);
        assert_eq!(old.torque_limit, sim::TorqueLimit::Proportional);
        assert_eq!(old.env_config(false).max_root_distance, None);
        // A run that states its offset and limits keeps them.
        std::fs::write(&path, RunConfig::default().to_toml()).unwrap();
        let new = RunConfig::from_run_file(&path).unwrap().env;
        assert_eq!(new.action_offset, sim::ActionOffset::Reference);
        assert_eq!(new.torque_limit, sim::TorqueLimit::Total);
        assert_eq!(new.env_config(false).fall_contact, sim::FallContact::Clip);
        assert_eq!(new.env_config(false).max_root_distance, Some(1.0));
        // Evaluation never cuts an episode short for straying.
        assert_eq!(new.env_config(true).max_root_distance, None);
        // A steered run from before style turning showed the discriminator straight samples.
        let mut steered = RunConfig::default();
        steered.steer.enabled = true;
        let mut legacy = steered.to_table();
        legacy["steer"]
            .as_table_mut()
            .unwrap()
            .remove("style_turning");
        std::fs::write(&path, toml::to_string(&legacy).unwrap()).unwrap();
        assert!(!RunConfig::from_run_file(&path).unwrap().steer.style_turning);
        std::fs::write(&path, steered.to_toml()).unwrap();
        assert!(RunConfig::from_run_file(&path).unwrap().steer.style_turning);
        // And one from before banking turned upright; today's lean into their turns.
        let mut legacy = steered.to_table();
        legacy["steer"].as_table_mut().unwrap().remove("bank");
        std::fs::write(&path, toml::to_string(&legacy).unwrap()).unwrap();
        assert!(!RunConfig::from_run_file(&path).unwrap().steer.bank);
        assert!(RunConfig::default().steer.bank);
        std::fs::write(&path, steered.to_toml()).unwrap();
        assert!(RunConfig::from_run_file(&path).unwrap().steer.bank);
        let _ = std::fs::remove_dir_all(dir);
    }

    #[test]
    fn the_shipped_presets_load() {
        for (name, text) in [
            ("paper.toml", include_str!("../configs/paper.toml")),
            ("quick.toml", include_str!("../configs/quick.toml")),
            ("steer.toml", include_str!("../configs/steer.toml")),
            (
                "steer-walk.toml",
                include_str!("../configs/steer-walk.toml"),
            ),
        ] {
            RunConfig::from_toml(text, name).unwrap();
        }
        let steer =
            RunConfig::from_toml(include_str!("../configs/steer.toml"), "steer.toml").unwrap();
        assert!(steer.steer.enabled);
        assert_eq!(steer.env.max_root_distance, 2.0);
        assert_eq!(steer.steer.heading_reward_weight, 0.4);
        assert_eq!(steer.steer.heading_reward, sim::HeadingReward::Velocity);
        assert_eq!(steer.run.evaluate_every, 200);
        // The walk's recipe: steer.toml's, the task weight fixed at 0.85, the heading term
        // priced harder, a 1 m stray limit.
        let walk = RunConfig::from_toml(
            include_str!("../configs/steer-walk.toml"),
            "steer-walk.toml",
        )
        .unwrap();
        assert_eq!(walk.run.scheme, Scheme::Bounded);
        assert_eq!(
            walk.balancer.bounds,
            Some(Bounds {
                min: 0.85,
                max: 0.85
            })
        );
        assert!(walk.steer.enabled);
        assert_eq!(walk.steer.heading_reward_weight, 0.5);
        assert_eq!(walk.steer.heading_reward_scale, 2.0);
        assert_eq!(walk.steer.heading_reward, sim::HeadingReward::Velocity);
        assert_eq!(walk.env.max_root_distance, 1.0);
        assert_eq!(walk.run.evaluate_every, 200);
        let paper =
            RunConfig::from_toml(include_str!("../configs/paper.toml"), "paper.toml").unwrap();
        assert_eq!(paper.train.actor_hidden, vec![1024, 1024]);
        assert_eq!(paper.train.minibatch_size, 32);
        assert_eq!(paper.train.replay_capacity, 100_000);
    }

    #[test]
    fn a_file_changes_only_what_it_lists() {
        let config = RunConfig::from_toml(
            "[train]\nepochs = 3\nbudget = { samples = 5000 }\n",
            "x.toml",
        )
        .unwrap();
        assert_eq!(config.train.epochs, 3);
        assert_eq!(config.train.budget, amp::Budget::Samples(5000));
        assert_eq!(
            config.train.actor_hidden,
            RunConfig::default().train.actor_hidden
        );
        assert_eq!(config.run, RunSection::default());
        assert_eq!(config.env.root_sync, sim::RootSync::None);
        // Training and evaluation both move the reference each cycle when the file says so.
        let synced = RunConfig::from_toml("[env]\nroot_sync = \"cycle\"\n", "x.toml").unwrap();
        for evaluation in [false, true] {
            assert_eq!(
                synced.env.env_config(evaluation).root_sync,
                sim::RootSync::Cycle
            );
        }
        // Fall-weighted starts are for training; evaluation's random phases stay uniform.
        let weighted =
            RunConfig::from_toml("[env]\nstart_sampling = \"fall-weighted\"\n", "x.toml").unwrap();
        assert_eq!(
            weighted.env.env_config(false).start_sampling,
            sim::StartSampling::FallWeighted
        );
        assert_eq!(
            weighted.env.env_config(true).start_sampling,
            sim::StartSampling::Uniform
        );
    }

    #[test]
    fn bad_keys_types_and_values_name_the_key_and_file() {
        for (text, expected) in [
            ("[train]\nepoch = 3\n", "unknown field `epoch`"),
            ("[run]\nseed = \"one\"\n", "seed"),
            ("[trian]\n", "unknown field `trian`"),
            ("[train]\nactor_lr = -1.0\n", "train.actor_lr"),
            ("[run]\nnum_envs = 0\n", "run.num_envs"),
            ("[balancer]\nbeta = 2.0\n", ""),
            ("[train]\nscheme = \"basic\"\n", "set `scheme` in [run]"),
            ("[env]\nepisode_seconds = -1.0\n", "episode_seconds"),
            ("[env.reward]\npose_scale = -1.0\n", "pose_scale"),
            ("[env]\nmax_root_distance = -1.0\n", "max_root_distance"),
            ("[env]\nmax_root_distance = nan\n", "max_root_distance"),
            ("[env]\nmax_root_distance = -inf\n", "max_root_distance"),
            (
                "[steer]\nheading_reward_weight = 1.5\n",
                "steer.heading_reward_weight",
            ),
            ("[steer]\nturn_rate = 0.0\n", "steer.turn_rate"),
            (
                "[steer]\nheading_reward_scale = 0.0\n",
                "steer.heading_reward_scale",
            ),
            ("[steer]\nheading_reward = \"lateral\"\n", "`lateral`"),
            ("[env]\nheading = \"sideways\"\n", "`sideways`"),
            ("[env]\nroot_sync = \"each\"\n", "`each`"),
            ("[env]\nstart_sampling = \"weighted\"\n", "`weighted`"),
            (
                "[env]\nroot_sync = \"cycle\"\n[steer]\nenabled = true\n",
                "root_sync",
            ),
            ("[env.reward]\npose_scal = 1.0\n", "pose_scal"),
            ("not toml at all", "x.toml"),
        ] {
            match RunConfig::from_toml(text, "x.toml") {
                Err(e) => {
                    let message = e.to_string();
                    assert!(
                        message.contains("x.toml") && message.contains(expected),
                        "{text:?}: {message}"
                    );
                }
                // [balancer] values are checked when resolved against the scheme.
                Ok(config) => {
                    assert!(text.starts_with("[balancer]"), "{text:?} was accepted");
                    let err = config
                        .balancer
                        .resolve(Scheme::Full, Some("walk"), false)
                        .unwrap_err();
                    assert!(err.to_string().starts_with("balancer.beta:"), "{err}");
                }
            }
        }
    }

    #[test]
    fn config_toml_round_trips() {
        let mut config = RunConfig::default();
        config.run.motion = "run".into();
        config.balancer.beta = Some(0.8);
        config.train.budget = amp::Budget::Samples(12345);
        let back = RunConfig::from_toml(&config.to_toml(), "config.toml").unwrap();
        assert_eq!(back, config);
        // `inf` (never end an episode for straying) is written and read back as such.
        config.env.max_root_distance = f64::INFINITY;
        let text = config.to_toml();
        assert!(text.contains("max_root_distance = inf"), "{text}");
        let back = RunConfig::from_toml(&text, "config.toml").unwrap();
        assert_eq!(back.env.env_config(false).max_root_distance, None);
    }

    #[test]
    fn later_overrides_win() {
        let file = BalancerOverrides {
            beta: Some(0.8),
            temperature: Some(3.0),
            ..Default::default()
        };
        let flags = BalancerOverrides {
            beta: Some(0.7),
            ..Default::default()
        };
        let merged = file.then(flags);
        assert_eq!((merged.beta, merged.temperature), (Some(0.7), Some(3.0)));
    }
}
