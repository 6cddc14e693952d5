//! The imitation environment: one humanoid, one clip, DeepMimic's reward and termination.
//!
//! # Timing and actions
//!
//! The physics runs at the model's step (1/120 s). An action holds for
//! [`EnvConfig::substeps`] physics steps (4, so the policy acts at 30 Hz). An action is
//! [`ACTION_DIM`] = 28 numbers in radians, one per position actuator in actuator order
//! (actuator `i` drives `qpos[7 + i]`, see the crate docs), not normalised. By
//! [`EnvConfig::action_offset`] they are the **PD targets** themselves
//! ([`ActionOffset::None`], DeepMimic's and AMP's form, this crate's default) or **corrections**
//! added to the clip's hinge angles at the end of the step ([`ActionOffset::Reference`]). Each
//! target of a hinge MuJoCo holds within its range
//! ([`ActuatorInfo::target_range`], see
//! [`JointLimits`](crate::JointLimits)) is clamped into it before it is written to `ctrl` (a
//! target past a limit would only push into the limit); a free hinge's is not. Each physics
//! step the target is then held where the joint's PD torque stays within the model's
//! `forcerange` ([`EnvConfig::torque_limit`]: the whole torque by default, as DeepMimic limits
//! it).
//!
//! # Episodes
//!
//! [`ResetMode::ReferenceStateInit`] (training) starts at a random time of the clip
//! (uniformly, or by [`StartSampling::FallWeighted`] toward where starts fall),
//! [`ResetMode::ClipStart`] (evaluation) at time 0. The state is the clip's pose and velocity
//! at that time (velocities by central differences within one cycle, see
//! [`write_clip_qvel`]); if a geom would start below the floor (the run clip's feet sink up to
//! 7 cm), the whole character is lifted until its lowest point is on the floor.
//!
//! The motion time starts at the reset time and advances with the simulation; the reference
//! for the reward is the clip at the motion time (a looping clip repeats, its root carried on
//! by [`Clip::cycle_offset`] per cycle; with [`RootSync::Cycle`] each new cycle starts at the
//! character's root instead).
//!
//! An episode ends with [`Done::Failure`] when a body touches the floor whose contact is a fall
//! ([`FallContact`]: by default every body but the feet, except those the clip itself puts on
//! the floor; checked after every physics step), when the state becomes non-finite, when MuJoCo
//! reports a bad state, or (with [`EnvConfig::max_root_distance`]) when the root is farther
//! than that from the reference root, horizontally; it ends with [`Done::TimeLimit`] after [`EnvConfig::episode_seconds`]
//! (default 10 s, half of DeepMimic's 20 s: ten seconds hold eight walk cycles, and shorter
//! episodes give more random starts per sample on two cores), and at the end of a clip that
//! does not loop. A failure on the last step is reported as a failure. Trainers bootstrap the
//! value at a time limit and not at a failure.
//!
//! # Observations
//!
//! See [`OBS_DIM`] (the policy's), [`AMP_FRAME_DIM`] and [`AMP_OBS_DIM`] (the
//! discriminator's) for sizes and layouts. The heading frame is the root's yaw-only frame: the
//! rotation about world z that takes the world x axis to the root's forward axis projected on
//! the floor. Reference AMP observations come from [`ReferenceSampler`] through the same
//! functions the environment uses.

mod clip_stats;
mod fall;
mod features;
mod layout;
mod reference;
mod reward;
mod root_sync;
pub mod start_sampling;
mod steer;
mod vec;

use std::sync::Arc;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::clip::{Clip, LoopMode};
use crate::humanoid::{ActuatorInfo, BodyId, Humanoid};
use crate::math::{self, Quat};
use crate::motion_set::MotionSet;

pub use clip_stats::ClipStats;
pub use fall::{CLIP_CONTACT_MARGIN, FallBodies, FallContact, clip_floor_clearance, fall_bodies};
pub use features::{
    CLIP_VELOCITY_WINDOW, ClipScratch, Data, HeadingAxis, clip_phase, clip_state,
    largest_heading_step, write_clip_qvel, write_clip_state, write_local_body_positions,
};
pub use layout::{ObservationEntry, observation_layout};
pub use reference::{ReferenceSampler, reference_amp_obs};
pub use reward::{ComTerm, JointWeighting, RewardConfig, RewardTerms};
pub use root_sync::RootSync;
pub use start_sampling::StartSampling;
pub use steer::{
    BANK_LEAN_RATE, Commands, HeadingReward, STEER_OBS_DIM, SteerConfig, Steering, bank_angle,
    clip_direction,
};
pub use vec::{VecEnv, VecEnvConfig, VecEnvPart};

use features::Snapshot;
use root_sync::CycleSync;
use start_sampling::StartSampler;

/// The random number generator of an environment (and of reference sampling).
pub type EnvRng = ChaCha8Rng;

/// The generator of environment `index` of a run with `seed`: ChaCha8 seeded from `seed`, on
/// stream `index`. Each environment owns its stream, so a vector run does not depend on how
/// environments are spread over threads.
pub fn env_rng(seed: u64, index: u64) -> EnvRng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(index);
    rng
}

/// Number of actions: one PD target (radians) per actuator.
pub const ACTION_DIM: usize = 28;

/// Bodies of the character (all but MuJoCo's world body), in model order: root, chest, neck,
/// right shoulder, right elbow, right wrist, left shoulder, left elbow, left wrist, right hip,
/// right knee, right ankle, left hip, left knee, left ankle.
pub const NUM_BODIES: usize = 15;

/// Size of the policy observation, 229, all in the root's heading frame:
///
/// | offset | size | what |
/// |---|---|---|
/// | 0 | 1 | root height above the floor (m) |
/// | 1 | 42 | positions of the 14 bodies after the root, relative to the root (m) |
/// | 43 | 90 | rotations of all 15 bodies: tangent (R·x̂, 3) then normal (R·ẑ, 3) each |
/// | 133 | 45 | linear velocities of the 15 body origins (world velocity, m/s) |
/// | 178 | 45 | angular velocities of the 15 bodies (world velocity, rad/s) |
/// | 223 | 2 | the reference root's horizontal offset from the root (m) |
/// | 225 | 2 | the reference root's heading: cos and sin of its yaw relative to the root's |
/// | 227 | 2 | clip phase φ as sin(2πφ), cos(2πφ) |
///
/// Body order is [`NUM_BODIES`]'s. Velocities are world velocities rotated into the heading
/// frame (not relative to the root's velocity), as DeepMimic's state has them. With
/// [`EnvConfig::observe_clip`] one number a clip of the set follows at 229 (1 for the
/// episode's clip). A steered environment ([`EnvConfig::steer`]) appends [`STEER_OBS_DIM`]
/// numbers after those: the commanded direction of travel in the heading frame, cos then sin
/// ([`Env::obs_dim`]).
pub const OBS_DIM: usize = 1 + 3 * (NUM_BODIES - 1) + 6 * NUM_BODIES + 3 * NUM_BODIES * 2 + 4 + 2;

/// Size of one AMP frame, 105 (DESIGN §5), heading frame throughout:
///
/// | offset | size | what |
/// |---|---|---|
/// | 0 | 1 | root height (m) |
/// | 1 | 6 | root rotation, tangent then normal |
/// | 7 | 3 | root linear velocity (m/s) |
/// | 10 | 3 | root angular velocity (rad/s) |
/// | 13 | 52 | joint local rotations in [`crate::Joint::ALL`] order: 6 (tangent, normal) per spherical joint, the angle per revolute joint |
/// | 65 | 28 | hinge velocities (`qvel[6..34]`, actuator order, rad/s) |
/// | 93 | 12 | right ankle, left ankle, right wrist, left wrist relative to the root (m) |
pub const AMP_FRAME_DIM: usize = 1 + 6 + 3 + 3 + (8 * 6 + 4) + 28 + 4 * 3;

/// Size of one discriminator sample: the previous policy step's AMP frame, then this step's.
pub const AMP_OBS_DIM: usize = 2 * AMP_FRAME_DIM;

/// What an environment cannot do.
#[derive(Debug, thiserror::Error)]
pub enum EnvError {
    /// The action has the wrong number of entries.
    #[error("action has {got} numbers, expected {expected}")]
    ActionLength {
        /// Numbers expected.
        expected: usize,
        /// Numbers given.
        got: usize,
    },
    /// An action entry is NaN or infinite.
    #[error("action[{index}] is {value}, expected a finite PD target in radians")]
    NonFiniteAction {
        /// Position in the action (or in the flat batch of actions).
        index: usize,
        /// The value.
        value: f32,
    },
    /// A state given to [`Env::set_state`] has the wrong length or a non-finite entry.
    #[error("{what}: {message}")]
    State {
        /// `qpos` or `qvel`.
        what: &'static str,
        /// What is wrong.
        message: String,
    },
    /// A configuration field is out of range.
    #[error("environment config: `{field}` {message}")]
    Config {
        /// The field's name.
        field: &'static str,
        /// What is expected.
        message: String,
    },
    /// The model is not laid out as this environment expects.
    #[error("the model does not fit the environment: {0}")]
    Layout(String),
    /// The thread pool of a vector environment could not be built.
    #[error("cannot start the environment threads: {0}")]
    ThreadPool(String),
}

/// How an episode starts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ResetMode {
    /// Reference state initialisation: the clip's state at a uniformly random time (training).
    ReferenceStateInit,
    /// The clip's state at time 0 (evaluation).
    ClipStart,
}

/// Whether a step ended the episode, and how.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Done {
    /// The episode goes on.
    #[default]
    No,
    /// Early termination: a non-foot body touched the floor, or the state went bad. The value
    /// of the final state is zero.
    Failure,
    /// Time-out (episode length, or the end of a clip that does not loop): the state is a
    /// normal one, and a trainer should bootstrap its value.
    TimeLimit,
}

/// Why an episode ended in [`Done::Failure`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Failure {
    /// This body touched the floor, which the fall rule ([`FallContact`]) forbids it.
    Contact(BodyId),
    /// The root strayed farther than [`EnvConfig::max_root_distance`] from the reference's.
    Strayed,
    /// The simulator warned of instability or the state stopped being finite.
    Unstable,
}

impl Failure {
    /// A short name: the body's (`right_knee`), `strayed` or `unstable`.
    pub fn describe(self, humanoid: &Humanoid) -> String {
        match self {
            Failure::Contact(body) => humanoid.body_name(body).unwrap_or("a body").to_owned(),
            Failure::Strayed => "strayed".to_owned(),
            Failure::Unstable => "unstable".to_owned(),
        }
    }
}

impl Done {
    /// Whether the episode ended.
    pub fn is_done(self) -> bool {
        self != Done::No
    }
}

/// Configuration of an [`Env`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EnvConfig {
    /// How [`Env::reset`] starts an episode.
    pub reset_mode: ResetMode,
    /// Episode length limit in seconds of simulated time (10).
    pub episode_seconds: f64,
    /// Physics steps per action (4: 30 Hz at the 1/120 s physics step).
    pub substeps: usize,
    /// End episodes when a body that [`EnvConfig::fall_contact`] names touches the floor
    /// (true). Off, only non-finite or unstable states fail.
    pub early_termination: bool,
    /// Which bodies' floor contact ends an episode (with `early_termination`): by default
    /// every body but the feet, except those the clip puts on the floor ([`FallContact`]).
    pub fall_contact: FallContact,
    /// End an episode as a failure when the root is farther than this (metres, horizontal)
    /// from the reference root; `None` never does.
    pub max_root_distance: Option<f64>,
    /// What an action's PD targets are relative to.
    pub action_offset: ActionOffset,
    /// Which part of the PD torque the actuators' torque limits bound.
    pub torque_limit: TorqueLimit,
    /// The imitation reward.
    pub reward: RewardConfig,
    /// Steering (see [`steer`](self::SteerConfig)): the reference's path turns to commanded
    /// headings and the observation carries the command. `None`: the clip's own path.
    pub steer: Option<SteerConfig>,
    /// Which axis of the root the heading frame of the observation and the AMP frames is
    /// read off ([`HeadingAxis`]; forward by default).
    pub heading_axis: HeadingAxis,
    /// Whether each new cycle of the clip moves the reference's root onto the character's
    /// ([`RootSync`]; not by default). Not with `steer`, whose path has its own `recenter`.
    pub root_sync: RootSync,
    /// How [`ResetMode::ReferenceStateInit`] draws an episode's start time in its clip
    /// ([`StartSampling`]; uniformly by default).
    pub start_sampling: StartSampling,
    /// Whether the policy observation names the episode's clip of the set: one number a clip
    /// of the set, 1 for the episode's and 0 for the others, after the imitation's
    /// [`OBS_DIM`] and before steering's ([`Env::clip_obs_range`]). Not by default: the
    /// policy tells the clips apart by the character's own state.
    pub observe_clip: bool,
}

/// Which part of a joint's PD torque `kp·(target − q) − kd·q̇` its torque limit bounds.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "lowercase"))]
pub enum TorqueLimit {
    /// The whole torque, as DeepMimic clips it: a fast joint's damping uses up the limit only
    /// as far as the target does not lead it. The target is held, each physics step, where
    /// the torque is at the limit.
    #[default]
    Total,
    /// The proportional part alone, as a MuJoCo `position` actuator's `forcerange` bounds it;
    /// the damping (joint damping) is unbounded on top. A joint then cannot move faster than
    /// `limit / kd` (2.5 rad/s for a shoulder), whatever its target.
    Proportional,
}

/// What the policy's action is added to before it becomes the PD targets.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "lowercase"))]
pub enum ActionOffset {
    /// The action is the PD targets (DeepMimic, AMP).
    #[default]
    None,
    /// The action is added to the reference pose's hinge angles at the end of the step: the
    /// policy learns corrections to the clip rather than the clip itself.
    Reference,
}

impl Default for EnvConfig {
    fn default() -> Self {
        EnvConfig {
            reset_mode: ResetMode::ReferenceStateInit,
            episode_seconds: 10.0,
            substeps: 4,
            early_termination: true,
            fall_contact: FallContact::Clip,
            max_root_distance: None,
            action_offset: ActionOffset::None,
            torque_limit: TorqueLimit::Total,
            reward: RewardConfig::default(),
            steer: None,
            heading_axis: HeadingAxis::Forward,
            root_sync: RootSync::None,
            start_sampling: StartSampling::Uniform,
            observe_clip: false,
        }
    }
}

impl EnvConfig {
    /// Seconds of simulated time per policy step (action): `substeps` physics steps of
    /// `humanoid`'s (1/30 s by default).
    pub fn policy_dt(&self, humanoid: &Humanoid) -> f64 {
        self.substeps as f64 * humanoid.timestep()
    }

    /// The configuration for evaluation: episodes start at the clip's start.
    pub fn eval() -> Self {
        EnvConfig {
            reset_mode: ResetMode::ClipStart,
            ..EnvConfig::default()
        }
    }

    /// Checks every field; the error names the first bad one.
    pub fn validate(&self) -> Result<(), EnvError> {
        if !(self.episode_seconds.is_finite() && self.episode_seconds > 0.0) {
            return Err(EnvError::Config {
                field: "episode_seconds",
                message: format!("is {}, expected a positive number", self.episode_seconds),
            });
        }
        if self.substeps == 0 || self.substeps > 1000 {
            return Err(EnvError::Config {
                field: "substeps",
                message: format!("is {}, expected 1 to 1000", self.substeps),
            });
        }
        if let Some(d) = self.max_root_distance
            && !(d.is_finite() && d > 0.0)
        {
            return Err(EnvError::Config {
                field: "max_root_distance",
                message: format!("is {d}, expected a positive number of metres"),
            });
        }
        if let Some(field) = self.reward.invalid_field() {
            return Err(EnvError::Config {
                field,
                message: "must be a finite number ≥ 0".into(),
            });
        }
        if let Some(steer) = &self.steer {
            steer.validate()?;
            if self.root_sync != RootSync::None {
                return Err(EnvError::Config {
                    field: "root_sync",
                    message: "must be `none` when steered (steering's `recenter` moves the \
                              steered path onto the character instead)"
                        .into(),
                });
            }
        }
        Ok(())
    }
}

/// What one [`Env::step`] produced besides the observations (read those with
/// [`Env::observation`] and [`Env::amp_observation`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StepOutcome {
    /// The task (imitation) reward, [`RewardTerms::total`].
    pub reward: f32,
    /// Whether and how the episode ended.
    pub done: Done,
    /// RMS over joints of the angle between simulated and reference joint rotations (rad).
    pub pose_error: f32,
    /// Steered: the angle (degrees, 0 to 180) between the root's horizontal velocity and the
    /// commanded direction of travel ([`Steering::heading_error_deg`]); 0 for an
    /// environment that is not steered.
    pub heading_error_deg: f32,
    /// The reward's terms.
    pub terms: RewardTerms,
}

/// Reported for a state that went non-finite: nothing can be measured, so the pose error is the
/// largest possible angle and the reward is zero.
const POSE_ERROR_OF_A_BROKEN_STATE: f64 = std::f64::consts::PI;

/// One humanoid imitating one clip in MuJoCo (of a [`MotionSet`]: each episode imitates the
/// clip it started from). See the module docs for the rules.
pub struct Env {
    humanoid: Arc<Humanoid>,
    motions: Arc<MotionSet>,
    /// The clip of this episode: its index in `motions`.
    clip_index: usize,
    /// When set, every episode starts from this clip (evaluation of one clip of a set).
    fixed_clip: Option<usize>,
    config: EnvConfig,
    rng: EnvRng,
    /// The simulated character.
    sim: Data,
    /// The reference character: kinematics only, set from the clip at the motion time.
    reference: Data,
    scratch: ClipScratch,
    joint_weights: [f64; 13],
    ctrl_range: Vec<[f64; 2]>,
    /// This step's PD targets, before the torque limit (one per actuator).
    targets: [f64; ACTION_DIM],
    /// Motion time at the last reset.
    start_time: f64,
    /// Physics steps since the last reset.
    physics_steps: u64,
    /// Policy steps since the last reset.
    policy_steps: u64,
    /// Policy steps after which the episode times out.
    max_policy_steps: u64,
    sim_snapshot: Snapshot,
    ref_snapshot: Snapshot,
    /// The policy observation: [`OBS_DIM`], then steering's part when steered.
    obs: Vec<f32>,
    amp_prev: [f32; AMP_FRAME_DIM],
    amp_frame: [f32; AMP_FRAME_DIM],
    /// The steered path and its command, when [`EnvConfig::steer`] is set.
    steering: Option<Steering>,
    /// The reference's shift onto the character, when [`EnvConfig::root_sync`] is
    /// [`RootSync::Cycle`].
    cycle_sync: Option<CycleSync>,
    /// The reference's root position before [`EnvConfig::root_sync`] moved it: the clip's.
    clip_root: math::Vec3,
    /// For each clip of `motions`, the bodies whose floor contact ends its episodes.
    fall_bodies: Vec<FallBodies>,
    /// Why the last episode that failed did ([`Env::last_failure`]); kept across resets.
    last_failure: Option<Failure>,
    /// Fall counts by start, when [`EnvConfig::start_sampling`] weights starts by them.
    start_sampler: Option<StartSampler>,
    /// The steps a [`VecEnv`] stepped, by clip of `motions`, since it last took them.
    clip_stats: Vec<ClipStats>,
}

impl std::fmt::Debug for Env {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Env")
            .field("clip", &self.motions.clip(self.clip_index).source())
            .field("config", &self.config)
            .field("motion_time", &self.motion_time())
            .field("policy_steps", &self.policy_steps)
            .finish_non_exhaustive()
    }
}

/// One environment's state as [`Env::write_snapshot`] wrote it, parsed and checked.
pub(crate) struct EnvSnapshot {
    qpos: Vec<f64>,
    qvel: Vec<f64>,
    act: Vec<f64>,
    ctrl: Vec<f64>,
    warmstart: Vec<f64>,
    time: f64,
    start_time: f64,
    physics_steps: u64,
    policy_steps: u64,
    amp_prev: [f32; AMP_FRAME_DIM],
    rng: EnvRng,
    clip_index: usize,
    steering: Option<Steering>,
    cycle_sync: Option<CycleSync>,
    start_sampler: Option<StartSampler>,
}

/// Checks that `humanoid` has the body and actuator layout the observation sizes assume.
fn check_layout(humanoid: &Humanoid) -> Result<(), EnvError> {
    let nbody = humanoid.model().nbody() as usize;
    if humanoid.nu() != ACTION_DIM {
        return Err(EnvError::Layout(format!(
            "{} actuators, expected {ACTION_DIM}",
            humanoid.nu()
        )));
    }
    if humanoid.root_body() != 1 || nbody != NUM_BODIES + 1 {
        return Err(EnvError::Layout(format!(
            "{nbody} bodies with the root at {}, expected the world, then the root and {} more",
            humanoid.root_body(),
            NUM_BODIES - 1
        )));
    }
    Ok(())
}

impl Env {
    /// A new environment of one clip, reset (by `config.reset_mode`) and ready to step. `rng`
    /// drives the random reset times; use [`env_rng`] for a seeded one.
    pub fn new(
        humanoid: Arc<Humanoid>,
        clip: Arc<Clip>,
        config: EnvConfig,
        rng: EnvRng,
    ) -> Result<Env, EnvError> {
        Env::with_motions(humanoid, MotionSet::of_clip(clip), config, rng)
    }

    /// A new environment of a set of clips: reference state initialisation draws a clip by
    /// weight, then a time in it; evaluation starts from clip 0 unless [`Env::set_fixed_clip`]
    /// picks another.
    pub fn with_motions(
        humanoid: Arc<Humanoid>,
        motions: Arc<MotionSet>,
        config: EnvConfig,
        rng: EnvRng,
    ) -> Result<Env, EnvError> {
        config.validate()?;
        check_layout(&humanoid)?;
        let policy_dt = config.policy_dt(&humanoid);
        let max_policy_steps = ((config.episode_seconds / policy_dt).round() as u64).max(1);
        let ctrl_range = humanoid
            .actuators()
            .iter()
            .map(ActuatorInfo::target_range)
            .collect();
        let steering = config.steer.map(Steering::new);
        let start_sampler = (config.start_sampling == StartSampling::FallWeighted)
            .then(|| StartSampler::new((0..motions.len()).map(|i| motions.clip(i).as_ref())));
        let clips = motions.len();
        let clip_obs = usize::from(config.observe_clip) * clips;
        let fall_bodies = (0..motions.len())
            .map(|i| fall::fall_bodies(&humanoid, motions.clip(i), config.fall_contact))
            .collect();
        let mut env = Env {
            sim: humanoid.new_data(),
            reference: humanoid.new_data(),
            scratch: ClipScratch::new(&humanoid),
            joint_weights: reward::joint_weights(config.reward.joint_weighting),
            ctrl_range,
            targets: [0.0; ACTION_DIM],
            humanoid,
            clip_index: 0,
            motions,
            fixed_clip: None,
            config,
            rng,
            start_time: 0.0,
            physics_steps: 0,
            policy_steps: 0,
            max_policy_steps,
            sim_snapshot: Snapshot::default(),
            ref_snapshot: Snapshot::default(),
            obs: vec![0.0; OBS_DIM + clip_obs + config.steer.map_or(0, |_| STEER_OBS_DIM)],
            amp_prev: [0.0; AMP_FRAME_DIM],
            amp_frame: [0.0; AMP_FRAME_DIM],
            steering,
            cycle_sync: None,
            clip_root: [0.0; 3],
            fall_bodies,
            last_failure: None,
            start_sampler,
            clip_stats: vec![ClipStats::default(); clips],
        };
        env.reset();
        Ok(env)
    }

    /// Starts a new episode by the configured [`ResetMode`]; returns the first observation.
    pub fn reset(&mut self) -> &[f32] {
        self.reset_with(self.config.reset_mode)
    }

    /// Starts a new episode by `mode`; returns the first observation.
    pub fn reset_with(&mut self, mode: ResetMode) -> &[f32] {
        let index = match (self.fixed_clip, mode) {
            (Some(index), _) => index,
            (None, ResetMode::ClipStart) => 0,
            (None, ResetMode::ReferenceStateInit) => self.motions.draw(&mut self.rng),
        };
        self.clip_index = index;
        let time = match mode {
            ResetMode::ClipStart => 0.0,
            ResetMode::ReferenceStateInit => {
                let duration = self.motions.clip(self.clip_index).duration();
                match &self.start_sampler {
                    _ if duration <= 0.0 => 0.0,
                    None => self.rng.random_range(0.0..duration),
                    Some(sampler) => {
                        let (pick, within) = (self.rng.random(), self.rng.random());
                        sampler.draw(self.clip_index, pick, within)
                    }
                }
            }
        };
        self.reset_at(time)
    }

    /// Starts a new episode from the clip's state at motion time `time` (seconds; non-finite
    /// times count as 0), lifted off the floor if a geom would start below it.
    pub fn reset_at(&mut self, time: f64) -> &[f32] {
        let time = if time.is_finite() { time } else { 0.0 };
        // mj_resetData clears warm starts and warnings: an episode depends only on its start.
        self.sim.reset();
        features::set_clip_state(
            &self.humanoid,
            self.motions.clip(self.clip_index),
            time,
            &mut self.scratch,
            &mut self.sim,
        );
        self.sim.kinematics();
        let lowest = self.humanoid.lowest_point(&self.sim);
        if lowest < 0.0 {
            self.sim.qpos_mut()[2] -= lowest;
        }
        self.begin_episode(time);
        &self.obs
    }

    /// Sets the simulated state exactly (no lift) and starts an episode at motion time
    /// `motion_time`: for tests, evaluation from recorded states, and for comparing features.
    pub fn set_state(
        &mut self,
        qpos: &[f64],
        qvel: &[f64],
        motion_time: f64,
    ) -> Result<&[f32], EnvError> {
        for (what, values, expected) in [
            ("qpos", qpos, self.humanoid.nq()),
            ("qvel", qvel, self.humanoid.nv()),
        ] {
            if values.len() != expected {
                return Err(EnvError::State {
                    what,
                    message: format!("has {} numbers, expected {expected}", values.len()),
                });
            }
            if let Some(i) = values.iter().position(|x| !x.is_finite()) {
                return Err(EnvError::State {
                    what,
                    message: format!("entry {i} is {}", values[i]),
                });
            }
        }
        let motion_time = if motion_time.is_finite() {
            motion_time
        } else {
            0.0
        };
        self.sim.reset();
        self.sim.qpos_mut().copy_from_slice(qpos);
        self.sim.qvel_mut().copy_from_slice(qvel);
        self.begin_episode(motion_time);
        Ok(&self.obs)
    }

    /// After the simulated state was set: counters, contacts, features, reference.
    fn begin_episode(&mut self, time: f64) {
        self.start_time = time;
        self.physics_steps = 0;
        self.policy_steps = 0;
        self.sim.set_time(0.0);
        // Full forward pass: contacts for the first termination check, and a ctrl that holds
        // the current pose until the first action.
        let hinges = self.humanoid.root_qpos().end;
        let nu = self.humanoid.nu();
        let mut targets = [0.0f64; ACTION_DIM];
        targets[..nu].copy_from_slice(&self.sim.qpos()[hinges..hinges + nu]);
        self.sim.ctrl_mut().copy_from_slice(&targets[..nu]);
        self.sim.forward();
        self.sim.subtree_vel();
        let dt = self.policy_dt();
        if let Some(steering) = &mut self.steering {
            let clip = self.motions.clip(self.clip_index);
            let root = clip.pose_at(time).root_pos;
            steering.begin(clip_direction(clip), [root[0], root[1]], &mut self.rng, dt);
        }
        let (mode, axis) = (self.config.root_sync, self.config.heading_axis);
        self.cycle_sync = (mode != RootSync::None)
            .then(|| CycleSync::begin(mode, axis, self.motions.clip(self.clip_index), time));
        self.update_reference();
        self.read_sim_features();
        self.amp_prev = self.amp_frame;
    }

    /// Appends the environment's complete state to `out`, for a checkpoint from which it
    /// continues exactly: the simulator (positions, velocities, controls, actuator states, the
    /// solver's warm start, time), the episode's start and counters, the previous AMP frame and
    /// the random generator. Read it back with [`Env::restore_snapshot`].
    pub fn write_snapshot(&self, out: &mut Vec<u8>) {
        let f64s = |out: &mut Vec<u8>, values: &[f64]| {
            out.extend((values.len() as u64).to_le_bytes());
            values.iter().for_each(|v| out.extend(v.to_le_bytes()));
        };
        f64s(out, self.sim.qpos());
        f64s(out, self.sim.qvel());
        f64s(out, self.sim.act());
        f64s(out, self.sim.ctrl());
        f64s(out, self.sim.qacc_warmstart());
        f64s(out, &[self.sim.time(), self.start_time]);
        out.extend(self.physics_steps.to_le_bytes());
        out.extend(self.policy_steps.to_le_bytes());
        self.amp_prev
            .iter()
            .for_each(|v| out.extend(v.to_le_bytes()));
        out.extend(self.rng.get_seed());
        out.extend(self.rng.get_stream().to_le_bytes());
        out.extend(self.rng.get_word_pos().to_le_bytes());
        // Only a set of several clips has an episode clip to record (a one-clip snapshot keeps
        // the layout it always had), and only a steered environment a steering state.
        if self.motions.len() > 1 {
            out.extend((self.clip_index as u64).to_le_bytes());
        }
        if let Some(steering) = &self.steering {
            steering.write(out);
        }
        if let Some(sync) = &self.cycle_sync {
            sync.write(out);
        }
        if let Some(sampler) = &self.start_sampler {
            sampler.write(out);
        }
    }

    /// Restores a state written by [`Env::write_snapshot`] of an environment of the same model,
    /// advancing `bytes` past it.
    ///
    /// # Errors
    ///
    /// [`EnvError::State`] for a snapshot that is cut short, of other sizes, or not finite;
    /// the environment is then unchanged.
    pub fn restore_snapshot(&mut self, bytes: &mut &[u8]) -> Result<(), EnvError> {
        let state = self.read_snapshot(bytes)?;
        self.apply_snapshot(state);
        Ok(())
    }

    /// Parses one environment's snapshot without applying it.
    pub(crate) fn read_snapshot(&self, bytes: &mut &[u8]) -> Result<EnvSnapshot, EnvError> {
        let bad = |message: String| EnvError::State {
            what: "snapshot",
            message,
        };
        let take = |bytes: &mut &[u8], n: usize| -> Result<Vec<u8>, EnvError> {
            if bytes.len() < n {
                return Err(bad("is cut short".into()));
            }
            let (head, rest) = bytes.split_at(n);
            *bytes = rest;
            Ok(head.to_vec())
        };
        let u64_of = |b: Vec<u8>| u64::from_le_bytes(b.try_into().expect("8 bytes"));
        let f64s = |bytes: &mut &[u8], expected: usize, what: &str| -> Result<Vec<f64>, EnvError> {
            let n = u64_of(take(bytes, 8)?) as usize;
            if n != expected {
                return Err(bad(format!("{what} has {n} numbers, expected {expected}")));
            }
            let values: Vec<f64> = take(bytes, 8 * n)?
                .chunks_exact(8)
                .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
                .collect();
            if values.iter().any(|v| !v.is_finite()) {
                return Err(bad(format!("{what} is not finite")));
            }
            Ok(values)
        };
        let model = self.humanoid.model();
        let (nq, nv, na, nu) = (
            model.nq() as usize,
            model.nv() as usize,
            model.na() as usize,
            model.nu() as usize,
        );
        let qpos = f64s(bytes, nq, "qpos")?;
        let qvel = f64s(bytes, nv, "qvel")?;
        let act = f64s(bytes, na, "act")?;
        let ctrl = f64s(bytes, nu, "ctrl")?;
        let warmstart = f64s(bytes, nv, "qacc_warmstart")?;
        let times = f64s(bytes, 2, "times")?;
        let physics_steps = u64_of(take(bytes, 8)?);
        let policy_steps = u64_of(take(bytes, 8)?);
        let mut amp_prev = [0.0f32; AMP_FRAME_DIM];
        for (v, c) in amp_prev
            .iter_mut()
            .zip(take(bytes, 4 * AMP_FRAME_DIM)?.chunks_exact(4))
        {
            *v = f32::from_le_bytes(c.try_into().expect("4 bytes"));
        }
        let seed: [u8; 32] = take(bytes, 32)?.try_into().expect("32 bytes");
        let stream = u64_of(take(bytes, 8)?);
        let word_pos = u128::from_le_bytes(take(bytes, 16)?.try_into().expect("16 bytes"));
        let mut rng = EnvRng::from_seed(seed);
        rng.set_stream(stream);
        rng.set_word_pos(word_pos);
        let clip_index = if self.motions.len() > 1 {
            let index = u64_of(take(bytes, 8)?);
            if index >= self.motions.len() as u64 {
                return Err(bad(format!(
                    "names clip {index}, but the set has {} clips",
                    self.motions.len()
                )));
            }
            index as usize
        } else {
            0
        };
        let steering = match &self.steering {
            Some(steering) => {
                let state: [u8; Steering::SNAPSHOT_BYTES] = take(bytes, Steering::SNAPSHOT_BYTES)?
                    .try_into()
                    .expect("the length taken");
                Some(steering.read(&state).map_err(bad)?)
            }
            None => None,
        };
        let mode = self.config.root_sync;
        let cycle_sync = match mode {
            RootSync::None => None,
            RootSync::Cycle | RootSync::CycleHeading => {
                let state = take(bytes, CycleSync::snapshot_bytes(mode))?;
                let axis = self.config.heading_axis;
                Some(CycleSync::read(mode, axis, &state).map_err(bad)?)
            }
        };
        let start_sampler = match &self.start_sampler {
            Some(sampler) => {
                let state = take(bytes, sampler.snapshot_bytes())?;
                Some(sampler.read(&state).map_err(bad)?)
            }
            None => None,
        };
        Ok(EnvSnapshot {
            qpos,
            qvel,
            act,
            ctrl,
            warmstart,
            time: times[0],
            start_time: times[1],
            physics_steps,
            policy_steps,
            amp_prev,
            rng,
            clip_index,
            steering,
            cycle_sync,
            start_sampler,
        })
    }

    /// Puts a parsed snapshot in place.
    pub(crate) fn apply_snapshot(&mut self, state: EnvSnapshot) {
        self.clip_index = state.clip_index;
        self.sim.reset();
        self.sim.qpos_mut().copy_from_slice(&state.qpos);
        self.sim.qvel_mut().copy_from_slice(&state.qvel);
        self.sim.act_mut().copy_from_slice(&state.act);
        self.sim.ctrl_mut().copy_from_slice(&state.ctrl);
        self.sim
            .qacc_warmstart_mut()
            .copy_from_slice(&state.warmstart);
        self.sim.set_time(state.time);
        self.start_time = state.start_time;
        self.physics_steps = state.physics_steps;
        self.policy_steps = state.policy_steps;
        self.rng = state.rng;
        self.steering = state.steering;
        self.cycle_sync = state.cycle_sync;
        self.start_sampler = state.start_sampler;
        // The derived quantities, as a step leaves them: kinematics, features, the reference.
        features::update_kinematics(&mut self.sim);
        self.update_reference();
        self.read_sim_features();
        self.amp_prev = state.amp_prev;
    }

    /// Makes every later episode start from clip `index` of the set (`None`: drawn by weight,
    /// or clip 0 for [`ResetMode::ClipStart`]), and resets.
    ///
    /// # Errors
    ///
    /// [`EnvError::Config`] for an index outside the set; the environment is then unchanged.
    pub fn set_fixed_clip(&mut self, index: Option<usize>) -> Result<(), EnvError> {
        if let Some(i) = index.filter(|&i| i >= self.motions.len()) {
            return Err(EnvError::Config {
                field: "clip",
                message: format!("is {i}, but the set has {} clips", self.motions.len()),
            });
        }
        self.fixed_clip = index;
        self.reset();
        Ok(())
    }

    /// Physics step duration × substeps: the time one action holds (1/30 s by default).
    pub fn policy_dt(&self) -> f64 {
        self.config.policy_dt(&self.humanoid)
    }

    /// Applies `action` (PD targets, see the module docs) for [`EnvConfig::substeps`] physics
    /// steps, then computes observations, reward and termination. Does not reset: after a
    /// `done`, call [`Env::reset`] (a [`VecEnv`] does that itself). Allocation-free.
    pub fn step(&mut self, action: &[f32]) -> Result<StepOutcome, EnvError> {
        check_action(action, 0)?;
        Ok(self.step_checked(action))
    }

    /// [`Env::step`] for an action already checked by [`check_action`].
    fn step_checked(&mut self, action: &[f32]) -> StepOutcome {
        let mut offset = [0.0f64; ACTION_DIM];
        if self.config.action_offset == ActionOffset::Reference {
            self.reference_hinges(self.motion_time() + self.policy_dt(), &mut offset);
        }
        {
            for (((t, &a), range), o) in self
                .targets
                .iter_mut()
                .zip(action)
                .zip(&self.ctrl_range)
                .zip(offset)
            {
                *t = (a as f64 + o).clamp(range[0], range[1]);
            }
        }
        self.amp_prev = self.amp_frame;
        let warnings_before = features::instability_warnings(&self.sim);
        let mut failed = None;
        let mut broken = false;
        for _ in 0..self.config.substeps {
            self.set_limited_controls();
            self.sim.step();
            self.physics_steps += 1;
            if features::instability_warnings(&self.sim) != warnings_before
                || !features::state_is_finite(&self.sim)
            {
                broken = true;
                break;
            }
            if self.config.early_termination
                && let Some(body) = fall::fall_contact(
                    &self.humanoid,
                    &self.sim,
                    &self.fall_bodies[self.clip_index],
                )
            {
                failed = Some(Failure::Contact(body));
                break;
            }
        }
        self.policy_steps += 1;
        let dt = self.policy_dt();
        if let Some(steering) = &mut self.steering {
            let clip_speed = self.motions.clip(self.clip_index).speed();
            steering.advance(self.policy_steps, &mut self.rng, dt, clip_speed);
        }

        if broken {
            self.last_failure = Some(Failure::Unstable);
            self.record_start(true);
            self.obs.fill(0.0);
            self.amp_frame.fill(0.0);
            return StepOutcome {
                reward: 0.0,
                done: Done::Failure,
                pose_error: POSE_ERROR_OF_A_BROKEN_STATE as f32,
                heading_error_deg: if self.steering.is_some() { 180.0 } else { 0.0 },
                terms: RewardTerms::default(),
            };
        }
        features::update_kinematics(&mut self.sim);
        self.update_reference();
        self.read_sim_features();
        let terms = self.reward_terms();
        let pose_error = reward::pose_error(&self.sim_snapshot, &self.ref_snapshot);
        let clip_ended = self.motions.clip(self.clip_index).loop_mode() == LoopMode::None
            && self.motion_time() >= self.motions.clip(self.clip_index).duration();
        let strayed = self.config.max_root_distance.is_some_and(|max| {
            let (s, r) = (self.sim_snapshot.root_pos, self.ref_snapshot.root_pos);
            (s[0] - r[0]).hypot(s[1] - r[1]) > max
        });
        // A contact found in the substeps is the cause even when the root has strayed too.
        let failure = failed.or(strayed.then_some(Failure::Strayed));
        let done = if failure.is_some() {
            self.last_failure = failure;
            Done::Failure
        } else if self.policy_steps >= self.max_policy_steps || clip_ended {
            Done::TimeLimit
        } else {
            Done::No
        };
        if done.is_done() {
            self.record_start(done == Done::Failure);
        }
        let heading_error_deg = self.steering.as_ref().map_or(0.0, |steering| {
            let v = self.sim_snapshot.root_linvel;
            steering.heading_error_deg([v[0], v[1]]) as f32
        });
        StepOutcome {
            reward: terms.total as f32,
            done,
            pose_error: pose_error as f32,
            heading_error_deg,
            terms,
        }
    }

    /// Notes, for [`StartSampling::FallWeighted`], where the episode that just ended started and
    /// whether it fell within one cycle of its clip (or the episode limit, if shorter).
    fn record_start(&mut self, failed: bool) {
        let Some(sampler) = &mut self.start_sampler else {
            return;
        };
        let clip = self.motions.clip(self.clip_index);
        let horizon = clip.duration().min(self.config.episode_seconds);
        let elapsed = self.policy_steps as f64 * self.config.policy_dt(&self.humanoid);
        sampler.record(
            self.clip_index,
            self.start_time,
            failed && elapsed < horizon,
        );
    }

    /// Writes this step's targets into the controls, each moved as far toward the joint's
    /// angle as keeps its PD torque within the torque limit ([`TorqueLimit`]). The model's
    /// actuators are not force-limited themselves, so this is the only limit.
    fn set_limited_controls(&mut self) {
        let total = self.config.torque_limit == TorqueLimit::Total;
        let (qpos, qvel) = (self.sim.qpos(), self.sim.qvel());
        let mut limited = [0.0f64; ACTION_DIM];
        for ((out, &target), act) in limited
            .iter_mut()
            .zip(&self.targets)
            .zip(self.humanoid.actuators())
        {
            let q = qpos[act.qpos];
            // kp·(c − q) − [total] kd·q̇ ∈ [−limit, limit], solved for the control c.
            let damping = if total { act.kd * qvel[act.qvel] } else { 0.0 };
            let reach = act.torque_limit / act.kp;
            let lead = damping / act.kp;
            *out = target.clamp(q + lead - reach, q + lead + reach);
        }
        self.sim.ctrl_mut().copy_from_slice(&limited);
    }

    /// Reads the snapshot, observation and AMP frame of the simulated state (after the
    /// kinematics are up to date).
    fn read_sim_features(&mut self) {
        self.sim_snapshot = Snapshot::read(&self.humanoid, &self.sim, self.config.heading_axis);
        let phase = self.phase();
        features::write_policy_obs(
            &self.humanoid,
            &self.sim,
            &self.sim_snapshot,
            &self.ref_snapshot,
            phase,
            &mut self.obs[..OBS_DIM],
        );
        let clips = self.clip_obs_range();
        let clip_index = self.clip_index;
        for (i, x) in self.obs[clips.clone()].iter_mut().enumerate() {
            *x = f32::from(u8::from(i == clip_index));
        }
        if let Some(steering) = &self.steering {
            steering.write_obs(
                self.sim_snapshot.root_rot.heading(),
                &mut self.obs[clips.end..],
            );
        }
        features::write_amp_frame(
            &self.humanoid,
            &self.sim,
            &self.sim_snapshot,
            &mut self.amp_frame,
        );
    }

    /// Sets the reference character to the clip at the motion time and reads its snapshot.
    fn update_reference(&mut self) {
        let time = self.motion_time();
        features::set_clip_state(
            &self.humanoid,
            self.motions.clip(self.clip_index),
            time,
            &mut self.scratch,
            &mut self.reference,
        );
        if let Some(steering) = &mut self.steering {
            let q = self.sim.qpos();
            let clip_speed = self.motions.clip(self.clip_index).speed();
            steering.apply(&mut self.reference, [q[0], q[1]], clip_speed);
        }
        self.clip_root = {
            let q = self.reference.qpos();
            [q[0], q[1], q[2]]
        };
        if let Some(sync) = &mut self.cycle_sync {
            let q = self.sim.qpos();
            let character = ([q[0], q[1]], Quat::new(q[3], q[4], q[5], q[6]).normalized());
            let v = self.reference.qvel();
            let mut linear_velocity = [v[0], v[1]];
            sync.apply(
                self.motions.clip(self.clip_index),
                time,
                character,
                self.reference.qpos_mut(),
                &mut linear_velocity,
            );
            self.reference.qvel_mut()[..2].copy_from_slice(&linear_velocity);
        }
        features::update_kinematics(&mut self.reference);
        self.ref_snapshot =
            Snapshot::read(&self.humanoid, &self.reference, self.config.heading_axis);
    }

    fn reward_terms(&self) -> RewardTerms {
        let mut terms = reward::imitation_reward(
            &self.config.reward,
            &self.joint_weights,
            self.travel(),
            &self.humanoid,
            &self.sim_snapshot,
            &self.sim,
            &self.ref_snapshot,
            &self.reference,
        );
        if let Some(steering) = &self.steering
            && steering.config().heading_reward_weight > 0.0
        {
            let v = self.sim_snapshot.root_linvel;
            let clip_speed = self.motions.clip(self.clip_index).speed();
            terms.total = steering.mix_heading_reward(terms.total, [v[0], v[1]], clip_speed);
        }
        terms
    }

    /// The reference's horizontal direction of travel over a cycle: the clip's cycle offset,
    /// turned with the steered path.
    fn travel(&self) -> math::Vec3 {
        let offset = self.motions.clip(self.clip_index).cycle_offset();
        match &self.steering {
            Some(steering) => {
                Quat::from_axis_angle([0.0, 0.0, 1.0], steering.turn()).rotate(offset)
            }
            None => offset,
        }
    }

    /// The reward terms and pose error of the current state against the reference at the
    /// current motion time, as a step ending here would report them (without stepping).
    pub fn evaluate(&self) -> (RewardTerms, f64) {
        (
            self.reward_terms(),
            reward::pose_error(&self.sim_snapshot, &self.ref_snapshot),
        )
    }

    /// The current policy observation ([`Env::obs_dim`] numbers).
    pub fn observation(&self) -> &[f32] {
        &self.obs
    }

    /// Size of the policy observation: [`OBS_DIM`], plus one a clip of the set with
    /// [`EnvConfig::observe_clip`], plus [`STEER_OBS_DIM`] when steered.
    pub fn obs_dim(&self) -> usize {
        self.obs.len()
    }

    /// Where in the policy observation the episode's clip is named
    /// ([`EnvConfig::observe_clip`]): `OBS_DIM..OBS_DIM + clips`, empty without it.
    pub fn clip_obs_range(&self) -> std::ops::Range<usize> {
        let clips = usize::from(self.config.observe_clip) * self.motions.len();
        OBS_DIM..OBS_DIM + clips
    }

    /// The steered path and its command, when steered.
    pub fn steering(&self) -> Option<&Steering> {
        self.steering.as_ref()
    }

    /// Sets the commanded rotation of the clip's path (radians about z, relative to the
    /// clip's direction of travel); the reference turns toward it from the next step on.
    ///
    /// # Errors
    ///
    /// [`EnvError::Config`] when the environment is not steered or `radians` is not finite.
    pub fn set_command(&mut self, radians: f64) -> Result<(), EnvError> {
        let steer_obs = self.clip_obs_range().end;
        let Some(steering) = &mut self.steering else {
            return Err(EnvError::Config {
                field: "steer",
                message: "is not set: this environment follows its clip's path".into(),
            });
        };
        if !radians.is_finite() {
            return Err(EnvError::Config {
                field: "command",
                message: format!("is {radians}, expected a finite angle"),
            });
        }
        steering.set_command(radians);
        if steering.config().recenter {
            // The path restarts at the character now, so the observation sees it at once.
            self.update_reference();
            self.read_sim_features();
        } else {
            steering.write_obs(
                self.sim_snapshot.root_rot.heading(),
                &mut self.obs[steer_obs..],
            );
        }
        Ok(())
    }

    /// The current AMP frame ([`AMP_FRAME_DIM`]).
    pub fn amp_frame(&self) -> &[f32; AMP_FRAME_DIM] {
        &self.amp_frame
    }

    /// The discriminator sample of the last step ([`AMP_OBS_DIM`]): the frame before it, then
    /// the frame after it. Right after a reset both halves are the reset state's frame.
    pub fn write_amp_observation(&self, out: &mut [f32]) {
        out[..AMP_FRAME_DIM].copy_from_slice(&self.amp_prev);
        out[AMP_FRAME_DIM..AMP_OBS_DIM].copy_from_slice(&self.amp_frame);
    }

    /// [`Env::write_amp_observation`] into a new array.
    pub fn amp_observation(&self) -> [f32; AMP_OBS_DIM] {
        let mut out = [0.0; AMP_OBS_DIM];
        self.write_amp_observation(&mut out);
        out
    }

    /// Why the last episode that ended in failure did: read after a step whose outcome is
    /// [`Done::Failure`] (the vectorised environment has reset it by then, which keeps this).
    pub fn last_failure(&self) -> Option<Failure> {
        self.last_failure
    }

    /// Motion time (seconds): the reset time plus the simulated time since the reset.
    pub fn motion_time(&self) -> f64 {
        self.start_time + self.physics_steps as f64 * self.humanoid.timestep()
    }

    /// With [`StartSampling::FallWeighted`], the probability that a training episode of clip
    /// `clip` starts in each of the clip's bins (of about
    /// [`BIN_SECONDS`](start_sampling::BIN_SECONDS), in order); `None` for uniform starts or a
    /// clip outside the set.
    pub fn start_probabilities(&self, clip: usize) -> Option<Vec<f64>> {
        self.start_sampler
            .as_ref()
            .filter(|_| clip < self.motions.len())
            .map(|sampler| sampler.probabilities(clip))
    }

    /// The motion time at the last reset: where in the clip this episode started (seconds).
    pub fn start_time(&self) -> f64 {
        self.start_time
    }

    /// The clip phase at the last reset: where in the clip this episode started.
    pub fn start_phase(&self) -> f64 {
        features::clip_phase(self.motions.clip(self.clip_index), self.start_time)
    }

    /// Simulated seconds since the reset.
    pub fn episode_time(&self) -> f64 {
        self.physics_steps as f64 * self.humanoid.timestep()
    }

    /// Policy steps since the reset.
    pub fn episode_steps(&self) -> u64 {
        self.policy_steps
    }

    /// The clip phase at the motion time (see [`clip_phase`]).
    pub fn phase(&self) -> f64 {
        features::clip_phase(self.motions.clip(self.clip_index), self.motion_time())
    }

    /// Writes the clip's hinge angles at motion time `time` into `targets` (28, actuator
    /// order): the PD targets that would track the reference exactly.
    pub fn reference_targets(&self, time: f64, targets: &mut [f32]) {
        let mut hinges = [0.0f64; ACTION_DIM];
        self.reference_hinges(time, &mut hinges);
        for (t, q) in targets.iter_mut().zip(hinges) {
            *t = q as f32;
        }
    }

    /// The clip's hinge angles at motion time `time`, in actuator order. Allocation-free.
    fn reference_hinges(&self, time: f64, out: &mut [f64; ACTION_DIM]) {
        // On the stack: `check_layout` fixed nq at 7 + ACTION_DIM.
        let mut qpos = [0.0f64; 7 + ACTION_DIM];
        let nq = self.humanoid.nq();
        self.motions
            .clip(self.clip_index)
            .write_qpos_at(&self.humanoid, time, &mut qpos[..nq]);
        let hinges = self.humanoid.root_qpos().end;
        out.copy_from_slice(&qpos[hinges..nq]);
    }

    /// The clip's root position (x, y, z) at the motion time, on its path (turned with the
    /// steered path when steered): the reference's root before [`EnvConfig::root_sync`] moved
    /// it, so distances travelled compare with the clip's own.
    pub fn clip_root_position(&self) -> math::Vec3 {
        self.clip_root
    }

    /// The simulated MuJoCo state.
    pub fn data(&self) -> &Data {
        &self.sim
    }

    /// The reference MuJoCo state (the clip at the motion time; kinematics only).
    pub fn reference_data(&self) -> &Data {
        &self.reference
    }

    /// The humanoid model.
    pub fn humanoid(&self) -> &Arc<Humanoid> {
        &self.humanoid
    }

    /// The clip of this episode.
    pub fn clip(&self) -> &Arc<Clip> {
        self.motions.clip(self.clip_index)
    }

    /// The index of this episode's clip in [`Env::motions`].
    pub fn clip_index(&self) -> usize {
        self.clip_index
    }

    /// The set of clips episodes start from.
    pub fn motions(&self) -> &Arc<MotionSet> {
        &self.motions
    }

    /// The clip every episode starts from, when fixed ([`Env::set_fixed_clip`]).
    pub fn fixed_clip(&self) -> Option<usize> {
        self.fixed_clip
    }

    /// The configuration.
    pub fn config(&self) -> &EnvConfig {
        &self.config
    }
}

/// Checks an action's length and values; `offset` is added to the index in errors (for a flat
/// batch of actions).
pub(crate) fn check_action(action: &[f32], offset: usize) -> Result<(), EnvError> {
    if action.len() != ACTION_DIM {
        return Err(EnvError::ActionLength {
            expected: ACTION_DIM,
            got: action.len(),
        });
    }
    if let Some(i) = action.iter().position(|a| !a.is_finite()) {
        return Err(EnvError::NonFiniteAction {
            index: offset + i,
            value: action[i],
        });
    }
    Ok(())
}
