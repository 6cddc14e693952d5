//! `stride train`, `eval` and `ablate` end to end on the humanoid, with configs/quick.toml.

mod support;

use std::path::{Path, PathBuf};
use std::process::Output;

use support::{assert_said_once, ok, stride, text};

const QUICK: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/quick.toml");

fn scratch(name: &str) -> PathBuf {
    support::scratch("train", name)
}

/// stride with only the clips shipped with it (jog): no search path, no cache, no network, so
/// these tests need neither DeepMimic's files nor a download.
fn shipped_clips_only(root: &Path, args: &[&str]) -> std::process::Command {
    let mut command = std::process::Command::new(env!("CARGO_BIN_EXE_stride"));
    command
        .args(args)
        .env_remove("STRIDE_MOTION_PATH")
        .env("STRIDE_OFFLINE", "1")
        .env("STRIDE_CACHE_DIR", root.join("no-cache"));
    command
}

/// One metrics.csv column as written.
fn cells(dir: &Path, name: &str) -> Vec<String> {
    let csv = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let i = header
        .iter()
        .position(|h| *h == name)
        .unwrap_or_else(|| panic!("no column {name}"));
    lines
        .map(|l| l.split(',').nth(i).unwrap().to_owned())
        .collect()
}

/// The numbers of one metrics.csv column.
fn column(dir: &Path, name: &str) -> Vec<f64> {
    cells(dir, name)
        .iter()
        .map(|c| c.parse().unwrap())
        .collect()
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

#[test]
fn train_resume_and_eval_make_a_complete_run() {
    let root = scratch("run");
    let run = root.join("walk");
    let run_s = run.to_str().unwrap();
    let Some(out) = stride(&[
        "train", "--motion", "walk", "--config", QUICK, "--seed", "3", "--out", run_s,
    ]) else {
        return;
    };
    ok(&out);
    for file in [
        "config.toml",
        "metrics.csv",
        "checkpoint.ckpt",
        "summary.json",
    ] {
        assert!(run.join(file).is_file(), "{file} missing");
    }
    assert_eq!(column(&run, "iteration"), vec![1.0, 2.0, 3.0]);
    for name in [
        "samples",
        "alpha",
        "alpha_raw",
        "task_reward",
        "disc_reward",
        "pose_error",
        "episode_length",
        "samples_per_s",
    ] {
        assert!(column(&run, name).iter().all(|v| v.is_finite()), "{name}");
    }
    let s = summary(&run);
    assert_eq!(
        (
            s["complete"].as_bool(),
            s["iterations"].as_u64(),
            s["seed"].as_u64()
        ),
        (Some(true), Some(3), Some(3))
    );
    // The run ends with a check of its final policy, the same five episodes `eval` runs.
    let check = &s["final_check"];
    assert_eq!(check["episodes"].as_u64(), Some(5), "{s}");
    let falls = check["falls"].as_u64().unwrap();
    let stderr = text(&out.stderr);
    if falls == 5 {
        assert!(
            stderr.contains("all 5 episodes from the clip's start fell"),
            "{stderr}"
        );
        assert!(stderr.contains(&format!("stride train --resume {run_s} --samples")));
    } else {
        assert!(
            stderr.contains(&format!("check: {falls} of 5 episodes")),
            "{stderr}"
        );
    }
    ok(&stride(&["eval", run_s, "--episodes", "5"]).unwrap());
    let eval: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("eval.json")).unwrap()).unwrap();
    assert_eq!(eval["falls"].as_u64(), Some(falls));
    assert_eq!(eval["pose_error"].as_f64(), check["pose_error"].as_f64());
    // Plain progress lines when stdout is not a terminal.
    assert!(
        text(&out.stdout).contains("iteration 3/3"),
        "{}",
        text(&out.stdout)
    );
    // The resolved configuration is complete and reads back.
    let config = std::fs::read_to_string(run.join("config.toml")).unwrap();
    assert!(
        config.contains("motion = \"walk\"") && config.contains("[train.balancer]"),
        "{config}"
    );

    // Resume to a longer budget: the rows continue where they stopped.
    ok(&stride(&["train", "--resume", run_s, "--iterations", "5"]).unwrap());
    assert_eq!(column(&run, "iteration"), vec![1.0, 2.0, 3.0, 4.0, 5.0]);
    assert_eq!(summary(&run)["iterations"].as_u64(), Some(5));

    // Evaluate it.
    let out = stride(&["eval", run_s, "--episodes", "2"]).unwrap();
    ok(&out);
    assert!(
        text(&out.stdout).contains("disc reward"),
        "{}",
        text(&out.stdout)
    );
    let stdout = text(&out.stdout);
    for line in ["falls           ", "speed vs clip", "sideways drift"] {
        assert!(stdout.contains(line), "{line}: {stdout}");
    }
    assert!(!stdout.contains("falls by start"), "{stdout}");
    let read_eval = |name: &str| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(run.join(name)).unwrap()).unwrap()
    };
    let eval = read_eval("eval.json");
    assert_eq!(eval["episodes"].as_u64(), Some(2));
    assert!(eval["pose_error"].as_f64().unwrap() >= 0.0);
    assert_eq!(eval["phase"].as_str(), Some("start"));
    // The imitation figures: a quick run falls within the 2 s episodes, but the clip always
    // moves, so every figure exists.
    let figures = [
        "distance_m",
        "clip_distance_m",
        "speed_ratio",
        "sideways_drift_m",
        "drift_per_10m",
    ];
    for name in figures {
        let v = eval[name].as_f64();
        assert!(
            v.is_some_and(|v| v.is_finite() && v >= 0.0),
            "{name}: {eval}"
        );
    }
    assert!(eval["falls"].as_u64().unwrap() <= 2);
    assert!(eval["clip_distance_m"].as_f64().unwrap() > 0.0);
    // One path per episode, whose figures the means are made of.
    let paths = eval["paths"].as_array().unwrap();
    assert_eq!(paths.len(), 2, "{eval}");
    let mean_of = |name: &str, f: fn(f64) -> f64| {
        paths
            .iter()
            .map(|p| f(p[name].as_f64().unwrap()))
            .sum::<f64>()
            / 2.0
    };
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * (1.0 + b.abs());
    assert!(close(
        mean_of("distance_m", |d| d),
        eval["distance_m"].as_f64().unwrap()
    ));
    assert!(close(
        mean_of("sideways_offset_m", f64::abs),
        eval["sideways_drift_m"].as_f64().unwrap()
    ));

    // Random starts go to their own files and leave the clip-start ones alone.
    let start_eval = std::fs::read(run.join("eval.json")).unwrap();
    let out = stride(&[
        "eval",
        run_s,
        "--episodes",
        "2",
        "--phase",
        "random",
        "--seed",
        "5",
    ])
    .unwrap();
    ok(&out);
    assert_eq!(std::fs::read(run.join("eval.json")).unwrap(), start_eval);
    assert!(run.join("trajectory-random.csv").is_file());
    let random = read_eval("eval-random.json");
    assert_eq!(
        (random["phase"].as_str(), random["seed"].as_u64()),
        (Some("random"), Some(5))
    );
    for name in figures {
        assert!(
            random[name].as_f64().is_some_and(f64::is_finite),
            "{name}: {random}"
        );
    }
    // Each episode says where in the clip it started: all at 0 from the clip's start, two
    // drawn phases from random starts, tallied on the printed `falls by start` lines.
    let phases = |eval: &serde_json::Value| -> Vec<f64> {
        let starts = eval["episode_starts"].as_array().unwrap();
        assert_eq!(starts.len() as u64, eval["episodes"].as_u64().unwrap());
        let seconds: f64 = starts.iter().map(|s| s["seconds"].as_f64().unwrap()).sum();
        assert!(close(
            seconds / starts.len() as f64,
            eval["episode_seconds"].as_f64().unwrap()
        ));
        starts
            .iter()
            .map(|s| s["phase"].as_f64().unwrap())
            .collect()
    };
    assert!(phases(&eval).iter().all(|&p| p == 0.0), "{eval}");
    let drawn = phases(&random);
    assert!(
        drawn.iter().all(|p| (0.0..1.0).contains(p)) && drawn[0] != drawn[1],
        "{drawn:?}"
    );
    let printed = text(&out.stdout);
    assert!(printed.contains("falls by start  0.0–0.1 "), "{printed}");
    let out = stride(&["eval", run_s, "--phase", "sideways"]).unwrap();
    assert_eq!(out.status.code(), Some(2), "{}", text(&out.stderr));
    let trajectory = std::fs::read_to_string(run.join("trajectory.csv")).unwrap();
    let header: Vec<&str> = trajectory.lines().next().unwrap().split(',').collect();
    assert_eq!(header.len(), 1 + 35 + 35);
    assert_eq!(
        (header[0], header[1], header[36]),
        ("time", "root_x", "ref_root_x")
    );
    assert!(trajectory.lines().count() > 2);
    std::fs::remove_dir_all(root).unwrap();
}

/// With one thread and one seed, stopping and resuming gives the rows of an unbroken run.
#[test]
fn a_steered_run_trains_and_evaluates_its_turns() {
    let root = scratch("steer");
    let run = root.join("jog");
    let run_s = run.to_str().unwrap();
    // `stride train` on jog with the quick configuration and `more`.
    let train_jog = |more: &[&str]| {
        let mut args = vec!["train", "--motion", "jog", "--config", QUICK];
        args.extend(more);
        stride(&args)
    };
    let read_json = |name: &str| -> serde_json::Value {
        let text = std::fs::read_to_string(run.join(name)).unwrap();
        serde_json::from_str(&text).unwrap()
    };
    let steer_eval = || read_json("eval-steer.json");
    let Some(out) = train_jog(&["--steer", "--out", run_s]) else {
        return;
    };
    ok(&out);
    let config = std::fs::read_to_string(run.join("config.toml")).unwrap();
    assert!(
        config.contains("[steer]\nbank = true\nenabled = true"),
        "{config}"
    );
    // Random commands from the seed: a row per command of each episode, the heading figures.
    let out = stride(&[
        "eval",
        run_s,
        "--steer",
        "--episodes",
        "2",
        "--max-steps",
        "90",
    ])
    .unwrap();
    ok(&out);
    let eval = steer_eval();
    let steer = &eval["steer"];
    assert_eq!(steer["commands"], "seed 0");
    let rows = steer["rows"].as_array().unwrap();
    assert!(!rows.is_empty());
    for row in rows {
        let command = row["command_deg"].as_f64().unwrap();
        assert!(command.abs() <= 90.0 + 1e-9, "{row}");
    }
    assert!(text(&out.stdout).contains("heading error"));
    // A schedule's commands, at their times.
    let schedule = [
        "--episodes",
        "1",
        "--max-steps",
        "90",
        "--headings",
        "0:30,1:-60",
    ];
    let out = stride(&[&["eval", run_s, "--steer"][..], &schedule[..]].concat()).unwrap();
    ok(&out);
    // In its own file: the seeded commands' figures stay as they were.
    assert_eq!(steer_eval()["steer"]["commands"], "seed 0");
    let eval = read_json("eval-steer-schedule.json");
    let rows = eval["steer"]["rows"].as_array().unwrap();
    let first = rows[0]["command_deg"].as_f64().unwrap();
    assert!((first - 30.0).abs() < 1e-9, "{rows:?}");
    if let Some(second) = rows.get(1) {
        assert!((second["start_s"].as_f64().unwrap() - 1.0).abs() < 1e-9);
        assert!((second["command_deg"].as_f64().unwrap() + 60.0).abs() < 1e-9);
    }
    // Bad schedules, and steering a run that was not steered, exit 2 naming what is wrong.
    for (headings, names) in [("0:0,4:x", "entry 2 `4:x`"), ("4:0,2:10", "entry 2 `2:10`")] {
        let out = stride(&["eval", run_s, "--steer", "--headings", headings]).unwrap();
        assert_eq!(out.status.code(), Some(2));
        assert!(text(&out.stderr).contains(names), "{}", text(&out.stderr));
    }
    let resumed = stride(&["train", "--resume", run_s, "--steer"]).unwrap();
    assert_eq!(resumed.status.code(), Some(2));
    let plain = root.join("plain");
    let plain_s = plain.to_str().unwrap();
    ok(&train_jog(&["--iterations", "1", "--out", plain_s]).unwrap());
    let out = stride(&["eval", plain_s, "--steer"]).unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out.stderr).contains("not trained with --steer"));
    // A steered run can start from the imitation run's networks, not from other sizes'.
    let warm = root.join("warm");
    let warm_s = warm.to_str().unwrap();
    let out = train_jog(&[
        "--steer",
        "--init",
        plain_s,
        "--iterations",
        "1",
        "--out",
        warm_s,
    ]);
    let out = out.unwrap();
    ok(&out);
    assert!(text(&out.stderr).contains("starting from the networks of"));
    let other = root.join("other");
    let other_s = other.to_str().unwrap();
    let smaller = "train.actor_hidden=[16, 16]";
    let out = train_jog(&[
        "--steer", "--init", plain_s, "--set", smaller, "--out", other_s,
    ]);
    let out = out.unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(
        text(&out.stderr).contains("actor_hidden"),
        "{}",
        text(&out.stderr)
    );
    assert!(!other.join("config.toml").exists());
    // Or from the policy shipped for the motion (the default networks): after one iteration
    // it still stands from the clip's start, as a fresh policy does not.
    let shipped = root.join("shipped");
    let shipped_s = shipped.to_str().unwrap();
    let from_shipped = |more: &[&str], out: &str| {
        let args = [
            &[
                "train",
                "--motion",
                "jog",
                "--steer",
                "--init",
                "pretrained",
            ][..],
            more,
            &["--iterations", "1", "--out", out][..],
        ]
        .concat();
        stride(&args).unwrap()
    };
    let out = from_shipped(&[], shipped_s);
    ok(&out);
    let said = text(&out.stderr);
    assert!(
        said.contains("starting from the networks of pretrained (an exported policy of"),
        "{said}"
    );
    assert!(
        said.contains("check: 0 of 5 episodes from the clip's start fell"),
        "{said}"
    );
    // A policy trained to other actions is refused, naming the setting.
    let offset = root.join("offset");
    let out = from_shipped(
        &["--set", "env.action_offset=\"none\""],
        offset.to_str().unwrap(),
    );
    assert_eq!(out.status.code(), Some(2));
    assert!(
        text(&out.stderr).contains("env.action_offset"),
        "{}",
        text(&out.stderr)
    );
    assert!(!offset.join("config.toml").exists());

    // A steered grid: its cells train with --steer, each starting from its seed's imitation
    // run (`--init` with placeholders), each gets eval-steer.json beside the imitation's
    // evaluations, and its report has the steered section.
    let grid = root.join("grid");
    let grid_s = grid.to_str().unwrap();
    let template = root.join("{motion}-imitation-{seed}");
    let args = [
        "ablate",
        "--motions",
        "jog",
        "--schemes",
        "fixed,full",
        "--seeds",
        "1",
        "--config",
        QUICK,
        "--steer",
        "--init",
        template.to_str().unwrap(),
        "--out",
        grid_s,
    ];
    let imitation = root.join("jog-imitation-0");
    let refused_for_want_of_imitation = || {
        let missing = stride(&args).unwrap();
        assert_eq!(missing.status.code(), Some(2));
        let said = text(&missing.stderr);
        assert!(
            said.contains(&format!("{} does not exist", imitation.display())),
            "{said}"
        );
    };
    refused_for_want_of_imitation();
    assert!(!grid.join("grid.json").exists());
    std::fs::rename(&plain, &imitation).unwrap();
    let out = stride(&args).unwrap();
    ok(&out);
    let said = text(&out.stderr);
    for cell in ["jog-fixed-0", "jog-full-0"] {
        let started = format!(
            "[{cell}] starting from the networks of {}",
            imitation.display()
        );
        assert!(said.contains(&started), "{said}");
    }
    let record: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(grid.join("grid.json")).unwrap()).unwrap();
    assert_eq!(record["steer"], true);
    assert_eq!(record["init"], template.to_str().unwrap());
    for cell in ["jog-fixed-0", "jog-full-0"] {
        let dir = grid.join(cell);
        let config = std::fs::read_to_string(dir.join("config.toml")).unwrap();
        assert!(
            config.contains("[steer]\nbank = true\nenabled = true"),
            "{cell}: {config}"
        );
        for file in ["eval.json", "eval-random.json", "eval-steer.json"] {
            assert!(dir.join(file).is_file(), "{cell} lacks {file}");
        }
    }
    ok(&stride(&["report", grid_s]).unwrap());
    let report = std::fs::read_to_string(grid.join("report.md")).unwrap();
    assert!(report.contains("## Steered evaluation"), "{report}");
    let csv = std::fs::read_to_string(grid.join("report.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let column = |name: &str| header.iter().position(|c| *c == name).unwrap();
    let (seeds, falls, heading) = (
        column("steer_seeds"),
        column("steer_fall_rate_mean"),
        column("steer_heading_error_mean"),
    );
    for line in csv.lines().skip(1) {
        let fields: Vec<&str> = line.split(',').collect();
        assert_eq!(fields[seeds], "1", "{line}");
        let falls: f64 = fields[falls].parse().unwrap();
        assert!((0.0..=1.0).contains(&falls), "{line}");
        // Empty where every episode fell before its first command settled.
        if let Ok(heading) = fields[heading].parse::<f64>() {
            assert!((0.0..=180.0).contains(&heading), "{line}");
        }
    }
    // Complete cells need their imitation run no more: with it gone the grid is whole, and
    // only a cell still to train asks for it.
    std::fs::remove_dir_all(&imitation).unwrap();
    let again = stride(&args).unwrap();
    ok(&again);
    let said = text(&again.stderr);
    assert!(said.contains("0 runs to do, 2 already complete"), "{said}");
    std::fs::remove_dir_all(grid.join("jog-full-0")).unwrap();
    refused_for_want_of_imitation();
    std::fs::remove_dir_all(root).unwrap();
}

/// `eval --steer` scores the turned reference by the heading measure too: the shipped jog,
/// steered for one iteration (its command inputs start at zero weight), keeps going straight
/// after a 90° swing of the command while the reference turns to it.
#[test]
fn a_steered_evaluation_scores_the_turned_reference_as_its_floor() {
    let root = scratch("steer-floor");
    let run = root.join("jog");
    let run_s = run.to_str().unwrap();
    let Some(out) = stride(&[
        "train",
        "--motion",
        "jog",
        "--steer",
        "--init",
        "pretrained",
        "--iterations",
        "1",
        "--out",
        run_s,
    ]) else {
        return;
    };
    ok(&out);
    let out = stride(&[
        "eval",
        run_s,
        "--steer",
        "--episodes",
        "1",
        "--max-steps",
        "90",
        "--headings",
        "0:30,1:-60",
    ])
    .unwrap();
    ok(&out);
    assert!(text(&out.stdout).contains("the turned reference's own"));
    let eval: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(run.join("eval-steer-schedule.json")).unwrap(),
    )
    .unwrap();
    let rows = eval["steer"]["rows"].as_array().unwrap();
    let turned = rows
        .iter()
        .find(|r| r["start_s"].as_f64() == Some(1.0))
        .unwrap_or_else(|| panic!("no row for the command at 1 s: {rows:?}"));
    let character = turned["heading_error_deg"].as_f64().unwrap();
    let reference = turned["reference_heading_error_deg"].as_f64().unwrap();
    assert!(character > 40.0, "{turned}");
    assert!(reference < 25.0, "{turned}");
    std::fs::remove_dir_all(root).unwrap();
}

#[test]
fn a_resumed_run_repeats_the_unbroken_one() {
    let root = scratch("resume");
    let (whole, parts) = (root.join("whole"), root.join("parts"));
    let base = [
        "train",
        "--motion",
        "walk",
        "--config",
        QUICK,
        "--threads",
        "1",
        "--seed",
        "5",
    ];
    let Some(out) = stride(
        &[
            &base[..],
            &["--iterations", "4", "--out", whole.to_str().unwrap()],
        ]
        .concat(),
    ) else {
        return;
    };
    ok(&out);
    ok(&stride(
        &[
            &base[..],
            &["--iterations", "2", "--out", parts.to_str().unwrap()],
        ]
        .concat(),
    )
    .unwrap());
    ok(&stride(&[
        "train",
        "--resume",
        parts.to_str().unwrap(),
        "--iterations",
        "4",
        "--threads",
        "1",
    ])
    .unwrap());
    assert_same_rows(&whole, &parts);
    // The TensorBoard events too: the resumed run's continue its own file, no step repeated.
    let (whole_events, parts_events) = (scalar_events(&whole), scalar_events(&parts));
    assert_eq!(whole_events.len(), 4);
    assert_eq!(whole_events, parts_events);
    let samples = column(&whole, "samples");
    let alpha = column(&whole, "alpha");
    for ((step, scalars), (samples, alpha)) in whole_events.iter().zip(samples.iter().zip(&alpha)) {
        assert_eq!(*step as f64, *samples);
        let logged = f32::from_bits(
            scalars
                .iter()
                .find(|(t, _)| t == "balancer/alpha")
                .unwrap()
                .1,
        );
        assert!(
            (f64::from(logged) - alpha).abs() < 1e-6,
            "{logged} vs {alpha}"
        );
    }
    std::fs::remove_dir_all(root).unwrap();
}

/// A run's TensorBoard scalars (but the clocks') by step, from its one event file, every
/// record's CRCs checked; the configuration is there as text, the latest last (a resume to a
/// new budget records it again).
/// Values are bit patterns, so that a NaN (no episode ended) equals itself.
fn scalar_events(dir: &Path) -> Vec<(i64, Vec<(String, u32)>)> {
    let files = amp::tensorboard::event_files(&dir.join("tb")).unwrap();
    assert_eq!(files.len(), 1, "{files:?}");
    let events = amp::tensorboard::read_events(&files[0]).unwrap();
    let config = std::fs::read_to_string(dir.join("config.toml")).unwrap();
    let texts: Vec<String> = events
        .iter()
        .filter_map(|e| e.text(amp::tensorboard::CONFIG_TAG))
        .collect();
    assert!(!texts.is_empty() && texts.len() <= 2, "{texts:?}");
    assert!(texts.last().unwrap().contains(config.trim()));
    events
        .iter()
        .filter(|e| e.scalars().next().is_some())
        .map(|e| {
            let scalars = e
                .scalars()
                .filter(|(t, _)| !t.starts_with("time/time_") && !t.starts_with("time/cpu_"))
                .filter(|(t, _)| *t != "time/samples_per_s")
                .map(|(t, v)| (t.to_owned(), v.to_bits()))
                .collect();
            (e.step, scalars)
        })
        .collect()
}

/// Two writers started together on one run directory, as new runs and as resumes, many
/// times: each time exactly one trains, the other is refused naming the holder (or comes after
/// it and finds nothing to do), and the run's rows are those of a run that had the folder to
/// itself.
#[test]
fn two_writers_of_one_run_directory_never_both_write() {
    let root = scratch("writers");
    let base = [
        "train",
        "--motion",
        "jog",
        "--config",
        QUICK,
        "--threads",
        "1",
        "--seed",
        "3",
    ];
    let alone = root.join("alone");
    ok(&shipped_clips_only(
        &root,
        &[
            &base[..],
            &["--iterations", "40", "--out", alone.to_str().unwrap()],
        ]
        .concat(),
    )
    .output()
    .unwrap());
    let mut locked_out = 0;
    for round in 0..6 {
        let dir = root.join(format!("race-{round}"));
        let dir_s = dir.to_str().unwrap();
        let start = [&base[..], &["--iterations", "20", "--out", dir_s]].concat();
        let both: Vec<std::process::Child> = (0..2)
            .map(|_| {
                shipped_clips_only(&root, &start)
                    .stdout(std::process::Stdio::null())
                    .stderr(std::process::Stdio::piped())
                    .spawn()
                    .unwrap()
            })
            .collect();
        let outs: Vec<Output> = both
            .into_iter()
            .map(|c| c.wait_with_output().unwrap())
            .collect();
        let won: Vec<&Output> = outs.iter().filter(|o| o.status.success()).collect();
        assert_eq!(
            won.len(),
            1,
            "round {round}: {:?}",
            outs.iter().map(|o| text(&o.stderr)).collect::<Vec<_>>()
        );
        let lost = outs.iter().find(|o| !o.status.success()).unwrap();
        assert_eq!(lost.status.code(), Some(2));
        let said = text(&lost.stderr);
        locked_out += usize::from(said.contains("is being written by another stride"));
        assert!(
            said.contains("is being written by another stride (pid ")
                || said.contains("already holds a run"),
            "{said}"
        );
        // Now two resumes to 6 iterations at once.
        let resume = [
            "train",
            "--resume",
            dir_s,
            "--iterations",
            "40",
            "--threads",
            "1",
        ];
        let both: Vec<std::process::Child> = (0..2)
            .map(|_| {
                shipped_clips_only(&root, &resume)
                    .stdout(std::process::Stdio::null())
                    .stderr(std::process::Stdio::piped())
                    .spawn()
                    .unwrap()
            })
            .collect();
        let outs: Vec<Output> = both
            .into_iter()
            .map(|c| c.wait_with_output().unwrap())
            .collect();
        // One trains; the other is refused while it does, or finds the run complete after
        // (a quick run can end within the moments a refused writer keeps trying).
        let trained = outs
            .iter()
            .filter(|o| text(&o.stderr).contains("resuming"))
            .count();
        assert_eq!(
            trained,
            1,
            "round {round}: {:?}",
            outs.iter().map(|o| text(&o.stderr)).collect::<Vec<_>>()
        );
        for o in &outs {
            let said = text(&o.stderr);
            let refused =
                o.status.code() == Some(2) && said.contains("is being written by another stride");
            let found_complete = o.status.success() && said.contains("is complete (40 iterations)");
            assert!(
                refused || found_complete || said.contains("resuming"),
                "{said}"
            );
        }
        assert_same_rows(&alone, &dir);
    }
    // The lock, not the order of events, kept them apart in most rounds.
    assert!(
        locked_out >= 6,
        "refused by the lock {locked_out} times of 12"
    );
    std::fs::remove_dir_all(root).unwrap();
}

/// Every column of two runs' `metrics.csv` but the clock readings (wall and CPU seconds,
/// samples/s), which differ between any two runs, holds the same values.
fn assert_same_rows(a: &Path, b: &Path) {
    let header: Vec<String> = std::fs::read_to_string(a.join("metrics.csv"))
        .unwrap()
        .lines()
        .next()
        .unwrap()
        .split(',')
        .map(str::to_owned)
        .collect();
    let mut compared = 0;
    for name in header
        .iter()
        .filter(|n| !n.starts_with("time_") && !n.starts_with("cpu_") && *n != "samples_per_s")
    {
        assert_eq!(cells(a, name), cells(b, name), "column {name}");
        compared += 1;
    }
    assert!(compared > 20);
}

/// Evaluations during training keep the best policy in best.ckpt without changing training:
/// the rows are the same bits with them or without, summary.json lists them on schedule, and
/// `eval` of best.ckpt on the evaluations' own seed gives the best one's figures again.
#[test]
fn the_best_policy_is_kept_without_changing_training() {
    let root = scratch("best");
    let (with, without) = (root.join("with"), root.join("without"));
    for (every, dir) in [("2", &with), ("0", &without)] {
        let set = format!("run.evaluate_every={every}");
        let args = [
            "train",
            "--motion",
            "jog",
            "--config",
            QUICK,
            "--threads",
            "1",
            "--seed",
            "0",
            "--iterations",
            "5",
            "--set",
            &set,
            "--out",
            dir.to_str().unwrap(),
        ];
        ok(&shipped_clips_only(&root, &args).output().unwrap());
    }
    assert_same_rows(&with, &without);
    assert!(!without.join("best.ckpt").exists());
    assert!(summary(&without).get("evaluations").is_none());

    let kept = summary(&with);
    let evaluations = kept["evaluations"].as_array().unwrap();
    let iterations: Vec<u64> = evaluations
        .iter()
        .map(|e| e["iteration"].as_u64().unwrap())
        .collect();
    assert_eq!(iterations, [2, 4, 5], "every 2 iterations and at the end");
    let best = &kept["best"];
    let key = |e: &serde_json::Value| {
        (
            e["start_fell"].as_bool().unwrap(),
            e["random_falls"].as_u64().unwrap(),
            e["pose_error"].as_f64().unwrap(),
        )
    };
    let fewest = evaluations
        .iter()
        .map(key)
        .reduce(|a, b| if b < a { b } else { a })
        .unwrap();
    assert_eq!(key(best), fewest);

    // Evaluating the last policy points to the best where that is another.
    let out = shipped_clips_only(&root, &["eval", with.to_str().unwrap()])
        .output()
        .unwrap();
    ok(&out);
    let pointed = text(&out.stderr).contains("best.ckpt`");
    assert_eq!(pointed, best["iteration"] != 5, "{}", text(&out.stderr));

    let best_ckpt = with.join("best.ckpt");
    let args = [
        "eval",
        best_ckpt.to_str().unwrap(),
        "--phase",
        "random",
        "--seed",
        "1000003",
        "--episodes",
        "20",
    ];
    ok(&shipped_clips_only(&root, &args).output().unwrap());
    assert!(
        !with.join("eval-random.json").exists(),
        "the last policy's file is left alone"
    );
    let again: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(with.join("best-eval-random.json")).unwrap())
            .unwrap();
    assert_eq!(again["iterations"], best["iteration"]);
    assert_eq!(again["falls"], best["random_falls"]);
    assert_eq!(again["pose_error"], best["pose_error"]);
    std::fs::remove_dir_all(root).unwrap();
}

/// A steered run's evaluations during training steer too, and its best is chosen on them:
/// `eval --steer` of best.ckpt on the keeper's seed repeats the figures it was chosen on.
/// From the shipped jog, so that its steered episodes last past their first commands.
#[test]
fn a_steered_runs_best_policy_is_chosen_by_its_steering() {
    let root = scratch("best-steered");
    let run = root.join("jog");
    let args = [
        "train",
        "--motion",
        "jog",
        "--steer",
        "--init",
        "pretrained",
        "--threads",
        "1",
        "--seed",
        "0",
        "--iterations",
        "2",
        "--set",
        "run.evaluate_every=1",
        "--quiet",
        "--out",
        run.to_str().unwrap(),
    ];
    let out = shipped_clips_only(&root, &args).output().unwrap();
    ok(&out);
    // Each evaluation is a line, --quiet or not (it only trades the progress bar for lines).
    let said = text(&out.stderr);
    assert!(
        said.contains("stride: evaluated iteration 2 (2048 samples): steered "),
        "{said}"
    );
    let kept = summary(&run);
    let evaluations = kept["evaluations"].as_array().unwrap();
    assert_eq!(evaluations.len(), 2, "{kept}");
    let key = |e: &serde_json::Value| {
        let steered = &e["steered"];
        assert_eq!(steered["episodes"].as_u64(), Some(20), "{e}");
        let heading = steered["heading_error_deg"].as_f64();
        assert!(heading.is_some_and(|h| (0.0..=180.0).contains(&h)), "{e}");
        (steered["falls"].as_u64().unwrap(), heading.unwrap())
    };
    let best = &kept["best"];
    let fewest = evaluations
        .iter()
        .map(key)
        .reduce(|a, b| if b < a { b } else { a })
        .unwrap();
    assert_eq!(key(best), fewest, "{kept}");

    let best_ckpt = run.join("best.ckpt");
    let args = [
        "eval",
        best_ckpt.to_str().unwrap(),
        "--steer",
        "--seed",
        "1000003",
        "--episodes",
        "20",
    ];
    ok(&shipped_clips_only(&root, &args).output().unwrap());
    let again: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("best-eval-steer.json")).unwrap())
            .unwrap();
    let steered = &best["steered"];
    assert_eq!(again["iterations"], best["iteration"]);
    assert_eq!(again["falls"], steered["falls"]);
    assert_eq!(again["pose_error"], steered["pose_error"]);
    assert_eq!(
        again["steer"]["heading_error_deg"],
        steered["heading_error_deg"]
    );
    std::fs::remove_dir_all(root).unwrap();
}

/// Two threads roll out with two workers, each stepping half of the environments; one thread
/// steps them all. The rows must not tell them apart.
#[test]
fn a_run_on_two_threads_repeats_the_one_thread_run() {
    let root = scratch("threads");
    let dirs = [root.join("one"), root.join("two")];
    for (threads, dir) in ["1", "2"].iter().zip(&dirs) {
        let args = [
            "train",
            "--motion",
            "walk",
            "--config",
            QUICK,
            "--threads",
            threads,
            "--seed",
            "3",
            "--iterations",
            "3",
            "--out",
            dir.to_str().unwrap(),
        ];
        let Some(out) = stride(&args) else { return };
        ok(&out);
    }
    assert_same_rows(&dirs[0], &dirs[1]);
    std::fs::remove_dir_all(root).unwrap();
}

/// SIGKILL at several moments of a run that checkpoints every iteration — after a few rows of
/// metrics, further on, and the moment a checkpoint's temporary file appears (mid-write) —
/// each resumes to the end, and no temporary file is left.
#[test]
fn a_run_killed_at_any_moment_resumes_and_leaves_no_temporaries() {
    const ITERATIONS: usize = 600;
    let root = scratch("killed");
    let config = root.join("often.toml");
    let quick = std::fs::read_to_string(QUICK).unwrap();
    std::fs::write(
        &config,
        quick
            .replace("checkpoint_every = 2", "checkpoint_every = 1")
            .replace(
                "budget = { iterations = 3 }",
                &format!("budget = {{ iterations = {ITERATIONS} }}"),
            ),
    )
    .unwrap();
    let command = |args: &[&str]| shipped_clips_only(&root, args);
    let rows = |dir: &Path| {
        std::fs::read_to_string(dir.join("metrics.csv")).map_or(0, |t| t.lines().count().max(1) - 1)
    };
    let writing = |dir: &Path| {
        std::fs::read_dir(dir).is_ok_and(|entries| {
            entries.flatten().any(|e| {
                e.file_name()
                    .to_string_lossy()
                    .starts_with(".checkpoint.ckpt.tmp-")
            })
        })
    };
    // Kill when this many rows are written, or (None) when a checkpoint is being written.
    let moments = [Some(3), Some(60), None, Some(200), None];
    for (k, moment) in moments.into_iter().enumerate() {
        let dir = root.join(format!("run{k}"));
        let mut child = command(&[
            "train",
            "--motion",
            "jog",
            "--config",
            config.to_str().unwrap(),
            "--threads",
            "1",
            "--quiet",
            "--out",
            dir.to_str().unwrap(),
        ])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
        loop {
            let due = match moment {
                Some(n) => rows(&dir) >= n,
                None => rows(&dir) >= 10 && writing(&dir),
            };
            if due || child.try_wait().unwrap().is_some() {
                break;
            }
            std::thread::sleep(std::time::Duration::from_micros(200));
        }
        child.kill().unwrap(); // SIGKILL
        child.wait().unwrap();
        assert_eq!(
            summary(&dir)["complete"],
            false,
            "run {k} ended before the kill"
        );
        assert!(dir.join("checkpoint.ckpt").is_file(), "run {k}");
        // A temporary file of a process long gone, as a kill mid-write leaves one.
        std::fs::write(dir.join(".config.toml.tmp-4000000000"), b"partial").unwrap();
        let out = command(&["train", "--resume", dir.to_str().unwrap(), "--threads", "1"])
            .output()
            .unwrap();
        ok(&out);
        assert!(
            text(&out.stderr).contains("left by an interrupted write"),
            "run {k}"
        );
        assert_eq!(summary(&dir)["complete"], true, "run {k}");
        assert_eq!(summary(&dir)["iterations"], ITERATIONS, "run {k}");
        let iterations: Vec<f64> = column(&dir, "iteration");
        let expected: Vec<f64> = (1..=ITERATIONS).map(|i| i as f64).collect();
        assert_eq!(iterations, expected, "run {k}");
        let strays: Vec<String> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.contains(".tmp-"))
            .collect();
        assert!(strays.is_empty(), "run {k}: {strays:?}");
    }
    std::fs::remove_dir_all(root).unwrap();
}

/// `train` keeps a run's curves.png; `stride plot` overlays runs; bad arguments exit 2.
#[test]
fn plot_draws_the_curves_of_one_or_several_runs() {
    let root = scratch("plot");
    let command = |args: &[&str]| shipped_clips_only(&root, args).output().unwrap();
    let runs: Vec<PathBuf> = (1..=2)
        .map(|seed| root.join(format!("jog{seed}")))
        .collect();
    for (seed, dir) in runs.iter().enumerate() {
        ok(&command(&[
            "train",
            "--motion",
            "jog",
            "--config",
            QUICK,
            "--iterations",
            "45",
            "--threads",
            "1",
            "--seed",
            &seed.to_string(),
            "--out",
            dir.to_str().unwrap(),
        ]));
        assert!(dir.join("curves.svg").is_file());
    }
    // The colours of the first and second line (plot.rs's palette).
    let blue = image::Rgb([31u8, 119, 180]);
    let orange = image::Rgb([255u8, 127, 14]);
    let pixels = |png: &Path| {
        let picture = image::open(png).unwrap().to_rgb8();
        assert_eq!(picture.dimensions(), (1500, 820));
        let count = |c| picture.pixels().filter(|p| **p == c).count();
        (count(blue), count(orange))
    };
    let (own_blue, own_orange) = pixels(&runs[0].join("curves.png"));
    assert!(own_blue > 500 && own_orange == 0, "{own_blue} {own_orange}");
    let overlay = root.join("both.png");
    let out = command(&[
        "plot",
        runs[0].to_str().unwrap(),
        runs[1].to_str().unwrap(),
        "--out",
        overlay.to_str().unwrap(),
    ]);
    ok(&out);
    let (both_blue, both_orange) = pixels(&overlay);
    assert!(
        both_blue > 500 && both_orange > 500,
        "{both_blue} {both_orange}"
    );
    assert!(
        std::fs::read_to_string(root.join("both.svg"))
            .unwrap()
            .contains("<svg")
    );
    // An archived run (metrics.csv.gz only, as docs/results keeps them) plots as the run did.
    let archived = root.join("archived");
    std::fs::create_dir_all(&archived).unwrap();
    let csv = std::fs::read(runs[0].join("metrics.csv")).unwrap();
    let mut gz = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
    std::io::Write::write_all(&mut gz, &csv).unwrap();
    std::fs::write(archived.join("metrics.csv.gz"), gz.finish().unwrap()).unwrap();
    let from_archive = root.join("archived.png");
    let out = command(&[
        "plot",
        archived.to_str().unwrap(),
        "--out",
        from_archive.to_str().unwrap(),
    ]);
    ok(&out);
    let (archived_blue, _) = pixels(&from_archive);
    assert!(archived_blue > 500, "{archived_blue}");
    // Bad arguments: a folder that is no run, and an output that is no PNG.
    let missing = root.join("nothing-here");
    let out = command(&["plot", missing.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        text(&out.stderr).contains("nothing-here"),
        "{}",
        text(&out.stderr)
    );
    let out = command(&["plot", runs[0].to_str().unwrap(), "--out", "curves.jpg"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        text(&out.stderr).contains("curves.jpg"),
        "{}",
        text(&out.stderr)
    );
    std::fs::remove_dir_all(root).unwrap();
}

#[test]
fn alpha_follows_the_scheme() {
    let root = scratch("alpha");
    let fixed = root.join("fixed");
    let Some(out) = stride(&[
        "train",
        "--motion",
        "walk",
        "--scheme",
        "fixed",
        "--config",
        QUICK,
        "--out",
        fixed.to_str().unwrap(),
    ]) else {
        return;
    };
    ok(&out);
    assert!(column(&fixed, "alpha").iter().all(|a| *a == 0.5));
    assert!(fixed.join("tb").is_dir());
    let bounded = root.join("bounded");
    ok(&stride(&[
        "train",
        "--motion",
        "run",
        "--scheme",
        "bounded",
        "--config",
        QUICK,
        "--no-tensorboard",
        "--out",
        bounded.to_str().unwrap(),
    ])
    .unwrap());
    // --no-tensorboard: no event files, and the run's record says so.
    assert!(!bounded.join("tb").exists());
    let config = std::fs::read_to_string(bounded.join("config.toml")).unwrap();
    assert!(config.contains("tensorboard = false"), "{config}");
    assert!(
        column(&bounded, "alpha")
            .iter()
            .all(|a| (0.2..=0.6).contains(a)),
        "{:?}",
        column(&bounded, "alpha")
    );
    std::fs::remove_dir_all(root).unwrap();
}

#[test]
fn ablate_then_report_reproduce_the_comparison() {
    let root = scratch("ablate");
    let grid = root.join("grid");
    let grid_s = grid.to_str().unwrap();
    let args = [
        "ablate",
        "--motions",
        "walk",
        "--schemes",
        "fixed,full",
        "--seeds",
        "2",
        "--jobs",
        "2",
        "--config",
        QUICK,
        "--iterations",
        "2",
        "--out",
        grid_s,
    ];
    let Some(out) = stride(&args) else { return };
    ok(&out);
    for name in ["walk-fixed-0", "walk-fixed-1", "walk-full-0", "walk-full-1"] {
        assert_eq!(
            summary(&grid.join(name))["complete"].as_bool(),
            Some(true),
            "{name}"
        );
    }
    // Again: nothing left to do.
    let again = stride(&args).unwrap();
    ok(&again);
    assert!(
        text(&again.stderr).contains("0 runs to do, 4 already complete"),
        "{}",
        text(&again.stderr)
    );

    // The grid is recorded, and its status read back from the runs' folders.
    let status = stride(&["ablate", "--status", grid_s]).unwrap();
    ok(&status);
    assert!(
        text(&status.stdout).contains(": 4 cells: 4 done"),
        "{}",
        text(&status.stdout)
    );
    // A Slurm dry run of a finished grid has nothing to submit; one task index runs one cell.
    let dry_run = |extra: &[&str]| {
        let mut args = args.to_vec();
        args.extend(["--slurm", "--dry-run"]);
        args.extend_from_slice(extra);
        stride(&args).unwrap()
    };
    let dry = dry_run(&[]);
    ok(&dry);
    assert!(
        text(&dry.stderr).contains("every cell"),
        "{}",
        text(&dry.stderr)
    );
    std::fs::remove_dir_all(grid.join("walk-full-1")).unwrap();
    let status = stride(&["ablate", "--status", grid_s]).unwrap();
    assert!(
        text(&status.stdout).contains("3 done, 1 not started")
            && text(&status.stdout).contains("  walk-full-1  not started"),
        "{}",
        text(&status.stdout)
    );
    let dry = dry_run(&["--cpus-per-task", "2", "--time", "01:00:00"]);
    ok(&dry);
    let script = std::fs::read_to_string(grid.join("ablate.sbatch")).unwrap();
    for line in [
        "#SBATCH --array=3",
        "#SBATCH --cpus-per-task=2",
        "#SBATCH --time=01:00:00",
    ] {
        assert!(
            script.lines().any(|l| l == line),
            "{line} not in:\n{script}"
        );
    }
    ok(&stride(&["ablate", "--out", grid_s, "--task-index", "3"]).unwrap());
    assert_eq!(
        summary(&grid.join("walk-full-1"))["complete"].as_bool(),
        Some(true)
    );
    let wrong = stride(&["ablate", "--out", grid_s, "--task-index", "4"]).unwrap();
    assert_eq!(wrong.status.code(), Some(2));
    assert!(
        text(&wrong.stderr).contains("has 4 cells (0 to 3)"),
        "{}",
        text(&wrong.stderr)
    );
    let path = stride(&["ablate", "--motions", "clips/mine.txt", "--out", grid_s]).unwrap();
    assert_eq!(path.status.code(), Some(2));
    assert!(text(&path.stderr).contains("`clips/mine.txt` is not a motion name"));
    let huge = stride(&["ablate", "--seeds", "100000000", "--out", grid_s]).unwrap();
    assert_eq!(huge.status.code(), Some(2));
    assert!(
        text(&huge.stderr).contains("more than 10000 cells"),
        "{}",
        text(&huge.stderr)
    );
    // A status longer than a pipe holds, into a pipe closed at once (`… | head`): no panic.
    let big = root.join("big-grid");
    std::fs::create_dir_all(&big).unwrap();
    std::fs::write(
        big.join("grid.json"),
        r#"{"motions": ["run"], "schemes": ["fixed"], "seeds": 9999, "config": null, "iterations": null, "samples": null}"#,
    )
    .unwrap();
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_stride"))
        .args(["ablate", "--status", big.to_str().unwrap()])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let closed = child.wait_with_output().unwrap();
    assert!(closed.status.success(), "{}", text(&closed.stderr));
    assert!(!text(&closed.stderr).contains("panicked"));
    let none = stride(&["ablate", "--status", root.to_str().unwrap()]).unwrap();
    assert_eq!(none.status.code(), Some(2));
    assert!(
        text(&none.stderr).contains("holds no grid.json"),
        "{}",
        text(&none.stderr)
    );

    ok(&stride(&["report", grid_s]).unwrap());
    let csv = std::fs::read_to_string(grid.join("report.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().skip(1).collect();
    assert_eq!(rows.len(), 2, "{csv}");
    assert!(
        rows[0].starts_with("walk,fixed,2,") && rows[1].starts_with("walk,full,2,"),
        "{csv}"
    );
    assert!(grid.join("figure1.png").is_file() && grid.join("figure1.svg").is_file());
    std::fs::remove_dir_all(root).unwrap();
}

#[test]
fn ablate_sweeps_a_key_evaluates_each_cell_and_report_compares_the_values() {
    let root = scratch("sweep");
    let grid = root.join("grid");
    let grid_s = grid.to_str().unwrap();
    let args = [
        "ablate",
        "--motions",
        "walk",
        "--schemes",
        "full",
        "--seeds",
        "2",
        "--jobs",
        "2",
        "--config",
        QUICK,
        "--iterations",
        "2",
        "--set",
        "balancer.beta=0.8,0.9",
        "--out",
        grid_s,
    ];
    let Some(out) = stride(&args) else { return };
    ok(&out);
    let record: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(grid.join("grid.json")).unwrap()).unwrap();
    assert_eq!(record["settings"][0]["key"], "balancer.beta");
    for seed in 0..2 {
        for beta in ["0.8", "0.9"] {
            let cell = grid.join(format!("walk-full-{seed}-beta_{beta}"));
            assert_eq!(summary(&cell)["complete"].as_bool(), Some(true));
            let config: toml::Table =
                toml::from_str(&std::fs::read_to_string(cell.join("config.toml")).unwrap())
                    .unwrap();
            let written = config["balancer"]["beta"].as_float().unwrap();
            assert!(
                (written - beta.parse::<f64>().unwrap()).abs() < 1e-6,
                "{written}"
            );
            // Every finished cell is evaluated, the AMP paper's measure included.
            for file in ["eval.json", "eval-random.json"] {
                let eval: serde_json::Value =
                    serde_json::from_str(&std::fs::read_to_string(cell.join(file)).unwrap())
                        .unwrap();
                let warped = eval["time_warped_error_m"].as_f64().unwrap();
                assert!(warped > 0.0 && warped < 1.0, "{file}: {warped}");
            }
        }
    }
    // A cell that lost its evaluation gets it again; nothing is retrained.
    std::fs::remove_file(grid.join("walk-full-1-beta_0.8/eval-random.json")).unwrap();
    let again = stride(&args).unwrap();
    ok(&again);
    assert!(
        text(&again.stderr).contains("0 runs to do, 4 already complete (1 of them to evaluate)"),
        "{}",
        text(&again.stderr)
    );
    assert!(grid.join("walk-full-1-beta_0.8/eval-random.json").is_file());

    ok(&stride(&["report", grid_s]).unwrap());
    let md = std::fs::read_to_string(grid.join("report.md")).unwrap();
    // β = 0.9 is `full`'s own: those runs are the plain scheme, the reference of 0.8.
    assert!(md.contains("| walk | full | 2 |"), "{md}");
    assert!(md.contains("| walk | full beta_0.8 | 2 |"), "{md}");
    assert!(
        md.contains("| walk | full | beta_0.8 (reference: default) | 2 / 2 |"),
        "{md}"
    );

    // Keys that do not exist or values of the wrong type are refused before anything runs.
    for (set, expected) in [
        ("balancer.bta=0.9", "unknown field `bta`"),
        ("balancer.beta=2", "balancer.beta"),
        ("train.epochs=1.5,2", "train.epochs"),
    ] {
        let fresh = root.join("refused");
        let out = stride(&[
            "ablate",
            "--motions",
            "walk",
            "--schemes",
            "full",
            "--seeds",
            "1",
            "--set",
            set,
            "--out",
            fresh.to_str().unwrap(),
        ])
        .unwrap();
        assert_eq!(out.status.code(), Some(2), "{set}");
        assert!(
            text(&out.stderr).contains(expected),
            "{set}: {}",
            text(&out.stderr)
        );
        assert!(!fresh.join("grid.json").exists(), "{set}");
    }
    // `train --set` sets the key in the run's configuration; a resumed run keeps its own.
    let run = root.join("run");
    ok(&stride(&[
        "train",
        "--config",
        QUICK,
        "--iterations",
        "1",
        "--set",
        "train.style_reward=log",
        "--out",
        run.to_str().unwrap(),
    ])
    .unwrap());
    let config = std::fs::read_to_string(run.join("config.toml")).unwrap();
    assert!(config.contains("style_reward = \"log\""), "{config}");
    let resumed = stride(&[
        "train",
        "--resume",
        run.to_str().unwrap(),
        "--set",
        "train.epochs=3",
    ])
    .unwrap();
    assert_eq!(resumed.status.code(), Some(2));
    assert!(
        text(&resumed.stderr).contains("--set train.epochs cannot change it"),
        "{}",
        text(&resumed.stderr)
    );
    std::fs::remove_dir_all(root).unwrap();
}

/// A run whose networks diverge stops before anything non-finite is saved: the last good
/// checkpoint stays, `summary.json` says why, and with sane learning rates the run goes on.
#[test]
fn a_diverging_run_stops_with_its_last_good_checkpoint() {
    let root = scratch("diverge");
    let run = root.join("run");
    let run_s = run.to_str().unwrap();
    let base = [
        "train",
        "--motion",
        "jog",
        "--config",
        QUICK,
        "--threads",
        "1",
    ];
    ok(&shipped_clips_only(
        &root,
        &[&base[..], &["--iterations", "4", "--out", run_s]].concat(),
    )
    .output()
    .unwrap());
    let good = std::fs::read(run.join("checkpoint.ckpt")).unwrap();
    let sane = std::fs::read_to_string(run.join("config.toml")).unwrap();
    let rates = |lr: &str| {
        ["actor_lr", "critic_lr", "disc_lr"]
            .map(|key| format!("train.{key}={lr}"))
            .into_iter()
            .flat_map(|set| ["--set".to_owned(), set])
            .collect::<Vec<String>>()
    };
    let resume = |extra: &[String]| {
        let mut args: Vec<String> = ["train", "--resume", run_s, "--iterations", "8"]
            .map(str::to_owned)
            .to_vec();
        args.extend_from_slice(extra);
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        shipped_clips_only(&root, &args).output().unwrap()
    };
    // Learning rates a million times too high: the first update from the checkpoint diverges.
    let out = resume(&rates("1e6"));
    assert_eq!(out.status.code(), Some(1));
    let said = text(&out.stderr);
    assert!(
        said.contains("training diverged at iteration 5: the "),
        "{said}"
    );
    assert!(said.contains("is not finite"), "{said}");
    assert!(
        said.contains("checkpoint.ckpt is the last good checkpoint (iteration 4)"),
        "{said}"
    );
    assert!(said.contains("--set train.actor_lr="), "{said}");
    assert_said_once(&said);
    assert_eq!(std::fs::read(run.join("checkpoint.ckpt")).unwrap(), good);
    let stopped = summary(&run);
    assert_eq!(stopped["complete"].as_bool(), Some(false));
    assert!(
        stopped["stopped"].as_str().unwrap().contains("diverged"),
        "{stopped}"
    );
    // Only the learning rates can change on a resume.
    let out = resume(&["--set".into(), "train.epochs=3".into()]);
    assert_eq!(out.status.code(), Some(2));
    // With sane rates (the policy's own for all three) it goes on from iteration 4.
    let table: toml::Table = toml::from_str(&sane).unwrap();
    let own = table["train"]["actor_lr"].as_float().unwrap().to_string();
    let out = resume(&rates(&own));
    ok(&out);
    assert!(
        text(&out.stderr).contains("resuming"),
        "{}",
        text(&out.stderr)
    );
    assert_eq!(summary(&run)["complete"].as_bool(), Some(true));
    assert_eq!(column(&run, "iteration").len(), 8);
    let record: toml::Table =
        toml::from_str(&std::fs::read_to_string(run.join("config.toml")).unwrap()).unwrap();
    assert_eq!(
        record["train"]["disc_lr"].as_float().unwrap().to_string(),
        own
    );
    std::fs::remove_dir_all(root).unwrap();
}

/// The errors a user meets, each with its cause said once, outermost first.
#[test]
fn every_error_is_said_once() {
    let root = scratch("said-once");
    let run = root.join("run");
    let run_s = run.to_str().unwrap();
    let bad_clip = root.join("bad.txt");
    std::fs::write(&bad_clip, "{\"Loop\": \"wrap\", \"Frames\": [[0.1, 1, 2]]}").unwrap();
    let no_checkpoint = root.join("empty-run");
    std::fs::create_dir_all(&no_checkpoint).unwrap();
    let base = [
        "train",
        "--motion",
        "jog",
        "--config",
        QUICK,
        "--iterations",
        "2",
    ];
    ok(
        &shipped_clips_only(&root, &[&base[..], &["--out", run_s]].concat())
            .output()
            .unwrap(),
    );
    let corrupt = root.join("corrupt");
    ok(&shipped_clips_only(
        &root,
        &[&base[..], &["--out", corrupt.to_str().unwrap()]].concat(),
    )
    .output()
    .unwrap());
    std::fs::write(corrupt.join("checkpoint.ckpt"), b"not a checkpoint at all").unwrap();
    let cases: Vec<(Vec<String>, &str)> = vec![
        (
            vec!["train".into(), "--config".into(), "/no/such.toml".into()],
            "/no/such.toml",
        ),
        (
            vec!["train".into(), "--set".into(), "balancer.bta=1".into()],
            "unknown field `bta`",
        ),
        (
            vec!["train".into(), "--resume".into(), "/no/such/run".into()],
            "/no/such/run",
        ),
        (
            vec!["eval".into(), no_checkpoint.to_str().unwrap().into()],
            "is not a stride run",
        ),
        (
            vec![
                "train".into(),
                "--resume".into(),
                corrupt.to_str().unwrap().into(),
            ],
            "checkpoint.ckpt",
        ),
        (
            vec![
                "train".into(),
                "--motion".into(),
                bad_clip.to_str().unwrap().into(),
                "--config".into(),
                QUICK.into(),
            ],
            "bad.txt",
        ),
        (
            vec![
                "ablate".into(),
                "--set".into(),
                "balancer.beta=2".into(),
                "--out".into(),
                root.join("g").to_str().unwrap().into(),
            ],
            "balancer.beta",
        ),
    ];
    for (args, expected) in cases {
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let out = shipped_clips_only(&root, &args).output().unwrap();
        assert!(!out.status.success(), "{args:?} succeeded");
        let said = text(&out.stderr);
        assert!(said.contains(expected), "{args:?}: {said}");
        assert_said_once(&said);
    }
    // A full disk, as a file-size limit makes it (the signal ignored, so writes fail instead):
    // the checkpoint (or, when the evaluation at the end comes first, the best policy's copy)
    // cannot be written, and the file and the cause are each said once.
    for (evaluate_every, file) in [("0", "checkpoint.ckpt"), ("1000", "best.ckpt")] {
        let limited = root.join(format!("limited-{evaluate_every}"));
        let script = format!(
            "trap '' XFSZ; ulimit -f 200; exec {} train --motion jog --config {QUICK} --iterations 2 --set run.evaluate_every={evaluate_every} --quiet --out {}",
            env!("CARGO_BIN_EXE_stride"),
            limited.display()
        );
        let out = std::process::Command::new("sh")
            .args(["-c", &script])
            .env_remove("STRIDE_MOTION_PATH")
            .env("STRIDE_OFFLINE", "1")
            .env("STRIDE_CACHE_DIR", root.join("no-cache"))
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(1), "{}", text(&out.stderr));
        let said = text(&out.stderr);
        assert!(said.contains(&format!("{file}: File too large")), "{said}");
        assert_said_once(&said);
    }
    std::fs::remove_dir_all(root).unwrap();
}

#[test]
fn bad_input_is_refused_with_exit_2_and_leaves_runs_alone() {
    let root = scratch("bad");
    let out_dir = root.join("run");
    let out_s = out_dir.to_str().unwrap();
    let Some(out) = stride(&[
        "train", "--motion", "moonwalk", "--config", QUICK, "--out", out_s,
    ]) else {
        return;
    };
    assert_eq!(out.status.code(), Some(2));
    assert!(
        text(&out.stderr).contains("motion `moonwalk` not found")
            && text(&out.stderr).contains("known motions")
    );
    assert!(!out_dir.exists(), "nothing is created for a failed start");

    let out = stride(&["train", "--scheme", "magic"]).unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out.stderr).contains("fixed, basic, bounded, phase, smoothing, full, auto"));

    let out = stride(&["train", "--config", "/no/such.toml"]).unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out.stderr).contains("cannot read config /no/such.toml"));

    let bad_config = root.join("bad.toml");
    std::fs::write(&bad_config, "[train]\nepochs = \"five\"\n").unwrap();
    let out = stride(&["train", "--config", bad_config.to_str().unwrap()]).unwrap();
    assert_eq!(out.status.code(), Some(2));
    let stderr = text(&out.stderr);
    assert!(
        stderr.contains("bad.toml") && stderr.contains("epochs"),
        "{stderr}"
    );

    // A folder that is not a stride run is not written into.
    let foreign = root.join("foreign");
    std::fs::create_dir_all(&foreign).unwrap();
    std::fs::write(foreign.join("notes.txt"), "mine").unwrap();
    let out = stride(&[
        "train",
        "--config",
        QUICK,
        "--out",
        foreign.to_str().unwrap(),
    ])
    .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out.stderr).contains("is not a stride run"));
    assert_eq!(std::fs::read_dir(&foreign).unwrap().count(), 1);
    let out = stride(&["train", "--resume", foreign.to_str().unwrap()]).unwrap();
    assert_eq!(out.status.code(), Some(2));

    // An existing run is neither overwritten nor resumed with other settings.
    ok(&stride(&[
        "train", "--motion", "walk", "--config", QUICK, "--out", out_s,
    ])
    .unwrap());
    let before = std::fs::read(out_dir.join("metrics.csv")).unwrap();
    let out = stride(&["train", "--config", QUICK, "--out", out_s]).unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out.stderr).contains("already holds a run"));
    let out = stride(&["train", "--resume", out_s, "--scheme", "basic"]).unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert_eq!(std::fs::read(out_dir.join("metrics.csv")).unwrap(), before);

    // A checkpoint made for environments of another shape, and a foreign checkpoint file.
    let config_path = out_dir.join("config.toml");
    let config = std::fs::read_to_string(&config_path).unwrap();
    assert!(config.contains("num_envs = 4"), "{config}");
    std::fs::write(&config_path, config.replace("num_envs = 4", "num_envs = 8")).unwrap();
    let out = stride(&["eval", out_s]).unwrap();
    assert_eq!(out.status.code(), Some(2), "{}", text(&out.stderr));
    assert!(
        text(&out.stderr).contains("num_envs"),
        "{}",
        text(&out.stderr)
    );
    std::fs::write(&config_path, &config).unwrap();
    std::fs::write(
        out_dir.join("checkpoint.ckpt"),
        b"definitely not a checkpoint",
    )
    .unwrap();
    let out = stride(&["eval", out_s]).unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(
        text(&out.stderr).contains("not a stride amp checkpoint"),
        "{}",
        text(&out.stderr)
    );
    std::fs::remove_dir_all(root).unwrap();
}

/// Learning on the humanoid, with the default configuration: one thread and a fixed seed,
/// 300 iterations (307K samples, about a minute). Measured (seed 0): the mean episode grew
/// from 31.9 to 54.7 policy steps between iterations 1–20 and 281–300, falls per iteration
/// (strays from the clip's root included) went from 31.2 to 18.6 and the task reward from
/// 0.681 to 0.781, with the pose error at 0.14 rad (the actions are corrections to the
/// clip). With learning broken (e.g. a policy that does not change), episodes stay near 32
/// steps.
#[test]
fn the_default_configuration_learns_to_walk() {
    let root = scratch("learn");
    let run = root.join("walk");
    let Some(out) = stride(&[
        "train",
        "--motion",
        "walk",
        "--threads",
        "1",
        "--seed",
        "0",
        "--iterations",
        "300",
        "--quiet",
        "--out",
        run.to_str().unwrap(),
    ]) else {
        return;
    };
    ok(&out);
    let mean = |name: &str, range: std::ops::Range<usize>| {
        let values = column(&run, name);
        values[range.clone()].iter().sum::<f64>() / range.len() as f64
    };
    let (len_first, len_last) = (
        mean("episode_length", 0..20),
        mean("episode_length", 280..300),
    );
    let (falls_first, falls_last) = (mean("falls", 0..20), mean("falls", 280..300));
    let (task_first, task_last) = (mean("task_reward", 0..20), mean("task_reward", 280..300));
    let pose_last = mean("pose_error", 280..300);
    eprintln!(
        "episode length {len_first:.1} → {len_last:.1}, falls {falls_first:.1} → {falls_last:.1}, \
         task reward {task_first:.3} → {task_last:.3}, pose error {pose_last:.3} rad"
    );
    assert!(
        len_last > 1.4 * len_first,
        "episodes did not lengthen: {len_first:.1} → {len_last:.1} steps"
    );
    assert!(
        falls_last < 0.75 * falls_first,
        "falls did not drop: {falls_first:.1} → {falls_last:.1} per iteration"
    );
    assert!(
        task_last > task_first + 0.03,
        "task reward did not rise: {task_first:.3} → {task_last:.3}"
    );
    assert!(pose_last < 0.2, "pose error {pose_last:.3} rad");
    let _ = std::fs::remove_dir_all(root);
}
