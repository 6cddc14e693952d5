//! A state that blows up ends the episode as a failure with finite outputs. In its own test
//! binary: MuJoCo's messages are routed away from its default `MUJOCO_LOG.TXT` (in the working
//! directory) before any thread uses MuJoCo, which the hook requires.

mod common;

use std::sync::Arc;

use sim::env::{clip_state, env_rng};
use sim::{ACTION_DIM, Done, Env, EnvConfig, Humanoid};

#[test]
fn an_exploding_state_fails_with_finite_observations() {
    // SAFETY: the only test of this binary, and no MuJoCo call has run yet. Messages go to the
    // `log` crate, which has no logger here: MuJoCo's warning is dropped, not written to a file.
    unsafe { sim::mujoco_rs::prelude::install_logging_hook() };
    let h = Arc::new(Humanoid::new().unwrap());
    let clip = common::standing_clip(1.0, true);
    let mut env = Env::new(h.clone(), clip.clone(), EnvConfig::eval(), env_rng(0, 0)).unwrap();
    let (qpos, _) = clip_state(&h, &clip, 0.0);
    let qvel = vec![1e9; h.nv()];
    env.set_state(&qpos, &qvel, 0.0).unwrap();
    let out = env.step(&[0.0; ACTION_DIM]).unwrap();
    assert_eq!(out.done, Done::Failure);
    assert!(env.observation().iter().all(|x| x.is_finite()));
    assert!(env.amp_observation().iter().all(|x| x.is_finite()));
    assert!(out.reward.is_finite() && out.pose_error.is_finite());
}
