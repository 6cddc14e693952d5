//! Learning tests on the toy point-mass task (see `common`). Run with `--release`: they train
//! networks (about 1 s each there; minutes unoptimised).

mod common;

use amp::{Budget, IterationMetrics, Trainer};
use common::{PointMass, fixed_weight, task_only, toy_config};

fn mean_task_reward(metrics: &[IterationMetrics]) -> f64 {
    metrics.iter().map(|m| m.task_reward).sum::<f64>() / metrics.len() as f64
}

fn train(config: amp::TrainConfig, seed: u64) -> Vec<IterationMetrics> {
    let mut trainer = Trainer::new(config, PointMass::new(16, 50, seed), seed).unwrap();
    let mut history = Vec::new();
    trainer
        .train(|_, m| {
            eprintln!(
                "it {:3} task {:.3} disc {:.3} acc {:.3} len {:4.1} vloss {:.4} kl {:.4} samples/s {:.0}",
                m.iteration,
                m.task_reward,
                m.disc_reward,
                m.disc_accuracy,
                m.episode_length,
                m.value_loss,
                m.approx_kl,
                m.samples_per_s
            );
            history.push(m.clone());
            true
        })
        .unwrap();
    history
}

/// PPO alone (α = 1): the mean per-step task reward goes from about 0.5 (the untrained policy)
/// to above 0.8 within 60 iterations of 512 samples, and averages above 0.8 over iterations
/// 51–60. (Seeds 1–5 and 7 reach 0.8 at iterations 29–42.)
#[test]
fn ppo_learns_the_point_mass_task() {
    let config = amp::TrainConfig {
        budget: Budget::Iterations(60),
        balancer: Some(task_only()),
        ..toy_config()
    };
    let history = train(config, 7);
    let first = history[0].task_reward;
    let reached = history
        .iter()
        .find(|m| m.task_reward > 0.8)
        .map(|m| m.iteration);
    let last10 = mean_task_reward(&history[50..]);
    eprintln!("first {first:.3}, reached 0.8 at {reached:?}, mean of the last 10 {last10:.3}");
    assert!(
        first < 0.6,
        "the untrained policy should not already solve the task: {first}"
    );
    assert!(reached.is_some(), "the task reward never exceeded 0.8");
    assert!(
        last10 > 0.8,
        "mean task reward of iterations 51–60: {last10}"
    );
}

/// AMP alone (α = 0, style reward only): imitating the reference transitions of the PD expert,
/// which heads for its target, the policy gets to the target too without ever seeing the task
/// reward: the mean task reward of iterations 91–100 is above 0.75 (seeds 1–5: 0.81–0.85).
#[test]
fn style_reward_alone_imitates_the_reference() {
    let config = amp::TrainConfig {
        budget: Budget::Iterations(100),
        balancer: Some(fixed_weight(0.0)),
        ..toy_config()
    };
    let history = train(config, 7);
    let first = history[0].task_reward;
    let last10 = mean_task_reward(&history[90..]);
    eprintln!("first {first:.3}, mean of the last 10 {last10:.3}");
    assert!(first < 0.6, "{first}");
    assert!(
        last10 > 0.75,
        "mean task reward of iterations 91–100: {last10}"
    );
    // The discriminator is still telling the two apart (it has not collapsed).
    let accuracy = history[90..].iter().map(|m| m.disc_accuracy).sum::<f64>() / 10.0;
    assert!(accuracy > 0.6, "discriminator accuracy {accuracy}");
}

/// Evaluation with the mean action scores the trained policy and records the first episode.
#[test]
fn evaluation_reports_episodes_and_the_first_trajectory() {
    let config = amp::TrainConfig {
        budget: Budget::Iterations(40),
        balancer: Some(task_only()),
        ..toy_config()
    };
    let mut trainer = Trainer::new(config, PointMass::new(16, 50, 3), 3).unwrap();
    trainer.train(|_, _| true).unwrap();
    let mut eval_env = PointMass::new(4, 50, 100);
    let report = trainer.evaluate(&mut eval_env, 8, 1000).unwrap();
    eprintln!("{report:?}");
    assert_eq!(report.episodes, 8);
    assert!(!report.truncated);
    assert_eq!(report.falls, 0);
    assert_eq!(report.episode_length, 50.0);
    // The first episode: the reset frame plus 49 steps (the last step ends it).
    assert_eq!(report.trajectory.len(), 50);
    assert_eq!(report.extra[0].0, "distance");
    assert!(
        report.extra[0].1 < 0.6,
        "mean distance {}",
        report.extra[0].1
    );
    assert!(report.task_reward > 0.7, "{}", report.task_reward);
    assert!(report.disc_reward.is_finite());
    // The toy task has no characters on a floor: no root paths, no distance figures.
    assert!(report.paths.is_empty());
    assert_eq!(report.path_figures(), None);
    // Evaluation does not touch the learning state.
    assert_eq!(trainer.iterations_done(), 40);
}

/// Environments whose episodes are 2 steps long (ending in a fall) in environment 0 and
/// `long` steps (a time-out) in the others, with the point mass's sizes.
struct Uneven {
    n: usize,
    long: u32,
    t: Vec<u32>,
    /// Falls so far: the first is blamed on an "edge", the others on a "wall".
    falls: usize,
}

impl amp::VecEnv for Uneven {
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
    fn reset(&mut self, obs: &mut [f32]) -> Result<(), amp::EnvError> {
        obs.fill(0.0);
        self.t.fill(0);
        Ok(())
    }
    fn step(&mut self, _: &[f32], out: &mut amp::StepBuffers) -> Result<(), amp::EnvError> {
        for e in 0..self.n {
            self.t[e] += 1;
            out.done[e] = match (e, self.t[e]) {
                (0, 2) => amp::Done::Failure,
                (e, t) if e > 0 && t == self.long => amp::Done::TimeOut,
                _ => amp::Done::Running,
            };
            if out.done[e].is_done() {
                self.t[e] = 0;
            }
            self.falls += usize::from(out.done[e] == amp::Done::Failure);
        }
        out.obs.fill(0.0);
        out.amp_obs.fill(0.0);
        out.task_reward.fill(1.0);
        Ok(())
    }
    fn failure_cause(&self, env: usize) -> Option<String> {
        (env == 0).then(|| if self.falls == 1 { "edge" } else { "wall" }.to_owned())
    }
    /// Each environment starts its episodes a quarter of the clip after the one before.
    fn start_phase(&self, env: usize) -> Option<f64> {
        Some(env as f64 / 4.0)
    }
}

/// Each environment counts its own first episodes: the short ones of environment 0 must not
/// crowd out the long ones still running elsewhere (that would report 4 falls of 4).
#[test]
fn evaluation_counts_an_equal_share_of_episodes_from_each_environment() {
    let config = amp::TrainConfig {
        budget: Budget::Iterations(1),
        balancer: Some(task_only()),
        ..toy_config()
    };
    let trainer = Trainer::new(config, PointMass::new(4, 50, 3), 3).unwrap();
    let mut uneven = Uneven {
        n: 4,
        long: 20,
        t: vec![0; 4],
        falls: 0,
    };
    let report = trainer.evaluate(&mut uneven, 4, 1000).unwrap();
    assert_eq!((report.episodes, report.falls), (4, 1));
    assert_eq!(report.fall_causes, vec![("edge".to_owned(), 1)]);
    assert_eq!(report.episode_length, (2.0 + 3.0 * 20.0) / 4.0);
    // Each episode as it ended: environment 0's fall first, then the three time-outs.
    let ends: Vec<_> = report
        .episode_ends
        .iter()
        .map(|end| (end.start_phase, end.steps, end.fell, end.cause.as_deref()))
        .collect();
    assert_eq!(
        ends,
        vec![
            (Some(0.0), 2, true, Some("edge")),
            (Some(0.25), 20, false, None),
            (Some(0.5), 20, false, None),
            (Some(0.75), 20, false, None),
        ]
    );
    assert_eq!(
        amp::falls_by_start_phase(&report.episode_ends, 2),
        vec![(1, 2), (0, 2)]
    );
    // Eight episodes from four environments: two each.
    let report = trainer.evaluate(&mut uneven, 8, 1000).unwrap();
    assert_eq!((report.episodes, report.falls), (8, 2));
    assert_eq!(report.episode_length, (2.0 * 2.0 + 6.0 * 20.0) / 8.0);
    // Twelve: three falls, counted by cause, the commonest first.
    uneven.falls = 0;
    let report = trainer.evaluate(&mut uneven, 12, 1000).unwrap();
    assert_eq!(report.falls, 3);
    assert_eq!(
        report.fall_causes,
        vec![("wall".to_owned(), 2), ("edge".to_owned(), 1)]
    );
}
