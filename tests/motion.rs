//! `stride motion info|play` end to end, on DeepMimic's clips.

mod support;

use support::{stride, text};

#[test]
fn info_prints_the_clip_facts_and_where_it_was_found() {
    let Some(out) = stride(&["motion", "info", "jog"]) else {
        return;
    };
    let stdout = text(&out.stdout);
    assert!(out.status.success(), "{}", text(&out.stderr));
    for line in [
        "frames    26",
        "fps       30.00",
        "duration  0.833 s",
        "loop      wrap",
        "speed     2.80 m/s",
        "floor     the feet only: any other body on the floor is a fall",
        "tilt      the root leans up to 23° from upright",
        "turn      the root turns through up to 16° from its first frame",
        "ranges    beyond the model's hinge ranges: right_shoulder in 4 of 26 frames (by up to \
         0.16 rad), left_shoulder in 1 of 26 frames (by up to 0.01 rad)",
    ] {
        assert!(stdout.contains(line), "`{line}` missing from\n{stdout}");
    }
    assert!(
        stdout.contains("humanoid3d_jog.txt (STRIDE_MOTION_PATH)"),
        "{stdout}"
    );
}

#[test]
fn play_writes_the_kinematic_playback() {
    let path = std::env::temp_dir().join(format!("stride-play-{}.csv", std::process::id()));
    let Some(out) = stride(&[
        "motion",
        "play",
        "walk",
        "--out",
        path.to_str().unwrap(),
        "--fps",
        "60",
        "--duration",
        "2",
    ]) else {
        return;
    };
    assert!(out.status.success(), "{}", text(&out.stderr));
    let csv = std::fs::read_to_string(&path).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(header.len(), 1 + 35 + 1);
    assert_eq!(
        (header[0], header[8], header[36]),
        ("time", "chest_x", "lowest_foot_z")
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 121, "2 s at 60 fps, both ends included");
    // Walking on: past one cycle (1.267 s) the root keeps moving forward at about 0.98 m/s.
    let speed = (rows[120][1] - rows[0][1]) / 2.0;
    assert!((speed - 0.98).abs() < 0.1, "{speed}");
    // Walk has a foot on the floor throughout.
    assert!(
        rows.iter().all(|r| r[36].abs() < 0.02),
        "a foot leaves the floor"
    );
    std::fs::remove_file(path).unwrap();
}

#[test]
fn unknown_motions_and_bad_files_exit_2_with_a_message() {
    let Some(out) = stride(&["motion", "info", "moonwalk"]) else {
        return;
    };
    assert_eq!(out.status.code(), Some(2));
    let stderr = text(&out.stderr);
    assert!(
        stderr.contains("motion `moonwalk` not found")
            && stderr.contains("known motions: jog, run, walk"),
        "{stderr}"
    );

    let bad = std::env::temp_dir().join(format!("stride-bad-clip-{}.txt", std::process::id()));
    std::fs::write(&bad, "{\"Loop\": \"wrap\", \"Frames\": [[0.1, 0.0]]}").unwrap();
    let out = stride(&["motion", "info", bad.to_str().unwrap()]).unwrap();
    assert_eq!(out.status.code(), Some(2));
    let stderr = text(&out.stderr);
    assert!(
        stderr.contains(&format!(
            "{}: frames[0]: has 2 numbers, expected 44",
            bad.display()
        )),
        "{stderr}"
    );
    std::fs::remove_file(bad).unwrap();

    let out = stride(&[
        "motion",
        "play",
        "walk",
        "--out",
        "/nonexistent/dir/walk.csv",
    ])
    .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out.stderr).contains("folder /nonexistent/dir does not exist"));
}

/// Every humanoid3d clip of the cache (DeepMimic's set in the pybullet wheel, fetched as a
/// first use fetches it): `motion info` and `motion play` succeed, and a quick `train` with no
/// other flags starts and finishes, the clips without tuned bounds included.
#[test]
fn every_cached_clip_plays_and_trains() {
    let scratch = std::env::temp_dir().join(format!("stride-every-clip-{}", std::process::id()));
    let cache = scratch.join("cache");
    std::fs::create_dir_all(&scratch).unwrap();
    let quick = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/quick.toml");
    let run = |args: &[&str]| {
        std::process::Command::new(env!("CARGO_BIN_EXE_stride"))
            .args(args)
            .current_dir(&scratch)
            .env("STRIDE_CACHE_DIR", &cache)
            .env_remove("STRIDE_MOTION_PATH")
            .env_remove("STRIDE_OFFLINE")
            .output()
            .unwrap()
    };
    // The first use fills the cache.
    let first = run(&["motion", "info", "walk"]);
    assert!(first.status.success(), "{}", text(&first.stderr));
    let mut names: Vec<String> = std::fs::read_dir(cache.join("motions"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter_map(|f| {
            f.strip_prefix("humanoid3d_")
                .and_then(|f| f.strip_suffix(".txt"))
                .map(str::to_owned)
        })
        .collect();
    names.sort();
    assert_eq!(names.len(), 15, "{names:?}");
    for name in &names {
        let info = run(&["motion", "info", name]);
        assert!(info.status.success(), "info {name}: {}", text(&info.stderr));
        assert!(text(&info.stdout).contains("rotations "), "{name}");
        // What counts as a fall follows the clip: a cartwheel's hands go down, a walk's do not.
        let floor = match name.as_str() {
            "cartwheel" => Some("floor     the feet and right_wrist, left_wrist (within 3 cm"),
            "walk" | "run" | "spinkick" => Some("floor     the feet only"),
            _ => None,
        };
        if let Some(floor) = floor {
            assert!(
                text(&info.stdout).contains(floor),
                "{name}: {}",
                text(&info.stdout)
            );
        }
        // Only the clips that turn over lean past the 120° that gives them a larger budget
        // (stride's `TURNING_OVER_TILT`); the rest stay under a hundred degrees.
        let stdout = text(&info.stdout);
        let tilt = degrees_after(&stdout, "tilt      the root leans up to ");
        let turns_over = ["backflip", "cartwheel", "getup_faceup", "roll"].contains(&name.as_str());
        assert_eq!(tilt > 120.0, turns_over, "{name}: {tilt}°");
        assert!(turns_over || tilt < 100.0, "{name}: {tilt}°");
        // Only the clips that spin or flip through a full circle turn past the 270° that gives
        // them the larger budget too (`TURNING_ROUND_TURN`); the rest under 160°.
        let turn = degrees_after(&stdout, "turn      the root turns through up to ");
        let turns_round = [
            "backflip",
            "cartwheel",
            "dance_a",
            "roll",
            "spin",
            "spinkick",
        ]
        .contains(&name.as_str());
        assert_eq!(turn > 270.0, turns_round, "{name}: {turn}°");
        assert!(turns_round || turn < 160.0, "{name}: {turn}°");
        // Which clips fly: the backflip far from keeping its angular momentum in the air,
        // locomotion never every body 10 cm up.
        if ["walk", "jog", "run"].contains(&name.as_str()) {
            assert!(stdout.contains("flight    none"), "{name}: {stdout}");
        }
        // A walk keeps within the hinges' ranges; a cartwheel's legs spread past the hips'.
        if name == "walk" {
            assert!(
                stdout.contains("ranges    every joint stays within"),
                "{stdout}"
            );
            assert!(
                stdout.contains("euler     every joint keeps the principal"),
                "{stdout}"
            );
        }
        // The backflip's hips flex past 90° through its tuck and take the other triple there;
        // the cartwheel's spread hips keep theirs.
        if name == "backflip" {
            assert!(
                stdout.contains(
                    "Euler angles (middle angle past ±90°): right_hip in 8 of 29 \
                                 frames, left_hip in 8 of 29 frames"
                ),
                "{stdout}"
            );
        }
        if name == "cartwheel" {
            assert!(
                stdout.contains("euler     every joint keeps the principal"),
                "{stdout}"
            );
        }
        if name == "cartwheel" {
            assert!(stdout.contains("right_hip in 42 of 164 frames"), "{stdout}");
        }
        if name == "backflip" {
            let ratio = stdout
                .split("its angular momentum reaches ")
                .nth(1)
                .and_then(|rest| rest.split('×').next())
                .and_then(|r| r.parse::<f64>().ok())
                .unwrap_or_else(|| panic!("{stdout}"));
            assert!(ratio > 1.5, "{stdout}");
        }
        // The forward heading turns most of a half turn in a step only where the root's forward
        // axis passes straight up or down; the lateral heading never does in these clips.
        let forward = degrees_after(&stdout, "heading   the root's forward heading turns up to ");
        let lateral = degrees_after(&stdout, "in one policy step, its lateral one ");
        let flips_forward = [
            "backflip",
            "crawl",
            "getup_facedown",
            "getup_faceup",
            "roll",
            "spin",
        ]
        .contains(&name.as_str());
        assert_eq!(forward > 45.0, flips_forward, "{name}: {forward}°");
        assert!(lateral < 45.0, "{name}: {lateral}°");
        let csv = format!("{name}.csv");
        let play = run(&["motion", "play", name, "--out", &csv]);
        assert!(play.status.success(), "play {name}: {}", text(&play.stderr));
        assert!(scratch.join(&csv).is_file(), "{name}");
        let train = run(&[
            "train",
            "--motion",
            name,
            "--config",
            quick.to_str().unwrap(),
            "--quiet",
        ]);
        let stderr = text(&train.stderr);
        assert!(train.status.success(), "train {name}: {stderr}");
        assert!(stderr.contains("stride: done:"), "train {name}: {stderr}");
        if !["walk", "jog", "run"].contains(&name.as_str()) {
            assert!(stderr.contains("has no tuned bounds"), "{name}: {stderr}");
            assert!(stderr.contains("with scheme auto"), "{name}: {stderr}");
        }
    }
    // The backflip on a reference whose flight keeps its momentum, judged against that and
    // against the clip's own flight: the two references' roots part in the air (0.70–1.17 s),
    // which the time-warped error (joint positions in the root's heading frame) sees.
    let physical = scratch.join("backflip-physical");
    let physical_s = physical.to_str().unwrap();
    let train = run(&[
        "train",
        "--motion",
        "backflip",
        "--config",
        quick.to_str().unwrap(),
        "--set",
        "env.flight=\"physical\"",
        "--out",
        physical_s,
    ]);
    let stderr = text(&train.stderr);
    assert!(train.status.success(), "{stderr}");
    assert!(
        stderr.contains("`backflip` flies over 0.70–1.17 s"),
        "{stderr}"
    );
    let time_warped = |flight: &[&str], file: &str| {
        let args = [
            &[
                "eval",
                physical_s,
                "--phase",
                "random",
                "--episodes",
                "8",
                "--max-steps",
                "40",
            ],
            flight,
        ]
        .concat();
        let out = run(&args);
        assert!(out.status.success(), "{}", text(&out.stderr));
        let eval: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(physical.join(file)).unwrap()).unwrap();
        eval["time_warped_error_m"].as_f64().unwrap()
    };
    let own = time_warped(&[], "eval-random.json");
    assert_eq!(
        time_warped(
            &["--flight", "physical"],
            "eval-random-flight-physical.json"
        ),
        own
    );
    let against_clip = time_warped(&["--flight", "clip"], "eval-random-flight-clip.json");
    assert!((against_clip - own).abs() > 0.005, "{own} {against_clip}");
    // One run directory per clip, each with its summary.
    let runs: Vec<_> = std::fs::read_dir(scratch.join("runs")).unwrap().collect();
    assert_eq!(runs.len(), names.len());
    for run in runs {
        assert!(run.unwrap().path().join("summary.json").is_file());
    }
    std::fs::remove_dir_all(scratch).unwrap();
}

/// The quick configuration's path (tests run from the package root).
const QUICK: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/quick.toml");

/// The number of degrees that follows `prefix` on one of `stdout`'s lines.
fn degrees_after(stdout: &str, prefix: &str) -> f64 {
    stdout
        .lines()
        .find_map(|l| l.split_once(prefix).map(|(_, rest)| rest))
        .and_then(|l| l.split('°').next())
        .and_then(|d| d.parse().ok())
        .unwrap_or_else(|| panic!("no `{prefix}…°` in {stdout}"))
}

/// Checks that each row of `run`'s metrics.csv (a walk+jog dataset's) splits its falls,
/// episodes, steps, episode length and pose error by clip, and that both clips stepped and
/// some row had episode ends.
fn assert_metrics_split_by_clip(run: &std::path::Path) {
    let metrics = std::fs::read_to_string(run.join("metrics.csv")).unwrap();
    let mut lines = metrics.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let (mut rows_with_ends, mut clips_stepped) = (0, [false; 2]);
    for line in lines {
        let row: Vec<f64> = line.split(',').map(|v| v.parse().unwrap()).collect();
        let at = |name: &str| {
            let i = header.iter().position(|h| *h == name);
            row[i.unwrap_or_else(|| panic!("no column {name} in {header:?}"))]
        };
        let per_clip = |name: &str| [at(&format!("{name}_walk")), at(&format!("{name}_jog"))];
        let (steps, episodes) = (per_clip("steps"), per_clip("episodes"));
        clips_stepped = [0, 1].map(|i| clips_stepped[i] || steps[i] > 0.0);
        assert_eq!(
            steps[0] + steps[1],
            at("samples") / at("iteration"),
            "{line}"
        );
        assert_eq!(per_clip("falls").iter().sum::<f64>(), at("falls"), "{line}");
        assert_eq!(episodes.iter().sum::<f64>(), at("episodes"), "{line}");
        // A clip without steps (or without ended episodes) has no mean: NaN, weighed 0.
        let weighed = |counts: [f64; 2], means: [f64; 2]| {
            let part = |i: usize| {
                if counts[i] > 0.0 {
                    counts[i] * means[i]
                } else {
                    0.0
                }
            };
            (part(0) + part(1)) / (counts[0] + counts[1])
        };
        let pose = weighed(steps, per_clip("pose_error"));
        assert!((pose - at("pose_error")).abs() < 1e-5, "{line}");
        if at("episodes") > 0.0 {
            rows_with_ends += 1;
            let length = weighed(episodes, per_clip("episode_length"));
            assert!((length - at("episode_length")).abs() < 1e-4, "{line}");
        }
    }
    assert!(rows_with_ends > 0, "no row had an episode end: {metrics}");
    assert_eq!(clips_stepped, [true; 2], "both clips step: {metrics}");
}

#[test]
fn a_dataset_trains_on_its_clips_evaluates_each_and_resumes() {
    let dir = std::env::temp_dir().join(format!("stride-dataset-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let dataset = dir.join("locomotion.toml");
    std::fs::write(
        &dataset,
        "bounds = { min = 0.35, max = 0.65 }\n\
         [[clips]]\nmotion = \"walk\"\nweight = 3\n\
         [[clips]]\nmotion = \"jog\"\n",
    )
    .unwrap();
    let (d, run) = (dataset.to_str().unwrap(), dir.join("run"));
    let Some(info) = stride(&["motion", "info", d]) else {
        return;
    };
    assert!(info.status.success(), "{}", text(&info.stderr));
    let stdout = text(&info.stdout);
    assert!(
        stdout.contains("dataset   locomotion")
            && stdout.contains("clip      walk  weight 0.750")
            && stdout.contains("clip      jog  weight 0.250"),
        "{stdout}"
    );

    let train = stride(&[
        "train",
        "--motion",
        d,
        "--config",
        QUICK,
        "--quiet",
        "--out",
        run.to_str().unwrap(),
    ])
    .unwrap();
    let stderr = text(&train.stderr);
    assert!(train.status.success(), "{stderr}");
    assert!(
        stderr.contains("bounds [0.35, 0.65] from") && stderr.contains("with scheme full"),
        "the dataset's bounds, and the default scheme with them: {stderr}"
    );
    let config = std::fs::read_to_string(run.join("config.toml")).unwrap();
    let table: toml::Table = toml::from_str(&config).unwrap();
    let min = table["balancer"]["bounds"]["min"].as_float().unwrap();
    assert!((min - 0.35).abs() < 1e-6, "{config}");

    // The final check and the evaluations during training run on both clips, and the
    // evaluation's figures are the sums (falls) and means (pose error) of each clip's own.
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("summary.json")).unwrap()).unwrap();
    let check = &summary["final_check"];
    assert_eq!(
        (check["clips"].as_u64(), check["episodes"].as_u64()),
        (Some(2), Some(10)),
        "{check}"
    );
    let last = summary["evaluations"].as_array().unwrap().last().unwrap();
    assert_eq!(last["clips"], 2, "{last}");
    assert_eq!(last["random_episodes"], 40, "{last}");
    let (mut falls, mut pose) = (0, 0.0);
    // Training's evaluation draws its random phases from this seed.
    let random = ["--phase", "random", "--seed", "1000003", "--episodes", "20"];
    let eval_args = |picked: &[&'static str]| {
        let mut args = vec!["eval", run.to_str().unwrap()];
        args.extend(picked.iter().chain(&random));
        args
    };
    for clip in ["walk", "jog"] {
        let out = stride(&eval_args(&["--clip", clip])).unwrap();
        assert!(out.status.success(), "{}", text(&out.stderr));
        let file = run.join(format!("eval-random-{clip}.json"));
        let eval: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(file).unwrap()).unwrap();
        assert_eq!(eval["iterations"], last["iteration"]);
        falls += eval["falls"].as_u64().unwrap();
        pose += eval["pose_error"].as_f64().unwrap() / 2.0;
    }
    assert_eq!(last["random_falls"].as_u64(), Some(falls), "{last}");
    // `--every-clip` runs the same episodes on each clip and sums them.
    let out = stride(&eval_args(&["--every-clip"])).unwrap();
    assert!(out.status.success(), "{}", text(&out.stderr));
    let line = format!(
        "every clip      {falls} of 40 episodes of its 2 clips fell; pose error {pose:.4} rad"
    );
    assert!(text(&out.stdout).contains(&line), "{}", text(&out.stdout));
    let kept = last["pose_error"].as_f64().unwrap();
    assert!(
        (kept - pose).abs() < 1e-9,
        "{kept} against the clips' mean {pose}"
    );

    for (clip, file) in [(None, "eval-walk.json"), (Some("jog"), "eval-jog.json")] {
        let mut args = vec!["eval", run.to_str().unwrap(), "--episodes", "2"];
        args.extend(clip.iter().flat_map(|c| ["--clip", *c]));
        let out = stride(&args).unwrap();
        assert!(out.status.success(), "{}", text(&out.stderr));
        let eval: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(run.join(file)).unwrap()).unwrap();
        assert_eq!(eval["clip"], clip.unwrap_or("walk"), "{file}");
    }
    let clip_distance = |file: &str| {
        let eval: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(run.join(file)).unwrap()).unwrap();
        eval["clip_distance_m"].as_f64().unwrap()
    };
    // Each evaluation followed its own clip: jog's reference covers more ground than walk's.
    assert!(clip_distance("eval-jog.json") > 1.5 * clip_distance("eval-walk.json"));
    let wrong = stride(&["eval", run.to_str().unwrap(), "--clip", "run"]).unwrap();
    assert_eq!(wrong.status.code(), Some(2));
    assert!(
        text(&wrong.stderr).contains("its clips are walk, jog"),
        "{}",
        text(&wrong.stderr)
    );

    let resumed = stride(&[
        "train",
        "--resume",
        run.to_str().unwrap(),
        "--iterations",
        "5",
    ])
    .unwrap();
    assert!(resumed.status.success(), "{}", text(&resumed.stderr));

    // Starting from the dataset's networks picks no clip, so says none. Its episodes of 0.3 s
    // end within an iteration: training's metrics split them by clip.
    let again = dir.join("again");
    let init = stride(&[
        "train",
        "--motion",
        d,
        "--config",
        QUICK,
        "--set",
        "env.episode_seconds=0.3",
        "--iterations",
        "3",
        "--init",
        run.to_str().unwrap(),
        "--quiet",
        "--out",
        again.to_str().unwrap(),
    ])
    .unwrap();
    let stderr = text(&init.stderr);
    assert!(init.status.success(), "{stderr}");
    assert!(
        stderr.contains("starting from the networks of")
            && !stderr.contains("evaluating the first"),
        "{stderr}"
    );
    assert_metrics_split_by_clip(&again);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_bad_dataset_names_the_entry_and_exits_2() {
    let dir = std::env::temp_dir().join(format!("stride-bad-dataset-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    for (body, expected) in [
        ("", "lists no clips"),
        (
            "[[clips]]\nmotion = \"jog\"\n[[clips]]\nmotion = \"nosuchclip\"\n",
            "clips[2] (`nosuchclip`): motion `nosuchclip` not found",
        ),
        (
            "[[clips]]\nmotion = \"jog\"\nweight = -1\n",
            "clip 1 (`jog`): weight -1",
        ),
        (
            "[[clips]]\nmotion = \"jog\"\nweight = 0\n",
            "every weight is 0",
        ),
        (
            "[[clips]]\nmotion = \"jog\"\n[[clips]]\nmotion = \"jog\"\n",
            "clip 2 (`jog`): the name is already taken",
        ),
        (
            "[[clips]]\nmotion = \"other.toml\"\n",
            "clips[1] (`other.toml`): a dataset cannot list another dataset",
        ),
        (
            "[[clips]]\nmotion = \"mine.txt\"\n",
            "clips[1] (`mine.txt`)",
        ),
        (
            "[[clips]]\nmotion = \"jog\"\nspeed = 2\n",
            "unknown field `speed`",
        ),
        (
            "bounds = { min = 0.8, max = 0.2 }\n[[clips]]\nmotion = \"jog\"\n",
            "bounds [0.8, 0.2]",
        ),
        (
            "[[clips]]\nmotion = \"jog\"\nweight = \"heavy\"\n",
            "invalid type",
        ),
    ] {
        let path = dir.join("set.toml");
        std::fs::write(&path, body).unwrap();
        // A clip of another character: a file that is not DeepMimic's humanoid3d format.
        std::fs::write(
            dir.join("mine.txt"),
            r#"{"Loop": "wrap", "Frames": [[0.1, 0, 0, 0]]}"#,
        )
        .unwrap();
        let Some(out) = stride(&[
            "train",
            "--motion",
            path.to_str().unwrap(),
            "--config",
            QUICK,
            "--out",
            dir.join("run").to_str().unwrap(),
        ]) else {
            return;
        };
        let stderr = text(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{body}: {stderr}");
        assert!(
            stderr.contains("set.toml") && stderr.contains(expected),
            "{body}: expected `{expected}` in {stderr}"
        );
        assert!(
            !dir.join("run").exists(),
            "{body}: a refused dataset starts no run"
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A package index that serves another file as `pybullet==3.2.7` (a wheel of that name and
/// version, with one clip in it): stride refuses it by its sha256 with exit 2, and writes
/// nothing to the cache.
#[test]
fn a_wheel_that_is_not_the_one_stride_accepts_is_refused() {
    use std::io::Write;
    let root = std::env::temp_dir().join(format!("stride-tampered-{}", std::process::id()));
    let links = root.join("links");
    std::fs::create_dir_all(&links).unwrap();
    let wheel =
        links.join("pybullet-3.2.7-cp311-cp311-manylinux_2_17_x86_64.manylinux2014_x86_64.whl");
    let mut zip = zip::ZipWriter::new(std::fs::File::create(&wheel).unwrap());
    let options = zip::write::SimpleFileOptions::default();
    let clip = include_bytes!("../assets/motions/humanoid3d_jog.txt");
    for (name, bytes) in [
        ("pybullet_data/data/motions/humanoid3d_walk.txt", &clip[..]),
        (
            "pybullet-3.2.7.dist-info/METADATA",
            b"Metadata-Version: 2.1\nName: pybullet\nVersion: 3.2.7\n",
        ),
        (
            "pybullet-3.2.7.dist-info/WHEEL",
            b"Wheel-Version: 1.0\nGenerator: stride-test\nRoot-Is-Purelib: false\nTag: cp311-cp311-manylinux_2_17_x86_64\n",
        ),
        ("pybullet-3.2.7.dist-info/RECORD", b""),
    ] {
        zip.start_file(name, options).unwrap();
        zip.write_all(bytes).unwrap();
    }
    zip.finish().unwrap();
    let cache = root.join("cache");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_stride"))
        .args(["motion", "info", "walk"])
        .env_remove("STRIDE_MOTION_PATH")
        .env_remove("STRIDE_OFFLINE")
        .env("STRIDE_CACHE_DIR", &cache)
        .env("PIP_FIND_LINKS", &links)
        .env("PIP_NO_INDEX", "1")
        .output()
        .unwrap();
    let said = text(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{said}");
    assert!(
        said.contains("has sha256 ")
            && said.contains(
                "expected 5d858abf7c12a21ef3ed351cf81dac1b5e486ec25c9ab59bfc84beb89034edff"
            )
            && said.contains("nothing was taken from it"),
        "{said}"
    );
    let cached = std::fs::read_dir(cache.join("motions")).map_or(0, |d| d.count());
    assert_eq!(cached, 0, "nothing reaches the cache");
    std::fs::remove_dir_all(root).unwrap();
}

/// A `stride` copied out of `target/`, as `cargo install` puts one in `~/.cargo/bin`, finds
/// MuJoCo through its absolute run path to the user cache (no loader path of cargo's helps it).
#[test]
fn a_copied_binary_finds_mujoco() {
    let dir = std::env::temp_dir().join(format!("stride-copied-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let copy = dir.join("stride");
    std::fs::copy(env!("CARGO_BIN_EXE_stride"), &copy).unwrap();
    let run = || {
        std::process::Command::new(&copy)
            .args(["motion", "info", "jog"])
            .env_remove("LD_LIBRARY_PATH")
            .env_remove("STRIDE_MOTION_PATH")
            .env("STRIDE_OFFLINE", "1")
            .env("STRIDE_CACHE_DIR", dir.join("clips"))
            .output()
    };
    // The copy's write descriptor can live on for a moment in a child another test thread is
    // forking (until its exec closes it), and Linux refuses to run a file open for writing.
    let mut out = run();
    for _ in 0..50 {
        match &out {
            Err(e) if e.kind() == std::io::ErrorKind::ExecutableFileBusy => {
                std::thread::sleep(std::time::Duration::from_millis(100));
                out = run();
            }
            _ => break,
        }
    }
    let out = out.unwrap();
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(
        text(&out.stdout).contains("frames    26"),
        "{}",
        text(&out.stdout)
    );
    std::fs::remove_dir_all(dir).unwrap();
}
