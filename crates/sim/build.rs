//! Makes MuJoCo 3.17.0 available without manual set-up (DESIGN.md §3).
//!
//! mujoco-rs's build script finds MuJoCo through `third_party/mujoco/mujoco.pc` (put on
//! `PKG_CONFIG_PATH` by `.cargo/config.toml`); that description points at a directory under the
//! workspace's `target/`, and only the final link needs the library to be there. This script,
//! which runs before anything that links `sim` is linked, fills that directory: if
//! `libmujoco.so.3.17.0` is missing it downloads the PyPI wheel `mujoco==3.17.0` with
//! `python3 -m pip download`, extracts the library from it and adds the `libmujoco.so` link.
//!
//! `MUJOCO_DYNAMIC_LINK_DIR` (mujoco-rs's own variable) or `MUJOCO_STATIC_LINK_DIR` in the
//! environment overrides all of this: nothing is downloaded.

use std::collections::HashMap;
use std::env;
use std::fs;
use std::io;
use std::path::{Path, PathBuf};
use std::time::{Duration, SystemTime};

const MUJOCO_VERSION: &str = "3.17.0";
const LIB_FILE: &str = "libmujoco.so.3.17.0";
const LINK_FILE: &str = "libmujoco.so";
const WHEEL_MEMBER: &str = "mujoco/libmujoco.so.3.17.0";
#[path = "src/wheel.rs"]
mod wheel;

const DYN_VAR: &str = "MUJOCO_DYNAMIC_LINK_DIR";
const STATIC_VAR: &str = "MUJOCO_STATIC_LINK_DIR";

fn main() {
    println!("cargo::rerun-if-changed=build.rs");
    println!("cargo::rerun-if-changed=src/wheel.rs");
    println!("cargo::rerun-if-env-changed={DYN_VAR}");
    println!("cargo::rerun-if-env-changed={STATIC_VAR}");
    println!("cargo::rerun-if-env-changed=DOCS_RS");
    if env::var_os("DOCS_RS").is_some() {
        return;
    }
    if let Err(message) = run() {
        eprintln!("\nerror: {message}\n");
        std::process::exit(1);
    }
}

fn run() -> Result<(), String> {
    if env::var_os(STATIC_VAR).is_some() {
        // Static linking is entirely mujoco-rs's business.
        return Ok(());
    }
    let lib_dir = match env::var_os(DYN_VAR) {
        Some(dir) => PathBuf::from(dir),
        None => {
            let pc_file = workspace_root()?.join("third_party/mujoco/mujoco.pc");
            println!("cargo::rerun-if-changed={}", pc_file.display());
            let lib_dir = libdir_from_pc(&pc_file)?;
            ensure_library(&lib_dir)?;
            println!(
                "cargo::rerun-if-changed={}",
                lib_dir.join(LIB_FILE).display()
            );
            lib_dir
        }
    };
    let lib_dir = lib_dir.canonicalize().unwrap_or(lib_dir);
    // The search path also makes cargo put the directory on the loader path of
    // `cargo run/test/bench`; the run path lets this crate's own test and example binaries be
    // started directly. (Link arguments from a library's build script reach only that
    // library's own targets; `.cargo/config.toml` gives every other binary its run path.)
    println!("cargo::rustc-link-search=native={}", lib_dir.display());
    println!("cargo::rustc-link-arg=-Wl,-rpath,{}", lib_dir.display());
    // For the `stride` package's build script, which keeps a copy for installed binaries.
    println!("cargo::metadata=lib_dir={}", lib_dir.display());
    Ok(())
}

/// The workspace root: two levels above this crate's manifest.
fn workspace_root() -> Result<PathBuf, String> {
    let manifest = env::var_os("CARGO_MANIFEST_DIR").ok_or("CARGO_MANIFEST_DIR is not set")?;
    let manifest = PathBuf::from(manifest);
    manifest
        .parent()
        .and_then(Path::parent)
        .map(Path::to_path_buf)
        .ok_or_else(|| format!("no workspace root above {}", manifest.display()))
}

/// Reads `libdir` from a pkg-config file, expanding `${pcfiledir}` and the file's own
/// variables, so that the file stays the one place that names the directory.
fn libdir_from_pc(pc_file: &Path) -> Result<PathBuf, String> {
    let text = fs::read_to_string(pc_file)
        .map_err(|e| format!("cannot read {}: {e}", pc_file.display()))?;
    let pc_dir = pc_file.parent().unwrap_or(Path::new("."));
    let mut vars: HashMap<String, String> = HashMap::new();
    vars.insert("pcfiledir".into(), pc_dir.display().to_string());
    for line in text.lines() {
        let line = line.trim();
        if line.starts_with('#') {
            continue;
        }
        let Some((name, value)) = line.split_once('=') else {
            continue;
        };
        if name.contains(':') || name.trim().is_empty() {
            continue;
        }
        let mut expanded = value.trim().to_string();
        for (var, val) in &vars {
            expanded = expanded.replace(&format!("${{{var}}}"), val);
        }
        vars.insert(name.trim().to_string(), expanded);
    }
    let libdir = vars
        .get("libdir")
        .ok_or_else(|| format!("{} defines no `libdir`", pc_file.display()))?;
    Ok(normalize(Path::new(libdir)))
}

/// Removes `.` and `..` components lexically (the directory may not exist yet).
fn normalize(path: &Path) -> PathBuf {
    let mut out = PathBuf::new();
    for component in path.components() {
        match component {
            std::path::Component::CurDir => {}
            std::path::Component::ParentDir => {
                out.pop();
            }
            other => out.push(other),
        }
    }
    out
}

/// Makes sure `lib_dir` holds `libmujoco.so.3.17.0` and the `libmujoco.so` link to it.
fn ensure_library(lib_dir: &Path) -> Result<(), String> {
    let lib = lib_dir.join(LIB_FILE);
    if !lib.is_file() {
        fs::create_dir_all(lib_dir)
            .map_err(|e| format!("cannot create {}: {e}", lib_dir.display()))?;
        let download_dir = lib_dir.join(format!(".download-{}", std::process::id()));
        let result = download_and_extract(&download_dir, lib_dir);
        let _ = fs::remove_dir_all(&download_dir);
        result?;
    }
    // `metadata` follows the link: a dangling or missing link is rebuilt.
    if fs::metadata(lib_dir.join(LINK_FILE)).is_err() {
        let tmp = lib_dir.join(format!(".{LINK_FILE}.tmp-{}", std::process::id()));
        let _ = fs::remove_file(&tmp);
        std::os::unix::fs::symlink(LIB_FILE, &tmp)
            .and_then(|()| fs::rename(&tmp, lib_dir.join(LINK_FILE)))
            .map_err(|e| format!("cannot create {}: {e}", lib_dir.join(LINK_FILE).display()))?;
    }
    Ok(())
}

/// The wheel's platform tag and the sha256 of the one wheel stride accepts for it (PyPI's
/// `mujoco-3.17.0-cp311-cp311-manylinux_2_27_<arch>.manylinux_2_28_<arch>.whl`).
fn wheel_platform() -> Result<(&'static str, &'static str), String> {
    let os = env::var("CARGO_CFG_TARGET_OS").unwrap_or_default();
    let arch = env::var("CARGO_CFG_TARGET_ARCH").unwrap_or_default();
    match (os.as_str(), arch.as_str()) {
        ("linux", "x86_64") => Ok((
            "manylinux_2_28_x86_64",
            "d66928d86a2d1b601bbaa4dc11db50214d17d5301bb8afd84721313b67ff0874",
        )),
        ("linux", "aarch64") => Ok((
            "manylinux_2_28_aarch64",
            "91a70ed9979c383ff1f5c03f25cc2e1280a8254c1a8e558d5dd7f4184f01efc9",
        )),
        _ => Err(format!(
            "fetching MuJoCo {MUJOCO_VERSION} from PyPI is only set up for Linux on x86_64 and \
             aarch64, not {os}/{arch}.\n       Install MuJoCo {MUJOCO_VERSION} and set \
             {DYN_VAR} to the absolute path of the directory that holds its shared library."
        )),
    }
}

fn download_and_extract(download_dir: &Path, lib_dir: &Path) -> Result<(), String> {
    let (platform, sha256) = wheel_platform()?;
    let python = wheel::find_python().map_err(|e| {
        format!(
            "MuJoCo {MUJOCO_VERSION} is needed and is fetched from PyPI with `python3 -m pip`, \
             but {e}.\n       Or install MuJoCo {MUJOCO_VERSION} and set {DYN_VAR} to the \
             absolute path of the directory that holds libmujoco.so."
        )
    })?;
    fs::create_dir_all(download_dir)
        .map_err(|e| format!("cannot create {}: {e}", download_dir.display()))?;
    let requirement = format!("mujoco=={MUJOCO_VERSION}");
    let wheel = wheel::pip_download(&python, &requirement, platform, download_dir).map_err(|e| {
        format!(
            "{e}\n       Without PyPI, install MuJoCo {MUJOCO_VERSION} and set {DYN_VAR} to the \
             absolute path of the directory that holds libmujoco.so."
        )
    })?;
    wheel::verify_sha256(&wheel, sha256)?;
    let written = wheel::extract_members(&wheel, lib_dir, |name| {
        (name == WHEEL_MEMBER).then(|| LIB_FILE.to_string())
    })?;
    let lib = written
        .first()
        .ok_or_else(|| format!("{} has no {WHEEL_MEMBER}", wheel.display()))?;
    mark_library(lib).map_err(|e| format!("cannot set up {}: {e}", lib.display()))?;
    // Said once it is done, in the past tense: cargo shows a build script's warnings again
    // on later builds that do not rerun it, when nothing is fetched.
    println!(
        "cargo::warning=fetched libmujoco {MUJOCO_VERSION} from PyPI (wheel mujoco=={MUJOCO_VERSION}, \
         about 26 MB) into {} on this target directory's first build",
        lib_dir.display()
    );
    Ok(())
}

/// Makes the extracted library executable and gives it an old, fixed modification time: the
/// file is written during this script's run, and a newer time would make cargo's
/// `rerun-if-changed` rerun the script once more.
fn mark_library(lib: &Path) -> io::Result<()> {
    use std::os::unix::fs::PermissionsExt;
    fs::set_permissions(lib, fs::Permissions::from_mode(0o755))?;
    fs::File::options()
        .write(true)
        .open(lib)?
        .set_modified(SystemTime::UNIX_EPOCH + Duration::from_secs(1_600_000_000))
}
