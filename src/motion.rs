//! `stride motion info|play`: what a `--motion` argument resolves to, and its kinematic playback.

use std::io::Write;

use anyhow::Context;
use sim::{Humanoid, Motion, MotionError, Resolver};

use crate::cli::{MotionCommand, PlayArgs};
use crate::error::bad_input;
use crate::output::write_atomically;

pub fn run(command: &MotionCommand) -> anyhow::Result<()> {
    match command {
        MotionCommand::Info { motion } => info(motion),
        MotionCommand::Play(args) => play(args),
    }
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
    writeln!(out, "source    {}", motion.origin)?;
    Ok(())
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
        clip.pose_at(time).write_qpos(&humanoid, &mut qpos);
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
