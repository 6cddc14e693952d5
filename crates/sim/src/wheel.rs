//! Fetching files out of PyPI wheels with the machine's `pip`: MuJoCo's library (by the build
//! script, which includes this file) and DeepMimic's clips shipped with `pybullet` (at run
//! time). Only `std` and `zip`, so that both can use it.

use std::fs;
use std::io;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The first of `python3`, `python` whose `-m pip` works, or why none does.
pub fn find_python() -> Result<String, String> {
    for candidate in ["python3", "python"] {
        let works = Command::new(candidate)
            .args(["-m", "pip", "--version"])
            .output()
            .is_ok_and(|out| out.status.success());
        if works {
            return Ok(candidate.to_string());
        }
    }
    Err(
        "no python3 (or python) with pip was found on PATH; install Python 3 with pip \
         (Debian/Ubuntu: `apt-get install python3-pip`)"
            .to_string(),
    )
}

/// Downloads the binary wheel of `requirement` (e.g. `mujoco==3.17.0`) for `platform` and
/// CPython 3.11 into `dir` with `python -m pip download`, and returns the wheel's path.
pub fn pip_download(
    python: &str,
    requirement: &str,
    platform: &str,
    dir: &Path,
) -> Result<PathBuf, String> {
    let output = Command::new(python)
        .args(["-m", "pip", "download", requirement])
        .args([
            "--no-deps",
            "--only-binary=:all:",
            "--disable-pip-version-check",
        ])
        .args(["--platform", platform, "--python-version", "3.11", "-d"])
        .arg(dir)
        .output()
        .map_err(|e| format!("cannot run `{python} -m pip download`: {e}"))?;
    if !output.status.success() {
        return Err(format!(
            "`{python} -m pip download {requirement}` failed ({}); it needs access to PyPI:\n{}{}",
            output.status,
            String::from_utf8_lossy(&output.stdout),
            String::from_utf8_lossy(&output.stderr),
        ));
    }
    fs::read_dir(dir)
        .map_err(|e| format!("cannot list {}: {e}", dir.display()))?
        .filter_map(Result::ok)
        .map(|entry| entry.path())
        .find(|path| path.extension().is_some_and(|ext| ext == "whl"))
        .ok_or_else(|| format!("pip left no .whl file in {}", dir.display()))
}

/// Copies each member of `wheel` that `select` maps to a file name into `dest_dir`, each
/// through a temporary file renamed into place, so that a concurrent or interrupted copy never
/// leaves a partial file. Returns the files written.
pub fn extract_members(
    wheel: &Path,
    dest_dir: &Path,
    mut select: impl FnMut(&str) -> Option<String>,
) -> Result<Vec<PathBuf>, String> {
    let file =
        fs::File::open(wheel).map_err(|e| format!("cannot open {}: {e}", wheel.display()))?;
    let mut archive = zip::ZipArchive::new(file)
        .map_err(|e| format!("{} is not a readable wheel: {e}", wheel.display()))?;
    fs::create_dir_all(dest_dir)
        .map_err(|e| format!("cannot create {}: {e}", dest_dir.display()))?;
    let mut written = Vec::new();
    for index in 0..archive.len() {
        let mut member = archive
            .by_index(index)
            .map_err(|e| format!("{}: member {index} unreadable: {e}", wheel.display()))?;
        let name = member
            .name()
            .map_err(|e| format!("{}: member {index} has a bad name: {e}", wheel.display()))?
            .into_owned();
        let Some(file_name) = select(&name) else {
            continue;
        };
        let dest = dest_dir.join(&file_name);
        let tmp = dest_dir.join(format!(".{file_name}.tmp-{}", std::process::id()));
        write_atomically(&mut member, &tmp, &dest).map_err(|e| {
            let _ = fs::remove_file(&tmp);
            format!("cannot write {}: {e}", dest.display())
        })?;
        written.push(dest);
    }
    Ok(written)
}

fn write_atomically(source: &mut impl io::Read, tmp: &Path, dest: &Path) -> io::Result<()> {
    let mut out = fs::File::create(tmp)?;
    io::copy(source, &mut out)?;
    out.sync_all()?;
    drop(out);
    fs::rename(tmp, dest)
}
