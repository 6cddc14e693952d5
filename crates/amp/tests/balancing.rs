//! The balancer in the loop: α in the metrics follows the configured scheme, and the reward
//! PPO trains on is the α-mix of the iteration's task and style rewards.

mod common;

use amp::{Budget, IterationMetrics, TrainConfig, Trainer};
use balancer::Scheme;
use common::{PointMass, toy_config};

fn run(scheme: Scheme, motion: &str, iterations: u64) -> Vec<IterationMetrics> {
    let config = TrainConfig {
        budget: Budget::Iterations(iterations),
        steps_per_env: 16,
        actor_hidden: vec![32],
        critic_hidden: vec![32],
        disc_hidden: vec![32],
        minibatch_size: 128,
        epochs: 1,
        disc_minibatch_size: 64,
        disc_updates_per_iteration: 2,
        scheme,
        motion: motion.into(),
        ..toy_config()
    };
    let mut trainer = Trainer::new(config, PointMass::new(8, 30, 4), 9).unwrap();
    let mut metrics = Vec::new();
    trainer
        .train(|_, m| {
            metrics.push(m.clone());
            true
        })
        .unwrap();
    assert_eq!(metrics.len() as u64, iterations);
    metrics
}

fn check_mix(m: &IterationMetrics) {
    let want = m.alpha * m.task_reward + (1.0 - m.alpha) * m.disc_reward;
    assert!(
        (m.reward - want).abs() < 1e-5,
        "iteration {}: {} vs {want}",
        m.iteration,
        m.reward
    );
}

#[test]
fn fixed_stays_at_one_half() {
    for m in run(Scheme::Fixed, "walk", 6) {
        assert_eq!(m.alpha, 0.5);
        assert_eq!(m.alpha_raw, 0.5);
        check_mix(&m);
    }
}

#[test]
fn bounded_stays_within_the_motion_bounds() {
    for (motion, lo, hi) in [("walk", 0.4, 0.8), ("run", 0.2, 0.6)] {
        let metrics = run(Scheme::Bounded, motion, 8);
        for m in &metrics {
            let (lo, hi) = (f64::from(lo as f32), f64::from(hi as f32));
            assert!((lo..=hi).contains(&m.alpha), "{motion}: α = {}", m.alpha);
            // No smoothing: α is the clipped softmax.
            assert_eq!(m.alpha, m.alpha_raw.clamp(lo, hi), "{motion}");
            check_mix(m);
        }
        // The EMA starts at the first observation: the first iteration's task magnitude.
        let first = &metrics[0];
        assert!((first.task_ema - first.task_reward).abs() < 1e-6);
        assert!((first.style_ema - first.disc_reward).abs() < 1e-6);
    }
}

#[test]
fn phase_holds_its_warm_up_weight_for_the_first_fifth() {
    let metrics = run(Scheme::Phase, "jog", 10);
    for m in &metrics {
        // Progress before iteration k (1-based) is (k − 1)/10: below 0.2 for k = 1, 2.
        if m.iteration <= 2 {
            assert!(
                (m.alpha - 0.7).abs() < 1e-6,
                "iteration {}: α = {}",
                m.iteration,
                m.alpha
            );
        } else {
            assert!(
                (0.3 - 1e-6..=0.7 + 1e-6).contains(&m.alpha),
                "α = {}",
                m.alpha
            );
        }
        check_mix(m);
    }
}

#[test]
fn full_scheme_is_bounded_and_smoothed() {
    let metrics = run(Scheme::Full, "walk", 8);
    for m in &metrics {
        assert!(
            (0.4 - 1e-6..=0.8 + 1e-6).contains(&m.alpha),
            "α = {}",
            m.alpha
        );
        check_mix(m);
    }
}

#[test]
fn scheme_names_come_from_the_config() {
    let config: TrainConfig =
        serde_json::from_str(r#"{"scheme": "bounded", "motion": "run"}"#).unwrap();
    assert_eq!(config.scheme, Scheme::Bounded);
    let err = serde_json::from_str::<TrainConfig>(r#"{"scheme": "softmax"}"#).unwrap_err();
    assert!(err.to_string().contains("softmax"), "{err}");
}
