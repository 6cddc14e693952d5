//! How a trainer uses the balancer: once per iteration, hand it the batch means of the task and
//! style rewards, then mix the whole batch with the α it returns.
//!
//! Run with `cargo run -p stride-balancer --example training_loop`.

use balancer::{Balancer, BalancerConfig, IterationRewards, Scheme, mix};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let iterations = 10;
    let steps = 4096;
    let mut balancer = Balancer::new(BalancerConfig::for_motion(Scheme::Full, "walk")?)?;
    let mut reward = vec![0.0f32; steps];
    println!("iteration,alpha_raw,alpha,mean_reward");
    for k in 0..iterations {
        // Stand-ins for one rollout: the imitation reward improves, the style reward wobbles.
        let task: Vec<f32> = (0..steps)
            .map(|i| 0.2 + 0.05 * k as f32 + 0.001 * (i % 7) as f32)
            .collect();
        let style: Vec<f32> = (0..steps)
            .map(|i| 1.0 + 0.3 * ((k + i) % 3) as f32)
            .collect();

        let progress = k as f32 / iterations as f32;
        let update = balancer.update(IterationRewards::from_batch(&task, &style, progress))?;
        mix(update.alpha, &task, &style, &mut reward);

        let mean = reward.iter().sum::<f32>() / steps as f32;
        println!("{k},{:.4},{:.4},{mean:.4}", update.alpha_raw, update.alpha);
    }
    Ok(())
}
