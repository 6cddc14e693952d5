//! Makes an installed or copied `stride` binary find MuJoCo. The binaries' relative run paths
//! (`.cargo/config.toml`) find `target/mujoco/lib` from inside `target/`; a binary that
//! `cargo install` puts in `~/.cargo/bin`, or one copied anywhere else, needs a place that does
//! not move. This script copies the library sim's build script provided into the user cache,
//! `$STRIDE_CACHE_DIR/mujoco/3.17.0` (else `$XDG_CACHE_HOME/stride/…`, else
//! `~/.cache/stride/…`, where the clips are kept too), and gives the binaries that absolute run
//! path after the relative ones. `cargo clean` leaves it; deleting it makes the next build copy
//! it again.

use std::env;
use std::fs;
use std::path::{Path, PathBuf};

const LIB_FILE: &str = "libmujoco.so.3.17.0";
const CACHE_SUBDIR: &str = "mujoco/3.17.0";

fn main() {
    for var in [
        "STRIDE_CACHE_DIR",
        "XDG_CACHE_HOME",
        "HOME",
        "DEP_STRIDE_MUJOCO_LIB_DIR",
    ] {
        println!("cargo::rerun-if-env-changed={var}");
    }
    // Without sim's directory (static linking, docs.rs) there is nothing to copy.
    let Some(source) = env::var_os("DEP_STRIDE_MUJOCO_LIB_DIR").map(PathBuf::from) else {
        return;
    };
    let Some(cache) = user_cache() else {
        println!(
            "cargo::warning=no STRIDE_CACHE_DIR, XDG_CACHE_HOME or HOME: a copied or installed \
             stride will not find libmujoco (run it from target/, or set LD_LIBRARY_PATH)"
        );
        return;
    };
    let dir = cache.join(CACHE_SUBDIR);
    match copy_library(&source.join(LIB_FILE), &dir) {
        Ok(()) => {
            println!("cargo::rerun-if-changed={}", dir.join(LIB_FILE).display());
            println!("cargo::rustc-link-arg-bins=-Wl,-rpath,{}", dir.display());
        }
        // Not fatal: binaries under target/ run as before.
        Err(e) => println!(
            "cargo::warning=cannot keep libmujoco in {}: {e}; a copied or installed stride will \
             not find it",
            dir.display()
        ),
    }
}

fn user_cache() -> Option<PathBuf> {
    let non_empty = |var: &str| {
        env::var_os(var)
            .filter(|v| !v.is_empty())
            .map(PathBuf::from)
    };
    non_empty("STRIDE_CACHE_DIR")
        .or_else(|| non_empty("XDG_CACHE_HOME").map(|d| d.join("stride")))
        .or_else(|| non_empty("HOME").map(|h| h.join(".cache/stride")))
}

/// Copies `lib` into `dir` unless a file of the same size is there, through a temporary file
/// renamed into place, with the `libmujoco.so` link beside it.
fn copy_library(lib: &Path, dir: &Path) -> std::io::Result<()> {
    let dest = dir.join(LIB_FILE);
    let size = fs::metadata(lib)?.len();
    if fs::metadata(&dest).map(|m| m.len()).ok() != Some(size) {
        fs::create_dir_all(dir)?;
        let tmp = dir.join(format!(".{LIB_FILE}.tmp-{}", std::process::id()));
        fs::copy(lib, &tmp)?;
        // The source's old fixed time: a file written during this run would look changed
        // and run the script again next build.
        fs::File::options()
            .write(true)
            .open(&tmp)?
            .set_modified(fs::metadata(lib)?.modified()?)?;
        fs::rename(&tmp, &dest)?;
    }
    let link = dir.join("libmujoco.so");
    if fs::metadata(&link).is_err() {
        let _ = fs::remove_file(&link);
        std::os::unix::fs::symlink(LIB_FILE, &link)?;
    }
    Ok(())
}
