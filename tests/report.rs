//! `stride report` end to end over run folders written by the test.

use std::path::{Path, PathBuf};
use std::process::Command;

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("stride-report-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A finished run whose discriminator reward climbs linearly to `final_disc` over 20 logs
/// (the last ten logs all hold `final_disc`, so its final value is exactly that).
fn write_run(root: &Path, motion: &str, scheme: &str, seed: u64, final_disc: f64, pose: f64) {
    let folder = format!("{motion}-{scheme}-{seed}");
    write_run_in(
        root,
        &folder,
        motion,
        scheme,
        seed,
        final_disc,
        pose,
        &|_| 0.5,
    );
}

/// [`write_run`] into `folder`, with α at log k given by `alpha`.
#[allow(clippy::too_many_arguments)]
fn write_run_in(
    root: &Path,
    folder: &str,
    motion: &str,
    scheme: &str,
    seed: u64,
    final_disc: f64,
    pose: f64,
    alpha: &dyn Fn(usize) -> f64,
) {
    let dir = root.join(folder);
    std::fs::create_dir_all(&dir).unwrap();
    let mut csv = String::from("iteration,samples,alpha,disc_reward,pose_error,disc_loss\n");
    for k in 0..20 {
        let disc = final_disc * ((k + 1) as f64 / 10.0).min(1.0);
        csv.push_str(&format!(
            "{},{},{},{disc},{pose},{}\n",
            (k + 1) * 10,
            (k + 1) * 1000,
            alpha(k),
            1.0 / (k + 1) as f64
        ));
    }
    std::fs::write(dir.join("metrics.csv"), csv).unwrap();
    std::fs::write(
        dir.join("summary.json"),
        format!(
            r#"{{"motion": "{motion}", "scheme": "{scheme}", "seed": {seed}, "complete": true, "iterations": 200, "samples": 20000}}"#
        ),
    )
    .unwrap();
}

/// `stride report ROOT`, which must succeed.
fn report_ok(root: &Path) {
    let out = stride(&["report", root.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn stride(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_stride"))
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn report_tabulates_seeds_compares_with_fixed_and_draws_figure_1() {
    let root = scratch("grid");
    // fixed: 1.0 and 1.2 (mean 1.1, s.e. 0.1); full: 1.3 and 1.5 (mean 1.4, +27.3 %).
    write_run(&root, "run", "fixed", 1, 1.0, 0.30);
    write_run(&root, "run", "fixed", 2, 1.2, 0.32);
    write_run(&root, "run", "full", 1, 1.3, 0.20);
    write_run(&root, "run", "full", 2, 1.5, 0.22);
    write_run(&root, "walk", "fixed", 1, 1.29, 0.1);
    // An unfinished run is left out.
    write_run(&root, "walk", "bounded", 1, 9.0, 0.1);
    let unfinished = root.join("walk-bounded-1/summary.json");
    let text = std::fs::read_to_string(&unfinished)
        .unwrap()
        .replace("true", "false");
    std::fs::write(unfinished, text).unwrap();

    report_ok(&root);

    let csv = std::fs::read_to_string(root.join("report.csv")).unwrap();
    let rows: Vec<Vec<&str>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    assert_eq!(rows.len(), 3, "{csv}");
    let get = |motion: &str, scheme: &str| {
        rows.iter()
            .find(|r| r[0] == motion && r[1] == scheme)
            .unwrap()
            .clone()
    };
    let num = |s: &str| s.parse::<f64>().unwrap();
    let fixed = get("run", "fixed");
    assert_eq!(fixed[2], "2");
    assert!(
        (num(fixed[3]) - 1.1).abs() < 1e-9 && (num(fixed[4]) - 0.1).abs() < 1e-9,
        "{fixed:?}"
    );
    let full = get("run", "full");
    assert!(
        (num(full[5]) - (1.4 - 1.1) / 1.1 * 100.0).abs() < 1e-9,
        "{full:?}"
    );
    assert!((num(full[6]) - 0.21).abs() < 1e-9);
    // A linear climb over 10 logs, then flat: the mean of the last 10 logs is 0.85 of the
    // final value at the 14th log and within 10 % from the 15th on (iteration 150).
    assert_eq!(num(full[9]), 150.0);
    // The last ten logs are constant: no variance.
    assert!(num(full[8]).abs() < 1e-12);

    let md = std::fs::read_to_string(root.join("report.md")).unwrap();
    assert!(
        md.contains("| run | full | 2 | 1.400 ± 0.100 | +27.3 ± 12.9 % |"),
        "{md}"
    );
    assert!(!md.contains("bounded"));

    let png = std::fs::read(root.join("figure1.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    assert!(
        png.len() > 10_000,
        "a blank image would compress to almost nothing"
    );
    let svg = std::fs::read_to_string(root.join("figure1.svg")).unwrap();
    for text in [
        "(a) disc_loss on run",
        "(b) discriminator reward",
        "(c) improvement over fixed",
        "full",
    ] {
        assert!(svg.contains(text), "figure1.svg lacks `{text}`");
    }

    // Archived runs keep their metrics gzipped: the report is the same.
    for run in ["run-fixed-1", "run-full-2"] {
        let plain = root.join(run).join("metrics.csv");
        let mut gz = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::best());
        std::io::Write::write_all(&mut gz, &std::fs::read(&plain).unwrap()).unwrap();
        std::fs::write(root.join(run).join("metrics.csv.gz"), gz.finish().unwrap()).unwrap();
        std::fs::remove_file(plain).unwrap();
    }
    report_ok(&root);
    assert_eq!(
        std::fs::read_to_string(root.join("report.csv")).unwrap(),
        csv
    );
    std::fs::write(root.join("run-full-2/metrics.csv.gz"), b"not gzip").unwrap();
    let out = stride(&["report", root.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("metrics.csv.gz: not a gzipped metrics.csv"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    std::fs::remove_dir_all(root).unwrap();
}

#[test]
fn report_judges_the_papers_claims_and_names_the_cells_a_grid_lacks() {
    let root = scratch("claims");
    let seeds = |scheme: &str, values: &[f64]| {
        for (seed, &v) in values.iter().enumerate() {
            write_run(&root, "run", scheme, seed as u64, v, 0.2);
        }
    };
    seeds("fixed", &[0.60, 0.64, 0.68]); // 0.64 ± 0.023, the paper's baseline
    seeds("bounded", &[1.15, 1.17, 1.19]); // +82.8 % claimed, +82.8 ± 4.0 % here
    seeds("phase", &[0.63, 0.64, 0.65]); // −5.6 % claimed (no material change), 0 ± 4 % here
    seeds("smoothing", &[0.40, 0.42, 0.44]); // +115.9 % claimed, −34 % here
    seeds("basic", &[0.9]); // one seed: no standard error
    std::fs::write(
        root.join("grid.json"),
        r#"{"motions": ["run"], "schemes": ["fixed", "basic", "bounded", "phase", "smoothing"],
            "seeds": 3, "config": null, "iterations": null, "samples": null}"#,
    )
    .unwrap();

    report_ok(&root);
    let md = std::fs::read_to_string(root.join("report.md")).unwrap();
    for line in [
        "| run | fixed | disc reward 0.64 | 0.640 ± 0.023 | (baseline) |",
        "| run | bounded | +82.8 % | +82.8 ± 4.0 % | **held** |",
        "| run | phase | -5.6 % | +0.0 ± 3.7 % | **held** |",
        "| run | smoothing | +115.9 % | -34.4 ± 4.0 % | **not held** |",
        "| run | basic | +31.2 % | +40.6 % | **inconclusive** |",
    ] {
        assert!(md.contains(line), "report.md lacks `{line}`:\n{md}");
    }
    assert!(
        md.contains("4 of the paper's 12 claims are in this grid"),
        "{md}"
    );
    assert!(
        md.contains("2 cells of the grid are not done")
            && md.contains("run-basic-1 (not started), run-basic-2 (not started)"),
        "{md}"
    );
    let csv = std::fs::read_to_string(root.join("report.csv")).unwrap();
    let verdicts: Vec<(String, String)> = csv
        .lines()
        .skip(1)
        .map(|l| {
            let cols: Vec<&str> = l.split(',').collect();
            (cols[1].to_owned(), cols[cols.len() - 1].to_owned())
        })
        .collect();
    assert_eq!(
        verdicts,
        [
            ("fixed", ""),
            ("basic", "inconclusive"),
            ("bounded", "held"),
            ("phase", "held"),
            ("smoothing", "not held")
        ]
        .map(|(a, b)| (a.to_owned(), b.to_owned())),
        "{csv}"
    );
    std::fs::remove_dir_all(root).unwrap();
}

#[test]
fn report_compares_swept_settings_with_their_reference_and_judges_section_6_3() {
    let root = scratch("sweep");
    let sweep = root.join("beta");
    std::fs::create_dir_all(&sweep).unwrap();
    std::fs::write(
        sweep.join("grid.json"),
        r#"{"motions": ["run"], "schemes": ["full"], "seeds": 3, "config": null,
            "iterations": null, "samples": null,
            "settings": [{"key": "balancer.beta", "values": ["0.85", "0.9", "0.95"]}]}"#,
    )
    .unwrap();
    // β = 0.9 (the preset's): 1.0 ± 0.01; 0.95: 20 % lower; 0.85: the same as 0.9. α moves
    // by 0.01 a log at 0.85 and not at all otherwise.
    for (value, disc) in [("0.85", 1.0), ("0.9", 1.0), ("0.95", 0.8)] {
        for (seed, jitter) in [(0, -0.01), (1, 0.0), (2, 0.01)] {
            let folder = format!("run-full-{seed}-beta_{value}");
            let step = if value == "0.85" { 0.01 } else { 0.0 };
            write_run_in(
                &sweep,
                &folder,
                "run",
                "full",
                seed,
                disc + jitter,
                0.2,
                &|k| 0.4 + step * (k % 2) as f64,
            );
            std::fs::write(
                sweep.join(&folder).join("config.toml"),
                format!(
                    "[run]\nmotion = \"run\"\nscheme = \"full\"\n\n[balancer]\nbeta = {value}\n"
                ),
            )
            .unwrap();
            std::fs::write(
                sweep.join(&folder).join("eval-random.json"),
                r#"{"pose_error": 0.12, "time_warped_error_m": 0.05, "falls": 2, "episodes": 20}"#,
            )
            .unwrap();
        }
    }
    // A second folder: the plain grid of run, with `fixed`.
    let plain = root.join("plain");
    for seed in 0..3 {
        write_run(&plain, "run", "fixed", seed, 0.9 + 0.01 * seed as f64, 0.2);
    }

    // Two folders need somewhere for the report.
    let out = stride(&["report", sweep.to_str().unwrap(), plain.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--out DIR"));

    let all = root.join("all");
    let out = stride(&[
        "report",
        sweep.to_str().unwrap(),
        plain.to_str().unwrap(),
        "--out",
        all.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let md = std::fs::read_to_string(all.join("report.md")).unwrap();
    for line in [
        // β = 0.9 is the preset's value: its runs are the plain `full` runs, against `fixed`.
        "| run | full | 3 | 1.000 ± 0.006 | +9.9 ± 0.9 % | 0.200 ± 0.000 | – | 0.120 ± 0.000 | 0.050 ± 0.000 | 0.10 ± 0.00 |",
        "| run | full beta_0.95 | 3 | 0.800 ± 0.006 |",
        "| run | full | beta_0.95 (reference: default) | 3 / 3 | 0.800 ± 0.006 / 1.000 ± 0.006 | -20.0 ± 0.8 % |",
        "| β = 0.9 beats 0.95 (\"too slow\") | disc reward of 0.95 against 0.9 | -20.0 ± 0.8 % | **held** |",
        "| β = 0.9 beats 0.85 (\"unstable\") | disc reward of 0.85 against 0.9 | +0.0 ± 0.8 % | **not held** |",
        "2 of Section 6.3's 5 claims are in this report",
    ] {
        assert!(md.contains(line), "report.md lacks `{line}`:\n{md}");
    }
    // Settings carry no claim of Section 6: only `full` (no claim) and `fixed` are judged.
    assert!(md.contains("0 of the paper's 12 claims"), "{md}");
    let csv = std::fs::read_to_string(all.join("report.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let at = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let row = csv
        .lines()
        .find(|l| l.contains(",beta_0.85,"))
        .unwrap_or_else(|| panic!("{csv}"));
    let cols: Vec<&str> = row.split(',').collect();
    // α alternates 0.4, 0.41: steps of 0.01, weights 0.2 and 0.18 apart.
    assert!((cols[at("alpha_step_mean")].parse::<f64>().unwrap() - 0.01).abs() < 1e-9);
    assert!((cols[at("weight_gap_mean")].parse::<f64>().unwrap() - 0.19).abs() < 1e-9);
    assert!((cols[at("time_warped_error_mean")].parse::<f64>().unwrap() - 0.05).abs() < 1e-12);
    for file in ["figure1.png", "figure1.svg", "alpha.png", "alpha.svg"] {
        assert!(all.join(file).is_file(), "{file}");
    }
    let svg = std::fs::read_to_string(all.join("alpha.svg")).unwrap();
    assert!(
        svg.contains("full beta_0.85") && svg.contains("fixed"),
        "alpha.svg"
    );
    std::fs::remove_dir_all(root).unwrap();
}

#[test]
fn folders_without_runs_and_damaged_runs_are_errors() {
    let empty = scratch("empty");
    let out = stride(&["report", empty.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("holds no finished runs"));

    write_run(&empty, "walk", "fixed", 1, 1.0, 0.1);
    std::fs::write(
        empty.join("walk-fixed-1/metrics.csv"),
        "iteration,disc_reward,pose_error\n1,abc,0.1\n",
    )
    .unwrap();
    let out = stride(&["report", empty.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("metrics.csv:2: column `disc_reward`: `abc` is not a number"),
        "{stderr}"
    );

    std::fs::write(empty.join("walk-fixed-1/summary.json"), "{not json").unwrap();
    let out = stride(&["report", empty.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("summary.json: not a stride run summary")
    );

    let out = stride(&["report", "/no/such/folder"]);
    assert_eq!(out.status.code(), Some(2));
    std::fs::remove_dir_all(empty).unwrap();
}

#[test]
fn steered_runs_get_the_steered_section_with_differences_from_fixed() {
    let root = scratch("steered");
    // fixed's heading error 40–44°, full's 20–22°: far beyond twice the standard error; the
    // pose errors differ by less than their noise.
    for (scheme, headings, poses) in [
        ("fixed", [40.0, 42.0, 44.0], [0.12, 0.14, 0.13]),
        ("full", [20.0, 21.0, 22.0], [0.13, 0.12, 0.14]),
    ] {
        for seed in 0..3u64 {
            write_run(&root, "run", scheme, seed, 0.6, 0.2);
            let k = seed as usize;
            std::fs::write(
                root.join(format!("run-{scheme}-{seed}/eval-steer.json")),
                format!(
                    r#"{{"episodes": 10, "falls": {}, "pose_error": {}, "disc_reward": 0.5,
                        "steer": {{"heading_error_deg": {}}}}}"#,
                    k, poses[k], headings[k]
                ),
            )
            .unwrap();
        }
    }
    report_ok(&root);
    let md = std::fs::read_to_string(root.join("report.md")).unwrap();
    let section = &md[md.find("## Steered evaluation").expect("the section")..];
    let full = section
        .lines()
        .find(|l| l.starts_with("| run | full |"))
        .unwrap();
    // Heading: 21.0 ± 0.6 against 42.0 ± 1.2, Δ −21.0 ± 1.3, bold; pose Δ +0.000, not bold.
    assert!(full.contains("21.0 ± 0.6"), "{full}");
    assert!(full.contains("**-21.0 ± 1.3**"), "{full}");
    assert!(full.contains("| +0.000 ± 0.008 |"), "{full}");
    let fixed = section
        .lines()
        .find(|l| l.starts_with("| run | fixed |"))
        .unwrap();
    assert!(!fixed.contains("**"), "{fixed}");
    assert!(
        !md.contains("during training"),
        "no run recorded evaluations"
    );
    // Training's own steered evaluations, averaged over each run's last third (samples above
    // 13,333 of 20,000): fixed falls in 10 of 20 there, full in 16 (the evaluation at 10,000
    // samples, all 20 down, is before the tail and not counted).
    for (scheme, late_falls) in [("fixed", 10), ("full", 16)] {
        for seed in 0..3u64 {
            let summary = root.join(format!("run-{scheme}-{seed}/summary.json"));
            let evaluation = |samples: u64, falls: u64, heading: f64| {
                format!(
                    r#"{{"iteration": {}, "samples": {samples}, "start_fell": false,
                        "random_falls": 0, "random_episodes": 20, "pose_error": 0.1,
                        "steered": {{"falls": {falls}, "episodes": 20,
                        "heading_error_deg": {heading}, "pose_error": 0.2}}}}"#,
                    samples / 100
                )
            };
            let evaluations = [
                evaluation(10_000, 20, 90.0),
                evaluation(15_000, late_falls + seed % 2, 10.0 + seed as f64),
                evaluation(20_000, late_falls - seed % 2, 12.0 + seed as f64),
            ]
            .join(",");
            std::fs::write(
                &summary,
                format!(
                    r#"{{"motion": "run", "scheme": "{scheme}", "seed": {seed}, "complete": true,
                        "iterations": 200, "samples": 20000, "evaluations": [{evaluations}]}}"#
                ),
            )
            .unwrap();
        }
    }
    report_ok(&root);
    let md = std::fs::read_to_string(root.join("report.md")).unwrap();
    let tail = &md[md.find("during training").expect("the training table")..];
    assert!(
        tail.contains("| corr(α, heading error) | Δ vs fixed |"),
        "{tail}"
    );
    let full = tail
        .lines()
        .find(|l| l.starts_with("| run | full |"))
        .unwrap();
    // Heading 12 ± 0.58 in both; falls 0.80 against 0.50, Δ +0.30 ± 0.00, bold.
    assert!(full.contains("| 12.0 ± 0.6 | +0.0 ± 0.8 |"), "{full}");
    assert!(
        full.contains("| 0.80 ± 0.00 | **+0.30 ± 0.00** |"),
        "{full}"
    );
    let csv = std::fs::read_to_string(root.join("report.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let column = header
        .iter()
        .position(|c| *c == "steer_training_fall_rate_mean")
        .expect("the training column");
    let row = csv.lines().find(|l| l.starts_with("run,full,")).unwrap();
    assert_eq!(row.split(',').count(), header.len(), "{row}");
    let value: f64 = row.split(',').nth(column).unwrap().parse().unwrap();
    assert!((value - 0.8).abs() < 1e-12, "{row}");
    // A damaged steered evaluation names its file.
    std::fs::write(
        root.join("run-full-0/eval-steer.json"),
        r#"{"episodes": 10}"#,
    )
    .unwrap();
    let out = stride(&["report", root.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("run-full-0/eval-steer.json"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    std::fs::remove_dir_all(root).unwrap();
}
