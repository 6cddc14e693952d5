//! Shared by the CLI tests that need DeepMimic's clips: running the built binary with them.

#![allow(dead_code)]

#[path = "../../crates/sim/tests/common/mod.rs"]
pub mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Runs stride with DeepMimic's clips on `STRIDE_MOTION_PATH` and an empty cache that is never
/// filled, so nothing is downloaded and only the search path counts. `None` where the clips are
/// not found (outside CI; see [`common::deepmimic_dir`]).
pub fn stride(args: &[&str]) -> Option<Output> {
    let motions = common::deepmimic_dir()?.join("motions");
    Some(
        Command::new(env!("CARGO_BIN_EXE_stride"))
            .args(args)
            .env("STRIDE_MOTION_PATH", motions)
            .env("STRIDE_OFFLINE", "1")
            .env(
                "STRIDE_CACHE_DIR",
                std::env::temp_dir().join("stride-test-empty-cache"),
            )
            .output()
            .unwrap(),
    )
}

/// Output bytes as text.
pub fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

/// Asserts that no line of `stderr` that stride printed as an error says a clause twice: the
/// `: `-separated parts of a message, outermost first, are each said once.
pub fn assert_said_once(stderr: &str) {
    for line in stderr.lines() {
        let Some(message) = line.strip_prefix("stride: ") else {
            continue;
        };
        let clauses: Vec<&str> = message.split(": ").map(str::trim).collect();
        for (i, clause) in clauses.iter().enumerate() {
            assert!(
                clause.len() < 4 || !clauses[i + 1..].contains(clause),
                "`{clause}` is said twice in: {line}"
            );
        }
    }
}

/// An empty scratch folder of this test process: `stride-SUITE-NAME-PID` in the temp folder.
pub fn scratch(suite: &str, name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("stride-{suite}-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// stride run in `root` with only the clips shipped with it (jog): no search path, no cache,
/// no network, so nothing is downloaded and DeepMimic's files are not needed.
pub fn shipped_only(root: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_stride"))
        .args(args)
        .current_dir(root)
        .env_remove("STRIDE_MOTION_PATH")
        .env("STRIDE_OFFLINE", "1")
        .env("STRIDE_CACHE_DIR", root.join("no-cache"))
        .output()
        .unwrap()
}

/// Asserts that stride succeeded, showing what it printed where it did not.
pub fn ok(out: &Output) {
    assert!(
        out.status.success(),
        "exit {:?}\nstdout:\n{}\nstderr:\n{}",
        out.status,
        text(&out.stdout),
        text(&out.stderr)
    );
}
