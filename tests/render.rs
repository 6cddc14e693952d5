//! `stride render` and `stride eval --render` end to end: real pictures from MuJoCo's renderer,
//! read back and checked. Needs offscreen OpenGL (EGL and Mesa); where there is none the
//! drawing tests say so and stop, unless `STRIDE_REQUIRE_GL` is set (as CI sets it).

mod support;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use support::{shipped_only, text};

const QUICK: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/quick.toml");

fn scratch(name: &str) -> PathBuf {
    support::scratch("render", name)
}

fn stride(root: &Path, args: &[&str]) -> Output {
    shipped_only(root, args)
}

/// Whether the render succeeded; `false` (skip) where this machine has no offscreen GL.
fn drawn(out: &Output) -> bool {
    let stderr = text(&out.stderr);
    if !out.status.success() && stderr.contains("offscreen rendering is not available") {
        assert!(
            std::env::var_os("STRIDE_REQUIRE_GL").is_none(),
            "STRIDE_REQUIRE_GL is set but: {stderr}"
        );
        eprintln!("skipped: {stderr}");
        return false;
    }
    assert!(out.status.success(), "{stderr}");
    true
}

/// A PNG's size and RGB bytes.
fn read_png(path: &Path) -> (u32, u32, Vec<u8>) {
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb);
    buf.truncate(info.buffer_size());
    (info.width, info.height, buf)
}

/// Frame `i` of a filmstrip of frames `w` wide.
fn strip_frame(rgb: &[u8], strip_width: u32, w: u32, h: u32, i: u32) -> Vec<u8> {
    let mut out = Vec::new();
    for row in 0..h {
        let start = ((row * strip_width + i * w) * 3) as usize;
        out.extend_from_slice(&rgb[start..start + (w * 3) as usize]);
    }
    out
}

fn differing_pixels(a: &[u8], b: &[u8]) -> usize {
    a.chunks(3)
        .zip(b.chunks(3))
        .filter(|(p, q)| p.iter().zip(*q).any(|(x, y)| x.abs_diff(*y) > 24))
        .count()
}

/// Pixels of the ghost's pale orange: red well above blue.
fn orange_pixels(rgb: &[u8]) -> usize {
    rgb.chunks(3)
        .filter(|p| i32::from(p[0]) > i32::from(p[2]) + 40)
        .count()
}

#[test]
fn a_clip_renders_to_a_filmstrip_and_a_gif_whose_frames_move() {
    let root = scratch("clip");
    let out = stride(
        &root,
        &[
            "render",
            "jog",
            "--seconds",
            "1",
            "--size",
            "96x64",
            "--frames",
            "4",
            "--out",
            "jog.png",
        ],
    );
    if !drawn(&out) {
        return;
    }
    let (width, height, rgb) = read_png(&root.join("jog.png"));
    assert_eq!((width, height), (4 * 96, 64));
    let colours: std::collections::HashSet<&[u8]> = rgb.chunks(3).collect();
    assert!(
        colours.len() > 50,
        "a near-uniform picture: {} colours",
        colours.len()
    );
    let frames: Vec<Vec<u8>> = (0..4)
        .map(|i| strip_frame(&rgb, width, 96, 64, i))
        .collect();
    for pair in frames.windows(2) {
        let moved = differing_pixels(&pair[0], &pair[1]);
        assert!(
            moved > 40,
            "the character's pixels should move between frames: {moved}"
        );
    }

    let out = stride(
        &root,
        &[
            "render",
            "jog",
            "--seconds",
            "0.5",
            "--size",
            "64x48",
            "--out",
            "jog.gif",
        ],
    );
    assert!(out.status.success(), "{}", text(&out.stderr));
    let mut options = gif::DecodeOptions::new();
    options.set_color_output(gif::ColorOutput::RGBA);
    let mut decoder = options
        .read_info(std::fs::File::open(root.join("jog.gif")).unwrap())
        .unwrap();
    assert_eq!((decoder.width(), decoder.height()), (64, 48));
    let mut count = 0;
    while let Some(frame) = decoder.read_next_frame().unwrap() {
        assert_eq!((frame.width, frame.height), (64, 48));
        assert!(
            (3..=4).contains(&frame.delay),
            "30 frames per second: {}",
            frame.delay
        );
        count += 1;
    }
    assert_eq!(count, 15, "0.5 s at 30 frames per second");

    // From above, the top of the picture is floor; from the track view, sky (black).
    let top_rows_lit = |camera: &str, file: &str| {
        let out = stride(
            &root,
            &[
                "render",
                "jog",
                "--seconds",
                "0.1",
                "--size",
                "96x64",
                "--frames",
                "1",
                "--camera",
                camera,
                "--out",
                file,
            ],
        );
        assert!(out.status.success(), "{}", text(&out.stderr));
        let (_, _, rgb) = read_png(&root.join(file));
        rgb[..96 * 6 * 3]
            .chunks(3)
            .filter(|p| p.iter().any(|&c| c > 8))
            .count()
    };
    let (above, track) = (
        top_rows_lit("above", "above.png"),
        top_rows_lit("track", "track.png"),
    );
    assert!(
        above > 400 && track < 100,
        "lit pixels of the top six rows: {above} from above, {track} from the track view"
    );

    // With ffmpeg on the PATH, an MP4 (odd sizes padded to even ones).
    let ffmpeg = Command::new("ffmpeg").arg("-version").output();
    if ffmpeg.is_ok_and(|o| o.status.success()) {
        let out = stride(
            &root,
            &[
                "render",
                "jog",
                "--seconds",
                "0.5",
                "--size",
                "65x49",
                "--out",
                "jog.mp4",
            ],
        );
        assert!(out.status.success(), "{}", text(&out.stderr));
        let mp4 = std::fs::read(root.join("jog.mp4")).unwrap();
        assert_eq!(&mp4[4..8], b"ftyp", "an MP4 starts with its ftyp box");
    }
    std::fs::remove_dir_all(root).unwrap();
}

#[test]
fn a_policy_is_drawn_beside_its_ghost_and_eval_renders_its_episode() {
    let root = scratch("policy");
    let train = stride(
        &root,
        &[
            "train", "--motion", "jog", "--config", QUICK, "--quiet", "--out", "run",
        ],
    );
    assert!(train.status.success(), "{}", text(&train.stderr));
    // `render SOURCE… --seconds 0.3 … --out OUT`.
    let render = |source: &[&str], out: &str| {
        let mut args = vec!["render"];
        args.extend_from_slice(source);
        args.extend_from_slice(&[
            "--seconds",
            "0.3",
            "--size",
            "160x90",
            "--frames",
            "1",
            "--out",
            out,
        ]);
        stride(&root, &args)
    };
    if !drawn(&render(&["run"], "ghost.png")) {
        return;
    }
    assert!(render(&["run", "--no-ghost"], "alone.png").status.success());
    let (_, _, ghost) = read_png(&root.join("ghost.png"));
    let (_, _, alone) = read_png(&root.join("alone.png"));
    assert!(
        orange_pixels(&ghost) > 60,
        "the ghost: {} orange pixels",
        orange_pixels(&ghost)
    );
    assert!(
        orange_pixels(&alone) < 5,
        "no ghost: {} orange pixels",
        orange_pixels(&alone)
    );
    // The character itself is drawn in both (the rest of the picture is the same).
    assert!(differing_pixels(&ghost, &alone) < ghost.len() / 3 / 4);

    // The run's exported policy, drawn from its ONNX file and contract alone: the same picture.
    let export = stride(&root, &["export", "run"]);
    assert!(export.status.success(), "{}", text(&export.stderr));
    let exported = render(&["run", "--policy", "run/policy.onnx"], "exported.png");
    // A run and a policy file at once: which to draw is not guessed.
    assert_eq!(
        exported.status.code(),
        Some(2),
        "{}",
        text(&exported.stderr)
    );
    let exported = render(&["--policy", "run/policy.onnx"], "exported.png");
    assert!(exported.status.success(), "{}", text(&exported.stderr));
    let (_, _, from_onnx) = read_png(&root.join("exported.png"));
    assert!(
        differing_pixels(&ghost, &from_onnx) < ghost.len() / 3 / 100,
        "{} pixels differ",
        differing_pixels(&ghost, &from_onnx)
    );

    let eval = stride(&root, &["eval", "run", "--episodes", "1", "--render"]);
    assert!(eval.status.success(), "{}", text(&eval.stderr));
    let gif = std::fs::read(root.join("run/eval.gif")).unwrap();
    assert_eq!(&gif[..6], b"GIF89a");
    std::fs::remove_dir_all(root).unwrap();
}

/// Pixels of the command arrow's green: green well above red and blue.
fn green_pixels(rgb: &[u8]) -> usize {
    rgb.chunks(3)
        .filter(|p| i32::from(p[1]) > i32::from(p[0]).max(i32::from(p[2])) + 60)
        .count()
}

#[test]
fn a_steered_policy_is_drawn_with_its_command_as_an_arrow() {
    let root = scratch("steered");
    let train = |steer: bool, out: &str| {
        let mut args = vec!["train", "--motion", "jog", "--config", QUICK, "--quiet"];
        if steer {
            args.push("--steer");
        }
        args.extend_from_slice(&["--out", out]);
        let trained = stride(&root, &args);
        assert!(trained.status.success(), "{}", text(&trained.stderr));
    };
    train(true, "steered");
    let render = |extra: &[&str], out: &str| {
        let mut args = vec![
            "render",
            "steered",
            "--seconds",
            "0.2",
            "--size",
            "200x120",
            "--frames",
            "1",
            "--no-ghost",
            "--out",
            out,
        ];
        args.extend_from_slice(extra);
        stride(&root, &args)
    };
    if !drawn(&render(&["--steer", "--headings", "0:0"], "ahead.png")) {
        return;
    }
    let turned = render(&["--steer", "--headings", "0:90"], "left.png");
    assert!(turned.status.success(), "{}", text(&turned.stderr));
    let plain = render(&[], "plain.png");
    assert!(plain.status.success(), "{}", text(&plain.stderr));
    let [ahead, left, plain] =
        ["ahead.png", "left.png", "plain.png"].map(|f| read_png(&root.join(f)).2);
    for (name, rgb) in [("ahead", &ahead), ("left", &left)] {
        assert!(
            green_pixels(rgb) > 15,
            "{name}: the arrow is {} green pixels",
            green_pixels(rgb)
        );
    }
    assert!(
        green_pixels(&plain) < 5,
        "without --steer no arrow: {} green pixels",
        green_pixels(&plain)
    );
    // The arrow points where it is told: a quarter turn moves it across the picture.
    let differing = ahead
        .chunks(3)
        .zip(left.chunks(3))
        .filter(|(a, b)| (green_pixels(a) > 0) != (green_pixels(b) > 0))
        .count();
    assert!(differing > 15, "{differing} pixels change with the command");

    // A clip has no command to draw, nor has a policy trained without --steer.
    let clip = stride(&root, &["render", "jog", "--steer", "--out", "clip.png"]);
    assert_eq!(clip.status.code(), Some(2), "{}", text(&clip.stderr));
    assert!(
        text(&clip.stderr).contains("is a clip"),
        "{}",
        text(&clip.stderr)
    );
    train(false, "straight");
    let straight = stride(&root, &["render", "straight", "--steer", "--out", "s.png"]);
    assert_eq!(
        straight.status.code(),
        Some(2),
        "{}",
        text(&straight.stderr)
    );
    assert!(
        text(&straight.stderr).contains("was not trained with --steer"),
        "{}",
        text(&straight.stderr)
    );
    assert!(!root.join("clip.png").exists() && !root.join("s.png").exists());
    std::fs::remove_dir_all(root).unwrap();
}

#[test]
fn bad_sources_extensions_and_sizes_exit_2_naming_the_problem() {
    let root = scratch("bad");
    for (args, expected) in [
        (
            vec!["render", "nosuchclip"],
            "motion `nosuchclip` not found",
        ),
        (
            vec!["render", "jog", "--out", "jog.bmp"],
            "unknown extension .bmp",
        ),
        (vec!["render", "jog", "--size", "0x10"], "--size 0x10"),
        (
            vec!["render", "jog", "--size", "640by360"],
            "--size 640by360",
        ),
        (
            vec!["render", "jog", "--size", "4000x10"],
            "expected 1x1 to 1920x1080",
        ),
        (vec!["render", "jog", "--seconds=-1"], "--seconds -1"),
        (vec!["render", "no/such/run.ckpt"], "does not exist"),
    ] {
        let out = stride(&root, &args);
        let stderr = text(&out.stderr);
        if stderr.contains("offscreen rendering is not available") {
            continue;
        }
        assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(
            stderr.contains(expected),
            "{args:?}: expected `{expected}` in {stderr}"
        );
    }
    assert!(!root.join("jog.bmp").exists());
    // Without ffmpeg on the PATH, .mp4 is refused before anything is drawn.
    let out = Command::new(env!("CARGO_BIN_EXE_stride"))
        .args(["render", "jog", "--out", "jog.mp4"])
        .current_dir(&root)
        .env("PATH", root.join("empty-path"))
        .env("STRIDE_OFFLINE", "1")
        .env("STRIDE_CACHE_DIR", root.join("no-cache"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2), "{}", text(&out.stderr));
    assert!(text(&out.stderr).contains(".mp4 needs ffmpeg on the PATH"));
    assert!(!root.join("jog.mp4").exists());
    std::fs::remove_dir_all(root).unwrap();
}
