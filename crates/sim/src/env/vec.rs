//! Many environments stepped in parallel, with flat buffers for a trainer.

use std::sync::Arc;

use rayon::prelude::*;

use crate::clip::Clip;
use crate::humanoid::Humanoid;
use crate::motion_set::MotionSet;

use super::{
    ACTION_DIM, AMP_OBS_DIM, ClipStats, Done, Env, EnvConfig, EnvError, OBS_DIM, ResetMode,
    check_action, env_rng,
};

/// Components of a root position in [`VecEnv::terminal_root_positions`] (x, y, z).
const ROOT_POS_DIM: usize = 3;

/// Configuration of a [`VecEnv`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VecEnvConfig {
    /// Every member's configuration.
    pub env: EnvConfig,
    /// Number of environments.
    pub num_envs: usize,
    /// Seed of the run: environment `i` draws from [`env_rng`]`(seed, i)`.
    pub seed: u64,
    /// Worker threads of a pool of the vector's own; 0 steps on the caller's rayon pool
    /// instead (rayon's global pool, one thread per core unless sized, or the pool the caller
    /// runs in). Results do not depend on it.
    ///
    /// A caller that runs its own work on a rayon pool between steps (a trainer's inference
    /// and updates) should use 0: handing each step to another pool's threads and back costs
    /// a wake-up on both sides, which made a one-thread training run 1.2–1.5× slower.
    pub threads: usize,
}

impl Default for VecEnvConfig {
    fn default() -> Self {
        VecEnvConfig {
            env: EnvConfig::default(),
            num_envs: 16,
            seed: 0,
            threads: 0,
        }
    }
}

/// Marks the start of a [`VecEnv::snapshot`].
const SNAPSHOT_MAGIC: &[u8; 8] = b"strdenv1";

/// Said with a snapshot whose environments do not parse: an environment's layout follows its
/// settings, so a run whose settings were edited after its checkpoint fails this way too.
const LAYOUT_HINT: &str = " (an environment's snapshot is laid out by its settings: were the \
run's env.root_sync, env.start_sampling, [steer] or motion set changed after the checkpoint \
was written?)";

/// `num_envs` [`Env`]s stepped together on a thread pool, auto-resetting finished episodes.
///
/// After [`VecEnv::step`] the buffers hold, row-major `[num_envs, dim]`:
///
/// * [`observations`](VecEnv::observations) `[N, obs_dim]`: the observation to act on next —
///   for an environment whose episode just ended, the first observation of the new episode;
/// * [`terminal_observations`](VecEnv::terminal_observations) `[N, obs_dim]`: the last
///   observation of the episode that ended at this step (for bootstrapping at a time limit);
///   rows of environments that did not finish hold their observation as well;
/// * [`rewards`](VecEnv::rewards) `[N]` (task reward), [`dones`](VecEnv::dones) `[N]`,
///   [`terminated`](VecEnv::terminated) and [`truncated`](VecEnv::truncated) `[N]` (1.0 on a
///   failure or a time limit, else 0.0), [`pose_errors`](VecEnv::pose_errors) and
///   [`heading_errors_deg`](VecEnv::heading_errors_deg) `[N]`,
///   [`episode_lengths`](VecEnv::episode_lengths) `[N]` (policy steps of the episode that
///   ended, 0 where none did);
/// * [`amp_observations`](VecEnv::amp_observations) `[N, AMP_OBS_DIM]`: each environment's
///   transition of this step (into the terminal state where the episode ended);
/// * [`terminal_root_positions`](VecEnv::terminal_root_positions) and
///   [`terminal_reference_root_positions`](VecEnv::terminal_reference_root_positions)
///   `[N, 3]`: the simulated and the reference root (`qpos[0..3]`) at the end of the
///   step, before the automatic reset — where an episode travelled to, which the reset
///   would otherwise erase.
///
/// Each environment owns its random stream, so a run depends on the seed only, not on the
/// number of threads or on scheduling.
pub struct VecEnv {
    envs: Vec<Env>,
    /// The vector's own pool; `None` steps on the caller's.
    pool: Option<rayon::ThreadPool>,
    obs: Vec<f32>,
    terminal_obs: Vec<f32>,
    amp_obs: Vec<f32>,
    rewards: Vec<f32>,
    dones: Vec<Done>,
    terminated: Vec<f32>,
    truncated: Vec<f32>,
    pose_errors: Vec<f32>,
    heading_errors_deg: Vec<f32>,
    episode_lengths: Vec<u32>,
    terminal_root_pos: Vec<f64>,
    terminal_ref_root_pos: Vec<f64>,
}

impl std::fmt::Debug for VecEnv {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("VecEnv")
            .field("num_envs", &self.envs.len())
            .field("threads", &self.threads())
            .finish_non_exhaustive()
    }
}

/// The observation size of `envs` (all alike): [`OBS_DIM`], more when steered.
fn obs_dim(envs: &[Env]) -> usize {
    envs.first().map_or(OBS_DIM, Env::obs_dim)
}

/// Runs `work` on `pool`, or on the caller's pool without one.
fn on_pool<R: Send>(pool: Option<&rayon::ThreadPool>, work: impl FnOnce() -> R + Send) -> R {
    match pool {
        Some(pool) => pool.install(work),
        None => work(),
    }
}

/// One environment's rows of the output buffers.
struct Rows<'a> {
    obs: &'a mut [f32],
    terminal_obs: &'a mut [f32],
    amp_obs: &'a mut [f32],
    reward: &'a mut f32,
    done: &'a mut Done,
    terminated: &'a mut f32,
    truncated: &'a mut f32,
    pose_error: &'a mut f32,
    heading_error_deg: &'a mut f32,
    episode_length: &'a mut u32,
    terminal_root_pos: &'a mut [f64],
    terminal_ref_root_pos: &'a mut [f64],
}

impl VecEnv {
    /// Builds and resets `config.num_envs` environments of `clip`.
    pub fn new(
        humanoid: Arc<Humanoid>,
        clip: Arc<Clip>,
        config: VecEnvConfig,
    ) -> Result<VecEnv, EnvError> {
        VecEnv::with_motions(humanoid, MotionSet::of_clip(clip), config)
    }

    /// Builds and resets `config.num_envs` environments of a set of clips
    /// ([`Env::with_motions`]).
    pub fn with_motions(
        humanoid: Arc<Humanoid>,
        motions: Arc<MotionSet>,
        config: VecEnvConfig,
    ) -> Result<VecEnv, EnvError> {
        if config.num_envs == 0 {
            return Err(EnvError::Config {
                field: "num_envs",
                message: "is 0, expected at least 1".into(),
            });
        }
        let pool = match config.threads {
            0 => None,
            threads => Some(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .thread_name(|i| format!("stride-env-{i}"))
                    .build()
                    .map_err(|e| EnvError::ThreadPool(e.to_string()))?,
            ),
        };
        let envs = (0..config.num_envs)
            .map(|i| {
                Env::with_motions(
                    Arc::clone(&humanoid),
                    Arc::clone(&motions),
                    config.env,
                    env_rng(config.seed, i as u64),
                )
            })
            .collect::<Result<Vec<_>, _>>()?;
        let n = config.num_envs;
        let dim = obs_dim(&envs);
        let mut vec_env = VecEnv {
            envs,
            pool,
            obs: vec![0.0; n * dim],
            terminal_obs: vec![0.0; n * dim],
            amp_obs: vec![0.0; n * AMP_OBS_DIM],
            rewards: vec![0.0; n],
            dones: vec![Done::No; n],
            terminated: vec![0.0; n],
            truncated: vec![0.0; n],
            pose_errors: vec![0.0; n],
            heading_errors_deg: vec![0.0; n],
            episode_lengths: vec![0; n],
            terminal_root_pos: vec![0.0; n * ROOT_POS_DIM],
            terminal_ref_root_pos: vec![0.0; n * ROOT_POS_DIM],
        };
        vec_env.copy_observations();
        Ok(vec_env)
    }

    /// Copies every environment's current observation and AMP sample into the buffers.
    fn copy_observations(&mut self) {
        let dim = obs_dim(&self.envs);
        for (i, env) in self.envs.iter().enumerate() {
            self.obs[i * dim..(i + 1) * dim].copy_from_slice(env.observation());
            self.terminal_obs[i * dim..(i + 1) * dim].copy_from_slice(env.observation());
            env.write_amp_observation(&mut self.amp_obs[i * AMP_OBS_DIM..(i + 1) * AMP_OBS_DIM]);
            let rows = i * ROOT_POS_DIM..(i + 1) * ROOT_POS_DIM;
            write_root_positions(
                env,
                &mut self.terminal_root_pos[rows.clone()],
                &mut self.terminal_ref_root_pos[rows],
            );
        }
    }

    /// Rebuilds every environment to start its episodes by `mode`, environment `i` drawing
    /// its random reset times from [`env_rng`]`(seed, i)`, and resets them all. Everything
    /// else (configuration, clip, threads) stays: this is how an evaluation turns the vector
    /// it was given into one with random starts without rebuilding the rest.
    ///
    /// # Errors
    ///
    /// Those of [`Env::new`] (none for a configuration that built this vector).
    pub fn set_reset_mode(&mut self, mode: ResetMode, seed: u64) -> Result<(), EnvError> {
        self.reconfigure(
            |config| EnvConfig {
                reset_mode: mode,
                ..config
            },
            seed,
        )
    }

    /// Rebuilds every environment with the configuration `change` makes of its own,
    /// environment `i` drawing from [`env_rng`]`(seed, i)`, and resets them all; clips and
    /// threads stay. The observation size may not change (the buffers keep theirs).
    ///
    /// # Errors
    ///
    /// Those of [`Env::new`] for the new configuration, and [`EnvError::Config`] for one whose
    /// observation size differs; the vector is then unchanged.
    pub fn reconfigure(
        &mut self,
        change: impl Fn(EnvConfig) -> EnvConfig,
        seed: u64,
    ) -> Result<(), EnvError> {
        // Fresh environments rather than edited ones: a new random stream is exactly what
        // `VecEnv::new` with this seed would give, and nothing of the old episodes survives.
        let dim = obs_dim(&self.envs);
        let envs = self
            .envs
            .iter()
            .enumerate()
            .map(|(i, env)| {
                let mut fresh = Env::with_motions(
                    Arc::clone(env.humanoid()),
                    Arc::clone(env.motions()),
                    change(*env.config()),
                    env_rng(seed, i as u64),
                )?;
                fresh.set_fixed_clip(env.fixed_clip())?;
                if fresh.obs_dim() != dim {
                    return Err(EnvError::Config {
                        field: "steer",
                        message: format!(
                            "would change the observation from {dim} to {} numbers",
                            fresh.obs_dim()
                        ),
                    });
                }
                Ok(fresh)
            })
            .collect::<Result<Vec<_>, EnvError>>()?;
        self.envs = envs;
        self.reset();
        Ok(())
    }

    /// Sets environment `index`'s command ([`Env::set_command`]).
    ///
    /// # Errors
    ///
    /// An index outside the vector, or those of [`Env::set_command`].
    pub fn set_command(&mut self, index: usize, radians: f64) -> Result<(), EnvError> {
        let count = self.envs.len();
        self.envs
            .get_mut(index)
            .ok_or_else(|| EnvError::Config {
                field: "env",
                message: format!("is {index}, but the vector has {count} environments"),
            })?
            .set_command(radians)
    }

    /// Makes every environment start its episodes from clip `index` of the set (`None`: drawn
    /// by weight, or clip 0 at the clip's start), and resets them: how evaluation picks one
    /// clip of a dataset.
    ///
    /// # Errors
    ///
    /// [`EnvError::Config`] for an index outside the set.
    pub fn set_fixed_clip(&mut self, index: Option<usize>) -> Result<(), EnvError> {
        for env in &mut self.envs {
            env.set_fixed_clip(index)?;
        }
        self.reset();
        Ok(())
    }

    /// Every environment's complete state ([`Env::write_snapshot`]), for a checkpoint from
    /// which the vector continues exactly.
    pub fn snapshot(&self) -> Vec<u8> {
        let mut out = Vec::new();
        out.extend(SNAPSHOT_MAGIC);
        out.extend((self.envs.len() as u64).to_le_bytes());
        for env in &self.envs {
            env.write_snapshot(&mut out);
        }
        out
    }

    /// Restores a state taken by [`VecEnv::snapshot`] of a vector of as many environments.
    ///
    /// # Errors
    ///
    /// [`EnvError::State`] for another kind of data, another number of environments, or a
    /// damaged snapshot.
    pub fn restore(&mut self, snapshot: &[u8]) -> Result<(), EnvError> {
        let bad = |message: String| EnvError::State {
            what: "snapshot",
            message,
        };
        let rest = snapshot
            .strip_prefix(SNAPSHOT_MAGIC.as_slice())
            .ok_or_else(|| bad("is not a stride environment snapshot".into()))?;
        if rest.len() < 8 {
            return Err(bad("is cut short".into()));
        }
        let (count, mut rest) = rest.split_at(8);
        let count = u64::from_le_bytes(count.try_into().expect("8 bytes")) as usize;
        if count != self.envs.len() {
            return Err(bad(format!(
                "holds {count} environments, this vector has {}",
                self.envs.len()
            )));
        }
        // Everything is parsed before anything is applied: a damaged snapshot changes nothing.
        let states = self
            .envs
            .iter()
            .map(|env| env.read_snapshot(&mut rest))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|error| match error {
                EnvError::State { message, .. } => bad(format!("{message}{LAYOUT_HINT}")),
                other => other,
            })?;
        if !rest.is_empty() {
            return Err(bad(format!(
                "has {} bytes too many{LAYOUT_HINT}",
                rest.len()
            )));
        }
        for (env, state) in self.envs.iter_mut().zip(states) {
            env.apply_snapshot(state);
        }
        self.copy_observations();
        Ok(())
    }

    /// Resets every environment (by its configured mode); returns the observations.
    pub fn reset(&mut self) -> &[f32] {
        let envs = &mut self.envs;
        on_pool(self.pool.as_ref(), || {
            envs.par_iter_mut().for_each(|env| {
                env.reset();
            })
        });
        self.copy_observations();
        self.rewards.fill(0.0);
        self.dones.fill(Done::No);
        self.terminated.fill(0.0);
        self.truncated.fill(0.0);
        self.pose_errors.fill(0.0);
        self.heading_errors_deg.fill(0.0);
        self.episode_lengths.fill(0);
        &self.obs
    }

    /// Steps every environment with its row of `actions` (`[num_envs, ACTION_DIM]`,
    /// row-major), resetting those whose episode ended. On an error nothing is stepped.
    pub fn step(&mut self, actions: &[f32]) -> Result<(), EnvError> {
        check_actions(actions, self.envs.len())?;
        let dim = obs_dim(&self.envs);
        // A tuple of parallel iterators zips them (rayon's `MultiZip`): no per-step
        // allocation, one task per environment.
        let parts = (
            self.envs.par_iter_mut(),
            actions.par_chunks_exact(ACTION_DIM),
            self.obs.par_chunks_exact_mut(dim),
            self.terminal_obs.par_chunks_exact_mut(dim),
            self.amp_obs.par_chunks_exact_mut(AMP_OBS_DIM),
            self.rewards.par_iter_mut(),
            self.dones.par_iter_mut(),
            self.terminated.par_iter_mut(),
            self.truncated.par_iter_mut(),
            self.pose_errors.par_iter_mut(),
            self.episode_lengths.par_iter_mut(),
            // Nested: rayon zips at most 12 iterators in one tuple.
            (
                self.terminal_root_pos.par_chunks_exact_mut(ROOT_POS_DIM),
                self.terminal_ref_root_pos
                    .par_chunks_exact_mut(ROOT_POS_DIM),
                self.heading_errors_deg.par_iter_mut(),
            ),
        );
        on_pool(self.pool.as_ref(), || {
            parts.into_par_iter().for_each(
                |(
                    env,
                    action,
                    obs,
                    terminal_obs,
                    amp_obs,
                    reward,
                    done,
                    terminated,
                    truncated,
                    pose_error,
                    episode_length,
                    (terminal_root_pos, terminal_ref_root_pos, heading_error_deg),
                )| {
                    let rows = Rows {
                        obs,
                        terminal_obs,
                        amp_obs,
                        reward,
                        done,
                        terminated,
                        truncated,
                        pose_error,
                        heading_error_deg,
                        episode_length,
                        terminal_root_pos,
                        terminal_ref_root_pos,
                    };
                    step_one(env, action, rows);
                },
            );
        });
        Ok(())
    }

    /// The steps of every environment since the last call (or since the vector was built),
    /// by clip of the set ([`ClipStats`]: one entry a clip, in the set's order), and starts
    /// counting afresh.
    pub fn take_clip_stats(&mut self) -> Vec<ClipStats> {
        let clips = self.envs.first().map_or(0, |e| e.clip_stats.len());
        let mut sum = vec![ClipStats::default(); clips];
        for env in &mut self.envs {
            for (total, stats) in sum.iter_mut().zip(&mut env.clip_stats) {
                total.add(&std::mem::take(stats));
            }
        }
        sum
    }

    /// Number of environments.
    pub fn num_envs(&self) -> usize {
        self.envs.len()
    }

    /// Size of one observation row: [`OBS_DIM`], more when steered ([`Env::obs_dim`]).
    pub fn obs_dim(&self) -> usize {
        obs_dim(&self.envs)
    }

    /// Worker threads in use: the vector's own pool's, or the caller's current pool's.
    pub fn threads(&self) -> usize {
        self.pool.as_ref().map_or_else(
            rayon::current_num_threads,
            rayon::ThreadPool::current_num_threads,
        )
    }

    /// The environments.
    pub fn envs(&self) -> &[Env] {
        &self.envs
    }

    /// The environments, e.g. to reset one by hand. The buffers are updated by the next
    /// [`VecEnv::step`] or [`VecEnv::reset`] only.
    pub fn envs_mut(&mut self) -> &mut [Env] {
        &mut self.envs
    }

    /// `[num_envs, obs_dim]`: the observations to act on.
    pub fn observations(&self) -> &[f32] {
        &self.obs
    }

    /// `[num_envs, obs_dim]`: the last observation of each episode that ended at the last
    /// step (before the automatic reset).
    pub fn terminal_observations(&self) -> &[f32] {
        &self.terminal_obs
    }

    /// `[num_envs, AMP_OBS_DIM]`: each environment's AMP transition of the last step.
    pub fn amp_observations(&self) -> &[f32] {
        &self.amp_obs
    }

    /// `[num_envs]`: task rewards of the last step.
    pub fn rewards(&self) -> &[f32] {
        &self.rewards
    }

    /// `[num_envs]`: how the last step ended each episode.
    pub fn dones(&self) -> &[Done] {
        &self.dones
    }

    /// `[num_envs]`: 1.0 where the last step ended in [`Done::Failure`].
    pub fn terminated(&self) -> &[f32] {
        &self.terminated
    }

    /// `[num_envs]`: 1.0 where the last step ended in [`Done::TimeLimit`].
    pub fn truncated(&self) -> &[f32] {
        &self.truncated
    }

    /// `[num_envs]`: pose errors (rad) of the last step.
    pub fn pose_errors(&self) -> &[f32] {
        &self.pose_errors
    }

    /// `[num_envs]`: steered environments' heading errors (degrees) of the last step
    /// ([`crate::env::StepOutcome::heading_error_deg`]), 0 where not steered.
    pub fn heading_errors_deg(&self) -> &[f32] {
        &self.heading_errors_deg
    }

    /// `[num_envs]`: the length in policy steps of each episode that ended at the last step,
    /// 0 where none did.
    pub fn episode_lengths(&self) -> &[u32] {
        &self.episode_lengths
    }

    /// `[num_envs, 3]`: the simulated root position (`qpos[0..3]`, metres) at the
    /// end of the last step, before the automatic reset: for an environment whose episode
    /// ended, where that episode's character got to. After [`VecEnv::new`] and
    /// [`VecEnv::reset`], the current positions.
    pub fn terminal_root_positions(&self) -> &[f64] {
        &self.terminal_root_pos
    }

    /// `[num_envs, 3]`: the reference character's root position at the same
    /// moment as [`VecEnv::terminal_root_positions`] (the clip's root at that motion time).
    pub fn terminal_reference_root_positions(&self) -> &[f64] {
        &self.terminal_ref_root_pos
    }
}

/// Copies the simulated and the reference root position (`qpos[0..3]`) of `env`.
fn write_root_positions(env: &Env, root: &mut [f64], reference: &mut [f64]) {
    root.copy_from_slice(&env.data().qpos()[..ROOT_POS_DIM]);
    reference.copy_from_slice(&env.clip_root_position());
}

/// Steps one environment and fills its rows, resetting it if its episode ended.
/// Refuses `actions` that are not `n` rows of [`ACTION_DIM`] finite values.
fn check_actions(actions: &[f32], n: usize) -> Result<(), EnvError> {
    if actions.len() != n * ACTION_DIM {
        return Err(EnvError::ActionLength {
            expected: n * ACTION_DIM,
            got: actions.len(),
        });
    }
    for (i, action) in actions.chunks_exact(ACTION_DIM).enumerate() {
        check_action(action, i * ACTION_DIM)?;
    }
    Ok(())
}

/// A contiguous range of a [`VecEnv`]'s environments with their rows of its buffers, stepped
/// on the calling thread ([`VecEnv::split_at_mut`]): two of them step side by side on two
/// threads without handing each step to a pool. The rows are the vector's own, so after the
/// parts are dropped the vector's buffers hold what they stepped.
pub struct VecEnvPart<'a> {
    envs: &'a mut [Env],
    obs: &'a mut [f32],
    terminal_obs: &'a mut [f32],
    amp_obs: &'a mut [f32],
    rewards: &'a mut [f32],
    dones: &'a mut [Done],
    terminated: &'a mut [f32],
    truncated: &'a mut [f32],
    pose_errors: &'a mut [f32],
    heading_errors_deg: &'a mut [f32],
    episode_lengths: &'a mut [u32],
    terminal_root_pos: &'a mut [f64],
    terminal_ref_root_pos: &'a mut [f64],
}

impl VecEnv {
    /// Every environment as one part, with the vector's buffers.
    pub fn as_part(&mut self) -> VecEnvPart<'_> {
        VecEnvPart {
            envs: &mut self.envs,
            obs: &mut self.obs,
            terminal_obs: &mut self.terminal_obs,
            amp_obs: &mut self.amp_obs,
            rewards: &mut self.rewards,
            dones: &mut self.dones,
            terminated: &mut self.terminated,
            truncated: &mut self.truncated,
            pose_errors: &mut self.pose_errors,
            heading_errors_deg: &mut self.heading_errors_deg,
            episode_lengths: &mut self.episode_lengths,
            terminal_root_pos: &mut self.terminal_root_pos,
            terminal_ref_root_pos: &mut self.terminal_ref_root_pos,
        }
    }

    /// Environments `[0, mid)` and `[mid, num_envs)` as two parts that can be stepped at the
    /// same time on two threads, with the same results as [`VecEnv::step`].
    ///
    /// # Panics
    ///
    /// If `mid > num_envs`.
    pub fn split_at_mut(&mut self, mid: usize) -> (VecEnvPart<'_>, VecEnvPart<'_>) {
        self.as_part().split_at(mid)
    }
}

impl<'a> VecEnvPart<'a> {
    /// Environments `[0, mid)` and `[mid, num_envs)` of the part.
    ///
    /// # Panics
    ///
    /// If `mid > num_envs`.
    pub fn split_at(self, mid: usize) -> (VecEnvPart<'a>, VecEnvPart<'a>) {
        let dim = obs_dim(self.envs);
        let (envs_a, envs_b) = self.envs.split_at_mut(mid);
        let (obs_a, obs_b) = self.obs.split_at_mut(mid * dim);
        let (term_a, term_b) = self.terminal_obs.split_at_mut(mid * dim);
        let (amp_a, amp_b) = self.amp_obs.split_at_mut(mid * AMP_OBS_DIM);
        let (rewards_a, rewards_b) = self.rewards.split_at_mut(mid);
        let (dones_a, dones_b) = self.dones.split_at_mut(mid);
        let (terminated_a, terminated_b) = self.terminated.split_at_mut(mid);
        let (truncated_a, truncated_b) = self.truncated.split_at_mut(mid);
        let (pose_a, pose_b) = self.pose_errors.split_at_mut(mid);
        let (heading_a, heading_b) = self.heading_errors_deg.split_at_mut(mid);
        let (len_a, len_b) = self.episode_lengths.split_at_mut(mid);
        let (root_a, root_b) = self.terminal_root_pos.split_at_mut(mid * ROOT_POS_DIM);
        let (ref_a, ref_b) = self.terminal_ref_root_pos.split_at_mut(mid * ROOT_POS_DIM);
        (
            VecEnvPart {
                envs: envs_a,
                obs: obs_a,
                terminal_obs: term_a,
                amp_obs: amp_a,
                rewards: rewards_a,
                dones: dones_a,
                terminated: terminated_a,
                truncated: truncated_a,
                pose_errors: pose_a,
                heading_errors_deg: heading_a,
                episode_lengths: len_a,
                terminal_root_pos: root_a,
                terminal_ref_root_pos: ref_a,
            },
            VecEnvPart {
                envs: envs_b,
                obs: obs_b,
                terminal_obs: term_b,
                amp_obs: amp_b,
                rewards: rewards_b,
                dones: dones_b,
                terminated: terminated_b,
                truncated: truncated_b,
                pose_errors: pose_b,
                heading_errors_deg: heading_b,
                episode_lengths: len_b,
                terminal_root_pos: root_b,
                terminal_ref_root_pos: ref_b,
            },
        )
    }
}

impl VecEnvPart<'_> {
    /// Number of environments in the part.
    pub fn num_envs(&self) -> usize {
        self.envs.len()
    }

    /// [`VecEnv::step`] for the part's environments, one after another on this thread, with
    /// their rows of `actions` (`[num_envs, ACTION_DIM]`).
    pub fn step(&mut self, actions: &[f32]) -> Result<(), EnvError> {
        check_actions(actions, self.envs.len())?;
        let dim = obs_dim(self.envs);
        for (i, (env, action)) in self
            .envs
            .iter_mut()
            .zip(actions.chunks_exact(ACTION_DIM))
            .enumerate()
        {
            let rows = Rows {
                obs: &mut self.obs[i * dim..(i + 1) * dim],
                terminal_obs: &mut self.terminal_obs[i * dim..(i + 1) * dim],
                amp_obs: &mut self.amp_obs[i * AMP_OBS_DIM..(i + 1) * AMP_OBS_DIM],
                reward: &mut self.rewards[i],
                done: &mut self.dones[i],
                terminated: &mut self.terminated[i],
                truncated: &mut self.truncated[i],
                pose_error: &mut self.pose_errors[i],
                heading_error_deg: &mut self.heading_errors_deg[i],
                episode_length: &mut self.episode_lengths[i],
                terminal_root_pos: &mut self.terminal_root_pos
                    [i * ROOT_POS_DIM..(i + 1) * ROOT_POS_DIM],
                terminal_ref_root_pos: &mut self.terminal_ref_root_pos
                    [i * ROOT_POS_DIM..(i + 1) * ROOT_POS_DIM],
            };
            step_one(env, action, rows);
        }
        Ok(())
    }

    /// The part's rows of [`VecEnv::observations`].
    pub fn observations(&self) -> &[f32] {
        self.obs
    }

    /// The part's rows of [`VecEnv::terminal_observations`].
    pub fn terminal_observations(&self) -> &[f32] {
        self.terminal_obs
    }

    /// The part's rows of [`VecEnv::amp_observations`].
    pub fn amp_observations(&self) -> &[f32] {
        self.amp_obs
    }

    /// The part's rows of [`VecEnv::rewards`].
    pub fn rewards(&self) -> &[f32] {
        self.rewards
    }

    /// The part's rows of [`VecEnv::dones`].
    pub fn dones(&self) -> &[Done] {
        self.dones
    }

    /// The part's rows of [`VecEnv::pose_errors`].
    pub fn pose_errors(&self) -> &[f32] {
        self.pose_errors
    }

    /// The part's rows of [`VecEnv::heading_errors_deg`].
    pub fn heading_errors_deg(&self) -> &[f32] {
        self.heading_errors_deg
    }
}

fn step_one(env: &mut Env, action: &[f32], rows: Rows<'_>) {
    let outcome = env.step_checked(action);
    *rows.reward = outcome.reward;
    *rows.done = outcome.done;
    *rows.pose_error = outcome.pose_error;
    *rows.heading_error_deg = outcome.heading_error_deg;
    *rows.terminated = f32::from(u8::from(outcome.done == Done::Failure));
    *rows.truncated = f32::from(u8::from(outcome.done == Done::TimeLimit));
    env.write_amp_observation(rows.amp_obs);
    rows.terminal_obs.copy_from_slice(env.observation());
    write_root_positions(env, rows.terminal_root_pos, rows.terminal_ref_root_pos);
    let episode_steps = env.episode_steps();
    env.clip_stats[env.clip_index].record(&outcome, episode_steps);
    if outcome.done.is_done() {
        *rows.episode_length = u32::try_from(episode_steps).unwrap_or(u32::MAX);
        env.reset();
    } else {
        *rows.episode_length = 0;
    }
    rows.obs.copy_from_slice(env.observation());
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::clip::{JointRotation, LoopMode, Pose};
    use crate::joint::{Joint, JointKind};
    use crate::math::Quat;

    /// The zero pose, its root gliding 1 m along x in 1 s (needs no data files).
    fn gliding_clip() -> Arc<Clip> {
        let joints = Joint::ALL.map(|joint| match joint.kind() {
            JointKind::Spherical => JointRotation::Spherical(Quat::IDENTITY),
            JointKind::Revolute => JointRotation::Revolute(0.0),
        });
        let pose = |x| Pose {
            root_pos: [x, 0.0, 0.8815],
            root_rot: Quat::IDENTITY,
            joints,
        };
        let frames = vec![pose(0.0), pose(1.0)];
        Arc::new(Clip::from_frames("gliding", LoopMode::None, frames, 1.0).unwrap())
    }

    fn vec_env(num_envs: usize) -> VecEnv {
        let config = VecEnvConfig {
            env: EnvConfig {
                reset_mode: ResetMode::ClipStart,
                episode_seconds: 0.5,
                early_termination: false,
                ..EnvConfig::default()
            },
            num_envs,
            seed: 0,
            threads: 1,
        };
        VecEnv::new(Arc::new(Humanoid::new().unwrap()), gliding_clip(), config).unwrap()
    }

    #[test]
    fn terminal_root_positions_are_kept_from_before_the_reset() {
        let mut envs = vec_env(2);
        let actions = [0.0f32; 2 * ACTION_DIM];
        // 0.5 s at 30 Hz: the 15th step ends the episodes.
        for _ in 0..14 {
            envs.step(&actions).unwrap();
            assert_eq!(envs.dones(), [Done::No; 2]);
            // Rows of running episodes hold the current positions.
            let env = &envs.envs()[1];
            assert_eq!(
                &envs.terminal_root_positions()[3..6],
                &env.data().qpos()[..3]
            );
            assert_eq!(
                &envs.terminal_reference_root_positions()[3..6],
                &env.reference_data().qpos()[..3]
            );
        }
        envs.step(&actions).unwrap();
        assert_eq!(envs.dones(), [Done::TimeLimit; 2]);
        // The reference got half way along the clip; after the reset both start at x = 0.
        let reference_end = &envs.terminal_reference_root_positions()[..3];
        assert!((reference_end[0] - 0.5).abs() < 1e-9, "{reference_end:?}");
        let env = &envs.envs()[0];
        assert!(env.reference_data().qpos()[0].abs() < 1e-9);
        assert!(env.data().qpos()[0].abs() < 1e-9);
        // The character moved too (it starts with the clip's velocity), and that is kept.
        let end = &envs.terminal_root_positions()[..3];
        assert!(end[0] > 0.05, "{end:?}");
        assert_ne!(end, &env.data().qpos()[..3]);
    }

    #[test]
    fn set_reset_mode_gives_seeded_random_starts() {
        let start_times = |seed| {
            let mut envs = vec_env(3);
            envs.set_reset_mode(ResetMode::ReferenceStateInit, seed)
                .unwrap();
            let times: Vec<f64> = envs.envs().iter().map(Env::motion_time).collect();
            assert!(
                envs.envs()
                    .iter()
                    .all(|e| e.config().reset_mode == ResetMode::ReferenceStateInit)
            );
            times
        };
        let times = start_times(7);
        assert!(times.iter().all(|&t| t > 0.0 && t < 1.0), "{times:?}");
        assert_ne!(times[0], times[1]);
        assert_eq!(times, start_times(7));
        assert_ne!(times, start_times(8));
    }
}
