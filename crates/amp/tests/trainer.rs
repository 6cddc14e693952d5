//! The training loop's contract: budgets, progress, metric names, bad configurations and bad
//! environment output.

mod common;

use amp::{
    Budget, EnvError, IterationMetrics, ReferenceMotion, StepBuffers, TrainConfig, TrainError,
    Trainer, VecEnv,
};
use common::{PointMass, toy_config};

fn tiny(budget: Budget) -> TrainConfig {
    TrainConfig {
        budget,
        steps_per_env: 8,
        actor_hidden: vec![16],
        critic_hidden: vec![16],
        disc_hidden: vec![16],
        disc_updates_per_iteration: 1,
        disc_minibatch_size: 16,
        ..toy_config()
    }
}

#[test]
fn a_sample_budget_stops_after_the_iteration_that_reaches_it() {
    // 4 envs × 8 steps = 32 samples per iteration: 100 samples take 4 iterations.
    let mut trainer =
        Trainer::new(tiny(Budget::Samples(100)), PointMass::new(4, 20, 1), 1).unwrap();
    let mut progress = Vec::new();
    trainer
        .train(|t, m| {
            progress.push((m.iteration, m.samples, t.progress()));
            true
        })
        .unwrap();
    assert_eq!(trainer.iterations_done(), 4);
    assert_eq!(trainer.samples_done(), 128);
    assert_eq!(progress.last().unwrap().1, 128);
    assert_eq!(progress[0].2, 0.32);
    assert!(trainer.is_done());
    assert_eq!(trainer.progress(), 1.0);
}

#[test]
fn metrics_have_stable_names_and_carry_the_env_extras() {
    let mut trainer =
        Trainer::new(tiny(Budget::Iterations(1)), PointMass::new(4, 20, 1), 1).unwrap();
    let m = trainer.iteration().unwrap();
    let names: Vec<String> = m.named_values().into_iter().map(|(n, _)| n).collect();
    for required in [
        "iteration",
        "samples",
        "alpha",
        "alpha_raw",
        "task_reward",
        "disc_reward",
        "episode_length",
        "samples_per_s",
        "policy_loss",
        "value_loss",
        "disc_loss",
        "disc_accuracy",
        "task_ema",
        "style_ema",
        "time_simulation_s",
        "time_inference_s",
        "time_ppo_s",
        "time_disc_s",
        "time_balancer_s",
        "distance",
    ] {
        assert!(
            names.iter().any(|n| n == required),
            "missing metric {required}"
        );
    }
    assert_eq!(
        &names[..IterationMetrics::COLUMNS.len()],
        IterationMetrics::COLUMNS.map(String::from)
    );
    assert_eq!(m.get("iteration"), Some(1.0));
    assert!(m.time_update_s > 0.0);
    assert!(m.get("distance").unwrap() > 0.0);
    assert!(m.samples_per_s > 0.0);
    if cfg!(unix) {
        // CPU time covers the phases inside it, and is charged for the work done.
        assert!(m.cpu_total_s > 0.0, "{}", m.cpu_total_s);
        assert!(m.cpu_update_s > 0.0);
        assert!(m.cpu_update_s <= m.cpu_total_s);
    }
}

#[test]
fn the_discriminator_normaliser_sees_policy_samples_as_well_as_reference_ones() {
    // One step of 16 reference samples, and a rollout of 4 envs × 8 steps = 32 policy rows.
    let mut trainer =
        Trainer::new(tiny(Budget::Iterations(2)), PointMass::new(4, 20, 1), 1).unwrap();
    trainer.iteration().unwrap();
    assert_eq!(trainer.amp_normalizer().count(), 16.0 + 32.0);
    trainer.iteration().unwrap();
    assert_eq!(trainer.amp_normalizer().count(), 2.0 * (16.0 + 32.0));
}

#[test]
fn a_bad_configuration_names_its_field() {
    let config = TrainConfig {
        clip: -0.2,
        ..tiny(Budget::Iterations(1))
    };
    match Trainer::new(config, PointMass::new(4, 20, 1), 1) {
        Err(TrainError::Config(e)) => {
            assert_eq!(e.field(), "clip");
            assert!(e.to_string().contains("clip is -0.2"), "{e}");
        }
        Err(other) => panic!("{other}"),
        Ok(_) => panic!("a negative clip range was accepted"),
    }
}

/// Wraps the toy environment and breaks its rewards after some steps.
struct Exploding {
    inner: PointMass,
    steps: usize,
    /// The step whose task reward of environment 2 is NaN.
    at: usize,
}

impl VecEnv for Exploding {
    fn num_envs(&self) -> usize {
        self.inner.num_envs()
    }
    fn obs_dim(&self) -> usize {
        self.inner.obs_dim()
    }
    fn action_dim(&self) -> usize {
        self.inner.action_dim()
    }
    fn amp_obs_dim(&self) -> usize {
        self.inner.amp_obs_dim()
    }
    fn extra_metric_names(&self) -> Vec<String> {
        self.inner.extra_metric_names()
    }
    fn reset(&mut self, obs: &mut [f32]) -> Result<(), EnvError> {
        self.inner.reset(obs)
    }
    fn step(&mut self, actions: &[f32], out: &mut StepBuffers) -> Result<(), EnvError> {
        self.inner.step(actions, out)?;
        self.steps += 1;
        if self.steps == self.at {
            out.task_reward[2] = f32::NAN;
        }
        Ok(())
    }
}

impl ReferenceMotion for Exploding {
    fn sample_reference(
        &mut self,
        count: usize,
        rng: &mut dyn rand::Rng,
        out: &mut [f32],
    ) -> Result<(), EnvError> {
        self.inner.sample_reference(count, rng, out)
    }
}

#[test]
fn a_non_finite_environment_value_stops_training_with_an_error() {
    // Step 13 is in the second iteration (8 steps an iteration).
    let env = Exploding {
        inner: PointMass::new(4, 20, 1),
        steps: 0,
        at: 13,
    };
    let mut trainer = Trainer::new(tiny(Budget::Iterations(3)), env, 1).unwrap();
    trainer.iteration().unwrap();
    let dir = std::env::temp_dir().join(format!("amp-exploding-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let checkpoint = dir.join("last-good.ckpt");
    trainer.save_checkpoint(&checkpoint).unwrap();
    match trainer.iteration() {
        Err(TrainError::NonFinite { what, env, .. }) => {
            assert_eq!(what, "task reward");
            assert_eq!(env, 2);
        }
        other => panic!("{other:?}"),
    }
    // The checkpoint taken before it loads and trains on.
    let mut resumed = Trainer::load_checkpoint(&checkpoint, PointMass::new(4, 20, 1)).unwrap();
    assert_eq!(resumed.iterations_done(), 1);
    let m = resumed.iteration().unwrap();
    assert!(m.policy_loss.is_finite() && m.disc_loss.is_finite());
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn a_diverging_update_stops_training_naming_the_network_and_the_quantity() {
    for (lr, network) in [
        ("actor", "policy"),
        ("critic", "value function"),
        ("disc", "discriminator"),
    ] {
        let mut config = tiny(Budget::Iterations(3));
        match lr {
            "actor" => config.actor_lr = 1e30,
            "critic" => config.critic_lr = 1e30,
            _ => config.disc_lr = 1e30,
        }
        let mut trainer = Trainer::new(config, PointMass::new(4, 20, 1), 1).unwrap();
        let mut stopped = None;
        for _ in 0..3 {
            match trainer.iteration() {
                Ok(m) => {
                    // Nothing non-finite ever reaches the metrics (or a checkpoint).
                    for v in [m.policy_loss, m.value_loss, m.disc_loss, m.actor_grad_norm] {
                        assert!(v.is_finite(), "{lr}: {m:?}");
                    }
                }
                Err(e) => {
                    stopped = Some(e);
                    break;
                }
            }
        }
        match stopped {
            Some(TrainError::Diverged {
                network: n,
                iteration,
                quantity,
            }) => {
                assert_eq!(n, network, "{lr}: {quantity}");
                assert!(iteration <= 2, "{lr}: iteration {iteration}");
            }
            other => panic!("{lr}: {other:?}"),
        }
    }
}
