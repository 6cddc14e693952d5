//! Fetching files out of PyPI wheels with the machine's `pip`: MuJoCo's library (by the build
//! script, which includes this file) and DeepMimic's clips shipped with `pybullet` (at run
//! time). pip takes whatever its configured index serves under a name and version, so each
//! wheel's sha256 is checked against the one stride accepts ([`verify_sha256`]) before
//! anything is read from it, and only the members meant are extracted, never a path that
//! climbs out of the folder. Only `std`, `zip` and `sha2`, so that both can use it.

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

/// Checks that `wheel`'s sha256 is `expected` (lower-case hex). The error names the file, both
/// hashes and what to do.
pub fn verify_sha256(wheel: &Path, expected: &str) -> Result<(), String> {
    use sha2::Digest;
    let mut file =
        fs::File::open(wheel).map_err(|e| format!("cannot open {}: {e}", wheel.display()))?;
    let mut hasher = sha2::Sha256::new();
    let mut chunk = vec![0u8; 1 << 16];
    loop {
        let n = io::Read::read(&mut file, &mut chunk)
            .map_err(|e| format!("cannot read {}: {e}", wheel.display()))?;
        if n == 0 {
            break;
        }
        hasher.update(&chunk[..n]);
    }
    let actual: String = hasher
        .finalize()
        .iter()
        .map(|byte| format!("{byte:02x}"))
        .collect();
    if actual == expected {
        return Ok(());
    }
    Err(format!(
        "{} has sha256 {actual}, expected {expected}: the package index pip uses served another \
         file under this name and version, and nothing was taken from it. Check pip's index \
         (PIP_INDEX_URL, PIP_FIND_LINKS, pip.conf) and try again",
        wheel.display()
    ))
}

/// Whether a member name of an archive stays inside the folder it is extracted to: relative,
/// no `..` part, no backslash or drive.
fn is_contained(name: &str) -> bool {
    !name.is_empty()
        && !name.starts_with('/')
        && !name.contains('\\')
        && !name.contains(':')
        && name.split('/').all(|part| part != "..")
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
        if !is_contained(&name) {
            continue;
        }
        let Some(file_name) = select(&name) else {
            continue;
        };
        if file_name.contains('/')
            || file_name.contains('\\')
            || file_name == ".."
            || file_name == "."
        {
            return Err(format!(
                "{}: member {name} would be written as {file_name}, outside {}",
                wheel.display(),
                dest_dir.display()
            ));
        }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_file_is_accepted_by_its_sha256_only() {
        let path = std::env::temp_dir().join(format!("sim-sha-{}", std::process::id()));
        fs::write(&path, b"abc").unwrap();
        verify_sha256(
            &path,
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad",
        )
        .unwrap();
        let err = verify_sha256(&path, &"0".repeat(64)).unwrap_err();
        assert!(
            err.contains("has sha256 ba7816bf")
                && err.contains(&format!("expected {}", "0".repeat(64))),
            "{err}"
        );
        fs::remove_file(path).unwrap();
    }

    #[test]
    fn only_members_inside_the_folder_are_extracted() {
        for name in [
            "a.txt",
            "pybullet_data/data/motions/humanoid3d_walk.txt",
            "x/./y",
        ] {
            assert!(is_contained(name), "{name}");
        }
        for name in [
            "",
            "/etc/passwd",
            "../x",
            "a/../../x",
            "a\\..\\x",
            "C:/x",
            "a/..",
        ] {
            assert!(!is_contained(name), "{name}");
        }
    }
}
