//! One writer per run directory. `train`, `train --resume`, an `ablate` cell and a Slurm task
//! hold an exclusive OS lock on the directory's [`LOCK_FILE`] for as long as they write it, so
//! a second writer is refused (naming the holder) instead of interleaving its rows with the
//! first's; the system releases the lock when its holder ends, however it ends, so a run
//! killed with SIGKILL resumes at once. Readers (`eval`, `render`, `plot`, `report`, `ablate
//! --status`) never hold it: [`is_held`] looks for a holder by taking and dropping a shared
//! lock, and a writer that finds the lock briefly taken tries again for [`RETRY_FOR`].

use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read, Seek, Write};
use std::path::Path;
use std::time::{Duration, Instant};

use anyhow::Context;

use crate::error::bad_input;

/// The lock file in a run directory; it holds the holder's process, host and start time.
pub const LOCK_FILE: &str = ".lock";
/// How long a writer keeps trying a lock that is taken (a reader's look takes microseconds).
pub const RETRY_FOR: Duration = Duration::from_millis(250);

/// The held lock: the directory is this process's to write until it is dropped.
#[derive(Debug)]
pub struct RunLock {
    _file: File,
}

impl RunLock {
    /// Takes the lock of the existing directory `dir`, or refuses (exit 2) naming the holder.
    pub fn acquire(dir: &Path) -> anyhow::Result<RunLock> {
        let path = dir.join(LOCK_FILE);
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .with_context(|| format!("cannot open {}", path.display()))?;
        let started = Instant::now();
        loop {
            match file.try_lock() {
                Ok(()) => break,
                Err(TryLockError::WouldBlock) if started.elapsed() < RETRY_FOR => {
                    std::thread::sleep(Duration::from_millis(5));
                }
                Err(TryLockError::WouldBlock) => {
                    let mut holder = String::new();
                    let _ = file.read_to_string(&mut holder);
                    let holder = holder.trim();
                    return Err(bad_input(format!(
                        "{} is being written by another stride ({}); wait for it to end or \
                         stop it, then run this again",
                        dir.display(),
                        if holder.is_empty() {
                            "it has not said which".to_owned()
                        } else {
                            holder.to_owned()
                        }
                    )));
                }
                Err(TryLockError::Error(e)) => {
                    return Err(e).with_context(|| format!("cannot lock {}", path.display()));
                }
            }
        }
        let holder = format!(
            "pid {} on {}, since {}\n",
            std::process::id(),
            host_name(),
            crate::train::utc_stamp()
        );
        (|| -> std::io::Result<()> {
            file.set_len(0)?;
            file.rewind()?;
            file.write_all(holder.as_bytes())?;
            file.flush()
        })()
        .with_context(|| format!("cannot write {}", path.display()))?;
        Ok(RunLock { _file: file })
    }
}

/// Whether a writer holds `dir`'s lock now. Never blocks, and never holds the lock for longer
/// than a look.
pub fn is_held(dir: &Path) -> bool {
    let Ok(file) = File::open(dir.join(LOCK_FILE)) else {
        return false;
    };
    match file.try_lock_shared() {
        Ok(()) => {
            let _ = file.unlock();
            false
        }
        Err(TryLockError::WouldBlock) => true,
        Err(TryLockError::Error(_)) => false,
    }
}

fn host_name() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .ok()
        .or_else(|| std::env::var("HOSTNAME").ok())
        .map(|h| h.trim().to_owned())
        .filter(|h| !h.is_empty())
        .unwrap_or_else(|| "an unknown host".to_owned())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_writer_is_refused_until_the_first_lets_go() {
        let dir = std::env::temp_dir().join(format!("stride-lock-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        assert!(!is_held(&dir));
        let first = RunLock::acquire(&dir).unwrap();
        assert!(is_held(&dir));
        let err = RunLock::acquire(&dir).unwrap_err().to_string();
        assert!(
            err.contains("is being written by another stride (pid ")
                && err.contains(&std::process::id().to_string()),
            "{err}"
        );
        // A look does not take it from the holder, nor keep a writer out.
        assert!(is_held(&dir));
        drop(first);
        assert!(!is_held(&dir));
        let again = RunLock::acquire(&dir).unwrap();
        drop(again);
        std::fs::remove_dir_all(dir).unwrap();
    }
}
