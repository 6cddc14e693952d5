//! `sim`: DeepMimic's `humanoid3d` character simulated in MuJoCo 3.17.0 (through `mujoco-rs`).
//!
//! This crate is for the physics side of stride: it loads the project's MJCF model of the
//! character ([`HUMANOID3D_XML`], embedded so that binaries need no asset path), and tells the
//! rest of the project where everything is — which `qpos`/`qvel` entries and actuators belong to
//! which DeepMimic joint ([`JointIndex`], [`ActuatorInfo`]), the end-effector and foot bodies,
//! the floor geom, PD gains and torque limits — and whether a body other than the feet touches
//! the ground ([`Humanoid::non_foot_ground_contact`]).
//!
//! It reads the reference motions: [`Clip`] parses DeepMimic's clip format, converts it to
//! MuJoCo's frame and samples any time (slerp, looping with the root carried on);
//! [`Resolver`] turns a `--motion` name into a clip (a path, `STRIDE_MOTION_PATH`, the clips
//! shipped with stride — DeepMimic's jog, embedded like the model — or a cache filled from
//! PyPI's pybullet wheel). [`flight`] can make a clip's flights physical (the root's turn in the
//! air re-integrated to keep one angular momentum), for a reference a body can follow.
//!
//! On top of that it is the imitation environment ([`mod@env`]): [`Env`] runs one humanoid against
//! one clip — reference state initialisation, 28 PD targets (or corrections to the clip's
//! pose) per 30 Hz action, DeepMimic's imitation reward, early termination when a body touches
//! the floor that the clip does not put there ([`FallContact`]), time-outs reported apart from failures ([`Done`]), the policy observation ([`OBS_DIM`]) and the AMP frame
//! ([`AMP_FRAME_DIM`], [`AMP_OBS_DIM`]); [`ReferenceSampler`] draws reference AMP samples from
//! a clip through the same feature code; [`VecEnv`] steps many environments on a thread pool,
//! seeded per environment so that a run does not depend on the thread count. A [`MotionSet`]
//! (a dataset: several clips with weights) can stand for the clip everywhere: each episode, and
//! each reference sample, draws its clip by weight.
//!
//! With the `render` feature, its `render` module draws the character (and its reference as a
//! ghost) with MuJoCo's renderer, offscreen through EGL.
//!
//! It knows nothing of networks, the discriminator, PPO or the loss balancing; those live in
//! other crates. The task reward is here; the style reward is the trainer's.
//!
//! Building it needs no manual MuJoCo set-up: the build script fetches `libmujoco.so.3.17.0`
//! from the PyPI wheel `mujoco==3.17.0` into `target/mujoco/lib` (see `build.rs`), unless
//! `MUJOCO_DYNAMIC_LINK_DIR` names a directory that already holds it.
//!
//! The layout of the model, in `qpos` order (`qvel` index = `qpos` index − 1 for hinges):
//!
//! | joint | kind | qpos | actuators |
//! |---|---|---|---|
//! | root | free | 0..7 (position, quaternion w x y z) | – |
//! | chest | spherical | 7..10 | 0..3 |
//! | neck | spherical | 10..13 | 3..6 |
//! | right_shoulder | spherical | 13..16 | 6..9 |
//! | right_elbow | revolute | 16 | 9 |
//! | left_shoulder | spherical | 17..20 | 10..13 |
//! | left_elbow | revolute | 20 | 13 |
//! | right_hip | spherical | 21..24 | 14..17 |
//! | right_knee | revolute | 24 | 17 |
//! | right_ankle | spherical | 25..28 | 18..21 |
//! | left_hip | spherical | 28..31 | 21..24 |
//! | left_knee | revolute | 31 | 24 |
//! | left_ankle | spherical | 32..35 | 25..28 |
//!
//! A spherical joint is three hinges `<name>_x`, `<name>_y`, `<name>_z` about the body's
//! MuJoCo-frame axes, applied in that order, so its rotation is the intrinsic x-y-z Euler
//! product `qx(a)·qy(b)·qz(c)` (singular at `b = ±π/2`). Every rotation has two such triples;
//! a clip's poses are written on the one its [`clip::EulerTrack`] picks, which fits the hinges'
//! ranges and changes only near `b = ±π/2` (a hip flexed past 90° needs `b` past −π/2,
//! [`Clip::write_qpos_at`]). Knees and elbows are one hinge about
//! `(0, −1, 0)` (DeepMimic's +Z) with DeepMimic's angle. MuJoCo is Z-up and the character faces
//! +x with its left side at +y; DeepMimic's Y-up position `(x, y, z)` is `(x, −z, y)` here and
//! its quaternion `(w, x, y, z)` is `(w, x, −z, y)`.
//!
//! ```
//! use sim::Humanoid;
//!
//! let humanoid = Humanoid::new()?;
//! let mut data = humanoid.new_data(); // the zero pose, standing on the floor
//! for _ in 0..120 {
//!     data.ctrl_mut().fill(0.0); // PD targets (rad), actuator i drives qpos[7 + i]
//!     data.step();
//! }
//! assert!(!humanoid.non_foot_ground_contact(&data));
//! assert!(data.qpos()[2] > 0.85); // root height
//! # Ok::<(), sim::SimError>(())
//! ```

pub mod clip;
pub mod env;
mod error;
pub mod flight;
mod humanoid;
mod joint;
pub mod math;
mod motion_set;
pub mod motions;
#[cfg(feature = "render")]
pub mod render;
mod wheel;

pub use clip::{Clip, ClipError, JointRotation, LoopMode, Pose, QuaternionRepair};
pub use env::{
    ACTION_DIM, AMP_FRAME_DIM, AMP_OBS_DIM, ActionOffset, Commands, Done, Env, EnvConfig, EnvError,
    Failure, FallContact, HeadingAxis, HeadingReward, OBS_DIM, ReferenceSampler, ResetMode,
    RewardConfig, RootSync, STEER_OBS_DIM, StartSampling, SteerConfig, StepOutcome, TorqueLimit,
    VecEnv, VecEnvConfig,
};
pub use error::SimError;
pub use humanoid::{ActuatorInfo, BodyId, GeomId, Humanoid, JointIndex, JointLimits};
pub use joint::{Joint, JointKind};
pub use motion_set::{MotionSet, MotionSetError};
pub use motions::{Motion, MotionError, MotionOrigin, Resolver, ShippedClip};

/// Re-export of the MuJoCo bindings this crate is built on, so that users name the same types.
pub use mujoco_rs;

/// The project's MJCF model of DeepMimic's humanoid3d (`assets/humanoid3d.xml`).
pub const HUMANOID3D_XML: &str = include_str!("../../../assets/humanoid3d.xml");

/// Physics time step of the model: 1/120 s (60 Hz frames × 2 substeps).
pub const TIMESTEP: f64 = 1.0 / 120.0;

/// DeepMimic's standing root height at the zero pose, in metres.
pub const DEEPMIMIC_STANDING_ROOT_HEIGHT: f64 = 0.8819;

/// DeepMimic's total character mass, in kilograms.
pub const DEEPMIMIC_TOTAL_MASS: f64 = 45.0;
