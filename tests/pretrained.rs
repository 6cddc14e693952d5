//! The policies shipped in assets/policies: each is drawn for a second and evaluated from the
//! clip's start through `--policy pretrained`, and must stand (no falls) at the pose error its
//! model card states, within 0.01 rad — so a change to the environment or the observation that
//! breaks them fails here. Jog's clip ships with stride; walk and run need DeepMimic's clips
//! (`STRIDE_MOTION_PATH`, set by CI) and are skipped without them.

mod support;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use support::text;

fn scratch() -> PathBuf {
    let dir = std::env::temp_dir().join(format!("stride-pretrained-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The model card's pose error for `motion`: its table's "pose error (rad)" column.
fn card_pose_error(motion: &str) -> f64 {
    let card = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/assets/policies/README.md"
    ))
    .unwrap();
    let cells = |line: &str| -> Vec<String> {
        line.trim()
            .trim_matches('|')
            .split('|')
            .map(|c| c.trim().to_owned())
            .collect()
    };
    let header = card
        .lines()
        .find(|l| l.starts_with("| motion"))
        .expect("the card's table");
    let column = cells(header)
        .iter()
        .position(|c| c == "pose error (rad)")
        .expect("a pose error column");
    let row = card
        .lines()
        .find(|l| l.starts_with(&format!("| {motion} ")))
        .unwrap_or_else(|| panic!("no row for {motion}"));
    cells(row)[column].parse().unwrap()
}

/// `stride ARGS` in `dir`: with DeepMimic's clips where the test environment has them, else
/// with only the shipped clip (`None` for a motion that needs more).
fn stride(dir: &Path, motion: &str, args: &[&str]) -> Option<Output> {
    let mut command = Command::new(env!("CARGO_BIN_EXE_stride"));
    command
        .args(args)
        .current_dir(dir)
        .env("STRIDE_OFFLINE", "1")
        .env("STRIDE_CACHE_DIR", dir.join("no-cache"));
    match support::common::deepmimic_dir() {
        Some(data) => {
            command.env("STRIDE_MOTION_PATH", data.join("motions"));
        }
        None if motion == "jog" => {
            command.env_remove("STRIDE_MOTION_PATH");
        }
        None => return None,
    }
    Some(command.output().unwrap())
}

#[test]
fn every_shipped_policy_stands_at_its_cards_pose_error() {
    let dir = scratch();
    for motion in ["walk", "jog", "run"] {
        let Some(out) = stride(
            &dir,
            motion,
            &[
                "eval",
                "--policy",
                "pretrained",
                "--motion",
                motion,
                "--episodes",
                "10",
            ],
        ) else {
            eprintln!("skipped {motion}: DeepMimic's clips are not here");
            continue;
        };
        assert!(out.status.success(), "{motion}: {}", text(&out.stderr));
        let eval: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(dir.join(format!("pretrained-{motion}-eval.json"))).unwrap(),
        )
        .unwrap();
        assert_eq!(eval["episodes"], 10, "{motion}");
        assert_eq!(eval["falls"], 0, "{motion} fell: {eval}");
        let pose = eval["pose_error"].as_f64().unwrap();
        let card = card_pose_error(motion);
        assert!(
            pose <= card + 0.01,
            "{motion}: pose error {pose:.4} rad, the card says {card:.4}"
        );
        // Drawn for a second (where this machine has offscreen GL; CI requires it).
        let picture = format!("{motion}.png");
        let out = stride(
            &dir,
            motion,
            &[
                "render",
                motion,
                "--policy",
                "pretrained",
                "--seconds",
                "1",
                "--size",
                "160x90",
                "--frames",
                "2",
                "--out",
                &picture,
            ],
        )
        .unwrap();
        let stderr = text(&out.stderr);
        if !out.status.success() && stderr.contains("offscreen rendering is not available") {
            assert!(std::env::var_os("STRIDE_REQUIRE_GL").is_none(), "{stderr}");
            continue;
        }
        assert!(out.status.success(), "{motion}: {stderr}");
        assert!(stderr.contains("assets/policies"), "{stderr}");
        let png = std::fs::read(dir.join(&picture)).unwrap();
        assert_eq!(&png[1..4], b"PNG");
    }
    std::fs::remove_dir_all(dir).unwrap();
}
