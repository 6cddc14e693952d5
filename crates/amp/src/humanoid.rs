//! The trainer's view of the simulated humanoid: `sim`'s vector of imitation environments and
//! its reference sampler behind [`VecEnv`] and [`ReferenceMotion`].

use std::sync::Arc;

use sim::env::{ACTION_DIM, AMP_OBS_DIM, ReferenceSampler, VecEnvConfig};
use sim::{Clip, Humanoid, MotionSet, ResetMode};

use crate::env::{
    Done, EnvError, JointPositions, ReferenceMotion, RootPositions, StepBuffers, VecEnv, VecEnvPart,
};

/// Names of the per-step values the humanoid reports besides rewards.
pub const EXTRA_METRICS: [&str; 1] = ["pose_error"];
/// What a steered humanoid reports besides [`EXTRA_METRICS`]: the angle between the root's
/// velocity and the command ([`sim::env::StepOutcome::heading_error_deg`]).
pub const STEER_METRICS: [&str; 1] = ["heading_error_deg"];

/// Environments imitating a clip (or a set of clips), and reference AMP samples from it.
pub struct HumanoidTask {
    envs: sim::VecEnv,
    reference: ReferenceSampler,
}

impl HumanoidTask {
    /// `config.num_envs` environments of `clip`, stepped on `config.threads` threads of their
    /// own, or on the caller's rayon pool with 0 (what a trainer should use).
    ///
    /// # Errors
    ///
    /// A configuration `sim` refuses (the message names the field).
    pub fn new(
        humanoid: Arc<Humanoid>,
        clip: Arc<Clip>,
        config: VecEnvConfig,
    ) -> Result<Self, EnvError> {
        Self::with_motions(humanoid, MotionSet::of_clip(clip), config)
    }

    /// `config.num_envs` environments of a set of clips (each episode imitates a clip drawn by
    /// weight), and reference samples drawn from all of them by weight.
    ///
    /// # Errors
    ///
    /// A configuration `sim` refuses (the message names the field).
    pub fn with_motions(
        humanoid: Arc<Humanoid>,
        motions: Arc<MotionSet>,
        config: VecEnvConfig,
    ) -> Result<Self, EnvError> {
        let envs = sim::VecEnv::with_motions(Arc::clone(&humanoid), Arc::clone(&motions), config)
            .map_err(EnvError::other)?;
        let frame_dt = envs.envs()[0].policy_dt();
        let mut reference =
            ReferenceSampler::with_motions(humanoid, motions, frame_dt).map_err(EnvError::other)?;
        // A steered reference turns: so do the discriminator's samples of the clip.
        let turning = config.env.steer.filter(|s| s.style_turning);
        reference.set_turning(
            turning.map(|s| s.turn_rate),
            turning.is_some_and(|s| s.bank),
        );
        reference.set_heading_axis(config.env.heading_axis);
        Ok(Self { envs, reference })
    }

    /// Makes every episode start from clip `index` of the set (`None`: drawn by weight), and
    /// resets: evaluation of one clip of a dataset.
    ///
    /// # Errors
    ///
    /// An index outside the set.
    pub fn set_fixed_clip(&mut self, index: Option<usize>) -> Result<(), EnvError> {
        self.envs.set_fixed_clip(index).map_err(EnvError::other)
    }

    /// The environments.
    pub fn envs(&self) -> &sim::VecEnv {
        &self.envs
    }

    /// Makes every environment start its episodes by `mode` from now on, drawing random start
    /// times from streams seeded by `seed` ([`sim::VecEnv::set_reset_mode`]), and resets them.
    /// Evaluation uses it for random starts on a task built like training's.
    ///
    /// # Errors
    ///
    /// A configuration `sim` refuses (none for one that built this task).
    pub fn set_reset_mode(&mut self, mode: ResetMode, seed: u64) -> Result<(), EnvError> {
        self.envs
            .set_reset_mode(mode, seed)
            .map_err(EnvError::other)
    }

    /// Rebuilds the environments with the configuration `change` makes of theirs, seeded by
    /// `seed` ([`sim::VecEnv::reconfigure`]): a steered evaluation's commands and episode
    /// length.
    ///
    /// # Errors
    ///
    /// A configuration `sim` refuses, or one that changes the observation size.
    pub fn reconfigure(
        &mut self,
        change: impl Fn(sim::EnvConfig) -> sim::EnvConfig,
        seed: u64,
    ) -> Result<(), EnvError> {
        self.envs.reconfigure(change, seed).map_err(EnvError::other)
    }

    /// Sets environment `index`'s steering command (radians; [`sim::Env::set_command`]).
    ///
    /// # Errors
    ///
    /// The environment is not steered, the index is outside the vector, or the angle is not
    /// finite.
    pub fn set_command(&mut self, index: usize, radians: f64) -> Result<(), EnvError> {
        self.envs
            .set_command(index, radians)
            .map_err(EnvError::other)
    }
}

/// What `sim` left in a part's buffers after a step, into [`StepBuffers`]; `out.extra`'s rows
/// hold the pose error, then the heading error where the environments are steered.
fn copy_step(part: &sim::env::VecEnvPart<'_>, out: &mut StepBuffers) {
    out.obs.copy_from_slice(part.observations());
    out.terminal_obs
        .copy_from_slice(part.terminal_observations());
    out.task_reward.copy_from_slice(part.rewards());
    out.amp_obs.copy_from_slice(part.amp_observations());
    let steered = out.extra.len() > part.num_envs() * EXTRA_METRICS.len();
    if steered {
        let rows = out
            .extra
            .chunks_exact_mut(EXTRA_METRICS.len() + STEER_METRICS.len());
        for ((row, pose), heading) in rows.zip(part.pose_errors()).zip(part.heading_errors_deg()) {
            row.copy_from_slice(&[*pose, *heading]);
        }
    } else {
        out.extra.copy_from_slice(part.pose_errors());
    }
    for (done, env_done) in out.done.iter_mut().zip(part.dones()) {
        *done = match env_done {
            sim::Done::No => Done::Running,
            sim::Done::Failure => Done::Failure,
            sim::Done::TimeLimit => Done::TimeOut,
        };
    }
}

/// Some of a [`HumanoidTask`]'s environments, stepped on the thread that claims them.
struct HumanoidPart<'a>(sim::env::VecEnvPart<'a>);

impl VecEnvPart for HumanoidPart<'_> {
    fn num_envs(&self) -> usize {
        self.0.num_envs()
    }

    fn step(&mut self, actions: &[f32], out: &mut StepBuffers) -> Result<(), EnvError> {
        self.0.step(actions).map_err(EnvError::other)?;
        copy_step(&self.0, out);
        Ok(())
    }
}

/// The horizontal part (x, y) of row `env` of a `[num_envs, 3]` buffer of positions.
fn horizontal(positions: &[f64], env: usize) -> [f64; 2] {
    [positions[3 * env], positions[3 * env + 1]]
}

impl VecEnv for HumanoidTask {
    fn num_envs(&self) -> usize {
        self.envs.num_envs()
    }

    fn obs_dim(&self) -> usize {
        self.envs.obs_dim()
    }

    fn action_dim(&self) -> usize {
        ACTION_DIM
    }

    fn amp_obs_dim(&self) -> usize {
        AMP_OBS_DIM
    }

    fn extra_metric_names(&self) -> Vec<String> {
        let steered = self
            .envs
            .envs()
            .first()
            .is_some_and(|e| e.steering().is_some());
        let steer: &[&str] = if steered { &STEER_METRICS } else { &[] };
        EXTRA_METRICS
            .iter()
            .chain(steer)
            .map(|s| s.to_string())
            .collect()
    }

    /// For a set of several clips, each clip's steps, falls, ended episodes and their mean
    /// length, and its steps' mean pose error (and heading error, steered), under the batch-wide
    /// names with `_CLIP` after them ([`sim::env::ClipStats`]).
    fn take_split_metrics(&mut self) -> Vec<(String, f64)> {
        let stats = self.envs.take_clip_stats();
        let Some(first) = self.envs.envs().first().filter(|_| stats.len() > 1) else {
            return Vec::new();
        };
        let steered = first.steering().is_some();
        let mut metrics = Vec::with_capacity(6 * stats.len());
        let motions = first.motions();
        for (index, clip) in stats.iter().enumerate() {
            let name = motions.safe_name(index);
            metrics.extend([
                (format!("steps_{name}"), clip.steps as f64),
                (format!("falls_{name}"), clip.falls as f64),
                (format!("episodes_{name}"), clip.episodes as f64),
                (format!("episode_length_{name}"), clip.mean_episode_length()),
                (format!("pose_error_{name}"), clip.mean_pose_error()),
            ]);
            if steered {
                let heading = clip.mean_heading_error_deg();
                metrics.push((format!("heading_error_deg_{name}"), heading));
            }
        }
        metrics
    }

    fn reset(&mut self, obs: &mut [f32]) -> Result<(), EnvError> {
        obs.copy_from_slice(self.envs.reset());
        Ok(())
    }

    fn step(&mut self, actions: &[f32], out: &mut StepBuffers) -> Result<(), EnvError> {
        self.envs.step(actions).map_err(EnvError::other)?;
        copy_step(&self.envs.as_part(), out);
        Ok(())
    }

    /// One environment a part.
    fn split_mut(&mut self) -> Option<Vec<Box<dyn VecEnvPart + '_>>> {
        let mut parts: Vec<Box<dyn VecEnvPart + '_>> = Vec::with_capacity(self.envs.num_envs());
        let mut rest = self.envs.as_part();
        while rest.num_envs() > 1 {
            let (one, others) = rest.split_at(1);
            parts.push(Box::new(HumanoidPart(one)));
            rest = others;
        }
        parts.push(Box::new(HumanoidPart(rest)));
        Some(parts)
    }

    fn snapshot(&self) -> Option<Vec<u8>> {
        Some(self.envs.snapshot())
    }

    fn restore(&mut self, snapshot: &[u8]) -> Result<(), EnvError> {
        self.envs
            .restore(snapshot)
            .map_err(|e| EnvError::BadSnapshot(e.to_string()))
    }

    /// The motion time, the simulated `qpos` and the reference `qpos` at that time.
    fn trajectory_frame(&self, env: usize) -> Option<Vec<f32>> {
        let env = self.envs.envs().get(env)?;
        let mut frame = vec![env.motion_time() as f32];
        frame.extend(env.data().qpos().iter().map(|&q| q as f32));
        frame.extend(env.reference_data().qpos().iter().map(|&q| q as f32));
        Some(frame)
    }

    /// Every body but the root, from MuJoCo's body positions of both characters.
    fn joint_positions(&self, env: usize) -> Option<JointPositions> {
        let one = self.envs.envs().get(env)?;
        let mut positions = JointPositions::default();
        sim::env::write_local_body_positions(one.humanoid(), one.data(), &mut positions.character);
        sim::env::write_local_body_positions(
            one.humanoid(),
            one.reference_data(),
            &mut positions.reference,
        );
        Some(positions)
    }

    /// The body that touched the floor, `strayed` or `unstable` ([`sim::Failure`]).
    fn failure_cause(&self, env: usize) -> Option<String> {
        let one = self.envs.envs().get(env)?;
        one.last_failure().map(|f| f.describe(one.humanoid()))
    }

    fn start_phase(&self, env: usize) -> Option<f64> {
        Some(self.envs.envs().get(env)?.start_phase())
    }

    /// From `qpos[0..2]` of the simulated and the reference character, now and before the
    /// last step's reset.
    fn root_positions(&self, env: usize) -> Option<RootPositions> {
        let one = self.envs.envs().get(env)?;
        let (root, reference) = (one.data().qpos(), one.clip_root_position());
        Some(RootPositions {
            root: [root[0], root[1]],
            reference: [reference[0], reference[1]],
            terminal_root: horizontal(self.envs.terminal_root_positions(), env),
            terminal_reference: horizontal(self.envs.terminal_reference_root_positions(), env),
        })
    }
}

impl ReferenceMotion for HumanoidTask {
    fn sample_reference(
        &mut self,
        count: usize,
        rng: &mut dyn rand::Rng,
        out: &mut [f32],
    ) -> Result<(), EnvError> {
        self.reference
            .sample_into(rng, &mut out[..count * AMP_OBS_DIM]);
        Ok(())
    }
}
