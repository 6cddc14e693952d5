//! `stride render SOURCE`: pictures of a trained policy beside its reference (a run directory
//! or checkpoint, run as `eval` runs it) or of a clip's kinematic playback — an animated GIF, a
//! PNG filmstrip, or an MP4 through `ffmpeg` — drawn by MuJoCo's renderer ([`sim::render`]).

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use anyhow::Context;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use sim::render::{CameraView, RenderError, Renderer};

use crate::cli::RenderArgs;
use crate::error::bad_input;
use crate::output::write_atomically;

/// Frames per second of simulated time (the policy's rate).
pub const FPS: f64 = 30.0;

/// What a render writes, by the output's extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    Gif,
    /// A filmstrip: frames side by side.
    Png,
    Mp4,
}

impl Format {
    pub fn of(path: &Path) -> anyhow::Result<Format> {
        match path.extension().and_then(|e| e.to_str()) {
            Some("gif") => Ok(Format::Gif),
            Some("png") => Ok(Format::Png),
            Some("mp4") => Ok(Format::Mp4),
            other => Err(bad_input(format!(
                "--out {}: unknown extension {}; expected .gif (animated), .png (a filmstrip) or .mp4 (needs ffmpeg)",
                path.display(),
                other.map_or("(none)".to_owned(), |e| format!(".{e}"))
            ))),
        }
    }
}

/// Poses to draw, one per frame: the character's `qpos` and, for a policy, its reference's;
/// for a steered policy, the commanded direction of travel at each frame (world yaw, rad),
/// drawn as an arrow.
pub struct Frames {
    pub poses: Vec<(Vec<f64>, Option<Vec<f64>>)>,
    pub commands: Option<Vec<f64>>,
}

impl Frames {
    /// From trajectory frames as evaluation records them: time, `qpos`, reference `qpos`.
    pub fn from_trajectory(frames: &[Vec<f32>], nq: usize) -> Frames {
        let poses = frames
            .iter()
            .filter(|f| f.len() == 1 + 2 * nq)
            .map(|f| {
                let to_f64 = |s: &[f32]| s.iter().map(|&x| f64::from(x)).collect::<Vec<f64>>();
                (to_f64(&f[1..1 + nq]), Some(to_f64(&f[1 + nq..])))
            })
            .collect();
        Frames {
            poses,
            commands: None,
        }
    }
}

pub fn run(args: &RenderArgs) -> anyhow::Result<()> {
    let (width, height) = parse_size(&args.size)?;
    if !(args.seconds.is_finite() && args.seconds > 0.0) {
        return Err(bad_input(format!(
            "--seconds {} must be a positive number",
            args.seconds
        )));
    }
    if args.frames == 0 {
        return Err(bad_input("--frames must be at least 1"));
    }
    let pretrained = args
        .policy
        .as_ref()
        .is_some_and(|p| p.as_os_str() == crate::pretrained::PRETRAINED);
    let source_text = match (&args.policy, &args.source) {
        (Some(_), Some(motion)) if pretrained => motion.clone(),
        (Some(_), None) if pretrained => crate::pretrained::DEFAULT_MOTION.to_owned(),
        (Some(policy), None) => policy.display().to_string(),
        (Some(policy), Some(source)) => {
            return Err(bad_input(format!(
                "--policy {} draws that file; drop `{source}` (a motion goes with --policy {})",
                policy.display(),
                crate::pretrained::PRETRAINED
            )));
        }
        (None, Some(source)) => source.clone(),
        (None, None) => return Err(bad_input("give a run, a clip or --policy FILE.onnx")),
    };
    let source = Path::new(&source_text);
    let exported =
        !pretrained && (args.policy.is_some() || source.extension().is_some_and(|e| e == "onnx"));
    let is_run =
        !pretrained && (source.is_dir() || source.extension().is_some_and(|e| e == "ckpt"));
    if args.steering.steer && !(is_run || exported || pretrained) {
        return Err(bad_input(format!(
            "--steer: `{source_text}` is a clip; commands steer a policy trained with --steer (give its run)"
        )));
    }
    let out = args.out.clone().unwrap_or_else(|| {
        if pretrained {
            PathBuf::from(format!("pretrained-{source_text}.gif"))
        } else if exported {
            source.with_file_name(format!(
                "{}-render.gif",
                source.file_stem().unwrap_or_default().to_string_lossy()
            ))
        } else if is_run {
            let dir = if source.is_dir() {
                source
            } else {
                source.parent().unwrap_or(Path::new("."))
            };
            dir.join(if args.steering.steer {
                "render-steer.gif"
            } else {
                "render.gif"
            })
        } else {
            PathBuf::from(format!(
                "{}.gif",
                source
                    .file_stem()
                    .map_or("clip".into(), |s| s.to_string_lossy())
            ))
        }
    });
    let format = Format::of(&out)?;
    if format == Format::Mp4 && !ffmpeg_found() {
        return Err(bad_input(format!(
            "--out {}: .mp4 needs ffmpeg on the PATH, which has none; write a .gif or a .png instead, or install ffmpeg",
            out.display()
        )));
    }
    let humanoid = std::sync::Arc::new(sim::Humanoid::new().context("loading the humanoid model")?);
    let steps = (args.seconds * FPS).round().max(1.0) as usize;
    let frames = if is_run || exported || pretrained {
        let rolled = if pretrained {
            crate::eval::RolloutSource::Pretrained(&source_text)
        } else if exported {
            crate::eval::RolloutSource::Exported(source)
        } else {
            crate::eval::RolloutSource::Run(source)
        };
        let (frames, what) = crate::eval::rollout(
            rolled,
            steps,
            args.episodes_from.phase,
            args.episodes_from.seed,
            args.episodes_from.clip.as_deref(),
            &args.steering,
        )?;
        eprintln!("stride: rendering {what}");
        frames
    } else {
        let motion = crate::motion::resolve(&source_text)?;
        eprintln!(
            "stride: rendering the playback of {} ({})",
            motion.name, motion.origin
        );
        let mut qpos = vec![0.0; humanoid.nq()];
        let poses = (0..steps)
            .map(|k| {
                motion
                    .clip
                    .pose_at(k as f64 / FPS)
                    .write_qpos(&humanoid, &mut qpos);
                (qpos.clone(), None)
            })
            .collect();
        Frames {
            poses,
            commands: None,
        }
    };
    let view = args.camera.view();
    let bytes = draw(
        &humanoid,
        &frames,
        width,
        height,
        view,
        !args.no_ghost,
        format,
        args.frames,
    )?;
    write_atomically(&out, &bytes)?;
    eprintln!(
        "stride: wrote {} ({} frames, {width}x{height})",
        out.display(),
        if format == Format::Png {
            args.frames.min(frames.poses.len())
        } else {
            frames.poses.len()
        }
    );
    Ok(())
}

/// `WxH` as a size.
pub fn parse_size(text: &str) -> anyhow::Result<(u32, u32)> {
    let bad = || {
        bad_input(format!(
            "--size {text}: expected WIDTHxHEIGHT with both at least 1 (e.g. 640x360)"
        ))
    };
    let (w, h) = text.split_once('x').ok_or_else(bad)?;
    let (w, h): (u32, u32) = (w.parse().map_err(|_| bad())?, h.parse().map_err(|_| bad())?);
    if w == 0 || h == 0 {
        return Err(bad());
    }
    Ok((w, h))
}

/// Draws `frames` and encodes them as `format` (a filmstrip of `strip_frames` for PNG).
#[allow(clippy::too_many_arguments)]
pub fn draw(
    humanoid: &std::sync::Arc<sim::Humanoid>,
    frames: &Frames,
    width: u32,
    height: u32,
    view: CameraView,
    ghost: bool,
    format: Format,
    strip_frames: usize,
) -> anyhow::Result<Vec<u8>> {
    if frames.poses.is_empty() {
        return Err(anyhow::anyhow!("nothing to draw: no frames"));
    }
    let mut renderer = Renderer::new(humanoid, width, height, view).map_err(|e| match e {
        RenderError::Size { .. } => bad_input(format!("--size: {e}")),
        other => anyhow::Error::new(other),
    })?;
    let picks: Vec<usize> = match format {
        Format::Png => {
            let n = strip_frames.min(frames.poses.len());
            (0..n)
                .map(|i| i * (frames.poses.len() - 1) / (n - 1).max(1))
                .collect()
        }
        _ => (0..frames.poses.len()).collect(),
    };
    let progress = progress_bar(picks.len());
    let mut images = Vec::with_capacity(picks.len());
    for &i in &picks {
        let (qpos, reference) = &frames.poses[i];
        let reference = reference.as_deref().filter(|_| ghost);
        let arrow = frames.commands.as_ref().and_then(|c| c.get(i).copied());
        images.push(renderer.draw(qpos, reference, arrow)?.to_vec());
        progress.inc(1);
    }
    progress.finish_and_clear();
    match format {
        Format::Gif => encode_gif(&images, width, height),
        Format::Png => encode_filmstrip(&images, width, height),
        Format::Mp4 => encode_mp4(&images, width, height),
    }
}

fn progress_bar(len: usize) -> ProgressBar {
    let bar = ProgressBar::with_draw_target(Some(len as u64), ProgressDrawTarget::stderr());
    if let Ok(style) = ProgressStyle::with_template("{bar:40} {pos}/{len} frames, {eta} left") {
        bar.set_style(style);
    }
    bar
}

/// An endlessly looping GIF at 30 frames per second (delays of 3 and 4 hundredths alternating).
fn encode_gif(images: &[Vec<u8>], width: u32, height: u32) -> anyhow::Result<Vec<u8>> {
    let (w, h) = (
        u16::try_from(width).context("GIF width")?,
        u16::try_from(height).context("GIF height")?,
    );
    let mut bytes = Vec::new();
    {
        let mut encoder = gif::Encoder::new(&mut bytes, w, h, &[]).context("encoding the GIF")?;
        encoder
            .set_repeat(gif::Repeat::Infinite)
            .context("encoding the GIF")?;
        for (k, rgb) in images.iter().enumerate() {
            let mut frame = gif::Frame::from_rgb_speed(w, h, rgb, 10);
            let at = |k: usize| (k as f64 * 100.0 / FPS).round() as u16;
            frame.delay = at(k + 1) - at(k);
            encoder.write_frame(&frame).context("encoding the GIF")?;
        }
    }
    Ok(bytes)
}

/// The frames side by side in one PNG.
fn encode_filmstrip(images: &[Vec<u8>], width: u32, height: u32) -> anyhow::Result<Vec<u8>> {
    let n = images.len() as u32;
    let (w, h) = (width as usize, height as usize);
    let mut strip = vec![0u8; w * n as usize * h * 3];
    for (i, image) in images.iter().enumerate() {
        for row in 0..h {
            let src = &image[row * w * 3..(row + 1) * w * 3];
            let start = (row * w * n as usize + i * w) * 3;
            strip[start..start + w * 3].copy_from_slice(src);
        }
    }
    crate::output::encode_png_rgb(&strip, width * n, height)
}

fn ffmpeg_found() -> bool {
    Command::new("ffmpeg")
        .arg("-version")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

/// H.264 in MP4 through `ffmpeg` (raw RGB frames on its input, the file on its output).
fn encode_mp4(images: &[Vec<u8>], width: u32, height: u32) -> anyhow::Result<Vec<u8>> {
    let mut child = Command::new("ffmpeg")
        .args(["-loglevel", "error", "-f", "rawvideo", "-pix_fmt", "rgb24"])
        .args(["-s", &format!("{width}x{height}"), "-r", "30", "-i", "-"])
        // Even sizes for yuv420p; a fragmented MP4 can be written to a pipe.
        .args(["-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2", "-pix_fmt", "yuv420p"])
        .args(["-movflags", "frag_keyframe+empty_moov", "-f", "mp4", "-"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| {
            bad_input(format!(
                ".mp4 needs ffmpeg on the PATH ({e}); write a .gif or a .png instead, or install ffmpeg"
            ))
        })?;
    let mut stdin = child.stdin.take().context("ffmpeg's input")?;
    let frames = images.to_vec();
    let feeder = std::thread::spawn(move || -> std::io::Result<()> {
        for rgb in &frames {
            stdin.write_all(rgb)?;
        }
        Ok(())
    });
    let output = child.wait_with_output().context("running ffmpeg")?;
    let fed = feeder
        .join()
        .map_err(|_| anyhow::anyhow!("feeding ffmpeg"))?;
    if !output.status.success() || fed.is_err() {
        return Err(anyhow::anyhow!(
            "ffmpeg failed ({}): {}",
            output.status,
            String::from_utf8_lossy(&output.stderr).trim()
        ));
    }
    Ok(output.stdout)
}
