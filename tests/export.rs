//! `stride export` end to end: a trained jog run (the clip shipped with stride, so no
//! DeepMimic files are needed) exported to ONNX, evaluated from the exported files alone by
//! tract with the same figures as the run's own evaluation, and damaged files refused.

mod support;

use std::path::Path;
use std::process::Output;

use support::{ok, shipped_only, text};

const QUICK: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/quick.toml");

fn stride(root: &Path, args: &[&str]) -> Output {
    shipped_only(root, args)
}

fn refused(out: &Output, says: &str) {
    assert_eq!(out.status.code(), Some(2), "{}", text(&out.stderr));
    assert!(text(&out.stderr).contains(says), "{}", text(&out.stderr));
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn an_exported_policy_evaluates_as_its_run_does_and_damaged_files_are_refused() {
    let root = support::scratch("export", "jog");
    let run = root.join("run");
    let run_s = run.to_str().unwrap();
    ok(&stride(
        &root,
        &[
            "train",
            "--motion",
            "jog",
            "--config",
            QUICK,
            "--iterations",
            "6",
            "--seed",
            "1",
            "--threads",
            "1",
            "--out",
            run_s,
        ],
    ));
    ok(&stride(
        &root,
        &["export", run_s, "--with-disc", "--with-value"],
    ));
    let onnx = run.join("policy.onnx");
    let contract_path = run.join("policy.json");
    for file in [&onnx, &contract_path, &run.join("policy-disc.onnx")] {
        assert!(file.is_file(), "{} missing", file.display());
    }
    let contract = json(&contract_path);
    assert_eq!(contract["observation"].as_array().unwrap().len(), 229);
    assert_eq!(contract["observation"][0]["name"], "root.height");
    assert_eq!(contract["action"]["entries"].as_array().unwrap().len(), 28);
    assert_eq!(contract["action"]["offset"], "reference");
    assert_eq!(contract["control_hz"], 30.0);
    assert_eq!(contract["policy"]["outputs"][1], "value");
    assert!(
        contract["config_toml"]
            .as_str()
            .unwrap()
            .contains("[train]")
    );

    // The run's own evaluation, and the exported files' through tract.
    let episodes = ["--episodes", "4"];
    ok(&stride(&root, &[&["eval", run_s][..], &episodes].concat()));
    let onnx_s = onnx.to_str().unwrap();
    ok(&stride(
        &root,
        &[&["eval", "--policy", onnx_s][..], &episodes].concat(),
    ));
    let (own, exported) = (
        json(&run.join("eval.json")),
        json(&run.join("policy-eval.json")),
    );
    assert_eq!(own["falls"], exported["falls"]);
    assert_eq!(own["episodes"], exported["episodes"]);
    assert_eq!(own["episode_length"], exported["episode_length"]);
    let close = |key: &str, tolerance: f64| {
        let (a, b) = (own[key].as_f64().unwrap(), exported[key].as_f64().unwrap());
        assert!((a - b).abs() <= tolerance, "{key}: run {a}, exported {b}");
    };
    close("pose_error", 1e-4);
    close("disc_reward", 1e-4);
    close("distance_m", 1e-3);
    // Random starts too, and on another motion than the one it trained on: the contract
    // carries the configuration, the clip comes from --motion.
    ok(&stride(
        &root,
        &[
            "eval",
            "--policy",
            onnx_s,
            "--episodes",
            "2",
            "--phase",
            "random",
            "--motion",
            "jog",
        ],
    ));
    assert!(run.join("policy-eval-random.json").is_file());

    // A policy whose bytes are not the contract's.
    let good = std::fs::read(&onnx).unwrap();
    let mut bad = good.clone();
    let last = bad.len() - 1;
    bad[last] ^= 0x40;
    std::fs::write(&onnx, &bad).unwrap();
    refused(
        &stride(&root, &["eval", "--policy", onnx_s]),
        "its sha256 is",
    );
    // A contract of another observation layout.
    std::fs::write(&onnx, &good).unwrap();
    let original = std::fs::read_to_string(&contract_path).unwrap();
    let mut other = contract.clone();
    other["observation"][1]["name"] = "neck.position_from_root.x".into();
    std::fs::write(&contract_path, other.to_string()).unwrap();
    refused(
        &stride(&root, &["eval", "--policy", onnx_s]),
        "observation 1 is `neck.position_from_root.x`",
    );
    // Not an ONNX file, though the contract's hash says it is the one.
    let garbage = b"this is not a protobuf of an ONNX model".to_vec();
    std::fs::write(&onnx, &garbage).unwrap();
    let mut rehashed = contract.clone();
    rehashed["policy"]["sha256"] = sha256_hex(&garbage).into();
    std::fs::write(&contract_path, rehashed.to_string()).unwrap();
    refused(
        &stride(&root, &["eval", "--policy", onnx_s]),
        "not an ONNX graph tract can run",
    );
    // No contract.
    std::fs::write(&onnx, &good).unwrap();
    std::fs::remove_file(&contract_path).unwrap();
    refused(&stride(&root, &["eval", "--policy", onnx_s]), "policy.json");
    std::fs::write(&contract_path, original).unwrap();
    // Export refuses a file name that is not .onnx.
    refused(
        &stride(
            &root,
            &[
                "export",
                run_s,
                "--out",
                root.join("p.bin").to_str().unwrap(),
            ],
        ),
        "must end in .onnx",
    );
    std::fs::remove_dir_all(root).unwrap();
}

fn sha256_hex(bytes: &[u8]) -> String {
    use sha2::Digest;
    sha2::Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}
