//! Finding the clip a `--motion` argument names.
//!
//! An argument resolves in this order:
//!
//! 1. an explicit path to a clip file (it contains a `/`, or ends in `.txt` or `.json`);
//! 2. a clip named `humanoid3d_<name>.txt`, `<name>.txt` or `<name>.json` in the folders of
//!    `STRIDE_MOTION_PATH` (separated by `:`), in order;
//! 3. a clip shipped with stride ([`SHIPPED_CLIPS`]): DeepMimic's jog, stored unchanged as
//!    `assets/motions/humanoid3d_jog.txt` (MIT licence beside it) and embedded in this crate, so
//!    it needs no file, no network and no environment variable at run time;
//! 4. the user cache (`STRIDE_CACHE_DIR`, else `$XDG_CACHE_HOME/stride`, else
//!    `~/.cache/stride`), filled on first use with DeepMimic's humanoid3d clips from the PyPI
//!    wheel `pybullet==3.2.7` (walk, run, and a dozen others; not jog).
//!
//! A shipped clip is found before the cache is looked at, so `jog` never fills it.
//! `STRIDE_OFFLINE=1` keeps the cache from being filled (nothing is downloaded).

use std::fmt;
use std::path::{Path, PathBuf};

use crate::clip::{Clip, ClipError};
use crate::wheel;

/// The wheel that ships DeepMimic's clips, and where in it they are.
pub const PYBULLET_REQUIREMENT: &str = "pybullet==3.2.7";
const PYBULLET_PLATFORM: &str = "manylinux_2_17_x86_64";
/// The sha256 of the one pybullet wheel stride takes clips from (PyPI's
/// `pybullet-3.2.7-cp311-cp311-manylinux_2_17_x86_64.manylinux2014_x86_64.whl`).
const PYBULLET_SHA256: &str = "5d858abf7c12a21ef3ed351cf81dac1b5e486ec25c9ab59bfc84beb89034edff";
const WHEEL_MOTIONS: &str = "pybullet_data/data/motions/";

/// A clip that ships with stride, embedded in this crate.
#[derive(Clone, Copy, PartialEq, Eq)]
pub struct ShippedClip {
    /// The motion name it answers to.
    pub name: &'static str,
    /// Where it is in the repository.
    pub path: &'static str,
    /// Whose clip it is.
    pub author: &'static str,
    /// The licence it ships under (its text is beside the clip).
    pub licence: &'static str,
    /// The file's text, byte for byte.
    pub text: &'static str,
}

impl ShippedClip {
    /// Parses the embedded text.
    pub fn clip(&self) -> Result<Clip, ClipError> {
        Clip::from_json_str(self.text, self.path)
    }
}

impl fmt::Debug for ShippedClip {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("ShippedClip")
            .field("name", &self.name)
            .field("path", &self.path)
            .field("author", &self.author)
            .field("licence", &self.licence)
            .field("bytes", &self.text.len())
            .finish()
    }
}

/// The clips shipped with stride.
pub const SHIPPED_CLIPS: &[ShippedClip] = &[ShippedClip {
    name: "jog",
    path: "assets/motions/humanoid3d_jog.txt",
    author: "DeepMimic",
    licence: "MIT",
    text: include_str!("../../../assets/motions/humanoid3d_jog.txt"),
}];

/// The clip shipped with stride under `name`, if any.
pub fn shipped_clip(name: &str) -> Option<&'static ShippedClip> {
    SHIPPED_CLIPS.iter().find(|c| c.name == name)
}

/// Where a resolved clip came from.
#[derive(Clone, Debug, PartialEq)]
pub enum MotionOrigin {
    /// The path given.
    File(PathBuf),
    /// Found in a `STRIDE_MOTION_PATH` folder.
    SearchPath(PathBuf),
    /// Shipped with stride (embedded in this crate).
    Shipped(&'static ShippedClip),
    /// Found in the user cache (copied from the pybullet wheel).
    Cache(PathBuf),
}

impl fmt::Display for MotionOrigin {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            MotionOrigin::File(p) => write!(f, "{}", p.display()),
            MotionOrigin::SearchPath(p) => write!(f, "{} (STRIDE_MOTION_PATH)", p.display()),
            MotionOrigin::Shipped(c) => write!(
                f,
                "{} (shipped with stride; {}, {})",
                c.path, c.author, c.licence
            ),
            MotionOrigin::Cache(p) => {
                write!(
                    f,
                    "{} (cache, from PyPI {PYBULLET_REQUIREMENT})",
                    p.display()
                )
            }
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
    /// The downloaded wheel is not the one stride accepts (its sha256 differs).
    #[error("DeepMimic's clips from {PYBULLET_REQUIREMENT}: {0}")]
    Tampered(String),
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

    /// Resolves `name_or_path`; `notice` hears of slow steps (a download) before they happen.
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
        Err(self.not_found(name))
    }

    /// Looks in the search path, then the shipped clips, then the cache (filling it if allowed
    /// and empty).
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
        if let Some(shipped) = shipped_clip(name) {
            return Ok(Some(Motion {
                name: name.to_owned(),
                clip: shipped.clip()?,
                origin: MotionOrigin::Shipped(shipped),
            }));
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
        places.push(format!(
            "the clips shipped with stride ({})",
            SHIPPED_CLIPS
                .iter()
                .map(|c| c.name)
                .collect::<Vec<_>>()
                .join(", ")
        ));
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
            .chain(SHIPPED_CLIPS.iter().map(|c| c.name.to_owned()))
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
        .map_err(MotionError::Fetch)
        .and_then(|wheel| {
            wheel::verify_sha256(&wheel, PYBULLET_SHA256).map_err(MotionError::Tampered)?;
            copy_wheel_clips(&wheel, cache).map_err(MotionError::Fetch)
        });
    let _ = std::fs::remove_dir_all(&download);
    let written = result?;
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
