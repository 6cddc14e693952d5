//! `stride motion info|play`: what a `--motion` argument resolves to, and its kinematic playback.

use std::io::Write;
use std::path::Path;
use std::sync::Arc;

use anyhow::Context;
use balancer::Bounds;
use serde::Deserialize;
use sim::{Humanoid, Motion, MotionError, MotionSet, Resolver};

use crate::cli::{MotionCommand, PlayArgs};
use crate::error::bad_input;
use crate::output::write_atomically;

pub fn run(command: &MotionCommand) -> anyhow::Result<()> {
    match command {
        MotionCommand::Info { motion } => info(motion),
        MotionCommand::Play(args) => play(args),
    }
}

/// What `--motion` names for training: one clip, or a dataset of clips (a `.toml` file).
pub struct Motions {
    /// The motion's name (a dataset's `name`, else its file stem).
    pub name: String,
    /// Where it came from, for messages.
    pub origin: String,
    pub set: MotionSet,
    /// The α bounds a dataset file sets.
    pub bounds: Option<Bounds>,
}

/// A dataset file: clips (names or paths) with weights.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct DatasetFile {
    name: Option<String>,
    bounds: Option<Bounds>,
    #[serde(default)]
    clips: Vec<DatasetEntry>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct DatasetEntry {
    /// A motion name or a clip path (relative to the dataset's folder).
    motion: String,
    #[serde(default = "one")]
    weight: f64,
    /// The clip's name in the set (default: the motion's name).
    name: Option<String>,
}

fn one() -> f64 {
    1.0
}

/// Whether a `--motion` argument names a dataset file.
pub fn is_dataset(name_or_path: &str) -> bool {
    name_or_path.ends_with(".toml")
}

/// Resolves a `--motion` argument to what a run trains on: a dataset file, or one clip (a set
/// of one).
pub fn resolve_motions(name_or_path: &str) -> anyhow::Result<Motions> {
    if !is_dataset(name_or_path) {
        let motion = resolve(name_or_path)?;
        return Ok(Motions {
            set: MotionSet::single(motion.name.clone(), Arc::new(motion.clip)),
            name: motion.name,
            origin: motion.origin.to_string(),
            bounds: None,
        });
    }
    let path = Path::new(name_or_path);
    let text = std::fs::read_to_string(path)
        .map_err(|e| bad_input(format!("cannot read dataset {}: {e}", path.display())))?;
    let file = parse_dataset(&text, &path.display().to_string())?;
    let at = |message: String| bad_input(format!("{}: {message}", path.display()));
    let folder = path.parent().unwrap_or(Path::new(""));
    let mut entries = Vec::with_capacity(file.clips.len());
    for (i, entry) in file.clips.iter().enumerate() {
        let place = format!("clips[{}] (`{}`)", i + 1, entry.motion);
        // A relative clip path is read from the dataset's folder, wherever stride runs.
        let looks_like_path = entry.motion.contains('/')
            || entry.motion.ends_with(".txt")
            || entry.motion.ends_with(".json");
        let target = if looks_like_path && Path::new(&entry.motion).is_relative() {
            folder.join(&entry.motion).display().to_string()
        } else {
            entry.motion.clone()
        };
        let motion = resolve(&target)
            .map_err(|e| at(format!("{place}: {}", crate::error::said_once(&e))))?;
        let name = entry.name.clone().unwrap_or(motion.name);
        entries.push((name, Arc::new(motion.clip), entry.weight));
    }
    let set = MotionSet::new(entries).map_err(|e| at(e.to_string()))?;
    let name = file.name.unwrap_or_else(|| {
        path.file_stem()
            .map_or("dataset".into(), |s| s.to_string_lossy().into_owned())
    });
    Ok(Motions {
        origin: format!("dataset {} of {} clips", path.display(), set.len()),
        name,
        set,
        bounds: file.bounds,
    })
}

/// A dataset file's text, checked as far as it can be without its clips: TOML of the known
/// keys, bounds in [0, 1] in order, at least one clip, no dataset within a dataset (weights
/// are checked with the clips, by [`MotionSet::new`]). Errors start with `source`.
fn parse_dataset(text: &str, source: &str) -> anyhow::Result<DatasetFile> {
    let at = |message: String| bad_input(format!("{source}: {message}"));
    let file: DatasetFile = toml::from_str(text).map_err(|e| at(e.message().to_owned()))?;
    if let Some(b) = file.bounds {
        let valid = |x: f32| x.is_finite() && (0.0..=1.0).contains(&x);
        if !(valid(b.min) && valid(b.max) && b.min <= b.max) {
            return Err(at(format!("bounds {b}: expected 0 <= min <= max <= 1")));
        }
    }
    if file.clips.is_empty() {
        return Err(at(
            "lists no clips; add [[clips]] entries with `motion = \"NAME or PATH\"`".into(),
        ));
    }
    for (i, entry) in file.clips.iter().enumerate() {
        if is_dataset(&entry.motion) {
            return Err(at(format!(
                "clips[{}] (`{}`): a dataset cannot list another dataset",
                i + 1,
                entry.motion
            )));
        }
    }
    Ok(file)
}

/// Resolves a `--motion` argument as every command does, telling the user of downloads on
/// stderr.
pub fn resolve(name_or_path: &str) -> anyhow::Result<Motion> {
    Resolver::from_env()
        .resolve(name_or_path, &mut |notice| eprintln!("stride: {notice}"))
        .map_err(|e| match e {
            MotionError::Fetch(_) => anyhow::Error::new(e),
            other => bad_input(other.to_string()),
        })
}

fn info(name_or_path: &str) -> anyhow::Result<()> {
    if is_dataset(name_or_path) {
        let motions = resolve_motions(name_or_path)?;
        let mut out = std::io::stdout().lock();
        writeln!(out, "dataset   {}", motions.name)?;
        writeln!(out, "source    {}", motions.origin)?;
        if let Some(bounds) = motions.bounds {
            writeln!(out, "bounds    {bounds}")?;
        }
        for i in 0..motions.set.len() {
            let clip = motions.set.clip(i);
            writeln!(
                out,
                "clip      {}  weight {:.3}  {} frames, {:.3} s, loop {}, {}",
                motions.set.name(i),
                motions.set.weight(i),
                clip.frames().len(),
                clip.duration(),
                clip.loop_mode().name(),
                clip.source()
            )?;
        }
        return Ok(());
    }
    let motion = resolve(name_or_path)?;
    let clip = &motion.clip;
    let mut out = std::io::stdout().lock();
    writeln!(out, "motion    {}", motion.name)?;
    writeln!(out, "frames    {}", clip.frames().len())?;
    writeln!(out, "fps       {:.2}", clip.fps())?;
    writeln!(out, "duration  {:.3} s", clip.duration())?;
    writeln!(out, "loop      {}", clip.loop_mode().name())?;
    writeln!(out, "speed     {:.2} m/s", clip.speed())?;
    let repair = clip.quaternion_repair();
    if repair.normalized == 0 {
        writeln!(
            out,
            "rotations {} quaternions, all of unit length",
            repair.total
        )?;
    } else {
        writeln!(
            out,
            "rotations {} of {} quaternions normalised (largest deviation from unit length {:.4})",
            repair.normalized, repair.total, repair.largest_deviation
        )?;
    }
    let humanoid = Humanoid::new()?;
    writeln!(out, "floor     {}", floor_contacts(&humanoid, clip))?;
    writeln!(
        out,
        "tilt      the root leans up to {:.0}° from upright",
        clip.largest_root_tilt().to_degrees()
    )?;
    writeln!(
        out,
        "turn      the root turns through up to {:.0}° from its first frame",
        clip.largest_root_turn().to_degrees()
    )?;
    let step = sim::EnvConfig::default().policy_dt(&humanoid);
    let [forward, lateral] = [sim::HeadingAxis::Forward, sim::HeadingAxis::Lateral]
        .map(|axis| sim::env::largest_heading_step(clip, axis, step).to_degrees());
    writeln!(
        out,
        "heading   the root's forward heading turns up to {forward:.0}° in one policy step, its \
         lateral one {lateral:.0}° (env.heading = \"lateral\" reads the observation off it)"
    )?;
    writeln!(out, "ranges    {}", range_excesses(&humanoid, clip))?;
    writeln!(out, "euler     {}", other_triples(&humanoid, clip))?;
    for line in flights(&humanoid, clip) {
        writeln!(out, "flight    {line}")?;
    }
    writeln!(out, "source    {}", motion.origin)?;
    Ok(())
}

/// Which spherical joints take the second x-y-z Euler triple (middle angle past ±90°) in some
/// frames, on the clip's `EulerTrack`: where a hip flexes into a tuck.
fn other_triples(humanoid: &Humanoid, clip: &sim::Clip) -> String {
    let track = clip.euler_track(humanoid);
    let frames = clip.frames().len();
    let named: Vec<String> = humanoid
        .joints()
        .iter()
        .filter_map(|joint| {
            let count = (0..frames)
                .filter(|&k| track.takes_other(k, joint.joint))
                .count();
            (count > 0).then(|| format!("{} in {count} of {frames} frames", joint.joint.name()))
        })
        .collect();
    listed(
        &named,
        "every joint keeps the principal x-y-z Euler angles (middle angle within ±90°)",
        "the other x-y-z Euler angles (middle angle past ±90°)",
    )
}

/// `none` for an empty list, else `heading: a, b, c`.
fn listed(named: &[String], none: &str, heading: &str) -> String {
    if named.is_empty() {
        none.to_owned()
    } else {
        format!("{heading}: {}", named.join(", "))
    }
}

/// Which joints the clip turns beyond the model's hinge ranges (on the Euler triples the
/// environment sets and aims at, `Clip::write_qpos_at`), in how many frames and how far.
fn range_excesses(humanoid: &Humanoid, clip: &sim::Clip) -> String {
    let frames = clip.frames().len();
    let joints = humanoid.joints();
    // Per joint: the frames beyond its ranges, and by how much at most.
    let mut beyond = vec![(0usize, 0.0f64); joints.len()];
    let mut qpos = vec![0.0; humanoid.nq()];
    for &time in clip.frame_times() {
        clip.write_qpos_at(humanoid, time, &mut qpos);
        for (joint, (count, worst)) in joints.iter().zip(&mut beyond) {
            let excess = sim::clip::range_excess(humanoid, joint, &qpos[joint.qpos.clone()]);
            if excess > 0.0 {
                *count += 1;
                *worst = worst.max(excess);
            }
        }
    }
    let named: Vec<String> = joints
        .iter()
        .zip(&beyond)
        .filter(|(_, (count, _))| *count > 0)
        .map(|(joint, (count, worst))| {
            format!(
                "{} in {count} of {frames} frames (by up to {worst:.2} rad)",
                joint.joint.name()
            )
        })
        .collect();
    listed(
        &named,
        "every joint stays within the model's hinge ranges",
        "beyond the model's hinge ranges",
    )
}

/// The clip's flights (every body 10 cm or more off the floor) and how far each is from
/// keeping its angular momentum, as `env.flight = "physical"` would make it.
fn flights(humanoid: &Humanoid, clip: &sim::Clip) -> Vec<String> {
    use sim::flight::{FLIGHT_HEIGHT, physical_flight};
    let (_, flights) = physical_flight(humanoid, clip, FLIGHT_HEIGHT);
    if flights.is_empty() {
        return vec![format!(
            "none (every body at least {} cm off the floor, never)",
            FLIGHT_HEIGHT * 100.0
        )];
    }
    flights
        .iter()
        .map(|f| {
            format!(
                "{:.2}–{:.2} s in the air: its angular momentum reaches {:.2}× its take-off's, \
                 where a body in the air keeps its own (env.flight = \"physical\" keeps one, \
                 turning the root up to {:.0}° from the clip's)",
                f.start,
                f.end,
                f.largest_momentum_ratio,
                f.largest_difference.to_degrees()
            )
        })
        .collect()
}

/// Which bodies besides the feet the clip puts on the floor, which the default fall rule
/// (`env.fall_contact = "clip"`) therefore lets touch it.
fn floor_contacts(humanoid: &Humanoid, clip: &sim::Clip) -> String {
    let falls = sim::env::fall_bodies(humanoid, clip, sim::FallContact::Clip);
    let feet = humanoid.foot_bodies();
    let touching: Vec<&str> = (humanoid.root_body()..falls.len())
        .filter(|&body| !falls[body] && !feet.contains(&body))
        .filter_map(|body| humanoid.body_name(body))
        .collect();
    if touching.is_empty() {
        "the feet only: any other body on the floor is a fall".to_owned()
    } else {
        format!(
            "the feet and {} (within {} cm in the clip) may touch; any other body is a fall",
            touching.join(", "),
            sim::env::CLIP_CONTACT_MARGIN * 100.0
        )
    }
}

fn play(args: &PlayArgs) -> anyhow::Result<()> {
    let motion = resolve(&args.motion)?;
    let clip = &motion.clip;
    if !(args.fps.is_finite() && args.fps > 0.0) {
        return Err(bad_input(format!(
            "--fps {} must be a positive number",
            args.fps
        )));
    }
    let duration = args.duration.unwrap_or(clip.duration());
    if !(duration.is_finite() && duration >= 0.0) {
        return Err(bad_input(format!(
            "--duration {duration} must be a number >= 0"
        )));
    }
    if let Some(dir) = args
        .out
        .parent()
        .filter(|d| !d.as_os_str().is_empty() && !d.is_dir())
    {
        return Err(bad_input(format!(
            "--out {}: folder {} does not exist",
            args.out.display(),
            dir.display()
        )));
    }
    let humanoid = Humanoid::new().context("loading the humanoid model")?;
    let mut data = humanoid.new_data();

    let mut csv = String::from("time");
    for column in qpos_columns(&humanoid) {
        csv.push(',');
        csv.push_str(&column);
    }
    csv.push_str(",lowest_foot_z\n");
    let frames = (duration * args.fps).round() as usize + 1;
    let mut qpos = vec![0.0; humanoid.nq()];
    for k in 0..frames {
        let time = k as f64 / args.fps;
        clip.write_qpos_at(&humanoid, time, &mut qpos);
        data.qpos_mut().copy_from_slice(&qpos);
        data.kinematics();
        let [right, left] = humanoid.foot_heights(&data);
        csv.push_str(&format!("{time:.6}"));
        for q in &qpos {
            csv.push_str(&format!(",{q:.6}"));
        }
        csv.push_str(&format!(",{:.6}\n", right.min(left)));
    }
    write_atomically(&args.out, csv.as_bytes())?;
    eprintln!(
        "stride: wrote {frames} frames of {} ({:.3} s at {} fps) to {}",
        motion.name,
        duration,
        args.fps,
        args.out.display()
    );
    Ok(())
}

/// Column names of `qpos`: the root's position and quaternion, then each hinge by name.
pub fn qpos_columns(humanoid: &Humanoid) -> Vec<String> {
    let mut names: Vec<String> = [
        "root_x", "root_y", "root_z", "root_qw", "root_qx", "root_qy", "root_qz",
    ]
    .map(String::from)
    .to_vec();
    let mut hinges: Vec<(usize, String)> = humanoid
        .actuators()
        .iter()
        .map(|a| (a.qpos, a.name.clone()))
        .collect();
    hinges.sort();
    names.extend(hinges.into_iter().map(|(_, name)| name));
    names
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fuzz_dataset_toml_never_panics_and_names_the_file() {
        let seeds: [&[u8]; 2] = [
            b"name = \"loco\"\nbounds = { min = 0.3, max = 0.7 }\n[[clips]]\nmotion = \"walk\"\nweight = 2.0\n[[clips]]\nmotion = \"clips/jog.txt\"\nname = \"jog\"\n",
            b"[[clips]]\nmotion = \"run\"\n",
        ];
        crate::fuzz::survive("dataset", 3, &seeds, &[], |bytes| {
            let text = String::from_utf8_lossy(bytes);
            match parse_dataset(&text, "fuzz.toml") {
                Ok(file) => assert!(!file.clips.is_empty()),
                Err(e) => assert!(e.to_string().starts_with("fuzz.toml: "), "{e}"),
            }
        });
    }
}
