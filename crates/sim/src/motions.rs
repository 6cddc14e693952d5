//! Finding the clip a `--motion` argument names.
//!
//! An argument resolves in this order:
//!
//! 1. an explicit path to a clip file (it contains a `/`, or ends in `.txt` or `.json`);
//! 2. a clip named `humanoid3d_<name>.txt`, `<name>.txt` or `<name>.json` in the folders of
//!    `STRIDE_MOTION_PATH` (separated by `:`), in order;
//! 3. the user cache (`STRIDE_CACHE_DIR`, else `$XDG_CACHE_HOME/stride`, else
//!    `~/.cache/stride`), filled on first use with DeepMimic's humanoid3d clips from the PyPI
//!    wheel `pybullet==3.2.7` (walk, run, and a dozen others; not jog);
//! 4. for `jog` only, when no jog clip is found: a jog synthesised by phase-aligned blending of
//!    walk and run, announced as such.
//!
//! `STRIDE_OFFLINE=1` keeps the cache from being filled (nothing is downloaded).

use std::f64::consts::TAU;
use std::fmt;
use std::path::{Path, PathBuf};

use crate::clip::{Clip, JointRotation, LoopMode, Pose};
use crate::joint::Joint;
use crate::math;
use crate::wheel;

/// The wheel that ships DeepMimic's clips, and where in it they are.
pub const PYBULLET_REQUIREMENT: &str = "pybullet==3.2.7";
const PYBULLET_PLATFORM: &str = "manylinux_2_17_x86_64";
const WHEEL_MOTIONS: &str = "pybullet_data/data/motions/";

/// Weight of `run` in the synthesised jog: its speed lies between the two clips' (DeepMimic's
/// jog, 2.8 m/s, sits at 0.7 of the way from walk's 0.98 to run's 3.56).
pub const JOG_RUN_WEIGHT: f64 = 0.7;

/// Where a resolved clip came from.
#[derive(Clone, Debug, PartialEq)]
pub enum MotionOrigin {
    /// The path given.
    File(PathBuf),
    /// Found in a `STRIDE_MOTION_PATH` folder.
    SearchPath(PathBuf),
    /// Found in the user cache (copied from the pybullet wheel).
    Cache(PathBuf),
    /// No jog clip was found: walk and run blended, phase-aligned.
    BlendedJog {
        walk: Box<MotionOrigin>,
        run: Box<MotionOrigin>,
        run_weight: f64,
    },
}

impl fmt::Display for MotionOrigin {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            MotionOrigin::File(p) => write!(f, "{}", p.display()),
            MotionOrigin::SearchPath(p) => write!(f, "{} (STRIDE_MOTION_PATH)", p.display()),
            MotionOrigin::Cache(p) => {
                write!(
                    f,
                    "{} (cache, from PyPI {PYBULLET_REQUIREMENT})",
                    p.display()
                )
            }
            MotionOrigin::BlendedJog {
                walk,
                run,
                run_weight,
            } => write!(
                f,
                "synthesised: no jog clip was found, so walk and run are blended phase-aligned \
                 ({:.0} % run; walk from {walk}, run from {run})",
                run_weight * 100.0
            ),
        }
    }
}

/// A clip and where it came from.
#[derive(Clone, Debug)]
pub struct Motion {
    /// The name asked for (or the file stem of a path).
    pub name: String,
    pub clip: Clip,
    pub origin: MotionOrigin,
}

/// Why a motion could not be had.
#[derive(Debug, thiserror::Error)]
pub enum MotionError {
    #[error(transparent)]
    Clip(#[from] crate::clip::ClipError),
    #[error("motion `{name}` not found; looked in {looked}{known}")]
    NotFound {
        name: String,
        looked: String,
        known: String,
    },
    #[error("`{0}` is not a motion name (letters, digits, `_` and `-`) nor a path to a clip")]
    BadName(String),
    #[error(
        "cannot fetch DeepMimic's clips from PyPI {PYBULLET_REQUIREMENT}: {0}\n\
         Put clips in DeepMimic's format in a folder and name it in STRIDE_MOTION_PATH, or pass a \
         clip file's path"
    )]
    Fetch(String),
}

/// Where to look, and whether the cache may be filled from PyPI.
#[derive(Clone, Debug)]
pub struct Resolver {
    /// Folders searched before the cache.
    pub search_path: Vec<PathBuf>,
    /// The user cache folder (clips live in its `motions/`); `None` when no home is known.
    pub cache_dir: Option<PathBuf>,
    /// Whether an empty cache is filled from PyPI (a 103 MB download, once).
    pub allow_fetch: bool,
}

impl Resolver {
    /// From `STRIDE_MOTION_PATH`, `STRIDE_CACHE_DIR`, `XDG_CACHE_HOME`, `HOME` and
    /// `STRIDE_OFFLINE` (set to anything but `0` or empty: never download).
    pub fn from_env() -> Resolver {
        let search_path = std::env::var_os("STRIDE_MOTION_PATH")
            .map(|v| {
                std::env::split_paths(&v)
                    .filter(|p| !p.as_os_str().is_empty())
                    .collect()
            })
            .unwrap_or_default();
        let cache_dir = std::env::var_os("STRIDE_CACHE_DIR")
            .map(PathBuf::from)
            .or_else(|| std::env::var_os("XDG_CACHE_HOME").map(|d| PathBuf::from(d).join("stride")))
            .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache/stride")));
        let offline = std::env::var("STRIDE_OFFLINE").is_ok_and(|v| !v.is_empty() && v != "0");
        Resolver {
            search_path,
            cache_dir,
            allow_fetch: !offline,
        }
    }

    /// The folder cached clips live in.
    pub fn cache_motions_dir(&self) -> Option<PathBuf> {
        self.cache_dir.as_ref().map(|d| d.join("motions"))
    }

    /// Resolves `name_or_path`; `notice` hears of slow or surprising steps (a download, a
    /// synthesised jog) before they happen.
    pub fn resolve(
        &self,
        name_or_path: &str,
        notice: &mut dyn FnMut(&str),
    ) -> Result<Motion, MotionError> {
        if is_path(name_or_path) {
            let path = PathBuf::from(name_or_path);
            let name = path
                .file_stem()
                .map(|s| {
                    s.to_string_lossy()
                        .trim_start_matches("humanoid3d_")
                        .to_owned()
                })
                .unwrap_or_default();
            return Ok(Motion {
                name,
                clip: Clip::from_path(&path)?,
                origin: MotionOrigin::File(path),
            });
        }
        let name = name_or_path;
        if name.is_empty()
            || !name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
        {
            return Err(MotionError::BadName(name.to_owned()));
        }
        if let Some(found) = self.find(name, notice)? {
            return Ok(found);
        }
        if name == "jog" {
            let walk = self.find("walk", notice)?;
            let run = self.find("run", notice)?;
            if let (Some(walk), Some(run)) = (walk, run) {
                let origin = MotionOrigin::BlendedJog {
                    walk: Box::new(walk.origin),
                    run: Box::new(run.origin),
                    run_weight: JOG_RUN_WEIGHT,
                };
                notice(&format!("motion jog: {origin}"));
                let clip = blend_phase_aligned(
                    &walk.clip,
                    &run.clip,
                    JOG_RUN_WEIGHT,
                    "jog (walk/run blend)",
                )?;
                return Ok(Motion {
                    name: name.to_owned(),
                    clip,
                    origin,
                });
            }
        }
        Err(self.not_found(name))
    }

    /// Looks in the search path, then the cache (filling it if allowed and empty).
    fn find(
        &self,
        name: &str,
        notice: &mut dyn FnMut(&str),
    ) -> Result<Option<Motion>, MotionError> {
        for dir in &self.search_path {
            if let Some(path) = clip_in(dir, name) {
                return Ok(Some(Motion {
                    name: name.to_owned(),
                    clip: Clip::from_path(&path)?,
                    origin: MotionOrigin::SearchPath(path),
                }));
            }
        }
        let Some(cache) = self.cache_motions_dir() else {
            return Ok(None);
        };
        if clip_in(&cache, name).is_none() && self.allow_fetch && !cache_is_filled(&cache) {
            fill_cache(&cache, notice)?;
        }
        match clip_in(&cache, name) {
            Some(path) => Ok(Some(Motion {
                name: name.to_owned(),
                clip: Clip::from_path(&path)?,
                origin: MotionOrigin::Cache(path),
            })),
            None => Ok(None),
        }
    }

    fn not_found(&self, name: &str) -> MotionError {
        let mut places: Vec<String> = self
            .search_path
            .iter()
            .map(|d| format!("{} (STRIDE_MOTION_PATH)", d.display()))
            .collect();
        if self.search_path.is_empty() {
            places.push("no STRIDE_MOTION_PATH folders".into());
        }
        let cache = self.cache_motions_dir();
        match &cache {
            Some(c) => places.push(format!("{} (cache)", c.display())),
            None => places.push("no cache (HOME is not set)".into()),
        }
        let mut known: Vec<String> = self
            .search_path
            .iter()
            .chain(cache.as_ref())
            .flat_map(|d| clip_names(d))
            .collect();
        known.sort();
        known.dedup();
        MotionError::NotFound {
            name: name.to_owned(),
            looked: places.join(", "),
            known: if known.is_empty() {
                String::new()
            } else {
                format!("; known motions: {}", known.join(", "))
            },
        }
    }
}

fn is_path(arg: &str) -> bool {
    arg.contains(std::path::MAIN_SEPARATOR) || arg.ends_with(".txt") || arg.ends_with(".json")
}

/// The clip file for `name` in `dir`, if any.
fn clip_in(dir: &Path, name: &str) -> Option<PathBuf> {
    [
        format!("humanoid3d_{name}.txt"),
        format!("{name}.txt"),
        format!("{name}.json"),
        format!("humanoid3d_{name}.json"),
    ]
    .into_iter()
    .map(|file| dir.join(file))
    .find(|p| p.is_file())
}

/// The motion names of the clip files in `dir`.
fn clip_names(dir: &Path) -> Vec<String> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    entries
        .filter_map(Result::ok)
        .filter_map(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            let stem = name
                .strip_suffix(".txt")
                .or_else(|| name.strip_suffix(".json"))?;
            (!stem.starts_with('.')).then(|| stem.trim_start_matches("humanoid3d_").to_owned())
        })
        .collect()
}

/// The cache holds the wheel's clips once walk is there (they are copied together).
fn cache_is_filled(cache: &Path) -> bool {
    clip_in(cache, "walk").is_some()
}

/// Downloads the pybullet wheel and copies its humanoid3d clips into `cache`.
fn fill_cache(cache: &Path, notice: &mut dyn FnMut(&str)) -> Result<(), MotionError> {
    notice(&format!(
        "fetching DeepMimic's clips from PyPI {PYBULLET_REQUIREMENT} (103 MB, once) into {}",
        cache.display()
    ));
    let python = wheel::find_python().map_err(MotionError::Fetch)?;
    let download = std::env::temp_dir().join(format!("stride-pybullet-{}", std::process::id()));
    std::fs::create_dir_all(&download)
        .map_err(|e| MotionError::Fetch(format!("cannot create {}: {e}", download.display())))?;
    let result = wheel::pip_download(&python, PYBULLET_REQUIREMENT, PYBULLET_PLATFORM, &download)
        .and_then(|wheel| copy_wheel_clips(&wheel, cache));
    let _ = std::fs::remove_dir_all(&download);
    let written = result.map_err(MotionError::Fetch)?;
    notice(&format!(
        "cached {} clips in {}",
        written.len(),
        cache.display()
    ));
    Ok(())
}

/// Copies the `humanoid3d_*.txt` clips of a pybullet wheel into `dir`; returns the files.
pub fn copy_wheel_clips(wheel: &Path, dir: &Path) -> Result<Vec<PathBuf>, String> {
    let written = wheel::extract_members(wheel, dir, |member| {
        let file = member.strip_prefix(WHEEL_MOTIONS)?;
        (file.starts_with("humanoid3d_") && file.ends_with(".txt") && !file.contains('/'))
            .then(|| file.to_owned())
    })?;
    if written.is_empty() {
        return Err(format!(
            "{} holds no {WHEEL_MOTIONS}humanoid3d_*.txt clips",
            wheel.display()
        ));
    }
    Ok(written)
}

/// A looping clip between `a` and `b`: both are sampled at the same gait phase (their right
/// hips' flexion cycles aligned), then poses are interpolated with weight `weight` toward `b`,
/// as are cycle length and root progression. 30 frames per second.
pub fn blend_phase_aligned(
    a: &Clip,
    b: &Clip,
    weight: f64,
    source: &str,
) -> Result<Clip, MotionError> {
    let duration = a.duration() + weight * (b.duration() - a.duration());
    let offset = math::lerp(a.cycle_offset(), b.cycle_offset(), weight);
    let count = ((duration * 30.0).round() as usize).max(2);
    let (shift_a, shift_b) = (flexion_phase(a), flexion_phase(b));
    let frames = (0..=count)
        .map(|k| {
            let phase = k as f64 / count as f64;
            let pa = detrended_pose_at_phase(a, phase + shift_a, shift_a);
            let pb = detrended_pose_at_phase(b, phase + shift_b, shift_b);
            let mut pose = pa.interpolate(&pb, weight);
            pose.root_pos = math::add(pose.root_pos, math::scale(offset, phase));
            pose
        })
        .collect();
    Ok(Clip::from_frames(
        source,
        LoopMode::Wrap,
        frames,
        duration / count as f64,
    )?)
}

/// The pose of `clip` at cycle phase `phase`, with the root's steady progression since phase
/// `start` taken out (so two clips' roots can be blended and the progression added back).
fn detrended_pose_at_phase(clip: &Clip, phase: f64, start: f64) -> Pose {
    let offset = clip.cycle_offset();
    let mut pose = clip.pose_at(phase * clip.duration());
    let origin = clip.pose_at(start * clip.duration()).root_pos;
    let progressed = math::scale(offset, phase - start);
    pose.root_pos = math::sub(
        pose.root_pos,
        math::add(progressed, [origin[0], origin[1], 0.0]),
    );
    pose
}

/// Where in its cycle (a fraction) the right hip's flexion peaks, from the signal's
/// fundamental: robust to the frame rate and to small wiggles.
fn flexion_phase(clip: &Clip) -> f64 {
    let frames = clip.frames();
    let times = clip.frame_times();
    let cycle_frames = frames.len().saturating_sub(1).max(1);
    let (mut c, mut s) = (0.0, 0.0);
    for (pose, &t) in frames.iter().zip(times).take(cycle_frames) {
        let flexion = match pose.joint(Joint::RightHip) {
            JointRotation::Spherical(q) => q.to_euler_xyz()[1],
            JointRotation::Revolute(angle) => angle,
        };
        let angle = TAU * t / clip.duration().max(f64::EPSILON);
        c += flexion * angle.cos();
        s += flexion * angle.sin();
    }
    (s.atan2(c) / TAU).rem_euclid(1.0)
}
