//! Checkpoints: a round trip restores identical networks; a resumed run reproduces the
//! uninterrupted one; bad files are refused with clear errors.

mod common;

use std::path::PathBuf;

use amp::checkpoint::CheckpointError;
use amp::{Budget, IterationMetrics, TrainConfig, Trainer};
use common::{PointMass, toy_config};

fn small_config() -> TrainConfig {
    TrainConfig {
        budget: Budget::Iterations(8),
        steps_per_env: 16,
        actor_hidden: vec![32, 32],
        critic_hidden: vec![32, 32],
        disc_hidden: vec![32, 32],
        minibatch_size: 64,
        epochs: 2,
        disc_minibatch_size: 32,
        disc_updates_per_iteration: 3,
        replay_capacity: 300, // small, so the ring wraps within the test
        learn_log_std: true,
        ..toy_config()
    }
}

/// A file in this test's own folder under the target directory (overwritten by the next run,
/// so nothing piles up in the system's temporary folder).
fn temp_path(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("checkpoint-test");
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// Runs `f` on a one-thread rayon pool, the setting in which runs are reproducible.
fn one_thread<T: Send>(f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap()
        .install(f)
}

/// Every metric but the wall-clock ones, as bit patterns (NaN compares equal to itself).
fn fingerprint(m: &IterationMetrics) -> Vec<(String, u64)> {
    m.without_timings()
        .named_values()
        .into_iter()
        .map(|(n, v)| (n, v.to_bits()))
        .collect()
}

fn probe_obs() -> Vec<f32> {
    (0..40)
        .map(|i| ((i * 13) % 17) as f32 / 8.0 - 1.0)
        .collect()
}

fn probe_amp() -> Vec<f32> {
    (0..80).map(|i| ((i * 7) % 11) as f32 / 5.0 - 1.0).collect()
}

#[test]
fn round_trip_restores_identical_outputs() {
    one_thread(|| {
        let mut trainer = Trainer::new(small_config(), PointMass::new(4, 20, 3), 5).unwrap();
        for _ in 0..3 {
            trainer.iteration().unwrap();
        }
        let path = temp_path("round-trip.ckpt");
        trainer.save_checkpoint(&path).unwrap();
        let loaded = Trainer::load_checkpoint(&path, PointMass::new(4, 20, 999)).unwrap();
        assert_eq!(loaded.iterations_done(), 3);
        assert_eq!(loaded.samples_done(), trainer.samples_done());
        assert_eq!(loaded.config(), trainer.config());
        assert_eq!(loaded.seed(), 5);
        assert_eq!(loaded.balancer(), trainer.balancer());
        let bits = |v: Vec<f32>| v.into_iter().map(f32::to_bits).collect::<Vec<_>>();
        assert_eq!(
            bits(loaded.mean_actions(&probe_obs())),
            bits(trainer.mean_actions(&probe_obs()))
        );
        assert_eq!(
            bits(loaded.values(&probe_obs())),
            bits(trainer.values(&probe_obs()))
        );
        assert_eq!(
            bits(loaded.disc_logits(&probe_amp())),
            bits(trainer.disc_logits(&probe_amp()))
        );
        // The file is written atomically: no temporary of it is left behind. (Only its own:
        // the other tests of this process write theirs beside it at the same time.)
        let leftovers: Vec<_> = std::fs::read_dir(path.parent().unwrap())
            .unwrap()
            .filter_map(|e| e.ok())
            .filter(|e| {
                e.file_name()
                    .to_string_lossy()
                    .starts_with(".round-trip.ckpt.tmp-")
            })
            .collect();
        assert!(leftovers.is_empty());
    });
}

/// 8 iterations straight, against 4 + checkpoint + load into a fresh environment + 4: the
/// metrics of iterations 5–8 are identical bit for bit, and so are the final networks.
#[test]
fn resumed_run_equals_uninterrupted_run() {
    one_thread(|| {
        let mut straight = Trainer::new(small_config(), PointMass::new(4, 20, 3), 5).unwrap();
        let mut expected = Vec::new();
        for _ in 0..8 {
            expected.push(fingerprint(&straight.iteration().unwrap()));
        }

        let path = temp_path("resume.ckpt");
        let mut first = Trainer::new(small_config(), PointMass::new(4, 20, 3), 5).unwrap();
        let mut got = Vec::new();
        for _ in 0..4 {
            got.push(fingerprint(&first.iteration().unwrap()));
        }
        first.save_checkpoint(&path).unwrap();
        drop(first);
        // A differently seeded environment: its state must come from the checkpoint.
        let mut resumed = Trainer::load_checkpoint(&path, PointMass::new(4, 20, 12345)).unwrap();
        while !resumed.is_done() {
            got.push(fingerprint(&resumed.iteration().unwrap()));
        }
        assert_eq!(got.len(), expected.len());
        for (i, (g, e)) in got.iter().zip(&expected).enumerate() {
            assert_eq!(g, e, "iteration {} differs", i + 1);
        }
        let bits = |v: Vec<f32>| v.into_iter().map(f32::to_bits).collect::<Vec<_>>();
        assert_eq!(
            bits(resumed.mean_actions(&probe_obs())),
            bits(straight.mean_actions(&probe_obs()))
        );
        assert_eq!(
            bits(resumed.disc_logits(&probe_amp())),
            bits(straight.disc_logits(&probe_amp()))
        );
    });
}

#[test]
fn bad_files_are_refused_with_clear_errors() {
    let mut trainer = Trainer::new(small_config(), PointMass::new(4, 20, 3), 5).unwrap();
    trainer.iteration().unwrap();
    let good = temp_path("good.ckpt");
    trainer.save_checkpoint(&good).unwrap();
    let bytes = std::fs::read(&good).unwrap();
    let env = || PointMass::new(4, 20, 3);
    let load = |name: &str, content: &[u8]| {
        let path = temp_path(name);
        std::fs::write(&path, content).unwrap();
        match Trainer::load_checkpoint(&path, env()) {
            Ok(_) => panic!("{name}: a bad checkpoint was accepted"),
            Err(e) => {
                let message = e.to_string();
                assert!(
                    message.contains(name),
                    "{name}: the message names the file: {message}"
                );
                eprintln!("{name}: {message}");
                e
            }
        }
    };

    // A foreign file.
    let e = load("foreign.json", br#"{"not": "a checkpoint"}"#);
    assert!(matches!(e, CheckpointError::NotACheckpoint { .. }), "{e:?}");
    let e = load("empty.ckpt", b"");
    assert!(matches!(e, CheckpointError::NotACheckpoint { .. }), "{e:?}");

    // A flipped byte in the middle, and a truncated file.
    let mut flipped = bytes.clone();
    let mid = flipped.len() / 2;
    flipped[mid] ^= 0x40;
    let e = load("flipped.ckpt", &flipped);
    assert!(matches!(e, CheckpointError::Corrupted { .. }), "{e:?}");
    for cut in [20, 100, bytes.len() - 1] {
        let e = load("truncated.ckpt", &bytes[..cut]);
        assert!(
            matches!(e, CheckpointError::Corrupted { .. }),
            "cut at {cut}: {e:?}"
        );
    }

    // Another format version.
    let mut other_version = bytes.clone();
    other_version[16] = 99;
    let e = load("version.ckpt", &other_version);
    assert!(
        matches!(e, CheckpointError::UnsupportedVersion { found: 99, .. }),
        "{e:?}"
    );

    // A missing file.
    let missing = temp_path("does-not-exist.ckpt");
    let e = Trainer::load_checkpoint(&missing, env()).err().unwrap();
    assert!(matches!(e, CheckpointError::Io { .. }), "{e:?}");

    // An environment of other sizes.
    let e = Trainer::load_checkpoint(&good, PointMass::new(6, 20, 3))
        .err()
        .unwrap();
    assert!(
        matches!(
            e,
            CheckpointError::Mismatch {
                what: "num_envs",
                ..
            }
        ),
        "{e:?}"
    );
    assert!(e.to_string().contains("num_envs = 4"), "{e}");

    // The good file still loads after all that.
    Trainer::load_checkpoint(&good, env()).unwrap();
}
