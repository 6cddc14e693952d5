//! A toy environment for the trainer's tests: point masses on a plane that must reach and
//! hold a target, in pure Rust.
//!
//! * observation: target − position (2), velocity (2);
//! * action: acceleration command in [−1, 1]² (clamped);
//! * task reward: `exp(−‖target − position‖²)`, in (0, 1];
//! * failure when the mass leaves the disc of radius 2.5, time-out after `horizon` steps;
//! * AMP observation: the observation features of the frames before and after the step;
//! * reference motion: transitions of a PD controller `a = clamp(2·d − v)` from random states.
#![allow(dead_code)]

use amp::{Done, EnvError, ReferenceMotion, StepBuffers, TrainConfig, VecEnv};
use rand::{Rng, RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

pub const DT: f32 = 0.1;
pub const DAMPING: f32 = 0.9;
pub const ACCEL: f32 = 2.0;

#[derive(Clone, Serialize, Deserialize)]
pub struct PointMass {
    pub n: usize,
    pub horizon: u32,
    pos: Vec<[f32; 2]>,
    vel: Vec<[f32; 2]>,
    target: Vec<[f32; 2]>,
    t: Vec<u32>,
    rng: ChaCha8Rng,
}

fn features(pos: [f32; 2], vel: [f32; 2], target: [f32; 2], out: &mut [f32]) {
    out[0] = target[0] - pos[0];
    out[1] = target[1] - pos[1];
    out[2] = vel[0];
    out[3] = vel[1];
}

/// One step of the dynamics.
pub fn integrate(pos: [f32; 2], vel: [f32; 2], action: [f32; 2]) -> ([f32; 2], [f32; 2]) {
    let mut p = pos;
    let mut v = vel;
    for k in 0..2 {
        v[k] = DAMPING * v[k] + ACCEL * DT * action[k].clamp(-1.0, 1.0);
        p[k] += DT * v[k];
    }
    (p, v)
}

/// The expert the reference motion comes from.
pub fn expert_action(d: [f32; 2], vel: [f32; 2]) -> [f32; 2] {
    [
        (2.0 * d[0] - vel[0]).clamp(-1.0, 1.0),
        (2.0 * d[1] - vel[1]).clamp(-1.0, 1.0),
    ]
}

impl PointMass {
    pub fn new(n: usize, horizon: u32, seed: u64) -> Self {
        Self {
            n,
            horizon,
            pos: vec![[0.0; 2]; n],
            vel: vec![[0.0; 2]; n],
            target: vec![[0.0; 2]; n],
            t: vec![0; n],
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }

    fn reset_one(&mut self, e: usize) {
        let mut u = || self.rng.random::<f32>() * 2.0 - 1.0;
        self.pos[e] = [u(), u()];
        self.target[e] = [u(), u()];
        self.vel[e] = [0.0; 2];
        self.t[e] = 0;
    }

    fn write_obs(&self, e: usize, out: &mut [f32]) {
        features(
            self.pos[e],
            self.vel[e],
            self.target[e],
            &mut out[e * 4..e * 4 + 4],
        );
    }
}

impl VecEnv for PointMass {
    fn num_envs(&self) -> usize {
        self.n
    }
    fn obs_dim(&self) -> usize {
        4
    }
    fn action_dim(&self) -> usize {
        2
    }
    fn amp_obs_dim(&self) -> usize {
        8
    }
    fn extra_metric_names(&self) -> Vec<String> {
        vec!["distance".into()]
    }

    fn reset(&mut self, obs: &mut [f32]) -> Result<(), EnvError> {
        for e in 0..self.n {
            self.reset_one(e);
            self.write_obs(e, obs);
        }
        Ok(())
    }

    fn step(&mut self, actions: &[f32], out: &mut StepBuffers) -> Result<(), EnvError> {
        for e in 0..self.n {
            let mut before = [0.0f32; 4];
            features(self.pos[e], self.vel[e], self.target[e], &mut before);
            let a = [actions[2 * e], actions[2 * e + 1]];
            let (p, v) = integrate(self.pos[e], self.vel[e], a);
            self.pos[e] = p;
            self.vel[e] = v;
            self.t[e] += 1;
            let d = [self.target[e][0] - p[0], self.target[e][1] - p[1]];
            let dist2 = d[0] * d[0] + d[1] * d[1];
            out.task_reward[e] = (-dist2).exp();
            out.extra[e] = dist2.sqrt();
            let amp = &mut out.amp_obs[e * 8..e * 8 + 8];
            amp[..4].copy_from_slice(&before);
            features(p, v, self.target[e], &mut amp[4..]);
            let done = if p[0] * p[0] + p[1] * p[1] > 2.5 * 2.5 {
                Done::Failure
            } else if self.t[e] >= self.horizon {
                Done::TimeOut
            } else {
                Done::Running
            };
            out.done[e] = done;
            self.write_obs(e, &mut out.terminal_obs);
            if done.is_done() {
                self.reset_one(e);
            }
            self.write_obs(e, &mut out.obs);
        }
        Ok(())
    }

    fn snapshot(&self) -> Option<Vec<u8>> {
        serde_json::to_vec(self).ok()
    }

    fn restore(&mut self, snapshot: &[u8]) -> Result<(), EnvError> {
        let state: PointMass =
            serde_json::from_slice(snapshot).map_err(|e| EnvError::BadSnapshot(e.to_string()))?;
        if state.n != self.n {
            return Err(EnvError::BadSnapshot("other num_envs".into()));
        }
        *self = state;
        Ok(())
    }

    fn trajectory_frame(&self, env: usize) -> Option<Vec<f32>> {
        Some(self.pos[env].to_vec())
    }
}

/// Reference transitions of the PD expert from random states.
pub fn sample_expert(rng: &mut dyn Rng, count: usize, out: &mut [f32]) {
    for i in 0..count {
        let mut u = |s: f32| (rng.random::<f32>() * 2.0 - 1.0) * s;
        let pos = [u(1.0), u(1.0)];
        let target = [u(1.0), u(1.0)];
        let d = [target[0] - pos[0], target[1] - pos[1]];
        // Velocities the expert would have: toward the target, a little noisy.
        let vel = [0.5 * d[0] + u(0.1), 0.5 * d[1] + u(0.1)];
        let (p, v) = integrate(pos, vel, expert_action(d, vel));
        let row = &mut out[i * 8..i * 8 + 8];
        features(pos, vel, target, &mut row[..4]);
        features(p, v, target, &mut row[4..]);
    }
}

impl ReferenceMotion for PointMass {
    fn sample_reference(
        &mut self,
        count: usize,
        rng: &mut dyn Rng,
        out: &mut [f32],
    ) -> Result<(), EnvError> {
        sample_expert(rng, count, out);
        Ok(())
    }
}

/// A configuration sized for the toy task: small networks, short rollouts.
pub fn toy_config() -> TrainConfig {
    TrainConfig {
        budget: amp::Budget::Iterations(60),
        steps_per_env: 32,
        actor_hidden: vec![64, 64],
        critic_hidden: vec![64, 64],
        disc_hidden: vec![64],
        action_std: 0.3,
        epochs: 5,
        minibatch_size: 256,
        actor_lr: 1e-3,
        critic_lr: 1e-3,
        disc_minibatch_size: 128,
        disc_updates_per_iteration: 4,
        replay_capacity: 8192,
        ..TrainConfig::default()
    }
}

/// Task reward only (α = 1): PPO alone.
pub fn task_only() -> balancer::BalancerConfig {
    fixed_weight(1.0)
}

/// A fixed task weight α throughout.
pub fn fixed_weight(alpha: f32) -> balancer::BalancerConfig {
    let mut config =
        balancer::BalancerConfig::preset(balancer::Scheme::Fixed, balancer::Bounds::UNBOUNDED);
    config.fixed_alpha = Some(alpha);
    config
}
