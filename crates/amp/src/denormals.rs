//! Flush-to-zero for denormal floats on x86-64.
//!
//! Gradients of heads initialised at a small scale (0.01) drift into the denormal range, where
//! x86 arithmetic can be many times slower. Setting the MXCSR bits FTZ (15, results) and DAZ
//! (6, inputs) makes the CPU treat them as zero. The register is per thread: set it on the
//! thread that runs the update and on every rayon worker burn's kernels run on.
//! On other architectures these functions do nothing and report `false`.

/// MXCSR bit 15: flush denormal results to zero.
const FTZ: u32 = 1 << 15;
/// MXCSR bit 6: treat denormal inputs as zero.
const DAZ: u32 = 1 << 6;

#[cfg(target_arch = "x86_64")]
fn read_mxcsr() -> u32 {
    let mut csr: u32 = 0;
    // SAFETY: stmxcsr stores the 32-bit MXCSR register to the given address, which is a valid,
    // aligned u32 on our stack; SSE is part of the x86-64 baseline.
    unsafe {
        std::arch::asm!("stmxcsr [{}]", in(reg) &mut csr, options(nostack, preserves_flags));
    }
    csr
}

#[cfg(target_arch = "x86_64")]
fn write_mxcsr(csr: u32) {
    // SAFETY: ldmxcsr loads MXCSR from a valid u32; the value comes from stmxcsr with only the
    // FTZ/DAZ bits changed, so no reserved bit is set (which would fault).
    unsafe {
        std::arch::asm!("ldmxcsr [{}]", in(reg) &csr, options(nostack, readonly, preserves_flags));
    }
}

/// Turns flush-to-zero and denormals-are-zero on or off for the calling thread; returns
/// whether the setting is supported here.
pub fn set_flush_denormals(on: bool) -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        let csr = read_mxcsr();
        write_mxcsr(if on {
            csr | FTZ | DAZ
        } else {
            csr & !(FTZ | DAZ)
        });
        true
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        let _ = on;
        false
    }
}

/// Whether flush-to-zero and denormals-are-zero are both on for the calling thread.
pub fn flush_denormals_enabled() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        read_mxcsr() & (FTZ | DAZ) == FTZ | DAZ
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// [`set_flush_denormals`] on the calling thread and on every thread of the current rayon pool
/// (the global one unless called inside `ThreadPool::install`).
pub fn set_flush_denormals_everywhere(on: bool) -> bool {
    rayon::broadcast(|_| set_flush_denormals(on));
    set_flush_denormals(on)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flushes_denormals_when_on() {
        if !set_flush_denormals(true) {
            return;
        }
        assert!(flush_denormals_enabled());
        // Fresh opaque operands each time: the compiler assumes the default floating-point
        // environment and would otherwise reuse the first product.
        let half_of_smallest =
            || std::hint::black_box(f32::MIN_POSITIVE) * std::hint::black_box(0.5);
        assert_eq!(half_of_smallest(), 0.0);
        set_flush_denormals(false);
        assert!(!flush_denormals_enabled());
        assert!(half_of_smallest() > 0.0);
    }
}
