//! `stride balance` end to end, through the built binary.

use std::io::Write;
use std::process::{Command, Output, Stdio};

fn stride(args: &[&str], stdin: &str) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_stride"))
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start stride");
    // stride may exit before reading (a bad flag): a closed pipe here is fine.
    let _ = child.stdin.take().unwrap().write_all(stdin.as_bytes());
    child.wait_with_output().unwrap()
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

/// The trace of the balancer's hand-computed tests (crates/balancer/tests/schemes.rs).
const TRACE: &str = "task_abs,style_abs,style_mean
0.64,0.04,0.04
0.36,0.16,0.34
0.04,1.96,1.96
0.01,1.96,1.80
0.01,1.96,1.82
";

/// (alpha_raw, alpha) per row of the output.
fn alphas(out: &Output) -> Vec<(f32, f32)> {
    assert!(out.status.success(), "stderr: {}", text(&out.stderr));
    let stdout = text(&out.stdout);
    let mut lines = stdout.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let raw = header.iter().position(|h| *h == "alpha_raw").unwrap();
    let alpha = header.iter().position(|h| *h == "alpha").unwrap();
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (f[raw].parse().unwrap(), f[alpha].parse().unwrap())
        })
        .collect()
}

fn assert_sequence(got: &[(f32, f32)], expected: &[(f32, f32)]) {
    assert_eq!(got.len(), expected.len());
    for (k, (g, e)) in got.iter().zip(expected).enumerate() {
        assert!(
            (g.0 - e.0).abs() < 2e-6 && (g.1 - e.1).abs() < 2e-6,
            "row {}: {g:?} != {e:?}",
            k + 1
        );
    }
}

/// (alpha_raw, alpha) after each of the five rows of TRACE.
type Sequence = [(f32, f32); 5];

#[test]
fn reproduces_the_hand_computed_sequence_of_every_scheme() {
    let cases: [(&str, &str, Sequence); 6] = [
        ("fixed", "walk", [(0.5, 0.5); 5]),
        (
            "basic",
            "walk",
            [
                (0.058824, 0.058824),
                (0.068452, 0.068452),
                (0.191901, 0.191901),
                (0.290776, 0.290776),
                (0.371568, 0.371568),
            ],
        ),
        (
            "bounded",
            "walk",
            [
                (0.2, 0.4),
                (0.225701, 0.4),
                (0.398149, 0.4),
                (0.476501, 0.476501),
                (0.528954, 0.528954),
            ],
        ),
        (
            "phase",
            "jog",
            [
                (0.2, 0.7),
                (0.225701, 0.3),
                (0.398149, 0.398149),
                (0.476501, 0.476501),
                (0.528954, 0.528954),
            ],
        ),
        (
            "smoothing",
            "run",
            [
                (0.2, 0.3),
                (0.225701, 0.3),
                (0.398149, 0.349074),
                (0.476501, 0.369463),
                (0.528954, 0.385412),
            ],
        ),
        (
            "full",
            "run",
            [
                (0.2, 0.2),
                (0.225701, 0.20771),
                (0.398149, 0.30293),
                (0.476501, 0.330701),
                (0.528954, 0.350526),
            ],
        ),
    ];
    for (scheme, motion, expected) in cases {
        let out = stride(
            &["balance", "-", "--scheme", scheme, "--motion", motion],
            TRACE,
        );
        assert_sequence(&alphas(&out), &expected);
    }
}

#[test]
fn reads_a_file_keeps_its_columns_in_any_order_and_honours_progress() {
    let dir = std::env::temp_dir().join(format!("stride-balance-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("trace.csv");
    // Columns reordered, an extra column kept, and progress given: 0.1 < 0.2 holds 0.7.
    std::fs::write(
        &path,
        "iteration,style_mean,progress,task_abs,style_abs\n1,0.04,0.1,0.64,0.04\n2,0.34,0.5,0.36,0.16\n",
    )
    .unwrap();
    let out = stride(
        &[
            "balance",
            path.to_str().unwrap(),
            "--scheme",
            "phase",
            "--motion",
            "jog",
        ],
        "",
    );
    let stdout = text(&out.stdout);
    assert!(
        stdout.starts_with("iteration,style_mean,progress,task_abs,style_abs,alpha_raw,alpha\n"),
        "{stdout}"
    );
    assert!(
        stdout
            .lines()
            .nth(1)
            .unwrap()
            .starts_with("1,0.04,0.1,0.64,0.04,")
    );
    assert_sequence(&alphas(&out), &[(0.2, 0.7), (0.225701, 0.3)]);
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn overrides_change_the_result() {
    // T = 1 at k = 1: 0.04 / (0.04 + 0.64) = 0.058824, inside the custom bounds [0, 0.1].
    let out = stride(
        &[
            "balance",
            "-",
            "--scheme",
            "bounded",
            "--temperature",
            "1",
            "--bounds",
            "0,0.1",
        ],
        "task_abs,style_abs,style_mean\n0.64,0.04,0.04\n",
    );
    assert_sequence(&alphas(&out), &[(0.058824, 0.058824)]);
}

#[test]
fn a_non_finite_row_keeps_alpha_and_says_why() {
    let out = stride(
        &["balance", "-", "--scheme", "full", "--motion", "run"],
        "task_abs,style_abs,style_mean\n0.64,0.04,0.04\nNaN,0.16,0.34\n0.36,0.16,0.34\n",
    );
    let got = alphas(&out);
    assert_eq!(got[1], got[0]);
    // The third row is the second update, as if the bad row had never been there.
    assert_sequence(&got[2..], &[(0.225701, 0.20771)]);
    let stderr = text(&out.stderr);
    assert!(
        stderr.contains("<stdin>:3") && stderr.contains("task_abs is NaN"),
        "{stderr}"
    );
}

#[test]
fn bad_csv_exits_2_naming_the_line() {
    let cases = [
        (
            "task_abs,style_mean\n0.1,0.2\n",
            "<stdin>:1: missing column `style_abs`",
        ),
        (
            "task_abs,style_abs,style_mean\n0.1,0.2,0.3\n0.1,zero,0.3\n",
            "<stdin>:3: column `style_abs`: `zero` is not a number",
        ),
        (
            "task_abs,style_abs,style_mean\n0.1,0.2,0.3\n0.1,0.2\n",
            "<stdin>:3: 2 fields, but the header has 3",
        ),
        (
            "task_abs,style_abs,style_mean\n-0.1,0.2,0.3\n",
            "<stdin>:2: task_abs is -0.1",
        ),
        (
            "task_abs,style_abs,style_mean,progress\n0.1,0.2,0.3,2\n",
            "<stdin>:2: progress is 2",
        ),
        (
            "task_abs,style_abs,style_mean,alpha\n0.1,0.2,0.3,0.5\n",
            "<stdin>:1: column `alpha`",
        ),
        ("", "<stdin>: empty"),
    ];
    for (input, message) in cases {
        let out = stride(&["balance", "-", "--scheme", "basic"], input);
        let stderr = text(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{input:?}: {stderr}");
        assert!(
            stderr.contains(message),
            "{input:?}: expected `{message}` in {stderr}"
        );
        assert!(out.stdout.is_empty(), "no partial output on bad input");
    }
}

#[test]
fn bad_flags_and_missing_files_exit_2() {
    let cases: [(&[&str], &str); 4] = [
        (
            &["balance", "-", "--scheme", "magic"],
            "fixed, basic, bounded, phase, smoothing, full, auto",
        ),
        (&["balance", "-", "--scheme", "full"], "--motion"),
        (
            &["balance", "-", "--motion", "walk", "--beta", "1"],
            "--beta: beta is 1",
        ),
        (
            &["balance", "/nonexistent/trace.csv", "--scheme", "basic"],
            "cannot read /nonexistent/trace.csv",
        ),
    ];
    for (args, message) in cases {
        let out = stride(args, "task_abs,style_abs,style_mean\n");
        let stderr = text(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(
            stderr.contains(message),
            "{args:?}: expected `{message}` in {stderr}"
        );
    }
}
