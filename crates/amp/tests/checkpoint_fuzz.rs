//! The checkpoint reader survives generated files: random bytes and mutated checkpoints —
//! half of them with the checksum made right again, so the damage reaches the sections, the
//! trainer state and the network records — never panic or hang, and every refusal names the
//! file. Counts: `STRIDE_FUZZ_CASES` (see sim's `tests/common/fuzz.rs`).

mod common;
#[path = "../../sim/tests/common/fuzz.rs"]
mod fuzz;

use amp::{Budget, TrainConfig, Trainer};
use common::{PointMass, toy_config};

/// FNV-1a 64, the checkpoint's checksum (its last 8 bytes cover everything before them).
fn fnv1a(bytes: &[u8]) -> u64 {
    let mut hash: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        hash ^= u64::from(b);
        hash = hash.wrapping_mul(0x0000_0100_0000_01b3);
    }
    hash
}

#[test]
fn fuzz_checkpoints_never_panic_and_name_the_file() {
    let config = TrainConfig {
        budget: Budget::Iterations(4),
        steps_per_env: 8,
        actor_hidden: vec![8],
        critic_hidden: vec![8],
        disc_hidden: vec![8],
        minibatch_size: 16,
        disc_minibatch_size: 8,
        replay_capacity: 32,
        ..toy_config()
    };
    let mut trainer = Trainer::new(config, PointMass::new(2, 10, 1), 3).unwrap();
    trainer.iteration().unwrap();
    let dir = std::env::temp_dir().join(format!("amp-ckpt-fuzz-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let good = dir.join("good.ckpt");
    trainer.save_checkpoint(&good).unwrap();
    let seed = std::fs::read(&good).unwrap();
    // Every case is written to this one file and loaded from it.
    let path = dir.join("fuzz.ckpt");
    fuzz::survive("checkpoint", 4, &[&seed], &[], |bytes| {
        let mut bytes = bytes.to_vec();
        let n = bytes.len();
        if n > 24 && bytes[n / 2] % 2 == 0 {
            let sum = fnv1a(&bytes[..n - 8]);
            bytes[n - 8..].copy_from_slice(&sum.to_le_bytes());
        }
        std::fs::write(&path, &bytes).unwrap();
        if let Err(e) = Trainer::load_checkpoint(&path, PointMass::new(2, 10, 1)) {
            assert!(e.to_string().contains("fuzz.ckpt"), "{e}");
        }
    });
    std::fs::remove_dir_all(dir).unwrap();
}
