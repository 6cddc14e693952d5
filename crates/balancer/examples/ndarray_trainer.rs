//! A trainer of its own using the balancer, as an outside project would: rollouts keep their
//! rewards in `[steps, envs]` ndarray arrays, the balancer takes the batch means from the
//! arrays and mixes them in place, and the mixed reward drives the update.
//!
//! The "policy" is one number θ: the task reward peaks at θ = 1 and the style reward at θ = 0,
//! so the α the balancer settles on decides where θ ends up. Each environment adds its own
//! noise to both rewards, and the update is a finite-difference step on the mixed reward.
//!
//! Run with `cargo run -p stride-balancer --features ndarray --example ndarray_trainer`.

use balancer::{Balancer, BalancerConfig, Bounds, IterationRewards, Scheme, mix_arrays};
use ndarray::{Array2, Axis};

const STEPS: usize = 64;
const ENVS: usize = 16;

/// Fills the `[steps, envs]` reward arrays of one rollout of the policy `theta`.
fn rollout(theta: f32, seed: &mut u64, task: &mut Array2<f32>, style: &mut Array2<f32>) {
    for (t, s) in task.iter_mut().zip(style.iter_mut()) {
        // A small linear congruential generator keeps the example free of dependencies.
        *seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let noise = ((*seed >> 40) as f32 / (1u64 << 24) as f32 - 0.5) * 0.1;
        *t = (-(theta - 1.0).powi(2)).exp() + noise;
        *s = 2.0 * (-(theta * theta)).exp() - noise;
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let iterations = 200;
    // Bounds chosen for this toy: keep the task weight between 0.3 and 0.7.
    let mut balancer = Balancer::new(BalancerConfig::preset(Scheme::Full, Bounds::new(0.3, 0.7)))?;
    let (mut task, mut style) = (Array2::zeros((STEPS, ENVS)), Array2::zeros((STEPS, ENVS)));
    let mut reward = Array2::<f32>::zeros((STEPS, ENVS));
    let (mut theta, mut seed) = (-0.5_f32, 7_u64);

    println!("iteration,alpha,theta,mean_reward");
    for k in 0..iterations {
        rollout(theta, &mut seed, &mut task, &mut style);
        let progress = k as f32 / iterations as f32;
        let update = balancer.update(IterationRewards::from_arrays(
            task.view(),
            style.view(),
            progress,
        ))?;
        mix_arrays(update.alpha, task.view(), style.view(), reward.view_mut());

        // The update: the slope of the mixed reward in θ, from a second rollout a little
        // further along (a stand-in for a policy gradient).
        let here = reward.mean().unwrap_or(0.0);
        let (mut task2, mut style2) = (task.clone(), style.clone());
        rollout(theta + 0.01, &mut seed, &mut task2, &mut style2);
        let mut ahead = Array2::zeros((STEPS, ENVS));
        mix_arrays(update.alpha, task2.view(), style2.view(), ahead.view_mut());
        let slope = (ahead.mean().unwrap_or(0.0) - here) / 0.01;
        theta += 0.05 * slope.clamp(-5.0, 5.0);

        if k % 20 == 0 || k + 1 == iterations {
            // One environment's rewards are a strided column of the block: no copy needed.
            let env0 = reward.index_axis(Axis(1), 0);
            println!(
                "{k},{:.3},{theta:.3},{here:.3} (env 0: {:.3})",
                update.alpha,
                env0.mean().unwrap_or(0.0)
            );
        }
    }
    Ok(())
}
