//! CPU time of the whole process, to tell how many cores a phase of an iteration kept busy
//! (CPU seconds over wall seconds: 2.0 on two fully used cores).

/// Seconds of CPU time used so far by every thread of this process, or NaN where the
/// platform offers no such clock.
pub fn process_cpu_seconds() -> f64 {
    #[cfg(unix)]
    {
        let mut ts = libc::timespec {
            tv_sec: 0,
            tv_nsec: 0,
        };
        // SAFETY: clock_gettime writes one timespec through a pointer to a live local.
        if unsafe { libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut ts) } == 0 {
            return ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9;
        }
    }
    f64::NAN
}

#[cfg(all(test, unix))]
mod tests {
    use super::*;

    #[test]
    fn counts_the_work_of_other_threads() {
        fn spin(seconds: f64) {
            let start = std::time::Instant::now();
            let mut x = 0u64;
            while start.elapsed().as_secs_f64() < seconds {
                x = std::hint::black_box(x.wrapping_add(1));
            }
        }
        let before = process_cpu_seconds();
        std::thread::spawn(|| spin(0.2)).join().unwrap();
        let used = process_cpu_seconds() - before;
        // The spawned thread's 0.2 s of spinning is charged to the process (a thread-local
        // clock would see almost nothing here); a loaded machine can only take some away.
        assert!(used > 0.05, "{used}");
        assert!(used < 5.0, "{used}");
    }
}
