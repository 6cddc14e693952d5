//! Shared by the integration tests: where DeepMimic's data is.

#![allow(dead_code)]

use std::path::PathBuf;

/// DeepMimic's data folder: `STRIDE_DEEPMIMIC_DATA`, else `shared/data/deepmimic` beside the
/// checkout (or beside any folder above it). `None` (the test then says it skipped) only outside CI: under `CI` a missing
/// folder fails the test, so CI cannot pass without reading the clips.
pub fn deepmimic_dir() -> Option<PathBuf> {
    let dir = match std::env::var_os("STRIDE_DEEPMIMIC_DATA") {
        Some(dir) => PathBuf::from(dir),
        None => {
            let manifest = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
            let beside = |dir: &std::path::Path| dir.join("shared/data/deepmimic");
            manifest
                .ancestors()
                .map(beside)
                .find(|d| d.is_dir())
                .unwrap_or_else(|| beside(&manifest))
        }
    };
    if dir.join("motions").is_dir() {
        return Some(dir);
    }
    assert!(
        std::env::var_os("CI").is_none(),
        "DeepMimic's data not found at {} (set STRIDE_DEEPMIMIC_DATA)",
        dir.display()
    );
    eprintln!("skipped: DeepMimic's data not found (set STRIDE_DEEPMIMIC_DATA)");
    None
}

/// The path of DeepMimic's clip `humanoid3d_<name>.txt`.
pub fn clip_path(name: &str) -> Option<PathBuf> {
    deepmimic_dir().map(|d| d.join("motions").join(format!("humanoid3d_{name}.txt")))
}
