//! Learning tests on the toy point-mass task. Run with `--release`: they train networks.

mod common;

use amp::{Budget, Trainer};
use common::{PointMass, task_only, toy_config};

/// PPO alone (α = 1) learns to reach and hold the target: the mean per-step task reward goes
/// from about 0.45 (the untrained policy) to above 0.80 within 60 iterations of 512 samples.
#[test]
fn ppo_learns_the_point_mass_task() {
    let config = amp::TrainConfig {
        budget: Budget::Iterations(60),
        balancer: Some(task_only()),
        ..toy_config()
    };
    let mut trainer = Trainer::new(config, PointMass::new(16, 50, 1), 7).unwrap();
    let mut first = None;
    let mut best = 0.0f64;
    let mut reached = None;
    trainer
        .train(|_, m| {
            eprintln!(
                "it {:3} task {:.3} len {:5.1} vloss {:.4} kl {:.4} sps {:.0}",
                m.iteration,
                m.task_reward,
                m.episode_length,
                m.value_loss,
                m.approx_kl,
                m.samples_per_s
            );
            first.get_or_insert(m.task_reward);
            best = best.max(m.task_reward);
            if m.task_reward > 0.8 && reached.is_none() {
                reached = Some(m.iteration);
            }
            true
        })
        .unwrap();
    let first = first.unwrap();
    eprintln!("first {first:.3}, best {best:.3}, reached 0.8 at {reached:?}");
    assert!(
        first < 0.6,
        "the untrained policy should not already solve the task: {first}"
    );
    assert!(
        reached.is_some(),
        "task reward never exceeded 0.8 (best {best:.3})"
    );
}
