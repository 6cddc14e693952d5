//! Measures the trainer's update throughput on this machine with humanoid-sized inputs and a
//! synthetic environment that costs next to nothing, so the numbers are the learning side
//! alone: PPO (policy + value) and the discriminator (with its gradient penalty).
//!
//! ```text
//! cargo run -p amp --release --example update_speed -- [hidden] [iterations] [ftz] [minibatch]
//! ```
//!
//! `hidden`: the width of the two hidden layers of all three networks (default 1024);
//! `ftz`: `on` flushes denormals to zero on every thread (MXCSR FTZ + DAZ), `off` (default)
//! leaves the floating-point environment alone. Threads: set `RAYON_NUM_THREADS`.
//! Prints one line per iteration and a summary.

use amp::denormals::{flush_denormals_enabled, set_flush_denormals_everywhere};
use amp::{Budget, Done, EnvError, ReferenceMotion, StepBuffers, TrainConfig, Trainer, VecEnv};
use rand::{Rng, RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The humanoid environment's sizes: observation, action (28 hinge targets) and two-frame
/// AMP observation.
const OBS: usize = sim::env::OBS_DIM;
const ACT: usize = sim::env::ACTION_DIM;
const AMP: usize = sim::env::AMP_OBS_DIM;

/// Random observations and rewards with fixed-length episodes: free to step.
struct Synthetic {
    n: usize,
    t: Vec<u32>,
    rng: ChaCha8Rng,
}

impl VecEnv for Synthetic {
    fn num_envs(&self) -> usize {
        self.n
    }
    fn obs_dim(&self) -> usize {
        OBS
    }
    fn action_dim(&self) -> usize {
        ACT
    }
    fn amp_obs_dim(&self) -> usize {
        AMP
    }
    fn reset(&mut self, obs: &mut [f32]) -> Result<(), EnvError> {
        obs.iter_mut()
            .for_each(|x| *x = self.rng.random::<f32>() - 0.5);
        Ok(())
    }
    fn step(&mut self, actions: &[f32], out: &mut StepBuffers) -> Result<(), EnvError> {
        for e in 0..self.n {
            self.t[e] += 1;
            let a = &actions[e * ACT..(e + 1) * ACT];
            out.task_reward[e] = (-a.iter().map(|x| x * x).sum::<f32>()).exp();
            out.done[e] = if self.t[e] >= 300 {
                self.t[e] = 0;
                Done::TimeOut
            } else {
                Done::Running
            };
        }
        for x in out.obs.iter_mut().chain(out.amp_obs.iter_mut()) {
            *x = self.rng.random::<f32>() - 0.5;
        }
        out.terminal_obs.copy_from_slice(&out.obs);
        Ok(())
    }
}

impl ReferenceMotion for Synthetic {
    fn sample_reference(
        &mut self,
        count: usize,
        rng: &mut dyn Rng,
        out: &mut [f32],
    ) -> Result<(), EnvError> {
        for x in &mut out[..count * AMP] {
            *x = rng.random::<f32>() + 0.5;
        }
        Ok(())
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let arg = |i: usize, default: &str| args.get(i).cloned().unwrap_or_else(|| default.into());
    let hidden: usize = arg(0, "1024").parse().expect("hidden: a width");
    let iterations: u64 = arg(1, "6").parse().expect("iterations: a count");
    let ftz = arg(2, "off") == "on";
    let minibatch: usize = arg(3, "512").parse().expect("minibatch: a count");
    if ftz {
        set_flush_denormals_everywhere(true);
    }
    let config = TrainConfig {
        budget: Budget::Iterations(iterations),
        steps_per_env: 64,
        actor_hidden: vec![hidden; 2],
        critic_hidden: vec![hidden; 2],
        disc_hidden: vec![hidden; 2],
        minibatch_size: minibatch,
        disc_minibatch_size: minibatch,
        epochs: 5,
        disc_updates_per_iteration: 1024 * 5 / minibatch,
        ..TrainConfig::default()
    };
    let env = Synthetic {
        n: 16,
        t: vec![0; 16],
        rng: ChaCha8Rng::seed_from_u64(1),
    };
    let threads = rayon::current_num_threads();
    println!(
        "hidden 2×{hidden}, minibatch {minibatch}, {threads} rayon thread(s), flush-to-zero {}",
        if flush_denormals_enabled() {
            "on"
        } else {
            "off"
        }
    );
    let mut trainer = Trainer::new(config, env, 1).expect("valid set-up");
    let mut rows = Vec::new();
    trainer
        .train(|_, m| {
            let update = m.time_update_s;
            let batch = 16.0 * 64.0;
            println!(
                "it {:2}: {:7.1} samples/s total, update {:7.1} samples/s (ppo {:.3} s beside disc {:.3} s, inference {:.3} s, sim {:.3} s)",
                m.iteration,
                m.samples_per_s,
                batch / update,
                m.time_ppo_s,
                m.time_disc_s,
                m.time_inference_s,
                m.time_simulation_s
            );
            rows.push((m.samples_per_s, batch / update, m.time_ppo_s, m.time_disc_s));
            true
        })
        .expect("training runs");
    // The first iteration includes warm-up (allocation, lazy initialisation): skip it.
    let tail = &rows[1.min(rows.len() - 1)..];
    let mean =
        |f: fn(&(f64, f64, f64, f64)) -> f64| tail.iter().map(f).sum::<f64>() / tail.len() as f64;
    println!(
        "SUMMARY hidden {hidden} minibatch {minibatch} threads {threads} ftz {}: {:.1} samples/s total, update {:.1} samples/s, ppo {:.3} s, disc {:.3} s per 1024 samples",
        if ftz { "on" } else { "off" },
        mean(|r| r.0),
        mean(|r| r.1),
        mean(|r| r.2),
        mean(|r| r.3)
    );
}
