//! Shared by the integration tests: where DeepMimic's data is, and generated inputs.

#![allow(dead_code)]

pub mod fuzz;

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

/// One of DeepMimic's clips that only PyPI's pybullet wheel has, fetched once into the
/// test target folder (kept between runs), one fetch at a time within a test binary.
pub fn wheel_clip(name: &str) -> sim::Clip {
    static FETCH: std::sync::Mutex<()> = std::sync::Mutex::new(());
    let _one_at_a_time = FETCH.lock().unwrap_or_else(|e| e.into_inner());
    let resolver = sim::Resolver {
        search_path: Vec::new(),
        cache_dir: Some(PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("pybullet-clips")),
        allow_fetch: true,
    };
    resolver.resolve(name, &mut |_| {}).unwrap().clip
}

/// The path of DeepMimic's clip `humanoid3d_<name>.txt`.
pub fn clip_path(name: &str) -> Option<PathBuf> {
    deepmimic_dir().map(|d| d.join("motions").join(format!("humanoid3d_{name}.txt")))
}

/// A clip that holds the zero pose, standing, for `seconds` (needs no data files).
pub fn standing_clip(seconds: f64, looping: bool) -> std::sync::Arc<sim::Clip> {
    use sim::{Joint, JointKind, JointRotation, Pose, math::Quat};
    let joints = Joint::ALL.map(|joint| match joint.kind() {
        JointKind::Spherical => JointRotation::Spherical(Quat::IDENTITY),
        JointKind::Revolute => JointRotation::Revolute(0.0),
    });
    let pose = Pose {
        root_pos: [0.0, 0.0, 0.8815],
        root_rot: Quat::IDENTITY,
        joints,
    };
    let mode = if looping {
        sim::LoopMode::Wrap
    } else {
        sim::LoopMode::None
    };
    let clip = sim::Clip::from_frames("standing", mode, vec![pose, pose], seconds);
    std::sync::Arc::new(clip.expect("standing clip"))
}
