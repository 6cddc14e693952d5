//! What the trainer needs from an environment: a batch of environments stepped together, and a
//! source of reference (expert) AMP observations.
//!
//! Every buffer is a flat `f32` slice, row-major `[num_envs, dim]`, so an implementation can
//! fill it straight from its own arrays without allocating.

use std::fmt;

/// How a step ended for one environment.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub enum Done {
    /// The episode goes on.
    #[default]
    Running,
    /// Early termination (a fall): the return after this step is zero, so no bootstrapping.
    Failure,
    /// The episode hit its time limit: the return goes on in principle, so the value of the
    /// terminal observation stands in for it (bootstrapping).
    TimeOut,
}

impl Done {
    /// Whether the episode ended (and the environment was reset).
    pub fn is_done(self) -> bool {
        self != Done::Running
    }
}

/// The per-step output of all environments, filled in by [`VecEnv::step`].
///
/// The trainer allocates it once with [`StepBuffers::new`] and reuses it every step.
#[derive(Clone, Debug, Default)]
pub struct StepBuffers {
    /// `[num_envs, obs_dim]`: the observation the policy acts on next. For an environment that
    /// was done this step, the first observation of its new episode (environments reset
    /// themselves).
    pub obs: Vec<f32>,
    /// `[num_envs, obs_dim]`: the last observation of an episode that ended this step (read
    /// only where `done` is not [`Done::Running`]; time-outs bootstrap from its value).
    pub terminal_obs: Vec<f32>,
    /// `[num_envs]`: the task reward r_t of the step.
    pub task_reward: Vec<f32>,
    /// `[num_envs]`: how the step ended.
    pub done: Vec<Done>,
    /// `[num_envs, amp_obs_dim]`: the AMP observation of this transition — the features of the
    /// frame before and after the step, already concatenated (the terminal frame for a done
    /// environment, not the reset one).
    pub amp_obs: Vec<f32>,
    /// `[num_envs, extra_metric_names().len()]`: per-step values the environment reports for
    /// logging only (e.g. pose error); the trainer averages them over the batch.
    pub extra: Vec<f32>,
}

impl StepBuffers {
    /// Buffers of the right sizes for `env`, zero-filled.
    pub fn new<E: VecEnv + ?Sized>(env: &E) -> Self {
        let extra = env.extra_metric_names().len();
        Self::with_sizes(env.num_envs(), env.obs_dim(), env.amp_obs_dim(), extra)
    }

    /// Buffers for `rows` environments (a [`VecEnvPart`]'s) of the given sizes, zero-filled.
    pub fn with_sizes(rows: usize, obs_dim: usize, amp_obs_dim: usize, extra: usize) -> Self {
        Self {
            obs: vec![0.0; rows * obs_dim],
            terminal_obs: vec![0.0; rows * obs_dim],
            task_reward: vec![0.0; rows],
            done: vec![Done::Running; rows],
            amp_obs: vec![0.0; rows * amp_obs_dim],
            extra: vec![0.0; rows * extra],
        }
    }
}

/// One environment's joint positions at one moment ([`VecEnv::joint_positions`]).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct JointPositions {
    /// The simulated character's joints relative to its root, heading frame.
    pub character: Vec<[f64; 3]>,
    /// The reference's joints at the same motion time, relative to its root, heading frame.
    pub reference: Vec<[f64; 3]>,
}

/// Where one environment's two characters stand on the floor (horizontal root positions, x
/// and y in metres), for evaluation's distance and drift figures.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RootPositions {
    /// The simulated character's root now (after the last step and any reset it caused).
    pub root: [f64; 2],
    /// The reference character's root now.
    pub reference: [f64; 2],
    /// The simulated root at the end of the last step, before the automatic reset: where an
    /// episode that ended at that step got to (like [`StepBuffers::terminal_obs`]); equal to
    /// `root` where no episode ended.
    pub terminal_root: [f64; 2],
    /// The reference root at the same moment as `terminal_root`.
    pub terminal_reference: [f64; 2],
}

/// A failure reported by an environment.
#[derive(Debug, thiserror::Error)]
pub enum EnvError {
    /// The environment cannot save or restore its state (resuming then starts fresh episodes).
    #[error("the environment does not support snapshots")]
    SnapshotUnsupported,
    /// A snapshot could not be restored (wrong size, other environment, corrupted).
    #[error("cannot restore the environment snapshot: {0}")]
    BadSnapshot(String),
    /// Anything else (simulator error, bad model).
    #[error("{0}")]
    Other(String),
}

impl EnvError {
    /// An [`EnvError::Other`] from any message.
    pub fn other(message: impl fmt::Display) -> Self {
        EnvError::Other(message.to_string())
    }
}

/// A batch of `num_envs` environments that step together and reset themselves when done.
///
/// The dimensions must not change over the environment's life. A [`crate::Trainer`] also needs
/// the environment to be `Send`: it draws the discriminator's reference samples on another
/// thread while the PPO update runs.
pub trait VecEnv {
    /// The number of environments stepped together.
    fn num_envs(&self) -> usize;
    /// Length of one policy observation.
    fn obs_dim(&self) -> usize;
    /// Length of one action.
    fn action_dim(&self) -> usize;
    /// Length of one AMP observation (both frames of a transition).
    fn amp_obs_dim(&self) -> usize;

    /// Names of the per-step values reported in [`StepBuffers::extra`] (e.g. `pose_error`);
    /// none by default. Metrics carry them under these names.
    fn extra_metric_names(&self) -> Vec<String> {
        Vec::new()
    }

    /// Figures of the steps taken since the last call, split by something the environment
    /// knows and the batch's means do not (a dataset's clip, say), as named extra metrics;
    /// none by default. The trainer calls it once an iteration, after the rollout, and logs
    /// them after [`VecEnv::extra_metric_names`]' values: the names must be the same every
    /// call (a value may be NaN).
    fn take_split_metrics(&mut self) -> Vec<(String, f64)> {
        Vec::new()
    }

    /// Resets every environment and writes the first observations into `obs`
    /// (`[num_envs, obs_dim]`).
    ///
    /// # Errors
    ///
    /// Whatever the environment cannot do; the trainer passes it on.
    fn reset(&mut self, obs: &mut [f32]) -> Result<(), EnvError>;

    /// Applies `actions` (`[num_envs, action_dim]`) to every environment, fills `out`, and resets
    /// the environments that are done.
    ///
    /// # Errors
    ///
    /// Whatever the environment cannot do; the trainer passes it on.
    fn step(&mut self, actions: &[f32], out: &mut StepBuffers) -> Result<(), EnvError>;

    /// The environments' complete state (including their random number generators), for a
    /// checkpoint from which training resumes exactly. `None` (the default) when unsupported:
    /// a resumed run then starts from freshly reset environments.
    fn snapshot(&self) -> Option<Vec<u8>> {
        None
    }

    /// Restores a state taken by [`VecEnv::snapshot`].
    ///
    /// # Errors
    ///
    /// [`EnvError::SnapshotUnsupported`] by default; [`EnvError::BadSnapshot`] for a snapshot
    /// that does not fit.
    fn restore(&mut self, snapshot: &[u8]) -> Result<(), EnvError> {
        let _ = snapshot;
        Err(EnvError::SnapshotUnsupported)
    }

    /// The environments as parts that can step at the same time on different threads, in
    /// order (together all of them), with the results [`VecEnv::step`] would give; `None` (the
    /// default) when the environment cannot split, and the trainer steps it whole. With two
    /// threads the trainer gives each of two workers the parts of one half, and a worker that
    /// is done with its half steps what is left of the other's, so the smaller the parts, the
    /// more evenly the two share each step; one environment a part is best.
    fn split_mut(&mut self) -> Option<Vec<Box<dyn VecEnvPart + '_>>> {
        None
    }

    /// One frame of environment `env`'s current state for a recorded trajectory (for example
    /// the simulator's generalised coordinates), or `None` (the default) when the environment
    /// records nothing. Evaluation calls it after the reset and after each step of the first
    /// episode of environment 0.
    fn trajectory_frame(&self, env: usize) -> Option<Vec<f32>> {
        let _ = env;
        None
    }

    /// Environment `env`'s joint positions now: of the simulated character and of the
    /// reference at the same motion time, each relative to its own root in its own heading
    /// frame (metres, `[x, y, z]` per joint, in the same joint order), or `None` (the
    /// default) when the environment has no characters. Evaluation reads them after the
    /// reset and after each step to measure the time-warped position error
    /// ([`crate::time_warp`]).
    fn joint_positions(&self, env: usize) -> Option<JointPositions> {
        let _ = env;
        None
    }

    /// Why environment `env`'s last failed episode failed, in a word or two (the body that
    /// touched the floor, say), or `None` (the default) when the environment does not tell.
    /// Evaluation reads it after a step that ended an episode in [`Done::Failure`].
    fn failure_cause(&self, env: usize) -> Option<String> {
        let _ = env;
        None
    }

    /// The clip phase (0 to 1) at which environment `env`'s current episode started, or
    /// `None` (the default) when the environment plays no clip. Evaluation reads it after
    /// each reset, so that falls can be told apart by where in the clip they started.
    fn start_phase(&self, env: usize) -> Option<f64> {
        let _ = env;
        None
    }

    /// Environment `env`'s root positions ([`RootPositions`]), or `None` (the default) when
    /// the environment has no characters on a floor. Evaluation reads them after the reset
    /// and after each step that ends an episode, to measure how far each episode travelled
    /// and how far it strayed from the reference's path.
    fn root_positions(&self, env: usize) -> Option<RootPositions> {
        let _ = env;
        None
    }
}

/// A source of reference (expert) AMP observations: transitions taken from the motion clips,
/// through the same feature code as [`StepBuffers::amp_obs`].
pub trait ReferenceMotion {
    /// Writes `count` reference AMP observations into `out` (`[count, amp_obs_dim]`), drawing
    /// any randomness (clip times) from `rng`, so a seeded trainer gets the same samples.
    ///
    /// # Errors
    ///
    /// Whatever the sampler cannot do; the trainer passes it on.
    fn sample_reference(
        &mut self,
        count: usize,
        rng: &mut dyn rand::Rng,
        out: &mut [f32],
    ) -> Result<(), EnvError>;
}

/// A contiguous range of a [`VecEnv`]'s environments that steps on its own thread
/// ([`VecEnv::split_mut`]).
pub trait VecEnvPart: Send {
    /// Number of environments in the part.
    fn num_envs(&self) -> usize;

    /// [`VecEnv::step`] for the part's environments: their rows of the actions, and buffers of
    /// the part's size ([`StepBuffers::with_sizes`]).
    ///
    /// # Errors
    ///
    /// Whatever the environment cannot do; the trainer passes it on.
    fn step(&mut self, actions: &[f32], out: &mut StepBuffers) -> Result<(), EnvError>;
}
