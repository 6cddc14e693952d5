//! Snapshots of the vector environment: a restored vector continues exactly as the original,
//! and a damaged snapshot is refused without touching the environments.

mod common;

use std::sync::Arc;

use sim::env::{ACTION_DIM, VecEnvConfig};
use sim::{Clip, EnvConfig, Humanoid, VecEnv};

fn vec_env(clip: &Arc<Clip>, seed: u64) -> VecEnv {
    let config = VecEnvConfig {
        env: EnvConfig {
            episode_seconds: 1.0,
            ..EnvConfig::default()
        },
        num_envs: 4,
        seed,
        threads: 2,
    };
    VecEnv::new(Arc::new(Humanoid::new().unwrap()), Arc::clone(clip), config).unwrap()
}

/// Steps with actions that vary per step and environment, and returns what the steps produced.
fn run(envs: &mut VecEnv, from: usize, steps: usize) -> Vec<Vec<f32>> {
    let mut seen = Vec::new();
    for k in from..from + steps {
        let actions: Vec<f32> = (0..4 * ACTION_DIM)
            .map(|i| 0.3 * ((i + 7 * k) as f32).sin())
            .collect();
        envs.step(&actions).unwrap();
        seen.push(envs.observations().to_vec());
        seen.push(envs.amp_observations().to_vec());
        seen.push(envs.rewards().to_vec());
        seen.push(
            envs.terminated()
                .iter()
                .chain(envs.truncated())
                .copied()
                .collect(),
        );
    }
    seen
}

#[test]
fn a_restored_vector_continues_exactly() {
    let Some(path) = common::clip_path("walk") else {
        return;
    };
    let clip = Arc::new(Clip::from_path(path).unwrap());
    let mut original = vec_env(&clip, 11);
    run(&mut original, 0, 20);
    let snapshot = original.snapshot();
    // 40 more steps take the 1 s episodes through time-outs, falls and random restarts.
    let expected = run(&mut original, 20, 40);

    let mut restored = vec_env(&clip, 99);
    restored.restore(&snapshot).unwrap();
    assert_eq!(run(&mut restored, 20, 40), expected);
}

#[test]
fn damaged_snapshots_are_refused_and_change_nothing() {
    let Some(path) = common::clip_path("walk") else {
        return;
    };
    let clip = Arc::new(Clip::from_path(path).unwrap());
    let mut envs = vec_env(&clip, 3);
    run(&mut envs, 0, 5);
    let snapshot = envs.snapshot();
    let before = envs.observations().to_vec();
    let mut wrong_count = snapshot.clone();
    wrong_count[8] = 5;
    let mut not_finite = snapshot.clone();
    // The first qpos entry of the first environment (after magic, count and a length).
    not_finite[24..32].copy_from_slice(&f64::NAN.to_le_bytes());
    let cases: [(&[u8], &str); 5] = [
        (
            b"not a snapshot at all",
            "is not a stride environment snapshot",
        ),
        (&snapshot[..snapshot.len() - 3], "is cut short"),
        (&wrong_count, "holds 5 environments, this vector has 4"),
        (&not_finite, "qpos is not finite"),
        (&[snapshot.as_slice(), b"xx"].concat(), "2 bytes too many"),
    ];
    for (bytes, message) in cases {
        let err = envs.restore(bytes).unwrap_err().to_string();
        assert!(err.contains(message), "expected `{message}` in `{err}`");
        assert_eq!(envs.observations(), before.as_slice());
    }
    // The intact snapshot still restores after the refusals.
    envs.restore(&snapshot).unwrap();
}
